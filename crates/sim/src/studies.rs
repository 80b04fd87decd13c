//! The paper's studies: the comparison table, the two sweeps and the single-run trace.

use foxhunt_core::{ConfigError, Hunt, Ne, Observation, Planner, Pose, SensorKind, Step};
use serde::{Deserialize, Serialize};

use crate::config::{Scenario, SimConfig};
use crate::paper::{self, TableRow};
use crate::runner::{Observer, TrialStreams, draw_target, run_trial};
use crate::study::{Case, Study, StudyKind};

/// Table I, the rows given (each labelled as `TableRow::label` says), in the order given.
pub fn table(base: &SimConfig, seed: u64, trials: u64, rows: &[TableRow]) -> Study {
    let cases = rows
        .iter()
        .map(|&row| {
            let mut config = base.clone();
            config.hunt.sensor = row.sensor();
            config.hunt.planner = row.planner();
            Case { label: row.label(), config, paper_s: Some(row.paper_s()) }
        })
        .collect();
    Study { kind: StudyKind::Table, seed, trials, cases }
}

/// A sweep of `base`'s hunt (sensor and planner included) over parameter values; every combination of
/// the lists given. A list of several rates makes it the rate figure's sweep, anything else the cone
/// figure's.
pub fn sweep(
    base: &SimConfig,
    seed: u64,
    trials: u64,
    cone_widths_deg: &[f64],
    mistake_rates: &[f64],
    rates_hz: &[f64],
) -> Study {
    let or_base = |list: &[f64], v: f64| if list.is_empty() { vec![v] } else { list.to_vec() };
    let kind = if rates_hz.len() > 1 { StudyKind::SweepRate } else { StudyKind::SweepCone };
    let mut cases = Vec::new();
    for &mu in &or_base(mistake_rates, base.hunt.mistake_rate) {
        for &alpha in &or_base(cone_widths_deg, base.hunt.cone_width_deg) {
            for &rate in &or_base(rates_hz, base.hunt.rate_hz) {
                let mut config = base.clone();
                config.hunt.cone_width_deg = alpha;
                config.hunt.mistake_rate = mu;
                config.hunt.rate_hz = rate;
                let paper_s =
                    if kind == StudyKind::SweepRate && cone_widths_deg.len() <= 1 && mistake_rates.len() <= 1
                    {
                        paper::rate_value(rate).filter(|_| alpha == 120.0 && mu == 0.1)
                    } else {
                        paper::cone_width_value(mu, alpha).filter(|_| rate == 1.0)
                    };
                cases.push(Case { label: format!("alpha={alpha} mu={mu} rate={rate}"), config, paper_s });
            }
        }
    }
    Study { kind, seed, trials, cases }
}

/// The trace's modalities (the paper's snapshot figure), the one place that names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TraceModality {
    #[serde(rename = "IB")]
    Ib,
    #[serde(rename = "FOV")]
    Fov,
    #[serde(rename = "RFB")]
    Rfb,
}

impl TraceModality {
    /// In the order the trace runs them.
    pub const ALL: [TraceModality; 3] = [TraceModality::Ib, TraceModality::Fov, TraceModality::Rfb];

    pub fn sensor(self) -> SensorKind {
        match self {
            TraceModality::Ib => SensorKind::Ib,
            TraceModality::Fov => SensorKind::Fov,
            TraceModality::Rfb => SensorKind::Rfb,
        }
    }

    /// As the paper's figure and the trace's CSV name it: `IB`, `FOV`, `RFB`.
    pub fn name(self) -> &'static str {
        match self {
            TraceModality::Ib => "IB",
            TraceModality::Fov => "FOV",
            TraceModality::Rfb => "RFB",
        }
    }

    /// Whether its max-norm changes only after a rotation (drawn as steps).
    pub fn is_stepwise(self) -> bool {
        self == TraceModality::Rfb
    }
}

impl std::str::FromStr for TraceModality {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("expected IB, FOV or RFB, got {s:?}"))
    }
}

/// One point of a max-norm trace.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TracePoint {
    pub modality: TraceModality,
    pub time_s: f64,
    pub max_norm: f64,
}

struct Recorder<'a> {
    modality: TraceModality,
    points: &'a mut Vec<TracePoint>,
}

impl Observer for Recorder<'_> {
    fn on_step(&mut self, time_s: f64, _pose: &Pose, _obs: &Observation, _step: &Step, hunt: &Hunt) {
        self.points.push(TracePoint { modality: self.modality, time_s, max_norm: hunt.belief().max_norm() });
    }
}

/// One hunt of a trace, as its observer's maker is told before the first step.
pub struct TraceRun<'a> {
    pub modality: TraceModality,
    /// The hunt's scenario (its `HuntConfig` and the world).
    pub scenario: &'a Scenario,
    /// The transmitter.
    pub target: Ne,
}

/// One hunt of IB, FOV and RFB (greedy) on trial 0's target of `seed`: max-norm against time, starting
/// from the uniform prior at t = 0 (the paper's snapshot figure).
pub fn trace(base: &SimConfig, seed: u64) -> Result<Vec<TracePoint>, ConfigError> {
    trace_observed(base, seed, |_| Ok::<_, ConfigError>(())).map(|(points, _)| points)
}

/// `trace`, each hunt also seen step by step by an observer made for it (a journal, say); returns the
/// points and the observers, in the order of `TraceModality::ALL`. The hunts are those of `trace`.
pub fn trace_observed<O: Observer, E: From<ConfigError>>(
    base: &SimConfig,
    seed: u64,
    mut observer_for: impl FnMut(&TraceRun<'_>) -> Result<O, E>,
) -> Result<(Vec<TracePoint>, Vec<O>), E> {
    let mut points = Vec::new();
    let mut observers = Vec::new();
    for modality in TraceModality::ALL {
        let mut config = base.clone();
        config.hunt.sensor = modality.sensor();
        config.hunt.planner = Planner::Greedy;
        let scenario = config.validate()?;
        let mut streams = TrialStreams::new(seed, 0);
        let target = draw_target(&scenario, &mut streams.target);
        points.push(TracePoint { modality, time_s: 0.0, max_norm: scenario.hunt.belief().max_norm() });
        let mut observer = observer_for(&TraceRun { modality, scenario: &scenario, target })?;
        let rec = Recorder { modality, points: &mut points };
        run_trial(&scenario, target, &mut streams, &mut (rec, &mut observer));
        observers.push(observer);
    }
    Ok((points, observers))
}
