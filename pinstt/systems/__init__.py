"""Plants: double integrator, multi-agent, the arm (franka.py); their protocol: control/loop.py."""
