//! The weakly observable azimuth drift εz of a DISS-aided INS by reduced measurements (monograph
//! §4.7, (4.7.2)–(4.7.3); DIGEST §11.4, V8; T64).
//!
//! **Measurement model (4.7.3), T64 fixed** (the print has `z^y_{k+4}` for the second term and no
//! `k+2`):
//!
//! ```text
//! ε^z_{k−1} = a₁z^y_{k+3} + a₂z^y_{k+2} + a₃z^y_{k+1} + a₄z^y_k + a₅z^y_{k−1} + a₆z^x_k + a₇z^x_{k−1}
//! ```
//!
//! **Axes.** z_x, z_y are the INS − DISS ground-velocity differences on *track axes*: x along the
//! ground track, y across it (to the right). In the pipeline's DISS measurement
//! (`aid::diss`: `z = [δVx + ψV_N − kV_E, δVy − ψV_E − kV_N]`, ENU) the azimuth error enters only
//! across track, `z_y = δV_y + Vψ`, and the scale factor only along it, `z_x = δV_x − kV` (plus
//! ψ(u × v), second order since v ∥ u but for the errors; kept in the row), whatever the heading.
//! The five-y/two-x structure is therefore the one that carries ψ (and through ψ̇ = εz + …, the
//! drift); a fixed east/north assignment would be right on one heading only.
//!
//! **Samples.** Every period T (the seed's 1 min; a parameter) the DISS differences are averaged
//! per axis; the model row of each average is the average of `H(t)Φ(t, t_start)` over the same
//! DISS samples, so a period with a turn in it is modelled exactly (to the error model). The model
//! is the pipeline's `platform11` restricted to its 8 INS states (platform8 (1.3.2)/(1.3.3) with
//! the Coriolis/transport terms of (1.3.1)), propagated per INS step.
//!
//! **Coefficients from S.** Five consecutive samples give 7 rows (the [`TERMS`]) of
//! `S` (7×8) over the state at the first sample (k−1). Seven rows cannot determine eight states:
//! S has a one-dimensional null space, the state direction n the seven samples cannot see. The
//! drift is exactly determined iff `e_εz ⊥ n` (e_εz is in the row space); then the unique
//! combination a with aS = e_εz is unbiased. Otherwise (the rule on a trajectory: n has an εz
//! component) no 7-vector is unbiased and [`model_coefficients`] takes the least-squares
//! `a = argmin ‖(aS − e_εz)D‖` in the scaled state (D = nominal magnitudes): `a = d_εz·e_εzᵀ(SD)⁺`.
//! What it leaves is reported: `aS − e_εz = −d_εz n̂_εz n̂ᵀD⁻¹` (n̂ the unit null vector of SD), so
//! the estimate is `εz(1 − n̂²_εz) − d_εz n̂_εz Σ_{j≠εz} n̂ⱼ xⱼ/dⱼ + a·v`: shrunk by n̂²_εz and biased
//! by the other states along n̂, with bias σ = d_εz|n̂_εz| under the nominal magnitudes.
//!
//! **Degree of εz of a candidate** ([`candidate_degree`]): the (4.3.9) form
//! `λ = E[εz²] r_ref / (E[z_ref²] r*)` with the measured component z_ref = one DISS sample's
//! cross-track difference (`E[z_ref²] = d²_δV + V²d²_ψ`, `r_ref = (Vσ_β)²`, the same for every
//! period T, so candidates with different T compare on one scale), `r* = Σⱼ aⱼ² rⱼ` (4.3.7) —
//! plus the bias variance above for a model candidate (`lambda_with_bias`), or the candidate's
//! measured error variance against a reference on held-out data when there is one. On a square,
//! unbiased S it is `analysis::degree::numerical_degree`'s (4.3.9) (tested).
//!
//! **Refinement** ([`refine`]): least squares with the 7-term structure against a reference εz
//! (a calibration value, or the long-run filter estimate as a series), Tikhonov-regularised
//! towards an initial set in the noise metric. **Estimate** ([`DriftFilter`]): the per-block
//! ε̂z averaged by the scalar Kalman filter of `analysis::scalar` (b = (Φ⁵)_εzεz, known input 0
//! because the εz row of Φ⁵ has no other entry: the drift is decoupled, ε̇z = −μεz), with r* per
//! block = (4.3.7) + the block's bias variance. With μ = 0 and q = 0 that filter *is* the
//! inverse-variance weighted recursive mean.
//!
//! Everything here is pure and synchronous: time is the samples' stamps. The flight experiment that
//! compares this estimate with the pipeline's Kalman filter (issue 11) runs the simulator and the
//! pipeline, so it lives above both, in `evaluate::azimuth_drift`; its results, and why the
//! filter wins, are in docs/analysis.md.

use super::scalar::{ProcessNoiseMode, ScalarError, ScalarKalman};
use super::AnalysisError;
use crate::linalg::{pinv, svd_right};
use crate::measure::{DissSample, InsSample};
use crate::model::platform::{DVX, DVY, EZ, PSI};
use crate::model::{transition, Discretisation, ErrorModel, FlightConditions, ModelError, Platform11, PlatformParams};
use nalgebra::{DMatrix, DVector, SMatrix};
use serde::Serialize;
use thiserror::Error;

/// INS error states of the model (platform8 layout: DVX … EZ).
pub const STATES: usize = 8;
/// Samples one block spans (k−1 … k+3).
pub const BLOCK_SAMPLES: usize = 5;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum AzimuthDriftError {
    #[error("{what}: {detail}")]
    Invalid { what: String, detail: String },
    #[error("{what} is not finite (NaN or infinite)")]
    NonFinite { what: String },
    #[error("the 7 stacked samples have rank {rank} < 7 (σ = {singular_values:?}): {detail}")]
    RankDeficient { rank: usize, singular_values: Vec<f64>, detail: String },
    #[error("{what}: {got} given, at least {need} needed")]
    TooShort { what: String, got: usize, need: usize },
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Scalar(#[from] ScalarError),
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
}

fn invalid(what: &str, detail: String) -> AzimuthDriftError {
    AzimuthDriftError::Invalid { what: what.to_string(), detail }
}

fn finite_or(what: &str, v: &[f64]) -> Result<(), AzimuthDriftError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(AzimuthDriftError::NonFinite { what: what.to_string() })
    }
}

