//! The belief: a probability mass per grid cell over where the transmitter is, updated by Bayes' rule.

use crate::error::UpdateError;
use crate::geometry::Ne;
use crate::grid::Grid;

/// Summary statistics of a belief, for reports, termination and the dashboard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeliefSummary {
    pub max_norm: f64,
    /// Centre of the most probable cell.
    pub max_cell_centre: Ne,
    pub entropy_nats: f64,
    pub mean: Ne,
    /// Covariance [[nn, ne], [ne, ee]] in m².
    pub covariance_m2: [[f64; 2]; 2],
    /// Area of the smallest set of cells holding 50% / 95% of the mass.
    pub region50_area_m2: f64,
    pub region95_area_m2: f64,
}

/// The least mass a cell keeps after an update (see `Belief::update`).
pub const MASS_FLOOR: f64 = 1e-200;

/// A histogram belief over the cells of a grid. Always normalised (sums to 1). Serialises as its grid
/// and masses; reading one back checks that they fit together.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "BeliefData")]
pub struct Belief {
    grid: Grid,
    mass: Vec<f64>,
}

impl Belief {
    /// The uniform prior.
    pub fn uniform(grid: Grid) -> Self {
        let n = grid.len();
        Self { grid, mass: vec![1.0 / n as f64; n] }
    }

