//! `foxhunt rotate`: the calibration flight. With the aircraft hovering in GUIDED / OFFBOARD at a known
//! distance from a known transmitter, foxhunt holds it still for a while (the noise of the
//! front-minus-rear difference, and its lag-1 autocorrelation), then yaws it in place for `--turns`
//! turns, recording front and rear strength against the transmitter's relative bearing once per radio
//! window. It writes the rotation CSV, fits it with `foxhunt calibrate` in process (antenna model and
//! polar plot beside it), and prints the model.
//!
//! The aircraft is commanded through fly's machinery and nothing else: the same [`Link`], the same
//! [`Streamer`] re-sending a [`Plan`] at 10 Hz (zero velocity, and a yaw rate while turning), the same
//! supervisor deciding every send (GUIDED / OFFBOARD only; silent at a takeover or a telemetry loss;
//! a stalled or silent radio holds; zero velocity, then silence, at the end or at Ctrl-C). A pilot
//! takeover ends the rotation: a turn cut in two is not the steady turn the file promises.

mod noise;
mod record;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, anyhow, bail};
use foxhunt_core::antenna::{AntennaModel, default_model};
use foxhunt_core::geometry::wrap_180;
use foxhunt_core::rotation::MAX_GAP_DEG;
use foxhunt_core::{Action, Geofence, Ne};
use foxhunt_dsp::{BandSpec, PairConfig};
use foxhunt_sdr::observer::corrected_db;
use foxhunt_sdr::{CaptureConfig, DualCapture, Observer, ObserverConfig, RadioRecord};
use foxhunt_vehicle::{
    EventKind, FenceConfig, FlightMode, LatLon, Link, LocalFrame, Plan, RadioState, Streamer, StreamerConfig,
    SupervisorConfig,
};
use serde::Serialize;

use self::noise::StillNoise;
use self::record::Sample;
use crate::cmd::fly::config::{FlyConfig, MavlinkVersion, RadioSpec};
use crate::cmd::fly::flight::{Heard, listen};

/// Closer than this the bearing is swamped: by the near field of the antennas, and by GPS error
/// (3 m of it is 9° at 20 m).
pub const MIN_DISTANCE_M: f64 = 20.0;
/// Faster than this when foxhunt is handed the aircraft, it is not hovering.
pub const MAX_HOVER_SPEED_MPS: f64 = 0.5;
/// The speed is judged over this much telemetry: GPS jitter between two fixes 0.1 s apart reads as
/// metres per second.
const SPEED_BASELINE_S: f64 = 2.0;
/// Fewest still ticks for a lag-1 autocorrelation worth the name.
const MIN_STILL_TICKS: f64 = 8.0;
/// The share of the still windows that must hear both antennas above the SNR margin.
const MIN_HEARD_FRACTION: f64 = 0.8;
/// After the turns, zero velocity is streamed this long (as `fly --on-done exit`), then foxhunt lets go.
const EXIT_HOLD_S: f64 = 2.0;
/// The box the aircraft holds in, centred where it was when rotate connected; the fence is this box
/// plus fly's fence margin, so a drift of more than 30 m is commanded back.
const HOLD_BOX_M: f64 = 20.0;
/// The turns may take this many times their planned time, plus the allowance (spin-up, a pause for a
/// telemetry loss), before rotate says the aircraft is not turning.
const TURN_TIME_FACTOR: f64 = 2.0;
const TURN_TIME_ALLOWANCE_S: f64 = 10.0;
/// Exit code of a rotation interrupted by Ctrl-C / SIGTERM (as fly's).
const EXIT_INTERRUPTED: u8 = crate::cmd::fly::EXIT_INTERRUPTED;

