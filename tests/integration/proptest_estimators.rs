//! Property tests of the estimation core against random and adversarial input.
//!
//! What this suite guarantees, for every estimator kind (`Estimator` with `FixedNoise` (gated and
//! not), `MonographAdaptive` (every `CovarianceMemory` × `GainRule`), `Jazwinski` (window 1, 50 and
//! overload-driven, gated and not), `MovingBank` (learned and known R, with and without an
//! overload-driven memory)) on `channel3` and `platform8`, under every `Discretisation`:
//!
//! - no call (`step`, `observe_velocity`) ever panics, whatever its input;
//! - bad input (NaN/±Inf in z, H, R, the time or the flight conditions; dt ≤ 0 or time going
//!   backwards; a non-PSD R; a polar latitude for platform8) is refused with the typed
//!   `EstimateError` that names it;
//! - a refused call leaves the estimator exactly as it was: `state()`, `covariance()` and
//!   `time_s()` are bitwise unchanged, and a twin estimator that never saw the refused calls stays
//!   bitwise identical to it (so no hidden adapter, window or bank state moved either);
//! - the stored state and covariance are always finite, and after every accepted call P is
//!   exactly symmetric and positive semi-definite (`is_psd`, and the smallest eigenvalue of the
//!   correlation matrix `D^-½ P D^-½` is ≥ −1e-6);
//! - a `Gaussian` prior with a non-PSD or non-finite P₀ is refused by `Estimator::new` and `MovingBank::new`;
//! - plausible input (increasing times, sane conditions, z ~ 1 m/s, R ~ 0.1..10 (m/s)²) is accepted.
//!
//! When several ingredients of one call are bad, any of the errors naming them is accepted (the
//! order of the core's checks is not part of the contract). Two allowances are deliberate:
//! `channel3` does not read the flight conditions, so non-finite ones are not an error there; a
//! `MovingBank` without an overload memory has no use for GNSS velocity and may ignore it. The
//! `regression_*` tests replay minimal inputs the properties shrank to.

// `!(x > y)` means "not greater, or NaN" here, as in the crate.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{DMatrix, SMatrix, SVector};
use nav_correction::estimate::kalman::is_psd;
use nav_correction::estimate::{
    BankConfig, CovarianceMemory, Estimate, EstimateError, Estimator, FixedNoise, GainRule, Gaussian, Injection, Jazwinski, Measurement,
    MonographAdaptive, MovingBank, OverloadFeed, OverloadWindowConfig, ScaleConfig, WindowSource,
};
use nav_correction::model::platform::MAX_ABS_LAT_RAD;
use nav_correction::model::{
    Channel3, Channel3Params, Discretisation, ErrorModel, FlightConditions, ModelError, Platform8, PlatformParams, EARTH_RADIUS_M,
};
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

// ---------------------------------------------------------------------------------------------
// Estimator zoo
// ---------------------------------------------------------------------------------------------

/// NIS gate of the gated kinds (generous: only the odd random measurement is refused).
const GATE_NIS: f64 = 25.0;

#[derive(Clone, Copy, Debug, PartialEq)]
enum JazWindow {
    One,
    Fifty,
    Overload,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Fixed { gated: bool },
    Seed { memory: CovarianceMemory, rule: GainRule, injection: Injection },
    Jaz { window: JazWindow, gated: bool, info: bool },
    Bank { learn_r: bool, overload_memory: bool },
}

impl Kind {
    /// Whether the kind carries an overload window, which orders its GNSS velocity samples.
    fn orders_velocity(self) -> bool {
        match self {
            Kind::Fixed { .. } => false,
            Kind::Seed { memory, .. } => memory == CovarianceMemory::Sliding,
            Kind::Jaz { window, .. } => window == JazWindow::Overload,
            Kind::Bank { overload_memory, .. } => overload_memory,
        }
    }
}

const KINDS: &[Kind] = &[
    Kind::Fixed { gated: false },
    Kind::Fixed { gated: true },
    Kind::Seed { memory: CovarianceMemory::Growing, rule: GainRule::KnownR, injection: Injection::Whole },
    Kind::Seed { memory: CovarianceMemory::Growing, rule: GainRule::Literal, injection: Injection::Whole },
    Kind::Seed { memory: CovarianceMemory::Growing, rule: GainRule::PerComponent, injection: Injection::Whole },
    Kind::Seed { memory: CovarianceMemory::Sliding, rule: GainRule::KnownR, injection: Injection::Whole },
    Kind::Seed { memory: CovarianceMemory::Sliding, rule: GainRule::Literal, injection: Injection::Whole },
    Kind::Seed { memory: CovarianceMemory::Sliding, rule: GainRule::PerComponent, injection: Injection::Whole },
    Kind::Seed { memory: CovarianceMemory::Growing, rule: GainRule::KnownR, injection: Injection::Excess },
    Kind::Seed { memory: CovarianceMemory::Sliding, rule: GainRule::KnownR, injection: Injection::Excess },
    Kind::Jaz { window: JazWindow::One, gated: false, info: false },
    Kind::Jaz { window: JazWindow::Fifty, gated: false, info: false },
    Kind::Jaz { window: JazWindow::Overload, gated: false, info: false },
    Kind::Jaz { window: JazWindow::Fifty, gated: true, info: false },
    Kind::Jaz { window: JazWindow::Fifty, gated: false, info: true },
    Kind::Jaz { window: JazWindow::Overload, gated: true, info: true },
    Kind::Bank { learn_r: true, overload_memory: false },
    Kind::Bank { learn_r: false, overload_memory: false },
    Kind::Bank { learn_r: true, overload_memory: true },
    Kind::Bank { learn_r: false, overload_memory: true },
];

const DISCS: [Discretisation; 3] = [Discretisation::FirstOrder, Discretisation::Taylor4, Discretisation::Exact];

fn overload() -> WindowSource {
    WindowSource::Overload(OverloadFeed::new(OverloadWindowConfig::default()).expect("default overload window is valid"))
}

/// GNSS velocity to an estimator, through its overload observer; one without an overload-driven
/// window has no observer and takes no velocity.
fn observe_velocity<const N: usize, const M: usize>(e: &dyn Estimate<N, M>, t: f64, v: [f64; 3]) -> Result<(), EstimateError> {
    e.overload().map_or(Ok(()), |o| Ok(o.observe_velocity(t, v)?))
}

/// A model with its prior, noise settings and nominal measurement matrix.
struct Setup<Mdl, const N: usize, const W: usize, const M: usize> {
    model: Mdl,
    /// Whether the model reads (and validates) the flight conditions.
    reads_conditions: bool,
    prior: Gaussian<N>,
    q: SMatrix<f64, W, W>,
    h: SMatrix<f64, M, N>,
}

fn build<Mdl, const N: usize, const W: usize, const M: usize>(
    s: &Setup<Mdl, N, W, M>,
    kind: Kind,
    disc: Discretisation,
    prior: Gaussian<N>,
) -> Result<Box<dyn Estimate<N, M>>, EstimateError>
where
    Mdl: ErrorModel<N, W> + Clone + 'static,
{
    let name = format!("{kind:?}/{disc:?}");
    let model = s.model.clone();
    Ok(match kind {
        Kind::Fixed { gated } => {
            let adapter = FixedNoise::<W, M>::new(s.q, None)?;
            let e = Estimator::<Mdl, _, N, W, M>::new(name, model, disc, adapter, WindowSource::Fixed(1), prior)?;
            Box::new(e.with_gate(gated.then_some(GATE_NIS)))
        }
        Kind::Seed { memory, rule, injection } => {
            let window = match memory {
                CovarianceMemory::Growing => WindowSource::Fixed(50),
                CovarianceMemory::Sliding => overload(),
            };
            let adapter = match injection {
                Injection::Whole => MonographAdaptive::<N, W, M>::new(memory, rule, 50),
                Injection::Excess => MonographAdaptive::<N, W, M>::new(memory, rule, 50).with_excess_over(s.q),
            };
            Box::new(Estimator::<Mdl, _, N, W, M>::new(name, model, disc, adapter, window, prior)?)
        }
        Kind::Jaz { window, gated, info } => {
            let (source, capacity) = match window {
                JazWindow::One => (WindowSource::Fixed(1), 1),
                JazWindow::Fifty => (WindowSource::Fixed(50), 50),
                JazWindow::Overload => (overload(), 50),
            };
            let scale = if info { ScaleConfig::default() } else { ScaleConfig::LITERAL };
            let adapter = Jazwinski::<W>::new(s.q, capacity, scale);
            let e = Estimator::<Mdl, _, N, W, M>::new(name, model, disc, adapter, source, prior)?;
            Box::new(e.with_gate(gated.then_some(GATE_NIS)))
        }
        Kind::Bank { learn_r, overload_memory } => {
            let cfg = BankConfig { points: 3, learn_r, ..BankConfig::default() };
            let memory = overload_memory.then(overload);
            Box::new(MovingBank::<Mdl, N, W, M>::new(name, model, disc, cfg, memory, prior, &s.h, 1.0)?)
        }
    })
}

