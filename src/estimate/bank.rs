//! Noise-agnostic estimation: a moving-bank multiple-model adaptive filter (Magill 1965; the
//! moving bank of Maybeck & Hentz 1987) over the unknown noise intensities.
//!
//! Why this design (measured against the alternatives, see docs/estimation.md): the seed's
//! (3.1.30)+(3.1.31) latches, and covariance matching from lag-0 innovations cannot separate a slow
//! drift noise from the measurement noise when, as in the INS channel, the drift reaches the
//! measurement only through the Schuler loop. The innovation likelihood can: each bank member is an
//! ordinary Kalman filter (the same Joseph update) with one hypothesis of the intensities — one
//! per noise group of the model (e.g. accelerometers, drifts) plus, when R is unknown, a scalar
//! `r` with `R = r·I`. Members sit on a log grid of `points` values per axis spaced by `ratio`;
//! their weights are the normalised innovation likelihoods (optionally with forgetting); the output
//! is the mixture mean and covariance. When the posterior mean of an axis leaves the centre cell,
//! the grid moves one cell that way, new edge members starting from their neighbours. So the bank
//! needs no prior Q or R: its starting centre comes from P₀ (a member per group injects
//! `injection_fraction·P₀` per step into the state that group drives; `r` starts at `HP₀Hᵀ`) and
//! is corrected by the data.

use super::kalman::{innovation_stats, joseph_update_masked_hp, symmetrise};
use super::{Estimate, EstimateError, Gaussian, Measurement, NoiseKnowledge, StepReport, WindowSource};
use crate::model::{group_count, Discretisation, ErrorModel, FlightConditions};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Bank settings (`kind: bank`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BankConfig {
    /// Grid points per axis (odd, 3..=9). Default 5.
    #[serde(default = "d_points")]
    pub points: usize,
    /// Ratio between neighbouring grid values (> 1). Default 1.5 (chosen by measurement:
    /// docs/estimation.md).
    #[serde(default = "d_ratio")]
    pub ratio: f64,
    /// Learn R (noise-agnostic) or take the measurement's R. Default true.
    #[serde(default = "d_true")]
    pub learn_r: bool,
    /// Posterior-mean offset (grid cells) that moves the grid. Default 0.5.
    #[serde(default = "d_recentre")]
    pub recentre_cells: f64,
    /// Fraction of P₀ a starting member injects per step into the state each group drives. Default 0.02.
    #[serde(default = "d_inject")]
    pub injection_fraction: f64,
}

fn d_points() -> usize {
    5
}
fn d_ratio() -> f64 {
    1.5
}
fn d_true() -> bool {
    true
}
fn d_recentre() -> f64 {
    0.5
}
fn d_inject() -> f64 {
    0.02
}

impl Default for BankConfig {
    fn default() -> Self {
        BankConfig { points: d_points(), ratio: d_ratio(), learn_r: true, recentre_cells: d_recentre(), injection_fraction: d_inject() }
    }
}

impl BankConfig {
    pub fn validate(&self) -> Result<(), &'static str> {
        if self.points < 3 || self.points > 9 || self.points % 2 == 0 {
            return Err("points must be odd, 3..=9");
        }
        if !(self.ratio.is_finite() && self.ratio > 1.0) {
            return Err("ratio must be finite and > 1");
        }
        if !(self.recentre_cells.is_finite() && self.recentre_cells > 0.0 && self.recentre_cells < 1.0) {
            return Err("recentre_cells must be in (0, 1)");
        }
        if !(self.injection_fraction.is_finite() && self.injection_fraction > 0.0) {
            return Err("injection_fraction must be finite and > 0");
        }
        Ok(())
    }
}

#[derive(Clone, Debug, PartialEq)]
struct Member<const N: usize> {
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
    loglik: f64,
}

/// The bank. Axes: one per noise group, then `r` if learned.
#[derive(Clone, Debug)]
pub struct MovingBank<Mdl, const N: usize, const W: usize, const M: usize> {
    name: String,
    model: Mdl,
    disc: Discretisation,
    cfg: BankConfig,
    window: Option<WindowSource>,
    groups: [usize; W],
    n_groups: usize,
    axes: usize,
    /// log of the centre value per axis.
    centre: Vec<f64>,
    members: Vec<Member<N>>,
    scratch: Vec<Member<N>>,
    weights: Vec<f64>,
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
    t_s: f64,
    moves: u64,
    frozen: Option<[bool; N]>,
    /// NIS above which a measurement is gated (judged on the most probable member's prior).
    gate_nis: Option<f64>,
}

