# The default scenario (configs/paper-cluttered.yaml), as it is: a 10 m x 10 m cluttered room
# lit by a 4-antenna BS at (5, 0), in the spirit of Fig. 3 of Afzal & Masoud.
extends: ../../configs/paper-cluttered.yaml