fn channel3_setup(t0: f64) -> Setup<Channel3, 3, 2, 1> {
    let p0 = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(1.0, 1e-6, 1e-14));
    Setup {
        model: Channel3::new(Channel3Params::default()).unwrap(),
        reads_conditions: false,
        prior: Gaussian { t_s: t0, x: SVector::<f64, 3>::new(0.3, -2e-4, 5e-8), p: p0 },
        q: SMatrix::<f64, 2, 2>::from_diagonal(&SVector::<f64, 2>::new(1e-6, 1e-14)),
        h: SMatrix::<f64, 1, 3>::new(1.0, 0.0, 0.0),
    }
}

fn platform8_setup(t0: f64) -> Setup<Platform8, 8, 5, 2> {
    let d = SVector::<f64, 8>::from_column_slice(&[1.0, 1.0, 1e-6, 1e-6, 1e-4, 1e-14, 1e-14, 1e-14]);
    let mut h = SMatrix::<f64, 2, 8>::zeros();
    h[(0, 0)] = 1.0;
    h[(1, 1)] = 1.0;
    Setup {
        model: Platform8::new(PlatformParams::default()).unwrap(),
        reads_conditions: true,
        prior: Gaussian {
            t_s: t0,
            x: SVector::<f64, 8>::from_column_slice(&[0.2, -0.4, 1e-4, -3e-4, 2e-3, 1e-8, -1e-8, 2e-8]),
            p: SMatrix::from_diagonal(&d),
        },
        q: SMatrix::<f64, 5, 5>::from_diagonal(&SVector::<f64, 5>::from_column_slice(&[1e-6, 1e-6, 1e-14, 1e-14, 1e-14])),
        h,
    }
}

// ---------------------------------------------------------------------------------------------
// Invariant checks
// ---------------------------------------------------------------------------------------------

fn bits<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<u64> {
    m.iter().map(|v| v.to_bits()).collect()
}

/// Bitwise snapshot of what the trait exposes.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Snapshot {
    x: Vec<u64>,
    p: Vec<u64>,
    t: u64,
}

fn snapshot<const N: usize, const M: usize>(e: &dyn Estimate<N, M>) -> Snapshot {
    Snapshot { x: bits(e.state()), p: bits(e.covariance()), t: e.time_s().to_bits() }
}

/// Smallest eigenvalue of the correlation matrix `D^-½ P D^-½` (zero-variance rows left as the
/// identity: `is_psd` separately demands that they are all zero).
fn min_correlation_eigenvalue<const N: usize>(p: &SMatrix<f64, N, N>) -> f64 {
    let s: Vec<f64> = (0..N).map(|i| p[(i, i)].max(0.0).sqrt()).collect();
    let c = DMatrix::<f64>::from_fn(N, N, |i, j| {
        if i == j {
            1.0
        } else if s[i] == 0.0 || s[j] == 0.0 {
            0.0
        } else {
            p[(i, j)] / (s[i] * s[j])
        }
    });
    c.symmetric_eigen().eigenvalues.iter().copied().fold(f64::INFINITY, f64::min)
}

/// The stored-state invariants: finite x, and a finite, exactly symmetric PSD P.
fn check_stored<const N: usize, const M: usize>(e: &dyn Estimate<N, M>, ctx: &str) -> Result<(), TestCaseError> {
    let x = e.state();
    let p = e.covariance();
    prop_assert!(x.iter().all(|v| v.is_finite()), "{ctx}: stored state not finite: {x}");
    prop_assert!(p.iter().all(|v| v.is_finite()), "{ctx}: stored covariance not finite: {p}");
    prop_assert!(e.time_s().is_finite(), "{ctx}: stored time {} not finite", e.time_s());
    for i in 0..N {
        prop_assert!(p[(i, i)] >= 0.0, "{ctx}: P[({i},{i})] = {} < 0", p[(i, i)]);
        for j in (i + 1)..N {
            prop_assert!(p[(i, j)] == p[(j, i)], "{ctx}: P not exactly symmetric at ({i},{j}): {:e} vs {:e}", p[(i, j)], p[(j, i)]);
        }
    }
    let lam = min_correlation_eigenvalue(p);
    let scale = p.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    prop_assert!(is_psd(p), "{ctx}: is_psd(P) is false (correlation eigenvalue {lam:e}, max |P_ij| {scale:e}); P = {p:e}");
    prop_assert!(lam >= -1e-6, "{ctx}: correlation matrix of P has eigenvalue {lam:e} (max |P_ij| {scale:e}); P = {p:e}");
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Generated operations
// ---------------------------------------------------------------------------------------------

/// A step or velocity time, relative to the current one or absolute.
#[derive(Clone, Copy, Debug)]
enum TimeSpec {
    Forward(f64),
    Same,
    Backward(f64),
    Abs(f64),
}

impl TimeSpec {
    fn resolve(self, current: f64) -> f64 {
        match self {
            TimeSpec::Forward(d) => current + d,
            TimeSpec::Same => current,
            TimeSpec::Backward(d) => current - d,
            TimeSpec::Abs(t) => t,
        }
    }
}

#[derive(Clone, Copy, Debug)]
enum CondFault {
    /// Field `field` (mod 8, in `FlightConditions::fields` order) set to a non-finite value.
    NonFinite { field: usize, value: f64 },
    /// Latitude beyond ±89.9°.
    Polar(f64),
}

#[derive(Clone, Copy, Debug)]
struct CondSpec {
    lat: f64,
    vel_east: f64,
    vel_north: f64,
    accel_east: f64,
    accel_north: f64,
    fault: Option<CondFault>,
}

impl CondSpec {
    fn build(&self) -> FlightConditions {
        let mut c = FlightConditions {
            accel_east_mps2: self.accel_east,
            accel_north_mps2: self.accel_north,
            ..FlightConditions::level(self.lat, self.vel_east, self.vel_north, EARTH_RADIUS_M)
        };
        match self.fault {
            None => {}
            Some(CondFault::Polar(lat)) => c.lat_rad = lat,
            Some(CondFault::NonFinite { field, value }) => {
                let slot = match field % 8 {
                    0 => &mut c.accel_east_mps2,
                    1 => &mut c.accel_north_mps2,
                    2 => &mut c.rate_east_rps,
                    3 => &mut c.rate_north_rps,
                    4 => &mut c.rate_up_rps,
                    5 => &mut c.lat_rad,
                    6 => &mut c.vel_east_mps,
                    _ => &mut c.vel_north_mps,
                };
                *slot = value;
            }
        }
        c
    }
}

/// Adversarial twists of an otherwise plausible measurement.
#[derive(Clone, Copy, Debug)]
enum MeasFault {
    ZNonFinite {
        idx: usize,
        value: f64,
    },
    HNonFinite {
        idx: usize,
        value: f64,
    },
    RNonFinite {
        i: usize,
        j: usize,
        value: f64,
    },
    /// R[(0,1)] ≠ R[(1,0)] (for M = 1: R < 0).
    RAsymmetric {
        delta: f64,
    },
    RNegativeDefinite,
    /// Positive diagonal, correlation 2 (for M = 1: R < 0).
    RIndefinite,
    RZero,
    /// R = 0 and H = 0, so H P Hᵀ + R = 0.
    RZeroHZero,
    HugeZ(f64),
    HugeR(f64),
    HugeH(f64),
}

#[derive(Clone, Copy, Debug)]
struct MeasSpec {
    z: [f64; 2],
    r: [f64; 2],
    rho: f64,
    h_pert: Option<[f64; 6]>,
    fault: Option<MeasFault>,
}

/// The error a measurement must be refused with, when its own checks fail.
#[derive(Clone, Copy, Debug, PartialEq)]
enum MeasExpect {
    NonFiniteZ,
    NonFiniteH,
    BadR,
}

impl MeasSpec {
    fn build<const N: usize, const M: usize>(&self, h_nom: &SMatrix<f64, M, N>) -> (Measurement<N, M>, Option<MeasExpect>) {
        assert!(M <= 2);
        let mut z = SVector::<f64, M>::from_fn(|i, _| self.z[i]);
        let mut r = SMatrix::<f64, M, M>::from_fn(|i, j| if i == j { self.r[i] } else { self.rho * (self.r[i] * self.r[j]).sqrt() });
        let mut h = *h_nom;
        if let Some(pert) = self.h_pert {
            for i in 0..M {
                for j in 0..N.min(3) {
                    h[(i, j)] += 0.5 * pert[(3 * i + j) % 6];
                }
            }
        }
        let mut expect = None;
        match self.fault {
            None => {}
            Some(MeasFault::ZNonFinite { idx, value }) => {
                z[idx % M] = value;
                expect = Some(MeasExpect::NonFiniteZ);
            }
            Some(MeasFault::HNonFinite { idx, value }) => {
                h[idx % (M * N)] = value;
                expect = Some(MeasExpect::NonFiniteH);
            }
            Some(MeasFault::RNonFinite { i, j, value }) => {
                let (i, j) = (i % M, j % M);
                r[(i, j)] = value;
                r[(j, i)] = value;
                expect = Some(MeasExpect::BadR);
            }
            Some(MeasFault::RAsymmetric { delta }) => {
                if M == 1 {
                    r[(0, 0)] = -r[(0, 0)];
                } else {
                    r[(0, 1)] += delta * (r[(0, 0)] * r[(1, 1)]).sqrt();
                }
                expect = Some(MeasExpect::BadR);
            }
            Some(MeasFault::RNegativeDefinite) => {
                r = -r;
                expect = Some(MeasExpect::BadR);
            }
            Some(MeasFault::RIndefinite) => {
                if M == 1 {
                    r[(0, 0)] = -r[(0, 0)];
                } else {
                    let c = 2.0 * (r[(0, 0)] * r[(1, 1)]).sqrt();
                    r[(0, 1)] = c;
                    r[(1, 0)] = c;
                }
                expect = Some(MeasExpect::BadR);
            }
            Some(MeasFault::RZero) => r = SMatrix::zeros(),
            Some(MeasFault::RZeroHZero) => {
                r = SMatrix::zeros();
                h = SMatrix::zeros();
            }
            Some(MeasFault::HugeZ(v)) => z.fill(v),
            Some(MeasFault::HugeR(v)) => r = SMatrix::identity() * v,
            Some(MeasFault::HugeH(v)) => h *= v,
        }
        (Measurement { z, h, r }, expect)
    }
}

/// An error a step may be refused with, given what was wrong with its input.
#[derive(Clone, Copy, Debug)]
enum Refusal {
    NonFiniteTime,
    TimeNotIncreasing {
        prev_s: f64,
        got_s: f64,
    },
    NonFiniteCondition,
    PolarLatitude,
    Measurement(MeasExpect),
    /// A step too long to take (`StepTooLong`) or to discretise (non-finite Φ).
    StepTooLongOrUnrepresentable {
        dt_s: f64,
    },
}

impl Refusal {
    fn matches<T>(&self, res: &Result<T, EstimateError>) -> bool {
        let Err(e) = res else { return false };
        match *self {
            Refusal::NonFiniteTime => matches!(e, EstimateError::NonFinite { what: "time" }),
            Refusal::TimeNotIncreasing { prev_s, got_s } => {
                matches!(e, EstimateError::TimeNotIncreasing { prev_s: p, got_s: g } if p.to_bits() == prev_s.to_bits() && g.to_bits() == got_s.to_bits())
            }
            Refusal::NonFiniteCondition => matches!(e, EstimateError::Model(ModelError::NonFiniteCondition { .. })),
            Refusal::PolarLatitude => matches!(e, EstimateError::Model(ModelError::PolarLatitude { .. })),
            Refusal::Measurement(MeasExpect::NonFiniteZ) => matches!(e, EstimateError::NonFinite { what: "measurement z" }),
            Refusal::Measurement(MeasExpect::NonFiniteH) => matches!(e, EstimateError::NonFinite { what: "measurement matrix H" }),
            Refusal::Measurement(MeasExpect::BadR) => matches!(e, EstimateError::NotPsd { what: "measurement covariance R" }),
            Refusal::StepTooLongOrUnrepresentable { dt_s } => match e {
                EstimateError::StepTooLong { dt_s: d, max_s } => d.to_bits() == dt_s.to_bits() && *max_s < dt_s,
                EstimateError::NonFinite { what: "transition matrix" } => dt_s > 1e100,
                _ => false,
            },
        }
    }
}

#[derive(Clone, Copy, Debug)]
enum VelSpec {
    /// Previous velocity plus a small change.
    Steady([f64; 3]),
    /// An arbitrary new velocity (a manoeuvre, as the load factor sees it).
    Jump([f64; 3]),
    NonFinite {
        idx: usize,
        value: f64,
    },
}

#[derive(Clone, Copy, Debug)]
enum Op {
    Step { t: TimeSpec, cond: CondSpec, meas: Option<MeasSpec> },
    Velocity { t: TimeSpec, v: VelSpec },
}

fn non_finite() -> impl Strategy<Value = f64> {
    prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)]
}

