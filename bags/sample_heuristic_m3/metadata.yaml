rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 453805663
  starting_time:
    nanoseconds_since_epoch: 1797127609873719716
  message_count: 4803
  topics_with_message_count:
  - topic_metadata:
      name: /uav0/observation
      type: aeris_msgs/msg/UavObservation
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5c23a55184e839a1bd41592e8cc2ed9c81ba38d57b3d9fabd2428719b5d2f7a8
    message_count: 600
  - topic_metadata:
      name: /uav0/action
      type: aeris_msgs/msg/UavAction
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_655fc148016d4eae0bf80cd44b92fcc14c5e2a2c1a9fe4bfa9f8ec51caf35868
    message_count: 600
  - topic_metadata:
      name: /uav1/observation
      type: aeris_msgs/msg/UavObservation
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5c23a55184e839a1bd41592e8cc2ed9c81ba38d57b3d9fabd2428719b5d2f7a8
    message_count: 600
  - topic_metadata:
      name: /uav1/action
      type: aeris_msgs/msg/UavAction
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_655fc148016d4eae0bf80cd44b92fcc14c5e2a2c1a9fe4bfa9f8ec51caf35868
    message_count: 600
  - topic_metadata:
      name: /uav2/observation
      type: aeris_msgs/msg/UavObservation
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5c23a55184e839a1bd41592e8cc2ed9c81ba38d57b3d9fabd2428719b5d2f7a8
    message_count: 600
  - topic_metadata:
      name: /uav2/action
      type: aeris_msgs/msg/UavAction
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_655fc148016d4eae0bf80cd44b92fcc14c5e2a2c1a9fe4bfa9f8ec51caf35868
    message_count: 600
  - topic_metadata:
      name: /world/state
      type: aeris_msgs/msg/WorldState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5364a8e215e8c3fde284974b88e7d17d73440de938e1960832ae288100b459ce
    message_count: 600
  - topic_metadata:
      name: /world/episode
      type: aeris_msgs/msg/EpisodeSummary
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d37ec2362f18064bedeb1b94799c1ccd784c44e6eb2588c7c91b6eac347d4e4d
    message_count: 3
  - topic_metadata:
      name: /clock
      type: rosgraph_msgs/msg/Clock
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
    message_count: 600
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - sample_heuristic_m3_0.mcap
  files:
  - path: sample_heuristic_m3_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797127609873719716
    duration:
      nanoseconds: 453805663
    message_count: 4803
  custom_data: null
  ros_distro: jazzy