// ---------------------------------------------------------------------------------------------
// the 7-term structure (4.7.3)

/// Track axis of a DISS difference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    /// z_x: along the ground track.
    Along,
    /// z_y: across the track, to the right (carries Vψ).
    Cross,
}

/// One term of (4.7.3): the axis and the sample index relative to k.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Term {
    pub axis: Axis,
    pub offset: i32,
}

/// a₁ … a₇ of (4.7.3) multiply these, in this order (T64: the second term is z^y_{k+2}).
pub const TERMS: [Term; 7] = [
    Term { axis: Axis::Cross, offset: 3 },
    Term { axis: Axis::Cross, offset: 2 },
    Term { axis: Axis::Cross, offset: 1 },
    Term { axis: Axis::Cross, offset: 0 },
    Term { axis: Axis::Cross, offset: -1 },
    Term { axis: Axis::Along, offset: 0 },
    Term { axis: Axis::Along, offset: -1 },
];

/// The estimated state sits at this offset (ε^z_{k−1}): the block's first sample.
pub const ESTIMATE_OFFSET: i32 = -1;

/// Index of the term whose measurement is "the directly measured component" of (4.3.9) (T49):
/// the cross-track difference at k−1.
pub const REFERENCE_TERM: usize = 4;

/// Nominal magnitudes of the 8 states (the pipeline's default initial 1σ): velocity 1 m/s, tilt
/// 3e-4 rad, azimuth 2e-3 rad, drifts 3e-7 rad/s.
pub const DEFAULT_NOMINAL: [f64; STATES] = [1.0, 1.0, 3e-4, 3e-4, 2e-3, 3e-7, 3e-7, 3e-7];

// ---------------------------------------------------------------------------------------------
// samples

/// Settings of the [`DriftSampler`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SamplerConfig {
    /// Sample period T, s (the seed's 1 min).
    pub period_s: f64,
    /// Error model constants (the pipeline's `platform11`; its μ is the drift model).
    pub model: PlatformParams,
    pub discretisation: Discretisation,
    /// Below this ground speed the track axes are undefined and DISS samples are left out, m/s.
    pub min_speed_mps: f64,
    /// A period counts when its DISS samples span at least this fraction of it.
    pub min_fill: f64,
    /// A DISS sample more than this after the latest INS sample is left out, s.
    pub max_pair_gap_s: f64,
    /// Also propagate the rows with the latitude error δφ as a ninth state ([`ExtSample`]): the
    /// model the information bound of `analysis::drift_information` uses (δφ feeds δV̇, β̇ and ψ̇;
    /// the 8-state §4.7 model leaves it out). Default false (it costs a second propagation).
    pub extended: bool,
}

impl Default for SamplerConfig {
    fn default() -> Self {
        SamplerConfig {
            period_s: 60.0,
            model: PlatformParams::default(),
            discretisation: Discretisation::Taylor4,
            min_speed_mps: 10.0,
            min_fill: 0.5,
            max_pair_gap_s: 0.5,
            extended: false,
        }
    }
}

impl SamplerConfig {
    pub fn validate(&self) -> Result<(), AzimuthDriftError> {
        for (k, v, lo) in
            [("period_s", self.period_s, 0.0), ("min_speed_mps", self.min_speed_mps, 0.0), ("max_pair_gap_s", self.max_pair_gap_s, 0.0)]
        {
            if !(v.is_finite() && v > lo) {
                return Err(invalid(k, format!("must be finite and > 0, got {v}")));
            }
        }
        if !(self.min_fill.is_finite() && self.min_fill > 0.0 && self.min_fill <= 1.0) {
            return Err(invalid("min_fill", format!("must be in (0, 1], got {}", self.min_fill)));
        }
        Ok(())
    }
}

/// States of the extended rows: the 8 INS states and the latitude error δφ (platform11 order).
pub const EXT_STATES: usize = 9;

/// The rows of a [`DriftSample`] over the 8 INS states and δφ (`SamplerConfig::extended`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExtSample {
    /// Mean of H(t)Φ₉(t, t_start) over the period's DISS samples.
    pub row_along: [f64; EXT_STATES],
    pub row_cross: [f64; EXT_STATES],
    /// Φ₉(t_end, t_start), row-major.
    pub transition: [[f64; EXT_STATES]; EXT_STATES],
}

/// One period's averaged DISS differences on track axes with their model rows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DriftSample {
    pub t_start_s: f64,
    pub t_end_s: f64,
    /// Mean INS − DISS difference along / across track, m/s.
    pub z_along: f64,
    pub z_cross: f64,
    /// Mean of H(t)Φ(t, t_start) over the same DISS samples (8 states at t_start).
    pub row_along: [f64; STATES],
    pub row_cross: [f64; STATES],
    /// Coefficient of the DISS scale-factor error k in the two means (the pipeline's `diss_k`
    /// column, −(axis · v_DISS) averaged; ≈ −V along, ≈ 0 across). The 8-state §4.7 model leaves
    /// k out; the information bound of `analysis::drift_information` counts it as a ninth
    /// unknown, as the pipeline does.
    pub k_along: f64,
    pub k_cross: f64,
    /// Noise variance of the two means, (m/s)².
    pub var_along: f64,
    pub var_cross: f64,
    /// Φ(t_end, t_start), row-major 8×8.
    pub transition: [[f64; STATES]; STATES],
    pub diss_samples: usize,
    pub mean_speed_mps: f64,
    /// Stated variance of one DISS sample's cross-track difference, (Vσ_β)², mean over the period.
    pub raw_var_cross: f64,
    /// The DISS samples covered at least `min_fill` of the period.
    pub valid: bool,
    /// With `SamplerConfig::extended`: the rows with δφ.
    pub ext: Option<ExtSample>,
}

