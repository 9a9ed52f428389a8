//! The autonomous mode over seeded draws (issue 21, item 3; `navc analyze autonomous-mc`,
//! `evaluate::autonomous_mc`): determinism, the plausibility bound against the pipeline's own
//! prior, the linearisation about the corrected trajectory, and the ±3σ coverage. The full
//! measurement (50 draws, 1 h, straight and turning) runs too; docs/autonomous.md ("Over draws") has its numbers.

use nav_correction::evaluate::autonomous_mc::{run, run_draw, ErrorDraws, McConfig, Profile};

fn cold(draws: usize, duration_s: f64) -> McConfig {
    McConfig { profile: Profile::Cold, errors: ErrorDraws::Prior, draws, seed: 2101, duration_s, threads: 1, ..McConfig::default() }
}

/// Issue 21: the same seed and settings give the same numbers, whatever the number of threads;
/// another seed gives others.
#[test]
fn the_same_seed_gives_the_same_draws_on_any_number_of_threads() {
    let a = run(&cold(4, 300.0)).unwrap();
    let b = run(&McConfig { threads: 3, ..cold(4, 300.0) }).unwrap();
    let c = run(&McConfig { seed: 2102, ..cold(4, 300.0) }).unwrap();
    let key = |r: &nav_correction::evaluate::autonomous_mc::McReport| serde_json::to_string(&r.draws).unwrap();
    assert_eq!(key(&a), key(&b));
    assert_ne!(key(&a), key(&c));
    assert!(a.draws.iter().all(|d| d.corrected.pos_m.is_finite() && d.free_ins.pos_m > 0.0));
}

/// Issue 21: from a cold start, draws of the pipeline's own prior must not be taken for pick-offs
/// that see foreign motion. The fixed 5 m/s bound alone (`max_velocity_error_sigma` out of the way)
/// abandoned the mode in most of them; the σ-scaled bound in none, and the published σ covers the
/// error at the end (measured 12/12 and ≥ 99 % of the seconds; bound with margin).
#[test]
fn the_pipelines_own_prior_is_not_implausible_and_its_sigma_covers_the_error() {
    let cfg = cold(12, 3600.0);
    let r = run(&cfg).unwrap();
    eprintln!("{}", r.table());
    assert_eq!(r.abandoned, 0, "the mode abandoned on draws of its own prior");
    assert!(r.coverage.pos_3sigma >= 11.0 / 12.0 && r.coverage.vel_3sigma >= 11.0 / 12.0, "{:?}", r.coverage);
    assert!(r.coverage.pos_3sigma_time >= 0.95, "{:?}", r.coverage);
    assert!(r.better_than_free >= 0.75, "corrected below the free INS in {} of the draws", r.better_than_free);
    let mut fixed = cfg.clone();
    fixed.pipeline.autonomous.max_velocity_error_sigma = 1e-9;
    let f = run(&fixed).unwrap();
    eprintln!("fixed 5 m/s bound: abandoned in {} of {}", f.abandoned, fixed.draws);
    assert!(f.abandoned >= 4, "the fixed bound should have abandoned draws of the prior: {}", f.abandoned);
}

/// Issue 21: after an hour aided by GNSS velocity and DISS, on draws of the prior whose free INS
/// is metres per second and kilometres off, the published position σ covers the corrected error
/// at the outage's start. With the error model taken about the INS's own latitude and velocity,
/// these four draws were 8–16σ off in east position (−70, −34, +35, +37 m at σ ≈ 4 m).
#[test]
fn the_model_taken_about_the_corrected_trajectory_keeps_the_aided_position_sigma_honest() {
    let cfg = McConfig {
        profile: Profile::AidedOutage,
        aided_s: 3600.0,
        outage_s: 60.0,
        after_s: 0.0,
        ..McConfig { seed: 2101, threads: 1, ..McConfig::default() }
    };
    for k in [11, 16, 17, 29] {
        let d = run_draw(&cfg, k).unwrap();
        let c = &d.corrected;
        eprintln!(
            "draw {k}: position error at 3660 s ({:+.1}, {:+.1}) m, σ ({:.1}, {:.1}) m",
            c.pos_en_m[0], c.pos_en_m[1], c.pos_std_en_m[0], c.pos_std_en_m[1]
        );
        assert!(c.pos_inside_3sigma(), "draw {k}: {:?} vs σ {:?}", c.pos_en_m, c.pos_std_en_m);
    }
}

