//! Each message struct's ROS 2 type name and `.msg` definition: what a bag's schema (`ros2msg`)
//! carries, and the check that a bag's schema is the layout this build decodes.

use super::lifecycle::TransitionEvent;
use super::msg::*;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// A message struct with its ROS 2 type (`pkg/msg/Type`).
pub trait RosMessage: Serialize + DeserializeOwned {
    const TYPE_NAME: &'static str;
}

macro_rules! ros_messages {
    ($($t:ty => $name:literal),* $(,)?) => {
        $(impl RosMessage for $t {
            const TYPE_NAME: &'static str = $name;
        })*
    };
}

ros_messages!(
    InsSolution => "nav_correction_msgs/msg/InsSolution",
    PrecessionAngles => "nav_correction_msgs/msg/PrecessionAngles",
    DopplerVelocity => "nav_correction_msgs/msg/DopplerVelocity",
    CorrectedNavigation => "nav_correction_msgs/msg/CorrectedNavigation",
    ErrorEstimate => "nav_correction_msgs/msg/ErrorEstimate",
    SimTruth => "nav_correction_msgs/msg/SimTruth",
    TwistWithCovarianceStamped => "geometry_msgs/msg/TwistWithCovarianceStamped",
    NavSatFix => "sensor_msgs/msg/NavSatFix",
    Odometry => "nav_msgs/msg/Odometry",
    DiagnosticArray => "diagnostic_msgs/msg/DiagnosticArray",
    Clock => "rosgraph_msgs/msg/Clock",
    Log => "rcl_interfaces/msg/Log",
    StringMsg => "std_msgs/msg/String",
    TFMessage => "tf2_msgs/msg/TFMessage",
    TransitionEvent => "lifecycle_msgs/msg/TransitionEvent",
);

/// Every type's `.msg` text: ours from `msg/`, the standard ones as Jazzy installs them
/// (`msg/standard/`, copied from the Jazzy wheels).
const DEFINITIONS: &[(&str, &str)] = &[
    ("nav_correction_msgs/msg/InsSolution", include_str!("../../msg/InsSolution.msg")),
    ("nav_correction_msgs/msg/PrecessionAngles", include_str!("../../msg/PrecessionAngles.msg")),
    ("nav_correction_msgs/msg/DopplerVelocity", include_str!("../../msg/DopplerVelocity.msg")),
    ("nav_correction_msgs/msg/CorrectedNavigation", include_str!("../../msg/CorrectedNavigation.msg")),
    ("nav_correction_msgs/msg/ErrorEstimate", include_str!("../../msg/ErrorEstimate.msg")),
    ("nav_correction_msgs/msg/SimTruth", include_str!("../../msg/SimTruth.msg")),
    ("builtin_interfaces/msg/Time", include_str!("../../msg/standard/builtin_interfaces/msg/Time.msg")),
    ("std_msgs/msg/Header", include_str!("../../msg/standard/std_msgs/msg/Header.msg")),
    ("std_msgs/msg/String", include_str!("../../msg/standard/std_msgs/msg/String.msg")),
    ("geometry_msgs/msg/Vector3", include_str!("../../msg/standard/geometry_msgs/msg/Vector3.msg")),
    ("geometry_msgs/msg/Point", include_str!("../../msg/standard/geometry_msgs/msg/Point.msg")),
    ("geometry_msgs/msg/Quaternion", include_str!("../../msg/standard/geometry_msgs/msg/Quaternion.msg")),
    ("geometry_msgs/msg/Pose", include_str!("../../msg/standard/geometry_msgs/msg/Pose.msg")),
    ("geometry_msgs/msg/PoseWithCovariance", include_str!("../../msg/standard/geometry_msgs/msg/PoseWithCovariance.msg")),
    ("geometry_msgs/msg/Twist", include_str!("../../msg/standard/geometry_msgs/msg/Twist.msg")),
    ("geometry_msgs/msg/TwistWithCovariance", include_str!("../../msg/standard/geometry_msgs/msg/TwistWithCovariance.msg")),
    ("geometry_msgs/msg/TwistWithCovarianceStamped", include_str!("../../msg/standard/geometry_msgs/msg/TwistWithCovarianceStamped.msg")),
    ("nav_msgs/msg/Odometry", include_str!("../../msg/standard/nav_msgs/msg/Odometry.msg")),
    ("sensor_msgs/msg/NavSatStatus", include_str!("../../msg/standard/sensor_msgs/msg/NavSatStatus.msg")),
    ("sensor_msgs/msg/NavSatFix", include_str!("../../msg/standard/sensor_msgs/msg/NavSatFix.msg")),
    ("diagnostic_msgs/msg/KeyValue", include_str!("../../msg/standard/diagnostic_msgs/msg/KeyValue.msg")),
    ("diagnostic_msgs/msg/DiagnosticStatus", include_str!("../../msg/standard/diagnostic_msgs/msg/DiagnosticStatus.msg")),
    ("diagnostic_msgs/msg/DiagnosticArray", include_str!("../../msg/standard/diagnostic_msgs/msg/DiagnosticArray.msg")),
    ("rosgraph_msgs/msg/Clock", include_str!("../../msg/standard/rosgraph_msgs/msg/Clock.msg")),
    ("rcl_interfaces/msg/Log", include_str!("../../msg/standard/rcl_interfaces/msg/Log.msg")),
    ("geometry_msgs/msg/Transform", include_str!("../../msg/standard/geometry_msgs/msg/Transform.msg")),
    ("geometry_msgs/msg/TransformStamped", include_str!("../../msg/standard/geometry_msgs/msg/TransformStamped.msg")),
    ("tf2_msgs/msg/TFMessage", include_str!("../../msg/standard/tf2_msgs/msg/TFMessage.msg")),
    ("lifecycle_msgs/msg/State", include_str!("../../msg/standard/lifecycle_msgs/msg/State.msg")),
    ("lifecycle_msgs/msg/Transition", include_str!("../../msg/standard/lifecycle_msgs/msg/Transition.msg")),
    ("lifecycle_msgs/msg/TransitionDescription", include_str!("../../msg/standard/lifecycle_msgs/msg/TransitionDescription.msg")),
    ("lifecycle_msgs/msg/TransitionEvent", include_str!("../../msg/standard/lifecycle_msgs/msg/TransitionEvent.msg")),
    // a service (request, `---`, response): the node's `~/reset` ([`TriggerRequest`], [`TriggerResponse`])
    ("std_srvs/srv/Trigger", include_str!("../../msg/standard/std_srvs/srv/Trigger.srv")),
];

