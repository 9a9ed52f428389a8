//! `navc bench`: speed of one platform8 predict + 2-D velocity update per estimator.
//!
//! The benchmark lives in the binary, not in a timed test: the library never reads a clock, all
//! timing is here. Inputs are deterministic (seeded ChaCha8): a platform8 model in level flight at
//! 55.75° N, 200 m/s east, a_y = 0.1 g; a simulated truth (exact Φ) observed as z = [δVx, δVy] + v
//! with R = diag(0.7, 0.7) (m/s)². Each estimator is timed
//!
//! - `step_with`: a precomputed Φ and G (exact discretisation at `--dt`), i.e. predict + update
//!   exactly like FilterPy's `predict()` + `update()` given F and Q = G Q Gᵀ;
//! - `step`: the full step including `A(t)`, Φ and G for each [`Discretisation`].
//!
//! Method: 0.2 s of untimed Kalman steps first; per estimator and mode, `--warmup` untimed
//! batches, then `--batches` batches of `--steps` steps (the bank: `--steps / 10`), each batch
//! starting from a fresh clone of the initial estimator made outside the timed region; the result
//! is the median wall-clock ns/step over batches with the min/max batch, and the same statistics
//! of the thread's CPU time (Linux).
//! `--dump FILE` writes the exact inputs and our Kalman filter's x and P after each of the first
//! `--dump-steps` steps, for `scripts/bench_filterpy.py` (FilterPy and bare numpy on the same
//! inputs, timed in the same run by `scripts/bench.sh`).

use anyhow::{bail, Context, Result};
use nalgebra::{SMatrix, SVector};
use nav_correction::estimate::{
    BankConfig, CovarianceMemory, Estimate, EstimateError, Estimator, FixedNoise, GainRule, Gaussian, Jazwinski, Measurement,
    MonographAdaptive, MovingBank, NoiseAdapter, OverloadFeed, OverloadWindowConfig, ScaleConfig, WindowSource,
};
use nav_correction::model::{
    transition, Discretisation, ErrorModel, FlightConditions, Platform8, PlatformParams, EARTH_RADIUS_M, GRAVITY_MPS2,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

const N: usize = 8;
const W: usize = 5;
const M: usize = 2;
/// Issue target for one step of a single Kalman filter, ns.
const TARGET_NS: f64 = 1500.0;
/// Ground speed of the scenario, m/s (east).
const SPEED_EAST_MPS: f64 = 200.0;

/// Options of `navc bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Instead: the cost of the live observability degree in the pipeline (docs/analysis.md).
    #[arg(long)]
    pub live_observability: bool,
    /// Instead: the GMDH outage forecaster — model build time on 1 h of history against a
    /// least-squares peer, and the per-INS latency while models are rebuilt (docs/bridging.md).
    #[arg(long)]
    pub gmdh: bool,
    /// Instead: what the precession angles (formation + compensation at 100 Hz) cost the pipeline,
    /// and the autonomous mode (docs/autonomous.md).
    #[arg(long)]
    pub precession: bool,
    /// Write the exact inputs (F, G, Q, Qd, H, R, P0, x0, z) and our Kalman filter's x and P after
    /// each of the first `--dump-steps` steps to FILE (read by scripts/bench_filterpy.py).
    #[arg(long, value_name = "FILE")]
    pub dump: Option<PathBuf>,
    /// Steps of our Kalman filter recorded in the dump (capped at `--steps`).
    #[arg(long, default_value_t = 200)]
    pub dump_steps: usize,
    /// Few short batches (for tests): 3 batches of 200 steps, 1 warm-up batch.
    #[arg(long)]
    pub quick: bool,
    /// Timed batches per estimator and mode.
    #[arg(long, default_value_t = 31)]
    pub batches: usize,
    /// Steps per batch (= length of the measurement sequence); the bank runs a tenth of these.
    #[arg(long, default_value_t = 2000)]
    pub steps: usize,
    /// Untimed warm-up batches before the timed ones.
    #[arg(long, default_value_t = 2)]
    pub warmup: usize,
    /// Step length, s.
    #[arg(long, default_value_t = 1.0)]
    pub dt: f64,
    /// Seed of the simulated truth and measurements.
    #[arg(long, default_value_t = 20_260_611)]
    pub seed: u64,
    /// Run only the estimators whose name contains this string.
    #[arg(long)]
    pub only: Option<String>,
}

