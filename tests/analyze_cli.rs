//! Issue 5: `navc analyze` from the command line — the I-11 example by default, tables and JSON,
//! and bad input as a clear error with exit code 2.

use std::process::Command;

fn navc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_navc")).args(args).output().expect("run navc")
}

#[test]
fn issue5_channel3_defaults_are_the_i11_example() {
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
fn issue5_tables_for_every_model_and_lqr() {
    for model in ["channel3", "test4", "platform8", "platform10"] {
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
fn issue5_bad_input_exits_2_with_a_message() {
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
