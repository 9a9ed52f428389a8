//! One line of a received-messages file (JSON Lines, what `scripts/demo_monitor.py` writes of
//! what it heard from the node): `{"topic": "/nav/corrected", "t_rx_ns": 123, "msg": {…}}`, the
//! message's fields named as in its `.msg`, deserialised straight into the [`crate::wire::msg`]
//! struct of the topic. JSON has no NaN: a `null` where a float belongs is read as NaN (the
//! writer writes NaN and ±∞ as `null`), so `ErrorEstimate.q_hat` of a filter without one survives.

use super::{Flight, ReportError};
use crate::wire::msg::{CorrectedNavigation, DiagnosticArray, ErrorEstimate, InsSolution, SimTruth};
use serde::de::{self, DeserializeSeed, IntoDeserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use serde_json::Value;
use thiserror::Error;

/// The topics a report reads, and their message types.
pub const TOPICS: [(&str, &str); 5] = [
    ("/nav/corrected", "nav_correction_msgs/CorrectedNavigation"),
    ("/nav/error_estimate", "nav_correction_msgs/ErrorEstimate"),
    ("/sim/truth", "nav_correction_msgs/SimTruth"),
    ("/ins/solution", "nav_correction_msgs/InsSolution"),
    ("/diagnostics", "diagnostic_msgs/DiagnosticArray"),
];

#[derive(Debug, Error)]
pub enum LineError {
    #[error("not a received-message line: {0}")]
    Json(#[from] serde_json::Error),
    #[error("topic {topic}: the message does not fit {msg_type}: {error}")]
    Message { topic: String, msg_type: &'static str, error: serde_json::Error },
    #[error(transparent)]
    Report(#[from] ReportError),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Line {
    topic: String,
    /// Receive time (the monitor's wall clock), ns; not used by the report.
    #[allow(dead_code)]
    t_rx_ns: Option<u64>,
    msg: Value,
}

/// What one line was.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Taken {
    /// Fed to the flight.
    Message(&'static str),
    /// A topic the report does not read (its name).
    Skipped(String),
}

/// Parse one line and feed its message to `flight`.
pub fn push_line(flight: &mut Flight, line: &str) -> Result<Taken, LineError> {
    let l: Line = serde_json::from_str(line)?;
    let Some(&(topic, msg_type)) = TOPICS.iter().find(|(t, _)| *t == l.topic) else {
        return Ok(Taken::Skipped(l.topic));
    };
    let bad = |error| LineError::Message { topic: topic.to_string(), msg_type, error };
    match topic {
        "/nav/corrected" => flight.push_corrected(&CorrectedNavigation::deserialize(NullAsNan(&l.msg)).map_err(bad)?)?,
        "/nav/error_estimate" => flight.push_estimate(&ErrorEstimate::deserialize(NullAsNan(&l.msg)).map_err(bad)?)?,
        "/sim/truth" => flight.push_truth(&SimTruth::deserialize(NullAsNan(&l.msg)).map_err(bad)?)?,
        "/ins/solution" => flight.push_ins(&InsSolution::deserialize(NullAsNan(&l.msg)).map_err(bad)?)?,
        _ => flight.push_diagnostics(&DiagnosticArray::deserialize(NullAsNan(&l.msg)).map_err(bad)?)?,
    }
    Ok(Taken::Message(topic))
}

/// A JSON value as a deserializer that reads `null` as NaN where a float is asked for (and as
/// none/unit everywhere else); everything else as serde_json does.
struct NullAsNan<'a>(&'a Value);

impl<'de, 'a> de::Deserializer<'de> for NullAsNan<'a> {
    type Error = serde_json::Error;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => v.visit_unit(),
            Value::Bool(b) => v.visit_bool(*b),
            Value::Number(n) => {
                if let Some(u) = n.as_u64() {
                    v.visit_u64(u)
                } else if let Some(i) = n.as_i64() {
                    v.visit_i64(i)
                } else {
                    v.visit_f64(n.as_f64().unwrap_or(f64::NAN))
                }
            }
            Value::String(s) => v.visit_str(s),
            Value::Array(a) => v.visit_seq(Seq(a.iter())),
            Value::Object(m) => v.visit_map(Map { iter: m.iter(), value: None }),
        }
    }

    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => v.visit_f64(f64::NAN),
            _ => self.deserialize_any(v),
        }
    }

    fn deserialize_f32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => v.visit_f32(f32::NAN),
            _ => self.deserialize_any(v),
        }
    }

    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => v.visit_none(),
            _ => v.visit_some(self),
        }
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 char str string bytes byte_buf unit unit_struct
        newtype_struct seq tuple tuple_struct map struct enum identifier ignored_any
    }
}

