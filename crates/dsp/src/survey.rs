//! A spectrum survey's kernels (`foxhunt spectrum`): the DC bins patched over, the strongest emitters
//! of the sweep-averaged spectrum.

use crate::DspError;
use crate::strength::{DC_GUARD_BINS, median_in_place, power_db};

/// Replaces the DC bin and [`DC_GUARD_BINS`] on each side of it (centred order) by the mean of the two
/// bins just outside, so the RTL-SDR's DC spike is not listed as an emitter. A spectrum too short to
/// have bins outside the guard is left alone.
pub fn patch_dc(psd: &mut [f32]) {
    let dc = psd.len() / 2;
    let hi = dc + DC_GUARD_BINS + 1;
    if dc <= DC_GUARD_BINS || hi >= psd.len() {
        return;
    }
    let lo = dc - DC_GUARD_BINS - 1;
    let fill = 0.5 * (psd[lo] + psd[hi]);
    psd[lo + 1..hi].iter_mut().for_each(|p| *p = fill);
}

/// An emitter found by [`strongest`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Emitter {
    pub freq_hz: f64,
    pub power_db: f32,
    /// Above the survey's median floor.
    pub snr_db: f32,
}

/// Bins each side a local maximum must beat.
const NEIGHBOURHOOD_BINS: usize = 5;

/// Local maxima (within ±5 bins) of the sweep-averaged spectrum at least `min_snr_db` above its median,
/// strongest first, at most `top`. `rows` are the sweeps' linear powers, one per column of `freqs_hz`.
pub fn strongest(
    rows: &[Vec<f32>],
    freqs_hz: &[f64],
    top: usize,
    min_snr_db: f32,
) -> Result<Vec<Emitter>, DspError> {
    if !min_snr_db.is_finite() {
        return Err(DspError::OutOfRange {
            name: "min_snr_db",
            expected: "a finite number of dB",
            value: min_snr_db.to_string(),
        });
    }
    let width = freqs_hz.len();
    if let Some(row) = rows.iter().find(|r| r.len() != width) {
        return Err(DspError::LengthMismatch { name: "survey row", expected: width, got: row.len() });
    }
    if rows.is_empty() || width == 0 {
        return Ok(Vec::new());
    }
    let mean: Vec<f32> =
        (0..width).map(|i| rows.iter().map(|r| r[i]).sum::<f32>() / rows.len() as f32).collect();
    let floor = median_in_place(&mut mean.clone());
    let threshold = floor * 10f32.powf(min_snr_db / 10.0);
    let mut found: Vec<Emitter> = (0..width)
        .filter(|&i| {
            let (lo, hi) = (i.saturating_sub(NEIGHBOURHOOD_BINS), (i + NEIGHBOURHOOD_BINS + 1).min(width));
            mean[i] > threshold && mean[lo..hi].iter().all(|&p| p <= mean[i])
        })
        .map(|i| Emitter {
            freq_hz: freqs_hz[i],
            power_db: power_db(mean[i]),
            snr_db: power_db(mean[i] / floor),
        })
        .collect();
    found.sort_by(|a, b| b.power_db.total_cmp(&a.power_db));
    found.truncate(top);
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_dc_bins_take_their_neighbours_mean() {
        let mut psd = vec![1.0f32; 16];
        psd[8] = 1000.0;
        psd[4] = 2.0;
        psd[12] = 4.0;
        patch_dc(&mut psd);
        assert_eq!(&psd[5..12], &[3.0; 7]);
        assert_eq!((psd[4], psd[12]), (2.0, 4.0));
        let mut short = vec![5.0f32; 8];
        patch_dc(&mut short);
        assert_eq!(short, vec![5.0; 8], "no bins outside the guard: left alone");
    }

    #[test]
    fn emitters_are_local_maxima_over_the_floor_strongest_first() {
        let freqs: Vec<f64> = (0..100).map(|i| i as f64 * 1e3).collect();
        let mut row = vec![1.0f32; 100];
        row[20] = 100.0;
        row[22] = 50.0; // within ±5 bins of a stronger one
        row[70] = 1000.0;
        row[90] = 5.0; // 7 dB: under the 10 dB threshold
        let found = strongest(&[row.clone(), row], &freqs, 5, 10.0).unwrap();
        let at: Vec<f64> = found.iter().map(|e| e.freq_hz).collect();
        assert_eq!(at, vec![70e3, 20e3]);
        assert!((found[0].snr_db - 30.0).abs() < 1e-4);
        assert!(strongest(&[], &freqs, 5, 10.0).unwrap().is_empty());
    }

    #[test]
    fn a_nan_threshold_or_ragged_rows_are_errors() {
        let freqs = [1.0, 2.0];
        assert!(strongest(&[vec![1.0, 2.0]], &freqs, 5, f32::NAN).is_err());
        assert!(strongest(&[vec![1.0, 2.0]], &freqs, 5, f32::INFINITY).is_err());
        assert!(matches!(
            strongest(&[vec![1.0]], &freqs, 5, 10.0),
            Err(DspError::LengthMismatch { expected: 2, got: 1, .. })
        ));
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        /// Any spectrum, any length: the patch never panics and touches only the guard.
        #[test]
        fn patching_any_spectrum_touches_only_the_dc_guard(psd in proptest::collection::vec(any::<f32>(), 0..40)) {
            let mut patched = psd.clone();
            patch_dc(&mut patched);
            let dc = psd.len() / 2;
            for (i, (a, b)) in psd.iter().zip(&patched).enumerate() {
                if i.abs_diff(dc) > DC_GUARD_BINS {
                    prop_assert_eq!(a.to_bits(), b.to_bits(), "bin {}", i);
                }
            }
        }
    }
}
