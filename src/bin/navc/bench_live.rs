//! `navc bench --live-observability`: what the live observability degree costs the pipeline.
//! The same 100 Hz flight (manoeuvres, GNSS + DISS at 10 Hz, 600 s) goes through the pipeline with
//! the degree on (`observability_window_s: 10`) and off (0), in alternating rounds so that machine
//! noise hits both alike; reported: median wall time of each, the difference per aiding update and
//! its share of the pipeline — an upper bound on its share of the node, whose CPU also includes DDS.

use anyhow::{Context, Result};
use nav_correction::fusion::{Input, Pipeline, PipelineConfig};
use nav_correction::sim::log::Record;
use nav_correction::sim::{Scenario, Simulator};
use std::time::Instant;

fn flight() -> Result<Vec<Input>> {
    flight_of("manoeuvres", false)
}

/// 600 s of `name` at 100 Hz; with or without the precession angles.
fn flight_of(name: &str, precession: bool) -> Result<Vec<Input>> {
    inputs_of(name, 600.0, 100.0, |i| match i {
        Input::Ins(_) | Input::GnssVelocity(_) | Input::Diss(_) => true,
        Input::Precession(_) => precession,
        _ => false,
    })
}

/// The inputs of `name` simulated for `duration_s` at `rate_hz` that `keep` keeps.
fn inputs_of(name: &str, duration_s: f64, rate_hz: f64, keep: impl Fn(&Input) -> bool) -> Result<Vec<Input>> {
    let sc = Scenario::builtin_or_file(name).context("built-in scenario")?;
    let mut sim = Simulator::new(&sc, sc.seed, duration_s, rate_hz).context("simulator")?;
    let mut inputs = Vec::new();
    let mut sink = |r: Record| {
        inputs.extend(r.input().filter(|i| keep(i)));
        Ok(())
    };
    while sim.step(&mut sink).context("simulator step")? {}
    Ok(inputs)
}

