//! A bag as a stream of typed messages in the order the node would have received them.
//!
//! A bag is a rosbag2 directory (`metadata.yaml` naming its `.mcap` files, read in that order) or
//! one `.mcap` file. Each file is read front to back with bounded memory (chunks decompressed one
//! at a time, CRCs checked), so a bag of any length streams. Messages come out in receive-time
//! order (MCAP `log_time`, which rosbag2 sets to the receive time): a writer's small disorder
//! (threads writing one bag) is sorted within [`REORDER_WINDOW_NS`]; a message later than that is
//! passed on in file order and counted ([`BagReader::out_of_order`]). A message without a receive
//! time (`log_time` 0) takes its publish time, and without either it keeps its place in the file.
//! Topics the node knows are decoded by their type (a topic there of another type, or a schema
//! that does not lay out our fields, is an error); every other topic is counted, not decoded.

use super::{cdr, BagError};
use crate::fusion::Input;
use crate::wire::convert;
use crate::wire::msg::*;
use crate::wire::types::{self, RosMessage};
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::{BTreeMap, BinaryHeap, HashMap};
use std::io::Read;
use std::path::{Path, PathBuf};

/// How far out of receive-time order a bag's messages are sorted back into order, ns.
pub const REORDER_WINDOW_NS: u64 = 5_000_000_000;

/// A record larger than this is corruption, not data (the largest chunk rosbag2 writes by
/// default is 4 MiB).
const RECORD_LIMIT_BYTES: usize = 256 << 20;

/// What a topic carries, as the node and the tools know it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    Ins,
    GnssVelocity,
    Diss,
    Precession,
    GnssFix,
    Truth,
    Clock,
    Corrected,
    Odometry,
    Estimate,
    Diagnostics,
    Rosout,
}

impl Kind {
    pub const ALL: [Kind; 12] = [
        Kind::Ins,
        Kind::GnssVelocity,
        Kind::Diss,
        Kind::Precession,
        Kind::GnssFix,
        Kind::Truth,
        Kind::Clock,
        Kind::Corrected,
        Kind::Odometry,
        Kind::Estimate,
        Kind::Diagnostics,
        Kind::Rosout,
    ];

    /// The topic's default name (the node's and the simulator's).
    pub fn topic(self) -> &'static str {
        match self {
            Kind::Ins => "/ins/solution",
            Kind::GnssVelocity => "/gnss/velocity",
            Kind::Diss => "/doppler/velocity",
            Kind::Precession => "/gyro/precession_angles",
            Kind::GnssFix => "/gnss/fix",
            Kind::Truth => "/sim/truth",
            Kind::Clock => "/clock",
            Kind::Corrected => "/nav/corrected",
            Kind::Odometry => "/nav/odometry",
            Kind::Estimate => "/nav/error_estimate",
            Kind::Diagnostics => "/diagnostics",
            Kind::Rosout => "/rosout",
        }
    }

    pub fn type_name(self) -> &'static str {
        match self {
            Kind::Ins => InsSolution::TYPE_NAME,
            Kind::GnssVelocity => TwistWithCovarianceStamped::TYPE_NAME,
            Kind::Diss => DopplerVelocity::TYPE_NAME,
            Kind::Precession => PrecessionAngles::TYPE_NAME,
            Kind::GnssFix => NavSatFix::TYPE_NAME,
            Kind::Truth => SimTruth::TYPE_NAME,
            Kind::Clock => Clock::TYPE_NAME,
            Kind::Corrected => CorrectedNavigation::TYPE_NAME,
            Kind::Odometry => Odometry::TYPE_NAME,
            Kind::Estimate => ErrorEstimate::TYPE_NAME,
            Kind::Diagnostics => DiagnosticArray::TYPE_NAME,
            Kind::Rosout => Log::TYPE_NAME,
        }
    }
}

/// One decoded message.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)] // one at a time, moved on at once: boxing would only add an allocation
pub enum Msg {
    Ins(InsSolution),
    GnssVelocity(TwistWithCovarianceStamped),
    Diss(DopplerVelocity),
    Precession(PrecessionAngles),
    GnssFix(NavSatFix),
    Truth(SimTruth),
    Clock(Clock),
    Corrected(CorrectedNavigation),
    Odometry(Odometry),
    Estimate(ErrorEstimate),
    Diagnostics(DiagnosticArray),
    Rosout(Log),
}

