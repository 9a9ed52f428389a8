//! YAML → serde structs with the key path of the first error (`estimators[2].window`), shared by
//! every config reader of the crate.

use serde::de::DeserializeOwned;

/// A parse failure: where (`key`, "(top level)" for the root) and what.
#[derive(Debug, Clone, PartialEq)]
pub struct YamlError {
    pub key: String,
    pub message: String,
}

/// Parse `text`; unknown keys are rejected by the target types (`deny_unknown_fields`).
pub fn parse<T: DeserializeOwned>(text: &str) -> Result<T, YamlError> {
    let de = serde_yaml_ng::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        YamlError { key: if key == "." { "(top level)".into() } else { key }, message: e.into_inner().to_string() }
    })
}
