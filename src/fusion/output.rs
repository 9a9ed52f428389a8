//! The output predictor (PX4 EKF2's `OutputPredictor` in role): every INS sample is corrected on
//! arrival by the delayed estimate propagated from the fusion horizon to the INS stamp through
//! the error model, so the output's latency is one step, not the horizon.

use super::{conditions, CorrectedNav, Mode};
use crate::aid::W;
use crate::estimate::Gaussian;
use crate::measure::{wrap_pi, InsSample};
use crate::model::platform::{ALPHA, BETA, DLAT, DLON, DVX, DVY, PLATFORM11_STATES as N, PSI};
use crate::model::{transition, Discretisation, ErrorModel, Platform11};
use nalgebra::{SMatrix, SVector};
use std::collections::VecDeque;

/// The flight between the horizon and now: accepted INS samples not yet released, each with
/// the delayed estimate's state as it stood once that sample had been taken.
#[derive(Default)]
pub struct OutputPredictor {
    window: VecDeque<InsSample>,
    states: VecDeque<SVector<f64, N>>,
}

/// What propagating the estimate needs besides the flight.
pub struct Propagation<'a> {
    pub model: &'a Platform11,
    pub q: &'a SMatrix<f64, W, W>,
    pub disc: Discretisation,
    /// Longest propagation, s (beyond it the estimate is taken as it stands).
    pub max_gap_s: f64,
    /// `filter_input` compensation: the known drift on (α, β, ψ), rad/s.
    pub known_drift_rps: Option<[f64; 3]>,
}

impl OutputPredictor {
    /// An accepted INS sample, ahead of the horizon.
    pub fn push(&mut self, ins: InsSample) {
        self.window.push_back(ins);
        self.states.push_back(SVector::zeros());
    }

    /// The delayed estimate's state once the newest sample was taken (its release done).
    pub fn set_newest_state(&mut self, x: &SVector<f64, N>) {
        if let Some(s) = self.states.back_mut() {
            *s = *x;
        }
    }

    /// The newest sample stamped at or before `t_s` (within [`super::STAMP_TOL_S`]) and the
    /// state it was taken with: what a sample of `t_s` meets whenever it arrives, so an input that
    /// comes behind later INS samples sees the flight of its own time (issue 22).
    pub fn at_or_before(&self, t_s: f64) -> Option<(&InsSample, &SVector<f64, N>)> {
        let k = self.window.partition_point(|s| s.t_s <= t_s + super::STAMP_TOL_S);
        let i = k.checked_sub(1)?;
        Some((&self.window[i], &self.states[i]))
    }

    /// Forget what the horizon has passed.
    pub fn release_to(&mut self, released_s: f64) {
        while self.window.front().is_some_and(|s| s.t_s <= released_s) {
            self.window.pop_front();
            self.states.pop_front();
        }
    }

    /// The newest sample of the window.
    pub fn newest(&self) -> Option<&InsSample> {
        self.window.back()
    }

    /// The estimate `e` propagated to this INS stamp (no update); `horizon_ins` is the INS sample
    /// at the horizon. A(t) changes within the horizon — across a 6 g turn reversal the specific
    /// force flips sign inside a second, and an A taken at either end alone mispredicts the
    /// velocity error badly — so the state goes through two segments, horizon → the buffered INS
    /// nearest the middle → this INS, each with the mean A of its ends (mat-vec Taylor series:
    /// cheap), and the covariance through one step with A's Simpson mean.
    pub fn propagated(
        &self,
        e: &Gaussian<N>,
        horizon_ins: Option<&InsSample>,
        ins: &InsSample,
        how: &Propagation,
    ) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        let dt = ins.t_s - e.t_s;
        if !(dt > 0.0 && dt <= how.max_gap_s) {
            return (e.x, e.p);
        }
        let model = how.model;
        let a_of = |s: &InsSample| {
            let c = conditions(s, &e.x, model);
            model.check_conditions(&c).is_ok().then(|| model.system_matrix(&c))
        };
        let Some(a_now) = a_of(ins) else { return (e.x, e.p) };
        let a_h = horizon_ins.and_then(a_of).unwrap_or(a_now);
        let t_mid = e.t_s + 0.5 * dt;
        let k = self.window.partition_point(|s| s.t_s < t_mid);
        let mid = [k.checked_sub(1), Some(k)]
            .into_iter()
            .flatten()
            .filter_map(|i| self.window.get(i))
            .filter(|s| s.t_s > e.t_s && s.t_s < ins.t_s)
            .min_by(|a, b| (a.t_s - t_mid).abs().total_cmp(&(b.t_s - t_mid).abs()));
        let (tm, a_mid) = match mid.and_then(|s| a_of(s).map(|a| (s.t_s, a))) {
            Some(m) => m,
            None => (t_mid, (a_h + a_now) * 0.5),
        };
        let mut x = taylor4(&((a_mid + a_now) * 0.5), ins.t_s - tm, taylor4(&((a_h + a_mid) * 0.5), tm - e.t_s, e.x));
        if let Some(u) = how.known_drift_rps {
            x += super::compensation::known_input(&a_now, u, dt);
        }
        let a_cov = (a_h + a_mid * 4.0 + a_now) / 6.0;
        let phi = transition(&a_cov, dt, how.disc);
        let g = model.noise_input(dt, how.disc);
        let p = phi * e.p * phi.transpose() + g * how.q * g.transpose();
        if x.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite()) {
            (x, p)
        } else {
            (e.x, e.p)
        }
    }
}