/// Timing of one estimator in one mode.
#[derive(Clone, Debug, Serialize)]
struct Row {
    estimator: &'static str,
    /// `step_with` (precomputed Φ, G) or `step` (with discretisation).
    mode: &'static str,
    /// Discretisation used inside `step`; for `step_with` the one Φ was made with.
    discretisation: Discretisation,
    /// Kalman filters run per step (the bank's members; 1 otherwise).
    filters: usize,
    batches: usize,
    steps_per_batch: usize,
    median_ns: f64,
    min_ns: f64,
    max_ns: f64,
    /// Median ns per step and per filter (= median_ns / filters).
    median_ns_per_filter: f64,
    /// The same statistics of the thread's CPU time (Linux `CLOCK_THREAD_CPUTIME_ID`; absent
    /// elsewhere): unlike wall time it does not count time the thread waited for a core.
    #[serde(skip_serializing_if = "Option::is_none")]
    cpu_median_ns: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    cpu_min_ns: Option<f64>,
    /// Steps of the timed batches that returned an error (cheap early exits would flatter the time).
    errors: usize,
    /// The first error: `step k: message`.
    #[serde(skip_serializing_if = "Option::is_none")]
    first_error: Option<String>,
}

#[derive(Serialize)]
struct Scenario {
    model: &'static str,
    lat_deg: f64,
    vel_east_mps: f64,
    accel_north_mps2: f64,
    dt_s: f64,
    seed: u64,
    n_measurements: usize,
    q_diag: [f64; W],
    r_diag: [f64; M],
    p0_diag: [f64; N],
}

/// Everything one run needs, built once.
struct Setup {
    model: Platform8,
    cond: FlightConditions,
    dt: f64,
    q: SMatrix<f64, W, W>,
    r: SMatrix<f64, M, M>,
    h: SMatrix<f64, M, N>,
    prior: Gaussian<N>,
    phi: SMatrix<f64, N, N>,
    g: SMatrix<f64, N, W>,
    meas: Vec<Measurement<N, M>>,
    scenario: Scenario,
}

fn diag<const D: usize>(d: &[f64; D]) -> SMatrix<f64, D, D> {
    SMatrix::<f64, D, D>::from_diagonal(&SVector::<f64, D>::from_column_slice(d))
}

fn setup(dt: f64, n_meas: usize, seed: u64) -> Result<Setup> {
    if !(dt.is_finite() && dt > 0.0) {
        bail!("--dt must be finite and > 0, got {dt}");
    }
    let model = Platform8::new(PlatformParams::default())?;
    let lat_deg: f64 = 55.75;
    let mut cond = FlightConditions::level(lat_deg.to_radians(), SPEED_EAST_MPS, 0.0, EARTH_RADIUS_M);
    cond.accel_north_mps2 = 0.1 * GRAVITY_MPS2;
    model.check_conditions(&cond)?;
    let drift = 1.67e-7f64;
    let q_diag = [1e-6, 1e-6, drift * drift, drift * drift, drift * drift];
    let r_diag = [0.7, 0.7];
    let p0_diag = [1.0, 1.0, 2e-4 * 2e-4, 2e-4 * 2e-4, 1e-3 * 1e-3, drift * drift, drift * drift, drift * drift];
    let q = diag(&q_diag);
    let r = diag(&r_diag);
    let p0 = diag(&p0_diag);
    let mut h = SMatrix::<f64, M, N>::zeros();
    h[(0, 0)] = 1.0;
    h[(1, 1)] = 1.0;
    let phi = transition(&model.system_matrix(&cond), dt, Discretisation::Exact);
    let g = model.noise_input(dt, Discretisation::Exact);

    // Simulated truth: x₀ ~ N(0, P₀), x_k = Φ x_{k−1} + G w, z_k = H x_k + v.
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let mut x = SVector::<f64, N>::from_fn(|i, _| p0_diag[i].sqrt() * normal());
    let mut meas = Vec::with_capacity(n_meas);
    for _ in 0..n_meas {
        let w = SVector::<f64, W>::from_fn(|j, _| q_diag[j].sqrt() * normal());
        x = phi * x + g * w;
        let v = SVector::<f64, M>::from_fn(|j, _| r_diag[j].sqrt() * normal());
        meas.push(Measurement { z: h * x + v, h, r });
    }
    let prior = Gaussian { t_s: 0.0, x: SVector::zeros(), p: p0 };
    let scenario = Scenario {
        model: "platform8",
        lat_deg,
        vel_east_mps: SPEED_EAST_MPS,
        accel_north_mps2: cond.accel_north_mps2,
        dt_s: dt,
        seed,
        n_measurements: n_meas,
        q_diag,
        r_diag,
        p0_diag,
    };
    Ok(Setup { model, cond, dt, q, r, h, prior, phi, g, meas, scenario })
}