struct Seq<'a>(std::slice::Iter<'a, Value>);

impl<'de, 'a> SeqAccess<'de> for Seq<'a> {
    type Error = serde_json::Error;

    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, Self::Error> {
        self.0.next().map(|v| seed.deserialize(NullAsNan(v))).transpose()
    }
}

struct Map<'a> {
    iter: serde_json::map::Iter<'a>,
    value: Option<&'a Value>,
}

impl<'de, 'a> MapAccess<'de> for Map<'a> {
    type Error = serde_json::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, Self::Error> {
        match self.iter.next() {
            Some((k, v)) => {
                self.value = Some(v);
                seed.deserialize(k.as_str().into_deserializer()).map(Some)
            }
            None => Ok(None),
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, Self::Error> {
        let v = self.value.take().ok_or_else(|| de::Error::custom("a map value without its key"))?;
        seed.deserialize(NullAsNan(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_corrected_line_feeds_the_flight_and_null_is_nan() {
        let mut f = Flight::default();
        let line = r#"{"topic": "/nav/corrected", "t_rx_ns": 5, "msg": {"header": {"stamp": {"sec": 12, "nanosec": 500000000}, "frame_id": "map"},
            "mode": "gnss", "latitude": 0.9, "longitude": 0.5, "altitude": 100.0, "velocity": {"x": 1.0, "y": 2.0, "z": 0.0},
            "roll": 0.0, "pitch": 0.0, "yaw": 0.0, "velocity_covariance": [null, 0.0, 0.0, 0.04]}}"#;
        assert_eq!(push_line(&mut f, &line.replace('\n', " ")).unwrap(), Taken::Message("/nav/corrected"));
        let c = f.corrected[0];
        assert_eq!((c.t_s, c.vel_n_mps, c.vel_var_n_m2ps2), (12.5, 2.0, 0.04));
        assert!(c.vel_var_e_m2ps2.is_nan());
        assert_eq!(f.mode_names, vec!["gnss".to_string()]);
    }

    #[test]
    fn a_message_that_does_not_fit_is_named_and_other_topics_are_skipped() {
        let mut f = Flight::default();
        let e = push_line(&mut f, r#"{"topic": "/sim/truth", "msg": {"header": 3}}"#).unwrap_err();
        assert!(e.to_string().contains("/sim/truth") && e.to_string().contains("SimTruth"), "{e}");
        assert_eq!(push_line(&mut f, r#"{"topic": "/clock", "msg": {}}"#).unwrap(), Taken::Skipped("/clock".into()));
        assert!(push_line(&mut f, r#"{"topic": "/clock", "ms"#).is_err());
    }

    #[test]
    fn diagnostics_counters_are_read_by_key() {
        let mut f = Flight::default();
        let line = r#"{"topic": "/diagnostics", "msg": {"header": {"stamp": {"sec": 3, "nanosec": 0}, "frame_id": ""}, "status": [
            {"level": 0, "name": "nav_correction_node: aid diss", "message": "fusing", "hardware_id": "diss",
             "values": [{"key": "received", "value": "10"}, {"key": "rejected_gate", "value": "2"}, {"key": "nis", "value": "1.5"}]},
            {"level": 0, "name": "nav_correction_node: filter", "message": "", "hardware_id": "", "values": []}]}}"#;
        push_line(&mut f, &line.replace('\n', " ")).unwrap();
        assert_eq!(f.diagnostics.len(), 1);
        assert_eq!(
            (f.diagnostics[0].source.as_str(), f.diagnostics[0].counters[0], f.diagnostics[0].counters[2]),
            ("diss", Some(10), Some(2))
        );
        let bad = line.replace("\"2\"", "\"two\"").replace('\n', " ");
        assert!(push_line(&mut f, &bad).unwrap_err().to_string().contains("rejected_gate"));
    }
}