    /// A prior proportional to `weights` (non-negative, not all zero, one per cell).
    pub fn from_weights(grid: Grid, weights: Vec<f64>) -> Result<Self, UpdateError> {
        let mut belief = Self { mass: vec![1.0; grid.len()], grid };
        if weights.len() != belief.mass.len() || weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(UpdateError::Degenerate);
        }
        belief.update(&weights)?;
        Ok(belief)
    }

    /// Sets this belief to `fine` summed over blocks of `n × n` cells (`fine`'s grid is this grid
    /// refined `n` times).
    pub fn assign_aggregate(&mut self, fine: &Belief, n: usize) {
        self.assign_mixture(std::iter::once((fine, 1.0)), n);
    }

    /// Sets this belief to the mixture Σ_k w_k · (fine_k summed over blocks of `n × n` cells), the
    /// weights summing to 1; each fine grid is this grid refined `n` times.
    pub fn assign_mixture<'a>(&mut self, parts: impl IntoIterator<Item = (&'a Belief, f64)>, n: usize) {
        let coarse_east = self.grid.n_east();
        self.mass.fill(0.0);
        for (fine, weight) in parts {
            // Row by row and block by block: the same sums, in the same order, as indexing each fine
            // cell's coarse cell by division, without two divisions per fine cell.
            for (fine_row, masses) in fine.mass.chunks_exact(coarse_east * n).enumerate() {
                let coarse = &mut self.mass[(fine_row / n) * coarse_east..][..coarse_east];
                for (c, block) in coarse.iter_mut().zip(masses.chunks_exact(n)) {
                    for &m in block {
                        *c += weight * m;
                    }
                }
            }
        }
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Probability mass per cell, row-major as `Grid` indexes cells.
    pub fn mass(&self) -> &[f64] {
        &self.mass
    }

    /// Bayes' rule: multiplies each cell by its likelihood and renormalises. A likelihood vector that
    /// would leave no mass (every cell with mass has likelihood 0) is refused and the belief is kept,
    /// so a contradictory observation can never wipe out what was learnt.
    ///
    /// No cell falls below `MASS_FLOOR`. Without a floor, long hunts drive cells into subnormal numbers,
    /// which are two orders of magnitude slower to compute with, and a cell at exactly zero could never
    /// recover if the model was wrong (a zero mistake rate, say). The floor adds at most
    /// `cells × 1e-200` of mass, far below anything reported.
    ///
    /// Returns the evidence Σ_i b_i l_i, the probability of the observation under the prior belief
    /// (up to the likelihood's scale), which weighs competing models against each other.
    pub fn update(&mut self, likelihood: &[f64]) -> Result<f64, UpdateError> {
        debug_assert_eq!(likelihood.len(), self.mass.len());
        let total: f64 = self.mass.iter().zip(likelihood).map(|(m, l)| m * l).sum();
        if !(total.is_finite() && total > f64::MIN_POSITIVE) {
            return Err(UpdateError::Degenerate);
        }
        let scale = 1.0 / total;
        for (m, l) in self.mass.iter_mut().zip(likelihood) {
            *m = (*m * l * scale).max(MASS_FLOOR);
        }
        Ok(total)
    }

    /// The masses to change in place (the prediction step, `motion`); `renormalise` after.
    pub(crate) fn mass_mut(&mut self) -> &mut [f64] {
        &mut self.mass
    }

    /// Scales the masses back to a sum of 1, none under `MASS_FLOOR`, after an in-place change that
    /// keeps them finite and non-negative with some mass left.
    pub(crate) fn renormalise(&mut self) {
        let scale = 1.0 / self.mass.iter().sum::<f64>();
        for m in &mut self.mass {
            *m = (*m * scale).max(MASS_FLOOR);
        }
    }

    /// The mass of the cells whose centres lie within `radius_m` of `centre`: the probability the
    /// belief gives to "the transmitter is within `radius_m` of `centre`", to the cell size.
    pub fn mass_within_m(&self, centre: Ne, radius_m: f64) -> f64 {
        self.mass
            .iter()
            .enumerate()
            .filter(|&(i, _)| self.grid.centre(i).distance_m(centre) <= radius_m)
            .map(|(_, m)| m)
            .sum()
    }

    pub fn max_norm(&self) -> f64 {
        self.mass.iter().copied().fold(0.0, f64::max)
    }

    /// Index of the most probable cell (the first one on ties).
    pub fn argmax(&self) -> usize {
        let mut best = 0;
        for (i, &m) in self.mass.iter().enumerate() {
            if m > self.mass[best] {
                best = i;
            }
        }
        best
    }

    /// Shannon entropy in nats, with 0 log 0 = 0.
    pub fn entropy_nats(&self) -> f64 {
        entropy_nats(&self.mass)
    }

    /// The smallest set of cells holding at least `level` of the mass (the highest-probability
    /// region), most probable first.
    pub fn credible_region(&self, level: f64) -> Vec<usize> {
        credible_region_of(&self.mass, level)
    }

    /// Whether `cell` is in `credible_region(level)`, without sorting: a cell is in the region when
    /// the cells ranked before it (more probable, or as probable with a lower index) hold less than
    /// `level`. (The sum runs in index order rather than rank order, which can matter only for a cell
    /// whose predecessors hold `level` to the last bit.)
    pub fn in_credible_region(&self, cell: usize, level: f64) -> bool {
        let m = self.mass[cell];
        let before: f64 = self
            .mass
            .iter()
            .enumerate()
            .filter(|&(i, &x)| x > m || (x == m && i < cell))
            .map(|(_, &x)| x)
            .sum();
        before < level
    }

    /// The radius of the smallest disc about `centre` holding at least `level` of the mass (cells
    /// counted by their centres): the "± r" of a point estimate.
    pub fn radius_containing_m(&self, centre: Ne, level: f64) -> f64 {
        let mut cells: Vec<(f64, f64)> =
            self.mass.iter().enumerate().map(|(i, &m)| (self.grid.centre(i).distance_m(centre), m)).collect();
        cells.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let mut acc = 0.0;
        for (d, m) in cells {
            acc += m;
            if acc >= level {
                return d;
            }
        }
        f64::INFINITY
    }

    pub fn summary(&self) -> BeliefSummary {
        let mut mean = Ne::default();
        for (i, &m) in self.mass.iter().enumerate() {
            mean = mean + self.grid.centre(i) * m;
        }
        let mut cov = [[0.0; 2]; 2];
        for (i, &m) in self.mass.iter().enumerate() {
            let d = self.grid.centre(i) - mean;
            cov[0][0] += m * d.north_m * d.north_m;
            cov[0][1] += m * d.north_m * d.east_m;
            cov[1][1] += m * d.east_m * d.east_m;
        }
        cov[1][0] = cov[0][1];
        let order = cells_by_mass(&self.mass);
        let area = |level: f64| region_len(&self.mass, &order, level) as f64 * self.grid.cell_area_m2();
        BeliefSummary {
            max_norm: self.max_norm(),
            max_cell_centre: self.grid.centre(self.argmax()),
            entropy_nats: self.entropy_nats(),
            mean,
            covariance_m2: cov,
            region50_area_m2: area(0.5),
            region95_area_m2: area(0.95),
        }
    }
}