impl<Mdl: ErrorModel<N, W>, const N: usize, const W: usize, const M: usize> MovingBank<Mdl, N, W, M> {
    /// `h_hint`: the measurement matrix, used only to seed `r` at `HP₀Hᵀ`. `window`: optional
    /// likelihood memory in steps (forgetting factor 1 − 1/N); None = infinite memory.
    #[allow(clippy::too_many_arguments)] // each argument is a distinct, required piece of the set-up
    pub fn new(
        name: impl Into<String>,
        model: Mdl,
        disc: Discretisation,
        cfg: BankConfig,
        window: Option<WindowSource>,
        prior: Gaussian<N>,
        h_hint: &SMatrix<f64, M, N>,
        dt_hint_s: f64,
    ) -> Result<Self, EstimateError> {
        prior.validate()?;
        cfg.validate()
            .map_err(|why| EstimateError::Window(super::window::WindowError::BadSetting { key: "bank", value: f64::NAN, why }))?;
        if !(dt_hint_s.is_finite() && dt_hint_s > 0.0) {
            return Err(EstimateError::TimeNotIncreasing { prev_s: 0.0, got_s: dt_hint_s });
        }
        let groups = model.noise_groups();
        let n_groups = group_count(&groups);
        let axes = n_groups + usize::from(cfg.learn_r);
        let g = model.noise_input(dt_hint_s, disc);
        let mut centre = Vec::with_capacity(axes);
        for grp in 0..n_groups {
            // per channel: q such that G_ij²·q = fraction·P0_ii for the state it drives most
            let mut acc = 0.0;
            let mut cnt = 0.0;
            for j in (0..W).filter(|&j| groups[j] == grp) {
                let (i, gij) = (0..N).map(|i| (i, g[(i, j)].abs())).fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
                if gij > 0.0 && prior.p[(i, i)] > 0.0 {
                    acc += (cfg.injection_fraction * prior.p[(i, i)] / (gij * gij)).ln();
                    cnt += 1.0;
                }
            }
            centre.push(if cnt > 0.0 { acc / cnt } else { 0.0 });
        }
        if cfg.learn_r {
            let hph = h_hint * prior.p * h_hint.transpose();
            let r0 = hph.trace() / M as f64;
            centre.push(if r0 > 0.0 { r0.ln() } else { 0.0 });
        }
        let count = cfg.points.pow(axes as u32);
        let member = Member { x: prior.x, p: prior.p, loglik: 0.0 };
        Ok(MovingBank {
            name: name.into(),
            model,
            disc,
            cfg,
            window,
            groups,
            n_groups,
            axes,
            centre,
            members: vec![member.clone(); count],
            scratch: vec![member; count],
            weights: vec![1.0 / count as f64; count],
            x: prior.x,
            p: prior.p,
            t_s: prior.t_s,
            moves: 0,
            frozen: None,
            gate_nis: None,
        })
    }

    /// A bank that takes over from a running estimator (an estimator switch, issue 23): its grid
    /// centred on the noise that estimator ran with — the configured process noise `q` per noise
    /// group, and `r` (the variance the source's innovations showed, > 0) for a learnt R — instead
    /// of the fresh start's fractions of P₀. Sized from an already converged covariance the grid
    /// would take the noise for a small fraction of itself and gate honest samples; sized from
    /// P₀ it starts as far off as at a cold start. The data still move it from there.
    pub fn handed_over(mut self, q: &SMatrix<f64, W, W>, r: f64) -> Self {
        for grp in 0..self.n_groups {
            let logs: Vec<f64> = (0..W).filter(|&j| self.groups[j] == grp && q[(j, j)] > 0.0).map(|j| q[(j, j)].ln()).collect();
            if !logs.is_empty() {
                self.centre[grp] = logs.iter().sum::<f64>() / logs.len() as f64;
            }
        }
        if self.cfg.learn_r && r.is_finite() && r > 0.0 {
            self.centre[self.n_groups] = r.ln();
        }
        self
    }

    /// Chi-square gate on the NIS of the most probable member's prior (`None`: no gate).
    pub fn with_gate(mut self, threshold: Option<f64>) -> Self {
        self.gate_nis = threshold;
        self
    }

    fn offset(&self, index: usize, axis: usize) -> i64 {
        let p = self.cfg.points;
        ((index / p.pow(axis as u32)) % p) as i64 - (p as i64 - 1) / 2
    }

    fn log_value(&self, index: usize, axis: usize) -> f64 {
        self.centre[axis] + self.offset(index, axis) as f64 * self.cfg.ratio.ln()
    }

