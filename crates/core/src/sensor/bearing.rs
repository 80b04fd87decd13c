//! Bearing sensors: an absolute bearing to the transmitter with Gaussian noise. The instantaneous
//! bearing (IB) sensor gives one every tick; rotate-for-bearing (RFB) gives one per rotation in place.
//!
//! The filter sees the reading rounded into `BINS` bins of 10° (bin k covers [10k, 10k + 10)), and the
//! likelihood of a bin is the Gaussian mass of that bin about the cell's true bearing: that is what
//! reproduces the paper's IB and RFB numbers (the authors' simulator does the same). The exact
//! Gaussian density is an option (`BearingLikelihood::Density`).
//!
//! Planning uses the same 36 bins as outcomes, so the planner maximises exactly the information the
//! filter will receive; finer bins would add nothing the filter can use.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::error::{ConfigError, positive};
use crate::geometry::{Ne, atan2_deg, wrap_180, wrap_360};
use crate::grid::Grid;

/// Number of bearing bins in a full turn.
pub const BINS: usize = 36;
const BIN_DEG: f64 = 360.0 / BINS as f64;
/// Table resolution: steps across one bin for the precomputed bin masses.
const STEPS_PER_BIN: usize = 2000;

/// How a bearing reading is turned into a likelihood.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BearingLikelihood {
    /// Gaussian mass of the 10° bin holding the reading (the paper's simulator).
    #[default]
    Binned,
    /// Gaussian density of the reading itself.
    Density,
}

/// Bearing sensor with noise σ and a precomputed table of bin masses.
#[derive(Debug, Clone)]
pub struct BearingSensor {
    sd_deg: f64,
    mode: BearingLikelihood,
    table: BinTable,
}

impl PartialEq for BearingSensor {
    fn eq(&self, other: &Self) -> bool {
        self.sd_deg == other.sd_deg && self.mode == other.mode
    }
}

/// For a true bearing at offset δ ∈ [0, 10°) into its bin, the probability of each bin `j` bins away
/// (j ∈ −half..=half, wrapping around the circle) and the entropy of that outcome distribution.
#[derive(Debug, Clone)]
struct BinTable {
    half: usize,
    /// Row per step of δ (STEPS_PER_BIN + 1 rows), `2·half + 1` masses per row.
    masses: Vec<f64>,
    entropy_nats: Vec<f64>,
    /// P(reading in bin 0 | true bearing u) for u from `bin_zero_from_deg` in table steps: the same
    /// values as `mass(u, 0)` at the table's points, laid out along u so that the filter's
    /// likelihood, P(bin k | β) = P(bin 0 | β − 10k), is one interpolation per cell.
    bin_zero: Vec<f64>,
    bin_zero_from_deg: f64,
}

/// Steps per degree of the bin-mass tables (`STEPS_PER_BIN` across a 10° bin).
const STEPS_PER_DEG: f64 = STEPS_PER_BIN as f64 / BIN_DEG;

impl BinTable {
    fn new(sd_deg: f64) -> Self {
        // Bins further than 9σ from the true bearing carry less than 1e-18 and are left out.
        let half = (((9.0 * sd_deg) / BIN_DEG).ceil() as usize + 1).min(BINS / 2);
        let width = 2 * half + 1;
        let mut masses = Vec::with_capacity((STEPS_PER_BIN + 1) * width);
        let mut entropy_nats = Vec::with_capacity(STEPS_PER_BIN + 1);
        let cdf = |x_deg: f64| 0.5 * libm::erfc(-x_deg / (sd_deg * std::f64::consts::SQRT_2));
        for step in 0..=STEPS_PER_BIN {
            let delta = step as f64 * BIN_DEG / STEPS_PER_BIN as f64;
            let mut row = vec![0.0; width];
            for (slot, value) in row.iter_mut().enumerate() {
                let j = slot as f64 - half as f64;
                // Mass of bin j about a true bearing δ into bin 0, with the noise wrapped around the
                // circle: bins j and j ± 36 are the same bin.
                let lo = j * BIN_DEG - delta;
                let mut m = 0.0;
                for wrap in [-360.0, 0.0, 360.0] {
                    m += cdf(lo + BIN_DEG + wrap) - cdf(lo + wrap);
                }
                *value = m;
            }
            // `half` is capped at 18, and then the two end slots (j = ±18) are the same bin, each
            // already holding its full wrapped mass: keep j = +18, which is where `mass` looks.
            if width > BINS {
                row[0] = 0.0;
            }
            entropy_nats.push(crate::belief::entropy_nats(&row));
            masses.extend(row);
        }
        let mut table = Self { half, masses, entropy_nats, bin_zero: Vec::new(), bin_zero_from_deg: 0.0 };
        // Bin 0 has mass for true bearings from −10·half to 10·(half + 1) degrees (a whole turn at
        // most); the points are the mass table's own, so interpolating here gives what `mass` gives.
        let from_deg = -(half as f64) * BIN_DEG;
        let span_deg = ((2 * half + 1) as f64 * BIN_DEG).min(360.0);
        let points = (span_deg * STEPS_PER_DEG).round() as usize + 1;
        table.bin_zero = (0..points).map(|j| table.mass(from_deg + j as f64 / STEPS_PER_DEG, 0)).collect();
        table.bin_zero_from_deg = from_deg;
        table
    }

