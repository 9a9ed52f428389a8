//! Every `msg/*.msg` matches its Rust struct field by field (names, order, kinds), and no
//! field name is a Python keyword (rosidl's Python generator breaks on them).

use nav_correction::wire::msg::*;
use serde::Serialize;

const PY_KEYWORDS: &[&str] = &[
    "False", "None", "True", "and", "as", "assert", "async", "await", "break", "class", "continue", "def", "del", "elif", "else", "except",
    "finally", "for", "from", "global", "if", "import", "in", "is", "lambda", "nonlocal", "not", "or", "pass", "raise", "return", "try",
    "while", "with", "yield",
];

/// (type, name) of each field of a .msg file (constants and comments skipped).
fn msg_fields(name: &str) -> Vec<(String, String)> {
    let path = format!("{}/msg/{name}.msg", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .map(|l| l.split('#').next().unwrap().trim())
        .filter(|l| !l.is_empty() && !l.contains('='))
        .map(|l| {
            let mut it = l.split_whitespace();
            (it.next().unwrap().to_string(), it.next().unwrap_or_else(|| panic!("{name}: `{l}`")).to_string())
        })
        .collect()
}

/// Top-level keys of a JSON object in serialisation (= declaration) order, with each value's kind.
fn json_fields<T: Serialize>(v: &T) -> Vec<(String, &'static str)> {
    let value = serde_json::to_value(v).unwrap();
    let text = serde_json::to_string(v).unwrap();
    let obj = value.as_object().unwrap();
    // keys in order: scan the text at depth 1
    let (mut depth, mut in_str, mut esc, mut key_next, mut cur, mut keys) = (0, false, false, false, String::new(), Vec::new());
    for ch in text.chars() {
        if in_str {
            if esc {
                esc = false;
            } else if ch == '\\' {
                esc = true;
            } else if ch == '"' {
                in_str = false;
                if key_next {
                    keys.push(cur.clone());
                    key_next = false;
                }
            } else if key_next {
                cur.push(ch);
            }
            continue;
        }
        match ch {
            '"' => {
                in_str = true;
                if depth == 1 && key_next {
                    cur.clear();
                }
            }
            '{' | '[' => {
                depth += 1;
                if depth == 1 {
                    key_next = true;
                }
            }
            '}' | ']' => depth -= 1,
            ',' if depth == 1 => key_next = true,
            ':' if depth == 1 => key_next = false,
            _ => {}
        }
    }
    keys.into_iter()
        .map(|k| {
            let kind = match &obj[&k] {
                serde_json::Value::Number(_) => "number",
                serde_json::Value::String(_) => "string",
                serde_json::Value::Bool(_) => "bool",
                serde_json::Value::Array(_) => "array",
                serde_json::Value::Object(_) => "object",
                serde_json::Value::Null => "null",
            };
            (k, kind)
        })
        .collect()
}

fn kind_of(msg_type: &str) -> &'static str {
    if msg_type.ends_with(']') {
        "array"
    } else if msg_type == "string" {
        "string"
    } else if msg_type == "bool" {
        "bool"
    } else if msg_type.contains('/') {
        "object"
    } else {
        "number"
    }
}

fn check<T: Serialize + Default>(name: &str) {
    let msg = msg_fields(name);
    let rust = json_fields(&T::default());
    let m: Vec<(&str, &str)> = msg.iter().map(|(t, n)| (n.as_str(), kind_of(t))).collect();
    let r: Vec<(&str, &str)> = rust.iter().map(|(n, k)| (n.as_str(), *k)).collect();
    assert_eq!(m, r, "{name}: .msg fields (left) vs Rust struct (right)");
    for (_, n) in &msg {
        assert!(!PY_KEYWORDS.contains(&n.as_str()), "{name}.{n} is a Python keyword");
    }
}

#[test]
fn msg_files_match_the_rust_structs() {
    check::<InsSolution>("InsSolution");
    check::<PrecessionAngles>("PrecessionAngles");
    check::<DopplerVelocity>("DopplerVelocity");
    check::<CorrectedNavigation>("CorrectedNavigation");
    check::<ErrorEstimate>("ErrorEstimate");
    check::<SimTruth>("SimTruth");
}

#[test]
fn every_msg_file_has_a_struct_and_the_cmake_lists_them_all() {
    let dir = format!("{}/msg", env!("CARGO_MANIFEST_DIR"));
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().to_string()))
        .filter(|n| n.ends_with(".msg"))
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["CorrectedNavigation.msg", "DopplerVelocity.msg", "ErrorEstimate.msg", "InsSolution.msg", "PrecessionAngles.msg", "SimTruth.msg"]
    );
    let cmake = std::fs::read_to_string(format!("{dir}/package/CMakeLists.txt")).unwrap();
    for n in &names {
        assert!(cmake.contains(&format!("\"msg/{n}\"")), "CMakeLists.txt misses {n}");
    }
}
