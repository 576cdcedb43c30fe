# Evaluation-only state of the simulator.
std_msgs/Header header              # frame_id "map"
geometry_msgs/Pose ground_truth     # [m, rad] true base_link pose in frame map
uint64 collision_count              # commands refused because they would have hit a wall
float64 real_time_factor            # [1] simulated seconds per wall-clock second (measured)
uint64 sweeps                       # LiDAR sweeps published so far
