//! The MAVLink link and the setpoint streamer against an independent implementation: pymavlink
//! playing an ArduCopter in GUIDED (or a PX4 in OFFBOARD) over real sockets on 127.0.0.1, in MAVLink 1
//! and in 2. The peer (`tests/py/fake_ardupilot.py`) logs every setpoint it receives with its time, so
//! rates and takeover latencies are measured on the peer's clock, where the aircraft would feel them.
//!
//! Run with `--nocapture` to see the measured setpoint rate and latencies as histograms.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::time::{Duration, Instant};

use foxhunt_core::{Action, Geofence, Ne};
use foxhunt_vehicle::event::StreamRequest;
use foxhunt_vehicle::mode::arducopter;
use foxhunt_vehicle::{
    Autopilot, EventKind, FlightMode, Link, LinkError, LinkOptions, LocalFrame, Plan, ProtocolVersion,
    RadioState, Streamer, StreamerConfig,
};
use serde_json::Value;

mod support;

use support::python;

const STX_V1: u64 = 0xfe;
const STX_V2: u64 = 0xfd;

/// The fake autopilot, its JSON lines arriving on a channel.
struct Peer {
    child: Child,
    lines: Receiver<Value>,
    seen: Vec<Value>,
}

impl Peer {
    fn spawn(python: &PathBuf, args: &[&str]) -> Peer {
        let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/fake_ardupilot.py");
        let mut child = Command::new(python)
            .arg(script)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start fake_ardupilot.py");
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                match serde_json::from_str::<Value>(&line) {
                    Ok(v) => {
                        if tx.send(v).is_err() {
                            return;
                        }
                    }
                    Err(_) => eprintln!("fake_ardupilot: {line}"),
                }
            }
        });
        Peer { child, lines, seen: Vec::new() }
    }

    /// Waits for the first line with `ev`.
    fn wait_for(&mut self, ev: &str, timeout: Duration) -> Value {
        let deadline = Instant::now() + timeout;
        if let Some(v) = self.seen.iter().find(|v| v["ev"] == ev) {
            return v.clone();
        }
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let v = self.lines.recv_timeout(left).unwrap_or_else(|_| panic!("peer never logged {ev:?}"));
            self.seen.push(v.clone());
            if v["ev"] == ev {
                return v;
            }
        }
    }

    /// Everything it logged, once it has exited (its `--duration` runs out).
    fn finish(mut self, timeout: Duration) -> Vec<Value> {
        self.wait_for("done", timeout);
        let status = self.child.wait().expect("peer exit status");
        assert!(status.success(), "fake_ardupilot.py failed: {status}");
        self.seen.extend(self.lines.try_iter());
        std::mem::take(&mut self.seen)
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        // Only reached early when a test fails: do not leave the peer running.
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} missing in {v}"))
}

fn of<'a>(lines: &'a [Value], ev: &'a str) -> impl Iterator<Item = &'a Value> + 'a {
    lines.iter().filter(move |v| v["ev"] == ev)
}

const AREA_M: f64 = 200.0;

/// The fly loop in miniature: the area centred on the first fix, one decision per second.
struct Flight {
    link: Link,
    streamer: Streamer,
    command: Action,
}

impl Flight {
    fn start(link: Link) -> Flight {
        Self::start_at(link, Ne::new(AREA_M / 2.0, AREA_M / 2.0))
    }

    /// With the aircraft's first fix at `start` in the area's frame.
    fn start_at(link: Link, start: Ne) -> Flight {
        Self::start_with(link, start, &StreamerConfig::default())
    }

    fn start_with(link: Link, start: Ne, config: &StreamerConfig) -> Flight {
        link.wait_for_vehicle(Duration::from_secs(10)).expect("vehicle");
        let fix = link.wait_for_position(Duration::from_secs(10)).expect("position");
        let frame = LocalFrame::new(fix.lat_lon, start);
        let area = Geofence::new(Ne::new(0.0, 0.0), Ne::new(AREA_M, AREA_M));
        let streamer = Streamer::start(&link, frame, area, config).expect("streamer");
        let command = Action { velocity_mps: Ne::new(2.0, 1.0), yaw_rate_deg_s: 5.0 };
        streamer.update(RadioState::Observation, Plan::Command(command));
        Flight { link, streamer, command }
    }

    /// Decides once a second until the peer is done, collecting the events.
    fn fly_until_done(
        self,
        mut peer: Peer,
        duration_s: f64,
    ) -> (Vec<Value>, Vec<foxhunt_vehicle::Event>, Link) {
        let mut events = Vec::new();
        let end = Instant::now() + Duration::from_secs_f64(duration_s + 5.0);
        let mut next_decision = Instant::now() + Duration::from_secs(1);
        while !peer.done() && Instant::now() < end {
            if let Some(e) = self.link.next_event(next_decision.saturating_duration_since(Instant::now())) {
                events.push(e);
            }
            if Instant::now() >= next_decision {
                self.streamer.update(RadioState::Observation, Plan::Command(self.command));
                next_decision += Duration::from_secs(1);
            }
        }
        let lines = peer.finish(Duration::from_secs(10));
        self.streamer.shutdown();
        events.extend(self.link.drain_events());
        (lines, events, self.link)
    }
}

