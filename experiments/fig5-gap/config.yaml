# The Fig. 5 room (experiments/fig5-montecarlo) with 1000 pairs: the study that explains the gap
# between this tool's DCZ shares and the paper's (see README.md). Every obstacle casts an NLOS
# shadow; each further obstacle on the ray adds its loss_db (channel.wall_rule: a1).
extends: ../../configs/paper-cluttered.yaml
name: fig5-gap
montecarlo:
  trajectories: 1000
