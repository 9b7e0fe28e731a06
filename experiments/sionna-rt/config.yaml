# The default room (configs/paper-cluttered.yaml, its heights and materials) ray-traced in 3-D:
# the BS array 2 m above the floor, the robot's antenna at 0.5 m. `loss_db` is what the 2-D
# models (log_distance, winner2_a1: the study's other planning maps) take for each obstacle;
# `material` and `height_m` are what the ray tracer takes.
extends: ../../configs/paper-cluttered.yaml
name: sionna-rt
channel:
  model: sionna_rt
  rays: 10000000
  max_depth: 3
  diffraction: true
  bs_height_m: 2.0
  rx_height_m: 0.5
montecarlo:
  trajectories: 300
  workers: 2