fn time_spec() -> impl Strategy<Value = TimeSpec> {
    prop_oneof![
        40 => (0.01f64..120.0).prop_map(TimeSpec::Forward),
        2 => (1e4f64..1e7).prop_map(TimeSpec::Forward),
        1 => Just(TimeSpec::Forward(5e-324)),
        2 => Just(TimeSpec::Same),
        2 => (1e-6f64..1e3).prop_map(TimeSpec::Backward),
        2 => non_finite().prop_map(TimeSpec::Abs),
        // not f64::MAX: see `exact_discretisation_of_an_enormous_step_returns_promptly`
        1 => prop_oneof![Just(1e300), Just(-1e300)].prop_map(TimeSpec::Abs),
    ]
}

fn cond_spec() -> impl Strategy<Value = CondSpec> {
    let polar = (MAX_ABS_LAT_RAD + 1e-9..10.0f64, any::<bool>()).prop_map(|(l, neg)| CondFault::Polar(if neg { -l } else { l }));
    let fault = prop_oneof![
        12 => Just(None),
        1 => (0usize..8, non_finite()).prop_map(|(field, value)| Some(CondFault::NonFinite { field, value })),
        1 => prop_oneof![polar, Just(CondFault::Polar(std::f64::consts::FRAC_PI_2))].prop_map(Some),
    ];
    (-1.55f64..1.55, -300.0f64..300.0, -300.0f64..300.0, -30.0f64..30.0, -30.0f64..30.0, fault).prop_map(
        |(lat, vel_east, vel_north, accel_east, accel_north, fault)| CondSpec { lat, vel_east, vel_north, accel_east, accel_north, fault },
    )
}

fn meas_fault() -> impl Strategy<Value = MeasFault> {
    let huge = || prop_oneof![Just(1e300), Just(-1e300), Just(1e150), Just(1e100), Just(1e20), Just(-1e20)];
    let huge_pos = prop_oneof![Just(1e300), Just(1e150), Just(1e100), Just(1e20)];
    prop_oneof![
        (0usize..2, non_finite()).prop_map(|(idx, value)| MeasFault::ZNonFinite { idx, value }),
        (0usize..16, non_finite()).prop_map(|(idx, value)| MeasFault::HNonFinite { idx, value }),
        (0usize..2, 0usize..2, non_finite()).prop_map(|(i, j, value)| MeasFault::RNonFinite { i, j, value }),
        (0.01f64..1.0).prop_map(|delta| MeasFault::RAsymmetric { delta }),
        Just(MeasFault::RNegativeDefinite),
        Just(MeasFault::RIndefinite),
        Just(MeasFault::RZero),
        Just(MeasFault::RZeroHZero),
        huge().prop_map(MeasFault::HugeZ),
        huge_pos.prop_map(MeasFault::HugeR),
        huge().prop_map(MeasFault::HugeH),
    ]
}

fn meas_spec() -> impl Strategy<Value = Option<MeasSpec>> {
    let z = [-3.0f64..3.0, -3.0f64..3.0];
    let r = [0.1f64..10.0, 0.1f64..10.0];
    let pert = prop_oneof![4 => Just(None), 1 => proptest::array::uniform6(-1.0f64..1.0).prop_map(Some)];
    let fault = prop_oneof![3 => Just(None), 2 => meas_fault().prop_map(Some)];
    let m = (z, r, -0.9f64..0.9, pert, fault).prop_map(|(z, r, rho, h_pert, fault)| MeasSpec { z, r, rho, h_pert, fault });
    prop_oneof![1 => Just(None), 5 => m.prop_map(Some)]
}

fn vel_spec() -> impl Strategy<Value = VelSpec> {
    prop_oneof![
        4 => proptest::array::uniform3(-0.5f64..0.5).prop_map(VelSpec::Steady),
        2 => (-300.0f64..300.0, -300.0f64..300.0, -30.0f64..30.0).prop_map(|(a, b, c)| VelSpec::Jump([a, b, c])),
        1 => (0usize..3, non_finite()).prop_map(|(idx, value)| VelSpec::NonFinite { idx, value }),
    ]
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        5 => (time_spec(), cond_spec(), meas_spec()).prop_map(|(t, cond, meas)| Op::Step { t, cond, meas }),
        1 => (time_spec(), vel_spec()).prop_map(|(t, v)| Op::Velocity { t, v }),
    ]
}

// ---------------------------------------------------------------------------------------------
// The driver
// ---------------------------------------------------------------------------------------------

