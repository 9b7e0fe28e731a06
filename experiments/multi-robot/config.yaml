# The default room (configs/paper-cluttered.yaml) at 0.1 m with four robots; the study keeps the
# first K = 2, 3, 4 of them (their start and goal are redrawn for every Monte-Carlo draw).
extends: ../../configs/paper-cluttered.yaml
name: multi-robot
workspace:
  resolution_m: 0.1
radio:
  power_allocation: equal
agent: null                      # replaced by the list of robots below
agents:
  - {start_m: [1.0, 9.0], goal_m: [9.0, 9.0]}
  - {start_m: [8.5, 1.0], goal_m: [5.0, 8.0]}
  - {start_m: [1.0, 4.0], goal_m: [9.0, 3.0]}
  - {start_m: [6.0, 9.5], goal_m: [3.5, 4.0]}
team:
  max_iterations: 3
montecarlo:
  trajectories: 1000
