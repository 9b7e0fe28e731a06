# An office floor (12 m x 8 m): a row of rooms behind a partition wall with doorways, the BS
# in the lower corridor near the left end. Crossing to the far room, the robot can stay behind
# walls (blind) or use the doorways and the corridor, where the link is strong (aware).
name: office-rooms
seed: 11
workspace:
  size_m: [12.0, 8.0]
  resolution_m: 0.05
  obstacles:
    # partition between corridor (y < 3) and rooms, doorways at x = 3..4 and 8..9
    - {shape: rectangle, min_m: [0.0, 3.0], max_m: [3.0, 3.15], loss_db: 12}
    - {shape: rectangle, min_m: [4.0, 3.0], max_m: [8.0, 3.15], loss_db: 12}
    - {shape: rectangle, min_m: [9.0, 3.0], max_m: [12.0, 3.15], loss_db: 12}
    # room dividers, doorways at y = 5.0..6.0
    - {shape: rectangle, min_m: [6.0, 3.15], max_m: [6.15, 5.0], loss_db: 12}
    - {shape: rectangle, min_m: [6.0, 6.0], max_m: [6.15, 8.0], loss_db: 12}
    - {shape: rectangle, min_m: [3.0, 5.5], max_m: [3.15, 8.0], loss_db: 12}
    # furniture: a filing cabinet, a round pillar and a desk
    - {shape: rectangle, min_m: [4.5, 6.8], max_m: [5.5, 7.4], loss_db: 8}
    - {shape: circle, center_m: [9.5, 5.8], radius_m: 0.4, loss_db: 5}
    - {shape: polygon, vertices_m: [[7.0, 1.0], [8.2, 1.0], [8.2, 1.6], [7.6, 2.0], [7.0, 1.6]], loss_db: 6}
base_station:
  position_m: [2.0, 0.0]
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
agent:
  start_m: [1.0, 7.0]
  goal_m: [11.0, 7.0]
montecarlo:
  trajectories: 4000
  workers: 2
  min_separation_m: 1.0
