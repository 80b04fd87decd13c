//! The `Observer`: one front/rear window in, one [`RadioRecord`] out, and the one conversion from that
//! record to the filter's [`foxhunt_core::Observation`].
//!
//! # Sign convention (the only place it is defined for the radio)
//!
//! ```text
//! d = front_db − rear_db − channel_offset_db
//! ```
//!
//! - `front_db`, `rear_db`: the raw strengths of the two channels as measured, dB.
//! - `channel_offset_db`: the antenna model's `offset_db` (`foxhunt calibrate`), the front-minus-rear
//!   difference the dongles and cables add by themselves. A rear dongle reading 3 dB low gives
//!   `offset_db = +3`.
//! - Positive `d` means the front antenna is louder; the bit is `z = d > 0`, so it is corrected by the
//!   same calibration as the soft reading.
//! - The antenna model's `m(b)` is the mean of `d` at relative bearing `b` = bearing to the transmitter
//!   − heading (degrees, clockwise from the nose), so `d ~ N(m(b), σ²)`.
//!
//! The offset is removed here and nowhere else: the record keeps the raw strengths and adds `diff_db`.

use foxhunt_core::{Observation, SensorModel};
use foxhunt_dsp::{PairAnalyzer, PairConfig, PairStrength};
use num_complex::Complex32;

use crate::source::{Channel, SdrError};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverConfig {
    pub pair: PairConfig,
    /// Front-minus-rear channel gain offset subtracted from every difference: the antenna model's
    /// `offset_db` (see the module's sign convention).
    pub channel_offset_db: f64,
    /// The louder channel's peak must stand this far above its noise floor. The default, 6 dB, sits
    /// well above the largest noise-only peak of a gated window (about 3 dB for a 20 ms pulse), so noise
    /// is never reported as an observation.
    pub snr_margin_db: f32,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        Self { pair: PairConfig::default(), channel_offset_db: 0.0, snr_margin_db: 6.0 }
    }
}

/// A noise floor below this holds no receiver noise at all. The least noise an 8-bit dongle can show,
/// one LSB of dither, reads −73 dB per bin of the default 1024-point spectrum (measured with
/// `foxhunt observe` on such a recording), and 8 more bits lower it by 48 dB; only digital zeros or a
/// constant (whose window sidelobes then make a "peak" 100 dB above nothing) go below −150 dB.
pub const MIN_NOISE_FLOOR_DB: f32 = -150.0;

/// Why a window gave no observation. The filter must never be fed noise, so these are explicit.
#[derive(Debug, Clone, PartialEq)]
pub enum NoObservation {
    /// Neither channel stood above its noise floor by the margin.
    BelowSnrMargin { snr_db: f32, margin_db: f32 },
    /// A channel delivered no samples for `silent_s`.
    Stalled { channel: Channel, silent_s: f64 },
    /// A channel failed or ended.
    ChannelFailed { channel: Channel, message: String },
    /// A channel's spectrum has no noise in it (or is not a number): zeros, a constant, or samples out
    /// of range. No receiver is that quiet, so its "peak" would be a numerical artefact.
    NoNoise { channel: Channel, floor_db: f32 },
}

impl std::fmt::Display for NoObservation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::BelowSnrMargin { snr_db, margin_db } => {
                write!(f, "below SNR margin: {snr_db:.1} dB < {margin_db:.1} dB")
            }
            Self::Stalled { channel, silent_s } => {
                write!(f, "{channel} channel stalled: no samples for {silent_s:.1} s")
            }
            Self::ChannelFailed { channel, message } => write!(f, "{channel} channel failed: {message}"),
            Self::NoNoise { channel, floor_db } => write!(
                f,
                "{channel} channel has no noise floor ({floor_db:.0} dB): zeros, a constant or bad samples, not a receiver"
            ),
        }
    }
}

/// The record of one measurement window. `z` and `diff_db` follow the module's sign convention; a
/// window without a usable measurement has a `reason` (and `z = None`).
#[derive(Debug, Clone, PartialEq)]
pub struct RadioRecord {
    /// Start of the window, seconds of sample time since capture began.
    pub t_s: f64,
    /// Raw strengths as measured (no offset applied), dB, when measured.
    pub front_db: Option<f32>,
    pub rear_db: Option<f32>,
    /// `front_db − rear_db − channel_offset_db`, dB, when both strengths were measured.
    pub diff_db: Option<f64>,
    /// The louder channel's SNR.
    pub snr_db: Option<f32>,
    /// `diff_db > 0` (front louder) when the window is usable.
    pub z: Option<bool>,
    pub reason: Option<NoObservation>,
    /// The raw analysis, for logging and tuning.
    pub strength: Option<PairStrength>,
}

