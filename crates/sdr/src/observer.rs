//! The `Observer`: one front/rear window in, one observation (z) or a reason for none out.

use foxhunt_dsp::{PairAnalyzer, PairConfig, PairStrength};
use num_complex::Complex32;

use crate::source::{Channel, SdrError};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverConfig {
    pub pair: PairConfig,
    /// Added to each channel's strength: the calibrated dongle/cable offsets (`foxhunt calibrate`).
    pub front_offset_db: f32,
    pub rear_offset_db: f32,
    /// The louder channel's peak must stand this far above its noise floor. The default, 6 dB, sits
    /// well above the largest noise-only peak of a gated window (about 3 dB for a 20 ms pulse), so noise
    /// is never reported as an observation.
    pub snr_margin_db: f32,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        Self { pair: PairConfig::default(), front_offset_db: 0.0, rear_offset_db: 0.0, snr_margin_db: 6.0 }
    }
}

/// Why a window gave no observation. The filter must never be fed noise, so these are explicit.
#[derive(Debug, Clone, PartialEq)]
pub enum NoObservation {
    /// Neither channel stood above its noise floor by the margin.
    BelowSnrMargin { snr_db: f32, margin_db: f32 },
    /// A channel delivered no samples for `silent_s`.
    Stalled { channel: Channel, silent_s: f64 },
    /// A channel failed or ended.
    ChannelFailed { channel: Channel, message: String },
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
        }
    }
}

/// One window's result. `z` is `Some(true)` when the front is louder, `None` with a `reason` otherwise.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Start of the window, seconds of sample time since capture began.
    pub t_s: f64,
    /// Calibrated strengths (dB), when measured.
    pub front_db: Option<f32>,
    pub rear_db: Option<f32>,
    /// The louder channel's SNR.
    pub snr_db: Option<f32>,
    pub z: Option<bool>,
    pub reason: Option<NoObservation>,
    /// The raw analysis, for logging and tuning.
    pub strength: Option<PairStrength>,
}

impl Observation {
    /// A window with no measurement at all (stall, failure).
    pub fn none(t_s: f64, reason: NoObservation) -> Self {
        Self {
            t_s,
            front_db: None,
            rear_db: None,
            snr_db: None,
            z: None,
            reason: Some(reason),
            strength: None,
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
        for (name, offset) in
            [("front_offset_db", config.front_offset_db), ("rear_offset_db", config.rear_offset_db)]
        {
            if !offset.is_finite() {
                return Err(SdrError::out_of_range(name, "a finite number of dB", offset));
            }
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
    ) -> Result<Observation, SdrError> {
        let strength = self.analyzer.analyze(front, rear)?;
        let front_db = strength.front.peak_db + self.config.front_offset_db;
        let rear_db = strength.rear.peak_db + self.config.rear_offset_db;
        let snr_db = strength.front.snr_db.max(strength.rear.snr_db);
        let (z, reason) = if snr_db < self.config.snr_margin_db {
            (None, Some(NoObservation::BelowSnrMargin { snr_db, margin_db: self.config.snr_margin_db }))
        } else {
            (Some(front_db > rear_db), None)
        };
        Ok(Observation {
            t_s,
            front_db: Some(front_db),
            rear_db: Some(rear_db),
            snr_db: Some(snr_db),
            z,
            reason,
            strength: Some(strength),
        })
    }
}
