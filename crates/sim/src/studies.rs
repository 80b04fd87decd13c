//! The paper's studies: the comparison table, the two sweeps and the single-run trace.

use foxhunt_core::{Belief, ConfigError, Ne, Observation, Planner, Pose, SensorKind, Step};

use crate::config::{Scenario, SimConfig};
use crate::paper;
use crate::runner::{Observer, TrialStreams, draw_target, run_trial};
use crate::study::{Case, Study};

/// Table I: FOV greedy and random, IB greedy and random, RFB greedy.
pub fn table(base: &SimConfig, seed: u64, trials: u64) -> Study {
    let cases = paper::TABLE
        .iter()
        .map(|&(sensor, planner, value)| {
            let mut config = base.clone();
            config.hunt.sensor = sensor;
            config.hunt.planner = planner;
            Case { label: format!("{} {}", sensor.name(), planner.name()), config, paper_s: Some(value) }
        })
        .collect();
    Study { kind: "table".into(), seed, trials, cases }
}

/// A sweep of `base`'s hunt (sensor and planner included) over parameter values; every combination of
/// the lists given.
pub fn sweep(
    base: &SimConfig,
    seed: u64,
    trials: u64,
    cone_widths_deg: &[f64],
    mistake_rates: &[f64],
    rates_hz: &[f64],
) -> Study {
    let or_base = |list: &[f64], v: f64| if list.is_empty() { vec![v] } else { list.to_vec() };
    let mut cases = Vec::new();
    for &mu in &or_base(mistake_rates, base.hunt.mistake_rate) {
        for &alpha in &or_base(cone_widths_deg, base.hunt.cone_width_deg) {
            for &rate in &or_base(rates_hz, base.hunt.rate_hz) {
                let mut config = base.clone();
                config.hunt.cone_width_deg = alpha;
                config.hunt.mistake_rate = mu;
                config.hunt.rate_hz = rate;
                let paper_s = if rates_hz.len() > 1 && cone_widths_deg.len() <= 1 && mistake_rates.len() <= 1
                {
                    paper::rate_value(rate).filter(|_| alpha == 120.0 && mu == 0.1)
                } else {
                    paper::cone_width_value(mu, alpha).filter(|_| rate == 1.0)
                };
                cases.push(Case { label: format!("alpha={alpha} mu={mu} rate={rate}"), config, paper_s });
            }
        }
    }
    Study { kind: "sweep".into(), seed, trials, cases }
}

/// One point of a max-norm trace.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TracePoint {
    pub modality: String,
    pub time_s: f64,
    pub max_norm: f64,
}

struct Recorder<'a> {
    modality: &'a str,
    points: &'a mut Vec<TracePoint>,
}

impl Observer for Recorder<'_> {
    fn on_step(&mut self, time_s: f64, _pose: &Pose, _obs: &Observation, _step: &Step, belief: &Belief) {
        self.points.push(TracePoint { modality: self.modality.into(), time_s, max_norm: belief.max_norm() });
    }
}

/// The trace's modalities, in order, with their names.
pub const TRACE_MODALITIES: [(SensorKind, &str); 3] =
    [(SensorKind::Ib, "IB"), (SensorKind::Fov, "FOV"), (SensorKind::Rfb, "RFB")];

/// One hunt of a trace, as its observer's maker is told before the first step.
pub struct TraceRun<'a> {
    /// "IB", "FOV" or "RFB".
    pub modality: &'a str,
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
/// points and the observers, in the order of `TRACE_MODALITIES`. The hunts are those of `trace`.
pub fn trace_observed<O: Observer, E: From<ConfigError>>(
    base: &SimConfig,
    seed: u64,
    mut observer_for: impl FnMut(&TraceRun<'_>) -> Result<O, E>,
) -> Result<(Vec<TracePoint>, Vec<O>), E> {
    let mut points = Vec::new();
    let mut observers = Vec::new();
    for (sensor, name) in TRACE_MODALITIES {
        let mut config = base.clone();
        config.hunt.sensor = sensor;
        config.hunt.planner = Planner::Greedy;
        let scenario = config.validate()?;
        let mut streams = TrialStreams::new(seed, 0);
        let target = draw_target(&scenario, &mut streams.target);
        points.push(TracePoint {
            modality: name.into(),
            time_s: 0.0,
            max_norm: scenario.hunt.belief().max_norm(),
        });
        let mut observer = observer_for(&TraceRun { modality: name, scenario: &scenario, target })?;
        let rec = Recorder { modality: name, points: &mut points };
        run_trial(&scenario, target, &mut streams, &mut (rec, &mut observer));
        observers.push(observer);
    }
    Ok((points, observers))
}
