//! A rosbag2 bag directory: one MCAP file (profile `ros2`, zstd chunks with CRCs, a summary with
//! indexes, `ros2msg` schemas with their full definitions, CDR messages, each channel's
//! `offered_qos_profiles`) and `metadata.yaml` (rosbag2 version 9), as `ros2 bag record` writes
//! them. Written under `DIR.partial` and renamed when complete, so a bag that exists is whole.

use super::{cdr, BagError};
use crate::wire::types::{self, RosMessage};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The QoS a topic was offered with, as rosbag2 records it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    pub reliable: bool,
    pub depth: u32,
}

impl Qos {
    /// The node's outputs: reliable, volatile, keep-last 1000 (`qos_depth`'s default).
    pub const NODE: Qos = Qos { reliable: true, depth: 1000 };
    /// `/clock`: best effort, as the simulator offers it.
    pub const CLOCK: Qos = Qos { reliable: false, depth: 1000 };

    /// The profile as YAML (rosbag2's version-9 spelling); `indent` spaces before each line.
    fn yaml(&self, indent: usize) -> String {
        let inf = "\n    sec: 9223372036\n    nsec: 854775807";
        let text = format!(
            "- history: keep_last\n  depth: {}\n  reliability: {}\n  durability: volatile\n  deadline:{inf}\n  lifespan:{inf}\n  liveliness: automatic\n  liveliness_lease_duration:{inf}\n  avoid_ros_namespace_conventions: false",
            self.depth,
            if self.reliable { "reliable" } else { "best_effort" }
        );
        let pad = " ".repeat(indent);
        text.lines().map(|l| format!("{pad}{l}")).collect::<Vec<_>>().join("\n")
    }
}

/// A topic added to a [`BagWriter`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TopicId(usize);

struct TopicOut {
    name: String,
    type_name: &'static str,
    qos: Qos,
    channel: u16,
    messages: u64,
}

pub struct BagWriter {
    target: PathBuf,
    partial: PathBuf,
    file_name: String,
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    topics: Vec<TopicOut>,
    buf: Vec<u8>,
    start_ns: u64,
    end_ns: u64,
    messages: u64,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> BagError + '_ {
    move |source| BagError::Io { path: path.display().to_string(), source }
}

impl BagWriter {
    /// A new bag at `dir` (a directory; an existing bag there is replaced when this one is
    /// finished, anything else there is refused).
    pub fn create(dir: &Path) -> Result<BagWriter, BagError> {
        let shown = dir.display().to_string();
        if dir.exists() && !(dir.is_dir() && dir.join("metadata.yaml").is_file()) {
            return Err(BagError::Open { path: shown, why: "exists and is not a rosbag2 bag; refusing to replace it".into() });
        }
        let name = dir.file_name().and_then(|n| n.to_str()).filter(|n| !n.is_empty()).unwrap_or("bag").to_string();
        let partial = dir.with_file_name(format!("{name}.partial"));
        if partial.exists() {
            std::fs::remove_dir_all(&partial).map_err(io(&partial))?;
        }
        std::fs::create_dir_all(&partial).map_err(io(&partial))?;
        let file_name = format!("{name}_0.mcap");
        let path = partial.join(&file_name);
        let file = File::create(&path).map_err(io(&path))?;
        let mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(format!("nav_correction navc {}", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .create(BufWriter::new(file))
            .map_err(|e| BagError::Open { path: path.display().to_string(), why: e.to_string() })?;
        Ok(BagWriter {
            target: dir.to_path_buf(),
            partial,
            file_name,
            mcap: Some(mcap),
            topics: Vec::new(),
            buf: Vec::with_capacity(1024),
            start_ns: u64::MAX,
            end_ns: 0,
            messages: 0,
        })
    }

    fn mcap_err(&self, e: mcap::McapError) -> BagError {
        BagError::Open { path: self.partial.join(&self.file_name).display().to_string(), why: e.to_string() }
    }

    /// A topic of `M`'s type, with its schema (the full definition) and QoS.
    pub fn add_topic<M: RosMessage>(&mut self, topic: &str, qos: Qos) -> Result<TopicId, BagError> {
        let schema = types::full_definition(M::TYPE_NAME).expect("every RosMessage has a definition (wire::types tests)");
        let mcap = self.mcap.as_mut().expect("open until finish");
        let sid = mcap.add_schema(M::TYPE_NAME, "ros2msg", schema.as_bytes());
        let sid = sid.map_err(|e| self.mcap_err(e))?;
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos.yaml(0)), ("topic_type_hash".to_string(), String::new())]);
        let mcap = self.mcap.as_mut().expect("open until finish");
        let channel = mcap.add_channel(sid, topic, "cdr", &metadata).map_err(|e| self.mcap_err(e))?;
        self.topics.push(TopicOut { name: topic.to_string(), type_name: M::TYPE_NAME, qos, channel, messages: 0 });
        Ok(TopicId(self.topics.len() - 1))
    }

    /// `msg` on `topic`, received at `log_time_ns` (also its publish time).
    pub fn write<M: RosMessage>(&mut self, topic: TopicId, log_time_ns: u64, msg: &M) -> Result<(), BagError> {
        let t = &mut self.topics[topic.0];
        debug_assert_eq!(t.type_name, M::TYPE_NAME);
        cdr::encode_into(msg, &mut self.buf)
            .map_err(|why| BagError::Open { path: self.target.display().to_string(), why: format!("{}: {why}", t.name) })?;
        let header = mcap::records::MessageHeader {
            channel_id: t.channel,
            sequence: t.messages as u32,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        t.messages += 1;
        self.messages += 1;
        self.start_ns = self.start_ns.min(log_time_ns);
        self.end_ns = self.end_ns.max(log_time_ns);
        let mcap = self.mcap.as_mut().expect("open until finish");
        if let Err(e) = mcap.write_to_known_channel(&header, &self.buf) {
            return Err(self.mcap_err(e));
        }
        Ok(())
    }

    /// Close the MCAP file, write `metadata.yaml` and put the bag in place. Returns the messages
    /// written.
    pub fn finish(mut self) -> Result<u64, BagError> {
        let info = self.info_yaml();
        let mut mcap = self.mcap.take().expect("open until finish");
        let meta = mcap::records::Metadata {
            name: "rosbag2".into(),
            metadata: BTreeMap::from([("serialized_metadata".to_string(), info.clone()), ("ROS_DISTRO".to_string(), "jazzy".to_string())]),
        };
        mcap.write_metadata(&meta).map_err(|e| self.mcap_err(e))?;
        mcap.finish().map_err(|e| self.mcap_err(e))?;
        let mut out = mcap.into_inner();
        std::io::Write::flush(&mut out).map_err(io(&self.partial))?;
        out.into_inner().map_err(|e| e.into_error()).and_then(|f| f.sync_all()).map_err(io(&self.partial))?;
        let indented: String = info.lines().map(|l| format!("  {l}\n")).collect();
        let meta_path = self.partial.join("metadata.yaml");
        std::fs::write(&meta_path, format!("rosbag2_bagfile_information:\n{indented}")).map_err(io(&meta_path))?;
        if self.target.exists() {
            std::fs::remove_dir_all(&self.target).map_err(io(&self.target))?;
        }
        std::fs::rename(&self.partial, &self.target).map_err(io(&self.target))?;
        Ok(self.messages)
    }

    /// The bag's description (rosbag2 version 9), without the top-level key.
    fn info_yaml(&self) -> String {
        let start = if self.messages == 0 { 0 } else { self.start_ns };
        let duration = self.end_ns.saturating_sub(start);
        let mut s = format!(
            "version: 9\nstorage_identifier: mcap\nduration:\n  nanoseconds: {duration}\nstarting_time:\n  nanoseconds_since_epoch: {start}\nmessage_count: {}\ntopics_with_message_count:\n",
            self.messages
        );
        for t in &self.topics {
            s.push_str(&format!(
                "  - topic_metadata:\n      name: {}\n      type: {}\n      serialization_format: cdr\n      offered_qos_profiles:\n{}\n      type_description_hash: \"\"\n    message_count: {}\n",
                t.name,
                t.type_name,
                t.qos.yaml(8),
                t.messages
            ));
        }
        if self.topics.is_empty() {
            s = s.replace("topics_with_message_count:\n", "topics_with_message_count: []\n");
        }
        s.push_str(&format!(
            "compression_format: \"\"\ncompression_mode: \"\"\nrelative_file_paths:\n  - {f}\nfiles:\n  - path: {f}\n    starting_time:\n      nanoseconds_since_epoch: {start}\n    duration:\n      nanoseconds: {duration}\n    message_count: {}\ncustom_data: ~\nros_distro: jazzy\n",
            self.messages,
            f = self.file_name
        ));
        s
    }
}

