cmake_minimum_required(VERSION 3.8)
project(aeris_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

# The same .msg files generate this package's Rust types (build.rs): they are the one source of truth.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/UavObservation.msg"
  "msg/UavAction.msg"
  "msg/WorldState.msg"
  "msg/EpisodeSummary.msg"
  "msg/EpisodeCommit.msg"
  "msg/TrainerProgress.msg"
  "msg/RecorderStatus.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
