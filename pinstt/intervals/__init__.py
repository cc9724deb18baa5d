"""One sound interval and round-off algebra, used by every proof (docs/architecture.md)."""
