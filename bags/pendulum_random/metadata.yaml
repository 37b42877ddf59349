---
rosbag2_bagfile_information:
  version: 8
  storage_identifier: mcap
  duration:
    nanoseconds: 639204
  starting_time:
    nanoseconds_since_epoch: 1798128557947871297
  message_count: 94
  topics_with_message_count:
    - topic_metadata:
        name: /dac/env_info
        type: dac_msgs/msg/EnvInfo
        serialization_format: cdr
        offered_qos_profiles: "- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: ""
      message_count: 1
    - topic_metadata:
        name: /dac/observation
        type: dac_msgs/msg/Observation
        serialization_format: cdr
        offered_qos_profiles: "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: ""
      message_count: 27
    - topic_metadata:
        name: /dac/reward
        type: dac_msgs/msg/Reward
        serialization_format: cdr
        offered_qos_profiles: "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: ""
      message_count: 22
    - topic_metadata:
        name: /dac/action
        type: dac_msgs/msg/Action
        serialization_format: cdr
        offered_qos_profiles: "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: ""
      message_count: 22
    - topic_metadata:
        name: /dac/transitions
        type: dac_msgs/msg/Transition
        serialization_format: cdr
        offered_qos_profiles: "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: ""
      message_count: 22
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - pendulum_random_0.mcap
  files:
    - path: pendulum_random_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1798128557947871297
      duration:
        nanoseconds: 639204
      message_count: 94
  custom_data: ~
  ros_distro: ""