/// Per-batch wall and CPU ns/step of the timed batches, the error count and the first error.
struct Timing {
    per_step: Vec<f64>,
    cpu_per_step: Vec<f64>,
    errors: usize,
    first_error: Option<String>,
}

/// Timed batches of `steps` calls of `body(est, k)`; each batch starts from a clone of `proto`
/// made outside the timed region. Errors are counted in the timed loop and described after it.
fn time_batches<E: Clone>(
    proto: &E,
    warmup: usize,
    batches: usize,
    steps: usize,
    mut body: impl FnMut(&mut E, usize) -> Result<(), EstimateError>,
) -> Timing {
    let mut t = Timing { per_step: Vec::with_capacity(batches), cpu_per_step: Vec::with_capacity(batches), errors: 0, first_error: None };
    for b in 0..warmup + batches {
        let mut est = proto.clone();
        let mut failed = 0usize;
        let mut first: Option<(usize, EstimateError)> = None;
        let cpu0 = thread_cpu_ns();
        let t0 = Instant::now();
        for k in 0..steps {
            if let Err(e) = body(&mut est, k) {
                failed += 1;
                if first.is_none() {
                    first = Some((k, e));
                }
            }
        }
        let ns = t0.elapsed().as_nanos() as f64;
        let cpu = cpu0.zip(thread_cpu_ns()).map(|(a, b)| b.saturating_sub(a) as f64);
        black_box(&est);
        if b >= warmup {
            t.per_step.push(ns / steps as f64);
            if let Some(c) = cpu {
                t.cpu_per_step.push(c / steps as f64);
            }
            t.errors += failed;
        }
        if t.first_error.is_none() {
            t.first_error = first.map(|(k, e)| format!("step {k}: {e}"));
        }
    }
    t
}

fn median_sorted(v: &[f64]) -> f64 {
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// CPU time consumed by the calling thread, ns (Linux, 64-bit: `clock_gettime(CLOCK_THREAD_CPUTIME_ID)`,
/// the clock behind Python's `time.thread_time_ns`); None elsewhere or on failure.
#[cfg(all(target_os = "linux", target_pointer_width = "64"))]
fn thread_cpu_ns() -> Option<u64> {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock_id: i32, tp: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut ts = Timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime (POSIX, in the libc std links) writes one timespec, whose layout on
    // 64-bit Linux is two i64, through a valid exclusive pointer.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (rc == 0 && ts.tv_sec >= 0 && ts.tv_nsec >= 0).then(|| ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64)
}

#[cfg(not(all(target_os = "linux", target_pointer_width = "64")))]
fn thread_cpu_ns() -> Option<u64> {
    None
}

fn summarise(
    estimator: &'static str,
    mode: &'static str,
    discretisation: Discretisation,
    filters: usize,
    steps: usize,
    timing: Timing,
) -> Row {
    let Timing { per_step: mut v, cpu_per_step: mut c, errors, first_error } = timing;
    v.sort_by(|a, b| a.total_cmp(b));
    c.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    let median = median_sorted(&v);
    let cpu_ok = c.len() == n;
    Row {
        estimator,
        mode,
        discretisation,
        filters,
        batches: n,
        steps_per_batch: steps,
        median_ns: median,
        min_ns: v[0],
        max_ns: v[n - 1],
        median_ns_per_filter: median / filters as f64,
        cpu_median_ns: cpu_ok.then(|| median_sorted(&c)),
        cpu_min_ns: cpu_ok.then(|| c[0]),
        errors,
        first_error,
    }
}

/// Plan of one run (after `--quick`).
struct Plan {
    warmup: usize,
    batches: usize,
    steps: usize,
    bank_steps: usize,
}

struct Bench<'a> {
    s: &'a Setup,
    plan: &'a Plan,
    rows: Vec<Row>,
    only: Option<&'a str>,
}

const DISCS: [Discretisation; 3] = [Discretisation::FirstOrder, Discretisation::Taylor4, Discretisation::Exact];

