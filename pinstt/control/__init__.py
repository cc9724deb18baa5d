"""Controller: the two-stage law, its feasibility checks, the interface of the loop (loop.py)."""
