"""`pinstt plan`: a trajectory satisfying the spec within the declared limits (MILP, HiGHS).

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
