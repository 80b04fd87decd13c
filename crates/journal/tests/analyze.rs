//! `analyze` on journals whose world is known: ticks written here through the writer, with the bits
//! and differences chosen (or drawn at a known rate), read back and scored; and the bad inputs.

use foxhunt_core::antenna::default_model;
use foxhunt_core::sensor::Pattern;
use foxhunt_core::{Command, HuntConfig, LatLon, LocalFrame, Ne, Observation, Pose};
use foxhunt_journal::analyze::{self, AnalyzeError};
use foxhunt_journal::{
    BeliefStats, End, Header, Journal, JournalWriter, Origin, Radio, Record, SCHEMA, Source, Tick, Truth,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TX: Ne = Ne { north_m: 100.0, east_m: 120.0 };

fn header(truth: Option<Truth>, origin: Option<Origin>) -> Header {
    let hunt = HuntConfig::default();
    Header {
        schema: SCHEMA,
        source: Source::Sim,
        foxhunt_version: "test".into(),
        git_commit: None,
        created_utc: "2026-12-16T00:00:00Z".into(),
        antenna_model: hunt.antenna_model(),
        hunt,
        seed: 1,
        origin,
        truth,
        radio: None,
        snapshot_every: 5,
    }
}

fn truth() -> Option<Truth> {
    Some(Truth { tx_ne: TX, mistake_rate: None, soft_sd_db: None, second_tx_ne: None })
}

/// A pose 40 m from the transmitter that sees it at relative bearing `rel_deg`.
fn pose_seeing(rel_deg: f64, around_deg: f64) -> Pose {
    let pos = TX + Ne::unit(around_deg) * 40.0;
    Pose::new(pos, pos.bearing_deg_to(TX) - rel_deg)
}

fn tick(n: u64, pose: Pose, observation: Option<Observation>, radio_diff_db: Option<f64>) -> Tick {
    Tick {
        tick: n,
        t_s: (n + 1) as f64,
        pose,
        lat_deg: None,
        lon_deg: None,
        radio: radio_diff_db.map(|d| Radio {
            front_db: None,
            rear_db: None,
            diff_db: Some(d),
            snr_db: None,
            pulse_frames: None,
            reason: None,
            out_of_band: None,
        }),
        observation,
        refused: None,
        verdict: None,
        command: Command::Hold,
        belief: BeliefStats {
            max_norm: 0.1,
            entropy_nats: 1.0,
            estimate: Ne::new(103.0, 124.0),
            region95_area_m2: 100.0,
            radius95_m: 10.0,
        },
        mode: None,
        filter: Default::default(),
    }
}

fn write(dir: &std::path::Path, header: &Header, ticks: Vec<Tick>, end: Option<Ne>) -> Journal {
    let mut w = JournalWriter::create(dir, header).unwrap();
    let last_t = ticks.last().map_or(0.0, |t| t.t_s);
    for t in ticks {
        w.write(Record::Tick(Box::new(t))).unwrap();
    }
    if let Some(estimate) = end {
        let belief = BeliefStats {
            max_norm: 0.6,
            entropy_nats: 0.5,
            estimate,
            region95_area_m2: 50.0,
            radius95_m: 5.0,
        };
        w.write(Record::End(End {
            t_s: last_t,
            end: "located".into(),
            belief,
            lat_deg: None,
            lon_deg: None,
            claim: None,
            second: None,
        }))
        .unwrap();
    }
    Journal::read(dir).unwrap()
}

/// Bits in a cone world of mistake rate `mu`, drawn: (ticks, wrong in cones, in cones, z=1 between,
/// between), the counts taken by the plain rule |b| ≤ 60°, ≥ 120°.
fn cone_world(mu: f64, n: u64, seed: u64) -> (Vec<Tick>, u64, u64, u64, u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut wrong, mut cones, mut front, mut between) = (0, 0, 0, 0);
    let ticks = (0..n)
        .map(|k| {
            // Bearings off the cone edges by at least 0.5°, so the rule and the dot products agree.
            let rel: f64 = rng.random_range(-179.0..179.0);
            let rel = if ((rel.abs() - 60.0).abs()) < 0.5 || ((rel.abs() - 120.0).abs()) < 0.5 {
                rel + 2.0
            } else {
                rel
            };
            let r = rel.abs();
            let front_louder = if r <= 60.0 || r >= 120.0 {
                let mistake = rng.random::<f64>() < mu;
                cones += 1;
                wrong += u64::from(mistake);
                (r <= 60.0) != mistake
            } else {
                between += 1;
                let z = rng.random::<bool>();
                front += u64::from(z);
                z
            };
            let pose = pose_seeing(rel, rng.random_range(0.0..360.0));
            tick(k, pose, Some(Observation::Fov { front_louder }), None)
        })
        .collect();
    (ticks, wrong, cones, front, between)
}

