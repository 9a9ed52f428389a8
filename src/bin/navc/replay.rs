//! `navc replay`: a recorded flight through the pipeline the node uses, its outputs written as
//! they come, and a summary of the error against the truth when the recording has it.

use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// Simulator log (`navc simulate --out`).
    #[arg(long)]
    log: std::path::PathBuf,
    /// The node's parameters (`--params`, `-p`, `--node-name`); default: all defaults.
    #[command(flatten)]
    params: crate::params_cli::ParamArgs,
    /// Output (JSON Lines: corrected navigation, error estimates, mode changes).
    #[arg(long)]
    out: std::path::PathBuf,
}

fn replay_fail(code: u8, msg: String) -> ExitCode {
    eprintln!("navc replay: {msg}");
    ExitCode::from(code)
}

pub fn run(a: &ReplayArgs) -> Result<(), ExitCode> {
    use nav_correction::fusion::Pipeline;
    use nav_correction::sim::log::LogReader;
    use std::io::Write;
    let cfg = replay_config(&a.params)?;
    let reader = LogReader::open(&a.log).map_err(|e| replay_fail(2, e.to_string()))?;
    let mut pipe = Pipeline::new(cfg).map_err(|e| replay_fail(2, e.to_string()))?;
    let tmp = a.out.with_extension("partial");
    let file = std::fs::File::create(&tmp).map_err(|e| replay_fail(1, format!("{}: {e}", tmp.display())))?;
    let mut w = std::io::BufWriter::new(file);
    let mut score = VelocityScore::default();
    play(reader, &mut pipe, &mut w, &mut score)?;
    w.flush().map_err(|e| replay_fail(1, e.to_string()))?;
    drop(w);
    std::fs::rename(&tmp, &a.out).map_err(|e| replay_fail(1, e.to_string()))?;
    print_replay_summary(&pipe, &a.log, &score);
    Ok(())
}

/// The pipeline nav_correction_node would run with `--params`/`-p`, or the defaults.
fn replay_config(params: &crate::params_cli::ParamArgs) -> Result<nav_correction::fusion::PipelineConfig, ExitCode> {
    crate::params_cli::pipeline_config(params).map_err(|e| replay_fail(2, e))
}

/// Every record of the log through the pipeline, its outputs written as they come (and the
/// flush's at the end); truth and INS velocities go to the score.
fn play(
    reader: nav_correction::sim::log::LogReader,
    pipe: &mut nav_correction::fusion::Pipeline,
    w: &mut impl std::io::Write,
    score: &mut VelocityScore,
) -> Result<(), ExitCode> {
    use nav_correction::fusion::Input;
    use nav_correction::sim::log::Record;
    // one step buffer for the whole replay: no allocation per input
    let mut step = nav_correction::fusion::Step::default();
    for rec in reader {
        let rec = rec.map_err(|e| replay_fail(2, e.to_string()))?;
        if let Record::Truth { nav, .. } = &rec {
            score.truth.push_back((nav.t_s, nav.vel_enu_mps));
            continue;
        }
        let Some(input) = rec.input() else { continue };
        if let Input::Ins(i) = &input {
            score.ins_vel.push_back((i.t_s, i.vel_enu_mps));
        }
        step.verdicts.clear();
        pipe.push_into(input, &mut step);
        write_outputs(w, step.outputs.drain(..), score).map_err(|e| replay_fail(1, e))?;
    }
    let outs = pipe.flush().outputs;
    write_outputs(w, outs, score).map_err(|e| replay_fail(1, e))
}

/// Outputs as JSON Lines; each corrected output is scored against the truth first.
fn write_outputs(
    w: &mut impl std::io::Write,
    outs: impl IntoIterator<Item = nav_correction::fusion::Output>,
    score: &mut VelocityScore,
) -> Result<(), String> {
    for o in outs {
        if let nav_correction::fusion::Output::Corrected(c) = &o {
            score.add(c.t_s, &c.vel_enu_mps);
        }
        serde_json::to_writer(&mut *w, &o).map_err(|e| e.to_string())?;
        w.write_all(b"\n").map_err(|e| e.to_string())?;
    }
    Ok(())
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
fn print_replay_summary(pipe: &nav_correction::fusion::Pipeline, log: &std::path::Path, score: &VelocityScore) {
    let c = pipe.counters();
    eprintln!(
        "navc replay: {} ({}): horizontal velocity error RMS after 60 s: raw INS {:.4} m/s, corrected {:.4} m/s; inputs {} accepted, {} late, {} rejected, {} duplicates, {} time outliers; {} refused steps, {} resets",
        pipe.estimator_name(),
        log.display(),
        score.rms(score.raw_sq),
        score.rms(score.cor_sq),
        c.accepted,
        c.late,
        c.rejected_input,
        c.duplicates,
        c.time_outliers,
        c.refused_steps,
        c.resets
    );
    for s in pipe.aid_statuses().filter(|s| s.received > 0) {
        eprintln!(
            "  {:<14} received {:>7}  fused {:>7} ({:.2} %)  gated {:>5}  invalid {:>5}  late {:>5}  duplicate {:>4}  refused {:>4}  floored {:>5}  lock-out recoveries {}",
            s.name,
            s.received,
            s.fused,
            100.0 * s.fused as f64 / s.received as f64,
            s.rejected_gate,
            s.rejected_invalid,
            s.late,
            s.duplicate,
            s.refused,
            s.floored,
            s.gate_resets
        );
    }
}
