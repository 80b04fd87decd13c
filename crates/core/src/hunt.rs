//! One hunt: the belief, the sensor it is fed by and the planner that moves the vehicle, built from
//! one `HuntConfig`. `Hunt::step` is the whole loop body, the same in Monte Carlo simulation, the
//! demo, real flight and replay; only where poses and observations come from, and where commands go,
//! differ between them.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::action::{Action, ActionSet};
use crate::belief::Belief;
use crate::config::{HuntConfig, SensorKind};
use crate::error::{ConfigError, UpdateError};
use crate::geofence::Geofence;
use crate::geometry::{Ne, Pose};
use crate::grid::Grid;
use crate::planner::{Approach, Decision, Planner, RfbPlanner};
use crate::sensor::{Observation, SensorModel};
use crate::two_step::TwoStep;

/// What a hunt concluded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// One cell inside the search area reached the max-norm threshold.
    Located,
    /// The belief says the transmitter is outside the search area: not found.
    Outside,
    /// Neither by `max_time_s`.
    Capped,
}

impl Verdict {
    pub fn name(&self) -> &'static str {
        match self {
            Verdict::Located => "located",
            Verdict::Outside => "outside",
            Verdict::Capped => "capped",
        }
    }
}

/// What the vehicle should do until the next step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Command {
    /// Hold this velocity and yaw rate for one period (`HuntConfig::dt_s`), then step again.
    Move(Action),
    /// Fly straight to `at`, rotate in place for one bearing (`HuntConfig::rotation_s`), then step
    /// again with it: rotate-for-bearing.
    MeasureAt { at: Ne },
    /// Stay where you are: the hunt has ended.
    Hold,
}

/// The result of one step: the verdict once the hunt has concluded, and the command to follow.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub verdict: Option<Verdict>,
    pub command: Command,
    /// Why the observation given to this step was refused (a contradiction, or a kind of observation
    /// the sensor cannot use); the belief is as it was before it.
    pub refused: Option<UpdateError>,
}

/// Declared outside once this much of the belief is in the outside ring.
pub const OUTSIDE_DECISION_MASS: f64 = 0.95;

/// A hunt in progress.
#[derive(Debug, Clone)]
pub struct Hunt {
    config: HuntConfig,
    /// The search area (the filter's grid may add the outside ring around it).
    area: Grid,
    /// Per reported cell: inside the search area (not in the outside ring). Read every step by the
    /// verdict, so computed once.
    in_area: Vec<bool>,
    belief: Belief,
    sensor: SensorModel,
    planner: Planner,
    approach: Approach,
    actions: ActionSet,
    /// Where the vehicle may fly; `None`: anywhere (the paper's simulation).
    geofence: Option<Geofence>,
    /// The rotate-for-bearing planner, for the `rfb` sensor.
    rfb: Option<RfbPlanner>,
    /// The two-step planner's reusable buffers.
    two_step: TwoStep,
    /// The filter's own beliefs, when it tracks position within cells (`subcells`) or an unknown
    /// channel offset (`offset_prior_sd_db`); the reported belief aggregates them.
    fine: Option<FineBelief>,
    /// Scratch buffers for likelihoods and for the soft sensor's per-cell means, reused so the hot
    /// loop does not allocate.
    likelihood: Vec<f64>,
    means: Vec<f64>,
}

/// Beliefs on a grid `n` times finer than the hunt's, one per channel-offset hypothesis, weighted by
/// their posterior probabilities; the reported belief is their weighted sum, aggregated.
#[derive(Debug, Clone)]
struct FineBelief {
    n: usize,
    hypotheses: Vec<OffsetHypothesis>,
}

/// "The difference still carries an uncalibrated offset of `offset_db`": the belief over the
/// transmitter given that, and the log of its posterior weight (up to a constant).
#[derive(Debug, Clone)]
struct OffsetHypothesis {
    offset_db: f64,
    belief: Belief,
    log_weight: f64,
}