impl Bench<'_> {
    fn wanted(&self, name: &str) -> bool {
        self.only.is_none_or(|o| name.contains(o))
    }

    fn estimator<A: NoiseAdapter<N, W, M>>(
        &self,
        name: &'static str,
        disc: Discretisation,
        adapter: A,
        window: WindowSource,
    ) -> Result<Estimator<Platform8, A, N, W, M>> {
        Ok(Estimator::new(name, self.s.model, disc, adapter, window, self.s.prior.clone())?)
    }

    /// Both modes of one single-filter estimator. `make(disc)` builds it; `gnss`: feed the
    /// (constant) GNSS velocity to the overload window every step, inside the timed loop.
    fn single<A>(
        &mut self,
        name: &'static str,
        gnss: bool,
        make: impl Fn(&Self, Discretisation) -> Result<Estimator<Platform8, A, N, W, M>>,
    ) -> Result<()>
    where
        A: NoiseAdapter<N, W, M> + Clone,
    {
        if !self.wanted(name) {
            return Ok(());
        }
        let (s, p) = (self.s, self.plan);
        let vel = [SPEED_EAST_MPS, 0.0, 0.0];
        let proto = make(self, Discretisation::Exact)?;
        let timing = time_batches(&proto, p.warmup, p.batches, p.steps, |e, k| {
            let t = (k + 1) as f64 * s.dt;
            if let Some(o) = e.overload().filter(|_| gnss) {
                o.observe_velocity(t, vel)?;
            }
            black_box(e.step_with(t, s.dt, &s.phi, &s.g, Some(&s.meas[k]))).map(drop)
        });
        self.rows.push(summarise(name, "step_with", Discretisation::Exact, 1, p.steps, timing));
        for disc in DISCS {
            let proto = make(self, disc)?;
            let timing = time_batches(&proto, p.warmup, p.batches, p.steps, |e, k| {
                let t = (k + 1) as f64 * s.dt;
                if let Some(o) = e.overload().filter(|_| gnss) {
                    o.observe_velocity(t, vel)?;
                }
                black_box(e.step(t, &s.cond, Some(&s.meas[k]))).map(drop)
            });
            self.rows.push(summarise(name, "step", disc, 1, p.steps, timing));
        }
        Ok(())
    }

    fn bank(&mut self) -> Result<()> {
        let name = "bank";
        if !self.wanted(name) {
            return Ok(());
        }
        let (s, p) = (self.s, self.plan);
        for disc in DISCS {
            let proto =
                MovingBank::<Platform8, N, W, M>::new(name, s.model, disc, BankConfig::default(), None, s.prior.clone(), &s.h, s.dt)?;
            let members = proto.params()["members"].as_u64().context("bank params lack `members`")? as usize;
            let timing = time_batches(&proto, p.warmup.min(1), p.batches, p.bank_steps, |e, k| {
                black_box(e.step((k + 1) as f64 * s.dt, &s.cond, Some(&s.meas[k]))).map(drop)
            });
            self.rows.push(summarise(name, "step", disc, members, p.bank_steps, timing));
        }
        Ok(())
    }

    fn run_all(&mut self) -> Result<()> {
        let q = self.s.q;
        self.single("kalman", false, |b, d| b.estimator("kalman", d, FixedNoise::<W, M>::new(q, None)?, WindowSource::Fixed(1)))?;
        self.single("seed_adaptive_known_r", false, |b, d| {
            b.estimator(
                "seed_adaptive_known_r",
                d,
                MonographAdaptive::<N, W, M>::new(CovarianceMemory::Growing, GainRule::KnownR, 1),
                WindowSource::Fixed(1),
            )
        })?;
        self.single("seed_adaptive_excess_w50", false, |b, d| {
            b.estimator(
                "seed_adaptive_excess_w50",
                d,
                MonographAdaptive::<N, W, M>::new(CovarianceMemory::Sliding, GainRule::KnownR, 50).with_excess_over(q),
                WindowSource::Fixed(50),
            )
        })?;
        self.single("seed_adaptive_literal", false, |b, d| {
            b.estimator(
                "seed_adaptive_literal",
                d,
                MonographAdaptive::<N, W, M>::new(CovarianceMemory::Growing, GainRule::Literal, 1),
                WindowSource::Fixed(1),
            )
        })?;
        let lit = ScaleConfig::LITERAL;
        self.single("jazwinski_w1", false, |b, d| b.estimator("jazwinski_w1", d, Jazwinski::<W>::new(q, 1, lit), WindowSource::Fixed(1)))?;
        self.single("jazwinski_w50", false, |b, d| {
            b.estimator("jazwinski_w50", d, Jazwinski::<W>::new(q, 50, lit), WindowSource::Fixed(50))
        })?;
        self.single("jazwinski_thr_w50", false, |b, d| {
            b.estimator("jazwinski_thr_w50", d, Jazwinski::<W>::new(q, 50, ScaleConfig::default()), WindowSource::Fixed(50))
        })?;
        self.single("jazwinski_overload", true, |b, d| {
            let cfg = OverloadWindowConfig::default();
            b.estimator("jazwinski_overload", d, Jazwinski::<W>::new(q, cfg.n_max, lit), WindowSource::Overload(OverloadFeed::new(cfg)?))
        })?;
        self.bank()
    }
}

