"""Tube synthesis: network, collocation, tube robustness, training, verification, export."""
