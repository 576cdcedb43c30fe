/**/occupancy_mapper:
  ros__parameters:
    resolution: 0.05        # [m]
    z_min: 0.10             # [m] above the floor
    z_max: 1.80             # [m]
    p_hit: 0.7
    p_miss: 0.4
    p_min: 0.12
    p_max: 0.97
    max_free_range: 15.0    # [m]
    min_range: 0.3          # [m]
    lidar_frame: hesai_lidar
    map_frame: map
    odom_frame: odom
    base_frame: base_link
    publish_map_to_odom: true
    deskew: true
    autostart: true
    publish_period: 0.5     # [s]
    max_odom_gap: 0.5       # [s]
    max_odom_speed: 5.0     # [m/s]
    max_odom_jump: 0.5      # [m] beyond max_odom_speed x dt, whatever the stamps
    max_range: 120.0        # [m] PandarXT-16
    max_map_size: 2000.0    # [m] largest side of the map
    diagnostics_period: 1.0 # [s]