/// Runs `ops` through one estimator (`a`) and a twin (`b`) that is only shown the calls `a`
/// accepted, checking every call.
fn drive<Mdl, const N: usize, const W: usize, const M: usize>(
    s: &Setup<Mdl, N, W, M>,
    kind: Kind,
    disc: Discretisation,
    ops: &[Op],
) -> Result<(), TestCaseError>
where
    Mdl: ErrorModel<N, W> + Clone + 'static,
{
    let label = format!("{}/{kind:?}/{disc:?}", std::any::type_name::<Mdl>().rsplit("::").next().unwrap_or("?"));
    let mut a = build(s, kind, disc, s.prior.clone()).map_err(|e| TestCaseError::fail(format!("{label}: build: {e}")))?;
    let mut b = build(s, kind, disc, s.prior.clone()).map_err(|e| TestCaseError::fail(format!("{label}: build: {e}")))?;
    check_stored(a.as_ref(), &format!("{label} initial"))?;
    let mut last_vel = [120.0, -30.0, 0.0];
    let mut last_vel_t: Option<f64> = None;

    for (k, op) in ops.iter().enumerate() {
        let ctx = format!("{label} op #{k} {op:?}");
        let before = snapshot(a.as_ref());
        let cur = a.time_s();
        match *op {
            Op::Step { t, cond, meas } => {
                let t = t.resolve(cur);
                let fc = cond.build();
                let built = meas.map(|m| m.build::<N, M>(&s.h));
                let meas_ref = built.as_ref().map(|(m, _)| m);
                let res = a.step(t, &fc, meas_ref);

                // Every bad ingredient names an error the call may be refused with; when several
                // are bad, the core may report any of them (its check order is not part of the
                // contract).
                let dt = t - cur;
                let mut allowed: Vec<Refusal> = Vec::new();
                if !t.is_finite() {
                    allowed.push(Refusal::NonFiniteTime);
                } else if !(dt > 0.0) {
                    allowed.push(Refusal::TimeNotIncreasing { prev_s: cur, got_s: t });
                }
                if s.reads_conditions {
                    match cond.fault {
                        Some(CondFault::NonFinite { .. }) => allowed.push(Refusal::NonFiniteCondition),
                        Some(CondFault::Polar(_)) => allowed.push(Refusal::PolarLatitude),
                        None => {}
                    }
                }
                if let Some((_, Some(expect))) = &built {
                    allowed.push(Refusal::Measurement(*expect));
                }
                if !allowed.is_empty() {
                    // a long step may legitimately be refused for its length before anything else
                    if t.is_finite() && dt > 0.0 {
                        allowed.push(Refusal::StepTooLongOrUnrepresentable { dt_s: dt });
                    }
                    prop_assert!(
                        allowed.iter().any(|a| a.matches(&res)),
                        "{ctx}: t = {t} after {cur}: expected one of {allowed:?}, got {res:?}"
                    );
                }

                match &res {
                    Err(_) => {
                        prop_assert_eq!(&snapshot(a.as_ref()), &before, "{}: refused call {:?} changed the estimator", ctx, res);
                        check_stored(a.as_ref(), &ctx)?;
                    }
                    Ok(rep) => {
                        prop_assert!(a.time_s().to_bits() == t.to_bits(), "{ctx}: accepted step left time {} instead of {t}", a.time_s());
                        prop_assert!(rep.t_s.to_bits() == t.to_bits(), "{ctx}: report time {}", rep.t_s);
                        if let Some(q) = rep.q_hat {
                            prop_assert!(q.is_finite() && q >= 0.0, "{ctx}: q_hat = {q}");
                        }
                        if let Some(w) = rep.window {
                            prop_assert!((1..=50).contains(&w), "{ctx}: window = {w}");
                        }
                        prop_assert_eq!(rep.measured, meas.is_some());
                        check_stored(a.as_ref(), &ctx)?;
                        let twin = b.step(t, &fc, meas_ref);
                        prop_assert!(twin.is_ok(), "{ctx}: twin refused what the estimator accepted: {twin:?}");
                    }
                }
            }
            Op::Velocity { t, v } => {
                let t = t.resolve(last_vel_t.unwrap_or(cur));
                let vel = match v {
                    VelSpec::Steady(d) => [last_vel[0] + d[0], last_vel[1] + d[1], last_vel[2] + d[2]],
                    VelSpec::Jump(v) => v,
                    VelSpec::NonFinite { idx, value } => {
                        let mut v = last_vel;
                        v[idx % 3] = value;
                        v
                    }
                };
                let res = observe_velocity(a.as_ref(), t, vel);
                let finite = t.is_finite() && vel.iter().all(|x| x.is_finite());
                if !finite {
                    // an estimator without an overload-driven window has no observer to take it
                    let ignores = a.overload().is_none();
                    prop_assert!(res.is_err() || ignores, "{ctx}: non-finite velocity sample ({t}, {vel:?}) accepted");
                } else if kind.orders_velocity() && last_vel_t.is_some_and(|p| !(t > p)) {
                    prop_assert!(res.is_err(), "{ctx}: velocity sample at {t} after {last_vel_t:?} accepted");
                }
                prop_assert_eq!(&snapshot(a.as_ref()), &before, "{}: observe_velocity changed the state/covariance/time", ctx);
                if res.is_ok() {
                    let twin = observe_velocity(b.as_ref(), t, vel);
                    prop_assert!(twin.is_ok(), "{ctx}: twin refused the velocity sample: {twin:?}");
                    if finite {
                        last_vel = vel;
                        last_vel_t = Some(t);
                    }
                }
                check_stored(a.as_ref(), &ctx)?;
            }
        }
        prop_assert_eq!(
            &snapshot(a.as_ref()),
            &snapshot(b.as_ref()),
            "{}: estimator and its twin (which never saw the refused calls) differ",
            ctx
        );
    }
    Ok(())
}

fn proptest_config() -> ProptestConfig {
    // no regression files: this suite owns only itself
    ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() }
}

/// Runs `f` for every kind × discretisation and fails with the list of every estimator that
/// failed (the first message in full, the others shortened), so one bug does not hide another.
fn for_all_kinds(mut f: impl FnMut(Kind, Discretisation) -> Result<(), TestCaseError>) -> Result<(), TestCaseError> {
    let mut failures = Vec::new();
    for &kind in KINDS {
        for disc in DISCS {
            if let Err(e) = f(kind, disc) {
                let msg = e.to_string();
                failures.push(if failures.is_empty() { msg } else { msg.chars().take(400).collect() });
            }
        }
    }
    if failures.is_empty() {
        Ok(())
    } else {
        Err(TestCaseError::fail(format!(
            "{} of {} estimators failed:\n- {}",
            failures.len(),
            KINDS.len() * DISCS.len(),
            failures.join("\n- ")
        )))
    }
}

/// A plausible step: dt, z, diag R, correlation of R, whether a measurement is offered.
type PlausibleStep = (f64, f64, f64, f64, f64, f64, bool);

