"""Online half: closed-loop simulation, MCAP logs, plots.

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