impl Msg {
    fn decode(kind: Kind, data: &[u8]) -> Result<Msg, String> {
        Ok(match kind {
            Kind::Ins => Msg::Ins(cdr::decode(data)?),
            Kind::GnssVelocity => Msg::GnssVelocity(cdr::decode(data)?),
            Kind::Diss => Msg::Diss(cdr::decode(data)?),
            Kind::Precession => Msg::Precession(cdr::decode(data)?),
            Kind::GnssFix => Msg::GnssFix(cdr::decode(data)?),
            Kind::Truth => Msg::Truth(cdr::decode(data)?),
            Kind::Clock => Msg::Clock(cdr::decode(data)?),
            Kind::Corrected => Msg::Corrected(cdr::decode(data)?),
            Kind::Odometry => Msg::Odometry(cdr::decode(data)?),
            Kind::Estimate => Msg::Estimate(cdr::decode(data)?),
            Kind::Diagnostics => Msg::Diagnostics(cdr::decode(data)?),
            Kind::Rosout => Msg::Rosout(cdr::decode(data)?),
        })
    }

    /// The pipeline input a sensor message carries, converted as the node converts it.
    pub fn input(&self) -> Option<Input> {
        Some(match self {
            Msg::Ins(m) => Input::Ins(convert::ins_sample(m)),
            Msg::GnssVelocity(m) => Input::GnssVelocity(convert::gnss_sample(m)),
            Msg::Diss(m) => Input::Diss(convert::diss_sample(m)),
            Msg::Precession(m) => Input::Precession(convert::precession_sample(m)),
            Msg::GnssFix(m) => Input::GnssFix(convert::fix_sample(m)),
            _ => return None,
        })
    }
}

/// Topic names → what they carry: the defaults, with `FROM=TO` remaps (the node's `-r`).
#[derive(Clone, Debug)]
pub struct Topics {
    by_name: HashMap<String, Kind>,
}

impl Default for Topics {
    fn default() -> Self {
        Topics { by_name: Kind::ALL.iter().map(|k| (k.topic().to_string(), *k)).collect() }
    }
}

impl Topics {
    /// The defaults with each `FROM=TO` applied: `FROM` a default topic name, `TO` the bag's.
    pub fn with_remaps(remaps: &[String]) -> Result<Topics, BagError> {
        let mut t = Topics::default();
        for arg in remaps {
            let bad = |why: &str| BagError::Remap { arg: arg.clone(), why: why.to_string() };
            let (from, to) = arg.split_once('=').ok_or_else(|| bad("expected FROM=TO, e.g. /ins/solution=/my_ins/solution"))?;
            let (from, to) = (from.trim(), to.trim());
            if !to.starts_with('/') || to.len() < 2 || to.contains(char::is_whitespace) {
                return Err(bad("the bag's topic must be an absolute name such as /my_ins/solution"));
            }
            let kind = Kind::ALL.iter().copied().find(|k| k.topic() == from).ok_or_else(|| {
                let known: Vec<&str> = Kind::ALL.iter().map(|k| k.topic()).collect();
                bad(&format!("`{from}` is not a topic the tools know ({})", known.join(", ")))
            })?;
            t.by_name.retain(|_, k| *k != kind);
            if let Some(other) = t.by_name.insert(to.to_string(), kind) {
                return Err(bad(&format!("`{to}` is already {}'s topic", other.topic())));
            }
        }
        Ok(t)
    }

    pub fn kind(&self, topic: &str) -> Option<Kind> {
        self.by_name.get(topic).copied()
    }

    /// The name `kind` is read from.
    pub fn name(&self, kind: Kind) -> &str {
        self.by_name.iter().find(|(_, k)| **k == kind).map(|(n, _)| n.as_str()).unwrap_or(kind.topic())
    }
}