/// The `.msg` text of `type_name` (`pkg/msg/Type`).
pub fn definition(type_name: &str) -> Option<&'static str> {
    DEFINITIONS.iter().find(|(n, _)| *n == type_name).map(|(_, t)| *t)
}

/// One field of a definition: its type (nested types as `pkg/Type`, array suffix kept) and name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    pub type_name: String,
    pub name: String,
}

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "string",
    "wstring",
];

/// `pkg/msg/Type` → (`pkg`, `Type`).
fn split(type_name: &str) -> (&str, &str) {
    let mut it = type_name.split('/');
    let pkg = it.next().unwrap_or("");
    (pkg, it.next_back().unwrap_or(""))
}

/// A field's type written in `package`: nested types as `pkg/Type` (a bare `Header` is
/// std_msgs's, as rosidl reads it), bounds on strings dropped, array suffix kept.
fn resolve(ty: &str, package: &str) -> String {
    let (base, suffix) = match ty.find('[') {
        Some(i) => (&ty[..i], &ty[i..]),
        None => (ty, ""),
    };
    let base = base.split("<=").next().unwrap_or(base);
    let base = if PRIMITIVES.contains(&base) || base.contains('/') {
        base.replace("/msg/", "/")
    } else if base == "Header" {
        "std_msgs/Header".to_string()
    } else {
        format!("{package}/{base}")
    };
    format!("{base}{suffix}")
}

/// The fields of one `.msg` text of `package`: comments, blank lines and constants dropped,
/// default values ignored.
pub fn fields(text: &str, package: &str) -> Vec<Field> {
    let mut out = Vec::new();
    for line in text.lines() {
        let code = line.split('#').next().unwrap_or("").trim();
        let mut tokens = code.split_whitespace();
        let (Some(ty), Some(name)) = (tokens.next(), tokens.next()) else { continue };
        if name.contains('=') || tokens.next().is_some_and(|t| t.starts_with('=')) {
            continue; // a constant
        }
        out.push(Field { type_name: resolve(ty, package), name: name.to_string() });
    }
    out
}

/// Nested message types of `type_name`, depth first, each once (`pkg/msg/Type`).
fn dependencies(type_name: &str, out: &mut Vec<String>) {
    let Some(text) = definition(type_name) else { return };
    let (pkg, _) = split(type_name);
    for f in fields(text, pkg) {
        let base = f.type_name.split('[').next().unwrap_or("").to_string();
        if let Some((p, t)) = base.split_once('/') {
            let full = format!("{p}/msg/{t}");
            if !out.contains(&full) {
                out.push(full.clone());
                dependencies(&full, out);
            }
        }
    }
}

/// rosbag2's `ros2msg` schema text: the type's definition, then each nested type's after a line
/// of 80 `=` and `MSG: pkg/Type`.
pub fn full_definition(type_name: &str) -> Option<String> {
    let mut text = definition(type_name)?.trim_end().to_string();
    let mut deps = Vec::new();
    dependencies(type_name, &mut deps);
    for d in deps {
        let (pkg, t) = split(&d);
        let body = definition(&d)?;
        text.push_str(&format!("\n{}\nMSG: {pkg}/{t}\n{}", "=".repeat(80), body.trim_end()));
    }
    text.push('\n');
    Some(text)
}

