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
  initial_velocity: [0, 0, 0]
tube:
  L_c: 1.0
  L_r: 0.5
  r_min: 0.1
  float_tolerance: 1.0e-3       # covers the proven float32 error bound of the exported model (pinstt export prints it)
  grid_spacing: 0.05
  width: 32
  depth: 2
training:
  learning_rate: 0.04           # tuned: median 1.1 s over 6 seeds, none failing (defaults 0.03 / 0.25)
  soft_temperature: 0.2
controller:                     # funnel p_v = q_v: the default, 3 steps of the largest
  psi: {kind: tanh_cubic, gain: 5}   # one-step velocity change (docs/tracking-proof.md)
  law: feedforward
scenarios:
  nominal: {disturbance: none}
  random: {disturbance: random, bound: 0.3, seed: 1}
  worst_case: {disturbance: worst_case, bound: 0.5}
  payload: {disturbance: none, mass_ratio: 1.2}   # 20 % unmodelled mass, inside system.mass_ratio
