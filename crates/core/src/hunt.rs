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
use crate::hypotheses::{self, NoiseHypothesis, PreviousReading};
use crate::link::Link;
use crate::motion::Diffusion;
use crate::peel::{self, Peeled, Reading, SecondCheck};
use crate::planner::{Approach, Decision, Planner, RfbPlanner};
use crate::sensor::pattern::support_floor;
use crate::sensor::{Observation, SensorModel};
use crate::square::{self, Square};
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

/// A location claimed while the outside ring still holds this much of the belief is contested, and
/// must hold for `confirm_observations` more observations before it stands.
pub const CONTESTED_OUTSIDE_MASS: f64 = 0.01;

/// The outside ring's mass within this many cells of a claimed location is its neighbourhood, not a
/// rival to it (`outside_veto_mass`): a transmitter at the area's edge leaves the ring beside it a
/// share that no reading takes away (vetoed by the ring's whole mass, one hunt of 1000 never ended).
pub const VETO_RADIUS_CELLS: f64 = 3.0;

/// The soft sensor plans on the fine belief once the coarse one's support (the cells the planner
/// counts) fits in a box of at most this many cells (`FineBelief::closed_in_view`): 225 cells of
/// 4 × 4 sub-cells are 3600 cells, fewer than the coarse view sums over early in a hunt, so planning
/// never costs more than it did at the start.
pub const FINE_PLANNING_CELLS: usize = 225;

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
    /// Scratch buffers for likelihoods (the sensor's alone, and with the link model's factor) and for
    /// the soft sensor's per-cell means, reused so the hot loop does not allocate.
    likelihood: Vec<f64>,
    sensor_likelihood: Vec<f64>,
    /// The soft sensor's likelihoods of one reading, per ladder and offset (`Ladder`).
    soft_likelihoods: Vec<Vec<f64>>,
    ladders: Vec<Ladder>,
    /// Each hypothesis's index into `soft_likelihoods` (`build_ladders`).
    ladder_slots: Vec<usize>,
    means: Vec<f64>,
    /// The soft reading before this one and its per-cell means, for AR(1) hypotheses; and the
    /// variance the pose's uncertainty adds per cell (`assumed_pose_sd_m`).
    previous: Option<(f64, f64)>,
    previous_means: Vec<f64>,
    pose_var: Vec<f64>,
    /// The robust likelihood's outlier share ε and the width W it spreads over, dB.
    outliers: (f64, f64),
    /// The claim the belief last supported (verdict and cell) and for how many observations since
    /// it first did (`confirm_observations`).
    streak: Option<((Verdict, usize), u32)>,
    /// The square the streak's claim rests on, when the hunt claims squares (`claims_squares`); the
    /// first transmitter's once the hunt has gone on to a second.
    square: Option<Square>,
    /// The time the belief has been predicted to (`motion_sd_mps`), and the prediction's scratch.
    predicted_to_s: Option<f64>,
    motion_scratch: Vec<f64>,
    /// The link model (`assumed_range_m`) under each range scale and duty the filter weighs (none without
    /// one), and each one's per-cell factor of this tick on the filter's grid.
    links: Vec<(LinkKey, Link)>,
    heard: Vec<Vec<f64>>,
    /// The prior the hunt started from, for the hunt for a second transmitter.
    prior: Belief,
    /// Two transmitters (`second_source_threshold`): the soft readings kept for the check until it
    /// runs, and its result.
    readings: Vec<Reading>,
    second_check: Option<SecondCheck>,
    /// Once the check has found a second: the located one explained away (`peel`) and its cell, the
    /// second's powers the hypotheses weigh (`None` first: no second), and each one's per-cell means
    /// this tick.
    peeled: Option<(Peeled, usize)>,
    peel_powers: Vec<Option<f64>>,
    peel_means: Vec<Vec<f64>>,
    /// Where the second was located, if it was; and the verdict the hunt ended with once it has
    /// looked for one (the first transmitter's).
    second_at: Option<Ne>,
    ended: Option<Verdict>,
    /// The belief when the first was located, and the time it was: the one the first's location
    /// rests on, and the start of the time the hunt may spend on the second.
    first_belief: Option<Belief>,
    peeled_from_s: f64,
    /// The second's prior (the none hypotheses' belief, which no reading moves) on the hunt's cells,
    /// and the planner's buffers while hunting it.
    peel_prior: Option<Belief>,
    peel_plan: peel::PlanScratch,
}

/// Beliefs on a grid `n` times finer than the hunt's, one per model hypothesis (`hypotheses`),
/// weighted by their posterior probabilities; the reported belief is their weighted sum, aggregated.
#[derive(Debug, Clone)]
struct FineBelief {
    n: usize,
    hypotheses: Vec<Hypothesis>,
    /// The hypotheses' mixture on the fine grid, for the cone model's planner (`next_action`).
    mixture: Option<Belief>,
}

/// "The sensor's noise is `noise`": the belief over the transmitter given that, the bit sensors' model
/// under it (the soft sensor's likelihood is computed in `hypotheses`), and the log of its posterior
/// weight (up to a constant).
#[derive(Debug, Clone)]
struct Hypothesis {
    noise: NoiseHypothesis,
    /// The bit sensors' model under this hypothesis; `None`: the hunt's own sensor.
    model: Option<SensorModel>,
    belief: Belief,
    log_weight: f64,
}

impl FineBelief {
    /// The filter layer a hunt needs, built once from its prior, or `None` when the reported cells
    /// are the filter (one sample per cell, the configured model exactly).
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
    /// Model hypotheses (`hypotheses`): what calibration cannot pin down — a residual channel offset,
    /// σ, the noise's correlation, the cone model's mistake rate — is marginalised: one belief per
    /// hypothesis, weighted by how well each explains the observations. A dongle whose gain has
    /// drifted, or a noisier sky than the bench's, then makes the hunt slower instead of confidently
    /// wrong.
    fn new(prior: &Belief, sensor: &SensorModel, config: &HuntConfig) -> Result<Option<Self>, ConfigError> {
        let set = hypotheses::hypotheses(config, sensor);
        let subcells = config.subcells;
        let robust = config.outlier_fraction > 0.0 || config.assumed_pose_sd_m > 0.0;
        if subcells <= 1 && set.len() <= 1 && !robust {
            return Ok(None);
        }
        let n = subcells.max(1);
        let belief = if n == 1 { prior.clone() } else { finer(prior, n)? };
        let hypotheses = set
            .into_iter()
            .map(|noise| Hypothesis {
                noise,
                model: hypotheses::sensor_for(sensor, &noise, config.outlier_fraction),
                belief: belief.clone(),
                log_weight: noise.log_prior,
            })
            .collect();
        Ok(Some(Self { n, hypotheses, mixture: None }))
    }

