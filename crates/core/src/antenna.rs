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

/// One antenna of the pair: the one facing the vehicle's nose or the one facing its tail.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Antenna {
    Front,
    Rear,
}

impl Antenna {
    pub fn name(self) -> &'static str {
        match self {
            Self::Front => "front",
            Self::Rear => "rear",
        }
    }
}

impl std::fmt::Display for Antenna {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The σ a model may have, dB. Below 0.01 dB the soft likelihood's 1/σ² leaves the range where a
/// difference of two power estimates means anything, and above 100 dB the difference carries no
/// information; calibrate's search for a σ uses the same range.
pub const SIGMA_RANGE_DB: (f64, f64) = (0.01, 100.0);
/// Largest |offset_db| and largest Σ|coefficient| (which bounds |m(b)|), dB. Real antenna pairs and
/// dongles stay within tens of dB; the bound keeps m(b), d − offset and their squares finite.
pub const MAX_ABS_DB: f64 = 200.0;
/// Most harmonics a model may have. calibrate fits at most 8; a rotation of a few dozen readings cannot
/// resolve more than a few dozen, and the sensors tabulate m(b) at every harmonic.
pub const MAX_HARMONICS: usize = 32;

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
    /// `sin_db[k]` multiplies `sin(k b)`, as many as `cos_db`; `sin_db[0]` multiplies sin(0) and must
    /// be 0 (a file whose sines start at k = 1 would otherwise be read one harmonic off).
    pub sin_db: Vec<f64>,
    /// When the rotations were measured, RFC 3339 (`2026-12-16T21:12:00Z`), as `foxhunt calibrate`
    /// writes it; `foxhunt doctor` warns when it is old. Optional: models and journals written before
    /// it existed have none, and a model without one is written without the key.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibrated_utc: Option<String>,
}

