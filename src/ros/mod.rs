//! Everything that touches ROS 2 middleware (feature `ros`): the `ros2 run` command line and
//! parameter files, the loopback-pinned DDS context, and the two nodes. The message structs and
//! their conversions are in [`crate::wire`], below this layer.
//!
//! Layout: `rcl` (what rcl/rclcpp would give a node: `--ros-args` and parameter files, the
//! `rcl_interfaces` parameters and services, the DDS context, the binaries' start-up) ·
//! `qos` (the nodes' per-endpoint QoS profiles, the report of a peer that cannot match) ·
//! `nav_node` (nav_correction_node) · `sim_node` (platform_sim). The typed, validated settings and
//! the parameter-file reader are [`crate::params`], below this layer, shared with `navc`.

pub mod nav_node;
pub mod qos;
pub mod rcl;
pub mod sim_node;

use thiserror::Error;

#[derive(Debug, Error)]
pub enum RosError {
    #[error(transparent)]
    Args(#[from] rcl::args::ArgsError),
    #[error("environment variable {var}: {why}")]
    Env { var: &'static str, why: String },
    #[error("DDS: {0}")]
    Dds(String),
    #[error("name: {0}")]
    Name(String),
    #[error("I/O: {0}")]
    Io(String),
    #[error(transparent)]
    Pipeline(#[from] crate::fusion::PipelineError),
    #[error("scenario: {0}")]
    Scenario(String),
    #[error("simulator: {0}")]
    Sim(String),
    /// The managed lifecycle could not reach its start-up state (`autostart`).
    #[error("lifecycle: {0}")]
    Lifecycle(String),
}

impl RosError {
    /// Exit code: 2 for what the user can fix in arguments, files or environment, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            RosError::Args(_) | RosError::Env { .. } | RosError::Name(_) | RosError::Scenario(_) | RosError::Lifecycle(_) => 2,
            RosError::Pipeline(crate::fusion::PipelineError::Config { .. }) => 2,
            _ => 1,
        }
    }
}

impl From<crate::params::ParamError> for RosError {
    fn from(e: crate::params::ParamError) -> Self {
        RosError::Args(e.into())
    }
}
