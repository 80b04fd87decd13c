//! Sensors built from a calibrated antenna-pair model (`AntennaModel`): the mean front-minus-rear
//! difference m(b) over relative bearing b, and its noise σ.
//!
//! - `soft`: the observation is the offset-corrected difference d itself, likelihood N(d; m(b), σ²).
//! - `fov-calibrated`: the observation is the bit z = [d > 0], likelihood P(z=1 | b) = Φ(m(b)/σ).
//!
//! m(b) is tabulated once on a fine grid of relative bearings, so a likelihood costs one atan2 and one
//! table lookup per cell. The planner bins the soft difference into `SOFT_BIN_DB`-wide outcomes (a
//! quarter of the noise σ loses well under 1% of the information of the continuous reading).

use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::antenna::AntennaModel;
use crate::belief::{binary_entropy_nats, entropy_nats};
use crate::error::{ConfigError, positive};
use crate::geometry::{Ne, Pose, atan2_deg, wrap_360};
use crate::grid::Grid;
use crate::normal::normal_cdf;

/// Steps per degree of the relative-bearing table.
const STEPS_PER_DEG: usize = 20;
const TABLE_LEN: usize = 360 * STEPS_PER_DEG;

/// m(b) and the noise σ, tabulated.
#[derive(Debug, Clone, PartialEq)]
pub struct Pattern {
    model: AntennaModel,
    sd_db: f64,
    /// m(b) at b = k / STEPS_PER_DEG degrees, one extra entry closing the circle.
    mean_db: Vec<f64>,
    /// Smallest and largest m(b).
    range_db: (f64, f64),
}

impl Pattern {
    /// `sd_db` overrides the model's σ when given.
    pub fn new(model: &AntennaModel, sd_db: Option<f64>) -> Result<Self, ConfigError> {
        model.validate().map_err(|e| ConfigError::new("antenna-model", "a valid antenna model", e))?;
        let sd_db = positive("soft-sd-db", sd_db.unwrap_or(model.sigma_db))?;
        let mean_db: Vec<f64> =
            (0..=TABLE_LEN).map(|k| model.mean_db(k as f64 / STEPS_PER_DEG as f64)).collect();
        let range_db =
            mean_db.iter().fold((f64::MAX, f64::MIN), |(lo, hi): (f64, f64), &m| (lo.min(m), hi.max(m)));
        Ok(Self { model: model.clone(), sd_db, mean_db, range_db })
    }

    pub fn sd_db(&self) -> f64 {
        self.sd_db
    }

    pub fn model(&self) -> &AntennaModel {
        &self.model
    }

    /// m(b) for a relative bearing in degrees (any range).
    #[inline]
    pub fn mean_db(&self, rel_bearing_deg: f64) -> f64 {
        let pos = wrap_360(rel_bearing_deg) * STEPS_PER_DEG as f64;
        let k = (pos as usize).min(TABLE_LEN - 1);
        let w = pos - k as f64;
        self.mean_db[k] + w * (self.mean_db[k + 1] - self.mean_db[k])
    }

    /// Range of m(b) over a turn.
    pub fn mean_range_db(&self) -> (f64, f64) {
        self.range_db
    }

    /// dm/db at a relative bearing, dB per degree (the table's slope there).
    #[inline]
    fn slope_db_per_deg(&self, rel_bearing_deg: f64) -> f64 {
        let pos = wrap_360(rel_bearing_deg) * STEPS_PER_DEG as f64;
        let k = (pos as usize).min(TABLE_LEN - 1);
        (self.mean_db[k + 1] - self.mean_db[k]) * STEPS_PER_DEG as f64
    }

    /// Calls `f(index, m(b))` for every cell seen from `pose`.
    fn for_each_cell(&self, pose: &Pose, grid: &Grid, mut f: impl FnMut(usize, f64)) {
        for_each_bearing(pose, grid, |i, b| f(i, self.mean_db(b)));
    }
}

/// The bit with its calibrated likelihood Φ(m(b)/σ).
#[derive(Debug, Clone, PartialEq)]
pub struct CalibratedFov {
    pattern: Pattern,
    /// P(z = 1) and its binary entropy on the pattern's relative-bearing table.
    p_front: Vec<f64>,
    entropy_nats: Vec<f64>,
}

