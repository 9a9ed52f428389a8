//! `navc evaluate` configuration: YAML with unknown keys rejected; every error names its key path.
//!
//! All quantities are SI (m, s, rad, m/s); the shipped files show the seed's minute-based values
//! in comments beside the conversions. See `config/evaluate/*.yaml` for annotated examples.

use crate::estimate::{registry, BankConfig, CovarianceMemory, GainRule, Injection, OverloadWindowConfig, ScaleConfig};
use crate::model::{Channel3Params, Discretisation, PlatformParams, Test4Params};

use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum ConfigError {
    #[error("cannot read {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: at `{key}`: {message}")]
    Parse { path: String, key: String, message: String },
    #[error("{path}: `{key}`: {message}")]
    Invalid { path: String, key: String, message: String },
}

/// The whole file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalConfig {
    /// Monte-Carlo seed (required). Same seed → same bytes of output.
    pub seed: u64,
    /// Free text shown in the report.
    #[serde(default)]
    pub description: String,
    /// The error model simulated and filtered.
    pub model: ModelSpec,
    /// Monte-Carlo runs. Default 100.
    #[serde(default = "d_runs")]
    pub runs: usize,
    /// Filter steps (= measurements) per run. Default 600.
    #[serde(default = "d_steps")]
    pub steps: usize,
    /// Step length, s. Default 60 (the seed's T = 1 min).
    #[serde(default = "d_dt")]
    pub dt_s: f64,
    /// How the filters discretise (truth uses `truth_discretisation`). Default exact.
    #[serde(default)]
    pub discretisation: Discretisation,
    /// How the truth is propagated. Default exact.
    #[serde(default)]
    pub truth_discretisation: Discretisation,
    /// Inclusive step range of the RMSE and NEES statistics. Default [100, 600].
    #[serde(default = "d_range")]
    pub rmse_range: [usize; 2],
    /// Further inclusive step ranges reported as `rmse_ranges["a-b"]`.
    #[serde(default)]
    pub extra_ranges: Vec<[usize; 2]>,
    /// True noise and initial uncertainty.
    pub truth: TruthSpec,
    /// Flight conditions for the time-varying models. Default: 55.75° N, at rest, no manoeuvre.
    #[serde(default)]
    pub trajectory: TrajectorySpec,
    /// Optional manoeuvre: process noise × factor over a step interval, seen by GNSS as overload.
    #[serde(default)]
    pub manoeuvre: Option<ManoeuvreSpec>,
    /// Estimators compared. An oracle KF (true Q, R) and KFs with Q × 0.01 and × 100 are always added.
    #[serde(default)]
    pub estimators: Vec<EstimatorSpec>,
}

fn d_runs() -> usize {
    100
}
fn d_steps() -> usize {
    600
}
fn d_dt() -> f64 {
    60.0
}
fn d_range() -> [usize; 2] {
    [100, 600]
}

/// `model:` — which error model, and its physical constants (defaults: g = 9.81 m/s²,
/// R = 6.371e6 m, u = 7.292115e-5 rad/s, μ = 0.01 /min = 1.6667e-4 /s).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    pub kind: ModelKind,
    /// g, m/s².
    #[serde(default)]
    pub gravity_mps2: Option<f64>,
    /// R, m.
    #[serde(default)]
    pub earth_radius_m: Option<f64>,
    /// u, rad/s (platform models).
    #[serde(default)]
    pub earth_rate_rps: Option<f64>,
    /// μ, drift Markov parameter, 1/s (channel3 and platform models).
    #[serde(default)]
    pub drift_markov_per_s: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    Channel3,
    Test4,
    Platform8,
    Platform10,
}

impl ModelSpec {
    pub fn channel3(&self) -> Channel3Params {
        let d = Channel3Params::default();
        Channel3Params {
            gravity_mps2: self.gravity_mps2.unwrap_or(d.gravity_mps2),
            earth_radius_m: self.earth_radius_m.unwrap_or(d.earth_radius_m),
            drift_markov_per_s: self.drift_markov_per_s.unwrap_or(d.drift_markov_per_s),
        }
    }
    pub fn test4(&self) -> Test4Params {
        let d = Test4Params::default();
        Test4Params {
            gravity_mps2: self.gravity_mps2.unwrap_or(d.gravity_mps2),
            earth_radius_m: self.earth_radius_m.unwrap_or(d.earth_radius_m),
        }
    }
    pub fn platform(&self) -> PlatformParams {
        let d = PlatformParams::default();
        PlatformParams {
            gravity_mps2: self.gravity_mps2.unwrap_or(d.gravity_mps2),
            earth_radius_m: self.earth_radius_m.unwrap_or(d.earth_radius_m),
            earth_rate_rps: self.earth_rate_rps.unwrap_or(d.earth_rate_rps),
            drift_markov_per_s: self.drift_markov_per_s.unwrap_or(d.drift_markov_per_s),
        }
    }
}