impl RadioRecord {
    /// A window with no measurement at all (stall, failure).
    pub fn none(t_s: f64, reason: NoObservation) -> Self {
        Self {
            t_s,
            front_db: None,
            rear_db: None,
            diff_db: None,
            snr_db: None,
            z: None,
            reason: Some(reason),
            strength: None,
        }
    }

    /// What the filter of `sensor` receives from this window: the bit `z` for the FOV sensors, the
    /// offset-corrected difference for the soft sensor. `None` when the window had no usable
    /// measurement, or when two antennas cannot feed the sensor (an absolute bearing).
    pub fn to_observation(&self, sensor: &SensorModel) -> Option<Observation> {
        if self.reason.is_some() {
            return None;
        }
        sensor.observation_from_difference(self.diff_db?)
    }
}

pub struct Observer {
    config: ObserverConfig,
    analyzer: PairAnalyzer,
}

impl Observer {
    pub fn new(config: ObserverConfig, sample_rate_hz: f64) -> Result<Self, SdrError> {
        if !(config.snr_margin_db.is_finite() && config.snr_margin_db >= 0.0) {
            return Err(SdrError::out_of_range(
                "snr_margin_db",
                "a non-negative number of dB",
                config.snr_margin_db,
            ));
        }
        if !config.channel_offset_db.is_finite() {
            return Err(SdrError::out_of_range(
                "channel_offset_db",
                "a finite number of dB",
                config.channel_offset_db,
            ));
        }
        Ok(Self { config, analyzer: PairAnalyzer::new(config.pair, sample_rate_hz)? })
    }

    pub fn config(&self) -> &ObserverConfig {
        &self.config
    }

