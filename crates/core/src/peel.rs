//! Two transmitters on one frequency: a check that the readings fit one, and the model that explains
//! a located one away so that the hunt can go on for the other ("peel").
//!
//! Each antenna receives both transmitters. The soft sensor's reading is then not the pattern's
//! difference m(b) at one bearing but
//!
//! d = 10 log10((a_f + ρ b_f) / (a_r + ρ b_r)),
//!
//! where a_f, a_r (b_f, b_r) are the front and rear antennas' received powers from the located
//! transmitter (the other one), ρ the other's power over the located one's. An antenna's gain is taken
//! as half the pattern's difference above (front) or below (rear) their common gain, g_f = +m/2 and
//! g_r = −m/2 dB: the one split that keeps the calibrated difference m(b) and, like the link model, the
//! same louder-channel gain at every bearing (calibration measures only the difference). Power falls
//! as r^−n (`HuntConfig::assumed_path_loss_exponent`). Both carriers are taken to share an FFT bin, so
//! a channel reads their power sum; the world where they do not (each channel's larger peak) is
//! measured as a mismatch.
//!
//! The check is a generalised likelihood ratio on the readings so far, against the best-fitting single
//! source (the located cell): how much the sum of squared standardised residuals falls when the best
//! second transmitter, anywhere on a coarse grid at any of the power ratios weighed, is added. Under
//! one transmitter the fall is what fitting noise with three free numbers buys; its threshold
//! (`HuntConfig::second_source_threshold`) was set from simulated single-source hunts (README).

use crate::geometry::{Ne, Pose};
use crate::grid::Grid;
use crate::sensor::Pattern;

/// A second transmitter is not looked for within this distance of the located one, m: nearer, the two
/// read as one (their cones overlap from anywhere but right above them).
pub const SEPARATION_M: f64 = 15.0;

/// One soft reading kept for the check and for the peel: where it was taken, the difference, and its
/// thermal variance (`Observation::Soft::noise_sd_db` squared).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    pub t_s: f64,
    pub pose: Pose,
    pub diff_db: f64,
    pub thermal_var_db2: f64,
}

/// A located transmitter explained away: the per-cell means of the difference with it on the air and
/// a second one in each cell, from one pose.
#[derive(Debug, Clone)]
pub struct Peeled {
    /// Where the located transmitter is.
    pub at: Ne,
    exponent: f64,
    /// Its front and rear received powers from the pose last prepared, linear, relative.
    first: (f64, f64),
    /// Per cell, a second transmitter's front and rear received powers at the located one's power.
    cells: Vec<(f64, f64)>,
}

/// (front, rear) received power, linear, of a transmitter at distance² `r2_m2` and pattern
/// difference `m_db`, relative to one at 1 m dead abeam.
#[inline]
fn channel_powers(r2_m2: f64, m_db: f64, exponent: f64) -> (f64, f64) {
    // r^−n = (r²)^(−n/2); the common n = 2 without a powf.
    let level = if exponent == 2.0 { 1.0 / r2_m2 } else { r2_m2.powf(-0.5 * exponent) };
    let half = (m_db * (std::f64::consts::LN_10 / 20.0)).exp();
    (level * half, level / half)
}

/// The difference, dB, with the located transmitter's (front, rear) powers `a` and a second one's `b`
/// of power ratio `rho` (linear).
#[inline]
fn pair_mean_db((fa, ra): (f64, f64), (fb, rb): (f64, f64), rho: f64) -> f64 {
    10.0 * ((fa + rho * fb) / (ra + rho * rb)).log10()
}

/// Squared distance, floored at 1 m² (a transmitter under the vehicle is not infinitely loud).
#[inline]
fn r2_m2(from: Ne, to: Ne) -> f64 {
    let (dn, de) = (to.north_m - from.north_m, to.east_m - from.east_m);
    (dn * dn + de * de).max(1.0)
}

impl Peeled {
    pub fn new(at: Ne, exponent: f64) -> Self {
        Self { at, exponent, first: (1.0, 1.0), cells: Vec::new() }
    }

    /// Readies the per-cell powers for a reading from `pose`, given every cell's m(b) from there
    /// (`SoftSensor::mean_db_per_cell`).
    pub fn prepare(&mut self, pattern: &Pattern, pose: &Pose, grid: &Grid, means_db: &[f64]) {
        self.first = channel_powers(
            r2_m2(pose.pos, self.at),
            pattern.mean_db(pose.relative_bearing_deg(self.at)),
            self.exponent,
        );
        self.cells.clear();
        let ne = grid.n_east();
        for (row, &north_m) in grid.centres_north_m().iter().enumerate() {
            for (col, &east_m) in grid.centres_east_m().iter().enumerate() {
                let r2 = r2_m2(pose.pos, Ne::new(north_m, east_m));
                self.cells.push(channel_powers(r2, means_db[row * ne + col], self.exponent));
            }
        }
    }

