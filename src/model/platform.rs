//! `platform8` (1.3.2)–(1.3.3) and `platform10` (platform8 + latitude/longitude errors of (1.3.1)).
//!
//! platform8 states: `dvx`, `dvy` east/north velocity errors (m/s); `alpha`, `beta`, `psi`
//! platform angles about east, north, up (rad); `ex`, `ey`, `ez` gyro drifts (rad/s, first-order
//! Gauss–Markov with parameter μ). With (1.3.3)'s structure, `Θ̇ = −ω×Θ + δω + ε` and the velocity
//! errors see `−Θ×f` with specific force (a_x, a_y, g):
//!
//! ```text
//!        dvx     dvy    alpha  beta   psi   ex ey ez
//! dvx  [ 0       0      0      −g     a_y   0  0  0 ]
//! dvy  [ 0       0      g      0      −a_x  0  0  0 ]
//! alpha[ 0       −1/R   0      f_z    −f_y  1  0  0 ]
//! beta [ 1/R     0      −f_z   0      f_x   0  1  0 ]      (T6: the matrix row, not the printed text)
//! psi  [ tanφ/R  0      f_y    −f_x   0     0  0  1 ]
//! ex..ez: −μ on the diagonal
//! ```
//! `f` = angular rate of the navigation trihedron (ω_E, ω_N, ω_U), `a` = horizontal acceleration
//! (T8: the seed's (1.3.4) writes f for a). Setting f = 0 gives the seed's discrete model (1.3.4).
//!
//! platform10 adds `dlat`, `dlon` (rad) with the δφ couplings of (1.3.1) after DIGEST T2–T4:
//! `δφ̇ = δV_y/R`, `δλ̇ = δV_x/(R cos φ) + V_x tan φ/(R cos φ)·δφ`, and δφ entering δV̇x
//! (`2u V_y cos φ + V_x V_y sec²φ/R`), δV̇y (`−(2u V_x cos φ + V_x² sec²φ/R)`), β̇ (`−u sin φ`) and
//! ψ̇ (`u cos φ + V_x sec²φ/R`). Like platform8 it leaves out the Coriolis/transport couplings
//! between the velocity errors themselves.
//!
//! Noise channels: `accel_x`, `accel_y` (m/s²) and `drift_x/y/z` (stationary variance of the drift).

use super::{non_negative, positive, Discretisation, ErrorModel, FlightConditions, ModelError};
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};

pub const DVX: usize = 0;
pub const DVY: usize = 1;
pub const ALPHA: usize = 2;
pub const BETA: usize = 3;
pub const PSI: usize = 4;
pub const EX: usize = 5;
pub const EY: usize = 6;
pub const EZ: usize = 7;
/// platform10 only: latitude error, rad.
pub const DLAT: usize = 8;
/// platform10 only: longitude error, rad.
pub const DLON: usize = 9;

/// Largest |latitude| the models accept (tan φ and sec φ blow up at the poles).
pub const MAX_ABS_LAT_RAD: f64 = 89.9 * std::f64::consts::PI / 180.0;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlatformParams {
    /// g, m/s².
    pub gravity_mps2: f64,
    /// R, m.
    pub earth_radius_m: f64,
    /// u, Earth rate, rad/s (platform10's δφ couplings).
    pub earth_rate_rps: f64,
    /// μ, drift Markov parameter, 1/s (0 = random constant drift).
    pub drift_markov_per_s: f64,
}

impl Default for PlatformParams {
    fn default() -> Self {
        PlatformParams {
            gravity_mps2: super::GRAVITY_MPS2,
            earth_radius_m: super::EARTH_RADIUS_M,
            earth_rate_rps: super::EARTH_RATE_RPS,
            drift_markov_per_s: 0.01 / 60.0,
        }
    }
}

impl PlatformParams {
    fn validate(&self) -> Result<(), ModelError> {
        positive("gravity_mps2", self.gravity_mps2)?;
        positive("earth_radius_m", self.earth_radius_m)?;
        non_negative("earth_rate_rps", self.earth_rate_rps)?;
        non_negative("drift_markov_per_s", self.drift_markov_per_s)?;
        Ok(())
    }
}

