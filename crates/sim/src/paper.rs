//! The paper's published numbers, to overlay on figures and to check against.

use foxhunt_core::{Planner, SensorKind};

use crate::studies::TraceModality;

/// A row of the paper's Table I, the one place that names them: its sensor, its planner, the mean
/// localization time the paper reports, and how `--rows` spells it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableRow {
    FovGreedy,
    FovRandom,
    IbGreedy,
    IbRandom,
    RfbGreedy,
}

impl TableRow {
    pub const ALL: [TableRow; 5] = [
        TableRow::FovGreedy,
        TableRow::FovRandom,
        TableRow::IbGreedy,
        TableRow::IbRandom,
        TableRow::RfbGreedy,
    ];

    /// The row's sensor, planner and the paper's mean localization time, s.
    pub fn spec(self) -> (SensorKind, Planner, f64) {
        match self {
            TableRow::FovGreedy => (SensorKind::Fov, Planner::Greedy, 30.8),
            TableRow::FovRandom => (SensorKind::Fov, Planner::Random, 499.0),
            TableRow::IbGreedy => (SensorKind::Ib, Planner::Greedy, 17.5),
            TableRow::IbRandom => (SensorKind::Ib, Planner::Random, 115.0),
            TableRow::RfbGreedy => (SensorKind::Rfb, Planner::Greedy, 99.2),
        }
    }

    pub fn sensor(self) -> SensorKind {
        self.spec().0
    }

    pub fn planner(self) -> Planner {
        self.spec().1
    }

    /// The paper's mean localization time, s.
    pub fn paper_s(self) -> f64 {
        self.spec().2
    }

    /// As `--rows` spells it: `fov-greedy`.
    pub fn name(self) -> String {
        format!("{}-{}", self.sensor().name(), self.planner().name())
    }

    /// As tables and figures label it: `fov greedy`.
    pub fn label(self) -> String {
        format!("{} {}", self.sensor().name(), self.planner().name())
    }
}

impl std::str::FromStr for TableRow {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|r| r.name() == s).ok_or_else(|| {
            let names: Vec<String> = Self::ALL.iter().map(|r| r.name()).collect();
            format!("expected one of {}, got {s:?}", names.join(", "))
        })
    }
}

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
pub fn snapshot() -> Vec<(TraceModality, f64, f64)> {
    SNAPSHOT_CSV
        .lines()
        .skip(1)
        .filter_map(|line| {
            let mut f = line.split(',');
            let m = f.next()?.parse().ok()?;
            let t = f.next()?.parse().ok()?;
            let v = f.next()?.parse().ok()?;
            Some((m, t, v))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_spell_back_and_the_snapshot_reads_whole() {
        for row in TableRow::ALL {
            assert_eq!(row.name().parse::<TableRow>(), Ok(row));
        }
        assert!("fov-two-step".parse::<TableRow>().unwrap_err().contains("fov-greedy"));
        let rows = snapshot();
        assert_eq!(rows.len(), SNAPSHOT_CSV.lines().count() - 1, "every line of the snapshot parses");
        for m in TraceModality::ALL {
            assert!(rows.iter().any(|r| r.0 == m), "{m:?}");
        }
    }
}
