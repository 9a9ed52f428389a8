//! `navc bench --live-observability`: what the live observability degree costs the pipeline.
//! The same 100 Hz flight (manoeuvres, GNSS + DISS at 10 Hz, 600 s) goes through the pipeline with
//! the degree on (`observability_window_s: 10`) and off (0), in alternating rounds so that machine
//! noise hits both alike; reported: median wall time of each, the difference per aiding update and
//! its share of the pipeline — an upper bound on its share of the node, whose CPU also includes DDS.

use anyhow::{Context, Result};
use nav_correction::pipeline::{Input, Pipeline, PipelineConfig};
use nav_correction::sim::log::Record;
use nav_correction::sim::{Scenario, Simulator};
use std::time::Instant;

fn flight() -> Result<Vec<Input>> {
    flight_of("manoeuvres", false)
}

/// 600 s of `name` at 100 Hz; with or without the precession angles.
fn flight_of(name: &str, precession: bool) -> Result<Vec<Input>> {
    let sc = Scenario::builtin_or_file(name).context("built-in scenario")?;
    let mut sim = Simulator::new(&sc, sc.seed, 600.0, 100.0).context("simulator")?;
    let mut inputs = Vec::new();
    let mut sink = |r: Record| {
        match r.input() {
            Some(i @ (Input::Ins(_) | Input::GnssVelocity(_) | Input::Diss(_))) => inputs.push(i),
            Some(i @ Input::Precession(_)) if precession => inputs.push(i),
            _ => {}
        }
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
        for o in p.push(i.clone()) {
            if matches!(o, nav_correction::pipeline::Output::Estimate(_)) {
                estimates += 1;
            }
        }
    }
    p.flush();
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
            "live observability degree (analysis::live), 600 s of manoeuvres at 100 Hz INS, {updates} aiding updates, {rounds} rounds"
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
        std::hint::black_box(p.push(*i));
    }
    p.flush();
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