/// Cell indices ordered by decreasing mass (ties by index, so the order is deterministic).
fn cells_by_mass(mass: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..mass.len()).collect();
    order.sort_unstable_by(|&a, &b| mass[b].total_cmp(&mass[a]).then(a.cmp(&b)));
    order
}

/// How many of the cells in `order` (most probable first) it takes to hold `level` of `mass`.
fn region_len(mass: &[f64], order: &[usize], level: f64) -> usize {
    let mut acc = 0.0;
    order
        .iter()
        .take_while(|&&i| {
            let below = acc < level;
            acc += mass[i];
            below
        })
        .count()
}

/// [`Belief::credible_region`] of a belief's masses held apart from it (the live map's copy): the
/// smallest set of cells holding at least `level`, most probable first.
pub fn credible_region_of(mass: &[f64], level: f64) -> Vec<usize> {
    let mut order = cells_by_mass(mass);
    order.truncate(region_len(mass, &order, level));
    order
}

/// The serialised form of a `Belief`, checked on the way in.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct BeliefData {
    grid: Grid,
    mass: Vec<f64>,
}

impl TryFrom<BeliefData> for Belief {
    type Error = String;
    fn try_from(d: BeliefData) -> Result<Self, String> {
        if d.mass.len() != d.grid.len() {
            return Err(format!("belief: {} masses for a grid of {} cells", d.mass.len(), d.grid.len()));
        }
        if let Some(bad) = d.mass.iter().find(|m| !(m.is_finite() && **m >= 0.0)) {
            return Err(format!("belief: a mass of {bad}, expected finite and >= 0"));
        }
        let total: f64 = d.mass.iter().sum();
        if (total - 1.0).abs() > 1e-6 {
            return Err(format!("belief: masses sum to {total}, expected 1"));
        }
        // Kept exactly as stored, so that a replay from a stored belief reproduces the same numbers.
        Ok(Belief { grid: d.grid, mass: d.mass })
    }
}

/// Shannon entropy of a probability vector in nats (0 log 0 = 0).
pub fn entropy_nats(p: &[f64]) -> f64 {
    -p.iter().filter(|&&x| x > 0.0).map(|&x| x * x.ln()).sum::<f64>()
}