    /// `mass(bearing_deg, outcome_bin)` from the bin-0 table: the filter's per-cell lookup.
    #[inline]
    fn mass_by_rotation(&self, bearing_deg: f64, outcome_bin: usize) -> f64 {
        // The true bearing relative to the start of the outcome bin, in [−180, 180) for a bearing in
        // [0, 360).
        let u = bearing_deg - outcome_bin as f64 * BIN_DEG;
        let u = if u >= 180.0 {
            u - 360.0
        } else if u < -180.0 {
            u + 360.0
        } else {
            u
        };
        let pos = (u - self.bin_zero_from_deg) * STEPS_PER_DEG;
        let last = self.bin_zero.len() - 1;
        // Beyond the table the bin has no mass. (When it has mass all round, half = 18, the table
        // runs from −180° over the whole turn, so u is always on it.)
        if !(pos >= 0.0 && pos <= last as f64) {
            return 0.0;
        }
        self.bin_zero_at(pos)
    }

    #[inline]
    fn bin_zero_at(&self, pos: f64) -> f64 {
        let k = (pos as usize).min(self.bin_zero.len() - 2);
        let w = pos - k as f64;
        self.bin_zero[k] + w * (self.bin_zero[k + 1] - self.bin_zero[k])
    }

    fn width(&self) -> usize {
        2 * self.half + 1
    }

    /// Bin of the true bearing, the interpolation row and weight for δ.
    fn locate(bearing_deg: f64) -> (usize, usize, f64) {
        let b = wrap_360(bearing_deg);
        let bin = ((b / BIN_DEG) as usize).min(BINS - 1);
        let pos = (b - bin as f64 * BIN_DEG) / BIN_DEG * STEPS_PER_BIN as f64;
        let row = (pos as usize).min(STEPS_PER_BIN - 1);
        (bin, row, pos - row as f64)
    }

    /// Calls `f(bin, mass)` for every outcome bin with mass, given the true bearing.
    fn for_each_outcome(&self, bearing_deg: f64, mut f: impl FnMut(usize, f64)) {
        let (bin, row, w) = Self::locate(bearing_deg);
        let width = self.width();
        let a = &self.masses[row * width..(row + 1) * width];
        let b = &self.masses[(row + 1) * width..(row + 2) * width];
        for slot in 0..width {
            let m = a[slot] + w * (b[slot] - a[slot]);
            let out = (bin + BINS + slot - self.half) % BINS;
            f(out, m);
        }
    }

    /// Adds `weight` × the outcome distribution of `bearing_deg` into `ext`, an accumulator indexed by
    /// `bin + slot` (length `BINS + width`, folded onto the circle by `fold`), and returns the
    /// outcome entropy. One table lookup and no modulo per slot: this is the planner's inner loop.
    #[inline]
    fn accumulate(&self, bearing_deg: f64, weight: f64, ext: &mut [f64]) -> f64 {
        let (bin, row, w) = Self::locate(bearing_deg);
        let width = self.width();
        let a = &self.masses[row * width..(row + 1) * width];
        let b = &self.masses[(row + 1) * width..(row + 2) * width];
        let out = &mut ext[bin..bin + width];
        for ((o, &ma), &mb) in out.iter_mut().zip(a).zip(b) {
            *o += weight * (ma + w * (mb - ma));
        }
        self.entropy_nats[row] + w * (self.entropy_nats[row + 1] - self.entropy_nats[row])
    }

