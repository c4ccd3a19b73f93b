rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    acm_tools.clock: sim
    acm_tools.recorder: acm_tools record
    acm_tools.timestamps: receive
  duration:
    nanoseconds: 5000000000
  files:
  - duration:
      nanoseconds: 5000000000
    message_count: 4702
    path: closed_loop_idle.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 4702
  relative_file_paths:
  - closed_loop_idle.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 500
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
  - message_count: 500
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
  - message_count: 500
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
  - message_count: 500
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
  - message_count: 500
    topic_metadata:
      name: /lab/transmitted_force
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
  - message_count: 500
    topic_metadata:
      name: /lab/runner_displacement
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
  - message_count: 500
    topic_metadata:
      name: /acm/harmonic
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
      type: acm_msgs/msg/HarmonicEstimate
      type_description_hash: 
        RIHS01_061ffed20ddb021c78aaa3c9b06a4d05b039008f09bc3e5f94f21e63e1b10e9a
  - message_count: 500
    topic_metadata:
      name: /acm/coil_sense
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
      type: acm_msgs/msg/CoilSense
      type_description_hash: 
        RIHS01_c78a0b7ca1cb4aca66248e6ec01b14be7698108fbcb6bb1d5299f30194387160
  - message_count: 500
    topic_metadata:
      name: /engine/crank_state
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
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 202
    topic_metadata:
      name: /diagnostics
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 20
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
      type: diagnostic_msgs/msg/DiagnosticArray
      type_description_hash: 
        RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e
  version: 9