    /// The hypotheses' mixture on the fine grid, within the smallest box of coarse cells that holds
    /// `coarse`'s support (cells the planner counts), once that box has at most `FINE_PLANNING_CELLS`
    /// cells: what the soft sensor plans on after the belief has closed in. `None` before, or without
    /// sub-cells. The mass outside the box (cells under `support_floor`) is left out.
    fn closed_in_view(&self, coarse: &Belief) -> Option<Belief> {
        let n = self.n;
        if n <= 1 {
            return None;
        }
        let grid = coarse.grid();
        let ne = grid.n_east();
        let floor = support_floor(coarse.mass().len());
        let (mut rows, mut cols) = ((usize::MAX, 0), (usize::MAX, 0));
        for (i, _) in coarse.mass().iter().enumerate().filter(|&(_, &m)| m >= floor) {
            rows = (rows.0.min(i / ne), rows.1.max(i / ne));
            cols = (cols.0.min(i % ne), cols.1.max(i % ne));
        }
        if rows.0 > rows.1 {
            return None;
        }
        let (n_rows, n_cols) = (rows.1 - rows.0 + 1, cols.1 - cols.0 + 1);
        if n_rows * n_cols > FINE_PLANNING_CELLS {
            return None;
        }
        let cell_m = grid.cell_m();
        let corner = grid.origin() + Ne::new(rows.0 as f64 * cell_m, cols.0 as f64 * cell_m);
        let window =
            Grid::new(corner, n_rows as f64 * cell_m, n_cols as f64 * cell_m, cell_m / n as f64).ok()?;
        let (fine_east, width) = (ne * n, n_cols * n);
        let mut weights = vec![0.0; window.len()];
        for (h, w) in self.hypotheses.iter().zip(self.weights()) {
            for (row, out) in weights.chunks_exact_mut(width).enumerate() {
                let start = (rows.0 * n + row) * fine_east + cols.0 * n;
                for (o, &m) in out.iter_mut().zip(&h.belief.mass()[start..start + width]) {
                    *o += w * m;
                }
            }
        }
        Belief::from_weights(window, weights).ok()
    }

    /// Posterior weights of the hypotheses, summing to 1.
    fn weights(&self) -> Vec<f64> {
        let top = self.hypotheses.iter().map(|h| h.log_weight).fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = self.hypotheses.iter().map(|h| (h.log_weight - top).exp()).collect();
        let total: f64 = w.iter().sum();
        w.into_iter().map(|x| x / total).collect()
    }

    /// The posterior weight (of `weights`, from `weights()`) of the hypotheses `keep` picks.
    fn weight_of(&self, weights: &[f64], keep: impl Fn(&NoiseHypothesis) -> bool) -> f64 {
        self.hypotheses.iter().zip(weights).filter(|(h, _)| keep(&h.noise)).map(|(_, w)| w).sum()
    }

    /// Posterior mean and standard deviation of `f` over the hypotheses.
    fn moments(&self, f: impl Fn(&NoiseHypothesis) -> f64) -> (f64, f64) {
        let w = self.weights();
        let mean: f64 = self.hypotheses.iter().zip(&w).map(|(h, w)| w * f(&h.noise)).sum();
        let var: f64 = self.hypotheses.iter().zip(&w).map(|(h, w)| w * (f(&h.noise) - mean).powi(2)).sum();
        (mean, var.sqrt())
    }
}

/// What the filter has learnt of its sensor's noise: posterior means (and for the offset its
/// deviation) over the model hypotheses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseEstimate {
    pub offset_db: f64,
    pub offset_sd_db: f64,
    pub sd_db: f64,
    pub rho: f64,
    pub mistake_rate: f64,
    /// With a link model: the range at which the transmitter is heard half the time, posterior mean
    /// over the range hypotheses, m.
    #[serde(default)]
    pub range_m: Option<f64>,
    /// With a link model: the share of ticks the transmitter is on the air, posterior mean over the
    /// duty hypotheses (the assumed duty without them).
    #[serde(default)]
    pub duty: Option<f64>,
    /// How many hypotheses are weighed.
    pub hypotheses: usize,
}

/// One of the link model's hypotheses: a range scale (`assumed_range_scales`) and a duty
/// (`HuntConfig::duties`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct LinkKey {
    range_scale: f64,
    duty: f64,
}

impl LinkKey {
    fn of(h: &NoiseHypothesis) -> Self {
        Self { range_scale: h.range_scale, duty: h.duty }
    }
}

/// The link model under each of its range scales and duties; none without a link model.
fn hypothesis_links(config: &HuntConfig) -> Result<Vec<(LinkKey, Link)>, ConfigError> {
    let scales =
        if config.assumed_range_scales.is_empty() { vec![1.0] } else { config.assumed_range_scales.clone() };
    let mut links = Vec::new();
    for range_scale in scales {
        for duty in config.duties() {
            if let Some(link) = config.link_at(range_scale, duty)? {
                links.push((LinkKey { range_scale, duty }, link));
            }
        }
    }
    Ok(links)
}

/// Which of `links` a hypothesis hears by: its range scale's and duty's (the hypotheses are built
/// from the same lists, so one always matches).
fn link_of(links: &[(LinkKey, Link)], h: &NoiseHypothesis) -> usize {
    links.iter().position(|(key, _)| *key == LinkKey::of(h)).unwrap_or(0)
}

/// The soft hypotheses that differ only in their channel offset: their common part (`key`, offset 0)
/// and offsets (ascending, equally spaced), whose likelihoods `hypotheses::soft_likelihoods` fills
/// together into `Hunt::soft_likelihoods` from index `first`.
#[derive(Debug, Clone)]
struct Ladder {
    key: NoiseHypothesis,
    offsets_db: Vec<f64>,
    first: usize,
}

