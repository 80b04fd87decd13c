//! `PairAnalyzer` against a plain re-statement of what it computes (every segment's periodogram
//! written out, frames summed from zero, the pulse statistic from the written-out combined spectrum),
//! bit for bit. The analyser's fast path (one pass, outputs overwritten rather than zeroed, the
//! whole-window PSD summed in the same pass, a fused statistic) must not change a single bit, also
//! when one analyser is reused over windows of different lengths.

use std::f32::consts::PI;

use foxhunt_dsp::{
    BandBins, BandSpec, ChannelStrength, OutsidePeak, PairAnalyzer, PairConfig, PairStrength, PulseGating,
    WelchConfig, Window, bin_offset_hz, detect_pulses, largest_bin, power_db,
};
use num_complex::Complex32;
use rand::{Rng, SeedableRng, rngs::SmallRng};
use rand_distr::StandardNormal;
use rustfft::FftPlanner;

const RATE_HZ: f64 = 256e3;

/// Each segment's centred periodogram, one `fft_size` row per segment, as the Welch estimator defines
/// it: window, FFT, |X|² over the squared window sum, negative frequencies first.
fn periodograms(samples: &[Complex32], welch: WelchConfig) -> Vec<Vec<f32>> {
    let n = welch.fft_size;
    let hop = ((n as f32 * (1.0 - welch.overlap)).round() as usize).clamp(1, n);
    let window = welch.window.coefficients(n);
    let sum: f32 = window.iter().sum();
    let scale = 1.0 / (sum * sum);
    let fft = FftPlanner::<f32>::new().plan_fft_forward(n);
    let segments = if samples.len() < n { 0 } else { (samples.len() - n) / hop + 1 };
    (0..segments)
        .map(|s| {
            let mut buffer: Vec<Complex32> =
                samples[s * hop..s * hop + n].iter().zip(&window).map(|(&x, &w)| x * w).collect();
            fft.process(&mut buffer);
            let (positive, negative) = buffer.split_at(n / 2);
            negative.iter().chain(positive).map(|x| x.norm_sqr() * scale).collect()
        })
        .collect()
}

/// What `PairAnalyzer::analyze` computes, stated step by step.
fn reference(config: PairConfig, front: &[Complex32], rear: &[Complex32]) -> PairStrength {
    let n = config.welch.fft_size;
    let band = BandBins::new(config.band, n, RATE_HZ).unwrap();
    let whole_band = match config.band {
        BandSpec::WholeBand { .. } => None,
        BandSpec::AroundOffset { dc_guard_bins, .. } => {
            Some(BandBins::new(BandSpec::WholeBand { dc_guard_bins }, n, RATE_HZ).unwrap())
        }
    };
    let hop = ((n as f32 * (1.0 - config.welch.overlap)).round() as usize).clamp(1, n);
    let spf = ((config.frame_s / (hop as f64 / RATE_HZ)).round() as usize).max(1);
    let rows = [periodograms(front, config.welch), periodograms(rear, config.welch)];
    let segments = rows[0].len();
    let frames = segments.div_ceil(spf);
    let frame_segments: Vec<usize> = (0..frames).map(|f| spf.min(segments - f * spf)).collect();
    let frame_power: Vec<Vec<Vec<f32>>> = rows
        .iter()
        .map(|rows| {
            let mut slots = vec![vec![0.0f32; n]; frames];
            for (s, row) in rows.iter().enumerate() {
                slots[s / spf].iter_mut().zip(row).for_each(|(a, p)| *a += p);
            }
            slots
        })
        .collect();
    let average = |channel: usize, only: Option<&[bool]>| {
        let mut spectrum = vec![0.0f32; n];
        let mut count = 0usize;
        for (f, frame) in frame_power[channel].iter().enumerate() {
            if only.is_some_and(|mask| !mask[f]) {
                continue;
            }
            count += frame_segments[f];
            spectrum.iter_mut().zip(frame).for_each(|(s, p)| *s += p);
        }
        let inv = 1.0 / count.max(1) as f32;
        spectrum.iter_mut().for_each(|s| *s *= inv);
        spectrum
    };
    let whole = [average(0, None), average(1, None)];
    let median = |psd: &[f32]| band.median(psd, &mut Vec::new());

    let gate: Option<Vec<bool>> = match config.gating {
        PulseGating::Auto { max_active_fraction }
            if frames >= 3 && whole.iter().all(|w| largest_bin(w).is_finite()) =>
        {
            let floors = [0, 1].map(|c| median(&whole[c]).max(f32::MIN_POSITIVE));
            let statistic: Vec<f32> = (0..frames)
                .map(|f| {
                    let scale = [0, 1].map(|c| 1.0 / (frame_segments[f] as f32 * floors[c]));
                    let combined: Vec<f32> = frame_power[0][f]
                        .iter()
                        .zip(&frame_power[1][f])
                        .map(|(a, b)| a * scale[0] + b * scale[1])
                        .collect();
                    band.peak(&combined).power
                })
                .collect();
            if statistic.iter().any(|s| !s.is_finite()) {
                None
            } else {
                let detection = detect_pulses(&statistic, &config.pulse).unwrap();
                let active = detection.active_count();
                (active > 0 && (active as f32) < max_active_fraction * frames as f32)
                    .then_some(detection.active)
            }
        }
        _ => None,
    };
    let strength = |channel: usize| {
        let spectrum = match gate.as_deref() {
            Some(mask) => average(channel, Some(mask)),
            None => whole[channel].clone(),
        };
        let peak = band.peak(&spectrum);
        let (peak_db, floor_db) = (power_db(peak.power), power_db(median(&spectrum)));
        let outside = whole_band.as_ref().map(|w| w.peak(&spectrum)).and_then(|p| {
            (!band.contains(p.bin) && p.power > peak.power).then(|| OutsidePeak {
                peak_db: power_db(p.power),
                offset_hz: bin_offset_hz(p.bin, n, RATE_HZ),
            })
        });
        ChannelStrength {
            peak_db,
            floor_db,
            snr_db: peak_db - floor_db,
            peak_offset_hz: bin_offset_hz(peak.bin, n, RATE_HZ),
            max_bin_db: power_db(largest_bin(&whole[channel])),
            outside,
        }
    };
    let segments_averaged = match gate.as_deref() {
        Some(mask) => (0..frames).filter(|&f| mask[f]).map(|f| frame_segments[f]).sum(),
        None => frame_segments.iter().sum(),
    };
    PairStrength {
        front: strength(0),
        rear: strength(1),
        frames,
        pulse_frames: gate.map(|active| active.iter().filter(|a| **a).count()),
        segments_averaged,
    }
}

