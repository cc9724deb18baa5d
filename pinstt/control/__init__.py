"""Controller: the two-stage law, its feasibility checks, the interface of the loop (loop.py).

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
