//! Paired comparison of variants run on the same trials: each variant's mean and the mean of its
//! per-trial difference to the first variant, with standard errors. Pairing removes the trial-to-trial
//! variance of the targets, so small real differences show up in a few hundred trials.

use serde::{Deserialize, Serialize};

use crate::stats::{Summary, mean, stderr};
use crate::study::StudyResult;

/// One variant's line of a comparison: its summary, and its paired difference to the first variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantSummary {
    pub name: String,
    /// Mean of (this variant − first variant) over the same trials, s.
    pub diff_s: Option<f64>,
    pub diff_stderr_s: Option<f64>,
    #[serde(flatten)]
    pub summary: Summary,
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
            VariantSummary {
                name: row.label.clone(),
                diff_s: mean(&diffs),
                diff_stderr_s: stderr(&diffs),
                summary: row.summary,
            }
        })
        .collect()
}
