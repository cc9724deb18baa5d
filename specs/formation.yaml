# Four-agent formation (paper Sec. 7): omnidirectional robots, v 0.5 m/s, a 1.0 m/s^2 per axis,
# L_c 0.4, L_r 0.05. The tube is one ball per agent, B(c_i(t), r(t)), sharing the radius.
#
# L_c bounds each agent's own centre speed (proven per agent by the verifier). (Earlier
# versions bounded the joint 8-D centre speed, 0.2 m/s per agent; the shipped tube was trained
# to that and still certifies.) grid_spacing 0.1 keeps the verifier's inflation (L_c + L_r) D / 2 =
# 0.0225 m small: a bearing tolerance of 0.1 rad at 1.2 m (the diamond at scale 0.6) allows
# an offset ball of only 0.12 m, i.e. ~0.06 m per agent.
description: Four-agent formation-preserving navigation, paper Sec. 7
spec: formation.stl
system:
  model: multi_agent
  velocity_limit: 0.5
  acceleration_limit: 1.0
  disturbance_bound: 0.1
  initial_state: [1.41421356, 0, 0, 1.41421356, -1.41421356, 0, 0, -1.41421356]
tube:
  L_c: 0.4
  L_r: 0.05
  r_min: 0.02
  grid_spacing: 0.1
  rate_margin: 0.05
  width: 64
  depth: 3
  delta: 0.005
  start_margin: 0.002
training:
  max_epochs: 6000
  patience: 1000
  learning_rate: 0.0003
  # The diamond shrinks to 0.6 to pass between the obstacles at (5, 2) and (2, 5), goes east
  # of the one at (8, 8) (the formation cannot straddle it) and grows back to 1 at the goal.
  warm_start:
    epochs: 5000
    learning_rate: 0.01
    timescale: 2
    radius: 0.025
    waypoints:
      - {t: 0.0, formation: {centre: [0, 0], scale: 1.0}}
      - {t: 23.1, formation: {centre: [2.3, 2.3], scale: 0.7}}
      - {t: 32.7, formation: {centre: [3.5, 3.5], scale: 0.6}}
      - {t: 41.3, formation: {centre: [4.8, 4.3], scale: 0.6}}
      - {t: 64.1, formation: {centre: [8.71, 5.36], scale: 0.6}}
      - {t: 69.4, formation: {centre: [9.46, 5.91], scale: 0.6}}
      - {t: 74.4, formation: {centre: [10.09, 6.54], scale: 0.6}}
      - {t: 79.6, formation: {centre: [10.64, 7.29], scale: 0.6}}
      - {t: 85.0, formation: {centre: [10.76, 8.24], scale: 0.6}}
      - {t: 100.2, formation: {centre: [12.0, 10.6], scale: 0.85}}
      - {t: 118.5, formation: {centre: [13, 13], scale: 1.0}}
scenarios:
  nominal: {disturbance: none}
