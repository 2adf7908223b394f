rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    mars_lander.case: near-tip
    mars_lander.config: ''
    mars_lander.overrides: '{"sim.output_dt": 0.01}'
    mars_lander.spec: '{"alpha_s_deg": 20.0, "beta_s_deg": 0.0, "beta_v_deg": 0.0,
      "case": "near-tip", "config": "", "extensions": "", "name": "near-tip", "omega_x_dps":
      0.0, "omega_y_dps": 0.0, "omega_z_dps": 0.0, "overrides": "{\"sim.output_dt\":
      0.01}", "site_x": 0.0, "site_y": 0.0, "t_end": 3.0, "terrain": "plane", "theta_x_deg":
      0.0, "theta_y_deg": 0.0, "theta_z_deg": 0.0, "thrusters": "on", "v_h": 0.6,
      "v_x": 2.5}'
    mars_lander.thrusters_on: 'True'
  duration:
    nanoseconds: 3000000000
  files:
  - duration:
      nanoseconds: 3000000000
    message_count: 1507
    path: near-tip.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 1507
  relative_file_paths:
  - near-tip.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 300
    topic_metadata:
      name: /clock
      offered_qos_profiles: []
      serialization_format: cdr
      type: rosgraph_msgs/msg/Clock
      type_description_hash: 
        RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
  - message_count: 300
    topic_metadata:
      name: /lander/imu
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Imu
      type_description_hash: 
        RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
  - message_count: 301
    topic_metadata:
      name: /lander/state
      offered_qos_profiles: []
      serialization_format: cdr
      type: mars_lander_msgs/msg/LanderState
      type_description_hash: 
        RIHS01_439ae7082d885b76cceb6fea4c735ae2d24a3dcab293bea9f808c8db1f43e416
  - message_count: 4
    topic_metadata:
      name: /lander/phase
      offered_qos_profiles: []
      serialization_format: cdr
      type: mars_lander_msgs/msg/PhaseEvent
      type_description_hash: 
        RIHS01_b7b0572f1844f07bb86f82dc087b30058dc3acec4756d365ad78ada0a7cd0fd7
  - message_count: 300
    topic_metadata:
      name: /lander/pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 1
    topic_metadata:
      name: /lander/observations
      offered_qos_profiles: []
      serialization_format: cdr
      type: mars_lander_msgs/msg/StabilityObservations
      type_description_hash: 
        RIHS01_4251fcae10054e224ab91a6199868c233a5aaa8e8b44e0e9f1d977975ec92667
  - message_count: 300
    topic_metadata:
      name: /gnc/thrust_cmd
      offered_qos_profiles: []
      serialization_format: cdr
      type: mars_lander_msgs/msg/ThrusterCommand
      type_description_hash: 
        RIHS01_7693408d8da92ff5d7021d9e3560c7715583109c9647fafa44766950c418d648
  - message_count: 1
    topic_metadata:
      name: /terrain/description
      offered_qos_profiles: []
      serialization_format: cdr
      type: mars_lander_msgs/msg/TerrainDescription
      type_description_hash: 
        RIHS01_ce3da8c4c9f99e2ae2fda7a6f90091e294e43462f60e8ecd2ee358248f34795e
  version: 9