fn mat_rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    (0..R).map(|i| (0..C).map(|j| m[(i, j)]).collect()).collect()
}

/// Our `kalman` (FixedNoise, known Q and R) through `step_with` on the dumped Φ and G.
fn dump(s: &Setup, steps: usize, path: &PathBuf) -> Result<()> {
    let mut kf = Estimator::<Platform8, _, N, W, M>::new(
        "kalman",
        s.model,
        Discretisation::Exact,
        FixedNoise::<W, M>::new(s.q, None)?,
        WindowSource::Fixed(1),
        s.prior.clone(),
    )?;
    let mut xs = Vec::with_capacity(steps);
    let mut ps = Vec::with_capacity(steps);
    for k in 0..steps {
        kf.step_with((k + 1) as f64 * s.dt, s.dt, &s.phi, &s.g, Some(&s.meas[k]))
            .with_context(|| format!("our Kalman filter failed at dump step {k}"))?;
        xs.push(kf.state().iter().copied().collect::<Vec<_>>());
        ps.push(mat_rows(kf.covariance()));
    }
    let qd = s.g * s.q * s.g.transpose();
    let doc = serde_json::json!({
        "format": "navc-bench-dump/1",
        "note": "matrices are row-major nested lists; one step = predict (x = F x, P = F P Fᵀ + Qd) then update with z[k]; ours.x[k], ours.P[k] are after step k",
        "scenario": s.scenario,
        "dim_x": N, "dim_z": M, "dim_w": W,
        "dt_s": s.dt,
        "discretisation": Discretisation::Exact,
        "F": mat_rows(&s.phi),
        "G": mat_rows(&s.g),
        "Q": mat_rows(&s.q),
        "Qd": mat_rows(&qd),
        "H": mat_rows(&s.h),
        "R": mat_rows(&s.r),
        "P0": mat_rows(&s.prior.p),
        "x0": s.prior.x.iter().copied().collect::<Vec<_>>(),
        "z": s.meas.iter().map(|m| m.z.iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>(),
        "k_steps": steps,
        "ours": { "estimator": "kalman (FixedNoise, Joseph update)", "x": xs, "P": ps },
    });
    let text = serde_json::to_string(&doc)?;
    std::fs::write(path, text).with_context(|| format!("cannot write dump {}", path.display()))?;
    Ok(())
}

fn disc_name(d: Discretisation) -> &'static str {
    match d {
        Discretisation::FirstOrder => "first_order",
        Discretisation::Taylor4 => "taylor4",
        Discretisation::Exact => "exact",
    }
}

fn table(s: &Setup, plan: &Plan, rows: &[Row]) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let sc = &s.scenario;
    let _ = writeln!(
        out,
        "navc bench: platform8 predict + 2-D update, dt = {} s, {} batches x {} steps (bank {}), median ns/step [min..max batch]{}",
        sc.dt_s,
        plan.batches,
        plan.steps,
        plan.bank_steps,
        if cfg!(debug_assertions) { "  (DEBUG BUILD: not representative)" } else { "" }
    );
    if let Some(l) = loadavg() {
        let _ = writeln!(
            out,
            "load average {:.2} {:.2} {:.2} on {} cpus (shared machine: compare with a peer in the same run, scripts/bench.sh)",
            l[0],
            l[1],
            l[2],
            std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
        );
    }
    let _ = writeln!(
        out,
        "{:<24} {:<10} {:<12} {:>7} {:>11} {:>11} {:>11} {:>11} {:>11} {:>6}",
        "estimator", "mode", "disc", "filters", "median ns", "min ns", "max ns", "ns/filter", "cpu med ns", "errors"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{:<24} {:<10} {:<12} {:>7} {:>11.0} {:>11.0} {:>11.0} {:>11.0} {:>11} {:>6}",
            r.estimator,
            r.mode,
            disc_name(r.discretisation),
            r.filters,
            r.median_ns,
            r.min_ns,
            r.max_ns,
            r.median_ns_per_filter,
            r.cpu_median_ns.map_or("-".to_string(), |c| format!("{c:.0}")),
            r.errors
        );
    }
    for r in rows.iter().filter(|r| r.errors > 0) {
        let _ = writeln!(
            out,
            "note: {} {} {}: {} of the timed steps returned an error (first: {})",
            r.estimator,
            r.mode,
            disc_name(r.discretisation),
            r.errors,
            r.first_error.as_deref().unwrap_or("?")
        );
    }
    if let Some(k) = rows.iter().find(|r| r.estimator == "kalman" && r.mode == "step_with") {
        let verdict = if k.median_ns <= TARGET_NS { "meets" } else { "misses" };
        let _ = writeln!(
            out,
            "kalman step_with: {:.0} ns/step {verdict} the {:.0} ns target (FilterPy comparison: scripts/bench.sh)",
            k.median_ns, TARGET_NS
        );
    }
    out
}

