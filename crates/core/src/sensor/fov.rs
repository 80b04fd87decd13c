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

    /// The same cone edges from another vertex (the edge directions depend on the heading only).
    pub fn moved_to(self, origin: Ne) -> Self {
        Self { origin, ..self }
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

    /// `front_rear_mass` from running sums of the same masses: each cone meets a row of cells in one
    /// run (a cone is the intersection of two half-planes), found exactly by the same sign tests, so
    /// a row costs a few tests and subtractions instead of a pass over its cells. This is what makes
    /// greedy planning over a million cells fast; the sums agree with `front_rear_mass` to rounding.
    pub fn front_rear_mass_from_sums(&self, grid: &Grid, sums: &RowSums) -> (f64, f64) {
        debug_assert_eq!(sums.n_east, grid.n_east());
        let east = grid.centres_east_m();
        let (g1, g2) = (self.crossing(grid, self.n1), self.crossing(grid, self.n2));
        let (mut front, mut rear) = (0.0, 0.0);
        // Rows holding under ROW_NEGLECTED_MASS / rows each are left out (together at most
        // that much of the belief, a few 1e-9 nats); they are the far rows once the belief narrows.
        let floor = ROW_NEGLECTED_MASS / grid.n_north() as f64;
        for (row, &north_m) in grid.centres_north_m().iter().enumerate() {
            if sums.total(row) < floor {
                continue;
            }
            let dn = north_m - self.origin.north_m;
            // The same expressions as `front_rear_mass`, so every cell falls on the same side.
            let k1 = self.n1.north_m * dn - self.n1.east_m * self.origin.east_m;
            let k2 = self.n2.north_m * dn - self.n2.east_m * self.origin.east_m;
            let l1 = HalfLines::new(k1, self.n1.east_m, east, g1.at(row, east.len()));
            let l2 = HalfLines::new(k2, self.n2.east_m, east, g2.at(row, east.len()));
            // Front: s1 >= 0 and s2 >= 0. Rear: s1 <= 0 and s2 <= 0, less the cells that are both
            // (s1 = s2 = 0), which count as front.
            let f = l1.non_negative.meet(l2.non_negative);
            let r = l1.non_positive.meet(l2.non_positive);
            let both = f.meet(r);
            front += sums.run(row, f);
            rear += sums.run(row, r) - sums.run(row, both);
        }
        (front, rear)
    }

    /// Where the edge line with inward normal `n` crosses each row, in columns: a straight line in
    /// the row number, so one multiply-add per row guesses the boundary that the sign tests settle.
    fn crossing(&self, grid: &Grid, n: Ne) -> Crossing {
        // n·(c − x) = 0 on the line: east = x_e − n_n·(north − x_n) / n_e, then in columns from the
        // first centre. A near-zero n_e gives a huge or infinite guess, clamped to the row.
        let (east, cell) = (grid.centres_east_m()[0], grid.cell_m());
        let north0 = grid.centres_north_m()[0] - self.origin.north_m;
        let per_north = -n.north_m / n.east_m;
        Crossing { col0: (self.origin.east_m + per_north * north0 - east) / cell, per_row: per_north }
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

/// The belief mass the FOV planner may leave out, in whole rows (`front_rear_mass_from_sums`).
pub const ROW_NEGLECTED_MASS: f64 = 1e-9;

/// Per-row running sums of a belief's masses: `run` gives the mass of any run of cells in a row with
/// one subtraction. Built once per planning decision and shared by every candidate action.
#[derive(Debug, Clone, Default)]
pub struct RowSums {
    n_east: usize,
    /// Per row, `n_east + 1` partial sums starting at 0.
    sums: Vec<f64>,
}

impl RowSums {
    pub fn new(grid: &Grid, mass: &[f64]) -> Self {
        let ne = grid.n_east();
        let mut sums = vec![0.0; mass.len() + grid.n_north()];
        for (row, out) in mass.chunks_exact(ne).zip(sums.chunks_exact_mut(ne + 1)) {
            let mut acc = 0.0;
            for (o, &m) in out[1..].iter_mut().zip(row) {
                acc += m;
                *o = acc;
            }
        }
        Self { n_east: ne, sums }
    }

    /// The mass of row `row`.
    fn total(&self, row: usize) -> f64 {
        self.sums[row * (self.n_east + 1) + self.n_east]
    }

    /// The mass of the cells `run.start..run.end` of `row` (0 for an empty run).
    fn run(&self, row: usize, run: Run) -> f64 {
        if run.start >= run.end {
            return 0.0;
        }
        let base = row * (self.n_east + 1);
        self.sums[base + run.end] - self.sums[base + run.start]
    }
}

/// A run of columns `start..end` (empty when `start >= end`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Run {
    start: usize,
    end: usize,
}

impl Run {
    fn meet(self, other: Run) -> Run {
        Run { start: self.start.max(other.start), end: self.end.min(other.end) }
    }
}

/// A cone edge's crossing of the rows, in columns: `col0 + per_row · row` (a guess, see `HalfLines`).
#[derive(Debug, Clone, Copy)]
struct Crossing {
    col0: f64,
    per_row: f64,
}

impl Crossing {
    /// The guessed boundary column in row `row` of a row of `n` cells (far-off guesses end at a row
    /// end, NaN at its start; the sign tests walk from there).
    fn at(&self, row: usize, n: usize) -> usize {
        // The first column at or past the crossing: its ceiling, without libm's call, so the walk
        // from it usually takes no step and its branches are predictable.
        let x = (self.col0 + self.per_row * row as f64).clamp(0.0, n as f64);
        let c = x as usize;
        if (c as f64) < x { c + 1 } else { c }
    }
}

/// The columns of a row where s(c) = k + e·east[c] is ≥ 0 and where it is ≤ 0. s is monotone in c
/// (the centres increase, and rounding keeps the order), so each set is a run from one end of the
/// row; its boundary is walked to from `guess` by the sign test itself, so the guess affects only
/// the time it takes.
struct HalfLines {
    non_negative: Run,
    non_positive: Run,
}

impl HalfLines {
    // Inlined into the row loop: a call per edge per row was 8% of FOV planning.
    #[inline(always)]
    fn new(k: f64, e: f64, east: &[f64], guess: usize) -> Self {
        let n = east.len();
        let s = |c: usize| k + e * east[c];
        let all = Run { start: 0, end: n };
        let none = Run { start: 0, end: 0 };
        if e == 0.0 {
            let s0 = s(0);
            return Self {
                non_negative: if s0 >= 0.0 { all } else { none },
                non_positive: if s0 <= 0.0 { all } else { none },
            };
        }
        if e > 0.0 {
            // s rises: s >= 0 from the first c with s(c) >= 0; s <= 0 up to the first with s(c) > 0.
            let a = first_true(n, guess, |c| s(c) >= 0.0);
            // Only a cell exactly on the line (s = 0) is in both sets.
            let b = if a < n && s(a) <= 0.0 { first_true(n, a, |c| s(c) > 0.0) } else { a };
            Self { non_negative: Run { start: a, end: n }, non_positive: Run { start: 0, end: b } }
        } else {
            // s falls: s <= 0 from the first c with s(c) <= 0; s >= 0 up to the first with s(c) < 0.
            let a = first_true(n, guess, |c| s(c) <= 0.0);
            let b = if a < n && s(a) >= 0.0 { first_true(n, a, |c| s(c) < 0.0) } else { a };
            Self { non_negative: Run { start: 0, end: b }, non_positive: Run { start: a, end: n } }
        }
    }
}

/// The first c in 0..n where the monotone `pred` (false, then true) holds, or n; walked from `guess`.
fn first_true(n: usize, guess: usize, pred: impl Fn(usize) -> bool) -> usize {
    let mut c = guess.min(n);
    while c > 0 && pred(c - 1) {
        c -= 1;
    }
    while c < n && !pred(c) {
        c += 1;
    }
    c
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
        self.information_from_masses(self.edges(pose).front_rear_mass(grid, mass))
    }

    /// `information_nats` from running sums of the masses (`RowSums`), for many poses on one belief.
    pub fn information_from_sums(&self, edges: &ConeEdges, grid: &Grid, sums: &RowSums) -> f64 {
        self.information_from_masses(edges.front_rear_mass_from_sums(grid, sums))
    }

    /// I(z; θ) from the belief mass in the front and the rear cone.
    fn information_from_masses(&self, (front, rear): (f64, f64)) -> f64 {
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

    /// The runs found from the sign tests classify every cell as the per-cell sums do: the mass
    /// of each cone agrees to rounding for poses anywhere (inside, outside, on cell centres and
    /// edges), headings along the grid axes and cone edges along the rows and columns.
    #[test]
    fn running_sums_give_the_cell_by_cell_cone_masses() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for (area, cell) in [(200.0, 5.0), (35.0, 5.0), (5.0, 5.0), (120.0, 1.0)] {
            let grid = Grid::square(area, cell).unwrap();
            let mass: Vec<f64> = (0..grid.len()).map(|_| rng.random::<f64>()).collect();
            let sums = RowSums::new(&grid, &mass);
            for trial in 0..400 {
                let pos = match trial % 4 {
                    // A cell centre: cells on the cone edges exactly, and the vehicle's own cell.
                    0 => grid.centre(rng.random_range(0..grid.len())),
                    1 => Ne::new(rng.random_range(-50.0..area + 50.0), rng.random_range(-50.0..area + 50.0)),
                    2 => Ne::new(
                        rng.random_range(0..=40) as f64 * cell / 2.0,
                        rng.random_range(0..=40) as f64 * cell / 2.0,
                    ),
                    _ => Ne::new(1e5 * rng.random::<f64>(), -1e5 * rng.random::<f64>()),
                };
                let heading = if trial % 3 == 0 {
                    30.0 * rng.random_range(0..12) as f64
                } else {
                    rng.random_range(0.0..360.0)
                };
                let alpha = [120.0, 180.0, 60.0, 1.0][trial % 4];
                let edges = FovSensor::new(alpha, 0.1).unwrap().edges(&Pose::new(pos, heading));
                let (f, r) = edges.front_rear_mass_from_sums(&grid, &sums);
                // Against the planner's per-cell sums, whose sign expressions these share (the plain
                // `for_each_cell` rounds its own way on cells exactly on an edge).
                let (f2, r2) = edges.front_rear_mass(&grid, &mass);
                let tol = 1e-9 * mass.iter().sum::<f64>();
                assert!(
                    (f - f2).abs() < tol && (r - r2).abs() < tol,
                    "{pos:?} {heading} {alpha}: {f} {f2} {r} {r2}"
                );
            }
        }
    }
}
