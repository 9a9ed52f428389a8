//! `test4`: the 4-state test model [x, δV, φ, ε] of (3.1.28)–(3.1.29).
//!
//! States: `x` path (position) error (m), `dv` (m/s), `phi` tilt (rad), `eps` drift (rad/s,
//! random walk: Φ₄₄ = 1). With z = δV the position is unobservable (DIGEST §2.5).
//! Noise channels: `accel` (m/s², enters δV as B·dt) and `drift_walk` (rad/s per √s: the drift
//! changes by √dt·w per step).

use super::{positive, Discretisation, ErrorModel, FlightConditions, ModelError};
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};

pub const X: usize = 0;
pub const DV: usize = 1;
pub const PHI: usize = 2;
pub const EPS: usize = 3;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Test4Params {
    /// g, m/s².
    pub gravity_mps2: f64,
    /// R₀, m.
    pub earth_radius_m: f64,
}

impl Default for Test4Params {
    fn default() -> Self {
        Test4Params { gravity_mps2: super::GRAVITY_MPS2, earth_radius_m: super::EARTH_RADIUS_M }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Test4 {
    p: Test4Params,
}

impl Test4 {
    pub fn new(p: Test4Params) -> Result<Self, ModelError> {
        positive("gravity_mps2", p.gravity_mps2)?;
        positive("earth_radius_m", p.earth_radius_m)?;
        Ok(Test4 { p })
    }
}

impl ErrorModel<4, 2> for Test4 {
    fn name(&self) -> &'static str {
        "test4"
    }
    fn state_names(&self) -> [&'static str; 4] {
        ["x", "dv", "phi", "eps"]
    }
    fn noise_names(&self) -> [&'static str; 2] {
        ["accel", "drift_walk"]
    }
    fn noise_groups(&self) -> [usize; 2] {
        [0, 1]
    }
    fn system_matrix(&self, _cond: &FlightConditions) -> SMatrix<f64, 4, 4> {
        let mut a = SMatrix::<f64, 4, 4>::zeros();
        a[(X, DV)] = 1.0;
        a[(DV, PHI)] = -self.p.gravity_mps2;
        a[(PHI, DV)] = 1.0 / self.p.earth_radius_m;
        a[(PHI, EPS)] = 1.0;
        a
    }
    fn noise_input(&self, dt_s: f64, _method: Discretisation) -> SMatrix<f64, 4, 2> {
        let mut g = SMatrix::<f64, 4, 2>::zeros();
        g[(DV, 0)] = dt_s;
        g[(EPS, 1)] = dt_s.sqrt();
        g
    }
    fn check_conditions(&self, _cond: &FlightConditions) -> Result<(), ModelError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::transition;

    #[test]
    fn first_order_phi_is_3_1_29() {
        let m = Test4::new(Test4Params::default()).unwrap();
        let phi = transition(&m.system_matrix(&FlightConditions::default()), 60.0, Discretisation::FirstOrder);
        #[rustfmt::skip]
        let expect = SMatrix::<f64, 4, 4>::new(
            1.0, 60.0,          0.0,          0.0,
            0.0, 1.0,           -9.81 * 60.0, 0.0,
            0.0, 60.0 / 6.371e6, 1.0,         60.0,
            0.0, 0.0,           0.0,          1.0,
        );
        assert_eq!(phi, expect);
    }
}
