# The mntf stack: every node the launcher (`mntf launch`) and the robot's ros2 launch file
# (launch/mntf.launch.py) can start. Node name = executable name; each node loads
# share/<package>/config/<name>.yaml. Remap targets starting with '/' are relative to the
# launch namespace (`mntf launch --ns ROBOT` turns /map into /ROBOT/map).
# Parameter templates take the launcher's arguments: {world}, {bundle}, {out}, {use_sim_time}.
nodes:
  simulator:
    package: mntf_sim
    params: {world: "{world}", use_sim_time: "{use_sim_time}"}
  recorder:
    package: mntf_sim
    params: {use_sim_time: "{use_sim_time}"}
  player:
    package: mntf_sim
  map_publisher:
    package: mntf_mapping
    params: {yaml_filename: "{world}", use_sim_time: "{use_sim_time}"}
    requires: [world]
  occupancy_mapper:
    package: mntf_mapping
    params: {use_sim_time: "{use_sim_time}"}
  room_segmenter:
    package: mntf_mapping
    namespace: mntf
    remaps: {map: /map}
    params: {use_sim_time: "{use_sim_time}"}
  trainer:
    package: mntf_fields
    namespace: mntf
    remaps: {map: /map}
    params: {use_sim_time: "{use_sim_time}", model_dir: "{out}"}
  planner:
    package: mntf_planner
    namespace: mntf
    remaps: {map: /map}
    params: {use_sim_time: "{use_sim_time}", bundle: "{bundle}"}
  explorer:
    package: mntf_explorer
    namespace: mntf
    remaps: {map: /map, odom: /odom, cmd_vel: /cmd_vel}
    params: {use_sim_time: "{use_sim_time}"}
presets:
  # Build the map and the rooms from a robot (or the simulator, or a bag).
  mapping: [occupancy_mapper, room_segmenter]
  # A known floor plan served by the planner (no exploration).
  known_map: [map_publisher, planner]
  # The whole online loop of the paper in a simulated building: explore, map, learn, plan.
  explore: [simulator, recorder, occupancy_mapper, room_segmenter, trainer, planner, explorer]