/// Groups `hypotheses` into ladders (into `ladders`, reused) and gives each hypothesis the index of its
/// likelihood (into `slots`); returns how many likelihoods the ladders fill. Hypotheses that differ
/// only in the link model's range and duty share one. A ladder whose offsets are not equally spaced
/// is split into ladders of one offset each (the product's offsets are whole steps, and a peel's is
/// one, so this is a guard, not a path the product takes).
fn build_ladders(hypotheses: &[Hypothesis], ladders: &mut Vec<Ladder>, slots: &mut Vec<usize>) -> usize {
    ladders.clear();
    for h in hypotheses {
        let part = h.noise.sensor_part();
        let key = NoiseHypothesis { offset_db: 0.0, ..part };
        match ladders.iter_mut().find(|l| l.key == key) {
            Some(l) if l.offsets_db.contains(&part.offset_db) => {}
            Some(l) => l.offsets_db.push(part.offset_db),
            None => ladders.push(Ladder { key, offsets_db: vec![part.offset_db], first: 0 }),
        }
    }
    for l in ladders.iter_mut() {
        l.offsets_db.sort_by(f64::total_cmp);
    }
    if !ladders.iter().all(|l| hypotheses::equally_spaced(&l.offsets_db)) {
        *ladders = std::mem::take(ladders)
            .into_iter()
            .flat_map(|l| match hypotheses::equally_spaced(&l.offsets_db) {
                true => vec![l],
                false => l.offsets_db.iter().map(|&o| Ladder { offsets_db: vec![o], ..l.clone() }).collect(),
            })
            .collect();
    }
    let mut first = 0;
    for l in ladders.iter_mut() {
        l.first = first;
        first += l.offsets_db.len();
    }
    slots.clear();
    slots.extend(hypotheses.iter().map(|h| {
        let part = h.noise.sensor_part();
        let key = NoiseHypothesis { offset_db: 0.0, ..part };
        (ladders.iter())
            .filter(|l| l.key == key)
            .find_map(|l| Some(l.first + l.offsets_db.iter().position(|&o| o == part.offset_db)?))
            .unwrap_or(0)
    }));
    first
}

/// Which of `powers` (a peel's second-transmitter powers) `second_db` is; the hypotheses are built
/// from the same list, so one always matches.
fn peel_index(powers: &[Option<f64>], second_db: Option<f64>) -> usize {
    powers.iter().position(|&p| p == second_db).unwrap_or(0)
}

/// `belief` on cells `n` times wider, when its grid divides into them.
fn coarser(belief: &Belief, n: usize) -> Option<Belief> {
    let g = belief.grid();
    if !g.n_north().is_multiple_of(n) || !g.n_east().is_multiple_of(n) {
        return None;
    }
    let wide = Grid::new(
        g.origin(),
        g.n_north() as f64 * g.cell_m(),
        g.n_east() as f64 * g.cell_m(),
        n as f64 * g.cell_m(),
    )
    .ok()?;
    if wide.n_north() * n != g.n_north() || wide.n_east() * n != g.n_east() {
        return None;
    }
    let mut out = Belief::uniform(wide);
    out.assign_mixture(std::iter::once((belief, 1.0)), n);
    Some(out)
}

/// The belief's mean position over `cell` and its eight neighbours: a location finer than a cell.
fn mean_near(belief: &Belief, cell: usize) -> Ne {
    let grid = belief.grid();
    let centre = grid.centre(cell);
    let reach_m = 1.5 * grid.cell_m();
    let (mut w, mut n, mut e) = (0.0, 0.0, 0.0);
    for (i, &m) in belief.mass().iter().enumerate() {
        let c = grid.centre(i);
        if (c.north_m - centre.north_m).abs() < reach_m && (c.east_m - centre.east_m).abs() < reach_m {
            w += m;
            n += m * c.north_m;
            e += m * c.east_m;
        }
    }
    if w > 0.0 { Ne::new(n / w, e / w) } else { centre }
}

