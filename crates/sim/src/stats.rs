//! Summary statistics of a set of trial outcomes. A statistic that a set of trials cannot give (the
//! mean of none, the standard error of one) is `None`, which JSON writes as `null` and reads back.

use serde::{Deserialize, Serialize};

use crate::runner::TrialOutcome;

/// What a table row reports about its trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub trials: usize,
    pub mean_s: Option<f64>,
    /// Standard error of the mean (from two trials on).
    pub stderr_s: Option<f64>,
    pub median_s: Option<f64>,
    /// 95th percentile (nearest rank).
    pub p95_s: Option<f64>,
    /// Trials stopped at the time cap (their capped time is in the mean).
    pub capped: usize,
    /// Trials that ended declaring the transmitter outside the search area (not found).
    pub outside: usize,
    /// Fraction of trials whose true transmitter lies in the most probable cell at termination.
    pub hit_rate: Option<f64>,
    pub mean_max_norm: Option<f64>,
    /// Fraction of trials whose truth lies inside the reported 95% credible region.
    pub cred95_coverage: Option<f64>,
    /// Mean distance from the most probable cell's centre to the truth, m.
    pub mean_error_m: Option<f64>,
    /// The largest of those distances among the hunts that claimed a location (verdict located), m:
    /// how wrong a claim can be.
    #[serde(default)]
    pub max_located_error_m: Option<f64>,
    /// Fraction of trials that claimed a location within the success radius of the transmitter (where
    /// it was at that moment, if it walks).
    #[serde(default)]
    pub success_rate: Option<f64>,
    /// Fraction of trials whose transmitter ended within the success radius of the most probable
    /// cell, and the mean belief mass within that radius: the event and its reported probability.
    #[serde(default)]
    pub within_radius_rate: Option<f64>,
    #[serde(default)]
    pub mean_radius_mass: Option<f64>,
    /// Fraction of trials in which the second-source check found a second transmitter (its
    /// detection rate with two, its false-alarm rate with one).
    #[serde(default)]
    pub second_rate: Option<f64>,
}

pub fn mean(x: &[f64]) -> Option<f64> {
    (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64)
}

/// Standard error of the mean (sample standard deviation / sqrt n); needs two values.
pub fn stderr(x: &[f64]) -> Option<f64> {
    let n = x.len();
    if n < 2 {
        return None;
    }
    let m = mean(x)?;
    let var = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64;
    Some((var / n as f64).sqrt())
}

fn sorted(x: &[f64]) -> Vec<f64> {
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    s
}

/// Nearest-rank quantile, `q` in (0, 1].
pub fn quantile(x: &[f64], q: f64) -> Option<f64> {
    let s = sorted(x);
    let rank = ((q * s.len() as f64).ceil() as usize).clamp(1, s.len().max(1));
    s.get(rank - 1).copied()
}

/// Median: the mean of the two middle values for an even count.
pub fn median(x: &[f64]) -> Option<f64> {
    let s = sorted(x);
    let n = s.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(s[n / 2]),
        _ => Some(0.5 * (s[n / 2 - 1] + s[n / 2])),
    }
}

impl Summary {
    pub fn of(outcomes: &[TrialOutcome]) -> Self {
        let times: Vec<f64> = outcomes.iter().map(|o| o.time_s).collect();
        let frac = |f: fn(&TrialOutcome) -> bool| {
            let yes: Vec<f64> = outcomes.iter().map(|o| if f(o) { 1.0 } else { 0.0 }).collect();
            mean(&yes)
        };
        Self {
            trials: outcomes.len(),
            mean_s: mean(&times),
            stderr_s: stderr(&times),
            median_s: median(&times),
            p95_s: quantile(&times, 0.95),
            capped: outcomes.iter().filter(|o| o.capped).count(),
            outside: outcomes.iter().filter(|o| o.verdict == foxhunt_core::Verdict::Outside).count(),
            hit_rate: frac(|o| o.hit),
            mean_max_norm: mean(&outcomes.iter().map(|o| o.max_norm).collect::<Vec<_>>()),
            cred95_coverage: frac(|o| o.in_cred95),
            mean_error_m: mean(&outcomes.iter().map(|o| o.error_m).collect::<Vec<_>>()),
            max_located_error_m: outcomes
                .iter()
                .filter(|o| o.verdict == foxhunt_core::Verdict::Located)
                .map(|o| o.error_m)
                .max_by(f64::total_cmp),
            success_rate: frac(|o| o.success),
            within_radius_rate: frac(|o| o.within_radius),
            mean_radius_mass: mean(&outcomes.iter().map(|o| o.radius_mass).collect::<Vec<_>>()),
            second_rate: frac(|o| o.second_suspected),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(mean(&x), Some(2.5));
        assert_eq!(median(&x), Some(2.5));
        assert_eq!(quantile(&x, 0.95), Some(4.0));
        assert_eq!(quantile(&x, 0.5), Some(2.0));
        // sd = sqrt(5/3), stderr = sd / 2.
        assert!((stderr(&x).unwrap() - (5.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-12);
    }

    #[test]
    fn what_too_few_trials_cannot_say_is_absent() {
        assert_eq!((mean(&[]), median(&[]), quantile(&[], 0.95), stderr(&[])), (None, None, None, None));
        assert_eq!((mean(&[3.0]), median(&[3.0]), stderr(&[3.0])), (Some(3.0), Some(3.0), None));
        let none = Summary::of(&[]);
        assert_eq!((none.trials, none.hit_rate, none.mean_error_m), (0, None, None));
        assert_eq!(none.max_located_error_m, None);
    }
}