/// Entropy of a Bernoulli(p) variable in nats.
pub fn binary_entropy_nats(p: f64) -> f64 {
    let term = |x: f64| if x > 0.0 { -x * x.ln() } else { 0.0 };
    term(p) + term(1.0 - p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Grid {
        Grid::square(20.0, 5.0).unwrap()
    }

    #[test]
    fn uniform_prior_statistics() {
        let b = Belief::uniform(grid());
        let s = b.summary();
        assert!((s.max_norm - 1.0 / 16.0).abs() < 1e-15);
        assert!((s.entropy_nats - 16f64.ln()).abs() < 1e-12);
        assert!((s.mean.north_m - 10.0).abs() < 1e-12 && (s.mean.east_m - 10.0).abs() < 1e-12);
        // Var of centres 2.5, 7.5, 12.5, 17.5 is 31.25 on each axis, no cross term.
        assert!((s.covariance_m2[0][0] - 31.25).abs() < 1e-9);
        assert!(s.covariance_m2[0][1].abs() < 1e-9);
        assert_eq!(s.region50_area_m2, 8.0 * 25.0);
        assert_eq!(s.region95_area_m2, 16.0 * 25.0);
    }

    #[test]
    fn update_is_bayes_rule() {
        let mut b = Belief::uniform(grid());
        let mut like = vec![1.0; 16];
        like[5] = 3.0;
        b.update(&like).unwrap();
        assert!((b.mass()[5] - 3.0 / 18.0).abs() < 1e-15);
        assert_eq!(b.argmax(), 5);
        assert_eq!(b.credible_region(0.1), vec![5]);
        for level in [0.05, 0.1, 0.3, 0.5, 0.9, 0.95, 1.0] {
            let region = b.credible_region(level);
            for cell in 0..b.mass().len() {
                assert_eq!(b.in_credible_region(cell, level), region.contains(&cell), "{level} {cell}");
            }
        }
    }

    #[test]
    fn contradiction_is_refused_and_belief_kept() {
        let mut b = Belief::uniform(grid());
        let mut like = vec![1.0; 16];
        like[3] = 5.0;
        b.update(&like).unwrap();
        let before = b.mass().to_vec();
        for nothing in [vec![0.0; 16], vec![f64::NAN; 16]] {
            assert_eq!(b.update(&nothing), Err(UpdateError::Degenerate));
            assert_eq!(b.mass(), &before[..]);
        }
    }

    #[test]
    fn a_ruled_out_cell_can_recover() {
        // A zero likelihood (μ = 0 and a wrong model) leaves the cell at the floor, not at zero.
        let mut b = Belief::uniform(grid());
        let mut like = vec![1.0; 16];
        like[3] = 0.0;
        b.update(&like).unwrap();
        assert_eq!(b.mass()[3], MASS_FLOOR);
        let mut favour = vec![1e-3; 16];
        favour[3] = 1.0;
        for _ in 0..80 {
            b.update(&favour).unwrap();
        }
        assert_eq!(b.argmax(), 3);
    }

    #[test]
    fn radius_containing_is_the_disc_that_holds_the_level() {
        let mut b = Belief::uniform(grid());
        let mut like = vec![1e-9; 16];
        // Half the mass in cell 5 (centre 7.5, 7.5), half in cell 6 (7.5, 12.5), 5 m apart.
        like[5] = 1.0;
        like[6] = 1.0;
        b.update(&like).unwrap();
        let centre = Ne::new(7.5, 7.5);
        assert_eq!(b.radius_containing_m(centre, 0.4), 0.0);
        assert!((b.radius_containing_m(centre, 0.95) - 5.0).abs() < 1e-12);
        assert!(b.radius_containing_m(centre, 1.0) > 10.0);
    }

    #[test]
    fn serialises_exactly_and_refuses_a_mismatch() {
        let mut b = Belief::uniform(grid());
        let mut like = vec![1.0; 16];
        like[7] = 2.5;
        b.update(&like).unwrap();
        let text = serde_json::to_string(&b).unwrap();
        assert_eq!(serde_json::from_str::<Belief>(&text).unwrap(), b);
        let short = serde_json::json!({ "grid": b.grid(), "mass": [1.0] });
        assert!(serde_json::from_value::<Belief>(short).unwrap_err().to_string().contains("1 masses"));
        let unnormalised = serde_json::json!({ "grid": b.grid(), "mass": vec![1.0; 16] });
        assert!(serde_json::from_value::<Belief>(unnormalised).unwrap_err().to_string().contains("sum"));
    }

    #[test]
    fn tiny_likelihoods_do_not_underflow_the_posterior() {
        let mut b = Belief::uniform(grid());
        let like: Vec<f64> = (0..16).map(|i| 1e-300 * (1.0 + i as f64)).collect();
        for _ in 0..10 {
            b.update(&like).unwrap();
        }
        let sum: f64 = b.mass().iter().sum();
        assert!((sum - 1.0).abs() < 1e-12);
    }
}
