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
extends: paper-cluttered.yaml
name: paper-winner
seed: 1
channel:
  model: winner2_a1
  los_mode: geometry
  consistency: spatial
  drop_spacing_m: 1.0
  plan_map: local_mean
  local_mean_radius_m: 0.3
