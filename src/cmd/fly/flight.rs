//! One flight: the hunt loop on a MAVLink autopilot. Each measurement window of the two radio channels
//! becomes a radio record; the pose at the window's mid-time comes from the telemetry; `Hunt::step`
//! (core, the same step as simulation and replay) folds in the observation and decides; the decision
//! goes to the setpoint streamer, which re-sends it at 10 Hz for as long as the supervisor allows
//! (GUIDED/OFFBOARD, fresh telemetry) and clips it to the fence.

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, bail};
use foxhunt_core::antenna::AntennaModel;
use foxhunt_core::{
    Belief, Command, Geofence, Grid, Hunt, HuntConfig, Ne, Observation, Pose, UpdateError, Verdict,
};
use foxhunt_dsp::{BandSpec, PairConfig};
use foxhunt_journal::{
    BeliefStats, FilterState, Header, Journal, JournalWriter, Origin, Source, Truth, export,
};
use foxhunt_sdr::{
    CaptureConfig, CaptureEvent, DualCapture, IqSource, NoObservation, Observer, ObserverConfig, RadioRecord,
};
use foxhunt_vehicle::{
    EventKind, FenceConfig, HoldReason, LatLon, Link, LocalFrame, Plan, RadioState, Streamer, StreamerConfig,
    SupervisorConfig,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::config::{FlyConfig, OnDone, RadioSpec};
use super::log::FlightLog;

/// After `--on-done exit`, zero velocity is streamed this long before foxhunt lets go.
const EXIT_HOLD_S: f64 = 2.0;

/// A flight's settings, merged and checked.
#[derive(Debug, Clone)]
pub struct Flight {
    pub hunt: HuntConfig,
    pub fly: FlyConfig,
    /// What the journal says wrote it: `fly`, or the demo's simulated stack.
    pub source: Source,
}

/// How a flight ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    Verdict(Verdict),
    /// Ctrl-C or SIGTERM.
    Interrupted,
    /// A radio channel failed or ended (a dongle unplugged, a peer gone): nothing more can be heard.
    RadioFailed,
}

/// Where the hunt thinks the transmitter is, in both frames.
#[derive(Debug, Clone, Copy)]
pub struct Estimate {
    pub ne: Ne,
    pub lat_lon: LatLon,
    /// Radius about the estimate holding 95% of the belief, m.
    pub radius95_m: f64,
    /// The most probable cell's mass, or the claimed square's (`square_side_m`).
    pub max_norm: f64,
    /// With `claim_radius_m`: that radius, m, and the belief's mass within it (what the claim says).
    pub within: Option<(f64, f64)>,
    /// When the verdict claimed a square at a sub-cell offset (`Hunt::claimed_square`): its side, m;
    /// `ne` is its centre and `max_norm` its mass.
    pub square_side_m: Option<f64>,
}

/// One measurement period, as the hunt saw it.
#[derive(Debug, Clone, Copy)]
pub struct Tick {
    pub pose: Pose,
    /// The offset-corrected front-minus-rear difference, when the window had a usable one.
    pub diff_db: Option<f64>,
}

/// What a flight leaves behind.
pub struct Outcome {
    pub end: End,
    /// Seconds from the first window to the end.
    pub time_s: f64,
    pub belief: Belief,
    pub area: Grid,
    pub estimate: Estimate,
    /// The verdict claimed the estimate's cell (`Hunt::claimed_cell`): a location, or a cell of the
    /// outside ring the transmitter was followed to.
    pub claimed_cell: bool,
    pub ticks: Vec<Tick>,
    pub run_dir: PathBuf,
    /// The live map, still serving the final state (`None` with `dash = "off"`).
    pub dash: Option<foxhunt_dash::Dashboard>,
    /// What the filter learnt of its sensor's noise, in words, when it weighed model hypotheses.
    pub noise: Option<String>,
    /// What the second-source check found, in words, when it found a second transmitter.
    pub second: Option<String>,
    /// Where the hunt located transmitters (`Hunt::located`): none, the one, or two.
    pub located: Vec<Ne>,
}