impl Peer {
    /// Whether it logged its last line yet; what it logged so far is kept for `finish`.
    fn done(&mut self) -> bool {
        self.seen.extend(self.lines.try_iter());
        self.seen.iter().any(|v| v["ev"] == "done")
    }
}

/// A text histogram of `values` in `bin` wide bins.
fn histogram(title: &str, values: &[f64], bin: f64, unit: &str) {
    println!("{title}: n = {}", values.len());
    if values.is_empty() {
        return;
    }
    let max = values.iter().copied().fold(0.0, f64::max);
    let bins = ((max / bin).floor() as usize) + 1;
    let mut counts = vec![0usize; bins];
    for &v in values {
        counts[((v / bin).floor() as usize).min(bins - 1)] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1);
    for (i, &c) in counts.iter().enumerate() {
        if c > 0 {
            let bar = "#".repeat((c * 50).div_ceil(top));
            println!("  {:6.0}-{:<6.0}{unit} {c:5} {bar}", i as f64 * bin * 1e3, (i + 1) as f64 * bin * 1e3);
        }
    }
}

/// One session against the fake ArduCopter: steady streaming, three takeovers to LOITER and back,
/// garbage, a truncated frame, a duplicate and a reordered pair, a second vehicle for 1.5 s, and a
/// 3 s telemetry cut. Everything is judged on the peer's log.
fn hunt_session(mavlink: u8) {
    let Some(python) = python() else { return };
    let takeovers = 5;
    let mut schedule =
        String::from("1.0:intruder=1.5,1.4:garbage,1.6:truncated,1.8:duplicate,2.0:reorder,2.2:jump");
    for i in 0..takeovers {
        let t = 2.6 + 1.2 * f64::from(i);
        schedule += &format!(",{t:.1}:mode=LOITER,{:.1}:mode=GUIDED", t + 0.6);
    }
    let t_cut = 2.6 + 1.2 * f64::from(takeovers) + 0.4;
    schedule += &format!(",{t_cut:.1}:cut=3");
    let duration_s = t_cut + 4.5;
    let link = Link::open("udpin:127.0.0.1:0", LinkOptions::default()).expect("open");
    let port = link.local_addr().expect("bound").port();
    let peer = Peer::spawn(
        &python,
        &[
            "--connect",
            &format!("udpout:127.0.0.1:{port}"),
            "--mavlink",
            &mavlink.to_string(),
            "--duration",
            &duration_s.to_string(),
            "--schedule",
            &schedule,
        ],
    );
    let flight = Flight::start(link);
    let vehicle = flight.link.snapshot().vehicle.expect("found");
    assert_eq!((vehicle.system_id, vehicle.component_id, vehicle.autopilot), (1, 1, Autopilot::ArduPilot));
    assert_eq!(vehicle.mavlink_version, mavlink);
    assert_eq!(vehicle.mode, FlightMode::new(Autopilot::ArduPilot, arducopter::GUIDED));
    let (lines, events, link) = flight.fly_until_done(peer, duration_s);
    let stats = link.snapshot().stats;
    println!("MAVLink {mavlink}: link stats {stats:?}");
    for e in &events {
        println!("  {e}");
    }

    // Every setpoint: to the locked vehicle, in the vehicle's own version, in the local NED frame,
    // velocity and yaw rate only.
    let setpoints: Vec<&Value> = of(&lines, "setpoint").collect();
    assert!(setpoints.len() > 40, "only {} setpoints", setpoints.len());
    let stx = if mavlink == 1 { STX_V1 } else { STX_V2 };
    for s in &setpoints {
        assert_eq!((s["target_system"].as_u64(), s["target_component"].as_u64()), (Some(1), Some(1)), "{s}");
        assert_eq!((s["src_system"].as_u64(), s["src_component"].as_u64()), (Some(1), Some(191)), "{s}");
        assert_eq!(s["frame"].as_u64(), Some(1), "MAV_FRAME_LOCAL_NED: {s}");
        assert_eq!(s["type_mask"].as_u64(), Some(0x05c7), "{s}");
        assert_eq!(s["stx"].as_u64(), Some(stx), "{s}");
        // The command, untouched: the aircraft stays well inside the fence and takes neither the
        // second vehicle's position (500 m away) nor the glitch (300 m) for its own.
        assert!(
            (f(s, "vx") - 2.0).abs() < 1e-6 && (f(s, "vy") - 1.0).abs() < 1e-6 && f(s, "vz") == 0.0,
            "{s}"
        );
        assert!((f(s, "yaw_rate") - 5f64.to_radians()).abs() < 1e-6, "{s}");
    }
    // Our heartbeat: an onboard controller, component 191, at 1 Hz, and everything we sent in the
    // vehicle's version (on `udpin:` nothing goes out before the vehicle is heard).
    let ours: Vec<&Value> = of(&lines, "heartbeat").filter(|h| h["src_component"] == 191).collect();
    assert!(ours.len() >= 9, "{} heartbeats in {duration_s} s", ours.len());
    assert!(ours.iter().all(|h| h["type"] == 18 && h["autopilot"] == 8), "MAV_TYPE_ONBOARD_CONTROLLER");
    for ev in ["heartbeat", "command", "setpoint", "request_data_stream"] {
        assert!(of(&lines, ev).all(|m| m["stx"].as_u64() == Some(stx)), "a {ev} in the wrong version");
    }
    assert_eq!(of(&lines, "bad_data").count(), 0, "the peer could not parse something we sent");
    // The streams were asked for at 10 Hz by SET_MESSAGE_INTERVAL and acknowledged: no fallback.
    let intervals: Vec<&Value> = of(&lines, "command").filter(|c| c["command"] == 511).collect();
    let mut ids: Vec<u64> =
        intervals.iter().filter_map(|c| c["params"][0].as_f64()).map(|x| x as u64).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids, vec![30, 32, 33]);
    assert!(intervals.iter().all(|c| c["params"][1] == 100_000.0));

    // Takeovers: setpoints stop within 0.5 s of the heartbeat reporting LOITER, and resume after
    // GUIDED comes back.
    let modes: Vec<(f64, String)> =
        of(&lines, "mode").map(|m| (f(m, "t"), m["mode"].as_str().unwrap_or("").to_string())).collect();
    assert_eq!(modes.len(), 2 * takeovers as usize);
    let times: Vec<f64> = setpoints.iter().map(|s| f(s, "t")).collect();
    let (mut takeover_s, mut resume_s, mut late) = (Vec::new(), Vec::new(), 0);
    for pair in modes.chunks(2) {
        let [(t_loiter, loiter), (t_guided, guided)] = pair else { panic!("{pair:?}") };
        assert_eq!((loiter.as_str(), guided.as_str()), ("LOITER", "GUIDED"));
        let after: Vec<f64> = times.iter().copied().filter(|&t| t > *t_loiter && t < *t_guided).collect();
        late += after.len();
        // 0 when the very next tick after the heartbeat was already silent.
        let last_after = after.iter().copied().fold(*t_loiter, f64::max);
        takeover_s.push(last_after - t_loiter);
        let first_back =
            times.iter().copied().find(|&t| t > *t_guided).expect("setpoints resumed after GUIDED");
        resume_s.push(first_back - t_guided);
    }
    assert!(takeover_s.iter().all(|&l| l <= 0.5), "takeover latencies {takeover_s:?}");
    assert!(resume_s.iter().all(|&l| l <= 1.0), "resume latencies {resume_s:?}");
    assert!(setpoints.iter().filter(|s| s["mode"] == "LOITER").all(|s| {
        let t = f(s, "t");
        modes.iter().any(|(tm, m)| m == "LOITER" && t - tm <= 0.5 && t >= *tm)
    }));

    // Telemetry cut: setpoints stop within 1.2 s of the last fix sent, resume when it returns.
    let cut = of(&lines, "cut").next().expect("cut");
    let (t_cut, last_fix) = (f(cut, "t"), f(cut, "last_fix_t"));
    let t_back = f(of(&lines, "cut_end").next().expect("cut end"), "t");
    let last_during = times.iter().copied().filter(|&t| t > t_cut && t < t_back).fold(last_fix, f64::max);
    let loss_s = last_during - last_fix;
    assert!(loss_s <= 1.2, "setpoints went on {loss_s:.3} s after the last fix");
    let resumed = times.iter().copied().find(|&t| t > t_back).expect("setpoints after the cut");
    assert!(resumed - t_back <= 2.0, "resumed {:.3} s after telemetry returned", resumed - t_back);

    // Rate: in the stretches where foxhunt has the aircraft, intervals between setpoints.
    let first_after = |t0: f64| times.iter().copied().find(|&t| t > t0).unwrap_or(t0);
    let mut windows = vec![(times[0], modes[0].0)];
    for i in (1..modes.len()).step_by(2) {
        let end = modes.get(i + 1).map_or(t_cut, |m| m.0);
        windows.push((first_after(modes[i].0), end));
    }
    windows.push((resumed, times[times.len() - 1]));
    let (mut gaps, mut count, mut span_s) = (Vec::new(), 0usize, 0.0);
    for &(a, b) in &windows {
        let inside: Vec<f64> = times.iter().copied().filter(|&t| t >= a && t <= b).collect();
        gaps.extend(inside.windows(2).map(|w| w[1] - w[0]));
        count += inside.len().saturating_sub(1);
        span_s += b - a;
    }
    let rate_hz = count as f64 / span_s;
    let max_gap = gaps.iter().copied().fold(0.0, f64::max);
    println!(
        "MAVLink {mavlink}: {count} setpoint intervals over {span_s:.2} s commanded: {rate_hz:.2} Hz, longest gap {:.0} ms",
        max_gap * 1e3
    );
    histogram(&format!("MAVLink {mavlink}: setpoint interval (ms)"), &gaps, 0.01, "ms");
    println!("MAVLink {mavlink}: {late} setpoints arrived after the {takeovers} LOITER heartbeats");
    histogram(
        &format!("MAVLink {mavlink}: takeover latency, LOITER heartbeat to last setpoint (ms)"),
        &takeover_s,
        0.02,
        "ms",
    );
    histogram(
        &format!("MAVLink {mavlink}: resume latency, GUIDED heartbeat to first setpoint (ms)"),
        &resume_s,
        0.02,
        "ms",
    );
    println!("MAVLink {mavlink}: telemetry loss latency, last fix to last setpoint: {:.0} ms", loss_s * 1e3);
    assert!(rate_hz >= 5.0, "{rate_hz} Hz");
    assert!(max_gap < 0.5, "a {max_gap} s gap: PX4 would leave OFFBOARD");

    // Trouble on the link: the duplicate and the reordered frame dropped, the second vehicle
    // rejected with one event, nothing ever sent to it.
    assert!(stats.stale >= 2, "{stats:?}");
    assert!(stats.foreign > 10, "{stats:?}");
    let rejected: Vec<&EventKind> = events
        .iter()
        .map(|e| &e.kind)
        .filter(|k| matches!(k, EventKind::ForeignSystemRejected { .. }))
        .collect();
    assert_eq!(rejected, vec![&EventKind::ForeignSystemRejected { system_id: 2 }]);
    assert!(of(&lines, "command").chain(of(&lines, "setpoint")).all(|m| m["target_system"] == 1));
    // Until the streamer shut down, when the peer had finished (its silence after is no failsafe).
    let kinds: Vec<&EventKind> =
        events.iter().map(|e| &e.kind).take_while(|k| !matches!(k, EventKind::Shutdown)).collect();
    let count_of = |p: fn(&EventKind) -> bool| kinds.iter().filter(|k| p(k)).count();
    assert_eq!(count_of(|k| matches!(k, EventKind::PilotTookOver { .. })), takeovers as usize);
    assert_eq!(count_of(|k| matches!(k, EventKind::ResumedCommanding { .. })), takeovers as usize);
    assert_eq!(count_of(|k| matches!(k, EventKind::TelemetryLost { .. })), 1);
    assert_eq!(count_of(|k| matches!(k, EventKind::TelemetryRestored)), 1);
    assert_eq!(count_of(|k| matches!(k, EventKind::GpsJumpRejected { .. })), 1, "the 300 m glitch");
    assert_eq!(events.iter().filter(|e| e.kind == EventKind::Shutdown).count(), 1);
}

