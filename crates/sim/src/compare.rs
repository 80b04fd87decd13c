//! Paired comparison of variants run on the same trials: each variant's mean and the mean of its
//! per-trial difference to the first variant, with standard errors. Pairing removes the trial-to-trial
//! variance of the targets, so small real differences show up in a few hundred trials.

use serde::{Deserialize, Serialize};

use crate::stats::{mean, stderr};
use crate::study::StudyResult;

/// One variant's line of a comparison.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantSummary {
    pub name: String,
    pub mean_s: Option<f64>,
    pub stderr_s: Option<f64>,
    /// Mean of (this variant − first variant) over the same trials, s.
    pub diff_s: Option<f64>,
    pub diff_stderr_s: Option<f64>,
    pub hit_rate: Option<f64>,
    pub mean_max_norm: Option<f64>,
    pub cred95_coverage: Option<f64>,
    pub mean_error_m: Option<f64>,
    /// The worst error of a hunt that claimed a location, m.
    #[serde(default)]
    pub max_located_error_m: Option<f64>,
    /// `Summary`'s success rate, and the success radius's event against its reported probability.
    #[serde(default)]
    pub success_rate: Option<f64>,
    #[serde(default)]
    pub within_radius_rate: Option<f64>,
    #[serde(default)]
    pub mean_radius_mass: Option<f64>,
    pub capped: usize,
    pub outside: usize,
    pub trials: usize,
}

/// The comparison of every case of `result` against its first case. A statistic the trials cannot
/// give (the standard error of one trial's difference) is `None`.
pub fn compare(result: &StudyResult) -> Vec<VariantSummary> {
    let Some(first) = result.records.first() else {
        return Vec::new();
    };
    result
        .rows
        .iter()
        .zip(&result.records)
        .map(|(row, recs)| {
            let diffs: Vec<f64> =
                recs.iter().zip(first).map(|(a, b)| a.outcome.time_s - b.outcome.time_s).collect();
            let m = &row.summary;
            VariantSummary {
                name: row.label.clone(),
                mean_s: m.mean_s,
                stderr_s: m.stderr_s,
                diff_s: mean(&diffs),
                diff_stderr_s: stderr(&diffs),
                hit_rate: m.hit_rate,
                mean_max_norm: m.mean_max_norm,
                cred95_coverage: m.cred95_coverage,
                mean_error_m: m.mean_error_m,
                max_located_error_m: m.max_located_error_m,
                success_rate: m.success_rate,
                within_radius_rate: m.within_radius_rate,
                mean_radius_mass: m.mean_radius_mass,
                capped: m.capped,
                outside: m.outside,
                trials: m.trials,
            }
        })
        .collect()
}