fn run_plausible<Mdl, const N: usize, const W: usize, const M: usize>(
    s: &Setup<Mdl, N, W, M>,
    kind: Kind,
    disc: Discretisation,
    cond: &FlightConditions,
    steps: &[PlausibleStep],
) -> Result<(), TestCaseError>
where
    Mdl: ErrorModel<N, W> + Clone + 'static,
{
    let mut e = build(s, kind, disc, s.prior.clone()).map_err(|e| TestCaseError::fail(format!("build: {e}")))?;
    let mut t = s.prior.t_s;
    for (k, &(dt, z0, z1, r0, r1, rho, measured)) in steps.iter().enumerate() {
        t += dt;
        let (m, _) = MeasSpec { z: [z0, z1], r: [r0, r1], rho, h_pert: None, fault: None }.build::<N, M>(&s.h);
        let ctx = format!("{}/{kind:?}/{disc:?} step #{k}", std::any::type_name::<Mdl>().rsplit("::").next().unwrap_or("?"));
        let before = snapshot(e.as_ref());
        let res = e.step(t, cond, measured.then_some(&m));
        // (3.1.31) as printed, on a vector measurement: while Ĉ holds fewer than M innovations it
        // is singular, and the innovation branch (S = Ĉ) may be refused
        let literal_vector = M > 1 && matches!(kind, Kind::Seed { rule: GainRule::Literal, .. });
        if literal_vector && matches!(res, Err(EstimateError::InnovationCovarianceNotPd)) {
            prop_assert_eq!(snapshot(e.as_ref()), before, "{}: refused call changed the estimator", ctx);
            t -= dt; // the step was not taken
        } else {
            prop_assert!(res.is_ok(), "{ctx}: plausible step refused: {res:?}");
        }
        check_stored(e.as_ref(), &ctx)?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(proptest_config())]

    /// channel3 (N=3, W=2, M=1), every kind × every discretisation, one random op sequence.
    #[test]
    fn channel3_every_estimator_refuses_bad_input_untouched_and_keeps_p_symmetric_psd(t0 in -1e3f64..1e3, ops in vec(op(), 1..=60)) {
        let s = channel3_setup(t0);
        for_all_kinds(|kind, disc| drive(&s, kind, disc, &ops))?;
    }

    /// platform8 (N=8, W=5, M=2), every kind × every discretisation, one random op sequence.
    #[test]
    fn platform8_every_estimator_refuses_bad_input_untouched_and_keeps_p_symmetric_psd(t0 in -1e3f64..1e3, ops in vec(op(), 1..=60)) {
        let s = platform8_setup(t0);
        for_all_kinds(|kind, disc| drive(&s, kind, disc, &ops))?;
    }

    /// Only plausible input (increasing time, sane conditions and measurements): every step is
    /// accepted and P stays symmetric PSD. Guards against the adversarial suite passing by
    /// refusing everything.
    #[test]
    fn plausible_sequences_are_accepted_by_every_estimator(
        t0 in -1e3f64..1e3,
        steps in vec((0.1f64..60.0, -3.0f64..3.0, -3.0f64..3.0, 0.1f64..10.0, 0.1f64..10.0, -0.9f64..0.9, any::<bool>()), 1..=60),
        lat in -1.4f64..1.4,
    ) {
        let s3 = channel3_setup(t0);
        let s8 = platform8_setup(t0);
        let cond = FlightConditions::level(lat, 150.0, -40.0, EARTH_RADIUS_M);
        for_all_kinds(|kind, disc| {
            run_plausible(&s3, kind, disc, &cond, &steps)?;
            run_plausible(&s8, kind, disc, &cond, &steps)
        })?;
    }

    /// `is_psd` agrees with the eigenvalue test on random symmetric matrices of mixed scale, and
    /// the constructors accept a P₀ exactly when `is_psd` does.
    #[test]
    fn prior_covariance_is_accepted_iff_psd(
        l in proptest::array::uniform9(-1.0f64..1.0),
        shift in -1.0f64..1.0,
        log_scale in proptest::array::uniform3(-8.0f64..1.0),
    ) {
        // P = D (L Lᵀ + shift·I) D with D = diag(10^log_scale): PSD iff λ_min(L Lᵀ) + shift ≥ 0
        let lm = SMatrix::<f64, 3, 3>::from_row_slice(&l);
        let mut core = lm * lm.transpose() + SMatrix::<f64, 3, 3>::identity() * shift;
        nav_correction::estimate::kalman::symmetrise(&mut core);
        let d = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::from_fn(|i, _| 10f64.powf(log_scale[i])));
        let mut p = d * core * d;
        nav_correction::estimate::kalman::symmetrise(&mut p);
        let lam_core = core.symmetric_eigen().eigenvalues.min();
        let psd = is_psd(&p);
        if lam_core < -1e-6 {
            prop_assert!(!psd, "is_psd accepted a matrix with core eigenvalue {lam_core:e}: {p:e}");
        }
        if psd {
            prop_assert!(min_correlation_eigenvalue(&p) >= -1e-6);
        }
        let s = channel3_setup(0.0);
        let prior = Gaussian { p, ..s.prior.clone() };
        for &kind in KINDS {
            let built = build(&s, kind, Discretisation::Exact, prior.clone());
            if psd {
                prop_assert!(built.is_ok(), "{kind:?}: PSD P0 refused: {:?}", built.err());
            } else {
                prop_assert!(matches!(built, Err(EstimateError::NotPsd { what: "initial covariance P0" })), "{kind:?}: non-PSD P0 {p:e} not refused with NotPsd: {:?}", built.err());
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Deterministic adversarial cases: the typed errors, for every kind and discretisation
// ---------------------------------------------------------------------------------------------

/// Calls `f` on a fresh estimator of every kind × discretisation for both models, after one
/// accepted step at t = 10 s.
fn for_every_estimator(mut f3: impl FnMut(&mut dyn Estimate<3, 1>, &str), mut f8: impl FnMut(&mut dyn Estimate<8, 2>, &str)) {
    let s3 = channel3_setup(0.0);
    let s8 = platform8_setup(0.0);
    let cond = FlightConditions::level(0.9, 100.0, 20.0, EARTH_RADIUS_M);
    for &kind in KINDS {
        for disc in DISCS {
            let label = format!("{kind:?}/{disc:?}");
            let mut e3 = build(&s3, kind, disc, s3.prior.clone()).unwrap();
            let (m3, _) = good_meas().build::<3, 1>(&s3.h);
            e3.step(10.0, &cond, Some(&m3)).unwrap();
            f3(e3.as_mut(), &label);
            let mut e8 = build(&s8, kind, disc, s8.prior.clone()).unwrap();
            let (m8, _) = good_meas().build::<8, 2>(&s8.h);
            e8.step(10.0, &cond, Some(&m8)).unwrap();
            f8(e8.as_mut(), &label);
        }
    }
}

fn good_meas() -> MeasSpec {
    MeasSpec { z: [0.4, -0.7], r: [0.5, 2.0], rho: 0.3, h_pert: None, fault: None }
}

fn good_cond() -> FlightConditions {
    FlightConditions::level(0.9, 100.0, 20.0, EARTH_RADIUS_M)
}

/// Asserts `res` is `Err` matching `pat` and that the estimator did not move.
macro_rules! assert_refused {
    ($e:expr, $label:expr, $call:expr, $pat:pat $(if $guard:expr)?) => {{
        let before = snapshot(&*$e);
        let res = $call;
        assert!(matches!(res, Err($pat) $(if $guard)?), "{}: expected {}, got {:?}", $label, stringify!($pat), res);
        assert_eq!(snapshot(&*$e), before, "{}: refused call changed the estimator", $label);
    }};
}

#[test]
fn zero_dt_is_time_not_increasing() {
    for_every_estimator(
        |e, l| {
            let (m, _) = good_meas().build::<3, 1>(&channel3_setup(0.0).h);
            assert_refused!(e, l, e.step(10.0, &good_cond(), Some(&m)), EstimateError::TimeNotIncreasing { prev_s: 10.0, got_s: 10.0 });
            assert_refused!(e, l, e.step(10.0, &good_cond(), None), EstimateError::TimeNotIncreasing { prev_s: 10.0, got_s: 10.0 });
        },
        |e, l| {
            let (m, _) = good_meas().build::<8, 2>(&platform8_setup(0.0).h);
            assert_refused!(e, l, e.step(10.0, &good_cond(), Some(&m)), EstimateError::TimeNotIncreasing { prev_s: 10.0, got_s: 10.0 });
            assert_refused!(e, l, e.step(10.0, &good_cond(), None), EstimateError::TimeNotIncreasing { prev_s: 10.0, got_s: 10.0 });
        },
    );
}

#[test]
fn backwards_time_is_time_not_increasing() {
    for_every_estimator(
        |e, l| {
            let (m, _) = good_meas().build::<3, 1>(&channel3_setup(0.0).h);
            assert_refused!(e, l, e.step(9.5, &good_cond(), Some(&m)), EstimateError::TimeNotIncreasing { prev_s: 10.0, got_s: 9.5 });
            assert_refused!(e, l, e.step(-1e300, &good_cond(), None), EstimateError::TimeNotIncreasing { .. });
        },
        |e, l| {
            let (m, _) = good_meas().build::<8, 2>(&platform8_setup(0.0).h);
            assert_refused!(e, l, e.step(9.5, &good_cond(), Some(&m)), EstimateError::TimeNotIncreasing { prev_s: 10.0, got_s: 9.5 });
            assert_refused!(e, l, e.step(-1e300, &good_cond(), None), EstimateError::TimeNotIncreasing { .. });
        },
    );
}

#[test]
fn non_finite_time_is_non_finite() {
    for_every_estimator(
        |e, l| {
            for t in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                assert_refused!(e, l, e.step(t, &good_cond(), None), EstimateError::NonFinite { what: "time" });
            }
        },
        |e, l| {
            for t in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                assert_refused!(e, l, e.step(t, &good_cond(), None), EstimateError::NonFinite { what: "time" });
            }
        },
    );
}

#[test]
fn nan_measurement_is_non_finite() {
    let bad = |fault| MeasSpec { fault: Some(fault), ..good_meas() };
    for_every_estimator(
        |e, l| {
            let h = channel3_setup(0.0).h;
            for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let (m, _) = bad(MeasFault::ZNonFinite { idx: 0, value: v }).build::<3, 1>(&h);
                assert_refused!(e, l, e.step(11.0, &good_cond(), Some(&m)), EstimateError::NonFinite { what: "measurement z" });
                let (m, _) = bad(MeasFault::HNonFinite { idx: 2, value: v }).build::<3, 1>(&h);
                assert_refused!(e, l, e.step(11.0, &good_cond(), Some(&m)), EstimateError::NonFinite { what: "measurement matrix H" });
                let (m, _) = bad(MeasFault::RNonFinite { i: 0, j: 0, value: v }).build::<3, 1>(&h);
                assert_refused!(e, l, e.step(11.0, &good_cond(), Some(&m)), EstimateError::NotPsd { what: "measurement covariance R" });
            }
        },
        |e, l| {
            let h = platform8_setup(0.0).h;
            for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let (m, _) = bad(MeasFault::ZNonFinite { idx: 1, value: v }).build::<8, 2>(&h);
                assert_refused!(e, l, e.step(11.0, &good_cond(), Some(&m)), EstimateError::NonFinite { what: "measurement z" });
                let (m, _) = bad(MeasFault::HNonFinite { idx: 7, value: v }).build::<8, 2>(&h);
                assert_refused!(e, l, e.step(11.0, &good_cond(), Some(&m)), EstimateError::NonFinite { what: "measurement matrix H" });
                let (m, _) = bad(MeasFault::RNonFinite { i: 0, j: 1, value: v }).build::<8, 2>(&h);
                assert_refused!(e, l, e.step(11.0, &good_cond(), Some(&m)), EstimateError::NotPsd { what: "measurement covariance R" });
            }
        },
    );
}

