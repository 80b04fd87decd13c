//! The hunt loop: `Hunt::step` built from a `HuntConfig`, its filter layer (the fine belief of
//! `subcells`, the channel-offset hypotheses of `offset_prior_sd_db`), its verdicts and commands.

use foxhunt_core::{Command, Hunt, HuntConfig, Ne, Observation, Pose, Preset, SensorKind, Verdict};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn rng() -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(3)
}

/// A 100 m area of the paper's model, otherwise as given.
fn config(f: impl FnOnce(&mut HuntConfig)) -> HuntConfig {
    let mut c = HuntConfig { area_m: 100.0, ..HuntConfig::default() };
    f(&mut c);
    c
}

#[test]
fn fine_belief_is_a_finer_filter_summed_into_the_reported_cells() {
    let mut fine = Hunt::new(&config(|c| c.subcells = 4)).unwrap();
    // The same filter run directly on 1.25 m cells.
    let mut direct = Hunt::new(&config(|c| c.cell_m = 1.25)).unwrap();
    for (k, z) in [true, false, true, true].into_iter().enumerate() {
        let pose = Pose::new(Ne::new(50.0 + 3.0 * k as f64, 40.0), 30.0 * k as f64);
        let obs = Observation::Fov { front_louder: z };
        assert_eq!(fine.step(k as f64, &pose, Some(&obs), &mut rng()).refused, None);
        assert_eq!(direct.step(k as f64, &pose, Some(&obs), &mut rng()).refused, None);
    }
    let reported = fine.belief().mass();
    assert_eq!(reported.len(), 400);
    assert!((reported.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let mut summed = vec![0.0; 400];
    for (i, m) in direct.belief().mass().iter().enumerate() {
        let (r, c) = (i / 80 / 4, (i % 80) / 4);
        summed[r * 20 + c] += m;
    }
    for (a, b) in reported.iter().zip(&summed) {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
}

fn soft(offset_prior_sd_db: f64) -> HuntConfig {
    config(|c| {
        c.sensor = SensorKind::Soft;
        c.subcells = 2;
        c.offset_prior_sd_db = offset_prior_sd_db;
    })
}

/// Observations of a transmitter at `target` from a circle of poses, with a fixed `offset_db` left in
/// every difference and noise from a fixed seed.
fn circle_of_observations(offset_db: f64, target: Ne, n: usize) -> Vec<(Pose, Observation)> {
    let sensor = Hunt::new(&soft(0.0)).unwrap().sensor().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    (0..n)
        .map(|k| {
            let a = k as f64 * 0.7;
            let pose = Pose::new(Ne::new(50.0 + 30.0 * a.cos(), 50.0 + 30.0 * a.sin()), 37.0 * k as f64);
            let Observation::Soft { diff_db, .. } = sensor.sample(&pose, target, &mut rng) else {
                unreachable!()
            };
            (pose, Observation::soft(diff_db + offset_db))
        })
        .collect()
}

/// The filter's posterior mean and deviation of the channel offset, dB.
fn offset_estimate_db(hunt: &Hunt) -> (f64, f64) {
    let e = hunt.noise_estimate().expect("several offset hypotheses");
    (e.offset_db, e.offset_sd_db)
}

/// Folds every observation in; the hunt may conclude on the way, which changes nothing here.
fn feed(hunt: &mut Hunt, observations: &[(Pose, Observation)]) {
    for (k, (pose, obs)) in observations.iter().enumerate() {
        assert_eq!(hunt.step(k as f64, pose, Some(obs), &mut rng()).refused, None);
    }
}

#[test]
fn an_unknown_channel_offset_is_estimated_and_marginalised() {
    let target = Ne::new(61.0, 42.0);
    let mut known = Hunt::new(&soft(0.0)).unwrap();
    let mut unknown = Hunt::new(&soft(2.0)).unwrap();
    assert_eq!(known.noise_estimate(), None);
    let observations = circle_of_observations(3.0, target, 120);
    feed(&mut known, &observations);
    feed(&mut unknown, &observations);
    let (mean_db, sd_db) = offset_estimate_db(&unknown);
    assert!((mean_db - 3.0).abs() < 3.0 * sd_db.max(0.2) && sd_db < 1.0, "{mean_db} ± {sd_db}");
    let b = unknown.belief();
    assert!((b.mass().iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // The known-offset filter has no estimate; it would need `foxhunt calibrate` to be right.
    assert_eq!(known.noise_estimate(), None);
}

#[test]
fn a_negligible_offset_prior_is_the_plain_filter() {
    // Prior sd 0.01 dB: three hypotheses (−0.5, 0, +0.5 dB) whose outer two start e^-1250 behind.
    let mut plain = Hunt::new(&soft(0.0)).unwrap();
    let mut mixed = Hunt::new(&soft(0.01)).unwrap();
    let observations = circle_of_observations(0.0, Ne::new(30.0, 70.0), 30);
    feed(&mut plain, &observations);
    feed(&mut mixed, &observations);
    let (mean_db, _) = offset_estimate_db(&mixed);
    assert!(mean_db.abs() < 1e-9);
    for (a, b) in plain.belief().mass().iter().zip(mixed.belief().mass()) {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
}

#[test]
fn an_observation_of_the_wrong_kind_changes_nothing_and_none_is_no_observation() {
    let mut h = Hunt::new(&soft(2.0)).unwrap();
    let before = h.belief().mass().to_vec();
    let pose = Pose::new(Ne::new(50.0, 50.0), 0.0);
    for bad in [Observation::Fov { front_louder: true }, Observation::soft(f64::NAN)] {
        let step = h.step(0.0, &pose, Some(&bad), &mut rng());
        assert!(step.refused.is_some(), "{bad}");
        assert!(matches!(step.command, Command::Move(_)));
    }
    let step = h.step(1.0, &pose, None, &mut rng());
    assert_eq!((step.verdict, step.refused), (None, None));
    assert_eq!(h.belief().mass(), &before[..]);
    assert!(offset_estimate_db(&h).0.abs() < 1e-9);
}

#[test]
fn a_geofenced_hunt_never_chooses_to_leave() {
    // A transmitter on the area's north edge, the fence at the edge, and a planner that wants to close
    // on it much more than it wants information.
    let c = config(|c| {
        c.sensor = SensorKind::Soft;
        c.approach_nats = 10.0;
        c.geofence_margin_m = Some(0.0);
        c.threshold = 1.0;
    });
    let fence = c.geofence().unwrap();
    let mut hunt = Hunt::new(&c).unwrap();
    let sensor = hunt.sensor().clone();
    let target = Ne::new(99.0, 50.0);
    let mut obs_rng = ChaCha8Rng::seed_from_u64(5);
    let mut pose = Pose::new(Ne::new(70.0, 50.0), 0.0);
    for k in 0..30 {
        let obs = sensor.sample(&pose, target, &mut obs_rng);
        let Command::Move(action) = hunt.step(k as f64, &pose, Some(&obs), &mut rng()).command else {
            panic!("the hunt ended at tick {k}");
        };
        pose = action.apply(&pose, 1.0);
        assert!(fence.contains(pose.pos), "left the fence at {pose:?}");
    }
    // It went as far north as the fence allows.
    assert!(pose.pos.north_m > 95.0, "{pose:?}");
}

#[test]
fn verdicts_located_outside_and_capped() {
    // The paper's model localizes a transmitter 60 m away well within 50 s.
    let c = config(|c| c.max_time_s = 50.0);
    let mut hunt = Hunt::new(&c).unwrap();
    let sensor = hunt.sensor().clone();
    let target = Ne::new(20.0, 80.0);
    let mut pose = hunt.start_pose();
    let mut obs_rng = ChaCha8Rng::seed_from_u64(9);
    let mut verdict = None;
    for k in 1..=60 {
        let obs = sensor.sample(&pose, target, &mut obs_rng);
        let step = hunt.step(k as f64, &pose, Some(&obs), &mut rng());
        if let Some(v) = step.verdict {
            assert_eq!(step.command, Command::Hold);
            verdict = Some((v, k));
            break;
        }
        let Command::Move(a) = step.command else { panic!("{:?}", step.command) };
        pose = a.apply(&pose, 1.0);
    }
    let (v, k) = verdict.expect("the hunt ends");
    assert_eq!(v, Verdict::Located, "at {k}");
    let best = hunt.belief().grid().centre(hunt.belief().argmax());
    assert!(best.distance_m(target) < 15.0, "{best:?}");
    // With no observations at all, the cap is the verdict.
    let mut idle = Hunt::new(&c).unwrap();
    assert_eq!(idle.step(49.0, &hunt.start_pose(), None, &mut rng()).verdict, None);
    assert_eq!(idle.step(50.0, &hunt.start_pose(), None, &mut rng()).verdict, Some(Verdict::Capped));
    // A ring hypothesis fed evidence that the transmitter lies far to the east ends "outside".
    let mut ring = Hunt::new(&HuntConfig { area_m: 100.0, ..HuntConfig::preset(Preset::Product) }).unwrap();
    let soft = ring.sensor().clone();
    let far = Ne::new(50.0, 148.0);
    let mut v = None;
    for k in 0..200 {
        let a = k as f64 * 0.9;
        let pose = Pose::new(Ne::new(50.0 + 40.0 * a.cos(), 40.0 + 40.0 * a.sin()), 53.0 * k as f64);
        let obs = soft.sample(&pose, far, &mut obs_rng);
        if let Some(found) = ring.step(k as f64, &pose, Some(&obs), &mut rng()).verdict {
            v = Some(found);
            break;
        }
    }
    assert_eq!(v, Some(Verdict::Outside));
}

#[test]
fn rotate_for_bearing_steps_to_measurement_points_inside_the_fence() {
    let c = config(|c| {
        c.sensor = SensorKind::Rfb;
        c.geofence_margin_m = Some(0.0);
    });
    let mut hunt = Hunt::new(&c).unwrap();
    let sensor = hunt.sensor().clone();
    let fence = c.geofence().unwrap();
    let target = Ne::new(10.0, 90.0);
    let mut pose = hunt.start_pose();
    let mut obs_rng = ChaCha8Rng::seed_from_u64(2);
    let mut t_s = 0.0;
    for _ in 0..6 {
        t_s += c.rotation_s;
        let obs = sensor.sample(&pose, target, &mut obs_rng);
        match hunt.step(t_s, &pose, Some(&obs), &mut rng()).command {
            Command::MeasureAt { at } => {
                assert!(fence.contains(at), "{at:?}");
                t_s += pose.pos.distance_m(at) / c.speed_mps;
                pose = Pose::new(at, pose.heading_deg);
            }
            Command::Hold => break,
            other => panic!("RFB moves to measurement points, got {other:?}"),
        }
    }
    // A bearing that would end after the cap is not started.
    let mut late = Hunt::new(&HuntConfig { max_time_s: 30.0, ..c.clone() }).unwrap();
    let obs = sensor.sample(&late.start_pose(), target, &mut obs_rng);
    assert_eq!(late.step(24.0, &late.start_pose(), Some(&obs), &mut rng()).verdict, Some(Verdict::Capped));
}

/// Issue 10: with `--max-time-s 2.5` at 1 Hz the hunt used to take a third observation at 3 s and
/// call itself capped; it now stops at 2 s, when the next observation would end past the cap.
#[test]
fn a_capped_hunt_never_runs_past_its_cap() {
    let c = config(|c| c.max_time_s = 2.5);
    let mut hunt = Hunt::new(&c).unwrap();
    let pose = hunt.start_pose();
    assert_eq!(hunt.step(1.0, &pose, None, &mut rng()).verdict, None);
    let step = hunt.step(2.0, &pose, None, &mut rng());
    assert_eq!((step.verdict, step.command), (Some(Verdict::Capped), Command::Hold));
    // A cap that is a whole number of periods still allows the last one.
    let mut whole = Hunt::new(&config(|c| c.max_time_s = 3.0)).unwrap();
    assert_eq!(whole.step(2.0, &pose, None, &mut rng()).verdict, None);
    assert_eq!(whole.step(3.0, &pose, None, &mut rng()).verdict, Some(Verdict::Capped));
    // A time that is not a number is past any cap.
    assert_eq!(whole.step(f64::NAN, &pose, None, &mut rng()).verdict, Some(Verdict::Capped));
}

#[test]
fn a_moving_transmitter_s_belief_spreads_with_time_even_without_an_observation() {
    let moving = |c: &mut HuntConfig| {
        c.sensor = SensorKind::Soft;
        c.subcells = 2;
        c.motion_sd_mps = 2.0;
    };
    let mut still = Hunt::new(&soft(0.0)).unwrap();
    let mut walking = Hunt::new(&config(moving)).unwrap();
    let observations = circle_of_observations(0.0, Ne::new(50.0, 50.0), 40);
    feed(&mut still, &observations);
    feed(&mut walking, &observations);
    // The same readings say less of where a walking transmitter is now.
    let (h_still, h_walking) = (still.belief().entropy_nats(), walking.belief().entropy_nats());
    assert!(h_walking > h_still + 0.1, "{h_walking} vs {h_still}");
    // A second with no reading: a walking transmitter may have gone anywhere near; a still one not.
    let pose = Pose::new(Ne::new(50.0, 50.0), 0.0);
    let (before_still, before) = (still.belief().clone(), walking.belief().entropy_nats());
    still.step(40.0, &pose, None, &mut rng());
    walking.step(40.0, &pose, None, &mut rng());
    assert_eq!(still.belief(), &before_still);
    assert!(walking.belief().entropy_nats() > before + 1e-3);
    assert!((walking.belief().mass().iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // Time that does not advance (a step repeated) moves nothing.
    let now = walking.belief().clone();
    walking.step(40.0, &pose, None, &mut rng());
    walking.step(f64::NAN, &pose, None, &mut rng());
    assert_eq!(walking.belief(), &now);
}

#[test]
fn a_silence_moves_belief_away_from_the_vehicle_only_with_a_link_model() {
    let product = HuntConfig::preset(foxhunt_core::Preset::Product);
    let mut plain = Hunt::new(&product).unwrap();
    // One range and one duty, exactly (the product would weigh the range × {0.5, 1, 2} and four
    // duties; giving both a duty and its list is refused).
    let both = HuntConfig { assumed_range_m: Some(40.0), assumed_duty: 0.5, ..product.clone() };
    assert!(Hunt::new(&both).unwrap_err().to_string().contains("not both"));
    let exact = HuntConfig {
        assumed_range_m: Some(40.0),
        assumed_duty: 0.5,
        assumed_range_scales: Vec::new(),
        assumed_duty_hypotheses: Vec::new(),
        ..product
    };
    let mut linked = Hunt::new(&exact).unwrap();
    let pose = plain.start_pose();
    let centre = plain.belief().grid().cell_of(pose.pos).unwrap();
    let prior = plain.belief().clone();
    for t in 1..=3 {
        let a = plain.step(f64::from(t), &pose, Some(&Observation::Silent), &mut rng());
        let b = linked.step(f64::from(t), &pose, Some(&Observation::Silent), &mut rng());
        assert_eq!((a.refused, b.refused), (None, None));
    }
    // Without a link model a silence is no observation.
    assert_eq!(plain.belief(), &prior);
    // With one, three silences at duty 0.5 leave a cell under the vehicle (1 − 0.5)³ of its prior
    // odds against a far one, which no silence touches.
    let (near, far) = (linked.belief().mass()[centre], linked.belief().mass()[0]);
    let odds = (near / far) / (prior.mass()[centre] / prior.mass()[0]);
    assert!((odds - 0.125).abs() < 0.01, "odds {odds}");
    assert!((linked.belief().mass().iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // A reading heard from the centre weighs the cells within reach up, and those far out down.
    let before = linked.belief().clone();
    let step = linked.step(4.0, &pose, Some(&Observation::soft(0.0)), &mut rng());
    assert_eq!(step.refused, None);
    let gain = |cell: usize| linked.belief().mass()[cell] / before.mass()[cell];
    assert!(gain(0) < 0.01 * gain(centre), "far {} vs near {}", gain(0), gain(centre));
    let never_on = HuntConfig { assumed_range_m: Some(40.0), assumed_duty: 0.0, ..HuntConfig::default() };
    assert!(Hunt::new(&never_on).is_err(), "a duty of 0 is refused");
}

#[test]
fn the_range_hypotheses_learn_how_far_the_transmitter_is_heard() {
    let linked = |range_m: f64| {
        config(|c| {
            c.sensor = SensorKind::Soft;
            c.subcells = 2;
            c.assumed_range_m = Some(range_m);
            c.assumed_range_scales = vec![0.5, 1.0, 2.0];
        })
    };
    // Heard on every tick from 15–45 m: a range of 5 or 10 m cannot explain it, 20 m can.
    let readings = circle_of_observations(0.0, Ne::new(60.0, 40.0), 30);
    let mut short = Hunt::new(&linked(10.0)).unwrap();
    feed(&mut short, &readings);
    let heard_m = short.noise_estimate().unwrap().range_m.unwrap();
    assert!(heard_m > 17.0, "{heard_m}");
    // Silent on every tick from the same poses: a range of 400 m is least likely, 100 m most.
    let mut long = Hunt::new(&linked(200.0)).unwrap();
    for (k, (pose, _)) in readings.iter().enumerate() {
        assert_eq!(long.step(k as f64, pose, Some(&Observation::Silent), &mut rng()).refused, None);
    }
    let silent_m = long.noise_estimate().unwrap().range_m.unwrap();
    assert!(silent_m < 150.0, "{silent_m}");
    // Without a link model there is no range to estimate.
    assert_eq!(Hunt::new(&soft(1.0)).unwrap().noise_estimate().unwrap().range_m, None);
}

#[test]
fn the_duty_hypotheses_learn_how_often_the_transmitter_is_on_the_air() {
    let linked = |duties: Vec<f64>| {
        config(|c| {
            c.sensor = SensorKind::Soft;
            c.subcells = 2;
            // Heard almost surely anywhere in the 100 m area when on: what is silent is off the air.
            c.assumed_range_m = Some(400.0);
            c.assumed_duty_hypotheses = duties;
        })
    };
    let duties = vec![1.0, 0.5, 0.25, 0.1];
    let readings = circle_of_observations(0.0, Ne::new(60.0, 40.0), 60);
    // Heard on every tick: on the air all the time.
    let mut always = Hunt::new(&linked(duties.clone())).unwrap();
    feed(&mut always, &readings);
    let always_on = always.noise_estimate().unwrap().duty.unwrap();
    assert!(always_on > 0.95, "{always_on}");
    // Heard on one tick in three: between the hypotheses 0.25 and 0.5, nearer 0.25 (1/3 ≈ 0.33).
    let mut third = Hunt::new(&linked(duties)).unwrap();
    for (k, (pose, obs)) in readings.iter().enumerate() {
        let obs = if k % 3 == 0 { *obs } else { Observation::Silent };
        assert_eq!(third.step(k as f64, pose, Some(&obs), &mut rng()).refused, None);
    }
    let estimate = third.noise_estimate().unwrap();
    let duty = estimate.duty.unwrap();
    assert!((0.25..0.4).contains(&duty), "{duty}");
    // σ pair absent here (the paper's default): 4 duties, one range.
    assert_eq!(estimate.hypotheses, 4);
    // Without duty hypotheses the link model's duty is the assumed one; without a link model, none.
    let assumed = Hunt::new(&config(|c| {
        c.sensor = SensorKind::Soft;
        c.subcells = 2;
        c.assumed_range_m = Some(400.0);
        c.assumed_range_scales = vec![0.5, 1.0];
        c.assumed_duty = 0.3;
    }))
    .unwrap();
    assert_eq!(assumed.noise_estimate().unwrap().duty, Some(0.3));
    assert_eq!(Hunt::new(&soft(1.0)).unwrap().noise_estimate().unwrap().duty, None);
    // A duty outside (0, 1] is refused by name.
    let bad = linked(vec![1.0, 1.5]);
    let e = Hunt::new(&bad).unwrap_err().to_string();
    assert!(e.contains("assumed-duty-hypotheses"), "{e}");
}
