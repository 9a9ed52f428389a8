//! `navc analyze` from the command line (issue 5) — the I-11 example by default, tables and JSON,
//! and bad input as a clear error with exit code 2.

use std::process::Command;

fn navc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_navc")).args(args).output().expect("run navc")
}

#[test]
fn analyze_observability_defaults_to_the_i11_example_on_channel3() {
    let out = navc(&["analyze", "observability", "--model", "channel3", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let text = v.to_string();
    // λ₂ = 6.93e-3, λ₃ = 5.76e-6 somewhere in the degrees (DIGEST §9)
    let find = |want: f64, tol: f64| {
        fn walk(v: &serde_json::Value, want: f64, tol: f64) -> bool {
            match v {
                serde_json::Value::Number(n) => n.as_f64().is_some_and(|x| (x - want).abs() <= tol * want),
                serde_json::Value::Array(a) => a.iter().any(|x| walk(x, want, tol)),
                serde_json::Value::Object(o) => o.values().any(|x| walk(x, want, tol)),
                _ => false,
            }
        }
        walk(&v, want, tol)
    };
    assert!(find(6.929e-3, 1e-3) && find(5.7635e-6, 1e-3), "I-11 degrees not in the output: {text}");
}

#[test]
fn analyze_prints_tables_for_every_model_and_lqr_json() {
    for model in ["channel3", "test4", "platform8", "platform10", "platform14"] {
        let out = navc(&["analyze", "observability", "--model", model]);
        assert!(out.status.success(), "{model}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(String::from_utf8_lossy(&out.stdout).contains("rank"), "{model}: no rank in the table");
        let out = navc(&["analyze", "controllability", "--model", model]);
        assert!(out.status.success(), "{model} controllability: {}", String::from_utf8_lossy(&out.stderr));
    }
    let out = navc(&["analyze", "lqr", "--model", "lateral", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice::<serde_json::Value>(&out.stdout).expect("lqr JSON");
}

#[test]
fn analyze_bad_input_exits_2_with_a_message() {
    for args in [
        &["analyze", "observability", "--model", "nonsense"][..],
        &["analyze", "observability", "--model", "channel3", "--lat-deg", "nan"][..],
        &["analyze", "lqr", "--system", "/nonexistent.json"][..],
    ] {
        let out = navc(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(!out.stderr.is_empty(), "{args:?}: no message");
    }
}

// ---------------------------------------------------------------------------------------------
// issue 10: the autonomous measurement model of the precession-angle pick-offs (docs/analysis.md,
// "Autonomous measurement model (precession angles)")

/// `navc analyze observability --json` in the autonomous scenario's level flight (55.75°, 200 m/s
/// east) with the extra arguments.
fn autonomous_obs(extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["analyze", "observability", "--json", "--lat-deg", "55.75", "--speed-east", "200"];
    args.extend_from_slice(extra);
    let out = navc(&args);
    assert!(out.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

fn f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

/// Distance of the raw-unit direction `dir` (state name → component) from the Kalman test's
/// numerical null space, both in the test's scaled coordinates with `dir` at unit length:
/// 0 = unobservable, 1 = orthogonal to every unobservable direction.
fn distance_from_null_space(v: &serde_json::Value, dir: &[(&str, f64)]) -> f64 {
    let states: Vec<&str> = v["states"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    let k = &v["kalman"];
    let scale = f64s(&k["scale"]);
    let mut x = vec![0.0; states.len()];
    for (name, val) in dir {
        let i = states.iter().position(|s| s == name).unwrap_or_else(|| panic!("no state {name}"));
        x[i] = val / scale[i];
    }
    let norm = x.iter().map(|a| a * a).sum::<f64>().sqrt();
    x.iter_mut().for_each(|a| *a /= norm);
    let mut r = x.clone();
    for w in k["weak_directions"].as_array().unwrap().iter().filter(|w| w["below_tolerance"].as_bool().unwrap()) {
        let b = f64s(&w["scaled_direction"]); // orthonormal (right singular vectors)
        let c: f64 = b.iter().zip(&x).map(|(p, q)| p * q).sum();
        r.iter_mut().zip(&b).for_each(|(ri, bi)| *ri -= c * bi);
    }
    r.iter().map(|a| a * a).sum::<f64>().sqrt()
}

#[test]
fn pickoff_angle_changes_leave_azimuth_and_drift_combinations_unobservable() {
    // (b) the honest model: Θ_rec = Θ − c on platform14, random-constant drifts (μ = 0, as in the
    // autonomous scenario's truth)
    let b = autonomous_obs(&["--model", "platform14", "--measure", "pickoff", "--mu-per-s", "0"]);
    let measured: Vec<&str> = b["measured"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    assert_eq!(measured, ["alpha-ref_alpha", "beta-ref_beta", "psi-ref_psi"]);
    let h: Vec<Vec<f64>> = b["measurement_matrix"].as_array().unwrap().iter().map(f64s).collect();
    for (r, row) in h.iter().enumerate() {
        for (j, &x) in row.iter().enumerate() {
            let want = if j == 2 + r {
                1.0
            } else if j == 11 + r {
                -1.0
            } else {
                0.0
            };
            assert_eq!(x, want, "H[{r}][{j}]");
        }
    }
    assert_eq!((b["kalman"]["n"].as_u64(), b["kalman"]["rank"].as_u64()), (Some(14), Some(9)), "rank of (b)");
    assert_eq!(b["cramer"]["rank"].as_u64(), Some(9), "Cramer agrees");
    assert!(b["degree"].is_null() && b["degree_error"].as_str().unwrap().contains("not observable"));
    // the absolute azimuth, its reference and the east drift that holds it still: ψ̇ = 0 needs
    // ε_x = ω_N ψ (T65's ψ–εx ambiguity), and z = ψ − c_ψ stays 0
    let w_n = b["segments"][0]["conditions"]["rate_north_rps"].as_f64().unwrap();
    let azimuth = [("psi", 1.0), ("ex", w_n), ("ref_psi", 1.0)];
    let d = distance_from_null_space(&b, &azimuth);
    assert!(d < 1e-6, "ψ–εx–c_ψ is not in the null space of (b): distance {d:.3e}");
    // … and the command names it as one combination of exactly those three states
    let states: Vec<&str> = b["states"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    let basis: Vec<Vec<f64>> = b["kalman_null_basis"].as_array().unwrap().iter().map(f64s).collect();
    assert_eq!(basis.len(), 5);
    let named = basis.iter().any(|v| {
        let nz: Vec<&str> = states.iter().zip(v).filter(|(_, x)| **x != 0.0).map(|(s, _)| *s).collect();
        nz == ["psi", "ex", "ref_psi"] && v[4] == 1.0 && (v[13] - 1.0).abs() < 1e-9 && (v[5] / w_n - 1.0).abs() < 1e-6
    });
    assert!(named, "no null-basis vector psi 1, ex ω_N, ref_psi 1: {basis:?}");
    for lone in ["dlon", "diss_k"] {
        assert!(distance_from_null_space(&b, &[(lone, 1.0)]) < 1e-9, "{lone} should be unobservable");
    }
    // the absolute tilt is observable through the Schuler loop even though only changes are measured
    let d = distance_from_null_space(&b, &[("beta", 1.0), ("ref_beta", 1.0)]);
    assert!(d > 0.99, "absolute β should be observable in (b): distance {d:.3}");

    // (a) the seed's assertion z = (α, β, ψ) on platform10: the azimuth combination is observable
    let a = autonomous_obs(&["--model", "platform10", "--measure", "alpha,beta,psi", "--mu-per-s", "0"]);
    assert_eq!((a["kalman"]["n"].as_u64(), a["kalman"]["rank"].as_u64()), (Some(10), Some(8)), "rank of (a)");
    let d = distance_from_null_space(&a, &[("psi", 1.0), ("ex", w_n)]);
    assert!(d > 0.99, "ψ–εx should be observable when ψ itself is measured: distance {d:.3}");
    assert!(distance_from_null_space(&a, &[("dlon", 1.0)]) < 1e-9);

    // the node's Markov drifts (μ = 0.01/min): (b) gains exactly three ranks, and they come from
    // the drift decay alone — their σ fall with μ (two ∝ μ, one ∝ μ²) while the rest stay
    let sv = |v: &serde_json::Value| f64s(&v["kalman"]["relative_singular_values"]);
    let bm = autonomous_obs(&["--model", "platform14", "--measure", "pickoff"]);
    let bm10 = autonomous_obs(&["--model", "platform14", "--measure", "pickoff", "--mu-per-s", "1.6667e-5"]);
    for v in [&bm, &bm10] {
        assert_eq!(v["kalman"]["rank"].as_u64(), Some(12));
        let basis: Vec<Vec<f64>> = v["kalman_null_basis"].as_array().unwrap().iter().map(f64s).collect();
        assert_eq!(basis.len(), 2, "null space = dlon, diss_k: {basis:?}");
    }
    let (s, s10) = (sv(&bm), sv(&bm10));
    assert!((s10[8] / s[8] - 1.0).abs() < 0.05, "σ₉ should not depend on μ: {} vs {}", s[8], s10[8]);
    for i in 9..12 {
        assert!(s[i] < 1e-3 && s10[i] < 0.15 * s[i], "σ{} should shrink with μ: {:.3e} → {:.3e}", i + 1, s[i], s10[i]);
    }
}

#[test]
fn pickoff_measurement_needs_the_reference_states() {
    let out = navc(&["analyze", "observability", "--model", "platform10", "--measure", "pickoff"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("platform14"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = navc(&["analyze", "observability", "--model", "platform14", "--measure", "alpha-alpha"]);
    assert_eq!(out.status.code(), Some(2));
    // the difference syntax is the same H as `pickoff`
    let a = navc(&["analyze", "observability", "--model", "platform14", "--measure", "pickoff", "--json"]);
    let b =
        navc(&["analyze", "observability", "--model", "platform14", "--measure", "alpha-ref_alpha,beta-ref_beta,psi-ref_psi", "--json"]);
    assert!(a.status.success() && b.status.success());
    assert_eq!(a.stdout, b.stdout);
}
