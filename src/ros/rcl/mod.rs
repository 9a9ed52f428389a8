//! What rcl and rclcpp give a C++ node and ros2-client does not: the `--ros-args` command line and
//! parameter files, the `rcl_interfaces` parameter values and services, the lifecycle services, the DDS context, and the
//! start-up both binaries share. Kept apart so the node code beside it is only the node's own.

pub mod args;
pub mod context;
pub mod lifecycle;
pub mod main_support;
pub mod param_services;
pub mod parameters;
