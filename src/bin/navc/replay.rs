//! `navc replay`: a recorded flight (the simulator's JSON Lines log, or a rosbag2 MCAP bag)
//! through the pipeline the node uses, its outputs written as they come (JSON Lines and/or a
//! bag of the node's output topics), and a summary of the error against the truth when the
//! recording has it.

use nav_correction::fusion::{Input, Output, Pipeline, Step};
use nav_correction::params::settings::NodeSettings;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// Simulator log (`navc simulate --out`, JSON Lines).
    #[arg(long, required_unless_present = "bag", conflicts_with = "bag")]
    log: Option<PathBuf>,
    /// A rosbag2 bag: its directory (metadata.yaml + .mcap files) or one .mcap file. The node's
    /// input topics are read by type, in receive-time order; other topics are counted.
    #[arg(long)]
    bag: Option<PathBuf>,
    /// Read one of the node's topics under the bag's name for it, like the node's `-r`:
    /// `--topic /ins/solution=/my_ins/solution` (repeatable).
    #[arg(long = "topic", value_name = "NODE_TOPIC=BAG_TOPIC")]
    topics: Vec<String>,
    /// The node's parameters (`--params`, `-p`, `--node-name`); default: all defaults.
    #[command(flatten)]
    params: crate::params_cli::ParamArgs,
    /// Output (JSON Lines: corrected navigation, error estimates, mode changes).
    #[arg(long, required_unless_present = "out_bag")]
    out: Option<PathBuf>,
    /// End as the node ends: what is still inside the fusion horizon when the recording ends
    /// (aids of the last `filter.max_latency_s`) is not fused. Default: it is (the replay's last
    /// error estimates go beyond the node's). `scripts/check_replay.sh` replays this way.
    #[arg(long)]
    no_flush: bool,
    /// Output bag (a directory): the node's output topics `/nav/corrected`, `/nav/odometry`,
    /// `/nav/error_estimate`, `/diagnostics` (1 Hz) and `/rosout` (mode changes, restarts).
    #[arg(long)]
    out_bag: Option<PathBuf>,
}

fn replay_fail(code: u8, msg: String) -> ExitCode {
    eprintln!("navc replay: {msg}");
    ExitCode::from(code)
}

pub fn run(a: &ReplayArgs) -> Result<(), ExitCode> {
    let settings = replay_config(&a.params)?;
    let mut pipe = Pipeline::new(settings.filter.clone()).map_err(|e| replay_fail(2, e.to_string()))?;
    let mut sinks = Sinks::open(a, &settings)?;
    let mut score = VelocityScore::default();
    let source = match (&a.log, &a.bag) {
        (Some(log), _) => {
            let reader = nav_correction::sim::log::LogReader::open(log).map_err(|e| replay_fail(2, e.to_string()))?;
            play_log(reader, &mut pipe, &mut sinks, &mut score, !a.no_flush)?;
            log.display().to_string()
        }
        (None, Some(bag)) => {
            bag_source::play(bag, &a.topics, &mut pipe, &mut sinks, &mut score, !a.no_flush)?;
            bag.display().to_string()
        }
        (None, None) => return Err(replay_fail(2, "give --log or --bag".into())),
    };
    sinks.finish()?;
    print_replay_summary(&pipe, &source, &score);
    Ok(())
}

/// The settings nav_correction_node would run with `--params`/`-p`, or the defaults.
fn replay_config(params: &crate::params_cli::ParamArgs) -> Result<NodeSettings, ExitCode> {
    crate::params_cli::node_settings(params).map_err(|e| replay_fail(2, e))
}

/// Where the outputs go: JSON Lines, a bag, or both.
struct Sinks {
    jsonl: Option<(PathBuf, PathBuf, std::io::BufWriter<std::fs::File>)>,
    #[cfg(feature = "bag")]
    bag: Option<bag_sink::OutBag>,
}

