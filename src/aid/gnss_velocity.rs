//! GNSS velocity: `z = V_INS − V_GNSS` (east, north), `H` picks the velocity errors, `R` from the
//! message's covariance (its east/north block), raised to a floor.

use super::{checked_cov, floor_cov, Formed, GateConfig, SourceModel, N};
use crate::estimate::Measurement;
use crate::measure::{ins_bounds, Input, InsSample};
use crate::model::platform::{DVX, DVY};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// `filter.gnss_velocity`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GnssVelocityConfig {
    /// Fuse `/gnss/velocity`. Default true.
    pub enabled: bool,
    /// Chi-square gate probability (dof 2); null = no gate. Default 0.9999 (NIS > 18.4 rejected).
    pub gate_probability: Option<f64>,
    /// Lock-out recovery after this long of rejections, s (0 = never). Default 30.
    pub gate_recovery_s: f64,
    /// Floor of the stated per-axis velocity 1σ, m/s: a receiver claiming less is taken at this.
    /// Default 0.01.
    pub min_std_mps: f64,
}

impl Default for GnssVelocityConfig {
    fn default() -> Self {
        let g = GateConfig::default();
        GnssVelocityConfig { enabled: true, gate_probability: g.gate_probability, gate_recovery_s: g.gate_recovery_s, min_std_mps: 0.01 }
    }
}

impl GnssVelocityConfig {
    pub fn gate(&self) -> GateConfig {
        GateConfig { gate_probability: self.gate_probability, gate_recovery_s: self.gate_recovery_s }
    }
    pub fn validate(&self, prefix: &str) -> Result<(), (String, String)> {
        self.gate().validate(prefix)?;
        if !(self.min_std_mps.is_finite() && self.min_std_mps >= 0.0) {
            return Err((format!("{prefix}.min_std_mps"), "must be finite and ≥ 0".into()));
        }
        Ok(())
    }
}

pub struct GnssVelocity {
    cfg: GnssVelocityConfig,
}

impl GnssVelocity {
    pub fn new(cfg: GnssVelocityConfig) -> Self {
        GnssVelocity { cfg }
    }
}

impl SourceModel<2> for GnssVelocity {
    fn name(&self) -> &'static str {
        "gnss_velocity"
    }
    fn accepts(&self, input: &Input) -> bool {
        matches!(input, Input::GnssVelocity(_))
    }
    fn typical_h(&self) -> SMatrix<f64, 2, N> {
        let mut h = SMatrix::<f64, 2, N>::zeros();
        h[(0, DVX)] = 1.0;
        h[(1, DVY)] = 1.0;
        h
    }
    fn velocity_for_overload(&self, input: &Input) -> Option<(f64, [f64; 3])> {
        match input {
            Input::GnssVelocity(g) if g.vel_enu_mps.iter().all(|v| v.is_finite()) => Some((g.stamp_s, g.vel_enu_mps)),
            _ => None,
        }
    }
    fn check(&self, input: &Input) -> Result<(), String> {
        let Input::GnssVelocity(g) = input else { return Err("not a GNSS velocity".into()) };
        for (i, v) in g.vel_enu_mps.iter().enumerate() {
            if !v.is_finite() {
                return Err(format!("velocity[{i}] is not finite"));
            }
            if v.abs() > ins_bounds::MAX_ABS_VEL_MPS {
                return Err(format!("velocity[{i}] = {v} m/s is beyond {} m/s", ins_bounds::MAX_ABS_VEL_MPS));
            }
        }
        let c = &g.covariance_m2ps2;
        checked_cov(SMatrix::<f64, 2, 2>::new(c[0], c[1], c[3], c[4]), "the east/north velocity covariance")?;
        Ok(())
    }
    fn form(&self, input: &Input, ins: &InsSample, _earth_radius_m: f64) -> Result<Formed<2>, String> {
        let Input::GnssVelocity(g) = input else { return Err("not a GNSS velocity".into()) };
        let c = &g.covariance_m2ps2;
        let mut r = checked_cov(SMatrix::<f64, 2, 2>::new(c[0], c[1], c[3], c[4]), "the east/north velocity covariance")?;
        let floored = floor_cov(&mut r, self.cfg.min_std_mps.powi(2));
        let z = SVector::<f64, 2>::new(ins.vel_enu_mps[0] - g.vel_enu_mps[0], ins.vel_enu_mps[1] - g.vel_enu_mps[1]);
        Ok(Formed { meas: Measurement { z, h: self.typical_h(), r }, floored })
    }
}
