# Benchmark stlcg-2 (paper Sec. 6, geometry of STLPlanning): start (-1, -1), workspace
# [-1.5, 1.5]^2, input limit 0.75 per axis.
description: Benchmark stlcg-2, paper Sec. 6
spec: stlcg-2.stl
system:
  model: double_integrator
  velocity_limit: 0.9
  acceleration_limit: 0.75
  disturbance_bound: 0.1
  initial_state: [-1, -1]
  initial_velocity: [0, 0]
tube:
  L_c: 0.5
  L_r: 0.1
  r_min: 0.05
  float_tolerance: 1.0e-3       # covers the proven float32 error bound of the exported model (pinstt export prints it)
  grid_spacing: 0.05
controller:                     # funnel p_v = q_v: the default, 3 steps of the largest
  psi: {kind: tanh_cubic, gain: 5}   # one-step velocity change (docs/tracking-proof.md)
  law: feedforward
scenarios:
  nominal: {disturbance: none}
  disturbed: {disturbance: random, bound: 0.1, seed: 1}