/// True noise (`truth:`). Intensities are keyed by the model's noise-channel names, initial
/// standard deviations by its state names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthSpec {
    /// Standard deviation of each noise channel: `accel` in m/s², drift channels as the drift's
    /// stationary RMS in rad/s (channel3: `accel`, `drift`; platform: `accel_x`, `accel_y`,
    /// `drift_x`, `drift_y`, `drift_z`; test4: `accel`, `drift_walk` in rad/s/√s).
    pub noise_std: BTreeMap<String, f64>,
    /// Measurement-noise standard deviation per measured component (m/s).
    pub measurement_std: Vec<f64>,
    /// Initial error standard deviation per state (by state name); the truth starts from
    /// N(0, diag²) and every filter from x̂ = 0 with this P₀.
    pub initial_std: BTreeMap<String, f64>,
}

/// Flight conditions (`trajectory:`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectorySpec {
    /// Latitude, degrees. Default 55.75.
    pub lat_deg: f64,
    /// Ground speed east / north, m/s (trihedron rates follow). Default 0.
    pub vel_east_mps: f64,
    pub vel_north_mps: f64,
    /// Include the trihedron angular rates f (1.3.3); false gives the seed's (1.3.4). Default true.
    pub angular_rates: bool,
    /// S-manoeuvre: a_y = ±amplitude, switching every `half_period_s`. Default none.
    pub s_manoeuvre: Option<SManoeuvre>,
}

impl Default for TrajectorySpec {
    fn default() -> Self {
        TrajectorySpec { lat_deg: 55.75, vel_east_mps: 0.0, vel_north_mps: 0.0, angular_rates: true, s_manoeuvre: None }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SManoeuvre {
    /// |a_y|, m/s² (0.1 g = 0.981).
    pub accel_mps2: f64,
    /// Time between sign changes, s (10 min = 600).
    pub half_period_s: f64,
}

/// `manoeuvre:` — true process noise × `process_noise_factor` for steps in
/// [start_step, end_step), during which GNSS sees a level coordinated turn at `load_factor`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManoeuvreSpec {
    pub start_step: usize,
    pub end_step: usize,
    /// Multiplies every true noise intensity (variance) during the manoeuvre. Seed check: 400.
    pub process_noise_factor: f64,
    /// Load factor n seen in GNSS velocity during the manoeuvre. Default 3.
    #[serde(default = "d_load")]
    pub load_factor: f64,
    /// Ground speed of the synthesised GNSS track, m/s. Default 200.
    #[serde(default = "d_speed")]
    pub speed_mps: f64,
    /// GNSS velocity rate, Hz. Default 1.
    #[serde(default = "d_rate")]
    pub gnss_rate_hz: f64,
    /// GNSS velocity noise per axis, m/s. Default 0.05.
    #[serde(default = "d_gnss_noise")]
    pub gnss_noise_std_mps: f64,
}

fn d_load() -> f64 {
    3.0
}
fn d_speed() -> f64 {
    200.0
}
fn d_rate() -> f64 {
    1.0
}
fn d_gnss_noise() -> f64 {
    0.05
}

/// One estimator under test (`estimators: [- kind: …]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EstimatorSpec {
    /// (3.1.27) with the true Q × `q_scale` and the measurement's R.
    Kalman {
        #[serde(default)]
        name: Option<String>,
        #[serde(default = "d_one")]
        q_scale: f64,
        /// Chi-square gate probability (e.g. 0.999); absent = no gate.
        #[serde(default)]
        gate_probability: Option<f64>,
    },
    /// The seed's adaptive filter (3.1.30) with (3.1.32) [known R] or (3.1.31) [neither]
    /// (`kind: adaptive`; `seed_adaptive` is the older name).
    #[serde(alias = "adaptive")]
    SeedAdaptive {
        #[serde(default)]
        name: Option<String>,
        #[serde(default)]
        memory: Option<CovarianceMemory>,
        #[serde(default)]
        gain_rule: Option<GainRule>,
        /// What (3.1.30) injects (`Injection`); default `excess` with `known_r`, else `whole`.
        #[serde(default)]
        injection: Option<Injection>,
        /// Window for `memory: sliding`, samples. Default 50.
        #[serde(default)]
        window: Option<usize>,
        /// Overload-driven window instead of a fixed one (see `OverloadWindowConfig`).
        #[serde(default)]
        overload_window: Option<OverloadWindowConfig>,
    },
    /// Jazwinski (3.1.38)–(3.1.41) with Q = q̂ × (true Q shape), known R.
    Jazwinski {
        #[serde(default)]
        name: Option<String>,
        /// Innovation window, samples; 1 = the single-step (3.1.40). Default 50 (the registry's).
        #[serde(default)]
        window: Option<usize>,
        /// Overload-driven window instead of a fixed one.
        #[serde(default)]
        overload_window: Option<OverloadWindowConfig>,
        /// q̂'s rule and prior (`ScaleConfig`); default the registry's (`information`).
        #[serde(default)]
        scale: Option<ScaleConfig>,
    },
    /// Moving-bank multiple-model estimator (learns Q, and R unless `learn_r: false`).
    Bank {
        #[serde(default)]
        name: Option<String>,
        /// Bank settings (grid points, ratio, learn_r, …); defaults as `BankConfig`.
        #[serde(default)]
        bank: BankConfig,
        /// Likelihood memory in steps (forgetting 1 − 1/N); absent = infinite.
        #[serde(default)]
        window: Option<usize>,
        #[serde(default)]
        overload_window: Option<OverloadWindowConfig>,
    },
}

