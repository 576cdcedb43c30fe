<?xml version="1.0" encoding="UTF-8"?>
<policy version="0.2.0">
  <enclaves>
    <enclave path="/simulator">
      <profiles>
        <profile ns="/" node="simulator">
          <topics publish="ALLOW">
            <topic>lidar_points</topic>
            <topic>odom</topic>
            <topic>/tf</topic>
            <topic>/tf_static</topic>
            <topic>sim/ground_truth</topic>
            <topic>sim/status</topic>
            <topic>/clock</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>cmd_vel</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/occupancy_mapper">
      <profiles>
        <profile ns="/" node="occupancy_mapper">
          <topics publish="ALLOW">
            <topic>map</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>lidar_points</topic>
            <topic>odom</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/map_publisher">
      <profiles>
        <profile ns="/" node="map_publisher">
          <topics publish="ALLOW">
            <topic>map</topic>
          </topics>
          <services reply="ALLOW">
            <service>load_map</service>
          </services>
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/mntf/room_segmenter">
      <profiles>
        <profile ns="/mntf" node="room_segmenter">
          <topics publish="ALLOW">
            <topic>rooms</topic>
            <topic>nav_graph</topic>
            <topic>room_labels</topic>
            <topic>room_markers</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/map</topic>
            <topic>edge_weights</topic>
            <topic>exploration_status</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/mntf/trainer">
      <profiles>
        <profile ns="/mntf" node="trainer">
          <topics publish="ALLOW">
            <topic>subnetwork_status</topic>
            <topic>edge_weights</topic>
            <topic>subnetwork_markers</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/map</topic>
            <topic>rooms</topic>
            <topic>room_labels</topic>
            <topic>nav_graph</topic>
          </topics>
          <services reply="ALLOW">
            <service>get_weights</service>
          </services>
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/mntf/planner">
      <profiles>
        <profile ns="/mntf" node="planner">
          <topics publish="ALLOW">
            <topic>plan</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/map</topic>
            <topic>room_labels</topic>
            <topic>rooms</topic>
            <topic>nav_graph</topic>
            <topic>subnetwork_status</topic>
          </topics>
          <services reply="ALLOW">
            <service>plan_path</service>
            <service>get_plan</service>
            <service>save_map</service>
            <service>load_map</service>
          </services>
          <services request="ALLOW">
            <service>get_weights</service>
          </services>
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/mntf/explorer">
      <profiles>
        <profile ns="/mntf" node="explorer">
          <topics publish="ALLOW">
            <topic>/cmd_vel</topic>
            <topic>exploration_status</topic>
            <topic>exploration_markers</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/map</topic>
            <topic>/odom</topic>
            <topic>rooms</topic>
          </topics>
          <services reply="ALLOW">
            <service>pause</service>
            <service>resume</service>
          </services>
          <services request="ALLOW">
            <service>plan_path</service>
          </services>
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/mntf/mntf_cli">
      <profiles>
        <profile ns="/mntf" node="mntf_cli">
          <topics subscribe="ALLOW">
            <topic>exploration_status</topic>
            <topic>subnetwork_status</topic>
          </topics>
          <services request="ALLOW">
            <service>plan_path</service>
            <service>get_plan</service>
            <service>save_map</service>
            <service>load_map</service>
          </services>
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