#[test]
fn hunt_session_mavlink1() {
    hunt_session(1);
}

#[test]
fn hunt_session_mavlink2() {
    hunt_session(2);
}

/// PX4: the pilot selects OFFBOARD, which the fake (like PX4) accepts only while setpoints arrive:
/// the zero-velocity keepalive foxhunt streams outside OFFBOARD makes it possible. Then foxhunt
/// commands; POSCTL is a takeover, with only the zero keepalive going out; OFFBOARD again resumes.
#[test]
fn px4_offboard_entry_takeover_and_resume() {
    let Some(python) = python() else { return };
    let link = Link::open("udp:127.0.0.1:0", LinkOptions::default()).expect("open");
    let port = link.local_addr().expect("bound").port();
    let peer = Peer::spawn(
        &python,
        &[
            "--connect",
            &format!("udpout:127.0.0.1:{port}"),
            "--autopilot",
            "px4",
            "--start-mode",
            "POSCTL",
            "--duration",
            "5.5",
            "--schedule",
            "1.5:mode=OFFBOARD,3.0:mode=POSCTL,4.0:mode=OFFBOARD",
        ],
    );
    let flight = Flight::start(link);
    let vehicle = flight.link.snapshot().vehicle.expect("found");
    assert_eq!((vehicle.autopilot, vehicle.mode.name().as_str()), (Autopilot::Px4, "POSCTL"));
    let (lines, events, _) = flight.fly_until_done(peer, 5.5);
    assert_eq!(of(&lines, "mode_refused").count(), 0, "PX4 refused the pilot's OFFBOARD");
    let modes: Vec<(f64, &str)> =
        of(&lines, "mode").map(|m| (f(m, "t"), m["mode"].as_str().unwrap_or(""))).collect();
    assert_eq!(modes.iter().map(|m| m.1).collect::<Vec<_>>(), ["OFFBOARD", "POSCTL", "OFFBOARD"]);
    let (t_offboard, t_posctl, t_again) = (modes[0].0, modes[1].0, modes[2].0);
    let setpoints: Vec<&Value> = of(&lines, "setpoint").collect();
    let zero = |s: &Value| f(s, "vx") == 0.0 && f(s, "vy") == 0.0 && f(s, "yaw_rate") == 0.0;
    let commanded = |s: &Value| (f(s, "vx") - 2.0).abs() < 1e-6 && (f(s, "vy") - 1.0).abs() < 1e-6;
    // Outside OFFBOARD: zero only (PX4 ignores them there), bar the takeover's last tick or so.
    for s in &setpoints {
        if s["mode"] != "OFFBOARD" {
            let t = f(s, "t");
            assert!(zero(s) || (t > t_posctl && t - t_posctl <= 0.5), "a non-zero setpoint in POSCTL: {s}");
        }
    }
    // The keepalive before the handover and during the takeover: streamed, fast enough for PX4.
    for (from, to) in [(0.5, t_offboard), (t_posctl + 0.5, t_again)] {
        let times: Vec<f64> =
            setpoints.iter().filter(|s| zero(s)).map(|s| f(s, "t")).filter(|&t| t > from && t < to).collect();
        let max_gap = times.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
        assert!(times.len() >= 5 && max_gap < 0.3, "keepalive {from:.2}..{to:.2}: {times:?}");
    }
    let commanded_in = |from: f64, to: f64| {
        setpoints.iter().filter(|s| commanded(s) && f(s, "t") > from && f(s, "t") < to).count()
    };
    assert!(commanded_in(t_offboard, t_posctl) >= 5, "commanding after the handover");
    assert!(commanded_in(t_again, f64::INFINITY) >= 5, "resumed in OFFBOARD");
    let offboard = FlightMode::new(Autopilot::Px4, 6 << 16);
    let posctl = FlightMode::new(Autopilot::Px4, 3 << 16);
    let kinds: Vec<&EventKind> = events.iter().map(|e| &e.kind).collect();
    assert!(kinds.contains(&&EventKind::CommandingStarted { mode: offboard }), "{kinds:?}");
    assert!(kinds.contains(&&EventKind::PilotTookOver { mode: posctl }), "{kinds:?}");
    assert!(kinds.contains(&&EventKind::ResumedCommanding { mode: offboard }), "{kinds:?}");
}

