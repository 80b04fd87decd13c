//! Whether the radio hears the transmitter at all: the link budget (`HuntConfig::assumed_range_m`).
//!
//! A weak or intermittent transmitter is not heard on every tick. The radio reports no observation
//! when neither channel stands above its SNR margin (`sdr::observer`), and that silence says something:
//! a transmitter on the air and close would have been heard. The model:
//!
//! - On the air: a share `duty` of the ticks (a duty-cycled collar, a hiker's radio in bursts).
//! - Heard when on: the louder channel's SNR is at least the margin. The SNR falls with distance by
//!   `10 n log10(r)` (path-loss exponent n) and varies from tick to tick by a shadowing term,
//!   Gaussian of deviation `shadow_sd_db`, so P(heard | on, r) = Φ(−10 n log10(r / R) / σ_s), where R
//!   is the range at which it is heard half the time (`range_m`).
//!
//! The louder of two back-to-back directional antennas faces within 90° of any transmitter, so the
//! model takes the louder channel's gain as the same at every bearing; the shadowing term absorbs
//! what a real pattern leaves of that. A tick's likelihood is then P(heard | r) × P(reading | θ) for
//! a reading, and 1 − duty × P(heard | on, r) for a silence.

use crate::belief::binary_entropy_nats;
use crate::error::{ConfigError, positive};
use crate::geometry::Ne;
use crate::grid::Grid;
use crate::normal::normal_cdf;

/// Entries of the detection table over distance.
const TABLE_LEN: usize = 1 << 14;
/// Below this P(heard | on) the table ends and reads zero: z of −8.
const TAIL_Z: f64 = -8.0;

/// The least a reading's likelihood P(heard | on, r) may be: a link model a few dB off must not make
/// a reading heard where it says none can be impossible, which would refuse it.
pub const HEARD_FLOOR: f64 = 1e-4;

/// The filter's link model: when a transmitter at distance r is heard.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    range_m: f64,
    duty: f64,
    /// P(heard | on) at distance `k · step_m`, and the binary entropy of `duty` × it.
    heard: Vec<f64>,
    entropy_nats: Vec<f64>,
    step_m: f64,
}

impl Link {
    /// `range_m`: heard half the time when on; `exponent`: path-loss exponent n; `shadow_sd_db`:
    /// tick-to-tick deviation of the SNR; `duty`: share of ticks on the air.
    pub fn new(range_m: f64, exponent: f64, shadow_sd_db: f64, duty: f64) -> Result<Self, ConfigError> {
        let range_m = positive("assumed-range-m", range_m)?;
        if range_m > crate::grid::MAX_EXTENT_M {
            return Err(ConfigError::new(
                "assumed-range-m",
                format!("a range up to {} m", crate::grid::MAX_EXTENT_M),
                range_m,
            ));
        }
        if !(exponent.is_finite() && (1.0..=6.0).contains(&exponent)) {
            return Err(ConfigError::new("assumed-path-loss-exponent", "an exponent from 1 to 6", exponent));
        }
        if !(shadow_sd_db.is_finite() && (0.5..=20.0).contains(&shadow_sd_db)) {
            return Err(ConfigError::new(
                "assumed-shadow-sd-db",
                "a deviation from 0.5 to 20 dB",
                shadow_sd_db,
            ));
        }
        if !(duty > 0.0 && duty <= 1.0) {
            return Err(ConfigError::new("assumed-duty", "a share of ticks in (0, 1]", duty));
        }
        let slope = 10.0 * exponent / shadow_sd_db;
        // P(heard | on) = Φ(−slope · log10(r / R)); the table ends where that is Φ(TAIL_Z).
        let far_m = range_m * 10f64.powf(-TAIL_Z / slope);
        let step_m = far_m / (TABLE_LEN - 1) as f64;
        let heard: Vec<f64> = (0..TABLE_LEN)
            .map(|k| {
                let r_m = (k as f64 * step_m).max(1e-3);
                normal_cdf(-slope * (r_m / range_m).log10())
            })
            .collect();
        let entropy_nats = heard.iter().map(|&p| binary_entropy_nats(duty * p)).collect();
        Ok(Self { range_m, duty, heard, entropy_nats, step_m })
    }

