//! ROS 2 parameter files (`node_name:` / `/ns/node_name:` / `/**:` sections with
//! `ros__parameters:`) and `-p name:=value` arguments, resolved into one flat map of dotted
//! parameter names → YAML values, with rcl's node-name matching and topic-name resolution.
//!
//! Precedence is rcl's: parameter files in command-line order, then `-p` overrides in order (the
//! caller applies them in that order).

use super::ParamError;
use serde_yaml_ng::Value;
use std::collections::BTreeMap;

/// A `-p` value is a YAML scalar or flow collection, as with `ros2 run`.
pub fn parse_value(name: &str, text: &str) -> Result<Value, ParamError> {
    serde_yaml_ng::from_str::<Value>(text).map_err(|e| ParamError::Param { name: name.to_string(), why: e.to_string() })
}

/// `name:=text` split at the first `:=`, the name not empty.
pub fn assignment(s: &str) -> Option<(&str, &str)> {
    s.split_once(":=").filter(|(a, _)| !a.is_empty())
}

/// One `-p name:=value` argument (without the `-p`): the name and its value.
pub fn parse_override(arg: &str) -> Result<(String, Value), ParamError> {
    let (name, text) = assignment(arg).ok_or_else(|| ParamError::NotAssignment(arg.to_string()))?;
    Ok((name.to_string(), parse_value(name, text)?))
}

/// A node-name or namespace token: letters, digits and `_`, not starting with a digit.
pub fn valid_token(t: &str) -> bool {
    !t.is_empty() && !t.starts_with(|c: char| c.is_ascii_digit()) && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Fully qualified node name from namespace and name.
pub fn fqn(namespace: &str, name: &str) -> String {
    if namespace == "/" || namespace.is_empty() {
        format!("/{name}")
    } else {
        format!("{namespace}/{name}")
    }
}

/// The fully qualified name of a node given as `name`, `/name` or `/ns/name` (what `-r __node:=`
/// and `-r __ns:=` make of it).
pub fn node_fqn(given: &str) -> Result<String, ParamError> {
    let tokens: Vec<&str> = given.strip_prefix('/').unwrap_or(given).split('/').collect();
    if tokens.iter().all(|t| valid_token(t)) {
        Ok(format!("/{}", tokens.join("/")))
    } else {
        Err(ParamError::NodeName(given.to_string()))
    }
}

/// Resolve a topic name against a node's fully qualified name: `/abs` stays, `~/x` is under the
/// node, `rel` is under the node's namespace.
pub fn resolve(node_fqn: &str, name: &str) -> String {
    if name.starts_with('/') {
        return name.to_string();
    }
    if let Some(rest) = name.strip_prefix("~/") {
        return format!("{node_fqn}/{rest}");
    }
    let ns = node_fqn.rsplit_once('/').map(|(ns, _)| ns).unwrap_or("");
    format!("{ns}/{name}")
}

/// Does a parameter-file node key (`/**`, `/ns/*`, `name`, `/ns/name`) match `node_fqn`?
/// rcl's rules: a key without a leading `/` is absolute from the root; `*` matches one token,
/// `**` any number of tokens.
pub fn node_key_matches(key: &str, node_fqn: &str) -> bool {
    let key = if key.starts_with('/') { key.to_string() } else { format!("/{key}") };
    let pat: Vec<&str> = key[1..].split('/').collect();
    let name: Vec<&str> = node_fqn.trim_start_matches('/').split('/').collect();
    fn m(p: &[&str], n: &[&str]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => m(&p[1..], n) || (!n.is_empty() && m(p, &n[1..])),
            (Some(_), None) | (None, Some(_)) => false,
            (Some(&"*"), Some(_)) => m(&p[1..], &n[1..]),
            (Some(a), Some(b)) => a == b && m(&p[1..], &n[1..]),
        }
    }
    m(&pat, &name)
}