#[test]
fn non_psd_r_is_not_psd() {
    let bad = |fault| MeasSpec { fault: Some(fault), ..good_meas() };
    for_every_estimator(
        |e, l| {
            let h = channel3_setup(0.0).h;
            for f in [MeasFault::RNegativeDefinite, MeasFault::RIndefinite] {
                let (m, _) = bad(f).build::<3, 1>(&h);
                assert_refused!(e, l, e.step(11.0, &good_cond(), Some(&m)), EstimateError::NotPsd { what: "measurement covariance R" });
            }
        },
        |e, l| {
            let h = platform8_setup(0.0).h;
            for f in [MeasFault::RNegativeDefinite, MeasFault::RIndefinite, MeasFault::RAsymmetric { delta: 0.5 }] {
                let (m, _) = bad(f).build::<8, 2>(&h);
                assert_refused!(e, l, e.step(11.0, &good_cond(), Some(&m)), EstimateError::NotPsd { what: "measurement covariance R" });
            }
        },
    );
}

#[test]
fn nan_or_polar_condition_is_a_model_error_for_platform8() {
    for_every_estimator(
        |_, _| {},
        |e, l| {
            let spec = CondSpec { lat: 0.9, vel_east: 100.0, vel_north: 20.0, accel_east: 0.0, accel_north: 0.0, fault: None };
            for (field, (name, _)) in good_cond().fields().into_iter().enumerate() {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let c = CondSpec { fault: Some(CondFault::NonFinite { field, value: bad }), ..spec }.build();
                    assert_refused!(e, l, e.step(11.0, &c, None), EstimateError::Model(ModelError::NonFiniteCondition { name: n, .. }) if n == name);
                }
            }
            for lat in [std::f64::consts::FRAC_PI_2, -(MAX_ABS_LAT_RAD + 1e-6), 2.0, -10.0] {
                let c = FlightConditions { lat_rad: lat, ..good_cond() };
                assert_refused!(e, l, e.step(11.0, &c, None), EstimateError::Model(ModelError::PolarLatitude { .. }));
            }
        },
    );
}

#[test]
fn bad_velocity_samples_are_refused_by_overload_windows() {
    // the overload-windowed kinds order their samples and reject NaN; exactly those have an observer
    let s = platform8_setup(0.0);
    for &kind in KINDS {
        let e = build(&s, kind, Discretisation::Exact, s.prior.clone()).unwrap();
        assert_eq!(e.overload().is_some(), kind.orders_velocity(), "{kind:?}");
        observe_velocity(e.as_ref(), 1.0, [100.0, 0.0, 0.0]).unwrap();
        let label = format!("{kind:?}");
        if kind.orders_velocity() {
            assert_refused!(e, label, observe_velocity(e.as_ref(), 1.0, [100.0, 0.0, 0.0]), EstimateError::Window(_));
            assert_refused!(e, label, observe_velocity(e.as_ref(), 0.5, [100.0, 0.0, 0.0]), EstimateError::Window(_));
            assert_refused!(e, label, observe_velocity(e.as_ref(), 2.0, [f64::NAN, 0.0, 0.0]), EstimateError::Window(_));
            assert_refused!(e, label, observe_velocity(e.as_ref(), f64::NAN, [100.0, 0.0, 0.0]), EstimateError::Window(_));
        }
    }
}

#[test]
fn non_psd_or_non_finite_prior_is_rejected_by_constructors() {
    let s3 = channel3_setup(0.0);
    let s8 = platform8_setup(0.0);
    let mut indefinite3 = s3.prior.p;
    indefinite3[(0, 1)] = 2.0 * (indefinite3[(0, 0)] * indefinite3[(1, 1)]).sqrt();
    indefinite3[(1, 0)] = indefinite3[(0, 1)];
    let mut negative8 = s8.prior.p;
    negative8[(4, 4)] = -1e-4;
    let mut asym8 = s8.prior.p;
    asym8[(0, 1)] = 0.5;
    let mut nan8 = s8.prior.p;
    nan8[(2, 2)] = f64::NAN;
    for &kind in KINDS {
        for disc in DISCS {
            for p in [indefinite3, -s3.prior.p] {
                let r = build(&s3, kind, disc, Gaussian { p, ..s3.prior.clone() });
                assert!(matches!(r, Err(EstimateError::NotPsd { what: "initial covariance P0" })), "{kind:?}: {:?}", r.err());
            }
            for p in [negative8, asym8, nan8] {
                let r = build(&s8, kind, disc, Gaussian { p, ..s8.prior.clone() });
                assert!(matches!(r, Err(EstimateError::NotPsd { what: "initial covariance P0" })), "{kind:?}: {:?}", r.err());
            }
            let r = build(&s8, kind, disc, Gaussian { t_s: f64::NAN, ..s8.prior.clone() });
            assert!(matches!(r, Err(EstimateError::NonFinite { .. })), "{kind:?}: {:?}", r.err());
            let mut x = s3.prior.x;
            x[1] = f64::INFINITY;
            let r = build(&s3, kind, disc, Gaussian { x, ..s3.prior.clone() });
            assert!(matches!(r, Err(EstimateError::NonFinite { .. })), "{kind:?}: {:?}", r.err());
        }
    }
}

/// Enormous but finite steps, predict-only and measured, for every kind and discretisation: each
/// call returns promptly (no hang: an `expm` of ‖A·dt‖₁ = ∞ would square 2³¹ times) and is either
/// refused with the estimator untouched, or accepted with P finite, symmetric and PSD.
#[test]
fn enormous_steps_are_refused_untouched_or_keep_p_finite_psd() {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let dts = [3600.0, 3600.5, 1e4, 1e7, 1e150, 1e300, f64::MAX];
        let s3 = channel3_setup(0.0);
        let s8 = platform8_setup(0.0);
        let mut failures = Vec::new();
        for &kind in KINDS {
            for disc in DISCS {
                for dt in dts {
                    for measured in [false, true] {
                        let label = format!("{kind:?}/{disc:?} dt={dt:e} measured={measured}");
                        let mut e = build(&s3, kind, disc, s3.prior.clone()).unwrap();
                        let (m, _) = good_meas().build::<3, 1>(&s3.h);
                        let before = snapshot(e.as_ref());
                        match e.step(dt, &good_cond(), measured.then_some(&m)) {
                            Err(_) if snapshot(e.as_ref()) != before => failures.push(format!("channel3 {label}: refused but changed")),
                            Err(_) => {}
                            Ok(_) => {
                                if let Err(f) = check_stored(e.as_ref(), &format!("channel3 {label}")) {
                                    failures.push(f.to_string());
                                }
                            }
                        }
                        let mut e = build(&s8, kind, disc, s8.prior.clone()).unwrap();
                        let (m, _) = good_meas().build::<8, 2>(&s8.h);
                        let before = snapshot(e.as_ref());
                        match e.step(dt, &good_cond(), measured.then_some(&m)) {
                            Err(_) if snapshot(e.as_ref()) != before => failures.push(format!("platform8 {label}: refused but changed")),
                            Err(_) => {}
                            Ok(_) => {
                                if let Err(f) = check_stored(e.as_ref(), &format!("platform8 {label}")) {
                                    failures.push(f.to_string());
                                }
                            }
                        }
                    }
                }
            }
        }
        let _ = tx.send(failures);
    });
    let failures =
        rx.recv_timeout(std::time::Duration::from_secs(10)).expect("enormous steps did not return within 10 s (expm squaring loop?)");
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures.join("\n"));
}

