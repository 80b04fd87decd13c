//! ArduCopter's side of the MAVLink conversation, without I/O: which messages it answers and how,
//! which it streams and when, and what its flight modes do with the dynamics model. Time is passed
//! in as seconds since boot; the server (`server`) drives it from a socket and the monotonic clock.
//!
//! What it mirrors of ArduCopter 4.x:
//! - HEARTBEAT as MAV_TYPE_QUADROTOR / MAV_AUTOPILOT_ARDUPILOTMEGA, `custom_mode` = the mode number;
//!   `base_mode` as GCS_MAVLINK_Copter::base_mode() builds it (GUIDED_ENABLED whenever the position
//!   controller is active, so also in LOITER). One more HEARTBEAT at once after a mode or arming change.
//! - Streams GLOBAL_POSITION_INT, ATTITUDE and LOCAL_POSITION_NED (10 Hz by default), set per message
//!   by SET_MESSAGE_INTERVAL or per group by REQUEST_DATA_STREAM; MAV_CMD_REQUEST_MESSAGE for one.
//! - SET_POSITION_TARGET_LOCAL_NED only in GUIDED, armed and airborne; the type mask read the way
//!   ArduCopter reads it (a group counts as ignored only when all three of its bits are set).
//! - Modes STABILIZE, ALT_HOLD (level, no position control), GUIDED, LOITER, POSHOLD, BRAKE (hold),
//!   RTL (climb to 15 m, return, land), LAND; disarms on touchdown in RTL and LAND.

use foxhunt_core::Ne;
use mavlink::MavHeader;
// SET_MODE, REQUEST_DATA_STREAM and a few commands are deprecated in the MAVLink spec but still what
// ArduCopter answers and what MAVProxy, pymavlink and older ground stations send.
#[allow(deprecated)]
use mavlink::dialects::ardupilotmega::{
    ATTITUDE_DATA, AUTOPILOT_VERSION_DATA, COMMAND_ACK_DATA, COMMAND_LONG_DATA, GLOBAL_POSITION_INT_DATA,
    GPS_RAW_INT_DATA, GpsFixType, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA, MESSAGE_INTERVAL_DATA,
    MavAutopilot, MavCmd, MavDataStream, MavFrame, MavMessage, MavModeFlag, MavProtocolCapability, MavResult,
    MavState, MavType, PositionTargetTypemask, REQUEST_DATA_STREAM_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
    SYSTEM_TIME_DATA,
};
use rand::Rng;
use tracing::{debug, info, warn};

use super::model::{CopterModel, CopterState, GRAVITY_MPS2, VelocityCommand, YawCommand};
use crate::geodesy::{LatLon, LocalFrame};
use crate::mode::{Autopilot, FlightMode, arducopter};

/// The simulated autopilot's MAVLink address (ArduPilot's defaults: SYSID_THISMAV 1,
/// MAV_COMP_ID_AUTOPILOT1).
pub const SYSTEM_ID: u8 = 1;
pub const COMPONENT_ID: u8 = 1;

/// RTL climbs to this height before returning, if below it (ArduCopter's RTL_ALT, 15 m).
const RTL_ALT_M: f64 = 15.0;
/// RTL starts its descent this close to home, once nearly stopped.
const RTL_ARRIVED_M: f64 = 1.0;
const RTL_ARRIVED_MPS: f64 = 0.5;
/// Force-disarm magic number (param2 of MAV_CMD_COMPONENT_ARM_DISARM).
const FORCE_DISARM: f32 = 21196.0;

const AUTOPILOT_VERSION_ID: f32 = 148.0;

/// The messages it streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Telemetry {
    Heartbeat,
    GlobalPositionInt,
    Attitude,
    LocalPositionNed,
    /// GPS_RAW_INT: a steady 3D fix (what `foxhunt doctor` reads for the GPS line).
    GpsRawInt,
    /// SYSTEM_TIME: this machine's UTC, as ArduPilot sends its GPS time.
    SystemTime,
}