    /// Posterior mean of each axis' intensity: `(axis name, value)`; names are the model's noise
    /// groups (`group0`, …, named by their first channel) and `r`.
    pub fn estimated_intensities(&self) -> Vec<(String, f64)> {
        let names = self.model.noise_names();
        let mut out = Vec::new();
        for a in 0..self.axes {
            let mean_log: f64 = (0..self.members.len()).map(|i| self.weights[i] * self.log_value(i, a)).sum();
            let name =
                if a < self.n_groups { names[(0..W).find(|&j| self.groups[j] == a).unwrap_or(0)].to_string() } else { "r".to_string() };
            out.push((name, mean_log.exp()));
        }
        out
    }

    /// Grid moves so far.
    pub fn moves(&self) -> u64 {
        self.moves
    }

    fn recentre(&mut self) {
        let p = self.cfg.points as i64;
        let half = (p - 1) / 2;
        for a in 0..self.axes {
            let mean: f64 = (0..self.members.len()).map(|i| self.weights[i] * self.offset(i, a) as f64).sum();
            let shift: i64 = if mean > self.cfg.recentre_cells {
                1
            } else if mean < -self.cfg.recentre_cells {
                -1
            } else {
                0
            };
            if shift == 0 {
                continue;
            }
            let stride = self.cfg.points.pow(a as u32);
            for i in 0..self.members.len() {
                let off = self.offset(i, a);
                let src_off = (off + shift).clamp(-half, half);
                let src = (i as i64 + (src_off - off) * stride as i64) as usize;
                self.scratch[i] = self.members[src].clone();
            }
            std::mem::swap(&mut self.members, &mut self.scratch);
            self.centre[a] += shift as f64 * self.cfg.ratio.ln();
            self.moves += 1;
            self.reweight();
        }
    }

    fn reweight(&mut self) {
        let max = self.members.iter().map(|m| m.loglik).fold(f64::NEG_INFINITY, f64::max);
        let mut sum = 0.0;
        for (w, m) in self.weights.iter_mut().zip(&self.members) {
            *w = (m.loglik - max).exp();
            sum += *w;
        }
        for w in &mut self.weights {
            *w /= sum;
        }
        // keep log-likelihoods bounded
        for m in &mut self.members {
            m.loglik -= max;
        }
    }

    fn mix(&mut self) {
        let mut x = SVector::<f64, N>::zeros();
        for (w, m) in self.weights.iter().zip(&self.members) {
            x += m.x * *w;
        }
        let mut p = SMatrix::<f64, N, N>::zeros();
        for (w, m) in self.weights.iter().zip(&self.members) {
            let d = m.x - x;
            p += (m.p + d * d.transpose()) * *w;
        }
        symmetrise(&mut p);
        self.x = x;
        self.p = p;
    }

    /// Per noise group g, Σ G_j G_jᵀ over the channels j of that group.
    fn group_ggt(&self, g: &SMatrix<f64, N, W>) -> Vec<SMatrix<f64, N, N>> {
        let mut ggt = vec![SMatrix::<f64, N, N>::zeros(); self.n_groups];
        for j in 0..W {
            let col = g.column(j);
            ggt[self.groups[j]] += col * col.transpose();
        }
        ggt
    }

    /// Adds member `i`'s process noise to `p`: each group's G_gG_gᵀ × the member's intensity.
    fn add_member_noise(&self, p: &mut SMatrix<f64, N, N>, i: usize, ggt: &[SMatrix<f64, N, N>]) {
        for (grp, gg) in ggt.iter().enumerate() {
            *p += gg * self.log_value(i, grp).exp();
        }
    }

    /// Member `i`'s R = r·I when R is learned (None: the measurement's R).
    fn member_r(&self, i: usize) -> Option<SMatrix<f64, M, M>> {
        self.cfg.learn_r.then(|| SMatrix::<f64, M, M>::identity() * self.log_value(i, self.n_groups).exp())
    }

    /// The chi-square gate on the most probable member's prior: `(innovation, S, NIS)` when the
    /// measurement is refused.
    #[allow(clippy::type_complexity)]
    fn gate(
        &self,
        threshold: f64,
        phi: &SMatrix<f64, N, N>,
        ggt: &[SMatrix<f64, N, N>],
        m: &Measurement<N, M>,
    ) -> Result<Option<(SVector<f64, M>, SMatrix<f64, M, M>, f64)>, EstimateError> {
        let i = (0..self.weights.len()).fold(0, |b, i| if self.weights[i] > self.weights[b] { i } else { b });
        let x_bar = phi * self.x;
        let mut p_bar = phi * self.p * phi.transpose();
        self.add_member_noise(&mut p_bar, i, ggt);
        let r = self.member_r(i).unwrap_or(m.r);
        let innovation = m.z - m.h * x_bar;
        let st = innovation_stats(&p_bar, &m.h, &r, &innovation)?;
        Ok((st.nis > threshold).then_some((innovation, st.s, st.nis)))
    }

