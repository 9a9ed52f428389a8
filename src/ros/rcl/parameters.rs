//! The node's parameters as ROS 2 sees them (`rcl_interfaces`): flat dotted names, typed values,
//! descriptors, the list/get/describe answers and the `/parameter_events` difference — pure, so
//! it is tested without DDS. The services that carry them are in `param_services`.
//!
//! Names are the flattened keys of the settings in force (`filter.jazwinski.window`), exactly the
//! leaves of `config/nav_correction_node.yaml`. A `null` option is one leaf of type NOT_SET; once
//! set, its fields appear as leaves of their own (and the null leaf is deleted).

use ros2_client::parameters::raw::{self, ParameterType};
use serde_yaml_ng::Value;
use std::collections::BTreeMap;

/// The annotated parameter file; its comments are the parameters' descriptions.
const ANNOTATED: &str = include_str!("../../../config/nav_correction_node.yaml");

/// Flatten a settings value into dotted leaves (a mapping's children; everything else a leaf).
pub fn flatten(v: &Value) -> BTreeMap<String, Value> {
    fn walk(prefix: &str, v: &Value, out: &mut BTreeMap<String, Value>) {
        match v {
            // an empty mapping is a leaf of its own, but not at the root (no parameters at all)
            Value::Mapping(m) if !m.is_empty() || prefix.is_empty() => {
                for (k, v) in m {
                    let k = match k {
                        Value::String(s) => s.clone(),
                        other => serde_yaml_ng::to_string(other).unwrap_or_default().trim().to_string(),
                    };
                    walk(&if prefix.is_empty() { k } else { format!("{prefix}.{k}") }, v, out);
                }
            }
            _ => {
                out.insert(prefix.to_string(), v.clone());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk("", v, &mut out);
    out
}

/// The ROS 2 type of a settings value (NOT_SET for null).
pub fn type_of(v: &Value) -> u8 {
    match v {
        Value::Null => ParameterType::NOT_SET,
        Value::Bool(_) => ParameterType::BOOL,
        Value::Number(n) if n.is_i64() || n.is_u64() => ParameterType::INTEGER,
        Value::Number(_) => ParameterType::DOUBLE,
        Value::String(_) => ParameterType::STRING,
        Value::Sequence(s) => {
            if s.is_empty() {
                ParameterType::DOUBLE_ARRAY
            } else if s.iter().all(|x| matches!(x, Value::Bool(_))) {
                ParameterType::BOOL_ARRAY
            } else if s.iter().all(|x| matches!(x, Value::Number(n) if n.is_i64() || n.is_u64())) {
                ParameterType::INTEGER_ARRAY
            } else if s.iter().all(|x| matches!(x, Value::Number(_))) {
                ParameterType::DOUBLE_ARRAY
            } else {
                ParameterType::STRING_ARRAY
            }
        }
        // a non-flattenable leaf (an empty mapping, a tagged value) travels as YAML text
        _ => ParameterType::STRING,
    }
}

fn blank(ptype: u8) -> raw::ParameterValue {
    raw::ParameterValue {
        ptype,
        boolean_value: false,
        int_value: 0,
        double_value: 0.0,
        string_value: String::new(),
        byte_array: vec![],
        bool_array: vec![],
        int_array: vec![],
        double_array: vec![],
        string_array: vec![],
    }
}

fn as_f64(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// A settings value as a ROS 2 parameter value.
pub fn to_ros(v: &Value) -> raw::ParameterValue {
    let t = type_of(v);
    let mut p = blank(t);
    match (t, v) {
        (ParameterType::BOOL, Value::Bool(b)) => p.boolean_value = *b,
        (ParameterType::INTEGER, Value::Number(n)) => {
            // a u64 beyond i64 does not occur in the settings; saturate rather than wrap
            p.int_value = n.as_i64().unwrap_or(i64::MAX)
        }
        (ParameterType::DOUBLE, _) => p.double_value = as_f64(v),
        (ParameterType::STRING, Value::String(s)) => p.string_value = s.clone(),
        (ParameterType::STRING, other) => p.string_value = serde_yaml_ng::to_string(other).unwrap_or_default().trim().to_string(),
        (ParameterType::BOOL_ARRAY, Value::Sequence(s)) => p.bool_array = s.iter().map(|x| x.as_bool().unwrap_or(false)).collect(),
        (ParameterType::INTEGER_ARRAY, Value::Sequence(s)) => p.int_array = s.iter().map(|x| x.as_i64().unwrap_or(i64::MAX)).collect(),
        (ParameterType::DOUBLE_ARRAY, Value::Sequence(s)) => p.double_array = s.iter().map(as_f64).collect(),
        (ParameterType::STRING_ARRAY, Value::Sequence(s)) => {
            p.string_array = s
                .iter()
                .map(|x| match x {
                    Value::String(s) => s.clone(),
                    other => serde_yaml_ng::to_string(other).unwrap_or_default().trim().to_string(),
                })
                .collect()
        }
        _ => {}
    }
    p
}

/// A ROS 2 parameter value as a settings value (validation happens later, on the whole set).
pub fn from_ros(p: &raw::ParameterValue) -> Result<Value, String> {
    Ok(match p.ptype {
        ParameterType::NOT_SET => Value::Null,
        ParameterType::BOOL => Value::Bool(p.boolean_value),
        ParameterType::INTEGER => Value::Number(p.int_value.into()),
        ParameterType::DOUBLE => Value::Number(p.double_value.into()),
        ParameterType::STRING => Value::String(p.string_value.clone()),
        ParameterType::BOOL_ARRAY => Value::Sequence(p.bool_array.iter().map(|b| Value::Bool(*b)).collect()),
        ParameterType::INTEGER_ARRAY => Value::Sequence(p.int_array.iter().map(|i| Value::Number((*i).into())).collect()),
        ParameterType::DOUBLE_ARRAY => Value::Sequence(p.double_array.iter().map(|d| Value::Number((*d).into())).collect()),
        ParameterType::STRING_ARRAY => Value::Sequence(p.string_array.iter().map(|s| Value::String(s.clone())).collect()),
        ParameterType::BYTE_ARRAY => return Err("byte arrays are not a type of any parameter of this node".into()),
        t => return Err(format!("unknown parameter type {t}")),
    })
}

/// `ListParameters` as rclcpp answers it: every name under one of `prefixes` (all when none), at
/// most `depth` separators below the prefix (0 = any depth); `prefixes` of the answer are the
/// distinct parents of the names returned.
pub fn list<'a>(names: impl Iterator<Item = &'a String>, prefixes: &[String], depth: u64) -> (Vec<String>, Vec<String>) {
    let seps = |s: &str| s.matches('.').count() as u64;
    let mut out = Vec::new();
    let mut parents: Vec<String> = Vec::new();
    for n in names {
        let all = prefixes.is_empty() && (depth == 0 || seps(n) < depth);
        let under = prefixes
            .iter()
            .any(|p| n == p || (n.starts_with(p.as_str()) && n[p.len()..].starts_with('.') && (depth == 0 || seps(&n[p.len()..]) < depth)));
        if all || under {
            out.push(n.clone());
            if let Some(i) = n.rfind('.') {
                let parent = n[..i].to_string();
                if !parents.contains(&parent) {
                    parents.push(parent);
                }
            }
        }
    }
    (out, parents)
}

/// Whether `name` may change while the node runs: only the estimation pipeline (`filter.*`),
/// and of it not `filter.gnss_fix.enabled`, which decides a subscription.
pub fn read_only_reason(name: &str) -> Option<String> {
    if !(name.starts_with("filter.") || name == "filter") {
        Some(format!("`{name}` is read-only while the node runs (only filter.* can change); restart the node with it"))
    } else if name == "filter.gnss_fix.enabled" || name.starts_with("filter.gnss_fix.enabled.") {
        Some(
            "`filter.gnss_fix.enabled` decides the subscription of /gnss/fix: read-only while the node runs; restart the node to change it"
                .into(),
        )
    } else {
        None
    }
}

/// Descriptions from the annotated parameter file: each key's trailing comment plus the comment
/// lines continuing it, by dotted name (without the `<node>.ros__parameters.` prefix).
pub fn descriptions() -> BTreeMap<String, String> {
    let mut d = parse_descriptions(ANNOTATED);
    // only present when set, so the annotated file shows it as a commented example
    d.insert(
        "qos_overrides".into(),
        "per-topic QoS, qos_overrides.<topic>.<subscription|publisher>.<reliability|durability|history|depth>; read-only while the node runs".into(),
    );
    d
}

/// platform_sim's descriptions, from its annotated parameter file.
pub fn sim_descriptions() -> BTreeMap<String, String> {
    parse_descriptions(include_str!("../../../config/platform_sim.yaml"))
}

fn parse_descriptions(text: &str) -> BTreeMap<String, String> {
    let mut out: BTreeMap<String, String> = BTreeMap::new();
    let mut stack: Vec<(usize, String)> = Vec::new();
    let mut last: Option<(usize, String)> = None;
    for line in text.lines() {
        let body = line.trim_start();
        let indent = line.len() - body.len();
        if body.is_empty() {
            continue;
        }
        if let Some(c) = body.strip_prefix('#') {
            // a comment line indented past the last key continues its description
            if let Some((ind, name)) = &last {
                if indent > *ind {
                    let d = out.entry(name.clone()).or_default();
                    if !d.is_empty() {
                        d.push(' ');
                    }
                    d.push_str(c.trim());
                }
            }
            continue;
        }
        let Some(colon) = body.find(':') else { continue };
        let key = body[..colon].trim().trim_matches('"').to_string();
        let rest = &body[colon + 1..];
        let comment = rest
            .find(" #")
            .map(|i| rest[i + 2..].trim().to_string())
            .or_else(|| rest.trim_start().strip_prefix('#').map(|c| c.trim().to_string()));
        while stack.last().is_some_and(|(i, _)| *i >= indent) {
            stack.pop();
        }
        stack.push((indent, key));
        let full: Vec<&str> = stack.iter().map(|(_, k)| k.as_str()).collect();
        // drop `<node>.ros__parameters`
        let name = match full.iter().position(|k| *k == "ros__parameters") {
            Some(i) => full[i + 1..].join("."),
            None => continue,
        };
        if name.is_empty() {
            continue;
        }
        if let Some(c) = comment {
            out.insert(name.clone(), c);
        }
        last = Some((indent, name));
    }
    out
}

/// The description of `name`: its own, else its nearest described parent's.
pub fn describe_text(descriptions: &BTreeMap<String, String>, name: &str) -> String {
    let mut n = name;
    loop {
        if let Some(d) = descriptions.get(n) {
            return d.clone();
        }
        match n.rfind('.') {
            Some(i) => n = &n[..i],
            None => return String::new(),
        }
    }
}

/// The descriptor `ros2 param describe` shows.
pub fn descriptor(
    descriptions: &BTreeMap<String, String>,
    options: &[String],
    name: &str,
    value: Option<&Value>,
) -> raw::ParameterDescriptor {
    let ro = read_only_reason(name);
    raw::ParameterDescriptor {
        name: name.to_string(),
        r#type: value.map(type_of).unwrap_or(ParameterType::NOT_SET),
        description: describe_text(descriptions, name),
        additional_constraints: match (&ro, value) {
            (_, None) => "not a parameter of this node".into(),
            (Some(_), _) => "read-only while the node runs: set it in the parameter file or with -p at start".into(),
            (None, _) => "validated with every other parameter as a parameter file is; an invalid value is refused with the reason and changes nothing; the estimator is rebuilt from the running estimate".into(),
        },
        read_only: ro.is_some(),
        // an option is null or a mapping of fields; a null leaf may take any type validation accepts
        dynamic_typing: matches!(value, Some(Value::Null)) || options.iter().any(|o| o == name),
        floating_point_range: vec![],
        integer_range: vec![],
    }
}

/// A parameter request merged into the file/CLI parameters: a new key replaces every key it is a
/// parent or a child of (setting `a.b.n` on a null `a.b` replaces the null; setting `a.b` to null
/// drops `a.b.*`).
pub fn merge(params: &mut BTreeMap<String, Value>, changes: &BTreeMap<String, Value>) {
    for (k, v) in changes {
        params.retain(|p, _| {
            !(k.starts_with(p.as_str()) && k[p.len()..].starts_with('.')) && !(p.starts_with(k.as_str()) && p[k.len()..].starts_with('.'))
        });
        params.insert(k.clone(), v.clone());
    }
}

/// Whether a client may name `name` in a set: a parameter in force, a field of an option that is
/// unset now (`filter.adaptive.overload_window.n_min` while `…overload_window` is null), or an option
/// itself (`…overload_window`, to unset it again). Anything else is not a parameter of this node:
/// a group such as `filter.kalman` would otherwise replace a whole subtree.
pub fn settable(name: &str, in_force: &BTreeMap<String, Value>, options: &[String]) -> Result<(), String> {
    let under_null = in_force
        .iter()
        .any(|(k, v)| v.is_null() && name.len() > k.len() && name.starts_with(k.as_str()) && name[k.len()..].starts_with('.'));
    if in_force.contains_key(name) || under_null || options.iter().any(|o| o == name) {
        Ok(())
    } else {
        Err(format!("`{name}` is not a parameter of this node (list_parameters names them all)"))
    }
}

/// The options of a settings value: the leaves that are null by default.
pub fn options(defaults: &BTreeMap<String, Value>) -> Vec<String> {
    defaults.iter().filter(|(_, v)| v.is_null()).map(|(k, _)| k.clone()).collect()
}

/// A change as ROS 2 reports it on `/parameter_events`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Event {
    pub new: Vec<(String, Value)>,
    pub changed: Vec<(String, Value)>,
    pub deleted: Vec<(String, Value)>,
}

impl Event {
    pub fn is_empty(&self) -> bool {
        self.new.is_empty() && self.changed.is_empty() && self.deleted.is_empty()
    }
}

/// The difference between two flattened parameter sets.
pub fn diff(before: &BTreeMap<String, Value>, after: &BTreeMap<String, Value>) -> Event {
    let mut e = Event::default();
    for (k, v) in after {
        match before.get(k) {
            None => e.new.push((k.clone(), v.clone())),
            // set to NOT_SET: rclcpp reports it deleted
            Some(old) if old != v && v.is_null() => e.deleted.push((k.clone(), old.clone())),
            Some(old) if old != v => e.changed.push((k.clone(), v.clone())),
            _ => {}
        }
    }
    for (k, v) in before {
        if !after.contains_key(k) {
            e.deleted.push((k.clone(), v.clone()));
        }
    }
    e
}

/// A requested value against the one in force: an integer for a double parameter is taken as
/// that double (as `ros2 param set … 2` means), nothing else is converted.
pub fn coerce(current: Option<&Value>, requested: Value) -> Value {
    match (current, &requested) {
        (Some(Value::Number(c)), Value::Number(r)) if c.is_f64() && !r.is_f64() => Value::Number(r.as_f64().unwrap_or(f64::NAN).into()),
        _ => requested,
    }
}

/// Parameters one set request may carry, on every set path (`set_parameters`,
/// `set_parameters_atomically`, `~/parameter_request`): the whole request is validated together
/// and applied in one reconfiguration, so its cost is one merge and one validation of this many
/// entries plus one rebuild — bounded, and a 600-entry `ros2 param load` is served (issue 23).
pub const MAX_PARAMETERS_PER_REQUEST: usize = 1024;

/// The most text a `set_parameters` reply spends on its reasons, bytes. Measured here: RustDDS's
/// reply of 80 KB to a 1025-entry request never reached an rclpy client, one of 40 KB did (a
/// sample over one UDP datagram); with this budget a reply at [`MAX_PARAMETERS_PER_REQUEST`]
/// entries stays near 50 KB at most.
pub const REPLY_REASONS_BUDGET: usize = 24 * 1024;

/// The reasons of a `set_parameters` reply within [`REPLY_REASONS_BUDGET`]: in order, each in
/// full while the budget lasts, then "refused" or "not applied" alone (the first ones said why).
pub fn fit_reasons(results: Vec<(bool, String)>) -> Vec<(bool, String)> {
    let mut spent = 0;
    results
        .into_iter()
        .map(|(ok, why)| {
            spent += why.len();
            if spent <= REPLY_REASONS_BUDGET || why.is_empty() {
                (ok, why)
            } else {
                let short = if why.starts_with("not applied") { "not applied" } else { "refused (see the first entries)" };
                (ok, short.to_string())
            }
        })
        .collect()
}

/// The entries of a request that an error of the whole request is about: those it names in
/// backticks, exactly or as a parent or a field of the key it names (an option set field by field).
pub fn offending(names: &[String], error: &str) -> Vec<usize> {
    let keys: Vec<&str> = error.split('`').skip(1).step_by(2).collect();
    let related = |n: &str, k: &str| {
        n == k || (k.starts_with(n) && k[n.len()..].starts_with('.')) || (n.starts_with(k) && n[k.len()..].starts_with('.'))
    };
    (0..names.len()).filter(|&i| keys.iter().any(|k| related(&names[i], k))).collect()
}

/// The per-entry answer to a `set_parameters` request refused as a whole: each offending entry
/// (index, reason) with its reason, every other entry "not applied: <the first offending name>
/// refused" (what rclcpp answers for the rest of a refused request). With none identified, every
/// entry gets `whole` (a rule across several parameters).
pub fn refused_results(names: &[String], offending: &[(usize, String)], whole: &str) -> Vec<(bool, String)> {
    let Some((first, _)) = offending.first() else { return names.iter().map(|_| (false, whole.to_string())).collect() };
    let first = &names[*first];
    (0..names.len())
        .map(|i| match offending.iter().find(|(j, _)| *j == i) {
            Some((_, why)) => (false, why.clone()),
            None => (false, format!("not applied: `{first}` refused")),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::settings::NodeSettings;

    fn in_force() -> BTreeMap<String, Value> {
        flatten(&serde_yaml_ng::to_value(NodeSettings::default()).unwrap())
    }

    // See issue 12.
    #[test]
    fn names_are_the_leaves_of_the_annotated_file() {
        let mut file = BTreeMap::new();
        crate::params::file::params_from_file_text(ANNOTATED, "config/nav_correction_node.yaml", "/nav_correction_node", &mut file)
            .unwrap();
        let names: Vec<_> = in_force().into_keys().collect();
        let file_names: Vec<_> = file.keys().cloned().collect();
        assert_eq!(names, file_names);
        assert!(names.contains(&"filter.estimator".to_string()) && names.contains(&"filter.bank.bank.points".to_string()));
    }

    // See issue 12.
    #[test]
    fn every_parameter_has_a_description() {
        let d = descriptions();
        for n in in_force().keys() {
            assert!(!describe_text(&d, n).is_empty(), "{n} has no description");
        }
        assert!(
            describe_text(&d, "filter.estimator").starts_with("kalman | adaptive | jazwinski | bank"),
            "{}",
            describe_text(&d, "filter.estimator")
        );
        // a continuation comment line joins its key's description
        assert!(describe_text(&d, "qos_depth").contains("how long the node may stall"), "{}", describe_text(&d, "qos_depth"));
    }

    #[test]
    fn values_round_trip_with_their_ros_types() {
        for (v, t) in [
            (Value::Null, ParameterType::NOT_SET),
            (Value::Bool(true), ParameterType::BOOL),
            (Value::Number(42.into()), ParameterType::INTEGER),
            (Value::Number(0.25.into()), ParameterType::DOUBLE),
            (Value::String("jazwinski".into()), ParameterType::STRING),
            (Value::Sequence(vec![Value::Number(1.5.into()), Value::Number(2.into())]), ParameterType::DOUBLE_ARRAY),
            (Value::Sequence(vec![Value::String("a".into())]), ParameterType::STRING_ARRAY),
            (Value::Sequence(vec![Value::Number(3.into())]), ParameterType::INTEGER_ARRAY),
            (Value::Sequence(vec![Value::Bool(false)]), ParameterType::BOOL_ARRAY),
        ] {
            let p = to_ros(&v);
            assert_eq!(p.ptype, t, "{v:?}");
            let back = from_ros(&p).unwrap();
            if t == ParameterType::DOUBLE_ARRAY {
                assert_eq!(back, Value::Sequence(vec![Value::Number(1.5.into()), Value::Number(2.0.into())]));
            } else {
                assert_eq!(back, v);
            }
        }
        let mut p = to_ros(&Value::Null);
        p.ptype = ParameterType::BYTE_ARRAY;
        assert!(from_ros(&p).is_err());
        p.ptype = 77;
        assert!(from_ros(&p).unwrap_err().contains("77"));
    }

    #[test]
    fn list_follows_rclcpp() {
        let names: Vec<String> = ["a", "b.c", "b.d.e", "bb.x"].iter().map(|s| s.to_string()).collect();
        let (n, p) = list(names.iter(), &[], 0);
        assert_eq!(n, names);
        assert_eq!(p, vec!["b".to_string(), "b.d".into(), "bb".into()]);
        let (n, _) = list(names.iter(), &[], 1);
        assert_eq!(n, vec!["a".to_string()]);
        let (n, _) = list(names.iter(), &["b".into()], 0);
        assert_eq!(n, vec!["b.c".to_string(), "b.d.e".into()]);
        // rclcpp counts the separator after the prefix too: depth 1 under a prefix is nothing
        let (n, p) = list(names.iter(), &["b".into()], 2);
        assert_eq!((n, p), (vec!["b.c".to_string()], vec!["b".to_string()]));
        assert!(list(names.iter(), &["b".into()], 1).0.is_empty());
        let (n, _) = list(names.iter(), &["a".into()], 0);
        assert_eq!(n, vec!["a".to_string()]);
    }

    #[test]
    fn read_only_is_everything_but_the_pipeline() {
        assert!(read_only_reason("qos_depth").unwrap().contains("read-only"));
        assert!(read_only_reason("use_sim_time").is_some());
        assert!(read_only_reason("filterx").is_some());
        assert!(read_only_reason("filter.gnss_fix.enabled").is_some());
        assert!(read_only_reason("filter.estimator").is_none());
        assert!(read_only_reason("filter.gnss_fix.gate.probability").is_none());
        let d = descriptions();
        let f = in_force();
        let o = options(&f);
        assert!(descriptor(&d, &o, "qos_depth", f.get("qos_depth")).read_only);
        let e = descriptor(&d, &o, "filter.estimator", f.get("filter.estimator"));
        assert!(!e.read_only && e.r#type == ParameterType::STRING && !e.dynamic_typing);
        assert!(descriptor(&d, &o, "filter.adaptive.overload_window", f.get("filter.adaptive.overload_window")).dynamic_typing);
        assert_eq!(descriptor(&d, &o, "nope", None).r#type, ParameterType::NOT_SET);
    }

    #[test]
    fn merge_replaces_parents_and_children_and_diff_reports_it() {
        let mut p: BTreeMap<String, Value> = BTreeMap::new();
        p.insert("filter.adaptive.overload_window".into(), Value::Null);
        p.insert("filter.estimator".into(), Value::String("kalman".into()));
        let before = p.clone();
        let mut c = BTreeMap::new();
        c.insert("filter.adaptive.overload_window.n_min".to_string(), Value::Number(3.into()));
        merge(&mut p, &c);
        assert!(!p.contains_key("filter.adaptive.overload_window") && p.contains_key("filter.adaptive.overload_window.n_min"));
        let e = diff(&before, &p);
        assert_eq!(e.new.len(), 1);
        assert_eq!(e.deleted, vec![("filter.adaptive.overload_window".to_string(), Value::Null)]);
        let mut c = BTreeMap::new();
        c.insert("filter.adaptive.overload_window".to_string(), Value::Null);
        merge(&mut p, &c);
        assert_eq!(p, before);
        assert!(diff(&before, &p).is_empty());
    }

    // See issue 12.
    #[test]
    fn only_parameters_and_fields_of_unset_options_are_settable() {
        let f = in_force();
        let o = options(&f);
        assert!(o.contains(&"filter.adaptive.overload_window".to_string()), "{o:?}");
        assert!(settable("filter.estimator", &f, &o).is_ok());
        assert!(settable("filter.adaptive.overload_window.n_min", &f, &o).is_ok());
        assert!(settable("filter.adaptive.overload_window", &f, &o).is_ok());
        for bad in ["filter", "filter.kalman", "filter.gnss_velocity", "nope", "filter.estimator.x", "filter.adaptive.overload_windowx"] {
            let e = settable(bad, &f, &o).unwrap_err();
            assert!(e.contains(bad) && e.contains("not a parameter"), "{e}");
        }
    }

    // See issue 12.
    #[test]
    fn no_parameters_flatten_to_none() {
        assert!(flatten(&Value::Mapping(Default::default())).is_empty());
        let nested = crate::params::file::nest(&BTreeMap::new()).unwrap();
        assert!(flatten(&nested).is_empty());
        let one = BTreeMap::from([("a".to_string(), Value::Mapping(Default::default()))]);
        assert_eq!(flatten(&crate::params::file::nest(&one).unwrap()), one);
    }

    /// A group-valued `-p filter:="{estimator: jazwinski}"` keeps its members when another
    /// parameter of the group changes (the node merges into the flattened start-up parameters).
    // See issue 12.
    #[test]
    fn a_group_override_survives_a_set_of_its_sibling() {
        let group: Value = serde_yaml_ng::from_str("{estimator: jazwinski, jazwinski: {window: 30}}").unwrap();
        let start = BTreeMap::from([("filter".to_string(), group)]);
        let mut p = flatten(&crate::params::file::nest(&start).unwrap());
        merge(&mut p, &BTreeMap::from([("filter.kalman.q_scale".to_string(), Value::Number(2.0.into()))]));
        let s = NodeSettings::from_params(&p).unwrap();
        assert_eq!(s.filter.estimator, crate::estimate::EstimatorKind::Jazwinski);
        assert_eq!(s.filter.jazwinski.window, 30);
        assert_eq!(s.filter.kalman.q_scale, 2.0);
    }

    // See issue 12.
    #[test]
    fn unsetting_is_reported_deleted() {
        let before = BTreeMap::from([("a".to_string(), Value::Number(0.5.into()))]);
        let after = BTreeMap::from([("a".to_string(), Value::Null)]);
        let e = diff(&before, &after);
        assert_eq!(e.deleted, vec![("a".to_string(), Value::Number(0.5.into()))]);
        assert!(e.changed.is_empty() && e.new.is_empty());
    }

    #[test]
    fn an_integer_for_a_double_is_a_double() {
        let d = Value::Number(1.0.into());
        assert_eq!(coerce(Some(&d), Value::Number(2.into())), Value::Number(2.0.into()));
        let i = Value::Number(50.into());
        assert_eq!(coerce(Some(&i), Value::Number(2.5.into())), Value::Number(2.5.into()));
        assert_eq!(coerce(None, Value::Bool(true)), Value::Bool(true));
    }

    /// Issue 23: a refused set_parameters answers each entry: the offending one with its reason,
    /// the others "not applied".
    #[test]
    fn a_refused_request_names_the_offending_entries_and_not_applied_for_the_rest() {
        let names: Vec<String> =
            ["filter.kalman.q_scale", "filter.jazwinski.window", "filter.adaptive.overload_window"].map(String::from).to_vec();
        let e = "parameter `filter.jazwinski.window`: must be ≥ 1";
        assert_eq!(offending(&names, e), [1]);
        assert_eq!(offending(&names, "parameter `filter.adaptive.overload_window.n_min`: bad"), [2]);
        assert!(offending(&names, "`filter.diss` and more").is_empty());
        let r = refused_results(&names, &[(1, e.to_string())], e);
        assert_eq!(r[1], (false, e.to_string()));
        assert_eq!(r[0], (false, "not applied: `filter.jazwinski.window` refused".to_string()));
        assert_eq!(r[2], r[0]);
        assert!(refused_results(&names, &[], "across keys").iter().all(|x| x == &(false, "across keys".to_string())));
    }

    /// Issue 23: a reply over one datagram never reached the client; the reasons stay in budget.
    #[test]
    fn a_long_refusal_keeps_its_reasons_within_the_reply_budget() {
        let why = format!("parameter `filter.x`: {}", "y".repeat(60));
        let r = fit_reasons(vec![(false, why.clone()); MAX_PARAMETERS_PER_REQUEST + 1]);
        assert_eq!(r[0].1, why);
        assert!(r.iter().map(|x| x.1.len()).sum::<usize>() <= REPLY_REASONS_BUDGET + 32 * r.len());
        assert!(r.last().is_some_and(|x| x.1.starts_with("refused")));
        assert_eq!(fit_reasons(vec![(true, String::new()); 3]), vec![(true, String::new()); 3]);
    }
}

#[cfg(test)]
mod robustness {
    use super::*;
    use crate::params::settings::NodeSettings;
    use proptest::prelude::*;

    /// Any double of the pipeline set to NaN or ±∞ at run time is refused by the validation, so a
    /// `ros2 param set` can never put a non-finite number into the filter.
    // See issue 12.
    #[test]
    fn a_non_finite_double_is_refused_for_every_parameter() {
        let f = flatten(&serde_yaml_ng::to_value(NodeSettings::default()).unwrap());
        let mut accepted = vec![];
        let mut doubles = 0;
        for (name, v) in &f {
            if type_of(v) != ParameterType::DOUBLE {
                continue;
            }
            doubles += 1;
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut p = BTreeMap::new();
                merge(&mut p, &BTreeMap::from([(name.clone(), Value::Number(bad.into()))]));
                if NodeSettings::from_params(&p).is_ok() {
                    accepted.push(format!("{name}={bad}"));
                }
            }
        }
        assert!(doubles > 30, "only {doubles} double parameters");
        assert!(accepted.is_empty(), "non-finite values accepted: {accepted:?}");
    }

    fn value() -> impl Strategy<Value = raw::ParameterValue> {
        (0u8..12, any::<bool>(), any::<i64>(), any::<f64>(), ".{0,8}", proptest::collection::vec(any::<f64>(), 0..4)).prop_map(
            |(t, b, i, d, s, ds)| {
                let mut p = blank(t);
                p.boolean_value = b;
                p.int_value = i;
                p.double_value = d;
                p.string_value = s.clone();
                p.double_array = ds;
                p.string_array = vec![s];
                p
            },
        )
    }

    proptest! {
        /// Whatever a client sends: no panic, and a value that converts comes back with its type.
        #[test]
        fn any_parameter_value_converts_or_is_refused(p in value()) {
            if let Ok(v) = from_ros(&p) {
                let back = to_ros(&v);
                // an empty double array has no element type to keep; everything else keeps its type
                if !(p.ptype == ParameterType::DOUBLE_ARRAY || p.ptype == ParameterType::INTEGER_ARRAY || p.ptype == ParameterType::BOOL_ARRAY || p.ptype == ParameterType::STRING_ARRAY) {
                    prop_assert_eq!(back.ptype, p.ptype);
                }
            }
        }

        /// Any set of names and prefixes: list returns a subset of the names, and every name when
        /// asked for all.
        #[test]
        fn list_returns_only_known_names(names in proptest::collection::btree_set("[a-c]{1,2}(\\.[a-c]{1,2}){0,3}", 0..12),
                                         prefixes in proptest::collection::vec("[a-c.]{0,4}", 0..3), depth in 0u64..5) {
            let names: Vec<String> = names.into_iter().collect();
            let (got, parents) = list(names.iter(), &prefixes, depth);
            prop_assert!(got.iter().all(|n| names.contains(n)));
            prop_assert!(parents.iter().all(|p| got.iter().any(|n| n.starts_with(p.as_str()))));
            if prefixes.is_empty() && depth == 0 {
                prop_assert_eq!(got, names);
            }
        }
    }
}
