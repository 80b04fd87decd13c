//! CSV, one row per tick, for spreadsheets and scripts. Empty cells are absent values (no radio
//! record, no observation, a command without that field, no origin for lat/lon). Numbers are written
//! as the shortest text that reads back to the same value.

use foxhunt_core::{Command, LocalFrame, Observation};
use serde::Serialize;

use super::{ExportError, frame};
use crate::reader::Journal;
use crate::schema::Tick;

/// One tick's row; the field names are the header.
#[derive(Debug, Serialize)]
struct Row<'a> {
    t_s: f64,
    tick: u64,
    north_m: f64,
    east_m: f64,
    heading_deg: f64,
    lat_deg: Option<f64>,
    lon_deg: Option<f64>,
    front_db: Option<f32>,
    rear_db: Option<f32>,
    diff_db: Option<f64>,
    snr_db: Option<f32>,
    pulse_frames: Option<u32>,
    /// Why the window gave no observation.
    reason: Option<&'a str>,
    /// `fov`, `bearing` or `soft`.
    observation: Option<&'static str>,
    /// The observation's value: z (0 or 1), the bearing in degrees, or the dB difference.
    observation_value: Option<f64>,
    refused: Option<&'a str>,
    /// `move`, `measure-at` or `hold`.
    command: &'static str,
    velocity_north_mps: Option<f64>,
    velocity_east_mps: Option<f64>,
    yaw_rate_deg_s: Option<f64>,
    measure_at_north_m: Option<f64>,
    measure_at_east_m: Option<f64>,
    max_norm: f64,
    entropy_nats: f64,
    estimate_north_m: f64,
    estimate_east_m: f64,
    estimate_lat_deg: Option<f64>,
    estimate_lon_deg: Option<f64>,
    region95_area_m2: f64,
    radius95_m: f64,
    verdict: Option<&'static str>,
    mode: Option<&'a str>,
}

impl<'a> Row<'a> {
    fn of(t: &'a Tick, frame: Option<&LocalFrame>) -> Self {
        let radio = t.radio.as_ref();
        let (observation, observation_value) = match t.observation {
            Some(Observation::Fov { front_louder }) => (Some("fov"), Some(f64::from(u8::from(front_louder)))),
            Some(Observation::Bearing { bearing_deg }) => (Some("bearing"), Some(bearing_deg)),
            Some(Observation::Soft { diff_db, .. }) => (Some("soft"), Some(diff_db)),
            Some(Observation::Silent) => (Some("silent"), None),
            None => (None, None),
        };
        let (command, action, at) = match t.command {
            Command::Move(a) => ("move", Some(a), None),
            Command::MeasureAt { at } => ("measure-at", None, Some(at)),
            Command::Hold => ("hold", None, None),
        };
        // The position as recorded, or placed through the origin when the writer left it out.
        let placed = frame.map(|f| f.to_lat_lon(t.pose.pos));
        let lat_deg = t.lat_deg.or(placed.map(|p| p.lat_deg));
        let lon_deg = t.lon_deg.or(placed.map(|p| p.lon_deg));
        let estimate = frame.map(|f| f.to_lat_lon(t.belief.estimate));
        Self {
            t_s: t.t_s,
            tick: t.tick,
            north_m: t.pose.pos.north_m,
            east_m: t.pose.pos.east_m,
            heading_deg: t.pose.heading_deg,
            lat_deg,
            lon_deg,
            front_db: radio.and_then(|r| r.front_db),
            rear_db: radio.and_then(|r| r.rear_db),
            diff_db: radio.and_then(|r| r.diff_db),
            snr_db: radio.and_then(|r| r.snr_db),
            pulse_frames: radio.and_then(|r| r.pulse_frames),
            reason: radio.and_then(|r| r.reason.as_deref()),
            observation,
            observation_value,
            refused: t.refused.as_deref(),
            command,
            velocity_north_mps: action.map(|a| a.velocity_mps.north_m),
            velocity_east_mps: action.map(|a| a.velocity_mps.east_m),
            yaw_rate_deg_s: action.map(|a| a.yaw_rate_deg_s),
            measure_at_north_m: at.map(|p| p.north_m),
            measure_at_east_m: at.map(|p| p.east_m),
            max_norm: t.belief.max_norm,
            entropy_nats: t.belief.entropy_nats,
            estimate_north_m: t.belief.estimate.north_m,
            estimate_east_m: t.belief.estimate.east_m,
            estimate_lat_deg: estimate.map(|p| p.lat_deg),
            estimate_lon_deg: estimate.map(|p| p.lon_deg),
            region95_area_m2: t.belief.region95_area_m2,
            radius95_m: t.belief.radius95_m,
            verdict: t.verdict.map(|v| v.name()),
            mode: t.mode.as_deref(),
        }
    }
}

/// The columns, in `Row`'s order (a test holds them equal). csv names the columns itself only when
/// it writes a first row; a journal with no tick still gets its header this way.
pub const COLUMNS: &[&str] = &[
    "t_s",
    "tick",
    "north_m",
    "east_m",
    "heading_deg",
    "lat_deg",
    "lon_deg",
    "front_db",
    "rear_db",
    "diff_db",
    "snr_db",
    "pulse_frames",
    "reason",
    "observation",
    "observation_value",
    "refused",
    "command",
    "velocity_north_mps",
    "velocity_east_mps",
    "yaw_rate_deg_s",
    "measure_at_north_m",
    "measure_at_east_m",
    "max_norm",
    "entropy_nats",
    "estimate_north_m",
    "estimate_east_m",
    "estimate_lat_deg",
    "estimate_lon_deg",
    "region95_area_m2",
    "radius95_m",
    "verdict",
    "mode",
];

/// The ticks as CSV, the header first.
pub fn render(journal: &Journal) -> Result<Vec<u8>, ExportError> {
    let frame = frame(journal)?;
    let mut out = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
    out.write_record(COLUMNS)?;
    for t in journal.ticks() {
        out.serialize(Row::of(t, frame.as_ref()))?;
    }
    out.into_inner().map_err(|e| ExportError::Csv(e.into_error().into()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxhunt_core::{Action, Ne, Pose};

    #[test]
    fn the_columns_are_the_rows_fields() {
        let tick = Tick {
            tick: 0,
            t_s: 1.0,
            pose: Pose::new(Ne::new(1.0, 2.0), 30.0),
            lat_deg: None,
            lon_deg: None,
            radio: None,
            observation: None,
            refused: None,
            verdict: None,
            command: Command::Move(Action { velocity_mps: Ne::new(1.0, 0.0), yaw_rate_deg_s: 0.0 }),
            belief: crate::BeliefStats {
                max_norm: 0.1,
                entropy_nats: 3.0,
                estimate: Ne::new(5.0, 5.0),
                region95_area_m2: 100.0,
                radius95_m: 10.0,
            },
            mode: None,
            filter: Default::default(),
        };
        let mut out = csv::Writer::from_writer(Vec::new());
        out.serialize(Row::of(&tick, None)).unwrap();
        let text = String::from_utf8(out.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), COLUMNS.join(","));
    }
}
