//! Scenario files (`config/scenarios/*.yaml`): YAML, unknown keys rejected, every error names its
//! key path. All quantities SI; see the shipped scenarios for annotated examples.

use super::gyro::GyroParams;
use super::ins_errors::InsErrorParams;
use super::sensors::SensorParams;
use super::trajectory::{Segment, StartSpec, Trajectory};
use super::vibration::VibrationParams;
use serde::{Deserialize, Serialize};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error("cannot read {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: at `{key}`: {message}")]
    Parse { path: String, key: String, message: String },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

/// A whole scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Seed of every random draw (noise, Markov drifts); `--seed` overrides it.
    pub seed: u64,
    #[serde(default)]
    pub description: String,
    /// Simulated time, s. Default: the sum of the segment durations.
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// Truth / INS / precession rate, Hz. Default 100.
    #[serde(default = "d_rate")]
    pub truth_rate_hz: f64,
    pub start: StartSpec,
    pub segments: Vec<Segment>,
    /// INS sensor errors (drifts, accelerometer errors, initial misalignment).
    #[serde(default)]
    pub ins_errors: InsErrorParams,
    /// Gyro constants for the precession angles (2.2.1).
    #[serde(default)]
    pub gyro: GyroParams,
    /// External sensors.
    #[serde(default)]
    pub sensors: SensorParams,
    /// Angular vibration of the platform (3.2.3): adds the nonlinear drift of (3.2.6).
    #[serde(default)]
    pub vibration: Option<VibrationParams>,
}

fn d_rate() -> f64 {
    100.0
}

/// The scenarios of `config/scenarios/`, built in so a node can play them by name.
pub const BUILTIN: &[(&str, &str)] = &[
    ("cruise", include_str!("../../config/scenarios/cruise.yaml")),
    ("manoeuvres", include_str!("../../config/scenarios/manoeuvres.yaml")),
    ("gnss_outage", include_str!("../../config/scenarios/gnss_outage.yaml")),
    ("doppler_only", include_str!("../../config/scenarios/doppler_only.yaml")),
    ("autonomous", include_str!("../../config/scenarios/autonomous.yaml")),
    ("outage_dateline", include_str!("../../config/scenarios/outage_dateline.yaml")),
    ("vibration", include_str!("../../config/scenarios/vibration.yaml")),
    ("outage_gsens", include_str!("../../config/scenarios/outage_gsens.yaml")),
    ("outage_vibration", include_str!("../../config/scenarios/outage_vibration.yaml")),
    ("outage_ramp", include_str!("../../config/scenarios/outage_ramp.yaml")),
    ("outage_diss_scale", include_str!("../../config/scenarios/outage_diss_scale.yaml")),
    ("drift_step", include_str!("../../config/scenarios/drift_step.yaml")),
];