#[derive(Clone, Debug, Default)]
struct Accum {
    z: [f64; 2],
    rows: [[f64; STATES]; 2],
    rows_ext: [[f64; EXT_STATES]; 2],
    k: [f64; 2],
    var: [f64; 2],
    raw_var_cross: f64,
    speed: f64,
    count: usize,
    first: Option<f64>,
    last: f64,
}

/// Forms the [`DriftSample`]s from the INS and DISS streams (in arrival order; pure and
/// synchronous: time is the samples' stamps).
#[derive(Clone, Debug)]
pub struct DriftSampler {
    cfg: SamplerConfig,
    model: Platform11,
    t0: Option<f64>,
    period_index: u64,
    period_start: f64,
    last_ins: Option<InsSample>,
    /// Φ(t_last_ins, period_start).
    phi_run: SMatrix<f64, STATES, STATES>,
    /// The same with δφ (`extended`).
    phi_ext: SMatrix<f64, EXT_STATES, EXT_STATES>,
    acc: Accum,
    skipped: u64,
}

fn conditions(ins: &InsSample, radius_m: f64) -> FlightConditions {
    let mut c = FlightConditions::level(ins.lat_rad, ins.vel_enu_mps[0], ins.vel_enu_mps[1], radius_m);
    c.accel_east_mps2 = ins.specific_force_enu_mps2[0];
    c.accel_north_mps2 = ins.specific_force_enu_mps2[1];
    c
}

/// Φ of the 8 INS states over one INS step, from the model at the mid-point of the two samples'
/// conditions (what the sampler propagates its rows with; public so that noise-free data can be
/// generated with exactly the same model).
pub fn ins_step_transition(
    model: &Platform11,
    prev: &InsSample,
    next: &InsSample,
    method: Discretisation,
) -> Result<SMatrix<f64, STATES, STATES>, AzimuthDriftError> {
    step_transition::<STATES>(model, prev, next, method)
}

/// [`ins_step_transition`] over the 8 INS states and δφ ([`EXT_STATES`]).
pub fn ins_step_transition_ext(
    model: &Platform11,
    prev: &InsSample,
    next: &InsSample,
    method: Discretisation,
) -> Result<SMatrix<f64, EXT_STATES, EXT_STATES>, AzimuthDriftError> {
    step_transition::<EXT_STATES>(model, prev, next, method)
}

/// The leading N×N block of platform11 (N = 8: the INS states; N = 9: with δφ) over one step.
fn step_transition<const N: usize>(
    model: &Platform11,
    prev: &InsSample,
    next: &InsSample,
    method: Discretisation,
) -> Result<SMatrix<f64, N, N>, AzimuthDriftError> {
    let r = model.earth_radius_m();
    let (a, b) = (conditions(prev, r), conditions(next, r));
    for c in [&a, &b] {
        c.validate()?;
        model.check_conditions(c)?;
    }
    let dt = next.t_s - prev.t_s;
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(invalid("INS sample", format!("time {} s does not follow {} s", next.t_s, prev.t_s)));
    }
    let m = |x: f64, y: f64| 0.5 * (x + y);
    let mid = FlightConditions {
        accel_east_mps2: m(a.accel_east_mps2, b.accel_east_mps2),
        accel_north_mps2: m(a.accel_north_mps2, b.accel_north_mps2),
        rate_east_rps: m(a.rate_east_rps, b.rate_east_rps),
        rate_north_rps: m(a.rate_north_rps, b.rate_north_rps),
        rate_up_rps: m(a.rate_up_rps, b.rate_up_rps),
        lat_rad: m(a.lat_rad, b.lat_rad),
        vel_east_mps: m(a.vel_east_mps, b.vel_east_mps),
        vel_north_mps: m(a.vel_north_mps, b.vel_north_mps),
    };
    let a11 = model.system_matrix(&mid);
    let a_n: SMatrix<f64, N, N> = a11.fixed_view::<N, N>(0, 0).into();
    let step = transition(&a_n, dt, method);
    finite_or("transition of an INS step", step.as_slice())?;
    Ok(step)
}

impl DriftSampler {
    pub fn new(cfg: SamplerConfig) -> Result<Self, AzimuthDriftError> {
        cfg.validate()?;
        Ok(DriftSampler {
            model: Platform11::new(cfg.model)?,
            cfg,
            t0: None,
            period_index: 0,
            period_start: 0.0,
            last_ins: None,
            phi_run: SMatrix::identity(),
            phi_ext: SMatrix::identity(),
            acc: Accum::default(),
            skipped: 0,
        })
    }

