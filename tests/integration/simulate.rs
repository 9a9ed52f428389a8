//! `navc simulate` end to end — determinism, placement of outages, the vibration drift in
//! the log, and bad input (exit code 2, the key path named, nothing written).

use nav_correction::sim::log::{LogReader, Record};
use nav_correction::sim::vibration::{systematic_drift_3_2_6, VibrationParams};
use std::path::{Path, PathBuf};
use std::process::Command;

fn scenario(name: &str) -> String {
    format!("{}/config/scenarios/{name}.yaml", env!("CARGO_MANIFEST_DIR"))
}

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("navc_sim_{tag}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn simulate(args: &[&str], out: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_navc")).arg("simulate").args(args).arg("--out").arg(out).output().unwrap()
}

#[test]
fn simulate_same_seed_same_bytes() {
    let d = tmpdir("golden");
    let (a, b, c) = (d.join("a.jsonl"), d.join("b.jsonl"), d.join("c.jsonl"));
    let sc = scenario("manoeuvres");
    for (out, seed) in [(&a, "7"), (&b, "7"), (&c, "8")] {
        let o = simulate(&["--scenario", &sc, "--duration", "120", "--seed", seed], out);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let (ba, bb, bc) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap(), std::fs::read(&c).unwrap());
    assert!(ba.len() > 100_000);
    assert_eq!(ba, bb, "same seed must give byte-identical logs");
    assert_ne!(ba, bc, "another seed must change the noise");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn gnss_outage_exactly_where_the_scenario_puts_it() {
    let d = tmpdir("outage");
    let out = d.join("o.jsonl");
    let o = simulate(&["--scenario", &scenario("gnss_outage"), "--rate", "20"], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let reader = LogReader::open(&out).unwrap();
    assert_eq!(reader.header().schema, "nav_correction.simlog");
    let (mut stamps, mut truth, mut ins, mut diss) = (Vec::new(), 0usize, 0usize, 0usize);
    for r in reader {
        match r.unwrap() {
            Record::GnssVelocity(v) => stamps.push(v.stamp_s),
            Record::Truth { .. } => truth += 1,
            Record::Ins(_) => ins += 1,
            Record::Diss(_) => diss += 1,
            _ => {}
        }
    }
    assert_eq!(truth, 5400 * 20);
    assert_eq!(ins, truth);
    assert_eq!(diss, 0, "DISS is disabled in this scenario");
    assert!(stamps.iter().all(|&t| !(3600.0..4800.0).contains(&t)), "a GNSS velocity stamped inside the outage");
    let has = |t: f64| stamps.iter().any(|&s| (s - t).abs() < 1e-9);
    assert!(has(3599.8) && has(4800.0) && !has(3600.0) && !has(4799.8), "outage edges");
    // 5 Hz everywhere else
    assert_eq!(stamps.len(), (5400 - 1200) * 5);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn vibration_drift_in_the_log_matches_3_2_6() {
    let d = tmpdir("vib");
    let out = d.join("v.jsonl");
    let o = simulate(&["--scenario", &scenario("vibration"), "--duration", "120"], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (mut sum, mut n) = (0.0, 0.0);
    for r in LogReader::open(&out).unwrap() {
        if let Record::Truth { nav, errors } = r.unwrap() {
            if nav.t_s > 10.0 {
                sum += errors.drift_rps[0];
                n += 1.0;
            }
        }
    }
    let p = VibrationParams { omega_rps: 10.0, moment_x_amplitude_nm: 0.05, moment_y_amplitude_nm: 0.05, ..Default::default() };
    let expect = systematic_drift_3_2_6(&p);
    let mean = sum / n;
    eprintln!("mean logged drift {mean:.4e} rad/s vs (3.2.6) {expect:.4e}");
    assert!((mean.abs() - expect).abs() / expect < 0.02, "{mean} vs {expect}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_scenarios_exit_2_name_the_key_and_write_nothing() {
    let d = tmpdir("bad");
    let base = std::fs::read_to_string(scenario("manoeuvres")).unwrap();
    let cases: Vec<(String, &str, Vec<&str>)> = vec![
        (base.replace("seed: 1002", "seed: 1002\nbogus_key: 3"), "bogus_key", vec![]),
        (base.replace("load_factor: 6.0", "load_factor: 12.0"), "segments[9].load_factor", vec![]),
        (base.replace("speed_mps: 220.0", "speed_mps: fast"), "start.speed_mps", vec![]),
        (base.replace("rate_hz: 10.0, latency_s: 0.05", "rate_hz: 11.0, latency_s: 0.05"), "sensors.gnss_velocity.rate_hz", vec![]),
        (base.clone(), "duration_s", vec!["--duration=-5"]),
    ];
    for (i, (text, key, extra)) in cases.iter().enumerate() {
        let sc = d.join(format!("s{i}.yaml"));
        std::fs::write(&sc, text).unwrap();
        let out = d.join(format!("o{i}.jsonl"));
        let mut args = vec!["--scenario", sc.to_str().unwrap()];
        args.extend(extra.iter().copied());
        let o = simulate(&args, &out);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "case {i}: {stderr}");
        assert!(stderr.contains(key), "case {i}: `{key}` not named in: {stderr}");
        assert!(!out.exists(), "case {i}: output written");
        assert!(
            std::fs::read_dir(&d).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().ends_with(".partial")),
            "case {i}: partial file left"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}