impl Sinks {
    #[cfg_attr(not(feature = "bag"), allow(unused_variables))] // the bag sink is the parameter's user
    fn open(a: &ReplayArgs, settings: &NodeSettings) -> Result<Sinks, ExitCode> {
        let jsonl = match &a.out {
            Some(out) => {
                // a device or pipe (/dev/null) is written directly: renaming over it would replace it
                let special = out.exists() && !out.is_file();
                let tmp = if special { out.clone() } else { out.with_extension("partial") };
                let file = std::fs::File::create(&tmp).map_err(|e| replay_fail(1, format!("{}: {e}", tmp.display())))?;
                Some((out.clone(), tmp, std::io::BufWriter::new(file)))
            }
            None => None,
        };
        #[cfg(feature = "bag")]
        let bag = match &a.out_bag {
            Some(dir) => Some(bag_sink::OutBag::create(dir, settings).map_err(|e| replay_fail(1, e.to_string()))?),
            None => None,
        };
        #[cfg(not(feature = "bag"))]
        if a.out_bag.is_some() {
            return Err(replay_fail(2, "--out-bag: this navc was built without the `bag` feature".into()));
        }
        Ok(Sinks {
            jsonl,
            #[cfg(feature = "bag")]
            bag,
        })
    }

    /// One input's outputs, received at `log_time_ns`; each corrected output is scored first.
    #[cfg_attr(not(feature = "bag"), allow(unused_variables))] // the bag sink is the parameter's user
    fn outputs(&mut self, log_time_ns: u64, outs: impl IntoIterator<Item = Output>, score: &mut VelocityScore) -> Result<(), ExitCode> {
        use std::io::Write;
        for o in outs {
            if let Output::Corrected(c) = &o {
                score.add(c.t_s, &c.vel_enu_mps);
            }
            if let Some((_, _, w)) = &mut self.jsonl {
                serde_json::to_writer(&mut *w, &o).map_err(|e| replay_fail(1, e.to_string()))?;
                w.write_all(b"\n").map_err(|e| replay_fail(1, e.to_string()))?;
            }
            #[cfg(feature = "bag")]
            if let Some(b) = &mut self.bag {
                b.output(log_time_ns, &o).map_err(|e| replay_fail(1, e.to_string()))?;
            }
        }
        Ok(())
    }

    /// After each input: the bag's `/diagnostics` when a period has passed.
    #[cfg_attr(not(feature = "bag"), allow(unused_variables))] // the bag sink is the parameter's user
    fn after_input(&mut self, log_time_ns: u64, pipe: &Pipeline) -> Result<(), ExitCode> {
        #[cfg(feature = "bag")]
        if let Some(b) = &mut self.bag {
            b.diagnostics(log_time_ns, pipe).map_err(|e| replay_fail(1, e.to_string()))?;
        }
        Ok(())
    }

    fn finish(self) -> Result<(), ExitCode> {
        use std::io::Write;
        if let Some((out, tmp, mut w)) = self.jsonl {
            w.flush().map_err(|e| replay_fail(1, e.to_string()))?;
            drop(w);
            if tmp != out {
                std::fs::rename(&tmp, &out).map_err(|e| replay_fail(1, e.to_string()))?;
            }
        }
        #[cfg(feature = "bag")]
        if let Some(b) = self.bag {
            b.finish().map_err(|e| replay_fail(1, e.to_string()))?;
        }
        Ok(())
    }
}

/// An input through the pipeline, its outputs to the sinks.
fn feed(
    input: Input,
    log_time_ns: u64,
    pipe: &mut Pipeline,
    step: &mut Step,
    sinks: &mut Sinks,
    score: &mut VelocityScore,
) -> Result<(), ExitCode> {
    if let Input::Ins(i) = &input {
        score.ins_vel.push_back((i.t_s, i.vel_enu_mps));
    }
    step.verdicts.clear();
    pipe.push_into(input, step);
    sinks.outputs(log_time_ns, step.outputs.drain(..), score)?;
    sinks.after_input(log_time_ns, pipe)
}

/// Every record of the log through the pipeline, in the log's (arrival) order; a record's
/// receive time is its stamp, a GNSS velocity's its release time.
fn play_log(
    reader: nav_correction::sim::log::LogReader,
    pipe: &mut Pipeline,
    sinks: &mut Sinks,
    score: &mut VelocityScore,
    flush: bool,
) -> Result<(), ExitCode> {
    use nav_correction::sim::log::Record;
    // one step buffer for the whole replay: no allocation per input
    let mut step = Step::default();
    let mut arrival_ns = 0u64;
    for rec in reader {
        let rec = rec.map_err(|e| replay_fail(2, e.to_string()))?;
        arrival_ns = arrival_ns.max(rec.arrival_ns());
        if let Record::Truth { nav, .. } = &rec {
            score.truth.push_back((nav.t_s, nav.vel_enu_mps));
            continue;
        }
        let Some(input) = rec.input() else { continue };
        feed(input, arrival_ns, pipe, &mut step, sinks, score)?;
    }
    finish(pipe, arrival_ns, sinks, score, flush)
}