/// Without the keepalive foxhunt is silent outside OFFBOARD, and PX4 (the fake, like PX4) refuses
/// the pilot's switch into OFFBOARD: the reason the keepalive exists.
#[test]
fn px4_refuses_offboard_without_the_keepalive() {
    let Some(python) = python() else { return };
    let link = Link::open("udp:127.0.0.1:0", LinkOptions::default()).expect("open");
    let port = link.local_addr().expect("bound").port();
    let peer = Peer::spawn(
        &python,
        &[
            "--connect",
            &format!("udpout:127.0.0.1:{port}"),
            "--autopilot",
            "px4",
            "--start-mode",
            "POSCTL",
            "--duration",
            "2.5",
            "--schedule",
            "1.5:mode=OFFBOARD",
        ],
    );
    let mut config = StreamerConfig::default();
    config.supervisor.px4_offboard_keepalive = false;
    let flight = Flight::start_with(link, Ne::new(AREA_M / 2.0, AREA_M / 2.0), &config);
    let (lines, events, _) = flight.fly_until_done(peer, 2.5);
    let refused: Vec<&Value> = of(&lines, "mode_refused").collect();
    assert_eq!(refused.len(), 1, "{lines:?}");
    assert_eq!(
        (refused[0]["mode"].as_str(), refused[0]["mode_now"].as_str()),
        (Some("OFFBOARD"), Some("POSCTL"))
    );
    assert_eq!(of(&lines, "mode").count(), 0);
    assert_eq!(of(&lines, "setpoint").count(), 0, "nothing is sent outside OFFBOARD without the keepalive");
    assert!(!events.iter().any(|e| matches!(e.kind, EventKind::CommandingStarted { .. })), "{events:?}");
}