/// One message of the bag.
#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    /// Receive time, ns (see the module doc for a bag without one).
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub msg: Msg,
}

/// A topic seen in the bag, with the messages read from it so far.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicCount {
    pub type_name: String,
    pub messages: u64,
    /// Decoded (a topic the tools know) or only counted.
    pub decoded: bool,
}

struct Channel {
    topic: String,
    kind: Option<Kind>,
}

/// One `.mcap` file, read front to back.
struct FileStream {
    path: String,
    file: std::fs::File,
    reader: LinearReader,
    /// Bytes handed to the reader so far.
    consumed: u64,
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    channels: HashMap<u16, Channel>,
}

/// Messages waiting to be put back in receive-time order: the heap orders small keys (receive
/// time, place in the bag, slot), the messages stay in their slots.
#[derive(Default)]
struct Reorder {
    heap: BinaryHeap<std::cmp::Reverse<(u64, u64, usize)>>,
    slots: Vec<Option<Item>>,
    free: Vec<usize>,
}

impl Reorder {
    fn push(&mut self, key: (u64, u64), item: Item) {
        let slot = match self.free.pop() {
            Some(i) => {
                self.slots[i] = Some(item);
                i
            }
            None => {
                self.slots.push(Some(item));
                self.slots.len() - 1
            }
        };
        self.heap.push(std::cmp::Reverse((key.0, key.1, slot)));
    }

    /// The earliest receive time waiting.
    fn first_ns(&self) -> Option<u64> {
        self.heap.peek().map(|r| r.0 .0)
    }

    fn pop(&mut self) -> Option<Item> {
        let std::cmp::Reverse((_, _, slot)) = self.heap.pop()?;
        self.free.push(slot);
        self.slots[slot].take()
    }
}

/// The messages of a bag in receive-time order ([`Iterator`] of `Result<Item, BagError>`; after
/// an error it ends).
pub struct BagReader {
    files: Vec<PathBuf>,
    next_file: usize,
    current: Option<FileStream>,
    topics: Topics,
    counts: BTreeMap<String, TopicCount>,
    queue: Reorder,
    /// Messages read, for the tie-break and the per-topic index in errors.
    read: u64,
    newest_ns: u64,
    released_ns: u64,
    out_of_order: u64,
    failed: bool,
}

/// The `.mcap` files of a bag: a directory's from its `metadata.yaml`, or the one file.
pub fn bag_files(path: &Path) -> Result<Vec<PathBuf>, BagError> {
    let shown = path.display().to_string();
    let meta = path.join("metadata.yaml");
    if path.is_dir() {
        if !meta.exists() {
            return Err(BagError::Open {
                path: shown,
                why: "a directory without metadata.yaml is not a rosbag2 bag (`ros2 bag reindex` recreates it; or give the .mcap file)"
                    .into(),
            });
        }
        return files_from_metadata(path, &meta);
    }
    let mut head = [0u8; 16];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .map_err(|e| BagError::Open { path: shown.clone(), why: e.to_string() })?;
    if head[..n].starts_with(b"SQLite format 3\0") {
        return Err(BagError::Sqlite { path: shown });
    }
    if !head[..n].starts_with(mcap::MAGIC) {
        return Err(BagError::Open { path: shown, why: "not an MCAP file (no MCAP magic at its start)".into() });
    }
    Ok(vec![path.to_path_buf()])
}

