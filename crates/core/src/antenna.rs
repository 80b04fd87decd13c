//! The antenna-pair model: how the front-minus-rear strength difference depends on the relative
//! bearing of the transmitter. `foxhunt calibrate` fits it from a rotation; the `soft` and
//! `fov-calibrated` sensors evaluate it.
//!
//! The measured difference is `d = front_db - rear_db = offset_db + m(b) + noise`, with `b` the relative
//! bearing (transmitter bearing minus heading, degrees), `m(b)` a short Fourier series and the noise
//! Gaussian with standard deviation `sigma_db`. `offset_db` is the dongle-to-dongle gain difference,
//! which the radio's observer subtracts once (`foxhunt_sdr::ObserverConfig::channel_offset_db`), so
//! every sensor sees `d = front_db − rear_db − offset_db ~ N(m(b), σ²)`: positive when the front
//! antenna is louder. That is the one sign convention of the system.

use serde::{Deserialize, Serialize};

/// Fourier-series model of the front-minus-rear strength difference. File format: TOML with the
/// fields below (see `AntennaModel::to_toml_string`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AntennaModel {
    /// Standard deviation of one measured difference about the mean curve, dB.
    pub sigma_db: f64,
    /// Front-minus-rear channel gain offset, dB: what the dongles and cables add to
    /// `front_db − rear_db` by themselves (a rear dongle 3 dB low gives +3). The observer subtracts it.
    pub offset_db: f64,
    /// `cos_db[k]` multiplies `cos(k b)`; `cos_db[0]` is the constant term.
    pub cos_db: Vec<f64>,
    /// `sin_db[k]` multiplies `sin(k b)`; `sin_db[0]` is ignored and should be 0.
    pub sin_db: Vec<f64>,
}

/// Why an antenna model was rejected.
#[derive(Debug, thiserror::Error)]
pub enum AntennaModelError {
    #[error("antenna model is not valid TOML or has an unexpected field: {0}")]
    Parse(#[from] toml::de::Error),
    #[error("antenna model field `{field}`: expected {expected}, got {value}")]
    Invalid { field: &'static str, expected: &'static str, value: String },
}

impl AntennaModel {
    /// Mean front-minus-rear difference at relative bearing `rel_bearing_deg`, offset excluded.
    pub fn mean_db(&self, rel_bearing_deg: f64) -> f64 {
        let b = rel_bearing_deg.to_radians();
        let cos_sum: f64 = self.cos_db.iter().enumerate().map(|(k, a)| a * (k as f64 * b).cos()).sum();
        let sin_sum: f64 =
            self.sin_db.iter().enumerate().skip(1).map(|(k, a)| a * (k as f64 * b).sin()).sum();
        cos_sum + sin_sum
    }

    /// Checks the fields a file could get wrong.
    pub fn validate(&self) -> Result<(), AntennaModelError> {
        if !(self.sigma_db.is_finite() && self.sigma_db > 0.0) {
            return Err(AntennaModelError::Invalid {
                field: "sigma_db",
                expected: "a finite value > 0",
                value: self.sigma_db.to_string(),
            });
        }
        if !self.offset_db.is_finite() {
            return Err(AntennaModelError::Invalid {
                field: "offset_db",
                expected: "a finite value",
                value: self.offset_db.to_string(),
            });
        }
        if self.cos_db.is_empty() || self.cos_db.iter().chain(&self.sin_db).any(|c| !c.is_finite()) {
            return Err(AntennaModelError::Invalid {
                field: "cos_db/sin_db",
                expected: "a non-empty list of finite coefficients",
                value: format!("{:?} / {:?}", self.cos_db, self.sin_db),
            });
        }
        Ok(())
    }

    /// Parses and validates a model from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, AntennaModelError> {
        let model: Self = toml::from_str(text)?;
        model.validate()?;
        Ok(model)
    }

    /// The TOML text `from_toml_str` reads back.
    pub fn to_toml_string(&self) -> String {
        // Serialising plain numbers and vectors cannot fail.
        toml::to_string(self).unwrap_or_default()
    }
}

/// The shipped default: fitted by `foxhunt calibrate` from the paper's two UV-5R rotations at
/// 432.7 MHz, σ raised to the mistake rate the paper measured in flight (see the file's header).
pub const DEFAULT_MODEL_TOML: &str = include_str!("../data/default_antenna.toml");

/// The shipped default model (see `DEFAULT_MODEL_TOML`).
pub fn default_model() -> AntennaModel {
    // The file is compiled in and pinned by a test, so it always parses.
    AntennaModel::from_toml_str(DEFAULT_MODEL_TOML).expect("the shipped antenna model parses")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_model_parses_and_points_forward() {
        let m = default_model();
        assert!(m.mean_db(0.0) > 5.0 && m.mean_db(180.0) < -5.0);
    }

    #[test]
    fn bad_files_name_the_field() {
        let err = AntennaModel::from_toml_str("sigma_db = -1\noffset_db = 0\ncos_db = [0.0]\nsin_db = [0.0]")
            .unwrap_err()
            .to_string();
        assert!(err.contains("sigma_db"), "{err}");
        assert!(AntennaModel::from_toml_str("sigma_db = 1\nbogus = 2").is_err());
    }
}
