//! Studies: named cases (a sensor, a policy and a configuration) run over the same numbered trials,
//! optionally one shard of them at a time, and merged back into one result.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use foxhunt_core::{Planner, SensorKind};

use crate::config::SimConfig;
use crate::runner::{TrialOutcome, TrialStreams, draw_target, run_trial};
use crate::stats::Summary;

/// One line of a study: what is simulated (the sensor and planner are the configuration's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Case {
    pub label: String,
    pub config: SimConfig,
    /// The paper's value for this case, if it has one.
    pub paper_s: Option<f64>,
}

/// A set of cases run on trials `0..trials` from one seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Study {
    /// `table`, `sweep-cone`, `sweep-rate`, ...
    pub kind: String,
    pub seed: u64,
    pub trials: u64,
    pub cases: Vec<Case>,
}

/// Shard `index` of `count` (1-based) takes the trials whose number is `index − 1` modulo `count`, so
/// every shard gets a similar mix of easy and hard trials.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, n) =
            s.split_once('/').ok_or_else(|| format!("shard: expected K/N such as 2/8, got {s:?}"))?;
        let index: u64 =
            k.trim().parse().map_err(|_| format!("shard: K must be a whole number, got {k:?}"))?;
        let count: u64 =
            n.trim().parse().map_err(|_| format!("shard: N must be a whole number, got {n:?}"))?;
        if count == 0 || index == 0 || index > count {
            return Err(format!("shard: expected 1 <= K <= N, got {index}/{count}"));
        }
        Ok(Self { index, count })
    }
}

impl Shard {
    pub fn contains(&self, trial: u64) -> bool {
        trial % self.count == self.index - 1
    }
}

/// The outcome of one trial of one case, tagged with its trial number so shards can be merged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    pub trial: u64,
    #[serde(flatten)]
    pub outcome: TrialOutcome,
}

/// One row of a result: the case's identity, its parameters and its summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub label: String,
    pub sensor: SensorKind,
    pub policy: Planner,
    pub cone_width_deg: f64,
    pub mistake_rate: f64,
    pub rate_hz: f64,
    #[serde(flatten)]
    pub summary: Summary,
    pub paper_s: Option<f64>,
}

/// What a study produced. `records[i]` holds case `i`'s trials in trial order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyResult {
    pub kind: String,
    pub seed: u64,
    pub trials: u64,
    pub shard: Option<Shard>,
    pub rows: Vec<Row>,
    pub cases: Vec<Case>,
    pub records: Vec<Vec<TrialRecord>>,
}

/// Why a study could not run or merge.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(transparent)]
    Config(#[from] foxhunt_core::ConfigError),
    #[error("cannot merge: {0}")]
    Merge(String),
}

fn rows(cases: &[Case], records: &[Vec<TrialRecord>]) -> Vec<Row> {
    cases
        .iter()
        .zip(records)
        .map(|(case, recs)| {
            let outcomes: Vec<TrialOutcome> = recs.iter().map(|r| r.outcome).collect();
            Row {
                label: case.label.clone(),
                sensor: case.config.hunt.sensor,
                policy: case.config.hunt.planner,
                cone_width_deg: case.config.hunt.cone_width_deg,
                mistake_rate: case.config.hunt.mistake_rate,
                rate_hz: case.config.hunt.rate_hz,
                summary: Summary::of(&outcomes),
                paper_s: case.paper_s,
            }
        })
        .collect()
}

impl Study {
    /// Runs every case on every trial of `shard` (all trials if `None`), in parallel on the current
    /// rayon pool. `on_trial_done` is called once per finished (case, trial). The result does not
    /// depend on the number of threads: each trial's random streams depend only on (seed, trial).
    pub fn run(
        &self,
        shard: Option<Shard>,
        on_trial_done: &(dyn Fn() + Sync),
    ) -> Result<StudyResult, StudyError> {
        let scenarios = self.cases.iter().map(|c| c.config.validate()).collect::<Result<Vec<_>, _>>()?;
        let trials: Vec<u64> = (0..self.trials).filter(|t| shard.is_none_or(|s| s.contains(*t))).collect();
        let jobs: Vec<(usize, u64)> =
            (0..self.cases.len()).flat_map(|c| trials.iter().map(move |&t| (c, t))).collect();
        let outcomes: Vec<TrialOutcome> = jobs
            .par_iter()
            .map(|&(c, t)| {
                let scenario = &scenarios[c];
                let mut streams = TrialStreams::new(self.seed, t);
                let target = draw_target(scenario, &mut streams.target);
                let out = run_trial(scenario, target, &mut streams, &mut ());
                on_trial_done();
                out
            })
            .collect();
        let mut records = vec![Vec::with_capacity(trials.len()); self.cases.len()];
        for (&(c, trial), outcome) in jobs.iter().zip(outcomes) {
            records[c].push(TrialRecord { trial, outcome });
        }
        Ok(StudyResult {
            kind: self.kind.clone(),
            seed: self.seed,
            trials: self.trials,
            shard,
            rows: rows(&self.cases, &records),
            cases: self.cases.clone(),
            records,
        })
    }
}

impl StudyResult {
    /// Joins the shards of one study into the result of the whole study. The shards must come from the
    /// same study (kind, seed, trial count and cases) and together cover every trial exactly once.
    pub fn merge(parts: &[StudyResult]) -> Result<StudyResult, StudyError> {
        let first = parts.first().ok_or_else(|| StudyError::Merge("no inputs".into()))?;
        for (i, p) in parts.iter().enumerate() {
            if p.kind != first.kind
                || p.seed != first.seed
                || p.trials != first.trials
                || p.cases != first.cases
            {
                return Err(StudyError::Merge(format!(
                    "input {} is from a different study (kind {}, seed {}, {} trials) than input 1 (kind {}, seed {}, {} trials) or has other cases/options",
                    i + 1,
                    p.kind,
                    p.seed,
                    p.trials,
                    first.kind,
                    first.seed,
                    first.trials
                )));
            }
        }
        let mut records = Vec::with_capacity(first.cases.len());
        for c in 0..first.cases.len() {
            let mut by_trial: BTreeMap<u64, TrialRecord> = BTreeMap::new();
            for p in parts {
                for r in p.records.get(c).into_iter().flatten() {
                    if by_trial.insert(r.trial, *r).is_some() {
                        return Err(StudyError::Merge(format!(
                            "trial {} appears in more than one input",
                            r.trial
                        )));
                    }
                }
            }
            let missing = first.trials - by_trial.len() as u64;
            if missing > 0 || by_trial.keys().any(|&t| t >= first.trials) {
                return Err(StudyError::Merge(format!(
                    "{missing} of {} trials are missing for case {:?}: merge every shard",
                    first.trials, first.cases[c].label
                )));
            }
            records.push(by_trial.into_values().collect::<Vec<_>>());
        }
        Ok(StudyResult {
            kind: first.kind.clone(),
            seed: first.seed,
            trials: first.trials,
            shard: None,
            rows: rows(&first.cases, &records),
            cases: first.cases.clone(),
            records,
        })
    }
}