impl Flight {
    /// `hunt` as given, except that its planner keeps inside the hard fence with room to spare: an
    /// action that ends within `fence_margin_m − speed × (horizon − period)` of the area can be held
    /// for the fence guard's whole 2 s horizon without leaving the fence, so the guard clips only
    /// what wind and GPS error push out, not what the planner chose.
    pub fn new(mut hunt: HuntConfig, fly: FlyConfig) -> anyhow::Result<Self> {
        fly.validate()?;
        if !hunt.sensor.from_two_antennas() {
            bail!(
                "--sensor {}: fly has two antennas; use fov, fov-calibrated or soft (ib and rfb are for simulation)",
                hunt.sensor.name()
            );
        }
        let horizon_s = FenceConfig::default().horizon_s;
        let planner_margin_m =
            (fly.fence_margin_m - hunt.speed_mps * (horizon_s - hunt.dt_s()).max(0.0)).max(0.0);
        hunt.geofence_margin_m =
            Some(hunt.geofence_margin_m.map_or(planner_margin_m, |m| m.min(planner_margin_m)));
        hunt.validate()?;
        Ok(Self { hunt, fly, source: Source::Fly })
    }

    /// Flies the hunt to its verdict (or until `stop`), then does what `on_done` says. Prints as it
    /// goes to `out`.
    pub fn run(&self, stop: &AtomicBool, out: &mut impl Write) -> anyhow::Result<Outcome> {
        let fly = &self.fly;
        let (link, vehicle) = connect(fly, out)?;
        let address = link.address().to_string();
        let wait = Duration::from_secs_f64(fly.wait_s);
        if let Some(height_m) = fly.takeoff_m {
            take_off(&link, height_m, wait, out)?;
        }
        let first_fix = link.wait_for_position(wait).with_context(|| format!("--mavlink {address}"))?;
        let centre = match &fly.centre {
            Some(text) => LatLon::parse("--centre", text)?,
            None => first_fix.lat_lon,
        };
        let area_m = self.hunt.area_m;
        let frame = LocalFrame::new(centre, Ne::new(area_m / 2.0, area_m / 2.0));
        let area_box = Geofence::new(Ne::new(0.0, 0.0), Ne::new(area_m, area_m));
        let mut hunt = Hunt::new(&self.hunt)?;
        let streamer_config = StreamerConfig {
            supervisor: SupervisorConfig {
                resume_on_guided: fly.resume_on_guided,
                ..SupervisorConfig::default()
            },
            fence: FenceConfig { margin_m: fly.fence_margin_m, ..FenceConfig::default() },
            ..StreamerConfig::default()
        };
        let streamer = Streamer::start(&link, frame, area_box, &streamer_config)?;
        let run_dir = run_dir(fly)?;
        writeln!(
            out,
            "search area {area_m} m × {area_m} m centred on {centre}; fence {} m beyond it; run folder {}",
            fly.fence_margin_m,
            run_dir.display()
        )?;
        // The live map starts before the hunt, so the operator can open it while waiting for the pilot.
        let dash = match fly.dash_config()? {
            Some(config) => Some(crate::cmd::dash::start(&config, self.dash_setup(&hunt, frame)?, out)?),
            None => None,
        };
        if !vehicle.mode.accepts_commands() {
            writeln!(
                out,
                "waiting for the pilot to select {} (foxhunt commands only then)",
                link.commanding_mode()?
            )?;
        }
        if fly.wait_for_mode {
            wait_for_mode(&link, stop, out)?;
        }

        let clock = link.clock();
        let window_s = self.hunt.dt_s();
        // The sample clock starts with the radio: a window at sample time t was heard at t0 + t (a
        // dongle's clock runs with the wall clock; a virtual radio is paced to it).
        let t0 = clock.now_s();
        let model = self.hunt.antenna_model();
        let (front, rear, band) = match fly.radio_spec()? {
            RadioSpec::Dongles { front, rear } => {
                crate::cmd::radio::open_pair(&front, &rear, fly.freq_mhz, fly.tune_offset_khz, fly.band_khz)?
            }
            RadioSpec::Virtual(tx) => {
                let (f, r) = super::virtual_radio::open(&tx, &frame, &model, streamer.poses(), t0, window_s)?;
                writeln!(
                    out,
                    "virtual transmitter at {} ({:.0} m N, {:.0} m E)",
                    tx.tx,
                    frame.to_ne(tx.tx).north_m,
                    frame.to_ne(tx.tx).east_m
                )?;
                (f, r, BandSpec::default())
            }
        };
        let observer_config = ObserverConfig {
            pair: PairConfig { band, ..PairConfig::default() },
            channel_offset_db: model.offset_db,
            snr_margin_db: fly.snr_margin_db,
        };
        let mut observer =
            Observer::new(observer_config, front.sample_rate_hz()).context("radio settings")?;
        let capture = DualCapture::start(front, rear, CaptureConfig { window_s, ..CaptureConfig::default() })
            .context("starting the radio")?;
        let header = self.header(&frame, &model)?;
        let journal = JournalWriter::create(&run_dir, &header)?;
        writeln!(out, "journal {}", journal.path().display())?;
        let mut log = FlightLog::new(out, journal, frame, t0, fly.snapshot_every, dash);

        writeln!(
            log.out,
            "{:>7} {:>15} {:>5} {:>13} {:>16} {:>8} {:>8}",
            "t s", "UAV N,E m", "hdg", "front/rear dB", "observation", "max-norm", "r95 m"
        )?;
        let mut rng = ChaCha8Rng::seed_from_u64(fly.seed);
        let mut ticks = Vec::new();
        let mut end = End::Interrupted;
        let mut announced_second = false;
        for event in capture {
            if stop.load(Ordering::SeqCst) {
                break;
            }
            let (record, stalled) = match listen(&mut observer, event)? {
                Heard::Record { record, stalled } => (record, stalled),
                Heard::Ended(failed) => {
                    let t_s = clock.now_s() - t0;
                    log.event(t_s, "radio_failed", failed)?;
                    end = End::RadioFailed;
                    break;
                }
            };
            let mid_s = t0 + record.t_s + 0.5 * window_s;
            let time_s = clock.now_s() - t0;
            // Without a pose the observation cannot be placed; the supervisor is already silent
            // (telemetry lost), so there is nothing to decide either.
            let Ok(pose) = streamer.poses().pose_at(mid_s) else {
                log.event(
                    time_s,
                    "no_pose",
                    format!("{time_s:>7.1} no pose for this window (telemetry): skipped"),
                )?;
                log.vehicle_events(link.drain_events())?;
                continue;
            };
            // With a link model a window below the margin is a silence, which the filter weighs.
            let obs = match hunt.config().assumed_range_m {
                Some(_) => record.to_observation_or_silence(hunt.sensor()),
                None => record.to_observation(hunt.sensor()),
            };
            let radio = match (&obs, stalled) {
                (Some(Observation::Silent), _) => RadioState::NoSignal,
                (Some(_), _) => RadioState::Observation,
                (None, true) => RadioState::Stalled,
                (None, false) => RadioState::NoSignal,
            };
            let step = hunt.step(time_s, &pose, obs.as_ref(), &mut rng);
            let plan = match (step.verdict, step.command) {
                (Some(v), _) => Plan::Hold(hold_reason(v)),
                // An observation that contradicts the belief everywhere: act on nothing this period.
                _ if step.refused == Some(UpdateError::Degenerate) => {
                    Plan::Hold(HoldReason::DegenerateBelief)
                }
                (None, Command::Move(action)) => Plan::Command(action),
                (None, other) => bail!("the hunt asked for {other:?}, which fly cannot do"),
            };
            streamer.update(radio, plan);
            ticks.push(Tick { pose, diff_db: record.diff_db.filter(|_| obs.is_some()) });
            print_tick(log.out, time_s, &pose, &record, obs.as_ref(), hunt.belief())?;
            let mode = link.snapshot().heartbeat.map(|h| h.mode.name());
            let journalled = foxhunt_journal::Tick {
                tick: 0,
                t_s: time_s,
                pose,
                lat_deg: None,
                lon_deg: None,
                radio: None,
                observation: obs,
                refused: step.refused.as_ref().map(|e| e.to_string()),
                verdict: step.verdict,
                command: step.command,
                belief: BeliefStats::of(hunt.belief()),
                mode,
                filter: FilterState::of(&hunt),
            };
            let n = log.tick(journalled, &record, hunt.belief())?;
            log.vehicle_events(link.drain_events())?;
            if let (Some(first), false) = (hunt.peeled_at().and(hunt.first_belief()), announced_second) {
                // Where the first's belief peaks, as the closing line, the journal's end and the map
                // put it.
                let at = first.grid().centre(first.argmax());
                // The first transmitter is located and the readings do not fit it alone: the hunt
                // goes on for a second (the terminal, the journal and the live map are told).
                announced_second = true;
                let statistic = hunt.second_check().map_or(0.0, |c| c.statistic);
                log.event(
                    time_s,
                    "second_source",
                    format!(
                        "        first transmitter located at {} ({:.1} m N, {:.1} m E); the readings do not fit \
                         one transmitter (residuals lower by {statistic:.1} with a second): looking for it",
                        frame.to_lat_lon(at),
                        at.north_m,
                        at.east_m
                    ),
                )?;
            }
            if let Some(refused) = &step.refused {
                log.event(
                    time_s,
                    "observation_refused",
                    format!("        tick {n}: observation refused: {refused}"),
                )?;
            }
            if let Some(v) = step.verdict {
                end = End::Verdict(v);
                break;
            }
        }
        let time_s = clock.now_s() - t0;
        // The first transmitter's belief: once the hunt has gone on to a second, `belief` is that one's.
        let belief = hunt.first_belief().unwrap_or(hunt.belief()).clone();
        let best = belief.grid().centre(belief.argmax());
        let claim = hunt.claimed_square();
        let at = claim.map_or(best, |c| c.centre);
        let estimate = Estimate {
            ne: at,
            lat_lon: frame.to_lat_lon(at),
            radius95_m: belief.radius_containing_m(at, 0.95),
            max_norm: claim.map_or(belief.max_norm(), |c| c.mass),
            within: Some(hunt.config().claim_radius_m)
                .filter(|&r| r > 0.0)
                .map(|r| (r, belief.mass_within_m(best, r))),
            square_side_m: claim.map(|c| c.side_m),
        };
        // With two transmitters the end record holds the second's belief beside the first's.
        let second = hunt.peeled_at().map(|_| (hunt.belief(), hunt.located().len() > 1));
        log.end(time_s, end.name(), (&belief, claim), second)?;
        // The map comes from the journal itself, as `foxhunt export --geojson` would write it.
        let journal = Journal::read(&run_dir)?;
        let map = run_dir.join("estimate.geojson");
        export::export(&journal, &[(export::Format::GeoJson, map.as_path())])?;
        finish(&link, streamer, fly.on_done, end, stop, &mut log)?;
        let dash = log.take_dash();
        let noise = hunt.noise_estimate().map(|n| super::report::noise_note(&n, hunt.config().sensor));
        let claimed_cell = hunt.claimed_cell().is_some();
        let area = hunt.area().clone();
        let second = super::report::second_note(&hunt, &frame);
        let located = hunt.located();
        Ok(Outcome {
            end,
            time_s,
            belief,
            area,
            estimate,
            claimed_cell,
            ticks,
            run_dir,
            dash,
            noise,
            second,
            located,
        })
    }
}

