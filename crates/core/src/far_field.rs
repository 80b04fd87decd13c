//! "The transmitter is far away, in this direction": the outermost layer of the outside ring, read as
//! directions instead of places.
//!
//! A transmitter beyond the ring has nowhere to go in a grid that ends there, and its readings are
//! then best explained by whatever cell happens to lie in the right direction at the time — often one
//! next to the vehicle, inside the area, which a run of readings can push over the threshold (issue
//! 14's trace: located 50–280 m off). The two-antenna sensors see only the bearing to a transmitter,
//! never its range, so a far transmitter is fully described by its direction, and the likelihood of a
//! direction θ does not depend on where the vehicle is: only on θ less the heading. Each cell of the
//! ring's outer layer stands for the direction from the area's centre through it; those cells hold a
//! share `far_prior_share` of the outside prior, and the verdict counts them as outside like the rest
//! of the ring. Everything else (planner, journal, map) sees ordinary cells at the ring's edge, which
//! is where a far transmitter is drawn.

use crate::belief::Belief;
use crate::error::ConfigError;
use crate::geometry::{Ne, Pose, atan2_deg};
use crate::grid::Grid;
use crate::sensor::{Observation, SensorModel};

/// The far-field cells of a filter grid and the direction each stands for.
#[derive(Debug, Clone, Default)]
pub struct FarField {
    cells: Vec<usize>,
    /// Unit vector, north and east, of each cell's direction from the area's centre.
    directions: Vec<Ne>,
}

impl FarField {
    /// The outermost layer of `grid` (the filter's grid with its ring), directions taken from
    /// `centre`.
    pub fn new(grid: &Grid, centre: Ne) -> Self {
        let (rows, cols) = (grid.n_north(), grid.n_east());
        let mut cells = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                if r == 0 || c == 0 || r + 1 == rows || c + 1 == cols {
                    cells.push(r * cols + c);
                }
            }
        }
        let directions = cells
            .iter()
            .map(|&i| {
                let d = grid.centre(i) - centre;
                Ne::unit(atan2_deg(d.east_m, d.north_m))
            })
            .collect();
        Self { cells, directions }
    }

    pub fn cells(&self) -> &[usize] {
        &self.cells
    }

    /// `prior` with the far cells holding `share` of the mass outside the area and the rest of the
    /// ring the remainder, each part spread evenly; the area's cells keep their mass.
    pub fn reweighted(&self, prior: &Belief, in_area: &[bool], share: f64) -> Result<Belief, ConfigError> {
        let mut far = vec![false; prior.mass().len()];
        for &i in &self.cells {
            far[i] = true;
        }
        let outside: f64 = prior.mass().iter().zip(in_area).filter(|&(_, &a)| !a).map(|(m, _)| m).sum();
        let ring_cells = in_area.iter().zip(&far).filter(|&(&a, &f)| !a && !f).count() as f64;
        let far_cells = self.cells.len() as f64;
        let weights = prior
            .mass()
            .iter()
            .zip(in_area.iter().zip(&far))
            .map(|(&m, (&a, &f))| match (a, f) {
                (true, _) => m,
                (false, true) => outside * share / far_cells,
                (false, false) => outside * (1.0 - share) / ring_cells.max(1.0),
            })
            .collect();
        Belief::from_weights(prior.grid().clone(), weights)
            .map_err(|_| ConfigError::new("far-prior-share", "a prior with mass in some cell", share))
    }

    /// The soft sensor's mean m(θ − heading) for each far cell, in place of its grid position's; no
    /// pose uncertainty there (a far direction is the same from anywhere near).
    pub fn set_means(&self, sensor: &SensorModel, pose: &Pose, means_db: &mut [f64], pose_var: &mut [f64]) {
        let SensorModel::Soft(soft) = sensor else {
            return;
        };
        for (&i, &u) in self.cells.iter().zip(&self.directions) {
            means_db[i] = soft.pattern().mean_db(atan2_deg(u.east_m, u.north_m) - pose.heading_deg);
            if let Some(v) = pose_var.get_mut(i) {
                *v = 0.0;
            }
        }
    }

    /// Each far cell's likelihood of `obs`, in place of its grid position's: the likelihood of a point
    /// a kilometre from the vehicle in the cell's direction, which for the two-antenna sensors
    /// depends on that direction alone. A bearing sensor's far cells keep their grid likelihood (its
    /// reading is absolute, and a ring edge is close enough for it).
    pub fn set_likelihood(&self, sensor: &SensorModel, pose: &Pose, obs: &Observation, out: &mut [f64]) {
        if !sensor.heading_matters() {
            return;
        }
        let probe = Grid::new(Ne::new(0.0, 0.0), 1.0, 1.0, 1.0).expect("a one-metre grid is valid");
        let mut one = [0.0];
        for (&i, &u) in self.cells.iter().zip(&self.directions) {
            // The one-cell grid's centre is (0.5, 0.5): the pose is placed so that it lies 1 km away
            // in direction u.
            let at = Pose::new(Ne::new(0.5 - 1000.0 * u.north_m, 0.5 - 1000.0 * u.east_m), pose.heading_deg);
            if sensor.likelihood(&at, obs, &probe, &mut one).is_ok() {
                out[i] = one[0];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_outer_layer_points_away_from_the_centre() {
        let grid = Grid::new(Ne::new(-10.0, -10.0), 40.0, 40.0, 10.0).unwrap();
        let far = FarField::new(&grid, Ne::new(10.0, 10.0));
        // 4 × 4 cells: 12 on the edge.
        assert_eq!(far.cells().len(), 12);
        // The north-east corner cell (row 3, col 3) points north-east.
        let k = far.cells().iter().position(|&i| i == 15).unwrap();
        let u = far.directions[k];
        assert!((u.north_m - u.east_m).abs() < 1e-3 && u.north_m > 0.7, "{u:?}");
    }
}