    /// Analyses one time-aligned window (equal lengths, at least one FFT segment).
    pub fn observe(
        &mut self,
        t_s: f64,
        front: &[Complex32],
        rear: &[Complex32],
    ) -> Result<RadioRecord, SdrError> {
        let strength = self.analyzer.analyze(front, rear)?;
        let front_db = strength.front.peak_db;
        let rear_db = strength.rear.peak_db;
        let diff_db = f64::from(front_db) - f64::from(rear_db) - self.config.channel_offset_db;
        let snr_db = strength.front.snr_db.max(strength.rear.snr_db);
        let dead = [(Channel::Front, &strength.front), (Channel::Rear, &strength.rear)]
            .into_iter()
            .find(|(_, s)| !(s.floor_db >= MIN_NOISE_FLOOR_DB && s.peak_db.is_finite()));
        // Written so that a NaN anywhere gives no observation.
        let (z, reason) = if let Some((channel, s)) = dead {
            (None, Some(NoObservation::NoNoise { channel, floor_db: s.floor_db }))
        } else if !(snr_db >= self.config.snr_margin_db && diff_db.is_finite()) {
            (None, Some(NoObservation::BelowSnrMargin { snr_db, margin_db: self.config.snr_margin_db }))
        } else {
            (Some(diff_db > 0.0), None)
        };
        Ok(RadioRecord {
            t_s,
            front_db: Some(front_db),
            rear_db: Some(rear_db),
            diff_db: Some(diff_db),
            snr_db: Some(snr_db),
            z,
            reason,
            strength: Some(strength),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxhunt_core::antenna::default_model;
    use foxhunt_core::sensor::{
        BearingLikelihood, BearingSensor, CalibratedFov, FovSensor, Pattern, SoftSensor,
    };

    fn sensors() -> [SensorModel; 4] {
        let pattern = Pattern::new(&default_model(), None).unwrap();
        [
            SensorModel::Fov(FovSensor::new(120.0, 0.1).unwrap()),
            SensorModel::FovCalibrated(CalibratedFov::new(pattern.clone())),
            SensorModel::Soft(SoftSensor::new(pattern)),
            SensorModel::Bearing(BearingSensor::new(10.0, BearingLikelihood::default()).unwrap()),
        ]
    }

    fn usable(diff_db: f64) -> RadioRecord {
        RadioRecord {
            t_s: 2.0,
            front_db: Some(-40.0),
            rear_db: Some(-45.0),
            diff_db: Some(diff_db),
            snr_db: Some(20.0),
            z: Some(diff_db > 0.0),
            reason: None,
            strength: None,
        }
    }

    #[test]
    fn silence_and_constants_are_not_observations() {
        let mut observer = Observer::new(ObserverConfig::default(), 240e3).unwrap();
        let n = 24_000;
        for value in [Complex32::new(0.0, 0.0), Complex32::new(0.0039, 0.0039)] {
            let flat = vec![value; n];
            let r = observer.observe(0.0, &flat, &flat).unwrap();
            assert_eq!(r.z, None, "{r:?}");
            assert!(matches!(r.reason, Some(NoObservation::NoNoise { .. })), "{r:?}");
            assert!(r.to_observation(&sensors()[2]).is_none());
        }
    }

    #[test]
    fn a_usable_window_feeds_the_bit_or_the_difference() {
        let [fov, calibrated, soft, bearing] = sensors();
        for diff_db in [-7.5, 2.25] {
            let record = usable(diff_db);
            let bit = Some(Observation::Fov { front_louder: diff_db > 0.0 });
            assert_eq!(record.to_observation(&fov), bit);
            assert_eq!(record.to_observation(&calibrated), bit);
            assert_eq!(record.to_observation(&soft), Some(Observation::Soft { diff_db }));
            assert_eq!(record.to_observation(&bearing), None, "two antennas give no bearing");
        }
    }

    #[test]
    fn a_window_with_a_reason_feeds_nothing() {
        let below = RadioRecord {
            z: None,
            reason: Some(NoObservation::BelowSnrMargin { snr_db: 3.0, margin_db: 6.0 }),
            ..usable(4.0)
        };
        let stalled =
            RadioRecord::none(1.0, NoObservation::Stalled { channel: Channel::Rear, silent_s: 1.5 });
        for sensor in sensors() {
            assert_eq!(below.to_observation(&sensor), None, "{}", sensor.name());
            assert_eq!(stalled.to_observation(&sensor), None, "{}", sensor.name());
        }
    }

    #[test]
    fn the_offset_is_subtracted_once_and_sets_the_bit() {
        // A tone 5 dB louder on the front channel; the front dongle/cable adds 8 dB of its own (offset
        // +8), so offset-corrected the rear is 3 dB louder and z = 0.
        use rand::{Rng, SeedableRng, rngs::SmallRng};
        let rate_hz = 48e3;
        let mut rng = SmallRng::seed_from_u64(3);
        let mut tone = |amplitude: f32| -> Vec<Complex32> {
            (0..16_384)
                .map(|i| {
                    let noise = Complex32::new(rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5) * 1e-3;
                    Complex32::from_polar(amplitude, 2.0 * std::f32::consts::PI * 0.1 * i as f32) + noise
                })
                .collect()
        };
        let (front, rear) = (tone(10f32.powf(5.0 / 20.0) * 0.1), tone(0.1));
        let config = |channel_offset_db| ObserverConfig { channel_offset_db, ..Default::default() };
        let raw = Observer::new(config(0.0), rate_hz).unwrap().observe(0.0, &front, &rear).unwrap();
        let corrected = Observer::new(config(8.0), rate_hz).unwrap().observe(0.0, &front, &rear).unwrap();
        assert_eq!(
            (raw.front_db, raw.rear_db),
            (corrected.front_db, corrected.rear_db),
            "raw strengths kept"
        );
        let raw_diff = raw.diff_db.unwrap();
        assert!((raw_diff - 5.0).abs() < 0.1, "{raw_diff}");
        assert!((corrected.diff_db.unwrap() - (raw_diff - 8.0)).abs() < 1e-9);
        assert_eq!((raw.z, corrected.z), (Some(true), Some(false)));
    }

    #[test]
    fn a_non_finite_offset_is_refused() {
        let config = ObserverConfig { channel_offset_db: f64::NAN, ..Default::default() };
        let err = Observer::new(config, 48e3).err().unwrap().to_string();
        assert!(err.contains("channel_offset_db"), "{err}");
    }
}