/// Every float as its bits, so NaN compares equal to the same NaN and -0.0 differs from +0.0.
fn bits(s: &PairStrength) -> Vec<u64> {
    let channel = |c: &ChannelStrength| {
        let outside = c.outside.map_or([0, 0], |o| [u64::from(o.peak_db.to_bits()), o.offset_hz.to_bits()]);
        [c.peak_db, c.floor_db, c.snr_db, c.max_bin_db]
            .map(|v| u64::from(v.to_bits()))
            .into_iter()
            .chain([c.peak_offset_hz.to_bits(), u64::from(c.outside.is_some())])
            .chain(outside)
            .collect::<Vec<_>>()
    };
    let mut all = channel(&s.front);
    all.extend(channel(&s.rear));
    all.extend([s.frames as u64, s.pulse_frames.map_or(u64::MAX, |p| p as u64), s.segments_averaged as u64]);
    all
}

/// Noise of standard deviation `noise`, plus a tone at +20 kHz of `amplitude` from `on.0` to `on.1`.
fn channel(seed: u64, len: usize, noise: f32, amplitude: f32, on: (usize, usize)) -> Vec<Complex32> {
    let mut rng = SmallRng::seed_from_u64(seed);
    (0..len)
        .map(|i| {
            let x = Complex32::new(rng.sample(StandardNormal), rng.sample(StandardNormal)) * noise;
            let tone = Complex32::from_polar(amplitude, 2.0 * PI * (20e3 / RATE_HZ as f32) * i as f32);
            if (on.0..on.1).contains(&i) { x + tone } else { x }
        })
        .collect()
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 48, ..Default::default() })]

    #[test]
    fn the_analyzer_computes_what_the_plain_statement_does_bit_for_bit(
        seed in 0u64..1_000_000,
        fft_log2 in 6u32..9,
        overlap in proptest::sample::select(vec![0.0f32, 0.25, 0.5, 0.75]),
        window in proptest::sample::select(vec![Window::Hann, Window::Rectangular, Window::BlackmanHarris]),
        channel_band in proptest::prelude::any::<bool>(),
        gated in proptest::prelude::any::<bool>(),
        lengths in proptest::collection::vec(2_000usize..40_000, 1..4),
        pulse_at in 0.0f64..0.9,
        amplitudes in (0.0f32..2.0, 0.0f32..2.0),
    ) {
        let welch = WelchConfig { fft_size: 1 << fft_log2, overlap, window };
        let band = if channel_band {
            BandSpec::AroundOffset { offset_hz: 20e3, half_width_hz: 8e3, dc_guard_bins: 2 }
        } else {
            BandSpec::default()
        };
        let gating = if gated { PulseGating::default() } else { PulseGating::Off };
        let config = PairConfig { welch, band, frame_s: 1e-3, gating, ..PairConfig::default() };
        // One analyser over windows of several lengths, so a longer window's stale frames are behind a
        // shorter one's.
        let mut analyzer = PairAnalyzer::new(config, RATE_HZ).unwrap();
        for (k, &len) in lengths.iter().enumerate() {
            let start = (pulse_at * len as f64) as usize;
            let on = (start, start + len / 20 + 1);
            let front = channel(seed + 2 * k as u64, len, 0.1, amplitudes.0, on);
            let rear = channel(seed + 2 * k as u64 + 1, len, 0.3, amplitudes.1, on);
            let fast = analyzer.analyze(&front, &rear).unwrap();
            let plain = reference(config, &front, &rear);
            proptest::prop_assert_eq!(bits(&fast), bits(&plain), "window {} of {}: {:?} vs {:?}", k, len, fast, plain);
        }
    }
}
