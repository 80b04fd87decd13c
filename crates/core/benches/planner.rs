//! Speed of the hot loop: one greedy planning step (24 actions) and one belief update, on the paper's
//! 1600 cells and on a million (1 km² at 1 m); and one whole tick of the product configuration, in a
//! running hunt and on the prior (the slowest tick), over 200 m and 1 km. Run: `cargo bench -p foxhunt-core --bench planner`.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use foxhunt_core::sensor::{BearingLikelihood, BearingSensor, FovSensor};
use foxhunt_core::{
    ActionSet, Belief, Command, Decision, Grid, Hunt, HuntConfig, Ne, Observation, Planner, Pose, Preset,
    SensorModel,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn grids() -> Vec<(&'static str, Grid)> {
    vec![("1600 cells", Grid::square(200.0, 5.0).unwrap()), ("1M cells", Grid::square(1000.0, 1.0).unwrap())]
}

/// A belief shaped by a few observations, so the sums are not over a trivially uniform vector.
fn belief_for(grid: &Grid, sensor: &SensorModel) -> Belief {
    let mut belief = Belief::uniform(grid.clone());
    let mut like = vec![0.0; grid.len()];
    let c = grid.centre_of_area();
    for (i, z) in [true, false, true].into_iter().enumerate() {
        let pose = Pose::new(c + Ne::new(10.0 * i as f64, 0.0), 40.0 * i as f64);
        sensor.likelihood(&pose, &Observation::Fov { front_louder: z }, grid, &mut like).unwrap();
        belief.update(&like).unwrap();
    }
    belief
}

fn greedy_step(c: &mut Criterion) {
    let fov = SensorModel::Fov(FovSensor::paper());
    let actions = ActionSet::paper();
    let mut group = c.benchmark_group("greedy_step_fov_24_actions");
    for (name, grid) in grids() {
        let belief = belief_for(&grid, &fov);
        let pose = Pose::new(grid.centre_of_area(), 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        group.throughput(Throughput::Elements((grid.len() * actions.count()) as u64));
        group.bench_with_input(BenchmarkId::from_parameter(name), &belief, |b, belief| {
            b.iter(|| Planner::Greedy.choose(&Decision::new(belief, &pose, &fov, &actions, 1.0), &mut rng))
        });
    }
    group.finish();

    let ib = SensorModel::Bearing(BearingSensor::new(5.0, BearingLikelihood::Binned).unwrap());
    let grid = Grid::square(200.0, 5.0).unwrap();
    let belief = belief_for(&grid, &fov);
    let pose = Pose::new(grid.centre_of_area(), 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    c.bench_function("greedy_step_ib_24_actions/1600 cells", |b| {
        b.iter(|| Planner::Greedy.choose(&Decision::new(&belief, &pose, &ib, &actions, 1.0), &mut rng))
    });
}

fn belief_update(c: &mut Criterion) {
    let fov = SensorModel::Fov(FovSensor::paper());
    let mut group = c.benchmark_group("belief_update_fov");
    for (name, grid) in grids() {
        let mut belief = belief_for(&grid, &fov);
        let mut like = vec![0.0; grid.len()];
        let pose = Pose::new(grid.centre_of_area() + Ne::new(3.0, -7.0), 75.0);
        group.throughput(Throughput::Elements(grid.len() as u64));
        // Alternate the observation so the belief stays a realistic mix rather than collapsing.
        let mut front_louder = false;
        group.bench_function(name, |b| {
            b.iter(|| {
                front_louder = !front_louder;
                fov.likelihood(&pose, &Observation::Fov { front_louder }, &grid, &mut like).unwrap();
                belief.update(&like).unwrap();
            })
        });
    }
    group.finish();
}

/// One tick of the product configuration: a soft observation folded into the 4×4 sub-cell filter over
/// the 300 m grid (area plus the 50 m outside ring: 3600 cells, 57,600 fine cells), then the greedy
/// choice among 56 actions (8 directions × yaw 0, ±10, ±30, ±60°/s) with the approach bonus; and the
/// same with the moving transmitter's prediction step (`motion_sd_mps` 1.5: an 11-tap blur on each axis of both
/// hypotheses' fine beliefs every tick); and with the link model (`assumed_range_m` 80: every update
/// weighs the chance of hearing per fine cell, and the planner the information of hearing at each of
/// the 8 places the actions end).
fn product_tick(c: &mut Criterion) {
    // Threshold 1 and a cap it never reaches (time advances a second per iteration): the still hunt
    // never concludes, so every iteration plans. The moving one, held near one spot for minutes,
    // learns no range and at last calls its belief outside; it then starts over, about once in 700
    // iterations.
    let still = HuntConfig { threshold: 1.0, max_time_s: 1e12, ..HuntConfig::preset(Preset::Product) };
    let moving = HuntConfig { motion_sd_mps: 1.5, ..still.clone() };
    // The product before it weighed a residual channel offset (7 offsets under each σ).
    let calibrated = HuntConfig { offset_prior_sd_db: 0.0, ..still.clone() };
    // With a link model the product weighs the range × 3 and four duties; told the duty, the range only.
    let linked = HuntConfig { assumed_range_m: Some(80.0), ..still.clone() };
    let linked_duty_known = HuntConfig { assumed_duty_hypotheses: Vec::new(), ..linked.clone() };
    for (name, config) in [
        ("product_tick_soft_56_actions/3600 cells", still),
        ("product_tick_offset_known_soft_56_actions/3600 cells", calibrated),
        ("product_tick_moving_soft_56_actions/3600 cells", moving),
        ("product_tick_linked_soft_56_actions/3600 cells", linked),
        ("product_tick_linked_duty_known_soft_56_actions/3600 cells", linked_duty_known),
    ] {
        let prototype = Hunt::new(&config).unwrap();
        let mut hunt = prototype.clone();
        let soft = hunt.sensor().clone();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let target = Ne::new(160.0, 40.0);
        let mut pose = Pose::new(Ne::new(100.0, 100.0), 0.0);
        let mut t_s = 0.0;
        c.bench_function(name, |b| {
            b.iter(|| {
                t_s += 1.0;
                let obs = soft.sample(&pose, target, &mut rng);
                let Command::Move(action) = hunt.step(t_s, &pose, Some(&obs), &mut rng).command else {
                    (hunt, t_s) = (prototype.clone(), 0.0);
                    return;
                };
                let next = action.apply(&pose, 1.0);
                // Stay near the start so every iteration sees a similar, spread belief.
                pose = if next.pos.distance_m(Ne::new(100.0, 100.0)) > 30.0 {
                    Pose::new(Ne::new(100.0, 100.0), next.heading_deg)
                } else {
                    next
                };
            })
        });
    }
}

/// The slowest product ticks: the first of a hunt, on the prior (every cell has mass, so nothing is
/// skipped), over the preset's 200 m area and over 1 km × 1 km (48,400 cells, 774,400 fine cells).
fn product_first_tick(c: &mut Criterion) {
    let mut group = c.benchmark_group("product_first_tick");
    for area_m in [200.0, 1000.0] {
        let config = HuntConfig { area_m, ..HuntConfig::preset(Preset::Product) };
        let prototype = Hunt::new(&config).unwrap();
        let pose = prototype.start_pose();
        let target = pose.pos + Ne::new(60.0, -25.0);
        let mut world = ChaCha8Rng::seed_from_u64(2);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let name = format!("{area_m} m, {} cells", prototype.belief().grid().len());
        group.bench_function(name, |b| {
            b.iter_batched(
                || (prototype.clone(), prototype.sensor().sample(&pose, target, &mut world)),
                |(mut hunt, obs)| hunt.step(0.0, &pose, Some(&obs), &mut rng),
                criterion::BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

/// The prediction step alone: one fine belief of the product (240 × 240 fine cells of 1.25 m)
/// blurred by 1.5 m (11 taps each way).
fn motion_blur(c: &mut Criterion) {
    let grid = Grid::new(Ne::new(-50.0, -50.0), 300.0, 300.0, 1.25).unwrap();
    let mut belief = Belief::uniform(grid);
    let diffusion = foxhunt_core::motion::Diffusion::new(1.5, 1.25, 239);
    let mut scratch = Vec::new();
    c.bench_function("motion_blur/57600 fine cells", |b| {
        b.iter(|| diffusion.apply(&mut belief, &mut scratch))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = greedy_step, belief_update, product_tick, product_first_tick, motion_blur
}
criterion_main!(benches);