    /// DISS samples left out so far (no INS to pair with, too slow, late).
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// One INS sample; returns the periods it closed. A sample that does not move time forward
    /// or has non-finite fields is refused (nothing changes).
    pub fn push_ins(&mut self, ins: &InsSample) -> Result<Vec<DriftSample>, AzimuthDriftError> {
        finite_or("INS sample", &[ins.t_s, ins.yaw_rad])?;
        let Some(prev) = self.last_ins else {
            let c = conditions(ins, self.model.earth_radius_m());
            c.validate()?;
            self.model.check_conditions(&c)?;
            self.t0 = Some(ins.t_s);
            self.period_start = ins.t_s;
            self.last_ins = Some(*ins);
            return Ok(Vec::new());
        };
        let step = ins_step_transition(&self.model, &prev, ins, self.cfg.discretisation)?;
        let step_ext =
            if self.cfg.extended { Some(ins_step_transition_ext(&self.model, &prev, ins, self.cfg.discretisation)?) } else { None };
        self.phi_run = step * self.phi_run;
        if let Some(e) = step_ext {
            self.phi_ext = e * self.phi_ext;
        }
        self.last_ins = Some(*ins);
        let mut out = Vec::new();
        let t0 = self.t0.unwrap_or(ins.t_s);
        // periods end on the grid t0 + mT (an integer counter: no accumulated drift); the INS
        // sample at or just past the boundary closes it
        while ins.t_s >= t0 + (self.period_index + 1) as f64 * self.cfg.period_s - 1e-6 {
            out.push(self.close(ins.t_s));
            self.period_index += 1;
            if out.len() > 1 {
                // an INS gap longer than a period: the empty periods carry nothing
                if let Some(s) = out.last_mut() {
                    s.valid = false;
                }
            }
        }
        Ok(out)
    }

    fn close(&mut self, t_end: f64) -> DriftSample {
        let a = std::mem::take(&mut self.acc);
        let n = a.count.max(1) as f64;
        let span = a.first.map_or(0.0, |f| a.last - f);
        let len = t_end - self.period_start;
        let mut transition = [[0.0; STATES]; STATES];
        for (i, row) in transition.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = self.phi_run[(i, j)];
            }
        }
        let s = DriftSample {
            t_start_s: self.period_start,
            t_end_s: t_end,
            z_along: a.z[0] / n,
            z_cross: a.z[1] / n,
            row_along: a.rows[0].map(|v| v / n),
            row_cross: a.rows[1].map(|v| v / n),
            k_along: a.k[0] / n,
            k_cross: a.k[1] / n,
            var_along: a.var[0] / (n * n),
            var_cross: a.var[1] / (n * n),
            transition,
            diss_samples: a.count,
            mean_speed_mps: a.speed / n,
            raw_var_cross: a.raw_var_cross / n,
            valid: a.count >= 2 && len > 0.0 && span >= self.cfg.min_fill * len - 1e-9 * len,
            ext: self.cfg.extended.then(|| ExtSample {
                row_along: a.rows_ext[0].map(|v| v / n),
                row_cross: a.rows_ext[1].map(|v| v / n),
                transition: std::array::from_fn(|i| std::array::from_fn(|j| self.phi_ext[(i, j)])),
            }),
        };
        self.period_start = t_end;
        self.phi_run = SMatrix::identity();
        self.phi_ext = SMatrix::identity();
        s
    }

    /// One DISS sample, paired with the latest INS sample.
    pub fn push_diss(&mut self, d: &DissSample) -> Result<(), AzimuthDriftError> {
        finite_or("DISS sample", &[d.stamp_s, d.ground_speed_mps, d.drift_angle_rad, d.speed_std_mps, d.drift_angle_std_rad])?;
        if !(d.speed_std_mps > 0.0 && d.drift_angle_std_rad > 0.0) {
            return Err(invalid("DISS sample", "the stated noise levels must be > 0".into()));
        }
        let Some(ins) = self.last_ins else {
            self.skipped += 1;
            return Ok(());
        };
        let (ve, vn) = (ins.vel_enu_mps[0], ins.vel_enu_mps[1]);
        let speed = ve.hypot(vn);
        let gap = d.stamp_s - ins.t_s;
        if speed < self.cfg.min_speed_mps || gap > self.cfg.max_pair_gap_s || d.stamp_s < self.period_start - 1e-6 {
            self.skipped += 1;
            return Ok(());
        }
        let v = d.velocity_enu_mps(ins.yaw_rad);
        let z = [ve - v[0], vn - v[1]];
        let (ue, un) = (ve / speed, vn / speed);
        let (ce, cn) = (un, -ue);
        // the pipeline's 2-D DISS row (δV + ψ·(v_N, −v_E), v the DISS velocity) projected on the
        // track axes: across, c·δV + ψV; along, u·δV + ψ(u × v), which is second order (v ∥ u
        // but for the errors) and kept so that the row is the pipeline's exactly
        let mut h_along = [0.0; STATES];
        h_along[DVX] = ue;
        h_along[DVY] = un;
        h_along[PSI] = ue * v[1] - un * v[0];
        let mut h_cross = [0.0; STATES];
        h_cross[DVX] = ce;
        h_cross[DVY] = cn;
        h_cross[PSI] = ce * v[1] - cn * v[0];
        let a = &mut self.acc;
        for (k, h) in [h_along, h_cross].iter().enumerate() {
            for j in 0..STATES {
                a.rows[k][j] += (0..STATES).map(|l| h[l] * self.phi_run[(l, j)]).sum::<f64>();
            }
            if self.cfg.extended {
                // H has no δφ entry; δφ enters the rows through the propagation
                for j in 0..EXT_STATES {
                    a.rows_ext[k][j] += (0..STATES).map(|l| h[l] * self.phi_ext[(l, j)]).sum::<f64>();
                }
            }
        }
        a.k[0] -= ue * v[0] + un * v[1];
        a.k[1] -= ce * v[0] + cn * v[1];
        a.z[0] += ue * z[0] + un * z[1];
        a.z[1] += ce * z[0] + cn * z[1];
        let cross_var = (d.ground_speed_mps * d.drift_angle_std_rad).powi(2);
        a.var[0] += d.speed_std_mps.powi(2);
        a.var[1] += cross_var;
        a.raw_var_cross += cross_var;
        a.speed += speed;
        a.count += 1;
        a.first.get_or_insert(d.stamp_s);
        a.last = d.stamp_s;
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// blocks and coefficients

/// Five consecutive samples stacked by [`TERMS`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Block {
    /// Time of the estimated state (the first sample's start), s.
    pub t_state_s: f64,
    /// Time the block is complete (the last sample's end), s.
    pub t_available_s: f64,
    /// S: 7 rows (the terms) × 8 states at `t_state_s`.
    pub stacked: Vec<[f64; STATES]>,
    /// The DISS scale factor's coefficient in each term (k is constant: no propagation).
    pub stacked_k: [f64; 7],
    /// z*: the 7 measured values in term order.
    pub z: [f64; 7],
    /// Noise variance of each term, (m/s)².
    pub noise_var: [f64; 7],
    /// Φ over the block (first sample's start to the next block's start), row-major.
    pub transition: [[f64; STATES]; STATES],
    pub mean_speed_mps: f64,
    pub raw_var_cross: f64,
}

