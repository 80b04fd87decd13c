//! The planner's fast mutual-information paths must equal the brute-force expected entropy reduction
//! (a posterior per outcome), on beliefs shaped by real observations.

use foxhunt_core::planner::RfbPlanner;
use foxhunt_core::sensor::{BearingLikelihood, BearingSensor, FovSensor};
use foxhunt_core::{Belief, Grid, Ne, Pose, SensorModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A belief after `n` observations of a transmitter at `target` from random poses.
fn shaped_belief(sensor: &SensorModel, grid: &Grid, target: Ne, n: usize, rng: &mut ChaCha8Rng) -> Belief {
    let mut belief = Belief::uniform(grid.clone());
    let mut like = vec![0.0; grid.len()];
    for _ in 0..n {
        let pose = Pose::new(
            Ne::new(rng.random_range(0.0..200.0), rng.random_range(0.0..200.0)),
            rng.random_range(0.0..360.0),
        );
        let obs = sensor.sample(&pose, target, rng);
        sensor.likelihood(&pose, &obs, grid, &mut like).unwrap();
        belief.update(&like).unwrap();
    }
    belief
}

/// `tolerance` is relative; `floor_nats` an absolute allowance (see the bearing test).
fn check(sensor: SensorModel, tolerance: f64, floor_nats: f64) {
    let grid = Grid::square(200.0, 5.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for n in [0, 1, 3, 10] {
        let belief = shaped_belief(&sensor, &grid, Ne::new(40.0, 150.0), n, &mut rng);
        for _ in 0..5 {
            // Poses inside and outside the area, all headings.
            let pose = Pose::new(
                Ne::new(rng.random_range(-50.0..250.0), rng.random_range(-50.0..250.0)),
                rng.random_range(-180.0..540.0),
            );
            let fast = sensor.information_nats(&pose, &belief);
            let slow = sensor.information_brute_force(&pose, &belief);
            assert!(
                (fast - slow).abs() <= tolerance * slow.abs() + floor_nats,
                "n={n} pose={pose:?}: fast {fast} vs brute force {slow}"
            );
        }
    }
}

#[test]
fn fov_fast_information_equals_brute_force() {
    check(SensorModel::Fov(FovSensor::paper()), 1e-9, 1e-12);
    check(SensorModel::Fov(FovSensor::new(180.0, 0.01).unwrap()), 1e-9, 1e-12);
    check(SensorModel::Fov(FovSensor::new(35.0, 0.3).unwrap()), 1e-9, 1e-12);
}

#[test]
fn bearing_fast_information_equals_brute_force() {
    // The fast path interpolates a table of bin masses and of their entropy; the brute force uses the
    // interpolated masses through the likelihood. The entropy of interpolated masses and the
    // interpolated entropy differ by ~1e-8 nats per cell, which is what the absolute allowance covers
    // (MI is a small difference of two ~2-nat entropies, so a relative bound alone would be unfair).
    check(SensorModel::Bearing(BearingSensor::new(5.0, BearingLikelihood::Binned).unwrap()), 1e-6, 5e-7);
    check(SensorModel::Bearing(BearingSensor::new(20.0, BearingLikelihood::Binned).unwrap()), 1e-6, 5e-7);
}

#[test]
fn rfb_offset_table_equals_direct_information() {
    let grid = Grid::square(200.0, 5.0).unwrap();
    let sensor = BearingSensor::new(5.0, BearingLikelihood::Binned).unwrap();
    let model = SensorModel::Bearing(sensor.clone());
    let planner = RfbPlanner::new(&grid, &sensor);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let belief = shaped_belief(&model, &grid, Ne::new(120.0, 30.0), 2, &mut rng);
    let support = planner.support(&belief);
    for candidate in [0, 17, 820, 1599] {
        let table = planner.information_nats(candidate, &support);
        let direct = model.information_nats(&Pose::new(grid.centre(candidate), 0.0), &belief);
        assert!((table - direct).abs() < 1e-6 * direct.max(1e-3), "cell {candidate}: {table} vs {direct}");
    }
}

#[test]
fn information_is_zero_once_the_answer_is_known() {
    // A belief all in one cell: nothing left to learn.
    let grid = Grid::square(20.0, 5.0).unwrap();
    let mut belief = Belief::uniform(grid.clone());
    let mut like = vec![0.0; 16];
    like[5] = 1.0;
    belief.update(&like).unwrap();
    let pose = Pose::new(Ne::new(0.0, 0.0), 45.0);
    let fov = SensorModel::Fov(FovSensor::paper());
    assert!(fov.information_nats(&pose, &belief).abs() < 1e-12);
}

#[test]
fn antenna_model_sensors_fast_information_equals_brute_force() {
    use foxhunt_core::sensor::{CalibratedFov, Pattern, SoftSensor};
    let pattern = Pattern::new(&foxhunt_core::antenna::default_model(), Some(5.0)).unwrap();
    check(SensorModel::FovCalibrated(CalibratedFov::new(pattern.clone())), 1e-6, 1e-6);
    // The soft planner groups cells by m(b) on 0.01σ slots before binning: a few 1e-4 of the value.
    check(SensorModel::Soft(SoftSensor::new(pattern)), 2e-3, 2e-4);
}

/// The greedy planner's batch (`information_at_poses`: running sums for FOV, bearings shared per
/// position for the others) gives each pose's `information_nats`, to rounding: the batch wraps each
/// bearing before the heading is taken off, sums cone masses from running sums, and leaves out the
/// pattern sensors' least likely cells.
#[test]
fn batched_information_equals_one_pose_at_a_time() {
    use foxhunt_core::ActionSet;
    use foxhunt_core::sensor::{CalibratedFov, Pattern, SoftSensor};
    let pattern = Pattern::new(&foxhunt_core::antenna::default_model(), Some(5.0)).unwrap();
    let sensors = [
        (SensorModel::Fov(FovSensor::paper()), 1e-12),
        (SensorModel::Bearing(BearingSensor::new(5.0, BearingLikelihood::Binned).unwrap()), 0.0),
        // The batch leaves out the cells under 1e-9 / cells of the belief (`pattern::Support`).
        (SensorModel::FovCalibrated(CalibratedFov::new(pattern.clone())), 1e-7),
        (SensorModel::Soft(SoftSensor::new(pattern)), 1e-7),
    ];
    let grid = Grid::square(200.0, 5.0).unwrap();
    let actions = ActionSet::new(5.0, 8, &[0.0, 10.0, 30.0, 60.0], true).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for (sensor, tolerance) in sensors {
        for n in [0, 2, 8, 30] {
            let belief = shaped_belief(&sensor, &grid, Ne::new(150.0, 60.0), n, &mut rng);
            let pose = Pose::new(
                Ne::new(rng.random_range(-20.0..220.0), rng.random_range(-20.0..220.0)),
                rng.random_range(0.0..360.0),
            );
            let poses: Vec<Pose> = actions.actions().iter().map(|a| a.apply(&pose, 1.0)).collect();
            let batch = sensor.information_at_poses(&poses, &belief);
            assert_eq!(batch.len(), poses.len());
            for (p, b) in poses.iter().zip(&batch) {
                let one = sensor.information_nats(p, &belief);
                assert!((b - one).abs() <= tolerance, "{} n={n} {p:?}: {b} vs {one}", sensor.name());
            }
        }
    }
}
