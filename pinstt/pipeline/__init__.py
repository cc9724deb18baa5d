"""What a stage runs around its work: the whole-case preflight, sweeps, the workflow arguments.

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