impl FineBelief {
    /// The filter layer a hunt needs, built once from its prior, or `None` when the reported cells
    /// are the filter (one sample per cell, a known offset).
    ///
    /// Sub-cells (`subcells` = n > 1): the transmitter's position within each cell is tracked on an
    /// n × n finer grid, and the belief the hunt reports (and plans on) is that one summed back into
    /// its cells. The paper evaluates the likelihood at cell centres only (n = 1), which makes the
    /// belief overconfident: the transmitter can be anywhere in its cell, and near a cone edge half of
    /// the cell says one thing and half the other. Averaging each observation's likelihood over the
    /// cell is not enough either, because it forgets between observations which part of the cell the
    /// evidence pointed to; a finer filter grid keeps that, and is exact as n grows. Planning stays on
    /// the coarse cells, which is all a heuristic needs.
    ///
    /// Offset hypotheses (`offset_prior_sd_db` > 0, soft sensor only): the soft sensor's channel
    /// offset is unknown, with a Gaussian prior of that deviation about the calibrated value, and is
    /// marginalised: one belief per hypothesis (`offset_hypotheses_db`), weighted by how well each
    /// explains the observations. A dongle whose gain has drifted since `foxhunt calibrate` then makes
    /// the hunt slower instead of confidently wrong.
    fn new(
        prior: &Belief,
        sensor: &SensorModel,
        subcells: usize,
        offset_prior_sd_db: f64,
    ) -> Result<Option<Self>, ConfigError> {
        let offsets = offset_hypotheses_db(sensor, offset_prior_sd_db);
        if subcells <= 1 && offsets.len() <= 1 {
            return Ok(None);
        }
        let n = subcells.max(1);
        let belief = if n == 1 { prior.clone() } else { finer(prior, n)? };
        let hypotheses = if offsets.is_empty() {
            vec![OffsetHypothesis { offset_db: 0.0, belief, log_weight: 0.0 }]
        } else {
            offsets
                .into_iter()
                .map(|(offset_db, log_weight)| OffsetHypothesis {
                    offset_db,
                    belief: belief.clone(),
                    log_weight,
                })
                .collect()
        };
        Ok(Some(Self { n, hypotheses }))
    }

    /// Posterior weights of the hypotheses, summing to 1.
    fn weights(&self) -> Vec<f64> {
        let top = self.hypotheses.iter().map(|h| h.log_weight).fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = self.hypotheses.iter().map(|h| (h.log_weight - top).exp()).collect();
        let total: f64 = w.iter().sum();
        w.into_iter().map(|x| x / total).collect()
    }
}

/// The offset hypotheses' spacing as a fraction of the soft noise σ: a hunt of a few dozen
/// observations pins the offset to about σ/5 at best, so finer steps add cost and nothing else.
pub const OFFSET_STEP_SD: f64 = 0.1;
/// The hypotheses span ± this many prior standard deviations.
pub const OFFSET_SPAN_SD: f64 = 3.0;

/// `prior` on cells `n` times finer, each fine cell holding its coarse cell's mass spread evenly.
fn finer(prior: &Belief, n: usize) -> Result<Belief, ConfigError> {
    let g = prior.grid();
    let fine_grid = Grid::new(
        g.origin(),
        g.n_north() as f64 * g.cell_m(),
        g.n_east() as f64 * g.cell_m(),
        g.cell_m() / n as f64,
    )
    .map_err(|e| ConfigError::new("subcells", format!("a finer grid that fits ({})", e.expected), n))?;
    let (fine_east, coarse_east) = (fine_grid.n_east(), g.n_east());
    let weights = (0..fine_grid.len())
        .map(|i| {
            let (r, c) = (i / fine_east / n, (i % fine_east) / n);
            prior.mass()[r * coarse_east + c]
        })
        .collect();
    Belief::from_weights(fine_grid, weights)
        .map_err(|_| ConfigError::new("subcells", "a prior with mass in some cell", n))
}

/// The channel-offset hypotheses of the soft sensor, (offset dB, log prior weight), spaced
/// `OFFSET_STEP_SD`·σ over ±`OFFSET_SPAN_SD`·`sd_db`; none for a known offset or another sensor.
/// `HuntConfig` bounds how many there are (`offset_hypotheses`).
fn offset_hypotheses_db(sensor: &SensorModel, sd_db: f64) -> Vec<(f64, f64)> {
    let SensorModel::Soft(soft) = sensor else {
        return Vec::new();
    };
    let Some(half) = crate::config::offset_half_span(sd_db, soft.pattern().sd_db()) else {
        return Vec::new();
    };
    let step_db = OFFSET_STEP_SD * soft.pattern().sd_db();
    (-half..=half)
        .map(|k| {
            let offset_db = k as f64 * step_db;
            let z = offset_db / sd_db;
            (offset_db, -0.5 * z * z)
        })
        .collect()
}

