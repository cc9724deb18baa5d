# Only the limits and x0; everything else derived (docs/case-settings.md).
system:
  model: double_integrator
  velocity_limit: 1.0
  acceleration_limit: 0.5
  disturbance_bound: 0.02
  initial_state: [0.0, 1.0]
