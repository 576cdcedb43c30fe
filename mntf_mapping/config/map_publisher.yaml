/**/map_publisher:
  ros__parameters:
    yaml_filename: ""       # map_server world YAML; the launcher fills it from --world
    frame_id: map
