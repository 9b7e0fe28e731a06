# The default room (configs/paper-cluttered.yaml) ray-traced in 3-D: a 3 m high concrete room,
# the BS array 2 m above the floor, the robot's antenna at 0.5 m. Walls and the interior blocks
# reach the ceiling; the block at (1.5..3, 5.6..6.2) is a 1 m high chipboard cabinet the BS
# sees over, the pillar is wood, the triangle brick. `loss_db` is what the 2-D models
# (log_distance, winner2_a1: the study's other planning maps) take for each obstacle;
# `material` and `height_m` are what the ray tracer takes.
name: sionna-rt
seed: 2016
workspace:
  size_m: [10.0, 10.0]
  resolution_m: 0.05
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
  model: sionna_rt
  rays: 10000000
  max_depth: 3
  diffraction: true
  bs_height_m: 2.0
  rx_height_m: 0.5
planner:
  dcz_threshold_db: 0.0
  start_radius_m: 0.1
  start_directions: 72
  sample_spacing_m: 0.05
agent:
  start_m: [1.0, 9.0]
  goal_m: [9.0, 9.0]
montecarlo:
  trajectories: 300
  workers: 2
  min_separation_m: 1.0