impl Block {
    pub fn stacked_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_fn(7, STATES, |i, j| self.stacked[i][j])
    }
}

fn mat(a: &[[f64; STATES]; STATES]) -> SMatrix<f64, STATES, STATES> {
    SMatrix::from_fn(|i, j| a[i][j])
}

/// Stacks exactly [`BLOCK_SAMPLES`] consecutive valid samples (sample m holds offset m − 1).
pub fn stack_block(samples: &[DriftSample]) -> Result<Block, AzimuthDriftError> {
    if samples.len() != BLOCK_SAMPLES {
        return Err(invalid("block", format!("needs exactly {BLOCK_SAMPLES} consecutive samples, got {}", samples.len())));
    }
    if let Some(bad) = samples.iter().position(|s| !s.valid) {
        return Err(invalid("block", format!("sample {bad} does not cover enough of its period (DISS dropout)")));
    }
    for w in samples.windows(2) {
        if (w[1].t_start_s - w[0].t_end_s).abs() > 1e-6 {
            return Err(invalid("block", format!("samples are not consecutive ({} s ends, {} s starts)", w[0].t_end_s, w[1].t_start_s)));
        }
    }
    // Φ(t_m, t_first) for m = 0..5
    let mut trans = vec![SMatrix::<f64, STATES, STATES>::identity()];
    for s in samples {
        let next = mat(&s.transition) * trans[trans.len() - 1];
        trans.push(next);
    }
    let mut stacked = Vec::with_capacity(7);
    let mut z = [0.0; 7];
    let mut noise_var = [0.0; 7];
    let mut stacked_k = [0.0; 7];
    for (t, term) in TERMS.iter().enumerate() {
        let m = (term.offset - ESTIMATE_OFFSET) as usize;
        let s = &samples[m];
        let (row, zi, var, k) = match term.axis {
            Axis::Along => (&s.row_along, s.z_along, s.var_along, s.k_along),
            Axis::Cross => (&s.row_cross, s.z_cross, s.var_cross, s.k_cross),
        };
        stacked_k[t] = k;
        let mut out = [0.0; STATES];
        for (j, o) in out.iter_mut().enumerate() {
            *o = (0..STATES).map(|l| row[l] * trans[m][(l, j)]).sum();
        }
        stacked.push(out);
        z[t] = zi;
        noise_var[t] = var;
    }
    let last = &trans[BLOCK_SAMPLES];
    let mut transition = [[0.0; STATES]; STATES];
    for (i, row) in transition.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = last[(i, j)];
        }
    }
    let block = Block {
        t_state_s: samples[0].t_start_s,
        t_available_s: samples[BLOCK_SAMPLES - 1].t_end_s,
        stacked,
        stacked_k,
        z,
        noise_var,
        transition,
        mean_speed_mps: samples.iter().map(|s| s.mean_speed_mps).sum::<f64>() / BLOCK_SAMPLES as f64,
        raw_var_cross: samples.iter().map(|s| s.raw_var_cross).sum::<f64>() / BLOCK_SAMPLES as f64,
    };
    finite_or("stacked block", block.stacked.iter().flatten().chain(&block.stacked_k).copied().collect::<Vec<_>>().as_slice())?;
    Ok(block)
}

/// Non-overlapping blocks over a sample series (blocks with a dropout in them are left out).
pub fn blocks_of(samples: &[DriftSample]) -> Vec<Block> {
    samples.chunks_exact(BLOCK_SAMPLES).filter_map(|c| stack_block(c).ok()).collect()
}

/// The degree of εz of a combination a on a stacked S.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EzDegree {
    /// d_c² r_ref / E[z_ref²]: λ = numerator / r*.
    pub numerator: f64,
    /// r* = Σⱼ aⱼ² rⱼ (4.3.7).
    pub r_star: f64,
    /// Σⱼ ((aS − e)ⱼ dⱼ)²: what the unresolved state direction adds under the nominal magnitudes.
    pub bias_var: f64,
    /// (4.3.9): E[x_c²] r_ref / (E[z_ref²] r*).
    pub lambda: f64,
    /// (4.3.9) with r* + bias_var.
    pub lambda_with_bias: f64,
}

