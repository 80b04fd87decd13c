//! Wind: a steady component from a compass direction plus gusts. It acts on the copter as drag on its
//! air-relative velocity (see `model`), a disturbance its velocity loop rejects only with lag.

use foxhunt_core::{ConfigError, Ne};
use rand::Rng;

use super::noise::GaussMarkov;
use super::non_negative;

/// The wind's settings. `from_deg` is where it blows from (meteorological), degrees east of north.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wind {
    pub speed_mps: f64,
    pub from_deg: f64,
    /// Per-axis standard deviation of the gusts about the steady wind.
    pub gust_sd_mps: f64,
    /// How long a gust lasts (the gusts' correlation time).
    pub gust_s: f64,
}

impl Wind {
    pub const CALM: Wind = Wind { speed_mps: 0.0, from_deg: 0.0, gust_sd_mps: 0.0, gust_s: 3.0 };

    /// Gusts of a fifth of the steady speed lasting about 3 s: a moderately turbulent day near the
    /// ground, where a small copter flies.
    pub fn new(speed_mps: f64, from_deg: f64) -> Self {
        Self { speed_mps, from_deg, gust_sd_mps: 0.2 * speed_mps, gust_s: 3.0 }
    }

    /// The steady wind as a velocity (where the air moves to), m/s north and east.
    pub fn steady_ne_mps(&self) -> Ne {
        Ne::unit(self.from_deg) * -self.speed_mps
    }

    pub(crate) fn validate(&self) -> Result<(), ConfigError> {
        non_negative("wind-mps", self.speed_mps)?;
        if !self.from_deg.is_finite() {
            return Err(ConfigError::new("wind-from-deg", "a finite direction in degrees", self.from_deg));
        }
        non_negative("gust-sd-mps", self.gust_sd_mps)?;
        if !(self.gust_s.is_finite() && self.gust_s > 0.0) {
            return Err(ConfigError::new("gust-s", "a finite duration > 0", self.gust_s));
        }
        Ok(())
    }
}

/// The wind as it evolves: steady plus the current gust.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct WindField {
    steady_ne_mps: Ne,
    gust: GaussMarkov,
}

impl WindField {
    pub(crate) fn new(wind: &Wind, rng: &mut impl Rng) -> Self {
        Self {
            steady_ne_mps: wind.steady_ne_mps(),
            gust: GaussMarkov::stationary(wind.gust_sd_mps, wind.gust_s, rng),
        }
    }

    pub(crate) fn now_ne_mps(&self) -> Ne {
        self.steady_ne_mps + self.gust.value()
    }

    pub(crate) fn advance(&mut self, dt_s: f64, rng: &mut impl Rng) {
        self.gust.advance(dt_s, rng);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wind_from_the_north_blows_south() {
        let w = Wind::new(5.0, 0.0).steady_ne_mps();
        assert!((w.north_m + 5.0).abs() < 1e-12 && w.east_m.abs() < 1e-12, "{w:?}");
        let w = Wind::new(2.0, 270.0).steady_ne_mps();
        assert!((w.east_m - 2.0).abs() < 1e-12 && w.north_m.abs() < 1e-12, "{w:?}");
    }

    #[test]
    fn bad_settings_name_the_option() {
        assert_eq!(Wind::new(-1.0, 0.0).validate().unwrap_err().name, "wind-mps");
        assert_eq!(Wind::new(1.0, f64::NAN).validate().unwrap_err().name, "wind-from-deg");
        assert_eq!(Wind { gust_s: 0.0, ..Wind::CALM }.validate().unwrap_err().name, "gust-s");
        assert!(Wind::CALM.validate().is_ok());
    }
}
