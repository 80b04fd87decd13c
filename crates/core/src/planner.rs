//! Planners choose the next action from the belief. Greedy maximises the mutual information of the
//! next observation (the paper's controller); random picks uniformly. Rotate-for-bearing chooses a
//! measurement point instead of an action (`RfbPlanner`).

use rand::Rng;

use crate::action::ActionSet;
use crate::belief::{Belief, entropy_nats};
use crate::geofence::Geofence;
use crate::geometry::{Ne, Pose};
use crate::grid::Grid;
use crate::link::Link;
use crate::sensor::SensorModel;
use crate::sensor::bearing::{BINS, BearingSensor, OutcomeDistribution};
use crate::sensor::pattern::support_floor;

/// Which planner to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Planner {
    Greedy,
    /// Exact two-step expected information gain (see `two_step`).
    TwoStep,
    Random,
}

impl std::str::FromStr for Planner {
    type Err = crate::error::ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [Planner::Greedy, Planner::TwoStep, Planner::Random]
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| crate::error::ConfigError::new("planner", "greedy, two-step or random", s))
    }
}

impl Planner {
    pub fn name(&self) -> &'static str {
        match self {
            Planner::Greedy => "greedy",
            Planner::TwoStep => "two-step",
            Planner::Random => "random",
        }
    }

    /// Index into `d.actions` of the action to take from `d.pose`.
    pub fn choose(&self, d: &Decision, rng: &mut impl Rng) -> usize {
        match self {
            Planner::Random => rng.random_range(0..d.actions.count()),
            // A one-off decision; `Hunt` keeps a `TwoStep` so its buffers are reused across ticks.
            Planner::TwoStep => crate::two_step::TwoStep::default().choose(d),
            Planner::Greedy => greedy(d),
        }
    }
}

/// What one planning decision looks at: the belief, the vehicle's pose, the sensor, the candidate
/// actions (whose result is observed `dt_s` later) and the weight of closing on the transmitter.
#[derive(Debug, Clone, Copy)]
pub struct Decision<'a> {
    pub belief: &'a Belief,
    pub pose: &'a Pose,
    pub sensor: &'a SensorModel,
    pub actions: &'a ActionSet,
    pub dt_s: f64,
    pub approach: Approach,
    /// The link model, if the transmitter is not always heard: each action's information is then
    /// that of hearing it at all, plus the reading's weighted by the chance of one (`with_link`).
    pub link: Option<&'a Link>,
}

impl<'a> Decision<'a> {
    /// A decision on information alone (the paper's planner).
    pub fn new(
        belief: &'a Belief,
        pose: &'a Pose,
        sensor: &'a SensorModel,
        actions: &'a ActionSet,
        dt_s: f64,
    ) -> Self {
        Self { belief, pose, sensor, actions, dt_s, approach: Approach::NONE, link: None }
    }

    pub fn with_link(self, link: Option<&'a Link>) -> Self {
        Self { link, ..self }
    }

    /// With a link model, turns each pose's information of a reading into that of the tick: by the
    /// chain rule, I(heard, z; θ) = I(heard; θ) + P(heard) I(z; θ | heard), the last taken on the
    /// belief as it is (the reading's information where it is heard). Poses at one place share the
    /// hearing term (the link model does not depend on the heading).
    pub fn weigh_by_hearing(&self, poses: &[Pose], gains: &mut [f64]) {
        let Some(link) = self.link else {
            return;
        };
        let (grid, mass) = (self.belief.grid(), self.belief.mass());
        let neglect = support_floor(mass.len());
        let mut by_place: Vec<(Ne, (f64, f64))> = Vec::new();
        for (pose, g) in poses.iter().zip(gains.iter_mut()) {
            let (p_heard, i_heard) = match by_place.iter().find(|(at, _)| *at == pose.pos) {
                Some(&(_, v)) => v,
                None => {
                    let v = link.heard_information(pose.pos, grid, mass, neglect);
                    by_place.push((pose.pos, v));
                    v
                }
            };
            *g = i_heard + p_heard * *g;
        }
    }

    pub fn with_approach(self, approach: Approach) -> Self {
        Self { approach, ..self }
    }

