"""Files in and out: capped reads, atomic writes, versioned artifacts, safe settings parsing.

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
