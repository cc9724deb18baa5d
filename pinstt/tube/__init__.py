"""Tube synthesis: the torch network, training, warm start, tube.npz (proofs: pinstt.certify).

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
