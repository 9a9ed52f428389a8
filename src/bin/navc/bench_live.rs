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
    let sc = Scenario::builtin_or_file("manoeuvres").context("built-in scenario")?;
    let mut sim = Simulator::new(&sc, sc.seed, 600.0, 100.0).context("simulator")?;
    let mut inputs = Vec::new();
    let mut sink = |r: Record| {
        if let Some(i @ (Input::Ins(_) | Input::GnssVelocity(_) | Input::Diss(_))) = r.input() {
            inputs.push(i);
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