#[derive(Debug, clap::Args)]
pub struct RotateArgs {
    /// The autopilot's MAVLink address, as for fly: udpin:0.0.0.0:14550, udpout:HOST:PORT,
    /// tcp:HOST:PORT, serial:/dev/ttyACM0:921600.
    #[arg(long)]
    mavlink: String,
    /// The front antenna's source: rtlsdr:serial=FRONT, rtltcp:HOST:PORT, file:... (see `observe`).
    #[arg(long)]
    front: Option<String>,
    /// The rear antenna's source.
    #[arg(long)]
    rear: Option<String>,
    /// The transmitter's frequency, MHz.
    #[arg(long)]
    freq_mhz: Option<f64>,
    /// A virtual transmitter instead of the dongles (rehearsal, tests), as for fly:
    /// sim:tx=LAT,LON[&snr_db=30][&sd_db=S][&seed=N]; its antennas take the telemetry pose.
    #[arg(long)]
    radio: Option<String>,
    /// With --radio sim:…: the virtual antennas' model, their front-minus-rear curve m(b) and channel
    /// offset: the truth a calibration should recover [the default model].
    #[arg(long, value_name = "MODEL.toml")]
    sim_antenna_model: Option<PathBuf>,
    /// Where the transmitter is, LAT,LON [with --radio sim:…, its tx].
    #[arg(long, allow_hyphen_values = true)]
    tx: Option<String>,
    /// Full turns to record.
    #[arg(long, default_value_t = 2.0)]
    turns: f64,
    /// Yaw rate, degrees per second; negative turns anticlockwise.
    #[arg(long, default_value_t = 15.0, allow_negative_numbers = true)]
    yaw_rate_deg_s: f64,
    /// Radio window, s: one sample of the turn per window.
    #[arg(long, default_value_t = 0.25)]
    window_s: f64,
    /// Hold still this long first, s, to measure the noise and its autocorrelation.
    #[arg(long, default_value_t = 20.0)]
    still_s: f64,
    /// The hunt's measurement period, s: the noise's autocorrelation is measured between ticks this
    /// long (power averages of whole windows); fly's is 1 s.
    #[arg(long, default_value_t = 1.0)]
    tick_s: f64,
    /// Raise σ in the written model to give this mistake rate in 120° cones (as calibrate's option).
    #[arg(long, value_name = "MU")]
    inflate_to_mu: Option<f64>,
    /// The run's folder: rotation.csv, antenna-model.toml, polar.png, rotation.json
    /// [runs/<UTC time>-rotate].
    #[arg(long)]
    out: Option<PathBuf>,
    /// MAVLink version: auto (the vehicle's), 1 or 2 [auto].
    #[arg(long, value_enum)]
    mavlink_version: Option<MavlinkVersion>,
    /// Our MAVLink system id [1].
    #[arg(long)]
    system_id: Option<u8>,
    /// Follow only this autopilot system id [the first heard].
    #[arg(long)]
    target_system: Option<u8>,
    /// Seconds to wait for the vehicle and its first position [30].
    #[arg(long)]
    wait_s: Option<f64>,
    /// Tune the dongles this far above --freq-mhz, kHz [250].
    #[arg(long)]
    tune_offset_khz: Option<f64>,
    /// Look for the carrier only within this bandwidth around --freq-mhz, kHz [50].
    #[arg(long)]
    band_khz: Option<f64>,
    /// SNR both antennas need for a sample, dB [6].
    #[arg(long)]
    snr_margin_db: Option<f32>,
}

/// A rotation's settings, checked before anything is contacted.
#[derive(Debug, Clone)]
struct Settings {
    /// The link and the radio, as fly has them (validated by fly's own rules).
    fly: FlyConfig,
    tx: LatLon,
    /// The virtual antennas' model (with a virtual transmitter only).
    sim_model: AntennaModel,
    turns: f64,
    yaw_rate_deg_s: f64,
    window_s: f64,
    tick_s: f64,
    windows_per_tick: usize,
    still_windows: usize,
    inflate_to_mu: Option<f64>,
    out: PathBuf,
}

