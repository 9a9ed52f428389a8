//! The autonomous source: platform angles reconstructed from the gyros' precession angles
//! (monograph §2.2, DIGEST §3, §16 V2) as the measurement of the INS errors when there is no
//! external velocity.
//!
//! The reconstruction starts from zero initial conditions, so it measures the platform angles
//! relative to a reference: `z = Θ(t) − c + v` with `c` constant. The source therefore estimates
//! with [`Platform14`] — `platform11` plus `c` — and an estimator of its own from the one registry
//! (`filter.autonomous.estimator`; kalman by default, see docs/autonomous.md). Hand-over is exact
//! in both directions:
//!
//! - **seating** (entering the mode, or whenever someone else changed the estimate): `c` is a
//!   clone of the angle states, `ĉ = Θ̂ − z`, `Cov(c) = P_ΘΘ + R`, `Cov(c, x) = P_xΘ`; the seating
//!   sample itself is used up by it (its innovation would be zero);
//! - **leaving**: the pipeline's estimate is the 11-state marginal after every step, so the aided
//!   sources take over with no jump.
//!
//! A gated run longer than `gate.recovery_s` re-seats the reference (the natural recovery: the
//! reference, not the INS, is what a lock-out makes stale).

use super::gate::refuse_flat_gate_keys;
use super::{
    Aid, AidId, AidSample, AidStatus, EstimatorSetup, GateConfig, Implausible, Rejection, SampleError, SharedEstimate, UpdateReport,
};
use crate::config::{ConfigError, MovedKey};
use crate::estimate::{registry, BuildContext, Estimate, EstimateError, EstimatorKind, EstimatorSpec, Gaussian, Measurement, StepReport};
use crate::measure::precession::FormationConfig;
use crate::measure::InsSample;
use crate::model::platform::{ALPHA, DVX, DVY, PLATFORM11_STATES as N, PLATFORM14_STATES as NA, REF_ALPHA};
use crate::model::{FlightConditions, Platform14};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Platform angles formed by the pipeline from the precession angles, on the platform axes: the
/// autonomous source's sample (never read from a topic or a log).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlatformAngleSample {
    pub t_s: f64,
    /// (α, β, ψ) relative to where they were when the formation started, rad.
    pub angles_rad: [f64; 3],
    /// Stated 1σ of each angle, rad.
    pub std_rad: f64,
    /// Restarts of the formation so far: a new epoch has a new zero (the reference re-seats).
    pub epoch: u64,
}

/// Which reconstruction is the measurement.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Approximation {
    /// (2.2.3).
    First,
    /// (2.2.4).
    #[default]
    Second,
}

/// How the autonomous mode corrects.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The estimator on `platform14` with `z = Θ − c` (DIGEST §16 V2).
    #[default]
    Filter,
    /// The monograph's cheap variant (2.2.5): the velocity errors integrated from the
    /// reconstructed angles, `δV̇x = −gΦ_β + f_y Φ_ψ`, `δV̇y = gΦ_α − f_x Φ_ψ` (T16's sign), from
    /// the hand-over estimate (the angles as `Θ̂(t₀) + Θ_rec(t) − Θ_rec(t₀)`), position errors
    /// integrated from those; the covariance is the prediction's (no information is claimed).
    VelocityIntegral,
}

