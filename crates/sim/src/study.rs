//! Studies: named cases (a sensor, a policy and a configuration) run over the same numbered trials,
//! optionally one shard of them at a time, and merged back into one result.
//!
//! A shard is a file another machine wrote, so a result read back is checked whole (`check`) before
//! it is merged: every figure must be one a hunt can produce, every trial in range and in its shard.

use std::collections::{BTreeMap, BTreeSet};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use foxhunt_core::{ConfigError, Planner, SensorKind, Verdict};

use crate::config::SimConfig;
use crate::runner::{TrialOutcome, TrialStreams, draw_target, run_trial};
use crate::stats::Summary;

/// What a study is, the one place that names the kinds: which figure draws it and which file stem
/// its results take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StudyKind {
    /// The paper's Table I (bars, log scale).
    Table,
    /// Cone widths and mistake rates at one sample rate (the cone-width figure).
    SweepCone,
    /// Sample rates (the rate figure).
    SweepRate,
    /// Named variants paired on the same trials (bars of each variant).
    Compare,
}

impl StudyKind {
    pub const ALL: [StudyKind; 4] =
        [StudyKind::Table, StudyKind::SweepCone, StudyKind::SweepRate, StudyKind::Compare];

    /// `table`, `sweep-cone`, `sweep-rate`, `compare`: the results' file stem and the progress label.
    pub fn name(self) -> &'static str {
        match self {
            StudyKind::Table => "table",
            StudyKind::SweepCone => "sweep-cone",
            StudyKind::SweepRate => "sweep-rate",
            StudyKind::Compare => "compare",
        }
    }
}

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
    pub kind: StudyKind,
    pub seed: u64,
    pub trials: u64,
    pub cases: Vec<Case>,
}

/// The most hunts (cases × trials) one study may run: the records of them all are held in memory.
pub const MAX_HUNTS: u64 = 10_000_000;

/// Shard `index` of `count` (1-based) takes the trials whose number is `index − 1` modulo `count`, so
/// every shard gets a similar mix of easy and hard trials. Always `1 <= index <= count`, read back
/// from a file too.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "ShardSpec", into = "ShardSpec")]
pub struct Shard {
    index: u64,
    count: u64,
}

/// A `Shard` as a file spells it, before the range check.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ShardSpec {
    index: u64,
    count: u64,
}

impl From<Shard> for ShardSpec {
    fn from(s: Shard) -> Self {
        Self { index: s.index, count: s.count }
    }
}

impl TryFrom<ShardSpec> for Shard {
    type Error = String;
    fn try_from(s: ShardSpec) -> Result<Self, String> {
        Shard::new(s.index, s.count)
    }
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
        Shard::new(index, count)
    }
}

impl Shard {
    pub fn new(index: u64, count: u64) -> Result<Self, String> {
        if count == 0 || index == 0 || index > count {
            return Err(format!("shard: expected 1 <= K <= N, got {index}/{count}"));
        }
        Ok(Self { index, count })
    }

