//! Strength (largest bin in a band), robust noise floor and SNR on a centred PSD.

use std::ops::Range;

use crate::DspError;

/// Bins left out on each side of DC (besides the DC bin itself): the RTL-SDR's DC spike leaks about
/// that far through a Hann window. The default band and the survey's DC patch both use it.
pub const DC_GUARD_BINS: usize = 3;

/// Which bins of a centred PSD count as "the signal's band".
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BandSpec {
    /// Every bin except the DC bin and `dc_guard_bins` on each side of it (where the RTL-SDR's DC spike
    /// sits); a guard of 0 keeps every bin.
    WholeBand { dc_guard_bins: usize },
    /// Bins within `half_width_hz` of `offset_hz` (relative to the tuned centre), less the DC guard.
    AroundOffset { offset_hz: f64, half_width_hz: f64, dc_guard_bins: usize },
}

impl Default for BandSpec {
    /// The whole band less [`DC_GUARD_BINS`] each side of DC.
    fn default() -> Self {
        Self::WholeBand { dc_guard_bins: DC_GUARD_BINS }
    }
}

impl BandSpec {
    /// The DC guard of either kind of band.
    pub fn dc_guard_bins(&self) -> usize {
        match *self {
            Self::WholeBand { dc_guard_bins } | Self::AroundOffset { dc_guard_bins, .. } => dc_guard_bins,
        }
    }
}

/// The bins a [`BandSpec`] selects for one FFT size and sample rate: at most two ranges (either side of
/// the DC guard), in centred order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BandBins {
    ranges: Vec<Range<usize>>,
}

impl BandBins {
    pub fn new(spec: BandSpec, fft_size: usize, sample_rate_hz: f64) -> Result<Self, DspError> {
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(DspError::OutOfRange {
                name: "sample_rate_hz",
                expected: "a positive number",
                value: sample_rate_hz.to_string(),
            });
        }
        let dc = fft_size / 2;
        let bin_hz = sample_rate_hz / fft_size as f64;
        let (lo, hi, guard) = match spec {
            BandSpec::WholeBand { dc_guard_bins } => (0, fft_size, dc_guard_bins),
            BandSpec::AroundOffset { offset_hz, half_width_hz, dc_guard_bins } => {
                let nyquist = sample_rate_hz / 2.0;
                if !(offset_hz.is_finite() && offset_hz.abs() < nyquist) {
                    return Err(DspError::OutOfRange {
                        name: "band offset_hz",
                        expected: "inside the sampled band (|offset| < sample rate / 2)",
                        value: offset_hz.to_string(),
                    });
                }
                if !(half_width_hz.is_finite() && half_width_hz > 0.0) {
                    return Err(DspError::OutOfRange {
                        name: "band half_width_hz",
                        expected: "a positive number",
                        value: half_width_hz.to_string(),
                    });
                }
                let to_bin =
                    |f_hz: f64| (dc as f64 + f_hz / bin_hz).round().clamp(0.0, fft_size as f64 - 1.0);
                let lo = to_bin(offset_hz - half_width_hz) as usize;
                let hi = to_bin(offset_hz + half_width_hz) as usize + 1;
                (lo, hi, dc_guard_bins)
            }
        };
        // A guard of g removes the DC bin and g bins each side; a guard of 0 removes nothing.
        let (guard_lo, guard_hi) =
            if guard == 0 { (dc, dc) } else { (dc.saturating_sub(guard), (dc + guard + 1).min(fft_size)) };
        let ranges: Vec<Range<usize>> =
            [lo..hi.min(guard_lo), lo.max(guard_hi)..hi].into_iter().filter(|r| r.start < r.end).collect();
        if ranges.is_empty() {
            return Err(DspError::EmptyBand { fft_size, dc_guard_bins: guard });
        }
        Ok(Self { ranges })
    }

    pub fn ranges(&self) -> &[Range<usize>] {
        &self.ranges
    }

    pub fn len(&self) -> usize {
        self.ranges.iter().map(|r| r.len()).sum()
    }

    /// Never true: construction rejects empty bands. Here for the `len`/`is_empty` convention.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn iter(&self) -> impl Iterator<Item = usize> + '_ {
        self.ranges.iter().flat_map(|r| r.clone())
    }

    pub fn contains(&self, bin: usize) -> bool {
        self.ranges.iter().any(|r| r.contains(&bin))
    }

    /// The largest bin of `psd` inside the band: the paper's strength estimate. A NaN bin makes the
    /// peak NaN, so a spectrum that is not a number is never read as a strength.
    pub fn peak(&self, psd: &[f32]) -> Peak {
        let mut best = Peak { bin: self.ranges[0].start, power: f32::NEG_INFINITY };
        for bin in self.iter() {
            if psd[bin].is_nan() {
                return Peak { bin, power: f32::NAN };
            }
            if psd[bin] > best.power {
                best = Peak { bin, power: psd[bin] };
            }
        }
        best
    }

    /// The power of [`Self::peak`] of the spectrum `a * a_scale + b * b_scale` (bin by bin, rounded as
    /// written), computed over the band's bins without writing that spectrum out: NaN if any of its
    /// bins is NaN. The pulse detector's per-frame statistic, so it runs in lanes that vectorise.
    pub fn peak_power_of_sum(&self, a: &[f32], a_scale: f32, b: &[f32], b_scale: f32) -> f32 {
        const LANES: usize = 8;
        let mut best = [f32::NEG_INFINITY; LANES];
        let mut nan = [false; LANES];
        for range in &self.ranges {
            let (a_lanes, a_tail) = a[range.clone()].as_chunks::<LANES>();
            let (b_lanes, b_tail) = b[range.clone()].as_chunks::<LANES>();
            for (a, b) in a_lanes.iter().zip(b_lanes) {
                for lane in 0..LANES {
                    let p = a[lane] * a_scale + b[lane] * b_scale;
                    nan[lane] |= p.is_nan();
                    best[lane] = if p > best[lane] { p } else { best[lane] };
                }
            }
            for (a, b) in a_tail.iter().zip(b_tail) {
                let p = a * a_scale + b * b_scale;
                nan[0] |= p.is_nan();
                best[0] = if p > best[0] { p } else { best[0] };
            }
        }
        if nan.contains(&true) { f32::NAN } else { best.into_iter().fold(f32::NEG_INFINITY, f32::max) }
    }

    /// The median bin of `psd` inside the band, a noise-floor estimate that a few strong emitters
    /// (taking less than half the band) do not move. `scratch` is reused to avoid allocating per call.
    pub fn median(&self, psd: &[f32], scratch: &mut Vec<f32>) -> f32 {
        scratch.clear();
        scratch.extend(self.iter().map(|bin| psd[bin]));
        median_in_place(scratch)
    }
}

