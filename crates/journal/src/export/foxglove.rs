//! MCAP for Foxglove: JSON messages on JSON-schema channels, named after Foxglove's own schemas where
//! one fits so its panels draw them (3D, Map, Log), and foxhunt's own for the rest (Plot, Raw
//! Messages).
//!
//! | topic | schema | one message per |
//! |---|---|---|
//! | `/pose` | `foxglove.PoseInFrame` | tick |
//! | `/fix` | `foxglove.LocationFix` | tick (only with an origin) |
//! | `/observation` | `foxhunt.Observation` | tick: the radio window and the observation given to the filter |
//! | `/hunt` | `foxhunt.HuntState` | tick: the command, the belief's figures, the verdict, the mode |
//! | `/belief` | `foxglove.Grid` | belief snapshot: the cell masses as f32 |
//! | `/events` | `foxglove.Log` | event |
//!
//! Frame `hunt` is the local frame as Foxglove wants it: x east, y north, z up, metres from the
//! local origin (the search area's south-west corner). Log times are the header's `created_utc` (read
//! as hunt time 0) plus each record's `t_s`; a header whose time does not read as RFC 3339 gives
//! times from 0, with a warning. The header itself is the `foxhunt` metadata record.
//!
//! Chunks are left uncompressed: a flight's export is a few MB, and no C codec needs building.

use std::collections::BTreeMap;
use std::io::Cursor;

use base64::Engine as _;
use foxhunt_core::{Command, LocalFrame, Ne, Observation};
use serde_json::{Value, json};

use super::{ExportError, frame};
use crate::reader::Journal;
use crate::schema::{Event, Record, Snapshot, Tick};

/// The local frame's name in every message.
pub const FRAME_ID: &str = "hunt";

/// A channel's topic and schema name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    Pose,
    Fix,
    Observation,
    Hunt,
    Belief,
    Events,
}

impl Topic {
    pub const ALL: [Topic; 6] =
        [Topic::Pose, Topic::Fix, Topic::Observation, Topic::Hunt, Topic::Belief, Topic::Events];

    pub fn topic(self) -> &'static str {
        match self {
            Topic::Pose => "/pose",
            Topic::Fix => "/fix",
            Topic::Observation => "/observation",
            Topic::Hunt => "/hunt",
            Topic::Belief => "/belief",
            Topic::Events => "/events",
        }
    }

    pub fn schema_name(self) -> &'static str {
        match self {
            Topic::Pose => "foxglove.PoseInFrame",
            Topic::Fix => "foxglove.LocationFix",
            Topic::Observation => "foxhunt.Observation",
            Topic::Hunt => "foxhunt.HuntState",
            Topic::Belief => "foxglove.Grid",
            Topic::Events => "foxglove.Log",
        }
    }

    /// The channel's JSON schema: the fields this export writes.
    pub fn schema(self) -> Value {
        let properties = match self {
            Topic::Pose => json!({
                "timestamp": time(),
                "frame_id": string(),
                "pose": pose(),
            }),
            Topic::Fix => json!({
                "timestamp": time(),
                "frame_id": string(),
                "latitude": number(),
                "longitude": number(),
                "altitude": number(),
                "position_covariance": { "type": "array", "items": number(), "minItems": 9, "maxItems": 9 },
                "position_covariance_type": { "type": "integer", "description": "0: unknown" },
                "heading": { "type": "number", "description": "radians clockwise from north" },
            }),
            Topic::Observation => json!({
                "timestamp": time(),
                "tick": integer(),
                "t_s": number(),
                "front_db": optional("number"),
                "rear_db": optional("number"),
                "diff_db": { "type": ["number", "null"], "description": "front - rear - channel offset, dB" },
                "snr_db": optional("number"),
                "pulse_frames": optional("integer"),
                "reason": { "type": ["string", "null"], "description": "why the window gave no observation" },
                "observation": {
                    "type": ["object", "null"],
                    "description": "what the filter was given",
                    "properties": {
                        "kind": { "type": "string", "enum": ["fov", "bearing", "soft"] },
                        "front_louder": { "type": "boolean" },
                        "bearing_deg": number(),
                        "diff_db": number(),
                    },
                },
                "refused": { "type": ["string", "null"], "description": "why the filter refused it" },
            }),
            Topic::Hunt => json!({
                "timestamp": time(),
                "tick": integer(),
                "t_s": number(),
                "command": {
                    "type": "object",
                    "properties": {
                        "kind": { "type": "string", "enum": ["move", "measure-at", "hold"] },
                        "velocity_north_mps": optional("number"),
                        "velocity_east_mps": optional("number"),
                        "yaw_rate_deg_s": optional("number"),
                        "at_north_m": optional("number"),
                        "at_east_m": optional("number"),
                    },
                },
                "max_norm": number(),
                "entropy_nats": number(),
                "estimate": { "type": "object", "properties": { "north_m": number(), "east_m": number() } },
                "region95_area_m2": number(),
                "radius95_m": { "type": ["number", "null"], "description": "null: no finite radius" },
                "verdict": optional("string"),
                "mode": optional("string"),
            }),
            Topic::Belief => json!({
                "timestamp": time(),
                "frame_id": string(),
                "pose": pose(),
                "column_count": integer(),
                "cell_size": { "type": "object", "properties": { "x": number(), "y": number() } },
                "row_stride": integer(),
                "cell_stride": integer(),
                "fields": {
                    "type": "array",
                    "items": {
                        "type": "object",
                        "properties": {
                            "name": string(),
                            "offset": integer(),
                            "type": { "type": "integer", "description": "7: FLOAT32" },
                        },
                    },
                },
                "data": { "type": "string", "contentEncoding": "base64" },
            }),
            Topic::Events => json!({
                "timestamp": time(),
                "level": { "type": "integer", "description": "2: INFO" },
                "message": string(),
                "name": string(),
                "file": string(),
                "line": integer(),
            }),
        };
        json!({ "title": self.schema_name(), "type": "object", "properties": properties })
    }
}