impl Hunt {
    /// The hunt `config` describes, from its prior: uniform over the search area, with
    /// `outside_prior` spread evenly over the outside ring if there is one.
    pub fn new(config: &HuntConfig) -> Result<Self, ConfigError> {
        let built = config.build()?;
        let in_area: Vec<bool> =
            (0..built.grid.len()).map(|i| built.area.contains(built.grid.centre(i))).collect();
        let prior = if config.outside_margin_m == 0.0 {
            Belief::uniform(built.grid.clone())
        } else {
            let inside = in_area.iter().filter(|&&a| a).count() as f64;
            let outside = in_area.len() as f64 - inside;
            let p_out = config.outside_prior;
            let weights =
                in_area.iter().map(|&a| if a { (1.0 - p_out) / inside } else { p_out / outside }).collect();
            Belief::from_weights(built.grid.clone(), weights)
                .map_err(|_| ConfigError::new("outside-prior", "a prior with mass in some cell", p_out))?
        };
        let rfb = match (&built.sensor, config.sensor) {
            (SensorModel::Bearing(bearing), SensorKind::Rfb) => Some(RfbPlanner::new(&built.grid, bearing)),
            _ => None,
        };
        let fine = FineBelief::new(&prior, &built.sensor, config.subcells, config.offset_prior_sd_db)?;
        let n = fine.as_ref().map_or(prior.grid().len(), |f| f.hypotheses[0].belief.grid().len());
        // The soft sensor's per-cell means are kept for the offset hypotheses and the sub-cells
        // (`observe`): made here, so the first tick does not pay for the allocation.
        let means = match (&fine, &built.sensor) {
            (Some(_), SensorModel::Soft(_)) => vec![0.0; n],
            _ => Vec::new(),
        };
        Ok(Self {
            config: config.clone(),
            area: built.area,
            in_area,
            belief: prior,
            sensor: built.sensor,
            planner: config.planner,
            approach: Approach::new(config.approach_nats),
            actions: built.actions,
            geofence: config.geofence(),
            rfb,
            two_step: TwoStep::default(),
            fine,
            likelihood: vec![0.0; n],
            means,
        })
    }

    /// Posterior mean and standard deviation of the channel offset, dB, when it is being estimated.
    pub fn offset_estimate_db(&self) -> Option<(f64, f64)> {
        let fine = self.fine.as_ref().filter(|f| f.hypotheses.len() > 1)?;
        let w = fine.weights();
        let mean: f64 = fine.hypotheses.iter().zip(&w).map(|(h, w)| w * h.offset_db).sum();
        let var: f64 = fine.hypotheses.iter().zip(&w).map(|(h, w)| w * (h.offset_db - mean).powi(2)).sum();
        Some((mean, var.sqrt()))
    }

    /// The belief over the hunt's cells (with `with_subcells`, the fine belief summed into them).
    pub fn belief(&self) -> &Belief {
        &self.belief
    }

    pub fn sensor(&self) -> &SensorModel {
        &self.sensor
    }

    pub fn actions(&self) -> &ActionSet {
        &self.actions
    }

    /// The configuration the hunt was built from.
    pub fn config(&self) -> &HuntConfig {
        &self.config
    }

    /// The search area (without the outside ring).
    pub fn area(&self) -> &Grid {
        &self.area
    }

    /// Where every hunt starts: the centre of the area, heading north.
    pub fn start_pose(&self) -> Pose {
        Pose::new(self.area.centre_of_area(), 0.0)
    }

    /// One turn of the hunt loop at time `t_s` (seconds since the hunt began, as the adapter counts
    /// them): folds in the observation taken at `pose` (`None`: no usable observation this period, and
    /// the belief stays as it was), decides whether the hunt has concluded, and if not, what to do
    /// next. `rng` drives the random planner only.
    pub fn step(&mut self, t_s: f64, pose: &Pose, obs: Option<&Observation>, rng: &mut impl Rng) -> Step {
        let refused = obs.and_then(|o| self.observe(pose, o).err());
        let done =
            |verdict| Step { verdict: Some(verdict), command: Command::Hold, refused: refused.clone() };
        if let Some(v) = self.verdict() {
            return done(v);
        }
        // The hunt stops when its next observation would end after the cap, so that a capped hunt has
        // taken no more than `max_time_s` (and `HuntConfig` refuses a cap under one period).
        let max_time_s = self.config.max_time_s;
        let past_cap = |end_s: f64| end_s.is_nan() || end_s > max_time_s + 1e-9;
        let command = match &self.rfb {
            Some(rfb) => {
                let at = rfb.choose(self.belief(), pose, self.geofence.as_ref(), self.approach);
                let travel_s = pose.pos.distance_m(at) / self.config.speed_mps;
                if past_cap(t_s + travel_s + self.config.rotation_s) {
                    return done(Verdict::Capped);
                }
                Command::MeasureAt { at }
            }
            None => {
                if past_cap(t_s + self.config.dt_s()) {
                    return done(Verdict::Capped);
                }
                Command::Move(self.next_action(pose, self.config.dt_s(), rng))
            }
        };
        Step { verdict: None, command, refused }
    }

