# A tiny scenario (4 m x 3 m at 0.1 m) for quick checks: `make smoke`.
name: smoke
seed: 7
workspace:
  size_m: [4.0, 3.0]
  resolution_m: 0.1
  obstacles:
    - {shape: rectangle, min_m: [1.6, 0.8], max_m: [2.0, 2.2], loss_db: 12}
base_station:
  position_m: [2.0, 0.0]
agent:
  start_m: [0.5, 2.5]
  goal_m: [3.5, 2.5]
montecarlo:
  trajectories: 20
  workers: 1
  min_separation_m: 0.5
