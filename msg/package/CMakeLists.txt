cmake_minimum_required(VERSION 3.8)
project(nav_correction_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/InsSolution.msg"
  "msg/PrecessionAngles.msg"
  "msg/DopplerVelocity.msg"
  "msg/CorrectedNavigation.msg"
  "msg/ErrorEstimate.msg"
  "msg/SimTruth.msg"
  DEPENDENCIES std_msgs geometry_msgs)
ament_package()
