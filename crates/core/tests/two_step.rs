//! The two-step planner against a brute force computed the obvious way (a Bayes posterior per outcome,
//! the brute-force expected entropy reduction at every pose), its gain over greedy, its greedy
//! fallback and its determinism.

use foxhunt_core::sensor::{BearingLikelihood, BearingSensor, FovSensor};
use foxhunt_core::two_step::TwoStep;
use foxhunt_core::{ActionSet, Belief, Decision, Grid, Ne, Planner, Pose, SensorModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A belief after `n` observations of a transmitter at `target` from random poses in the area.
fn shaped_belief(sensor: &SensorModel, grid: &Grid, target: Ne, n: usize, rng: &mut ChaCha8Rng) -> Belief {
    let mut belief = Belief::uniform(grid.clone());
    let mut like = vec![0.0; grid.len()];
    let far = grid.far_corner();
    for _ in 0..n {
        let pose = Pose::new(
            Ne::new(rng.random_range(0.0..far.north_m), rng.random_range(0.0..far.east_m)),
            rng.random_range(0.0..360.0),
        );
        let obs = sensor.sample(&pose, target, rng);
        sensor.likelihood(&pose, &obs, grid, &mut like).unwrap();
        belief.update(&like).unwrap();
    }
    belief
}

fn random_pose(grid: &Grid, rng: &mut ChaCha8Rng) -> Pose {
    let far = grid.far_corner();
    Pose::new(
        Ne::new(rng.random_range(-10.0..far.north_m + 10.0), rng.random_range(-10.0..far.east_m + 10.0)),
        rng.random_range(-180.0..540.0),
    )
}

/// The exact two-step value of every action, the slow way.
fn brute_force_values(
    belief: &Belief,
    pose: &Pose,
    sensor: &SensorModel,
    actions: &ActionSet,
    dt_s: f64,
) -> Vec<f64> {
    let grid = belief.grid();
    let mut like = vec![0.0; grid.len()];
    actions
        .actions()
        .iter()
        .map(|a1| {
            let pose1 = a1.apply(pose, dt_s);
            let mut value = sensor.information_brute_force(&pose1, belief);
            for (k, obs) in sensor.outcomes().iter().enumerate() {
                sensor.outcome_likelihood(&pose1, k, obs, grid, &mut like);
                let p: f64 = belief.mass().iter().zip(&like).map(|(b, l)| b * l).sum();
                if p == 0.0 {
                    continue;
                }
                let mut posterior = belief.clone();
                posterior.update(&like).unwrap();
                let best = actions
                    .actions()
                    .iter()
                    .map(|a2| sensor.information_brute_force(&a2.apply(&pose1, dt_s), &posterior))
                    .fold(f64::NEG_INFINITY, f64::max);
                value += p * best;
            }
            value
        })
        .collect()
}

fn argmax(v: &[f64]) -> usize {
    foxhunt_core::planner::argmax(v.iter().copied())
}

/// Values agree to `tol` nats, and the chosen action is the brute force's best, or within `tol` of it
/// when the brute force itself has a near-tie (rounding may then order the two either way).
fn check_against_brute_force(
    sensor: &SensorModel,
    grid: &Grid,
    actions: &ActionSet,
    cases: &[usize],
    seed: u64,
    tol: f64,
) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut planner = TwoStep::default();
    let mut pruned_cases = 0;
    for &n in cases {
        let target = Ne::new(rng.random_range(0.0..grid.far_corner().north_m), rng.random_range(0.0..30.0));
        let belief = shaped_belief(sensor, grid, target, n, &mut rng);
        if TwoStep::planning_cells(&belief) < grid.len() {
            pruned_cases += 1;
        }
        for _ in 0..3 {
            let pose = random_pose(grid, &mut rng);
            let slow = brute_force_values(&belief, &pose, sensor, actions, 1.0);
            let fast = planner.values(&belief, &pose, sensor, actions, 1.0).to_vec();
            for (i, (f, s)) in fast.iter().zip(&slow).enumerate() {
                assert!((f - s).abs() <= tol, "n={n} pose={pose:?} action {i}: fast {f} vs brute force {s}");
            }
            let chosen = planner.choose(&Decision::new(&belief, &pose, sensor, actions, 1.0));
            assert_eq!(chosen, argmax(&fast));
            let best = argmax(&slow);
            let runner_up =
                slow.iter().enumerate().filter(|&(i, _)| i != best).map(|(_, &v)| v).fold(f64::MIN, f64::max);
            if slow[best] - runner_up > 2.0 * tol {
                assert_eq!(chosen, best, "n={n} pose={pose:?}");
            } else {
                assert!(slow[best] - slow[chosen] <= 2.0 * tol);
            }
        }
    }
    // The cases must include beliefs concentrated enough to plan on a box smaller than the grid.
    assert!(pruned_cases > 0, "no case exercised the planning box");
}

