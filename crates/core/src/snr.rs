//! The thermal noise of a strength reading, and so of the soft sensor's dB difference, at a given SNR.
//!
//! The radio's strength is the largest band bin of a Welch periodogram: the average P̂ of K
//! independent segments' |X|², where X is the carrier (power S in the bin) plus complex Gaussian noise
//! (power N). Each |X|² then has mean S + N and variance N² + 2SN, so P̂ has mean S + N and variance
//! (N² + 2SN)/K. The noise floor N is the median of many bins and known far better than one bin.
//!
//! - The raw reading 10 log10 P̂ is biased by the noise (its mean is 10 log10(S + N)): a weak channel's
//!   difference is squeezed toward 0 dB, which the antenna model, fitted on strong signals, cannot
//!   know. So the radio subtracts the floor: the reading is 10 log10(P̂ − N), whose mean is 10 log10 S.
//! - Its deviation, by the delta method, is (10 / ln 10) · √((1 + 2s) / K) / s with s = S/N: it grows
//!   without bound as s falls, as 1/s. The difference of two channels adds two independent such
//!   variances. At the default 1 s window (K = 2343) a channel at the 6 dB margin (s = 2.98) contributes
//!   0.08 dB, one 20 dB below it 3.1 dB; a 20 ms collar pulse (K ≈ 47) gives 0.56 and 22 dB.
//! - A channel whose P̂ − N is not resolved (below one standard deviation of P̂ under noise alone,
//!   N/√K) is read at that floor, where the delta method's deviation is about 4.3 dB × √(1 + 2/√K).
//!
//! `foxhunt-sdr`'s synthetic radio checks both figures (`tests/snr_noise.rs`).

use std::f64::consts::LN_10;

/// dB per neper of power.
const DB_PER_NEPER: f64 = 10.0 / LN_10;

/// The carrier-to-noise ratio S/N (linear) of a channel whose peak bin stands `snr_db` above its
/// floor (the radio's SNR: (S + N) / N), averaged over `segments`: s = 10^(snr/10) − 1, and never
/// below 1/√K, the least that K segments resolve.
pub fn carrier_to_noise(snr_db: f64, segments: usize) -> f64 {
    let resolved = 1.0 / (segments.max(1) as f64).sqrt();
    let s = 10f64.powf(snr_db / 10.0) - 1.0;
    if s.is_nan() { resolved } else { s.max(resolved) }
}

/// The floor-corrected strength of that channel relative to its floor, dB: 10 log10 s.
pub fn corrected_db(snr_db: f64, segments: usize) -> f64 {
    10.0 * carrier_to_noise(snr_db, segments).log10()
}

/// Deviation of the floor-corrected strength 10 log10(P̂ − N) at carrier-to-noise `s` over `segments`.
pub fn corrected_sd_db(s: f64, segments: usize) -> f64 {
    DB_PER_NEPER * ((1.0 + 2.0 * s) / segments.max(1) as f64).sqrt() / s
}

/// Deviation of the floor-corrected front-minus-rear difference, from each channel's SNR (the radio's
/// peak over floor, dB): the channels' noises are independent.
pub fn difference_sd_db(front_snr_db: f64, rear_snr_db: f64, segments: usize) -> f64 {
    let sd = |snr_db| corrected_sd_db(carrier_to_noise(snr_db, segments), segments);
    sd(front_snr_db).hypot(sd(rear_snr_db))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_deviation_grows_as_the_snr_falls_and_with_fewer_segments() {
        // The figures the module's documentation quotes.
        let s = carrier_to_noise(6.0, 2343);
        assert!((s - 2.981).abs() < 1e-3, "{s}");
        assert!((corrected_sd_db(s, 2343) - 0.079).abs() < 1e-3);
        assert!((corrected_sd_db(s / 100.0, 2343) - 3.10).abs() < 0.01);
        assert!((corrected_sd_db(s, 47) - 0.56).abs() < 0.01);
        assert!((corrected_sd_db(s / 100.0, 47) - 21.9).abs() < 0.1);
        let mut last = 0.0;
        for snr in (-20..=30).rev() {
            let sd = difference_sd_db(30.0, f64::from(snr), 500);
            assert!(sd >= last, "{snr}");
            last = sd;
        }
        // An unresolved channel is read at the floor of 1/√K, never at a NaN or an infinity.
        for snr in [-30.0, 0.0, f64::NAN, f64::NEG_INFINITY] {
            let s = carrier_to_noise(snr, 100);
            assert!((s - 0.1).abs() < 1e-12, "{snr}: {s}");
            assert!(corrected_db(snr, 100).is_finite());
        }
        // A strong channel's correction is nothing: 30 dB over the floor reads 29.996 dB.
        assert!((corrected_db(30.0, 2343) - 29.9957).abs() < 1e-3);
    }
}
