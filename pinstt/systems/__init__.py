"""Plants: double integrator, multi-agent, the arm (franka.py); their protocol: control/loop.py.

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