/// (4.3.9) for the combination `a` (one weight per row of `s`) estimating state `component`:
/// `λ = d_c² r_ref / (E[z_ref²] r*)`, `r* = Σ aⱼ² noise_varⱼ`, `E[z_ref²] = Σⱼ ref_rowⱼ² dⱼ²`,
/// with the reference measurement (the directly measured component, T49) given by its model
/// row `ref_row` and noise `ref_var`.
pub fn candidate_degree(
    a: &[f64],
    s: &DMatrix<f64>,
    noise_var: &[f64],
    ref_row: &[f64],
    ref_var: f64,
    component: usize,
    nominal: &[f64],
) -> Result<EzDegree, AzimuthDriftError> {
    let (m, n) = s.shape();
    if a.len() != m || noise_var.len() != m || ref_row.len() != n || nominal.len() != n || component >= n {
        return Err(invalid(
            "candidate degree",
            format!(
                "inconsistent sizes: a {}, S {m}×{n}, noise {}, reference row {}, nominal {}, component {component}",
                a.len(),
                noise_var.len(),
                ref_row.len(),
                nominal.len()
            ),
        ));
    }
    finite_or("candidate coefficients", a)?;
    finite_or("stacked S", s.as_slice())?;
    if noise_var.iter().chain(nominal).chain([&ref_var]).any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(invalid("candidate degree", "noise variances and nominal magnitudes must be finite and > 0".into()));
    }
    let r_star: f64 = a.iter().zip(noise_var).map(|(x, r)| x * x * r).sum();
    let bias_var: f64 = (0..n)
        .map(|j| {
            let col: f64 = (0..m).map(|i| a[i] * s[(i, j)]).sum::<f64>() - if j == component { 1.0 } else { 0.0 };
            (col * nominal[j]).powi(2)
        })
        .sum();
    let e_z2: f64 = ref_row.iter().zip(nominal).map(|(h, d)| h * h * d * d).sum();
    if !(e_z2 > 0.0) {
        return Err(invalid("candidate degree", "the reference measurement has no signal under the nominal magnitudes".into()));
    }
    let num = nominal[component].powi(2) * ref_var / e_z2;
    let lam = |den: f64| if den > 0.0 { num / den } else { f64::INFINITY };
    Ok(EzDegree { numerator: num, r_star, bias_var, lambda: lam(r_star), lambda_with_bias: lam(r_star + bias_var) })
}

/// The reference measurement of a block for [`candidate_degree`]: one DISS sample's cross-track
/// row at the block's first sample, `[c, V at ψ]`, and its stated variance.
fn reference_of(b: &Block) -> ([f64; STATES], f64) {
    let mut row = [0.0; STATES];
    row[DVX] = 1.0; // |c| = 1: only the magnitude enters E[z_ref²]
    row[PSI] = b.mean_speed_mps;
    (row, b.raw_var_cross)
}

/// The degree of εz of `a` on block `b`.
pub fn block_degree(a: &[f64; 7], b: &Block, nominal: &[f64; STATES]) -> Result<EzDegree, AzimuthDriftError> {
    let (row, var) = reference_of(b);
    candidate_degree(a, &b.stacked_matrix(), &b.noise_var, &row, var, EZ, nominal)
}

/// The εz combination of one block from its model (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelCoefficients {
    pub a: [f64; 7],
    /// e_εz lies in the row space of S: a is the unique unbiased combination.
    pub in_row_space: bool,
    /// |n̂_εz|: εz share of the unit scaled null direction (0 = exactly determined).
    pub null_ez_share: f64,
    /// The null direction in raw units, largest |component| 1.
    pub null_direction: [f64; STATES],
    /// aS − e_εz (raw): the estimate is εz + this·x + a·v.
    pub bias_row: [f64; STATES],
    /// Singular values of SD, descending.
    pub singular_values: Vec<f64>,
    pub degree: EzDegree,
}

/// Relative size of |n̂_εz| below which εz counts as in the row space.
pub const ROW_SPACE_TOL: f64 = 1e-9;

/// The least-squares εz row of the (pseudo-)inverse of the block's S in the scaled state.
pub fn model_coefficients(b: &Block, nominal: &[f64; STATES]) -> Result<ModelCoefficients, AzimuthDriftError> {
    if nominal.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
        return Err(invalid("nominal magnitudes", format!("must be finite and > 0, got {nominal:?}")));
    }
    let s = b.stacked_matrix();
    finite_or("stacked S", s.as_slice())?;
    let sd = DMatrix::from_fn(7, STATES, |i, j| s[(i, j)] * nominal[j]);
    let svd = svd_right("stacked S·D", &sd).map_err(AnalysisError::from)?;
    let sv: Vec<f64> = svd.sv.iter().take(7).copied().collect();
    let tol = STATES as f64 * f64::EPSILON * sv[0];
    let rank = sv.iter().filter(|v| **v > tol).count();
    if rank < 7 {
        return Err(AzimuthDriftError::RankDeficient {
            rank,
            singular_values: sv,
            detail: "two of the seven samples carry the same information (no ground speed? a constant-zero row?)".into(),
        });
    }
    let null: Vec<f64> = svd.v.column(STATES - 1).iter().copied().collect();
    let p = pinv("stacked S·D", &sd, tol / sv[0]).map_err(AnalysisError::from)?;
    let mut a = [0.0; 7];
    for (j, v) in a.iter_mut().enumerate() {
        *v = nominal[EZ] * p[(EZ, j)];
    }
    let mut bias_row = [0.0; STATES];
    for (j, v) in bias_row.iter_mut().enumerate() {
        *v = (0..7).map(|i| a[i] * s[(i, j)]).sum::<f64>() - if j == EZ { 1.0 } else { 0.0 };
    }
    let raw: Vec<f64> = null.iter().zip(nominal).map(|(v, d)| v * d).collect();
    let big = raw.iter().fold(0.0f64, |m, v| if v.abs() > m.abs() { *v } else { m });
    let mut null_direction = [0.0; STATES];
    for (o, v) in null_direction.iter_mut().zip(&raw) {
        *o = if big != 0.0 { v / big } else { *v };
    }
    let share = null[EZ].abs();
    Ok(ModelCoefficients {
        degree: block_degree(&a, b, nominal)?,
        a,
        in_row_space: share <= ROW_SPACE_TOL,
        null_ez_share: share,
        null_direction,
        bias_row,
        singular_values: sv,
    })
}

// ---------------------------------------------------------------------------------------------
// reference, refinement, candidates

/// Reference εz for the refinement.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Reference {
    /// A calibration value, rad/s.
    Calibration(f64),
    /// A series (t s ascending, εz rad/s), e.g. the long-run filter estimate; interpolated
    /// linearly at each block's state time.
    Series(Vec<(f64, f64)>),
}

