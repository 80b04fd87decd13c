//! Whole hunts, the unit of every study: one trial of each of the paper's five table rows, and of the
//! product preset (`sim compare`'s default variant). Trials cycle through 64 seeds so the figure is an
//! average over hunts of different lengths, as in a study. Run: `cargo bench -p foxhunt-sim --bench trials`.
//! The whole `sim table --trials 1000` is timed from the CLI (README, "Benchmarks").

use criterion::{Criterion, criterion_group, criterion_main};
use foxhunt_core::{HuntConfig, Planner, Preset, SensorKind};
use foxhunt_sim::runner::draw_target;
use foxhunt_sim::{SimConfig, TrialStreams, TruthConfig, run_trial};

fn bench_config(c: &mut Criterion, name: &str, hunt: HuntConfig) {
    let scenario =
        SimConfig { hunt, truth: TruthConfig::default() }.validate().expect("a valid bench config");
    let mut trial = 0u64;
    c.bench_function(name, |b| {
        b.iter(|| {
            let mut streams = TrialStreams::new(1, trial % 64);
            trial += 1;
            let target = draw_target(&scenario, &mut streams.target);
            run_trial(&scenario, target, &mut streams, &mut ())
        })
    });
}

fn trials(c: &mut Criterion) {
    let paper = HuntConfig::preset(Preset::Paper);
    for (sensor, planner, name) in [
        (SensorKind::Fov, Planner::Greedy, "trial/paper fov greedy"),
        (SensorKind::Fov, Planner::Random, "trial/paper fov random"),
        (SensorKind::Ib, Planner::Greedy, "trial/paper ib greedy"),
        (SensorKind::Ib, Planner::Random, "trial/paper ib random"),
        (SensorKind::Rfb, Planner::Greedy, "trial/paper rfb greedy"),
    ] {
        bench_config(c, name, HuntConfig { sensor, planner, ..paper.clone() });
    }
    bench_config(c, "trial/product", HuntConfig::preset(Preset::Product));
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = trials
}
criterion_main!(benches);
