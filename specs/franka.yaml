# Franka FR3 sequential reach (paper Sec. 5.3), task space (end-effector x, y, z in metres).
# Settings from docs/franka.md: 1 kHz control, funnel p_v 0.3 / q_v 0.1 rad/s, mu_v 2 /s,
# L_c 0.25 m/s and L_r 0.05 m/s (the paper's 1.5 / 0.5 violate the arm's eqn:feas1 analogue by
# 1.5 m/s), r_min 0.02 m.
description: Franka FR3 sequential reach, paper Sec. 5.3
spec: franka.stl
system:
  model: franka
  initial_state: [0.3, 0.0, 0.5]
tube:
  L_c: 0.25
  L_r: 0.05
  r_min: 0.02
  grid_spacing: 0.05         # divides 18, 23, 120, 143; inflation (L_c + L_r) D / 2 = 7.5 mm
  rate_margin: 0.05
  width: 128
  depth: 3
  delta: 0.007                  # the STL margin must exceed twice the proven float32 error (~2.7 mm)
  start_margin: 0.002
training:
  max_epochs: 4000
  patience: 800
  learning_rate: 0.0002
  # Every touch of T1 obliges a visit of T2 *and* of S 18-23 s later, S obliges T1, T2 obliges
  # T3 and T3 obliges T1 (specs/franka.stl), so the visits come in clusters ~21 s apart:
  # {S} at 0, {T1} ~22, {T2, S} ~42, {T3, T1} ~62, {T1, T2, S} ~83, all four ~100-110 and all
  # four again after 120 s (the first of them, T3, touched only after 120, so that cluster
  # obliges nothing). The visit times below put every obligation 19-22 s after its trigger
  # (a linear program maximising the time per metre between balls: ~0.12 m/s), pass each
  # ball 3 cm inside it, and rest between clusters at M = (0.44, -0.02, 0.47), which touches
  # no ball.
  warm_start:
    # 1000 steps: a longer fit follows the path's velocity corners ever closer and its centre
    # gains acceleration spikes (6000 steps: peak |c''| 1.69 m/s^2 against 0.71 at 1000) that
    # the arm's velocity funnel then has to follow (measured, benchmarks/paper_cases.py and the
    # case's simulations: max |e_v|/gamma_v 0.97 / 0.96 / 1.07 at 6000 steps, 0.50 / 0.66 /
    # 0.50 at 1000, nominal / payload / disturbance), and training finishes from either
    epochs: 1000
    learning_rate: 0.01
    timescale: 0.3
    radius: 0.021
    waypoints:
      - {t: 0.00, at: S, stop: true}
      - {t: 3.00, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 20.00, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 22.50, at: [0.4489, 0.2201, 0.4522]}
      - {t: 25.00, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 39.00, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 41.50, at: [0.5277, -0.0889, 0.3667]}
      - {t: 44.50, at: [0.3262, -0.0081, 0.4879]}
      - {t: 47.00, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 58.00, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 60.50, at: [0.4496, -0.2701, 0.4971]}
      - {t: 66.50, at: [0.4496, 0.2201, 0.4526]}
      - {t: 69.00, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 79.36, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 81.86, at: [0.4543, 0.2206, 0.4462]}
      - {t: 85.50, at: [0.5331, -0.0783, 0.3620]}
      - {t: 88.50, at: [0.3262, -0.0081, 0.4879]}
      - {t: 91.00, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 98.36, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 100.86, at: [0.5277, -0.0889, 0.3667]}
      - {t: 103.86, at: [0.3205, -0.0205, 0.4923]}
      - {t: 106.24, at: [0.4448, -0.2705, 0.4983]}
      - {t: 110.50, at: [0.4496, 0.2201, 0.4526]}
      - {t: 113.00, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 119.10, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 121.60, at: [0.4496, -0.2701, 0.4971]}
      - {t: 125.86, at: [0.4533, 0.2202, 0.4483]}
      - {t: 129.50, at: [0.5331, -0.0783, 0.3620]}
      - {t: 131.67, at: [0.3262, -0.0081, 0.4879]}
      - {t: 134.17, at: [0.4400, -0.0200, 0.4700], stop: true}
      - {t: 143.00, at: [0.4400, -0.0200, 0.4700], stop: true}
controller:
  psi: {kind: tanh_cubic, gain: 5}
  p_v: 0.3
  q_v: 0.1
  mu_v: 2.0
simulation:
  dt: 0.001
scenarios:
  nominal: {}
  payload: {payload_mass: 1.0}
  disturbance: {disturbance: random, bound: 3.0, seed: 0}
