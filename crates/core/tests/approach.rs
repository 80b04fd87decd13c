//! The planner's approach bonus: closing on the transmitter, weighed against information.

use foxhunt_core::planner::expected_distance_m;
use foxhunt_core::sensor::FovSensor;
use foxhunt_core::{ActionSet, Approach, Belief, Decision, Grid, Ne, Planner, Pose, SensorModel};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn grid() -> Grid {
    Grid::square(200.0, 5.0).unwrap()
}

/// All the mass in the cell whose centre is `at`.
fn point_mass(at: Ne) -> Belief {
    let g = grid();
    let target = g.cell_of(at).unwrap();
    let weights = (0..g.len()).map(|i| if i == target { 1.0 } else { 0.0 }).collect();
    Belief::from_weights(g, weights).unwrap()
}

#[test]
fn bonus_is_the_weight_times_the_fraction_of_the_step_closed() {
    let actions = ActionSet::paper();
    let pose = Pose::new(Ne::new(102.5, 102.5), 0.0);
    let belief = point_mass(Ne::new(102.5, 152.5)); // 50 m due east
    let mut values = vec![0.0; actions.count()];
    let sensor = SensorModel::Fov(FovSensor::paper());
    Decision::new(&belief, &pose, &sensor, &actions, 1.0)
        .with_approach(Approach::new(0.2))
        .add_approach_bonus(&mut values);
    for (v, a) in values.iter().zip(actions.actions()) {
        let after = a.apply(&pose, 1.0).pos.distance_m(Ne::new(102.5, 152.5));
        let expected = 0.2 * (50.0 - after) / 5.0;
        assert!((v - expected).abs() < 1e-9, "{a:?}: {v} vs {expected}");
    }
    let east = actions.actions().iter().position(|a| a.velocity_mps.east_m > 4.9).unwrap();
    let west = actions.actions().iter().position(|a| a.velocity_mps.east_m < -4.9).unwrap();
    assert!((values[east] - 0.2).abs() < 1e-9 && (values[west] + 0.2).abs() < 1e-9);
}

#[test]
fn a_belief_spread_around_the_vehicle_gives_almost_no_preference() {
    let actions = ActionSet::paper();
    let belief = Belief::uniform(grid());
    let pose = Pose::new(Ne::new(100.0, 100.0), 0.0);
    let mut values = vec![0.0; actions.count()];
    let sensor = SensorModel::Fov(FovSensor::paper());
    Decision::new(&belief, &pose, &sensor, &actions, 1.0)
        .with_approach(Approach::new(1.0))
        .add_approach_bonus(&mut values);
    // Moving 5 m off the centre of a uniform 200 m square lengthens the expected distance by < 1%
    // of the step; every direction is the same by symmetry.
    for v in &values {
        assert!(*v < 0.0 && *v > -0.05, "{v}");
    }
    let spread =
        values.iter().cloned().fold(f64::MIN, f64::max) - values.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread < 1e-3, "{spread}");
}

#[test]
fn expected_distance_is_the_mass_weighted_mean() {
    let g = grid();
    let a = g.cell_of(Ne::new(12.5, 12.5)).unwrap();
    let b = g.cell_of(Ne::new(12.5, 52.5)).unwrap();
    let weights = (0..g.len())
        .map(|i| {
            if i == a {
                3.0
            } else if i == b {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    let belief = Belief::from_weights(g, weights).unwrap();
    // From the first cell's centre: 0.75 · 0 m + 0.25 · 40 m.
    assert!((expected_distance_m(&belief, Ne::new(12.5, 12.5)) - 10.0).abs() < 1e-9);
}

#[test]
fn the_weight_trades_information_for_closing() {
    // Belief: one cell 40 m north of the vehicle (0.6) and one 40 m east (0.4). Information depends
    // almost only on the heading here; the closing is largest flying north-east, between the two.
    let g = grid();
    let north = g.cell_of(Ne::new(142.5, 102.5)).unwrap();
    let east = g.cell_of(Ne::new(102.5, 142.5)).unwrap();
    let weights = (0..g.len())
        .map(|i| {
            if i == north {
                0.6
            } else if i == east {
                0.4
            } else {
                0.0
            }
        })
        .collect();
    let belief = Belief::from_weights(g, weights).unwrap();
    let sensor = SensorModel::Fov(FovSensor::paper());
    let actions = ActionSet::paper();
    let pose = Pose::new(Ne::new(102.5, 102.5), 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut choose = |w: f64| {
        Planner::Greedy.choose(
            &Decision::new(&belief, &pose, &sensor, &actions, 1.0).with_approach(Approach::new(w)),
            &mut rng,
        )
    };
    let pulled = actions.actions()[choose(10.0)];
    assert!(pulled.velocity_mps.north_m > 3.0 && pulled.velocity_mps.east_m > 3.0, "{pulled:?}");
    // Weight 0 is the paper's planner: the choice is the information argmax, and here it is not
    // the north-east one.
    let plain = choose(0.0);
    let info: Vec<f64> =
        actions.actions().iter().map(|a| sensor.information_nats(&a.apply(&pose, 1.0), &belief)).collect();
    let best = info.iter().cloned().fold(f64::MIN, f64::max);
    assert!(best > 0.01);
    assert_eq!(info[plain], best);
    assert_ne!(actions.actions()[plain].velocity_mps, pulled.velocity_mps);
}
