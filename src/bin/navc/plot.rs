//! `navc plot`: one self-contained HTML report (inline SVG, no script) of a flight: the error of
//! the corrected navigation against the truth with the published ±3σ, each source's innovations
//! and NIS against its gate, the mode timeline, rejections over time, and a summary table.
//! Everything is fed to `report::Flight` as ROS messages, whatever the input.

use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// `navc replay --out` output (JSON Lines of the pipeline's outputs).
    #[arg(long)]
    outputs: Option<PathBuf>,
    /// The simulator log the replay ran on (`navc simulate --out`): its truth and raw INS.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Received messages, one `{"topic": …, "t_rx_ns": …, "msg": {…}}` per line (what
    /// scripts/demo_monitor.py writes of the node's topics).
    #[arg(long)]
    messages: Option<PathBuf>,
    /// A rosbag2 bag (directory or .mcap; repeatable): its `/nav/corrected`, `/nav/error_estimate`,
    /// `/diagnostics`, `/sim/truth` and `/ins/solution` (a recording of the node, a `navc replay
    /// --out-bag` output, a `navc simulate --bag` flight).
    #[arg(long = "bag")]
    bags: Vec<PathBuf>,
    /// Read a topic of the bags under another name, as `navc replay --topic`.
    #[arg(long = "topic", value_name = "NODE_TOPIC=BAG_TOPIC")]
    topics: Vec<String>,
    /// The node's parameters the flight ran with (`--params`, `-p`, `--node-name`, as `navc
    /// replay`): the gate probabilities are taken from them; default: the node's defaults.
    #[command(flatten)]
    params: crate::params_cli::ParamArgs,
    /// The report (HTML; written to a temporary file and renamed when complete).
    #[arg(long)]
    out: PathBuf,
    /// Title of the report (default: from the inputs' names).
    #[arg(long)]
    title: Option<String>,
}

#[cfg(not(feature = "plot"))]
pub fn run(_: &PlotArgs) -> Result<(), ExitCode> {
    eprintln!("navc plot: this navc was built without the `plot` feature (cargo build --release --features plot)");
    Err(ExitCode::from(2))
}

#[cfg(feature = "plot")]
pub fn run(a: &PlotArgs) -> Result<(), ExitCode> {
    imp::run(a)
}

#[cfg(feature = "plot")]
mod imp {
    use super::PlotArgs;
    use nav_correction::fusion::Output;
    use nav_correction::report::{received, render, Flight, GateSettings};
    use nav_correction::sim::log::{LogReader, Record};
    use nav_correction::wire::convert;
    use std::io::BufRead;
    use std::path::{Path, PathBuf};
    use std::process::ExitCode;

    /// Frame ids of the messages built from pipeline types (as the node publishes them).
    const FRAME: &str = "map";

    /// Where a flight's messages come from. A rosbag2/MCAP reader adds its variant here and
    /// an arm in [`feed`].
    enum Source {
        /// `navc replay --out`: the pipeline's outputs, converted to messages by `wire::convert`.
        ReplayOutputs(PathBuf),
        /// `navc simulate --out`: truth and raw INS records, converted by `wire::convert`.
        SimLog(PathBuf),
        /// Received messages as JSON Lines (`report::received`).
        Messages(PathBuf),
        /// A rosbag2 bag, its topics read by type.
        #[cfg(feature = "bag")]
        Bag(PathBuf),
    }

    /// A bad input: exit code 2 and a message naming the file (and line).
    struct Bad(String);

    fn at(path: &Path, line: usize, e: impl std::fmt::Display) -> Bad {
        Bad(format!("{}:{line}: {e}", path.display()))
    }

    fn open(path: &Path) -> Result<std::io::BufReader<std::fs::File>, Bad> {
        std::fs::File::open(path).map(std::io::BufReader::new).map_err(|e| Bad(format!("{}: {e}", path.display())))
    }

