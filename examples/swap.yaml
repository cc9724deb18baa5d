# The tutorial's two-agent task (docs/tutorial.md, section 7).
system:
  model: multi_agent
  velocity_limit: 1.0
  acceleration_limit: 0.5
  disturbance_bound: 0.02
  initial_state: [0.6, 1.0, 5.4, -1.0]   # a1 (x, y), then a2 (x, y)
