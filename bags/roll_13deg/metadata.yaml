rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    stewart/controller_params: package://stewart_model/config/platform.yaml
    stewart/controller_params_sha256: 
      1da65cfc3a195398bed9992e6a268e2d1287694f38770e503b62376b62ed73a2
    stewart/coupling_compensation: 'false'
    stewart/end_time_s: '18.0'
    stewart/engine: dds
    stewart/feedforward_model: enhanced
    stewart/machine: Intel(R) Xeon(R) Processor; numpy 2.4.6; numba 0.68.1
    stewart/neutral_height_m: '1.0'
    stewart/plant_params: package://stewart_model/config/platform.yaml
    stewart/plant_params_sha256: 
      1da65cfc3a195398bed9992e6a268e2d1287694f38770e503b62376b62ed73a2
    stewart/scenario: roll_13deg
    stewart/timing_mode: lockstep
  duration:
    nanoseconds: 18000000000
  files:
  - duration:
      nanoseconds: 18000000000
    message_count: 13145
    path: bag.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 13145
  relative_file_paths:
  - bag.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 176
    topic_metadata:
      name: /trajectory/status
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 64
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: system_default
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: stewart_interfaces/msg/TrajectoryStatus
      type_description_hash: 
        RIHS01_880c7f2814bb4b535c913bcfa2ceb4a3ec0c3116d48492d46190f258ff1dd65b
  - message_count: 181
    topic_metadata:
      name: /plant/status
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 64
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: system_default
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: stewart_interfaces/msg/PlantStatus
      type_description_hash: 
        RIHS01_881013fb201c8d2fe69573a5cf5bf7dd47762342dc193d117201a37613d21ac4
  - message_count: 181
    topic_metadata:
      name: /controller/status
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 64
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: system_default
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: stewart_interfaces/msg/ControllerStatus
      type_description_hash: 
        RIHS01_8a2d9db7bdba7ce8461dfd158fa82d5b3d5f195345236a27d7ccf11d69a4a926
  - message_count: 1801
    topic_metadata:
      name: /legs/state
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 256
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: system_default
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: stewart_interfaces/msg/LegState
      type_description_hash: 
        RIHS01_9e27527a5183e23e0476c87007d37264086684f6a716e65fb16351864689be94
  - message_count: 1801
    topic_metadata:
      name: /joint_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 256
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: system_default
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 1801
    topic_metadata:
      name: /platform/true_motion
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 256
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: system_default
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: stewart_interfaces/msg/PlatformMotion
      type_description_hash: 
        RIHS01_2c50fdcb5c16ada6e4801378a15c51b03f338dde086bfa1e168cfd5be2af2d3e
  - message_count: 1801
    topic_metadata:
      name: /platform/demand
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 256
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: system_default
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: stewart_interfaces/msg/PlatformMotion
      type_description_hash: 
        RIHS01_2c50fdcb5c16ada6e4801378a15c51b03f338dde086bfa1e168cfd5be2af2d3e
  - message_count: 1801
    topic_metadata:
      name: /legs/currents
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 256
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: system_default
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: stewart_interfaces/msg/ActuatorCurrents
      type_description_hash: 
        RIHS01_e6f07b4e1821e268512454265bc3f44efc8f7b4b3f86f9a5afa86add44a4404c
  - message_count: 1801
    topic_metadata:
      name: /controller/pose_estimate
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 256
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: system_default
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: stewart_interfaces/msg/PoseEstimate
      type_description_hash: 
        RIHS01_a7c381fa536c63755bc34d61681131249dad55c22507abdfa8dce81957f9c38a
  - message_count: 1801
    topic_metadata:
      name: /legs/demand_joint_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 256
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: system_default
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