/// Every transport, both ways round: the vehicle found, its position read, our heartbeat and our
/// setpoints received.
fn transport(ours: &str, theirs: impl Fn(u16) -> String, options: LinkOptions, mavlink: u8) -> Vec<Value> {
    let python = python().expect("checked by the caller");
    let ours_listens = ours.ends_with(":0");
    let (link, mut peer) = if ours_listens {
        let link = Link::open(ours, options).expect("open");
        let port = link.local_addr().expect("bound").port();
        let peer = Peer::spawn(
            &python,
            &["--connect", &theirs(port), "--duration", "2.5", "--mavlink", &mavlink.to_string()],
        );
        (link, peer)
    } else {
        let mut peer = Peer::spawn(
            &python,
            &["--connect", &theirs(0), "--duration", "2.5", "--mavlink", &mavlink.to_string()],
        );
        let port = peer.wait_for("ready", Duration::from_secs(10))["port"].as_u64().expect("port") as u16;
        (Link::open(&format!("{ours}:{port}"), options).expect("open"), peer)
    };
    peer.wait_for("ready", Duration::from_secs(10));
    let flight = Flight::start(link);
    let (lines, _, link) = flight.fly_until_done(peer, 2.5);
    let snapshot = link.snapshot();
    assert!(snapshot.position.is_some() && snapshot.heartbeat.is_some(), "{snapshot:?}");
    assert!(
        of(&lines, "heartbeat").any(|h| h["src_component"] == 191),
        "{ours}: no heartbeat of ours arrived"
    );
    assert!(of(&lines, "setpoint").count() >= 5, "{ours}: setpoints did not arrive");
    lines
}

