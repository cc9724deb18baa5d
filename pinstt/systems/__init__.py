"""Plants: the Plant protocol, double integrator, multi-agent (and the arm in franka.py)."""