/// `e^(A h) x` by Taylor-4 in mat-vec form.
fn taylor4(a: &SMatrix<f64, N, N>, h: f64, x: SVector<f64, N>) -> SVector<f64, N> {
    let mut term = x;
    let mut sum = x;
    for n in 1..=4 {
        term = a * term * (h / n as f64);
        sum += term;
    }
    sum
}

/// The INS minus the errors `x` with the σ of `p`, at the INS stamp.
pub fn corrected_nav(ins: &InsSample, x: &SVector<f64, N>, p: &SMatrix<f64, N, N>, mode: Mode, earth_radius_m: f64) -> CorrectedNav {
    let (cy, sy) = (ins.yaw_rad.cos(), ins.yaw_rad.sin());
    let sd = |i: usize| p[(i, i)].max(0.0).sqrt();
    let r = earth_radius_m;
    let c = remove_errors(ins, x);
    // J: the pose's error on each output axis from the states (east, north, then the tilts
    // resolved on the body axes by heading, as in `remove_errors`, and the azimuth); cov = J P Jᵀ
    let mut j = SMatrix::<f64, 5, N>::zeros();
    j[(0, DLON)] = r * ins.lat_rad.cos();
    j[(1, DLAT)] = r;
    (j[(2, ALPHA)], j[(2, BETA)]) = (cy, sy);
    (j[(3, ALPHA)], j[(3, BETA)]) = (-sy, cy);
    j[(4, PSI)] = 1.0;
    let pc = j * p * j.transpose();
    let pose_covariance = std::array::from_fn(|a| std::array::from_fn(|b| 0.5 * (pc[(a, b)] + pc[(b, a)])));
    let vxy = 0.5 * (p[(DVX, DVY)] + p[(DVY, DVX)]);
    let vel_covariance_m2ps2 = [[p[(DVX, DVX)], vxy], [vxy, p[(DVY, DVY)]]];
    CorrectedNav {
        t_s: ins.t_s,
        mode,
        lat_rad: c.lat_rad,
        lon_rad: c.lon_rad,
        alt_m: c.alt_m,
        vel_enu_mps: c.vel_enu_mps,
        roll_rad: c.roll_rad,
        pitch_rad: c.pitch_rad,
        yaw_rad: c.yaw_rad,
        vel_std_mps: [sd(DVX), sd(DVY)],
        pos_std_m: [sd(DLON) * r * ins.lat_rad.cos(), sd(DLAT) * r],
        // roll/pitch errors are the tilts rotated into the body axes (heading only)
        att_std_rad: [
            (p[(ALPHA, ALPHA)] * cy * cy + 2.0 * p[(ALPHA, BETA)] * cy * sy + p[(BETA, BETA)] * sy * sy).max(0.0).sqrt(),
            (p[(ALPHA, ALPHA)] * sy * sy - 2.0 * p[(ALPHA, BETA)] * cy * sy + p[(BETA, BETA)] * cy * cy).max(0.0).sqrt(),
            sd(PSI),
        ],
        pose_covariance,
        vel_covariance_m2ps2,
    }
}