fn files_from_metadata(dir: &Path, meta: &Path) -> Result<Vec<PathBuf>, BagError> {
    let shown = dir.display().to_string();
    let bad = |why: String| BagError::Metadata { path: shown.clone(), why };
    let text = std::fs::read_to_string(meta).map_err(|e| bad(e.to_string()))?;
    let doc: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let info = doc.get("rosbag2_bagfile_information").ok_or_else(|| bad("no `rosbag2_bagfile_information`".into()))?;
    let storage = info.get("storage_identifier").and_then(|v| v.as_str()).unwrap_or("");
    match storage {
        "mcap" => {}
        "sqlite3" => return Err(BagError::Sqlite { path: shown }),
        other => return Err(bad(format!("storage_identifier `{other}`: only mcap is read"))),
    }
    let mode = info.get("compression_mode").and_then(|v| v.as_str()).unwrap_or("");
    if mode.eq_ignore_ascii_case("file") {
        return Err(bad("whole-file compression (compression_mode FILE) is not read; record with MCAP's chunk compression instead".into()));
    }
    let paths = info.get("relative_file_paths").and_then(|v| v.as_sequence()).ok_or_else(|| bad("no `relative_file_paths` list".into()))?;
    let mut out = Vec::new();
    for p in paths {
        let p = p.as_str().ok_or_else(|| bad("`relative_file_paths` holds a non-string".into()))?;
        let name = Path::new(p).file_name().ok_or_else(|| bad(format!("`{p}` is not a file name")))?;
        let f = dir.join(name);
        if !f.is_file() {
            return Err(bad(format!("lists `{p}`, which is not in the directory")));
        }
        out.push(f);
    }
    if out.is_empty() {
        return Err(bad("lists no files".into()));
    }
    Ok(out)
}

impl BagReader {
    pub fn open(path: &Path, topics: Topics) -> Result<BagReader, BagError> {
        let files = bag_files(path)?;
        Ok(BagReader {
            files,
            next_file: 0,
            current: None,
            topics,
            counts: BTreeMap::new(),
            queue: Reorder::default(),
            read: 0,
            newest_ns: 0,
            released_ns: 0,
            out_of_order: 0,
            failed: false,
        })
    }

    /// Every topic seen so far, by name.
    pub fn topics(&self) -> &BTreeMap<String, TopicCount> {
        &self.counts
    }

    /// Messages more than [`REORDER_WINDOW_NS`] behind one already read, passed on in file order.
    pub fn out_of_order(&self) -> u64 {
        self.out_of_order
    }

    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// The next message in file order (decoded or counted), or the end of the bag.
    fn next_in_file(&mut self) -> Result<Option<Item>, BagError> {
        loop {
            if self.current.is_none() {
                let Some(f) = self.files.get(self.next_file) else { return Ok(None) };
                self.next_file += 1;
                self.current = Some(FileStream::open(f)?);
            }
            let fs = self.current.as_mut().expect("opened above");
            match fs.next_message(&self.topics, &mut self.counts)? {
                Some((header, msg)) => {
                    self.read += 1;
                    let Some(msg) = msg else { continue };
                    let log_time_ns = match (header.log_time, header.publish_time) {
                        (0, 0) => self.newest_ns.max(self.released_ns),
                        (0, p) => p,
                        (l, _) => l,
                    };
                    return Ok(Some(Item { log_time_ns, publish_time_ns: header.publish_time, msg }));
                }
                None => self.current = None,
            }
        }
    }
}

