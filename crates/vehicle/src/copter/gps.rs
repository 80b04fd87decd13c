//! GPS error on the reported horizontal position. Most of a receiver's error wanders slowly
//! (multipath, atmosphere, satellite geometry); the rest is fix-to-fix jitter. Both are modelled, so
//! a filter downstream sees errors that neither average out within a second nor stay fixed.

use foxhunt_core::{ConfigError, Ne};
use rand::Rng;

use super::noise::{GaussMarkov, normal_ne};
use super::non_negative;

/// Share of the error variance that wanders; the rest is white jitter.
const WANDER_VARIANCE_SHARE: f64 = 0.8;

/// The GPS error's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsNoise {
    /// Per-axis standard deviation of the reported position's error (wander and jitter together).
    pub sd_m: f64,
    /// Correlation time of the wandering part.
    pub wander_s: f64,
}

impl GpsNoise {
    pub const NONE: GpsNoise = GpsNoise { sd_m: 0.0, wander_s: 10.0 };

    /// An error of `sd_m` per axis that wanders over about 10 s.
    pub fn new(sd_m: f64) -> Self {
        Self { sd_m, wander_s: 10.0 }
    }

    pub(crate) fn validate(&self) -> Result<(), ConfigError> {
        non_negative("gps-sd-m", self.sd_m)?;
        if !(self.wander_s.is_finite() && self.wander_s > 0.0) {
            return Err(ConfigError::new("gps-wander-s", "a finite duration > 0", self.wander_s));
        }
        Ok(())
    }
}

/// The GPS error as it evolves.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GpsError {
    wander: GaussMarkov,
    jitter_sd_m: f64,
}

impl GpsError {
    pub(crate) fn new(noise: &GpsNoise, rng: &mut impl Rng) -> Self {
        Self {
            wander: GaussMarkov::stationary(noise.sd_m * WANDER_VARIANCE_SHARE.sqrt(), noise.wander_s, rng),
            jitter_sd_m: noise.sd_m * (1.0 - WANDER_VARIANCE_SHARE).sqrt(),
        }
    }

    pub(crate) fn advance(&mut self, dt_s: f64, rng: &mut impl Rng) {
        self.wander.advance(dt_s, rng);
    }

    /// The error of one fix: the current wander plus a fresh jitter draw (none without noise).
    pub(crate) fn sample(&self, rng: &mut impl Rng) -> Ne {
        if self.jitter_sd_m == 0.0 {
            return self.wander.value();
        }
        self.wander.value() + normal_ne(rng) * self.jitter_sd_m
    }
}
