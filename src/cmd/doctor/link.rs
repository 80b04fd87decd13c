//! The autopilot link, opened as `fly` opens it: a heartbeat, the mode, the position stream's rate and
//! gaps over a few seconds, the GPS fix (GPS_RAW_INT) and the autopilot's UTC (SYSTEM_TIME) for the
//! clock check.

use std::time::{Duration, Instant};

use foxhunt_vehicle::{Autopilot, Link, Snapshot, Telemetry, VehicleInfo};

use super::Check;
use super::system::AutopilotTime;
use crate::cmd::fly::config::FlyConfig;

/// MAVLink message ids asked for beyond fly's own streams, once a second.
const GPS_RAW_INT: u32 = 24;
const SYSTEM_TIME: u32 = 2;
const STATUS_RATE_HZ: f64 = 1.0;
/// fly asks for positions at 10 Hz (`LinkOptions::stream_rate_hz`); below this the pose it
/// interpolates at each window's mid-time is coarse.
const POSITION_WARN_HZ: f64 = 8.0;
/// fly's telemetry-lost failsafe: a position stream silent this long stops the commands.
const POSITION_LOST_S: f64 = 1.0;
/// fly needs a 3D fix (GPS_FIX_TYPE_3D_FIX); fewer satellites than this or a worse HDOP are warned of.
const FIX_3D: u8 = 3;
const MIN_SATELLITES: u8 = 6;
const MAX_HDOP: f64 = 2.0;
/// A position stream not started this long after the vehicle was found is not coming: the link's own
/// stream requests fall back to REQUEST_DATA_STREAM after 2 s (`link::streams::CHECK_S`).
const FIRST_POSITION_S: f64 = 4.0;

/// The link's lines, and what the autopilot's clock said.
pub struct Outcome {
    pub checks: Vec<Check>,
    pub autopilot_time: AutopilotTime,
}

impl Outcome {
    fn only(check: Check) -> Self {
        Self { checks: vec![check], autopilot_time: AutopilotTime::NoLink }
    }

    /// The link's thread panicked: a line that says so, never a crash of the whole report.
    pub fn crashed() -> Self {
        Self::only(Check::fail(
            "link",
            "the link check stopped unexpectedly",
            "run it again; report it if it repeats",
        ))
    }
}

/// What the link showed over the measured seconds.
struct Heard {
    vehicle: VehicleInfo,
    /// Arrival times (link clock) of each heartbeat and position.
    heartbeats_s: Vec<f64>,
    positions_s: Vec<f64>,
    /// From the vehicle's lock to the end of the measurement, s.
    span_s: f64,
    snapshot: Snapshot,
    /// The end of the measurement on the link's clock and on this computer's.
    ended_s: f64,
    ended_wall: std::time::SystemTime,
}

pub fn check(fly: Option<&FlyConfig>, link_s: f64) -> Outcome {
    let Some(fly) = fly else {
        return Outcome::only(Check::skip(
            "link",
            "the settings do not read (above)",
            "fix the settings first",
        ));
    };
    let Some(address) = fly.mavlink.as_deref() else {
        return Outcome::only(Check::skip(
            "link",
            "no --mavlink (or [fly] mavlink): the autopilot, its mode, position stream and GPS are not checked",
            "give the autopilot's address: --mavlink serial:/dev/ttyACM0:921600, udpin:0.0.0.0:14550 or tcp:HOST:PORT",
        ));
    };
    let heard = match listen(fly, address, link_s) {
        Ok(heard) => heard,
        Err(check) => return Outcome::only(*check),
    };
    let checks = vec![
        link_line(address, &heard),
        mode_line(&heard),
        position_line(&heard.positions_s, heard.span_s),
        gps_line(heard.snapshot.gps.as_ref(), link_s),
    ];
    let autopilot_time = match heard.snapshot.system_time {
        None => AutopilotTime::NotHeard,
        Some(t) if t.unix_time_us == 0 => AutopilotTime::NoUtc,
        Some(t) => {
            // This computer's time when it arrived: the end of the measurement less its age.
            let age_s = heard.ended_s - t.time_s;
            let wall_s =
                heard.ended_wall.duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
            AutopilotTime::Offset { system_minus_autopilot_s: wall_s - age_s - t.unix_time_us as f64 * 1e-6 }
        }
    };
    Outcome { checks, autopilot_time }
}

