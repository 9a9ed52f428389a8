//! What goes over the wire and into bags: the ROS 2 message structs in `.msg` field order (serde
//! in field order is the CDR layout) and their conversion to and from the pipeline's types. Pure:
//! the DDS nodes (`ros`) and the bag reader and writer (`bag`) share it.
//!
//! Layout: `msg` (the structs) · `types` (each struct's ROS 2 type name and `.msg` definition,
//! the bag schema check) · `convert` (messages ↔ pipeline types) · `outputs` (the pipeline's outputs as the
//! node publishes them) · `lifecycle` (lifecycle_msgs).

pub mod convert;
pub mod lifecycle;
pub mod msg;
pub mod outputs;
pub mod types;