/// `filter.autonomous`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutonomousConfig {
    /// Switch to the autonomous mode when no external velocity (GNSS, DISS) was fused for
    /// `after_s` and the precession angles are fresh. Default true.
    pub enabled: bool,
    /// No external velocity fused for this long (by stamp) → autonomous, s (> 0). Default 2.
    pub after_s: f64,
    /// Precession angles older than this (no sample formed) are stale, s (> 0). Default 0.5.
    pub stale_s: f64,
    /// Estimator of the mode (parameters from its own key: `filter.kalman`, …). Default kalman:
    /// the angles leave velocity errors, drifts and the azimuth unobservable apart, and an
    /// adaptive noise model (DIGEST §16 V2's proposal) shrinks P along that direction
    /// (docs/autonomous.md).
    pub estimator: EstimatorKind,
    /// One reconstructed sample is fused per this period, s (> 0). Default 1.
    pub fuse_period_s: f64,
    /// Which reconstruction is the measurement. Default second.
    pub approximation: Approximation,
    /// `filter` | `velocity_integral` (the cheap variant (2.2.5)). Default filter.
    pub method: Method,
    /// Stated 1σ of a reconstructed angle (pick-off noise through the formation + approximation
    /// error), rad (> 0). Default 1e-6.
    pub angle_std_rad: f64,
    /// Gate and lock-out recovery: `gate.probability` (chi-square probability, dof 3; null = no
    /// gate; default 0.9999) and `gate.recovery_s` (s, 0 = never; default 30).
    pub gate: GateConfig,
    #[doc(hidden)]
    #[serde(rename = "gate_probability", default, deserialize_with = "crate::config::moved", skip_serializing)]
    pub moved_gate_probability: Option<MovedKey>,
    #[doc(hidden)]
    #[serde(rename = "gate_recovery_s", default, deserialize_with = "crate::config::moved", skip_serializing)]
    pub moved_gate_recovery_s: Option<MovedKey>,
    /// An update that would move the velocity-error estimate by more than this since the
    /// hand-over is refused, m/s (> 0): the angle *rate* is read as velocity error (α̇ ∋ −δV/R),
    /// so pick-offs that see a motion that is not INS error (a stabilisation-loop error of 1e-4
    /// rad at a 10-min period already means 30 m/s) must not be followed silently. Default 5 (a
    /// platform INS's Schuler-bounded velocity error changes by well below that).
    pub max_velocity_error_mps: f64,
    /// ... or by more than this many σ of what prediction alone allows the velocity error to have
    /// done since the hand-over, whichever is larger (> 0). Default 5. Why: from a cold start
    /// the prior itself allows the velocity error to move by several m/s within the hour (tilt
    /// 3e-4 rad alone swings it by 2.4 m/s), so a fixed 5 m/s abandoned the mode in 30 of 50
    /// draws of the pipeline's own prior (issue 21, docs/autonomous.md, "Over draws").
    pub max_velocity_error_sigma: f64,
    /// The online formation (gyro constants, axis map, differentiator).
    pub formation: FormationConfig,
    /// The pick-offs' known fixed latency: a precession sample was measured this long before its
    /// stamp, and is taken (by the formation, the compensation and this mode) at its stamp less
    /// this, s (≥ 0, ≤ `max_latency_s`). Default 0.
    pub delay_s: f64,
}

impl Default for AutonomousConfig {
    fn default() -> Self {
        let g = GateConfig::default();
        AutonomousConfig {
            enabled: true,
            after_s: 2.0,
            stale_s: 0.5,
            estimator: EstimatorKind::Kalman,
            fuse_period_s: 1.0,
            approximation: Approximation::Second,
            method: Method::Filter,
            angle_std_rad: 1e-6,
            gate: g,
            moved_gate_probability: None,
            moved_gate_recovery_s: None,
            max_velocity_error_mps: 5.0,
            max_velocity_error_sigma: 5.0,
            formation: FormationConfig::default(),
            delay_s: 0.0,
        }
    }
}

impl AutonomousConfig {
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        refuse_flat_gate_keys(self.moved_gate_probability, self.moved_gate_recovery_s, prefix)?;
        self.gate.validate(prefix)?;
        for (k, v) in [
            ("after_s", self.after_s),
            ("stale_s", self.stale_s),
            ("fuse_period_s", self.fuse_period_s),
            ("angle_std_rad", self.angle_std_rad),
            ("max_velocity_error_mps", self.max_velocity_error_mps),
            ("max_velocity_error_sigma", self.max_velocity_error_sigma),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::at(prefix, k, "must be finite and > 0"));
            }
        }
        self.formation.validate(&format!("{prefix}.formation"))?;
        if self.stale_s < self.formation.max_interval_s() {
            return Err(ConfigError::at(
                prefix,
                "stale_s",
                format!("must be ≥ the longest usable sample interval {} s (formation.bandwidth_hz)", self.formation.max_interval_s()),
            ));
        }
        Ok(())
    }
}