impl End {
    /// As the journal's end record and estimate.geojson spell it.
    pub fn name(&self) -> &'static str {
        match self {
            End::Verdict(v) => v.name(),
            End::Interrupted => "interrupted",
            End::RadioFailed => "radio-failed",
        }
    }
}

impl Flight {
    /// What the live map shows for the whole flight: the grids, where they sit, the cones, and the
    /// virtual transmitter's position when there is one (a rehearsal or the demo).
    fn dash_setup(&self, hunt: &Hunt, frame: LocalFrame) -> anyhow::Result<foxhunt_dash::Setup> {
        let (truth, second_truth) = match self.fly.radio_spec()? {
            RadioSpec::Virtual(tx) => (Some(frame.to_ne(tx.tx)), tx.second.map(|s| frame.to_ne(s.tx))),
            RadioSpec::Dongles { .. } => (None, None),
        };
        let h = &self.hunt;
        let what = match self.source {
            Source::Demo => "demo (simulated copter and transmitter)",
            _ => "fly",
        };
        Ok(foxhunt_dash::Setup {
            title: format!("foxhunt {what}: {}", crate::cmd::settings::describe_hunt(h)),
            grid: hunt.belief().grid().clone(),
            area: hunt.area().clone(),
            frame: Some(frame),
            cone_width_deg: h.cone_width_deg,
            truth,
            second_truth,
        })
    }