// ---------------------------------------------------------------------------------------------
// Regressions: minimal inputs the property tests shrank to, replayed through the same driver
// ---------------------------------------------------------------------------------------------

fn level_cond() -> CondSpec {
    CondSpec { lat: 0.0, vel_east: 0.0, vel_north: 0.0, accel_east: 0.0, accel_north: 0.0, fault: None }
}

fn meas(z: [f64; 2], r: [f64; 2], h_pert: Option<[f64; 6]>, fault: Option<MeasFault>) -> Option<MeasSpec> {
    Some(MeasSpec { z, r, rho: 0.0, h_pert, fault })
}

fn step(dt: f64, meas: Option<MeasSpec>) -> Op {
    Op::Step { t: TimeSpec::Forward(dt), cond: level_cond(), meas }
}

fn replay<Mdl, const N: usize, const W: usize, const M: usize>(s: &Setup<Mdl, N, W, M>, kind: Kind, disc: Discretisation, ops: &[Op])
where
    Mdl: ErrorModel<N, W> + Clone + 'static,
{
    if let Err(e) = drive(s, kind, disc, ops) {
        panic!("{e}");
    }
}

/// (3.1.31) on platform8's 2-vector measurement, first step: Ĉ = ννᵀ is rank 1, every Ĉᵢᵢ exceeds
/// (HP⁻Hᵀ)ᵢᵢ, so the innovation branch takes S = Ĉ (singular) and R̂ = Ĉ − HP⁻Hᵀ (indefinite).
/// When the Cholesky of that S succeeds by rounding the gain is enormous; the next step's
/// (3.1.30) process noise K Ĉ Kᵀ then makes P ≈ 1e14 and indefinite.
#[test]
fn regression_literal_gain_switch_on_vector_measurement_keeps_p_psd() {
    let s = platform8_setup(0.0);
    for memory in [CovarianceMemory::Growing, CovarianceMemory::Sliding] {
        replay(
            &s,
            Kind::Seed { memory, rule: GainRule::Literal, injection: Injection::Whole },
            Discretisation::FirstOrder,
            &[step(1.0, meas([-2.0, 1.5], [0.1, 0.1], None, None)), step(10.0, None)],
        );
    }
}

/// One huge but finite innovation (z = 1e150 through a slightly perturbed H) enters the seed's
/// Ĉ; three ordinary steps later (3.1.30)'s K Ĉ Kᵀ leaves an indefinite P of order 1e296.
#[test]
fn regression_huge_innovation_in_seed_adaptive_keeps_p_psd() {
    let s = channel3_setup(0.0);
    replay(
        &s,
        Kind::Seed { memory: CovarianceMemory::Growing, rule: GainRule::KnownR, injection: Injection::Whole },
        Discretisation::Taylor4,
        &[
            step(
                92.38115800137196,
                meas(
                    [0.0, 0.0],
                    [5.835613501286322, 0.1],
                    Some([0.0, 0.0, 0.5904425332224572, 0.0, 0.0, 0.0]),
                    Some(MeasFault::HugeZ(1e150)),
                ),
            ),
            step(0.01, None),
            step(0.01, meas([0.0, 0.0], [0.1, 0.1], None, None)),
            step(0.01, meas([0.0, 0.0], [0.1, 0.1], None, None)),
            step(0.01, None),
        ],
    );
}

/// One corrupted but finite velocity fix (1e10 m/s) through Jazwinski's single-step q̂ (3.1.40)
/// makes q̂ and P enormous; four ordinary steps later the Joseph update leaves P indefinite.
#[test]
fn regression_huge_innovation_in_jazwinski_keeps_p_psd() {
    let s = platform8_setup(0.0);
    let ordinary = || meas([0.0, 0.0], [0.1, 0.1], None, None);
    replay(
        &s,
        Kind::Jaz { window: JazWindow::One, gated: false, info: false },
        Discretisation::Exact,
        &[
            step(10.0, meas([1e10, 1e10], [0.1, 0.1], None, None)),
            step(100.0, None),
            step(100.0, ordinary()),
            step(30.0, ordinary()),
            step(0.01, ordinary()),
        ],
    );
}

/// Two exact (R = 0) measurements of different combinations of δV and φ make P singular along a
/// combination of states, which the per-state latch clean-up does not see; rounding leaves the
/// correlation matrix with an eigenvalue of ≈ −3e-9, outside `is_psd`'s 1e-9 margin.
#[test]
fn regression_exact_measurements_of_state_combinations_keep_p_psd() {
    let s = channel3_setup(0.0);
    replay(
        &s,
        Kind::Jaz { window: JazWindow::Fifty, gated: false, info: false },
        Discretisation::Exact,
        &[
            step(99.36556379013241, meas([0.0, 0.0], [0.1, 0.1], None, Some(MeasFault::RZero))),
            step(0.01, meas([0.0, 0.0], [0.1, 0.1], None, None)),
            step(
                25.243752364708648,
                meas([0.0, 0.0], [0.1, 0.1], Some([0.0, 0.7667804648799132, 0.0, 0.0, 0.0, 0.0]), Some(MeasFault::RZero)),
            ),
        ],
    );
}

