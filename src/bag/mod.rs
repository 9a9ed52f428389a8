//! rosbag2 bags in MCAP storage, read and written without middleware (feature `bag`): a recorded
//! flight through the same pipeline the node runs, and the pipeline's outputs as a bag that
//! `ros2 bag`, `rosbags`, Foxglove and PlotJuggler open.
//!
//! Layout: `cdr` (a message ↔ its serialized CDR, with the encapsulation header) · `read` (a bag
//! directory or one `.mcap` as a stream of typed messages in receive-time order; the topics the
//! node knows, by type and remappable; every failure a [`BagError`] naming file, topic and
//! offset) · `write` (a bag directory: MCAP with profile `ros2`, `ros2msg` schemas, CDR,
//! `offered_qos_profiles`, and `metadata.yaml`) · `flight` (a simulated flight as the
//! simulator publishes it).

pub mod cdr;
pub mod flight;
pub mod read;
pub mod write;

use thiserror::Error;

/// Everything that can go wrong with a bag; each names the file, and where it applies the topic
/// and the byte offset.
#[derive(Debug, Error)]
pub enum BagError {
    #[error("{path}: {why}")]
    Open { path: String, why: String },
    #[error(
        "{path}: a rosbag2 bag in sqlite3 storage; only MCAP is read (convert it: `ros2 bag convert -i BAG -o out.yaml` with `storage_id: mcap`)"
    )]
    Sqlite { path: String },
    #[error("{path}: metadata.yaml: {why}")]
    Metadata { path: String, why: String },
    #[error("{path}: topic `{topic}` has type `{found}`, but the node reads `{expected}` there (remap the topic with --topic)")]
    TopicType { path: String, topic: String, found: String, expected: String },
    #[error("{path}: topic `{topic}` ({type_name}): the bag's schema is not this build's: {why}")]
    Schema { path: String, topic: String, type_name: String, why: String },
    #[error("{path}: topic `{topic}`: message {index} on it (log time {log_time_ns} ns, in the record ending at byte {offset}) does not decode as {type_name}: {why}")]
    Decode { path: String, topic: String, type_name: String, index: u64, log_time_ns: u64, offset: u64, why: String },
    #[error("{path}: corrupt at or before byte {offset}: {why}")]
    Corrupt { path: String, offset: u64, why: String },
    #[error("{path}: truncated: the file ends at byte {offset} inside the MCAP data (a recording cut short?)")]
    Truncated { path: String, offset: u64 },
    #[error("--topic {arg}: {why}")]
    Remap { arg: String, why: String },
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
}