    /// The journal's header: everything a replay and an analysis need.
    fn header(&self, frame: &LocalFrame, model: &AntennaModel) -> anyhow::Result<Header> {
        let truth = match self.fly.radio_spec()? {
            RadioSpec::Virtual(tx) => Some(Truth {
                tx_ne: frame.to_ne(tx.tx),
                mistake_rate: tx.mistake_rate(),
                soft_sd_db: tx.soft_sd_db(),
                second_tx_ne: tx.second.map(|s| frame.to_ne(s.tx)),
            }),
            RadioSpec::Dongles { .. } => None,
        };
        let radio = match (&self.fly.radio, &self.fly.front, &self.fly.rear) {
            (Some(r), _, _) => Some(r.clone()),
            (None, Some(f), Some(r)) => Some(format!("front {f}, rear {r}")),
            _ => None,
        };
        let centre = frame.centre();
        Ok(Header {
            antenna_model: model.clone(),
            origin: Some(Origin {
                lat_deg: centre.lat_deg,
                lon_deg: centre.lon_deg,
                centre_ne: frame.to_ne(centre),
            }),
            truth,
            radio,
            snapshot_every: self.fly.snapshot_every,
            ..super::log::new_header(self.source, &self.hunt, self.fly.seed)?
        })
    }
}