fn check_lat(cond: &FlightConditions) -> Result<(), ModelError> {
    cond.validate()?;
    if cond.lat_rad.abs() > MAX_ABS_LAT_RAD {
        return Err(ModelError::PolarLatitude { lat_rad: cond.lat_rad });
    }
    Ok(())
}

/// The 8-state model. Time-varying through the flight conditions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Platform8 {
    p: PlatformParams,
}

impl Platform8 {
    pub fn new(p: PlatformParams) -> Result<Self, ModelError> {
        p.validate()?;
        Ok(Platform8 { p })
    }
    pub fn params(&self) -> &PlatformParams {
        &self.p
    }
}

/// Fills the platform8 block (rows/cols 0..8) of a larger matrix.
fn fill_platform8<const N: usize>(p: &PlatformParams, c: &FlightConditions, a: &mut SMatrix<f64, N, N>) {
    let (g, r) = (p.gravity_mps2, p.earth_radius_m);
    a[(DVX, BETA)] = -g;
    a[(DVX, PSI)] = c.accel_north_mps2;
    a[(DVY, ALPHA)] = g;
    a[(DVY, PSI)] = -c.accel_east_mps2;
    a[(ALPHA, DVY)] = -1.0 / r;
    a[(ALPHA, BETA)] = c.rate_up_rps;
    a[(ALPHA, PSI)] = -c.rate_north_rps;
    a[(ALPHA, EX)] = 1.0;
    a[(BETA, DVX)] = 1.0 / r;
    a[(BETA, ALPHA)] = -c.rate_up_rps;
    a[(BETA, PSI)] = c.rate_east_rps;
    a[(BETA, EY)] = 1.0;
    a[(PSI, DVX)] = c.lat_rad.tan() / r;
    a[(PSI, ALPHA)] = c.rate_north_rps;
    a[(PSI, BETA)] = -c.rate_east_rps;
    a[(PSI, EZ)] = 1.0;
    for k in [EX, EY, EZ] {
        a[(k, k)] = -p.drift_markov_per_s;
    }
}

fn fill_platform_noise<const N: usize>(p: &PlatformParams, dt_s: f64, method: Discretisation, g: &mut SMatrix<f64, N, 5>) {
    g[(DVX, 0)] = dt_s;
    g[(DVY, 1)] = dt_s;
    let m = super::markov_noise_gain(p.drift_markov_per_s, dt_s, method);
    g[(EX, 2)] = m;
    g[(EY, 3)] = m;
    g[(EZ, 4)] = m;
}

const PLATFORM8_NAMES: [&str; 8] = ["dvx", "dvy", "alpha", "beta", "psi", "ex", "ey", "ez"];
const PLATFORM_NOISE: [&str; 5] = ["accel_x", "accel_y", "drift_x", "drift_y", "drift_z"];

impl ErrorModel<8, 5> for Platform8 {
    fn name(&self) -> &'static str {
        "platform8"
    }
    fn state_names(&self) -> [&'static str; 8] {
        PLATFORM8_NAMES
    }
    fn noise_names(&self) -> [&'static str; 5] {
        PLATFORM_NOISE
    }
    fn noise_groups(&self) -> [usize; 5] {
        [0, 0, 1, 1, 1]
    }
    fn system_matrix(&self, c: &FlightConditions) -> SMatrix<f64, 8, 8> {
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        fill_platform8(&self.p, c, &mut a);
        a
    }
    fn noise_input(&self, dt_s: f64, method: Discretisation) -> SMatrix<f64, 8, 5> {
        let mut g = SMatrix::<f64, 8, 5>::zeros();
        fill_platform_noise(&self.p, dt_s, method, &mut g);
        g
    }
    fn check_conditions(&self, cond: &FlightConditions) -> Result<(), ModelError> {
        check_lat(cond)
    }
}

