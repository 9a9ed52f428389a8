#![cfg(feature = "plot")]
//! `navc plot` end to end: a simulated flight through `navc replay`, then the report — one
//! self-contained HTML page whose summary agrees with what the replay printed — and the same
//! flight as received messages; bad inputs are named (file and line) with exit code 2.

use nav_correction::fusion::Output;
use nav_correction::sim::log::{LogReader, Record};
use nav_correction::wire::convert;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn navc(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_navc")).args(args).output().expect("navc runs")
}

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("navc_plot_report_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 120 s manoeuvres flight, its replay, and what the replay printed.
struct Fixture {
    log: PathBuf,
    outputs: PathBuf,
    replay_stderr: String,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let d = dir();
        let (log, outputs) = (d.join("flight.jsonl"), d.join("outputs.jsonl"));
        let scenario = format!("{}/config/scenarios/manoeuvres.yaml", env!("CARGO_MANIFEST_DIR"));
        let o = navc(&["simulate", "--scenario", &scenario, "--duration", "120", "--out", s(&log)]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let o = navc(&["replay", "--log", s(&log), "--out", s(&outputs)]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        Fixture { log, outputs, replay_stderr: String::from_utf8_lossy(&o.stderr).to_string() }
    })
}

/// The number after `key` up to the next space ("… corrected 0.0031 m/s" → "0.0031").
fn after<'a>(text: &'a str, key: &str) -> &'a str {
    let i = text.find(key).unwrap_or_else(|| panic!("`{key}` not in {text}")) + key.len();
    text[i..].split_whitespace().next().unwrap()
}

/// The text of the table cell with id `id`.
fn cell<'a>(html: &'a str, id: &str) -> &'a str {
    let key = format!("id=\"{id}\">");
    let i = html.find(&key).unwrap_or_else(|| panic!("no cell {id}")) + key.len();
    &html[i..i + html[i..].find('<').unwrap()]
}

fn plot(args: &[&str], out: &Path) -> (String, String) {
    let mut a = vec!["plot"];
    a.extend_from_slice(args);
    a.extend_from_slice(&["--out", s(out)]);
    let o = navc(&a);
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{stderr}");
    (std::fs::read_to_string(out).unwrap(), stderr)
}

fn self_contained(html: &str) {
    let rest = html.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
    assert!(!rest.contains("http://") && !rest.contains("https://"), "an external reference");
    assert!(!rest.contains("<script") && !rest.contains("<link") && !rest.contains("<img"), "scripts or linked assets");
}

#[test]
fn a_replay_becomes_one_self_contained_report_with_the_replays_rms() {
    let f = fixture();
    let out = dir().join("report.html");
    let (html, stderr) = plot(&["--outputs", s(&f.outputs), "--log", s(&f.log), "--title", "plot test <flight>"], &out);
    self_contained(&html);
    assert!(html.contains("plot test &lt;flight&gt;"), "the title is escaped");
    // one <svg> per figure: velocity, position, one per aid source (GNSS velocity and DISS fused
    // here), the mode timeline, rejections
    let figures = html.matches("<figure").count();
    assert_eq!(html.matches("<svg").count(), figures);
    assert_eq!(figures, 6, "{figures} figures");
    assert!(stderr.contains("6 figures"), "{stderr}");
    for source in ["gnss_velocity", "diss"] {
        assert!(html.contains(&format!("{source}: NIS (log scale)")), "{source}'s NIS panel");
    }
    // the summary's RMS is the replay's, to the printed digits
    let r = &f.replay_stderr;
    assert_eq!(cell(&html, "vel-rms-corrected"), after(r, "corrected"), "{r}");
    assert_eq!(cell(&html, "vel-rms-raw"), after(r, "raw INS"), "{r}");
    assert!(html.contains("GNSS velocity fused"), "a mode reason in the timeline's table");
}

