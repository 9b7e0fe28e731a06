# Fig. 4 of the paper: an empty 10 m x 10 m room with the BS at (5, 0); paths from every point
# of the start circle S, rho at S against the functional Upsilon of each path.
extends: ../../configs/paper-cluttered.yaml
name: fig4-empty-room
workspace:
  obstacles: []
agent:
  start_m: [1.5, 8.0]
  goal_m: [8.5, 8.0]