/// platform8 + latitude/longitude errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Platform10 {
    p: PlatformParams,
}

impl Platform10 {
    pub fn new(p: PlatformParams) -> Result<Self, ModelError> {
        p.validate()?;
        Ok(Platform10 { p })
    }

    pub fn params(&self) -> &PlatformParams {
        &self.p
    }
}

impl ErrorModel<10, 5> for Platform10 {
    fn name(&self) -> &'static str {
        "platform10"
    }
    fn state_names(&self) -> [&'static str; 10] {
        ["dvx", "dvy", "alpha", "beta", "psi", "ex", "ey", "ez", "dlat", "dlon"]
    }
    fn noise_names(&self) -> [&'static str; 5] {
        PLATFORM_NOISE
    }
    fn noise_groups(&self) -> [usize; 5] {
        [0, 0, 1, 1, 1]
    }
    fn system_matrix(&self, c: &FlightConditions) -> SMatrix<f64, 10, 10> {
        let mut a = SMatrix::<f64, 10, 10>::zeros();
        fill_platform8(&self.p, c, &mut a);
        let (r, u) = (self.p.earth_radius_m, self.p.earth_rate_rps);
        let (s, co, t) = (c.lat_rad.sin(), c.lat_rad.cos(), c.lat_rad.tan());
        let sec2 = 1.0 / (co * co);
        let (vx, vy) = (c.vel_east_mps, c.vel_north_mps);
        // Coriolis and transport terms of (1.3.1): invisible to velocity aiding (absorbed at
        // every update), but an hour of autonomous flight on angles alone drifts 0.05 m/s per
        // 10 min without them (issue 10, tests/integration/autonomous.rs)
        a[(DVX, DVX)] = vy * t / r;
        a[(DVX, DVY)] = 2.0 * u * s + vx * t / r;
        a[(DVY, DVX)] = -2.0 * (u * s + vx * t / r);
        a[(DVX, DLAT)] = 2.0 * u * vy * co + vx * vy * sec2 / r;
        a[(DVY, DLAT)] = -(2.0 * u * vx * co + vx * vx * sec2 / r);
        a[(BETA, DLAT)] = -u * s;
        a[(PSI, DLAT)] = u * co + vx * sec2 / r;
        a[(DLAT, DVY)] = 1.0 / r;
        a[(DLON, DVX)] = 1.0 / (r * co);
        a[(DLON, DLAT)] = vx * t / (r * co);
        a
    }
    fn noise_input(&self, dt_s: f64, method: Discretisation) -> SMatrix<f64, 10, 5> {
        let mut g = SMatrix::<f64, 10, 5>::zeros();
        fill_platform_noise(&self.p, dt_s, method, &mut g);
        g
    }
    fn check_conditions(&self, cond: &FlightConditions) -> Result<(), ModelError> {
        check_lat(cond)
    }
}

/// State index of the DISS ground-speed scale-factor error in [`Platform11`] (dimensionless).
pub const DISS_SCALE: usize = 10;
/// States of [`Platform11`] (the pipeline's model).
pub const PLATFORM11_STATES: usize = 11;

/// `platform11`'s state names, in state order.
pub const PLATFORM11_STATE_NAMES: [&str; PLATFORM11_STATES] =
    ["dvx", "dvy", "alpha", "beta", "psi", "ex", "ey", "ez", "dlat", "dlon", "diss_k"];
/// States of [`Platform14`] (the autonomous mode's model).
pub const PLATFORM14_STATES: usize = 14;
/// Noise channels of the platform models (two accelerometers, three gyros).
pub const PLATFORM_NOISE_CHANNELS: usize = 5;

/// `platform10` plus the DISS ground-speed scale-factor error `k` as a random constant
/// (`k̇ = 0`): the Doppler meter's along-track error is `k·V`, a bias that white measurement
/// noise cannot represent, so it is estimated (observable wherever GNSS and DISS overlap, or in
/// turns) and its uncertainty stays in the published covariance where it is not.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Platform11 {
    inner: Platform10,
}

