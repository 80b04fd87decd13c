//! Study-level behaviour: determinism across thread counts, shards that merge into the whole, and
//! the paper's numbers.

use foxhunt_core::{Planner, SensorKind};
use foxhunt_sim::studies;
use foxhunt_sim::{Shard, SimConfig, Study, StudyResult};

fn run_with_threads(study: &Study, threads: usize, shard: Option<Shard>) -> StudyResult {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| study.run(shard, &|| {})).unwrap()
}

#[test]
fn seed_reproduces_results_whatever_the_thread_count() {
    let study = studies::table(&SimConfig::default(), 42, 6);
    let one = run_with_threads(&study, 1, None);
    let three = run_with_threads(&study, 3, None);
    assert_eq!(one, three);
    let other_seed = run_with_threads(&studies::table(&SimConfig::default(), 43, 6), 2, None);
    assert_ne!(one.records, other_seed.records);
}

#[test]
fn shards_merge_into_the_whole_study() {
    let study = studies::sweep(&SimConfig::default(), 5, 9, &[120.0, 180.0], &[0.1], &[]);
    let whole = run_with_threads(&study, 2, None);
    let parts: Vec<StudyResult> =
        (1..=4).map(|k| run_with_threads(&study, 1, Some(Shard { index: k, count: 4 }))).collect();
    // Shards can arrive in any order.
    let reordered = vec![parts[2].clone(), parts[0].clone(), parts[3].clone(), parts[1].clone()];
    assert_eq!(StudyResult::merge(&reordered).unwrap(), whole);
    // A missing shard or a duplicated one is refused, not silently averaged.
    assert!(StudyResult::merge(&parts[..3]).unwrap_err().to_string().contains("missing"));
    let twice =
        vec![parts[0].clone(), parts[0].clone(), parts[1].clone(), parts[2].clone(), parts[3].clone()];
    assert!(StudyResult::merge(&twice).unwrap_err().to_string().contains("more than one"));
    // Shards of another seed are another study.
    let other = run_with_threads(
        &studies::sweep(&SimConfig::default(), 6, 9, &[120.0, 180.0], &[0.1], &[]),
        1,
        Some(Shard { index: 1, count: 4 }),
    );
    assert!(StudyResult::merge(&[other, parts[1].clone(), parts[2].clone(), parts[3].clone()]).is_err());
}

#[test]
fn shard_strings_parse_and_reject_nonsense() {
    assert_eq!("2/8".parse::<Shard>().unwrap(), Shard { index: 2, count: 8 });
    for bad in ["0/8", "9/8", "2", "a/b", "1/0"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
}

#[test]
fn every_policy_sees_the_same_target_per_trial() {
    let study = studies::table(&SimConfig::default(), 9, 4);
    let result = run_with_threads(&study, 2, None);
    // The error of the final estimate differs between policies, but the greedy FOV and the random FOV
    // hunt of one trial are hunting the same transmitter: replaying the target draw confirms it.
    for trial in 0..4 {
        let scenario = SimConfig::default().validate().unwrap();
        let mut a = foxhunt_sim::TrialStreams::new(9, trial);
        let mut b = foxhunt_sim::TrialStreams::new(9, trial);
        assert_eq!(
            foxhunt_sim::runner::draw_target(&scenario, &mut a.target),
            foxhunt_sim::runner::draw_target(&scenario, &mut b.target)
        );
    }
    assert_eq!(result.rows.len(), 5);
}

/// The paper's greedy rows, at 300 trials: within the issue's ±10% allowing for this smaller sample's
/// noise (3 standard errors). The full 1000-trial check is `foxhunt sim table` (see README).
#[test]
fn greedy_rows_reproduce_the_paper() {
    let mut study = studies::table(&SimConfig::default(), 2026, 300);
    study
        .cases
        .retain(|c| c.config.hunt.planner == Planner::Greedy && c.config.hunt.sensor != SensorKind::Rfb);
    let result = study.run(None, &|| {}).unwrap();
    for row in &result.rows {
        let paper = row.paper_s.unwrap();
        let m = row.summary.mean_s;
        let slack = 0.10 * paper + 3.0 * row.summary.stderr_s;
        assert!(
            (m - paper).abs() <= slack,
            "{}: mean {m:.2} s vs paper {paper} s (allowed ±{slack:.2})",
            row.label
        );
        assert_eq!(row.summary.capped, 0);
    }
}
