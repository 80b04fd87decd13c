//! The journal's records: one JSON object per line, a header first, then ticks, events and belief
//! snapshots in time order, and an end record. Documented, with a sample, in `docs/journal.md`.
//!
//! Every number is written as serde_json writes an `f64` (the shortest text that reads back to the
//! same bits), so a replay from the journal feeds the hunt exactly what it saw.

use foxhunt_core::antenna::AntennaModel;
use foxhunt_core::{
    Belief, Command, Grid, Hunt, HuntConfig, Ne, NoiseEstimate, Observation, Pose, Square, Verdict,
};
use serde::{Deserialize, Serialize};

/// The schema this build writes. A reader takes any minor version of its major and refuses a newer
/// major (whose records it may misread). A minor only adds fields, which an older reader ignores (so
/// the records do not deny unknown fields); 1.1 added `radio.out_of_band`, 1.2 a tick's `filter` and
/// the end's `second`, 1.3 the end's `claim`.
pub const SCHEMA: Schema = Schema { major: 1, minor: 3 };

/// `major.minor`, written as the string "1.0".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Schema {
    pub major: u32,
    pub minor: u32,
}

impl From<Schema> for String {
    fn from(s: Schema) -> String {
        format!("{}.{}", s.major, s.minor)
    }
}

impl TryFrom<String> for Schema {
    type Error = String;
    fn try_from(text: String) -> Result<Self, String> {
        let bad = || format!("schema {text:?}: expected MAJOR.MINOR, e.g. \"1.0\"");
        let (major, minor) = text.split_once('.').ok_or_else(bad)?;
        Ok(Schema { major: major.parse().map_err(|_| bad())?, minor: minor.parse().map_err(|_| bad())? })
    }
}

impl std::fmt::Display for Schema {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}", self.major, self.minor)
    }
}

/// What wrote the journal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    /// A real aircraft (`foxhunt fly`), dongles or a virtual transmitter.
    Fly,
    /// `foxhunt demo`: the simulated copter and a virtual transmitter.
    Demo,
    /// `foxhunt sim trace`: the Monte Carlo model, no radio and no vehicle.
    Sim,
}

/// Where the local frame sits on the Earth: `lat_deg, lon_deg` is the local point `centre_ne` (the
/// search area's centre).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Origin {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub centre_ne: Ne,
}

/// What is known of the world in a simulated hunt (never in a real flight): where the transmitter
/// was, and how the world differed from the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    pub tx_ne: Ne,
    /// The world's mistake rate, if not the model's (the FOV cone model).
    pub mistake_rate: Option<f64>,
    /// The world's noise σ of the dB difference, if not the model's.
    pub soft_sd_db: Option<f64>,
    /// A second transmitter on the frequency, where there is one (schema 1.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second_tx_ne: Option<Ne>,
}

/// The first record: everything needed to replay and to interpret the rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub schema: Schema,
    pub source: Source,
    /// `CARGO_PKG_VERSION` of the writer.
    pub foxhunt_version: String,
    /// The writer's git commit, when it was built from a checkout.
    pub git_commit: Option<String>,
    /// UTC, RFC 3339.
    pub created_utc: String,
    /// The full configuration the hunt was built from (`Hunt::new`).
    pub hunt: HuntConfig,
    /// The antenna model in force (the configured one, or the shipped default), resolved.
    pub antenna_model: AntennaModel,
    /// Seed of the hunt's random stream (the random planner's).
    pub seed: u64,
    /// The geodetic origin (none for a Monte Carlo run).
    pub origin: Option<Origin>,
    /// Simulated runs only.
    pub truth: Option<Truth>,
    /// Where the observations came from, as given (`sim:tx=…`, `rtlsdr:…`, …).
    pub radio: Option<String>,
    /// Ticks between belief snapshots.
    pub snapshot_every: u32,
}

/// One measurement window's radio record, as measured (before any conversion).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Radio {
    pub front_db: Option<f32>,
    pub rear_db: Option<f32>,
    /// front − rear − channel offset, dB.
    pub diff_db: Option<f64>,
    pub snr_db: Option<f32>,
    /// Frames that held a pulse (pulse-gated windows), if gated.
    pub pulse_frames: Option<u32>,
    /// Why the window gave no observation.
    pub reason: Option<String>,
    /// A louder signal outside the channel, which did not count (schema 1.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub out_of_band: Option<OutOfBand>,
}

/// A signal louder than the channel's own, outside it: a warning, not an observation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutOfBand {
    /// `front` or `rear`.
    pub antenna: String,
    /// How far it stood above that antenna's in-channel peak, dB.
    pub above_channel_db: f32,
    /// Its offset from the tuned centre, Hz.
    pub offset_hz: f64,
}

/// What the belief looked like after a tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BeliefStats {
    pub max_norm: f64,
    pub entropy_nats: f64,
    /// Centre of the most probable cell.
    pub estimate: Ne,
    pub region95_area_m2: f64,
    /// Radius about the estimate holding 95% of the belief, m.
    pub radius95_m: f64,
}

impl BeliefStats {
    pub fn of(belief: &Belief) -> Self {
        let s = belief.summary();
        Self {
            max_norm: s.max_norm,
            entropy_nats: s.entropy_nats,
            estimate: s.max_cell_centre,
            region95_area_m2: s.region95_area_m2,
            radius95_m: belief.radius_containing_m(s.max_cell_centre, 0.95),
        }
    }
}