/// Whether `cell` is in the outermost row or column of `grid`.
fn on_border(grid: &Grid, cell: usize) -> bool {
    let (r, c) = (cell / grid.n_east(), cell % grid.n_east());
    r == 0 || c == 0 || r + 1 == grid.n_north() || c + 1 == grid.n_east()
}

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
        let fine = FineBelief::new(&prior, &built.sensor, config)?;
        let prior_kept = prior.clone();
        let n = fine.as_ref().map_or(prior.grid().len(), |f| f.hypotheses[0].belief.grid().len());
        // The soft sensor's per-cell means are kept for the hypotheses and the sub-cells (`observe`):
        // made here, so the first tick does not pay for the allocation.
        let soft_filter = fine.is_some() && matches!(built.sensor, SensorModel::Soft(_));
        let means = if soft_filter { vec![0.0; n] } else { Vec::new() };
        let ar1 = soft_filter && config.rho_hypotheses.iter().any(|&r| r > 0.0);
        let previous_means = if ar1 { vec![0.0; n] } else { Vec::new() };
        let pose_var = if soft_filter && config.assumed_pose_sd_m > 0.0 { vec![0.0; n] } else { Vec::new() };
        let outliers = (config.outlier_fraction, hypotheses::outlier_width_db(&built.sensor));
        Ok(Self {
            config: config.clone(),
            area: built.area,
            in_area,
            belief: prior_kept,
            sensor: built.sensor,
            planner: config.planner,
            approach: Approach::new(config.approach_nats),
            actions: built.actions,
            geofence: config.geofence(),
            rfb,
            two_step: TwoStep::default(),
            fine,
            likelihood: vec![0.0; n],
            sensor_likelihood: Vec::new(),
            soft_likelihoods: Vec::new(),
            ladders: Vec::new(),
            ladder_slots: Vec::new(),
            means,
            previous: None,
            previous_means,
            pose_var,
            outliers,
            streak: None,
            square: None,
            predicted_to_s: None,
            motion_scratch: Vec::new(),
            links: hypothesis_links(config)?,
            heard: Vec::new(),
            prior,
            readings: Vec::new(),
            second_check: None,
            peeled: None,
            peel_powers: Vec::new(),
            peel_means: Vec::new(),
            second_at: None,
            ended: None,
            first_belief: None,
            peeled_from_s: 0.0,
            peel_prior: None,
            peel_plan: peel::PlanScratch::default(),
        })
    }

    /// What the filter has learnt of its sensor's noise, when it weighs more than one hypothesis.
    pub fn noise_estimate(&self) -> Option<NoiseEstimate> {
        let fine = self.fine.as_ref().filter(|f| f.hypotheses.len() > 1)?;
        let (offset_db, offset_sd_db) = fine.moments(|h| h.offset_db);
        Some(NoiseEstimate {
            offset_db,
            offset_sd_db,
            sd_db: fine.moments(|h| h.sd_db).0,
            rho: fine.moments(|h| h.rho).0,
            mistake_rate: fine.moments(|h| h.mistake_rate).0,
            range_m: self.config.assumed_range_m.map(|r| r * fine.moments(|h| h.range_scale).0),
            duty: self.config.assumed_range_m.map(|_| fine.moments(|h| h.duty).0),
            hypotheses: fine.hypotheses.len(),
        })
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
        self.predict(t_s);
        let refused = obs.and_then(|o| self.observe(t_s, pose, o).err());
        let done =
            |verdict| Step { verdict: Some(verdict), command: Command::Hold, refused: refused.clone() };
        // A silence confirms no claim: it says where the transmitter is not, near the vehicle.
        let fresh = obs.is_some_and(|o| *o != Observation::Silent) && refused.is_none();
        if self.peeled.is_some() && self.no_second_weight() >= OUTSIDE_DECISION_MASS {
            // The second was a false alarm after all: the first stands alone.
            self.ended = Some(Verdict::Located);
            return done(Verdict::Located);
        }
        if let Some(v) = self.conclude(fresh) {
            if self.peeled.is_some() {
                // The second's claim ends the hunt; a cell of it (inside the area or in the ring) is
                // where the second is, "beyond reach" none. The first stands located either way.
                if self.streak.is_some_and(|((_, cell), _)| cell != usize::MAX) {
                    let best = self.belief.argmax();
                    self.second_at = Some(mean_near(&self.belief, best));
                }
                self.ended = Some(Verdict::Located);
                return done(Verdict::Located);
            }
            if !(v == Verdict::Located && self.look_for_second(t_s)) {
                return done(v);
            }
        }
        // The hunt stops when its next observation would end after the cap, so that a capped hunt has
        // taken no more than `max_time_s` (and `HuntConfig` refuses a cap under one period).
        let max_time_s = self.config.max_time_s;
        let past_cap = |end_s: f64| end_s.is_nan() || end_s > max_time_s + 1e-9;
        // Out of time, or of the time it may spend, while looking for a second: the first stands
        // located.
        if self.peeled.is_some() {
            let period_s = if self.rfb.is_some() { self.config.rotation_s } else { self.config.dt_s() };
            let looked_s = t_s + period_s - self.peeled_from_s;
            if past_cap(t_s + period_s) || looked_s > self.config.second_source_look_s + 1e-9 {
                self.ended = Some(Verdict::Located);
                return done(Verdict::Located);
            }
        }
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

    /// The prediction step of a moving transmitter (`motion_sd_mps`): the belief moved on from the
    /// time of the last step to `t_s`, whatever this step's observation (time passes without one
    /// too). The first step has nothing to move on from; a time that does not advance moves nothing.
    fn predict(&mut self, t_s: f64) {
        if self.config.motion_sd_mps == 0.0 {
            return;
        }
        let Some(from_s) = self.predicted_to_s.replace(t_s) else {
            return;
        };
        let dt_s = t_s - from_s;
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            self.predicted_to_s = Some(from_s.max(t_s));
            return;
        }
        let sd_m = self.config.motion_sd_mps * dt_s.sqrt();
        let diffusion = |b: &Belief| {
            let g = b.grid();
            Diffusion::new(sd_m, g.cell_m(), g.n_north().min(g.n_east()) - 1)
        };
        match &mut self.fine {
            Some(fine) => {
                let d = diffusion(&fine.hypotheses[0].belief);
                for h in &mut fine.hypotheses {
                    d.apply(&mut h.belief, &mut self.motion_scratch);
                }
                let weights = fine.weights();
                self.belief.assign_mixture(fine.hypotheses.iter().map(|h| &h.belief).zip(weights), fine.n);
            }
            None => diffusion(&self.belief).apply(&mut self.belief, &mut self.motion_scratch),
        }
    }

    /// The verdict the belief supports now, if any (`claim`), once it has held for
    /// `confirm_observations` observations after the one that first made it; `fresh`: this step
    /// folded in an observation (a tick without one confirms nothing).
    fn conclude(&mut self, fresh: bool) -> Option<Verdict> {
        let claim = self.claim().filter(|&(claim, square)| !self.vetoed(claim, square));
        if self.peeled.is_none() {
            self.square = claim.and_then(|(_, square)| square);
        }
        let Some((claim, _)) = claim else {
            self.streak = None;
            return None;
        };
        let held = match self.streak {
            Some((c, k)) if c == claim => k + u32::from(fresh),
            _ => 0,
        };
        // Only a contested claim waits: a location while the outside hypothesis still holds
        // `CONTESTED_OUTSIDE_MASS` or a wider noise `contested_wide_noise_weight`, or an outside
        // verdict. An uncontested location (nine nominal hunts in ten) stands at once, so the rule
        // costs the hunts it is not for little.
        let held = if claim.0 == Verdict::Located
            && self.outside_mass() < CONTESTED_OUTSIDE_MASS
            && (self.config.contested_wide_noise_weight >= 1.0
                || self.wide_noise_weight() < self.config.contested_wide_noise_weight)
        {
            held.max(self.config.confirm_observations)
        } else {
            held
        };
        self.streak = Some((claim, held));
        (held >= self.config.confirm_observations).then_some(claim.0)
    }

    /// Whether `claim` (a location at its cell, or `square`) is vetoed: the outside ring holds more
    /// than `outside_veto_mass` of the belief beyond `VETO_RADIUS_CELLS` of it. One 3σ reading can
    /// send the aircraft away from a transmitter outside and a cell beside it explain what follows
    /// (README, "Honest when the world is not the model"); the ring keeps a few percent until then.
    fn vetoed(&self, claim: (Verdict, usize), square: Option<Square>) -> bool {
        if claim.0 != Verdict::Located || self.config.outside_veto_mass >= 1.0 {
            return false;
        }
        let grid = self.belief.grid();
        let centre = square.map_or_else(|| grid.centre(claim.1), |s| s.centre);
        let radius_m = VETO_RADIUS_CELLS * grid.cell_m();
        self.ring_mass_where(|cell| grid.centre(cell).distance_m(centre) > radius_m)
            > self.config.outside_veto_mass
    }

    /// The posterior weight of the noise hypotheses wider than the narrowest σ (`sd_scale_hypotheses`;
    /// 0 with one σ).
    fn wide_noise_weight(&self) -> f64 {
        let Some(fine) = &self.fine else { return 0.0 };
        let narrowest = fine.hypotheses.iter().map(|h| h.noise.sd_db).fold(f64::INFINITY, f64::min);
        fine.weight_of(&fine.weights(), |h| h.sd_db > narrowest)
    }

    /// The belief's mass outside the search area (in the ring).
    fn outside_mass(&self) -> f64 {
        self.ring_mass_where(|_| true)
    }

    /// The belief's mass in the ring's cells that `keep` picks.
    fn ring_mass_where(&self, keep: impl Fn(usize) -> bool) -> f64 {
        (self.belief.mass().iter().zip(&self.in_area).enumerate())
            .filter(|&(cell, (_, &inside))| !inside && keep(cell))
            .map(|(_, (m, _))| m)
            .sum()
    }

    /// The verdict the hunt has reached, if any (after confirmation, as `step` returned it).
    pub fn verdict(&self) -> Option<Verdict> {
        if self.ended.is_some() {
            return self.ended;
        }
        self.streak.filter(|&(_, k)| k >= self.config.confirm_observations).map(|(c, _)| c.0)
    }

    /// The cell the concluded verdict claims: a location, or a cell of the outside ring that reached
    /// the threshold (a transmitter followed out of the area); `None` before a verdict, and for "outside,
    /// beyond reach" and "capped", which claim none.
    pub fn claimed_cell(&self) -> Option<usize> {
        self.verdict()?;
        if let Some((_, cell)) = &self.peeled {
            return Some(*cell);
        }
        self.streak.map(|((_, cell), _)| cell).filter(|&c| c != usize::MAX)
    }

    /// The verdict the belief supports now, with the cell that supports it (`usize::MAX` for the
    /// ring's mass as a whole) and the square it claims (`claims_squares`): located when a cell (a
    /// square: the cell of its centre) inside the area reaches the threshold (or the disc of
    /// `claim_radius_m` about it); outside when one of the outside ring does, or the ring holds
    /// `OUTSIDE_DECISION_MASS` of the belief and is beyond reach.
    fn claim(&self) -> Option<((Verdict, usize), Option<Square>)> {
        let belief = &self.belief;
        let best = belief.argmax();
        let threshold = self.config.threshold;
        let verdict = |cell: usize| if self.in_area[cell] { Verdict::Located } else { Verdict::Outside };
        if self.claims_squares() {
            if let Some(square) = self.best_square(threshold)
                && let Some(cell) = belief.grid().cell_of(square.centre)
            {
                // A square across the area's edge claims a location: by its centre's cell, a
                // transmitter just inside the edge was claimed "outside" (seed 7, 1000 hunts: 6).
                let verdict = if self.overlaps_area(&square) { Verdict::Located } else { Verdict::Outside };
                return Some(((verdict, cell), Some(square)));
            }
        } else {
            let r = self.config.claim_radius_m;
            let claimed = if r > 0.0 {
                belief.mass_within_m(belief.grid().centre(best), r)
            } else {
                belief.mass()[best]
            };
            if claimed >= threshold {
                return Some(((verdict(best), best), None));
            }
        }
        // Beyond reach: the ring holds nearly all of the belief and its most probable cell is on the
        // grid's border, where the belief of a transmitter beyond the ring piles up. A transmitter in
        // the ring itself (one that walked out of the area, or stands just beyond it) is followed
        // there until one of its cells reaches the threshold instead.
        if self.config.outside_margin_m > 0.0
            && self.outside_mass() >= OUTSIDE_DECISION_MASS
            && on_border(belief.grid(), best)
        {
            return Some(((Verdict::Outside, usize::MAX), None));
        }
        None
    }

    /// Whether some of `square` is in the search area.
    fn overlaps_area(&self, square: &Square) -> bool {
        let (area, half_m) = (&self.area, square.side_m / 2.0);
        let (lo, cell_m) = (area.origin(), area.cell_m());
        let within =
            |c: f64, lo: f64, cells: usize| c + half_m > lo && c - half_m < lo + cells as f64 * cell_m;
        within(square.centre.north_m, lo.north_m, area.n_north())
            && within(square.centre.east_m, lo.east_m, area.n_east())
    }

    /// Whether the hunt claims squares at any sub-cell offset (`claim_squares`, `square`): with
    /// sub-cells, and no claim radius.
    pub fn claims_squares(&self) -> bool {
        self.config.claim_squares
            && self.config.claim_radius_m == 0.0
            && self.fine.as_ref().is_some_and(|f| f.n > 1)
    }

    /// `square::best_square` on the fine mixture, among squares that could hold `at_least`.
    fn best_square(&self, at_least: f64) -> Option<Square> {
        let fine = self.fine.as_ref().filter(|f| f.n > 1)?;
        let parts: Vec<(&Belief, f64)> =
            fine.hypotheses.iter().map(|h| &h.belief).zip(fine.weights()).collect();
        square::best_square(&self.belief, &parts, fine.n, at_least)
    }

    /// Where the belief puts the transmitter now, and how sure it is: when the hunt claims squares,
    /// the square of one cell's side at any sub-cell offset that holds the most of it; else its most
    /// probable cell. (While looking for a second transmitter, the second's.)
    pub fn estimate(&self) -> Square {
        let cell = Square::of_cell(&self.belief, self.belief.argmax());
        if !self.claims_squares() {
            return cell;
        }
        self.best_square(cell.mass).filter(|s| s.mass >= cell.mass).unwrap_or(cell)
    }

    /// The square the concluded verdict claims, when the hunt claims squares: `claimed_cell`'s, as a
    /// square at a sub-cell offset (the first transmitter's, with two).
    pub fn claimed_square(&self) -> Option<Square> {
        self.claimed_cell()?;
        self.square
    }

    /// Folds in one observation taken at `pose` at `t_s`. A refused observation leaves the belief
    /// unchanged. A soft reading is kept for the second-source check until it has run.
    fn observe(&mut self, t_s: f64, pose: &Pose, obs: &Observation) -> Result<(), UpdateError> {
        self.fold_in(t_s, pose, obs)?;
        if let Observation::Soft { diff_db, noise_sd_db } = *obs
            && self.second_check.is_none()
            && self.config.checks_second_source()
        {
            self.readings.push(Reading {
                t_s,
                pose: *pose,
                diff_db,
                thermal_var_db2: noise_sd_db * noise_sd_db,
            });
        }
        Ok(())
    }

    /// `observe` without keeping the reading.
    fn fold_in(&mut self, t_s: f64, pose: &Pose, obs: &Observation) -> Result<(), UpdateError> {
        if *obs == Observation::Silent {
            return self.observe_silence(pose);
        }
        let heard = self.link_factor(pose, true);
        let Some(fine) = &mut self.fine else {
            self.sensor.likelihood(pose, obs, self.belief.grid(), &mut self.likelihood)?;
            if heard {
                self.likelihood.iter_mut().zip(&self.heard[0]).for_each(|(l, h)| *l *= h);
            }
            return self.belief.update(&self.likelihood).map(|_| ());
        };
        // A refused update leaves its belief unchanged (`Belief::update`), and a wrong or non-finite
        // observation is refused before the loop, so an observation no hypothesis can explain leaves
        // the whole filter as it was.
        let mut log_evidence = Vec::with_capacity(fine.hypotheses.len());
        let mut last_error = UpdateError::Degenerate;
        let grid = fine.hypotheses[0].belief.grid();
        // The soft sensor's m(b) per cell does not depend on the reading or the hypothesis, so it is
        // computed once and each hypothesis costs one exp per cell; the other sensors' hypotheses each
        // have their own model (a mistake rate, a σ) and compute their likelihood in full.
        let soft_reading = match (&self.sensor, *obs) {
            (SensorModel::Soft(soft), Observation::Soft { diff_db, noise_sd_db }) => {
                if !diff_db.is_finite() {
                    return Err(UpdateError::NotFinite(diff_db));
                }
                if !(noise_sd_db.is_finite() && noise_sd_db >= 0.0) {
                    return Err(UpdateError::NotFinite(noise_sd_db));
                }
                self.means.resize(grid.len(), 0.0);
                soft.mean_db_per_cell(pose, grid, &mut self.means);
                if let Some((peeled, _)) = &mut self.peeled {
                    peeled.prepare(soft.pattern(), pose, grid, &self.means);
                    self.peel_means.resize(self.peel_powers.len(), Vec::new());
                    for (means, &power) in self.peel_means.iter_mut().zip(&self.peel_powers) {
                        means.resize(grid.len(), 0.0);
                        peeled.means_db(power, means);
                    }
                }
                if !self.pose_var.is_empty() {
                    soft.pose_variance_per_cell(
                        pose,
                        grid,
                        self.config.assumed_pose_sd_m,
                        &mut self.pose_var,
                    );
                }
                Some((diff_db, noise_sd_db * noise_sd_db))
            }
            (SensorModel::Soft(_), _) => {
                return Err(UpdateError::WrongObservation {
                    sensor: self.sensor.name(),
                    observation: obs.to_string(),
                });
            }
            _ => None,
        };
        let dt_s = self.config.dt_s();
        let previous = match self.previous {
            Some((diff_db, at_s)) if !self.previous_means.is_empty() && self.peeled.is_none() => {
                Some(PreviousReading {
                    diff_db,
                    means_db: &self.previous_means,
                    periods_ago: ((t_s - at_s) / dt_s).round().max(1.0),
                })
            }
            _ => None,
        };
        let pose_var = (!self.pose_var.is_empty()).then_some(self.pose_var.as_slice());
        // The soft sensor's likelihoods come first, one ladder per hypothesis less its offset
        // (`build_ladders`). The other sensors' hypotheses differ in their models (consecutive: the
        // set is built sensor × link) and compute each in turn, once per model.
        let cells = grid.len();
        if let Some(reading) = soft_reading {
            let count = build_ladders(&fine.hypotheses, &mut self.ladders, &mut self.ladder_slots);
            self.soft_likelihoods.resize_with(count, Vec::new);
            for buffer in &mut self.soft_likelihoods {
                buffer.resize(cells, 0.0);
            }
            for l in &self.ladders {
                let means = match self.peeled {
                    Some(_) => &self.peel_means[peel_index(&self.peel_powers, l.key.second_db)],
                    None => &self.means,
                };
                let outs = &mut self.soft_likelihoods[l.first..l.first + l.offsets_db.len()];
                hypotheses::soft_likelihoods(
                    &l.key,
                    &l.offsets_db,
                    reading,
                    means,
                    previous.as_ref(),
                    pose_var,
                    self.outliers,
                    outs,
                );
            }
        }
        let mut computed_for: Option<NoiseHypothesis> = None;
        self.sensor_likelihood.resize(cells, 0.0);
        for (k, h) in fine.hypotheses.iter_mut().enumerate() {
            let sensor_likelihood = if soft_reading.is_some() {
                &self.soft_likelihoods[self.ladder_slots[k]]
            } else {
                if computed_for != Some(h.noise.sensor_part()) {
                    computed_for = Some(h.noise.sensor_part());
                    let model = h.model.as_ref().unwrap_or(&self.sensor);
                    model.likelihood(pose, obs, h.belief.grid(), &mut self.sensor_likelihood)?;
                }
                &self.sensor_likelihood
            };
            let likelihood = match heard {
                true => {
                    let factor = &self.heard[link_of(&self.links, &h.noise)];
                    self.likelihood.resize(cells, 0.0);
                    for ((l, s), f) in self.likelihood.iter_mut().zip(sensor_likelihood).zip(factor) {
                        *l = s * f;
                    }
                    &self.likelihood
                }
                false => sensor_likelihood,
            };
            match h.belief.update(likelihood) {
                Ok(evidence) => log_evidence.push(evidence.ln()),
                Err(e) => {
                    last_error = e;
                    // This hypothesis cannot explain the observation at all.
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
        if let Some((diff_db, _)) = soft_reading
            && !self.previous_means.is_empty()
        {
            std::mem::swap(&mut self.means, &mut self.previous_means);
            self.previous = Some((diff_db, t_s));
        }
        Ok(())
    }

    /// Fills `self.heard` with the link model's likelihood of hearing (`heard`) or not from `pose`,
    /// per cell of the filter's grid; false when there is no link model.
    fn link_factor(&mut self, pose: &Pose, heard: bool) -> bool {
        if self.links.is_empty() {
            return false;
        }
        let grid = self.fine.as_ref().map_or(self.belief.grid(), |f| f.hypotheses[0].belief.grid());
        self.heard.resize(self.links.len(), Vec::new());
        // P(heard | on) depends on the range alone: computed once per range scale, each duty's
        // factor made from it.
        for k in 0..self.links.len() {
            let (key, link) = &self.links[k];
            let (done, rest) = self.heard.split_at_mut(k);
            let factor = &mut rest[0];
            factor.resize(grid.len(), 0.0);
            match self.links[..k].iter().position(|(other, _)| other.range_scale == key.range_scale) {
                Some(j) => factor.copy_from_slice(&done[j]),
                None => link.p_heard_when_on_per_cell(pose.pos, grid, factor),
            }
        }
        // Now each factor is P(heard | on); the duty makes it the link's likelihood. (Done after the
        // loop above, which copies the P of an earlier link of the same range.)
        for ((_, link), factor) in self.links.iter().zip(&mut self.heard) {
            link.factor_in_place(heard, factor);
        }
        true
    }

    /// Which of `links` the planner plans with: the range scale and duty the hypotheses' weights
    /// favour.
    fn planning_link(&self) -> Option<usize> {
        let fine = match (self.links.len(), &self.fine) {
            (0, _) => return None,
            (1, _) | (_, None) => return Some(0),
            (_, Some(fine)) => fine,
        };
        let weights = fine.weights();
        // The range scale the weights favour, and the duty nearest their mean: the most likely pair
        // would plan with duty 1 early on, when the few readings far away favour it and the
        // silences near the transmitter that refute it have not come yet.
        let range_weight = |scale: f64| fine.weight_of(&weights, |h| h.range_scale == scale);
        let range_scale = self
            .links
            .iter()
            .map(|(key, _)| key.range_scale)
            .max_by(|&a, &b| range_weight(a).total_cmp(&range_weight(b)))?;
        let duty = fine.moments(|h| h.duty).0;
        (0..self.links.len()).filter(|&k| self.links[k].0.range_scale == range_scale).min_by(|&a, &b| {
            (self.links[a].0.duty - duty).abs().total_cmp(&(self.links[b].0.duty - duty).abs())
        })
    }

    /// Folds in a tick of silence at `pose`: with a link model, cells where the transmitter would
    /// have been heard lose belief; without one, nothing changes.
    fn observe_silence(&mut self, pose: &Pose) -> Result<(), UpdateError> {
        if !self.link_factor(pose, false) {
            return Ok(());
        }
        let Some(fine) = &mut self.fine else {
            return self.belief.update(&self.heard[0]).map(|_| ());
        };
        // Every hypothesis weighs the same factor, but their beliefs differ: each one's evidence
        // moves its weight, as a reading's does. A silence is possible anywhere (1 − duty > 0, or
        // far cells), so no hypothesis is refused by one unless its belief is all within reach.
        let mut log_evidence = Vec::with_capacity(fine.hypotheses.len());
        for h in &mut fine.hypotheses {
            let factor = &self.heard[link_of(&self.links, &h.noise)];
            log_evidence.push(h.belief.update(factor).map_or(f64::NEG_INFINITY, f64::ln));
        }
        if log_evidence.iter().all(|&l| l == f64::NEG_INFINITY) {
            return Err(UpdateError::Degenerate);
        }
        for (h, l) in fine.hypotheses.iter_mut().zip(log_evidence) {
            h.log_weight += l;
        }
        let weights = fine.weights();
        self.belief.assign_mixture(fine.hypotheses.iter().map(|h| &h.belief).zip(weights), fine.n);
        Ok(())
    }

    /// Runs the second-source check on the readings so far against one transmitter at the located
    /// cell; when it finds a second, explains the located one away and starts the hunt for the other
    /// (true). Runs once.
    fn look_for_second(&mut self, t_s: f64) -> bool {
        if !self.config.checks_second_source() || self.second_check.is_some() {
            return false;
        }
        let SensorModel::Soft(soft) = &self.sensor else {
            return false;
        };
        let cell = self.belief.argmax();
        let at = mean_near(&self.belief, cell);
        // The calibration's offset (0: readings come with it removed) and the configured σ: not the
        // posterior offset or σ, which a second transmitter's misfit itself moves (the offset and
        // 1.6 σ hypotheses take part of it up), hiding it from the check. Measured: the two-source
        // statistic's 95th percentile 15.5 with the posterior σ, 27.6 with the configured one (one
        // source's 5.2 and 5.3); two transmitters (seed 2, 200 hunts) suspected in 31 with the
        // posterior offset, 46 with the calibration's.
        let var_db2 = soft.pattern().sd_db().powi(2);
        let readings = std::mem::take(&mut self.readings);
        let check = peel::check(
            soft.pattern(),
            &readings,
            at,
            var_db2,
            self.belief.grid(),
            self.config.assumed_path_loss_exponent,
            &self.config.second_power_hypotheses_db,
        );
        // Noise correlated from reading to reading (the filter's posterior ρ, when it weighs ρ) makes
        // the residuals' squares count several times each: the statistic is deflated by the AR(1)
        // variance inflation (1 + ρ)/(1 − ρ). Measured in a ρ = 0.7 world weighing ρ ∈ {0, 0.5, 0.8}
        // (100 trials, seed 5): false alarms 19 → 0, mean time 27.23 → 21.04 s.
        let rho = self.fine.as_ref().map_or(0.0, |f| f.moments(|h| h.rho).0).clamp(0.0, 0.99);
        let check = check.map(|c| SecondCheck { statistic: c.statistic * (1.0 - rho) / (1.0 + rho), ..c });
        self.second_check = check;
        let threshold = self.config.second_source_threshold.unwrap_or(f64::INFINITY);
        if !check.is_some_and(|c| c.statistic >= threshold) {
            return false;
        }
        self.first_belief = Some(self.belief.clone());
        self.peeled_from_s = t_s;
        self.begin_peel(at, cell, &readings).is_ok()
    }

    /// Starts the hunt for a second transmitter beside the one at `at` (in `cell`): a prior without
    /// the disc of `peel::SEPARATION_M` about it, one fine belief per noise hypothesis × second power
    /// (or none), and `readings` folded in again under that model.
    fn begin_peel(&mut self, at: Ne, cell: usize, readings: &[Reading]) -> Result<(), ConfigError> {
        let grid = self.prior.grid();
        let weights =
            (0..grid.len())
                .map(|i| {
                    if grid.centre(i).distance_m(at) < peel::SEPARATION_M {
                        0.0
                    } else {
                        self.prior.mass()[i]
                    }
                })
                .collect();
        let prior = Belief::from_weights(grid.clone(), weights).map_err(|_| {
            ConfigError::new("area-m", "an area with room for a second transmitter", self.config.area_m)
        })?;
        let n = self.config.subcells.max(1);
        let fine_prior = if n == 1 { prior.clone() } else { finer(&prior, n)? };
        let offset_db = self.noise_estimate().map_or(0.0, |e| e.offset_db);
        let hypotheses = hypotheses::peel_hypotheses(&self.config, &self.sensor, offset_db)
            .into_iter()
            .map(|noise| Hypothesis {
                noise,
                model: None,
                belief: fine_prior.clone(),
                log_weight: noise.log_prior,
            })
            .collect();
        self.likelihood.resize(fine_prior.grid().len(), 0.0);
        self.fine = Some(FineBelief { n, hypotheses, mixture: None });
        self.peel_prior = Some(prior.clone());
        self.belief = prior;
        self.peeled = Some((Peeled::new(at, self.config.assumed_path_loss_exponent), cell));
        self.peel_powers = std::iter::once(None)
            .chain(self.config.second_power_hypotheses_db.iter().map(|&p| Some(p)))
            .collect();
        self.streak = None;
        self.previous = None;
        for r in readings {
            let obs = Observation::Soft { diff_db: r.diff_db, noise_sd_db: r.thermal_var_db2.sqrt() };
            // A reading the first model took is one this one takes; a refusal would leave it out.
            let _ = self.fold_in(r.t_s, &r.pose, &obs);
        }
        Ok(())
    }

    /// While looking for a second transmitter: the posterior weight of "there is none".
    fn no_second_weight(&self) -> f64 {
        let Some(fine) = &self.fine else {
            return 0.0;
        };
        fine.weight_of(&fine.weights(), |h| h.second_db.is_none())
    }

    /// Where the hunt has located transmitters, once it has concluded: the first, and with the
    /// second-source check, a second if it found one. Empty before a verdict and for verdicts that
    /// claim no cell.
    pub fn located(&self) -> Vec<Ne> {
        let Some(cell) = self.claimed_cell() else {
            return Vec::new();
        };
        match &self.peeled {
            Some((peeled, _)) => std::iter::once(peeled.at).chain(self.second_at).collect(),
            None => vec![self.square.map_or(self.belief.grid().centre(cell), |s| s.centre)],
        }
    }

    /// The belief the first location rests on, once the hunt has gone on to look for a second (then
    /// `belief` is the second's).
    pub fn first_belief(&self) -> Option<&Belief> {
        self.first_belief.as_ref()
    }

    /// The second-source check's result, once it has run (at the first claimed location).
    pub fn second_check(&self) -> Option<SecondCheck> {
        self.second_check
    }

    /// Where the first transmitter is, once the check has found a second and the hunt has gone on to
    /// look for it (to the end of the hunt, whatever that look found).
    pub fn peeled_at(&self) -> Option<Ne> {
        self.peeled.as_ref().map(|(p, _)| p.at)
    }

    /// The greedy action while hunting a second transmitter: the peel model's information about it
    /// (`peel::information_nats`), on the belief given that there is one, plus the approach bonus.
    fn peel_action(&mut self, pose: &Pose, dt_s: f64) -> Option<Action> {
        let (SensorModel::Soft(soft), Some((peeled, _)), Some(prior), Some(fine)) =
            (&self.sensor, &self.peeled, &self.peel_prior, &self.fine)
        else {
            return None;
        };
        // The none hypotheses' beliefs are the prior: taking their share of it out of the mixture
        // leaves the belief given a second.
        let weights = fine.weights();
        let none = fine.weight_of(&weights, |h| h.second_db.is_none());
        let mut given: Vec<f64> =
            self.belief.mass().iter().zip(prior.mass()).map(|(b, p)| (b - none * p).max(0.0)).collect();
        let total: f64 = given.iter().sum();
        if total.is_nan() || total <= 0.0 {
            return None;
        }
        given.iter_mut().for_each(|g| *g /= total);
        let conditional = Belief::from_weights(self.belief.grid().clone(), given).ok()?;
        let mut powers: Vec<(f64, f64)> = self
            .config
            .second_power_hypotheses_db
            .iter()
            .map(|&p| (10f64.powf(p / 10.0), fine.weight_of(&weights, |h| h.second_db == Some(p))))
            .collect();
        let sum: f64 = powers.iter().map(|p| p.1).sum();
        powers.iter_mut().for_each(|p| p.1 /= sum.max(f64::MIN_POSITIVE));
        let fenced = self.geofence.map(|f| f.allowed(&self.actions, pose, dt_s));
        let actions = fenced.as_ref().unwrap_or(&self.actions);
        let exponent = self.config.assumed_path_loss_exponent;
        // The information is summed on cells twice as wide, a quarter of the work: each pose costs a
        // bearing, a distance and a logarithm per cell and power, for every action.
        let planning = coarser(&conditional, 2).unwrap_or_else(|| conditional.clone());
        let mut gains: Vec<f64> = actions
            .actions()
            .iter()
            .map(|a| {
                let cells = (planning.grid(), planning.mass());
                peel::information_nats(
                    soft,
                    &a.apply(pose, dt_s),
                    peeled.at,
                    exponent,
                    cells,
                    &powers,
                    &mut self.peel_plan,
                )
            })
            .collect();
        Decision::new(&conditional, pose, &self.sensor, actions, dt_s)
            .with_approach(self.approach)
            .add_approach_bonus(&mut gains);
        Some(actions.actions()[crate::planner::argmax(gains)])
    }

    /// The action to hold for the next `dt_s` seconds.
    fn next_action(&mut self, pose: &Pose, dt_s: f64, rng: &mut impl Rng) -> Action {
        if self.peeled.is_some()
            && let Some(action) = self.peel_action(pose, dt_s)
        {
            return action;
        }
        let link = self.planning_link();
        // Once the belief has closed in, the soft sensor plans on the fine belief (the box of cells
        // that holds it, `closed_in_view`): the coarse view puts each cell's mass at its centre, and
        // a belief pinched at a cell corner is then misread. Seed 31, trial 801: the vehicle shuttled
        // for 1419 s between two poses 5 m apart astride the corner, each reading telling the two
        // centres apart and the fine belief nothing (on the fine view, 29 s). With a link model the
        // coarse view stays: its hearing term sums over the planning belief's cells as it is.
        let closed_in = match (&self.fine, &self.sensor, link) {
            (Some(fine), SensorModel::Soft(_), None) => fine.closed_in_view(&self.belief),
            _ => None,
        };
        // The paper's FOV sensor plans on the fine belief: its information is two cone-mass sums, cheap
        // on any grid, and a coarse view of a fine belief misleads it (it keeps cutting between cell
        // centres that the fine belief has already told apart). Sensors with a per-cell bearing lookup
        // plan on the coarse cells until the belief has closed in, which keeps them fast.
        let plan_on = match (&mut self.fine, &self.sensor) {
            (Some(fine), SensorModel::Fov(_)) if fine.hypotheses.len() == 1 => &fine.hypotheses[0].belief,
            (Some(fine), SensorModel::Fov(_)) => {
                // Several mistake rates: their mixture on the fine grid.
                let weights = fine.weights();
                let mixture = fine.mixture.get_or_insert_with(|| fine.hypotheses[0].belief.clone());
                mixture.assign_mixture(fine.hypotheses.iter().map(|h| &h.belief).zip(weights), 1);
                &*mixture
            }
            _ => closed_in.as_ref().unwrap_or(&self.belief),
        };
        let link = link.map(|i| &self.links[i].1);
        let fenced = self.geofence.map(|f| f.allowed(&self.actions, pose, dt_s));
        let actions = fenced.as_ref().unwrap_or(&self.actions);
        let d = Decision::new(plan_on, pose, &self.sensor, actions, dt_s)
            .with_approach(self.approach)
            .with_link(link);
        let i = match self.planner {
            Planner::TwoStep => self.two_step.choose(&d),
            other => other.choose(&d, rng),
        };
        actions.actions()[i]
    }
}
