"""Small helpers every floor may use: progress, did-you-mean, optional extras, held imports.

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
