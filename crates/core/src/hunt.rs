//! One hunt's state: the belief, the sensor it is fed by and the planner that moves the vehicle. The
//! same `Hunt` runs in Monte Carlo simulation, the demo, real flight and replay; only the source of
//! poses and observations changes.

use rand::Rng;

use crate::action::{Action, ActionSet};
use crate::belief::Belief;
use crate::error::UpdateError;
use crate::geometry::Pose;
use crate::grid::Grid;
use crate::planner::Planner;
use crate::sensor::{Observation, SensorModel};

/// A hunt in progress.
#[derive(Debug, Clone)]
pub struct Hunt {
    belief: Belief,
    sensor: SensorModel,
    planner: Planner,
    actions: ActionSet,
    /// Scratch buffer for likelihoods, reused so the hot loop does not allocate.
    likelihood: Vec<f64>,
}

impl Hunt {
    pub fn new(grid: Grid, sensor: SensorModel, planner: Planner, actions: ActionSet) -> Self {
        let likelihood = vec![0.0; grid.len()];
        Self { belief: Belief::uniform(grid), sensor, planner, actions, likelihood }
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
        self.sensor.likelihood(pose, obs, self.belief.grid(), &mut self.likelihood)?;
        self.belief.update(&self.likelihood)
    }

    /// The action to hold for the next `dt_s` seconds.
    pub fn next_action(&self, pose: &Pose, dt_s: f64, rng: &mut impl Rng) -> Action {
        let i = self.planner.choose(&self.belief, pose, &self.sensor, &self.actions, dt_s, rng);
        self.actions.actions()[i]
    }
}
