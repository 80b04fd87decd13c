//! The hunt's filter layer: the fine belief (`with_subcells`), the channel-offset hypotheses
//! (`with_offset_prior`) and what they report.

use foxhunt_core::sensor::{FovSensor, Pattern, SoftSensor};
use foxhunt_core::{ActionSet, Grid, Hunt, Ne, Observation, Planner, Pose, SensorModel};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn fine_belief_is_a_finer_filter_summed_into_the_reported_cells() {
    let sensor = SensorModel::Fov(FovSensor::paper());
    let mut fine =
        Hunt::new(Grid::square(100.0, 5.0).unwrap(), sensor.clone(), Planner::Greedy, ActionSet::paper())
            .with_subcells(4);
    // The same filter run directly on 1.25 m cells.
    let mut direct =
        Hunt::new(Grid::square(100.0, 1.25).unwrap(), sensor, Planner::Greedy, ActionSet::paper());
    for (k, z) in [true, false, true, true].into_iter().enumerate() {
        let pose = Pose::new(Ne::new(50.0 + 3.0 * k as f64, 40.0), 30.0 * k as f64);
        fine.observe(&pose, &Observation::Fov { front_louder: z }).unwrap();
        direct.observe(&pose, &Observation::Fov { front_louder: z }).unwrap();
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

fn soft_sensor() -> SensorModel {
    let pattern = Pattern::new(&foxhunt_core::antenna::default_model(), Some(5.0)).unwrap();
    SensorModel::Soft(SoftSensor::new(pattern))
}

/// Observations of a transmitter at `target` from a circle of poses, with a fixed `offset_db` left in
/// every difference and noise from `rng`.
fn circle_of_observations(offset_db: f64, target: Ne, n: usize) -> Vec<(Pose, Observation)> {
    let sensor = soft_sensor();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    (0..n)
        .map(|k| {
            let a = k as f64 * 0.7;
            let pose = Pose::new(Ne::new(50.0 + 30.0 * a.cos(), 50.0 + 30.0 * a.sin()), 37.0 * k as f64);
            let Observation::Soft { diff_db } = sensor.sample(&pose, target, &mut rng) else {
                unreachable!()
            };
            (pose, Observation::Soft { diff_db: diff_db + offset_db })
        })
        .collect()
}

fn hunt(offset_prior_sd_db: f64) -> Hunt {
    Hunt::new(Grid::square(100.0, 5.0).unwrap(), soft_sensor(), Planner::Greedy, ActionSet::paper())
        .with_subcells(2)
        .with_offset_prior(offset_prior_sd_db)
}

#[test]
fn an_unknown_channel_offset_is_estimated_and_marginalised() {
    let target = Ne::new(61.0, 42.0);
    let mut known = hunt(0.0);
    let mut unknown = hunt(2.0);
    assert_eq!(known.offset_estimate_db(), None);
    for (pose, obs) in circle_of_observations(3.0, target, 120) {
        known.observe(&pose, &obs).unwrap();
        unknown.observe(&pose, &obs).unwrap();
    }
    let (mean_db, sd_db) = unknown.offset_estimate_db().unwrap();
    assert!((mean_db - 3.0).abs() < 3.0 * sd_db.max(0.2) && sd_db < 1.0, "{mean_db} ± {sd_db}");
    let b = unknown.belief();
    assert!((b.mass().iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // The known-offset filter has no estimate; it would need `foxhunt calibrate` to be right.
    assert_eq!(known.offset_estimate_db(), None);
}

#[test]
fn a_negligible_offset_prior_is_the_plain_filter() {
    // Prior sd 0.01 dB: three hypotheses (−0.5, 0, +0.5 dB) whose outer two start e^-1250 behind.
    let mut plain = hunt(0.0);
    let mut mixed = hunt(0.01);
    for (pose, obs) in circle_of_observations(0.0, Ne::new(30.0, 70.0), 30) {
        plain.observe(&pose, &obs).unwrap();
        mixed.observe(&pose, &obs).unwrap();
    }
    let (mean_db, _) = mixed.offset_estimate_db().unwrap();
    assert!(mean_db.abs() < 1e-9);
    for (a, b) in plain.belief().mass().iter().zip(mixed.belief().mass()) {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
}

#[test]
fn an_observation_of_the_wrong_kind_changes_nothing() {
    let mut h = hunt(2.0);
    let before = h.belief().mass().to_vec();
    let pose = Pose::new(Ne::new(50.0, 50.0), 0.0);
    assert!(h.observe(&pose, &Observation::Fov { front_louder: true }).is_err());
    assert!(h.observe(&pose, &Observation::Soft { diff_db: f64::NAN }).is_err());
    assert_eq!(h.belief().mass(), &before[..]);
    assert!(h.offset_estimate_db().unwrap().0.abs() < 1e-9);
}

#[test]
fn a_geofenced_hunt_never_chooses_to_leave() {
    // All the belief just north of the fence, and a planner that wants to close on it.
    let grid = Grid::square(100.0, 5.0).unwrap();
    let target = grid.cell_of(Ne::new(97.5, 50.0)).unwrap();
    let weights = (0..grid.len()).map(|i| if i == target { 1.0 } else { 1e-6 }).collect();
    let belief = foxhunt_core::Belief::from_weights(grid, weights).unwrap();
    let fence = foxhunt_core::Geofence::new(Ne::new(0.0, 0.0), Ne::new(80.0, 100.0));
    let mut hunt = Hunt::with_belief(belief, soft_sensor(), Planner::Greedy, ActionSet::paper())
        .with_approach(foxhunt_core::Approach::new(10.0))
        .with_geofence(fence);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut pose = Pose::new(Ne::new(70.0, 50.0), 0.0);
    for _ in 0..20 {
        pose = hunt.next_action(&pose, 1.0, &mut rng).apply(&pose, 1.0);
        assert!(fence.contains(pose.pos), "left the fence at {pose:?}");
    }
    // It went as far north as the fence allows.
    assert!(pose.pos.north_m > 75.0, "{pose:?}");
}