impl Platform11 {
    pub fn new(p: PlatformParams) -> Result<Self, ModelError> {
        Ok(Platform11 { inner: Platform10::new(p)? })
    }

    /// The sphere the model's position errors are measured on, m.
    pub fn earth_radius_m(&self) -> f64 {
        self.inner.params().earth_radius_m
    }
}

impl ErrorModel<PLATFORM11_STATES, PLATFORM_NOISE_CHANNELS> for Platform11 {
    fn name(&self) -> &'static str {
        "platform11"
    }
    fn state_names(&self) -> [&'static str; 11] {
        PLATFORM11_STATE_NAMES
    }
    fn noise_names(&self) -> [&'static str; 5] {
        PLATFORM_NOISE
    }
    fn noise_groups(&self) -> [usize; 5] {
        [0, 0, 1, 1, 1]
    }
    fn system_matrix(&self, c: &FlightConditions) -> SMatrix<f64, 11, 11> {
        let mut a = SMatrix::<f64, 11, 11>::zeros();
        a.fixed_view_mut::<10, 10>(0, 0).copy_from(&self.inner.system_matrix(c));
        a
    }
    fn noise_input(&self, dt_s: f64, method: Discretisation) -> SMatrix<f64, 11, 5> {
        let mut g = SMatrix::<f64, 11, 5>::zeros();
        g.fixed_view_mut::<10, 5>(0, 0).copy_from(&self.inner.noise_input(dt_s, method));
        g
    }
    fn check_conditions(&self, cond: &FlightConditions) -> Result<(), ModelError> {
        check_lat(cond)
    }
}

/// State indices of the pick-off reference in [`Platform14`]: the platform angles at the instant
/// the reconstruction's zero refers to (rad, constant).
pub const REF_ALPHA: usize = 11;
pub const REF_BETA: usize = 12;
pub const REF_PSI: usize = 13;

/// `platform11` plus the pick-off reference `c = (α, β, ψ)(t₀) − Θ_rec(t₀)` as three random
/// constants: what the autonomous mode estimates with.
///
/// Why: the precession-angle reconstruction (2.2.3)/(2.2.4) starts from zero initial conditions,
/// so it gives the platform angles *relative to where they were when the gyros' integration
/// started*, `Θ_rec(t) = Θ(t) − c`, never the absolute misalignment. The measurement is therefore
/// `z = Θ_rec = H x` with `H = [I₃ on α β ψ, −I₃ on the reference]`; at the hand-over the reference
/// is a clone of the angle states (estimate `Θ̂ − Θ_rec`, covariance rows of Θ), which is exact,
/// and on leaving the mode it is marginalised out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Platform14 {
    inner: Platform11,
}

impl Platform14 {
    pub fn new(p: PlatformParams) -> Result<Self, ModelError> {
        Ok(Platform14 { inner: Platform11::new(p)? })
    }

    pub fn from_platform11(inner: Platform11) -> Self {
        Platform14 { inner }
    }

    pub fn earth_radius_m(&self) -> f64 {
        self.inner.earth_radius_m()
    }
}