#[test]
fn the_cone_counts_are_those_of_the_world() {
    let dir = tempfile::tempdir().unwrap();
    let (ticks, wrong, cones, front, between) = cone_world(0.073, 400, 3);
    let journal = write(dir.path(), &header(truth(), None), ticks, None);
    let tx = analyze::transmitter_ne(&journal, None).unwrap();
    assert_eq!(tx, TX);
    let a = analyze::analyze(&journal, tx).unwrap();
    let s = &a.summary;
    assert_eq!((s.cone_wrong.k, s.cone_wrong.n), (wrong, cones));
    assert_eq!((s.between_front.k, s.between_front.n), (front, between));
    assert_eq!(s.front_wrong.n + s.rear_wrong.n, cones);
    assert_eq!((s.ticks, s.observations), (400, 400));
    assert!(cones > 200 && between > 100, "{cones} {between}");
    // No measured differences: no residuals. No end record: the last tick's estimate (3, 4) m off.
    assert!(s.residuals.is_none());
    assert!((s.final_error_m.unwrap() - 5.0).abs() < 1e-9);
    assert_eq!((s.cone_width_deg, s.model_mistake_rate), (Some(120.0), Some(0.1)));
}

#[test]
fn the_interval_holds_the_true_mistake_rate_and_not_another() {
    // Pooled over four journals of a world at μ = 0.073, and of one at μ = 0.3.
    for (mu, seeds) in [(0.073, [1, 2, 3, 4]), (0.3, [5, 6, 7, 8])] {
        let dirs: Vec<_> = seeds.iter().map(|_| tempfile::tempdir().unwrap()).collect();
        let parts: Vec<_> = seeds
            .iter()
            .zip(&dirs)
            .map(|(&seed, dir)| {
                let journal = write(dir.path(), &header(truth(), None), cone_world(mu, 100, seed).0, None);
                analyze::analyze(&journal, TX).unwrap()
            })
            .collect();
        let pooled = analyze::pool(&parts);
        assert_eq!(pooled.journals, 4);
        let c = pooled.cone_wrong;
        assert!(c.n > 200, "{c:?}");
        assert!(c.contains(mu), "μ = {mu}: {c:?}");
        assert_eq!(c.contains(0.073), mu == 0.073, "μ = {mu}: {c:?}");
    }
}

