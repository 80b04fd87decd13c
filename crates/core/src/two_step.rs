//! Two-step lookahead: the first action that maximises the information of the next observation plus
//! the expected best information of the one after it,
//!
//!   value(a1) = I(z1; θ | b, pose1) + Σ_{z1} P(z1 | b, pose1) · max_{a2} I(z2; θ | b_{z1}, pose2),
//!
//! with pose1 = a1(pose), pose2 = a2(pose1), b_{z1} the Bayes posterior after z1, and the outcomes
//! enumerated by `SensorModel::outcomes` with P(z1) = Σ_i b_i P(z1 | θ_i). The expectation over outcomes is exact;
//! the only things left out are outcomes and cells whose mass is too small to move a value by more
//! than ~1e-11 nats (`NEGLECTED_OUTCOME_MASS`, `NEGLECTED_CELL_MASS`).
//!
//! Cost: |A|² · |Z| information evaluations over the cells, i.e. 24 · 24 · 2 cone-mass sweeps for the
//! paper's FOV bit, which is linear in the cells. Two things keep it small: the sums run over the
//! bounding box of the cells that still hold mass (late in a hunt a few hundred cells), and above
//! `max_work` cell-outcomes in that box (cells × outcomes of one observation) the planner falls back
//! to greedy (the first step alone).

use crate::action::ActionSet;
use crate::belief::Belief;
use crate::geometry::{Ne, Pose};
use crate::grid::Grid;
use crate::planner::{Decision, argmax, greedy};
use crate::sensor::SensorModel;

/// Outcomes are dropped, least likely first, while together they hold at most this probability.
/// A dropped outcome's term is P(z1) · max I(z2; θ) ≤ P(z1) · ln |Z| (mutual information is bounded by
/// the outcome entropy), so a value moves by at most 1e-12 · ln 36 < 4e-12 nats: far below any real
/// difference between actions, and it skips the many bearing bins that cannot occur.
pub const NEGLECTED_OUTCOME_MASS: f64 = 1e-12;

/// The cells outside the planning box hold at most this mass together (each cell outside holds less
/// than this divided by the number of cells). Leaving them out changes each information by O(1e-12)
/// nats; the box is what makes a concentrated belief on a big grid cheap.
pub const NEGLECTED_CELL_MASS: f64 = 1e-12;

/// Above this many cell-outcomes (planning-box cells × outcomes per observation), `choose` falls back
/// to greedy. Sized from the bench: two-step on the paper's FOV bit (2 outcomes) and 24 actions costs
/// about 2.5 µs per cell on one core of the (shared, busy) build machine, 4 ms for the paper's 1600
/// cells, so this allows 4096 cells, near 10 ms. Counting outcomes keeps sensors with many of them
/// (the soft difference's ~50 bins, the bearing's 36) from taking seconds per decision.
pub const DEFAULT_MAX_WORK: usize = 8192;

/// The two-step planner with its scratch buffers, reused between decisions so that evaluating an
/// action allocates nothing. Deterministic: the same inputs give bit-identical values.
#[derive(Debug, Clone)]
pub struct TwoStep {
    max_work: usize,
    /// Normalised masses of the planning box, when it is smaller than the grid.
    box_mass: Vec<f64>,
    scratch: Scratch,
}

#[derive(Debug, Clone, Default)]
struct Scratch {
    likelihood: Vec<f64>,
    /// One normalised posterior per outcome, `cells` values each.
    posteriors: Vec<f64>,
    outcome_p: Vec<f64>,
    order: Vec<usize>,
    /// Indices of the second actions worth evaluating (one per velocity when heading is irrelevant).
    second: Vec<usize>,
    values: Vec<f64>,
}

impl Default for TwoStep {
    fn default() -> Self {
        Self::new(DEFAULT_MAX_WORK)
    }
}

impl TwoStep {
    /// A planner that falls back to greedy when planning-box cells × outcomes exceeds `max_work`.
    pub fn new(max_work: usize) -> Self {
        Self { max_work, box_mass: Vec::new(), scratch: Scratch::default() }
    }