/// Nested mappings flattened into dotted names under `prefix`. An empty mapping below the root is
/// a value of its own (`overload_window: {}` turns the window on with its defaults), as in the
/// node's parameter table.
pub fn flatten(prefix: &str, v: &Value, out: &mut BTreeMap<String, Value>, path: &str) -> Result<(), ParamError> {
    match v {
        Value::Mapping(m) if !m.is_empty() || prefix.is_empty() => {
            for (k, v) in m {
                let k = k.as_str().ok_or_else(|| ParamError::ParamFile {
                    path: path.into(),
                    why: if prefix.is_empty() {
                        "non-string key at the top level".into()
                    } else {
                        format!("non-string key under `{prefix}`")
                    },
                })?;
                let name = if prefix.is_empty() { k.to_string() } else { format!("{prefix}.{k}") };
                flatten(&name, v, out, path)?;
            }
            Ok(())
        }
        _ => {
            out.insert(prefix.to_string(), v.clone());
            Ok(())
        }
    }
}

/// A parameter file's text as YAML; the error names the file.
pub fn parse_file(text: &str, path: &str) -> Result<Value, ParamError> {
    serde_yaml_ng::from_str(text).map_err(|e| ParamError::ParamFile { path: path.into(), why: e.to_string() })
}

/// Whether a `ros__parameters` key is anywhere in the document (the node's file shape).
pub fn has_ros_parameters(doc: &Value) -> bool {
    match doc {
        Value::Mapping(m) => m.iter().any(|(k, v)| k.as_str() == Some("ros__parameters") || has_ros_parameters(v)),
        Value::Tagged(t) => has_ros_parameters(&t.value),
        _ => false,
    }
}

/// One `key: {ros__parameters: …}` section of a parameter file, its key with namespaces joined
/// (`/fleet: {nav_correction_node: …}` is `/fleet/nav_correction_node`).
#[derive(Clone, Debug, PartialEq)]
pub struct Section<'a> {
    pub key: String,
    pub params: &'a Value,
}