impl RotateArgs {
    fn settings(&self) -> anyhow::Result<Settings> {
        let defaults = FlyConfig::default();
        let fly = FlyConfig {
            mavlink: Some(self.mavlink.clone()),
            front: self.front.clone(),
            rear: self.rear.clone(),
            freq_mhz: self.freq_mhz,
            radio: self.radio.clone(),
            mavlink_version: self.mavlink_version.unwrap_or(defaults.mavlink_version),
            system_id: self.system_id.unwrap_or(defaults.system_id),
            target_system: self.target_system,
            wait_s: self.wait_s.unwrap_or(defaults.wait_s),
            tune_offset_khz: self.tune_offset_khz.unwrap_or(defaults.tune_offset_khz),
            band_khz: self.band_khz,
            snr_margin_db: self.snr_margin_db.unwrap_or(defaults.snr_margin_db),
            dash: "off".into(),
            ..defaults
        };
        if fly.radio.is_none() && (fly.front.is_none() || fly.rear.is_none()) {
            bail!("rotate needs a radio: --front ADDR --rear ADDR --freq-mhz F, or --radio sim:tx=LAT,LON");
        }
        fly.validate()?;
        let virtual_tx = match fly.radio_spec()? {
            RadioSpec::Virtual(v) => Some(v.tx),
            RadioSpec::Dongles { .. } => None,
        };
        let tx = match (&self.tx, virtual_tx) {
            (Some(text), _) => LatLon::parse("--tx", text)?,
            (None, Some(tx)) => tx,
            (None, None) => bail!("--tx LAT,LON: rotate needs the transmitter's position"),
        };
        let sim_model = match (&self.sim_antenna_model, virtual_tx) {
            (Some(path), Some(_)) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("--sim-antenna-model {}", path.display()))?;
                AntennaModel::from_toml_str(&text)
                    .with_context(|| format!("--sim-antenna-model {}", path.display()))?
            }
            (Some(_), None) => bail!("--sim-antenna-model is the virtual antennas': it needs --radio sim:…"),
            (None, _) => default_model(),
        };
        if !(self.turns.is_finite() && (1.0..=10.0).contains(&self.turns)) {
            bail!(
                "--turns {}: expected 1 to 10 turns (a calibration needs at least one whole turn)",
                self.turns
            );
        }
        let rate = self.yaw_rate_deg_s;
        if !(rate.is_finite() && (1.0..=180.0).contains(&rate.abs())) {
            bail!("--yaw-rate-deg-s {rate}: expected 1 to 180 deg/s, either way");
        }
        if !(self.window_s.is_finite() && self.window_s >= 0.01 && self.window_s <= 10.0) {
            bail!("--window-s {}: expected a window of 0.01 to 10 s", self.window_s);
        }
        let min_windows = 360.0 / MAX_GAP_DEG;
        let windows_per_turn = 360.0 / (rate.abs() * self.window_s);
        if windows_per_turn < min_windows {
            bail!(
                "--yaw-rate-deg-s {rate} with --window-s {}: {windows_per_turn:.1} windows a turn, fewer \
                 than the {min_windows:.0} a calibration needs (bearing gaps of at most {MAX_GAP_DEG:.0}°); \
                 turn at most {:.1} deg/s, or shorten the window",
                self.window_s,
                360.0 / (min_windows * self.window_s)
            );
        }
        let per_tick = self.tick_s / self.window_s;
        if !(self.tick_s.is_finite() && per_tick >= 1.0 - 1e-9 && (per_tick - per_tick.round()).abs() < 1e-6)
        {
            bail!(
                "--tick-s {}: expected a whole number of --window-s {} (ticks are made of whole windows)",
                self.tick_s,
                self.window_s
            );
        }
        if !(self.still_s.is_finite() && self.still_s / self.tick_s >= MIN_STILL_TICKS - 1e-9) {
            bail!(
                "--still-s {}: expected at least {MIN_STILL_TICKS} ticks of --tick-s {} s for a lag-1 \
                 autocorrelation, i.e. {} s",
                self.still_s,
                self.tick_s,
                MIN_STILL_TICKS * self.tick_s
            );
        }
        if let Some(mu) = self.inflate_to_mu
            && !(mu > 0.0 && mu < 0.5)
        {
            bail!("--inflate-to-mu {mu}: expected a mistake rate between 0 and 0.5");
        }
        let out = match &self.out {
            Some(dir) => dir.clone(),
            None => {
                let stamp = time::OffsetDateTime::now_utc()
                    .format(time::macros::format_description!(
                        "[year]-[month]-[day]T[hour]-[minute]-[second]Z"
                    ))
                    .context("formatting the run folder's name")?;
                PathBuf::from("runs").join(format!("{stamp}-rotate"))
            }
        };
        // Before the flight: a rotation must not end on a folder that cannot be written.
        crate::cmd::output::prepare_dir("--out", &out)?;
        Ok(Settings {
            fly,
            tx,
            sim_model,
            turns: self.turns,
            yaw_rate_deg_s: rate,
            window_s: self.window_s,
            tick_s: self.tick_s,
            windows_per_tick: per_tick.round() as usize,
            still_windows: (self.still_s / self.window_s).round() as usize,
            inflate_to_mu: self.inflate_to_mu,
            out,
        })
    }
}

/// How the flight part ended.
enum End {
    /// The turns are done (and the still part before them).
    Turned(Box<Recorded>),
    Interrupted,
    /// The pilot took the aircraft back: `during` says when, for the message.
    TakenOver {
        mode: FlightMode,
        during: String,
    },
}