/// What the hunt holds besides its belief, after a tick (schema 1.2; empty: it holds nothing more).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct FilterState {
    /// Once the hunt has gone on to a second transmitter (`Hunt::peeled_at`): the belief the first's
    /// location rests on. The tick's `belief` is then the second's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first: Option<BeliefStats>,
    /// What the filter has learnt of its sensor's noise, and of the transmitter's duty and range with
    /// a link model, when it weighs hypotheses (`Hunt::noise_estimate`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<NoiseEstimate>,
}

impl FilterState {
    pub fn of(hunt: &Hunt) -> Self {
        Self {
            first: hunt.peeled_at().and(hunt.first_belief()).map(BeliefStats::of),
            noise: hunt.noise_estimate(),
        }
    }

    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }
}

/// One call of `Hunt::step`: what went in and what came out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tick {
    /// Its number, from 0.
    pub tick: u64,
    /// The hunt time given to `step`, s.
    pub t_s: f64,
    /// The pose given to `step` (at the radio window's mid-time).
    pub pose: Pose,
    pub lat_deg: Option<f64>,
    pub lon_deg: Option<f64>,
    pub radio: Option<Radio>,
    /// The observation given to `step` (`None`: no usable one this tick).
    pub observation: Option<Observation>,
    /// Why `step` refused it, if it did.
    pub refused: Option<String>,
    pub verdict: Option<Verdict>,
    pub command: Command,
    pub belief: BeliefStats,
    /// The autopilot's mode when the tick was taken.
    pub mode: Option<String>,
    #[serde(default, skip_serializing_if = "FilterState::is_empty")]
    pub filter: FilterState,
}

/// Something that happened: a failsafe, a mode change, a fence correction, the verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub t_s: f64,
    /// snake_case, e.g. `pilot_took_over`, `telemetry_lost`, `verdict`.
    pub kind: String,
    /// The sentence that was printed.
    pub text: String,
    /// The event's own fields.
    pub details: serde_json::Value,
}

/// The belief after tick `tick`, compactly: the cells holding more than `SNAPSHOT_MIN_MASS`, masses
/// as f32 (a picture and an analysis need no more; a replay re-runs the filter instead).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub tick: u64,
    pub t_s: f64,
    pub grid: Grid,
    /// (cell index, mass).
    pub cells: Vec<(u32, f32)>,
}

/// Ticks between belief snapshots unless a writer is told otherwise.
pub const DEFAULT_SNAPSHOT_EVERY: u32 = 5;

/// Cells below this mass are left out of a snapshot.
pub const SNAPSHOT_MIN_MASS: f64 = 1e-6;

impl Snapshot {
    pub fn of(tick: u64, t_s: f64, belief: &Belief) -> Self {
        let cells = belief
            .mass()
            .iter()
            .enumerate()
            .filter(|&(_, &m)| m > SNAPSHOT_MIN_MASS)
            .map(|(i, &m)| (i as u32, m as f32))
            .collect();
        Self { tick, t_s, grid: belief.grid().clone(), cells }
    }

    /// The masses per cell (zero where left out).
    pub fn masses(&self) -> Vec<f64> {
        let mut m = vec![0.0; self.grid.len()];
        for &(i, v) in &self.cells {
            if let Some(cell) = m.get_mut(i as usize) {
                *cell = f64::from(v);
            }
        }
        m
    }
}

/// How the hunt ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct End {
    pub t_s: f64,
    /// `located`, `outside`, `capped`, `interrupted` or `radio-failed`.
    pub end: String,
    pub belief: BeliefStats,
    /// The estimate's position: `claim`'s centre when there is one, else `belief.estimate`.
    pub lat_deg: Option<f64>,
    pub lon_deg: Option<f64>,
    /// What the verdict claims (schema 1.3), when the hunt claims squares at sub-cell offsets
    /// (`Hunt::claimed_square`): a square of one cell's side about a point that need not be a cell's
    /// centre, and the belief's mass in it. `belief.estimate` stays the most probable cell's centre.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub claim: Option<Square>,
    /// Two transmitters (schema 1.2): when the hunt went on to look for a second, `belief` is the
    /// first's and this the second's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second: Option<SecondEnd>,
}

/// The second transmitter's part of the end record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SecondEnd {
    /// Whether the hunt located it (else `belief` is where it looked, not a claim).
    pub located: bool,
    pub belief: BeliefStats,
    pub lat_deg: Option<f64>,
    pub lon_deg: Option<f64>,
}

/// One line of the journal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "record", rename_all = "snake_case")]
pub enum Record {
    Header(Box<Header>),
    Tick(Box<Tick>),
    Event(Event),
    Snapshot(Snapshot),
    End(End),
}

impl Record {
    /// The record's time, s (the header's is 0).
    pub fn t_s(&self) -> f64 {
        match self {
            Record::Header(_) => 0.0,
            Record::Tick(t) => t.t_s,
            Record::Event(e) => e.t_s,
            Record::Snapshot(s) => s.t_s,
            Record::End(e) => e.t_s,
        }
    }
}
