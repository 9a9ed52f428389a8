//! `channel3`: one horizontal channel [δV, φ, ε] of the INS error model, eq. (1.3.5).
//!
//! States: `dv` velocity error (m/s), `phi` platform tilt (rad), `eps` gyro drift (rad/s).
//! `A = [[0, −g, 0], [1/R, 0, 1], [0, 0, −μ]]` (the continuous form of Example 4.1); the drift is
//! first-order Gauss–Markov with inverse correlation time μ (the seed's β, renamed: DIGEST T11).
//! Noise channels: `accel` (accelerometer white noise, m/s², enters δV as B·dt) and `drift`
//! (the drift's driving noise; its intensity is the drift's stationary variance, (rad/s)²).

use super::{non_negative, positive, Discretisation, ErrorModel, FlightConditions, ModelError};
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};

/// Index of δV (m/s).
pub const DV: usize = 0;
/// Index of the platform tilt φ (rad).
pub const PHI: usize = 1;
/// Index of the gyro drift ε (rad/s).
pub const EPS: usize = 2;

/// Physical constants of the channel.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Channel3Params {
    /// g, m/s².
    pub gravity_mps2: f64,
    /// R, m.
    pub earth_radius_m: f64,
    /// μ, inverse correlation time of the drift, 1/s (seed: β = 0.01 /min = 1.667e-4 /s).
    pub drift_markov_per_s: f64,
}

impl Default for Channel3Params {
    fn default() -> Self {
        Channel3Params { gravity_mps2: super::GRAVITY_MPS2, earth_radius_m: super::EARTH_RADIUS_M, drift_markov_per_s: 0.01 / 60.0 }
    }
}

/// The validated model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Channel3 {
    p: Channel3Params,
}

impl Channel3 {
    pub fn new(p: Channel3Params) -> Result<Self, ModelError> {
        positive("gravity_mps2", p.gravity_mps2)?;
        positive("earth_radius_m", p.earth_radius_m)?;
        non_negative("drift_markov_per_s", p.drift_markov_per_s)?;
        Ok(Channel3 { p })
    }
    pub fn params(&self) -> &Channel3Params {
        &self.p
    }
}

impl ErrorModel<3, 2> for Channel3 {
    fn name(&self) -> &'static str {
        "channel3"
    }
    fn state_names(&self) -> [&'static str; 3] {
        ["dv", "phi", "eps"]
    }
    fn noise_names(&self) -> [&'static str; 2] {
        ["accel", "drift"]
    }
    fn noise_groups(&self) -> [usize; 2] {
        [0, 1]
    }
    fn system_matrix(&self, _cond: &FlightConditions) -> SMatrix<f64, 3, 3> {
        let p = &self.p;
        #[rustfmt::skip]
        let a = SMatrix::<f64, 3, 3>::new(
            0.0,                    -p.gravity_mps2, 0.0,
            1.0 / p.earth_radius_m, 0.0,             1.0,
            0.0,                    0.0,             -p.drift_markov_per_s,
        );
        a
    }
    fn noise_input(&self, dt_s: f64, method: Discretisation) -> SMatrix<f64, 3, 2> {
        let mut g = SMatrix::<f64, 3, 2>::zeros();
        g[(DV, 0)] = dt_s;
        g[(EPS, 1)] = super::markov_noise_gain(self.p.drift_markov_per_s, dt_s, method);
        g
    }
    fn check_conditions(&self, _cond: &FlightConditions) -> Result<(), ModelError> {
        Ok(()) // constant model: the conditions are not read
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::transition;

    /// The seed's Φ of (1.3.5) is exactly I + A·T; with T = 60 s the entries in minutes match.
    #[test]
    fn first_order_transition_is_the_seed_phi() {
        assert_eq!((DV, PHI, EPS), (0, 1, 2));
        let m = Channel3::new(Channel3Params::default()).unwrap();
        let a = m.system_matrix(&FlightConditions::default());
        let phi = transition(&a, 60.0, Discretisation::FirstOrder);
        let g = 9.81;
        assert_eq!(phi[(0, 1)], -g * 60.0);
        assert!((phi[(1, 0)] - 60.0 / 6.371e6).abs() < 1e-20);
        assert_eq!(phi[(1, 2)], 60.0);
        assert!((phi[(2, 2)] - (1.0 - 0.01)).abs() < 1e-15);
        let ex = transition(&a, 60.0, Discretisation::Exact);
        assert!((ex[(2, 2)] - (-0.01f64).exp()).abs() < 1e-14);
    }
}
