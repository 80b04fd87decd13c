//! Cost of one two-step decision (24 actions, the paper's FOV sensor) on the paper's 1600 cells, next
//! to greedy, and on a million cells (1 km² at 1 m): the full two-step, and what `choose` does there
//! (greedy fallback while the belief is spread, two-step on the planning box once it concentrates).
//! Run: `cargo bench -p foxhunt-core --bench two_step`.

use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use foxhunt_core::sensor::FovSensor;
use foxhunt_core::two_step::TwoStep;
use foxhunt_core::{ActionSet, Belief, Decision, Grid, Ne, Observation, Planner, Pose, SensorModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A belief shaped by `n` alternating observations from poses around the centre, so the sums are not
/// over a trivially uniform vector (the same shaping as `benches/planner.rs` for n = 3).
fn belief_for(grid: &Grid, sensor: &SensorModel, n: usize) -> Belief {
    let mut belief = Belief::uniform(grid.clone());
    let mut like = vec![0.0; grid.len()];
    let c = grid.centre_of_area();
    for i in 0..n {
        let pose = Pose::new(c + Ne::new(10.0 * (i % 3) as f64, 0.0), 40.0 * i as f64);
        let obs = Observation::Fov { front_louder: i % 3 != 1 };
        sensor.likelihood(&pose, &obs, grid, &mut like).unwrap();
        belief.update(&like).unwrap();
    }
    belief
}

/// A belief after `n` observations of a transmitter at (400, 620) m from random poses within 100 m of it.
fn observed_belief(grid: &Grid, sensor: &SensorModel, n: usize) -> Belief {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let target = Ne::new(400.0, 620.0);
    let mut belief = Belief::uniform(grid.clone());
    let mut like = vec![0.0; grid.len()];
    for _ in 0..n {
        let offset = Ne::new(rng.random_range(-100.0..100.0), rng.random_range(-100.0..100.0));
        let pose = Pose::new(target + offset, rng.random_range(0.0..360.0));
        let obs = sensor.sample(&pose, target, &mut rng);
        sensor.likelihood(&pose, &obs, grid, &mut like).unwrap();
        belief.update(&like).unwrap();
    }
    belief
}

fn paper_grid(c: &mut Criterion) {
    let fov = SensorModel::Fov(FovSensor::paper());
    let actions = ActionSet::paper();
    let grid = Grid::square(200.0, 5.0).unwrap();
    let belief = belief_for(&grid, &fov, 3);
    let pose = Pose::new(grid.centre_of_area(), 0.0);
    let mut group = c.benchmark_group("decision_fov_24_actions_1600_cells");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    group.bench_function("greedy", |b| {
        b.iter(|| Planner::Greedy.choose(&Decision::new(&belief, &pose, &fov, &actions, 1.0), &mut rng))
    });
    let mut planner = TwoStep::default();
    group.bench_function("two_step", |b| {
        b.iter(|| planner.choose(&Decision::new(&belief, &pose, &fov, &actions, 1.0)))
    });
    // What the lead's `Planner` gets if it builds the planner per decision (buffers allocated each time).
    group.bench_function("two_step_fresh", |b| {
        b.iter(|| TwoStep::default().choose(&Decision::new(&belief, &pose, &fov, &actions, 1.0)))
    });
    group.finish();
}

fn million_cells(c: &mut Criterion) {
    let fov = SensorModel::Fov(FovSensor::paper());
    let actions = ActionSet::paper();
    let grid = Grid::square(1000.0, 1.0).unwrap();
    let pose = Pose::new(grid.centre_of_area(), 0.0);
    let mut group = c.benchmark_group("decision_fov_24_actions_1M_cells");
    group.sample_size(10).measurement_time(Duration::from_secs(20)).warm_up_time(Duration::from_secs(1));
    let spread = belief_for(&grid, &fov, 3);
    let mut planner = TwoStep::default();
    group.bench_with_input(BenchmarkId::new("two_step_full", "spread"), &spread, |b, belief| {
        b.iter(|| planner.values(belief, &pose, &fov, &actions, 1.0).len())
    });
    group.bench_with_input(BenchmarkId::new("choose", "spread"), &spread, |b, belief| {
        b.iter(|| planner.choose(&Decision::new(belief, &pose, &fov, &actions, 1.0)))
    });
    // Late in a hunt: a belief concentrated by observations of a transmitter plans two-step on its box.
    let concentrated = observed_belief(&grid, &fov, 600);
    eprintln!("planning box of the concentrated belief: {} cells", TwoStep::planning_cells(&concentrated));
    group.bench_with_input(BenchmarkId::new("choose", "concentrated"), &concentrated, |b, belief| {
        b.iter(|| planner.choose(&Decision::new(belief, &pose, &fov, &actions, 1.0)))
    });
    group.bench_with_input(BenchmarkId::new("two_step_box", "concentrated"), &concentrated, |b, belief| {
        b.iter(|| planner.values(belief, &pose, &fov, &actions, 1.0).len())
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = paper_grid, million_cells
}
criterion_main!(benches);