fn d_one() -> f64 {
    1.0
}

impl EstimatorSpec {
    /// The registry's spec: what is not given takes the registry's one set of defaults.
    pub fn registry_spec(&self) -> registry::EstimatorSpec {
        use registry::{AdaptiveParams, BankParams, JazwinskiParams, KalmanParams};
        match *self {
            EstimatorSpec::Kalman { q_scale, .. } => registry::EstimatorSpec::Kalman(KalmanParams { q_scale }),
            EstimatorSpec::SeedAdaptive { memory, gain_rule, injection, window, overload_window, .. } => {
                let d = AdaptiveParams::default();
                registry::EstimatorSpec::Adaptive(AdaptiveParams {
                    memory: memory.unwrap_or(d.memory),
                    gain_rule: gain_rule.unwrap_or(d.gain_rule),
                    injection,
                    window: window.unwrap_or(d.window),
                    overload_window,
                })
            }
            EstimatorSpec::Jazwinski { window, overload_window, scale, .. } => registry::EstimatorSpec::Jazwinski(JazwinskiParams {
                window: window.unwrap_or(JazwinskiParams::default().window),
                overload_window,
                scale: scale.unwrap_or(JazwinskiParams::default().scale),
            }),
            EstimatorSpec::Bank { bank, window, overload_window, .. } => {
                registry::EstimatorSpec::Bank(BankParams { bank, window, overload_window })
            }
        }
    }

    pub fn explicit_name(&self) -> Option<&str> {
        match self {
            EstimatorSpec::Kalman { name, .. }
            | EstimatorSpec::SeedAdaptive { name, .. }
            | EstimatorSpec::Jazwinski { name, .. }
            | EstimatorSpec::Bank { name, .. } => name.as_deref(),
        }
    }
}

impl EvalConfig {
    /// Parse YAML text; `path` only labels errors.
    pub fn from_yaml(text: &str, path: &str) -> Result<Self, ConfigError> {
        let cfg: EvalConfig =
            crate::yaml::parse(text).map_err(|e| ConfigError::Parse { path: path.to_string(), key: e.key, message: e.message })?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    pub fn from_file(path: &str) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: path.to_string(), source })?;
        Self::from_yaml(&text, path)
    }

    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        self.check().map_err(|KeyError { key, why }| ConfigError::Invalid { path: path.to_string(), key, message: why })
    }

    /// Every value in range, checked in the order the keys are documented (the first bad one is reported).
    fn check(&self) -> Result<(), KeyError> {
        self.check_run_shape()?;
        self.truth.check()?;
        self.trajectory.check()?;
        if let Some(m) = &self.manoeuvre {
            m.check(self.steps, self.dt_s)?;
        }
        self.check_estimators()
    }

    /// `runs`, `steps`, `dt_s` and the statistics' step ranges.
    fn check_run_shape(&self) -> Result<(), KeyError> {
        if self.runs == 0 {
            return bad("runs", "must be ≥ 1");
        }
        if self.steps == 0 {
            return bad("steps", "must be ≥ 1");
        }
        if !(self.dt_s.is_finite() && self.dt_s > 0.0) {
            return bad("dt_s", format!("{} must be finite and > 0", self.dt_s));
        }
        self.check_range("rmse_range".into(), &self.rmse_range)?;
        for (i, r) in self.extra_ranges.iter().enumerate() {
            self.check_range(format!("extra_ranges[{i}]"), r)?;
        }
        Ok(())
    }

    fn check_range(&self, key: String, r: &[usize; 2]) -> Result<(), KeyError> {
        if r[0] > r[1] || r[1] > self.steps || r[0] == 0 {
            bad(key, format!("[{}, {}] must satisfy 1 ≤ start ≤ end ≤ steps ({})", r[0], r[1], self.steps))
        } else {
            Ok(())
        }
    }

    /// Explicit names unique, then each estimator's own settings.
    fn check_estimators(&self) -> Result<(), KeyError> {
        let mut names = std::collections::BTreeSet::new();
        for (i, e) in self.estimators.iter().enumerate() {
            if let Some(n) = e.explicit_name() {
                if !names.insert(n.to_string()) {
                    return bad(format!("estimators[{i}].name"), format!("duplicate estimator name `{n}`"));
                }
            }
            e.check(i)?;
        }
        Ok(())
    }
}