impl CalibratedFov {
    pub fn new(pattern: Pattern) -> Self {
        Self::with_outliers(pattern, 0.0)
    }

    /// The calibrated bit when a share `outlier_fraction` ε of bits say nothing about the transmitter
    /// (a fair coin): P(z = 1 | b) = (1 − ε) Φ(m(b)/σ) + ε/2.
    pub fn with_outliers(pattern: Pattern, outlier_fraction: f64) -> Self {
        let eps = outlier_fraction;
        let p_front: Vec<f64> =
            pattern.mean_db.iter().map(|m| (1.0 - eps) * normal_cdf(m / pattern.sd_db) + 0.5 * eps).collect();
        let entropy_nats = p_front.iter().map(|&p| binary_entropy_nats(p)).collect();
        Self { pattern, p_front, entropy_nats }
    }

    pub fn pattern(&self) -> &Pattern {
        &self.pattern
    }

    /// P(z = 1) and its entropy at a relative bearing (table lookup, linear interpolation).
    #[inline]
    fn at(&self, rel_bearing_deg: f64) -> (f64, f64) {
        let pos = wrap_360(rel_bearing_deg) * STEPS_PER_DEG as f64;
        let k = (pos as usize).min(TABLE_LEN - 1);
        let w = pos - k as f64;
        let lerp = |t: &[f64]| t[k] + w * (t[k + 1] - t[k]);
        (lerp(&self.p_front), lerp(&self.entropy_nats))
    }

    pub fn likelihood(&self, pose: &Pose, front_louder: bool, grid: &Grid, out: &mut [f64]) {
        for_each_bearing(pose, grid, |i, b| {
            let (p, _) = self.at(b);
            out[i] = if front_louder { p } else { 1.0 - p };
        });
    }

    pub fn information_nats(&self, pose: &Pose, grid: &Grid, mass: &[f64]) -> f64 {
        let support = Support::new(grid, mass);
        let mut bearings = Vec::new();
        support.bearings_deg(pose.pos, &mut bearings);
        self.information_from_bearings(pose.heading_deg, &bearings, support.mass())
    }

    /// `information_nats` at heading `heading_deg` over a `Support`'s cells and bearings.
    pub fn information_from_bearings(&self, heading_deg: f64, bearings_deg: &[f64], mass: &[f64]) -> f64 {
        let (mut p_one, mut h_given_theta) = (0.0, 0.0);
        for (&b, &m) in bearings_deg.iter().zip(mass) {
            let (p, h) = self.at(b - heading_deg);
            p_one += m * p;
            h_given_theta += m * h;
        }
        (binary_entropy_nats(p_one) - h_given_theta).max(0.0)
    }
}

/// The belief mass the pattern sensors' planner may leave out: cells below this share of it each
/// (together at most this much) are skipped, which changes an action's information by under 1e-7
/// nats and, once the belief has narrowed, skips most cells.
pub const PLANNING_NEGLECTED_MASS: f64 = 1e-9;

/// The mass under which a cell of a belief of `cells` cells is left out of a greedy decision: an
/// equal share of `PLANNING_NEGLECTED_MASS`, never below the bearing planner's per-cell floor (which
/// the soft planner kept before; it binds only past 10⁶ cells).
pub fn support_floor(cells: usize) -> f64 {
    (PLANNING_NEGLECTED_MASS / cells as f64).max(crate::sensor::bearing::PLANNING_MASS_FLOOR)
}

/// The cells a greedy decision sums over, with their centres: every cell of the belief but those
/// under `support_floor`.
#[derive(Debug, Clone, Default)]
pub struct Support {
    north_m: Vec<f64>,
    east_m: Vec<f64>,
    mass: Vec<f64>,
}

impl Support {
    pub fn new(grid: &Grid, mass: &[f64]) -> Self {
        let floor = support_floor(mass.len());
        let mut support = Self::default();
        let ne = grid.n_east();
        for (row, &north_m) in grid.centres_north_m().iter().enumerate() {
            for (&east_m, &m) in grid.centres_east_m().iter().zip(&mass[row * ne..(row + 1) * ne]) {
                if m >= floor {
                    support.north_m.push(north_m);
                    support.east_m.push(east_m);
                    support.mass.push(m);
                }
            }
        }
        support
    }

