"""Case settings: the validated settings file, its derived defaults, and derived variants.

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
