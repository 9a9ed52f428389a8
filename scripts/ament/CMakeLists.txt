# nav_correction as a colcon (ament_cmake) package: the same install as scripts/install_ament.sh,
# built by colcon. This folder is the package (package.xml beside this file); the Cargo package is
# the repository two levels up. nav_correction_msgs is a package of its own
# (scripts/make_msg_package.sh). From a workspace folder, with ROS 2 Jazzy sourced:
#   /path/to/repo/scripts/make_msg_package.sh src
#   colcon build --base-paths src /path/to/repo/scripts/ament
# -DNAVC_BIN_DIR=DIR installs the binaries from DIR instead of running cargo.
cmake_minimum_required(VERSION 3.8)
project(nav_correction NONE)
find_package(ament_cmake REQUIRED)

get_filename_component(NAVC_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
set(NAVC_BIN_DIR "" CACHE PATH "take the binaries from this folder (no cargo build)")
set(NAVC_EXECUTABLES nav_correction_node platform_sim navc)

if(NAVC_BIN_DIR)
  set(_bins "${NAVC_BIN_DIR}")
else()
  find_program(CARGO cargo REQUIRED)
  # cargo's own target/ of the repository: incremental, shared with `cargo build` by hand
  set(_bins "${NAVC_ROOT}/target/release")
  add_custom_target(nav_correction_cargo ALL
    COMMAND "${CARGO}" build --release --bins
    WORKING_DIRECTORY "${NAVC_ROOT}"
    COMMENT "cargo build --release --bins (a cold build takes minutes)"
    USES_TERMINAL)
endif()
foreach(_exe IN LISTS NAVC_EXECUTABLES)
  install(PROGRAMS "${_bins}/${_exe}" DESTINATION lib/${PROJECT_NAME})
endforeach()
install(DIRECTORY "${NAVC_ROOT}/config/" DESTINATION share/${PROJECT_NAME}/config
  FILES_MATCHING PATTERN "*.yaml" PATTERN "launch" EXCLUDE)
install(FILES demo.launch.py DESTINATION share/${PROJECT_NAME}/launch)

ament_package()
