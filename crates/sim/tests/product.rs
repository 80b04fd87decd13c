//! The product preset's claims, at a sample size CI can afford: it beats the paper's configuration by
//! a wide margin on the same targets, its approach bonus is part of why, and its confidence is honest.
//! The 1000-trial figures are in the README (`foxhunt sim compare`).

use foxhunt_core::{Preset, SensorKind, Verdict};
use foxhunt_sim::compare::compare;
use foxhunt_sim::runner::{TrialStreams, draw_target, run_trial};
use foxhunt_sim::{Case, SimConfig, Study, StudyKind};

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
        kind: StudyKind::Compare,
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
    let [paper_diff, paper_se, no_approach_diff, no_approach_se] =
        [paper.diff_s, paper.diff_stderr_s, no_approach.diff_s, no_approach.diff_stderr_s]
            .map(Option::unwrap);
    // Measured at 1000 trials: 20.2 s against the paper's 31; the paired difference here is about
    // 10 s with a standard error near 1 s.
    assert!(paper_diff > 5.0 * paper_se && paper_diff > 6.0, "{paper:?}");
    // Without the approach bonus the same sensor and filter take ~3 s longer (se ~0.4 s here).
    assert!(no_approach_diff > 3.0 * no_approach_se, "{no_approach:?}");
    // Honest: the reported max-norm is the probability that the most probable cell holds the
    // truth, so the hit rate over n trials is a binomial proportion about it with standard error
    // sqrt(p(1 − p) / n): at p ≈ 0.63 and n = 80, 0.054. The check allows two standard errors
    // (≈ 0.11, the 95% interval); 80 trials cannot support the 0.05 that the 1000-trial run in the
    // README shows (se 0.015 there).
    let n = product.summary.trials as f64;
    let binomial_se = |p: f64| (p * (1.0 - p) / n).sqrt();
    let (hit, claimed) = (product.summary.hit_rate.unwrap(), product.summary.mean_max_norm.unwrap());
    let tolerance = 2.0 * binomial_se(claimed);
    assert!(tolerance < 0.12, "the trial count gives a tolerance of {tolerance}");
    assert!((hit - claimed).abs() < tolerance, "{product:?}: |hit − max-norm| ≥ {tolerance:.3}");
    // The 95% region holds the truth about 95% of the time: its binomial se at 80 trials is 0.024,
    // and 0.88 is three of them below 0.95.
    assert!(product.summary.cred95_coverage.unwrap() >= 0.95 - 3.0 * binomial_se(0.95), "{product:?}");
    // The paper's filter, on the same targets, claims ~0.59 and is right about a third of the time:
    // overconfident by far more than two standard errors.
    let (paper_hit, paper_claimed) = (paper.summary.hit_rate.unwrap(), paper.summary.mean_max_norm.unwrap());
    assert!(paper_claimed - paper_hit > 2.0 * binomial_se(paper_claimed), "{paper:?}");
    assert_eq!(product.summary.capped + product.summary.outside, 0, "{product:?}");
}

/// Seed 31, trial 801: the belief closes in on a cell corner with the transmitter beside it. Planning
/// on the coarse cells' centres, the vehicle shuttled between two poses 5 m apart astride the corner
/// for 1419 s, every reading telling the two cell centres apart and the fine belief nothing; planning
/// on the fine belief once it has closed in, the hunt ends at 29 s. (This pins one trajectory; a
/// change to the product that moves it elsewhere makes the test pass without exercising the corner.)
#[test]
fn a_belief_pinched_at_a_cell_corner_does_not_trap_the_planner() {
    let scenario = SimConfig::preset(Preset::Product).validate().unwrap();
    let mut streams = TrialStreams::new(31, 801);
    let target = draw_target(&scenario, &mut streams.target);
    let out = run_trial(&scenario, target, &mut streams, &mut ());
    assert_eq!(out.verdict, Verdict::Located);
    assert!(out.time_s < 100.0, "took {} s", out.time_s);
    assert!(out.error_m < 5.0, "{} m off", out.error_m);
}

/// A claimed square at any sub-cell offset (`claim_squares`) against the grid's own cells: measured
/// at 1000 paired trials (README), 1.15 ± 0.07 s sooner at seed 1 and 1.40 ± 0.12 s at seed 7, hit
/// rate within 0.04 of the claimed mass. Here 120 trials, counted as a sign test (the hunts each
/// ends sooner), which one long hunt cannot swamp as it can the mean: in the product, whose contested
/// claims wait, one hunt of seed 5 that the cells end 60 s later takes the paired se from 0.2 s to 0.5 (squares
/// sooner in 53 hunts, later in 1).
#[test]
fn a_claimed_square_ends_the_hunt_sooner_and_stays_honest() {
    let mut squares = SimConfig::preset(Preset::Product);
    assert!(squares.hunt.claim_squares, "on in the product");
    // Measured before the channel-offset hypotheses were on, and without them here: they multiply the
    // filter's work by seven (tests/robust.rs has their own test).
    squares.hunt.offset_prior_sd_db = 0.0;
    let mut cells = squares.clone();
    cells.hunt.claim_squares = false;
    let study = Study {
        kind: StudyKind::Compare,
        seed: 5,
        trials: 120,
        cases: vec![case("squares", squares), case("cells", cells)],
    };
    let result = study.run(None, &|| {}).unwrap();
    let v = compare(&result);
    let (squares, cells) = (&v[0], &v[1]);
    let (diff, se) = (cells.diff_s.unwrap(), cells.diff_stderr_s.unwrap());
    assert!(diff > 0.5, "cells take {diff:.2} ± {se:.2} s longer: {cells:?}");
    // Under "no difference" each hunt that differs is as likely to end sooner as later.
    let time = |r: &foxhunt_sim::study::TrialRecord| r.outcome.time_s;
    let (mut sooner, mut later, mut widest_s) = (0.0, 0.0, 0.0_f64);
    for (s, c) in result.records[0].iter().zip(&result.records[1]) {
        widest_s = widest_s.max((time(c) - time(s)).abs());
        match time(s).partial_cmp(&time(c)) {
            Some(std::cmp::Ordering::Less) => sooner += 1.0,
            Some(std::cmp::Ordering::Greater) => later += 1.0,
            _ => {}
        }
    }
    let z = (sooner - later) / f64::sqrt(sooner + later);
    eprintln!(
        "squares sooner in {sooner} hunts, later in {later}: z {z:.1}; {diff:.2} ± {se:.2} s, widest {widest_s} s"
    );
    assert!(z > 3.0, "squares end sooner in {sooner} hunts, later in {later}: z {z:.1}");
    let n = squares.summary.trials as f64;
    let (hit, claimed) = (squares.summary.hit_rate.unwrap(), squares.summary.mean_max_norm.unwrap());
    let tolerance = 2.0 * (claimed * (1.0 - claimed) / n).sqrt();
    assert!((hit - claimed).abs() < tolerance, "{squares:?}: |hit − square mass| ≥ {tolerance:.3}");
    assert_eq!(squares.summary.outside, 0, "{squares:?}");
}
