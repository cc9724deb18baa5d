# door.yaml with too weak an input limit: `pinstt design` refuses it before any training.
spec: door.stl               # the formula of door.yaml (a settings file reads <its name>.stl by default)
system:
  model: double_integrator
  velocity_limit: 1.0
  acceleration_limit: 0.03   # m/s^2: cannot absorb the disturbance below
  disturbance_bound: 0.02
  initial_state: [0.5, 0.5]
