# Quadrotor reach-avoid (paper Sec. 5.2): limits v 2 m/s, a 4 m/s^2 per axis, L_c 1, L_r 0.5,
# funnel (0.4 - 0.002) e^{-2t} + 0.002 and a declared abar_r = 2.5 in the paper; here the
# feedforward law with a constant funnel, whose |dv_r/dt| bound the verifier proves.
description: Quadrotor reach-avoid, paper Sec. 5.2
spec: quadrotor.stl
system:
  model: double_integrator
  velocity_limit: 2.0
  acceleration_limit: 4.0
  disturbance_bound: 0.5        # the model class the tracking proof covers: |w_i| <= 0.5 m/s^2
  mass_ratio: [1.0, 1.2]        # and a true mass up to 20 % above the nominal (payload scenario)
  initial_state: [1, 1, 1]
tube:
  L_c: 1.0
  L_r: 0.5
  r_min: 0.1
scenarios:
  nominal: {disturbance: none}
  random: {disturbance: random, bound: 0.3, seed: 1}
  worst_case: {disturbance: worst_case, bound: 0.5}
  payload: {disturbance: none, mass_ratio: 1.2}   # 20 % unmodelled mass, inside system.mass_ratio