/// The autonomous source with its 14-state estimator.
pub struct Autonomous {
    cfg: AutonomousConfig,
    est: Box<dyn Estimate<NA, 3>>,
    threshold: Option<f64>,
    status: AidStatus,
    /// The marginal handed back last: while the pipeline's estimate is still exactly it, the
    /// reference is valid.
    handed: Option<Gaussian<N>>,
    /// Set by the pipeline's mode machine.
    active: bool,
    /// Re-seatings of the reference.
    pub seatings: u64,
    /// The estimate at the first seating of this autonomous episode: what an implausible
    /// episode falls back to (propagated).
    seat: Option<Gaussian<N>>,
    /// `seat` propagated by prediction alone to the last step: what the plausibility of the
    /// episode is judged against.
    predicted: Option<Gaussian<N>>,
    /// The 11-state model and noise the prediction goes with.
    setup: EstimatorSetup,
    /// The formation epoch the reference belongs to.
    epoch: u64,
    /// (2.2.5): the running integral since the last seating.
    integral: Option<Integral>,
}

/// The (2.2.5) integral: the reconstruction `z0` and the estimated angles `th0` at its seating;
/// the last stamp and δV̇; the integrated velocity and position errors (its own, so a prediction
/// of the estimate between two samples does not count twice).
#[derive(Clone, Copy, Debug)]
struct Integral {
    z0: [f64; 3],
    th0: [f64; 3],
    t_s: f64,
    rate: [f64; 2],
    vel: [f64; 2],
    pos: [f64; 2],
}

impl Integral {
    fn seat(z0: [f64; 3], e: &Gaussian<N>) -> Self {
        use crate::model::platform::{DLAT, DLON};
        Integral {
            z0,
            th0: std::array::from_fn(|k| e.x[ALPHA + k]),
            t_s: e.t_s,
            rate: [f64::NAN; 2],
            vel: [e.x[DVX], e.x[DVY]],
            pos: [e.x[DLAT], e.x[DLON]],
        }
    }
}

fn h_matrix() -> SMatrix<f64, 3, NA> {
    let mut h = SMatrix::<f64, 3, NA>::zeros();
    for i in 0..3 {
        h[(i, ALPHA + i)] = 1.0;
        h[(i, REF_ALPHA + i)] = -1.0;
    }
    h
}

impl Autonomous {
    pub fn new(cfg: AutonomousConfig, spec: &EstimatorSpec, cx: &EstimatorSetup) -> Result<Self, EstimateError> {
        let model = Platform14::from_platform11(cx.model);
        let est = registry::build(
            spec,
            BuildContext {
                name: spec.kind().name().to_string(),
                model: &model,
                disc: cx.disc,
                prior: embed(&cx.prior, [0.0; 3], cfg.angle_std_rad.powi(2)),
                q: cx.q,
                h: h_matrix(),
                dt_hint_s: cfg.fuse_period_s,
                gate_nis: None,
                q_schedule: Vec::new(),
                handover_r: cx.handover_r,
            },
        )?;
        Ok(Autonomous {
            threshold: cfg.gate.threshold(3),
            cfg,
            est,
            status: AidStatus::new(AidId::Precession, cfg.enabled),
            handed: None,
            active: false,
            seatings: 0,
            seat: None,
            predicted: None,
            setup: cx.clone(),
            epoch: 0,
            integral: None,
        })
    }

    pub fn config(&self) -> &AutonomousConfig {
        &self.cfg
    }

    pub fn is_active(&self) -> bool {
        self.active
    }

    /// The 14-state estimate (with the reference), for diagnostics.
    pub fn full_state(&self) -> (&SVector<f64, NA>, &SMatrix<f64, NA, NA>) {
        (self.est.state(), self.est.covariance())
    }

