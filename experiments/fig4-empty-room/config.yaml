# Fig. 4 of the paper: an empty 10 m x 10 m room with the BS at (5, 0); paths from every point
# of the start circle S, rho at S against the functional Upsilon of each path.
name: fig4-empty-room
seed: 2016
workspace:
  size_m: [10.0, 10.0]
  resolution_m: 0.05
  obstacles: []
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
  start_m: [1.5, 8.0]
  goal_m: [8.5, 8.0]
