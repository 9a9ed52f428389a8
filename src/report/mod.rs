//! A flight as its ROS messages tell it, for `navc plot`: fed message by message (a replay's
//! outputs through [`crate::wire::convert`], the monitor's received messages, or a bag of the
//! node's topics — all the same to it), then the statistics of the report and the series its
//! figures draw. Pure data and statistics; the drawing is [`render`] (feature `plot`).
//!
//! Layout: this file (the [`Flight`] builder, matching by stamp, the summary) · [`series`] (what
//! each figure draws, and the min/max decimation for drawing) · [`received`] (one line of the
//! received-messages JSON Lines) · `render` (feature `plot`: the HTML report with plotters' SVG).

pub mod received;
#[cfg(feature = "plot")]
pub mod render;
pub mod series;

use crate::aid::GateConfig;
use crate::fusion::{PipelineConfig, STAMP_TOL_S};
use crate::wire::msg::{CorrectedNavigation, DiagnosticArray, ErrorEstimate, InsSolution, SimTruth, Time};
use thiserror::Error;

/// Statistics leave out the first this many seconds of the flight (the filter settling), as
/// `navc replay`'s score does.
pub const SETTLE_S: f64 = 60.0;

/// The per-source counters of the node's aid statuses on /diagnostics (key names as
/// `ros::nav_node::health` writes them; its tests check this list against what it publishes).
pub const AID_COUNTER_KEYS: [&str; 8] =
    ["received", "fused", "rejected_gate", "rejected_invalid", "refused", "late", "duplicate", "floored"];

/// The rejection causes among [`AID_COUNTER_KEYS`].
pub const REJECTION_KEYS: [&str; 5] = ["rejected_gate", "rejected_invalid", "refused", "late", "duplicate"];

#[derive(Debug, Error, PartialEq)]
pub enum ReportError {
    #[error("{topic}: malformed header stamp (sec {sec}, nanosec {nanosec})")]
    BadStamp { topic: &'static str, sec: i32, nanosec: u32 },
    #[error("/diagnostics: status `{status}`: key `{key}`: `{value}` is not a count")]
    BadCounter { status: String, key: String, value: String },
    #[error("/nav/error_estimate: {0}")]
    BadEstimate(String),
    /// Drawing a figure failed (feature `plot`).
    #[error("drawing the report: {0}")]
    Render(String),
}

/// One corrected navigation sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrectedPoint {
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub vel_e_mps: f64,
    pub vel_n_mps: f64,
    /// East and north velocity variances published with the sample, m²/s².
    pub vel_var_e_m2ps2: f64,
    pub vel_var_n_m2ps2: f64,
    /// Index into [`Flight::mode_names`].
    pub mode: u16,
}

/// A navigation sample of the truth or of the raw INS.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavPoint {
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub vel_e_mps: f64,
    pub vel_n_mps: f64,
}

/// One error estimate (one update of one source: fused or gated).
#[derive(Clone, Debug, PartialEq)]
pub struct EstimatePoint {
    pub t_s: f64,
    /// Index into [`Flight::sources`].
    pub source: u16,
    pub innovations: Vec<f64>,
    pub innovation_std: Vec<f64>,
    pub nis: f64,
    pub fused: bool,
    pub gated: bool,
    /// 1σ of the position-error states (dlat, dlon), rad; `None` when the estimate has no such states.
    pub pos_std_rad: Option<[f64; 2]>,
}

/// Where a mode timeline comes from, best first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModeOrigin {
    /// The pipeline's mode events (`fusion::Output::Mode`, with their reason).
    Events,
    /// Mode changes between consecutive error estimates (`ErrorEstimate.mode`, `mode_reason`).
    Estimates,
    /// Mode changes between consecutive corrected samples (no reason published).
    Corrected,
}

impl ModeOrigin {
    pub fn describe(self) -> &'static str {
        match self {
            ModeOrigin::Events => "the pipeline's mode events (fusion::Output::Mode)",
            ModeOrigin::Estimates => "mode changes between error estimates (ErrorEstimate.mode, mode_reason)",
            ModeOrigin::Corrected => "mode changes between corrected samples (CorrectedNavigation.mode; no reason published)",
        }
    }
}

/// One mode switch.
#[derive(Clone, Debug, PartialEq)]
pub struct ModeSwitch {
    pub t_s: f64,
    pub mode: String,
    pub reason: String,
}