/// A bad value at a key path (the crate's one configuration error); the caller names the file.
pub(crate) use crate::config::ConfigError as KeyError;

fn bad(key: impl Into<String>, message: impl Into<String>) -> Result<(), KeyError> {
    Err(KeyError::new(key, message))
}

impl TruthSpec {
    fn check(&self) -> Result<(), KeyError> {
        for (k, v) in &self.noise_std {
            if !(v.is_finite() && *v >= 0.0) {
                return bad(format!("truth.noise_std.{k}"), format!("{v} must be finite and ≥ 0"));
            }
        }
        for (i, v) in self.measurement_std.iter().enumerate() {
            if !(v.is_finite() && *v > 0.0) {
                return bad(format!("truth.measurement_std[{i}]"), format!("{v} must be finite and > 0"));
            }
        }
        for (k, v) in &self.initial_std {
            if !(v.is_finite() && *v >= 0.0) {
                return bad(format!("truth.initial_std.{k}"), format!("{v} must be finite and ≥ 0"));
            }
        }
        Ok(())
    }

    /// The true Q: `noise_std²` on the diagonal, in the order of the model's noise `channels`
    /// (every channel given, no other).
    pub(crate) fn noise_covariance<const W: usize>(&self, model: &str, channels: &[&str; W]) -> Result<SMatrix<f64, W, W>, KeyError> {
        let missing = format!("missing; {model} needs {channels:?}");
        let unknown = format!("unknown noise channel; {model} has {channels:?}");
        squared_diagonal(&self.noise_std, "truth.noise_std", channels, missing, unknown)
    }

    /// P₀: `initial_std²` on the diagonal, in the order of the model's `states` (every state given, no other).
    pub(crate) fn initial_covariance<const N: usize>(&self, model: &str, states: &[&str; N]) -> Result<SMatrix<f64, N, N>, KeyError> {
        let missing = format!("missing; {model} has states {states:?}");
        let unknown = format!("unknown state; {model} has {states:?}");
        squared_diagonal(&self.initial_std, "truth.initial_std", states, missing, unknown)
    }

    /// The true R: `measurement_std²` on the diagonal, one value per measured component.
    pub(crate) fn measurement_covariance<const M: usize>(&self, model: &str) -> Result<SMatrix<f64, M, M>, KeyError> {
        if self.measurement_std.len() != M {
            return Err(KeyError { key: "truth.measurement_std".into(), why: format!("needs {M} value(s) for {model}") });
        }
        let mut r = SMatrix::<f64, M, M>::zeros();
        for i in 0..M {
            r[(i, i)] = self.measurement_std[i].powi(2);
        }
        Ok(r)
    }
}

/// diag(v²) of the values in `map` under `names`, in that order; a name without a value is
/// `missing`, a key that is no name `unknown` (both errors at `prefix.<name>`).
fn squared_diagonal<const K: usize>(
    map: &BTreeMap<String, f64>,
    prefix: &str,
    names: &[&str; K],
    missing: String,
    unknown: String,
) -> Result<SMatrix<f64, K, K>, KeyError> {
    let mut d = SMatrix::<f64, K, K>::zeros();
    for (i, n) in names.iter().enumerate() {
        let v = map.get(*n).ok_or_else(|| KeyError { key: format!("{prefix}.{n}"), why: missing.clone() })?;
        d[(i, i)] = v * v;
    }
    for k in map.keys() {
        if !names.contains(&k.as_str()) {
            return Err(KeyError { key: format!("{prefix}.{k}"), why: unknown });
        }
    }
    Ok(d)
}