/// The largest bin in a band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    pub bin: usize,
    /// Linear power, same units as the PSD.
    pub power: f32,
}

/// Median of `values` (reordering them); the mean of the two middle values for even lengths.
/// Returns NaN for an empty slice.
pub fn median_in_place(values: &mut [f32]) -> f32 {
    let n = values.len();
    if n == 0 {
        return f32::NAN;
    }
    let (_, upper, _) = values.select_nth_unstable_by(n / 2, f32::total_cmp);
    let upper = *upper;
    if n % 2 == 1 {
        upper
    } else {
        let lower = values[..n / 2].iter().copied().fold(f32::NEG_INFINITY, f32::max);
        0.5 * (lower + upper)
    }
}

/// Linear power to dB, with a floor so silence gives a large negative number instead of -inf. NaN
/// stays NaN (`f32::max` alone would turn it into the floor, and a broken spectrum into silence).
pub fn power_db(power: f32) -> f32 {
    if power.is_nan() { f32::NAN } else { 10.0 * power.max(1e-30).log10() }
}

/// The largest bin of a whole spectrum, DC included: NaN if any bin is NaN, +inf if any overflowed.
/// What tells samples out of range (or not numbers at all) from a receiver's.
pub fn largest_bin(psd: &[f32]) -> f32 {
    psd.iter()
        .try_fold(f32::NEG_INFINITY, |max, &p| if p.is_nan() { None } else { Some(max.max(p)) })
        .unwrap_or(f32::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_band_skips_the_dc_guard() {
        let band = BandBins::new(BandSpec::WholeBand { dc_guard_bins: 2 }, 16, 1.0).unwrap();
        assert_eq!(band.ranges(), &[0..6, 11..16]);
        assert_eq!(band.len(), 11);
        let mut psd = vec![1.0; 16];
        psd[8] = 100.0; // DC spike: ignored
        psd[3] = 5.0;
        assert_eq!(band.peak(&psd), Peak { bin: 3, power: 5.0 });
    }

    #[test]
    fn a_band_around_an_offset_selects_nearby_bins() {
        // 1 kHz bins; +5 kHz +- 2 kHz -> bins 8+3 ..= 8+7.
        let spec = BandSpec::AroundOffset { offset_hz: 5e3, half_width_hz: 2e3, dc_guard_bins: 1 };
        let band = BandBins::new(spec, 16, 16e3).unwrap();
        assert_eq!(band.ranges(), std::slice::from_ref(&(11..16)));
        let too_far = BandSpec::AroundOffset { offset_hz: 9e3, half_width_hz: 1e3, dc_guard_bins: 1 };
        assert!(BandBins::new(too_far, 16, 16e3).is_err());
        let only_dc = BandSpec::AroundOffset { offset_hz: 0.0, half_width_hz: 1e3, dc_guard_bins: 2 };
        assert!(matches!(BandBins::new(only_dc, 16, 16e3), Err(DspError::EmptyBand { .. })));
    }

    #[test]
    fn median_ignores_a_few_strong_bins() {
        let band = BandBins::new(BandSpec::WholeBand { dc_guard_bins: 0 }, 8, 1.0).unwrap();
        let psd = [1.0, 2.0, 1000.0, 3.0, 4.0, 5000.0, 6.0, 7.0];
        assert_eq!(band.median(&psd, &mut Vec::new()), 5.0);
        assert_eq!(median_in_place(&mut [3.0, 1.0, 2.0]), 2.0);
        assert!(median_in_place(&mut []).is_nan());
    }

    #[test]
    fn power_db_is_finite_for_zero_and_keeps_nan() {
        assert_eq!(power_db(1.0), 0.0);
        assert!((power_db(100.0) - 20.0).abs() < 1e-6);
        assert_eq!(power_db(0.0), -300.0);
        assert!(power_db(f32::NAN).is_nan());
        assert_eq!(power_db(f32::INFINITY), f32::INFINITY);
    }

    #[test]
    fn a_nan_bin_is_never_a_peak_nor_hidden_by_the_largest_bin() {
        let band = BandBins::new(BandSpec::WholeBand { dc_guard_bins: 0 }, 8, 1.0).unwrap();
        let mut psd = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0];
        assert_eq!(band.peak(&psd), Peak { bin: 7, power: 8.0 });
        assert_eq!(largest_bin(&psd), 8.0);
        psd[2] = f32::NAN;
        assert!(band.peak(&psd).power.is_nan());
        assert!(largest_bin(&psd).is_nan());
        psd[2] = f32::INFINITY;
        assert_eq!(largest_bin(&psd), f32::INFINITY);
        assert!(band.contains(3) && !band.contains(8));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 256, ..Default::default() })]

        /// The pulse statistic's fused form is the peak of the spectrum written out, NaN and infinity
        /// included, on bands of every shape (one or two ranges, any tail length).
        #[test]
        fn the_peak_power_of_a_sum_is_the_peak_of_the_summed_spectrum(
            values in proptest::collection::vec(
                (proptest::prelude::any::<u32>(), proptest::prelude::any::<u32>(), 0u8..20), 8..200),
            a_scale in 1e-30f32..1e30,
            b_scale in 1e-30f32..1e30,
            guard in 0usize..5,
            offset_frac in -0.45f64..0.45,
            half_width_frac in 0.001f64..0.5,
        ) {
            let n = values.len() & !1;
            // Mostly ordinary powers; now and then any bits at all (NaN, inf, negative, subnormal).
            let pick = |bits: u32, kind: u8| if kind == 0 { f32::from_bits(bits) } else { (bits >> 8) as f32 * 1e-6 };
            let a: Vec<f32> = values[..n].iter().map(|&(x, _, k)| pick(x, k)).collect();
            let b: Vec<f32> = values[..n].iter().map(|&(_, y, k)| pick(y, k.saturating_sub(1))).collect();
            let summed: Vec<f32> = a.iter().zip(&b).map(|(x, y)| x * a_scale + y * b_scale).collect();
            let specs = [
                BandSpec::WholeBand { dc_guard_bins: guard },
                BandSpec::AroundOffset { offset_hz: offset_frac, half_width_hz: half_width_frac, dc_guard_bins: guard },
            ];
            for spec in specs {
                let Ok(band) = BandBins::new(spec, n, 1.0) else { continue };
                let fused = band.peak_power_of_sum(&a, a_scale, &b, b_scale);
                let written = band.peak(&summed).power;
                // Equal as numbers: the one freedom is a zero's sign, which powers (>= +0) never have.
                proptest::prop_assert!(
                    fused == written || (fused.is_nan() && written.is_nan()),
                    "{:?}: fused {} written {}", band, fused, written
                );
            }
        }
    }
}
