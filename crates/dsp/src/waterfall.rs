//! Waterfall rows: a PSD squeezed to a display width, in dB.

use crate::strength::{largest_bin, power_db};

/// Reduces a PSD (linear power) to `width` columns in dB. Each column keeps the largest bin it covers
/// (peak hold) so a narrow emitter stays visible however far the row is squeezed; a NaN bin makes its
/// column NaN rather than vanish.
pub fn waterfall_row(psd: &[f32], width: usize) -> Vec<f32> {
    if psd.is_empty() || width == 0 {
        return Vec::new();
    }
    (0..width)
        .map(|col| {
            let lo = col * psd.len() / width;
            let hi = ((col + 1) * psd.len() / width).max(lo + 1).min(psd.len());
            power_db(largest_bin(&psd[lo..hi]))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_hold_keeps_a_narrow_emitter() {
        let mut psd = vec![1.0; 1000];
        psd[503] = 1000.0;
        let row = waterfall_row(&psd, 10);
        assert_eq!(row.len(), 10);
        assert_eq!(row[5], 30.0);
        assert_eq!(row[4], 0.0);
    }

    #[test]
    fn widening_repeats_bins() {
        let row = waterfall_row(&[1.0, 10.0], 4);
        assert_eq!(row, vec![0.0, 0.0, 10.0, 10.0]);
        assert!(waterfall_row(&[], 4).is_empty());
    }

    #[test]
    fn a_nan_bin_shows_in_its_column() {
        let row = waterfall_row(&[1.0, f32::NAN, 1.0, 1.0], 2);
        assert!(row[0].is_nan() && row[1] == 0.0, "{row:?}");
    }
}
