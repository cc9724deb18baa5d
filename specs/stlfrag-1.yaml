# Benchmark stlfrag-1 (paper Sec. 6, geometry of STLPlanning): start (-1, -1), workspace
# [-1.5, 1.5]^2, input limit 0.75 per axis.
description: Benchmark stlfrag-1, paper Sec. 6
spec: stlfrag-1.stl
system:
  model: double_integrator
  velocity_limit: 0.9
  acceleration_limit: 0.75
  disturbance_bound: 0.1
  initial_state: [-1, -1]
tube:
  L_c: 0.5
  L_r: 0.1
scenarios:
  nominal: {disturbance: none}
  disturbed: {disturbance: random, bound: 0.1, seed: 1}