    pub fn index(&self) -> u64 {
        self.index
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    pub fn contains(&self, trial: u64) -> bool {
        trial % self.count == self.index - 1
    }

    /// How many of the trials `0..trials` are this shard's.
    pub fn trials_of(&self, trials: u64) -> u64 {
        // Trials index−1, index−1+count, ... below `trials`.
        match trials.checked_sub(self.index - 1) {
            Some(left) if left > 0 => (left - 1) / self.count + 1,
            _ => 0,
        }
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
    pub kind: StudyKind,
    pub seed: u64,
    pub trials: u64,
    pub shard: Option<Shard>,
    pub rows: Vec<Row>,
    pub cases: Vec<Case>,
    pub records: Vec<Vec<TrialRecord>>,
}

/// Why a study could not run, or a result could not be read back or merged.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("case {label:?}: {source}")]
    Case { label: String, source: ConfigError },
    #[error("{0}")]
    Invalid(String),
    #[error("input {input}: {reason}")]
    Input { input: usize, reason: String },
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

/// The study's own numbers: a trial count in range, at least one case, distinct non-empty labels,
/// paper values that are times, and configurations that build.
fn check_cases(trials: u64, cases: &[Case]) -> Result<(), StudyError> {
    if trials == 0 || trials > MAX_HUNTS {
        return Err(ConfigError::new("trials", format!("1 to {MAX_HUNTS} trials"), trials).into());
    }
    if cases.is_empty() {
        return Err(StudyError::Invalid("the study has no cases".into()));
    }
    let hunts = (cases.len() as u64).saturating_mul(trials);
    if hunts > MAX_HUNTS {
        return Err(ConfigError::new(
            "trials",
            format!("at most {MAX_HUNTS} hunts in one study ({} cases × trials)", cases.len()),
            trials,
        )
        .into());
    }
    let mut labels = BTreeSet::new();
    for case in cases {
        if case.label.trim().is_empty() {
            return Err(StudyError::Invalid("a case has an empty name".into()));
        }
        if !labels.insert(case.label.as_str()) {
            return Err(StudyError::Invalid(format!(
                "two cases are named {:?}: rows must be told apart",
                case.label
            )));
        }
        if let Some(p) = case.paper_s
            && !(p.is_finite() && p > 0.0)
        {
            return Err(StudyError::Invalid(format!("case {:?}: paper_s {p} is not a time", case.label)));
        }
        case.config.validate().map_err(|source| StudyError::Case { label: case.label.clone(), source })?;
    }
    Ok(())
}

/// Why `outcome` cannot have come from a hunt of `config`, if it cannot.
fn impossible(outcome: &TrialOutcome, config: &SimConfig) -> Option<String> {
    let o = outcome;
    let max_time_s = config.hunt.max_time_s;
    if !(o.time_s.is_finite() && o.time_s > 0.0 && o.time_s <= max_time_s + 1e-9) {
        return Some(format!("time_s {} is not a time in (0, {max_time_s}] s (max_time_s)", o.time_s));
    }
    if o.observations == 0 {
        return Some("observations 0: every hunt takes one".into());
    }
    if !(0.0..=1.0).contains(&o.max_norm) {
        return Some(format!("max_norm {} is not a probability", o.max_norm));
    }
    if !(o.error_m.is_finite() && o.error_m >= 0.0) {
        return Some(format!("error_m {} is not a distance", o.error_m));
    }
    if o.capped != (o.verdict == Verdict::Capped) {
        return Some(format!("capped {} disagrees with verdict {}", o.capped, o.verdict.name()));
    }
    if !(o.target.north_m.is_finite() && o.target.east_m.is_finite()) {
        return Some(format!("target {:?} is not a point", o.target));
    }
    None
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
        check_cases(self.trials, &self.cases)?;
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
            kind: self.kind,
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
    /// Checks a result read back (a shard from another machine): the study's cases build, every
    /// case has a row and its records, every record's trial is in range, in the shard and there
    /// once, every figure is one a hunt can give, and no trial of the shard is missing.
    pub fn check(&self) -> Result<(), StudyError> {
        check_cases(self.trials, &self.cases)?;
        let n = self.cases.len();
        if self.rows.len() != n || self.records.len() != n {
            return Err(StudyError::Invalid(format!(
                "{} cases but {} rows and {} record lists",
                n,
                self.rows.len(),
                self.records.len()
            )));
        }
        let expected = self.shard.map_or(self.trials, |s| s.trials_of(self.trials));
        for (case, recs) in self.cases.iter().zip(&self.records) {
            let mut seen = BTreeSet::new();
            for r in recs {
                if r.trial >= self.trials {
                    return Err(StudyError::Invalid(format!(
                        "trial {} out of range: the study has {} trials, 0 to {} (case {:?})",
                        r.trial,
                        self.trials,
                        self.trials - 1,
                        case.label
                    )));
                }
                if let Some(s) = self.shard
                    && !s.contains(r.trial)
                {
                    return Err(StudyError::Invalid(format!(
                        "trial {} is not in shard {}/{} (case {:?})",
                        r.trial, s.index, s.count, case.label
                    )));
                }
                if !seen.insert(r.trial) {
                    return Err(StudyError::Invalid(format!(
                        "trial {} appears twice (case {:?})",
                        r.trial, case.label
                    )));
                }
                if let Some(why) = impossible(&r.outcome, &case.config) {
                    return Err(StudyError::Invalid(format!(
                        "trial {} of case {:?}: {why}",
                        r.trial, case.label
                    )));
                }
            }
            if seen.len() as u64 != expected {
                return Err(StudyError::Invalid(format!(
                    "case {:?} has {} trials where its shard has {expected}",
                    case.label,
                    seen.len()
                )));
            }
        }
        Ok(())
    }

    /// Joins the shards of one study into the result of the whole study. Each shard is checked
    /// (`check`); they must come from the same study (kind, seed, trial count and cases) and
    /// together cover every trial exactly once.
    pub fn merge(parts: &[StudyResult]) -> Result<StudyResult, StudyError> {
        let first = parts.first().ok_or_else(|| StudyError::Merge("no inputs".into()))?;
        for (i, p) in parts.iter().enumerate() {
            p.check().map_err(|e| StudyError::Input { input: i + 1, reason: e.to_string() })?;
            if p.kind != first.kind
                || p.seed != first.seed
                || p.trials != first.trials
                || p.cases != first.cases
            {
                return Err(StudyError::Merge(format!(
                    "input {} is from a different study (kind {}, seed {}, {} trials) than input 1 (kind {}, seed {}, {} trials) or has other cases/options",
                    i + 1,
                    p.kind.name(),
                    p.seed,
                    p.trials,
                    first.kind.name(),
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
            // `check` keeps every trial below `trials`, so this cannot underflow; say so if it did.
            let missing = first.trials.checked_sub(by_trial.len() as u64).ok_or_else(|| {
                StudyError::Merge(format!("more records than the study's {} trials", first.trials))
            })?;
            if missing > 0 {
                return Err(StudyError::Merge(format!(
                    "{missing} of {} trials are missing for case {:?}: merge every shard",
                    first.trials, first.cases[c].label
                )));
            }
            records.push(by_trial.into_values().collect::<Vec<_>>());
        }
        Ok(StudyResult {
            kind: first.kind,
            seed: first.seed,
            trials: first.trials,
            shard: None,
            rows: rows(&first.cases, &records),
            cases: first.cases.clone(),
            records,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_count_their_trials() {
        for count in 1..6 {
            for index in 1..=count {
                let s = Shard::new(index, count).unwrap();
                for trials in 0..20 {
                    let by_hand = (0..trials).filter(|&t| s.contains(t)).count() as u64;
                    assert_eq!(s.trials_of(trials), by_hand, "{index}/{count} of {trials}");
                }
            }
        }
        // No overflow at the ends of the range.
        assert_eq!(Shard::new(u64::MAX, u64::MAX).unwrap().trials_of(u64::MAX), 1);
        assert_eq!(Shard::new(u64::MAX, u64::MAX).unwrap().trials_of(u64::MAX - 1), 0);
        assert_eq!(Shard::new(1, u64::MAX).unwrap().trials_of(u64::MAX), 1);
        assert_eq!(Shard::new(1, 1).unwrap().trials_of(u64::MAX), u64::MAX);
    }

    #[test]
    fn a_shard_read_back_is_checked() {
        assert!(serde_json::from_str::<Shard>(r#"{"index":2,"count":3}"#).is_ok());
        for bad in [r#"{"index":0,"count":0}"#, r#"{"index":4,"count":3}"#, r#"{"index":1,"count":0}"#] {
            let err = serde_json::from_str::<Shard>(bad).unwrap_err().to_string();
            assert!(err.contains("shard"), "{bad}: {err}");
        }
    }
}
