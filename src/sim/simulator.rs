//! The simulator loop: trajectory → true INS errors → INS output, gyro precession angles and
//! external sensors, one truth tick at a time, records handed to a sink (the log writer, a test,
//! the ROS node) in arrival order. Deterministic for a seed; memory does not grow with duration.

use super::gyro::{PlatformMotion, PrecessionGyros};
use super::ins_errors::truth_idx::{ALPHA, BETA, DLAT, DLON, DVX, DVY, PSI};
use super::ins_errors::{InsErrorError, InsErrors, KinematicSample};
use super::log::{InsErrorLog, InsSample, PrecessionSample, Record};
use super::scenario::Scenario;
use super::sensors::{SensorError, SensorSample, Sensors};
use super::trajectory::{Trajectory, TrajectoryError, TruthSample};
use super::vibration::{PlatformVibration, VibrationError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum SimError {
    #[error("trajectory: {0}")]
    Trajectory(#[from] TrajectoryError),
    #[error("INS errors: {0}")]
    Ins(#[from] InsErrorError),
    #[error("sensors: {0}")]
    Sensors(#[from] SensorError),
    #[error("vibration: {0}")]
    Vibration(#[from] VibrationError),
    #[error("sink: {0}")]
    Sink(String),
}

/// A scenario being played.
pub struct Simulator {
    traj: Trajectory,
    errors: InsErrors,
    gyros: PrecessionGyros,
    gyro_substeps: usize,
    sensors: Sensors,
    vibration: Option<PlatformVibration>,
    rng: ChaCha8Rng,
    dt: f64,
    ticks: u64,
    tick: u64,
    last_truth: TruthSample,
    /// ∫ of the nonlinear gyroscopic drift so far, rad: the part of the platform's motion the
    /// gyros' own nonlinear moments balance, so their precession angles do not show it (§3.2:
    /// the first approximation misses it, the second's integral recovers it).
    nonlinear_angle_rad: [f64; 3],
}

fn kinematics(a: &TruthSample, b: &TruthSample) -> KinematicSample {
    let m = |x: f64, y: f64| 0.5 * (x + y);
    KinematicSample {
        lat_rad: m(a.lat_rad, b.lat_rad),
        vel_east_mps: m(a.vel_enu_mps[0], b.vel_enu_mps[0]),
        vel_north_mps: m(a.vel_enu_mps[1], b.vel_enu_mps[1]),
        accel_east_mps2: m(a.accel_enu_mps2[0], b.accel_enu_mps2[0]),
        accel_north_mps2: m(a.accel_enu_mps2[1], b.accel_enu_mps2[1]),
        accel_up_mps2: m(a.accel_enu_mps2[2], b.accel_enu_mps2[2]),
    }
}

impl Simulator {
    /// `seed` overrides the scenario's; `duration_s` and `rate_hz` likewise.
    pub fn new(sc: &Scenario, seed: u64, duration_s: f64, rate_hz: f64) -> Result<Self, SimError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let traj = Trajectory::new(&sc.start, sc.segments.clone())?;
        let errors = InsErrors::new(sc.ins_errors.clone(), 0.0, &mut rng)?;
        let dt = 1.0 / rate_hz;
        // the gyros' time constant J/h needs RK4 steps well below it
        let tau = sc.gyro.inertia_kgm2 / sc.gyro.damping;
        let gyro_substeps = ((dt / (0.25 * tau)).ceil() as usize).clamp(1, 10_000);
        let sensors = Sensors::new(sc.sensors.clone(), 0.0)?;
        let vibration = match &sc.vibration {
            Some(v) => Some(PlatformVibration::from_steady_state(v.clone())?),
            None => None,
        };
        let last_truth = traj.sample();
        Ok(Simulator {
            traj,
            errors,
            gyros: PrecessionGyros::new(sc.gyro, 0.0),
            gyro_substeps,
            sensors,
            vibration,
            rng,
            dt,
            ticks: (duration_s * rate_hz).round() as u64,
            tick: 0,
            last_truth,
            nonlinear_angle_rad: [0.0; 3],
        })
    }

    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    pub fn tick_index(&self) -> u64 {
        self.tick
    }

    /// One truth tick; every record it produces goes to `sink`. Returns false when done.
    pub fn step(&mut self, sink: &mut impl FnMut(Record) -> Result<(), String>) -> Result<bool, SimError> {
        if self.tick >= self.ticks {
            return Ok(false);
        }
        self.tick += 1;
        let before = self.last_truth;
        let truth = self.traj.step(self.dt)?;
        let kin = kinematics(&before, &truth);
        // nonlinear gyroscopic drift of a vibrating platform, averaged over the tick
        let (mut extra, mut vib_delta) = ([0.0; 3], [0.0; 2]);
        if let Some(v) = &mut self.vibration {
            let mut acc = [0.0; 2];
            let mut n = 0.0;
            while (v.steps() as f64) * v.step_s() < truth.t_s {
                v.step();
                let d = v.drift();
                acc[0] += d.delta_rps;
                acc[1] += d.lambda_rps;
                n += 1.0;
            }
            if n > 0.0 {
                // α drifts at +β̇δ, β at −α̇λ (the signs of (2.2.1); sim::vibration)
                extra = [acc[0] / n, -acc[1] / n, 0.0];
            }
            let st = v.state().precession();
            vib_delta = [st.delta_rad, st.lambda_rad];
        }
        let x_before = self.errors.state().x;
        let st = *self.errors.step_with_extra_drift(self.dt, &kin, extra, &mut self.rng)?;
        // gyros see the platform angles relative to the trihedron: (α, β, ψ), linear over the tick,
        // less what their nonlinear moments balance
        let nl0 = self.nonlinear_angle_rad;
        for (a, e) in self.nonlinear_angle_rad.iter_mut().zip(extra) {
            *a += e * self.dt;
        }
        let nl1 = self.nonlinear_angle_rad;
        let (s0, s1) = (self.sensors.stabilisation_error_rad(truth.t_s - self.dt), self.sensors.stabilisation_error_rad(truth.t_s));
        let (a0, a1): ([f64; 3], [f64; 3]) = (
            std::array::from_fn(|i| [x_before[ALPHA], x_before[BETA], x_before[PSI]][i] - nl0[i] + s0[i]),
            std::array::from_fn(|i| [st.x[ALPHA], st.x[BETA], st.x[PSI]][i] - nl1[i] + s1[i]),
        );
        let t0 = truth.t_s - self.dt;
        let dt = self.dt;
        let motion = move |t: f64| {
            let f = ((t - t0) / dt).clamp(0.0, 1.0);
            PlatformMotion {
                angle_rad: std::array::from_fn(|i| a0[i] + (a1[i] - a0[i]) * f),
                rate_rps: std::array::from_fn(|i| (a1[i] - a0[i]) / dt),
            }
        };
        let h = self.dt / self.gyro_substeps as f64;
        for _ in 0..self.gyro_substeps {
            self.gyros.step(h, motion);
        }
        let prec = self.gyros.output(&motion(truth.t_s));
        let raw = [prec.angle_rad[0] + vib_delta[0], prec.angle_rad[1] + vib_delta[1], prec.angle_rad[2]];
        let angles = self.sensors.pickoff(raw, &mut self.rng);
        let samples = self.sensors.tick(&truth, &mut self.rng)?;
        let body_yaw = self.sensors.body_yaw_rad(&truth);
        let (cy, sy) = (body_yaw.cos(), body_yaw.sin());
        let ins = InsSample {
            t_s: truth.t_s,
            lat_rad: truth.lat_rad + st.x[DLAT],
            lon_rad: crate::measure::wrap_pi(truth.lon_rad + st.x[DLON]),
            alt_m: truth.alt_m,
            vel_enu_mps: [truth.vel_enu_mps[0] + st.x[DVX], truth.vel_enu_mps[1] + st.x[DVY], truth.vel_enu_mps[2]],
            specific_force_enu_mps2: [
                truth.specific_force_enu_mps2[0] + st.accel_error_mps2[0],
                truth.specific_force_enu_mps2[1] + st.accel_error_mps2[1],
                truth.specific_force_enu_mps2[2],
            ],
            // small-angle platform tilt resolved on the body axes; azimuth error adds to yaw
            roll_rad: truth.roll_rad + st.x[ALPHA] * cy + st.x[BETA] * sy,
            pitch_rad: truth.pitch_rad - st.x[ALPHA] * sy + st.x[BETA] * cy,
            yaw_rad: body_yaw + st.x[PSI],
            platform_rate_rps: std::array::from_fn(|i| truth.trihedron_rate_rps[i] + st.drift_rps[i]),
        };
        let emit = |r: Record, sink: &mut dyn FnMut(Record) -> Result<(), String>| sink(r).map_err(SimError::Sink);
        emit(Record::Truth { nav: truth, errors: InsErrorLog::from(&st) }, sink)?;
        emit(Record::Ins(ins), sink)?;
        emit(Record::Precession(PrecessionSample { t_s: truth.t_s, angles_rad: angles }), sink)?;
        for s in samples {
            let r = match s {
                SensorSample::Diss(d) => Record::Diss(d),
                SensorSample::GnssVelocity(g) => Record::GnssVelocity(g),
                SensorSample::GnssFix(g) => Record::GnssFix(g),
            };
            emit(r, sink)?;
        }
        self.last_truth = truth;
        Ok(true)
    }
}
