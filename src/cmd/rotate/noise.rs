//! The noise of the front-minus-rear difference while the aircraft hovers still at a fixed heading:
//! its spread and its lag-1 autocorrelation about its mean. The hunt's filter treats successive
//! observations as independent; a correlation between one tick's noise and the next says by how much
//! that overstates what a run of ticks knows (the robustness studies' AR(1) ρ, `foxhunt sim --ar1`).
//!
//! The capture's windows are shorter than the hunt's tick (a turn needs many samples), so the
//! correlation the filter cares about is measured between ticks, each the power average of
//! `windows_per_tick` consecutive windows (what one window of the tick's length would have read);
//! the per-window figure is kept beside it. The statistics are `foxhunt analyze`'s
//! ([`Residuals`]): one mean, lag-1 pairs only between consecutive ticks that were both heard.

use foxhunt_journal::analyze::Residuals;
use serde::Serialize;

/// What the still hover measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StillNoise {
    /// Windows recorded while still, and how many of them heard both antennas above the SNR margin.
    pub windows: usize,
    pub heard: usize,
    pub windows_per_tick: usize,
    /// Ticks whose every window was heard.
    pub ticks: usize,
    /// The difference per window: mean, sd, lag-1 autocorrelation.
    pub per_window: Option<Residuals>,
    /// The same per tick: the figure for the filter.
    pub per_tick: Option<Residuals>,
}

/// `windows[i]`: window i's (front, rear) strengths in dB, `None` when it was not heard.
pub fn still_noise(windows: &[Option<(f64, f64)>], windows_per_tick: usize) -> StillNoise {
    let windows_per_tick = windows_per_tick.max(1);
    let diffs: Vec<(u64, f64)> =
        windows.iter().enumerate().filter_map(|(i, w)| w.map(|(f, r)| (i as u64, f - r))).collect();
    let power_db = |values: &mut dyn Iterator<Item = f64>| {
        let (sum, n) = values.fold((0.0, 0usize), |(s, n), db| (s + 10f64.powf(db / 10.0), n + 1));
        10.0 * (sum / n as f64).log10()
    };
    let ticks: Vec<(u64, f64)> = windows
        .chunks_exact(windows_per_tick)
        .enumerate()
        .filter_map(|(k, chunk)| {
            let heard: Option<Vec<(f64, f64)>> = chunk.iter().copied().collect();
            let heard = heard?;
            let front = power_db(&mut heard.iter().map(|w| w.0));
            let rear = power_db(&mut heard.iter().map(|w| w.1));
            Some((k as u64, front - rear))
        })
        .collect();
    StillNoise {
        windows: windows.len(),
        heard: diffs.len(),
        windows_per_tick,
        ticks: ticks.len(),
        per_window: Residuals::of(&[diffs]),
        per_tick: Residuals::of(&[ticks]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// An AR(1) series of `n` differences with correlation `rho` and sd 1 dB about `mean_db`, as
    /// windows whose front carries the difference on a fixed rear level.
    fn ar1(n: usize, rho: f64, mean_db: f64, seed: u64) -> Vec<Option<(f64, f64)>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut state = 0.0;
        (0..n)
            .map(|_| {
                // Box–Muller; 1 − u lies in (0, 1], so the logarithm is finite.
                let (u, v): (f64, f64) = (rng.random(), rng.random());
                let w = (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos();
                state = rho * state + (1.0 - rho * rho).sqrt() * w;
                Some((-40.0 + mean_db + state, -40.0))
            })
            .collect()
    }

    #[test]
    fn recovers_the_correlation_of_an_ar1_series() {
        for rho in [0.0, 0.5, 0.9] {
            let noise = still_noise(&ar1(4000, rho, 2.5, 7), 1);
            let w = noise.per_window.unwrap();
            // The estimate's sd is about √((1 − ρ²)/n) ≤ 0.016.
            assert!((w.lag1_autocorrelation.unwrap() - rho).abs() < 0.06, "{rho}: {w:?}");
            assert!((w.mean_db - 2.5).abs() < 0.2 && (w.sd_db.unwrap() - 1.0).abs() < 0.1, "{w:?}");
            assert_eq!((noise.windows, noise.heard, noise.ticks), (4000, 4000, 4000));
        }
    }

    #[test]
    fn ticks_average_power_over_their_windows() {
        // Two windows a tick: 0 dB and 10 dB of front power average to 10·log10(5.5) = 7.40 dB.
        let windows = [Some((0.0, 0.0)), Some((10.0, 0.0)), Some((3.0, 1.0)), Some((3.0, 1.0))];
        let noise = still_noise(&windows, 2);
        let t = noise.per_tick.unwrap();
        assert_eq!((noise.ticks, t.n, t.lag1_pairs), (2, 2, 1));
        assert!((t.mean_db - (10.0 * 5.5f64.log10() + 2.0) / 2.0).abs() < 1e-9, "{t:?}");
        // White noise stays uncorrelated from tick to tick, whatever the grouping.
        let white = still_noise(&ar1(8000, 0.0, 0.0, 3), 4);
        let rho = white.per_tick.unwrap().lag1_autocorrelation.unwrap();
        assert!(white.ticks == 2000 && rho.abs() < 0.08, "{rho}");
    }

    #[test]
    fn an_unheard_window_drops_its_tick_and_breaks_the_pairs() {
        let mut windows = ar1(12, 0.5, 0.0, 1);
        windows[5] = None;
        let noise = still_noise(&windows, 3);
        assert_eq!((noise.windows, noise.heard, noise.ticks), (12, 11, 3));
        // Ticks 0, 2, 3 remain: only (2, 3) is a consecutive pair.
        assert_eq!(noise.per_tick.unwrap().lag1_pairs, 1);
        assert_eq!(noise.per_window.unwrap().lag1_pairs, 9);
        let silent = still_noise(&[None, None], 1);
        assert_eq!((silent.heard, silent.per_window, silent.per_tick), (0, None, None));
    }
}