    /// The mean difference per cell with the second transmitter `second_db` louder than the located one
    /// (`None`: no second, the located one's m alone), from the pose last prepared.
    pub fn means_db(&self, second_db: Option<f64>, out: &mut [f64]) {
        let (fa, ra) = self.first;
        let Some(ratio_db) = second_db else {
            out.fill(10.0 * (fa / ra).log10());
            return;
        };
        let rho = 10f64.powf(ratio_db / 10.0);
        for (o, &b) in out.iter_mut().zip(&self.cells) {
            *o = pair_mean_db((fa, ra), b, rho);
        }
    }
}

/// The information of a reading from `pose` about a second transmitter beside the one at `at`: the
/// belief `mass` over the cells of `grid` given that there is a second, at each of `powers` (its power
/// over the located one's, linear, with weights summing to 1), under the peel's model. The single-source planner
/// would count readings near the located transmitter as informative about the second; they are
/// not, for the located one drowns it there, and this is what steers the vehicle away.
pub fn information_nats(
    soft: &crate::sensor::SoftSensor,
    pose: &Pose,
    at: Ne,
    exponent: f64,
    (grid, mass): (&Grid, &[f64]),
    powers: &[(f64, f64)],
    scratch: &mut PlanScratch,
) -> f64 {
    let pattern = soft.pattern();
    let a = channel_powers(r2_m2(pose.pos, at), pattern.mean_db(pose.relative_bearing_deg(at)), exponent);
    let floor = crate::sensor::pattern::support_floor(mass.len());
    let PlanScratch { means, masses, weight } = scratch;
    means.clear();
    masses.clear();
    for (i, &m) in mass.iter().enumerate() {
        if m < floor {
            continue;
        }
        let cell = grid.centre(i);
        let b =
            channel_powers(r2_m2(pose.pos, cell), pattern.mean_db(pose.relative_bearing_deg(cell)), exponent);
        for &(rho, w) in powers {
            means.push(pair_mean_db(a, b, rho));
            masses.push(m * w);
        }
    }
    soft.information_from_means(means, masses, weight)
}

/// Reusable buffers of `information_nats`.
#[derive(Debug, Clone, Default)]
pub struct PlanScratch {
    means: Vec<f64>,
    masses: Vec<f64>,
    weight: Vec<f64>,
}

/// The check's verdict on the readings so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondCheck {
    /// The fall in the sum of squared standardised residuals that the best second transmitter buys.
    pub statistic: f64,
    /// Where that second transmitter would be, and its power over the located one's, dB.
    pub best_at: Ne,
    pub best_power_db: f64,
    /// How many readings were weighed.
    pub readings: usize,
}

