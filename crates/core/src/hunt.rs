//! One hunt's state: the belief, the sensor it is fed by and the planner that moves the vehicle. The
//! same `Hunt` runs in Monte Carlo simulation, the demo, real flight and replay; only the source of
//! poses and observations changes.

use rand::Rng;

use crate::action::{Action, ActionSet};
use crate::belief::Belief;
use crate::error::UpdateError;
use crate::geometry::Pose;
use crate::grid::Grid;
use crate::planner::{Approach, Planner};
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
    /// The two-step planner's reusable buffers.
    two_step: TwoStep,
    /// The filter's own finer belief, when the hunt tracks position within cells (`with_subcells`).
    fine: Option<FineBelief>,
    /// Scratch buffer for likelihoods, reused so the hot loop does not allocate.
    likelihood: Vec<f64>,
}

/// A belief on a grid `n` times finer than the hunt's, which the reported belief aggregates.
#[derive(Debug, Clone)]
struct FineBelief {
    belief: Belief,
    n: usize,
}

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
        match Belief::from_weights(fine_grid, weights) {
            Ok(belief) => {
                self.likelihood = vec![0.0; belief.grid().len()];
                self.fine = Some(FineBelief { belief, n });
            }
            Err(_) => self.fine = None,
        }
        self
    }

    /// Weigh closing on the transmitter against information when planning (`Approach`; the paper's
    /// planner has none).
    pub fn with_approach(mut self, approach: Approach) -> Self {
        self.approach = approach;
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
                self.belief.update(&self.likelihood)
            }
            Some(fine) => {
                self.sensor.likelihood(pose, obs, fine.belief.grid(), &mut self.likelihood)?;
                fine.belief.update(&self.likelihood)?;
                self.belief.assign_aggregate(&fine.belief, fine.n);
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
            (Some(fine), SensorModel::Fov(_)) => &fine.belief,
            _ => &self.belief,
        };
        let i = match self.planner {
            Planner::TwoStep => {
                self.two_step.choose(plan_on, pose, &self.sensor, &self.actions, dt_s, self.approach)
            }
            other => other.choose(plan_on, pose, &self.sensor, &self.actions, dt_s, self.approach, rng),
        };
        self.actions.actions()[i]
    }
}
