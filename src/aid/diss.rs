//! DISS (Doppler ground speed and drift angle, body frame): the ground velocity it implies is
//! rotated into ENU with the INS heading, so the azimuth error ψ enters, and its scale-factor
//! error `k` is a state:
//!
//! `z = V_INS − V_DISS = [δVx + ψ V_N − k V_E, δVy − ψ V_E − k V_N] + v` — this is what makes ψ
//! observable from Doppler (§4.7), and what keeps the published σ honest about the meter's
//! along-track bias (`k V` is not white noise).

use super::gate::refuse_flat_gate_keys;
use super::{checked_cov, floor_cov, AidId, AidSample, Formed, GateConfig, SampleError, SourceModel};
use crate::config::{ConfigError, MovedKey};
use crate::estimate::Measurement;
use crate::measure::{ins_bounds, DissSample, InsSample};
use crate::model::platform::PLATFORM11_STATES as N;
use crate::model::platform::{DISS_SCALE, DVX, DVY, PSI};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// `filter.diss`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DissConfig {
    /// Fuse `/doppler/velocity`. Default true.
    pub enabled: bool,
    /// Gate and lock-out recovery: `gate.probability` (chi-square probability, dof 2; null = no
    /// gate; default 0.9999) and `gate.recovery_s` (s, 0 = never; default 30).
    pub gate: GateConfig,
    #[doc(hidden)]
    #[serde(rename = "gate_probability", default, deserialize_with = "crate::config::moved", skip_serializing)]
    pub moved_gate_probability: Option<MovedKey>,
    #[doc(hidden)]
    #[serde(rename = "gate_recovery_s", default, deserialize_with = "crate::config::moved", skip_serializing)]
    pub moved_gate_recovery_s: Option<MovedKey>,
    /// Prior 1σ of the ground-speed scale-factor error `k` (an estimated state), dimensionless.
    /// Default 1e-3 (0.1 %).
    pub scale_factor_std: f64,
    /// The scale factor is estimated only while its live observability degree is at least this
    /// (0–1; GNSS and DISS together give ≈ 1, DISS alone in level flight ≈ 0.04); below it, or
    /// with `observability_window_s: 0`, it is a consider state (its σ kept in the covariance,
    /// its estimate held). Default 0.5.
    pub scale_factor_min_degree: f64,
    /// Floor of the stated ground-speed 1σ, m/s. Default 0.01.
    pub min_speed_std_mps: f64,
    /// Floor of the stated drift-angle 1σ, rad. Default 1e-4.
    pub min_drift_angle_std_rad: f64,
    /// The receiver's known fixed latency: a sample was measured this long before its stamp,
    /// and is fused at its stamp less this, s (≥ 0, ≤ `max_latency_s`). Default 0.
    pub delay_s: f64,
}

impl Default for DissConfig {
    fn default() -> Self {
        let g = GateConfig::default();
        DissConfig {
            enabled: true,
            gate: g,
            moved_gate_probability: None,
            moved_gate_recovery_s: None,
            scale_factor_std: 1e-3,
            scale_factor_min_degree: 0.5,
            min_speed_std_mps: 0.01,
            min_drift_angle_std_rad: 1e-4,
            delay_s: 0.0,
        }
    }
}

impl DissConfig {
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        refuse_flat_gate_keys(self.moved_gate_probability, self.moved_gate_recovery_s, prefix)?;
        self.gate.validate(prefix)?;
        if !(0.0..=1.0).contains(&self.scale_factor_min_degree) {
            return Err(ConfigError::at(prefix, "scale_factor_min_degree", "must be in [0, 1]"));
        }
        for (k, v) in [
            ("scale_factor_std", self.scale_factor_std),
            ("min_speed_std_mps", self.min_speed_std_mps),
            ("min_drift_angle_std_rad", self.min_drift_angle_std_rad),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::at(prefix, k, "must be finite and ≥ 0"));
            }
        }
        Ok(())
    }
}