/// The sections of a `ros2msg` schema: (type as `pkg/Type`, its text); the first is `type_name`'s.
fn sections<'a>(type_name: &str, schema: &'a str) -> Vec<(String, &'a str)> {
    let (pkg, t) = split(type_name);
    let mut out = Vec::new();
    let mut current = format!("{pkg}/{t}");
    let mut start = 0;
    let mut pos = 0;
    for line in schema.split_inclusive('\n') {
        let l = line.trim_end();
        if l.len() >= 3 && l.chars().all(|c| c == '=') {
            out.push((current.clone(), &schema[start..pos]));
            start = pos + line.len();
        } else if let Some(name) = l.strip_prefix("MSG: ") {
            current = name.trim().replace("/msg/", "/");
            start = pos + line.len();
        }
        pos += line.len();
    }
    out.push((current, &schema[start..]));
    out
}

/// Whether a bag's `ros2msg` schema for `type_name` lays out the fields this build decodes: the
/// type's own fields and those of every nested type the schema spells out, by type and name.
/// The error says which field differs.
pub fn check_schema(type_name: &str, schema: &str) -> Result<(), String> {
    let mut wanted = vec![type_name.to_string()];
    dependencies(type_name, &mut wanted);
    let given = sections(type_name, schema);
    for w in &wanted {
        let (pkg, t) = split(w);
        let key = format!("{pkg}/{t}");
        let Some((_, text)) = given.iter().find(|(k, _)| *k == key) else {
            if w == type_name {
                return Err(format!("the schema has no section for {key}"));
            }
            continue; // a nested type the schema does not spell out: nothing to compare
        };
        let ours = fields(definition(w).unwrap_or(""), pkg);
        let theirs = fields(text, pkg);
        if ours != theirs {
            let i = ours.iter().zip(&theirs).position(|(a, b)| a != b).unwrap_or(ours.len().min(theirs.len()));
            let show = |f: Option<&Field>| f.map(|f| format!("`{} {}`", f.type_name, f.name)).unwrap_or_else(|| "nothing".into());
            return Err(format!(
                "{key}: field {} is {} in the bag, {} in this build ({} fields there, {} here)",
                i + 1,
                show(theirs.get(i)),
                show(ours.get(i)),
                theirs.len(),
                ours.len()
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_message_struct_has_a_definition_with_all_its_nested_types() {
        for name in [
            InsSolution::TYPE_NAME,
            PrecessionAngles::TYPE_NAME,
            DopplerVelocity::TYPE_NAME,
            CorrectedNavigation::TYPE_NAME,
            ErrorEstimate::TYPE_NAME,
            SimTruth::TYPE_NAME,
            TwistWithCovarianceStamped::TYPE_NAME,
            NavSatFix::TYPE_NAME,
            Odometry::TYPE_NAME,
            DiagnosticArray::TYPE_NAME,
            Clock::TYPE_NAME,
            Log::TYPE_NAME,
            StringMsg::TYPE_NAME,
            TFMessage::TYPE_NAME,
            TransitionEvent::TYPE_NAME,
        ] {
            let full = full_definition(name).unwrap_or_else(|| panic!("{name}: a nested type has no definition"));
            assert!(check_schema(name, &full).is_ok(), "{name}: its own schema must pass");
        }
    }

    #[test]
    fn full_definition_spells_out_nested_types_as_rosbag2_does() {
        let d = full_definition("nav_msgs/msg/Odometry").unwrap();
        for section in [
            "MSG: std_msgs/Header",
            "MSG: builtin_interfaces/Time",
            "MSG: geometry_msgs/PoseWithCovariance",
            "MSG: geometry_msgs/Quaternion",
        ] {
            assert!(d.contains(section), "{section} missing");
        }
        assert_eq!(d.matches("MSG: geometry_msgs/Vector3").count(), 1, "each nested type once");
        assert!(d.contains(&format!("\n{}\nMSG: ", "=".repeat(80))));
    }

    #[test]
    fn fields_skip_comments_constants_and_defaults_and_resolve_package_relative_types() {
        let f =
            fields("# c\nuint8 OK=0\nint8 A = 1\nHeader header\nVector3 v  # x\nfloat64[36] c\nstring<=8 s\nint32 x 5\n", "geometry_msgs");
        let got: Vec<(&str, &str)> = f.iter().map(|f| (f.type_name.as_str(), f.name.as_str())).collect();
        assert_eq!(
            got,
            [("std_msgs/Header", "header"), ("geometry_msgs/Vector3", "v"), ("float64[36]", "c"), ("string", "s"), ("int32", "x")]
        );
    }

    #[test]
    fn a_schema_with_a_renamed_or_missing_field_is_refused_naming_it() {
        let full = full_definition(InsSolution::TYPE_NAME).unwrap();
        let renamed = full.replacen("float64 altitude", "float64 alt", 1);
        let e = check_schema(InsSolution::TYPE_NAME, &renamed).unwrap_err();
        assert!(e.contains("field 4") && e.contains("`float64 alt`") && e.contains("`float64 altitude`"), "{e}");
        let nested = full.replacen("float64 z", "float32 z", 1);
        let e = check_schema(InsSolution::TYPE_NAME, &nested).unwrap_err();
        assert!(e.contains("geometry_msgs/Vector3"), "{e}");
        // comments and whitespace are not layout
        let commented = full.replace("# rad", "# radians, REP-103");
        assert!(check_schema(InsSolution::TYPE_NAME, &commented).is_ok());
    }
}
