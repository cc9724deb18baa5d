"""`pinstt plan`: a trajectory satisfying the spec within the declared limits (MILP, HiGHS)."""
