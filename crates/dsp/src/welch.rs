//! Welch's averaged periodogram on rustfft.

use std::sync::Arc;

use num_complex::Complex32;
use rustfft::{Fft, FftPlanner};

use crate::{DspError, Window};

/// How a run of samples is cut into segments and transformed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WelchConfig {
    /// Points per FFT segment (any size rustfft plans; powers of two are fastest).
    pub fft_size: usize,
    /// Fraction of a segment shared with the next one, in `[0, 1)`.
    pub overlap: f32,
    pub window: Window,
}

impl Default for WelchConfig {
    /// 1024 points (2.3 kHz bins at 2.4 MS/s, narrow enough to keep a carrier well above the noise) and no
    /// overlap: a 1 s window already averages 2343 segments, so overlap would add cost, not accuracy.
    fn default() -> Self {
        Self { fft_size: 1024, overlap: 0.0, window: Window::Hann }
    }
}

/// A planned Welch estimator. Reuse it across windows: planning and buffers are paid once.
pub struct Welch {
    config: WelchConfig,
    hop: usize,
    /// Each window coefficient twice (for the real and the imaginary part), so windowing a sample is an
    /// element-wise product that vectorises without shuffles. The same products as `sample * w`.
    window: Vec<Complex32>,
    /// Scales |X|² so an on-bin tone of amplitude A reads A² whatever the window and size.
    power_scale: f32,
    fft: Arc<dyn Fft<f32>>,
    /// One segment, windowed and then transformed in place. One at a time (not a batch per rustfft
    /// call): the segment, the FFT's scratch and the power slot then stay in L1 from the window to the
    /// power, which measured 5% faster than batches of 16 at 2.4 MS/s.
    segment: Vec<Complex32>,
    scratch: Vec<Complex32>,
    segment_power: Vec<f32>,
}

impl std::fmt::Debug for Welch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Welch").field("config", &self.config).field("hop", &self.hop).finish()
    }
}

impl Welch {
    pub fn new(config: WelchConfig) -> Result<Self, DspError> {
        // Even sizes only, so the centred spectrum has DC exactly at bin `fft_size / 2`.
        if config.fft_size < 8 || config.fft_size > 1 << 20 || !config.fft_size.is_multiple_of(2) {
            return Err(DspError::OutOfRange {
                name: "fft_size",
                expected: "an even number in 8 ..= 1048576",
                value: config.fft_size.to_string(),
            });
        }
        if !(0.0..1.0).contains(&config.overlap) {
            return Err(DspError::OutOfRange {
                name: "overlap",
                expected: "a fraction in [0, 1)",
                value: config.overlap.to_string(),
            });
        }
        let n = config.fft_size;
        let hop = ((n as f32 * (1.0 - config.overlap)).round() as usize).clamp(1, n);
        let coefficients = config.window.coefficients(n);
        let sum: f32 = coefficients.iter().sum();
        let fft = FftPlanner::<f32>::new().plan_fft_forward(n);
        let scratch = vec![Complex32::default(); fft.get_inplace_scratch_len()];
        Ok(Self {
            config,
            hop,
            window: coefficients.iter().map(|&w| Complex32::new(w, w)).collect(),
            power_scale: 1.0 / (sum * sum),
            fft,
            segment: vec![Complex32::default(); n],
            scratch,
            segment_power: vec![0.0; n],
        })
    }

    pub fn config(&self) -> WelchConfig {
        self.config
    }

    pub fn fft_size(&self) -> usize {
        self.config.fft_size
    }

    /// Samples between the starts of consecutive segments.
    pub fn hop(&self) -> usize {
        self.hop
    }

    /// Segments that fit in `n_samples` (trailing samples short of a full segment are not used).
    pub fn segment_count(&self, n_samples: usize) -> usize {
        if n_samples < self.config.fft_size { 0 } else { (n_samples - self.config.fft_size) / self.hop + 1 }
    }

    /// Calls `on_segment(index, power)` for every segment in order. `power` is that segment's periodogram
    /// in centred order: bin 0 is -fs/2, bin `fft_size / 2` is DC. Returns the number of segments.
    pub fn for_each_segment(
        &mut self,
        samples: &[Complex32],
        mut on_segment: impl FnMut(usize, &[f32]),
    ) -> usize {
        let mut power = std::mem::take(&mut self.segment_power);
        let scale = self.power_scale;
        let total = self.for_each_spectrum(samples, |index, spectrum| {
            centred_power(spectrum, scale, &mut power, |p, x| *p = x);
            on_segment(index, &power);
        });
        self.segment_power = power;
        total
    }

