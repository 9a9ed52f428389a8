//! The nodes' parameters, pure (no middleware), so the offline tools read exactly what the nodes
//! read: ROS 2 parameter files and `-p name:=value` values ([`file`]), the typed settings of both
//! nodes with every key documented ([`settings`]), the per-topic QoS override keys ([`qos`]), and
//! what `navc replay`/`navc simulate` make of a node's file or the older shorthand ([`offline`]).
//! The ROS layer (`ros`, feature `ros`) parses `--ros-args` and runs the nodes on top of this.

pub mod file;
pub mod offline;
pub mod qos;
pub mod settings;

use thiserror::Error;

/// A parameter refused: the file, or the parameter's dotted name, and why.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum ParamError {
    #[error("parameter file {path}: {why}")]
    ParamFile { path: String, why: String },
    #[error("parameter `{name}`: {why}")]
    Param { name: String, why: String },
    /// A `-p` argument without `:=` (or with nothing before it).
    #[error("-p `{0}`: not of the form name:=value")]
    NotAssignment(String),
    #[error("node name `{0}`: expected `name` or `/namespace/name`, each token letters, digits and _, not starting with a digit")]
    NodeName(String),
}
