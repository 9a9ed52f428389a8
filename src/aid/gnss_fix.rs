//! GNSS position fix: `z = INS position − fix` as latitude/longitude errors (rad, longitude the
//! short way across the date line); `R` from the ENU position covariance (m²) over the radii of
//! the sphere the model uses, raised to a floor.

use super::{checked_cov, floor_cov, Formed, GateConfig, SourceModel, N};
use crate::estimate::Measurement;
use crate::measure::{ins_bounds, wrap_pi, Input, InsSample};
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
    /// Chi-square gate probability (dof 2); null = no gate. Default 0.9999.
    pub gate_probability: Option<f64>,
    /// Lock-out recovery after this long of rejections, s (0 = never). Default 30.
    pub gate_recovery_s: f64,
    /// Floor of the stated horizontal position 1σ, m. Default 0.5.
    pub min_horizontal_std_m: f64,
}

impl Default for GnssFixConfig {
    fn default() -> Self {
        let g = GateConfig::default();
        GnssFixConfig {
            enabled: false,
            gate_probability: g.gate_probability,
            gate_recovery_s: g.gate_recovery_s,
            min_horizontal_std_m: 0.5,
        }
    }
}

impl GnssFixConfig {
    pub fn gate(&self) -> GateConfig {
        GateConfig { gate_probability: self.gate_probability, gate_recovery_s: self.gate_recovery_s }
    }
    pub fn validate(&self, prefix: &str) -> Result<(), (String, String)> {
        self.gate().validate(prefix)?;
        if !(self.min_horizontal_std_m.is_finite() && self.min_horizontal_std_m >= 0.0) {
            return Err((format!("{prefix}.min_horizontal_std_m"), "must be finite and ≥ 0".into()));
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
    fn name(&self) -> &'static str {
        "gnss_fix"
    }
    fn accepts(&self, input: &Input) -> bool {
        matches!(input, Input::GnssFix(_))
    }
    fn typical_h(&self) -> SMatrix<f64, 2, N> {
        let mut h = SMatrix::<f64, 2, N>::zeros();
        h[(0, DLAT)] = 1.0;
        h[(1, DLON)] = 1.0;
        h
    }
    fn check(&self, input: &Input) -> Result<(), String> {
        let Input::GnssFix(f) = input else { return Err("not a GNSS fix".into()) };
        if !(f.lat_rad.is_finite() && f.lat_rad.abs() <= ins_bounds::MAX_ABS_LAT_RAD) {
            return Err(format!("latitude {} rad is not finite or beyond ±89.5°", f.lat_rad));
        }
        if !(f.lon_rad.is_finite() && f.lon_rad.abs() <= ins_bounds::MAX_ABS_LON_RAD) {
            return Err(format!("longitude {} rad is not finite or absurd", f.lon_rad));
        }
        if f.position_covariance_type == 0 {
            return Err("position covariance type is UNKNOWN (0): nothing to weight the fix by".into());
        }
        let c = &f.position_covariance_m2;
        checked_cov(SMatrix::<f64, 2, 2>::new(c[0], c[1], c[3], c[4]), "the east/north position covariance")?;
        Ok(())
    }
    fn form(&self, input: &Input, ins: &InsSample, earth_radius_m: f64) -> Result<Formed<2>, String> {
        let Input::GnssFix(f) = input else { return Err("not a GNSS fix".into()) };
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