    /// Bring the 14-state estimate up to the pipeline's estimate without losing the reference:
    /// predicted to its time, then what another source did to it since the hand-back (a gated
    /// prediction, a GNSS fix update) is lifted into the reference exactly, `x_c += G Δx`,
    /// `P += G ΔP Gᵀ` with `G = [I; P_cx P_xx⁻¹]` (what the augmented Kalman update would do, as
    /// no other source measures `c`). A shift of the state alone (the `filter_input` known input)
    /// is deterministic and leaves `c` alone. `false`: nothing to take over from; seat anew.
    fn take_over(&mut self, shared: &SharedEstimate, cond: &FlightConditions) -> Result<bool, EstimateError> {
        let Some(h) = &self.handed else { return Ok(false) };
        let e = &shared.estimate;
        if h.t_s == e.t_s && h.x == e.x && h.p == e.p {
            return Ok(true);
        }
        if e.t_s < self.est.time_s() {
            return Ok(false);
        }
        if e.t_s > self.est.time_s() {
            self.est.step(e.t_s, cond, None)?;
        }
        let (mut x, mut p) = (*self.est.state(), *self.est.covariance());
        let pm = SMatrix::<f64, N, N>::from_fn(|i, j| p[(i, j)]);
        let dx = SVector::<f64, N>::from_fn(|i, _| e.x[i] - x[i]);
        let dp = e.p - pm;
        let mut g = SMatrix::<f64, NA, N>::from_fn(|i, j| f64::from(i == j));
        if dp.abs().max() > 0.0 {
            let Some(chol) = pm.cholesky() else { return Ok(false) };
            let pxc = SMatrix::<f64, N, 3>::from_fn(|i, j| p[(i, REF_ALPHA + j)]);
            let gc = chol.solve(&pxc).transpose();
            g.fixed_view_mut::<3, N>(REF_ALPHA, 0).copy_from(&gc);
        }
        x += g * dx;
        p += g * dp * g.transpose();
        p = (p + p.transpose()) * 0.5;
        if !(x.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite())) {
            return Ok(false);
        }
        // the lifted marginal is the pipeline's estimate itself
        for i in 0..N {
            x[i] = e.x[i];
            for j in 0..N {
                p[(i, j)] = e.p[(i, j)];
            }
        }
        self.est.set_estimate(&Gaussian { t_s: e.t_s, x, p })?;
        self.handed = Some(e.clone());
        Ok(true)
    }

    fn hand_back(&mut self, shared: &mut SharedEstimate) {
        let (x, p) = (self.est.state(), self.est.covariance());
        shared.estimate = Gaussian {
            t_s: self.est.time_s(),
            x: SVector::<f64, N>::from_fn(|i, _| x[i]),
            p: SMatrix::<f64, N, N>::from_fn(|i, j| p[(i, j)]),
        };
        self.handed = Some(shared.estimate.clone());
    }
}

/// The 11-state estimate with the reference cloned from its angles: `ĉ = Θ̂ − z`,
/// `Cov(c) = P_ΘΘ + r·I`, `Cov(c, x) = P_xΘ`.
fn embed(e: &Gaussian<N>, z: [f64; 3], r: f64) -> Gaussian<NA> {
    let mut x = SVector::<f64, NA>::zeros();
    let mut p = SMatrix::<f64, NA, NA>::zeros();
    // the map x14 = T x11 + (0, −z): T = [I; S] with S picking the angles
    let t = SMatrix::<f64, NA, N>::from_fn(|i, j| if i < N { f64::from(i == j) } else { f64::from(j == ALPHA + (i - REF_ALPHA)) });
    let xt = t * e.x;
    let pt = t * e.p * t.transpose();
    x.copy_from(&xt);
    p.copy_from(&pt);
    for i in 0..3 {
        x[REF_ALPHA + i] -= z[i];
        p[(REF_ALPHA + i, REF_ALPHA + i)] += r;
    }
    Gaussian { t_s: e.t_s, x, p }
}

