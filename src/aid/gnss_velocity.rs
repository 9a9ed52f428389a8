//! GNSS velocity: `z = V_INS − V_GNSS` (east, north), `H` picks the velocity errors, `R` from the
//! message's covariance (its east/north block), raised to a floor.

use super::gate::refuse_flat_gate_keys;
use super::{checked_cov, floor_cov, AidId, AidSample, Formed, GateConfig, SampleError, SourceModel};
use crate::config::{ConfigError, MovedKey};
use crate::estimate::Measurement;
use crate::measure::{ins_bounds, GnssVelocitySample, InsSample};
use crate::model::platform::PLATFORM11_STATES as N;
use crate::model::platform::{DVX, DVY};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// `filter.gnss_velocity`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GnssVelocityConfig {
    /// Fuse `/gnss/velocity`. Default true.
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
    /// Floor of the stated per-axis velocity 1σ, m/s: a receiver claiming less is taken at this.
    /// Default 0.01.
    pub min_std_mps: f64,
    /// The receiver's known fixed latency: a sample was measured this long before its stamp,
    /// and is fused at its stamp less this, s (≥ 0, ≤ `max_latency_s`). Default 0.
    pub delay_s: f64,
}

impl Default for GnssVelocityConfig {
    fn default() -> Self {
        let g = GateConfig::default();
        GnssVelocityConfig {
            enabled: true,
            gate: g,
            moved_gate_probability: None,
            moved_gate_recovery_s: None,
            min_std_mps: 0.01,
            delay_s: 0.0,
        }
    }
}

impl GnssVelocityConfig {
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        refuse_flat_gate_keys(self.moved_gate_probability, self.moved_gate_recovery_s, prefix)?;
        self.gate.validate(prefix)?;
        if !(self.min_std_mps.is_finite() && self.min_std_mps >= 0.0) {
            return Err(ConfigError::at(prefix, "min_std_mps", "must be finite and ≥ 0"));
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
    const ID: AidId = AidId::GnssVelocity;
    type Sample = GnssVelocitySample;
    fn sample(sample: &AidSample) -> Option<&GnssVelocitySample> {
        match sample {
            AidSample::GnssVelocity(s) => Some(s),
            _ => None,
        }
    }
    fn typical_h(&self) -> SMatrix<f64, 2, N> {
        let mut h = SMatrix::<f64, 2, N>::zeros();
        h[(0, DVX)] = 1.0;
        h[(1, DVY)] = 1.0;
        h
    }
    fn check(&self, g: &GnssVelocitySample) -> Result<(), SampleError> {
        for (i, v) in g.vel_enu_mps.iter().enumerate() {
            if !v.is_finite() {
                return Err(SampleError::NotFinite { field: format!("velocity[{i}]") });
            }
            if v.abs() > ins_bounds::MAX_ABS_VEL_MPS {
                return Err(SampleError::Beyond {
                    field: format!("velocity[{i}]"),
                    value: *v,
                    limit: ins_bounds::MAX_ABS_VEL_MPS,
                    unit: "m/s",
                });
            }
        }
        let c = &g.covariance_m2ps2;
        checked_cov(SMatrix::<f64, 2, 2>::new(c[0], c[1], c[3], c[4]), "the east/north velocity covariance")?;
        Ok(())
    }
    fn form(&self, g: &GnssVelocitySample, ins: &InsSample, _earth_radius_m: f64) -> Result<Formed<2>, SampleError> {
        let c = &g.covariance_m2ps2;
        let mut r = checked_cov(SMatrix::<f64, 2, 2>::new(c[0], c[1], c[3], c[4]), "the east/north velocity covariance")?;
        let floored = floor_cov(&mut r, self.cfg.min_std_mps.powi(2));
        let z = SVector::<f64, 2>::new(ins.vel_enu_mps[0] - g.vel_enu_mps[0], ins.vel_enu_mps[1] - g.vel_enu_mps[1]);
        Ok(Formed { meas: Measurement { z, h: self.typical_h(), r }, floored })
    }
}
