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

use foxhunt_core::{Observation, SensorModel, snr};
use foxhunt_dsp::{ChannelStrength, PairAnalyzer, PairConfig, PairStrength};
use num_complex::Complex32;

use foxhunt_core::antenna::Antenna;

use crate::source::SdrError;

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

/// A spectrum bin above this is not a receiver's. Samples are scaled so full scale is magnitude 1, so
/// an 8- or 16-bit dongle's strongest carrier reads at most +3 dB; +100 dB leaves room for cf32
/// recordings written at integer scale (±32768 reads +90 dB). Samples of ~1e18, or random bytes read as
/// cf32, read far above it or overflow to infinity.
pub const MAX_POWER_DB: f32 = 100.0;

/// Why a window gave no observation. The filter must never be fed noise, so these are explicit.
#[derive(Debug, Clone, PartialEq)]
pub enum NoObservation {
    /// Neither channel stood above its noise floor by the margin.
    BelowSnrMargin { snr_db: f32, margin_db: f32 },
    /// A channel delivered no samples for `silent_s`.
    Stalled { channel: Antenna, silent_s: f64 },
    /// A channel failed or ended.
    ChannelFailed { channel: Antenna, message: String },
    /// A channel's spectrum has no noise in it (or is not a number): zeros, a constant, or samples out
    /// of range. No receiver is that quiet, so its "peak" would be a numerical artefact.
    NoNoise { channel: Antenna, floor_db: f32 },
    /// A channel's spectrum is not a receiver's at the other end: its largest bin (DC included) is
    /// above [`MAX_POWER_DB`], infinite or NaN. Samples out of range, e.g. the wrong format.
    OutOfRange { channel: Antenna, max_bin_db: f32 },
}

impl NoObservation {
    /// Why `strength` cannot be a receiver's channel, if it cannot: samples out of range, or no noise
    /// (or a strength that is not a number). The one test of a channel; written so a NaN fails it.
    pub fn channel_fault(channel: Antenna, strength: &ChannelStrength) -> Option<Self> {
        if strength.max_bin_db.is_nan() || strength.max_bin_db > MAX_POWER_DB {
            Some(Self::OutOfRange { channel, max_bin_db: strength.max_bin_db })
        } else if !(strength.floor_db >= MIN_NOISE_FLOOR_DB && strength.peak_db.is_finite()) {
            Some(Self::NoNoise { channel, floor_db: strength.floor_db })
        } else {
            None
        }
    }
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
            Self::OutOfRange { channel, max_bin_db } if max_bin_db.is_finite() => write!(
                f,
                "{channel} channel: samples out of range (a bin at {max_bin_db:+.0} dB full scale, a receiver's stay under {MAX_POWER_DB:+.0} dB); is the sample format right?"
            ),
            Self::OutOfRange { channel, .. } => write!(
                f,
                "{channel} channel: non-finite power (samples out of range); is the sample format right?"
            ),
        }
    }
}

/// A channel's strength less its noise floor, dB (`foxhunt_core::snr`): its floor plus
/// 10 log10 of the carrier-to-noise ratio, which the raw peak (carrier plus noise) overstates at a weak
/// signal. What the calibration's rotation samples and the observations both use.
pub fn corrected_db(channel: &ChannelStrength, segments: usize) -> f64 {
    f64::from(channel.floor_db) + snr::corrected_db(f64::from(channel.snr_db), segments)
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
    /// The front-minus-rear difference of the strengths less their noise floors (`corrected_db`), less
    /// `channel_offset_db`, dB, when both strengths were measured: at a strong signal
    /// `front_db − rear_db − channel_offset_db`; at a weak one not squeezed toward 0 dB by the noise.
    pub diff_db: Option<f64>,
    /// The deviation the receivers' noise gives that difference at these SNRs
    /// (`foxhunt_core::snr::difference_sd_db`), dB.
    pub noise_sd_db: Option<f64>,
    /// The louder channel's SNR.
    pub snr_db: Option<f32>,
    /// `diff_db > 0` (front louder) when the window is usable.
    pub z: Option<bool>,
    pub reason: Option<NoObservation>,
    /// A signal outside the channel louder than the channel's own peak: a warning, never the strength.
    pub out_of_band: Option<OutOfBand>,
    /// The raw analysis, for logging and tuning.
    pub strength: Option<PairStrength>,
}