/// What the flight recorded.
struct Recorded {
    /// Where the aircraft was when it was handed over, and its heading.
    distance_m: f64,
    heading_deg: f64,
    still: StillNoise,
    /// Median SNR of each antenna over the still windows heard, dB.
    still_snr_db: (f64, f64),
    samples: Vec<Sample>,
    /// Turn windows without a sample: not heard by both antennas, or without a pose.
    skipped: usize,
    turned_deg: f64,
    turn_time_s: f64,
}

/// Where the flight is.
enum Phase {
    /// For GUIDED / OFFBOARD (and, once in it, for enough telemetry to judge the speed).
    Waiting,
    Still {
        windows: Vec<Option<(f64, f64)>>,
        snr_db: Vec<(f64, f64)>,
        distance_m: f64,
        heading_deg: f64,
    },
    Turning(Turn),
}

struct Turn {
    distance_m: f64,
    heading_deg: f64,
    still: StillNoise,
    still_snr_db: (f64, f64),
    started_s: f64,
    last_heading_deg: Option<f64>,
    turned_deg: f64,
    next_report_deg: f64,
    samples: Vec<Sample>,
    skipped: usize,
}

/// Zero velocity, turning at `yaw_rate_deg_s`.
fn in_place(yaw_rate_deg_s: f64) -> Plan {
    Plan::Command(Action { velocity_mps: Ne::default(), yaw_rate_deg_s })
}

/// Both strengths of a window in which both antennas stand above the SNR margin: a quieter antenna
/// in its noise would read the noise floor, not its pattern. Each less its noise floor
/// (`observer::corrected_db`), as the observations the model will explain are. (front_db, rear_db,
/// front SNR, rear SNR).
fn heard(record: &RadioRecord, margin_db: f32) -> Option<(f64, f64, f64, f64)> {
    let strength = record.strength.as_ref()?;
    let (front_snr, rear_snr) = (strength.front.snr_db, strength.rear.snr_db);
    let k = strength.segments_averaged;
    (record.reason.is_none() && front_snr >= margin_db && rear_snr >= margin_db).then(|| {
        (
            corrected_db(&strength.front, k),
            corrected_db(&strength.rear, k),
            f64::from(front_snr),
            f64::from(rear_snr),
        )
    })
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    match values.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => values[n / 2],
        n => 0.5 * (values[n / 2 - 1] + values[n / 2]),
    }
}

impl Settings {
    fn goal_deg(&self) -> f64 {
        360.0 * self.turns
    }

    /// Refuses a distance at which the bearing means little.
    fn check_distance(&self, distance_m: f64) -> anyhow::Result<()> {
        if distance_m < MIN_DISTANCE_M {
            bail!(
                "the aircraft is {distance_m:.1} m from the transmitter (--tx {}): closer than \
                 {MIN_DISTANCE_M} m the antennas' near field and the GPS error swamp the bearing; move out \
                 to 50–100 m",
                self.tx
            );
        }
        Ok(())
    }

    /// Connects, flies the still part and the turns, and lets go. Prints as it goes.
    fn fly(&self, stop: &AtomicBool, out: &mut impl Write) -> anyhow::Result<End> {
        let fly = &self.fly;
        let (link, vehicle) = crate::cmd::fly::flight::connect(fly, out)?;
        let address = link.address().to_string();
        let wait = Duration::from_secs_f64(fly.wait_s);
        let first_fix = link.wait_for_position(wait).with_context(|| format!("--mavlink {address}"))?;
        let frame = LocalFrame::new(first_fix.lat_lon, Ne::new(HOLD_BOX_M / 2.0, HOLD_BOX_M / 2.0));
        let tx_ne = frame.to_ne(self.tx);
        let start = frame.to_ne(first_fix.lat_lon);
        writeln!(
            out,
            "transmitter at {}: {:.0} m away, bearing {:.0}°; run folder {}",
            self.tx,
            start.distance_m(tx_ne),
            start.bearing_deg_to(tx_ne),
            self.out.display()
        )?;
        // Refused before anything is commanded.
        self.check_distance(start.distance_m(tx_ne))?;
        let streamer_config = StreamerConfig {
            supervisor: SupervisorConfig { resume_on_guided: false, ..SupervisorConfig::default() },
            fence: FenceConfig { margin_m: fly.fence_margin_m, ..FenceConfig::default() },
            ..StreamerConfig::default()
        };
        let hold_box = Geofence::new(Ne::new(0.0, 0.0), Ne::new(HOLD_BOX_M, HOLD_BOX_M));
        let streamer = Streamer::start(&link, frame, hold_box, &streamer_config)?;
        if !vehicle.mode.accepts_commands() {
            writeln!(
                out,
                "waiting for the pilot to select {} (foxhunt commands only then)",
                link.commanding_mode()?
            )?;
        }
        // Every way out, an error too, goes through the streamer's shutdown: zero velocity, then silence.
        let end = self.record(&link, &streamer, frame, tx_ne, stop, out);
        let hold_first = matches!(end, Ok(End::Turned(_)));
        let note = match &end {
            Ok(End::Interrupted) => "interrupted: zero velocity, then foxhunt lets go".to_string(),
            Ok(End::Turned(r)) => format!(
                "turned {:.0}° in {:.1} s: {} samples ({} windows skipped: not heard by both antennas, or no \
                 pose)\nzero velocity for {EXIT_HOLD_S} s, then foxhunt lets go",
                r.turned_deg.abs(),
                r.turn_time_s,
                r.samples.len(),
                r.skipped
            ),
            // The supervisor is silent already: it has no authority.
            Ok(End::TakenOver { .. }) => String::new(),
            Err(_) => "stopping: zero velocity, then foxhunt lets go".to_string(),
        };
        // The shutdown comes first, whatever the terminal does.
        let said = if note.is_empty() { Ok(()) } else { writeln!(out, "{note}") };
        let finished = finish(&link, streamer, hold_first, out);
        let end = end?;
        said?;
        finished?;
        Ok(end)
    }