impl TrajectorySpec {
    fn check(&self) -> Result<(), KeyError> {
        if !(self.lat_deg.is_finite() && self.lat_deg.abs() < 89.9) {
            return bad("trajectory.lat_deg", format!("{} must be finite and within ±89.9", self.lat_deg));
        }
        if !self.vel_east_mps.is_finite() || !self.vel_north_mps.is_finite() {
            return bad("trajectory.vel_east_mps", "velocities must be finite");
        }
        if let Some(s) = &self.s_manoeuvre {
            if !s.accel_mps2.is_finite() {
                return bad("trajectory.s_manoeuvre.accel_mps2", "must be finite");
            }
            if !(s.half_period_s.is_finite() && s.half_period_s > 0.0) {
                return bad("trajectory.s_manoeuvre.half_period_s", "must be finite and > 0");
            }
        }
        Ok(())
    }
}

impl ManoeuvreSpec {
    /// In range for a run of `steps` steps of `dt_s`.
    fn check(&self, steps: usize, dt_s: f64) -> Result<(), KeyError> {
        let m = self;
        if m.start_step > m.end_step || m.end_step > steps {
            return bad("manoeuvre.end_step", format!("need start_step ≤ end_step ≤ steps, got {}..{}", m.start_step, m.end_step));
        }
        if !(m.process_noise_factor.is_finite() && m.process_noise_factor >= 0.0) {
            return bad("manoeuvre.process_noise_factor", "must be finite and ≥ 0");
        }
        if !(m.load_factor.is_finite() && m.load_factor >= 1.0 && m.load_factor <= 20.0) {
            return bad("manoeuvre.load_factor", format!("{} must be in [1, 20]", m.load_factor));
        }
        if !(m.speed_mps.is_finite() && m.speed_mps > 0.0) {
            return bad("manoeuvre.speed_mps", "must be finite and > 0");
        }
        if !(m.gnss_rate_hz.is_finite() && m.gnss_rate_hz > 0.0 && m.gnss_rate_hz * dt_s <= 1.0e4) {
            return bad("manoeuvre.gnss_rate_hz", "must be > 0 and at most 10⁴ samples per step");
        }
        if !(m.gnss_noise_std_mps.is_finite() && m.gnss_noise_std_mps >= 0.0) {
            return bad("manoeuvre.gnss_noise_std_mps", "must be finite and ≥ 0");
        }
        Ok(())
    }
}

impl EstimatorSpec {
    /// The settings of the `i`-th estimator (errors at `estimators[i].…`).
    fn check(&self, i: usize) -> Result<(), KeyError> {
        let key = |k: &str| format!("estimators[{i}].{k}");
        match self {
            EstimatorSpec::Kalman { q_scale, gate_probability, .. } => {
                if !(q_scale.is_finite() && *q_scale >= 0.0) {
                    return bad(key("q_scale"), format!("{q_scale} must be finite and ≥ 0"));
                }
                if let Some(p) = gate_probability {
                    if !(*p > 0.0 && *p < 1.0) {
                        return bad(key("gate_probability"), format!("{p} must be in (0, 1)"));
                    }
                }
            }
            EstimatorSpec::Bank { bank, .. } => {
                if let Err(why) = bank.validate() {
                    return bad(key("bank"), why);
                }
            }
            _ => {}
        }
        self.check_window().map_err(|(k, why)| KeyError { key: key(k), why })?;
        // what the registry checks besides (Jazwinski's scale, the adaptive injection)
        self.registry_spec().validate(&format!("estimators[{i}]"))
    }

    /// A fixed window ≥ 1, or an overload window (valid) instead: the key and the message when not.
    fn check_window(&self) -> Result<(), (&'static str, String)> {
        let (window, overload) = match self {
            EstimatorSpec::SeedAdaptive { window, overload_window, .. }
            | EstimatorSpec::Jazwinski { window, overload_window, .. }
            | EstimatorSpec::Bank { window, overload_window, .. } => (*window, overload_window.as_ref()),
            _ => (None, None),
        };
        if window == Some(0) {
            return Err(("window", "must be ≥ 1".into()));
        }
        if let Some(cfg) = overload {
            if window.is_some() {
                return Err(("overload_window", "give either `window` or `overload_window`, not both".into()));
            }
            if let Err(err) = cfg.validate() {
                return Err(("overload_window", err.to_string()));
            }
        }
        Ok(())
    }
}
