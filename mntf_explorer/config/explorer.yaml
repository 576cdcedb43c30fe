/**/explorer:
  ros__parameters:
    robot_radius: 0.30          # [m]
    plan_margin: 0.10           # [m]
    monitor_horizon: 0.8        # [s]
    path_corridor: 0.10         # [m] near the followed path the monitor needs only the radius
    monitor_margin: 0.05        # [m] one map cell: a door jamb's end cell is often not mapped yet
    escape_reach: 0.3           # [m] start or goal too close for a margin: move to the nearest point this near where it fits
    finish_patience: 15.0       # [s] no reachable frontier this long ends exploration
    stall_time: 900.0           # [s] less than stall_gain newly mapped in this long ends exploration (0: never)
    stall_gain: 10.0            # [m^2] free area
    stuck_time: 6.0             # [s]
    frame_id: map
    dbscan_eps: 0.3             # [m]
    dbscan_min_samples: 6
    min_cluster_cells: 15       # [cells] 0.75 m of frontier (explore_lite's min_frontier_size: 0.5 m); smaller ones last
    small_cluster_cells: 5      # [cells] smallest frontier visited before exploration ends (0: none below min_cluster_cells)
    view_search: 1.5            # [m]
    approach_views: true        # no view within view_search anywhere: the reachable cell nearest each frontier
    min_unknown_width: 0.4      # [m] thinner unknown space (wall insides, wall holes) is no frontier
    match_distance: 1.0         # [m]
    max_path_points: 3000       # step budget: longer plans count as unreachable
    max_attempts: 3
    max_visits: 2               # a view whose frontier stays after this many visits is given up
    arrival_dwell: 2.0          # [s] at a view, the map's time to show it before a visit counts
    retry_period: 10.0          # [s]
    given_up_overlap: 0.5       # a new view mostly on a given-up view's frontier cells is given up too
    candidates: 6
    lookahead: 0.4              # [m]
    corner_lookahead: 0.15      # [m] where the commanded arc passes within the monitor's margin
    tight_speed: 0.25           # [m/s] forward speed at most there
    max_vx: 0.7                 # [m/s]
    max_wz: 1.2                 # [rad/s]
    goal_tolerance: 0.3         # [m]
    turn_in_place: 0.5          # [rad]
    control_rate: 10.0          # [Hz]
    decide_period: 0.5          # [s]
    plan_timeout: 5.0           # [s]
    reference_free_area: 0.0    # [m^2] 0: unknown
    autostart: true
    rank_views: time        # time: least predicted travel time (the paper's); length: shortest path
    neural_only: true       # views from the networks alone; a rollout that does not arrive: backtrack
