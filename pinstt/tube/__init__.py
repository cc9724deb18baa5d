"""Tube synthesis: the torch network, training, warm start, tube.npz (proofs: pinstt.certify)."""