    /// Adds the approach bonus of each action to `values` (one per action; see `Approach`).
    pub fn add_approach_bonus(&self, values: &mut [f64]) {
        let Decision { belief, pose, actions, dt_s, approach, .. } = *self;
        if approach.weight_nats == 0.0 {
            return;
        }
        let step_m = actions.actions().iter().map(|a| a.velocity_mps.norm_m() * dt_s).fold(0.0, f64::max);
        if step_m <= 0.0 {
            return;
        }
        // With a link model, only as much as the transmitter is within hearing: a belief that
        // silences have emptied around the vehicle has its geometric median in that hole, and closing
        // on it would hold the vehicle there, where it hears nothing (a 20 m range: 31 of 100 hunts
        // capped at 2000 s with the full bonus, none without it). The hearing term leads instead.
        let in_range = self.link.map_or(1.0, |l| {
            let neglect = support_floor(belief.mass().len());
            l.heard_information(pose.pos, belief.grid(), belief.mass(), neglect).0 / l.duty()
        });
        let weight_nats = approach.weight_nats * in_range;
        let now_m = expected_distance_m(belief, pose.pos);
        // Actions that differ only in yaw rate end at the same place.
        let mut cache: Vec<(Ne, f64)> = Vec::new();
        for (v, a) in values.iter_mut().zip(actions.actions()) {
            let closing_m = match cache.iter().find(|(vel, _)| *vel == a.velocity_mps) {
                Some(&(_, c)) => c,
                None => {
                    let c = now_m - expected_distance_m(belief, a.apply(pose, dt_s).pos);
                    cache.push((a.velocity_mps, c));
                    c
                }
            };
            *v += weight_nats * closing_m / step_m;
        }
    }
}

/// The greedy choice: the action whose next observation is most informative, plus the approach bonus.
pub(crate) fn greedy(d: &Decision) -> usize {
    let Decision { belief, pose, sensor, actions, dt_s, .. } = *d;
    let next: Vec<Pose> = actions.actions().iter().map(|a| a.apply(pose, dt_s)).collect();
    let mut gains = sensor.information_at_poses(&next, belief);
    d.weigh_by_hearing(&next, &mut gains);
    if gains.iter().all(|&g| g < NO_INFORMATION_NATS) {
        return toward_most_probable_cell(belief, pose, actions);
    }
    d.add_approach_bonus(&mut gains);
    argmax(gains.iter().copied())
}

/// A bonus for closing on the transmitter, added to each action's information.
///
/// Why: a hunt ends when one 5 m cell holds half the belief, and with two directional antennas that
/// precision comes only from close range. Measured on the soft sensor (greedy, 200 trials), the time
/// to localize is 4.75 s + 1.09 × (start distance) / (5 m/s), and the closest approach comes on the
/// last tick: the hunt is mostly the flight to the transmitter. Information alone is myopic about
/// that (every heading of a bearing-like sensor is about equally informative from afar), so the
/// planner flies detours. The bonus is `weight_nats` times the expected distance the action closes,
/// E_b|p − θ| − E_b|p' − θ|, as a fraction of the step length: at most `weight_nats` for flying
/// straight at a concentrated belief, about zero while the belief is spread around the vehicle, and
/// it never outweighs a real information difference of more than `weight_nats`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Approach {
    pub weight_nats: f64,
}

impl Approach {
    /// No bonus: the paper's information-only planner.
    pub const NONE: Approach = Approach { weight_nats: 0.0 };

    pub fn new(weight_nats: f64) -> Self {
        Self { weight_nats }
    }
}

/// E_b |pos − θ| over the cell centres, m.
pub fn expected_distance_m(belief: &Belief, pos: Ne) -> f64 {
    let grid = belief.grid();
    let ne = grid.n_east();
    let mut total = 0.0;
    for (row, &north_m) in grid.centres_north_m().iter().enumerate() {
        let dn = north_m - pos.north_m;
        let masses = &belief.mass()[row * ne..(row + 1) * ne];
        for (&east_m, &m) in grid.centres_east_m().iter().zip(masses) {
            let de = east_m - pos.east_m;
            total += m * (de * de + dn * dn).sqrt();
        }
    }
    total
}

/// Below this, no action's next observation tells the planner anything (every candidate sees the
/// whole belief in one region). Greedy would then pick the first action forever and fly away;
/// instead it heads for the most probable cell. This happens when the planner's cell-centre view is
/// coarser than the filter's (`HuntConfig::subcells`), and never changes a decision otherwise.
pub const NO_INFORMATION_NATS: f64 = 1e-9;

/// The action whose velocity points most nearly at the most probable cell (no yaw if there is one).
fn toward_most_probable_cell(belief: &Belief, pose: &Pose, actions: &ActionSet) -> usize {
    let goal = belief.grid().centre(belief.argmax()) - pose.pos;
    argmax(actions.actions().iter().map(|a| {
        let speed = a.velocity_mps.norm_m().max(1e-9);
        // Cosine to the goal, and a small preference for not turning.
        a.velocity_mps.dot(goal) / speed - 1e-6 * a.yaw_rate_deg_s.abs()
    }))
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
    /// Outcome slots per offset (the same for every offset of one sensor).
    width: usize,
    /// Per offset (dr, dc), row-major over dr ∈ −(n_north−1)..n_north, dc likewise: the first outcome
    /// bin, the entropy, and `width` masses in `masses`.
    first_bin: Vec<usize>,
    entropy_nats: Vec<f64>,
    masses: Vec<f64>,
}

