# Progress of the frontier explorer (paper Sec. IV.C).
uint8 STATE_IDLE = 0
uint8 STATE_EXPLORING = 1
uint8 STATE_BACKTRACKING = 2        # driving to the pose from which the current view was seen
uint8 STATE_PAUSED = 3
uint8 STATE_FINISHED = 4            # no frontier left, or all frontiers are DBSCAN noise
uint8 STATE_FAILED = 5

std_msgs/Header header              # frame_id "map"
uint8 state                         # one of STATE_*
uint32 frontier_cell_count          # frontier cells (free next to unknown)
geometry_msgs/Point[] frontier_centres  # [m] DBSCAN cluster centres, frame map
geometry_msgs/PoseStamped current_goal  # next best view (or backtracking point), frame map
bool has_goal                       # false when current_goal is unset
bool backtracking                   # true while driving to a backtracking point
float64 coverage                    # [1] explored free area / estimated reachable free area (0..1)
float64 explored_area               # [m^2] free area mapped so far
float64 distance_travelled          # [m] odometry path length since start
uint32 rooms_found
uint32 rooms_confirmed
float64 elapsed                     # [s] since exploration started (sim time when use_sim_time)
string message                      # human-readable detail
uint32 view_choices                 # next-view choices among two or more reachable views
uint32 view_choices_time_not_length # of them: the least predicted travel time chose another view than the shortest path
uint32 neural_only_plans            # neural-only plan answers with a path (views)
uint32 neural_failures              # neural-only answers NO_NEURAL_PATH: a rollout did not arrive
uint32 backtracks                   # drives back to where an unreachable view was first observed
uint32 views_given_up               # views abandoned after max_attempts
uint32 views_to_grid                # views the networks gave up after max_attempts (then planned with the grid)