    /// The loop over radio windows: waiting for the aircraft, still, turning.
    fn record(
        &self,
        link: &Link,
        streamer: &Streamer,
        frame: LocalFrame,
        tx_ne: Ne,
        stop: &AtomicBool,
        out: &mut impl Write,
    ) -> anyhow::Result<End> {
        let fly = &self.fly;
        let clock = link.clock();
        let window_s = self.window_s;
        // A window at sample time t was heard at t0 + t (as in fly).
        let t0 = clock.now_s();
        let (front, rear, band) = match fly.radio_spec()? {
            RadioSpec::Dongles { front, rear } => {
                crate::cmd::radio::open_pair(&front, &rear, fly.freq_mhz, fly.tune_offset_khz, fly.band_khz)?
            }
            RadioSpec::Virtual(tx) => {
                let m = &self.sim_model;
                let (f, r) =
                    crate::cmd::fly::virtual_radio::open(&tx, &frame, m, streamer.poses(), t0, window_s)?;
                writeln!(
                    out,
                    "virtual transmitter at {}; its antennas: m(0°) {:+.2} dB, m(180°) {:+.2} dB, channel \
                     offset {:+.2} dB",
                    tx.tx,
                    m.mean_db(0.0),
                    m.mean_db(180.0),
                    m.offset_db
                )?;
                (f, r, BandSpec::default())
            }
        };
        let margin_db = fly.snr_margin_db;
        // Raw strengths: the channel offset is what calibrate fits, so none is removed here.
        let observer_config = ObserverConfig {
            pair: PairConfig { band, ..PairConfig::default() },
            channel_offset_db: 0.0,
            snr_margin_db: margin_db,
        };
        let mut observer =
            Observer::new(observer_config, front.sample_rate_hz()).context("radio settings")?;
        let capture = DualCapture::start(front, rear, CaptureConfig { window_s, ..CaptureConfig::default() })
            .context("starting the radio")?;
        let (hold, turn) = (in_place(0.0), in_place(self.yaw_rate_deg_s));
        let goal_deg = self.goal_deg();
        let planned_s = goal_deg / self.yaw_rate_deg_s.abs();
        let mut commanding = false;
        let mut phase = Phase::Waiting;
        for event in capture {
            if stop.load(Ordering::SeqCst) {
                return Ok(End::Interrupted);
            }
            for e in link.drain_events() {
                writeln!(out, "{e}")?;
                match e.kind {
                    EventKind::CommandingStarted { .. } => commanding = true,
                    EventKind::PilotTookOver { mode } => {
                        let during = match &phase {
                            Phase::Waiting => "before the rotation began".to_string(),
                            Phase::Still { .. } => "while holding still to measure the noise".to_string(),
                            Phase::Turning(t) => {
                                format!("{:.0}° into the {goal_deg:.0}° turn", t.turned_deg.abs())
                            }
                        };
                        return Ok(End::TakenOver { mode, during });
                    }
                    _ => {}
                }
            }
            let (record, stalled) = match listen(&mut observer, event)? {
                Heard::Record { record, stalled } => (record, stalled),
                Heard::Ended(failed) => bail!("{failed}"),
            };
            let radio = match (record.z, stalled) {
                (Some(_), _) => RadioState::Observation,
                (None, true) => RadioState::Stalled,
                (None, false) => RadioState::NoSignal,
            };
            let mid_s = t0 + record.t_s + 0.5 * window_s;
            let pose = streamer.poses().pose_at(mid_s);
            let heard = heard(&record, margin_db);
            phase = match phase {
                Phase::Waiting => {
                    streamer.update(radio, hold);
                    // The speed needs SPEED_BASELINE_S of telemetry before now.
                    let before = streamer.poses().pose_at(mid_s - SPEED_BASELINE_S);
                    match (commanding, pose, before) {
                        (true, Ok(pose), Ok(before)) => {
                            let speed_mps = pose.pos.distance_m(before.pos) / SPEED_BASELINE_S;
                            if speed_mps > MAX_HOVER_SPEED_MPS {
                                bail!(
                                    "not hovering: the aircraft moved at {speed_mps:.1} m/s over the last \
                                     {SPEED_BASELINE_S} s (at most {MAX_HOVER_SPEED_MPS} m/s); hover, then \
                                     hand it over"
                                );
                            }
                            let distance_m = pose.pos.distance_m(tx_ne);
                            self.check_distance(distance_m)?;
                            writeln!(
                                out,
                                "hovering {distance_m:.0} m from the transmitter, heading {:.0}°: holding \
                                 still for {:.1} s ({} windows of {window_s} s) to measure the noise",
                                pose.heading_deg,
                                self.still_windows as f64 * window_s,
                                self.still_windows
                            )?;
                            Phase::Still {
                                windows: Vec::new(),
                                snr_db: Vec::new(),
                                distance_m,
                                heading_deg: pose.heading_deg,
                            }
                        }
                        _ => Phase::Waiting,
                    }
                }
                Phase::Still { mut windows, mut snr_db, distance_m, heading_deg } => {
                    windows.push(heard.map(|h| (h.0, h.1)));
                    snr_db.extend(heard.map(|h| (h.2, h.3)));
                    if windows.len() < self.still_windows {
                        streamer.update(radio, hold);
                        Phase::Still { windows, snr_db, distance_m, heading_deg }
                    } else {
                        let still = noise::still_noise(&windows, self.windows_per_tick);
                        let still_snr_db = (
                            median(snr_db.iter().map(|s| s.0).collect()),
                            median(snr_db.iter().map(|s| s.1).collect()),
                        );
                        self.check_heard(&still, distance_m)?;
                        self.print_still(out, &still, still_snr_db)?;
                        writeln!(
                            out,
                            "turning {} turns at {:+} deg/s ({:.0} windows a turn)",
                            self.turns,
                            self.yaw_rate_deg_s,
                            360.0 / (self.yaw_rate_deg_s.abs() * window_s)
                        )?;
                        streamer.update(radio, turn);
                        Phase::Turning(Turn {
                            distance_m,
                            heading_deg,
                            still,
                            still_snr_db,
                            started_s: clock.now_s(),
                            last_heading_deg: None,
                            turned_deg: 0.0,
                            next_report_deg: 90.0,
                            samples: Vec::new(),
                            skipped: 0,
                        })
                    }
                }
                Phase::Turning(mut t) => {
                    streamer.update(radio, turn);
                    match pose {
                        Ok(pose) => {
                            if let Some(last) = t.last_heading_deg {
                                t.turned_deg += wrap_180(pose.heading_deg - last);
                            }
                            t.last_heading_deg = Some(pose.heading_deg);
                            match heard {
                                Some((front_db, rear_db, front_snr_db, rear_snr_db)) => {
                                    t.samples.push(Sample {
                                        t_s: record.t_s + 0.5 * window_s,
                                        heading_deg: pose.heading_deg,
                                        rel_bearing_deg: pose.relative_bearing_deg(tx_ne),
                                        distance_m: pose.pos.distance_m(tx_ne),
                                        front_db,
                                        rear_db,
                                        front_snr_db,
                                        rear_snr_db,
                                    })
                                }
                                None => t.skipped += 1,
                            }
                        }
                        Err(_) => t.skipped += 1,
                    }
                    let elapsed_s = clock.now_s() - t.started_s;
                    while t.turned_deg.abs() >= t.next_report_deg {
                        writeln!(
                            out,
                            "  {:>5.0}°  {elapsed_s:>6.1} s  {} samples",
                            t.next_report_deg,
                            t.samples.len()
                        )?;
                        t.next_report_deg += 90.0;
                    }
                    if t.turned_deg.abs() >= goal_deg {
                        return Ok(End::Turned(Box::new(Recorded {
                            distance_m: t.distance_m,
                            heading_deg: t.heading_deg,
                            still: t.still,
                            still_snr_db: t.still_snr_db,
                            samples: t.samples,
                            skipped: t.skipped,
                            turned_deg: t.turned_deg,
                            turn_time_s: elapsed_s,
                        })));
                    }
                    if elapsed_s > TURN_TIME_FACTOR * planned_s + TURN_TIME_ALLOWANCE_S {
                        bail!(
                            "the aircraft turned only {:.0}° of {goal_deg:.0}° in {elapsed_s:.0} s at a \
                             commanded {:+} deg/s: does the autopilot follow yaw-rate setpoints?",
                            t.turned_deg.abs(),
                            self.yaw_rate_deg_s
                        );
                    }
                    Phase::Turning(t)
                }
            };
        }
        Err(anyhow!("the radio capture ended before the rotation was done"))
    }