impl Autonomous {
    /// The cheap variant (2.2.5): one trapezoidal step of the velocity-error integral to `t_s`.
    fn integrate(
        &mut self,
        shared: &mut SharedEstimate,
        a: &PlatformAngleSample,
        t_s: f64,
        cond: &FlightConditions,
    ) -> Result<UpdateReport, EstimateError> {
        use crate::model::platform::{BETA, DLAT, DLON, PSI};
        let g = crate::model::GRAVITY_MPS2;
        let before = shared.estimate.clone();
        // the covariance (and the rest of the state) by the model's prediction
        self.est.set_estimate(&embed(&before, [0.0; 3], 1.0))?;
        self.est.step(t_s, cond, None)?;
        let mut it = *self.integral.get_or_insert_with(|| Integral::seat(a.angles_rad, &before));
        // absolute angles: the estimate at the seating plus the reconstructed change since
        let th: [f64; 3] = std::array::from_fn(|k| it.th0[k] + a.angles_rad[k] - it.z0[k]);
        let rate = [-g * th[1] + cond.accel_north_mps2 * th[2], g * th[0] - cond.accel_east_mps2 * th[2]];
        let dt = t_s - it.t_s;
        if it.rate[0].is_finite() && dt > 0.0 {
            let r = shared.model.earth_radius_m();
            let dv = [0.5 * dt * (rate[0] + it.rate[0]), 0.5 * dt * (rate[1] + it.rate[1])];
            it.pos[0] += dt * (it.vel[1] + 0.5 * dv[1]) / r;
            it.pos[1] += dt * (it.vel[0] + 0.5 * dv[0]) / (r * cond.lat_rad.cos());
            it.vel[0] += dv[0];
            it.vel[1] += dv[1];
        }
        it.t_s = t_s;
        it.rate = rate;
        self.integral = Some(it);
        // the prediction for the other states; the integral's own for velocity, position, angles
        let mut x = SVector::<f64, N>::from_fn(|i, _| self.est.state()[i]);
        x[DVX] = it.vel[0];
        x[DVY] = it.vel[1];
        x[DLAT] = it.pos[0];
        x[DLON] = it.pos[1];
        x[ALPHA] = th[0];
        x[BETA] = th[1];
        x[PSI] = th[2];
        let p = SMatrix::<f64, N, N>::from_fn(|i, j| self.est.covariance()[(i, j)]);
        shared.estimate = Gaussian { t_s, x, p };
        // the estimator holds the integrated state too: a prediction between two samples goes on
        // from it, not from the plain prediction
        self.est.set_estimate(&embed(&shared.estimate, [0.0; 3], 1.0))?;
        self.handed = Some(shared.estimate.clone());
        self.status.fused += 1;
        self.status.fused_at(a.t_s);
        Ok(UpdateReport {
            source: AidId::Precession,
            t_s,
            fused: true,
            gated: false,
            innovation: (0..2).map(|k| x[DVX + k] - before.x[DVX + k]).collect(),
            innovation_std: Vec::new(),
            nis: f64::NAN,
            test_ratio: f64::NAN,
            q_hat: None,
            window: None,
            overload: None,
            covariance_repaired: false,
            observability: None,
            frozen: [false; N],
            recovered: false,
        })
    }
}

impl Aid for Autonomous {
    fn id(&self) -> AidId {
        AidId::Precession
    }
    fn check(&self, sample: &AidSample) -> Result<(), SampleError> {
        let AidSample::PlatformAngles(a) = sample else { return Err(SampleError::NotThisSource(AidId::Precession)) };
        if let Some(i) = a.angles_rad.iter().position(|v| !v.is_finite()) {
            return Err(SampleError::NotFinite { field: format!("angle[{i}]") });
        }
        if !(a.std_rad.is_finite() && a.std_rad > 0.0) {
            return Err(SampleError::Absurd { field: "stated std", value: a.std_rad, unit: "rad", why: "not finite and > 0" });
        }
        Ok(())
    }
    fn status(&self) -> &AidStatus {
        &self.status
    }
    fn refuse(&mut self, why: Rejection, stamp_s: f64) {
        self.status.refuse(why, stamp_s);
    }
    fn on_time(&mut self) {
        self.status.on_time();
    }
    fn carry_status(&mut self, old: AidStatus) {
        self.status = self.status.carried(old);
    }
    fn set_enabled(&mut self, on: bool) {
        self.status.enabled = on;
    }
    fn estimator_name(&self) -> String {
        self.est.name().to_string()
    }
    fn observe_velocity(&mut self, _t_s: f64, _vel_enu_mps: [f64; 3]) {}
    fn set_active(&mut self, on: bool) {
        self.active = on;
        if !on {
            self.seat = None;
            self.predicted = None;
        }
    }

    fn predict(&mut self, shared: &mut SharedEstimate, t_s: f64, cond: &FlightConditions) -> Result<(), EstimateError> {
        self.advance_prediction(t_s, cond);
        if !self.take_over(shared, cond).unwrap_or(false) {
            // no reference without a sample: propagate with an uninformative one, and seat anew
            // at the next sample
            self.est.set_estimate(&embed(&shared.estimate, [0.0; 3], 1.0))?;
            self.est.step(t_s, cond, None)?;
            self.hand_back(shared);
            self.handed = None;
            return Ok(());
        }
        self.est.step(t_s, cond, None)?;
        self.hand_back(shared);
        Ok(())
    }

