rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    acm_tools.clock: sim
    acm_tools.recorder: acm_tools record
    acm_tools.timestamps: receive
  duration:
    nanoseconds: 10480000000
  files:
  - duration:
      nanoseconds: 10480000000
    message_count: 4200
    path: vehicle_runup.mcap
    starting_time:
      nanoseconds_since_epoch: 10000000
  message_count: 4200
  relative_file_paths:
  - vehicle_runup.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 10000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 1050
    topic_metadata:
      name: /engine/cas
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 200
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
      type: acm_msgs/msg/PulseTrain
      type_description_hash: 
        RIHS01_def2949bc47eb92d5ab52322dbb49938ab577185d6529ba1c04ea8058c8adcef
  - message_count: 1050
    topic_metadata:
      name: /engine/cam
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 200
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
      type: acm_msgs/msg/PulseTrain
      type_description_hash: 
        RIHS01_def2949bc47eb92d5ab52322dbb49938ab577185d6529ba1c04ea8058c8adcef
  - message_count: 1050
    topic_metadata:
      name: /lab/engine_displacement
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 200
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
      type: acm_msgs/msg/SampledSignal
      type_description_hash: 
        RIHS01_ca21d4c4c012ff67291a26c67fb65df03dba7c73243a2a893f927983f21b86a5
  - message_count: 1050
    topic_metadata:
      name: /vehicle/engine_state
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 200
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
      type: acm_msgs/msg/EngineState
      type_description_hash: 
        RIHS01_df2a3d2cb071b9eee5ef5840ddae9ec3e1a1f22192b4e582b9ee081331715988
  version: 9