impl Reference {
    /// εz at `t_s`.
    pub fn at(&self, t_s: f64) -> Result<f64, AzimuthDriftError> {
        match self {
            Reference::Calibration(v) => {
                finite_or("calibration value", &[*v])?;
                Ok(*v)
            }
            Reference::Series(s) => {
                let (Some(first), Some(last)) = (s.first(), s.last()) else {
                    return Err(AzimuthDriftError::TooShort { what: "reference series".into(), got: 0, need: 1 });
                };
                if !(t_s >= first.0 && t_s <= last.0) {
                    return Err(invalid("reference series", format!("t = {t_s} s is outside [{}, {}] s", first.0, last.0)));
                }
                if s.len() == 1 {
                    finite_or("reference series", &[first.1])?;
                    return Ok(first.1); // t_s == the one stamp (the range check above)
                }
                let i = s.partition_point(|p| p.0 <= t_s).clamp(1, s.len() - 1);
                let (a, b) = (s[i - 1], s[i]);
                finite_or("reference series", &[a.0, a.1, b.0, b.1])?;
                if !(b.0 > a.0) {
                    return Ok(if t_s >= b.0 { b.1 } else { a.1 });
                }
                Ok(a.1 + (b.1 - a.1) * (t_s - a.0) / (b.0 - a.0))
            }
        }
    }
}

/// Least squares with the 7-term structure: `min Σ_b (a·z*_b − ε_b)² + ridge·(a − a₀)ᵀR̄(a − a₀)`,
/// R̄ = diag(mean noise variance of each term): the penalty is the extra reduced noise a change
/// of the coefficients costs, so `ridge` is dimensionless (0 = plain least squares, which needs
/// ≥ 7 blocks).
pub fn refine(blocks: &[Block], reference: &[f64], init: &[f64; 7], ridge: f64) -> Result<[f64; 7], AzimuthDriftError> {
    if blocks.len() != reference.len() {
        return Err(invalid("refinement", format!("{} blocks but {} reference values", blocks.len(), reference.len())));
    }
    if blocks.is_empty() {
        return Err(AzimuthDriftError::TooShort { what: "refinement blocks".into(), got: 0, need: 1 });
    }
    if !(ridge.is_finite() && ridge >= 0.0) {
        return Err(invalid("ridge", format!("must be finite and ≥ 0, got {ridge}")));
    }
    finite_or("reference εz", reference)?;
    finite_or("initial coefficients", init)?;
    let mut ztz = DMatrix::<f64>::zeros(7, 7);
    let mut zte = DVector::<f64>::zeros(7);
    let mut rbar = [0.0; 7];
    for (b, e) in blocks.iter().zip(reference) {
        finite_or("block measurements", &b.z)?;
        let z = DVector::from_column_slice(&b.z);
        ztz += &z * z.transpose();
        zte += &z * *e;
        for (r, v) in rbar.iter_mut().zip(&b.noise_var) {
            *r += v / blocks.len() as f64;
        }
    }
    for j in 0..7 {
        ztz[(j, j)] += ridge * rbar[j];
        zte[j] += ridge * rbar[j] * init[j];
    }
    // equilibrate before solving: the terms' scales differ by orders of magnitude
    let d: Vec<f64> = (0..7).map(|j| if ztz[(j, j)] > 0.0 { 1.0 / ztz[(j, j)].sqrt() } else { 1.0 }).collect();
    let m = DMatrix::from_fn(7, 7, |i, j| ztz[(i, j)] * d[i] * d[j]);
    let rhs = DVector::from_fn(7, |i, _| zte[i] * d[i]);
    let sol = m.clone().cholesky().map(|c| c.solve(&rhs)).filter(|x| x.iter().all(|v| v.is_finite())).ok_or_else(|| {
        invalid(
            "refinement",
            format!("normal equations are singular ({} blocks for 7 coefficients, ridge {ridge}): add blocks or ridge > 0", blocks.len()),
        )
    })?;
    let mut a = [0.0; 7];
    for (j, v) in a.iter_mut().enumerate() {
        *v = sol[j] * d[j];
    }
    Ok(a)
}

/// Where a candidate's coefficients come from.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Coefficients {
    /// From each block's own S (trajectory-dependent).
    Model,
    /// One set for every block (identified).
    Fixed([f64; 7]),
}

impl Coefficients {
    fn for_block(&self, b: &Block, nominal: &[f64; STATES]) -> Result<([f64; 7], EzDegree), AzimuthDriftError> {
        match self {
            Coefficients::Model => {
                let m = model_coefficients(b, nominal)?;
                Ok((m.a, m.degree))
            }
            Coefficients::Fixed(a) => Ok((*a, block_degree(a, b, nominal)?)),
        }
    }
}

/// A candidate coefficient set with its score.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Candidate {
    pub label: String,
    pub period_s: f64,
    pub coefficients: Coefficients,
    /// Blocks scored.
    pub blocks: usize,
    /// √mean r* (4.3.7) and √mean of the model bias variance over the blocks, rad/s.
    pub rms_noise: f64,
    pub rms_bias: f64,
    /// (4.3.9) with the (4.3.7) r*, averaged over the blocks as 1/mean(r*).
    pub lambda: f64,
    /// The same with the model bias counted (model candidates; = lambda for fixed ones).
    pub lambda_with_bias: f64,
    /// With a reference: (4.3.9) with r* = the measured mean squared error against it on the
    /// scored blocks, and that RMS error (rad/s).
    pub lambda_measured: Option<f64>,
    pub rms_error: Option<f64>,
}

