"""The trust boundary: every proof, the certificate, custody, the float32 bound; no training.

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