/// One aid status of one /diagnostics report: the node's cumulative counters.
#[derive(Clone, Debug, PartialEq)]
pub struct DiagPoint {
    pub t_s: f64,
    pub source: String,
    /// In the order of [`AID_COUNTER_KEYS`]; `None` where the status lacks the key.
    pub counters: [Option<u64>; AID_COUNTER_KEYS.len()],
}

/// The gate settings the report draws its gate lines from.
#[derive(Clone, Debug, PartialEq)]
pub struct GateSettings {
    config: PipelineConfig,
    /// Where the settings came from (printed with every gate line).
    pub origin: String,
}

impl Default for GateSettings {
    fn default() -> Self {
        GateSettings { config: PipelineConfig::default(), origin: "the pipeline defaults".into() }
    }
}

/// A source's gate: its probability, the chi-square threshold on the NIS for its dimension (as
/// `aid::gate` defines it), and where the probability came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Gate {
    pub probability: Option<f64>,
    pub threshold: Option<f64>,
    pub origin: String,
}

impl GateSettings {
    pub fn from_config(config: PipelineConfig, origin: impl Into<String>) -> Self {
        GateSettings { config, origin: origin.into() }
    }

    /// The gate of source `name` (as `ErrorEstimate.source` names it) of measurement dimension `dim`.
    pub fn gate(&self, name: &str, dim: usize) -> Gate {
        let cfg: Option<&GateConfig> = match name {
            "gnss_velocity" => Some(&self.config.gnss_velocity.gate),
            "diss" => Some(&self.config.diss.gate),
            "gnss_fix" => Some(&self.config.gnss_fix.gate),
            "precession" => Some(&self.config.autonomous.gate),
            _ => None,
        };
        match cfg {
            Some(g) => Gate { probability: g.probability, threshold: g.threshold(dim), origin: self.origin.clone() },
            None => Gate { probability: None, threshold: None, origin: format!("no gate known for source `{name}`") },
        }
    }
}

/// The flight as its messages tell it. Push messages in any order; statistics sort by stamp.
#[derive(Clone, Debug)]
pub struct Flight {
    pub corrected: Vec<CorrectedPoint>,
    pub truth: Vec<NavPoint>,
    pub ins: Vec<NavPoint>,
    pub estimates: Vec<EstimatePoint>,
    /// Source names, in order of first appearance.
    pub sources: Vec<String>,
    /// Mode names of the corrected samples, in order of first appearance.
    pub mode_names: Vec<String>,
    pub mode_events: Vec<ModeSwitch>,
    mode_from_estimates: Vec<ModeSwitch>,
    pub diagnostics: Vec<DiagPoint>,
    pub gates: GateSettings,
    /// Position errors are measured on this sphere, m (the model's).
    pub earth_radius_m: f64,
    sorted: bool,
}

impl Default for Flight {
    fn default() -> Self {
        Flight {
            corrected: Vec::new(),
            truth: Vec::new(),
            ins: Vec::new(),
            estimates: Vec::new(),
            sources: Vec::new(),
            mode_names: Vec::new(),
            mode_events: Vec::new(),
            mode_from_estimates: Vec::new(),
            diagnostics: Vec::new(),
            gates: GateSettings::default(),
            earth_radius_m: crate::model::EARTH_RADIUS_M,
            sorted: true,
        }
    }
}

fn stamp(topic: &'static str, t: &Time) -> Result<f64, ReportError> {
    let s = t.as_secs_f64();
    if s.is_finite() {
        Ok(s)
    } else {
        Err(ReportError::BadStamp { topic, sec: t.sec, nanosec: t.nanosec })
    }
}

fn intern(names: &mut Vec<String>, name: &str) -> u16 {
    match names.iter().position(|n| n == name) {
        Some(i) => i as u16,
        None => {
            names.push(name.to_string());
            (names.len() - 1) as u16
        }
    }
}

/// Whether `t` comes before the last stamp of `v` (then the vectors are sorted before use).
fn out_of_order<T>(v: &[T], t: f64, key: impl Fn(&T) -> f64) -> bool {
    v.last().is_some_and(|l| key(l) > t)
}