    fn fuse(
        &mut self,
        shared: &mut SharedEstimate,
        sample: &AidSample,
        _ins: &InsSample,
        t_s: f64,
        cond: &FlightConditions,
    ) -> Result<UpdateReport, Rejection> {
        self.status.received += 1;
        let AidSample::PlatformAngles(a) = sample else { return Err(Rejection::Invalid(SampleError::NotThisSource(AidId::Precession))) };
        let stamp = a.t_s;
        if !self.status.enabled {
            self.status.reject(Rejection::Disabled, stamp);
            return Err(Rejection::Disabled);
        }
        if !self.active {
            self.status.reject(Rejection::Standby, stamp);
            return Err(Rejection::Standby);
        }
        let r = a.std_rad.max(self.cfg.angle_std_rad).powi(2);
        let refused = |s: &mut AidStatus, e: EstimateError| {
            let r = Rejection::Refused(e);
            s.reject(r.clone(), stamp);
            r
        };
        if a.epoch != self.epoch {
            // the formation restarted: its zero moved, so the reference is seated anew
            self.epoch = a.epoch;
            self.handed = None;
        }
        let lockout = self.status.locked_out(stamp, self.cfg.gate.recovery_s);
        if lockout || !self.take_over(shared, cond).unwrap_or(false) {
            self.seat_reference(shared, a, r, t_s, cond).map_err(|e| refused(&mut self.status, e))?;
            self.seatings += 1;
            self.status.fused_at(stamp);
            if lockout {
                self.status.gate_resets += 1;
            }
            return Err(Rejection::Seated);
        }
        if self.cfg.method == Method::VelocityIntegral {
            return self.integrate(shared, a, t_s, cond).map_err(|e| refused(&mut self.status, e));
        }
        let meas = Measurement { z: SVector::<f64, 3>::from(a.angles_rad), h: h_matrix(), r: SMatrix::<f64, 3, 3>::identity() * r };
        self.est.set_gate(self.threshold);
        let report = match self.est.step(t_s, cond, Some(&meas)) {
            Ok(r) => r,
            Err(e) => {
                // the estimator kept its state; the pipeline's estimate is untouched
                let _ = self.est.set_estimate(&embed(&shared.estimate, [0.0; 3], 1.0));
                self.handed = None;
                return Err(refused(&mut self.status, e));
            }
        };
        self.advance_prediction(t_s, cond);
        if let Some(why) = self.implausible(&report) {
            self.back_to_seat(shared, t_s, cond);
            let r = Rejection::Implausible(why);
            self.status.reject(r.clone(), stamp);
            return Err(r);
        }
        self.hand_back(shared);
        let out = self.update_report(&report);
        self.record(&out, stamp, report.accepted);
        Ok(out)
    }
}

impl Autonomous {
    /// (Re)clone the reference from the estimate predicted to this stamp (`r`: the angles'
    /// variance).
    fn seat_reference(
        &mut self,
        shared: &mut SharedEstimate,
        a: &PlatformAngleSample,
        r: f64,
        t_s: f64,
        cond: &FlightConditions,
    ) -> Result<(), EstimateError> {
        self.est.set_estimate(&embed(&shared.estimate, [0.0; 3], 1.0))?;
        self.est.step(t_s, cond, None)?;
        let predicted =
            Gaussian { t_s, x: SVector::from_fn(|i, _| self.est.state()[i]), p: SMatrix::from_fn(|i, j| self.est.covariance()[(i, j)]) };
        self.est.set_estimate(&embed(&predicted, a.angles_rad, r))?;
        self.hand_back(shared);
        self.integral = Some(Integral::seat(a.angles_rad, &predicted));
        if self.seat.is_none() {
            self.predicted = Some(predicted.clone());
            self.seat = Some(predicted);
        }
        Ok(())
    }

    /// Carry the hand-over estimate to `t_s` by prediction alone.
    fn advance_prediction(&mut self, t_s: f64, cond: &FlightConditions) {
        use crate::model::{transition, ErrorModel};
        let Some(g) = &mut self.predicted else { return };
        let dt = t_s - g.t_s;
        if !(dt > 0.0) || self.setup.model.check_conditions(cond).is_err() {
            return;
        }
        let (m, disc) = (&self.setup.model, self.setup.disc);
        let phi = transition(&m.system_matrix(cond), dt, disc);
        let gn = m.noise_input(dt, disc);
        let (x, p) = (phi * g.x, phi * g.p * phi.transpose() + gn * self.setup.q * gn.transpose());
        if x.iter().chain(p.iter()).all(|v| v.is_finite()) {
            *g = Gaussian { t_s, x, p };
        }
    }