impl ErrorModel<PLATFORM14_STATES, PLATFORM_NOISE_CHANNELS> for Platform14 {
    fn name(&self) -> &'static str {
        "platform14"
    }
    fn state_names(&self) -> [&'static str; 14] {
        ["dvx", "dvy", "alpha", "beta", "psi", "ex", "ey", "ez", "dlat", "dlon", "diss_k", "ref_alpha", "ref_beta", "ref_psi"]
    }
    fn noise_names(&self) -> [&'static str; 5] {
        PLATFORM_NOISE
    }
    fn noise_groups(&self) -> [usize; 5] {
        [0, 0, 1, 1, 1]
    }
    fn system_matrix(&self, c: &FlightConditions) -> SMatrix<f64, 14, 14> {
        let mut a = SMatrix::<f64, 14, 14>::zeros();
        a.fixed_view_mut::<11, 11>(0, 0).copy_from(&self.inner.system_matrix(c));
        a
    }
    fn noise_input(&self, dt_s: f64, method: Discretisation) -> SMatrix<f64, 14, 5> {
        let mut g = SMatrix::<f64, 14, 5>::zeros();
        g.fixed_view_mut::<11, 5>(0, 0).copy_from(&self.inner.noise_input(dt_s, method));
        g
    }
    fn check_conditions(&self, cond: &FlightConditions) -> Result<(), ModelError> {
        check_lat(cond)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::EARTH_RATE_RPS;

    /// The angle block is −[ω×] (skew-symmetric): the structural check of DIGEST §2.1 that the
    /// printed (1.3.1) fails (T3) and the matrix (1.3.3) passes.
    #[test]
    fn angle_coupling_is_skew_symmetric() {
        let m = Platform8::new(PlatformParams::default()).unwrap();
        let c = FlightConditions::level(0.973, 150.0, -40.0, 6.371e6);
        let a = m.system_matrix(&c);
        for i in ALPHA..=PSI {
            for j in ALPHA..=PSI {
                assert_eq!(a[(i, j)], -a[(j, i)], "({i},{j})");
            }
        }
        assert_eq!(a[(ALPHA, PSI)], -c.rate_north_rps);
        assert!((c.rate_north_rps - (EARTH_RATE_RPS * 0.973f64.cos() + 150.0 / 6.371e6)).abs() < 1e-18);
    }

    /// Schuler loops of DIGEST §0: δV̇x = −gβ, β̇ = δVx/R and δV̇y = +gα, α̇ = −δVy/R.
    #[test]
    fn schuler_signs() {
        let m = Platform8::new(PlatformParams::default()).unwrap();
        let a = m.system_matrix(&FlightConditions::default());
        assert!(a[(DVX, BETA)] < 0.0 && a[(BETA, DVX)] > 0.0);
        assert!(a[(DVY, ALPHA)] > 0.0 && a[(ALPHA, DVY)] < 0.0);
    }

    #[test]
    fn platform10_contains_platform8_and_latitude_kinematics() {
        let p = PlatformParams::default();
        let c = FlightConditions::level(0.9, 100.0, 50.0, p.earth_radius_m);
        let a8 = Platform8::new(p).unwrap().system_matrix(&c);
        let a10 = Platform10::new(p).unwrap().system_matrix(&c);
        // platform8 plus the Coriolis/transport terms of (1.3.1) in the velocity block
        let mut d = a10.fixed_view::<8, 8>(0, 0).clone_owned() - a8;
        let (u, r, lat) = (p.earth_rate_rps, p.earth_radius_m, 0.9f64);
        assert!((d[(DVX, DVX)] - 50.0 * lat.tan() / r).abs() < 1e-18);
        assert!((d[(DVX, DVY)] - (2.0 * u * lat.sin() + 100.0 * lat.tan() / r)).abs() < 1e-18);
        assert!((d[(DVY, DVX)] + 2.0 * (u * lat.sin() + 100.0 * lat.tan() / r)).abs() < 1e-18);
        for (i, j) in [(DVX, DVX), (DVX, DVY), (DVY, DVX)] {
            d[(i, j)] = 0.0;
        }
        assert_eq!(d, SMatrix::<f64, 8, 8>::zeros());
        assert_eq!(a10[(DLAT, DVY)], 1.0 / p.earth_radius_m);
        assert!((a10[(DLON, DVX)] - 1.0 / (p.earth_radius_m * 0.9f64.cos())).abs() < 1e-20);
    }

    #[test]
    fn polar_latitude_is_rejected() {
        let m = Platform8::new(PlatformParams::default()).unwrap();
        let c = FlightConditions { lat_rad: 89.95f64.to_radians(), ..Default::default() };
        assert!(matches!(m.check_conditions(&c), Err(ModelError::PolarLatitude { .. })));
    }
}
