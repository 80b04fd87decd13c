//! One hunt's state: the belief, the sensor it is fed by and the planner that moves the vehicle. The
//! same `Hunt` runs in Monte Carlo simulation, the demo, real flight and replay; only the source of
//! poses and observations changes.

use rand::Rng;

use crate::action::{Action, ActionSet};
use crate::belief::Belief;
use crate::error::UpdateError;
use crate::geometry::{Ne, Pose};
use crate::grid::Grid;
use crate::planner::Planner;
use crate::sensor::{Observation, SensorModel};
use crate::two_step::TwoStep;

/// A hunt in progress.
#[derive(Debug, Clone)]
pub struct Hunt {
    belief: Belief,
    sensor: SensorModel,
    planner: Planner,
    actions: ActionSet,
    /// The two-step planner's reusable buffers.
    two_step: TwoStep,
    /// Likelihood samples per cell along each axis (see `with_subcells`).
    subcells: usize,
    /// Scratch buffers for likelihoods, reused so the hot loop does not allocate.
    likelihood: Vec<f64>,
    sample: Vec<f64>,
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
            actions,
            two_step: TwoStep::default(),
            subcells: 1,
            likelihood: vec![0.0; n],
            sample: vec![0.0; n],
        }
    }

    /// Integrate each observation's likelihood over the cell with `n × n` samples instead of taking it
    /// at the cell centre (the paper's choice, `n = 1`). The transmitter can be anywhere in its cell, so
    /// a centre-only likelihood is too sharp near cone edges and makes the belief overconfident. Only
    /// the filter integrates; the planner still scores actions at cell centres, which is all a
    /// heuristic needs and keeps it fast.
    pub fn with_subcells(mut self, n: usize) -> Self {
        self.subcells = n.max(1);
        self
    }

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
        let grid = self.belief.grid();
        if self.subcells == 1 {
            self.sensor.likelihood(pose, obs, grid, &mut self.likelihood)?;
        } else {
            // Sampling the cell at centre + δ is sampling the centre from a pose moved by −δ.
            let n = self.subcells;
            let cell_m = grid.cell_m();
            self.likelihood.fill(0.0);
            for i in 0..n {
                for j in 0..n {
                    let delta = Ne::new(
                        cell_m * ((i as f64 + 0.5) / n as f64 - 0.5),
                        cell_m * ((j as f64 + 0.5) / n as f64 - 0.5),
                    );
                    let shifted = Pose { pos: pose.pos - delta, heading_deg: pose.heading_deg };
                    self.sensor.likelihood(&shifted, obs, grid, &mut self.sample)?;
                    for (l, s) in self.likelihood.iter_mut().zip(&self.sample) {
                        *l += s;
                    }
                }
            }
            let scale = 1.0 / (n * n) as f64;
            self.likelihood.iter_mut().for_each(|l| *l *= scale);
        }
        self.belief.update(&self.likelihood)
    }

    /// The action to hold for the next `dt_s` seconds.
    pub fn next_action(&mut self, pose: &Pose, dt_s: f64, rng: &mut impl Rng) -> Action {
        let i = match self.planner {
            Planner::TwoStep => self.two_step.choose(&self.belief, pose, &self.sensor, &self.actions, dt_s),
            other => other.choose(&self.belief, pose, &self.sensor, &self.actions, dt_s, rng),
        };
        self.actions.actions()[i]
    }
}