/// The INS with the errors `x` (`platform11` order) taken out: position, velocity, and the
/// platform angles resolved on the body axes (heading only).
pub fn remove_errors(ins: &InsSample, x: &SVector<f64, N>) -> InsSample {
    let (cy, sy) = (ins.yaw_rad.cos(), ins.yaw_rad.sin());
    InsSample {
        lat_rad: ins.lat_rad - x[DLAT],
        lon_rad: wrap_pi(ins.lon_rad - x[DLON]),
        vel_enu_mps: [ins.vel_enu_mps[0] - x[DVX], ins.vel_enu_mps[1] - x[DVY], ins.vel_enu_mps[2]],
        roll_rad: ins.roll_rad - (x[ALPHA] * cy + x[BETA] * sy),
        pitch_rad: ins.pitch_rad - (-x[ALPHA] * sy + x[BETA] * cy),
        yaw_rad: ins.yaw_rad - x[PSI],
        ..*ins
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::PlatformParams;

    /// Eastbound near the date line.
    fn ins(t_s: f64) -> InsSample {
        InsSample { lon_rad: 3.1, vel_enu_mps: [200.0, 0.0, 0.0], yaw_rad: 0.3, ..crate::measure::test_ins(t_s) }
    }

    fn estimate(t_s: f64) -> Gaussian<N> {
        let mut x = SVector::zeros();
        x[DVX] = 0.5;
        x[ALPHA] = 1e-4;
        Gaussian { t_s, x, p: SMatrix::identity() * 1e-6 }
    }

    fn how<'a>(model: &'a Platform11, q: &'a SMatrix<f64, W, W>) -> Propagation<'a> {
        Propagation { model, q, disc: Discretisation::Taylor4, max_gap_s: 300.0, known_drift_rps: None }
    }

    #[test]
    fn the_estimate_at_the_ins_stamp_is_returned_as_it_stands() {
        let m = Platform11::new(PlatformParams::default()).unwrap();
        let q = SMatrix::identity() * 1e-12;
        let e = estimate(10.0);
        assert_eq!(OutputPredictor::default().propagated(&e, None, &ins(10.0), &how(&m, &q)), (e.x, e.p));
        assert_eq!(OutputPredictor::default().propagated(&e, None, &ins(9.0), &how(&m, &q)), (e.x, e.p), "behind the horizon");
    }

    #[test]
    fn propagation_grows_the_covariance_and_moves_the_velocity_error_by_the_tilt() {
        let m = Platform11::new(PlatformParams::default()).unwrap();
        let q = SMatrix::identity() * 1e-12;
        let mut o = OutputPredictor::default();
        for k in 1..20 {
            o.push(ins(10.0 + 0.05 * k as f64));
        }
        let e = estimate(10.0);
        let (x, p) = o.propagated(&e, Some(&ins(10.0)), &ins(11.0), &how(&m, &q));
        assert!(p[(DVX, DVX)] > e.p[(DVX, DVX)] && p[(DVY, DVY)] > e.p[(DVY, DVY)], "{p}");
        // δV̇y ≈ g α over 1 s
        assert!((x[DVY] - 9.8e-4).abs() < 1e-4, "{}", x[DVY]);
        o.release_to(10.5);
        assert!(o.newest().is_some_and(|s| s.t_s > 10.9));
    }

    #[test]
    fn the_correction_takes_the_errors_out_and_wraps_longitude_at_the_date_line() {
        let mut x = SVector::<f64, N>::zeros();
        x[DVX] = 0.5;
        x[DLON] = -0.1;
        x[PSI] = 1e-3;
        let c = corrected_nav(&ins(1.0), &x, &SMatrix::identity(), Mode::Gnss, 6.371e6);
        assert_eq!(c.vel_enu_mps[0], 199.5);
        assert!((c.lon_rad - wrap_pi(3.2)).abs() < 1e-12 && c.lon_rad < 0.0);
        assert!((c.yaw_rad - 0.299).abs() < 1e-12);
        assert_eq!(c.vel_std_mps, [1.0, 1.0]);
    }

    /// issue 23, item 3: the pose covariance /nav/odometry and /nav/fix carry is the filter's P
    /// on the output axes, cross terms included, its diagonal the published σ².
    #[test]
    fn the_pose_covariance_is_p_mapped_to_east_north_and_the_body_angles() {
        let mut p = SMatrix::<f64, N, N>::identity() * 1e-12;
        (p[(DLAT, DLAT)], p[(DLON, DLON)], p[(DLAT, DLON)], p[(DLON, DLAT)]) = (4e-12, 9e-12, 3e-12, 3e-12);
        (p[(ALPHA, ALPHA)], p[(BETA, BETA)], p[(PSI, PSI)]) = (1e-8, 4e-8, 1e-6);
        (p[(DVX, DVY)], p[(DVY, DVX)]) = (2e-13, 2e-13);
        let (r, i) = (6.371e6, ins(1.0));
        let c = corrected_nav(&i, &SVector::zeros(), &p, Mode::Gnss, r);
        let pc = &c.pose_covariance;
        let e_m = r * i.lat_rad.cos();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-30);
        assert!(close(pc[0][0], 9e-12 * e_m * e_m) && close(pc[1][1], 4e-12 * r * r), "{pc:?}");
        assert!(close(pc[0][1], 3e-12 * e_m * r) && pc[0][1] == pc[1][0], "the east-north cross term");
        let (cy, sy) = (i.yaw_rad.cos(), i.yaw_rad.sin());
        assert!(close(pc[2][2], 1e-8 * cy * cy + 4e-8 * sy * sy) && close(pc[3][3], 1e-8 * sy * sy + 4e-8 * cy * cy));
        assert!(close(pc[2][3], (4e-8 - 1e-8) * cy * sy), "roll-pitch cross term from the tilts");
        assert!(close(pc[4][4], 1e-6) && pc[0][4] == 0.0);
        for (k, s) in [c.pos_std_m[0], c.pos_std_m[1], c.att_std_rad[0], c.att_std_rad[1], c.att_std_rad[2]].into_iter().enumerate() {
            assert!(close(pc[k][k].sqrt(), s), "axis {k}: {} vs {s}", pc[k][k].sqrt());
        }
        assert_eq!(c.vel_covariance_m2ps2, [[1e-12, 2e-13], [2e-13, 1e-12]]);
    }
}