impl Iterator for BagReader {
    type Item = Result<Item, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        loop {
            if let Some(first) = self.queue.first_ns() {
                if first.saturating_add(REORDER_WINDOW_NS) <= self.newest_ns {
                    self.released_ns = first;
                    return self.queue.pop().map(Ok);
                }
            }
            match self.next_in_file() {
                Ok(Some(item)) => {
                    let t = item.log_time_ns;
                    if t < self.released_ns {
                        self.out_of_order += 1;
                        return Some(Ok(item));
                    }
                    self.newest_ns = self.newest_ns.max(t);
                    self.queue.push((t, self.read), item);
                }
                Ok(None) => {
                    self.released_ns = self.queue.first_ns().unwrap_or(self.released_ns);
                    return self.queue.pop().map(Ok);
                }
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

impl FileStream {
    fn open(path: &Path) -> Result<FileStream, BagError> {
        let shown = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|source| BagError::Io { path: shown.clone(), source })?;
        let options = LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(RECORD_LIMIT_BYTES);
        Ok(FileStream {
            path: shown,
            file,
            reader: LinearReader::new_with_options(options),
            consumed: 0,
            schemas: HashMap::new(),
            channels: HashMap::new(),
        })
    }

    /// The next message record: its header, and the message if the topic is one the tools
    /// decode. `None` at the end of the file.
    fn next_message(
        &mut self,
        topics: &Topics,
        counts: &mut BTreeMap<String, TopicCount>,
    ) -> Result<Option<(mcap::records::MessageHeader, Option<Msg>)>, BagError> {
        let mut starved = false;
        loop {
            let event = match self.reader.next_event() {
                None => return Ok(None),
                Some(Err(mcap::McapError::UnexpectedEof)) => {
                    return Err(BagError::Truncated { path: self.path.clone(), offset: self.consumed })
                }
                Some(Err(e)) => return Err(BagError::Corrupt { path: self.path.clone(), offset: self.consumed, why: e.to_string() }),
                Some(Ok(ev)) => ev,
            };
            match event {
                LinearReadEvent::ReadRequest(n) => {
                    if starved {
                        return Err(BagError::Truncated { path: self.path.clone(), offset: self.consumed });
                    }
                    let buf = self.reader.insert(n.clamp(1, 1 << 20));
                    let got = self.file.read(buf).map_err(|source| BagError::Io { path: self.path.clone(), source })?;
                    self.reader.notify_read(got);
                    self.consumed += got as u64;
                    starved = got == 0;
                }
                LinearReadEvent::Record { data, opcode } => {
                    starved = false;
                    let record = mcap::parse_record(opcode, data).map_err(|e| BagError::Corrupt {
                        path: self.path.clone(),
                        offset: self.consumed,
                        why: e.to_string(),
                    })?;
                    match record {
                        Record::Schema { header, data } => {
                            self.schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
                        }
                        Record::Channel(c) => {
                            let kind = topics.kind(&c.topic);
                            if let Some(k) = kind {
                                check_channel(&self.path, &c, k, &self.schemas)?;
                            }
                            let type_name = self.schemas.get(&c.schema_id).map(|s| s.0.clone()).unwrap_or_default();
                            counts.entry(c.topic.clone()).or_insert(TopicCount { type_name, messages: 0, decoded: kind.is_some() });
                            self.channels.insert(c.id, Channel { topic: c.topic, kind });
                        }
                        Record::Message { header, data } => {
                            let Some(ch) = self.channels.get(&header.channel_id) else {
                                return Err(BagError::Corrupt {
                                    path: self.path.clone(),
                                    offset: self.consumed,
                                    why: format!("a message on channel {}, which no channel record declared", header.channel_id),
                                });
                            };
                            let count = counts.get_mut(&ch.topic).expect("counted at its channel record");
                            count.messages += 1;
                            let Some(kind) = ch.kind else { return Ok(Some((header, None))) };
                            let msg = Msg::decode(kind, &data).map_err(|why| BagError::Decode {
                                path: self.path.clone(),
                                topic: ch.topic.clone(),
                                type_name: kind.type_name().to_string(),
                                index: count.messages - 1,
                                log_time_ns: header.log_time,
                                offset: self.consumed,
                                why,
                            })?;
                            return Ok(Some((header, Some(msg))));
                        }
                        _ => {}
                    }
                }
            }
        }
    }
}

/// A channel on a topic the tools decode: its type, message encoding and schema must be ours.
fn check_channel(
    path: &str,
    c: &mcap::records::Channel,
    kind: Kind,
    schemas: &HashMap<u16, (String, String, Vec<u8>)>,
) -> Result<(), BagError> {
    let (name, encoding, data) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
    let name = name.as_str();
    if name != kind.type_name() {
        let found = if name.is_empty() { "(no schema)".to_string() } else { name.to_string() };
        return Err(BagError::TopicType { path: path.into(), topic: c.topic.clone(), found, expected: kind.type_name().into() });
    }
    let schema_err = |why: String| BagError::Schema { path: path.into(), topic: c.topic.clone(), type_name: name.into(), why };
    if c.message_encoding != "cdr" {
        return Err(schema_err(format!("message encoding `{}`; only cdr is read", c.message_encoding)));
    }
    if encoding == "ros2msg" {
        let text = std::str::from_utf8(&data).map_err(|_| schema_err("the ros2msg schema is not UTF-8".into()))?;
        types::check_schema(kind.type_name(), text).map_err(schema_err)?;
    }
    Ok(())
}