    /// Refuses a transmitter too weak to calibrate on: the still windows must mostly hear both antennas.
    fn check_heard(&self, still: &StillNoise, distance_m: f64) -> anyhow::Result<()> {
        if (still.heard as f64) < MIN_HEARD_FRACTION * still.windows as f64 {
            bail!(
                "both antennas heard the transmitter above the {} dB SNR margin in only {} of {} still \
                 windows, {distance_m:.0} m from it: too far for the SNR (or the transmitter is off); come \
                 closer (not under {MIN_DISTANCE_M} m) or raise its power",
                self.fly.snr_margin_db,
                still.heard,
                still.windows
            );
        }
        Ok(())
    }

    fn print_still(
        &self,
        out: &mut impl Write,
        still: &StillNoise,
        snr_db: (f64, f64),
    ) -> anyhow::Result<()> {
        let rho = |r: &Option<foxhunt_journal::analyze::Residuals>| {
            r.and_then(|r| r.lag1_autocorrelation)
                .map_or_else(|| "not measured".into(), |v| format!("{v:+.2}"))
        };
        let (mean_db, sd_db) = still.per_window.map_or((f64::NAN, None), |r| (r.mean_db, r.sd_db));
        writeln!(
            out,
            "still: {} of {} windows heard by both antennas (SNR front {:.1} dB, rear {:.1} dB); d = front − \
             rear = {mean_db:+.2} dB, sd {:.2} dB",
            still.heard,
            still.windows,
            snr_db.0,
            snr_db.1,
            sd_db.unwrap_or(f64::NAN)
        )?;
        // What white noise would give 95% of the time: a lag-1 estimate from n values has sd ≈ 1/√n.
        let white = |n: usize| 1.96 / (n.max(1) as f64).sqrt();
        writeln!(
            out,
            "noise lag-1 autocorrelation: {} between {} s ticks ({} ticks; white noise ±{:.2}), {} between \
             {} s windows (±{:.2})",
            rho(&still.per_tick),
            self.tick_s,
            still.ticks,
            white(still.ticks),
            rho(&still.per_window),
            self.window_s,
            white(still.heard)
        )?;
        Ok(())
    }
}