#[test]
fn residuals_are_the_differences_less_the_model() {
    let dir = tempfile::tempdir().unwrap();
    let hunt = HuntConfig::default();
    let pattern = Pattern::new(&default_model(), Some(hunt.soft_sd_db)).unwrap();
    // Residuals 1, −2, 3, (none), 4, 0.5 on ticks 0..=5; the fifth, behind a bit, is the radio's.
    let wanted = [Some(1.0), Some(-2.0), Some(3.0), None, Some(4.0), Some(0.5)];
    let ticks: Vec<Tick> = wanted
        .iter()
        .enumerate()
        .map(|(k, r)| {
            let rel = -150.0 + 50.0 * k as f64;
            let pose = pose_seeing(rel, 30.0 * k as f64);
            let d = r.map(|r| pattern.mean_db(rel) + r);
            match (k, d) {
                (3, _) => tick(3, pose, None, None),
                (5, Some(d)) => tick(5, pose, Some(Observation::Fov { front_louder: d > 0.0 }), Some(d)),
                (k, d) => tick(k as u64, pose, d.map(Observation::soft), None),
            }
        })
        .collect();
    let journal = write(dir.path(), &header(truth(), None), ticks, Some(Ne::new(100.0, 112.0)));
    let a = analyze::analyze(&journal, TX).unwrap();
    let r = a.summary.residuals.unwrap();
    let values = [1.0, -2.0, 3.0, 4.0, 0.5];
    let mean = values.iter().sum::<f64>() / 5.0;
    let ss: f64 = values.iter().map(|v| (v - mean) * (v - mean)).sum();
    // Pairs on consecutive ticks: (0,1), (1,2), (4,5); tick 3 had no observation.
    let lag = (values[0] - mean) * (values[1] - mean)
        + (values[1] - mean) * (values[2] - mean)
        + (values[3] - mean) * (values[4] - mean);
    assert_eq!(r.n, 5);
    assert!((r.mean_db - mean).abs() < 1e-6, "{}", r.mean_db);
    assert!((r.sd_db.unwrap() - (ss / 4.0).sqrt()).abs() < 1e-6);
    assert_eq!(r.lag1_pairs, 3);
    assert!((r.lag1_autocorrelation.unwrap() - lag / ss).abs() < 1e-6);
    assert_eq!(a.summary.model_soft_sd_db, Some(hunt.soft_sd_db));
    assert_eq!(a.summary.observations, 5);
    // The end record's estimate, 8 m east of the transmitter, not the last tick's.
    assert!((a.summary.final_error_m.unwrap() - 8.0).abs() < 1e-9);
    // Each sample sits at the bearing it was written at.
    assert!((a.samples[1].rel_bearing_deg + 100.0).abs() < 1e-9);
}

#[test]
fn a_given_position_goes_through_the_journals_origin() {
    let dir = tempfile::tempdir().unwrap();
    let centre = LatLon::new("centre", 37.4275, -122.1697).unwrap();
    let origin =
        Origin { lat_deg: centre.lat_deg, lon_deg: centre.lon_deg, centre_ne: Ne::new(100.0, 100.0) };
    let tx = LocalFrame::new(centre, origin.centre_ne).to_lat_lon(TX);
    let ticks = vec![tick(0, pose_seeing(0.0, 0.0), Some(Observation::Fov { front_louder: true }), None)];
    let journal = write(dir.path(), &header(None, Some(origin)), ticks, None);
    let at = analyze::transmitter_ne(&journal, Some(tx)).unwrap();
    assert!(at.distance_m(TX) < 1e-6, "{at:?}");
    // No truth recorded and none given: an error, not a guess.
    let err = analyze::transmitter_ne(&journal, None).unwrap_err();
    assert!(matches!(err, AnalyzeError::NoTransmitter { .. }), "{err}");
    assert!(err.to_string().contains("no transmitter position"), "{err}");
}

#[test]
fn a_position_without_an_origin_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ticks = vec![tick(0, pose_seeing(0.0, 0.0), Some(Observation::Fov { front_louder: true }), None)];
    let journal = write(dir.path(), &header(truth(), None), ticks, None);
    let tx = LatLon::new("tx", 37.0, -122.0).unwrap();
    let err = analyze::transmitter_ne(&journal, Some(tx)).unwrap_err();
    assert!(matches!(err, AnalyzeError::NoOrigin { .. }) && err.to_string().contains("origin"), "{err}");
}