impl Scenario {
    /// A built-in scenario by name, else a scenario file by path.
    pub fn builtin_or_file(name_or_path: &str) -> Result<Self, ScenarioError> {
        match BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            Some((n, text)) => Self::from_yaml(text, &format!("(built-in {n})")),
            None => Self::from_file(name_or_path),
        }
    }

    pub fn from_yaml(text: &str, path: &str) -> Result<Self, ScenarioError> {
        let s: Scenario =
            crate::yaml::parse(text).map_err(|e| ScenarioError::Parse { path: path.to_string(), key: e.key, message: e.message })?;
        s.validate(path)?;
        Ok(s)
    }

    pub fn from_file(path: &str) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io { path: path.to_string(), source })?;
        Self::from_yaml(&text, path)
    }

    /// Simulated duration.
    pub fn duration(&self) -> f64 {
        self.duration_s.unwrap_or_else(|| self.segments.iter().map(|s| s.duration_s()).sum())
    }

    /// Every section checked; the message names the key path.
    pub fn validate(&self, path: &str) -> Result<(), ScenarioError> {
        let inv = |message: String| ScenarioError::Invalid { path: path.to_string(), message };
        if !(self.truth_rate_hz.is_finite() && self.truth_rate_hz >= 1.0 && self.truth_rate_hz <= 1000.0) {
            return Err(inv(format!("`truth_rate_hz` = {}: must be in [1, 1000]", self.truth_rate_hz)));
        }
        if let Some(d) = self.duration_s {
            if !(d.is_finite() && d > 0.0 && d <= 48.0 * 3600.0) {
                return Err(inv(format!("`duration_s` = {d}: must be in (0, 48 h]")));
            }
        }
        Trajectory::new(&self.start, self.segments.clone()).map_err(|e| inv(e.to_string()))?;
        self.ins_errors.validate().map_err(|e| inv(format!("ins_errors: {e}")))?;
        let g = &self.gyro;
        for (k, v) in [("gyro.inertia_kgm2", g.inertia_kgm2), ("gyro.angular_momentum", g.angular_momentum), ("gyro.damping", g.damping)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(inv(format!("`{k}` = {v}: must be finite and > 0")));
            }
        }
        self.sensors.validate("sensors").map_err(|e| inv(e.to_string()))?;
        if let Some(v) = &self.vibration {
            v.validate().map_err(|e| inv(e.to_string()))?;
            // one set of gyros: the vibration model's precession angles and the INS errors'
            // reach the same pick-offs, and the node reconstructs both with one set of constants
            for (vk, vv, gk, gv) in [
                ("vibration.gyro_inertia_kgm2", v.gyro_inertia_kgm2, "gyro.inertia_kgm2", g.inertia_kgm2),
                ("vibration.angular_momentum_nms", v.angular_momentum_nms, "gyro.angular_momentum", g.angular_momentum),
                ("vibration.gyro_damping_nms", v.gyro_damping_nms, "gyro.damping", g.damping),
            ] {
                if vv != gv {
                    return Err(inv(format!("`{vk}` = {vv} differs from `{gk}` = {gv}: the same gyros, so the same constants")));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::sensors::Interval;

    #[test]
    fn every_builtin_loads_by_name() {
        for (name, _) in BUILTIN {
            let sc = Scenario::builtin_or_file(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(sc.duration() > 0.0, "{name}");
        }
    }

    /// The outage scenarios (issue 11): all external velocity off over the outage, aided before
    /// and after it, and the unmodelled effect each is named for switched on.
    #[test]
    fn outage_scenarios_are_what_they_say() {
        let iv = |start_s, end_s| vec![Interval { start_s, end_s }];
        for (name, start, end, total) in [
            ("outage_gsens", 3600.0, 4800.0, 5100.0),
            ("outage_vibration", 3600.0, 4800.0, 5100.0),
            ("outage_ramp", 3600.0, 4800.0, 5100.0),
            ("outage_diss_scale", 3600.0, 4800.0, 5100.0),
            ("drift_step", 2400.0, 3000.0, 3000.0),
        ] {
            let sc = Scenario::builtin_or_file(name).unwrap();
            let s = &sc.sensors;
            assert_eq!(sc.duration(), total, "{name}");
            if name == "outage_diss_scale" {
                assert!(!s.gnss_velocity.enabled && !s.gnss_fix.enabled && s.diss.enabled, "{name}");
                assert_eq!(s.diss.dropouts, iv(start, end), "{name}");
                assert!(s.diss.scale_factor_ramp_per_s > 0.0);
            } else {
                assert!(s.gnss_velocity.enabled && !s.diss.enabled, "{name}");
                assert_eq!(s.gnss_velocity.outages, iv(start, end), "{name}");
                assert!(!s.gnss_fix.enabled || s.gnss_fix.outages == iv(start, end), "{name}");
            }
            let e = &sc.ins_errors;
            assert!(e.drift_constant_rps.iter().all(|&d| d != 0.0) && e.drift_markov_std_rps.iter().all(|&d| d > 0.0), "{name}");
            let effect = match name {
                "outage_gsens" => e.drift_g_sensitivity.iter().flatten().any(|&k| k != 0.0),
                "outage_vibration" => sc.vibration.is_some(),
                "outage_ramp" => e.drift_ramp_rps_per_s.iter().any(|&r| r != 0.0),
                "drift_step" => e.drift_steps.len() == 1 && e.drift_steps[0].at_s == 1500.0,
                _ => true,
            };
            assert!(effect, "{name}");
        }
        let seeds: std::collections::BTreeSet<u64> = BUILTIN.iter().map(|(n, _)| Scenario::builtin_or_file(n).unwrap().seed).collect();
        assert_eq!(seeds.len(), BUILTIN.len(), "a distinct seed each");
    }

    #[test]
    fn new_keys_are_refused_with_their_path() {
        let base = crate::sim::scenario::BUILTIN.iter().find(|(n, _)| *n == "outage_diss_scale").unwrap().1;
        let text = base.replace("scale_factor_ramp_per_s: 2.0e-6", "scale_factor_ramp_per_s: 5.0e-6");
        let e = Scenario::from_yaml(&text, "x.yaml").unwrap_err().to_string();
        assert!(e.contains("`sensors.diss.scale_factor_ramp_per_s`") && e.contains("0.5"), "{e}");
        let base = crate::sim::scenario::BUILTIN.iter().find(|(n, _)| *n == "drift_step").unwrap().1;
        let e = Scenario::from_yaml(&base.replace("at_s: 1500.0", "at_s: -1.0"), "x.yaml").unwrap_err().to_string();
        assert!(e.contains("`drift_steps[0].at_s`"), "{e}");
        let e = Scenario::from_yaml(&base.replace("at_s: 1500.0", "at_s: 1500.0, size: 1"), "x.yaml").unwrap_err().to_string();
        assert!(e.contains("ins_errors.drift_steps[0]"), "{e}");
    }
}