/// The end of the recording: the horizon flushed (or left, as the node leaves it).
fn finish(pipe: &mut Pipeline, last_ns: u64, sinks: &mut Sinks, score: &mut VelocityScore, flush: bool) -> Result<(), ExitCode> {
    if flush {
        let outs = pipe.flush().outputs;
        sinks.outputs(last_ns, outs, score)?;
    }
    Ok(())
}

/// `--bag`.
#[cfg(feature = "bag")]
mod bag_source {
    use super::*;
    use nav_correction::bag::read::{BagReader, Msg, Topics};

    pub(super) fn play(
        path: &std::path::Path,
        remaps: &[String],
        pipe: &mut Pipeline,
        sinks: &mut Sinks,
        score: &mut VelocityScore,
        flush: bool,
    ) -> Result<(), ExitCode> {
        let topics = Topics::with_remaps(remaps).map_err(|e| replay_fail(2, e.to_string()))?;
        let mut reader = BagReader::open(path, topics.clone()).map_err(|e| replay_fail(2, e.to_string()))?;
        let mut step = Step::default();
        let mut last_ns = 0;
        for item in reader.by_ref() {
            let item = item.map_err(|e| replay_fail(2, e.to_string()))?;
            last_ns = item.log_time_ns;
            if let Msg::Truth(t) = &item.msg {
                score.truth.push_back((t.header.stamp.as_secs_f64(), [t.velocity.x, t.velocity.y, t.velocity.z]));
                continue;
            }
            let Some(input) = item.msg.input() else { continue };
            feed(input, item.log_time_ns, pipe, &mut step, sinks, score)?;
        }
        finish(pipe, last_ns, sinks, score, flush)?;
        report_topics(&reader, &topics);
        Ok(())
    }

    /// What the bag held: each topic, its type and count, and whether it was read.
    fn report_topics(reader: &BagReader, topics: &Topics) {
        let ins = topics.name(nav_correction::bag::read::Kind::Ins);
        if !reader.topics().contains_key(ins) {
            eprintln!("navc replay: warning: the bag has no `{ins}` (the INS solution): nothing was corrected; remap it with --topic /ins/solution=NAME");
        }
        for (name, t) in reader.topics() {
            let how = if t.decoded { "read" } else { "not used" };
            eprintln!("  topic {name:<28} {:<48} {:>8} messages  {how}", t.type_name, t.messages);
        }
        if reader.out_of_order() > 0 {
            eprintln!(
                "navc replay: {} messages were more than {} s out of receive-time order in the bag; fed in file order",
                reader.out_of_order(),
                nav_correction::bag::read::REORDER_WINDOW_NS as f64 * 1e-9
            );
        }
    }
}

#[cfg(not(feature = "bag"))]
mod bag_source {
    use super::*;
    pub(super) fn play(
        _: &std::path::Path,
        _: &[String],
        _: &mut Pipeline,
        _: &mut Sinks,
        _: &mut VelocityScore,
        _: bool,
    ) -> Result<(), ExitCode> {
        Err(replay_fail(2, "--bag: this navc was built without the `bag` feature".into()))
    }
}

/// `--out-bag`: the outputs as the node publishes them.
#[cfg(feature = "bag")]
mod bag_sink {
    use nav_correction::bag::write::{BagWriter, Qos, TopicId};
    use nav_correction::bag::BagError;
    use nav_correction::fusion::{Output, Pipeline};
    use nav_correction::wire::msg::{DiagnosticArray, DiagnosticStatus, KeyValue, Log, Time};
    use nav_correction::wire::outputs::{OutMsg, OutputMessages};
    use nav_correction::wire::{convert, msg};

    /// `/diagnostics` period, ns of receive time (the node's `diagnostics_period_s` default).
    const DIAGNOSTICS_PERIOD_NS: u64 = 1_000_000_000;
    const NAME: &str = "navc replay";

