//! The paper's field-of-view sensor: z = 1 when the front antenna is louder.
//!
//! With r = |wrap(β − h)| ∈ [0°, 180°] (β the bearing to the transmitter, h the heading):
//! P(z=1) = 1−μ for r ≤ α/2 (front cone), μ for r ≥ 180° − α/2 (rear cone), 0.5 between.
//!
//! Both cones are bounded by the same two lines through the vehicle, at h ± α/2. So a cell's cone is
//! decided by the signs of its offsets from those two lines (two dot products, no trigonometry per
//! cell), which is what makes the planner fast on a million cells. A cell exactly on a front-cone
//! edge counts as front, exactly on a rear-cone edge as rear, as the closed intervals above say; a
//! cell at the vehicle's own position counts as front.

use rand::Rng;

use crate::belief::binary_entropy_nats;
use crate::error::ConfigError;
use crate::geometry::{Ne, Pose};
use crate::grid::Grid;

/// Which part of the double cone a point lies in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConeRegion {
    Front,
    Rear,
    Between,
}

/// FOV sensor parameters (validated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FovSensor {
    cone_width_deg: f64,
    mistake_rate: f64,
}

/// The two cone-edge lines of a pose, as inward normals of the front cone: a point p is in the front
/// cone when n1·(p − x) ≥ 0 and n2·(p − x) ≥ 0, in the rear cone when both are ≤ 0.
#[derive(Debug, Clone, Copy)]
pub struct ConeEdges {
    origin: Ne,
    n1: Ne,
    n2: Ne,
}

impl ConeEdges {
    pub fn new(pose: &Pose, cone_width_deg: f64) -> Self {
        let half = 0.5 * cone_width_deg;
        Self {
            origin: pose.pos,
            n1: Ne::unit(pose.heading_deg + half - 90.0),
            n2: Ne::unit(pose.heading_deg - half + 90.0),
        }
    }

    pub fn region(&self, p: Ne) -> ConeRegion {
        let d = p - self.origin;
        classify(self.n1.dot(d), self.n2.dot(d))
    }

    /// Sums `mass` over the front and the rear cone, for cells centred on `grid`.
    pub fn front_rear_mass(&self, grid: &Grid, mass: &[f64]) -> (f64, f64) {
        let ne = grid.n_east();
        let east = grid.centres_east_m();
        let (mut front, mut rear) = (0.0, 0.0);
        for (row, &north_m) in grid.centres_north_m().iter().enumerate() {
            let dn = north_m - self.origin.north_m;
            // s = n·(c − x) = (n_n·dn − n_e·x_e) + n_e·c_e: a constant per row plus a term per column.
            let k1 = self.n1.north_m * dn - self.n1.east_m * self.origin.east_m;
            let k2 = self.n2.north_m * dn - self.n2.east_m * self.origin.east_m;
            let (e1, e2) = (self.n1.east_m, self.n2.east_m);
            let (f, r) = sum_row(&mass[row * ne..(row + 1) * ne], east, k1, e1, k2, e2);
            front += f;
            rear += r;
        }
        (front, rear)
    }

    /// Calls `f(index, region)` for every cell of `grid`, in index order: the plain reference the
    /// vectorised sums are tested against.
    #[cfg(test)]
    fn for_each_cell(&self, grid: &Grid, mut f: impl FnMut(usize, ConeRegion)) {
        let ne = grid.n_east();
        for (row, &north_m) in grid.centres_north_m().iter().enumerate() {
            let dn = north_m - self.origin.north_m;
            for (col, &east_m) in grid.centres_east_m().iter().enumerate() {
                let de = east_m - self.origin.east_m;
                let s1 = self.n1.north_m * dn + self.n1.east_m * de;
                let s2 = self.n2.north_m * dn + self.n2.east_m * de;
                f(row * ne + col, classify(s1, s2));
            }
        }
    }
}

fn classify(s1: f64, s2: f64) -> ConeRegion {
    if s1 >= 0.0 && s2 >= 0.0 {
        ConeRegion::Front
    } else if s1 <= 0.0 && s2 <= 0.0 {
        ConeRegion::Rear
    } else {
        ConeRegion::Between
    }
}

