# The room of configs/paper-cluttered.yaml with the paper's channel: WINNER II A1 at 2.5 GHz
# (hpfcan/radio/models/winner/), 4-antenna BS at (5, 0), spatially consistent small-scale fading.
# The planner plans on the local-mean SNR (0.3 m disc), and the SNR along every path is the
# instantaneous one, evaluated exactly from h at each sample; so 0.05 m cells suffice. For
# the paper's literal choice, planning on the instantaneous SNR, set plan_map: instantaneous
# and resolution_m: 0.025 (lambda/4.8; coarser grids alias the fading and warn).
#
# Seed: the K-factor field of WINNER II A1 is correlated over 6 m, so a 10 m room sees
# essentially one K draw. Seed 2016 (paper-cluttered's) draws a room-mean K of 22 dB, a
# 3.7-sigma event of that field that leaves the LOS cells nearly fading-free; seed 1, the
# first seed whose room-mean K lies within 3 dB of the table's 7 dB median (4.2 dB), is used.
name: paper-winner
seed: 1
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
  model: winner2_a1
  los_mode: geometry
  consistency: spatial
  drop_spacing_m: 1.0
  plan_map: local_mean
  local_mean_radius_m: 0.3
planner:
  dcz_threshold_db: 0.0
  start_radius_m: 0.1
  start_directions: 72
  sample_spacing_m: 0.05
agent:
  start_m: [1.0, 9.0]
  goal_m: [9.0, 9.0]
montecarlo:
  trajectories: 4000
  workers: 2
  min_separation_m: 1.0