/// The end of every flight: zero velocity for [`EXIT_HOLD_S`] first when the turns are done (the
/// events say if the pilot takes over meanwhile), then the streamer's shutdown (zero velocity for
/// 1 s if foxhunt still has the aircraft, then silence).
fn finish(link: &Link, streamer: Streamer, hold_first: bool, out: &mut impl Write) -> anyhow::Result<()> {
    if hold_first {
        streamer.update(RadioState::Observation, in_place(0.0));
        let until = link.clock().now_s() + EXIT_HOLD_S;
        while link.clock().now_s() < until {
            if let Some(event) = link.next_event(Duration::from_millis(100)) {
                writeln!(out, "{event}")?;
            }
        }
    }
    streamer.shutdown();
    for event in link.drain_events() {
        writeln!(out, "{event}")?;
    }
    Ok(())
}

/// `rotation.json`: what the flight measured, for tools (the model file carries the lag-1 figure as a
/// comment, since the model has no field for it).
#[derive(Serialize)]
struct Report<'a> {
    tx_lat_deg: f64,
    tx_lon_deg: f64,
    /// At the handover.
    distance_m: f64,
    heading_deg: f64,
    turns: f64,
    yaw_rate_deg_s: f64,
    window_s: f64,
    tick_s: f64,
    turned_deg: f64,
    turn_time_s: f64,
    samples: usize,
    skipped_windows: usize,
    still: &'a StillNoise,
    still_snr_front_db: f64,
    still_snr_rear_db: f64,
    rotation_csv: &'a Path,
    antenna_model: &'a Path,
    polar_png: &'a Path,
}

