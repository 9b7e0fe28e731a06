# The default room (configs/paper-cluttered.yaml) with partial channel knowledge: the planner
# knows a few noisy SNR measurements instead of the map (issue 13). The study also runs the
# room of configs/paper-winner.yaml (WINNER II A1) with the same csi section.
name: partial-csi
seed: 2016
workspace:
  size_m: [10.0, 10.0]
  resolution_m: 0.05
  obstacles:
    - {shape: rectangle, min_m: [1.0, 2.0], max_m: [4.0, 2.6], loss_db: 12}
    - {shape: rectangle, min_m: [4.4, 4.6], max_m: [5.6, 5.4], loss_db: 12}
    - {shape: rectangle, min_m: [1.5, 5.6], max_m: [3.0, 6.2], loss_db: 12}
    - {shape: rectangle, min_m: [2.2, 7.6], max_m: [2.6, 10.0], loss_db: 12}
    - {shape: circle, center_m: [7.0, 7.0], radius_m: 0.5, loss_db: 5}
    - {shape: polygon, vertices_m: [[6, 4], [8, 4], [7, 5.5]], loss_db: 12}
base_station:
  position_m: [5.0, 0.0]
  antennas: 4
  spacing_wavelengths: 0.5
radio:
  frequency_hz: 2.5e9
  tx_power_dbm: 0
  noise_power_dbm: -70
channel:
  model: log_distance
planner:
  dcz_threshold_db: 0.0
  start_radius_m: 0.1
  start_directions: 72
  sample_spacing_m: 0.05
agent:
  start_m: [1.0, 9.0]
  goal_m: [9.0, 9.0]
montecarlo:
  trajectories: 1000
  workers: 2
  min_separation_m: 1.0
csi:                       # the study replaces measurements (10 .. 1000) and methods per run
  measurements: 100
  layout: random
  noise_db: 2.0            # measurement noise std [dB]
  caution: 1.0             # aware_cautious plans on mean - 1 std
  measure_every_m: 0.25    # aware_online measures every 25 cm of its path
  replan_every_m: 2.0      # and re-predicts and re-plans every 2 m