#[test]
fn transports_udpout_tcpin_tcp() {
    if python().is_none() {
        return;
    }
    // Three independent sessions on their own sockets, at once.
    std::thread::scope(|scope| {
        scope.spawn(|| {
            // We speak first here, so this is also `ProtocolVersion::Auto` from the very first
            // frame: all MAVLink 2 against a MAVLink 2 vehicle.
            let lines =
                transport("udpout:127.0.0.1", |_| "udpin:127.0.0.1:0".into(), LinkOptions::default(), 2);
            let sent = ours(&lines);
            assert_eq!(sent[0]["ev"], "heartbeat", "the first frame the vehicle heard from us");
            assert!(sent.iter().all(|m| m["stx"].as_u64() == Some(STX_V2)), "not all MAVLink 2: {sent:?}");
            assert_eq!(of(&lines, "bad_data").count(), 0);
        });
        scope.spawn(|| {
            transport("tcpin:127.0.0.1:0", |port| format!("tcp:127.0.0.1:{port}"), LinkOptions::default(), 2)
        });
        scope.spawn(|| transport("tcp:127.0.0.1", |_| "tcpin:127.0.0.1:0".into(), LinkOptions::default(), 1));
    });
}

/// A forced version is used from the first frame, whatever the vehicle speaks (pymavlink reads both
/// versions whichever it speaks).
#[test]
fn a_forced_version_is_kept() {
    if python().is_none() {
        return;
    }
    let forced = |version: ProtocolVersion, vehicle: u8, stx: u64| {
        let options = LinkOptions { version, ..LinkOptions::default() };
        let lines =
            transport("udpin:127.0.0.1:0", |port| format!("udpout:127.0.0.1:{port}"), options, vehicle);
        let sent = ours(&lines);
        assert!(
            sent.len() >= 5 && sent.iter().all(|m| m["stx"].as_u64() == Some(stx)),
            "{version:?}: {sent:?}"
        );
    };
    std::thread::scope(|scope| {
        scope.spawn(|| forced(ProtocolVersion::V1, 2, STX_V1));
        scope.spawn(|| forced(ProtocolVersion::V2, 1, STX_V2));
    });
}

/// Our frames, as the peer logged them: heartbeats and setpoints.
fn ours(lines: &[Value]) -> Vec<Value> {
    lines
        .iter()
        .filter(|m| (m["ev"] == "heartbeat" && m["src_component"] == 191) || m["ev"] == "setpoint")
        .cloned()
        .collect()
}

/// `ProtocolVersion::Auto` towards a MAVLink 1 vehicle that waits to be spoken to (we connect, it
/// listens): the first heartbeat goes out in 2 (pymavlink in MAVLink 1 still parses it; a
/// MAVLink-1-only parser would drop it), the vehicle's heartbeats switch us to 1, and the rest of
/// the session runs in 1. (Against a MAVLink 2 vehicle, `transports_udpout_tcpin_tcp`.)
#[test]
fn auto_follows_a_mavlink1_vehicle() {
    let Some(python) = python() else { return };
    let mut peer =
        Peer::spawn(&python, &["--connect", "udpin:127.0.0.1:0", "--duration", "3", "--mavlink", "1"]);
    let port = peer.wait_for("ready", Duration::from_secs(10))["port"].as_u64().expect("port") as u16;
    let link = Link::open(&format!("udpout:127.0.0.1:{port}"), LinkOptions::default()).expect("open");
    assert_eq!(link.version_out(), 2, "before the vehicle is heard");
    let flight = Flight::start(link);
    assert_eq!(flight.link.snapshot().vehicle.expect("found").mavlink_version, 1);
    let (lines, _, link) = flight.fly_until_done(peer, 3.0);
    let stats = link.snapshot().stats;
    assert_eq!((link.version_out(), stats.vehicle_v2), (1, 0), "{stats:?}");
    assert!(stats.vehicle_v1 > 20, "{stats:?}");
    let sent = ours(&lines);
    assert!(of(&lines, "setpoint").count() >= 10, "setpoints did not arrive");
    assert_eq!((&sent[0]["ev"], sent[0]["stx"].as_u64()), (&Value::from("heartbeat"), Some(STX_V2)));
    // Then MAVLink 1 once the vehicle has been heard, and only 1. A heartbeat of ours can cross the
    // vehicle's first one in flight (both at 1 Hz, the vehicle answering about a second after it
    // hears us), so the MAVLink 2 prefix may hold a second heartbeat; never a setpoint, which waits
    // for the vehicle.
    let v2 = sent.iter().take_while(|m| m["stx"].as_u64() == Some(STX_V2)).count();
    assert!(v2 <= 2 && sent[..v2].iter().all(|m| m["ev"] == "heartbeat"), "{sent:?}");
    assert!(sent[v2..].iter().all(|m| m["stx"].as_u64() == Some(STX_V1)), "{sent:?}");
}