    pub(super) struct OutBag {
        w: BagWriter,
        messages: OutputMessages,
        corrected: TopicId,
        odometry: TopicId,
        estimate: TopicId,
        diagnostics: TopicId,
        rosout: TopicId,
        next_diagnostics_ns: Option<u64>,
        buf: Vec<OutMsg>,
    }

    impl OutBag {
        pub(super) fn create(dir: &std::path::Path, s: &nav_correction::params::settings::NodeSettings) -> Result<OutBag, BagError> {
            let mut w = BagWriter::create(dir)?;
            Ok(OutBag {
                corrected: w.add_topic::<msg::CorrectedNavigation>("/nav/corrected", Qos::NODE)?,
                odometry: w.add_topic::<msg::Odometry>("/nav/odometry", Qos::NODE)?,
                estimate: w.add_topic::<msg::ErrorEstimate>("/nav/error_estimate", Qos::NODE)?,
                diagnostics: w.add_topic::<DiagnosticArray>("/diagnostics", Qos::NODE)?,
                rosout: w.add_topic::<Log>("/rosout", Qos::NODE)?,
                w,
                messages: OutputMessages::new(&s.frame_id, &s.child_frame_id, nav_correction::bag::read::Kind::Ins.topic()),
                next_diagnostics_ns: None,
                buf: Vec::new(),
            })
        }

        pub(super) fn output(&mut self, log_time_ns: u64, o: &Output) -> Result<(), BagError> {
            let mut buf = std::mem::take(&mut self.buf);
            self.messages.messages(o, |m| buf.push(m));
            for m in buf.drain(..) {
                match m {
                    OutMsg::Corrected(c) => self.w.write(self.corrected, log_time_ns, &c)?,
                    OutMsg::Odometry(c) => self.w.write(self.odometry, log_time_ns, &c)?,
                    OutMsg::Estimate(c) => self.w.write(self.estimate, log_time_ns, &c)?,
                    OutMsg::Log { level, text } => {
                        let stamp = stamp_of(log_time_ns);
                        let line = Log {
                            stamp,
                            level,
                            name: NAME.into(),
                            msg: text,
                            file: file!().into(),
                            function: "replay".into(),
                            line: line!(),
                        };
                        self.w.write(self.rosout, log_time_ns, &line)?
                    }
                }
            }
            self.buf = buf;
            Ok(())
        }

        /// Each aid's health and counters, once per period of receive time.
        pub(super) fn diagnostics(&mut self, log_time_ns: u64, pipe: &Pipeline) -> Result<(), BagError> {
            let next = *self.next_diagnostics_ns.get_or_insert(log_time_ns + DIAGNOSTICS_PERIOD_NS);
            if log_time_ns < next {
                return Ok(());
            }
            self.next_diagnostics_ns = Some(next + DIAGNOSTICS_PERIOD_NS * ((log_time_ns - next) / DIAGNOSTICS_PERIOD_NS + 1));
            let autonomous = pipe.mode() == nav_correction::fusion::Mode::Autonomous;
            let mut status: Vec<DiagnosticStatus> = pipe
                .aid_statuses()
                .filter(|a| a.enabled)
                .map(|a| {
                    let standby = a.id == nav_correction::aid::AidId::Precession && !autonomous;
                    let (health, message) = a.health(standby, pipe.estimate_time_s());
                    let level = match health {
                        nav_correction::aid::AidHealth::Ok => DiagnosticStatus::OK,
                        nav_correction::aid::AidHealth::Warn => DiagnosticStatus::WARN,
                        nav_correction::aid::AidHealth::Stale => DiagnosticStatus::STALE,
                    };
                    let values = a.key_values().into_iter().map(|(key, value)| KeyValue { key, value }).collect();
                    DiagnosticStatus { level, name: format!("{NAME}: aid {}", a.name), message, hardware_id: a.name.into(), values }
                })
                .collect();
            let c = pipe.counters();
            let values = [
                ("estimator", pipe.estimator_name()),
                ("mode", convert::mode_name(pipe.mode()).to_string()),
                ("accepted", c.accepted.to_string()),
                ("late", c.late.to_string()),
                ("rejected_input", c.rejected_input.to_string()),
                ("duplicates", c.duplicates.to_string()),
                ("time_outliers", c.time_outliers.to_string()),
                ("clock_ahead", c.clock_ahead.to_string()),
                ("refused_steps", c.refused_steps.to_string()),
                ("resets", c.resets.to_string()),
            ];
            let level = status
                .iter()
                .map(|s| if s.level == DiagnosticStatus::STALE { DiagnosticStatus::OK } else { s.level })
                .max()
                .unwrap_or(DiagnosticStatus::OK);
            status.push(DiagnosticStatus {
                level,
                name: format!("{NAME}: filter"),
                message: format!("{} in {} mode (the worst aid's level)", pipe.estimator_name(), convert::mode_name(pipe.mode())),
                hardware_id: String::new(),
                values: values.into_iter().map(|(k, v)| KeyValue { key: k.into(), value: v }).collect(),
            });
            let d = DiagnosticArray { header: msg::Header { stamp: stamp_of(log_time_ns), frame_id: String::new() }, status };
            self.w.write(self.diagnostics, log_time_ns, &d)
        }