#[test]
fn fov_values_and_choice_equal_brute_force() {
    let grid = Grid::square(60.0, 5.0).unwrap();
    let actions = ActionSet::paper();
    check_against_brute_force(
        &SensorModel::Fov(FovSensor::paper()),
        &grid,
        &actions,
        &[0, 1, 4, 12, 60],
        11,
        1e-9,
    );
    let sharp = SensorModel::Fov(FovSensor::new(90.0, 0.02).unwrap());
    check_against_brute_force(&sharp, &grid, &actions, &[2, 8, 30], 12, 1e-9);
}

#[test]
fn bearing_values_and_choice_equal_brute_force() {
    // The bearing ignores heading, which takes the shortcut of one evaluation per velocity; its 36
    // outcomes exercise the neglected-outcome rule (most bins cannot occur once the belief narrows).
    let grid = Grid::square(30.0, 5.0).unwrap();
    let actions = ActionSet::new(5.0, 4, &[0.0, 10.0], false).unwrap();
    let sensor = SensorModel::Bearing(BearingSensor::new(5.0, BearingLikelihood::Binned).unwrap());
    // The bearing's fast information differs from its brute force by up to 5e-7 nats (table
    // interpolation, see tests/information.rs); a two-step value holds two such terms.
    check_against_brute_force(&sensor, &grid, &actions, &[0, 2, 8], 13, 1.5e-6);
}

#[test]
fn two_step_beats_greedy_by_its_own_objective() {
    // Greedy's choice (from the greedy planner itself) scored by the brute-force two-step objective is
    // never better than the two-step choice, and on some beliefs it is clearly worse: myopia costs.
    let grid = Grid::square(60.0, 5.0).unwrap();
    let sensor = SensorModel::Fov(FovSensor::paper());
    let actions = ActionSet::paper();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut planner = TwoStep::default();
    let (mut differ, mut largest_gain) = (0, 0.0f64);
    for trial in 0..30 {
        let target = Ne::new(rng.random_range(0.0..60.0), rng.random_range(0.0..60.0));
        let belief = shaped_belief(&sensor, &grid, target, trial % 6, &mut rng);
        let pose = random_pose(&grid, &mut rng);
        let greedy = Planner::Greedy.choose(&Decision::new(&belief, &pose, &sensor, &actions, 1.0), &mut rng);
        let chosen = planner.choose(&Decision::new(&belief, &pose, &sensor, &actions, 1.0));
        let slow = brute_force_values(&belief, &pose, &sensor, &actions, 1.0);
        let gain = slow[chosen] - slow[greedy];
        assert!(gain >= -1e-9, "trial {trial}: two-step {} < greedy {}", slow[chosen], slow[greedy]);
        if chosen != greedy {
            differ += 1;
        }
        largest_gain = largest_gain.max(gain);
    }
    assert!(differ >= 3, "two-step chose like greedy in {} of 30 cases", 30 - differ);
    assert!(largest_gain > 1e-3, "largest two-step gain over greedy {largest_gain} nats");
}

