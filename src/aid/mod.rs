//! Aiding sources: one module per source, each turning its samples into a measurement of the
//! shared INS-error state, gated by its own chi-square test and keeping its own status (after
//! PX4 EKF2's `estimator_aid_source`).
//!
//! A source ([`SourceModel`]) validates a sample and forms `z`, `H`, `R` of its own dimension
//! `M` against the INS solution at the sample's stamp. [`AidSlot`] wraps it with an estimator of
//! that dimension from the one registry (its own, so that an adaptive estimator adapts to this
//! source's innovations; the bank's is shared, see [`build_aids`]), its own gate and its
//! [`AidStatus`]; behind the object-safe [`Aid`] the pipeline holds slots of any dimension in one
//! list, indexed by [`AidId`]. The status is written only here: the pipeline tells a source what
//! became of a sample it never passed on ([`Aid::refuse`]). The estimate itself
//! ([`SharedEstimate`]) belongs to the pipeline: a slot takes it over, fuses, and hands it back.
//! A rejected sample — invalid, gated, refused by the estimator — never changes it.
//!
//! Adding a source: a module with a [`SourceModel`] and its config; an [`AidId`] and an
//! [`AidSample`] variant (and its arm in [`AidSample::from_input`]); an `Input` and an
//! `InputKind` variant; its config in [`AidsConfig`] and `PipelineConfig`; one line in
//! [`build_aids`]; its topic in `ros`.
//!
//! The state is `platform11` ([`crate::model::Platform11`]): velocity errors, platform angles,
//! drifts, latitude/longitude errors and the DISS scale-factor error.

pub mod diss;
pub mod gate;
pub mod gnss_fix;
pub mod gnss_velocity;
pub mod precession;
mod slot;
pub mod status;

pub use gate::GateConfig;
pub use slot::{shared_estimator, AidSlot, EstimatorSetup, Formed, SharedEstimate, SharedEstimator, SourceModel, UpdateReport};
pub use status::{AidHealth, AidId, AidStatus, Implausible, LastSample, Rejection, SampleError};

use crate::estimate::{EstimateError, EstimatorSpec};
use crate::measure::{DissSample, GnssFixSample, GnssVelocitySample, Input, InsSample};
use crate::model::platform::{PLATFORM11_STATES as N, PLATFORM_NOISE_CHANNELS};
use crate::model::FlightConditions;
use nalgebra::SMatrix;
use precession::PlatformAngleSample;
use std::rc::Rc;

/// Noise channels of the pipeline's model.
pub(crate) const W: usize = PLATFORM_NOISE_CHANNELS;

/// One sample for a source: the external aids' messages, and the platform angles the pipeline
/// forms from the precession angles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AidSample {
    GnssVelocity(GnssVelocitySample),
    Diss(DissSample),
    GnssFix(GnssFixSample),
    PlatformAngles(PlatformAngleSample),
}

impl AidSample {
    /// The external aiding sample of an input (not the INS, not the raw precession angles).
    pub fn from_input(input: Input) -> Option<Self> {
        match input {
            Input::GnssVelocity(g) => Some(AidSample::GnssVelocity(g)),
            Input::Diss(d) => Some(AidSample::Diss(d)),
            Input::GnssFix(f) => Some(AidSample::GnssFix(f)),
            Input::Ins(_) | Input::Precession(_) => None,
        }
    }

    /// The source it is for.
    pub fn id(&self) -> AidId {
        match self {
            AidSample::GnssVelocity(_) => AidId::GnssVelocity,
            AidSample::Diss(_) => AidId::Diss,
            AidSample::GnssFix(_) => AidId::GnssFix,
            AidSample::PlatformAngles(_) => AidId::Precession,
        }
    }

    /// Measurement time, s.
    pub fn stamp_s(&self) -> f64 {
        match self {
            AidSample::GnssVelocity(g) => g.stamp_s,
            AidSample::Diss(d) => d.stamp_s,
            AidSample::GnssFix(f) => f.stamp_s,
            AidSample::PlatformAngles(a) => a.t_s,
        }
    }
}

/// Every source's settings (each under its own key of the pipeline's configuration).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AidsConfig {
    pub gnss_velocity: gnss_velocity::GnssVelocityConfig,
    pub diss: diss::DissConfig,
    pub gnss_fix: gnss_fix::GnssFixConfig,
    pub autonomous: precession::AutonomousConfig,
}

