# The default scenario: a 10 m x 10 m cluttered room lit by a 4-antenna BS at (5, 0), in the
# spirit of Fig. 3 of Afzal & Masoud. Every obstacle casts an NLOS shadow (the A1 NLOS fit holds
# the first wall; each further obstacle on the ray adds its loss_db, channel.wall_rule: a1):
# about 7 m or more from the BS a shadow is a dead zone, the light pillar's (5 dB) too.
# Link budget: see README, "Link budget".
name: paper-cluttered
seed: 2016
workspace:
  size_m: [10.0, 10.0]
  resolution_m: 0.05
  # 3 m high, concrete; `material` and `height_m` are read by the ray tracer only
  # (channel.model: sionna_rt): the block at (1.5..3, 5.6..6.2) is a 1 m high chipboard
  # cabinet, the pillar wood, the triangle brick; the other blocks reach the ceiling
  height_m: 3.0
  material: concrete
  obstacles:
    - {shape: rectangle, min_m: [1.0, 2.0], max_m: [4.0, 2.6], loss_db: 12, material: concrete}
    - {shape: rectangle, min_m: [4.4, 4.6], max_m: [5.6, 5.4], loss_db: 12, material: concrete}
    - {shape: rectangle, min_m: [1.5, 5.6], max_m: [3.0, 6.2], loss_db: 12, material: chipboard,
       height_m: 1.0}
    - {shape: rectangle, min_m: [2.2, 7.6], max_m: [2.6, 10.0], loss_db: 12, material: concrete}
    - {shape: circle, center_m: [7.0, 7.0], radius_m: 0.5, loss_db: 5, material: wood}
    - {shape: polygon, vertices_m: [[6, 4], [8, 4], [7, 5.5]], loss_db: 12, material: brick}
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
  trajectories: 4000
  workers: auto  # one per idle core, if the study repays its start-up
  min_separation_m: 1.0
