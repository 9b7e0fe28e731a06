# A 50 m x 50 m warehouse floor at 0.05 m (one million cells) from a robot map in the ROS
# map_server format (configs/maps/warehouse.yaml, made by tools/make_warehouse_map.py): an
# office in the lower-left corner, an unmapped loading zone (unknown cells, blocked), pillars
# and two blocks of ten storage racks with 2.4 m aisles. One 20 dBm access point in the open
# strip in front of the racks. The robot (0.3 m radius) crosses from an aisle of the left
# block to the same aisle of the right block.
name: warehouse
seed: 14
workspace:
  map: maps/warehouse.yaml
  map_loss_db: {0: 6, 60: 12}    # grey 0: racks with goods; grey 60: walls and pillars
base_station:
  position_m: [25.0, 1.0]
radio:
  tx_power_dbm: 20
robot:
  radius_m: 0.3
agent:
  start_m: [11.0, 42.2]
  goal_m: [39.0, 42.2]
montecarlo:
  trajectories: 1000
  workers: 2
  min_separation_m: 5.0
