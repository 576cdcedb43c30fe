planner:
  ros__parameters:
    robot_radius: 0.30      # [m] B1 footprint disc
    nominal_speed: 1.0      # [m/s]
    timeout: 5.0            # [s]
    smooth: true
    frame_id: map
    worker_threads: 4