    /// Lines of a JSON Lines file, numbered from 1, blank lines skipped.
    fn lines(path: &Path) -> Result<impl Iterator<Item = Result<(usize, String), Bad>> + '_, Bad> {
        let r = open(path)?;
        Ok(r.lines()
            .enumerate()
            .map(move |(i, l)| l.map(|l| (i + 1, l)).map_err(|e| at(path, i + 1, e)))
            .filter(|l| !matches!(l, Ok((_, s)) if s.trim().is_empty())))
    }

    /// A bag's messages into the flight; whether it held corrected navigation.
    #[cfg(feature = "bag")]
    fn feed_bag(path: &Path, remaps: &[String], flight: &mut Flight) -> Result<(String, bool), Bad> {
        use nav_correction::bag::read::{BagReader, Msg, Topics};
        let topics = Topics::with_remaps(remaps).map_err(|e| Bad(e.to_string()))?;
        let mut reader = BagReader::open(path, topics).map_err(|e| Bad(e.to_string()))?;
        let mut corrected = false;
        for item in reader.by_ref() {
            let item = item.map_err(|e| Bad(e.to_string()))?;
            let r = match &item.msg {
                Msg::Corrected(m) => {
                    corrected = true;
                    flight.push_corrected(m)
                }
                Msg::Estimate(m) => flight.push_estimate(m),
                Msg::Truth(m) => flight.push_truth(m),
                Msg::Ins(m) => flight.push_ins(m),
                Msg::Diagnostics(m) => flight.push_diagnostics(m),
                _ => Ok(()),
            };
            r.map_err(|e| Bad(format!("{}: message at receive time {} ns: {e}", path.display(), item.log_time_ns)))?;
        }
        let list: Vec<String> =
            reader.topics().iter().map(|(t, c)| format!("{t} {}{}", c.messages, if c.decoded { "" } else { " (not read)" })).collect();
        Ok((format!("{}: bag: {}", path.display(), list.join(", ")), corrected))
    }

    /// Feed one source to the flight; what was read, for the report's list of inputs, and
    /// whether it held corrected navigation.
    #[cfg_attr(not(feature = "bag"), allow(unused_variables))] // the bag source is `remaps`' user
    fn feed(source: &Source, remaps: &[String], flight: &mut Flight) -> Result<(String, bool), Bad> {
        let desc = match source {
            #[cfg(feature = "bag")]
            Source::Bag(path) => return feed_bag(path, remaps, flight),
            Source::ReplayOutputs(path) => {
                let (mut cor, mut est, mut modes) = (0usize, 0usize, 0usize);
                for l in lines(path)? {
                    let (n, text) = l?;
                    let o: Output = serde_json::from_str(&text).map_err(|e| at(path, n, format!("not a pipeline output: {e}")))?;
                    match &o {
                        Output::Corrected(c) => {
                            flight.push_corrected(&convert::corrected_msg(c, FRAME)).map_err(|e| at(path, n, e))?;
                            cor += 1;
                        }
                        Output::Estimate(e) => {
                            flight.push_estimate(&convert::estimate_msg(e, FRAME)).map_err(|e| at(path, n, e))?;
                            est += 1;
                        }
                        Output::Mode { t_s, mode, reason } => {
                            flight.push_mode(*t_s, convert::mode_name(*mode), reason);
                            modes += 1;
                        }
                        Output::Reset { .. } | Output::Notice { .. } => {}
                    }
                }
                if cor == 0 {
                    return Err(Bad(format!(
                        "{}: no corrected navigation (no line of kind \"corrected\"): not a `navc replay --out` file?",
                        path.display()
                    )));
                }
                format!("{}: navc replay outputs: {cor} corrected, {est} error estimates, {modes} mode events", path.display())
            }
            Source::SimLog(path) => {
                let reader = LogReader::open(path).map_err(|e| Bad(e.to_string()))?;
                let (mut truth, mut ins) = (0usize, 0usize);
                for (k, rec) in reader.enumerate() {
                    // the log's errors name the file and line; the conversions cannot fail
                    let rec = rec.map_err(|e| Bad(e.to_string()))?;
                    let r = match &rec {
                        Record::Truth { nav, errors } => {
                            truth += 1;
                            flight.push_truth(&convert::truth_msg(nav, errors, FRAME))
                        }
                        Record::Ins(i) => {
                            ins += 1;
                            flight.push_ins(&convert::ins_msg(i, FRAME))
                        }
                        _ => Ok(()),
                    };
                    // line k + 2: the header is line 1
                    r.map_err(|e| at(path, k + 2, e))?;
                }
                format!("{}: simulator log: {truth} truth, {ins} INS records", path.display())
            }
            Source::Messages(path) => {
                let mut taken = std::collections::BTreeMap::<String, usize>::new();
                for l in lines(path)? {
                    let (n, text) = l?;
                    match received::push_line(flight, &text).map_err(|e| at(path, n, e))? {
                        received::Taken::Message(t) => *taken.entry(t.to_string()).or_default() += 1,
                        received::Taken::Skipped(t) => *taken.entry(format!("{t} (not read)")).or_default() += 1,
                    }
                }
                if !taken.contains_key("/nav/corrected") {
                    return Err(Bad(format!("{}: no corrected navigation (no /nav/corrected line)", path.display())));
                }
                let list: Vec<String> = taken.iter().map(|(t, n)| format!("{t} {n}")).collect();
                format!("{}: received messages: {}", path.display(), list.join(", "))
            }
        };
        Ok((desc, !matches!(source, Source::SimLog(_))))
    }

    /// The gates of the node's parameters (its own file, `-p`), or of its defaults.
    fn gates(params: &crate::params_cli::ParamArgs) -> Result<GateSettings, Bad> {
        let settings = crate::params_cli::node_settings(params).map_err(Bad)?;
        let origin = if params.is_empty() {
            "the node's defaults (no --params given)".to_string()
        } else {
            format!("the node's parameters ({})", params.params.join(", "))
        };
        Ok(GateSettings::from_config(settings.filter, origin))
    }

    pub fn run(a: &PlotArgs) -> Result<(), ExitCode> {
        let fail = |code: u8, msg: String| {
            eprintln!("navc plot: {msg}");
            ExitCode::from(code)
        };
        let mut sources = Vec::new();
        if let Some(p) = &a.outputs {
            sources.push(Source::ReplayOutputs(p.clone()));
        }
        if let Some(p) = &a.log {
            sources.push(Source::SimLog(p.clone()));
        }
        if let Some(p) = &a.messages {
            sources.push(Source::Messages(p.clone()));
        }
        #[cfg(feature = "bag")]
        sources.extend(a.bags.iter().cloned().map(Source::Bag));
        #[cfg(not(feature = "bag"))]
        if !a.bags.is_empty() {
            return Err(fail(2, "--bag: this navc was built without the `bag` feature".into()));
        }
        if a.outputs.is_some() && a.messages.is_some() {
            // both carry the corrected navigation: one flight's outputs would be counted twice
            return Err(fail(2, "give --outputs or --messages, not both".into()));
        }
        if a.outputs.is_none() && a.messages.is_none() && a.bags.is_empty() {
            return Err(fail(2, "give --outputs (a navc replay output), --messages (received messages) or --bag".into()));
        }
        let mut flight = Flight::default();
        flight.gates = gates(&a.params).map_err(|b| fail(2, b.0))?;
        let mut inputs = Vec::new();
        let mut with_corrected = Vec::new();
        for s in &sources {
            let (desc, corrected) = feed(s, &a.topics, &mut flight).map_err(|b| fail(2, b.0))?;
            if corrected {
                with_corrected.push(desc.split(": ").next().unwrap_or("").to_string());
            }
            inputs.push(desc);
        }
        match with_corrected.len() {
            0 => return Err(fail(2, "no input holds corrected navigation (/nav/corrected or a navc replay output)".into())),
            1 => {}
            // one flight's outputs would be counted twice
            _ => return Err(fail(2, format!("more than one input holds corrected navigation ({}): give one", with_corrected.join(", ")))),
        }
        flight.finish();
        inputs.push(format!("gate probabilities: {}", flight.gates.origin));
        let title = a.title.clone().unwrap_or_else(|| {
            let name = a.outputs.as_ref().or(a.messages.as_ref()).or(a.bags.first()).map(|p| p.display().to_string()).unwrap_or_default();
            format!("nav_correction flight report — {name}")
        });
        let report = render::html(&flight, &render::Meta { title, inputs }).map_err(|e| fail(1, e.to_string()))?;
        let name = a.out.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_else(|| "report.html".into());
        // a device or pipe (/dev/null) is written directly: renaming over it would replace it
        if a.out.exists() && !a.out.is_file() {
            std::fs::write(&a.out, &report.html).map_err(|e| fail(1, format!("{}: {e}", a.out.display())))?;
        } else {
            let tmp = a.out.with_file_name(format!(".{name}.partial"));
            std::fs::write(&tmp, &report.html).map_err(|e| fail(1, format!("{}: {e}", tmp.display())))?;
            std::fs::rename(&tmp, &a.out).map_err(|e| fail(1, format!("{}: {e}", a.out.display())))?;
        }
        let s = flight.summary();
        eprintln!(
            "navc plot: {} figures, {:.0} kB → {}; horizontal velocity error RMS after {:.0} s: raw INS {:.4} m/s, corrected {:.4} m/s",
            report.figures,
            report.html.len() as f64 / 1e3,
            a.out.display(),
            s.settle_s,
            s.velocity_rms_mps.raw,
            s.velocity_rms_mps.corrected
        );
        Ok(())
    }
}