/// Why an antenna model was rejected.
#[derive(Debug, thiserror::Error)]
pub enum AntennaModelError {
    #[error("antenna model is not valid TOML or has an unexpected field: {0}")]
    Parse(#[from] toml::de::Error),
    #[error("antenna model field `{field}`: expected {expected}, got {value}")]
    Invalid { field: String, expected: String, value: String },
}

fn invalid(field: impl Into<String>, expected: impl Into<String>, value: impl ToString) -> AntennaModelError {
    AntennaModelError::Invalid { field: field.into(), expected: expected.into(), value: value.to_string() }
}

/// |value| ≤ [`MAX_ABS_DB`]; false for NaN.
fn within_bound(value: f64) -> bool {
    value.abs() <= MAX_ABS_DB
}

/// A number as a message quotes it: `1e308` rather than 309 digits.
fn number(value: f64) -> String {
    format!("{value:?}")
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

    /// Checks the fields a file could get wrong. A model that passes has a finite m(b) within
    /// ±[`MAX_ABS_DB`] at every bearing and a σ in [`SIGMA_RANGE_DB`], so its likelihoods are finite.
    pub fn validate(&self) -> Result<(), AntennaModelError> {
        let (sigma_min, sigma_max) = SIGMA_RANGE_DB;
        if !(sigma_min..=sigma_max).contains(&self.sigma_db) {
            return Err(invalid(
                "sigma_db",
                format!("a noise σ from {sigma_min} to {sigma_max} dB"),
                number(self.sigma_db),
            ));
        }
        if !within_bound(self.offset_db) {
            return Err(invalid(
                "offset_db",
                format!("a finite offset within ±{MAX_ABS_DB} dB"),
                number(self.offset_db),
            ));
        }
        if self.cos_db.is_empty() || self.cos_db.len() > MAX_HARMONICS + 1 {
            return Err(invalid(
                "cos_db",
                format!(
                    "1 to {} coefficients (the constant and up to {MAX_HARMONICS} harmonics)",
                    MAX_HARMONICS + 1
                ),
                self.cos_db.len(),
            ));
        }
        if self.sin_db.len() != self.cos_db.len() {
            return Err(invalid(
                "sin_db",
                format!("as many coefficients as cos_db ({})", self.cos_db.len()),
                self.sin_db.len(),
            ));
        }
        for (name, coefficients) in [("cos_db", &self.cos_db), ("sin_db", &self.sin_db)] {
            if let Some((k, c)) = coefficients.iter().enumerate().find(|(_, c)| !within_bound(**c)) {
                return Err(invalid(
                    format!("{name}[{k}]"),
                    format!("a finite coefficient within ±{MAX_ABS_DB} dB"),
                    number(*c),
                ));
            }
        }
        if self.sin_db[0] != 0.0 {
            return Err(invalid(
                "sin_db[0]",
                "0 (it multiplies sin 0; the sines start at sin_db[1])",
                number(self.sin_db[0]),
            ));
        }
        if let Some(text) = &self.calibrated_utc
            && self.calibrated_at().is_none()
        {
            return Err(invalid(
                "calibrated_utc",
                "an RFC 3339 time such as 2026-12-16T21:12:00Z",
                format!("{text:?}"),
            ));
        }
        let magnitude_db: f64 = self.cos_db.iter().chain(&self.sin_db).map(|c| c.abs()).sum();
        if !within_bound(magnitude_db) {
            return Err(invalid(
                "cos_db/sin_db",
                format!("coefficients whose magnitudes sum to at most {MAX_ABS_DB} dB (a bound on |m(b)|)"),
                format!("a sum of {} dB", number(magnitude_db)),
            ));
        }
        Ok(())
    }

    /// `calibrated_utc` as a time; `None` without one or when it does not read as RFC 3339.
    pub fn calibrated_at(&self) -> Option<time::OffsetDateTime> {
        let text = self.calibrated_utc.as_deref()?;
        time::OffsetDateTime::parse(text, &time::format_description::well_known::Rfc3339).ok()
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
    use crate::sensor::pattern::{CalibratedFov, Pattern};
    use crate::{Grid, Ne, Pose};
    use proptest::prelude::*;

    fn model_toml(sigma_db: &str, offset_db: &str, cos_db: &str, sin_db: &str) -> String {
        format!("sigma_db = {sigma_db}\noffset_db = {offset_db}\ncos_db = [{cos_db}]\nsin_db = [{sin_db}]\n")
    }

    #[test]
    fn shipped_model_parses_and_points_forward() {
        let m = default_model();
        assert!(m.mean_db(0.0) > 5.0 && m.mean_db(180.0) < -5.0);
    }

    #[test]
    fn antenna_names_are_lowercase() {
        assert_eq!((Antenna::Front.to_string(), Antenna::Rear.name()), ("front".to_string(), "rear"));
    }

    /// Each bad file names the field it got wrong and what was expected.
    #[test]
    fn bad_files_name_the_field() {
        for (text, field, expected) in [
            (model_toml("-1", "0", "0.0", "0.0"), "`sigma_db`", "from 0.01 to 100 dB"),
            (model_toml("0.0", "0", "0.0", "0.0"), "`sigma_db`", "from 0.01 to 100 dB"),
            (model_toml("nan", "0", "0.0", "0.0"), "`sigma_db`", "got NaN"),
            (model_toml("1e308", "0", "0.0", "0.0"), "`sigma_db`", "got 1e308"),
            (model_toml("1", "inf", "0.0", "0.0"), "`offset_db`", "finite offset within ±200 dB"),
            (model_toml("1", "0", "", ""), "`cos_db`", "1 to 33 coefficients"),
            (
                model_toml("1", "0", &["1.0"; 34].join(","), &["0.0"; 34].join(",")),
                "`cos_db`",
                "harmonics), got 34",
            ),
            (
                model_toml("1", "0", "0.0, 10.0", "0.0"),
                "`sin_db`",
                "as many coefficients as cos_db (2), got 1",
            ),
            (model_toml("1", "0", "0.0", "0.0, 1.0"), "`sin_db`", "cos_db (1), got 2"),
            (model_toml("1", "0", "0.0, 1e308", "0.0, 0.0"), "`cos_db[1]`", "within ±200 dB, got 1e308"),
            (model_toml("1", "0", "0.0, 1.0", "0.0, -inf"), "`sin_db[1]`", "got -inf"),
            (model_toml("1", "0", "0.0, 1.0", "2.0, 3.0"), "`sin_db[0]`", "expected 0"),
            (model_toml("1", "0", "150, 150", "0, 0"), "`cos_db/sin_db`", "a sum of 300.0 dB"),
        ] {
            let err = AntennaModel::from_toml_str(&text).unwrap_err().to_string();
            assert!(err.contains(field) && err.contains(expected), "{text}: {err}");
        }
        let err = AntennaModel::from_toml_str("sigma_db = 1\nbogus = 2").unwrap_err().to_string();
        assert!(err.contains("bogus"), "{err}");
        let dated = |date: &str| model_toml("1", "0", "0.0", "0.0") + &format!("calibrated_utc = {date:?}\n");
        let err = AntennaModel::from_toml_str(&dated("last tuesday")).unwrap_err().to_string();
        assert!(err.contains("`calibrated_utc`") && err.contains("RFC 3339"), "{err}");
    }

    /// The calibration date is optional, read back as written, and left out of a model without one
    /// (so every model and journal header written before it existed reads the same).
    #[test]
    fn the_calibration_date_is_optional_and_round_trips() {
        let undated = AntennaModel::from_toml_str(&model_toml("1", "0", "0.0", "0.0")).unwrap();
        assert_eq!((undated.calibrated_utc.as_deref(), undated.calibrated_at()), (None, None));
        assert!(!undated.to_toml_string().contains("calibrated_utc"));
        let text = model_toml("1", "0", "0.0", "0.0") + "calibrated_utc = \"2026-12-01T09:30:00+01:00\"\n";
        let dated = AntennaModel::from_toml_str(&text).unwrap();
        assert_eq!(dated.calibrated_at().unwrap().unix_timestamp(), 1_796_113_800);
        assert_eq!(AntennaModel::from_toml_str(&dated.to_toml_string()).unwrap(), dated);
    }

    /// TOML for a float, including the values Rust's `Display` spells differently.
    fn toml_float(v: f64) -> String {
        if v.is_nan() {
            "nan".into()
        } else if v.is_infinite() {
            if v > 0.0 { "inf".into() } else { "-inf".into() }
        } else {
            format!("{v:?}")
        }
    }

    /// Mostly values a model could have, then values at the bounds, then anything at all.
    fn number_around(plausible: std::ops::Range<f64>, edges: Vec<f64>) -> impl Strategy<Value = f64> {
        let specials = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308, -1e308, 5e-324, -0.0];
        prop_oneof![
            30 => plausible,
            2 => prop::sample::select(edges),
            1 => prop::sample::select(specials),
            1 => any::<f64>(),
        ]
    }

    fn sigma_db() -> impl Strategy<Value = f64> {
        number_around(0.0..20.0, vec![0.01, 0.00999, 100.0, 100.001, 0.0, -1.0])
    }

    fn coefficient_db() -> impl Strategy<Value = f64> {
        number_around(-15.0..15.0, vec![200.0, -200.0, 200.001, 100.0, 0.0])
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        /// Arbitrary text is a model or an error, never a panic.
        #[test]
        fn arbitrary_text_never_panics(text in "(?s).{0,300}") {
            let _ = AntennaModel::from_toml_str(&text);
        }

        /// Lines with the model's keys and number-like or list-like values, in any order and number.
        #[test]
        fn model_like_text_never_panics(
            lines in prop::collection::vec(
                ("(sigma_db|offset_db|cos_db|sin_db|bogus)", r"[-+0-9.eE_inf\[\], ]{0,24}"), 0..6)
        ) {
            let text: String = lines.iter().map(|(key, value)| format!("{key} = {value}\n")).collect();
            if let Ok(model) = AntennaModel::from_toml_str(&text) {
                prop_assert!(model.validate().is_ok());
            }
        }

        /// Model-shaped text with arbitrary numbers: what validates has a finite m(b) within the bound
        /// everywhere, finite likelihoods for both sensors that read it, and reads back as written.
        #[test]
        fn a_model_that_validates_gives_finite_likelihoods(
            sigma_db in sigma_db(),
            offset_db in coefficient_db(),
            cos_db in prop::collection::vec(coefficient_db(), 0..8),
            sin_tail in prop::collection::vec(coefficient_db(), 0..8),
            same_length in prop::bool::weighted(0.9),
            zero_sin0 in prop::bool::weighted(0.9),
        ) {
            let list = |v: &[f64]| v.iter().map(|&c| toml_float(c)).collect::<Vec<_>>().join(", ");
            let mut sin_db: Vec<f64> =
                std::iter::once(if zero_sin0 { 0.0 } else { 1.0 }).chain(sin_tail).collect();
            if same_length {
                sin_db.resize(cos_db.len(), 0.0);
            }
            let text = model_toml(&toml_float(sigma_db), &toml_float(offset_db), &list(&cos_db), &list(&sin_db));
            let Ok(model) = AntennaModel::from_toml_str(&text) else { return Ok(()) };
            for i in 0..720 {
                let m = model.mean_db(i as f64 * 0.5);
                prop_assert!(m.is_finite() && m.abs() <= MAX_ABS_DB, "m({}) = {m}", i as f64 * 0.5);
                // The soft likelihood of any difference a dongle pair can report.
                for d in [-MAX_ABS_DB, 0.0, MAX_ABS_DB] {
                    let r = (d - model.offset_db - m) / model.sigma_db;
                    prop_assert!((-0.5 * r * r).exp().is_finite());
                }
            }
            let grid = Grid::square(100.0, 10.0).unwrap();
            let fov = CalibratedFov::new(Pattern::new(&model, None).unwrap());
            let mut out = vec![f64::NAN; grid.len()];
            for front_louder in [true, false] {
                fov.likelihood(&Pose::new(Ne::new(50.0, 50.0), 30.0), front_louder, &grid, &mut out);
                prop_assert!(out.iter().all(|p| (0.0..=1.0).contains(p)), "{out:?}");
            }
            prop_assert_eq!(AntennaModel::from_toml_str(&model.to_toml_string()).unwrap(), model);
        }
    }
}
