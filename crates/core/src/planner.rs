//! Planners choose the next action from the belief. Greedy maximises the mutual information of the
//! next observation (the paper's controller); random picks uniformly. Rotate-for-bearing chooses a
//! measurement point instead of an action (`RfbPlanner`).

use rand::Rng;

use crate::action::ActionSet;
use crate::belief::{Belief, entropy_nats};
use crate::geometry::{Ne, Pose};
use crate::grid::Grid;
use crate::sensor::SensorModel;
use crate::sensor::bearing::{BINS, BearingSensor, OutcomeDistribution, PLANNING_MASS_FLOOR};

/// Which planner to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Planner {
    Greedy,
    Random,
}

impl Planner {
    pub fn name(&self) -> &'static str {
        match self {
            Planner::Greedy => "greedy",
            Planner::Random => "random",
        }
    }

    /// Index into `actions` of the action to take from `pose`, whose result is observed `dt_s` later.
    pub fn choose(
        &self,
        belief: &Belief,
        pose: &Pose,
        sensor: &SensorModel,
        actions: &ActionSet,
        dt_s: f64,
        rng: &mut impl Rng,
    ) -> usize {
        match self {
            Planner::Random => rng.random_range(0..actions.len()),
            Planner::Greedy => {
                let gains =
                    actions.actions().iter().map(|a| sensor.information_nats(&a.apply(pose, dt_s), belief));
                argmax(gains)
            }
        }
    }
}

/// Index of the largest value, the first on ties (so ties break the same way on every run).
pub fn argmax(values: impl IntoIterator<Item = f64>) -> usize {
    let mut best = (0, f64::NEG_INFINITY);
    for (i, v) in values.into_iter().enumerate() {
        if v > best.1 {
            best = (i, v);
        }
    }
    best.0
}

/// Rotate-for-bearing planner: chooses the cell centre where one bearing would be most informative
/// (the first on ties). Candidates and cells lie on the same lattice, so the bearing from a candidate
/// to a cell depends only on their offset in cells; the outcome distribution of every offset is
/// computed once here, which takes all trigonometry out of the candidates × cells loop.
#[derive(Debug, Clone)]
pub struct RfbPlanner {
    n_north: usize,
    n_east: usize,
    /// Per offset (dr, dc), row-major over dr ∈ −(n_north−1)..n_north, dc likewise.
    offsets: Vec<OutcomeDistribution>,
}

impl RfbPlanner {
    pub fn new(grid: &Grid, sensor: &BearingSensor) -> Self {
        let (n_north, n_east) = (grid.n_north(), grid.n_east());
        let mut offsets = Vec::with_capacity((2 * n_north - 1) * (2 * n_east - 1));
        for dr in -(n_north as isize - 1)..n_north as isize {
            for dc in -(n_east as isize - 1)..n_east as isize {
                let bearing = Ne::default().bearing_deg_to(Ne::new(dr as f64, dc as f64));
                offsets.push(sensor.outcome_distribution(bearing));
            }
        }
        Self { n_north, n_east, offsets }
    }

    fn offset(&self, dr: isize, dc: isize) -> &OutcomeDistribution {
        let row = (dr + self.n_north as isize - 1) as usize;
        let col = (dc + self.n_east as isize - 1) as usize;
        &self.offsets[row * (2 * self.n_east - 1) + col]
    }

    /// Mutual information of one bearing taken at the centre of cell `candidate`, in nats.
    pub fn information_nats(&self, belief: &Belief, candidate: usize, support: &[(usize, f64)]) -> f64 {
        let (cr, cc) = ((candidate / self.n_east) as isize, (candidate % self.n_east) as isize);
        let mut p_bin = [0.0f64; BINS];
        let mut h_given_theta = 0.0;
        for &(cell, b) in support {
            let (r, c) = ((cell / self.n_east) as isize, (cell % self.n_east) as isize);
            let dist = self.offset(r - cr, c - cc);
            // At the candidate itself the bearing is undefined; the offset table gives bearing 0
            // there, as the filter's own likelihood does for a reading taken on top of a cell centre.
            for (j, &m) in dist.masses.iter().enumerate() {
                p_bin[(dist.first_bin + j) % BINS] += b * m;
            }
            h_given_theta += b * dist.entropy_nats;
        }
        debug_assert_eq!(belief.grid().len(), self.n_north * self.n_east);
        (entropy_nats(&p_bin) - h_given_theta).max(0.0)
    }

    /// The most informative measurement point.
    pub fn choose(&self, belief: &Belief) -> Ne {
        let support: Vec<(usize, f64)> =
            belief.mass().iter().copied().enumerate().filter(|&(_, b)| b >= PLANNING_MASS_FLOOR).collect();
        let grid = belief.grid();
        grid.centre(argmax((0..grid.len()).map(|i| self.information_nats(belief, i, &support))))
    }
}