/// Found by the property suite during issue 9 (its minimal failing input, verbatim): a bank that
/// learns R takes z = 1e100 in a 2.4 g turn at 63° S; its members absorb it with different gains
/// and spread so far apart that at op 22 the mixture covariance reaches ≈ 1e163 with a
/// correlation eigenvalue of −∞. The bank now refuses such a step (state kept) instead of storing
/// a meaningless estimate.
#[test]
fn regression_huge_innovation_in_a_learning_bank_keeps_p_psd() {
    let s = platform8_setup(-337.3748721035422);
    for overload_memory in [false, true] {
        replay(
            &s,
            Kind::Bank { learn_r: true, overload_memory },
            Discretisation::Taylor4,
            &[
                Op::Step {
                    t: TimeSpec::Forward(10.661463223137122),
                    cond: CondSpec {
                        lat: 1.4094220326264282,
                        vel_east: 119.57980687651872,
                        vel_north: 229.28159454289735,
                        accel_east: 17.044405608218348,
                        accel_north: 28.155364921182787,
                        fault: None,
                    },
                    meas: Some(MeasSpec { z: [0.0, 0.0], r: [0.1, 0.1], rho: 0.0, h_pert: None, fault: None }),
                },
                Op::Step {
                    t: TimeSpec::Forward(53.72071207017879),
                    cond: CondSpec {
                        lat: -1.2730863842231372,
                        vel_east: 112.22043183615641,
                        vel_north: 14.016625764756004,
                        accel_east: 20.549862102986502,
                        accel_north: 24.931994001380804,
                        fault: None,
                    },
                    meas: Some(MeasSpec { z: [0.0, 0.0], r: [0.1, 0.1], rho: 0.0, h_pert: None, fault: None }),
                },
                Op::Step {
                    t: TimeSpec::Forward(108.47732372085873),
                    cond: CondSpec {
                        lat: -1.1058241971740588,
                        vel_east: -282.1592390227053,
                        vel_north: -134.31531183088725,
                        accel_east: -24.05157660163,
                        accel_north: 2.300000402748205,
                        fault: None,
                    },
                    meas: Some(MeasSpec { z: [0.0, 0.0], r: [0.1, 0.1], rho: 0.0, h_pert: None, fault: Some(MeasFault::HugeZ(1e100)) }),
                },
                Op::Step {
                    t: TimeSpec::Forward(82.85313070116172),
                    cond: CondSpec {
                        lat: -0.3106977291383182,
                        vel_east: 164.08838505734875,
                        vel_north: 158.5304005350603,
                        accel_east: -22.292130542877732,
                        accel_north: 10.994637853930794,
                        fault: None,
                    },
                    meas: None,
                },
                Op::Step {
                    t: TimeSpec::Forward(83.6561130099093),
                    cond: CondSpec {
                        lat: -1.1976689522000084,
                        vel_east: -51.1922535150924,
                        vel_north: 148.57415679788528,
                        accel_east: 17.666635774903472,
                        accel_north: 29.678092571235698,
                        fault: None,
                    },
                    meas: Some(MeasSpec { z: [0.0, 0.0], r: [0.1, 0.1], rho: 0.0, h_pert: None, fault: None }),
                },
                Op::Step {
                    t: TimeSpec::Forward(77.0989442994659),
                    cond: CondSpec {
                        lat: 0.7842479223003729,
                        vel_east: 158.25204014283372,
                        vel_north: 3.378698274109207,
                        accel_east: -27.265035865864345,
                        accel_north: 15.489945827890743,
                        fault: None,
                    },
                    meas: Some(MeasSpec { z: [0.0, 0.0], r: [0.1, 0.1], rho: 0.0, h_pert: None, fault: None }),
                },
                Op::Step {
                    t: TimeSpec::Forward(93.97080027782701),
                    cond: CondSpec {
                        lat: -1.3342345863972813,
                        vel_east: -15.443227478009463,
                        vel_north: -165.44317048320846,
                        accel_east: 26.54129978906287,
                        accel_north: -1.247103013340393,
                        fault: None,
                    },
                    meas: Some(MeasSpec { z: [0.0, 0.0], r: [0.1, 0.1], rho: 0.0, h_pert: None, fault: None }),
                },
                Op::Step {
                    t: TimeSpec::Forward(37.4725602022765),
                    cond: CondSpec {
                        lat: -0.7062524071290016,
                        vel_east: 153.90204574136646,
                        vel_north: -57.9703369010163,
                        accel_east: -7.680235443895119,
                        accel_north: -17.019909422351134,
                        fault: None,
                    },
                    meas: Some(MeasSpec { z: [0.0, 0.0], r: [0.1, 0.1], rho: 0.0, h_pert: None, fault: None }),
                },
                Op::Step {
                    t: TimeSpec::Forward(5.210619832689276),
                    cond: CondSpec {
                        lat: -1.2395753738240327,
                        vel_east: -204.93380031472498,
                        vel_north: -170.89795422485668,
                        accel_east: -0.4809302633902954,
                        accel_north: 13.151245986728041,
                        fault: None,
                    },
                    meas: Some(MeasSpec { z: [0.0, 0.0], r: [0.1, 0.1], rho: 0.0, h_pert: None, fault: None }),
                },
                Op::Step {
                    t: TimeSpec::Forward(35.066999747270536),
                    cond: CondSpec {
                        lat: 1.3195225594177296,
                        vel_east: 139.65632207064758,
                        vel_north: 30.458685165731985,
                        accel_east: 6.412102848301263,
                        accel_north: 21.853498583438434,
                        fault: None,
                    },
                    meas: None,
                },
                Op::Step {
                    t: TimeSpec::Forward(53.38788118718273),
                    cond: CondSpec {
                        lat: -0.9034781081005063,
                        vel_east: 163.23504074643606,
                        vel_north: -158.24015308175626,
                        accel_east: 1.1132632321448002,
                        accel_north: -21.694631337358114,
                        fault: None,
                    },
                    meas: None,
                },
                Op::Step {
                    t: TimeSpec::Forward(32.580197125207874),
                    cond: CondSpec {
                        lat: 1.1741294529230062,
                        vel_east: 205.26915791301258,
                        vel_north: 211.90773371058094,
                        accel_east: -5.421652064165643,
                        accel_north: 25.127182248783328,
                        fault: None,
                    },
                    meas: None,
                },
                Op::Step {
                    t: TimeSpec::Forward(113.49046391270981),
                    cond: CondSpec {
                        lat: 0.6637632561189727,
                        vel_east: 197.97585909308881,
                        vel_north: 98.60288772506395,
                        accel_east: -21.174195079738656,
                        accel_north: -10.006400555423086,
                        fault: None,
                    },
                    meas: None,
                },
                Op::Step {
                    t: TimeSpec::Forward(41.4133306131648),
                    cond: CondSpec {
                        lat: 0.963423269541638,
                        vel_east: -40.40327754427737,
                        vel_north: -107.91904801303197,
                        accel_east: -14.458964143491038,
                        accel_north: -8.941463682169712,
                        fault: None,
                    },
                    meas: Some(MeasSpec {
                        z: [1.057088611871014, 2.159075698873463],
                        r: [5.7330706667097475, 7.017857645276482],
                        rho: 0.20690936585252695,
                        h_pert: None,
                        fault: None,
                    }),
                },
                Op::Step {
                    t: TimeSpec::Forward(35.49671300550964),
                    cond: CondSpec {
                        lat: 1.2199952520167354,
                        vel_east: -109.33966945138843,
                        vel_north: -91.37047080179957,
                        accel_east: -26.26614189801263,
                        accel_north: 28.735143959872026,
                        fault: None,
                    },
                    meas: Some(MeasSpec {
                        z: [1.4213825635104274, 1.2647639357567413],
                        r: [1.7342714133333605, 3.7428084868246483],
                        rho: -0.013548817912141731,
                        h_pert: Some([
                            -0.4117148322602125,
                            0.7611793483276408,
                            -0.47266877632952026,
                            -0.7733228560808193,
                            -0.9181400874006621,
                            0.8816858379500621,
                        ]),
                        fault: None,
                    }),
                },
                Op::Step {
                    t: TimeSpec::Forward(111.88873764491768),
                    cond: CondSpec {
                        lat: 0.7873395396151402,
                        vel_east: -142.00738308788098,
                        vel_north: 255.29655657915004,
                        accel_east: -20.147321542066432,
                        accel_north: 1.7200399482629383,
                        fault: None,
                    },
                    meas: Some(MeasSpec {
                        z: [2.767610859784606, 0.40221340882408324],
                        r: [6.614705366414845, 9.1802290221614],
                        rho: 0.8191187469257116,
                        h_pert: Some([
                            -0.03802489813194857,
                            0.148786314572162,
                            -0.3070310421301821,
                            -0.40386546943927387,
                            0.3387215899108954,
                            -0.6438765289794011,
                        ]),
                        fault: Some(MeasFault::RZeroHZero),
                    }),
                },
                Op::Step {
                    t: TimeSpec::Forward(2.299853066736091),
                    cond: CondSpec {
                        lat: -0.2854027066639601,
                        vel_east: 200.28242504047958,
                        vel_north: -26.565322411940503,
                        accel_east: -19.839910016025698,
                        accel_north: -1.6592374194865216,
                        fault: None,
                    },
                    meas: None,
                },
                Op::Step {
                    t: TimeSpec::Forward(57.31403565280157),
                    cond: CondSpec {
                        lat: -1.4012569079127277,
                        vel_east: -97.37400307870617,
                        vel_north: 222.2465316403427,
                        accel_east: -25.492374919329595,
                        accel_north: 18.73390004105378,
                        fault: None,
                    },
                    meas: Some(MeasSpec {
                        z: [-1.5940574558819034, 2.9080444510197414],
                        r: [2.0724860611996854, 7.211254571237889],
                        rho: -0.08044971243092675,
                        h_pert: None,
                        fault: None,
                    }),
                },
                Op::Step {
                    t: TimeSpec::Forward(35.89939449922449),
                    cond: CondSpec {
                        lat: -0.8845512026383193,
                        vel_east: 183.92538056045694,
                        vel_north: 93.21872267741216,
                        accel_east: 7.795152125553721,
                        accel_north: 26.334065022886787,
                        fault: None,
                    },
                    meas: None,
                },
                Op::Step {
                    t: TimeSpec::Forward(0.5140451620212468),
                    cond: CondSpec {
                        lat: 0.3789570832826183,
                        vel_east: -291.0819726141598,
                        vel_north: 91.5542885229549,
                        accel_east: -22.12724798726246,
                        accel_north: -24.07422693030777,
                        fault: None,
                    },
                    meas: Some(MeasSpec {
                        z: [-1.650153679358003, -2.4194976962266974],
                        r: [8.155309518462271, 7.8324757354248025],
                        rho: 0.13240845871790888,
                        h_pert: None,
                        fault: Some(MeasFault::HugeR(1e100)),
                    }),
                },
                Op::Step {
                    t: TimeSpec::Forward(89.13592681448453),
                    cond: CondSpec {
                        lat: -0.6589982178250939,
                        vel_east: -174.6565165923202,
                        vel_north: 77.03872615573891,
                        accel_east: -7.632925498675836,
                        accel_north: 11.115657246348869,
                        fault: None,
                    },
                    meas: Some(MeasSpec {
                        z: [2.12239046357809, 2.9409706648901],
                        r: [8.802562803659297, 1.7963196733937297],
                        rho: 0.5584145597838157,
                        h_pert: Some([
                            -0.6174353962699178,
                            -0.7454012204749357,
                            0.2849580432105612,
                            0.41011190245277956,
                            0.9743144905111778,
                            -0.05748271245040907,
                        ]),
                        fault: None,
                    }),
                },
                Op::Step {
                    t: TimeSpec::Forward(19.033313809176132),
                    cond: CondSpec {
                        lat: -0.11577356967570604,
                        vel_east: -14.555163956591112,
                        vel_north: 1.9257336408631875,
                        accel_east: -23.959682240905696,
                        accel_north: 21.91510354632387,
                        fault: None,
                    },
                    meas: None,
                },
                Op::Step {
                    t: TimeSpec::Forward(15.032454193144277),
                    cond: CondSpec {
                        lat: -0.26922109924490417,
                        vel_east: -64.35501134950891,
                        vel_north: 88.74729858509313,
                        accel_east: 28.018713262581425,
                        accel_north: 6.63147952829529,
                        fault: None,
                    },
                    meas: None,
                },
            ],
        );
    }
}