impl Candidate {
    /// The score the selection maximises: the measured degree when there is a reference, else
    /// the model degree with the bias counted.
    pub fn degree(&self) -> f64 {
        self.lambda_measured.unwrap_or(self.lambda_with_bias)
    }
}

/// Scores a coefficient source on blocks (optionally against reference values per block).
pub fn score(
    label: &str,
    period_s: f64,
    coefficients: Coefficients,
    blocks: &[Block],
    reference: Option<&[f64]>,
    nominal: &[f64; STATES],
) -> Result<Candidate, AzimuthDriftError> {
    if blocks.is_empty() {
        return Err(AzimuthDriftError::TooShort { what: format!("blocks to score `{label}`"), got: 0, need: 1 });
    }
    if let Some(r) = reference {
        if r.len() != blocks.len() {
            return Err(invalid("score", format!("{} blocks but {} reference values", blocks.len(), r.len())));
        }
    }
    let (mut r_star, mut r_bias, mut num, mut se, mut bias) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, b) in blocks.iter().enumerate() {
        let (a, deg) = coefficients.for_block(b, nominal)?;
        r_star += deg.r_star;
        r_bias += if matches!(coefficients, Coefficients::Model) { deg.r_star + deg.bias_var } else { deg.r_star };
        num += deg.numerator;
        bias += deg.bias_var;
        if let Some(r) = reference {
            let e: f64 = a.iter().zip(&b.z).map(|(x, z)| x * z).sum::<f64>() - r[i];
            se += e * e;
        }
    }
    let n = blocks.len() as f64;
    let (num, r_star, r_bias) = (num / n, r_star / n, r_bias / n);
    let mse = reference.map(|_| se / n);
    Ok(Candidate {
        label: label.to_string(),
        period_s,
        coefficients,
        blocks: blocks.len(),
        rms_noise: r_star.sqrt(),
        rms_bias: (bias / n).sqrt(),
        lambda: num / r_star,
        lambda_with_bias: num / r_bias,
        lambda_measured: mse.map(|m| num / m),
        rms_error: mse.map(f64::sqrt),
    })
}

/// The candidate with the highest degree of εz ([`Candidate::degree`]); `None` when empty.
pub fn select(candidates: &[Candidate]) -> Option<&Candidate> {
    candidates.iter().filter(|c| c.degree().is_finite()).max_by(|a, b| a.degree().total_cmp(&b.degree()))
}

// ---------------------------------------------------------------------------------------------
// the estimate

/// One estimate of the [`DriftFilter`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DriftEstimate {
    pub t_state_s: f64,
    pub t_available_s: f64,
    /// ε̂z of this block alone (a·z*).
    pub block_value: f64,
    /// Its error variance used by the filter: (4.3.7) r* (+ the model bias variance).
    pub block_var: f64,
    /// The scalar filter's ε̂z after this block and its variance.
    pub estimate: f64,
    pub variance: f64,
    pub q: f64,
}

/// The per-block reduced measurement of εz averaged by the scalar Kalman filter.
#[derive(Clone, Debug)]
pub struct DriftFilter {
    coefficients: Coefficients,
    nominal: [f64; STATES],
    /// Error variance added to every block (a fixed candidate's measured excess error).
    extra_var: f64,
    kf: ScalarKalman,
}

impl DriftFilter {
    /// Prior ε̂z = 0 with variance d_εz² (the nominal magnitude, as the pipeline's prior).
    pub fn new(
        coefficients: Coefficients,
        nominal: [f64; STATES],
        process_noise: ProcessNoiseMode,
        extra_var: f64,
    ) -> Result<Self, AzimuthDriftError> {
        if nominal.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
            return Err(invalid("nominal magnitudes", format!("must be finite and > 0, got {nominal:?}")));
        }
        if !(extra_var.is_finite() && extra_var >= 0.0) {
            return Err(invalid("extra block variance", format!("must be finite and ≥ 0, got {extra_var}")));
        }
        let kf = ScalarKalman::new(0.0, nominal[EZ].powi(2), process_noise)?;
        Ok(DriftFilter { coefficients, nominal, extra_var, kf })
    }

    /// One block; nothing changes on an error.
    pub fn update(&mut self, b: &Block) -> Result<DriftEstimate, AzimuthDriftError> {
        let (a, deg) = self.coefficients.for_block(b, &self.nominal)?;
        let value: f64 = a.iter().zip(&b.z).map(|(x, z)| x * z).sum();
        finite_or("block estimate a·z*", &[value])?;
        let var = deg.r_star + if matches!(self.coefficients, Coefficients::Model) { deg.bias_var } else { 0.0 } + self.extra_var;
        // εz's row of Φ over the block: its diagonal is b, the rest is zero in this model (the
        // drift is decoupled), so the known input of (4.6.3) is 0
        let bii = b.transition[EZ][EZ];
        let st = self.kf.update(bii, 0.0, value, var.max(f64::MIN_POSITIVE))?;
        Ok(DriftEstimate {
            t_state_s: b.t_state_s,
            t_available_s: b.t_available_s,
            block_value: value,
            block_var: var,
            estimate: st.estimate,
            variance: st.variance,
            q: st.q,
        })
    }
}

/// Earliest time from which every estimate `(t, ε̂, ε_true)` stays within `tol`·|ε_true| to the
/// end of the series, provided that lasts at least `min_hold_s` (a run that starts just before the
/// end of a flight proves nothing); `None` otherwise. The series must be in time order.
pub fn settling_time(series: &[(f64, f64, f64)], tol: f64, min_hold_s: f64) -> Option<f64> {
    let end = series.last()?.0;
    let mut start = None;
    for &(t, e, truth) in series {
        let ok = (e - truth).abs() <= tol * truth.abs();
        match (ok, start) {
            (true, None) => start = Some(t),
            (false, _) => start = None,
            _ => {}
        }
    }
    start.filter(|t| end - t >= min_hold_s)
}
