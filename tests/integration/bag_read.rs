//! Bags in and out (issue 22): a simulated flight's bag replays to what its log does, each bad
//! bag gives one clear error naming the file (and the topic and offset where they apply), and no
//! truncation or bit flip of a bag makes the reader panic.
#![cfg(feature = "bag")]

use nav_correction::bag::flight::FlightBag;
use nav_correction::bag::read::{BagReader, Msg, Topics};
use nav_correction::bag::write::{BagWriter, Qos};
use nav_correction::bag::BagError;
use nav_correction::sim::log::Record;
use nav_correction::sim::{Scenario, Simulator};
use nav_correction::wire::msg::*;
use nav_correction::wire::types::{full_definition, RosMessage};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("navc_bag_read_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `duration_s` of the manoeuvres flight as a bag at `dir`; returns its records too.
fn flight_bag(dir: &Path, duration_s: f64) -> Vec<Record> {
    let sc = Scenario::from_file(&format!("{}/config/scenarios/manoeuvres.yaml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let mut sim = Simulator::new(&sc, sc.seed, duration_s, 20.0).unwrap();
    let mut bag = FlightBag::create(dir, "map", "base_link").unwrap();
    let mut records = Vec::new();
    let mut sink = |r: Record| {
        bag.record(&r).map_err(|e| e.to_string())?;
        records.push(r);
        Ok(())
    };
    while sim.step(&mut sink).unwrap() {}
    bag.finish().unwrap();
    records
}

fn mcap_file(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).find(|p| p.extension().is_some_and(|e| e == "mcap")).unwrap()
}

fn read_all(path: &Path) -> Result<Vec<Msg>, BagError> {
    BagReader::open(path, Topics::default())?.map(|r| r.map(|i| i.msg)).collect()
}

#[test]
fn a_flight_bag_reads_back_every_record_in_release_order_as_a_directory_and_as_one_file() {
    let dir = tmp("flight");
    let records = flight_bag(&dir, 30.0);
    let msgs = read_all(&dir).unwrap();
    // every record once, plus one /clock per truth record
    let truths = records.iter().filter(|r| matches!(r, Record::Truth { .. })).count();
    assert_eq!(msgs.len(), records.len() + truths);
    let inputs: Vec<_> = msgs.iter().filter_map(|m| m.input()).collect();
    let expected: Vec<_> = records.iter().filter_map(|r| r.input()).collect();
    assert_eq!(inputs.len(), expected.len());
    // GNSS velocity arrives at its release time, after the INS samples stamped before it
    let gnss_stamp = |i: &nav_correction::fusion::Input| match i {
        nav_correction::fusion::Input::GnssVelocity(g) => Some(g.stamp_s),
        _ => None,
    };
    let first_gnss = inputs.iter().position(|i| gnss_stamp(i).is_some()).unwrap();
    let g = gnss_stamp(&inputs[first_gnss]).unwrap();
    assert!(
        inputs[..first_gnss].iter().any(|i| matches!(i, nav_correction::fusion::Input::Ins(s) if s.t_s > g)),
        "released late, read late"
    );
    assert_eq!(read_all(&mcap_file(&dir)).unwrap().len(), msgs.len(), "the .mcap alone reads the same");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A one-topic bag whose `/ins/solution` channel is declared with `type_name` and `schema`.
fn bag_with_schema(dir: &Path, type_name: &str, schema: &str, payload: &[u8]) {
    std::fs::create_dir_all(dir).unwrap();
    let f = dir.join("x_0.mcap");
    let mut w = mcap::WriteOptions::new().profile("ros2").create(std::io::BufWriter::new(std::fs::File::create(&f).unwrap())).unwrap();
    let sid = w.add_schema(type_name, "ros2msg", schema.as_bytes()).unwrap();
    let ch = w.add_channel(sid, "/ins/solution", "cdr", &Default::default()).unwrap();
    let h = mcap::records::MessageHeader { channel_id: ch, sequence: 0, log_time: 5, publish_time: 5 };
    w.write_to_known_channel(&h, payload).unwrap();
    w.finish().unwrap();
    std::fs::write(
        dir.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  relative_file_paths: [x_0.mcap]\n",
    )
    .unwrap();
}

#[test]
fn each_bad_bag_gives_one_error_naming_file_topic_and_offset() {
    let base = tmp("bad");
    std::fs::create_dir_all(&base).unwrap();
    let show = |e: &BagError| e.to_string();
    // sqlite3 storage, as a file and as a bag directory
    let db = base.join("old.db3");
    std::fs::write(&db, b"SQLite format 3\0 and then pages").unwrap();
    let e = read_all(&db).unwrap_err();
    assert!(matches!(e, BagError::Sqlite { .. }) && show(&e).contains("old.db3") && show(&e).contains("ros2 bag convert"), "{e}");
    let sq = base.join("sq");
    std::fs::create_dir_all(&sq).unwrap();
    std::fs::write(
        sq.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n  relative_file_paths: [sq_0.db3]\n",
    )
    .unwrap();
    assert!(matches!(read_all(&sq).unwrap_err(), BagError::Sqlite { .. }));
    // not MCAP at all
    let junk = base.join("junk.mcap");
    std::fs::write(&junk, b"hello, world").unwrap();
    assert!(show(&read_all(&junk).unwrap_err()).contains("not an MCAP file"));
    // an input topic of another type
    let wrong = base.join("wrong");
    let clock = nav_correction::bag::cdr::encode(&Clock::default()).unwrap();
    bag_with_schema(&wrong, Clock::TYPE_NAME, &full_definition(Clock::TYPE_NAME).unwrap(), &clock);
    let e = read_all(&wrong).unwrap_err();
    assert!(
        matches!(&e, BagError::TopicType { topic, found, .. } if topic == "/ins/solution" && found == "rosgraph_msgs/msg/Clock"),
        "{e}"
    );
    assert!(show(&e).contains("--topic"), "says how to fix it: {e}");
    // our type name, a different layout
    let mismatch = base.join("mismatch");
    let ins = nav_correction::bag::cdr::encode(&InsSolution::default()).unwrap();
    let schema = full_definition(InsSolution::TYPE_NAME).unwrap().replacen("float64 altitude", "float32 altitude", 1);
    bag_with_schema(&mismatch, InsSolution::TYPE_NAME, &schema, &ins);
    let e = read_all(&mismatch).unwrap_err();
    assert!(matches!(&e, BagError::Schema { topic, .. } if topic == "/ins/solution") && show(&e).contains("`float32 altitude`"), "{e}");
    // a message too short for its type
    let short = base.join("short");
    bag_with_schema(&short, InsSolution::TYPE_NAME, &full_definition(InsSolution::TYPE_NAME).unwrap(), &ins[..40]);
    let e = read_all(&short).unwrap_err();
    assert!(matches!(&e, BagError::Decode { topic, index: 0, log_time_ns: 5, .. } if topic == "/ins/solution"), "{e}");
    assert!(show(&e).contains("byte"), "{e}");
    // truncated mid-file, and one flipped bit inside a chunk (CRC)
    let good = base.join("good");
    flight_bag(&good, 10.0);
    let bytes = std::fs::read(mcap_file(&good)).unwrap();
    let cut = base.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = read_all(&cut).unwrap_err();
    assert!(
        matches!(&e, BagError::Truncated { offset, .. } if *offset as usize == bytes.len() / 2) && show(&e).contains("cut.mcap"),
        "{e}"
    );
    let flipped = base.join("flip.mcap");
    let mut b = bytes.clone();
    b[bytes.len() / 3] ^= 0x10;
    std::fs::write(&flipped, &b).unwrap();
    let e = read_all(&flipped).unwrap_err();
    assert!(matches!(e, BagError::Corrupt { .. }) && show(&e).contains("flip.mcap"), "{e}");
    // a directory that lists a file it does not hold
    let missing = base.join("missing");
    std::fs::create_dir_all(&missing).unwrap();
    std::fs::write(
        missing.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  storage_identifier: mcap\n  relative_file_paths: [gone_0.mcap]\n",
    )
    .unwrap();
    assert!(show(&read_all(&missing).unwrap_err()).contains("gone_0.mcap"));
    std::fs::remove_dir_all(&base).unwrap();
}

#[test]
fn unknown_topics_are_counted_and_a_remap_reads_the_node_topic_under_another_name() {
    let dir = tmp("remap");
    let mut w = BagWriter::create(&dir).unwrap();
    let ins = w.add_topic::<InsSolution>("/my_ins/solution", Qos::NODE).unwrap();
    let other = w.add_topic::<StringMsg>("/chatter", Qos::NODE).unwrap();
    for k in 0..3u64 {
        let m = InsSolution { header: Header { stamp: Time { sec: k as i32, nanosec: 0 }, frame_id: "map".into() }, ..Default::default() };
        w.write(ins, k * 1_000_000_000, &m).unwrap();
        w.write(other, k * 1_000_000_000, &StringMsg { data: "hi".into() }).unwrap();
    }
    w.finish().unwrap();
    let plain: Vec<_> = read_all(&dir).unwrap();
    assert!(plain.is_empty(), "neither topic is one the tools know by default");
    let topics = Topics::with_remaps(&["/ins/solution=/my_ins/solution".to_string()]).unwrap();
    let mut r = BagReader::open(&dir, topics).unwrap();
    let got: Vec<_> = r.by_ref().map(|i| i.unwrap().msg).collect();
    assert_eq!(got.len(), 3);
    assert!(got.iter().all(|m| matches!(m, Msg::Ins(_))));
    let chatter = &r.topics()["/chatter"];
    assert_eq!((chatter.messages, chatter.decoded, chatter.type_name.as_str()), (3, false, "std_msgs/msg/String"));
    for bad in ["/ins/solution", "/nope=/x", "/ins/solution=relative"] {
        assert!(matches!(Topics::with_remaps(&[bad.to_string()]), Err(BagError::Remap { .. })), "{bad}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    /// Any truncation and any few flipped bits: an error or a complete read, never a panic; an
    /// error names the file.
    #[test]
    fn no_truncation_or_bit_flip_makes_the_reader_panic(cut in 0.0f64..1.0, flips in proptest::collection::vec((0.0f64..1.0, 0u8..8), 0..6)) {
        let bytes = SMALL_BAG.with(|b| b.clone());
        let mut b = bytes[..((bytes.len() as f64 * cut) as usize).max(1)].to_vec();
        if flips.is_empty() && b.len() == bytes.len() {
            b.pop();
        }
        for (at, bit) in &flips {
            let i = ((b.len() as f64 * at) as usize).min(b.len() - 1);
            b[i] ^= 1 << bit;
        }
        let path = std::env::temp_dir().join(format!("navc_bag_prop_{}_{:?}.mcap", std::process::id(), std::thread::current().id()));
        std::fs::write(&path, &b).unwrap();
        match read_all(&path) {
            Ok(_) => {}
            Err(e) => prop_assert!(e.to_string().contains(&path.display().to_string()), "{e}"),
        }
        std::fs::remove_file(&path).unwrap();
    }
}

thread_local! {
    /// A 3 s flight bag's `.mcap`, made once per test thread.
    static SMALL_BAG: Vec<u8> = {
        let dir = tmp(&format!("small_{:?}", std::thread::current().id()));
        flight_bag(&dir, 3.0);
        let b = std::fs::read(mcap_file(&dir)).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        b
    };
}