#[test]
fn a_journal_with_no_front_rear_observation_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let ticks = vec![
        tick(0, pose_seeing(0.0, 0.0), Some(Observation::Bearing { bearing_deg: 10.0 }), None),
        tick(1, pose_seeing(0.0, 0.0), None, None),
    ];
    let journal = write(dir.path(), &header(truth(), None), ticks, None);
    let err = analyze::analyze(&journal, TX).unwrap_err();
    assert!(matches!(err, AnalyzeError::NoUsableTicks { ticks: 2, bearings: 1, none: 1, .. }), "{err}");
    let text = err.to_string();
    assert!(
        text.contains("journal.jsonl") && text.contains("no tick has a front/rear observation"),
        "{text}"
    );
    // And one with no ticks at all.
    let empty = tempfile::tempdir().unwrap();
    let journal = write(empty.path(), &header(truth(), None), vec![], None);
    assert!(matches!(analyze::analyze(&journal, TX), Err(AnalyzeError::NoUsableTicks { ticks: 0, .. })));
}

mod properties {
    use super::*;
    use foxhunt_journal::analyze::{Proportion, Residuals};
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn a_wilson_interval_is_a_probability_range_about_the_rate(n in 1u64..1_000_000, k_frac in 0.0f64..=1.0) {
            let k = (k_frac * n as f64) as u64;
            let p = Proportion::new(k, n);
            let [lo, hi] = p.ci95.unwrap();
            let rate = p.rate.unwrap();
            prop_assert!((0.0..=1.0).contains(&lo) && (0.0..=1.0).contains(&hi));
            prop_assert!(lo <= rate + 1e-12 && rate <= hi + 1e-12, "{k}/{n}: {lo} {rate} {hi}");
        }

        #[test]
        fn residual_statistics_stay_in_range(values in proptest::collection::vec(-100.0f64..100.0, 1..60), gap in 0usize..60) {
            // Consecutive ticks, but for one gap.
            let run: Vec<(u64, f64)> =
                values.iter().enumerate().map(|(i, &v)| (i as u64 + u64::from(i >= gap), v)).collect();
            let r = Residuals::of(&[run]).unwrap();
            let (lo, hi) = values.iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
            prop_assert_eq!(r.n, values.len());
            prop_assert!(r.mean_db >= lo - 1e-9 && r.mean_db <= hi + 1e-9);
            prop_assert!(r.sd_db.is_none_or(|sd| sd >= 0.0));
            prop_assert!(r.lag1_autocorrelation.is_none_or(|c| c.abs() <= 1.0 + 1e-9), "{:?}", r);
        }

        #[test]
        fn any_ticks_are_analysed_without_a_panic(
            ticks in proptest::collection::vec(
                (-1e4f64..1e4, -1e4f64..1e4, -720.0f64..720.0, 0u8..4, -60.0f64..60.0), 0..40),
        ) {
            let records = ticks
                .iter()
                .enumerate()
                .map(|(k, &(n, e, h, kind, d))| {
                    let observation = match kind {
                        0 => None,
                        1 => Some(Observation::Fov { front_louder: d > 0.0 }),
                        2 => Some(Observation::soft(d)),
                        _ => Some(Observation::Bearing { bearing_deg: d }),
                    };
                    Record::Tick(Box::new(tick(k as u64, Pose::new(Ne::new(n, e), h), observation, Some(d))))
                })
                .collect();
            let journal =
                Journal { path: "prop.jsonl".into(), header: header(truth(), None), records, warnings: vec![] };
            match analyze::analyze(&journal, TX) {
                Ok(a) => {
                    let s = &a.summary;
                    prop_assert_eq!(s.cone_wrong.n + s.between_front.n, s.observations as u64);
                    prop_assert!(s.observations > 0);
                }
                Err(e) => prop_assert!(matches!(e, AnalyzeError::NoUsableTicks { .. }), "{e}"),
            }
        }
    }
}
