//! `navc evaluate` config handling: unknown keys and bad values name their key path; the CLI
//! exits with code 2 and writes nothing to stdout.

use nav_correction::evaluate::EvalConfig;
use std::process::Command;

const GOOD: &str = "
seed: 1
model: { kind: channel3 }
runs: 2
steps: 20
rmse_range: [5, 20]
truth:
  noise_std: { accel: 2.7e-4, drift: 1.6e-7 }
  measurement_std: [0.83]
  initial_std: { dv: 1.0, phi: 2.0e-4, eps: 1.6e-7 }
estimators:
  - kind: jazwinski
    window: 5
";

fn err(text: &str) -> String {
    EvalConfig::from_yaml(text, "test.yaml").map(|_| ()).unwrap_err().to_string()
}

#[test]
fn good_config_parses() {
    let c = EvalConfig::from_yaml(GOOD, "good.yaml").unwrap();
    assert_eq!(c.seed, 1);
    assert_eq!(c.estimators.len(), 1);
}

#[test]
fn unknown_keys_name_their_path() {
    let e = err(&GOOD.replace("runs: 2", "runs: 2\nrusn: 3"));
    assert!(e.contains("rusn"), "{e}");
    let e = err(&GOOD.replace("measurement_std: [0.83]", "measurement_std: [0.83]\n  extra: 1"));
    assert!(e.contains("truth") && e.contains("extra"), "{e}");
    let e = err(&GOOD.replace("    window: 5", "    window: 5\n    widnow: 3"));
    assert!(e.contains("estimators[0]") || e.contains("estimators"), "{e}");
    assert!(e.contains("widnow"), "{e}");
    let e = err(&GOOD.replace("model: { kind: channel3 }", "model: { kind: channel3, gravity: 9.8 }"));
    assert!(e.contains("model") && e.contains("gravity"), "{e}");
}

#[test]
fn bad_values_name_their_path() {
    assert!(err(&GOOD.replace("rmse_range: [5, 20]", "rmse_range: [5, 200]")).contains("rmse_range"));
    assert!(err(&GOOD.replace("measurement_std: [0.83]", "measurement_std: [-1.0]")).contains("truth.measurement_std[0]"));
    assert!(err(&GOOD.replace("    window: 5", "    window: 0")).contains("estimators[0].window"));
    assert!(err(&GOOD.replace("seed: 1", "seed: -4")).contains("seed"));
    assert!(err(&GOOD.replace("dv: 1.0", "dv: .nan")).contains("truth.initial_std.dv"));
    assert!(err("runs: 3").contains("seed") || err("runs: 3").contains("missing"));
}

#[test]
fn model_mismatch_names_the_key() {
    let cfg = EvalConfig::from_yaml(&GOOD.replace("accel: 2.7e-4,", "acel: 2.7e-4,"), "t.yaml").unwrap();
    let e = nav_correction::evaluate::evaluate(&cfg, 1).unwrap_err().to_string();
    assert!(e.contains("truth.noise_std.accel"), "{e}");
}

#[test]
fn cli_exits_2_on_bad_config() {
    let dir = std::env::temp_dir().join(format!("navc_cfg_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.yaml");
    std::fs::write(&bad, GOOD.replace("runs: 2", "runs: 2\nbogus: 1")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_navc")).args(["evaluate", "--config"]).arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("bogus"), "{stderr}");
    let good = dir.join("good.yaml");
    std::fs::write(&good, GOOD).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_navc")).args(["evaluate", "--json", "--config"]).arg(&good).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let e = &v["estimators"][0];
    for k in ["name", "knows_q", "knows_r", "rmse", "nees_mean", "half_std_step", "params"] {
        assert!(!e[k].is_null(), "missing {k}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
