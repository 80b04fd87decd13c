//! Property tests: whatever the observations and poses, the belief stays a probability distribution.

use foxhunt_core::sensor::{BearingLikelihood, BearingSensor, FovSensor};
use foxhunt_core::{Belief, Grid, Ne, Observation, Pose, SensorModel};
use proptest::prelude::*;

fn pose() -> impl Strategy<Value = Pose> {
    (-100.0..300.0f64, -100.0..300.0f64, -720.0..720.0f64).prop_map(|(n, e, h)| Pose::new(Ne::new(n, e), h))
}

proptest! {
    #[test]
    fn fov_belief_stays_normalised(
        alpha in 1.0..=180.0f64,
        mu in 0.0..0.49f64,
        steps in prop::collection::vec((pose(), any::<bool>()), 1..40),
    ) {
        let grid = Grid::square(200.0, 10.0).unwrap();
        let sensor = SensorModel::Fov(FovSensor::new(alpha, mu).unwrap());
        let mut belief = Belief::uniform(grid.clone());
        let mut like = vec![0.0; grid.len()];
        for (pose, z) in steps {
            sensor.likelihood(&pose, &Observation::Fov { front_louder: z }, &grid, &mut like).unwrap();
            // With μ = 0 a contradiction may be refused; the belief must then be unchanged.
            let before = belief.mass().to_vec();
            if belief.update(&like).is_err() {
                prop_assert_eq!(belief.mass(), &before[..]);
            }
            let sum: f64 = belief.mass().iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-9, "sum {}", sum);
            prop_assert!(belief.mass().iter().all(|m| m.is_finite() && *m >= 0.0));
        }
    }

    #[test]
    fn bearing_belief_stays_normalised(
        sd in 0.5..60.0f64,
        steps in prop::collection::vec((pose(), -400.0..400.0f64), 1..30),
    ) {
        let grid = Grid::square(100.0, 5.0).unwrap();
        let sensor = SensorModel::Bearing(BearingSensor::new(sd, BearingLikelihood::Binned).unwrap());
        let mut belief = Belief::uniform(grid.clone());
        let mut like = vec![0.0; grid.len()];
        for (pose, reading) in steps {
            sensor.likelihood(&pose, &Observation::Bearing { bearing_deg: reading }, &grid, &mut like).unwrap();
            let _ = belief.update(&like);
            let sum: f64 = belief.mass().iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-9, "sum {}", sum);
        }
    }
}

#[test]
fn wrong_observation_kind_is_an_error() {
    let grid = Grid::square(20.0, 5.0).unwrap();
    let sensor = SensorModel::Fov(FovSensor::paper());
    let mut like = vec![0.0; grid.len()];
    let obs = Observation::Bearing { bearing_deg: 10.0 };
    assert!(sensor.likelihood(&Pose::default(), &obs, &grid, &mut like).is_err());
    let bearing = SensorModel::Bearing(BearingSensor::new(5.0, BearingLikelihood::Binned).unwrap());
    let nan = Observation::Bearing { bearing_deg: f64::NAN };
    assert!(bearing.likelihood(&Pose::default(), &nan, &grid, &mut like).is_err());
}