/// Opens the link as fly does (`FlyConfig::link_options`), waits for the vehicle (fly's `wait_s`), asks for GPS_RAW_INT and
/// SYSTEM_TIME, and listens for `link_s` after the first position.
fn listen(fly: &FlyConfig, address: &str, link_s: f64) -> Result<Heard, Box<Check>> {
    let wait = Duration::from_secs_f64(fly.wait_s);
    let link = Link::open(address, fly.link_options()).map_err(|e| {
        Box::new(
            Check::fail("link", format!("{e}"), open_fix(address))
                .with(serde_json::json!({ "address": address })),
        )
    })?;
    let telemetry = link.subscribe();
    let vehicle = link.wait_for_vehicle(wait).map_err(|e| {
        Box::new(
            Check::fail(
                "link",
                format!("{e}"),
                "check the wiring and the baud (the autopilot's SERIALn_BAUD), that the port speaks MAVLink \
                 (SERIALn_PROTOCOL = 2), and for UDP that the autopilot or the router sends to this address; \
                 --wait-s waits longer",
            )
            .with(serde_json::json!({ "address": address, "heartbeat": false })),
        )
    })?;
    let clock = link.clock();
    let locked_s = clock.now_s();
    // Not acknowledged, and sent only once: an autopilot that ignores it is reported by the lines
    // that need the messages.
    for id in [GPS_RAW_INT, SYSTEM_TIME] {
        if let Err(e) = link.request_message_interval(id, STATUS_RATE_HZ) {
            tracing::warn!("asking for message {id}: {e}");
        }
    }
    let (mut heartbeats_s, mut positions_s) = (Vec::new(), Vec::new());
    let started = Instant::now();
    loop {
        let until = match positions_s.first() {
            Some(&first_s) => first_s + link_s,
            None => locked_s + FIRST_POSITION_S.max(link_s),
        };
        let left_s = until - clock.now_s();
        if left_s <= 0.0 {
            break;
        }
        match telemetry.recv_timeout(Duration::from_secs_f64(left_s)) {
            Ok(Telemetry::Heartbeat(h)) => heartbeats_s.push(h.time_s),
            Ok(Telemetry::Position(p)) => positions_s.push(p.time_s),
            Ok(_) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => break,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                return Err(Box::new(Check::fail(
                    "link",
                    format!(
                        "{address}: the link closed {:.1} s after the vehicle was found",
                        started.elapsed().as_secs_f64()
                    ),
                    "a serial cable or a USB port that drops out: reseat it; a router that stopped: restart it",
                )));
            }
        }
    }
    let (ended_s, ended_wall) = (clock.now_s(), std::time::SystemTime::now());
    let snapshot = link.snapshot();
    Ok(Heard {
        vehicle,
        heartbeats_s,
        positions_s,
        span_s: ended_s - locked_s,
        snapshot,
        ended_s,
        ended_wall,
    })
}

/// How to make an address open, by its kind.
fn open_fix(address: &str) -> String {
    match address.split(':').next() {
        Some("serial") => "check the device is there (ls /dev/ttyACM* /dev/ttyAMA* /dev/serial/by-id), this user may open \
                           it (sudo usermod -aG dialout $USER, then log in again), and no other program holds it"
            .into(),
        Some("udpin" | "tcpin") => "the port is taken (another foxhunt, MAVProxy or mavlink-router?) or the address is not \
                                    this machine's: use a free port or 0.0.0.0"
            .into(),
        _ => "check the host and port (the autopilot's or the router's), and that it is up".into(),
    }
}

