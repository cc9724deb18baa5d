# Omnidirectional robot surveillance (paper Sec. 5.1): v 0.15 m/s, a 0.5 m/s^2, L_c 0.08, L_r 0.01.
description: Omnibot surveillance, paper Sec. 5.1
spec: omnibot.stl
system:
  model: double_integrator
  velocity_limit: 0.15
  acceleration_limit: 0.5
  disturbance_bound: 0.1
  initial_state: [0.5, 0.5]
  initial_velocity: [0, 0]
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
  max_epochs: 20000
  patience: 2000
  learning_rate: 0.005
controller:
  psi: {kind: tanh_cubic, gain: 5}
  p_v: 0.04
  q_v: 0.005
  mu_v: 0.5
  a_r_bar: 0.2
scenarios:
  nominal: {disturbance: none}
  random: {disturbance: random, bound: 0.05, seed: 1}
