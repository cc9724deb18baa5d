# Planar two-link arm (pinstt/systems/two_link.py, docs/two-link.md): reach T around the
# obstacle O. The arm's defaults: links 0.5 / 0.4 m of 2 / 1 kg, rotor inertia 0.3 kg m^2 per
# joint, |tau| <= (100, 50) N m, |qdot| <= 1.5 rad/s. The certificate's model class: an unknown
# payload of up to 0.2 kg at the tip and a tip force of up to 0.5 N per axis.
description: Planar two-link arm, reach around an obstacle
spec: two-link.stl
system:
  model: two_link
  initial_state: [0.6, 0.15]
  payload_mass: 0.2
  disturbance_bound: 0.5
tube:
  L_c: 0.05
  L_r: 0.01
  r_min: 0.06
training:
  # S to T inside the obstacle, between it and Core, then hold in T
  warm_start:
    radius: 0.08
    waypoints:
      - {t: 0, at: S, stop: true}
      - {t: 9, at: [0.25, 0.25]}
      - {t: 15, at: [0.0, 0.36]}
      - {t: 22, at: T, stop: true}
      - {t: 30, at: T, stop: true}
simulation:
  dt: 0.00025
scenarios:
  nominal: {}
  payload: {payload_mass: 0.2}
  disturbance: {disturbance: random, bound: 0.5, seed: 0}