    /// Sums each group of `segments_per_group` consecutive segments' centred periodograms into its
    /// `fft_size`-long slot of `groups_out` (the last group may hold fewer), overwriting what was there,
    /// and the groups, in order, into `total_out` (also overwritten): the same sum, bit for bit, as
    /// adding the finished slots one after another. One pass, no intermediate copy: the fast path for
    /// framing a window. Returns the number of segments.
    pub fn accumulate_groups(
        &mut self,
        samples: &[Complex32],
        segments_per_group: usize,
        groups_out: &mut [f32],
        total_out: &mut [f32],
    ) -> Result<usize, DspError> {
        let n = self.config.fft_size;
        let total = self.segment_count(samples.len());
        let spg = segments_per_group.max(1);
        let groups = total.div_ceil(spg);
        if groups_out.len() != groups * n {
            return Err(DspError::LengthMismatch {
                name: "group output",
                expected: groups * n,
                got: groups_out.len(),
            });
        }
        if total_out.len() != n {
            return Err(DspError::LengthMismatch { name: "total output", expected: n, got: total_out.len() });
        }
        if total == 0 {
            total_out.fill(0.0);
        }
        let scale = self.power_scale;
        Ok(self.for_each_spectrum(samples, |index, spectrum| {
            let group = index / spg;
            let slot = &mut groups_out[group * n..(group + 1) * n];
            // The first segment of a group writes its slot: no separate pass to zero the output, and
            // x is exactly 0.0 + x for the powers (never -0.0) written here.
            if index % spg == 0 {
                centred_power(spectrum, scale, slot, |p, x| *p = x);
            } else {
                centred_power(spectrum, scale, slot, |p, x| *p += x);
            }
            // A finished group goes into the total while its slot is still in cache.
            if index % spg == spg - 1 || index + 1 == total {
                if group == 0 {
                    total_out.copy_from_slice(slot);
                } else {
                    total_out.iter_mut().zip(slot.iter()).for_each(|(t, g)| *t += g);
                }
            }
        }))
    }

    /// Windows and transforms every segment, handing each raw spectrum (FFT order) to `on_spectrum`.
    fn for_each_spectrum(
        &mut self,
        samples: &[Complex32],
        mut on_spectrum: impl FnMut(usize, &[Complex32]),
    ) -> usize {
        let n = self.config.fft_size;
        let total = self.segment_count(samples.len());
        for index in 0..total {
            let start = index * self.hop;
            for ((dst, &x), &w) in self.segment.iter_mut().zip(&samples[start..start + n]).zip(&self.window) {
                *dst = Complex32::new(x.re * w.re, x.im * w.im);
            }
            self.fft.process_with_scratch(&mut self.segment, &mut self.scratch);
            on_spectrum(index, &self.segment);
        }
        total
    }

    /// The averaged periodogram of `samples` into `out` (centred order, linear power, an on-bin tone of
    /// amplitude A reads A²). Returns the number of segments averaged.
    pub fn psd(&mut self, samples: &[Complex32], out: &mut [f32]) -> Result<usize, DspError> {
        let n = self.config.fft_size;
        if out.len() != n {
            return Err(DspError::LengthMismatch { name: "psd output", expected: n, got: out.len() });
        }
        if samples.len() < n {
            return Err(DspError::TooFewSamples { needed: n, got: samples.len() });
        }
        out.fill(0.0);
        let count = self.for_each_segment(samples, |_, power| {
            for (acc, p) in out.iter_mut().zip(power) {
                *acc += p;
            }
        });
        let inv = 1.0 / count as f32;
        out.iter_mut().for_each(|p| *p *= inv);
        Ok(count)
    }
}

/// Writes |X|² * scale of an FFT-order spectrum into `out` in centred order, combining with `op`.
fn centred_power(spectrum: &[Complex32], scale: f32, out: &mut [f32], op: impl Fn(&mut f32, f32)) {
    // FFT bins [n/2, n) are the negative frequencies; they go first.
    let half = spectrum.len() / 2;
    let (positive, negative) = spectrum.split_at(half);
    let (low, high) = out.split_at_mut(spectrum.len() - half);
    for (p, x) in low.iter_mut().zip(negative) {
        op(p, x.norm_sqr() * scale);
    }
    for (p, x) in high.iter_mut().zip(positive) {
        op(p, x.norm_sqr() * scale);
    }
}

