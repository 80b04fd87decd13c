//! Each model-hypothesis mitigation against the world it is for, paired with the filter that assumes
//! one model, at a trial count where the difference in the 95% region's coverage is more than three
//! standard errors of the paired difference. The 1000-trial figures are in the README's robustness
//! table (`foxhunt sim compare`).

use foxhunt_core::{Preset, SensorKind};
use foxhunt_sim::runner::TrialOutcome;
use foxhunt_sim::{Case, SimConfig, Study, StudyKind};

fn case(label: &str, config: SimConfig) -> Case {
    Case { label: label.into(), config, paper_s: None }
}

/// The per-trial outcomes of `cases` on the same targets and streams.
fn run(seed: u64, trials: u64, cases: Vec<Case>) -> Vec<Vec<TrialOutcome>> {
    let study = Study { kind: StudyKind::Compare, seed, trials, cases };
    let result = study.run(None, &|| {}).unwrap();
    result.records.into_iter().map(|r| r.into_iter().map(|t| t.outcome).collect()).collect()
}

/// Coverage of the 95% region in `a` and `b`, and the paired difference b − a in units of its
/// standard error.
fn coverage_gain(a: &[TrialOutcome], b: &[TrialOutcome]) -> (f64, f64, f64) {
    let n = a.len() as f64;
    let d: Vec<f64> = a
        .iter()
        .zip(b)
        .map(|(x, y)| f64::from(u8::from(y.in_cred95)) - f64::from(u8::from(x.in_cred95)))
        .collect();
    let mean = d.iter().sum::<f64>() / n;
    let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let cover = |o: &[TrialOutcome]| o.iter().filter(|t| t.in_cred95).count() as f64 / n;
    (cover(a), cover(b), mean / (var / n).sqrt())
}

fn product(f: impl FnOnce(&mut SimConfig)) -> SimConfig {
    let mut c = SimConfig::preset(Preset::Product);
    f(&mut c);
    c
}

#[test]
fn sigma_hypotheses_keep_a_noisier_world_honest() {
    // The world's σ is 8 dB where the model says 5: a filter sure of 5 dB covers the truth in about
    // half of the hunts (0.51 at 200 trials); weighing σ × {1, 1.6} brings it to 0.95.
    let fixed = product(|c| {
        c.truth.soft_sd_db = Some(8.0);
        c.hunt.sd_scale_hypotheses = Vec::new();
    });
    let weighed = product(|c| {
        c.truth.soft_sd_db = Some(8.0);
        c.hunt.sd_scale_hypotheses = vec![1.0, 1.6];
    });
    let r = run(5, 80, vec![case("fixed", fixed), case("weighed", weighed)]);
    let (before, after, z) = coverage_gain(&r[0], &r[1]);
    assert!(z > 3.0 && after >= 0.85 && before < 0.75, "coverage {before} -> {after}, {z:.1} se");
}

#[test]
fn mistake_rate_hypotheses_keep_a_worse_bit_honest() {
    // The cone model's true mistake rate is 0.2 where the model says 0.1 (0.69 coverage at 200
    // trials); weighing μ ∈ {0.1, 0.2, 0.3}: 0.995.
    let world = |c: &mut SimConfig| {
        c.hunt.sensor = SensorKind::Fov;
        c.truth.mistake_rate = Some(0.2);
    };
    let fixed = product(world);
    let weighed = product(|c| {
        world(c);
        c.hunt.mistake_rate_hypotheses = vec![0.1, 0.2, 0.3];
    });
    let r = run(5, 80, vec![case("fixed", fixed), case("weighed", weighed)]);
    let (before, after, z) = coverage_gain(&r[0], &r[1]);
    assert!(z > 3.0 && after >= 0.9, "coverage {before} -> {after}, {z:.1} se");
}

#[test]
fn rho_hypotheses_keep_correlated_noise_honest() {
    // AR(1) noise with ρ = 0.7 (0.80 coverage at 200 trials); weighing ρ ∈ {0, 0.5, 0.8} with the
    // innovation likelihood: 0.96.
    let fixed = product(|c| c.truth.noise_rho = 0.7);
    let weighed = product(|c| {
        c.truth.noise_rho = 0.7;
        c.hunt.rho_hypotheses = vec![0.0, 0.5, 0.8];
    });
    let r = run(5, 160, vec![case("fixed", fixed), case("weighed", weighed)]);
    let (before, after, z) = coverage_gain(&r[0], &r[1]);
    assert!(z > 3.0 && after >= 0.9, "coverage {before} -> {after}, {z:.1} se");
}