/// The same flight as the messages the node would publish, one received-message line each.
fn messages_of(f: &Fixture, path: &Path) {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut line = |topic: &str, msg: serde_json::Value| {
        writeln!(w, "{}", serde_json::json!({"topic": topic, "t_rx_ns": 0, "msg": msg})).unwrap();
    };
    for rec in LogReader::open(&f.log).unwrap() {
        match rec.unwrap() {
            Record::Truth { nav, errors } => line("/sim/truth", serde_json::to_value(convert::truth_msg(&nav, &errors, "map")).unwrap()),
            Record::Ins(i) => line("/ins/solution", serde_json::to_value(convert::ins_msg(&i, "map")).unwrap()),
            _ => {}
        }
    }
    for l in std::fs::read_to_string(&f.outputs).unwrap().lines() {
        match serde_json::from_str::<Output>(l).unwrap() {
            Output::Corrected(c) => line("/nav/corrected", serde_json::to_value(convert::corrected_msg(&c, "map")).unwrap()),
            // q_hat and overload are NaN for Kalman: written as null, read back as NaN
            Output::Estimate(e) => line("/nav/error_estimate", serde_json::to_value(convert::estimate_msg(&e, "map")).unwrap()),
            _ => {}
        }
    }
    line("/clock", serde_json::json!({"clock": {"sec": 1, "nanosec": 0}}));
}

#[test]
fn received_messages_give_the_same_summary_as_the_replay() {
    let f = fixture();
    let msgs = dir().join("received.jsonl");
    messages_of(f, &msgs);
    let (html, stderr) = plot(&["--messages", s(&msgs)], &dir().join("received.html"));
    self_contained(&html);
    assert_eq!(cell(&html, "vel-rms-corrected"), after(&f.replay_stderr, "corrected"));
    assert_eq!(cell(&html, "vel-rms-raw"), after(&f.replay_stderr, "raw INS"));
    assert!(html.contains("/clock (not read) 1"), "an unread topic is listed");
    // without the pipeline's mode events the timeline comes from the estimates, with reasons
    assert!(html.contains("mode changes between error estimates"), "{stderr}");
    assert!(html.contains("GNSS velocity fused"));
}

fn fails(args: &[&str]) -> String {
    let o = navc(args);
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

#[test]
fn bad_inputs_are_named_by_file_and_line_with_exit_code_2() {
    let f = fixture();
    let d = dir();
    let out = d.join("bad.html");
    let missing = d.join("no_such_outputs.jsonl");
    let e = fails(&["plot", "--outputs", s(&missing), "--out", s(&out)]);
    assert!(e.contains(s(&missing)), "{e}");
    let e = fails(&["plot", "--outputs", s(&f.outputs), "--log", s(&d.join("no_such_log.jsonl")), "--out", s(&out)]);
    assert!(e.contains("no_such_log.jsonl"), "{e}");
    // a line cut in half
    let text = std::fs::read_to_string(&f.outputs).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let truncated = d.join("truncated.jsonl");
    std::fs::write(&truncated, format!("{}\n{}\n{}", lines[0], lines[1], &lines[2][..lines[2].len() / 2])).unwrap();
    let e = fails(&["plot", "--outputs", s(&truncated), "--out", s(&out)]);
    assert!(e.contains(&format!("{}:3:", truncated.display())), "{e}");
    // outputs without corrected navigation
    let none = d.join("no_corrected.jsonl");
    let est: Vec<&str> = lines.iter().copied().filter(|l| !l.contains("\"kind\":\"corrected\"")).take(50).collect();
    assert!(!est.is_empty());
    std::fs::write(&none, est.join("\n")).unwrap();
    let e = fails(&["plot", "--outputs", s(&none), "--out", s(&out)]);
    assert!(e.contains(s(&none)) && e.contains("no corrected navigation"), "{e}");
    // a received-messages line that does not fit its topic's message
    let bad_msg = d.join("bad_messages.jsonl");
    std::fs::write(&bad_msg, "{\"topic\": \"/nav/corrected\", \"msg\": {\"header\": 1}}\n").unwrap();
    let e = fails(&["plot", "--messages", s(&bad_msg), "--out", s(&out)]);
    assert!(e.contains(&format!("{}:1:", bad_msg.display())) && e.contains("CorrectedNavigation"), "{e}");
    let e = fails(&["plot", "--outputs", s(&f.outputs), "--messages", s(&bad_msg), "--out", s(&out)]);
    assert!(e.contains("not both"), "{e}");
    assert!(!out.exists(), "nothing written on bad input");
}
