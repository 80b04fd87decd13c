//! What a hunt with sub-cells claims: a square of one cell's side whose corner may sit on any
//! sub-cell, not only on the grid's own cells. A transmitter near a cell's corner spreads its belief
//! over four cells, none of which reaches the threshold long after the square about it has; pinning
//! the claim to the grid made the hunt fly on until one side won (README, "claim a square").

use serde::{Deserialize, Serialize};

use crate::{Belief, Ne};

/// A square `side_m` on a side about `centre`, holding `mass` of the belief.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Square {
    pub centre: Ne,
    pub side_m: f64,
    pub mass: f64,
}

impl Square {
    /// Cell `cell` of `belief`'s grid, with its mass.
    pub fn of_cell(belief: &Belief, cell: usize) -> Self {
        let grid = belief.grid();
        Self { centre: grid.centre(cell), side_m: grid.cell_m(), mass: belief.mass()[cell] }
    }

    /// Whether `at` is in the square, its edges included.
    pub fn contains(&self, at: Ne) -> bool {
        let half_m = self.side_m / 2.0;
        (at.north_m - self.centre.north_m).abs() <= half_m && (at.east_m - self.centre.east_m).abs() <= half_m
    }
}

/// The square of one cell of `coarse` on a side, its south-west corner on any sub-cell, that holds
/// the most of the mixture `Σ w · fine` (`fine`: beliefs on the grid `n` times finer than
/// `coarse`'s, which `coarse` aggregates, with their weights), among the squares that could hold at
/// least `at_least`: `None` when none could. A square overlaps at most 2 × 2 cells, so only such
/// blocks of `coarse` holding that much are searched (a few once the belief has closed in), each
/// with a summed-area table of its (2n)² sub-cells.
pub fn best_square(coarse: &Belief, fine: &[(&Belief, f64)], n: usize, at_least: f64) -> Option<Square> {
    let grid = coarse.grid();
    let (rows, cols) = (grid.n_north(), grid.n_east());
    if n < 2 || rows < 2 || cols < 2 || fine.is_empty() {
        return None;
    }
    let mass = coarse.mass();
    let (fine_cols, side) = (cols * n, 2 * n);
    let stride = side + 1;
    let mut window = vec![0.0; side * side];
    // sat[i][j]: the window's mass in its first i rows and j columns (row and column 0 stay 0).
    let mut sat = vec![0.0; stride * stride];
    // South-west sub-cell (fine row, fine column) and mass of the best square so far.
    let mut best: Option<(usize, usize, f64)> = None;
    for r in 0..rows - 1 {
        for c in 0..cols - 1 {
            let block = mass[r * cols + c]
                + mass[r * cols + c + 1]
                + mass[(r + 1) * cols + c]
                + mass[(r + 1) * cols + c + 1];
            if block < at_least || best.is_some_and(|(_, _, m)| block <= m) {
                continue;
            }
            window.fill(0.0);
            for &(belief, w) in fine {
                for (i, out) in window.chunks_exact_mut(side).enumerate() {
                    let start = (r * n + i) * fine_cols + c * n;
                    for (o, &m) in out.iter_mut().zip(&belief.mass()[start..start + side]) {
                        *o += w * m;
                    }
                }
            }
            for i in 0..side {
                for j in 0..side {
                    sat[(i + 1) * stride + j + 1] =
                        window[i * side + j] + sat[i * stride + j + 1] + sat[(i + 1) * stride + j]
                            - sat[i * stride + j];
                }
            }
            for a in 0..=n {
                for b in 0..=n {
                    let m =
                        sat[(a + n) * stride + b + n] - sat[a * stride + b + n] - sat[(a + n) * stride + b]
                            + sat[a * stride + b];
                    if best.is_none_or(|(_, _, top)| m > top) {
                        best = Some((r * n + a, c * n + b, m));
                    }
                }
            }
        }
    }
    let sub_m = grid.cell_m() / n as f64;
    let half = n as f64 / 2.0;
    best.filter(|&(_, _, m)| m >= at_least).map(|(row, col, m)| Square {
        centre: grid.origin() + Ne::new((row as f64 + half) * sub_m, (col as f64 + half) * sub_m),
        side_m: grid.cell_m(),
        mass: m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Grid;

    /// A coarse 4 × 4 grid of 5 m cells and its 4 × finer grid, with `weights` on the fine one.
    fn beliefs(weights: impl Fn(usize, usize) -> f64) -> (Belief, Belief) {
        let coarse = Grid::new(Ne::new(0.0, 0.0), 20.0, 20.0, 5.0).unwrap();
        let fine = Grid::new(Ne::new(0.0, 0.0), 20.0, 20.0, 1.25).unwrap();
        let w: Vec<f64> = (0..fine.len()).map(|i| weights(i / fine.n_east(), i % fine.n_east())).collect();
        let fine = Belief::from_weights(fine, w).unwrap();
        let mut agg = vec![0.0; coarse.len()];
        for (i, &m) in fine.mass().iter().enumerate() {
            let (r, c) = (i / 16 / 4, i % 16 / 4);
            agg[r * 4 + c] += m;
        }
        (Belief::from_weights(coarse, agg).unwrap(), fine)
    }

    #[test]
    fn a_transmitter_at_a_cell_corner_is_claimed_by_the_square_about_the_corner() {
        // All the mass in the 4 × 4 sub-cells about the corner at (10 m, 10 m): each coarse cell
        // holds a quarter, the square centred on the corner all of it.
        let (coarse, fine) =
            beliefs(|r, c| if (6..10).contains(&r) && (6..10).contains(&c) { 1.0 } else { 0.0 });
        assert!((coarse.max_norm() - 0.25).abs() < 1e-12);
        let s = best_square(&coarse, &[(&fine, 1.0)], 4, 0.5).unwrap();
        assert!((s.mass - 1.0).abs() < 1e-12, "{s:?}");
        assert_eq!((s.centre.north_m, s.centre.east_m, s.side_m), (10.0, 10.0, 5.0));
        assert!(s.contains(Ne::new(12.5, 7.5)) && !s.contains(Ne::new(12.6, 10.0)));
    }

    #[test]
    fn the_mixture_is_searched_and_blocks_that_cannot_reach_the_bar_are_not() {
        // Two fine beliefs weighted 0.75 / 0.25, each all in one sub-cell of a different cell.
        let (ca, a) = beliefs(|r, c| if (r, c) == (1, 1) { 1.0 } else { 0.0 });
        let (cb, b) = beliefs(|r, c| if (r, c) == (14, 14) { 1.0 } else { 0.0 });
        let mix: Vec<f64> = ca.mass().iter().zip(cb.mass()).map(|(x, y)| 0.75 * x + 0.25 * y).collect();
        let coarse = Belief::from_weights(ca.grid().clone(), mix).unwrap();
        let s = best_square(&coarse, &[(&a, 0.75), (&b, 0.25)], 4, 0.5).unwrap();
        assert!((s.mass - 0.75).abs() < 1e-12);
        assert!(s.contains(Ne::new(1.875, 1.875)));
        // Nothing can hold 0.8: no square, and sub-cells of 1 claim none either.
        assert_eq!(best_square(&coarse, &[(&a, 0.75), (&b, 0.25)], 4, 0.8), None);
        assert_eq!(best_square(&coarse, &[(&a, 0.75)], 1, 0.0), None);
    }
}
