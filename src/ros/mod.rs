//! Everything that touches ROS 2 (feature `ros`): message structs (one per `.msg` in `msg/`, in
//! field order, serde-shaped for ros2-client's CDR) — the nodes come with issue 4.

pub mod msg;