    pub fn max_work(&self) -> usize {
        self.max_work
    }

    /// Number of cells the two-step sums run over for `belief`: the bounding box of the cells that
    /// hold more than their share of `NEGLECTED_CELL_MASS`. See `max_work`.
    pub fn planning_cells(belief: &Belief) -> usize {
        bounding_box(belief).map_or(belief.grid().len(), |b| b.rows * b.cols)
    }

    /// Index into `actions` of the best first action (the first on ties); the greedy choice when the
    /// planning box's cells × the sensor's outcomes exceed `max_work`. The approach bonus is added to
    /// the first step's value.
    pub fn choose(&mut self, d: &Decision) -> usize {
        let Decision { belief, pose, sensor, actions, dt_s, .. } = *d;
        let cell_box = bounding_box(belief);
        let cells = cell_box.map_or(belief.grid().len(), |b| b.rows * b.cols);
        if cells.saturating_mul(sensor.outcomes().len()) > self.max_work {
            return greedy(d);
        }
        self.values_in(belief, cell_box, pose, sensor, actions, dt_s);
        d.add_approach_bonus(&mut self.scratch.values);
        argmax(self.scratch.values.iter().copied())
    }

    /// The two-step value of every action in `actions`, in nats (never falls back to greedy).
    pub fn values(
        &mut self,
        belief: &Belief,
        pose: &Pose,
        sensor: &SensorModel,
        actions: &ActionSet,
        dt_s: f64,
    ) -> &[f64] {
        self.values_in(belief, bounding_box(belief), pose, sensor, actions, dt_s)
    }

    fn values_in(
        &mut self,
        belief: &Belief,
        cell_box: Option<CellBox>,
        pose: &Pose,
        sensor: &SensorModel,
        actions: &ActionSet,
        dt_s: f64,
    ) -> &[f64] {
        let full = belief.grid();
        match cell_box.and_then(|b| b.grid(full).map(|g| (b, g))) {
            Some((b, grid)) => {
                self.box_mass.clear();
                let ne = full.n_east();
                for row in b.row0..b.row0 + b.rows {
                    let start = row * ne + b.col0;
                    self.box_mass.extend_from_slice(&belief.mass()[start..start + b.cols]);
                }
                let scale = 1.0 / self.box_mass.iter().sum::<f64>();
                self.box_mass.iter_mut().for_each(|m| *m *= scale);
                self.scratch.values(&grid, &self.box_mass, pose, sensor, actions, dt_s)
            }
            None => self.scratch.values(full, belief.mass(), pose, sensor, actions, dt_s),
        }
    }
}