impl Telemetry {
    const ALL: [Telemetry; 6] = [
        Telemetry::Heartbeat,
        Telemetry::GlobalPositionInt,
        Telemetry::Attitude,
        Telemetry::LocalPositionNed,
        Telemetry::GpsRawInt,
        Telemetry::SystemTime,
    ];

    fn msg_id(self) -> u32 {
        match self {
            Telemetry::Heartbeat => 0,
            Telemetry::SystemTime => 2,
            Telemetry::GpsRawInt => 24,
            Telemetry::Attitude => 30,
            Telemetry::LocalPositionNed => 32,
            Telemetry::GlobalPositionInt => 33,
        }
    }

    fn default_interval_s(self) -> f64 {
        match self {
            Telemetry::Heartbeat | Telemetry::GpsRawInt | Telemetry::SystemTime => 1.0,
            _ => 0.1,
        }
    }
}

/// The autopilot as a caller (a test, the server) sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CopterStatus {
    pub state: CopterState,
    pub mode: FlightMode,
    pub armed: bool,
}

/// One periodic message: its interval (None: off) and when it is next due.
#[derive(Debug, Clone, Copy)]
struct Stream {
    kind: Telemetry,
    interval_s: Option<f64>,
    next_due_s: f64,
    /// Asked for once by MAV_CMD_REQUEST_MESSAGE: sent at the next telemetry call.
    requested: bool,
}

impl Stream {
    fn new(kind: Telemetry) -> Self {
        Self { kind, interval_s: Some(kind.default_interval_s()), next_due_s: 0.0, requested: false }
    }

    fn set_interval(&mut self, now_s: f64, interval_s: Option<f64>) {
        self.interval_s = interval_s;
        self.next_due_s = now_s;
    }