    /// The distance at which it is heard half the time it is on, m.
    pub fn range_m(&self) -> f64 {
        self.range_m
    }

    pub fn duty(&self) -> f64 {
        self.duty
    }

    /// Table slot and weight of a distance; past the table's end, its last slot (zero).
    #[inline]
    fn slot(&self, distance_m: f64) -> (usize, f64) {
        let pos = distance_m / self.step_m;
        // Written so that a NaN distance lands past the end too.
        if pos.is_nan() || pos >= (TABLE_LEN - 1) as f64 {
            return (TABLE_LEN - 2, 1.0);
        }
        let k = pos as usize;
        (k, pos - k as f64)
    }

    #[inline]
    fn lerp(table: &[f64], (k, w): (usize, f64)) -> f64 {
        table[k] + w * (table[k + 1] - table[k])
    }

    /// P(heard | on) at `distance_m`.
    pub fn p_heard_when_on(&self, distance_m: f64) -> f64 {
        Self::lerp(&self.heard, self.slot(distance_m))
    }

    /// P(heard) at `distance_m`: the duty times the above.
    pub fn p_heard(&self, distance_m: f64) -> f64 {
        self.duty * self.p_heard_when_on(distance_m)
    }

    /// The likelihood, per cell of `grid`, of hearing the transmitter (`heard`) or not from `at`, up to
    /// a constant: duty · P(heard | on, r) for a reading (P never below `HEARD_FLOOR`), 1 − duty ·
    /// P(heard | on, r) for a silence. The duty is a constant factor on a reading, which leaves one
    /// belief where it was, but it is what weighs duty hypotheses against each other.
    pub fn likelihood(&self, at: Ne, heard: bool, grid: &Grid, out: &mut [f64]) {
        self.p_heard_when_on_per_cell(at, grid, out);
        self.factor_in_place(heard, out);
    }

    /// P(heard | on) from `at`, per cell of `grid`: what `likelihood` is made of, and all that
    /// depends on the range (links that differ only in duty share it).
    pub fn p_heard_when_on_per_cell(&self, at: Ne, grid: &Grid, out: &mut [f64]) {
        let ne = grid.n_east();
        for (row, &north_m) in grid.centres_north_m().iter().enumerate() {
            let dn = north_m - at.north_m;
            let cells = &mut out[row * ne..(row + 1) * ne];
            for (o, &east_m) in cells.iter_mut().zip(grid.centres_east_m()) {
                let de = east_m - at.east_m;
                *o = self.p_heard_when_on((dn * dn + de * de).sqrt());
            }
        }
    }

    /// Turns P(heard | on) per cell (`p_heard_when_on_per_cell`, of a link with this one's range) into
    /// this link's `likelihood` of hearing (`heard`) or not.
    pub fn factor_in_place(&self, heard: bool, p_on: &mut [f64]) {
        for p in p_on {
            *p = if heard { self.duty * p.max(HEARD_FLOOR) } else { 1.0 - self.duty * *p };
        }
    }

