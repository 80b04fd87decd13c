//! One hunt's state: the belief, the sensor it is fed by and the planner that moves the vehicle. The
//! same `Hunt` runs in Monte Carlo simulation, the demo, real flight and replay; only the source of
//! poses and observations changes.

use rand::Rng;

use crate::action::{Action, ActionSet};
use crate::belief::Belief;
use crate::error::UpdateError;
use crate::geofence::Geofence;
use crate::geometry::Pose;
use crate::grid::Grid;
use crate::planner::{Approach, Decision, Planner};
use crate::sensor::{Observation, SensorModel};
use crate::two_step::TwoStep;

/// A hunt in progress.
#[derive(Debug, Clone)]
pub struct Hunt {
    belief: Belief,
    sensor: SensorModel,
    planner: Planner,
    approach: Approach,
    actions: ActionSet,
    /// Where the vehicle may fly; `None`: anywhere (the paper's simulation).
    geofence: Option<Geofence>,
    /// The two-step planner's reusable buffers.
    two_step: TwoStep,
    /// The filter's own beliefs, when it tracks position within cells (`with_subcells`) or an
    /// unknown channel offset (`with_offset_prior`); the reported belief aggregates them.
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

impl Hunt {
    pub fn new(grid: Grid, sensor: SensorModel, planner: Planner, actions: ActionSet) -> Self {
        Self::with_belief(Belief::uniform(grid), sensor, planner, actions)
    }

    /// A hunt starting from a given prior.
    pub fn with_belief(belief: Belief, sensor: SensorModel, planner: Planner, actions: ActionSet) -> Self {
        let n = belief.grid().len();
        Self {
            belief,
            sensor,
            planner,
            approach: Approach::NONE,
            actions,
            geofence: None,
            means: Vec::new(),
            two_step: TwoStep::default(),
            fine: None,
            likelihood: vec![0.0; n],
        }
    }

    /// Track the transmitter's position within each cell on an `n × n` finer grid, and report (and
    /// plan on) that belief summed back into the hunt's cells. The paper evaluates the likelihood at
    /// cell centres only (`n = 1`), which makes the belief overconfident: the transmitter can be
    /// anywhere in its cell, and near a cone edge half of the cell says one thing and half the other.
    /// Averaging each observation's likelihood over the cell is not enough either, because it forgets
    /// between observations which part of the cell the evidence pointed to; a finer filter grid keeps
    /// that, and is exact as `n` grows. Planning stays on the coarse cells, which is all a heuristic needs.
    pub fn with_subcells(mut self, n: usize) -> Self {
        if n <= 1 {
            self.fine = None;
            return self;
        }
        let g = self.belief.grid();
        let fine_grid = match Grid::new(
            g.origin(),
            g.n_north() as f64 * g.cell_m(),
            g.n_east() as f64 * g.cell_m(),
            g.cell_m() / n as f64,
        ) {
            Ok(grid) => grid,
            // Too many fine cells: keep centre-only likelihoods rather than fail the hunt.
            Err(_) => return self,
        };
        let fine_east = fine_grid.n_east();
        let coarse_east = g.n_east();
        let weights = (0..fine_grid.len())
            .map(|i| {
                let (r, c) = (i / fine_east / n, (i % fine_east) / n);
                self.belief.mass()[r * coarse_east + c]
            })
            .collect();
        let offsets: Vec<(f64, f64)> = match &self.fine {
            Some(f) => f.hypotheses.iter().map(|h| h.offset_db).zip(f.weights()).collect(),
            None => vec![(0.0, 1.0)],
        };
        match Belief::from_weights(fine_grid, weights) {
            Ok(belief) => {
                self.likelihood = vec![0.0; belief.grid().len()];
                let hypotheses = offsets
                    .into_iter()
                    .map(|(offset_db, w)| OffsetHypothesis {
                        offset_db,
                        belief: belief.clone(),
                        log_weight: w.ln(),
                    })
                    .collect();
                self.fine = Some(FineBelief { n, hypotheses });
            }
            Err(_) => self.fine = None,
        }
        self
    }

    /// Treat the soft sensor's channel offset as unknown, with a Gaussian prior of `sd_db` around the
    /// calibrated value, and marginalise it: one belief per offset hypothesis (spaced
    /// `OFFSET_STEP_SD`·σ over ±`OFFSET_SPAN_SD`·sd), weighted by how well each explains the
    /// observations. A dongle whose gain has drifted since `foxhunt calibrate` then makes the hunt
    /// slower instead of confidently wrong. `sd_db = 0` (or a sensor other than `soft`) keeps the
    /// offset known. Call after `with_subcells`.
    pub fn with_offset_prior(mut self, sd_db: f64) -> Self {
        let SensorModel::Soft(soft) = &self.sensor else {
            return self;
        };
        if !(sd_db.is_finite() && sd_db > 0.0) {
            return self;
        }
        let step_db = OFFSET_STEP_SD * soft.pattern().sd_db();
        let half = (OFFSET_SPAN_SD * sd_db / step_db).ceil() as i64;
        if self.fine.is_none() {
            self = self.with_subcells_one();
        }
        let Some(fine) = &mut self.fine else {
            return self;
        };
        let base = fine.hypotheses[0].belief.clone();
        fine.hypotheses = (-half..=half)
            .map(|k| {
                let offset_db = k as f64 * step_db;
                let z = offset_db / sd_db;
                OffsetHypothesis { offset_db, belief: base.clone(), log_weight: -0.5 * z * z }
            })
            .collect();
        self
    }

    /// A filter layer at the hunt's own resolution (for offset hypotheses without sub-cells).
    fn with_subcells_one(mut self) -> Self {
        let belief = self.belief.clone();
        self.likelihood = vec![0.0; belief.grid().len()];
        self.fine = Some(FineBelief {
            n: 1,
            hypotheses: vec![OffsetHypothesis { offset_db: 0.0, belief, log_weight: 0.0 }],
        });
        self
    }

    /// Posterior mean and standard deviation of the channel offset, dB, when it is being estimated.
    pub fn offset_estimate_db(&self) -> Option<(f64, f64)> {
        let fine = self.fine.as_ref().filter(|f| f.hypotheses.len() > 1)?;
        let w = fine.weights();
        let mean: f64 = fine.hypotheses.iter().zip(&w).map(|(h, w)| w * h.offset_db).sum();
        let var: f64 = fine.hypotheses.iter().zip(&w).map(|(h, w)| w * (h.offset_db - mean).powi(2)).sum();
        Some((mean, var.sqrt()))
    }

    /// Weigh closing on the transmitter against information when planning (`Approach`; the paper's
    /// planner has none).
    pub fn with_approach(mut self, approach: Approach) -> Self {
        self.approach = approach;
        self
    }

    /// Only choose actions that end inside `fence` (`Geofence::allowed`).
    pub fn with_geofence(mut self, fence: Geofence) -> Self {
        self.geofence = Some(fence);
        self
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

    /// Folds in one observation taken at `pose`. A refused observation leaves the belief unchanged.
    pub fn observe(&mut self, pose: &Pose, obs: &Observation) -> Result<(), UpdateError> {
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
    pub fn next_action(&mut self, pose: &Pose, dt_s: f64, rng: &mut impl Rng) -> Action {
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