fn number() -> Value {
    json!({ "type": "number" })
}

fn integer() -> Value {
    json!({ "type": "integer" })
}

fn string() -> Value {
    json!({ "type": "string" })
}

fn optional(kind: &str) -> Value {
    json!({ "type": [kind, "null"] })
}

fn time() -> Value {
    json!({ "type": "object", "properties": { "sec": integer(), "nsec": integer() } })
}

fn xyz() -> Value {
    json!({ "type": "object", "properties": { "x": number(), "y": number(), "z": number() } })
}

fn pose() -> Value {
    json!({
        "type": "object",
        "properties": {
            "position": xyz(),
            "orientation": { "type": "object", "properties": { "x": number(), "y": number(), "z": number(), "w": number() } },
        },
    })
}

/// Unix nanoseconds of hunt time 0: the header's `created_utc`, or 0 when it does not read.
pub fn time_base_ns(journal: &Journal) -> Option<u64> {
    let created = &journal.header.created_utc;
    let parsed = time::OffsetDateTime::parse(created, &time::format_description::well_known::Rfc3339);
    match parsed.map(|t| u64::try_from(t.unix_timestamp_nanos())) {
        Ok(Ok(ns)) => Some(ns),
        _ => {
            tracing::warn!(
                "{}: created_utc {created:?} is not an RFC 3339 time after 1970: MCAP times start from 0",
                journal.path.display()
            );
            None
        }
    }
}

