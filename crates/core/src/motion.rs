//! A transmitter that moves: the filter's prediction step (`HuntConfig::motion_sd_mps`).
//!
//! The motion model is a random walk: between two observations Δt apart the transmitter has moved by a
//! Gaussian of deviation `motion_sd_mps · √(Δt / 1 s)` on each axis, independently of where it was.
//! The prediction convolves the belief with that Gaussian before the next observation is folded in.
//! A walking animal keeps its heading for a while, which a random walk does not know; the deviation
//! is the user's (or a sweep's) margin for that, and `foxhunt sim compare --target-speed-mps` measures
//! whether it is enough.

use crate::belief::Belief;
use crate::normal::normal_cdf;

/// The prediction over one interval: a separable Gaussian kernel in cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Diffusion {
    /// Weights of moving k cells along one axis, k = −half..=half, summing to 1.
    kernel: Vec<f64>,
}

impl Diffusion {
    /// The kernel of a displacement of `sd_m` on each axis on cells of `cell_m`: the Gaussian's mass
    /// over each cell, seen from a point at a cell's centre, out to 4 deviations (at most `max_half`
    /// cells either way). A deviation far under a cell gives the identity, not a kernel that samples
    /// the Gaussian at centres and loses it.
    pub fn new(sd_m: f64, cell_m: f64, max_half: usize) -> Self {
        if !(sd_m > 0.0 && sd_m.is_finite()) {
            return Self { kernel: vec![1.0] };
        }
        let half = ((4.0 * sd_m / cell_m).ceil() as usize).min(max_half);
        let s = cell_m / sd_m;
        let mut kernel: Vec<f64> = (0..=2 * half)
            .map(|i| {
                let k = i as f64 - half as f64;
                normal_cdf((k + 0.5) * s) - normal_cdf((k - 0.5) * s)
            })
            .collect();
        let total: f64 = kernel.iter().sum();
        kernel.iter_mut().for_each(|w| *w /= total);
        Self { kernel }
    }

    /// The weights, k = −half..=half.
    pub fn kernel(&self) -> &[f64] {
        &self.kernel
    }

    /// Moves `belief` through one interval. The grid's edges reflect (mass that would leave comes
    /// back): the transmitter is taken to stay on the grid, which with the outside ring reaches 50 m
    /// beyond the area, and a uniform belief stays uniform. `scratch` is reused across calls.
    pub fn apply(&self, belief: &mut Belief, scratch: &mut Vec<f64>) {
        if self.kernel.len() == 1 {
            return;
        }
        let (n_north, n_east) = (belief.grid().n_north(), belief.grid().n_east());
        let half = self.kernel.len() / 2;
        let mass = belief.mass_mut();
        scratch.clear();
        scratch.resize(mass.len() + n_east + 2 * half, 0.0);
        let (blurred, padded) = scratch.split_at_mut(mass.len());
        // Along east, row by row, into `blurred`: each row copied once with its reflected margins, so
        // that every tap is one multiply-add over a contiguous run (which the compiler vectorises).
        for (row_in, row_out) in mass.chunks_exact(n_east).zip(blurred.chunks_exact_mut(n_east)) {
            for (j, p) in padded.iter_mut().enumerate() {
                *p = row_in[reflect(j as isize - half as isize, n_east)];
            }
            row_out.fill(0.0);
            for (i, w) in self.kernel.iter().enumerate() {
                for (o, p) in row_out.iter_mut().zip(&padded[i..i + n_east]) {
                    *o += w * p;
                }
            }
        }
        let scratch = &*blurred;
        // Along north, whole rows at a time, back into the belief.
        mass.fill(0.0);
        for r in 0..n_north {
            let out = &mut mass[r * n_east..(r + 1) * n_east];
            for (i, w) in self.kernel.iter().enumerate() {
                let from = reflect((r + i) as isize - half as isize, n_north);
                for (o, s) in out.iter_mut().zip(&scratch[from * n_east..(from + 1) * n_east]) {
                    *o += w * s;
                }
            }
        }
        belief.renormalise();
    }
}

/// Index `i` reflected into 0..n at the edges (−1 → 0, n → n − 1); valid for |overshoot| ≤ n.
fn reflect(i: isize, n: usize) -> usize {
    let n = n as isize;
    let j = if i < 0 {
        -i - 1
    } else if i >= n {
        2 * n - 1 - i
    } else {
        i
    };
    j.clamp(0, n - 1) as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Ne;
    use crate::grid::Grid;

    fn point_mass(grid: &Grid, at: usize) -> Belief {
        let weights = (0..grid.len()).map(|i| if i == at { 1.0 } else { 0.0 }).collect();
        Belief::from_weights(grid.clone(), weights).unwrap()
    }

    #[test]
    fn a_point_spreads_by_the_deviation_and_keeps_its_mass_and_centre() {
        let grid = Grid::new(Ne::new(0.0, 0.0), 101.0, 101.0, 1.0).unwrap();
        let centre = 50 * 101 + 50;
        let mut b = point_mass(&grid, centre);
        let mut scratch = Vec::new();
        // Two intervals of 3 m: 3√2 m in all, variance 18 m² per axis (plus the cell's own 1/12).
        let d = Diffusion::new(3.0, 1.0, 50);
        d.apply(&mut b, &mut scratch);
        d.apply(&mut b, &mut scratch);
        let s = b.summary();
        assert!((b.mass().iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((s.mean - grid.centre(centre)).norm_m() < 1e-9, "{:?}", s.mean);
        for var in [s.covariance_m2[0][0], s.covariance_m2[1][1]] {
            assert!((var - 18.0).abs() < 0.2, "variance {var}");
        }
        assert!(s.covariance_m2[0][1].abs() < 1e-9);
    }

    #[test]
    fn a_uniform_belief_stays_uniform_and_a_tiny_deviation_changes_nothing() {
        let grid = Grid::new(Ne::new(0.0, 0.0), 20.0, 30.0, 1.0).unwrap();
        let mut b = Belief::uniform(grid.clone());
        Diffusion::new(4.0, 1.0, 19).apply(&mut b, &mut Vec::new());
        assert!(b.mass().iter().all(|&m| (m * 600.0 - 1.0).abs() < 1e-12));
        let mut p = point_mass(&grid, 77);
        for sd in [0.0, 1e-6, f64::NAN, f64::INFINITY] {
            Diffusion::new(sd, 1.0, 19).apply(&mut p, &mut Vec::new());
            assert_eq!(p.mass()[77], 1.0, "sd {sd}");
        }
    }

    #[test]
    fn the_edge_reflects_mass_back_onto_the_grid() {
        let grid = Grid::new(Ne::new(0.0, 0.0), 10.0, 10.0, 1.0).unwrap();
        let mut b = point_mass(&grid, 0);
        // A kernel wider than the grid is cut to it, and still conserves the mass.
        Diffusion::new(30.0, 1.0, 9).apply(&mut b, &mut Vec::new());
        assert!((b.mass().iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(b.mass().iter().all(|&m| m > 0.0));
        // The corner keeps more than a cell far from it: the reflected half came back.
        assert!(b.mass()[0] > b.mass()[99]);
    }
}