    /// Folds an `accumulate` buffer onto the 36 bins.
    fn fold(&self, ext: &[f64]) -> [f64; BINS] {
        let mut p = [0.0; BINS];
        for (k, &v) in ext.iter().enumerate() {
            p[(k + BINS - self.half) % BINS] += v;
        }
        p
    }

    fn distribution(&self, bearing_deg: f64) -> OutcomeDistribution {
        let (bin, _, _) = Self::locate(bearing_deg);
        let mut masses = Vec::with_capacity(self.width());
        self.for_each_outcome(bearing_deg, |_, m| masses.push(m));
        OutcomeDistribution {
            first_bin: (bin + BINS - self.half) % BINS,
            masses,
            entropy_nats: self.entropy(bearing_deg),
        }
    }

    fn mass(&self, bearing_deg: f64, outcome_bin: usize) -> f64 {
        let (bin, row, w) = Self::locate(bearing_deg);
        let offset = (outcome_bin + BINS - bin) % BINS;
        // Offsets above 18 are negative offsets around the circle.
        let j = if offset > BINS / 2 { offset as isize - BINS as isize } else { offset as isize };
        if j.unsigned_abs() > self.half {
            return 0.0;
        }
        let slot = (j + self.half as isize) as usize;
        let width = self.width();
        let a = self.masses[row * width + slot];
        let b = self.masses[(row + 1) * width + slot];
        a + w * (b - a)
    }

    fn entropy(&self, bearing_deg: f64) -> f64 {
        let (_, row, w) = Self::locate(bearing_deg);
        self.entropy_nats[row] + w * (self.entropy_nats[row + 1] - self.entropy_nats[row])
    }
}

/// The outcome distribution for one true bearing: `masses[j]` is the probability of bin
/// `(first_bin + j) % BINS`; `entropy_nats` its entropy.
#[derive(Debug, Clone, PartialEq)]
pub struct OutcomeDistribution {
    pub first_bin: usize,
    pub masses: Vec<f64>,
    pub entropy_nats: f64,
}

/// Cells holding less than this mass are skipped when the planner sums over cells: together they
/// change the information by less than 1e-9 nats even on a million cells.
pub const PLANNING_MASS_FLOOR: f64 = 1e-15;

/// The outcome bin of a bearing reading.
pub fn bin_of(bearing_deg: f64) -> usize {
    ((wrap_360(bearing_deg) / BIN_DEG) as usize).min(BINS - 1)
}

/// The representative reading of an outcome bin (its centre).
pub fn bin_centre_deg(bin: usize) -> f64 {
    (bin as f64 + 0.5) * BIN_DEG
}

impl BearingSensor {
    pub fn new(sd_deg: f64, mode: BearingLikelihood) -> Result<Self, ConfigError> {
        let sd_deg = positive("bearing-sd-deg", sd_deg)?;
        if sd_deg > 90.0 {
            return Err(ConfigError::new(
                "bearing-sd-deg",
                "a standard deviation in (0, 90] degrees",
                sd_deg,
            ));
        }
        Ok(Self { sd_deg, mode, table: BinTable::new(sd_deg) })
    }

    pub fn sd_deg(&self) -> f64 {
        self.sd_deg
    }

    pub fn mode(&self) -> BearingLikelihood {
        self.mode
    }

    /// A noisy reading in [0, 360).
    pub fn sample(&self, from: Ne, target: Ne, rng: &mut impl Rng) -> f64 {
        let noise = Normal::new(0.0, self.sd_deg).map(|n| n.sample(rng)).unwrap_or(0.0);
        wrap_360(from.bearing_deg_to(target) + noise)
    }

    /// Likelihood of `reading_deg` for every cell, observed from `from`.
    pub fn likelihood(&self, from: Ne, reading_deg: f64, grid: &Grid, out: &mut [f64]) {
        let bin = bin_of(reading_deg);
        let inv_var = 1.0 / (self.sd_deg * self.sd_deg);
        let ne = grid.n_east();
        for (row, &north_m) in grid.centres_north_m().iter().enumerate() {
            let dn = north_m - from.north_m;
            for (slot, &east_m) in out[row * ne..(row + 1) * ne].iter_mut().zip(grid.centres_east_m()) {
                let bearing = wrap_360(atan2_deg(east_m - from.east_m, dn));
                *slot = match self.mode {
                    BearingLikelihood::Binned => self.table.mass_by_rotation(bearing, bin),
                    BearingLikelihood::Density => {
                        let d = wrap_180(reading_deg - bearing);
                        (-0.5 * d * d * inv_var).exp()
                    }
                };
            }
        }
    }

