//! Study-level behaviour: determinism across thread counts, shards that merge into the whole, and
//! the paper's numbers.

use foxhunt_core::{Planner, SensorKind};
use foxhunt_sim::paper::TableRow;
use foxhunt_sim::studies;
use foxhunt_sim::{Shard, SimConfig, Study, StudyResult};

fn run_with_threads(study: &Study, threads: usize, shard: Option<Shard>) -> StudyResult {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| study.run(shard, &|| {})).unwrap()
}

#[test]
fn seed_reproduces_results_whatever_the_thread_count() {
    let study = studies::table(&SimConfig::default(), 42, 6, &TableRow::ALL);
    let one = run_with_threads(&study, 1, None);
    let three = run_with_threads(&study, 3, None);
    assert_eq!(one, three);
    let other_seed = run_with_threads(&studies::table(&SimConfig::default(), 43, 6, &TableRow::ALL), 2, None);
    assert_ne!(one.records, other_seed.records);
}

#[test]
fn shards_merge_into_the_whole_study() {
    let study = studies::sweep(&SimConfig::default(), 5, 9, &[120.0, 180.0], &[0.1], &[]);
    let whole = run_with_threads(&study, 2, None);
    let parts: Vec<StudyResult> =
        (1..=4).map(|k| run_with_threads(&study, 1, Some(Shard::new(k, 4).unwrap()))).collect();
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
        Some(Shard::new(1, 4).unwrap()),
    );
    assert!(StudyResult::merge(&[other, parts[1].clone(), parts[2].clone(), parts[3].clone()]).is_err());
}

#[test]
fn shard_strings_parse_and_reject_nonsense() {
    assert_eq!("2/8".parse::<Shard>().unwrap(), Shard::new(2, 8).unwrap());
    for bad in ["0/8", "9/8", "2", "a/b", "1/0"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
}

#[test]
fn every_policy_sees_the_same_target_per_trial() {
    let study = studies::table(&SimConfig::default(), 9, 4, &TableRow::ALL);
    let result = run_with_threads(&study, 2, None);
    assert_eq!(result.records.len(), 5);
    // Every row's every trial recorded the transmitter it hunted: the one the trial's own target
    // stream draws, so all five policies of a trial hunted the same transmitter.
    let scenario = SimConfig::default().validate().unwrap();
    for (case, records) in study.cases.iter().zip(&result.records) {
        assert_eq!(records.len(), 4, "{}", case.label);
        for (trial, r) in records.iter().enumerate() {
            assert_eq!(r.trial, trial as u64);
            let mut streams = foxhunt_sim::TrialStreams::new(9, r.trial);
            let drawn = foxhunt_sim::runner::draw_target(&scenario, &mut streams.target);
            assert_eq!(r.outcome.target, drawn, "{} trial {trial}", case.label);
            assert_eq!(r.outcome.target, result.records[0][trial].outcome.target);
        }
    }
    // And the trials hunted different transmitters from one another.
    let targets: Vec<_> = result.records[0].iter().map(|r| r.outcome.target).collect();
    assert!(targets.windows(2).all(|w| w[0] != w[1]), "{targets:?}");
}

/// The paper's greedy rows, at 300 trials: within the issue's ±10% allowing for this smaller sample's
/// noise (3 standard errors). The full 1000-trial check is `foxhunt sim table` (see README).
#[test]
fn greedy_rows_reproduce_the_paper() {
    let rows: Vec<TableRow> = TableRow::ALL
        .into_iter()
        .filter(|r| r.planner() == Planner::Greedy && r.sensor() != SensorKind::Rfb)
        .collect();
    let study = studies::table(&SimConfig::default(), 2026, 300, &rows);
    let result = study.run(None, &|| {}).unwrap();
    for row in &result.rows {
        let paper = row.paper_s.unwrap();
        let m = row.summary.mean_s.unwrap();
        let slack = 0.10 * paper + 3.0 * row.summary.stderr_s.unwrap();
        assert!(
            (m - paper).abs() <= slack,
            "{}: mean {m:.2} s vs paper {paper} s (allowed ±{slack:.2})",
            row.label
        );
        assert_eq!(row.summary.capped, 0);
    }
}
