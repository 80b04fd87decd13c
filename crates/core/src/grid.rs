//! The search grid: a rectangle of square cells in the local frame, stored row-major with rows running
//! south to north and columns west to east.

use crate::error::{ConfigError, positive};
use crate::geometry::Ne;

/// The longest side a grid may have, m: far beyond any area a multirotor searches, and small enough
/// that cell arithmetic keeps its precision.
pub const MAX_EXTENT_M: f64 = 100_000.0;
/// The most cells along one side of a grid.
pub const MAX_CELLS_PER_SIDE: usize = 16_000;

/// A validated search grid. Cell `index = row * n_east + col`, row 0 at the south edge. It serialises
/// as its origin, cell size and cell counts, and is validated again when read back.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "GridSpec", into = "GridSpec")]
pub struct Grid {
    /// South-west corner of the search area.
    origin: Ne,
    cell_m: f64,
    n_north: usize,
    n_east: usize,
    /// Cell-centre coordinates along each axis, cached because every sensor sweep reads them.
    centres_north_m: Vec<f64>,
    centres_east_m: Vec<f64>,
}

impl Grid {
    /// A square area `area_m` on a side with its south-west corner at the origin.
    pub fn square(area_m: f64, cell_m: f64) -> Result<Self, ConfigError> {
        Self::new(Ne::default(), area_m, area_m, cell_m)
    }

    /// A `north_m` × `east_m` area with its south-west corner at `origin`, in cells of `cell_m`. The
    /// extents must be whole multiples of the cell size so that every cell is a full square, at most
    /// `MAX_EXTENT_M` and `MAX_CELLS_PER_SIDE` cells.
    pub fn new(origin: Ne, north_m: f64, east_m: f64, cell_m: f64) -> Result<Self, ConfigError> {
        let cell_m = positive("cell-m", cell_m)?;
        let extent = |extent_m: f64| -> Result<f64, ConfigError> {
            let extent_m = positive("area-m", extent_m)?;
            if extent_m > MAX_EXTENT_M {
                return Err(ConfigError::new(
                    "area-m",
                    format!("a side of at most {MAX_EXTENT_M} m"),
                    extent_m,
                ));
            }
            Ok(extent_m)
        };
        let north_m = extent(north_m)?;
        let east_m = extent(east_m)?;
        let cells = |extent_m: f64| -> Result<usize, ConfigError> {
            if cell_m > extent_m {
                return Err(ConfigError::new(
                    "cell-m",
                    format!("a cell no larger than the area ({extent_m} m)"),
                    cell_m,
                ));
            }
            let n = (extent_m / cell_m).round();
            // Counted before the divisor test: a cell too small for the area is the problem to name.
            if n > MAX_CELLS_PER_SIDE as f64 {
                return Err(ConfigError::new(
                    "cell-m",
                    format!(
                        "a cell of at least {} m (at most {MAX_CELLS_PER_SIDE} cells along a side of {extent_m} m)",
                        extent_m / MAX_CELLS_PER_SIDE as f64
                    ),
                    cell_m,
                ));
            }
            if (n * cell_m - extent_m).abs() > 1e-9 * extent_m {
                return Err(ConfigError::new(
                    "cell-m",
                    format!("a divisor of the area size {extent_m} m"),
                    cell_m,
                ));
            }
            Ok(n as usize)
        };
        let n_north = cells(north_m)?;
        let n_east = cells(east_m)?;
        let mut grid =
            Self { origin, cell_m, n_north, n_east, centres_north_m: Vec::new(), centres_east_m: Vec::new() };
        grid.cache_centres();
        Ok(grid)
    }

    fn cache_centres(&mut self) {
        let c = self.cell_m;
        self.centres_north_m =
            (0..self.n_north).map(|r| self.origin.north_m + (r as f64 + 0.5) * c).collect();
        self.centres_east_m = (0..self.n_east).map(|k| self.origin.east_m + (k as f64 + 0.5) * c).collect();
    }