    /// What a tick at `at` tells of the transmitter through whether it is heard, on the belief
    /// `mass` over `grid`: the probability it is heard, and the mutual information of that bit,
    /// H(P̄) − E_b H(duty · P(heard | on, r)), nats. Cells under `neglect` of mass are skipped.
    pub fn heard_information(&self, at: Ne, grid: &Grid, mass: &[f64], neglect: f64) -> (f64, f64) {
        let ne = grid.n_east();
        let (mut p_bar, mut h_given) = (0.0, 0.0);
        for (row, &north_m) in grid.centres_north_m().iter().enumerate() {
            let dn = north_m - at.north_m;
            let masses = &mass[row * ne..(row + 1) * ne];
            for (&m, &east_m) in masses.iter().zip(grid.centres_east_m()) {
                if m < neglect {
                    continue;
                }
                let de = east_m - at.east_m;
                let s = self.slot((dn * dn + de * de).sqrt());
                p_bar += m * Self::lerp(&self.heard, s);
                h_given += m * Self::lerp(&self.entropy_nats, s);
            }
        }
        let p_heard = self.duty * p_bar;
        (p_heard, (binary_entropy_nats(p_heard) - h_given).max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heard_half_the_time_at_the_range_and_falling_with_distance_by_the_path_loss() {
        let link = Link::new(80.0, 2.0, 4.0, 0.3).unwrap();
        assert!((link.p_heard_when_on(80.0) - 0.5).abs() < 1e-3);
        // 160 m is 6.02 dB further down at n = 2: z = −6.02 / 4.
        let expect = normal_cdf(-20.0 * 2f64.log10() / 4.0);
        assert!((link.p_heard_when_on(160.0) - expect).abs() < 1e-3, "{}", link.p_heard_when_on(160.0));
        assert!(link.p_heard_when_on(1.0) > 0.999_999);
        assert!((link.p_heard(0.0) - 0.3).abs() < 1e-6);
        // Far past the table: Φ(−8), never NaN.
        for r in [1e6, f64::INFINITY, f64::NAN] {
            assert!(link.p_heard_when_on(r) < 1e-15, "{r}");
        }
        let mut last = 1.0;
        for k in 0..400 {
            let p = link.p_heard_when_on(k as f64);
            assert!(p <= last + 1e-12, "{k}");
            last = p;
        }
    }

    #[test]
    fn a_silence_weighs_near_cells_down_and_a_reading_weighs_them_up() {
        let grid = Grid::square(200.0, 5.0).unwrap();
        let link = Link::new(30.0, 2.0, 4.0, 0.5).unwrap();
        let at = grid.centre_of_area();
        let (mut silent, mut heard) = (vec![0.0; grid.len()], vec![0.0; grid.len()]);
        link.likelihood(at, false, &grid, &mut silent);
        link.likelihood(at, true, &grid, &mut heard);
        let near = grid.cell_of(at).unwrap();
        let far = 0;
        assert!(silent[near] < 0.51 && silent[near] > 0.5, "{}", silent[near]);
        assert!(silent[far] > 0.99 && heard[far] < 0.01);
        // A reading close by: on the air (half the ticks) and heard.
        assert!((heard[near] - 0.5).abs() < 0.005, "{}", heard[near]);
    }

    #[test]
    fn the_heard_bit_informs_most_where_the_belief_straddles_the_range() {
        let grid = Grid::square(200.0, 5.0).unwrap();
        let link = Link::new(30.0, 2.0, 4.0, 1.0).unwrap();
        let uniform = vec![1.0 / grid.len() as f64; grid.len()];
        let (p_centre, i_centre) = link.heard_information(grid.centre_of_area(), &grid, &uniform, 0.0);
        // From the centre: the area within hearing, ∫ 2πr P(heard | r) dr (all of it well inside the
        // square), over the square's. Shadowing makes that more than π 30²: far cells are heard at times.
        let (mut heard_m2, dr) = (0.0, 0.01);
        for k in 0..20_000 {
            let r = (k as f64 + 0.5) * dr;
            heard_m2 += 2.0 * std::f64::consts::PI * r * normal_cdf(-5.0 * (r / 30.0).log10()) * dr;
        }
        assert!((p_centre - heard_m2 / 40_000.0).abs() < 0.002, "{p_centre} vs {}", heard_m2 / 40_000.0);
        assert!(heard_m2 > std::f64::consts::PI * 900.0 * 1.2);
        assert!(i_centre > 0.0);
        // All the mass in one cell 5 km away: it is certainly not heard, and that says nothing.
        let mut far = vec![0.0; grid.len()];
        far[0] = 1.0;
        let (p, i) = link.heard_information(Ne::new(5000.0, 5000.0), &grid, &far, 0.0);
        assert!(p < 1e-12 && i < 1e-12, "{p} {i}");
        for bad in [(0.0, 2.0, 4.0, 1.0), (50.0, 0.5, 4.0, 1.0), (50.0, 2.0, 0.0, 1.0), (50.0, 2.0, 4.0, 0.0)]
        {
            assert!(Link::new(bad.0, bad.1, bad.2, bad.3).is_err(), "{bad:?}");
        }
    }
}
