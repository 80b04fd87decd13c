//! The hunt's fine belief (`with_subcells`) and what it reports.

use foxhunt_core::sensor::FovSensor;
use foxhunt_core::{ActionSet, Grid, Hunt, Ne, Observation, Planner, Pose, SensorModel};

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