    /// Whether it is due at `now_s`; if so, schedules the next one (dropping missed ones, not bursting).
    fn take_due(&mut self, now_s: f64) -> bool {
        let periodic = match self.interval_s {
            Some(interval_s) if now_s >= self.next_due_s => {
                self.next_due_s += interval_s;
                if self.next_due_s <= now_s {
                    self.next_due_s = now_s + interval_s;
                }
                true
            }
            _ => false,
        };
        let requested = std::mem::take(&mut self.requested);
        periodic || requested
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum RtlPhase {
    Return,
    Land,
}

/// The simulated ArduCopter.
#[derive(Debug, Clone)]
pub struct Firmware {
    model: CopterModel,
    frame: LocalFrame,
    custom_mode: u32,
    armed: bool,
    rtl: RtlPhase,
    streams: [Stream; 6],
}

impl Firmware {
    /// An autopilot flying `model` with home at `home`, the origin of the model's frame. Airborne it
    /// starts armed in GUIDED (as if the pilot had taken off and handed over); landed, disarmed in
    /// STABILIZE, as ArduCopter boots.
    pub fn new(model: CopterModel, home: LatLon) -> Self {
        let airborne = !model.true_state().landed;
        Self {
            model,
            frame: LocalFrame::new(home, Ne::default()),
            custom_mode: if airborne { arducopter::GUIDED } else { arducopter::STABILIZE },
            armed: airborne,
            rtl: RtlPhase::Return,
            streams: Telemetry::ALL.map(Stream::new),
        }
    }

    pub fn status(&self) -> CopterStatus {
        CopterStatus {
            state: self.model.true_state(),
            mode: FlightMode::new(Autopilot::ArduPilot, self.custom_mode),
            armed: self.armed,
        }
    }

    pub fn frame(&self) -> &LocalFrame {
        &self.frame
    }

    /// Handles one message from `from`; returns the replies (acks, requested messages).
    #[allow(deprecated)]
    pub fn handle(&mut self, now_s: f64, from: &MavHeader, msg: &MavMessage) -> Vec<MavMessage> {
        let mut out = Vec::new();
        match msg {
            MavMessage::HEARTBEAT(_) => {}
            MavMessage::SET_MODE(m) if for_us(m.target_system, None) => {
                // ArduPilot acks SET_MODE as if it were MAV_CMD_DO_SET_MODE.
                let result = self.set_mode_command(f32::from(m.base_mode.bits()), m.custom_mode as f32);
                out.push(ack(MavCmd::MAV_CMD_DO_SET_MODE, result));
            }
            MavMessage::COMMAND_LONG(m) if for_us(m.target_system, Some(m.target_component)) => {
                let result = self.command(now_s, m, &mut out);
                out.push(ack(m.command, result));
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)
                if for_us(m.target_system, Some(m.target_component)) =>
            {
                self.position_target(m);
            }
            MavMessage::REQUEST_DATA_STREAM(m) if for_us(m.target_system, Some(m.target_component)) => {
                self.request_data_stream(now_s, m);
            }
            other => debug!(
                sysid = from.system_id,
                compid = from.component_id,
                "sim-vehicle: {} not for this autopilot or not simulated; ignored",
                message_name(other)
            ),
        }
        out
    }

    /// Advances the flight by `dt_s`: the dynamics, then what the mode does with the result.
    pub fn step(&mut self, dt_s: f64, rng: &mut impl Rng) {
        self.model.step(dt_s, rng);
        let s = self.model.true_state();
        if self.custom_mode == arducopter::RTL && self.rtl == RtlPhase::Return {
            let home = Ne::default();
            if s.pos_ne.distance_m(home) < RTL_ARRIVED_M && s.vel_ne_mps.norm_m() < RTL_ARRIVED_MPS {
                info!("sim-vehicle: RTL home, landing");
                self.rtl = RtlPhase::Land;
                self.model.land();
            }
        }
        let landing = matches!(self.custom_mode, arducopter::LAND | arducopter::RTL);
        if self.armed && landing && s.landed {
            info!("sim-vehicle: landed, disarmed");
            self.set_armed(false);
        }
    }

    /// The periodic messages due at `now_s` (and any asked for once), GPS fixes drawn from `rng`.
    pub fn telemetry(&mut self, now_s: f64, rng: &mut impl Rng) -> Vec<MavMessage> {
        let due: Vec<Telemetry> =
            self.streams.iter_mut().filter_map(|s| s.take_due(now_s).then_some(s.kind)).collect();
        if due.is_empty() {
            return Vec::new();
        }
        let fix = self.model.reported_fix(rng);
        let state = self.model.true_state();
        let time_boot_ms = (now_s * 1e3) as u32;
        due.into_iter()
            .map(|kind| match kind {
                Telemetry::Heartbeat => self.heartbeat(),
                Telemetry::GlobalPositionInt => {
                    let (lat, lon) = self.frame.to_lat_lon(fix.pos_ne).to_e7();
                    let alt_mm = (fix.alt_m * 1e3).round() as i32;
                    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                        time_boot_ms,
                        lat,
                        lon,
                        // Home is taken to be at sea level.
                        alt: alt_mm,
                        relative_alt: alt_mm,
                        vx: cm_per_s(fix.vel_ne_mps.north_m),
                        vy: cm_per_s(fix.vel_ne_mps.east_m),
                        vz: cm_per_s(-fix.climb_mps),
                        hdg: ((fix.heading_deg * 100.0).round() as u16) % 36000,
                    })
                }
                Telemetry::Attitude => {
                    let forward = state.tilt_accel_ne_mps2.dot(Ne::unit(state.heading_deg));
                    let right = state.tilt_accel_ne_mps2.dot(Ne::unit(state.heading_deg + 90.0));
                    MavMessage::ATTITUDE(ATTITUDE_DATA {
                        time_boot_ms,
                        // Leaning right accelerates right (roll > 0); nose down accelerates forward.
                        roll: (right / GRAVITY_MPS2).atan() as f32,
                        pitch: (-forward / GRAVITY_MPS2).atan() as f32,
                        yaw: foxhunt_core::geometry::wrap_180(state.heading_deg).to_radians() as f32,
                        rollspeed: 0.0,
                        pitchspeed: 0.0,
                        yawspeed: state.yaw_rate_deg_s.to_radians() as f32,
                    })
                }
                Telemetry::GpsRawInt => {
                    let (lat, lon) = self.frame.to_lat_lon(fix.pos_ne).to_e7();
                    MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
                        time_usec: u64::from(time_boot_ms) * 1000,
                        lat,
                        lon,
                        alt: (fix.alt_m * 1e3).round() as i32,
                        // HDOP 0.8 and 12 satellites: a good fix in open sky.
                        eph: 80,
                        epv: 120,
                        vel: u16::MAX,
                        cog: u16::MAX,
                        fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
                        satellites_visible: 12,
                    })
                }
                Telemetry::SystemTime => MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
                    time_unix_usec: std::time::SystemTime::now()
                        .duration_since(std::time::UNIX_EPOCH)
                        .map_or(0, |d| d.as_micros() as u64),
                    time_boot_ms,
                }),
                Telemetry::LocalPositionNed => MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                    time_boot_ms,
                    x: fix.pos_ne.north_m as f32,
                    y: fix.pos_ne.east_m as f32,
                    z: -fix.alt_m as f32,
                    vx: fix.vel_ne_mps.north_m as f32,
                    vy: fix.vel_ne_mps.east_m as f32,
                    vz: -fix.climb_mps as f32,
                }),
            })
            .collect()
    }

    fn heartbeat(&self) -> MavMessage {
        let mut base_mode = MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if self.position_control_active() {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
        }
        if self.armed {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: self.custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode,
            system_status: if self.armed { MavState::MAV_STATE_ACTIVE } else { MavState::MAV_STATE_STANDBY },
            mavlink_version: 3,
        })
    }

    fn position_control_active(&self) -> bool {
        !matches!(self.custom_mode, arducopter::STABILIZE | arducopter::ALT_HOLD)
    }

    /// Sends a HEARTBEAT at the next telemetry call, so a ground station sees a change at once.
    fn heartbeat_now(&mut self) {
        // `streams` holds the kinds in `Telemetry::ALL` order, so a kind's index is its discriminant.
        self.streams[Telemetry::Heartbeat as usize].requested = true;
    }

    fn set_armed(&mut self, armed: bool) {
        if self.armed != armed {
            self.armed = armed;
            self.heartbeat_now();
        }
    }

    #[allow(deprecated)]
    fn command(&mut self, now_s: f64, m: &COMMAND_LONG_DATA, out: &mut Vec<MavMessage>) -> MavResult {
        match m.command {
            MavCmd::MAV_CMD_DO_SET_MODE => self.set_mode_command(m.param1, m.param2),
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => self.enter_mode(arducopter::RTL),
            MavCmd::MAV_CMD_NAV_LAND => self.enter_mode(arducopter::LAND),
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => self.arm_disarm(m.param1, m.param2),
            MavCmd::MAV_CMD_NAV_TAKEOFF => self.takeoff(m.param7),
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => self.set_message_interval(now_s, m.param1, m.param2),
            MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                let interval_us = match self.stream_mut(m.param1) {
                    Some(s) => s.interval_s.map_or(-1, |i| (i * 1e6).round() as i32),
                    // MAVLink: 0 means the message is not available.
                    None => 0,
                };
                out.push(MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                    interval_us,
                    message_id: m.param1 as u16,
                }));
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE if m.param1 == AUTOPILOT_VERSION_ID => {
                out.push(autopilot_version());
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => match self.stream_mut(m.param1) {
                Some(s) => {
                    s.requested = true;
                    MavResult::MAV_RESULT_ACCEPTED
                }
                None => MavResult::MAV_RESULT_UNSUPPORTED,
            },
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                out.push(autopilot_version());
                MavResult::MAV_RESULT_ACCEPTED
            }
            other => {
                debug!("sim-vehicle: command {other:?} not simulated");
                MavResult::MAV_RESULT_UNSUPPORTED
            }
        }
    }

    /// DO_SET_MODE / SET_MODE: `base_mode` must carry CUSTOM_MODE_ENABLED, as ArduPilot requires.
    fn set_mode_command(&mut self, base_mode: f32, custom_mode: f32) -> MavResult {
        let custom = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits();
        if !(base_mode.is_finite() && (base_mode as u8) & custom != 0) {
            warn!("sim-vehicle: mode change with base_mode {base_mode} lacks CUSTOM_MODE_ENABLED; refused");
            return MavResult::MAV_RESULT_UNSUPPORTED;
        }
        if !(custom_mode.is_finite() && custom_mode >= 0.0 && custom_mode.fract() == 0.0) {
            warn!("sim-vehicle: custom mode {custom_mode} is not a mode number; refused");
            return MavResult::MAV_RESULT_UNSUPPORTED;
        }
        self.enter_mode(custom_mode as u32)
    }

    fn enter_mode(&mut self, mode: u32) -> MavResult {
        let name = FlightMode::new(Autopilot::ArduPilot, mode);
        if mode == self.custom_mode {
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        let landed = self.model.true_state().landed;
        match mode {
            arducopter::GUIDED | arducopter::LOITER | arducopter::POSHOLD | arducopter::BRAKE => {
                self.model.hold_position();
            }
            arducopter::STABILIZE | arducopter::ALT_HOLD => self.model.level(),
            arducopter::LAND => self.model.land(),
            // Landed, RTL has nowhere to go: it stays down (and disarms).
            arducopter::RTL if landed => self.model.land(),
            arducopter::RTL => {
                let alt_m = self.model.true_state().alt_m.max(RTL_ALT_M);
                if self.model.fly_to(Ne::default(), alt_m).is_err() {
                    return MavResult::MAV_RESULT_FAILED;
                }
                self.rtl = RtlPhase::Return;
            }
            _ => {
                warn!("sim-vehicle: mode {name} is not simulated; refused");
                return MavResult::MAV_RESULT_UNSUPPORTED;
            }
        }
        info!("sim-vehicle: mode {} -> {name}", FlightMode::new(Autopilot::ArduPilot, self.custom_mode));
        self.custom_mode = mode;
        self.heartbeat_now();
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn arm_disarm(&mut self, arm: f32, force: f32) -> MavResult {
        let landed = self.model.true_state().landed;
        if arm == 1.0 {
            let armable = matches!(
                self.custom_mode,
                arducopter::STABILIZE
                    | arducopter::ALT_HOLD
                    | arducopter::GUIDED
                    | arducopter::LOITER
                    | arducopter::POSHOLD
            );
            if !armable && !self.armed {
                warn!("sim-vehicle: mode {} not armable", self.status().mode);
                return MavResult::MAV_RESULT_FAILED;
            }
            self.set_armed(true);
            MavResult::MAV_RESULT_ACCEPTED
        } else if arm == 0.0 {
            if !landed {
                // Cutting the motors in flight is a crash, which this model does not fly.
                let reason =
                    if force == FORCE_DISARM { "forced disarm in flight is not simulated" } else { "flying" };
                warn!("sim-vehicle: disarm refused: {reason}");
                return MavResult::MAV_RESULT_FAILED;
            }
            self.set_armed(false);
            MavResult::MAV_RESULT_ACCEPTED
        } else {
            MavResult::MAV_RESULT_DENIED
        }
    }

    fn takeoff(&mut self, alt_m: f32) -> MavResult {
        let s = self.model.true_state();
        if self.custom_mode != arducopter::GUIDED || !self.armed || !s.landed {
            warn!("sim-vehicle: takeoff needs GUIDED, armed and on the ground");
            return MavResult::MAV_RESULT_FAILED;
        }
        if !(alt_m.is_finite() && alt_m > 0.0) {
            return MavResult::MAV_RESULT_DENIED;
        }
        match self.model.fly_to(s.pos_ne, f64::from(alt_m)) {
            Ok(()) => MavResult::MAV_RESULT_ACCEPTED,
            Err(_) => MavResult::MAV_RESULT_DENIED,
        }
    }

    fn stream_mut(&mut self, msg_id: f32) -> Option<&mut Stream> {
        self.streams.iter_mut().find(|s| s.kind.msg_id() as f32 == msg_id)
    }

    fn set_message_interval(&mut self, now_s: f64, msg_id: f32, interval_us: f32) -> MavResult {
        let Some(stream) = self.stream_mut(msg_id) else {
            debug!("sim-vehicle: SET_MESSAGE_INTERVAL for message {msg_id}, which it does not send");
            return MavResult::MAV_RESULT_UNSUPPORTED;
        };
        let interval_s = if interval_us == -1.0 {
            None
        } else if interval_us == 0.0 {
            Some(stream.kind.default_interval_s())
        } else if interval_us.is_finite() && interval_us > 0.0 {
            Some(f64::from(interval_us) * 1e-6)
        } else {
            return MavResult::MAV_RESULT_DENIED;
        };
        stream.set_interval(now_s, interval_s);
        MavResult::MAV_RESULT_ACCEPTED
    }

    #[allow(deprecated)]
    fn request_data_stream(&mut self, now_s: f64, m: &REQUEST_DATA_STREAM_DATA) {
        use Telemetry::{Attitude, GlobalPositionInt, LocalPositionNed};
        let kinds: &[Telemetry] = match m.req_stream_id {
            MavDataStream::MAV_DATA_STREAM_ALL => &[GlobalPositionInt, LocalPositionNed, Attitude],
            MavDataStream::MAV_DATA_STREAM_POSITION => &[GlobalPositionInt, LocalPositionNed],
            MavDataStream::MAV_DATA_STREAM_EXTRA1 => &[Attitude],
            _ => &[],
        };
        let interval_s =
            (m.start_stop != 0 && m.req_message_rate > 0).then(|| 1.0 / f64::from(m.req_message_rate));
        for stream in self.streams.iter_mut().filter(|s| kinds.contains(&s.kind)) {
            stream.set_interval(now_s, interval_s);
        }
    }

    fn position_target(&mut self, m: &SET_POSITION_TARGET_LOCAL_NED_DATA) {
        if self.custom_mode != arducopter::GUIDED {
            debug!("sim-vehicle: position target ignored outside GUIDED");
            return;
        }
        if !self.armed || self.model.true_state().landed {
            debug!("sim-vehicle: position target ignored on the ground (arm and take off first)");
            return;
        }
        if m.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED {
            warn!(
                "sim-vehicle: position target in {:?} ignored: only MAV_FRAME_LOCAL_NED is simulated",
                m.coordinate_frame
            );
            return;
        }
        let mask = m.type_mask;
        let all = |bits: PositionTargetTypemask| mask.contains(bits);
        let position_ignored = all(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Y_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Z_IGNORE);
        let velocity_ignored = all(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VX_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VY_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VZ_IGNORE);
        let yaw = if !mask.contains(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE) {
            YawCommand::Heading { heading_deg: f64::from(m.yaw).to_degrees() }
        } else if !mask.contains(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE) {
            YawCommand::Rate { yaw_rate_deg_s: f64::from(m.yaw_rate).to_degrees() }
        } else {
            YawCommand::Hold
        };
        let result = if !position_ignored {
            // Position (with or without velocity feed-forward): fly there; NED z is down.
            self.model.fly_to(Ne::new(f64::from(m.x), f64::from(m.y)), -f64::from(m.z))
        } else if !velocity_ignored {
            self.model.set_velocity_command(VelocityCommand {
                velocity_ne_mps: Ne::new(f64::from(m.vx), f64::from(m.vy)),
                climb_mps: -f64::from(m.vz),
                yaw,
            })
        } else {
            warn!(
                "sim-vehicle: position target with type mask {:#06x} has neither position nor velocity; ignored",
                mask.bits()
            );
            Ok(())
        };
        if let Err(e) = result {
            warn!("sim-vehicle: position target refused: {e}");
        }
    }
}

fn for_us(target_system: u8, target_component: Option<u8>) -> bool {
    (target_system == 0 || target_system == SYSTEM_ID)
        && target_component.is_none_or(|c| c == 0 || c == COMPONENT_ID)
}

fn ack(command: MavCmd, result: MavResult) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA { command, result })
}

fn cm_per_s(mps: f64) -> i16 {
    (mps * 100.0).round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

fn autopilot_version() -> MavMessage {
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
        ..AUTOPILOT_VERSION_DATA::default()
    })
}

fn message_name(msg: &MavMessage) -> &'static str {
    use mavlink::Message;
    msg.message_name()
}
