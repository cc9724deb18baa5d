# The tutorial's first task (docs/tutorial.md): only what the robot is; everything else derived.
system:
  model: double_integrator
  velocity_limit: 1.0        # m/s per axis
  acceleration_limit: 0.5    # m/s^2 per axis
  disturbance_bound: 0.02    # m/s^2: what the tracking proof covers
  initial_state: [0.5, 0.5]