    pub fn mass(&self) -> &[f64] {
        &self.mass
    }

    /// The bearing, degrees in [0, 360), from `pos` to each cell. (In [0, 360) so that a bearing less a
    /// heading is within one turn, where wrapping is one comparison.)
    pub fn bearings_deg(&self, pos: Ne, out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            self.north_m.iter().zip(&self.east_m).map(|(&n, &e)| atan2_deg(e - pos.east_m, n - pos.north_m)),
        );
        for b in out.iter_mut() {
            *b = wrap_360(*b);
        }
    }
}

/// Calls `f(index, relative bearing deg)` for every cell seen from `pose`.
fn for_each_bearing(pose: &Pose, grid: &Grid, mut f: impl FnMut(usize, f64)) {
    let ne = grid.n_east();
    let mut bearings = vec![0.0; ne];
    for (row, &north_m) in grid.centres_north_m().iter().enumerate() {
        row_bearings_deg(north_m - pose.pos.north_m, pose.pos.east_m, grid.centres_east_m(), &mut bearings);
        for (col, &b) in bearings.iter().enumerate() {
            f(row * ne + col, b - pose.heading_deg);
        }
    }
}

/// The bearings, degrees in [−180, 180], of the cells of one row (north offset `dn_m`, centres
/// `east_m`) from a vehicle at `from_east_m`. A loop of its own, with nothing else in it, so that it
/// vectorises.
fn row_bearings_deg(dn_m: f64, from_east_m: f64, east_m: &[f64], out: &mut [f64]) {
    for (o, &e) in out.iter_mut().zip(east_m) {
        *o = atan2_deg(e - from_east_m, dn_m);
    }
}

/// exp(−r²/2σ²) with `inv_var` = 1/σ²: the soft likelihood up to a constant.
#[inline]
fn gaussian_kernel(residual_db: f64, inv_var: f64) -> f64 {
    (-0.5 * residual_db * residual_db * inv_var).exp()
}

/// Width of the planner's outcome bins for the soft difference, as a fraction of σ.
pub const SOFT_BIN_SD: f64 = 0.25;

/// The dB difference with likelihood N(d; m(b), σ²).
#[derive(Debug, Clone, PartialEq)]
pub struct SoftSensor {
    pattern: Pattern,
    /// Planning outcome bins: edges from `lo_db` in steps of `bin_db`, `bins` of them; the two end bins
    /// are open to ±∞.
    lo_db: f64,
    bin_db: f64,
    bins: usize,
    /// The planner groups cells by m(b) on slots `SLOT_SD`·σ apart; per slot, the outcome-bin masses
    /// (`bins` each) and their entropy, computed once here.
    slot_db: f64,
    /// Per step of the pattern's relative-bearing table: m(b) in slot units, (m − lo) / `slot_db`,
    /// and its change to the next step, so the planner's per-cell work is one interpolation.
    slot_steps: Vec<(f64, f64)>,
    slot_masses: Vec<f64>,
    slot_entropy_nats: Vec<f64>,
}

/// Slot spacing of the soft planner's grouping of cells by m(b), as a fraction of σ. Rounding m by at
/// most half of this changes a cell's outcome distribution by < 0.5% of σ in its mean.
const SLOT_SD: f64 = 0.01;

/// At most this many outcome bins and m(b) slots: the tables are slots × bins numbers, and a model
/// whose σ is tiny against its range (a noise-free rotation: σ 0.05 dB over 24 dB) would otherwise ask
/// for gigabytes. For any σ above about a tenth of the range (every model flown so far; σ 5 dB gives
/// 48 bins and 401 slots) the caps do not bind and nothing changes.
const MAX_BINS: usize = 256;
const MAX_SLOTS: usize = 4096;