fn once(inputs: &[Input], window_s: f64) -> Result<(f64, u64)> {
    let cfg = PipelineConfig { observability_window_s: window_s, ..Default::default() };
    let mut p = Pipeline::new(cfg)?;
    let t0 = Instant::now();
    let mut estimates = 0u64;
    for i in inputs {
        for o in p.push(i.clone()).outputs {
            if matches!(o, nav_correction::fusion::Output::Estimate(_)) {
                estimates += 1;
            }
        }
    }
    p.flush().outputs;
    Ok((t0.elapsed().as_secs_f64(), estimates))
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

pub fn run(json: bool, rounds: usize) -> Result<()> {
    let inputs = flight()?;
    let ins = inputs.iter().filter(|i| matches!(i, Input::Ins(_))).count();
    once(&inputs, 10.0)?; // warm-up
    let (mut on, mut off) = (Vec::new(), Vec::new());
    let mut updates = 0;
    for _ in 0..rounds.max(1) {
        let (t, n) = once(&inputs, 10.0)?;
        on.push(t);
        updates = n;
        off.push(once(&inputs, 0.0)?.0);
    }
    let (m_on, m_off) = (median(&mut on), median(&mut off));
    let per_update_us = (m_on - m_off) / updates.max(1) as f64 * 1e6;
    let share = (m_on - m_off) / m_on;
    // at the node's 100 Hz INS + 10 Hz GNSS + 10 Hz DISS: 20 updates per second of flight
    let per_second_us = per_update_us * 20.0;
    if json {
        println!(
            "{}",
            serde_json::json!({
                "bench": "live_observability", "rounds": rounds, "inputs": inputs.len(), "ins": ins, "updates": updates,
                "pipeline_s_on": m_on, "pipeline_s_off": m_off, "per_update_us": per_update_us,
                "share_of_pipeline": share, "cpu_us_per_flight_second_at_100hz": per_second_us,
            })
        );
    } else {
        println!(
            "live observability degree (estimate::observability), 600 s of manoeuvres at 100 Hz INS, {updates} aiding updates, {rounds} rounds"
        );
        println!("  pipeline with the degree {:.1} ms, without {:.1} ms (medians)", m_on * 1e3, m_off * 1e3);
        println!("  cost {per_update_us:.2} µs per update = {:.1} % of the pipeline", share * 100.0);
        println!("  at 100 Hz INS + 20 updates/s: {per_second_us:.0} µs of CPU per second = {:.3} % of one core", per_second_us / 1e4);
    }
    Ok(())
}

fn timed(inputs: &[Input], cfg: &PipelineConfig) -> Result<f64> {
    let mut p = Pipeline::new(cfg.clone())?;
    let t0 = Instant::now();
    for i in inputs {
        std::hint::black_box(p.push(*i).outputs);
    }
    p.flush().outputs;
    Ok(t0.elapsed().as_secs_f64())
}

/// `navc bench --precession`: the pipeline over 600 s at 100 Hz INS, aided (manoeuvres, GNSS +
/// DISS) with and without the 100 Hz precession stream (formation, compensation, the autonomous
/// source on standby), and autonomous (the `autonomous` scenario: INS + precession only) against
/// the same INS stream alone — in alternating rounds, medians, ratios.
pub fn run_precession(json: bool, rounds: usize) -> Result<()> {
    let (aided_without, aided_with) = (flight_of("manoeuvres", false)?, flight_of("manoeuvres", true)?);
    let (auto_ins, auto_with) = (flight_of("autonomous", false)?, flight_of("autonomous", true)?);
    let cfg = PipelineConfig::default();
    let prec = aided_with.len() - aided_without.len();
    let mut t = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
    timed(&aided_with, &cfg)?; // warm-up
    for _ in 0..rounds.max(1) {
        t[0].push(timed(&aided_without, &cfg)?);
        t[1].push(timed(&aided_with, &cfg)?);
        t[2].push(timed(&auto_ins, &cfg)?);
        t[3].push(timed(&auto_with, &cfg)?);
    }
    let m: Vec<f64> = t.iter_mut().map(|v| median(v)).collect();
    let per_sample_us = |with: f64, without: f64| (with - without) / prec.max(1) as f64 * 1e6;
    let (aided_us, auto_us) = (per_sample_us(m[1], m[0]), per_sample_us(m[3], m[2]));
    if json {
        println!(
            "{}",
            serde_json::json!({
                "bench": "precession", "rounds": rounds, "precession_samples": prec,
                "aided_s_without": m[0], "aided_s_with": m[1], "aided_ratio": m[1] / m[0], "aided_us_per_precession_sample": aided_us,
                "autonomous_ins_only_s": m[2], "autonomous_s": m[3], "autonomous_ratio": m[3] / m[2], "autonomous_us_per_precession_sample": auto_us,
            })
        );
    } else {
        println!("precession angles in the pipeline, 600 s at 100 Hz INS, {prec} precession samples, {rounds} rounds (medians)");
        println!(
            "  aided (manoeuvres, GNSS + DISS): without {:.1} ms, with {:.1} ms: ratio {:.2}, {aided_us:.2} µs per precession sample",
            m[0] * 1e3,
            m[1] * 1e3,
            m[1] / m[0]
        );
        println!(
            "  autonomous (INS + precession): INS alone {:.1} ms, autonomous {:.1} ms: ratio {:.2}, {auto_us:.2} µs per precession sample",
            m[2] * 1e3,
            m[3] * 1e3,
            m[3] / m[2]
        );
    }
    Ok(())
}

/// `name` for `duration_s` at `rate_hz`: INS and the aids (no precession).
fn flight_for(name: &str, duration_s: f64, rate_hz: f64) -> Result<Vec<Input>> {
    inputs_of(name, duration_s, rate_hz, |i| matches!(i, Input::Ins(_) | Input::GnssVelocity(_) | Input::Diss(_) | Input::GnssFix(_)))
}

/// Medians of the per-INS push-time percentiles of one configuration over the rounds.
#[derive(Default)]
struct Latency {
    p50: Vec<f64>,
    p99: Vec<f64>,
    max: Vec<f64>,
    builds: u64,
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Per-INS push times (µs) of one run.
fn push_times(inputs: &[Input], cfg: &PipelineConfig, threaded: bool) -> Result<(Vec<f64>, u64)> {
    let mut p = Pipeline::new(cfg.clone())?;
    if threaded {
        p.set_bridging_executor(Box::new(nav_correction::forecast::Threaded::spawn()?));
    }
    let mut times = Vec::with_capacity(inputs.len());
    for i in inputs {
        let t0 = Instant::now();
        std::hint::black_box(p.push(*i).outputs);
        if matches!(i, Input::Ins(_)) {
            times.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    p.flush().outputs;
    Ok((times, p.bridging().builds))
}

/// `navc bench --gmdh`: (1) building the outage forecaster's models from 1 h of 1 Hz aided
/// history (`gnss_outage`, GNSS-aided), one component's GMDH and the whole build, against the peer in
/// the same run: one least-squares fit of the whole basis (what a plain harmonic fit costs);
/// (2) the pipeline's per-INS push time (p50, p99, max) at 100 Hz while models are rebuilt every
/// 60 s — on the worker thread (the node), inline (replay), and with `predict` (no builds).
pub fn run_gmdh(json: bool, rounds: usize) -> Result<()> {
    use nalgebra::{DMatrix, DVector};
    use nav_correction::forecast::{build, gmdh, Bridging};
    // (1) a full hour of history
    let inputs = flight_for("gnss_outage", 3650.0, 10.0)?;
    let mut cfg = PipelineConfig { outage_bridging: Bridging::Gmdh, ..Default::default() };
    cfg.autonomous.enabled = false;
    let mut p = Pipeline::new(cfg.clone())?;
    for i in &inputs {
        p.push(*i).outputs;
    }
    let job = p.bridging_job();
    let n = job.samples.len();
    let t_end = job.samples[n - 1].t_s;
    let tau: Vec<f64> = job.samples.iter().map(|h| h.t_s - t_end).collect();
    let y: Vec<f64> = job.samples.iter().map(|h| h.x[nav_correction::model::platform::DVX]).collect();
    let is_test: Vec<bool> = tau.iter().map(|&t| t > -600.0).collect();
    let mut basis = gmdh::Basis::ins_errors(tau[n - 1] - tau[0], (9.81f64 / 6.371e6).sqrt(), 7.292115e-5, job.samples[n - 1].cond.lat_rad);
    if !cfg.bridging.foucault_bands {
        basis.functions.retain(|f| f.family() != gmdh::Family::Foucault);
    }
    let (mut one, mut four, mut ls) = (Vec::new(), Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..rounds.max(1) {
        let t0 = Instant::now();
        std::hint::black_box(gmdh::fit(&basis, &tau, &y, &is_test, &cfg.bridging.gmdh)?);
        one.push(t0.elapsed().as_secs_f64() * 1e3);
        let t0 = Instant::now();
        last = Some(std::hint::black_box(build(&job)));
        four.push(t0.elapsed().as_secs_f64() * 1e3);
        let t0 = Instant::now();
        let a = DMatrix::from_fn(n, basis.functions.len() + 1, |k, j| if j == 0 { 1.0 } else { basis.functions[j - 1].eval(tau[k]) });
        std::hint::black_box(a.svd(true, true).solve(&DVector::from_column_slice(&y), 1e-12).ok());
        ls.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let (m1, m4, mls) = (median(&mut one), median(&mut four), median(&mut ls));
    let built = last.expect("one round");
    // (2) latency while rebuilding: 4200 s at 100 Hz (builds from min_history_s, 3000 s, on)
    let flight = flight_for("gnss_outage", 4200.0, 100.0)?;
    let predict = PipelineConfig { outage_bridging: Bridging::Predict, ..cfg.clone() };
    // This replay runs ~2000× faster than flight: 10 s of flight (build_delay_s) is ~5 ms of wall
    // time, less than a build, so the worker's result would be waited for — what the node does
    // only if a build took longer than 10 s. A delay of 300 s of flight (~150 ms here) keeps the
    // bench at the node's situation: the build runs beside the hot path, never in it.
    let mut worker = cfg.clone();
    worker.bridging.build_delay_s = 300.0;
    let names = ["predict", "gmdh, worker thread", "gmdh, inline"];
    let mut lat: [Latency; 3] = Default::default();
    for _ in 0..rounds.clamp(1, 3) {
        for (k, (c, threaded)) in [(&predict, false), (&worker, true), (&cfg, false)].into_iter().enumerate() {
            let (mut t, builds) = push_times(&flight, c, threaded)?;
            lat[k].p50.push(percentile(&mut t, 0.5));
            lat[k].p99.push(percentile(&mut t, 0.99));
            lat[k].max.push(percentile(&mut t, 1.0));
            lat[k].builds = builds;
        }
    }
    let rows: Vec<(String, f64, f64, f64, u64)> = lat
        .iter_mut()
        .zip(names)
        .map(|(l, name)| (name.to_string(), median(&mut l.p50), median(&mut l.p99), median(&mut l.max), l.builds))
        .collect();
    if json {
        println!(
            "{}",
            serde_json::json!({
                "bench": "gmdh", "rounds": rounds, "history_samples": n,
                "one_component_ms": m1, "whole_build_ms": m4, "least_squares_ms": mls,
                "one_vs_least_squares": m1 / mls, "build_us_reported": built.build_us,
                "latency_us": rows.iter().map(|r| serde_json::json!({"run": r.0, "p50": r.1, "p99": r.2, "max": r.3, "builds": r.4})).collect::<Vec<_>>(),
            })
        );
    } else {
        println!("GMDH outage forecaster, {n} samples of 1 Hz aided history (gnss_outage, 1 h), {rounds} rounds (medians)");
        println!("  one component (GMDH selection): {m1:.1} ms; the whole build (both velocity components: residuals, selection, validation, re-estimation): {m4:.1} ms");
        println!(
            "  peer: one least-squares fit of the whole basis ({} columns, SVD): {mls:.2} ms — GMDH/LS {:.1}×",
            basis.functions.len() + 1,
            m1 / mls
        );
        println!("pipeline per-INS push time at 100 Hz, 4200 s of gnss_outage (GNSS-aided), µs (medians over rounds)");
        println!("  | run | p50 | p99 | max | builds |");
        for r in &rows {
            println!("  | {} | {:.1} | {:.1} | {:.0} | {} |", r.0, r.1, r.2, r.3, r.4);
        }
        println!("  p99 ratio worker/predict {:.2}", rows[1].2 / rows[0].2);
    }
    Ok(())
}
