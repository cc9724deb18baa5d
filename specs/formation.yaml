# Four-agent formation (paper Sec. 7): omnidirectional robots, v 0.5 m/s, a 1.0 m/s^2 per axis,
# L_c 0.4, L_r 0.05. The tube is one ball per agent, B(c_i(t), r(t)), sharing the radius.
description: Four-agent formation-preserving navigation, paper Sec. 7
spec: formation.stl
system:
  model: multi_agent
  velocity_limit: 0.5
  acceleration_limit: 1.0
  disturbance_bound: 0.1
  initial_state: [1.41421356, 0, 0, 1.41421356, -1.41421356, 0, 0, -1.41421356]
  initial_velocity: [0, 0, 0, 0, 0, 0, 0, 0]
tube:
  L_c: 0.4
  L_r: 0.05
  r_min: 0.02
  grid_spacing: 0.5
  width: 64
  depth: 2
  delta: 0.005
  start_margin: 0.005
training:
  max_epochs: 6000
  patience: 1000
controller:
  psi: {kind: tanh_cubic, gain: 5}
  p_v: 0.02
  q_v: 0.005
  mu_v: 0.5
  a_r_bar: 0.5
scenarios:
  nominal: {disturbance: none}