impl Drop for BagWriter {
    /// Not finished (an error on the way): the partial bag goes.
    fn drop(&mut self) {
        if self.mcap.is_some() {
            self.mcap = None;
            let _ = std::fs::remove_dir_all(&self.partial);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::read::{BagReader, Msg, Topics};
    use crate::wire::msg::*;

    fn tmp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("navc_bagw_{}_{name}", std::process::id()))
    }

    #[test]
    fn a_written_bag_reads_back_in_receive_time_order_with_its_metadata() {
        let dir = tmp("rt");
        let _ = std::fs::remove_dir_all(&dir);
        let mut w = BagWriter::create(&dir).unwrap();
        let c = w.add_topic::<Clock>("/clock", Qos::CLOCK).unwrap();
        let l = w.add_topic::<Log>("/rosout", Qos::NODE).unwrap();
        w.write(c, 2_000, &Clock { clock: Time { sec: 0, nanosec: 2_000 } }).unwrap();
        w.write(l, 1_000, &Log { msg: "first".into(), level: Log::INFO, ..Default::default() }).unwrap();
        assert_eq!(w.finish().unwrap(), 2);
        let meta = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
        let v: serde_yaml_ng::Value = serde_yaml_ng::from_str(&meta).unwrap();
        let info = &v["rosbag2_bagfile_information"];
        assert_eq!(info["message_count"].as_u64(), Some(2));
        assert_eq!(
            info["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"][0]["reliability"].as_str(),
            Some("best_effort")
        );
        let got: Vec<_> = BagReader::open(&dir, Topics::default()).unwrap().map(|r| r.unwrap()).collect();
        assert_eq!(got.len(), 2);
        assert!(matches!(&got[0].msg, Msg::Rosout(m) if m.msg == "first"), "receive-time order, not file order");
        assert_eq!(got[1].log_time_ns, 2_000);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_unfinished_bag_leaves_nothing_and_a_non_bag_is_not_replaced() {
        let dir = tmp("drop");
        let _ = std::fs::remove_dir_all(&dir);
        let w = BagWriter::create(&dir).unwrap();
        drop(w);
        assert!(!dir.exists() && !dir.with_file_name(format!("{}.partial", dir.file_name().unwrap().to_str().unwrap())).exists());
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("precious.txt"), "x").unwrap();
        assert!(BagWriter::create(&dir).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