impl Scratch {
    fn values(
        &mut self,
        grid: &Grid,
        mass: &[f64],
        pose: &Pose,
        sensor: &SensorModel,
        actions: &ActionSet,
        dt_s: f64,
    ) -> &[f64] {
        let n = grid.len();
        let outcomes = sensor.outcomes();
        self.likelihood.resize(n, 0.0);
        self.posteriors.resize(outcomes.len() * n, 0.0);
        self.outcome_p.resize(outcomes.len(), 0.0);
        let acts = actions.actions();
        // A sensor that ignores heading sees the same thing after actions that differ only in yaw rate,
        // so only the first action of each velocity needs evaluating, in both steps.
        let heading_matters = sensor.heading_matters();
        let first_of_velocity =
            |i: usize| acts[..i].iter().position(|a| a.velocity_mps == acts[i].velocity_mps);
        self.second.clear();
        self.second.extend((0..acts.len()).filter(|&i| heading_matters || first_of_velocity(i).is_none()));
        self.values.clear();
        for (i, a1) in acts.iter().enumerate() {
            if let Some(j) = first_of_velocity(i).filter(|_| !heading_matters) {
                let v = self.values[j];
                self.values.push(v);
                continue;
            }
            let pose1 = a1.apply(pose, dt_s);
            let mut value = information(sensor, &pose1, grid, mass);
            for (z, obs) in outcomes.iter().enumerate() {
                sensor.outcome_likelihood(&pose1, z, obs, grid, &mut self.likelihood);
                let post = &mut self.posteriors[z * n..(z + 1) * n];
                let mut p = 0.0;
                for ((q, &b), &l) in post.iter_mut().zip(mass).zip(&self.likelihood) {
                    *q = b * l;
                    p += *q;
                }
                self.outcome_p[z] = p;
            }
            // Least likely outcomes first, ties by index, so the dropped set is deterministic.
            self.order.clear();
            self.order.extend(0..outcomes.len());
            let p_z = &self.outcome_p;
            self.order.sort_unstable_by(|&a, &b| p_z[a].total_cmp(&p_z[b]).then(a.cmp(&b)));
            let mut dropped = 0.0;
            for &z in &self.order {
                let p = self.outcome_p[z];
                if dropped + p <= NEGLECTED_OUTCOME_MASS {
                    dropped += p;
                    continue;
                }
                let post = &mut self.posteriors[z * n..(z + 1) * n];
                let scale = 1.0 / p;
                post.iter_mut().for_each(|q| *q *= scale);
                let post = &self.posteriors[z * n..(z + 1) * n];
                let best = self
                    .second
                    .iter()
                    .map(|&k| information(sensor, &acts[k].apply(&pose1, dt_s), grid, post))
                    .fold(f64::NEG_INFINITY, f64::max);
                value += p * best;
            }
            self.values.push(value);
        }
        &self.values
    }
}

/// I(z; θ) of one observation at `pose` under the normalised masses `mass` over `grid`, through each
/// sensor's own fast path (for the FOV bit, two cone-mass sums). A new sensor variant adds its arm.
fn information(sensor: &SensorModel, pose: &Pose, grid: &Grid, mass: &[f64]) -> f64 {
    match sensor {
        SensorModel::Fov(s) => s.information_nats(pose, grid, mass),
        SensorModel::Bearing(s) => s.information_nats(pose.pos, grid, mass),
        SensorModel::FovCalibrated(s) => s.information_nats(pose, grid, mass),
        SensorModel::Soft(s) => s.information_nats(pose, grid, mass),
    }
}

/// A rectangle of cells, `rows × cols` from (`row0`, `col0`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct CellBox {
    row0: usize,
    col0: usize,
    rows: usize,
    cols: usize,
}

impl CellBox {
    /// The box as a grid of its own, with the same cell centres as the full grid's.
    fn grid(&self, full: &Grid) -> Option<Grid> {
        let c = full.cell_m();
        let origin = full.origin() + Ne::new(self.row0 as f64 * c, self.col0 as f64 * c);
        Grid::new(origin, self.rows as f64 * c, self.cols as f64 * c, c).ok()
    }
}

/// The bounding box of the cells above `NEGLECTED_CELL_MASS / cells`, or `None` when it is the whole
/// grid (nothing to gain from a copy) or empty.
fn bounding_box(belief: &Belief) -> Option<CellBox> {
    let grid = belief.grid();
    let (nn, ne) = (grid.n_north(), grid.n_east());
    let threshold = NEGLECTED_CELL_MASS / grid.len() as f64;
    let (mut r0, mut r1, mut c0, mut c1) = (usize::MAX, 0, usize::MAX, 0);
    for (row, cells) in belief.mass().chunks_exact(ne).enumerate() {
        let first = cells.iter().position(|&m| m > threshold);
        let last = cells.iter().rposition(|&m| m > threshold);
        if let (Some(f), Some(l)) = (first, last) {
            r0 = r0.min(row);
            r1 = row;
            c0 = c0.min(f);
            c1 = c1.max(l);
        }
    }
    if r0 == usize::MAX || (r0 == 0 && c0 == 0 && r1 == nn - 1 && c1 == ne - 1) {
        return None;
    }
    Some(CellBox { row0: r0, col0: c0, rows: r1 - r0 + 1, cols: c1 - c0 + 1 })
}
