//! Pulse detection on a frame-wise power series: frames standing above a robust noise floor.

use crate::DspError;
use crate::strength::median_in_place;

/// Thresholds for calling a frame "on the pulse".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseConfig {
    /// A frame must exceed the floor by at least this much (dB)...
    pub min_margin_db: f32,
    /// ...and by this many robust standard deviations (1.4826 MAD), whichever is higher. The MAD term
    /// adapts to how noisy the series is (few averages per frame: large spread).
    pub mad_k: f32,
    /// Frames added on each side of every detected run, so the pulse's partial edge frames count too.
    pub dilate_frames: usize,
}

impl Default for PulseConfig {
    fn default() -> Self {
        Self { min_margin_db: 3.0, mad_k: 6.0, dilate_frames: 1 }
    }
}

impl PulseConfig {
    /// Finite, non-negative thresholds: a NaN one would find no pulse, silently.
    pub fn validate(&self) -> Result<(), DspError> {
        let check = |name, value: f32| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(DspError::OutOfRange { name, expected: "a finite number >= 0", value: value.to_string() })
            }
        };
        check("pulse min_margin_db", self.min_margin_db)?;
        check("pulse mad_k", self.mad_k)
    }
}

/// Which frames are on a pulse.
#[derive(Debug, Clone, PartialEq)]
pub struct PulseDetection {
    pub active: Vec<bool>,
    /// Median of the series.
    pub floor: f32,
    /// The level a frame had to exceed.
    pub threshold: f32,
}

impl PulseDetection {
    pub fn active_count(&self) -> usize {
        self.active.iter().filter(|a| **a).count()
    }
}

/// Marks the frames of `frame_power` (linear power, one value per frame) that stand above the series'
/// robust noise floor. The floor is the median, so pulses must cover under half the frames to be found;
/// a transmitter that is on most of the time simply gives no (or almost all) active frames.
pub fn detect_pulses(frame_power: &[f32], config: &PulseConfig) -> Result<PulseDetection, DspError> {
    config.validate()?;
    if frame_power.is_empty() {
        return Err(DspError::TooFewSamples { needed: 1, got: 0 });
    }
    if let Some(bad) = frame_power.iter().find(|p| !p.is_finite() || **p < 0.0) {
        return Err(DspError::OutOfRange {
            name: "frame power",
            expected: "finite, non-negative values",
            value: bad.to_string(),
        });
    }
    let mut scratch = frame_power.to_vec();
    let floor = median_in_place(&mut scratch);
    scratch.iter_mut().for_each(|p| *p = (*p - floor).abs());
    let mad = median_in_place(&mut scratch);
    let threshold =
        (floor * 10f32.powf(config.min_margin_db / 10.0)).max(floor + config.mad_k * 1.4826 * mad);
    let above: Vec<bool> = frame_power.iter().map(|p| *p > threshold).collect();
    let mut active = above.clone();
    for (i, _) in above.iter().enumerate().filter(|(_, a)| **a) {
        let lo = i.saturating_sub(config.dilate_frames);
        let hi = (i + config.dilate_frames + 1).min(active.len());
        active[lo..hi].iter_mut().for_each(|a| *a = true);
    }
    Ok(PulseDetection { active, floor, threshold })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_pulse_and_its_edges() {
        let mut series = vec![1.0f32; 100];
        // Slight noise so the MAD is not zero.
        for (i, p) in series.iter_mut().enumerate() {
            *p += 0.05 * ((i * 7919) % 13) as f32 / 13.0;
        }
        series[40..45].iter_mut().for_each(|p| *p = 8.0);
        let found = detect_pulses(&series, &PulseConfig::default()).unwrap();
        assert_eq!(found.active_count(), 7);
        assert!(found.active[39] && found.active[45] && !found.active[38] && !found.active[46]);
        assert!(found.threshold > 1.9 && found.threshold < 8.0, "threshold {}", found.threshold);
    }

    #[test]
    fn steady_noise_gives_no_pulse() {
        let series: Vec<f32> = (0..200).map(|i| 1.0 + 0.1 * ((i * 31) % 17) as f32 / 17.0).collect();
        let found = detect_pulses(&series, &PulseConfig::default()).unwrap();
        assert_eq!(found.active_count(), 0);
    }

    #[test]
    fn rejects_empty_and_non_finite_series() {
        assert!(detect_pulses(&[], &PulseConfig::default()).is_err());
        assert!(detect_pulses(&[1.0, f32::NAN], &PulseConfig::default()).is_err());
        assert!(detect_pulses(&[1.0, -1.0], &PulseConfig::default()).is_err());
        let nan = PulseConfig { mad_k: f32::NAN, ..PulseConfig::default() };
        assert!(detect_pulses(&[1.0, 1.0], &nan).is_err());
    }
}
