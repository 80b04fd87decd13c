//! Front/rear strength on the same sample-time frames, with pulse gating.
//!
//! Both channels are cut into the same FFT segments and the segments grouped into frames of about
//! `frame_s`. A pulse detector runs on a per-frame statistic that sums both channels, so a frame is "on
//! the pulse" for both channels or for neither. Strength is then the largest band bin of each channel's
//! PSD averaged over the pulse frames only (or over every frame when the transmitter is not pulsed), so a
//! 20 ms pulse is not diluted by the 980 ms of noise around it.

use num_complex::Complex32;

use crate::DspError;
use crate::pulse::{PulseConfig, detect_pulses};
use crate::strength::{BandBins, BandSpec, largest_bin, power_db};
use crate::welch::{Welch, WelchConfig, bin_offset_hz};

/// When to average over pulse frames only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PulseGating {
    /// Always average the whole window (a continuous carrier).
    Off,
    /// Gate on detected pulses when they cover less than `max_active_fraction` of the frames; otherwise
    /// (continuous or bursty transmitter on most of the window) average every frame.
    Auto { max_active_fraction: f32 },
}

impl Default for PulseGating {
    fn default() -> Self {
        Self::Auto { max_active_fraction: 0.5 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairConfig {
    pub welch: WelchConfig,
    pub band: BandSpec,
    /// Frame length for pulse detection: short against a pulse (20 ms collars), long enough to average a
    /// few segments.
    pub frame_s: f64,
    pub pulse: PulseConfig,
    pub gating: PulseGating,
}

impl Default for PairConfig {
    fn default() -> Self {
        Self {
            welch: WelchConfig::default(),
            band: BandSpec::default(),
            frame_s: 0.002,
            pulse: PulseConfig::default(),
            gating: PulseGating::default(),
        }
    }
}

/// One channel's strength estimate, in dB relative to full scale squared (uncalibrated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelStrength {
    /// The largest band bin.
    pub peak_db: f32,
    /// The median band bin of the same spectrum.
    pub floor_db: f32,
    pub snr_db: f32,
    /// Where the peak is, relative to the tuned centre.
    pub peak_offset_hz: f64,
    /// The largest bin of the window's whole spectrum, DC included, dB: NaN or +inf when the samples
    /// overflowed the arithmetic. What tells samples out of range from a receiver's.
    pub max_bin_db: f32,
    /// When the band is a channel ([`BandSpec::AroundOffset`]): the strongest bin outside it (DC guard
    /// left out), if that bin is louder than the channel's peak.
    pub outside: Option<OutsidePeak>,
}

/// A bin outside the channel louder than the channel's peak: another transmitter or an interferer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutsidePeak {
    pub peak_db: f32,
    /// Relative to the tuned centre.
    pub offset_hz: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairStrength {
    pub front: ChannelStrength,
    pub rear: ChannelStrength,
    pub frames: usize,
    /// Frames averaged when gated on pulses; `None` when the whole window was averaged.
    pub pulse_frames: Option<usize>,
    /// FFT segments averaged into each strength: what sets its noise (`foxhunt_core::snr`). They
    /// are independent without overlap (the default); with overlap this overstates their number.
    pub segments_averaged: usize,
}

/// Reusable dual-channel analyser (buffers are kept between windows).
#[derive(Debug)]
pub struct PairAnalyzer {
    config: PairConfig,
    sample_rate_hz: f64,
    welch: Welch,
    band: BandBins,
    /// The whole band less the DC guard, when `band` is a channel: where an outside peak is looked for.
    whole_band: Option<BandBins>,
    segments_per_frame: usize,
    frame_power: [Vec<f32>; 2],
    frame_segments: Vec<usize>,
    /// Each channel's PSD over the whole window.
    whole: [Vec<f32>; 2],
    spectrum: Vec<f32>,
    scratch: Vec<f32>,
    /// The pulse detector's per-frame statistic, kept to reuse its allocation.
    statistic: Vec<f32>,
}

impl PairAnalyzer {
    pub fn new(config: PairConfig, sample_rate_hz: f64) -> Result<Self, DspError> {
        let welch = Welch::new(config.welch)?;
        let band = BandBins::new(config.band, welch.fft_size(), sample_rate_hz)?;
        let whole_band = match config.band {
            BandSpec::WholeBand { .. } => None,
            BandSpec::AroundOffset { dc_guard_bins, .. } => {
                Some(BandBins::new(BandSpec::WholeBand { dc_guard_bins }, welch.fft_size(), sample_rate_hz)?)
            }
        };
        if !(config.frame_s.is_finite() && config.frame_s > 0.0) {
            return Err(DspError::OutOfRange {
                name: "frame_s",
                expected: "a positive duration in seconds",
                value: config.frame_s.to_string(),
            });
        }
        config.pulse.validate()?;
        if let PulseGating::Auto { max_active_fraction } = config.gating
            && !(max_active_fraction > 0.0 && max_active_fraction <= 1.0)
        {
            return Err(DspError::OutOfRange {
                name: "max_active_fraction",
                expected: "a fraction in (0, 1]",
                value: max_active_fraction.to_string(),
            });
        }
        let hop_s = welch.hop() as f64 / sample_rate_hz;
        let segments_per_frame = ((config.frame_s / hop_s).round() as usize).max(1);
        let fft_size = welch.fft_size();
        Ok(Self {
            config,
            sample_rate_hz,
            welch,
            band,
            whole_band,
            segments_per_frame,
            frame_power: [Vec::new(), Vec::new()],
            frame_segments: Vec::new(),
            whole: [Vec::new(), Vec::new()],
            spectrum: vec![0.0; fft_size],
            scratch: Vec::with_capacity(fft_size),
            statistic: Vec::new(),
        })
    }

    pub fn config(&self) -> &PairConfig {
        &self.config
    }

    /// Fewest samples per channel that `analyze` accepts.
    pub fn min_samples(&self) -> usize {
        self.welch.fft_size()
    }

    /// Front and rear strength for one time-aligned window (`front[i]` and `rear[i]` sampled together).
    pub fn analyze(&mut self, front: &[Complex32], rear: &[Complex32]) -> Result<PairStrength, DspError> {
        if front.len() != rear.len() {
            return Err(DspError::LengthMismatch {
                name: "rear window",
                expected: front.len(),
                got: rear.len(),
            });
        }
        let segments = self.welch.segment_count(front.len());
        if segments == 0 {
            return Err(DspError::TooFewSamples { needed: self.welch.fft_size(), got: front.len() });
        }
        let n = self.welch.fft_size();
        let spf = self.segments_per_frame;
        let frames = segments.div_ceil(spf);
        self.frame_segments.clear();
        self.frame_segments.extend((0..frames).map(|f| spf.min(segments - f * spf)));
        // The whole-window average comes out of the same pass as the frames: the sum of the frames in
        // order, then one scale, as averaging the stored frames afterwards would give.
        let inv_segments = 1.0 / segments as f32;
        for ((samples, acc), whole) in
            [front, rear].into_iter().zip(&mut self.frame_power).zip(&mut self.whole)
        {
            // Every slot is overwritten: only a longer window needs new (zeroed) room.
            acc.resize(frames * n, 0.0);
            whole.resize(n, 0.0);
            self.welch.accumulate_groups(samples, spf, acc, whole)?;
            whole.iter_mut().for_each(|p| *p *= inv_segments);
        }

        let gate = self.pulse_frames(frames, segments)?;
        let mut strengths = [None, None];
        for (channel, strength) in strengths.iter_mut().enumerate() {
            match gate.as_deref() {
                Some(mask) => self.average_frames(channel, mask),
                None => self.spectrum.clone_from(&self.whole[channel]),
            }
            let peak = self.band.peak(&self.spectrum);
            let floor = self.band.median(&self.spectrum, &mut self.scratch);
            let peak_db = power_db(peak.power);
            let floor_db = power_db(floor);
            // The whole band's peak is outside the channel only when some outside bin beats the
            // channel's own peak.
            let outside = self.whole_band.as_ref().map(|whole| whole.peak(&self.spectrum)).and_then(|p| {
                (!self.band.contains(p.bin) && p.power > peak.power).then(|| OutsidePeak {
                    peak_db: power_db(p.power),
                    offset_hz: bin_offset_hz(p.bin, n, self.sample_rate_hz),
                })
            });
            *strength = Some(ChannelStrength {
                peak_db,
                floor_db,
                snr_db: peak_db - floor_db,
                peak_offset_hz: bin_offset_hz(peak.bin, n, self.sample_rate_hz),
                max_bin_db: power_db(largest_bin(&self.whole[channel])),
                outside,
            });
        }
        let [Some(front), Some(rear)] = strengths else { unreachable!("both channels are analysed above") };
        let segments_averaged = match gate.as_deref() {
            Some(mask) => mask.iter().zip(&self.frame_segments).filter(|(on, _)| **on).map(|(_, c)| c).sum(),
            None => segments,
        };
        Ok(PairStrength {
            front,
            rear,
            frames,
            pulse_frames: gate.map(|active| active.iter().filter(|a| **a).count()),
            segments_averaged,
        })
    }

    /// The frames to average over when the window holds pulses, or `None` to average them all.
    fn pulse_frames(&mut self, frames: usize, segments: usize) -> Result<Option<Vec<bool>>, DspError> {
        let PulseGating::Auto { max_active_fraction } = self.config.gating else {
            return Ok(None);
        };
        // A spectrum that is not a number has no pulses to find: the caller sees it in `max_bin_db`.
        if frames < 3 || self.whole.iter().any(|w| !largest_bin(w).is_finite()) {
            return Ok(None);
        }
        let n = self.welch.fft_size();
        // Normalise each channel by its whole-window floor so a dongle with more gain does not dominate.
        let mut floors = [0.0f32; 2];
        for (channel, floor) in floors.iter_mut().enumerate() {
            *floor = self.band.median(&self.whole[channel], &mut self.scratch).max(f32::MIN_POSITIVE);
        }
        debug_assert_eq!(self.frame_segments.iter().sum::<usize>(), segments);
        // Per frame: the largest bin of the floor-normalised sum of both channels. Summing before taking
        // the maximum lets a pulse seen by both antennas stand out further than either alone.
        self.statistic.clear();
        let frame_pairs = self.frame_power[0].chunks_exact(n).zip(self.frame_power[1].chunks_exact(n));
        for ((front, rear), &count) in frame_pairs.zip(&self.frame_segments) {
            let scale = [0, 1].map(|c| 1.0 / (count as f32 * floors[c]));
            self.statistic.push(self.band.peak_power_of_sum(front, scale[0], rear, scale[1]));
        }
        // A channel with (almost) no floor scales its frames past f32: no series to detect pulses in.
        if self.statistic.iter().any(|s| !s.is_finite()) {
            return Ok(None);
        }
        let detection = detect_pulses(&self.statistic, &self.config.pulse)?;
        let active = detection.active_count();
        let gated = active > 0 && (active as f32) < max_active_fraction * frames as f32;
        Ok(gated.then_some(detection.active))
    }

    /// Averages the frames of one channel marked in `only` into `self.spectrum`.
    fn average_frames(&mut self, channel: usize, only: &[bool]) {
        let n = self.welch.fft_size();
        self.spectrum.fill(0.0);
        let mut count = 0usize;
        for (f, frame) in self.frame_power[channel].chunks_exact(n).enumerate() {
            if !only[f] {
                continue;
            }
            count += self.frame_segments[f];
            self.spectrum.iter_mut().zip(frame).for_each(|(s, p)| *s += p);
        }
        let inv = 1.0 / count.max(1) as f32;
        self.spectrum.iter_mut().for_each(|s| *s *= inv);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::SmallRng};
    use rand_distr::StandardNormal;
    use std::f32::consts::PI;

    const RATE_HZ: f64 = 256e3;

    /// Unit-variance complex noise plus a tone at +20 kHz that is on where `on(i)`.
    fn channel(seed: u64, n: usize, amplitude: f32, on: impl Fn(usize) -> bool) -> Vec<Complex32> {
        let mut rng = SmallRng::seed_from_u64(seed);
        (0..n)
            .map(|i| {
                let noise = Complex32::new(rng.sample(StandardNormal), rng.sample(StandardNormal))
                    * std::f32::consts::FRAC_1_SQRT_2;
                let phase = 2.0 * PI * (20e3 / RATE_HZ as f32) * i as f32;
                if on(i) { noise + Complex32::from_polar(amplitude, phase) } else { noise }
            })
            .collect()
    }

    #[test]
    fn the_louder_channel_has_the_higher_peak_at_the_tone() {
        let n = RATE_HZ as usize / 4;
        // Per-bin SNR: amplitude² * N / 1.5 (Hann ENBW) -> 0.03² * 1024 / 1.5 = 0.61 -> about -2 dB rear,
        // 0.1² * 1024 / 1.5 = 6.8 -> about 8 dB front.
        let front = channel(1, n, 0.1, |_| true);
        let rear = channel(2, n, 0.03, |_| true);
        let mut analyzer = PairAnalyzer::new(PairConfig::default(), RATE_HZ).unwrap();
        let result = analyzer.analyze(&front, &rear).unwrap();
        assert_eq!(result.pulse_frames, None, "a continuous tone is not gated");
        assert!((result.front.peak_offset_hz - 20e3).abs() < 300.0, "{:?}", result.front);
        assert!((result.front.snr_db - 8.8).abs() < 1.5, "front snr {}", result.front.snr_db);
        assert!(result.front.peak_db > result.rear.peak_db + 4.0, "{result:?}");
        // Unit-variance noise reads 1.5 / 1024 per bin through a Hann window: -28.3 dB.
        assert!((result.front.floor_db + 28.3).abs() < 0.5 && (result.rear.floor_db + 28.3).abs() < 0.5);
    }

    #[test]
    fn a_short_pulse_is_measured_on_the_pulse_not_on_the_window() {
        let n = RATE_HZ as usize;
        // 20 ms pulse starting at 300 ms; 128-point FFT (2 kHz bins, 40 segments per pulse). Per-bin SNR
        // amplitude² * 128 / 1.5: 10 dB on the front, 4 dB on the rear.
        let pulse = |i: usize| (RATE_HZ as usize * 300 / 1000..RATE_HZ as usize * 320 / 1000).contains(&i);
        let front = channel(3, n, 0.342, pulse);
        let rear = channel(4, n, 0.171, pulse);
        let welch = WelchConfig { fft_size: 128, ..WelchConfig::default() };
        let config = PairConfig { welch, ..PairConfig::default() };
        let mut gated = PairAnalyzer::new(config, RATE_HZ).unwrap();
        let with_gate = gated.analyze(&front, &rear).unwrap();
        let pulse_frames = with_gate.pulse_frames.expect("pulse found");
        assert!((5..=20).contains(&pulse_frames), "{with_gate:?}");
        assert!(with_gate.front.snr_db > 8.0, "{with_gate:?}");
        assert!(with_gate.front.peak_db > with_gate.rear.peak_db + 3.0, "{with_gate:?}");

        let config = PairConfig { gating: PulseGating::Off, ..config };
        let whole = PairAnalyzer::new(config, RATE_HZ).unwrap().analyze(&front, &rear).unwrap();
        assert!(whole.front.snr_db < with_gate.front.snr_db - 5.0, "diluted {whole:?}");
    }

    #[test]
    fn a_louder_carrier_outside_the_channel_is_reported_not_taken() {
        // The channel is ±5 kHz around +20 kHz (the tone of `channel`); a carrier 10 times louder sits
        // at -60 kHz.
        let n = RATE_HZ as usize / 4;
        let interferer = |seed| {
            channel(seed, n, 0.1, |_| true)
                .into_iter()
                .enumerate()
                .map(|(i, s)| s + Complex32::from_polar(1.0, -2.0 * PI * (60e3 / RATE_HZ as f32) * i as f32))
                .collect::<Vec<_>>()
        };
        let (front, rear) = (interferer(5), interferer(6));
        let band = BandSpec::AroundOffset { offset_hz: 20e3, half_width_hz: 5e3, dc_guard_bins: 3 };
        let config = PairConfig { band, ..PairConfig::default() };
        let result = PairAnalyzer::new(config, RATE_HZ).unwrap().analyze(&front, &rear).unwrap();
        for s in [result.front, result.rear] {
            assert!((s.peak_offset_hz - 20e3).abs() < 300.0, "{s:?}");
            let outside = s.outside.expect("the louder carrier outside");
            assert!((outside.offset_hz + 60e3).abs() < 300.0, "{outside:?}");
            assert!((outside.peak_db - s.peak_db - 20.0).abs() < 1.0, "{s:?}");
        }
        // Without the interferer nothing outside beats the channel's tone; over the whole band there is
        // no outside at all.
        let clean = channel(7, n, 0.1, |_| true);
        let result = PairAnalyzer::new(config, RATE_HZ).unwrap().analyze(&clean, &clean).unwrap();
        assert_eq!(result.front.outside, None, "{result:?}");
        let whole =
            PairAnalyzer::new(PairConfig::default(), RATE_HZ).unwrap().analyze(&front, &rear).unwrap();
        assert!(whole.front.outside.is_none() && (whole.front.peak_offset_hz + 60e3).abs() < 300.0);
    }

    #[test]
    fn samples_out_of_range_show_in_the_largest_bin_not_as_an_error() {
        let n = RATE_HZ as usize / 8;
        let good = channel(8, n, 0.1, |_| true);
        let mut analyzer = PairAnalyzer::new(PairConfig::default(), RATE_HZ).unwrap();
        let fine = analyzer.analyze(&good, &good).unwrap();
        assert!(fine.front.max_bin_db.is_finite() && fine.front.max_bin_db < 0.0, "{fine:?}");
        for bad in [Complex32::new(1e18, 1e18), Complex32::new(f32::NAN, 0.0), Complex32::new(3e38, -3e38)] {
            let mut samples = good.clone();
            samples[1000] = bad;
            let result = analyzer.analyze(&samples, &good).unwrap();
            let max_db = result.front.max_bin_db;
            assert!(max_db.is_nan() || max_db > 100.0, "{bad}: {result:?}");
            assert!(result.rear.max_bin_db.is_finite(), "{bad}: {result:?}");
        }
    }

    #[test]
    fn misaligned_or_short_windows_are_errors() {
        let mut analyzer = PairAnalyzer::new(PairConfig::default(), RATE_HZ).unwrap();
        let a = vec![Complex32::default(); 4096];
        assert!(matches!(analyzer.analyze(&a, &a[..4000]), Err(DspError::LengthMismatch { .. })));
        assert!(matches!(analyzer.analyze(&a[..100], &a[..100]), Err(DspError::TooFewSamples { .. })));
        let bad = PairConfig { frame_s: 0.0, ..PairConfig::default() };
        assert!(PairAnalyzer::new(bad, RATE_HZ).is_err());
        for pulse in [
            PulseConfig { min_margin_db: f32::NAN, ..PulseConfig::default() },
            PulseConfig { mad_k: f32::INFINITY, ..PulseConfig::default() },
        ] {
            assert!(PairAnalyzer::new(PairConfig { pulse, ..PairConfig::default() }, RATE_HZ).is_err());
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 64, ..Default::default() })]

        /// Any samples at all (any f32 bits: NaN, inf, 1e38): the analysis never fails or panics, and
        /// whenever the largest bin is finite every strength is finite too.
        #[test]
        fn any_samples_give_finite_strengths_or_say_so_in_the_largest_bin(
            bits in proptest::collection::vec(proptest::prelude::any::<(u32, u32)>(), 256..1024),
            scale_exp in -40i32..40,
        ) {
            let scale = 10f32.powi(scale_exp);
            let samples: Vec<Complex32> =
                bits.iter().map(|&(i, q)| Complex32::new(f32::from_bits(i), f32::from_bits(q)) * scale).collect();
            let welch = WelchConfig { fft_size: 64, ..WelchConfig::default() };
            let band = BandSpec::AroundOffset { offset_hz: 20e3, half_width_hz: 25e3, dc_guard_bins: 3 };
            for band in [band, BandSpec::default()] {
                let config = PairConfig { welch, band, frame_s: 1e-3, ..PairConfig::default() };
                let mut analyzer = PairAnalyzer::new(config, RATE_HZ).unwrap();
                let result = analyzer.analyze(&samples, &samples[..]).unwrap();
                let broken = samples[..64].iter().any(|x| !(x.re.is_finite() && x.im.is_finite()));
                for s in [result.front, result.rear] {
                    proptest::prop_assert!(!(broken && s.max_bin_db.is_finite()), "{:?}", s);
                    if s.max_bin_db.is_finite() {
                        proptest::prop_assert!(
                            s.peak_db.is_finite() && s.floor_db <= s.peak_db && s.snr_db.is_finite(),
                            "{:?}", s
                        );
                    }
                }
            }
        }
    }
}
