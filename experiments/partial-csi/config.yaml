# The default room (configs/paper-cluttered.yaml) with partial channel knowledge: the planner
# knows a few noisy SNR measurements instead of the map (issue 13). The study also runs the
# room of configs/paper-winner.yaml (WINNER II A1) with the same csi section.
extends: ../../configs/paper-cluttered.yaml
name: partial-csi
montecarlo:
  trajectories: 1000
csi:                       # the study replaces measurements (10 .. 1000) and methods per run
  measurements: 100
  layout: random
  noise_db: 2.0            # measurement noise std [dB]
  caution: 1.0             # aware_cautious plans on mean - 1 std
  measure_every_m: 0.25    # aware_online measures every 25 cm of its path
  replan_every_m: 2.0      # and re-predicts and re-plans every 2 m