    /// How far an accepted update has moved the velocity-error estimate from what prediction
    /// alone gives since the hand-over (not its size: an INS may well start the mode with a
    /// large, well-estimated velocity error), when beyond, on either axis, the larger of
    /// `max_velocity_error_mps` and `max_velocity_error_sigma` × the σ of that movement the model
    /// allows (`P_predicted − P`, the variance the angles took out).
    fn implausible(&self, report: &StepReport<3>) -> Option<Implausible> {
        let (x, p) = (self.est.state(), self.est.covariance());
        let base = self.predicted.as_ref().or(self.seat.as_ref());
        let from = base.map_or([0.0; 2], |s| [s.x[DVX], s.x[DVY]]);
        let allowed = |i: usize| base.map_or(0.0, |s| (s.p[(i, i)] - p[(i, i)]).max(0.0).sqrt());
        let limit = [DVX, DVY].map(|i| self.cfg.max_velocity_error_mps.max(self.cfg.max_velocity_error_sigma * allowed(i)));
        let moved = [x[DVX] - from[0], x[DVY] - from[1]];
        (report.accepted && (moved[0].abs() > limit[0] || moved[1].abs() > limit[1]))
            .then_some(Implausible { moved_mps: moved, limit_mps: limit })
    }

    /// Back to the hand-over estimate, propagated: what the INS-only prediction would have given,
    /// instead of an estimate that followed the foreign motion.
    fn back_to_seat(&mut self, shared: &mut SharedEstimate, t_s: f64, cond: &FlightConditions) {
        let back = self.seat.clone().unwrap_or_else(|| shared.estimate.clone());
        if self.est.set_estimate(&embed(&back, [0.0; 3], 1.0)).is_ok() && self.est.step(t_s, cond, None).is_ok() {
            self.hand_back(shared);
        }
        self.handed = None;
    }

    fn update_report(&self, report: &StepReport<3>) -> UpdateReport {
        UpdateReport {
            source: AidId::Precession,
            t_s: report.t_s,
            fused: report.accepted,
            gated: report.gated,
            innovation: report.innovation.iter().copied().collect(),
            innovation_std: (0..3).map(|i| report.innovation_cov[(i, i)].max(0.0).sqrt()).collect(),
            nis: report.nis,
            test_ratio: self.threshold.map_or(f64::NAN, |t| report.nis / t),
            q_hat: report.q_hat,
            window: report.window,
            overload: report.overload,
            covariance_repaired: report.covariance_repaired,
            observability: None,
            frozen: [false; N],
            recovered: false,
        }
    }

    /// The status after a judged update (fused, or gated).
    fn record(&mut self, out: &UpdateReport, stamp: f64, accepted: bool) {
        self.status.last = Some(super::LastSample {
            stamp_s: stamp,
            innovation: out.innovation.clone(),
            innovation_var: out.innovation_std.iter().map(|s| s * s).collect(),
            nis: out.nis,
            test_ratio: out.test_ratio,
            fused: accepted,
        });
        if accepted {
            self.status.fused += 1;
            self.status.fused_at(stamp);
        } else {
            self.status.reject(Rejection::Gated, stamp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The seating is the exact clone: the reference's covariance equals the angles' (+ r) and
    /// is fully correlated with them, so `H x` has the variance of r alone before any update.
    #[test]
    fn seating_clones_the_angles() {
        let mut p = SMatrix::<f64, N, N>::identity() * 1e-6;
        p[(ALPHA, ALPHA)] = 4e-8;
        p[(ALPHA, 0)] = 1e-7;
        p[(0, ALPHA)] = 1e-7;
        let mut x = SVector::<f64, N>::zeros();
        x[ALPHA + 1] = 3e-4;
        let e = embed(&Gaussian { t_s: 2.0, x, p }, [1e-4, -2e-4, 0.0], 1e-12);
        let h = h_matrix();
        let s = h * e.p * h.transpose();
        for i in 0..3 {
            assert!((s[(i, i)] - 1e-12).abs() < 1e-20, "{s}");
        }
        assert!((e.x[REF_ALPHA + 1] - 5e-4).abs() < 1e-18);
        assert_eq!(e.p[(REF_ALPHA, 0)], 1e-7);
        assert!(((h * e.x)[1] + 2e-4).abs() < 1e-18);
    }
}
