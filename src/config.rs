//! The one configuration error: which key (its dotted path from the file's root) and why. Every
//! `validate` in the crate returns it, so a user is always told the key to fix.

use serde::Deserialize;
use std::fmt;

/// A configuration value that is refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigError {
    /// Dotted key path, e.g. `gnss_velocity.gate.probability`.
    pub key: String,
    pub why: String,
}

impl ConfigError {
    pub fn new(key: impl Into<String>, why: impl Into<String>) -> Self {
        ConfigError { key: key.into(), why: why.into() }
    }

    /// `prefix.key` (or `key` alone under an empty prefix).
    pub fn at(prefix: &str, key: &str, why: impl Into<String>) -> Self {
        ConfigError::new(join(prefix, key), why)
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.why)
    }
}

impl std::error::Error for ConfigError {}

/// `prefix.key`, or `key` under an empty prefix.
pub fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// A key that was moved: present in a file, it is refused with an error naming its new place.
/// Deserialises from any value (the value is not looked at).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MovedKey;

impl<'de> Deserialize<'de> for MovedKey {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        serde::de::IgnoredAny::deserialize(d).map(|_| MovedKey)
    }
}

/// For `#[serde(default, deserialize_with = "crate::config::moved")]` on an `Option<MovedKey>`:
/// any value of the key, `null` included, is `Some` (a plain `Option` would read `null` as absent
/// and a user's `gate_probability: null` would pass unnoticed).
pub fn moved<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<MovedKey>, D::Error> {
    serde::de::IgnoredAny::deserialize(d).map(|_| Some(MovedKey))
}

/// `Err` naming `new_key` when the moved key `old_key` was given.
pub fn refuse_moved(given: Option<MovedKey>, prefix: &str, old_key: &str, new_key: &str) -> Result<(), ConfigError> {
    match given {
        // relative: the caller may root the key further (the node's `filter.`)
        Some(MovedKey) => Err(ConfigError::at(prefix, old_key, format!("moved: use `{new_key}` in the same group"))),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_moved_key_is_refused_naming_its_new_place() {
        let e = refuse_moved(Some(MovedKey), "diss", "gate_probability", "gate.probability").unwrap_err();
        assert_eq!(e.key, "diss.gate_probability");
        assert_eq!(e.why, "moved: use `gate.probability` in the same group");
        assert!(refuse_moved(None, "diss", "gate_probability", "gate.probability").is_ok());
    }

    #[test]
    fn a_moved_key_given_as_null_is_still_refused() {
        #[derive(serde::Deserialize)]
        struct S {
            #[serde(default, deserialize_with = "moved")]
            old: Option<MovedKey>,
        }
        let given: S = crate::yaml::parse("old: null").unwrap();
        assert_eq!(given.old, Some(MovedKey));
        let absent: S = crate::yaml::parse("{}").unwrap();
        assert_eq!(absent.old, None);
    }

    #[test]
    fn keys_join_under_an_empty_prefix_without_a_dot() {
        assert_eq!(join("", "a"), "a");
        assert_eq!(ConfigError::at("a.b", "c", "x").to_string(), "a.b.c: x");
    }
}
