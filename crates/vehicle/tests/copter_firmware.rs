//! The simulated ArduCopter's MAVLink behaviour, on simulated time (no sockets): streams and their
//! rates, modes, arming, takeoff, setpoints, RTL and LAND, and garbage in.

use foxhunt_core::{Ne, Pose};
use foxhunt_vehicle::LatLon;
use foxhunt_vehicle::copter::{CopterModel, Firmware, ModelConfig};
use foxhunt_vehicle::mode::arducopter;
use mavlink::dialects::ardupilotmega::{
    COMMAND_LONG_DATA, MavAutopilot, MavCmd, MavFrame, MavMessage, MavModeFlag, MavResult, MavType,
    PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mavlink::{MavHeader, MavlinkVersion, Message};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const DT_S: f64 = 0.02;

fn home() -> LatLon {
    LatLon::new("home", 37.4275, -122.1697).unwrap()
}

/// A firmware on a simulated clock; `run` steps it and collects what it would send.
struct Sim {
    fw: Firmware,
    rng: ChaCha8Rng,
    steps: u32,
    now_s: f64,
}

impl Sim {
    fn new(alt_m: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let model =
            CopterModel::new(ModelConfig::default(), Pose::new(Ne::default(), 0.0), alt_m, &mut rng).unwrap();
        Self { fw: Firmware::new(model, home()), rng, steps: 0, now_s: 0.0 }
    }

    fn send(&mut self, msg: MavMessage) -> Vec<MavMessage> {
        let gcs = MavHeader { system_id: 255, component_id: 190, sequence: 0 };
        self.fw.handle(self.now_s, &gcs, &msg)
    }

    fn command(&mut self, command: MavCmd, params: [f32; 7]) -> MavResult {
        let replies = self.send(command_long(command, params));
        match replies.last() {
            Some(MavMessage::COMMAND_ACK(ack)) => {
                assert_eq!(ack.command, command);
                ack.result
            }
            other => panic!("no COMMAND_ACK for {command:?}: {other:?}"),
        }
    }

    fn run(&mut self, seconds: f64) -> Vec<MavMessage> {
        let mut out = self.fw.telemetry(self.now_s, &mut self.rng);
        for _ in 0..(seconds / DT_S).round() as usize {
            self.fw.step(DT_S, &mut self.rng);
            // Counted, not summed, so the clock lands exactly on each 0.1 s and 1 s boundary.
            self.steps += 1;
            self.now_s = f64::from(self.steps) * DT_S;
            out.extend(self.fw.telemetry(self.now_s, &mut self.rng));
        }
        out
    }

    fn mode(&self) -> u32 {
        self.fw.status().mode.custom_mode
    }

    fn pos(&self) -> Ne {
        self.fw.status().state.pos_ne
    }
}

fn command_long(command: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

fn set_mode(mode: u32) -> [f32; 7] {
    [MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32, mode as f32, 0.0, 0.0, 0.0, 0.0, 0.0]
}

/// Velocity only, yaw rate used, everything else masked out: what foxhunt's link sends.
fn velocity(north_mps: f32, east_mps: f32, yaw_rate_rad_s: f32) -> MavMessage {
    use PositionTargetTypemask as M;
    let mask = M::POSITION_TARGET_TYPEMASK_X_IGNORE
        | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
        | M::POSITION_TARGET_TYPEMASK_Z_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AX_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
        | M::POSITION_TARGET_TYPEMASK_YAW_IGNORE;
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        vx: north_mps,
        vy: east_mps,
        yaw_rate: yaw_rate_rad_s,
        type_mask: mask,
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

fn count(msgs: &[MavMessage], id: u32) -> usize {
    msgs.iter().filter(|m| m.message_id() == id).count()
}

fn heartbeats(msgs: &[MavMessage]) -> Vec<(u32, MavModeFlag)> {
    msgs.iter()
        .filter_map(|m| match m {
            MavMessage::HEARTBEAT(h) => Some((h.custom_mode, h.base_mode)),
            _ => None,
        })
        .collect()
}

#[test]
fn heartbeat_at_1_hz_and_position_attitude_at_10_hz() {
    let mut sim = Sim::new(10.0);
    let msgs = sim.run(10.0);
    // t = 0 and every period after it, up to and including t = 10 s.
    assert_eq!(count(&msgs, 0), 11);
    for id in [30, 32, 33] {
        assert_eq!(count(&msgs, id), 101, "message {id}");
    }
    let MavMessage::HEARTBEAT(h) = &msgs[0] else { panic!("{:?}", msgs[0]) };
    assert_eq!(h.custom_mode, arducopter::GUIDED);
    assert_eq!(h.mavtype, MavType::MAV_TYPE_QUADROTOR);
    assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
    for flag in [
        MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED,
    ] {
        assert!(h.base_mode.contains(flag), "{:?}", h.base_mode);
    }
}

#[test]
#[allow(deprecated)] // GET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM: still what ground stations send
fn set_message_interval_and_request_data_stream_change_the_rates() {
    let mut sim = Sim::new(10.0);
    assert_eq!(
        sim.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [33.0, 500_000.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        sim.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [30.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        sim.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [147.0, 1e5, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_UNSUPPORTED
    );
    let msgs = sim.run(9.98);
    assert_eq!(count(&msgs, 33), 20, "2 Hz");
    assert_eq!(count(&msgs, 30), 0, "off");
    assert_eq!(count(&msgs, 32), 100, "untouched");

    let replies =
        sim.send(command_long(MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL, [33.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
    assert!(
        matches!(&replies[0], MavMessage::MESSAGE_INTERVAL(m) if m.message_id == 33 && m.interval_us == 500_000),
        "{replies:?}"
    );

    // 0 restores the default; REQUEST_DATA_STREAM sets a group (POSITION: 33 and 32) at once.
    sim.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [30.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    #[allow(deprecated)]
    let request =
        MavMessage::REQUEST_DATA_STREAM(mavlink::dialects::ardupilotmega::REQUEST_DATA_STREAM_DATA {
            req_message_rate: 4,
            target_system: 1,
            target_component: 1,
            req_stream_id: mavlink::dialects::ardupilotmega::MavDataStream::MAV_DATA_STREAM_POSITION,
            start_stop: 1,
        });
    assert!(sim.send(request).is_empty(), "ArduPilot does not ack REQUEST_DATA_STREAM");
    let msgs = sim.run(9.98);
    assert_eq!((count(&msgs, 33), count(&msgs, 32), count(&msgs, 30)), (40, 40, 100));

    // A one-off request comes at the next telemetry call.
    sim.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [33.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    sim.run(1.0);
    assert_eq!(
        sim.command(MavCmd::MAV_CMD_REQUEST_MESSAGE, [33.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(count(&sim.run(1.0), 33), 1);
    let replies =
        sim.send(command_long(MavCmd::MAV_CMD_REQUEST_MESSAGE, [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
    assert_eq!(replies.iter().map(|m| m.message_id()).collect::<Vec<_>>(), [148, 77]);
}

#[test]
fn mode_changes_by_command_long_and_set_mode_with_an_immediate_heartbeat() {
    let mut sim = Sim::new(10.0);
    sim.run(0.5);
    assert_eq!(
        sim.command(MavCmd::MAV_CMD_DO_SET_MODE, set_mode(arducopter::LOITER)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let next = sim.run(DT_S);
    assert_eq!(
        heartbeats(&next).first().map(|h| h.0),
        Some(arducopter::LOITER),
        "heartbeat at once: {next:?}"
    );
    // ArduCopter keeps GUIDED_ENABLED in LOITER: the flag says nothing about who flies.
    assert!(heartbeats(&next)[0].1.contains(MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED));

    #[allow(deprecated)]
    let set_mode_msg = |base_mode, custom_mode| {
        MavMessage::SET_MODE(mavlink::dialects::ardupilotmega::SET_MODE_DATA {
            custom_mode,
            target_system: 1,
            base_mode,
        })
    };
    let replies = sim.send(set_mode_msg(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, arducopter::GUIDED));
    assert!(
        matches!(&replies[..], [MavMessage::COMMAND_ACK(a)] if a.result == MavResult::MAV_RESULT_ACCEPTED),
        "{replies:?}"
    );
    assert_eq!(sim.mode(), arducopter::GUIDED);

    // Refused: no CUSTOM_MODE_ENABLED; a mode it does not simulate; a message for another system.
    let replies = sim.send(set_mode_msg(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED, arducopter::LOITER));
    assert!(
        matches!(&replies[..], [MavMessage::COMMAND_ACK(a)] if a.result == MavResult::MAV_RESULT_UNSUPPORTED)
    );
    assert_eq!(
        sim.command(MavCmd::MAV_CMD_DO_SET_MODE, set_mode(arducopter::AUTO)),
        MavResult::MAV_RESULT_UNSUPPORTED
    );
    assert_eq!(
        sim.command(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.5, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_UNSUPPORTED
    );
    let MavMessage::COMMAND_LONG(mut other) =
        command_long(MavCmd::MAV_CMD_DO_SET_MODE, set_mode(arducopter::LAND))
    else {
        unreachable!()
    };
    other.target_system = 2;
    assert!(sim.send(MavMessage::COMMAND_LONG(other)).is_empty());
    assert_eq!(sim.mode(), arducopter::GUIDED);
    assert_eq!(
        sim.command(MavCmd::MAV_CMD_DO_FLIGHTTERMINATION, [0.0; 7]),
        MavResult::MAV_RESULT_UNSUPPORTED
    );
}

#[test]
fn velocity_setpoints_fly_in_guided_only() {
    let mut sim = Sim::new(10.0);
    for _ in 0..15 {
        sim.send(velocity(2.0, -1.0, 0.2));
        sim.run(0.2);
    }
    let s = sim.fw.status().state;
    assert!((s.vel_ne_mps - Ne::new(2.0, -1.0)).norm_m() < 1e-6, "{s:?}");
    assert!((s.yaw_rate_deg_s - 0.2f64.to_degrees()).abs() < 1e-3, "{s:?}");
    // 3 s at 2.24 m/s less the ramp's lag v²/(2a).
    let expected = 5f64.sqrt() * 3.0 - 5.0 / 6.0;
    assert!((s.pos_ne.norm_m() - expected).abs() < 0.05, "{:?} vs {expected}", s.pos_ne);

    // LOITER brakes and holds; setpoints are ignored there, as ArduCopter does.
    sim.command(MavCmd::MAV_CMD_DO_SET_MODE, set_mode(arducopter::LOITER));
    sim.run(3.0);
    let held = sim.pos();
    for _ in 0..10 {
        sim.send(velocity(5.0, 5.0, 0.0));
        sim.run(0.2);
    }
    assert!(sim.pos().distance_m(held) < 0.05, "{:?} vs {held:?}", sim.pos());

    // Back in GUIDED, a single setpoint lasts 3 s, then it stops.
    sim.command(MavCmd::MAV_CMD_DO_SET_MODE, set_mode(arducopter::GUIDED));
    sim.send(velocity(0.0, 3.0, 0.0));
    sim.run(2.9);
    assert!((sim.fw.status().state.vel_ne_mps.east_m - 3.0).abs() < 1e-6);
    sim.run(2.0);
    assert!(sim.fw.status().state.vel_ne_mps.norm_m() < 1e-6);
}

#[test]
fn type_mask_selects_position_or_velocity_and_yaw() {
    let mut sim = Sim::new(10.0);
    use PositionTargetTypemask as M;
    let MavMessage::SET_POSITION_TARGET_LOCAL_NED(mut m) = velocity(0.0, 0.0, 0.0) else { unreachable!() };
    // Position only (velocity, acceleration, yaw rate masked): fly to 20 m north, 5 m east, 12 m up.
    m.type_mask = M::POSITION_TARGET_TYPEMASK_VX_IGNORE
        | M::POSITION_TARGET_TYPEMASK_VY_IGNORE
        | M::POSITION_TARGET_TYPEMASK_VZ_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AX_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
        | M::POSITION_TARGET_TYPEMASK_YAW_IGNORE
        | M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
    (m.x, m.y, m.z) = (20.0, 5.0, -12.0);
    sim.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(m.clone()));
    sim.run(20.0);
    let s = sim.fw.status().state;
    assert!(s.pos_ne.distance_m(Ne::new(20.0, 5.0)) < 0.1 && (s.alt_m - 12.0).abs() < 0.1, "{s:?}");

    // Velocity with a yaw angle: turns to 270° while holding still.
    let mut v = m;
    v.type_mask = M::POSITION_TARGET_TYPEMASK_X_IGNORE
        | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
        | M::POSITION_TARGET_TYPEMASK_Z_IGNORE
        | M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
    (v.vx, v.vy, v.vz, v.yaw) = (0.0, 0.0, 0.0, -std::f32::consts::FRAC_PI_2);
    for _ in 0..15 {
        sim.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(v.clone()));
        sim.run(0.2);
    }
    let s = sim.fw.status().state;
    assert!((s.heading_deg - 270.0).abs() < 0.5, "{s:?}");

    // Other frames, non-finite values and an empty mask change nothing.
    let before = sim.fw.status().state;
    let mut body = v.clone();
    body.coordinate_frame = MavFrame::MAV_FRAME_BODY_FRD;
    body.vx = 5.0;
    let mut nan = v.clone();
    nan.vx = f32::NAN;
    let mut accel_only = v;
    accel_only.type_mask = M::all() - M::POSITION_TARGET_TYPEMASK_AX_IGNORE;
    for msg in [body, nan, accel_only] {
        sim.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(msg));
        sim.run(0.5);
    }
    assert!(sim.pos().distance_m(before.pos_ne) < 0.01, "{:?} vs {:?}", sim.pos(), before.pos_ne);
}

#[test]
fn arm_take_off_in_guided_then_land_disarms() {
    let mut sim = Sim::new(0.0);
    let snap = sim.fw.status();
    assert!(!snap.armed && snap.state.landed && snap.mode.custom_mode == arducopter::STABILIZE);
    let takeoff = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0];
    assert_eq!(sim.command(MavCmd::MAV_CMD_NAV_TAKEOFF, takeoff), MavResult::MAV_RESULT_FAILED, "not GUIDED");
    sim.command(MavCmd::MAV_CMD_DO_SET_MODE, set_mode(arducopter::GUIDED));
    assert_eq!(sim.command(MavCmd::MAV_CMD_NAV_TAKEOFF, takeoff), MavResult::MAV_RESULT_FAILED, "not armed");
    sim.send(velocity(3.0, 0.0, 0.0));
    sim.run(1.0);
    assert_eq!(sim.pos(), Ne::default(), "setpoints do nothing on the ground");
    let arm = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(sim.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm), MavResult::MAV_RESULT_ACCEPTED);
    assert!(heartbeats(&sim.run(DT_S))[0].1.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    assert_eq!(sim.command(MavCmd::MAV_CMD_NAV_TAKEOFF, takeoff), MavResult::MAV_RESULT_ACCEPTED);
    sim.run(12.0);
    let s = sim.fw.status().state;
    assert!(!s.landed && (s.alt_m - 10.0).abs() < 0.1, "{s:?}");
    assert_eq!(
        sim.command(MavCmd::MAV_CMD_NAV_TAKEOFF, takeoff),
        MavResult::MAV_RESULT_FAILED,
        "already flying"
    );
    let disarm = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        sim.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, disarm),
        MavResult::MAV_RESULT_FAILED,
        "in flight"
    );

    assert_eq!(sim.command(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.mode(), arducopter::LAND);
    let msgs = sim.run(25.0);
    let snap = sim.fw.status();
    assert!(snap.state.landed && !snap.armed, "{snap:?}");
    let last = heartbeats(&msgs).last().copied().unwrap();
    assert!(!last.1.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    // LAND is not armable; in GUIDED again it is.
    assert_eq!(sim.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm), MavResult::MAV_RESULT_FAILED);
}

#[test]
fn rtl_climbs_returns_home_and_lands() {
    let mut sim = Sim::new(8.0);
    for _ in 0..50 {
        sim.send(velocity(-4.0, 3.0, 0.0));
        sim.run(0.2);
    }
    assert!(sim.pos().norm_m() > 40.0, "{:?}", sim.pos());
    assert_eq!(sim.command(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 7]), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.mode(), arducopter::RTL);
    sim.run(10.0);
    assert!(sim.fw.status().state.alt_m > 14.0, "climbs to 15 m: {:?}", sim.fw.status().state);
    sim.run(50.0);
    let snap = sim.fw.status();
    assert!(snap.state.landed && !snap.armed, "{snap:?}");
    assert!(snap.state.pos_ne.norm_m() < 1.5, "{:?}", snap.state.pos_ne);
    assert_eq!(snap.mode.custom_mode, arducopter::RTL, "ArduCopter stays in RTL after landing");
}

#[test]
fn global_position_int_is_the_local_position_in_wgs84() {
    let mut sim = Sim::new(10.0);
    for _ in 0..20 {
        sim.send(velocity(3.0, 4.0, 0.0));
        sim.run(0.2);
    }
    let msgs = sim.run(0.2);
    let s = sim.fw.status().state;
    let gpi = msgs.iter().rev().find_map(|m| match m {
        MavMessage::GLOBAL_POSITION_INT(g) => Some(g.clone()),
        _ => None,
    });
    let g = gpi.unwrap();
    let ne = sim.fw.frame().to_ne(LatLon::from_e7("gpi", g.lat, g.lon).unwrap());
    // Reported at most 0.1 s before the last step, at 5 m/s.
    assert!(ne.distance_m(s.pos_ne) < 0.6, "{ne:?} vs {:?}", s.pos_ne);
    assert_eq!((g.vx, g.vy, g.vz, g.relative_alt), (300, 400, 0, 10_000));
    let local = msgs.iter().rev().find_map(|m| match m {
        MavMessage::LOCAL_POSITION_NED(l) => Some(l.clone()),
        _ => None,
    });
    let l = local.unwrap();
    assert!((f64::from(l.x) - ne.north_m).abs() < 0.6 && (l.z + 10.0).abs() < 1e-3, "{l:?}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    /// Whatever payload arrives for the messages it handles, it answers or ignores, never panics, and
    /// keeps flying a finite state.
    #[test]
    fn garbage_payloads_never_panic(
        id in prop::sample::select(vec![0u32, 11, 66, 76, 84, 0xFFFF]),
        payload in prop::collection::vec(any::<u8>(), 0..60),
        v1 in any::<bool>(),
    ) {
        let mut sim = Sim::new(10.0);
        let version = if v1 { MavlinkVersion::V1 } else { MavlinkVersion::V2 };
        if let Ok(msg) = MavMessage::parse(version, id, &payload) {
            sim.send(msg);
        }
        sim.run(0.5);
        let s = sim.fw.status().state;
        prop_assert!(s.pos_ne.norm_m().is_finite() && s.alt_m.is_finite() && s.heading_deg.is_finite(), "{s:?}");
    }
}