    /// Probability of outcome bin `bin` for a transmitter at true bearing `bearing_deg`.
    pub fn bin_probability(&self, bearing_deg: f64, bin: usize) -> f64 {
        self.table.mass(bearing_deg, bin)
    }

    /// The outcome distribution for a transmitter at true bearing `bearing_deg`.
    pub fn outcome_distribution(&self, bearing_deg: f64) -> OutcomeDistribution {
        self.table.distribution(bearing_deg)
    }

    /// Mutual information of one binned reading taken at `from`, in nats. Cells with negligible mass
    /// are skipped (see `PLANNING_MASS_FLOOR`).
    pub fn information_nats(&self, from: Ne, grid: &Grid, mass: &[f64]) -> f64 {
        let mut ext = [0.0f64; 2 * BINS + 1];
        let mut h_given_theta = 0.0;
        let ne = grid.n_east();
        for (row, &north_m) in grid.centres_north_m().iter().enumerate() {
            let dn = north_m - from.north_m;
            let row_mass = &mass[row * ne..(row + 1) * ne];
            for (&east_m, &b) in grid.centres_east_m().iter().zip(row_mass) {
                if b < PLANNING_MASS_FLOOR {
                    continue;
                }
                let bearing = atan2_deg(east_m - from.east_m, dn);
                h_given_theta += b * self.table.accumulate(bearing, b, &mut ext);
            }
        }
        (crate::belief::entropy_nats(&self.table.fold(&ext)) - h_given_theta).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bin_masses_sum_to_one_and_peak_at_the_true_bin() {
        let s = BearingSensor::new(5.0, BearingLikelihood::Binned).unwrap();
        for bearing in [0.5, 4.9, 5.0, 123.4, 359.0] {
            let total: f64 = (0..BINS).map(|k| s.bin_probability(bearing, k)).sum();
            assert!((total - 1.0).abs() < 1e-6, "{bearing}: {total}");
            let best = (0..BINS)
                .max_by(|&a, &b| s.bin_probability(bearing, a).total_cmp(&s.bin_probability(bearing, b)));
            assert_eq!(best, Some(bin_of(bearing)));
        }
        // A true bearing at a bin's centre puts Φ(1) − Φ(−1) = 0.6827 in that bin.
        assert!((s.bin_probability(5.0, 0) - 0.682_689).abs() < 1e-5);
        // Wrap: just below 360 the mass spills into bin 0.
        assert!(s.bin_probability(359.0, 0) > 0.3);
    }

    #[test]
    fn wide_noise_wraps_around_the_circle() {
        let s = BearingSensor::new(90.0, BearingLikelihood::Binned).unwrap();
        let total: f64 = (0..BINS).map(|k| s.bin_probability(17.0, k)).sum();
        assert!((total - 1.0).abs() < 1e-6, "{total}");
    }

    #[test]
    fn the_rotated_bin_table_gives_the_bin_masses() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for sd in [0.5, 5.0, 20.0, 45.0, 90.0] {
            let s = BearingSensor::new(sd, BearingLikelihood::Binned).unwrap();
            for _ in 0..20_000 {
                let bearing = if rng.random::<f64>() < 0.1 {
                    rng.random_range(0..3600) as f64 / 10.0
                } else {
                    rng.random_range(0.0..360.0)
                };
                let bin = rng.random_range(0..BINS);
                let (a, b) = (s.table.mass_by_rotation(bearing, bin), s.table.mass(bearing, bin));
                assert!((a - b).abs() <= 1e-12, "sd {sd} bearing {bearing} bin {bin}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn rejects_bad_noise() {
        assert_eq!(BearingSensor::new(0.0, BearingLikelihood::Binned).unwrap_err().name, "bearing-sd-deg");
        assert_eq!(BearingSensor::new(120.0, BearingLikelihood::Binned).unwrap_err().name, "bearing-sd-deg");
    }
}
