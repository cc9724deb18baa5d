"""Generated C99 controller: the certified tube and the two-stage law as dependency-free C.

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