impl Flight {
    pub fn push_corrected(&mut self, m: &CorrectedNavigation) -> Result<(), ReportError> {
        let t_s = stamp("/nav/corrected", &m.header.stamp)?;
        let mode = intern(&mut self.mode_names, &m.mode);
        self.sorted &= !out_of_order(&self.corrected, t_s, |c| c.t_s);
        self.corrected.push(CorrectedPoint {
            t_s,
            lat_rad: m.latitude,
            lon_rad: m.longitude,
            vel_e_mps: m.velocity.x,
            vel_n_mps: m.velocity.y,
            vel_var_e_m2ps2: m.velocity_covariance[0],
            vel_var_n_m2ps2: m.velocity_covariance[3],
            mode,
        });
        Ok(())
    }

    pub fn push_truth(&mut self, m: &SimTruth) -> Result<(), ReportError> {
        let t_s = stamp("/sim/truth", &m.header.stamp)?;
        self.sorted &= !out_of_order(&self.truth, t_s, |c| c.t_s);
        self.truth.push(NavPoint { t_s, lat_rad: m.latitude, lon_rad: m.longitude, vel_e_mps: m.velocity.x, vel_n_mps: m.velocity.y });
        Ok(())
    }

    pub fn push_ins(&mut self, m: &InsSolution) -> Result<(), ReportError> {
        let t_s = stamp("/ins/solution", &m.header.stamp)?;
        self.sorted &= !out_of_order(&self.ins, t_s, |c| c.t_s);
        self.ins.push(NavPoint { t_s, lat_rad: m.latitude, lon_rad: m.longitude, vel_e_mps: m.velocity.x, vel_n_mps: m.velocity.y });
        Ok(())
    }

    pub fn push_estimate(&mut self, m: &ErrorEstimate) -> Result<(), ReportError> {
        let t_s = stamp("/nav/error_estimate", &m.header.stamp)?;
        if m.innovation_std_devs.len() != m.innovations.len() {
            return Err(ReportError::BadEstimate(format!(
                "{} innovations but {} innovation std devs",
                m.innovations.len(),
                m.innovation_std_devs.len()
            )));
        }
        if m.std_devs.len() != m.state_names.len() {
            return Err(ReportError::BadEstimate(format!("{} state names but {} std devs", m.state_names.len(), m.std_devs.len())));
        }
        let sd = |name: &str| m.state_names.iter().position(|n| n == name).map(|i| m.std_devs[i]);
        let pos_std_rad = match (sd("dlat"), sd("dlon")) {
            (Some(a), Some(b)) => Some([a, b]),
            _ => None,
        };
        let source = intern(&mut self.sources, &m.source);
        self.sorted &= !out_of_order(&self.estimates, t_s, |c| c.t_s);
        self.estimates.push(EstimatePoint {
            t_s,
            source,
            innovations: m.innovations.clone(),
            innovation_std: m.innovation_std_devs.clone(),
            nis: m.nis,
            fused: m.accepted,
            gated: m.gated,
            pos_std_rad,
        });
        // the estimates' mode: a switch wherever it differs from the previous estimate's
        if self.mode_from_estimates.last().is_none_or(|s| s.mode != m.mode) {
            self.mode_from_estimates.push(ModeSwitch { t_s, mode: m.mode.clone(), reason: m.mode_reason.clone() });
        }
        Ok(())
    }

    /// A mode event (`fusion::Output::Mode`).
    pub fn push_mode(&mut self, t_s: f64, mode: &str, reason: &str) {
        self.sorted &= !out_of_order(&self.mode_events, t_s, |c| c.t_s);
        self.mode_events.push(ModeSwitch { t_s, mode: mode.to_string(), reason: reason.to_string() });
    }

    /// The aid statuses of one /diagnostics report (`<node>: aid <name>`, hardware_id the source).
    pub fn push_diagnostics(&mut self, m: &DiagnosticArray) -> Result<(), ReportError> {
        let t_s = stamp("/diagnostics", &m.header.stamp)?;
        for s in m.status.iter().filter(|s| s.name.contains(": aid ")) {
            let mut counters = [None; AID_COUNTER_KEYS.len()];
            for kv in &s.values {
                if let Some(i) = AID_COUNTER_KEYS.iter().position(|k| *k == kv.key) {
                    let v = kv.value.trim().parse::<u64>().map_err(|_| ReportError::BadCounter {
                        status: s.name.clone(),
                        key: kv.key.clone(),
                        value: kv.value.clone(),
                    })?;
                    counters[i] = Some(v);
                }
            }
            self.sorted &= !out_of_order(&self.diagnostics, t_s, |c| c.t_s);
            self.diagnostics.push(DiagPoint { t_s, source: s.hardware_id.clone(), counters });
        }
        Ok(())
    }

