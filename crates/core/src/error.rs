//! Errors of the core model.

/// A configuration value outside what the model accepts. Names the option so the CLI and the config
/// file can both say exactly what to fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name}: expected {expected}, got {value}")]
pub struct ConfigError {
    /// The option as the user spells it (CLI flag / config key without dashes), e.g. `cone-width-deg`.
    pub name: &'static str,
    pub expected: String,
    pub value: String,
}

impl ConfigError {
    pub fn new(name: &'static str, expected: impl Into<String>, value: impl ToString) -> Self {
        Self { name, expected: expected.into(), value: value.to_string() }
    }
}

/// Checks `value` is finite and strictly positive.
pub fn positive(name: &'static str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ConfigError::new(name, "a finite value > 0", value))
    }
}

/// Why a belief update was refused. The belief is left as it was.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UpdateError {
    #[error("observation {observation} does not belong to sensor {sensor}")]
    WrongObservation { sensor: &'static str, observation: String },
    #[error(
        "the observation has zero likelihood everywhere the belief has mass (a contradiction); belief unchanged"
    )]
    Degenerate,
    #[error("observation value is not finite: {0}")]
    NotFinite(f64),
}
