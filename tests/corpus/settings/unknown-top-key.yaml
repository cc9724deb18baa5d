# expect: is not a setting; did you mean
spec: ../../../specs/quadrotor.stl
system:
  model: double_integrator
  velocity_limit: 2.0
  acceleration_limit: 4.0
  disturbance_bound: 0.5
  initial_state: [1, 1, 1]
  initial_velocity: [0, 0, 0]
tube:
  L_c: 1.0
  L_r: 0.5
  r_min: 0.1
  grid_spacing: 0.05
  width: 32
  depth: 2
training:
  learning_rate: 0.04
controller:
  psi: {kind: tanh_cubic, gain: 5}
  p_v: 0.28
  q_v: 0.05
  mu_v: 2.0
  a_r_bar: 2.5
scenarios:
  nominal: {disturbance: none}
  random: {disturbance: random, bound: 0.3, seed: 1}
tubes: {}