    /// Sort every series by stamp (stable: equal stamps keep their arrival order).
    pub fn finish(&mut self) {
        if self.sorted {
            return;
        }
        let by = |a: f64, b: f64| a.total_cmp(&b);
        self.corrected.sort_by(|a, b| by(a.t_s, b.t_s));
        self.truth.sort_by(|a, b| by(a.t_s, b.t_s));
        self.ins.sort_by(|a, b| by(a.t_s, b.t_s));
        self.estimates.sort_by(|a, b| by(a.t_s, b.t_s));
        self.mode_events.sort_by(|a, b| by(a.t_s, b.t_s));
        self.diagnostics.sort_by(|a, b| by(a.t_s, b.t_s));
        self.sorted = true;
    }

    /// First and last stamp of the corrected navigation (else of anything), s.
    pub fn span_s(&self) -> Option<(f64, f64)> {
        let ends = |v: &mut dyn Iterator<Item = f64>| {
            v.fold(None, |acc: Option<(f64, f64)>, t| Some(acc.map_or((t, t), |(a, b)| (a.min(t), b.max(t)))))
        };
        if !self.corrected.is_empty() {
            return ends(&mut self.corrected.iter().map(|c| c.t_s));
        }
        ends(&mut self.estimates.iter().map(|e| e.t_s).chain(self.truth.iter().map(|t| t.t_s)).chain(self.ins.iter().map(|t| t.t_s)))
    }

    /// The mode timeline from the best origin present: the switches and where they came from.
    pub fn mode_timeline(&self) -> (Vec<ModeSwitch>, Option<ModeOrigin>) {
        if !self.mode_events.is_empty() {
            return (self.mode_events.clone(), Some(ModeOrigin::Events));
        }
        if !self.mode_from_estimates.is_empty() {
            let mut v = self.mode_from_estimates.clone();
            v.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
            return (v, Some(ModeOrigin::Estimates));
        }
        let mut out: Vec<ModeSwitch> = Vec::new();
        for c in &self.corrected {
            let name = &self.mode_names[c.mode as usize];
            if out.last().is_none_or(|s| &s.mode != name) {
                out.push(ModeSwitch { t_s: c.t_s, mode: name.clone(), reason: String::new() });
            }
        }
        let origin = (!out.is_empty()).then_some(ModeOrigin::Corrected);
        (out, origin)
    }

    /// Time in each mode over the flight's span, s, in order of first appearance. Before the
    /// first switch the mode is the first corrected sample's (if that comes earlier).
    pub fn mode_durations(&self) -> Vec<(String, f64)> {
        let (switches, _) = self.mode_timeline();
        let Some((t0, t1)) = self.span_s() else { return Vec::new() };
        let mut out: Vec<(String, f64)> = Vec::new();
        let mut add = |m: &str, d: f64| match out.iter_mut().find(|(n, _)| n == m) {
            Some(e) => e.1 += d,
            None => out.push((m.to_string(), d)),
        };
        let first_corrected = self.corrected.first().map(|c| self.mode_names[c.mode as usize].clone());
        let mut t = t0;
        let mut mode = first_corrected.or_else(|| switches.first().map(|s| s.mode.clone()));
        for s in &switches {
            let ts = s.t_s.clamp(t0, t1);
            if let Some(m) = &mode {
                add(m, ts - t);
            }
            t = ts;
            mode = Some(s.mode.clone());
        }
        if let Some(m) = &mode {
            add(m, t1 - t);
        }
        out.retain(|(_, d)| *d > 0.0);
        out
    }