    /// The verdict the belief supports now, if any: located when a cell inside the area reaches the
    /// threshold; outside when the outside ring's cell does, or the ring holds
    /// `OUTSIDE_DECISION_MASS` of the belief.
    pub fn verdict(&self) -> Option<Verdict> {
        let belief = &self.belief;
        let best = belief.argmax();
        if belief.mass()[best] >= self.config.threshold {
            return Some(if self.in_area[best] { Verdict::Located } else { Verdict::Outside });
        }
        if self.config.outside_margin_m > 0.0 {
            let outside: f64 =
                belief.mass().iter().zip(&self.in_area).filter(|&(_, &inside)| !inside).map(|(m, _)| m).sum();
            if outside >= OUTSIDE_DECISION_MASS {
                return Some(Verdict::Outside);
            }
        }
        None
    }

    /// Folds in one observation taken at `pose`. A refused observation leaves the belief unchanged.
    fn observe(&mut self, pose: &Pose, obs: &Observation) -> Result<(), UpdateError> {
        match &mut self.fine {
            None => {
                self.sensor.likelihood(pose, obs, self.belief.grid(), &mut self.likelihood)?;
                self.belief.update(&self.likelihood).map(|_| ())
            }
            Some(fine) => {
                // A refused update leaves its belief unchanged (`Belief::update`), and a wrong or
                // non-finite observation is refused before the loop, so an observation no hypothesis
                // can explain leaves the whole filter as it was.
                let mut log_evidence = Vec::with_capacity(fine.hypotheses.len());
                let mut last_error = UpdateError::Degenerate;
                let grid = fine.hypotheses[0].belief.grid();
                // Offset hypotheses exist only for the soft sensor. Its m(b) per cell does not depend
                // on the reading, so it is computed once and each hypothesis costs one exp per cell;
                // any other observation has one likelihood for all (the single) hypotheses.
                let soft_reading = match (&self.sensor, *obs) {
                    (SensorModel::Soft(soft), Observation::Soft { diff_db }) if diff_db.is_finite() => {
                        self.means.resize(grid.len(), 0.0);
                        soft.mean_db_per_cell(pose, grid, &mut self.means);
                        Some((soft, diff_db))
                    }
                    _ => {
                        self.sensor.likelihood(pose, obs, grid, &mut self.likelihood)?;
                        None
                    }
                };
                for h in fine.hypotheses.iter_mut() {
                    if let Some((soft, diff_db)) = soft_reading {
                        soft.likelihood_from_means(diff_db - h.offset_db, &self.means, &mut self.likelihood);
                    }
                    match h.belief.update(&self.likelihood) {
                        Ok(evidence) => log_evidence.push(evidence.ln()),
                        Err(e) => {
                            last_error = e;
                            // This offset cannot explain the observation at all.
                            log_evidence.push(f64::NEG_INFINITY);
                        }
                    }
                }
                if log_evidence.iter().all(|&l| l == f64::NEG_INFINITY) {
                    return Err(last_error);
                }
                for (h, l) in fine.hypotheses.iter_mut().zip(log_evidence) {
                    h.log_weight += l;
                }
                let weights = fine.weights();
                self.belief.assign_mixture(fine.hypotheses.iter().map(|h| &h.belief).zip(weights), fine.n);
                Ok(())
            }
        }
    }

    /// The action to hold for the next `dt_s` seconds.
    fn next_action(&mut self, pose: &Pose, dt_s: f64, rng: &mut impl Rng) -> Action {
        // The paper's FOV sensor plans on the fine belief: its information is two cone-mass sums, cheap
        // on any grid, and a coarse view of a fine belief misleads it (it keeps cutting between cell
        // centres that the fine belief has already told apart). Sensors with a per-cell bearing lookup
        // plan on the coarse cells, which keeps them fast and works well.
        let plan_on = match (&self.fine, &self.sensor) {
            (Some(fine), SensorModel::Fov(_)) if fine.hypotheses.len() == 1 => &fine.hypotheses[0].belief,
            _ => &self.belief,
        };
        let fenced = self.geofence.map(|f| f.allowed(&self.actions, pose, dt_s));
        let actions = fenced.as_ref().unwrap_or(&self.actions);
        let d = Decision::new(plan_on, pose, &self.sensor, actions, dt_s).with_approach(self.approach);
        let i = match self.planner {
            Planner::TwoStep => self.two_step.choose(&d),
            other => other.choose(&d, rng),
        };
        actions.actions()[i]
    }
}