/// The check against one transmitter at `at`: `readings` (their calibrated offset removed, as they
/// come) under the model variance `var_db2` (σ², each reading's thermal variance added), a second
/// transmitter on the cells of `grid` at least `SEPARATION_M` from `at`, at each power ratio of
/// `powers_db`. `None` when there is nothing to weigh (no readings, no ratios, or no cell far enough).
pub fn check(
    pattern: &Pattern,
    readings: &[Reading],
    at: Ne,
    var_db2: f64,
    grid: &Grid,
    exponent: f64,
    powers_db: &[f64],
) -> Option<SecondCheck> {
    let cells: Vec<Ne> =
        (0..grid.len()).map(|i| grid.centre(i)).filter(|c| c.distance_m(at) >= SEPARATION_M).collect();
    if readings.is_empty() || powers_db.is_empty() || cells.is_empty() {
        return None;
    }
    let rhos: Vec<f64> = powers_db.iter().map(|p| 10f64.powf(p / 10.0)).collect();
    // Σ_t u_t²/v_t per (cell, ratio), accumulated reading by reading, and the single source's.
    let mut ssr = vec![0.0; cells.len() * rhos.len()];
    let mut ssr_one = 0.0;
    for r in readings {
        let inv_var = 1.0 / (var_db2 + r.thermal_var_db2);
        let y = r.diff_db;
        let m_a = pattern.mean_db(r.pose.relative_bearing_deg(at));
        let (fa, ra) = channel_powers(r2_m2(r.pose.pos, at), m_a, exponent);
        ssr_one += (y - m_a).powi(2) * inv_var;
        for (c, cell) in cells.iter().enumerate() {
            let m_b = pattern.mean_db(r.pose.relative_bearing_deg(*cell));
            let (fb, rb) = channel_powers(r2_m2(r.pose.pos, *cell), m_b, exponent);
            for (k, &rho) in rhos.iter().enumerate() {
                let u = y - pair_mean_db((fa, ra), (fb, rb), rho);
                ssr[c * rhos.len() + k] += u * u * inv_var;
            }
        }
    }
    let (best, &least) = ssr.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1))?;
    Some(SecondCheck {
        statistic: (ssr_one - least).max(0.0),
        best_at: cells[best / rhos.len()],
        best_power_db: powers_db[best % rhos.len()],
        readings: readings.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::antenna::default_model;

    fn pattern() -> Pattern {
        Pattern::new(&default_model(), Some(5.0)).unwrap()
    }

    #[test]
    fn without_a_second_the_means_are_the_located_ones_and_a_far_weak_second_changes_little() {
        let p = pattern();
        let grid = Grid::square(200.0, 10.0).unwrap();
        let pose = Pose::new(Ne::new(100.0, 100.0), 30.0);
        let at = Ne::new(120.0, 110.0);
        let mut m = vec![0.0; grid.len()];
        crate::sensor::SoftSensor::new(p.clone()).mean_db_per_cell(&pose, &grid, &mut m);
        let mut peeled = Peeled::new(at, 2.0);
        peeled.prepare(&p, &pose, &grid, &m);
        let mut out = vec![0.0; grid.len()];
        peeled.means_db(None, &mut out);
        let alone = p.mean_db(pose.relative_bearing_deg(at));
        assert!(out.iter().all(|&x| (x - alone).abs() < 1e-9));
        // A second 30 dB weaker changes the difference by well under a dB anywhere past 15 m.
        peeled.means_db(Some(-30.0), &mut out);
        for (i, &x) in out.iter().enumerate() {
            if grid.centre(i).distance_m(pose.pos) > 15.0 {
                assert!((x - alone).abs() < 0.5, "cell {i}: {x} vs {alone}");
            }
        }
        // A second much louder: the difference is its own m.
        peeled.means_db(Some(40.0), &mut out);
        let cell = grid.cell_of(Ne::new(40.0, 60.0)).unwrap();
        assert!((out[cell] - m[cell]).abs() < 0.1, "{} vs {}", out[cell], m[cell]);
    }

    #[test]
    fn equal_transmitters_on_either_side_cancel() {
        // One dead ahead, one dead astern, equally far: both channels read the same sum.
        let p = pattern();
        let pose = Pose::new(Ne::new(0.0, 0.0), 0.0);
        let (a, b) = (Ne::new(50.0, 0.0), Ne::new(-50.0, 0.0));
        let (fa, ra) = channel_powers(r2_m2(pose.pos, a), p.mean_db(0.0), 2.0);
        let (fb, rb) = channel_powers(r2_m2(pose.pos, b), p.mean_db(180.0), 2.0);
        let d = 10.0 * ((fa + fb) / (ra + rb)).log10();
        // m(0) and m(180) are not exact opposites in the shipped model (its even harmonics).
        let expect = 10.0
            * ((10f64.powf(p.mean_db(0.0) / 20.0) + 10f64.powf(p.mean_db(180.0) / 20.0))
                / (10f64.powf(-p.mean_db(0.0) / 20.0) + 10f64.powf(-p.mean_db(180.0) / 20.0)))
            .log10();
        assert!((d - expect).abs() < 1e-9 && d.abs() < 3.0, "{d}");
    }

    #[test]
    fn the_check_finds_a_second_transmitter_and_not_one_that_is_absent() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let p = pattern();
        let grid = Grid::square(200.0, 10.0).unwrap();
        let (a, b) = (Ne::new(40.0, 40.0), Ne::new(150.0, 140.0));
        let noise = Normal::new(0.0, 5.0).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        // Forty readings on a circle about the centre, turning.
        let poses: Vec<Pose> = (0..40)
            .map(|k| {
                let t = k as f64 * 0.3;
                Pose::new(Ne::new(100.0 + 30.0 * t.cos(), 100.0 + 30.0 * t.sin()), k as f64 * 47.0)
            })
            .collect();
        let reading = |pose: Pose, d: f64| Reading { t_s: 0.0, pose, diff_db: d, thermal_var_db2: 0.0 };
        let one: Vec<Reading> = poses
            .iter()
            .map(|&pose| reading(pose, p.mean_db(pose.relative_bearing_deg(a)) + noise.sample(&mut rng)))
            .collect();
        let mut peeled = Peeled::new(a, 2.0);
        let two: Vec<Reading> = poses
            .iter()
            .map(|&pose| {
                let lone = Grid::new(b, 1.0, 1.0, 1.0).unwrap();
                let mut m = vec![p.mean_db(pose.relative_bearing_deg(lone.centre(0)))];
                peeled.prepare(&p, &pose, &lone, &m.clone());
                peeled.means_db(Some(0.0), &mut m);
                reading(pose, m[0] + noise.sample(&mut rng))
            })
            .collect();
        let powers = [-6.0, 0.0, 6.0];
        let c1 = check(&p, &one, a, 25.0, &grid, 2.0, &powers).unwrap();
        let c2 = check(&p, &two, a, 25.0, &grid, 2.0, &powers).unwrap();
        assert!(c1.statistic < 20.0, "one transmitter: {c1:?}");
        assert!(c2.statistic > 40.0, "two: {c2:?}");
        assert!(c2.best_at.distance_m(b) < 40.0, "{c2:?}");
        assert_eq!(c2.readings, 40);
        assert!(check(&p, &[], a, 25.0, &grid, 2.0, &powers).is_none());
    }
}