/// Print to stdout; a closed pipe (`navc bench | head`) ends quietly instead of panicking.
fn print_stdout(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes()).and_then(|_| out.flush());
}

/// 1/5/15-minute load averages (Linux), recorded with the timings: the machine is shared.
fn loadavg() -> Option<[f64; 3]> {
    let text = std::fs::read_to_string("/proc/loadavg").ok()?;
    let mut it = text.split_whitespace().map(|v| v.parse::<f64>().ok());
    Some([it.next()??, it.next()??, it.next()??])
}

/// Untimed Kalman steps for about `seconds` before the first measurement, so that the first row
/// is not the one that pays for a cold cache or a core still clocking up.
fn spin_up(s: &Setup, seconds: f64) -> Result<()> {
    let proto = Estimator::<Platform8, _, N, W, M>::new(
        "kalman",
        s.model,
        Discretisation::Exact,
        FixedNoise::<W, M>::new(s.q, None)?,
        WindowSource::Fixed(1),
        s.prior.clone(),
    )?;
    let t0 = Instant::now();
    while t0.elapsed().as_secs_f64() < seconds {
        let mut e = proto.clone();
        for (k, m) in s.meas.iter().enumerate() {
            let _ = black_box(e.step_with((k + 1) as f64 * s.dt, s.dt, &s.phi, &s.g, Some(m)));
        }
    }
    Ok(())
}

/// `navc bench`.
pub fn run(args: &BenchArgs) -> Result<()> {
    if args.gmdh {
        return super::bench_live::run_gmdh(args.json, if args.quick { 1 } else { 5 });
    }
    if args.precession {
        return super::bench_live::run_precession(args.json, if args.quick { 1 } else { 7 });
    }
    if args.live_observability {
        return super::bench_live::run(args.json, if args.quick { 1 } else { 7 });
    }
    let plan = if args.quick {
        Plan { warmup: 1, batches: 3, steps: args.steps.min(200), bank_steps: 20 }
    } else {
        if args.batches == 0 || args.steps == 0 {
            bail!("--batches and --steps must be ≥ 1");
        }
        Plan { warmup: args.warmup, batches: args.batches, steps: args.steps, bank_steps: (args.steps / 10).max(1) }
    };
    let s = setup(args.dt, plan.steps, args.seed)?;
    if let Some(path) = &args.dump {
        dump(&s, args.dump_steps.min(plan.steps), path)?;
    }
    if !args.quick {
        spin_up(&s, 0.2)?;
    }
    let mut bench = Bench { s: &s, plan: &plan, rows: Vec::new(), only: args.only.as_deref() };
    bench.run_all()?;
    let rows = bench.rows;
    if rows.is_empty() {
        bail!("--only {:?} matches no estimator", args.only);
    }
    if args.json {
        let out = serde_json::json!({
            "bench": "navc",
            "version": env!("CARGO_PKG_VERSION"),
            "build": if cfg!(debug_assertions) { "debug" } else { "release" },
            "cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            "loadavg": loadavg(),
            "target_ns": TARGET_NS,
            "method": { "warmup_batches": plan.warmup, "batches": plan.batches, "steps_per_batch": plan.steps, "bank_steps_per_batch": plan.bank_steps, "statistic": "median over batches of wall-clock ns/step; min/max batch; cpu_*: the same of the thread's CPU time" },
            "scenario": s.scenario,
            "dump": args.dump.as_ref().map(|p| p.display().to_string()),
            "results": rows,
        });
        print_stdout(&(serde_json::to_string_pretty(&out)? + "\n"));
    } else {
        print_stdout(&table(&s, &plan, &rows));
    }
    Ok(())
}