/// The heartbeat: who answered, in which version, how often.
fn link_line(address: &str, heard: &Heard) -> Check {
    let v = &heard.vehicle;
    let hb = &heard.heartbeats_s;
    let rate_hz = rate_hz(hb, hb.last().zip(hb.first()).map_or(0.0, |(last, first)| last - first));
    let message = format!(
        "{address}: {:?} system {} component {}, MAVLink {}, heartbeats {rate_hz:.1} Hz",
        v.autopilot, v.system_id, v.component_id, v.mavlink_version
    );
    let figures = serde_json::json!({
        "address": address,
        "heartbeat": true,
        "autopilot": format!("{:?}", v.autopilot),
        "system_id": v.system_id,
        "mavlink_version": v.mavlink_version,
        "heartbeat_hz": rate_hz,
        "foreign_frames": heard.snapshot.stats.foreign,
    });
    let check = match v.autopilot {
        Autopilot::Other(kind) => Check::fail(
            "link",
            format!("{message}: MAV_AUTOPILOT {kind}, which foxhunt does not command"),
            "foxhunt commands ArduPilot (GUIDED) and PX4 (OFFBOARD) only; --target-system picks another system",
        ),
        // A vehicle heard once in the whole window is barely there (ArduPilot and PX4 send 1 Hz).
        _ if heard.span_s >= 2.5 && heard.heartbeats_s.len() < 2 => Check::warn(
            "link",
            message,
            "the link loses frames: a slower baud, a better radio link, or fewer streams on that port",
        ),
        _ => Check::ok("link", message),
    };
    check.with(figures)
}

/// The mode now: fly commands only in GUIDED (ArduPilot) or OFFBOARD (PX4), which the pilot selects.
fn mode_line(heard: &Heard) -> Check {
    let latest = heard.snapshot.heartbeat.map_or(heard.vehicle.mode, |h| h.mode);
    let armed = heard.snapshot.heartbeat.map_or(heard.vehicle.armed, |h| h.armed);
    let state = format!("{}, {}", latest.name(), if armed { "armed" } else { "disarmed" });
    let figures =
        serde_json::json!({ "mode": latest.name(), "armed": armed, "commanding": latest.accepts_commands() });
    let commanding = match latest.autopilot {
        Autopilot::ArduPilot => "GUIDED",
        Autopilot::Px4 => "OFFBOARD",
        Autopilot::Other(_) => return Check::skip("mode", state, "see the link line").with(figures),
    };
    let check = if latest.accepts_commands() {
        Check::ok("mode", format!("{state}: fly commands in {commanding}"))
    } else {
        Check::warn(
            "mode",
            format!("{state}: fly commands only in {commanding}"),
            format!(
                "the pilot selects {commanding} when the hunt should begin (foxhunt never changes the mode itself, \
                 except with --takeoff-m)"
            ),
        )
    };
    check.with(figures)
}

/// The position stream: its rate and its longest silence, against what fly asks for and tolerates.
fn position_line(positions_s: &[f64], span_s: f64) -> Check {
    let fix = "ArduPilot: SRn_POSITION = 10 on that port (fly also asks with SET_MESSAGE_INTERVAL); PX4: mavlink \
               stream -d DEVICE -s GLOBAL_POSITION_INT -r 10; and a position needs a GPS fix (see gps)";
    if positions_s.len() < 2 {
        return Check::fail(
            "position",
            format!(
                "{} GLOBAL_POSITION_INT in {span_s:.1} s: fly has no pose to place observations at",
                positions_s.len()
            ),
            fix,
        )
        .with(serde_json::json!({ "positions": positions_s.len(), "rate_hz": null }));
    }
    let measured_s = positions_s[positions_s.len() - 1] - positions_s[0];
    let rate = rate_hz(positions_s, measured_s);
    let max_gap_s = positions_s.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    let message = format!(
        "GLOBAL_POSITION_INT at {rate:.1} Hz over {measured_s:.1} s ({} fixes), longest gap {:.0} ms",
        positions_s.len(),
        max_gap_s * 1e3
    );
    let figures =
        serde_json::json!({ "positions": positions_s.len(), "rate_hz": rate, "max_gap_s": max_gap_s });
    let check = if max_gap_s >= POSITION_LOST_S {
        Check::fail(
            "position",
            format!("{message}: fly's telemetry-lost failsafe stops at {POSITION_LOST_S} s"),
            fix,
        )
    } else if rate < POSITION_WARN_HZ {
        Check::warn("position", format!("{message}: fly asks for 10 Hz"), fix)
    } else {
        Check::ok("position", message)
    };
    check.with(figures)
}

