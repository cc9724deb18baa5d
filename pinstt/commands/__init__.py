"""One module per `pinstt` sub-command; each defines ``HELP``, ``add_arguments`` and ``run``.

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