/// Every section of a parsed parameter file, in file order.
pub fn sections<'a>(doc: &'a Value, path: &str) -> Result<Vec<Section<'a>>, ParamError> {
    let Value::Mapping(_) = doc else {
        return Err(ParamError::ParamFile { path: path.into(), why: "top level must map node names to `ros__parameters`".into() });
    };
    // keys may nest namespaces (`/ns: {node: {...}}`)
    fn walk<'a>(key: &str, v: &'a Value, path: &str, out: &mut Vec<Section<'a>>) -> Result<(), ParamError> {
        let Value::Mapping(m) = v else {
            return Err(ParamError::ParamFile { path: path.into(), why: format!("`{key}` must be a mapping with `ros__parameters`") });
        };
        for (k, v) in m {
            let k = k.as_str().ok_or_else(|| ParamError::ParamFile { path: path.into(), why: format!("non-string key under `{key}`") })?;
            if k == "ros__parameters" {
                out.push(Section { key: key.to_string(), params: v });
            } else {
                let sub =
                    if key.is_empty() { k.to_string() } else { format!("{}/{}", key.trim_end_matches('/'), k.trim_start_matches('/')) };
                walk(&sub, v, path, out)?;
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk("", doc, path, &mut out)?;
    Ok(out)
}

/// The parameters of the sections of `doc` that match `node_fqn` (every one, in file order) into
/// `out`; returns the keys of the matching sections.
pub fn params_from_doc(doc: &Value, path: &str, node_fqn: &str, out: &mut BTreeMap<String, Value>) -> Result<Vec<String>, ParamError> {
    let mut matched = Vec::new();
    for s in sections(doc, path)? {
        if !node_key_matches(&s.key, node_fqn) {
            continue;
        }
        if !matches!(s.params, Value::Mapping(_)) {
            return Err(ParamError::ParamFile { path: path.into(), why: format!("`{}.ros__parameters` must be a mapping", s.key) });
        }
        flatten("", s.params, out, path)?;
        matched.push(s.key);
    }
    Ok(matched)
}

/// Parameters a parameter file gives `node_fqn` (every matching section, in file order); returns
/// how many sections matched.
pub fn params_from_file_text(text: &str, path: &str, node_fqn: &str, out: &mut BTreeMap<String, Value>) -> Result<usize, ParamError> {
    Ok(params_from_doc(&parse_file(text, path)?, path, node_fqn, out)?.len())
}

/// Dotted names → nested mapping, for deserialising into a settings struct.
pub fn nest(params: &BTreeMap<String, Value>) -> Result<Value, ParamError> {
    let mut root = serde_yaml_ng::Mapping::new();
    for (name, v) in params {
        let parts: Vec<&str> = name.split('.').collect();
        let mut cur = &mut root;
        for (i, p) in parts.iter().enumerate() {
            let key = Value::String(p.to_string());
            if i + 1 == parts.len() {
                if cur.get(&key).is_some_and(|x| x.is_mapping()) {
                    return Err(ParamError::Param { name: name.clone(), why: "is a group of parameters, not a value".into() });
                }
                cur.insert(key, v.clone());
            } else {
                let e = cur.entry(key).or_insert_with(|| Value::Mapping(Default::default()));
                cur = match e {
                    Value::Mapping(m) => m,
                    _ => {
                        return Err(ParamError::Param {
                            name: name.clone(),
                            why: format!("`{}` is a value, not a group", parts[..=i].join(".")),
                        })
                    }
                };
            }
        }
    }
    Ok(Value::Mapping(root))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_keys_match_like_rcl() {
        assert!(node_key_matches("/**", "/a/b/node"));
        assert!(node_key_matches("node", "/node"));
        assert!(node_key_matches("/node", "/node"));
        assert!(!node_key_matches("node", "/ns/node"));
        assert!(node_key_matches("/ns/*", "/ns/node"));
        assert!(!node_key_matches("/ns/*", "/node"));
        assert!(node_key_matches("/**/node", "/a/b/node"));
        assert!(node_key_matches("/**/node", "/node"));
        assert!(!node_key_matches("/other", "/node"));
    }

    #[test]
    fn relative_and_private_names_resolve() {
        assert_eq!(resolve("/fleet/navc", "ins"), "/fleet/ins");
        assert_eq!(resolve("/fleet/navc", "~/cmd"), "/fleet/navc/cmd");
        assert_eq!(resolve("/navc", "ins"), "/ins");
        assert_eq!(resolve("/navc", "/a/b"), "/a/b");
    }

    #[test]
    fn parameter_files_flatten_and_namespaced_sections_match_their_node() {
        let text = "/**:\n  ros__parameters:\n    use_sim_time: true\n    qos_depth: 5\nnav_correction_node:\n  ros__parameters:\n    qos_depth: 7\n    filter:\n      estimator: bank\n      lateness_s: 0.3\n/fleet:\n  nav_correction_node:\n    ros__parameters:\n      qos_depth: 99\nother:\n  ros__parameters:\n    qos_depth: 1\n";
        let mut m = BTreeMap::new();
        assert_eq!(params_from_file_text(text, "t.yaml", "/nav_correction_node", &mut m).unwrap(), 2);
        assert_eq!(m["qos_depth"], Value::Number(7.into()));
        assert_eq!(m["filter.estimator"], Value::String("bank".into()));
        assert_eq!(m["use_sim_time"], Value::Bool(true));
        let mut m2 = BTreeMap::new();
        let doc = parse_file(text, "t.yaml").unwrap();
        assert_eq!(params_from_doc(&doc, "t.yaml", "/fleet/nav_correction_node", &mut m2).unwrap(), ["/**", "/fleet/nav_correction_node"]);
        assert_eq!(m2["qos_depth"], Value::Number(99.into()));
        let keys: Vec<String> = sections(&doc, "t.yaml").unwrap().into_iter().map(|s| s.key).collect();
        assert_eq!(keys, ["/**", "nav_correction_node", "/fleet/nav_correction_node", "other"]);
        let nested = nest(&m).unwrap();
        assert_eq!(nested["filter"]["lateness_s"], serde_yaml_ng::from_str::<Value>("0.3").unwrap());
    }

    /// issue 22: a file's `overload_window: {}` is kept (the window with its defaults), not dropped.
    #[test]
    fn an_empty_group_in_a_file_is_a_value_not_nothing() {
        let mut m = BTreeMap::new();
        params_from_file_text("/**:\n  ros__parameters:\n    filter:\n      jazwinski: {overload_window: {}}\n", "t.yaml", "/n", &mut m)
            .unwrap();
        assert_eq!(m["filter.jazwinski.overload_window"], Value::Mapping(Default::default()));
        assert_eq!(nest(&m).unwrap()["filter"]["jazwinski"]["overload_window"], Value::Mapping(Default::default()));
    }

    #[test]
    fn malformed_parameter_files_name_the_file() {
        let mut m = BTreeMap::new();
        for bad in ["- 1\n- 2\n", "n:\n  ros__parameters: 3\n", "n: [1\n", "n: 3\n", "n:\n  ros__parameters:\n    1: x\n"] {
            let e = params_from_file_text(bad, "l.yaml", "/n", &mut m).unwrap_err();
            assert!(matches!(&e, ParamError::ParamFile { path, .. } if path == "l.yaml"), "{bad:?}: {e}");
            assert!(e.to_string().starts_with("parameter file l.yaml: "), "{e}");
        }
        let mut clash = BTreeMap::new();
        clash.insert("filter".to_string(), Value::Bool(true));
        clash.insert("filter.estimator".to_string(), Value::String("bank".into()));
        let e = nest(&clash).unwrap_err();
        assert_eq!(e, ParamError::Param { name: "filter.estimator".into(), why: "`filter` is a value, not a group".into() });
    }

    #[test]
    fn the_node_file_shape_is_any_ros_parameters_key() {
        let node = parse_file("/fleet:\n  n:\n    ros__parameters: {a: 1}\n", "t").unwrap();
        assert!(has_ros_parameters(&node));
        let shorthand = parse_file("estimator: jazwinski\njazwinski: {window: 30}\n", "t").unwrap();
        assert!(!has_ros_parameters(&shorthand));
        assert!(!has_ros_parameters(&Value::Null));
    }

    #[test]
    fn overrides_parse_as_the_nodes_dash_p() {
        assert_eq!(parse_override("filter.estimator:=jazwinski").unwrap(), ("filter.estimator".into(), Value::String("jazwinski".into())));
        assert_eq!(parse_override("qos_depth:=20").unwrap().1, Value::Number(20.into()));
        assert_eq!(parse_override("a:=b:=c").unwrap(), ("a".into(), Value::String("b:=c".into())));
        assert_eq!(parse_override("w:=[/a, /b]").unwrap().1, serde_yaml_ng::from_str::<Value>("[/a, /b]").unwrap());
        assert_eq!(parse_override("x=1").unwrap_err().to_string(), "-p `x=1`: not of the form name:=value");
        assert!(matches!(parse_override(":=1"), Err(ParamError::NotAssignment(_))));
        assert!(matches!(parse_override("f:=[1"), Err(ParamError::Param { name, .. }) if name == "f"));
    }

    #[test]
    fn node_names_become_fully_qualified() {
        assert_eq!(node_fqn("nav_correction_node").unwrap(), "/nav_correction_node");
        assert_eq!(node_fqn("/fleet/a1/nav").unwrap(), "/fleet/a1/nav");
        assert_eq!(node_fqn("fleet/nav").unwrap(), "/fleet/nav");
        for bad in ["", "/", "9x", "a//b", "a/", "a-b"] {
            assert_eq!(node_fqn(bad), Err(ParamError::NodeName(bad.into())), "{bad:?}");
        }
        assert_eq!(fqn("/", "n"), "/n");
        assert_eq!(fqn("/ns", "n"), "/ns/n");
    }
}