/// The belief mass the RFB planner may leave out: the least likely cells holding this much together.
/// Dropping them changes the information by about 1e-9 nats and shrinks the candidates × cells loop
/// to the cells that matter once a bearing or two are in.
const RFB_NEGLECTED_MASS: f64 = 1e-10;

impl RfbPlanner {
    pub fn new(grid: &Grid, sensor: &BearingSensor) -> Self {
        let (n_north, n_east) = (grid.n_north(), grid.n_east());
        let mut first_bin = Vec::new();
        let mut entropy_nats = Vec::new();
        let mut masses = Vec::new();
        let mut width = 0;
        for dr in -(n_north as isize - 1)..n_north as isize {
            for dc in -(n_east as isize - 1)..n_east as isize {
                // Offset (0, 0), the candidate's own cell, gets bearing 0, as the filter's likelihood
                // does for a reading taken exactly on a cell centre.
                let bearing = Ne::default().bearing_deg_to(Ne::new(dr as f64, dc as f64));
                let d: OutcomeDistribution = sensor.outcome_distribution(bearing);
                width = d.masses.len();
                first_bin.push(d.first_bin);
                entropy_nats.push(d.entropy_nats);
                masses.extend(d.masses);
            }
        }
        Self { n_north, n_east, width, first_bin, entropy_nats, masses }
    }

    /// Mutual information of one bearing taken at the centre of cell `candidate`, in nats, over the
    /// `support` cells given as (row, column, mass).
    pub fn information_nats(&self, candidate: usize, support: &[(isize, isize, f64)]) -> f64 {
        let (cr, cc) = ((candidate / self.n_east) as isize, (candidate % self.n_east) as isize);
        let stride = 2 * self.n_east as isize - 1;
        let base = (self.n_north as isize - 1 - cr) * stride + (self.n_east as isize - 1 - cc);
        let mut ext = [0.0f64; 2 * BINS + 1];
        let mut h_given_theta = 0.0;
        for &(r, c, b) in support {
            let k = (base + r * stride + c) as usize;
            let first = self.first_bin[k];
            let masses = &self.masses[k * self.width..(k + 1) * self.width];
            for (o, &m) in ext[first..first + self.width].iter_mut().zip(masses) {
                *o += b * m;
            }
            h_given_theta += b * self.entropy_nats[k];
        }
        let mut p_bin = [0.0f64; BINS];
        for (k, &v) in ext.iter().enumerate() {
            p_bin[k % BINS] += v;
        }
        (entropy_nats(&p_bin) - h_given_theta).max(0.0)
    }

    /// The cells the planner sums over: all but the least likely `RFB_NEGLECTED_MASS`.
    pub fn support(&self, belief: &Belief) -> Vec<(isize, isize, f64)> {
        let mut cells: Vec<(usize, f64)> = belief.mass().iter().copied().enumerate().collect();
        cells.sort_unstable_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        let mut kept = Vec::new();
        let mut acc = 0.0;
        for (i, b) in cells {
            if acc >= 1.0 - RFB_NEGLECTED_MASS {
                break;
            }
            acc += b;
            kept.push(((i / self.n_east) as isize, (i % self.n_east) as isize, b));
        }
        kept
    }

    /// The measurement point to fly to from `pose`: the cell centre inside `fence` (anywhere without
    /// one) where one bearing is most informative, plus the approach bonus: `approach` times the
    /// expected distance the move closes as a fraction of its length (at least one cell), the same
    /// trade as the per-tick planners make (`Approach`).
    pub fn choose(&self, belief: &Belief, pose: &Pose, fence: Option<&Geofence>, approach: Approach) -> Ne {
        debug_assert_eq!(belief.grid().len(), self.n_north * self.n_east);
        let support = self.support(belief);
        let grid = belief.grid();
        let w = approach.weight_nats;
        let expected_m = |p: Ne| -> f64 {
            support
                .iter()
                .map(|&(r, c, b)| b * grid.centre(r as usize * self.n_east + c as usize).distance_m(p))
                .sum()
        };
        let now_m = if w > 0.0 { expected_m(pose.pos) } else { 0.0 };
        let values = (0..grid.len()).map(|i| {
            let at = grid.centre(i);
            if fence.is_some_and(|f| !f.contains(at)) {
                return f64::NEG_INFINITY;
            }
            let info = self.information_nats(i, &support);
            if w == 0.0 {
                return info;
            }
            let move_m = pose.pos.distance_m(at).max(grid.cell_m());
            info + w * (now_m - expected_m(at)) / move_m
        });
        grid.centre(argmax(values))
    }
}
