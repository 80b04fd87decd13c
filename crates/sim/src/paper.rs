//! The paper's published numbers, to overlay on figures and to check against.

use foxhunt_core::{Planner, SensorKind};

/// Table I: mean localization time, s.
pub const TABLE: [(SensorKind, Planner, f64); 5] = [
    (SensorKind::Fov, Planner::Greedy, 30.8),
    (SensorKind::Fov, Planner::Random, 499.0),
    (SensorKind::Ib, Planner::Greedy, 17.5),
    (SensorKind::Ib, Planner::Random, 115.0),
    (SensorKind::Rfb, Planner::Greedy, 99.2),
];

/// The cone-width figure: (mistake rate, [(cone width deg, mean s)]).
pub const CONE_WIDTH: [(f64, [(f64, f64); 4]); 3] = [
    (0.10, [(120.0, 30.065), (140.0, 28.063), (160.0, 26.361), (180.0, 20.165)]),
    (0.05, [(120.0, 24.698), (140.0, 24.034), (160.0, 22.025), (180.0, 16.919)]),
    (0.01, [(120.0, 21.435), (140.0, 20.299), (160.0, 19.438), (180.0, 15.019)]),
];

/// The sample-rate figure: (rate Hz, mean s).
pub const RATE: [(f64, f64); 8] = [
    (1.0, 30.829),
    (2.0, 21.9325),
    (3.0, 17.111666666666665),
    (4.0, 14.18775),
    (5.0, 12.368),
    (7.0, 10.487285714285713),
    (10.0, 9.9403),
    (20.0, 9.90285),
];

/// The snapshot figure's max-norm traces, CSV `modality,time_s,max_norm`.
pub const SNAPSHOT_CSV: &str = include_str!("../data/paper_snapshot_maxnorm.csv");

pub fn table_value(sensor: SensorKind, policy: Planner) -> Option<f64> {
    TABLE.iter().find(|(s, p, _)| *s == sensor && *p == policy).map(|t| t.2)
}

pub fn cone_width_value(mistake_rate: f64, cone_width_deg: f64) -> Option<f64> {
    CONE_WIDTH
        .iter()
        .find(|(mu, _)| (mu - mistake_rate).abs() < 1e-9)
        .and_then(|(_, pts)| pts.iter().find(|(a, _)| (a - cone_width_deg).abs() < 1e-9))
        .map(|p| p.1)
}

pub fn rate_value(rate_hz: f64) -> Option<f64> {
    RATE.iter().find(|(r, _)| (r - rate_hz).abs() < 1e-9).map(|p| p.1)
}

/// The snapshot traces as (modality, time s, max-norm) rows.
pub fn snapshot() -> Vec<(String, f64, f64)> {
    SNAPSHOT_CSV
        .lines()
        .skip(1)
        .filter_map(|line| {
            let mut f = line.split(',');
            let m = f.next()?.to_string();
            let t = f.next()?.parse().ok()?;
            let v = f.next()?.parse().ok()?;
            Some((m, t, v))
        })
        .collect()
}