#[test]
fn falls_back_to_greedy_above_max_work() {
    let grid = Grid::square(100.0, 5.0).unwrap();
    let sensor = SensorModel::Fov(FovSensor::paper());
    let actions = ActionSet::paper();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut greedy_only = TwoStep::new(0);
    let mut full = TwoStep::new(usize::MAX);
    let mut differ = 0;
    for n in [1, 2, 3, 5, 8] {
        let belief = shaped_belief(&sensor, &grid, Ne::new(30.0, 70.0), n, &mut rng);
        let pose = random_pose(&grid, &mut rng);
        let greedy = Planner::Greedy.choose(&Decision::new(&belief, &pose, &sensor, &actions, 1.0), &mut rng);
        assert_eq!(greedy_only.choose(&Decision::new(&belief, &pose, &sensor, &actions, 1.0)), greedy);
        if full.choose(&Decision::new(&belief, &pose, &sensor, &actions, 1.0)) != greedy {
            differ += 1;
        }
    }
    // Otherwise the assertion above would not tell the fallback from the two-step.
    assert!(differ > 0);
    // The default budget counts outcomes: 36 bearing bins over 400 cells is over it, 2 bits is not.
    let bearing = SensorModel::Bearing(BearingSensor::new(5.0, BearingLikelihood::Binned).unwrap());
    let belief = shaped_belief(&bearing, &grid, Ne::new(30.0, 70.0), 1, &mut rng);
    let pose = Pose::new(Ne::new(50.0, 50.0), 0.0);
    let greedy = Planner::Greedy.choose(&Decision::new(&belief, &pose, &bearing, &actions, 1.0), &mut rng);
    assert_eq!(TwoStep::default().choose(&Decision::new(&belief, &pose, &bearing, &actions, 1.0)), greedy);
    assert!(400 * 2 <= TwoStep::default().max_work() && 400 * 36 > TwoStep::default().max_work());
}

#[test]
fn planning_box_shrinks_as_the_belief_concentrates() {
    let grid = Grid::square(200.0, 5.0).unwrap();
    let sensor = SensorModel::Fov(FovSensor::paper());
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    assert_eq!(TwoStep::planning_cells(&Belief::uniform(grid.clone())), 1600);
    let belief = shaped_belief(&sensor, &grid, Ne::new(120.0, 40.0), 150, &mut rng);
    let cells = TwoStep::planning_cells(&belief);
    assert!(cells < 800, "{cells} cells in the planning box after 150 observations");
    let box_mass: f64 = belief.mass().iter().filter(|&&m| m > 1e-12 / 1600.0).sum();
    assert!(box_mass > 1.0 - 1e-12);
}

#[test]
fn deterministic_and_independent_of_earlier_calls() {
    let grid = Grid::square(200.0, 5.0).unwrap();
    let sensor = SensorModel::Fov(FovSensor::paper());
    let actions = ActionSet::new(5.0, 8, &[0.0, 10.0, 30.0], false).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let a = shaped_belief(&sensor, &grid, Ne::new(20.0, 180.0), 3, &mut rng);
    let b = shaped_belief(&sensor, &grid, Ne::new(150.0, 60.0), 90, &mut rng);
    let pose = Pose::new(Ne::new(90.0, 110.0), 37.0);
    let fresh = |belief: &Belief| TwoStep::default().values(belief, &pose, &sensor, &actions, 1.0).to_vec();
    let (first_a, first_b) = (fresh(&a), fresh(&b));
    let mut reused = TwoStep::default();
    for belief in [&a, &b, &a, &b] {
        let want = if std::ptr::eq(belief, &a) { &first_a } else { &first_b };
        let got = reused.values(belief, &pose, &sensor, &actions, 1.0);
        assert!(got.iter().zip(want).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
    assert_eq!(reused.choose(&Decision::new(&a, &pose, &sensor, &actions, 1.0)), argmax(&first_a));
}