fn hold_reason(v: Verdict) -> HoldReason {
    match v {
        Verdict::Located => HoldReason::Located,
        Verdict::Outside => HoldReason::Outside,
        Verdict::Capped => HoldReason::Capped,
    }
}

/// What `--on-done` says, then silence.
fn finish<W: Write>(
    link: &Link,
    streamer: Streamer,
    on_done: OnDone,
    end: End,
    stop: &AtomicBool,
    log: &mut FlightLog<'_, W>,
) -> anyhow::Result<()> {
    let timeout = Duration::from_secs(5);
    match (end, on_done) {
        (End::Interrupted, _) => writeln!(log.out, "interrupted: zero velocity, then foxhunt lets go")?,
        // Without a radio there is nothing to act on: hover until the pilot takes the aircraft back,
        // whatever `--on-done` said for a finished hunt (unless the run was to exit anyway).
        (End::RadioFailed, OnDone::Exit) => writeln!(log.out, "zero velocity, then foxhunt lets go")?,
        (End::RadioFailed, _) | (_, OnDone::Hold) => {
            writeln!(log.out, "holding position until the pilot changes mode or Ctrl-C")?;
            while !stop.load(Ordering::SeqCst) {
                let Some(event) = link.next_event(Duration::from_millis(200)) else { continue };
                let took_over = matches!(event.kind, EventKind::PilotTookOver { .. });
                log.vehicle_events(vec![event])?;
                if took_over {
                    break;
                }
            }
        }
        (_, OnDone::Exit) => {
            let until = link.clock().now_s() + EXIT_HOLD_S;
            while link.clock().now_s() < until {
                // The streamer sends zero velocity meanwhile; the events say if the pilot took over.
                if let Some(event) = link.next_event(Duration::from_millis(100)) {
                    log.vehicle_events(vec![event])?;
                }
            }
        }
        (_, OnDone::Rtl) => {
            link.return_to_launch(timeout).context("--on-done rtl")?;
            writeln!(log.out, "return to launch requested and accepted")?;
        }
        (_, OnDone::Land) => {
            link.land(timeout).context("--on-done land")?;
            writeln!(log.out, "landing requested and accepted")?;
        }
    }
    streamer.shutdown();
    log.vehicle_events(link.drain_events())
}

/// One capture event as fly and rotate take it. (Returned once a window and matched at once, never
/// stored: boxing the record would only add an allocation a window.)
#[allow(clippy::large_enum_variant)]
pub enum Heard {
    /// A window's record (`stalled`: a channel went silent, so the record says so and holds no reading).
    Record { record: RadioRecord, stalled: bool },
    /// A channel failed or ended: nothing more can be heard. The sentence to print.
    Ended(String),
}

pub fn listen(observer: &mut Observer, event: CaptureEvent) -> anyhow::Result<Heard> {
    Ok(match event {
        CaptureEvent::Window { t_s, front, rear } => {
            Heard::Record { record: observer.observe(t_s, &front, &rear)?, stalled: false }
        }
        CaptureEvent::Stalled { t_s, channel, silent_s } => Heard::Record {
            record: RadioRecord::none(t_s, NoObservation::Stalled { channel, silent_s }),
            stalled: true,
        },
        CaptureEvent::Ended { channel, error, .. } => {
            let why = error.map_or_else(|| "the source ended".to_string(), |e| format!("{e:#}"));
            Heard::Ended(format!("the {channel} radio channel failed: {why}"))
        }
    })
}