impl SoftSensor {
    pub fn new(pattern: Pattern) -> Self {
        let (lo, hi) = pattern.mean_range_db();
        let sd = pattern.sd_db;
        let lo_db = lo - 4.0 * sd;
        let width_db = (hi + 4.0 * sd) - lo_db;
        let bin_db = (SOFT_BIN_SD * sd).max(width_db / MAX_BINS as f64);
        let bins = ((width_db / bin_db).ceil() as usize).clamp(2, MAX_BINS);
        let slot_db = (SLOT_SD * sd).max((hi - lo) / (MAX_SLOTS - 1) as f64);
        let mut sensor = Self {
            pattern,
            lo_db,
            bin_db,
            bins,
            slot_db,
            slot_steps: Vec::new(),
            slot_masses: Vec::new(),
            slot_entropy_nats: Vec::new(),
        };
        let slots = (((hi - lo) / slot_db).ceil() as usize + 1).min(MAX_SLOTS);
        let in_slots: Vec<f64> = sensor.pattern.mean_db.iter().map(|m| (m - lo) / slot_db).collect();
        sensor.slot_steps = in_slots.windows(2).map(|w| (w[0], w[1] - w[0])).collect();
        let mut row = vec![0.0; bins];
        for k in 0..slots {
            sensor.bin_masses(lo + k as f64 * sensor.slot_db, &mut row);
            sensor.slot_entropy_nats.push(entropy_nats(&row));
            sensor.slot_masses.extend_from_slice(&row);
        }
        sensor
    }

    pub fn pattern(&self) -> &Pattern {
        &self.pattern
    }

    /// N(d; m(b), σ² + `noise_sd_db`²) per cell (up to a constant): the reading's own thermal noise
    /// adds to the sensor's σ.
    pub fn likelihood(&self, pose: &Pose, diff_db: f64, noise_sd_db: f64, grid: &Grid, out: &mut [f64]) {
        let inv_var = 1.0 / (self.pattern.sd_db * self.pattern.sd_db + noise_sd_db * noise_sd_db);
        self.pattern.for_each_cell(pose, grid, |i, m| out[i] = gaussian_kernel(diff_db - m, inv_var));
    }

    /// m(b) of every cell seen from `pose`, dB: the part of the likelihood that does not depend on the
    /// reading, so several readings (offset hypotheses) can share its trigonometry.
    pub fn mean_db_per_cell(&self, pose: &Pose, grid: &Grid, out: &mut [f64]) {
        self.pattern.for_each_cell(pose, grid, |i, m| out[i] = m);
    }

    /// What an error of `pose_sd_m` (each horizontal axis) in the vehicle's position adds to the variance
    /// of every cell's m(b), dB²: the bearing to a cell at distance r is off by about s/r radians, so its
    /// mean by m'(b)·s/r; within s of the vehicle the bearing is anyone's, and the variance is capped at
    /// that of m over a turn, (range/2)².
    pub fn pose_variance_per_cell(&self, pose: &Pose, grid: &Grid, pose_sd_m: f64, out: &mut [f64]) {
        let (lo, hi) = self.pattern.range_db;
        let cap = 0.25 * (hi - lo) * (hi - lo);
        let ne = grid.n_east();
        let (east, north) = (grid.centres_east_m(), grid.centres_north_m());
        for (r, &north_m) in north.iter().enumerate() {
            let dn = north_m - pose.pos.north_m;
            for (c, &east_m) in east.iter().enumerate() {
                let de = east_m - pose.pos.east_m;
                let b = atan2_deg(de, dn);
                let dist_m = (dn * dn + de * de).sqrt().max(pose_sd_m);
                let slope = self.pattern.slope_db_per_deg(b - pose.heading_deg) * pose_sd_m / dist_m;
                out[r * ne + c] = (slope * slope * (180.0 / std::f64::consts::PI).powi(2)).min(cap);
            }
        }
    }

    /// The likelihood of `diff_db` from the per-cell means of `mean_db_per_cell`, the same values
    /// `likelihood` gives.
    pub fn likelihood_from_means(&self, diff_db: f64, means_db: &[f64], out: &mut [f64]) {
        let inv_var = 1.0 / (self.pattern.sd_db * self.pattern.sd_db);
        for (o, &m) in out.iter_mut().zip(means_db) {
            *o = gaussian_kernel(diff_db - m, inv_var);
        }
    }