/// Frequency of a centred bin relative to the tuned centre, in Hz.
pub fn bin_offset_hz(bin: usize, fft_size: usize, sample_rate_hz: f64) -> f64 {
    (bin as f64 - (fft_size / 2) as f64) * sample_rate_hz / fft_size as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::PI;

    fn tone(n: usize, cycles_per_sample: f32, amplitude: f32) -> Vec<Complex32> {
        (0..n).map(|i| Complex32::from_polar(amplitude, 2.0 * PI * cycles_per_sample * i as f32)).collect()
    }

    #[test]
    fn an_on_bin_tone_reads_its_power_at_its_bin() {
        let n = 256;
        let mut welch = Welch::new(WelchConfig { fft_size: n, overlap: 0.5, window: Window::Hann }).unwrap();
        // +32 bins above centre.
        let samples = tone(n * 8, 32.0 / n as f32, 0.5);
        let mut psd = vec![0.0; n];
        let segments = welch.psd(&samples, &mut psd).unwrap();
        assert_eq!(segments, 15);
        let (peak_bin, peak) =
            psd.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, p)| (i, *p)).unwrap();
        assert_eq!(peak_bin, n / 2 + 32);
        assert!((peak - 0.25).abs() < 1e-4, "peak {peak}");
        assert!((bin_offset_hz(peak_bin, n, 2.56e6) - 320e3).abs() < 1e-6);
    }

    #[test]
    fn a_negative_frequency_lands_below_centre() {
        let n = 64;
        let mut welch =
            Welch::new(WelchConfig { fft_size: n, overlap: 0.0, window: Window::Rectangular }).unwrap();
        let samples = tone(n, -5.0 / n as f32, 1.0);
        let mut psd = vec![0.0; n];
        welch.psd(&samples, &mut psd).unwrap();
        assert!((psd[n / 2 - 5] - 1.0).abs() < 1e-4);
        assert!(psd[n / 2 + 5] < 1e-8);
    }

    #[test]
    fn bad_configs_and_short_input_are_errors() {
        assert!(Welch::new(WelchConfig { fft_size: 4, ..WelchConfig::default() }).is_err());
        assert!(Welch::new(WelchConfig { overlap: 1.0, ..WelchConfig::default() }).is_err());
        let mut welch = Welch::new(WelchConfig::default()).unwrap();
        let mut psd = vec![0.0; 1024];
        assert!(matches!(
            welch.psd(&[Complex32::default(); 100], &mut psd),
            Err(DspError::TooFewSamples { needed: 1024, got: 100 })
        ));
        assert!(welch.psd(&[Complex32::default(); 2048], &mut psd[..10]).is_err());
    }

    #[test]
    fn grouped_accumulation_matches_per_segment_sums() {
        let n = 64;
        let mut welch = Welch::new(WelchConfig { fft_size: n, overlap: 0.0, window: Window::Hann }).unwrap();
        let samples: Vec<Complex32> =
            (0..n * 5).map(|i| Complex32::new((i % 7) as f32, (i % 3) as f32)).collect();
        // Stale contents: the outputs are overwritten, not added to.
        let (mut grouped, mut total) = (vec![7.0; 3 * n], vec![7.0; n]);
        assert_eq!(welch.accumulate_groups(&samples, 2, &mut grouped, &mut total).unwrap(), 5);
        let mut by_hand = vec![0.0; 3 * n];
        welch.for_each_segment(&samples, |i, p| {
            by_hand[(i / 2) * n..(i / 2 + 1) * n].iter_mut().zip(p).for_each(|(a, b)| *a += b);
        });
        assert_eq!(grouped, by_hand);
        let mut total_by_hand = vec![0.0; n];
        for group in by_hand.chunks_exact(n) {
            total_by_hand.iter_mut().zip(group).for_each(|(t, g)| *t += g);
        }
        assert_eq!(total, total_by_hand);
        assert!(welch.accumulate_groups(&samples, 2, &mut grouped[..n], &mut total).is_err());
        // Too short for a segment: no groups, and a total of nothing.
        assert_eq!(welch.accumulate_groups(&samples[..n - 1], 2, &mut [], &mut total).unwrap(), 0);
        assert!(total.iter().all(|t| *t == 0.0));
        assert!(welch.accumulate_groups(&samples, 2, &mut grouped, &mut total[..1]).is_err());
    }

    #[test]
    fn segment_count_follows_the_hop() {
        let welch = Welch::new(WelchConfig { fft_size: 100, overlap: 0.5, window: Window::Hann }).unwrap();
        assert_eq!(welch.hop(), 50);
        assert_eq!(welch.segment_count(99), 0);
        assert_eq!(welch.segment_count(100), 1);
        assert_eq!(welch.segment_count(249), 3);
    }
}