pub fn run(args: RotateArgs) -> anyhow::Result<ExitCode> {
    let settings = args.settings()?;
    let stop = crate::cmd::fly::stop_on_signal()?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let recorded = match settings.fly(&stop, &mut out)? {
        End::Turned(recorded) => recorded,
        End::Interrupted => {
            writeln!(out, "rotation interrupted: nothing written")?;
            return Ok(ExitCode::from(EXIT_INTERRUPTED));
        }
        End::TakenOver { mode, during } => bail!(
            "the pilot took over ({mode}) {during}: foxhunt stopped commanding at once and let go; no \
             rotation written (hover again and rerun rotate)"
        ),
    };
    let r = &*recorded;
    let dir = &settings.out;
    let (csv, model_path, png, json) = (
        dir.join("rotation.csv"),
        dir.join("antenna-model.toml"),
        dir.join("polar.png"),
        dir.join("rotation.json"),
    );
    std::fs::write(&csv, record::rotation_csv(&r.samples))
        .with_context(|| format!("writing {}", csv.display()))?;
    writeln!(out, "wrote {}", csv.display())?;
    out.flush()?;
    crate::cmd::antenna::calibrate_file(&csv, &model_path, &png, settings.inflate_to_mu)
        .with_context(|| format!("calibrating {}", csv.display()))?;
    let rho = r.still.per_tick.and_then(|t| t.lag1_autocorrelation);
    // The model has no field for the noise's correlation (and refuses unknown fields), so the figure
    // travels with it as a comment, which every reader skips; rotation.json has the details.
    let comment = format!(
        "# foxhunt rotate: noise of d while hovering still {:.0} m from the transmitter: lag-1 \
         autocorrelation {} between {} s ticks ({} ticks; {} between {} s windows); details in \
         rotation.json.\n",
        r.distance_m,
        rho.map_or_else(|| "not measured".into(), |v| format!("{v:+.3}")),
        settings.tick_s,
        r.still.ticks,
        r.still
            .per_window
            .and_then(|w| w.lag1_autocorrelation)
            .map_or_else(|| "not measured".into(), |v| format!("{v:+.3}")),
        settings.window_s
    );
    let mut model_file = std::fs::OpenOptions::new()
        .append(true)
        .open(&model_path)
        .with_context(|| format!("opening {}", model_path.display()))?;
    model_file.write_all(comment.as_bytes()).with_context(|| format!("writing {}", model_path.display()))?;
    let report = Report {
        tx_lat_deg: settings.tx.lat_deg,
        tx_lon_deg: settings.tx.lon_deg,
        distance_m: r.distance_m,
        heading_deg: r.heading_deg,
        turns: settings.turns,
        yaw_rate_deg_s: settings.yaw_rate_deg_s,
        window_s: settings.window_s,
        tick_s: settings.tick_s,
        turned_deg: r.turned_deg,
        turn_time_s: r.turn_time_s,
        samples: r.samples.len(),
        skipped_windows: r.skipped,
        still: &r.still,
        still_snr_front_db: r.still_snr_db.0,
        still_snr_rear_db: r.still_snr_db.1,
        rotation_csv: &csv,
        antenna_model: &model_path,
        polar_png: &png,
    };
    std::fs::write(&json, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("writing {}", json.display()))?;
    let text =
        std::fs::read_to_string(&model_path).with_context(|| format!("reading {}", model_path.display()))?;
    let model =
        AntennaModel::from_toml_str(&text).with_context(|| format!("reading {}", model_path.display()))?;
    writeln!(
        out,
        "model: channel offset {:+.2} dB, m(0°) {:+.2} dB, m(180°) {:+.2} dB, σ {:.2} dB",
        model.offset_db,
        model.mean_db(0.0),
        model.mean_db(180.0),
        model.sigma_db
    )?;
    writeln!(out, "antenna model {}", model_path.display())?;
    writeln!(out, "polar plot {}", png.display())?;
    writeln!(
        out,
        "noise lag-1 autocorrelation {} (in {} and the model file's last comment)",
        rho.map_or_else(|| "not measured".into(), |v| format!("{v:+.2}")),
        json.display()
    )?;
    Ok(ExitCode::SUCCESS)
}
