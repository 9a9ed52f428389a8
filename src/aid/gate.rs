//! The innovation gate and lock-out recovery every source has, nested as `gate:` under the
//! source's own key (`gnss_velocity.gate.probability`).

use crate::config::{refuse_moved, ConfigError, MovedKey};
use serde::{Deserialize, Serialize};

/// `filter.<source>.gate`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GateConfig {
    /// Chi-square gate probability on the NIS (dof = the measurement's dimension); a sample
    /// whose NIS exceeds the quantile is rejected. `null` = no gate. Default 0.9999 (a
    /// consistent filter loses 1 sample in 10 000).
    pub probability: Option<f64>,
    /// After this long of rejecting every sample of the source (by stamp), the states the source
    /// measures get their initial uncertainty back so it can be fused again: the estimate, not
    /// the sensor, was wrong (a lock-out). 0 = never. Default 30 s — longer than a sensor fault
    /// worth rejecting lasts, shorter than an INS error takes to grow by a gate's width.
    pub recovery_s: f64,
}

impl Default for GateConfig {
    fn default() -> Self {
        GateConfig { probability: Some(0.9999), recovery_s: 30.0 }
    }
}

impl GateConfig {
    /// `prefix` is the source's key; the gate's keys are under `prefix.gate`.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        if let Some(p) = self.probability {
            if !(p > 0.0 && p < 1.0) {
                return Err(ConfigError::at(prefix, "gate.probability", "must be in (0, 1) or null"));
            }
        }
        if !(self.recovery_s.is_finite() && self.recovery_s >= 0.0) {
            return Err(ConfigError::at(prefix, "gate.recovery_s", "must be finite and ≥ 0"));
        }
        Ok(())
    }

    pub(crate) fn threshold(&self, m: usize) -> Option<f64> {
        self.probability.map(|p| crate::stats::chi2_quantile(p, m as f64))
    }
}

/// The flat gate keys of before the `gate:` group (`gate_probability`, `gate_recovery_s`, each
/// `Some` when given), refused naming their new place.
pub fn refuse_flat_gate_keys(probability: Option<MovedKey>, recovery_s: Option<MovedKey>, prefix: &str) -> Result<(), ConfigError> {
    refuse_moved(probability, prefix, "gate_probability", "gate.probability")?;
    refuse_moved(recovery_s, prefix, "gate_recovery_s", "gate.recovery_s")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_the_nested_key() {
        let g = GateConfig { probability: Some(1.0), ..Default::default() };
        assert_eq!(g.validate("diss").unwrap_err().key, "diss.gate.probability");
        let g = GateConfig { recovery_s: -1.0, ..Default::default() };
        assert_eq!(g.validate("gnss_fix").unwrap_err().key, "gnss_fix.gate.recovery_s");
        assert!(GateConfig { probability: None, ..Default::default() }.validate("x").is_ok());
    }
}
