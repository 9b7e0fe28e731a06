# Figs. 6-7 of the paper: the cluttered room of Fig. 3 with the start inside the dead zone
# cast by the central block (SNR about -2.9 dB at (5, 9) under A1's wall rule: the NLOS fit
# alone, 9 m from the BS; (5, 7) is at +1.1 dB, outside the dead zone) and the goal in line of
# sight.
extends: ../../configs/paper-cluttered.yaml
name: fig6-dcz-start
agent:
  start_m: [5.0, 9.0]
  goal_m: [8.5, 2.0]