        pub(super) fn finish(self) -> Result<u64, BagError> {
            self.w.finish()
        }
    }

    fn stamp_of(ns: u64) -> Time {
        Time { sec: (ns / 1_000_000_000).min(i32::MAX as u64) as i32, nanosec: (ns % 1_000_000_000) as u32 }
    }
}

/// Horizontal velocity error of the raw INS and of the corrected output against the truth, at
/// the stamps all three share after the first 60 s.
#[derive(Default)]
struct VelocityScore {
    /// (stamp, ENU velocity) not yet matched, oldest first.
    truth: std::collections::VecDeque<(f64, [f64; 3])>,
    ins_vel: std::collections::VecDeque<(f64, [f64; 3])>,
    raw_sq: f64,
    cor_sq: f64,
    n: u64,
}

impl VelocityScore {
    /// A corrected velocity at `t_s`: the older truth and INS samples are dropped, a matching
    /// pair scored.
    #[allow(clippy::needless_range_loop)] // the two axes of three, as the score has always summed them
    fn add(&mut self, t_s: f64, vel_enu_mps: &[f64; 3]) {
        while self.truth.front().is_some_and(|t| t.0 < t_s - 1e-9) {
            self.truth.pop_front();
        }
        while self.ins_vel.front().is_some_and(|t| t.0 < t_s - 1e-9) {
            self.ins_vel.pop_front();
        }
        if let (Some(t), Some(i)) = (self.truth.front(), self.ins_vel.front()) {
            if (t.0 - t_s).abs() < 1e-9 && t_s > 60.0 {
                for k in 0..2 {
                    self.raw_sq += (i.1[k] - t.1[k]).powi(2);
                    self.cor_sq += (vel_enu_mps[k] - t.1[k]).powi(2);
                }
                self.n += 1;
            }
        }
    }

    /// RMS per axis of a sum of squares over both axes.
    fn rms(&self, s: f64) -> f64 {
        if self.n > 0 {
            (s / (2 * self.n) as f64).sqrt()
        } else {
            f64::NAN
        }
    }
}

/// The replay's summary on stderr: velocity error, input counters, and each aid's line.
fn print_replay_summary(pipe: &nav_correction::fusion::Pipeline, source: &str, score: &VelocityScore) {
    let c = pipe.counters();
    eprintln!(
        "navc replay: {} ({}): horizontal velocity error RMS after 60 s: raw INS {:.4} m/s, corrected {:.4} m/s; inputs {} accepted, {} late, {} rejected, {} duplicates, {} time outliers, {} clock ahead; {} refused steps, {} resets",
        pipe.estimator_name(),
        source,
        score.rms(score.raw_sq),
        score.rms(score.cor_sq),
        c.accepted,
        c.late,
        c.rejected_input,
        c.duplicates,
        c.time_outliers,
        c.clock_ahead,
        c.refused_steps,
        c.resets
    );
    for s in pipe.aid_statuses().filter(|s| s.received > 0) {
        eprintln!(
            "  {:<14} received {:>7}  fused {:>7} ({:.2} %)  gated {:>5}  invalid {:>5}  late {:>5}  duplicate {:>4}  clock ahead {:>4}  refused {:>4}  floored {:>5}  lock-out recoveries {}",
            s.name,
            s.received,
            s.fused,
            100.0 * s.fused as f64 / s.received as f64,
            s.rejected_gate,
            s.rejected_invalid,
            s.late,
            s.duplicate,
            s.clock_ahead,
            s.refused,
            s.floored,
            s.gate_resets
        );
    }
}