/// The full measurement of docs/autonomous.md: 50 draws of the prior, 1 h cold start, straight and
/// with turns; ≥ 95 % of draws inside ±3σ. `cargo test --release --test integration
/// autonomous_mc:: -- --nocapture` (~20 s on two cores).
#[test]
fn cold_start_over_fifty_draws_of_the_prior_is_covered_by_its_sigma() {
    for manoeuvres in [false, true] {
        let r = run(&McConfig { manoeuvres, threads: 2, ..cold(50, 3600.0) }).unwrap();
        eprintln!("{}", r.table());
        assert!(r.coverage.pos_3sigma >= 0.95 && r.coverage.vel_3sigma >= 0.95, "{:?}", r.coverage);
        assert_eq!(r.abandoned, 0);
    }
}

/// Issue 21: a draw is an ordinary scenario: flown into a log and replayed through the pipeline
/// (what `navc simulate` + `navc replay` do with `--scenario-out`), it gives the Monte-Carlo's
/// numbers — the Monte-Carlo is the replay without the file (to 1e-6 m; measured 6e-8 m: the log's
/// JSON floats come back within an ulp, not always bit-exact).
#[test]
fn a_draw_flown_into_a_log_and_replayed_gives_the_monte_carlo_numbers() {
    use nav_correction::evaluate::autonomous_mc::draw_scenario;
    use nav_correction::fusion::{Output, Pipeline};
    use nav_correction::sim::log::{LogHeader, LogReader, LogWriter, Record, SCHEMA, VERSION};
    use nav_correction::sim::Simulator;
    let cfg = McConfig { manoeuvres: true, ..cold(1, 600.0) };
    let k = 3;
    let mc = run_draw(&cfg, k).unwrap();
    let sc = draw_scenario(&cfg, k).unwrap();
    let path = std::env::temp_dir().join(format!("autonomous_mc_draw_{}.jsonl", std::process::id()));
    let header = LogHeader {
        schema: SCHEMA.into(),
        version: VERSION,
        seed: sc.seed,
        truth_rate_hz: sc.truth_rate_hz,
        duration_s: sc.duration(),
        scenario: serde_json::to_value(&sc).unwrap(),
    };
    let mut w = LogWriter::create(&path, &header).unwrap();
    let mut sim = Simulator::new(&sc, sc.seed, sc.duration(), sc.truth_rate_hz).unwrap();
    while sim.step(&mut |r| w.write(&r).map_err(|e| e.to_string())).unwrap() {}
    w.finish().unwrap();
    let mut p = Pipeline::new(cfg.pipeline.clone()).unwrap();
    let (mut truth, mut last) = (None, None);
    for rec in LogReader::open(&path).unwrap() {
        let rec = rec.unwrap();
        if let Record::Truth { nav, .. } = &rec {
            truth = Some(*nav);
        }
        let Some(input) = rec.input() else { continue };
        for o in p.push(input).outputs {
            if let (Output::Corrected(c), Some(t)) = (o, truth) {
                let r = nav_correction::model::EARTH_RADIUS_M;
                last = Some([nav_correction::measure::wrap_pi(c.lon_rad - t.lon_rad) * r * t.lat_rad.cos(), (c.lat_rad - t.lat_rad) * r]);
            }
        }
    }
    let _ = std::fs::remove_file(&path);
    let replayed = last.unwrap();
    eprintln!("draw {k}: Monte-Carlo {:?} m, replayed {replayed:?} m", mc.corrected.pos_en_m);
    for i in 0..2 {
        assert!((replayed[i] - mc.corrected.pos_en_m[i]).abs() < 1e-6, "{replayed:?} vs {:?}", mc.corrected.pos_en_m);
    }
}