/// GPS_RAW_INT's fix: fly needs a 3D fix for positions it can trust.
fn gps_line(gps: Option<&foxhunt_vehicle::link::GpsStatus>, link_s: f64) -> Check {
    let Some(g) = gps else {
        return Check::warn(
            "gps",
            format!("no GPS_RAW_INT within {link_s} s (asked for at 1 Hz): the fix type is not checked"),
            "ArduPilot: SRn_EXT_STAT = 1 or more on that port; PX4: mavlink stream -d DEVICE -s GPS_RAW_INT -r 1",
        );
    };
    let satellites =
        g.satellites.map_or_else(|| "satellites unknown".to_string(), |n| format!("{n} satellites"));
    let hdop = g.hdop.map_or_else(|| "HDOP unknown".to_string(), |h| format!("HDOP {h:.1}"));
    let message = format!("{}, {satellites}, {hdop}", fix_name(g.fix_type));
    let figures = serde_json::json!({ "fix_type": g.fix_type, "satellites": g.satellites, "hdop": g.hdop });
    let check = if g.fix_type < FIX_3D {
        Check::fail(
            "gps",
            format!("{message}: fly needs a 3D fix"),
            "wait in open sky for a 3D fix (minutes after a cold start); check the GPS cable and that nothing near it \
             jams it (a USB 3 port, the dongles' own noise)",
        )
    } else if g.satellites.is_some_and(|n| n < MIN_SATELLITES) || g.hdop.is_some_and(|h| h > MAX_HDOP) {
        Check::warn(
            "gps",
            format!("{message}: a weak fix (want {MIN_SATELLITES}+ satellites, HDOP {MAX_HDOP} or less)"),
            "wait for more satellites in open sky before the hunt; the belief is only as good as the positions",
        )
    } else {
        Check::ok("gps", message)
    };
    check.with(figures)
}

/// GPS_FIX_TYPE's names.
fn fix_name(fix_type: u8) -> String {
    match fix_type {
        0 => "no GPS".into(),
        1 => "no fix".into(),
        2 => "2D fix".into(),
        3 => "3D fix".into(),
        4 => "DGPS fix".into(),
        5 => "RTK float".into(),
        6 => "RTK fixed".into(),
        7 => "static fix".into(),
        8 => "PPP fix".into(),
        other => format!("fix type {other}"),
    }
}

/// Events per second in `times_s` over `span_s` (intervals between them; a single event has no rate).
fn rate_hz(times_s: &[f64], span_s: f64) -> f64 {
    if times_s.len() < 2 || span_s <= 0.0 { 0.0 } else { (times_s.len() - 1) as f64 / span_s }
}

#[cfg(test)]
mod tests {
    use super::super::Status;
    use super::*;

    #[test]
    fn the_position_stream_is_judged_by_rate_and_gaps() {
        let at = |hz: f64, n: usize| (0..n).map(|i| i as f64 / hz).collect::<Vec<_>>();
        assert_eq!(position_line(&at(10.0, 51), 5.0).status, Status::Ok);
        assert_eq!(position_line(&at(4.0, 21), 5.0).status, Status::Warn);
        let mut gappy = at(10.0, 20);
        gappy.extend(at(10.0, 20).iter().map(|t| t + 3.2));
        let gap = position_line(&gappy, 5.0);
        assert_eq!(gap.status, Status::Fail);
        assert!(gap.message.contains("longest gap 1300 ms"), "{}", gap.message);
        assert_eq!(position_line(&[1.0], 5.0).status, Status::Fail);
    }

    #[test]
    fn fly_needs_a_3d_fix() {
        let gps = |fix_type, satellites, hdop| foxhunt_vehicle::link::GpsStatus {
            time_s: 0.0,
            fix_type,
            satellites,
            hdop,
        };
        assert_eq!(gps_line(Some(&gps(3, Some(12), Some(0.8))), 5.0).status, Status::Ok);
        let no_fix = gps_line(Some(&gps(1, Some(3), None)), 5.0);
        assert_eq!(no_fix.status, Status::Fail);
        assert!(no_fix.message.starts_with("no fix, 3 satellites, HDOP unknown"), "{}", no_fix.message);
        assert_eq!(gps_line(Some(&gps(3, Some(4), Some(0.9))), 5.0).status, Status::Warn);
        assert_eq!(gps_line(None, 5.0).status, Status::Warn);
    }
}