fn timestamp(ns: u64) -> Value {
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

/// `p` in frame `hunt` (x east, y north).
fn position(p: Ne) -> Value {
    json!({ "x": p.east_m, "y": p.north_m, "z": 0.0 })
}

fn pose_message(t: &Tick, ns: u64) -> Value {
    // Heading runs clockwise from north; yaw in an x-east, y-north frame runs anticlockwise from east.
    let half_yaw = (90.0 - t.pose.heading_deg).to_radians() / 2.0;
    json!({
        "timestamp": timestamp(ns),
        "frame_id": FRAME_ID,
        "pose": {
            "position": position(t.pose.pos),
            "orientation": { "x": 0.0, "y": 0.0, "z": half_yaw.sin(), "w": half_yaw.cos() },
        },
    })
}

/// No covariance is known (`position_covariance_type` 0).
const UNKNOWN_COVARIANCE: [f64; 9] = [0.0; 9];

fn fix_message(t: &Tick, frame: &LocalFrame, ns: u64) -> Value {
    let placed = frame.to_lat_lon(t.pose.pos);
    json!({
        "timestamp": timestamp(ns),
        "frame_id": FRAME_ID,
        "latitude": t.lat_deg.unwrap_or(placed.lat_deg),
        "longitude": t.lon_deg.unwrap_or(placed.lon_deg),
        "altitude": 0.0,
        "position_covariance": UNKNOWN_COVARIANCE,
        "position_covariance_type": 0,
        "heading": t.pose.heading_deg.to_radians(),
    })
}

fn observation_message(t: &Tick, ns: u64) -> Value {
    let radio = t.radio.as_ref();
    let observation = t.observation.map(|o| match o {
        Observation::Fov { front_louder } => json!({ "kind": "fov", "front_louder": front_louder }),
        Observation::Bearing { bearing_deg } => json!({ "kind": "bearing", "bearing_deg": bearing_deg }),
        Observation::Soft { diff_db, .. } => json!({ "kind": "soft", "diff_db": diff_db }),
        Observation::Silent => json!({ "kind": "silent" }),
    });
    json!({
        "timestamp": timestamp(ns),
        "tick": t.tick,
        "t_s": t.t_s,
        "front_db": radio.and_then(|r| r.front_db),
        "rear_db": radio.and_then(|r| r.rear_db),
        "diff_db": radio.and_then(|r| r.diff_db),
        "snr_db": radio.and_then(|r| r.snr_db),
        "pulse_frames": radio.and_then(|r| r.pulse_frames),
        "reason": radio.and_then(|r| r.reason.as_deref()),
        "observation": observation,
        "refused": t.refused,
    })
}

fn hunt_message(t: &Tick, ns: u64) -> Value {
    let command = match t.command {
        Command::Move(a) => json!({
            "kind": "move",
            "velocity_north_mps": a.velocity_mps.north_m,
            "velocity_east_mps": a.velocity_mps.east_m,
            "yaw_rate_deg_s": a.yaw_rate_deg_s,
        }),
        Command::MeasureAt { at } => {
            json!({ "kind": "measure-at", "at_north_m": at.north_m, "at_east_m": at.east_m })
        }
        Command::Hold => json!({ "kind": "hold" }),
    };
    let b = &t.belief;
    json!({
        "timestamp": timestamp(ns),
        "tick": t.tick,
        "t_s": t.t_s,
        "command": command,
        "max_norm": b.max_norm,
        "entropy_nats": b.entropy_nats,
        "estimate": b.estimate,
        "region95_area_m2": b.region95_area_m2,
        // serde_json writes a non-finite number as null, which the schema allows here.
        "radius95_m": b.radius95_m,
        "verdict": t.verdict.map(|v| v.name()),
        "mode": t.mode,
    })
}

/// The snapshot as a Foxglove grid: rows run north and columns east from the grid's south-west
/// corner, which is the journal's own cell order (`row * n_east + col`), so the masses go in as they are.
fn grid_message(s: &Snapshot, ns: u64) -> Value {
    let mut masses = vec![0f32; s.grid.len()];
    for &(i, m) in &s.cells {
        // The reader has checked every index against the grid.
        if let Some(cell) = masses.get_mut(i as usize) {
            *cell = m;
        }
    }
    let bytes: Vec<u8> = masses.iter().flat_map(|m| m.to_le_bytes()).collect();
    let n_east = s.grid.n_east();
    json!({
        "timestamp": timestamp(ns),
        "frame_id": FRAME_ID,
        "pose": {
            "position": position(s.grid.origin()),
            "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 },
        },
        "column_count": n_east,
        "cell_size": { "x": s.grid.cell_m(), "y": s.grid.cell_m() },
        "row_stride": n_east * 4,
        "cell_stride": 4,
        "fields": [{ "name": "mass", "offset": 0, "type": 7 }],
        "data": base64::engine::general_purpose::STANDARD.encode(bytes),
    })
}

fn log_message(e: &Event, ns: u64) -> Value {
    // The sentence that was printed; its fields stay in the journal (a Log panel shows one line).
    json!({
        "timestamp": timestamp(ns),
        "level": 2,
        "message": e.text,
        "name": e.kind,
        "file": "",
        "line": 0,
    })
}

/// A channel added to the file, and its next sequence number.
struct Channel {
    id: u16,
    sequence: u32,
}

struct Out {
    mcap: mcap::Writer<Cursor<Vec<u8>>>,
    base_ns: u64,
}

impl Out {
    fn channel(&mut self, topic: Topic) -> Result<Channel, ExportError> {
        let schema = topic.schema().to_string();
        let schema_id = self.mcap.add_schema(topic.schema_name(), "jsonschema", schema.as_bytes())?;
        let id = self.mcap.add_channel(schema_id, topic.topic(), "json", &BTreeMap::new())?;
        Ok(Channel { id, sequence: 0 })
    }

    /// The log time of hunt time `t_s`, ns.
    fn log_time_ns(&self, t_s: f64) -> u64 {
        // The reader holds every time finite and >= 0.
        self.base_ns.saturating_add((t_s * 1e9).round() as u64)
    }

    fn write(&mut self, channel: &mut Channel, ns: u64, message: &Value) -> Result<(), ExportError> {
        let header = mcap::records::MessageHeader {
            channel_id: channel.id,
            sequence: channel.sequence,
            log_time: ns,
            publish_time: ns,
        };
        channel.sequence += 1;
        self.mcap.write_to_known_channel(&header, message.to_string().as_bytes())?;
        Ok(())
    }
}

/// The journal as an MCAP file's bytes.
pub fn render(journal: &Journal) -> Result<Vec<u8>, ExportError> {
    let frame = frame(journal)?;
    let base = time_base_ns(journal);
    let options = mcap::WriteOptions::new()
        .compression(None)
        .profile("")
        .library(format!("foxhunt {}", env!("CARGO_PKG_VERSION")));
    let mut out = Out { mcap: options.create(Cursor::new(Vec::new()))?, base_ns: base.unwrap_or(0) };
    let mut metadata = BTreeMap::new();
    let header = serde_json::to_string(&journal.header)
        .map_err(|e| ExportError::Encode { format: super::Format::Mcap, source: e.into() })?;
    metadata.insert("header".to_string(), header);
    let time_base = match base {
        Some(_) => format!("created_utc {} is hunt time 0", journal.header.created_utc),
        None => "hunt time from 0 (created_utc did not read)".to_string(),
    };
    metadata.insert("log_time".to_string(), time_base);
    metadata.insert(
        "frame_hunt".to_string(),
        "x east, y north, z up, metres from the local origin (the search area's south-west corner)"
            .to_string(),
    );
    out.mcap.write_metadata(&mcap::records::Metadata { name: "foxhunt".to_string(), metadata })?;
    let mut pose = out.channel(Topic::Pose)?;
    let mut fix = frame.as_ref().map(|_| out.channel(Topic::Fix)).transpose()?;
    let mut observation = out.channel(Topic::Observation)?;
    let mut hunt = out.channel(Topic::Hunt)?;
    let mut belief = out.channel(Topic::Belief)?;
    let mut events = out.channel(Topic::Events)?;
    for record in &journal.records {
        let ns = out.log_time_ns(record.t_s());
        match record {
            Record::Tick(t) => {
                out.write(&mut pose, ns, &pose_message(t, ns))?;
                if let (Some(channel), Some(frame)) = (fix.as_mut(), frame.as_ref()) {
                    out.write(channel, ns, &fix_message(t, frame, ns))?;
                }
                out.write(&mut observation, ns, &observation_message(t, ns))?;
                out.write(&mut hunt, ns, &hunt_message(t, ns))?;
            }
            Record::Snapshot(s) => out.write(&mut belief, ns, &grid_message(s, ns))?,
            Record::Event(e) => out.write(&mut events, ns, &log_message(e, ns))?,
            // The end repeats the last tick's figures; the header is the metadata record.
            Record::End(_) | Record::Header(_) => {}
        }
    }
    out.mcap.finish()?;
    Ok(out.mcap.into_inner().into_inner())
}