pub struct Diss {
    cfg: DissConfig,
}

impl Diss {
    pub fn new(cfg: DissConfig) -> Self {
        Diss { cfg }
    }
}

impl SourceModel<2> for Diss {
    const ID: AidId = AidId::Diss;
    type Sample = DissSample;
    fn sample(sample: &AidSample) -> Option<&DissSample> {
        match sample {
            AidSample::Diss(s) => Some(s),
            _ => None,
        }
    }
    fn consider_states(&self) -> Vec<(usize, f64)> {
        vec![(DISS_SCALE, self.cfg.scale_factor_min_degree)]
    }
    fn typical_h(&self) -> SMatrix<f64, 2, N> {
        let mut h = SMatrix::<f64, 2, N>::zeros();
        h[(0, DVX)] = 1.0;
        h[(1, DVY)] = 1.0;
        h
    }
    fn check(&self, d: &DissSample) -> Result<(), SampleError> {
        if !(d.ground_speed_mps.is_finite() && d.ground_speed_mps >= 0.0 && d.ground_speed_mps <= ins_bounds::MAX_ABS_VEL_MPS) {
            let range = format!("[0, {}]", ins_bounds::MAX_ABS_VEL_MPS);
            return Err(SampleError::OutOfRange { field: "ground speed", value: d.ground_speed_mps, unit: "m/s", range });
        }
        // the documented range is (−π, π]; −π itself is the same direction and accepted
        if !(d.drift_angle_rad.is_finite() && d.drift_angle_rad.abs() <= PI) {
            return Err(SampleError::OutOfRange {
                field: "drift angle", value: d.drift_angle_rad, unit: "rad", range: "(−π, π]".into()
            });
        }
        if !(d.speed_std_mps.is_finite() && d.speed_std_mps > 0.0 && d.drift_angle_std_rad.is_finite() && d.drift_angle_std_rad > 0.0) {
            return Err(SampleError::Unstated("the stated ground-speed and drift-angle variances must be finite and > 0"));
        }
        Ok(())
    }
    fn form(&self, d: &DissSample, ins: &InsSample, _earth_radius_m: f64) -> Result<Formed<2>, SampleError> {
        let floored = d.speed_std_mps < self.cfg.min_speed_std_mps || d.drift_angle_std_rad < self.cfg.min_drift_angle_std_rad;
        let s_speed = d.speed_std_mps.max(self.cfg.min_speed_std_mps);
        let s_drift = d.drift_angle_std_rad.max(self.cfg.min_drift_angle_std_rad);
        let v = d.velocity_enu_mps(ins.yaw_rad);
        let mut h = self.typical_h();
        // the INS heading rotates the Doppler velocity: its azimuth error ψ enters z
        h[(0, PSI)] = v[1];
        h[(1, PSI)] = -v[0];
        // V_DISS = (1 + k)·V: z = … − k·V
        h[(0, DISS_SCALE)] = -v[0];
        h[(1, DISS_SCALE)] = -v[1];
        let track = ins.yaw_rad + d.drift_angle_rad;
        let (ct, st) = (track.cos(), track.sin());
        let s_along = s_speed * s_speed;
        let s_cross = (d.ground_speed_mps * s_drift).powi(2).max(1e-12);
        let r = SMatrix::<f64, 2, 2>::new(
            s_along * ct * ct + s_cross * st * st,
            (s_along - s_cross) * ct * st,
            (s_along - s_cross) * ct * st,
            s_along * st * st + s_cross * ct * ct,
        );
        let mut r = checked_cov(r, "the DISS velocity covariance")?;
        floor_cov(&mut r, 1e-8);
        let z = SVector::<f64, 2>::new(ins.vel_enu_mps[0] - v[0], ins.vel_enu_mps[1] - v[1]);
        Ok(Formed { meas: Measurement { z, h, r }, floored })
    }
}
