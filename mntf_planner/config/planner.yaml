/**/planner:
  ros__parameters:
    robot_radius: 0.30      # [m] B1 footprint disc
    nominal_speed: 1.0      # [m/s]
    timeout: 5.0            # [s]
    smooth: true
    frame_id: map
    worker_threads: 1
    bundle: ""              # map bundle directory; empty: follow the live map, rooms and trainer
    mode: mntf              # mntf | fmm
    require_graph: false
    grid_coarse_cells: 2000000   # [cells] larger reach boxes: grid answers on 2 x 2 blocks first; 0: never
    cache_resolution: 0.10  # [m]
    cache_dtype: float16    # float16 | float32
    cache_budget: 256.0     # [MB] 0: every cache built at load and kept
    rollout_step: 0.20      # [m]
    rebuild_period: 2.0     # [s]
    max_busy: 0.5           # [1] share of wall time spent rebuilding
    device: cpu
    weights_dir: ""         # weights fetched from the trainer's get_weights; empty: a temporary directory
    weights_timeout: 10.0   # [s] one get_weights answer
    save_root: ""           # save_map only inside this directory; empty: anywhere
    robot_base_frame: base_link   # ComputePathToPose with use_start false starts at its tf pose
    transform_tolerance: 1.0      # [s]
    planner_ids: ["mntf", "GridBased"]  # ComputePathToPose planner_id values served
    autostart: true               # false: a lifecycle manager drives configure/activate
