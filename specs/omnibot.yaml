# Omnidirectional robot surveillance (paper Sec. 5.1): v 0.15 m/s, a 0.5 m/s^2, L_c 0.08, L_r 0.01.
description: Omnibot surveillance, paper Sec. 5.1
spec: omnibot.stl
system:
  model: double_integrator
  velocity_limit: 0.15
  acceleration_limit: 0.5
  disturbance_bound: 0.1
  initial_state: [0.5, 0.5]
tube:
  L_c: 0.08
  L_r: 0.01
  r_min: 0.03
  grid_spacing: 0.5
  width: 64
  depth: 3
  delta: 0.005
  start_margin: 0.005
training:
  max_epochs: 6000
  patience: 1000
  learning_rate: 0.0003      # small: training starts from the warm start's fit
  # Every touch of S, T1 or T2 before t = 280 creates an obligation 60-80 s later, and the
  # obstacles sit across the straight lines between the targets. Start from the path
  # S -> T1 (72 s) -> T2 (142 s) -> T1 (211 s) -> T2 (285.5 s: first touched after 280, so it
  # obliges nothing) -> Goal (345-365 s): S to T1 between O2 and O3 (via (0.9, 1.35)),
  # T1 <-> T2 north of O3 and west of O4 (via (1.0, 2.45)), T2 to Goal north of O4. Each
  # target is entered fast and left at once, so its touches (which oblige the next visit)
  # last ~10 s of the 20 s window.
  warm_start:
    epochs: 5000
    learning_rate: 0.01
    timescale: 2
    radius: 0.045
    waypoints:
      - {t: 0, at: S}
      - {t: 30, at: [0.9, 1.35]}
      - {t: 63, at: [2.2, 1.69]}
      - {t: 72, at: T1, stop: true}
      - {t: 81, at: [2.2, 1.69]}
      - {t: 125, at: [1.0, 2.45]}
      - {t: 134, at: [0.85, 2.47]}
      - {t: 142, at: T2, stop: true}
      - {t: 150, at: [0.85, 2.47]}
      - {t: 160, at: [1.0, 2.45]}
      - {t: 202, at: [2.2, 1.69]}
      - {t: 211, at: T1, stop: true}
      - {t: 220, at: [2.2, 1.69]}
      - {t: 270, at: [1.0, 2.45]}
      - {t: 278, at: [0.85, 2.47]}
      - {t: 285.5, at: T2, hold: 2}
      - {t: 305, at: [1.3, 2.75]}
      - {t: 325, at: [2.1, 2.9]}
      - {t: 345, at: Goal, hold: 20}
scenarios:
  nominal: {disturbance: none}
  random: {disturbance: random, bound: 0.05, seed: 1}