    /// Number of planning outcomes.
    pub fn outcome_count(&self) -> usize {
        self.bins
    }

    /// The centre of planning outcome `k`, dB.
    pub fn outcome_db(&self, k: usize) -> f64 {
        self.lo_db + (k as f64 + 0.5) * self.bin_db
    }

    /// Probability of each planning outcome bin given mean m; the end bins take the tails.
    fn bin_masses(&self, mean_db: f64, out: &mut [f64]) {
        let sd = self.pattern.sd_db;
        let mut prev = 0.0;
        for (k, o) in out.iter_mut().enumerate() {
            let cdf = if k + 1 == self.bins {
                1.0
            } else {
                normal_cdf((self.lo_db + (k + 1) as f64 * self.bin_db - mean_db) / sd)
            };
            *o = cdf - prev;
            prev = cdf;
        }
    }

    /// Mutual information of the binned difference. The bin distribution depends on the cell only
    /// through m(b), so cells are grouped by m rounded to a hundredth of σ before the bins are summed.
    pub fn information_nats(&self, pose: &Pose, grid: &Grid, mass: &[f64]) -> f64 {
        let support = Support::new(grid, mass);
        let mut bearings = Vec::new();
        support.bearings_deg(pose.pos, &mut bearings);
        self.information_from_bearings(pose.heading_deg, &bearings, support.mass(), &mut Vec::new())
    }

    /// `information_nats` at heading `heading_deg` over a `Support`'s cells and bearings; `weight` is
    /// scratch.
    pub fn information_from_bearings(
        &self,
        heading_deg: f64,
        bearings_deg: &[f64],
        mass: &[f64],
        weight: &mut Vec<f64>,
    ) -> f64 {
        // Neighbouring cells mostly fall in the same slot, so one array of sums would make each cell
        // wait for the previous cell's store: `LANES` arrays, one per cell index mod `LANES`, summed
        // at the end, let consecutive cells proceed in parallel (measured: 8-12% off a tick).
        const LANES: usize = 4;
        let slots = self.slot_entropy_nats.len();
        weight.clear();
        weight.resize(LANES * slots, 0.0);
        let steps = STEPS_PER_DEG as f64;
        let heading_steps = wrap_360(heading_deg) * steps;
        for (i, (&b, &m)) in bearings_deg.iter().zip(mass).enumerate() {
            // Both in [0, 360) turns of table steps: one select wraps the relative bearing.
            let q = b * steps - heading_steps;
            let q = if q < 0.0 { q + TABLE_LEN as f64 } else { q };
            let k = (q as usize).min(TABLE_LEN - 1);
            let (x, dx) = self.slot_steps[k];
            // The nearest slot, rounding half up (x ≥ 0 up to rounding, where the cast gives 0).
            let slot = ((x + (q - k as f64) * dx + 0.5) as usize).min(slots - 1);
            weight[(i % LANES) * slots + slot] += m;
        }
        let (sums, lanes) = weight.split_at_mut(slots);
        for lane in lanes.chunks_exact(slots) {
            for (w, &x) in sums.iter_mut().zip(lane) {
                *w += x;
            }
        }
        self.information_from_slots(sums)
    }

    /// The information of the binned difference where each of some hypotheses about the transmitter
    /// (cells, or cells × a second transmitter's power: `peel`) predicts a mean difference
    /// `means_db[i]` and holds belief `mass[i]`; the means are slotted as m(b) is, clamped to the
    /// pattern's range (a peel's means lie within it). `weight` is scratch.
    pub fn information_from_means(&self, means_db: &[f64], mass: &[f64], weight: &mut Vec<f64>) -> f64 {
        let slots = self.slot_entropy_nats.len();
        let lo = self.pattern.range_db.0;
        weight.clear();
        weight.resize(slots, 0.0);
        for (&m, &w) in means_db.iter().zip(mass) {
            let x = ((m - lo) / self.slot_db + 0.5).max(0.0);
            weight[(x as usize).min(slots - 1)] += w;
        }
        self.information_from_slots(weight)
    }