/// An aid source with its estimator, as the pipeline holds it.
pub trait Aid {
    fn id(&self) -> AidId;
    /// [`SourceModel::check`].
    fn check(&self, sample: &AidSample) -> Result<(), SampleError>;
    fn status(&self) -> &AidStatus;
    /// A sample of this source that the pipeline did not pass on (late, duplicate, invalid,
    /// disabled, …): counted as received and rejected.
    fn refuse(&mut self, why: Rejection, stamp_s: f64);
    /// A sample of this source arrived stamped within `max_lead_s` of the INS time base
    /// ([`AidStatus::clock_ahead_run`] ends).
    fn on_time(&mut self);
    /// The counts of `old` (a source of the same id before new settings or a new time base);
    /// `enabled` stays this source's own.
    fn carry_status(&mut self, old: AidStatus);
    /// Turn the source on or off while running (`filter.<source>.enabled`): its estimator and
    /// gate state stay as they are; a disabled source's samples are refused as `Disabled`.
    fn set_enabled(&mut self, on: bool);
    /// What the gate's lock-out recovery widens from (the σ after the last fused sample), to be
    /// carried into a source rebuilt with new settings ([`Aid::carry_gate`]).
    fn gate_memory(&self) -> Option<[f64; N]> {
        None
    }
    /// Take over a previous build's [`Aid::gate_memory`].
    fn carry_gate(&mut self, _last_fused_sd: Option<[f64; N]>) {}
    /// Fuse one sample at `t_s` (> the shared estimate's time) with the INS solution at its
    /// stamp. `Ok` when the estimator judged it (fused, or gated: `UpdateReport::gated`), `Err`
    /// when it never got that far.
    fn fuse(
        &mut self,
        shared: &mut SharedEstimate,
        sample: &AidSample,
        ins: &InsSample,
        t_s: f64,
        cond: &FlightConditions,
    ) -> Result<UpdateReport, Rejection>;
    /// Propagate the shared estimate to `t_s` without a measurement (this slot's noise model).
    fn predict(&mut self, shared: &mut SharedEstimate, t_s: f64, cond: &FlightConditions) -> Result<(), EstimateError>;
    /// Feed a GNSS velocity to the estimator's overload-driven window.
    fn observe_velocity(&mut self, t_s: f64, vel_enu_mps: [f64; 3]);
    fn estimator_name(&self) -> String;
    /// Whether the mode wants this source's samples fused (the autonomous source stands by
    /// outside its mode; the others are always on).
    fn set_active(&mut self, _on: bool) {}
}

/// The sources of the pipeline, in [`AidId::ALL`] order.
///
/// Which estimator a source gets: its own, for the estimators whose adaptation is about the
/// measurement (`kalman`; `adaptive`, whose Ĉ is this source's innovation covariance; `jazwinski`,
/// whose q̂ window would otherwise take the DISS samples' ill-conditioned q̂ into GNSS updates);
/// one shared by every source of a dimension for the `bank`, whose grid learns the INS's Q and
/// must see every update.
pub fn build_aids(
    cfg: &AidsConfig,
    spec: &EstimatorSpec,
    autonomous_spec: &EstimatorSpec,
    cx: &EstimatorSetup,
) -> Result<Vec<Box<dyn Aid>>, EstimateError> {
    let gnss = gnss_velocity::GnssVelocity::new(cfg.gnss_velocity);
    let diss = diss::Diss::new(cfg.diss);
    let fix = gnss_fix::GnssFix::new(cfg.gnss_fix);
    let shared = matches!(spec, EstimatorSpec::Bank(_)).then(|| shared_estimator::<2>(spec, cx, gnss.typical_h())).transpose()?;
    let own = |h: SMatrix<f64, 2, N>| -> Result<SharedEstimator<2>, EstimateError> {
        match &shared {
            Some(e) => Ok(Rc::clone(e)),
            None => shared_estimator::<2>(spec, cx, h),
        }
    };
    let (e_gnss, e_diss, e_fix) = (own(gnss.typical_h())?, own(diss.typical_h())?, own(fix.typical_h())?);
    let slots: Vec<Box<dyn Aid>> = vec![
        // each estimator's overload observer is fed once: by every slot of its own, by the GNSS
        // slot where one is shared
        Box::new(AidSlot::new(gnss, cfg.gnss_velocity.gate, cfg.gnss_velocity.enabled, &e_gnss, true)),
        Box::new(AidSlot::new(diss, cfg.diss.gate, cfg.diss.enabled, &e_diss, shared.is_none())),
        Box::new(AidSlot::new(fix, cfg.gnss_fix.gate, cfg.gnss_fix.enabled, &e_fix, shared.is_none())),
        Box::new(precession::Autonomous::new(cfg.autonomous, autonomous_spec, cx)?),
    ];
    debug_assert!(slots.iter().zip(AidId::ALL).all(|(s, id)| s.id() == id));
    Ok(slots)
}

/// Symmetric 2×2 (or M×M) covariance from a row-major block, checked positive definite.
pub(crate) fn checked_cov<const M: usize>(c: SMatrix<f64, M, M>, what: &'static str) -> Result<SMatrix<f64, M, M>, SampleError> {
    let fault = |fault| Err(SampleError::Covariance { what, fault });
    if !c.iter().all(|v| v.is_finite()) {
        return fault("not finite");
    }
    if (c - c.transpose()).abs().max() > 1e-9 * c.abs().max().max(1e-300) {
        return fault("not symmetric");
    }
    if c.cholesky().is_none() {
        return fault("not positive definite");
    }
    Ok(c)
}

/// Raise the eigenvalues of a positive-definite `c` to at least `floor` (variance): an
/// overconfident receiver must not collapse the filter. Returns whether anything was raised.
pub(crate) fn floor_cov<const M: usize>(c: &mut SMatrix<f64, M, M>, floor: f64) -> bool {
    if floor <= 0.0 {
        return false;
    }
    // the usual case first, without an eigen-decomposition: c − floor·I positive definite means
    // every eigenvalue is above the floor already
    if (*c - SMatrix::<f64, M, M>::identity() * floor).cholesky().is_some() {
        return false;
    }
    // dynamic for the eigen-decomposition (nalgebra's static one needs a typenum dimension)
    let eig = nalgebra::DMatrix::from_column_slice(M, M, c.as_slice()).symmetric_eigen();
    if eig.eigenvalues.iter().all(|&l| l >= floor) {
        return false;
    }
    let l = nalgebra::DVector::from_fn(M, |i, _| eig.eigenvalues[i].max(floor));
    let raised = &eig.eigenvectors * nalgebra::DMatrix::from_diagonal(&l) * eig.eigenvectors.transpose();
    *c = SMatrix::<f64, M, M>::from_fn(|i, j| 0.5 * (raised[(i, j)] + raised[(j, i)]));
    true
}