    /// Every member's predict (and update, with `meas`) into `scratch`; returns the member of the
    /// highest log-likelihood.
    fn propagate_members(
        &mut self,
        phi: &SMatrix<f64, N, N>,
        ggt: &[SMatrix<f64, N, N>],
        meas: Option<&Measurement<N, M>>,
        forget: f64,
    ) -> Result<usize, EstimateError> {
        let mut best = (f64::NEG_INFINITY, 0usize);
        for i in 0..self.members.len() {
            let m = &self.members[i];
            let x_bar = phi * m.x;
            let mut p_prior = phi * m.p * phi.transpose();
            self.add_member_noise(&mut p_prior, i, ggt);
            symmetrise(&mut p_prior);
            let r_member = self.member_r(i);
            let out = &mut self.scratch[i];
            match meas {
                None => {
                    super::kalman::ensure_psd(&mut p_prior)?;
                    out.x = x_bar;
                    out.p = p_prior;
                    out.loglik = m.loglik;
                }
                Some(meas) => {
                    let r = r_member.unwrap_or(meas.r);
                    let innovation = meas.z - meas.h * x_bar;
                    let post = joseph_update_masked_hp(&x_bar, &p_prior, meas.h * p_prior, &innovation, &meas.h, &r, self.frozen.as_ref())?;
                    let log_det = post.log_det_s;
                    out.x = post.x;
                    out.p = post.p;
                    out.loglik = forget * m.loglik - 0.5 * (log_det + post.nis);
                }
            }
            if out.loglik > best.0 {
                best = (out.loglik, i);
            }
        }
        Ok(best.1)
    }

    /// The step's report without its innovation statistics.
    fn report(&self, t_s: f64, dt: f64, offered: bool, accepted: bool, gated: bool, window: Option<usize>) -> StepReport<M> {
        StepReport {
            t_s,
            dt_s: dt,
            measured: offered,
            accepted,
            gated,
            innovation: SVector::zeros(),
            innovation_cov: SMatrix::zeros(),
            nis: f64::NAN,
            q_hat: None,
            window,
            overload: self.window.as_ref().and_then(|w| w.load_factor()),
            branch: None,
            latched: false,
            covariance_repaired: false,
        }
    }

    /// The innovation statistics of the mixture prior, with the noise of member `best`.
    fn mixture_innovation(
        &self,
        report: &mut StepReport<M>,
        phi: &SMatrix<f64, N, N>,
        ggt: &[SMatrix<f64, N, N>],
        best: usize,
        meas: &Measurement<N, M>,
    ) {
        let x_bar = phi * self.x;
        let mut p_bar = phi * self.p * phi.transpose();
        self.add_member_noise(&mut p_bar, best, ggt);
        let r = self.member_r(best).unwrap_or(meas.r);
        report.innovation = meas.z - meas.h * x_bar;
        if let Ok(st) = innovation_stats(&p_bar, &meas.h, &r, &report.innovation) {
            report.innovation_cov = st.s;
            report.nis = st.nis;
        }
    }

    /// The members in `scratch` become the bank: reweighted, recentred after a measurement, mixed.
    fn commit(&mut self, t_s: f64, measured: bool) -> Result<(), EstimateError> {
        // the commit is transactional: members that took a wild innovation can spread so far
        // apart that the mixture covariance is numerically meaningless (found by the property
        // suite: z = 1e100 with a learned R gave |P| ≈ 1e163 with a correlation eigenvalue of −∞);
        // such a step is refused and the bank left exactly as it was
        let saved = (self.members.clone(), self.weights.clone(), self.centre.clone(), self.moves, self.x, self.p, self.t_s);
        std::mem::swap(&mut self.members, &mut self.scratch);
        self.t_s = t_s;
        self.reweight();
        if measured {
            self.recentre();
        }
        self.mix();
        if !mixture_sane(&self.x, &self.p) {
            (self.members, self.weights, self.centre, self.moves, self.x, self.p, self.t_s) = saved;
            return Err(EstimateError::Diverged { what: "the bank's mixture estimate (beyond any physical INS error)" });
        }
        Ok(())
    }
}

