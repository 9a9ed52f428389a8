//! GNSS position fix: `z = INS position − fix` as latitude/longitude errors (rad, longitude the
//! short way across the date line); `R` from the ENU position covariance (m²) over the radii of
//! the sphere the model uses, raised to a floor.

use super::gate::refuse_flat_gate_keys;
use super::{checked_cov, floor_cov, AidId, AidSample, Formed, GateConfig, SampleError, SourceModel};
use crate::config::{ConfigError, MovedKey};
use crate::estimate::Measurement;
use crate::measure::{ins_bounds, wrap_pi, GnssFixSample, InsSample};
use crate::model::platform::PLATFORM11_STATES as N;
use crate::model::platform::{DLAT, DLON};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// `filter.gnss_fix`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GnssFixConfig {
    /// Subscribe `/gnss/fix` and fuse it (the fixes correct the latitude/longitude errors, which
    /// velocity aiding leaves to drift). Default false.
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
    /// Floor of the stated horizontal position 1σ, m. Default 0.5.
    pub min_horizontal_std_m: f64,
    /// The receiver's known fixed latency: a sample was measured this long before its stamp,
    /// and is fused at its stamp less this, s (≥ 0, ≤ `max_latency_s`). Default 0.
    pub delay_s: f64,
}

impl Default for GnssFixConfig {
    fn default() -> Self {
        let g = GateConfig::default();
        GnssFixConfig {
            enabled: false,
            gate: g,
            moved_gate_probability: None,
            moved_gate_recovery_s: None,
            min_horizontal_std_m: 0.5,
            delay_s: 0.0,
        }
    }
}

impl GnssFixConfig {
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        refuse_flat_gate_keys(self.moved_gate_probability, self.moved_gate_recovery_s, prefix)?;
        self.gate.validate(prefix)?;
        if !(self.min_horizontal_std_m.is_finite() && self.min_horizontal_std_m >= 0.0) {
            return Err(ConfigError::at(prefix, "min_horizontal_std_m", "must be finite and ≥ 0"));
        }
        Ok(())
    }
}

pub struct GnssFix {
    cfg: GnssFixConfig,
}

impl GnssFix {
    pub fn new(cfg: GnssFixConfig) -> Self {
        GnssFix { cfg }
    }
}

impl SourceModel<2> for GnssFix {
    const ID: AidId = AidId::GnssFix;
    type Sample = GnssFixSample;
    fn sample(sample: &AidSample) -> Option<&GnssFixSample> {
        match sample {
            AidSample::GnssFix(s) => Some(s),
            _ => None,
        }
    }
    fn typical_h(&self) -> SMatrix<f64, 2, N> {
        let mut h = SMatrix::<f64, 2, N>::zeros();
        h[(0, DLAT)] = 1.0;
        h[(1, DLON)] = 1.0;
        h
    }
    fn check(&self, f: &GnssFixSample) -> Result<(), SampleError> {
        if !(f.lat_rad.is_finite() && f.lat_rad.abs() <= ins_bounds::MAX_ABS_LAT_RAD) {
            return Err(SampleError::Absurd { field: "latitude", value: f.lat_rad, unit: "rad", why: "not finite or beyond ±89.5°" });
        }
        if !(f.lon_rad.is_finite() && f.lon_rad.abs() <= ins_bounds::MAX_ABS_LON_RAD) {
            return Err(SampleError::Absurd { field: "longitude", value: f.lon_rad, unit: "rad", why: "not finite or absurd" });
        }
        if f.position_covariance_type == 0 {
            return Err(SampleError::Unstated("position covariance type is UNKNOWN (0): nothing to weight the fix by"));
        }
        let c = &f.position_covariance_m2;
        checked_cov(SMatrix::<f64, 2, 2>::new(c[0], c[1], c[3], c[4]), "the east/north position covariance")?;
        Ok(())
    }
    fn form(&self, f: &GnssFixSample, ins: &InsSample, earth_radius_m: f64) -> Result<Formed<2>, SampleError> {
        let c = &f.position_covariance_m2;
        // ENU east/north block → (north, east) order of (dlat, dlon)
        let mut enu = checked_cov(SMatrix::<f64, 2, 2>::new(c[0], c[1], c[3], c[4]), "the east/north position covariance")?;
        let floored = floor_cov(&mut enu, self.cfg.min_horizontal_std_m.powi(2));
        let (rn, re) = (earth_radius_m, earth_radius_m * ins.lat_rad.cos());
        let r =
            SMatrix::<f64, 2, 2>::new(enu[(1, 1)] / (rn * rn), enu[(0, 1)] / (rn * re), enu[(1, 0)] / (rn * re), enu[(0, 0)] / (re * re));
        let z = SVector::<f64, 2>::new(ins.lat_rad - f.lat_rad, wrap_pi(ins.lon_rad - f.lon_rad));
        Ok(Formed { meas: Measurement { z, h: self.typical_h(), r }, floored })
    }
}