/// A signal outside the channel (the band around the named frequency) that stands above the SNR margin
/// and is louder than the channel's peak: another transmitter or an interferer, on the louder such
/// channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutOfBand {
    pub channel: Antenna,
    /// How far it is above that channel's peak.
    pub above_channel_db: f32,
    /// Relative to the tuned centre.
    pub offset_hz: f64,
}

impl RadioRecord {
    /// A window with no measurement at all (stall, failure).
    pub fn none(t_s: f64, reason: NoObservation) -> Self {
        Self {
            t_s,
            front_db: None,
            rear_db: None,
            diff_db: None,
            noise_sd_db: None,
            snr_db: None,
            z: None,
            reason: Some(reason),
            out_of_band: None,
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
        match sensor.observation_from_difference(self.diff_db?)? {
            Observation::Soft { diff_db, .. } => {
                Some(Observation::Soft { diff_db, noise_sd_db: self.noise_sd_db.unwrap_or(0.0) })
            }
            other => Some(other),
        }
    }

    /// `to_observation`, but a window below the SNR margin is a silence (`Observation::Silent`), for a
    /// filter with a link model that weighs one. A stall or a fault is still no observation: it says
    /// nothing of the transmitter.
    pub fn to_observation_or_silence(&self, sensor: &SensorModel) -> Option<Observation> {
        match self.reason {
            Some(NoObservation::BelowSnrMargin { .. }) => Some(Observation::Silent),
            _ => self.to_observation(sensor),
        }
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
        let channels = [(Antenna::Front, &strength.front), (Antenna::Rear, &strength.rear)];
        if let Some(fault) = channels.iter().find_map(|(c, s)| NoObservation::channel_fault(*c, s)) {
            // Strengths of samples out of range mean nothing; only a channel without noise keeps them,
            // for tuning (they are finite there).
            let finite = |v: f32| Some(v).filter(|v| v.is_finite());
            let (front_db, rear_db) = match fault {
                NoObservation::OutOfRange { .. } => (None, None),
                _ => (finite(strength.front.peak_db), finite(strength.rear.peak_db)),
            };
            return Ok(RadioRecord {
                front_db,
                rear_db,
                strength: Some(strength),
                ..RadioRecord::none(t_s, fault)
            });
        }
        let margin_db = self.config.snr_margin_db;
        let front_db = strength.front.peak_db;
        let rear_db = strength.rear.peak_db;
        let segments = strength.segments_averaged;
        let diff_db = corrected_db(&strength.front, segments)
            - corrected_db(&strength.rear, segments)
            - self.config.channel_offset_db;
        let noise_sd_db = snr::difference_sd_db(
            f64::from(strength.front.snr_db),
            f64::from(strength.rear.snr_db),
            segments,
        );
        let snr_db = strength.front.snr_db.max(strength.rear.snr_db);
        // Written so that a NaN anywhere gives no observation.
        let (z, reason) = if !(snr_db >= margin_db && diff_db.is_finite()) {
            (None, Some(NoObservation::BelowSnrMargin { snr_db, margin_db }))
        } else {
            (Some(diff_db > 0.0), None)
        };
        let out_of_band = channels
            .iter()
            .filter_map(|(channel, s)| {
                let outside = s.outside?;
                (outside.peak_db - s.floor_db >= margin_db).then_some(OutOfBand {
                    channel: *channel,
                    above_channel_db: outside.peak_db - s.peak_db,
                    offset_hz: outside.offset_hz,
                })
            })
            .max_by(|a, b| a.above_channel_db.total_cmp(&b.above_channel_db));
        Ok(RadioRecord {
            t_s,
            front_db: Some(front_db),
            rear_db: Some(rear_db),
            diff_db: Some(diff_db),
            noise_sd_db: Some(noise_sd_db),
            snr_db: Some(snr_db),
            z,
            reason,
            out_of_band,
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
            noise_sd_db: Some(0.0),
            snr_db: Some(20.0),
            z: Some(diff_db > 0.0),
            reason: None,
            out_of_band: None,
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

    /// 16 384 samples of a +0.1 cycles/sample tone over noise, `amplitude` loud.
    fn tone(seed: u64, amplitude: f32) -> Vec<Complex32> {
        use rand::{Rng, SeedableRng, rngs::SmallRng};
        let mut rng = SmallRng::seed_from_u64(seed);
        (0..16_384)
            .map(|i| {
                let noise = Complex32::new(rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5) * 1e-3;
                Complex32::from_polar(amplitude, 2.0 * std::f32::consts::PI * 0.1 * i as f32) + noise
            })
            .collect()
    }

    #[test]
    fn samples_out_of_range_are_no_observation_with_the_reason() {
        use crate::format::SampleFormat;
        use rand::{RngCore, SeedableRng, rngs::SmallRng};
        let mut observer = Observer::new(ObserverConfig::default(), 48e3).unwrap();
        let good = tone(1, 0.1);
        let mut random = vec![0u8; good.len() * 8];
        SmallRng::seed_from_u64(2).fill_bytes(&mut random);
        let mut random_cf32 = vec![Complex32::default(); good.len()];
        SampleFormat::Cf32.decode(&random, &mut random_cf32);
        let huge: Vec<Complex32> = good.iter().map(|s| s * 1e18).collect();
        for (name, bad) in [("1e18", huge), ("random cf32", random_cf32)] {
            for (front, rear, channel) in [(&bad, &good, Antenna::Front), (&good, &bad, Antenna::Rear)] {
                let r = observer.observe(0.0, front, rear).unwrap();
                assert_eq!((r.z, r.diff_db, r.snr_db, r.front_db), (None, None, None, None), "{name}: {r:?}");
                match &r.reason {
                    Some(NoObservation::OutOfRange { channel: c, .. }) => assert_eq!(*c, channel, "{name}"),
                    other => panic!("{name}: {other:?}"),
                }
                let text = r.reason.as_ref().unwrap().to_string();
                assert!(text.contains("out of range") && text.contains(channel.name()), "{name}: {text}");
            }
        }
        // Full scale is fine, and so is a cf32 recording at integer scale.
        for amplitude in [1.0, 32768.0] {
            let r = observer.observe(0.0, &tone(3, amplitude), &tone(4, amplitude / 2.0)).unwrap();
            assert_eq!((r.z, r.reason.clone()), (Some(true), None), "amplitude {amplitude}: {r:?}");
        }
    }

    #[test]
    fn a_louder_signal_outside_the_channel_is_a_warning_not_the_strength() {
        // The channel: ±2 kHz around the tone at +4.8 kHz (48 kHz rate, 0.1 cycles/sample). A carrier
        // 20 dB louder at -12 kHz on both channels.
        let rate_hz = 48e3;
        let band = foxhunt_dsp::BandSpec::AroundOffset {
            offset_hz: 4.8e3,
            half_width_hz: 2e3,
            dc_guard_bins: foxhunt_dsp::DC_GUARD_BINS,
        };
        let config =
            ObserverConfig { pair: PairConfig { band, ..PairConfig::default() }, ..Default::default() };
        let mut observer = Observer::new(config, rate_hz).unwrap();
        let with_interferer = |seed, amplitude| -> Vec<Complex32> {
            tone(seed, amplitude)
                .into_iter()
                .enumerate()
                .map(|(i, s)| s + Complex32::from_polar(1.0, -2.0 * std::f32::consts::PI * 0.25 * i as f32))
                .collect()
        };
        let r = observer.observe(0.0, &with_interferer(5, 0.05), &with_interferer(6, 0.1)).unwrap();
        assert_eq!(r.z, Some(false), "the channel decides: the rear's tone is louder, {r:?}");
        let warning = r.out_of_band.expect("the interferer is reported");
        assert!((warning.offset_hz + 12e3).abs() < 100.0, "{warning:?}");
        assert_eq!(warning.channel, Antenna::Front, "the larger excess: the front's tone is weaker");
        assert!((warning.above_channel_db - 26.0).abs() < 1.0, "{warning:?}");
        let clean = observer.observe(0.0, &tone(7, 0.05), &tone(8, 0.1)).unwrap();
        assert_eq!((clean.z, clean.out_of_band), (Some(false), None));
    }

    #[test]
    fn a_usable_window_feeds_the_bit_or_the_difference() {
        let [fov, calibrated, soft, bearing] = sensors();
        for diff_db in [-7.5, 2.25] {
            let record = usable(diff_db);
            let bit = Some(Observation::Fov { front_louder: diff_db > 0.0 });
            assert_eq!(record.to_observation(&fov), bit);
            assert_eq!(record.to_observation(&calibrated), bit);
            assert_eq!(record.to_observation(&soft), Some(Observation::soft(diff_db)));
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
            RadioRecord::none(1.0, NoObservation::Stalled { channel: Antenna::Rear, silent_s: 1.5 });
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
