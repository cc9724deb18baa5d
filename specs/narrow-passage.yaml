# A new user's task: a point mass with v <= 1 m/s, a <= 0.5 m/s^2 per axis, through a 0.7 m
# gap between boxes. Only the limits, x0 and the tube's rates of the issue's example (L_c 0.7,
# L_r 0.2; the derived defaults would be close) are stated: grid, network, the controller's
# funnel, training and its warm start (the planner's path) are the defaults.
description: Narrow passage between four boxes to either of two goals
spec: narrow-passage.stl
system:
  model: double_integrator
  velocity_limit: 1.0
  acceleration_limit: 0.5
  disturbance_bound: 0.05
  initial_state: [0, 0]
tube:
  L_c: 0.7
  L_r: 0.2
scenarios:
  nominal: {disturbance: none}
  disturbed: {disturbance: random, bound: 0.05, seed: 1}