    pub fn len(&self) -> usize {
        self.n_north * self.n_east
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    pub fn cell_area_m2(&self) -> f64 {
        self.cell_m * self.cell_m
    }

    pub fn n_north(&self) -> usize {
        self.n_north
    }

    pub fn n_east(&self) -> usize {
        self.n_east
    }

    pub fn origin(&self) -> Ne {
        self.origin
    }

    /// North-east corner of the area.
    pub fn far_corner(&self) -> Ne {
        self.origin + Ne::new(self.n_north as f64 * self.cell_m, self.n_east as f64 * self.cell_m)
    }

    pub fn centre_of_area(&self) -> Ne {
        let far = self.far_corner();
        Ne::new(0.5 * (self.origin.north_m + far.north_m), 0.5 * (self.origin.east_m + far.east_m))
    }

    /// Cell-centre north coordinates, one per row.
    pub fn centres_north_m(&self) -> &[f64] {
        &self.centres_north_m
    }

    /// Cell-centre east coordinates, one per column.
    pub fn centres_east_m(&self) -> &[f64] {
        &self.centres_east_m
    }

    pub fn centre(&self, index: usize) -> Ne {
        Ne::new(self.centres_north_m[index / self.n_east], self.centres_east_m[index % self.n_east])
    }

    /// The cell containing `p`, or `None` outside the area. Points on the north or east edge belong to
    /// the last row or column.
    pub fn cell_of(&self, p: Ne) -> Option<usize> {
        let row = ((p.north_m - self.origin.north_m) / self.cell_m).floor();
        let col = ((p.east_m - self.origin.east_m) / self.cell_m).floor();
        let clamp_edge = |i: f64, n: usize, coord: f64, lo: f64| -> Option<usize> {
            if i >= 0.0 && (i as usize) < n {
                Some(i as usize)
            } else if i as usize == n && (coord - lo - n as f64 * self.cell_m).abs() < 1e-9 {
                Some(n - 1)
            } else {
                None
            }
        };
        let r = clamp_edge(row, self.n_north, p.north_m, self.origin.north_m)?;
        let c = clamp_edge(col, self.n_east, p.east_m, self.origin.east_m)?;
        Some(r * self.n_east + c)
    }

    pub fn contains(&self, p: Ne) -> bool {
        self.cell_of(p).is_some()
    }
}

/// The serialised form of a `Grid`.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct GridSpec {
    origin: Ne,
    cell_m: f64,
    n_north: usize,
    n_east: usize,
}

impl From<Grid> for GridSpec {
    fn from(g: Grid) -> Self {
        Self { origin: g.origin, cell_m: g.cell_m, n_north: g.n_north, n_east: g.n_east }
    }
}

impl TryFrom<GridSpec> for Grid {
    type Error = ConfigError;
    fn try_from(s: GridSpec) -> Result<Self, ConfigError> {
        if !(s.origin.north_m.is_finite() && s.origin.east_m.is_finite()) {
            return Err(ConfigError::new("grid origin", "finite coordinates", format!("{:?}", s.origin)));
        }
        Grid::new(s.origin, s.n_north as f64 * s.cell_m, s.n_east as f64 * s.cell_m, s.cell_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_grid_has_1600_cells() {
        let g = Grid::square(200.0, 5.0).unwrap();
        assert_eq!(g.len(), 1600);
        assert_eq!(g.centre(0), Ne::new(2.5, 2.5));
        assert_eq!(g.centre(41), Ne::new(7.5, 7.5));
        assert_eq!(g.centre_of_area(), Ne::new(100.0, 100.0));
        assert_eq!(g.cell_of(Ne::new(7.4, 7.6)), Some(41));
        assert_eq!(g.cell_of(Ne::new(200.0, 200.0)), Some(1599));
        assert_eq!(g.cell_of(Ne::new(-0.1, 3.0)), None);
        assert_eq!(g.cell_of(Ne::new(3.0, 200.1)), None);
    }

    #[test]
    fn serialises_and_validates_on_the_way_back() {
        let g = Grid::new(Ne::new(-50.0, -50.0), 300.0, 300.0, 5.0).unwrap();
        let text = serde_json::to_string(&g).unwrap();
        assert_eq!(serde_json::from_str::<Grid>(&text).unwrap(), g);
        let bad = text.replace("\"cell_m\":5.0", "\"cell_m\":-5.0");
        assert!(serde_json::from_str::<Grid>(&bad).unwrap_err().to_string().contains("cell-m"));
    }

    #[test]
    fn invalid_sizes_name_the_option() {
        assert_eq!(Grid::square(-200.0, 5.0).unwrap_err().name, "area-m");
        assert_eq!(Grid::square(200.0, 0.0).unwrap_err().name, "cell-m");
        assert_eq!(Grid::square(200.0, 300.0).unwrap_err().name, "cell-m");
        assert_eq!(Grid::square(200.0, 3.0).unwrap_err().name, "cell-m");
        assert_eq!(Grid::square(f64::NAN, 5.0).unwrap_err().name, "area-m");
        // Too big an area is the area's fault, too small a cell the cell's.
        assert_eq!(Grid::square(1e30, 5.0).unwrap_err().name, "area-m");
        assert_eq!(Grid::square(f64::INFINITY, 5.0).unwrap_err().name, "area-m");
        assert_eq!(Grid::new(Ne::default(), 200.0, 1e30, 5.0).unwrap_err().name, "area-m");
        assert_eq!(Grid::square(200.0, 0.001).unwrap_err().name, "cell-m");
    }
}