    /// Statistics of the report's summary table.
    pub fn summary(&self) -> Summary {
        let vel = series::velocity_errors(self);
        let pos = series::position_errors(self);
        let sources = (0..self.sources.len())
            .map(|i| {
                let est: Vec<&EstimatePoint> = self.estimates.iter().filter(|e| e.source as usize == i).collect();
                let dim = est.first().map_or(0, |e| e.innovations.len());
                let fused = est.iter().filter(|e| e.fused).count();
                let gated = est.iter().filter(|e| e.gated).count();
                let nis: Vec<f64> = est.iter().filter(|e| e.fused && e.t_s > SETTLE_S && e.nis.is_finite()).map(|e| e.nis).collect();
                SourceSummary {
                    name: self.sources[i].clone(),
                    dim,
                    updates: est.len(),
                    fused,
                    gated,
                    nis_mean: mean(&nis),
                    nis_count: nis.len(),
                    gate: self.gates.gate(&self.sources[i], dim),
                }
            })
            .collect();
        Summary {
            settle_s: SETTLE_S,
            velocity_rms_mps: ErrorRms::of(&vel),
            position_rms_m: ErrorRms::of(&pos),
            sources,
            mode_time_s: self.mode_durations(),
            mode_origin: self.mode_timeline().1,
            span_s: self.span_s(),
            counts: [self.corrected.len(), self.estimates.len(), self.truth.len(), self.ins.len(), self.diagnostics.len()],
        }
    }
}

/// Mean; NaN when empty.
pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// RMS per horizontal axis of an east/north error pair, √(Σ(e² + n²) / 2N), as `navc replay`
/// prints it; NaN when empty.
pub fn rms_per_axis(e: &[f64], n: &[f64]) -> f64 {
    assert_eq!(e.len(), n.len(), "east and north series pair up");
    if e.is_empty() {
        return f64::NAN;
    }
    let s: f64 = e.iter().zip(n).map(|(a, b)| a * a + b * b).sum();
    (s / (2 * e.len()) as f64).sqrt()
}

/// Index pairs `(i, j)` of `a` and `b` (each sorted by stamp) whose stamps agree within
/// [`STAMP_TOL_S`] (each element matched at most once, nearest first in stamp order).
pub fn match_stamps(a: &[f64], b: &[f64]) -> Vec<(usize, usize)> {
    let (mut i, mut j) = (0, 0);
    let mut out = Vec::with_capacity(a.len().min(b.len()));
    while i < a.len() && j < b.len() {
        let d = a[i] - b[j];
        if d.abs() <= STAMP_TOL_S {
            out.push((i, j));
            i += 1;
            j += 1;
        } else if d < 0.0 {
            i += 1;
        } else {
            j += 1;
        }
    }
    out
}

/// Raw and corrected RMS per horizontal axis after the settle time.
#[derive(Clone, Debug, PartialEq)]
pub struct ErrorRms {
    /// NaN without the INS (or without the truth).
    pub raw: f64,
    /// NaN without the truth.
    pub corrected: f64,
    /// Samples scored.
    pub samples: usize,
}

impl ErrorRms {
    /// Over the stamps after [`SETTLE_S`] where the truth matches; with the INS, where it matches
    /// too (so raw and corrected are scored on the same stamps, as `navc replay` does).
    fn of(s: &series::ErrorSeries) -> ErrorRms {
        let keep: Vec<usize> =
            (0..s.t_s.len()).filter(|&k| s.t_s[k] > SETTLE_S && s.raw.as_ref().is_none_or(|r| r.e[k].is_finite())).collect();
        let pick = |v: &[f64]| keep.iter().map(|&k| v[k]).collect::<Vec<f64>>();
        let corrected = rms_per_axis(&pick(&s.corrected.e), &pick(&s.corrected.n));
        let raw = s.raw.as_ref().map_or(f64::NAN, |r| rms_per_axis(&pick(&r.e), &pick(&r.n)));
        ErrorRms { raw, corrected, samples: keep.len() }
    }
}

/// One source's line of the summary.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceSummary {
    pub name: String,
    /// Measurement dimension (innovations per update): the NIS's expected value.
    pub dim: usize,
    /// Error estimates of this source (one per update, fused or gated).
    pub updates: usize,
    pub fused: usize,
    pub gated: usize,
    /// Mean NIS over the fused updates after the settle time.
    pub nis_mean: f64,
    pub nis_count: usize,
    pub gate: Gate,
}

/// The report's summary table.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub settle_s: f64,
    pub velocity_rms_mps: ErrorRms,
    pub position_rms_m: ErrorRms,
    pub sources: Vec<SourceSummary>,
    pub mode_time_s: Vec<(String, f64)>,
    pub mode_origin: Option<ModeOrigin>,
    pub span_s: Option<(f64, f64)>,
    /// Messages taken: corrected, estimates, truth, INS, diagnostics aid statuses.
    pub counts: [usize; 5],
}

#[cfg(test)]
mod tests;
