//! The product preset's claims, at a sample size CI can afford: it beats the paper's configuration by
//! a wide margin on the same targets, its approach bonus is part of why, and its confidence is honest.
//! The 1000-trial figures are in the README (`foxhunt sim compare`).

use foxhunt_core::{Preset, SensorKind};
use foxhunt_sim::compare::compare;
use foxhunt_sim::{Case, SimConfig, Study};

fn case(label: &str, config: SimConfig) -> Case {
    Case { label: label.into(), config, paper_s: None }
}

#[test]
fn product_beats_the_paper_and_its_confidence_is_honest() {
    let product = SimConfig::preset(Preset::Product);
    let mut no_approach = product.clone();
    no_approach.hunt.approach_nats = 0.0;
    assert_eq!(product.hunt.sensor, SensorKind::Soft);
    let study = Study {
        kind: "compare".into(),
        seed: 7,
        trials: 80,
        cases: vec![
            case("product", product),
            case("paper", SimConfig::preset(Preset::Paper)),
            case("no-approach", no_approach),
        ],
    };
    let result = study.run(None, &|| {}).unwrap();
    let v = compare(&result);
    let (product, paper, no_approach) = (&v[0], &v[1], &v[2]);
    // Measured at 1000 trials: 20.2 s against the paper's 31; the paired difference here is about
    // 10 s with a standard error near 1 s.
    assert!(paper.diff_s > 5.0 * paper.diff_stderr_s && paper.diff_s > 6.0, "{paper:?}");
    // Without the approach bonus the same sensor and filter take ~3 s longer (se ~0.4 s here).
    assert!(no_approach.diff_s > 3.0 * no_approach.diff_stderr_s, "{no_approach:?}");
    // Honest: the reported max-norm matches the hit rate within sampling noise (se ≈ 0.055 at 80
    // trials), and the 95% region holds the truth about 95% of the time. The paper's filter, on the
    // same targets, claims ~0.59 and is right about a third of the time.
    assert!((product.hit_rate - product.mean_max_norm).abs() < 0.15, "{product:?}");
    assert!(product.cred95_coverage >= 0.88, "{product:?}");
    assert!(paper.mean_max_norm - paper.hit_rate > 0.1, "{paper:?}");
    assert_eq!(product.capped + product.outside, 0, "{product:?}");
}
