# The room and channel of configs/paper-winner.yaml (WINNER II A1) with this study's csi and
# montecarlo sections (config.yaml): the later base wins, and the default room both files build
# on is merged once, first.
extends: [../../configs/paper-winner.yaml, config.yaml]
name: paper-winner