    /// The information of the binned difference from the belief mass per m(b) slot.
    fn information_from_slots(&self, weight: &[f64]) -> f64 {
        let mut p_bins = vec![0.0; self.bins];
        let mut h_given_theta = 0.0;
        for (k, &w) in weight.iter().enumerate() {
            if w == 0.0 {
                continue;
            }
            let row = &self.slot_masses[k * self.bins..(k + 1) * self.bins];
            for (p, r) in p_bins.iter_mut().zip(row) {
                *p += w * r;
            }
            h_given_theta += w * self.slot_entropy_nats[k];
        }
        (entropy_nats(&p_bins) - h_given_theta).max(0.0)
    }

    /// Likelihood of planning outcome bin `k` for every cell (for brute-force and multi-step planning).
    pub fn outcome_likelihood(&self, pose: &Pose, k: usize, grid: &Grid, out: &mut [f64]) {
        let mut row = vec![0.0; self.bins];
        self.pattern.for_each_cell(pose, grid, |i, m| {
            self.bin_masses(m, &mut row);
            out[i] = row[k];
        });
    }
}

/// Draws a front-minus-rear difference (offset-corrected) for a transmitter at `target`, with the
/// noise sample `noise_db` supplied by the caller (so it can be correlated over ticks).
pub fn difference_db(pattern: &Pattern, pose: &Pose, target: Ne, noise_db: f64) -> f64 {
    pattern.mean_db(pose.relative_bearing_deg(target)) + noise_db
}

/// Independent Gaussian noise of the pattern's σ.
pub fn white_noise_db(pattern: &Pattern, rng: &mut impl Rng) -> f64 {
    Normal::new(0.0, pattern.sd_db).map(|n| n.sample(rng)).unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cardioid() -> AntennaModel {
        AntennaModel {
            sigma_db: 5.0,
            offset_db: 0.0,
            cos_db: vec![0.0, 10.0],
            sin_db: vec![0.0, 0.0],
            calibrated_utc: None,
        }
    }

    #[test]
    fn table_matches_the_series() {
        let model = crate::antenna::default_model();
        let p = Pattern::new(&model, None).unwrap();
        for b in [-179.3, -90.0, 0.0, 12.34, 90.0, 179.99, 359.9] {
            assert!((p.mean_db(b) - model.mean_db(b)).abs() < 1e-3, "{b}");
        }
    }

    #[test]
    fn calibrated_bit_is_phi_of_mean_over_sigma() {
        let s = CalibratedFov::new(Pattern::new(&cardioid(), None).unwrap());
        // Dead ahead m = 10 dB, σ = 5: Φ(2) = 0.97725.
        assert!((s.at(0.0).0 - 0.977_25).abs() < 1e-5);
        assert!((s.at(90.0).0 - 0.5).abs() < 1e-9);
        assert!((s.at(-90.0).0 - 0.5).abs() < 1e-9);
    }

    #[test]
    fn soft_bins_cover_all_outcomes() {
        let s = SoftSensor::new(Pattern::new(&cardioid(), None).unwrap());
        let mut row = vec![0.0; s.outcome_count()];
        for m in [-10.0, 0.0, 7.3, 10.0] {
            s.bin_masses(m, &mut row);
            assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn a_tiny_sigma_keeps_the_planner_tables_small() {
        // σ 0.01 dB over a 20 dB range: uncapped, 8000 bins × 200,000 slots.
        let s = SoftSensor::new(Pattern::new(&cardioid(), Some(0.01)).unwrap());
        assert!(s.outcome_count() <= MAX_BINS && s.slot_entropy_nats.len() <= MAX_SLOTS);
        let mut row = vec![0.0; s.outcome_count()];
        s.bin_masses(3.0, &mut row);
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        // σ 5 dB: the caps do not bind.
        let s = SoftSensor::new(Pattern::new(&cardioid(), Some(5.0)).unwrap());
        assert!((s.bin_db - SOFT_BIN_SD * 5.0).abs() < 1e-12 && (s.slot_db - SLOT_SD * 5.0).abs() < 1e-12);
    }

    #[test]
    fn sd_override_is_validated() {
        assert_eq!(Pattern::new(&cardioid(), Some(-1.0)).unwrap_err().name, "soft-sd-db");
    }
}