/// Opens the link `[fly]` names and waits (`wait_s`) for the vehicle; prints what answered. fly's and
/// rotate's one way in.
pub fn connect(
    fly: &FlyConfig,
    out: &mut impl Write,
) -> anyhow::Result<(Link, foxhunt_vehicle::VehicleInfo)> {
    let address = fly.mavlink.as_deref().context("--mavlink is required")?;
    let link = Link::open(address, fly.link_options()).with_context(|| format!("--mavlink {address}"))?;
    let wait = Duration::from_secs_f64(fly.wait_s);
    let vehicle = link.wait_for_vehicle(wait).with_context(|| format!("--mavlink {address}"))?;
    writeln!(
        out,
        "vehicle: {:?} system {} in {}, MAVLink {}",
        vehicle.autopilot, vehicle.system_id, vehicle.mode, vehicle.mavlink_version
    )?;
    Ok((link, vehicle))
}

/// `--wait-for-mode`: until the vehicle reports GUIDED/OFFBOARD (or Ctrl-C), printing what the link
/// says meanwhile; the hunt, its radio and its clock start after.
fn wait_for_mode(link: &Link, stop: &AtomicBool, out: &mut impl Write) -> anyhow::Result<()> {
    let in_mode = || link.snapshot().heartbeat.is_some_and(|h| h.mode.accepts_commands());
    while !in_mode() && !stop.load(Ordering::SeqCst) {
        if let Some(event) = link.next_event(Duration::from_millis(200)) {
            writeln!(out, "{event}")?;
        }
    }
    if in_mode() {
        writeln!(out, "{} selected: the hunt begins", link.commanding_mode()?)?;
    }
    Ok(())
}

/// `--takeoff-m`: explicitly asked for, so foxhunt sets the commanding mode, arms and climbs.
fn take_off(link: &Link, height_m: f64, wait: Duration, out: &mut impl Write) -> anyhow::Result<()> {
    let timeout = Duration::from_secs(5);
    link.set_mode(link.commanding_mode()?, timeout).context("--takeoff-m: setting the mode")?;
    link.arm(timeout).context("--takeoff-m: arming")?;
    link.takeoff(height_m, timeout).context("--takeoff-m")?;
    writeln!(out, "taking off to {height_m} m")?;
    let deadline = link.clock().now_s() + wait.as_secs_f64();
    loop {
        if let Some(fix) = link.snapshot().position
            && fix.relative_alt_m >= 0.9 * height_m
        {
            writeln!(out, "at {:.1} m", fix.relative_alt_m)?;
            return Ok(());
        }
        if link.clock().now_s() > deadline {
            bail!("--takeoff-m {height_m}: not at 90% of that height after {:.0} s", wait.as_secs_f64());
        }
        let _ = link.next_event(Duration::from_millis(200));
    }
}

fn run_dir(fly: &FlyConfig) -> anyhow::Result<PathBuf> {
    let dir = match &fly.journal {
        Some(dir) => dir.clone(),
        None => {
            let stamp = time::OffsetDateTime::now_utc()
                .format(time::macros::format_description!("[year]-[month]-[day]T[hour]-[minute]-[second]Z"))
                .context("formatting the run folder's name")?;
            PathBuf::from("runs").join(stamp)
        }
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating the run folder {}", dir.display()))?;
    Ok(dir)
}

fn print_tick(
    out: &mut impl Write,
    time_s: f64,
    pose: &Pose,
    r: &RadioRecord,
    obs: Option<&Observation>,
    belief: &Belief,
) -> anyhow::Result<()> {
    let strengths = match (r.front_db, r.rear_db) {
        (Some(f), Some(b)) => format!("{f:.1}/{b:.1}"),
        _ => "-".into(),
    };
    let shown = match (obs, &r.reason) {
        (Some(Observation::Soft { diff_db, .. }), _) => format!("d={diff_db:+.1} dB"),
        (Some(Observation::Fov { front_louder }), _) => format!("z={}", u8::from(*front_louder)),
        (Some(Observation::Bearing { bearing_deg }), _) => format!("{bearing_deg:.0}°"),
        (None, Some(reason)) => format!("none: {reason}"),
        (Some(Observation::Silent), Some(reason)) => format!("silent: {reason}"),
        (Some(Observation::Silent), None) => "silent".into(),
        (None, None) => "-".into(),
    };
    let best = belief.grid().centre(belief.argmax());
    writeln!(
        out,
        "{time_s:>7.1} {:>7.1},{:>7.1} {:>5.0} {strengths:>13} {shown:>16} {:>8.3} {:>8.0}",
        pose.pos.north_m,
        pose.pos.east_m,
        pose.heading_deg,
        belief.max_norm(),
        belief.radius_containing_m(best, 0.95)
    )?;
    Ok(())
}