/// One row of the front/rear mass sums. Written with independent lanes so the compiler vectorises it;
/// the branch-free masks are the same tests as `classify`.
fn sum_row(mass: &[f64], east: &[f64], k1: f64, e1: f64, k2: f64, e2: f64) -> (f64, f64) {
    const LANES: usize = 8;
    let mut front = [0.0f64; LANES];
    let mut rear = [0.0f64; LANES];
    let mut mass_chunks = mass.chunks_exact(LANES);
    let mut east_chunks = east.chunks_exact(LANES);
    for (m, e) in (&mut mass_chunks).zip(&mut east_chunks) {
        for l in 0..LANES {
            let s1 = k1 + e1 * e[l];
            let s2 = k2 + e2 * e[l];
            let is_front = (s1 >= 0.0) & (s2 >= 0.0);
            let is_rear = (s1 <= 0.0) & (s2 <= 0.0) & !is_front;
            front[l] += if is_front { m[l] } else { 0.0 };
            rear[l] += if is_rear { m[l] } else { 0.0 };
        }
    }
    let (mut f, mut r) = (front.iter().sum::<f64>(), rear.iter().sum::<f64>());
    for (&m, &e) in mass_chunks.remainder().iter().zip(east_chunks.remainder()) {
        match classify(k1 + e1 * e, k2 + e2 * e) {
            ConeRegion::Front => f += m,
            ConeRegion::Rear => r += m,
            ConeRegion::Between => {}
        }
    }
    (f, r)
}

impl FovSensor {
    /// `cone_width_deg` α ∈ (0°, 180°], `mistake_rate` μ ∈ [0, 0.5).
    pub fn new(cone_width_deg: f64, mistake_rate: f64) -> Result<Self, ConfigError> {
        if !(cone_width_deg > 0.0 && cone_width_deg <= 180.0) {
            return Err(ConfigError::new(
                "cone-width-deg",
                "a cone width in (0, 180] degrees",
                cone_width_deg,
            ));
        }
        if !(0.0..0.5).contains(&mistake_rate) {
            return Err(ConfigError::new("mistake-rate", "a probability in [0, 0.5)", mistake_rate));
        }
        Ok(Self { cone_width_deg, mistake_rate })
    }

    /// The paper's sensor: α = 120°, μ = 0.1.
    pub fn paper() -> Self {
        Self { cone_width_deg: 120.0, mistake_rate: 0.1 }
    }

    pub fn cone_width_deg(&self) -> f64 {
        self.cone_width_deg
    }

    pub fn mistake_rate(&self) -> f64 {
        self.mistake_rate
    }

    pub fn edges(&self, pose: &Pose) -> ConeEdges {
        ConeEdges::new(pose, self.cone_width_deg)
    }

    /// P(z = 1) for a transmitter in `region`.
    pub fn p_front(&self, region: ConeRegion) -> f64 {
        match region {
            ConeRegion::Front => 1.0 - self.mistake_rate,
            ConeRegion::Rear => self.mistake_rate,
            ConeRegion::Between => 0.5,
        }
    }

    pub fn sample(&self, pose: &Pose, target: Ne, rng: &mut impl Rng) -> bool {
        let p = self.p_front(self.edges(pose).region(target));
        rng.random::<f64>() < p
    }

    /// Likelihood of `front_louder` for every cell. Branch-free per row, as in `sum_row`.
    pub fn likelihood(&self, pose: &Pose, front_louder: bool, grid: &Grid, out: &mut [f64]) {
        let mu = self.mistake_rate;
        let (l_front, l_rear) = if front_louder { (1.0 - mu, mu) } else { (mu, 1.0 - mu) };
        let edges = self.edges(pose);
        let ne = grid.n_east();
        let east = grid.centres_east_m();
        for (row, &north_m) in grid.centres_north_m().iter().enumerate() {
            let dn = north_m - edges.origin.north_m;
            let k1 = edges.n1.north_m * dn - edges.n1.east_m * edges.origin.east_m;
            let k2 = edges.n2.north_m * dn - edges.n2.east_m * edges.origin.east_m;
            let (e1, e2) = (edges.n1.east_m, edges.n2.east_m);
            for (o, &e) in out[row * ne..(row + 1) * ne].iter_mut().zip(east) {
                let s1 = k1 + e1 * e;
                let s2 = k2 + e2 * e;
                let is_front = (s1 >= 0.0) & (s2 >= 0.0);
                let is_rear = (s1 <= 0.0) & (s2 <= 0.0);
                *o = if is_front {
                    l_front
                } else if is_rear {
                    l_rear
                } else {
                    0.5
                };
            }
        }
    }