/// Mode changes, arming, takeoff, RTL and LAND happen only when asked, and are acknowledged.
#[test]
fn explicit_actions_are_acknowledged() {
    let Some(python) = python() else { return };
    let link = Link::open("udpin:127.0.0.1:0", LinkOptions::default()).expect("open");
    let port = link.local_addr().expect("bound").port();
    let mut peer = Peer::spawn(
        &python,
        &["--connect", &format!("udpout:127.0.0.1:{port}"), "--start-mode", "LOITER", "--duration", "4"],
    );
    let vehicle = link.wait_for_vehicle(Duration::from_secs(10)).expect("vehicle");
    link.wait_for_position(Duration::from_secs(10)).expect("position");
    assert_eq!(vehicle.mode.name(), "LOITER");
    let timeout = Duration::from_secs(3);
    let guided = link.commanding_mode().expect("ArduPilot");
    link.set_mode(guided, timeout).expect("GUIDED");
    assert_eq!(peer.wait_for("mode", timeout)["mode"], "GUIDED");
    link.arm(timeout).expect("arm");
    link.takeoff(15.0, timeout).expect("takeoff");
    link.return_to_launch(timeout).expect("RTL");
    link.land(timeout).expect("LAND");
    let e = link.set_mode(FlightMode::new(Autopilot::ArduPilot, 99), timeout).unwrap_err();
    assert!(
        matches!(e, LinkError::CommandRefused { .. }) && e.to_string().contains("MAV_CMD_DO_SET_MODE"),
        "{e}"
    );
    let lines = peer.finish(Duration::from_secs(10));
    let commands: Vec<u64> =
        of(&lines, "command").filter_map(|c| c["command"].as_u64()).filter(|&c| c != 511).collect();
    assert_eq!(commands, vec![176, 400, 22, 20, 21, 176], "each once, in order");
    let takeoff = of(&lines, "command").find(|c| c["command"] == 22).expect("takeoff");
    assert_eq!(takeoff["params"][6], 15.0);
    let modes: Vec<&str> = of(&lines, "mode").filter_map(|m| m["mode"].as_str()).collect();
    assert_eq!(modes, vec!["GUIDED", "RTL", "LAND"]);
    assert_eq!(of(&lines, "setpoint").count(), 0, "no streamer, no setpoint");
}

/// An autopilot that ignores SET_MESSAGE_INTERVAL gets REQUEST_DATA_STREAM, and streams.
#[test]
fn unanswered_interval_requests_fall_back_to_data_streams() {
    let Some(python) = python() else { return };
    let link = Link::open("udpin:127.0.0.1:0", LinkOptions::default()).expect("open");
    let port = link.local_addr().expect("bound").port();
    let peer = Peer::spawn(
        &python,
        &[
            "--connect",
            &format!("udpout:127.0.0.1:{port}"),
            "--no-interval-ack",
            "--stream-on-request",
            "--duration",
            "4",
        ],
    );
    link.wait_for_vehicle(Duration::from_secs(10)).expect("vehicle");
    let fix = link.wait_for_position(Duration::from_secs(6)).expect("position after the fallback");
    let found = link.snapshot().vehicle.expect("found");
    let lines = peer.finish(Duration::from_secs(10));
    let requests: Vec<&Value> = of(&lines, "request_data_stream").collect();
    let mut streams: Vec<u64> = requests.iter().filter_map(|r| r["stream"].as_u64()).collect();
    streams.sort();
    streams.dedup();
    assert_eq!(streams, vec![6, 10], "POSITION and EXTRA1");
    assert!(requests.iter().all(|r| r["rate"] == 10 && r["start_stop"] == 1));
    let first_interval =
        of(&lines, "command").find(|c| c["command"] == 511).map(|c| f(c, "t")).expect("tried 511");
    assert!(requests.iter().all(|r| f(r, "t") > first_interval + 1.5), "fell back only after waiting");
    let methods: Vec<StreamRequest> = link
        .drain_events()
        .into_iter()
        .filter_map(|e| match e.kind {
            EventKind::StreamsRequested { method, .. } => Some(method),
            _ => None,
        })
        .collect();
    assert_eq!(methods[..2], [StreamRequest::MessageInterval, StreamRequest::DataStream]);
    assert!(fix.time_s > 1.5, "the first fix came after the fallback ({found:?})");
}

