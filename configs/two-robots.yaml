# Two robots served together by the 4-antenna BS of the default room (configs/paper-cluttered.yaml):
# one crosses the top of the room, one climbs the right half. Multi-user ZF and MRT along the joint
# trajectories; the coupled planner re-plans each robot on its own ZF SINR given the other's plan.
extends: paper-cluttered.yaml
name: two-robots
radio:
  power_allocation: equal
agent: null                      # replaced by the list of robots below
agents:
  - {name: top, start_m: [1.0, 9.0], goal_m: [9.0, 9.0]}
  - {name: right, start_m: [8.5, 1.0], goal_m: [5.0, 8.0]}
team:
  max_iterations: 4
montecarlo:
  trajectories: 1000