    /// Mutual information I(z; θ) of the next observation taken at `pose`, in nats.
    pub fn information_nats(&self, pose: &Pose, grid: &Grid, mass: &[f64]) -> f64 {
        let (front, rear) = self.edges(pose).front_rear_mass(grid, mass);
        let between = (1.0 - front - rear).max(0.0);
        let mu = self.mistake_rate;
        let p_one = (1.0 - mu) * front + mu * rear + 0.5 * between;
        let h_given_theta = (front + rear) * binary_entropy_nats(mu) + between * std::f64::consts::LN_2;
        (binary_entropy_nats(p_one) - h_given_theta).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn region_at(rel_deg: f64, alpha: f64) -> ConeRegion {
        let pose = Pose::new(Ne::new(0.0, 0.0), 0.0);
        FovSensor::new(alpha, 0.1).unwrap().edges(&pose).region(Ne::unit(rel_deg) * 30.0)
    }

    #[test]
    fn cone_edges() {
        let eps = 1e-7;
        assert_eq!(region_at(0.0, 120.0), ConeRegion::Front);
        assert_eq!(region_at(60.0 - eps, 120.0), ConeRegion::Front);
        assert_eq!(region_at(60.0 + eps, 120.0), ConeRegion::Between);
        assert_eq!(region_at(-60.0 + eps, 120.0), ConeRegion::Front);
        assert_eq!(region_at(-60.0 - eps, 120.0), ConeRegion::Between);
        assert_eq!(region_at(120.0 - eps, 120.0), ConeRegion::Between);
        assert_eq!(region_at(120.0 + eps, 120.0), ConeRegion::Rear);
        assert_eq!(region_at(180.0, 120.0), ConeRegion::Rear);
        assert_eq!(region_at(-120.0 - eps, 120.0), ConeRegion::Rear);
        // Narrow cones and the half-plane limit.
        assert_eq!(region_at(10.5, 20.0), ConeRegion::Between);
        assert_eq!(region_at(9.0, 20.0), ConeRegion::Front);
        assert_eq!(region_at(89.0, 180.0), ConeRegion::Front);
        assert_eq!(region_at(91.0, 180.0), ConeRegion::Rear);
    }

    #[test]
    fn cones_follow_heading_across_north() {
        let sensor = FovSensor::paper();
        for heading in [-179.999, -90.0, 0.0, 179.999, 180.0, 359.0] {
            let pose = Pose::new(Ne::new(5.0, -3.0), heading);
            for rel in [-170.0, -100.0, -50.0, 0.0, 50.0, 100.0, 170.0, 180.0] {
                let target = pose.pos + Ne::unit(heading + rel) * 40.0;
                let r = f64::abs(rel);
                let expected = if r <= 60.0 {
                    ConeRegion::Front
                } else if r >= 120.0 {
                    ConeRegion::Rear
                } else {
                    ConeRegion::Between
                };
                assert_eq!(sensor.edges(&pose).region(target), expected, "heading {heading} rel {rel}");
            }
        }
    }

    #[test]
    fn rejects_out_of_range_parameters() {
        assert_eq!(FovSensor::new(0.0, 0.1).unwrap_err().name, "cone-width-deg");
        assert_eq!(FovSensor::new(181.0, 0.1).unwrap_err().name, "cone-width-deg");
        assert_eq!(FovSensor::new(120.0, 0.5).unwrap_err().name, "mistake-rate");
        assert_eq!(FovSensor::new(120.0, -0.01).unwrap_err().name, "mistake-rate");
        assert!(FovSensor::new(180.0, 0.0).is_ok());
    }

    #[test]
    fn vectorised_sums_match_cell_by_cell_classification() {
        let grid = Grid::square(200.0, 5.0).unwrap();
        let mass: Vec<f64> = (0..grid.len()).map(|i| ((i * 7919) % 113) as f64 + 1.0).collect();
        for (n, e, h) in [(100.0, 100.0, 0.0), (3.3, 170.2, 33.0), (-20.0, 250.0, 271.5)] {
            let edges = FovSensor::paper().edges(&Pose::new(Ne::new(n, e), h));
            let (f, r) = edges.front_rear_mass(&grid, &mass);
            let (mut f2, mut r2) = (0.0, 0.0);
            edges.for_each_cell(&grid, |i, region| match region {
                ConeRegion::Front => f2 += mass[i],
                ConeRegion::Rear => r2 += mass[i],
                ConeRegion::Between => {}
            });
            assert!((f - f2).abs() < 1e-9 * f2.max(1.0) && (r - r2).abs() < 1e-9 * r2.max(1.0));
        }
    }
}