/// A mixture estimate worth keeping: finite, |x| ≤ 1e25 and variances ≤ 1e50 in SI (no INS error
/// is anywhere near), positive semi-definite, and a correlation matrix whose eigenvalues are not
/// below the repair tolerance.
fn mixture_sane<const N: usize>(x: &SVector<f64, N>, p: &SMatrix<f64, N, N>) -> bool {
    if !(x.iter().all(|v| v.is_finite() && v.abs() <= 1e25) && p.iter().all(|v| v.is_finite())) {
        return false;
    }
    if (0..N).any(|i| !(p[(i, i)] >= 0.0 && p[(i, i)] <= 1e50)) || !super::kalman::is_psd(p) {
        return false;
    }
    let s: Vec<f64> = (0..N).map(|i| p[(i, i)].sqrt()).collect();
    let c = nalgebra::DMatrix::from_fn(N, N, |i, j| {
        if i == j {
            1.0
        } else if s[i] > 0.0 && s[j] > 0.0 {
            p[(i, j)] / (s[i] * s[j])
        } else {
            0.0
        }
    });
    c.symmetric_eigen().eigenvalues.iter().all(|l| l.is_finite() && *l >= -super::kalman::PSD_REPAIR_TOLERANCE)
}

impl<Mdl: ErrorModel<N, W>, const N: usize, const W: usize, const M: usize> Estimate<N, M> for MovingBank<Mdl, N, W, M> {
    fn name(&self) -> &str {
        &self.name
    }
    fn knowledge(&self) -> NoiseKnowledge {
        NoiseKnowledge { knows_q: false, knows_r: !self.cfg.learn_r }
    }
    fn params(&self) -> serde_json::Value {
        serde_json::json!({
            "model": self.model.name(),
            "discretisation": self.disc,
            "bank": self.cfg,
            "members": self.members.len(),
            "memory": self.window.as_ref().map(|w| w.describe()),
            "estimated": self.estimated_intensities().into_iter().collect::<std::collections::BTreeMap<_, _>>(),
            "grid_moves": self.moves,
        })
    }
    fn step(&mut self, t_s: f64, cond: &FlightConditions, meas: Option<&Measurement<N, M>>) -> Result<StepReport<M>, EstimateError> {
        if let Some(m) = meas {
            m.validate()?;
        }
        let (dt, phi, g) = super::discretise_step(&self.model, self.disc, self.t_s, t_s, super::DEFAULT_MAX_STEP_S, cond)?;
        let ggt = self.group_ggt(&g);
        let window = self.window.as_ref().map(|w| w.window_at(t_s).max(1));
        let forget = window.map_or(1.0, |n| 1.0 - 1.0 / n as f64);
        // the gate judges the measurement before any member sees it: a gated one is a prediction
        let gated = match (self.gate_nis, meas) {
            (Some(threshold), Some(m)) => self.gate(threshold, &phi, &ggt, m)?,
            _ => None,
        };
        let offered = meas.is_some();
        let meas = if gated.is_some() { None } else { meas };
        let best = self.propagate_members(&phi, &ggt, meas, forget)?;
        let mut report = self.report(t_s, dt, offered, meas.is_some(), gated.is_some(), window);
        if let Some(meas) = meas {
            self.mixture_innovation(&mut report, &phi, &ggt, best, meas);
        }
        if let Some((innovation, s, nis)) = gated {
            report.innovation = innovation;
            report.innovation_cov = s;
            report.nis = nis;
        }
        self.commit(t_s, meas.is_some())?;
        Ok(report)
    }
    fn overload(&self) -> Option<super::OverloadFeed> {
        self.window.as_ref().and_then(|w| w.overload())
    }
    fn set_frozen(&mut self, frozen: Option<[bool; N]>) {
        self.frozen = frozen.filter(|f| f.iter().any(|&x| x));
    }
    fn set_gate(&mut self, threshold: Option<f64>) {
        self.gate_nis = threshold;
    }
    fn set_estimate(&mut self, prior: &Gaussian<N>) -> Result<(), EstimateError> {
        if prior.t_s == self.t_s && prior.x == self.x && prior.p == self.p {
            return Ok(()); // its own output handed back: keep the members as they are
        }
        prior.validate()?;
        // every member restarts from the shared estimate (a GPB1-style collapse); the grid and
        // its weights — what the bank has learned about the noise — are kept
        for m in self.members.iter_mut() {
            m.x = prior.x;
            m.p = prior.p;
        }
        self.x = prior.x;
        self.p = prior.p;
        self.t_s = prior.t_s;
        Ok(())
    }
    fn state(&self) -> &SVector<f64, N> {
        &self.x
    }
    fn covariance(&self) -> &SMatrix<f64, N, N> {
        &self.p
    }
    fn time_s(&self) -> f64 {
        self.t_s
    }
}