/// Nothing on the link, or a peer that never says anything: a timeout that names the address.
#[test]
fn a_vehicle_that_never_answers_is_a_clear_timeout() {
    let link = Link::open("udpin:127.0.0.1:0", LinkOptions::default()).expect("open");
    let start = Instant::now();
    let e = link.wait_for_vehicle(Duration::from_millis(300)).unwrap_err();
    assert!(start.elapsed() >= Duration::from_millis(300));
    let text = e.to_string();
    let port = link.local_addr().expect("bound").port();
    assert!(
        text.contains(&format!("udpin:127.0.0.1:{port}")) || text.contains("udpin:127.0.0.1:0"),
        "{text}"
    );
    assert!(text.contains("no autopilot heartbeat") && text.contains("nothing valid received"), "{text}");
    assert!(matches!(e, LinkError::Timeout { .. }));
    // A TCP server that is not there: refused at once, naming the address.
    let closed = std::net::TcpListener::bind("127.0.0.1:0").expect("bind").local_addr().expect("addr").port();
    let address = format!("tcp:127.0.0.1:{closed}");
    let e = Link::open(&address, LinkOptions::default()).err().expect("nobody listens");
    assert!(matches!(e, LinkError::Open { .. }) && e.to_string().contains(&address), "{e}");
    // And a peer that runs but stays silent.
    let Some(python) = python() else { return };
    let link = Link::open("udpin:127.0.0.1:0", LinkOptions::default()).expect("open");
    let port = link.local_addr().expect("bound").port();
    let peer = Peer::spawn(
        &python,
        &["--connect", &format!("udpout:127.0.0.1:{port}"), "--silent", "--duration", "1.5"],
    );
    let e = link.wait_for_vehicle(Duration::from_secs(1)).unwrap_err();
    assert!(e.to_string().contains("no autopilot heartbeat within 1.0 s"), "{e}");
    drop(peer);
    let e =
        Link::open("serial:/dev/foxhunt-no-such-port:57600", LinkOptions::default()).err().expect("no port");
    assert!(e.to_string().contains("serial:/dev/foxhunt-no-such-port:57600"), "{e}");
}

/// An aircraft outside the fence is sent back towards it, whatever the hunt wants.
#[test]
fn the_fence_brings_an_aircraft_outside_back_in() {
    let Some(python) = python() else { return };
    let link = Link::open("udpin:127.0.0.1:0", LinkOptions::default()).expect("open");
    let port = link.local_addr().expect("bound").port();
    let peer = Peer::spawn(&python, &["--connect", &format!("udpout:127.0.0.1:{port}"), "--duration", "2.5"]);
    // 50 m north of the area, 30 m beyond the 20 m margin; the hunt asks for north-east.
    let flight = Flight::start_at(link, Ne::new(AREA_M + 50.0, AREA_M / 2.0));
    let (lines, events, _) = flight.fly_until_done(peer, 2.5);
    let setpoints: Vec<&Value> = of(&lines, "setpoint").collect();
    assert!(setpoints.len() >= 5);
    for s in &setpoints {
        assert!((f(s, "vx") + 3.0).abs() < 1e-4 && f(s, "vy").abs() < 1e-4, "not straight back south: {s}");
    }
    assert!(events.iter().any(|e| matches!(e.kind, EventKind::OutsideFence { .. })), "{events:?}");
}

/// Radio trouble for N ticks holds position (zero velocity), and a shutdown streams zero, then
/// silence.
#[test]
fn radio_trouble_holds_and_shutdown_ends_in_silence() {
    let Some(python) = python() else { return };
    let link = Link::open("udpin:127.0.0.1:0", LinkOptions::default()).expect("open");
    let port = link.local_addr().expect("bound").port();
    let mut peer =
        Peer::spawn(&python, &["--connect", &format!("udpout:127.0.0.1:{port}"), "--duration", "5"]);
    let flight = Flight::start(link);
    let plan = Plan::Command(flight.command);
    while of(&peer.seen, "setpoint").count() < 5 {
        peer.seen.push(peer.lines.recv_timeout(Duration::from_secs(5)).expect("setpoints"));
    }
    for _ in 0..3 {
        flight.streamer.update(RadioState::NoSignal, plan);
    }
    let deadline = Instant::now() + Duration::from_secs(2);
    let hold =
        std::iter::from_fn(|| flight.link.next_event(deadline.saturating_duration_since(Instant::now())))
            .find(|e| matches!(e.kind, EventKind::RadioHold { .. }))
            .expect("a radio hold");
    assert_eq!(hold.kind, EventKind::RadioHold { radio: RadioState::NoSignal, ticks: 3 });
    while of(&peer.seen, "setpoint").filter(|s| f(s, "vx") == 0.0).count() < 5 {
        peer.seen.push(peer.lines.recv_timeout(Duration::from_secs(5)).expect("zero setpoints"));
    }
    flight.streamer.shutdown();
    let lines = peer.finish(Duration::from_secs(10));
    let setpoints: Vec<&Value> = of(&lines, "setpoint").collect();
    let first_zero = setpoints.iter().position(|s| f(s, "vx") == 0.0).expect("held");
    assert!(
        first_zero >= 5
            && setpoints[first_zero..]
                .iter()
                .all(|s| f(s, "vx") == 0.0 && f(s, "vy") == 0.0 && f(s, "yaw_rate") == 0.0)
    );
    let done = f(of(&lines, "done").next().expect("done"), "t");
    let last = f(setpoints[setpoints.len() - 1], "t");
    assert!(done - last >= 0.8, "setpoints went on after the shutdown: last at {last}, peer done at {done}");
}
