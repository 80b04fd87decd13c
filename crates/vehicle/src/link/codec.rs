//! MAVLink messages in and out, without I/O: the telemetry foxhunt reads, decoded into its own
//! units, and the messages it sends, built field by field.

use foxhunt_core::Action;
use foxhunt_core::geometry::wrap_360;
use mavlink::dialects::ardupilotmega::{
    COMMAND_LONG_DATA, GPS_RAW_INT_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavFrame, MavMessage,
    MavModeFlag, MavState, MavType, PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA,
    SYSTEM_TIME_DATA,
};

use serde::{Deserialize, Serialize};

use crate::geodesy::LatLon;
use crate::mode::{Autopilot, FlightMode};

/// A HEARTBEAT from the locked autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Heartbeat {
    pub time_s: f64,
    pub mode: FlightMode,
    /// From `base_mode`'s MAV_MODE_FLAG_SAFETY_ARMED (the mode itself is never judged from base_mode).
    pub armed: bool,
}

/// A GLOBAL_POSITION_INT.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionFix {
    /// When it arrived, on the link's clock.
    pub time_s: f64,
    /// The vehicle's own timestamp.
    pub time_boot_ms: u32,
    pub lat_lon: LatLon,
    pub alt_msl_m: f64,
    /// Above home.
    pub relative_alt_m: f64,
    /// `hdg`, when the autopilot knows it.
    pub heading_deg: Option<f64>,
}

/// An ATTITUDE's yaw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Attitude {
    pub time_s: f64,
    pub time_boot_ms: u32,
    pub yaw_deg: f64,
}

/// A LOCAL_POSITION_NED: the autopilot's own local frame (its EKF origin), not foxhunt's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocalPosition {
    pub time_s: f64,
    pub time_boot_ms: u32,
    pub north_m: f64,
    pub east_m: f64,
    pub down_m: f64,
}

/// A GPS_RAW_INT: the receiver's fix as the autopilot reports it. Kept in the [`Snapshot`]
/// (`foxhunt doctor` reads it); the flight itself goes by GLOBAL_POSITION_INT.
///
/// [`Snapshot`]: super::Snapshot
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GpsStatus {
    /// When it arrived, on the link's clock.
    pub time_s: f64,
    /// GPS_FIX_TYPE: 0 no GPS, 1 no fix, 2 2D, 3 3D, 4 DGPS, 5 RTK float, 6 RTK fixed, 7 static, 8 PPP.
    pub fix_type: u8,
    /// Satellites visible; `None` when the autopilot does not know (255).
    pub satellites: Option<u8>,
    /// Horizontal dilution of precision; `None` when unknown (65535).
    pub hdop: Option<f64>,
}

/// A SYSTEM_TIME: the autopilot's UTC (from its GPS), to check the companion computer's clock by.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SystemTime {
    /// When it arrived, on the link's clock.
    pub time_s: f64,
    /// Microseconds since the Unix epoch; 0 while the autopilot has no UTC yet (no GPS time).
    pub unix_time_us: u64,
}

pub(crate) fn gps_status(time_s: f64, g: &GPS_RAW_INT_DATA) -> GpsStatus {
    GpsStatus {
        time_s,
        fix_type: g.fix_type as u32 as u8,
        satellites: (g.satellites_visible != u8::MAX).then_some(g.satellites_visible),
        hdop: (g.eph != u16::MAX).then(|| f64::from(g.eph) * 0.01),
    }
}

pub(crate) fn system_time(time_s: f64, t: &SYSTEM_TIME_DATA) -> SystemTime {
    SystemTime { time_s, unix_time_us: t.time_unix_usec }
}

/// Telemetry from the locked vehicle, as subscribers receive it. Serialised with its kind as a tag
/// (`{"kind": "position", "time_s": …}`), one self-describing record per message for the journal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Telemetry {
    Heartbeat(Heartbeat),
    Position(PositionFix),
    Attitude(Attitude),
    LocalPosition(LocalPosition),
}

/// Why a message that parsed was still refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(crate) enum Refused {
    #[error("GLOBAL_POSITION_INT at 0,0: the autopilot has no position yet")]
    NoFix,
    #[error(transparent)]
    Position(#[from] crate::geodesy::GeodesyError),
    #[error("{0} carries a non-finite value")]
    NotFinite(&'static str),
}

/// The telemetry in `msg`, `Ok(None)` for messages foxhunt does not read.
pub(crate) fn decode(time_s: f64, msg: &MavMessage) -> Result<Option<Telemetry>, Refused> {
    Ok(Some(match msg {
        MavMessage::HEARTBEAT(hb) => Telemetry::Heartbeat(Heartbeat {
            time_s,
            mode: FlightMode::new(Autopilot::from_mav_autopilot(hb.autopilot as u32 as u8), hb.custom_mode),
            armed: hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
        }),
        MavMessage::GLOBAL_POSITION_INT(p) => {
            if p.lat == 0 && p.lon == 0 {
                return Err(Refused::NoFix);
            }
            Telemetry::Position(PositionFix {
                time_s,
                time_boot_ms: p.time_boot_ms,
                lat_lon: LatLon::from_e7("GLOBAL_POSITION_INT", p.lat, p.lon)?,
                alt_msl_m: f64::from(p.alt) * 1e-3,
                relative_alt_m: f64::from(p.relative_alt) * 1e-3,
                heading_deg: (p.hdg != u16::MAX).then(|| wrap_360(f64::from(p.hdg) * 0.01)),
            })
        }
        MavMessage::ATTITUDE(a) => {
            if !a.yaw.is_finite() {
                return Err(Refused::NotFinite("ATTITUDE"));
            }
            Telemetry::Attitude(Attitude {
                time_s,
                time_boot_ms: a.time_boot_ms,
                yaw_deg: wrap_360(f64::from(a.yaw).to_degrees()),
            })
        }
        MavMessage::LOCAL_POSITION_NED(l) => {
            if ![l.x, l.y, l.z].iter().all(|v| v.is_finite()) {
                return Err(Refused::NotFinite("LOCAL_POSITION_NED"));
            }
            Telemetry::LocalPosition(LocalPosition {
                time_s,
                time_boot_ms: l.time_boot_ms,
                north_m: f64::from(l.x),
                east_m: f64::from(l.y),
                down_m: f64::from(l.z),
            })
        }
        _ => return Ok(None),
    }))
}

/// Our own HEARTBEAT: an onboard controller, not an autopilot, so that no ground station or
/// autopilot takes foxhunt for a vehicle or for the pilot's GCS.
pub(crate) fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// Velocity north/east, zero vertical velocity and a yaw rate; position, acceleration and yaw
/// masked out.
pub(crate) const SETPOINT_TYPE_MASK: PositionTargetTypemask =
    PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE
        .union(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Y_IGNORE)
        .union(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Z_IGNORE)
        .union(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AX_IGNORE)
        .union(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AY_IGNORE)
        .union(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AZ_IGNORE)
        .union(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE);

/// SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED. Yaw rate: positive turns clockwise seen
/// from above in both conventions (heading and NED yaw both increase).
pub(crate) fn setpoint(target: (u8, u8), time_boot_ms: u32, action: &Action) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        vx: action.velocity_mps.north_m as f32,
        vy: action.velocity_mps.east_m as f32,
        vz: 0.0,
        yaw_rate: action.yaw_rate_deg_s.to_radians() as f32,
        type_mask: SETPOINT_TYPE_MASK,
        target_system: target.0,
        target_component: target.1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

pub(crate) fn command_long(
    target: (u8, u8),
    command: MavCmd,
    params: [f32; 7],
    confirmation: u8,
) -> MavMessage {
    let [param1, param2, param3, param4, param5, param6, param7] = params;
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1,
        param2,
        param3,
        param4,
        param5,
        param6,
        param7,
        command,
        target_system: target.0,
        target_component: target.1,
        confirmation,
    })
}

/// MAV_CMD_SET_MESSAGE_INTERVAL's parameters: message id, interval in µs.
pub(crate) fn message_interval_params(message_id: u32, rate_hz: f64) -> [f32; 7] {
    [message_id as f32, (1e6 / rate_hz) as f32, 0.0, 0.0, 0.0, 0.0, 0.0]
}

/// REQUEST_DATA_STREAM for MAV_DATA_STREAM_POSITION (GLOBAL_POSITION_INT, LOCAL_POSITION_NED) and
/// MAV_DATA_STREAM_EXTRA1 (ATTITUDE). The definitions deprecate it for SET_MESSAGE_INTERVAL, but it
/// remains the only request some firmware and forwarders honour: it is the fallback.
#[allow(deprecated)]
pub(crate) fn request_data_streams(target: (u8, u8), rate_hz: f64) -> Vec<MavMessage> {
    use mavlink::dialects::ardupilotmega::{MavDataStream, REQUEST_DATA_STREAM_DATA};
    [MavDataStream::MAV_DATA_STREAM_POSITION, MavDataStream::MAV_DATA_STREAM_EXTRA1]
        .into_iter()
        .map(|req_stream_id| {
            MavMessage::REQUEST_DATA_STREAM(REQUEST_DATA_STREAM_DATA {
                req_message_rate: rate_hz.round().clamp(1.0, f64::from(u16::MAX)) as u16,
                target_system: target.0,
                target_component: target.1,
                req_stream_id,
                start_stop: 1,
            })
        })
        .collect()
}

/// MAV_CMD_DO_SET_MODE's parameters for `mode`: ArduPilot takes its mode number, PX4 its main and
/// sub mode, both with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED. `None` for an autopilot foxhunt does not
/// know how to command.
pub(crate) fn set_mode_params(mode: FlightMode) -> Option<[f32; 7]> {
    let custom = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32;
    match mode.autopilot {
        Autopilot::ArduPilot => Some([custom, mode.custom_mode as f32, 0.0, 0.0, 0.0, 0.0, 0.0]),
        Autopilot::Px4 => {
            let main = ((mode.custom_mode >> 16) & 0xff) as f32;
            let sub = ((mode.custom_mode >> 24) & 0xff) as f32;
            Some([custom, main, sub, 0.0, 0.0, 0.0, 0.0])
        }
        Autopilot::Other(_) => None,
    }
}

/// MAV_CMD_NAV_TAKEOFF to `altitude_m` above home. ArduPilot reads param7 as relative altitude in
/// GUIDED; PX4 reads it as AMSL, so it gets home's AMSL altitude added (`home_amsl_m`, from the
/// latest GLOBAL_POSITION_INT: alt − relative_alt). NaN means "current" to PX4.
pub(crate) fn takeoff_params(autopilot: Autopilot, altitude_m: f64, home_amsl_m: f64) -> [f32; 7] {
    match autopilot {
        Autopilot::Px4 => {
            [f32::NAN, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, (home_amsl_m + altitude_m) as f32]
        }
        _ => [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, altitude_m as f32],
    }
}

/// MAV_CMD_NAV_LAND where the aircraft is: ArduPilot reads zero latitude/longitude as "here", PX4
/// reads NaN so.
pub(crate) fn land_params(autopilot: Autopilot) -> [f32; 7] {
    match autopilot {
        Autopilot::Px4 => [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, f32::NAN],
        _ => [0.0; 7],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mode::{arducopter, px4};
    use foxhunt_core::Ne;
    use mavlink::dialects::ardupilotmega::{ATTITUDE_DATA, GLOBAL_POSITION_INT_DATA};

    #[test]
    fn setpoints_carry_velocity_and_yaw_rate_and_mask_the_rest() {
        let action = Action { velocity_mps: Ne::new(3.0, -4.0), yaw_rate_deg_s: 90.0 };
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) = setpoint((1, 1), 1234, &action) else { panic!() };
        assert_eq!((m.vx, m.vy, m.vz), (3.0, -4.0, 0.0));
        assert!((m.yaw_rate - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(m.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
        // 0b0000_0101_1100_0111: x y z, ax ay az and yaw ignored; vx vy vz and yaw rate used.
        assert_eq!(m.type_mask.bits(), 0x05c7);
        assert_eq!((m.target_system, m.target_component, m.time_boot_ms), (1, 1, 1234));
    }

    #[test]
    fn telemetry_decodes_into_foxhunt_units() {
        let p = GLOBAL_POSITION_INT_DATA {
            time_boot_ms: 77,
            lat: 374_275_000,
            lon: -1_221_697_000,
            alt: 30_500,
            relative_alt: 10_250,
            hdg: 35_950,
            ..Default::default()
        };
        let Some(Telemetry::Position(fix)) =
            decode(2.0, &MavMessage::GLOBAL_POSITION_INT(p.clone())).unwrap()
        else {
            panic!()
        };
        assert_eq!(fix.lat_lon.to_e7(), (374_275_000, -1_221_697_000));
        assert!((fix.relative_alt_m - 10.25).abs() < 1e-9 && (fix.alt_msl_m - 30.5).abs() < 1e-9);
        assert!((fix.heading_deg.unwrap() - 359.5).abs() < 1e-9);
        let unknown = GLOBAL_POSITION_INT_DATA { hdg: u16::MAX, ..p.clone() };
        let Some(Telemetry::Position(fix)) = decode(2.0, &MavMessage::GLOBAL_POSITION_INT(unknown)).unwrap()
        else {
            panic!()
        };
        assert_eq!(fix.heading_deg, None);
        let nowhere = GLOBAL_POSITION_INT_DATA { lat: 0, lon: 0, ..p.clone() };
        assert_eq!(decode(2.0, &MavMessage::GLOBAL_POSITION_INT(nowhere)), Err(Refused::NoFix));
        let off_earth = GLOBAL_POSITION_INT_DATA { lat: 950_000_000, ..p };
        assert!(matches!(
            decode(2.0, &MavMessage::GLOBAL_POSITION_INT(off_earth)),
            Err(Refused::Position(_))
        ));
        let a = ATTITUDE_DATA { yaw: -std::f32::consts::FRAC_PI_2, ..Default::default() };
        let Some(Telemetry::Attitude(a)) = decode(1.0, &MavMessage::ATTITUDE(a)).unwrap() else { panic!() };
        assert!((a.yaw_deg - 270.0).abs() < 1e-4);
        let nan = ATTITUDE_DATA { yaw: f32::NAN, ..Default::default() };
        assert!(decode(1.0, &MavMessage::ATTITUDE(nan)).is_err());
    }

    #[test]
    fn gps_and_system_time_keep_unknowns_as_none() {
        use mavlink::dialects::ardupilotmega::GpsFixType;
        let g = GPS_RAW_INT_DATA {
            fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
            satellites_visible: 11,
            eph: 87,
            ..Default::default()
        };
        let s = gps_status(1.5, &g);
        assert_eq!((s.fix_type, s.satellites), (3, Some(11)));
        assert!((s.hdop.unwrap() - 0.87).abs() < 1e-12);
        let unknown = GPS_RAW_INT_DATA { satellites_visible: u8::MAX, eph: u16::MAX, ..g };
        assert_eq!((gps_status(1.5, &unknown).satellites, gps_status(1.5, &unknown).hdop), (None, None));
        let t = SYSTEM_TIME_DATA { time_unix_usec: 1_790_000_000_000_000, time_boot_ms: 5 };
        assert_eq!(system_time(2.0, &t), SystemTime { time_s: 2.0, unix_time_us: 1_790_000_000_000_000 });
    }

    #[test]
    fn mode_commands_speak_each_autopilots_numbers() {
        let loiter = FlightMode::new(Autopilot::ArduPilot, arducopter::LOITER);
        assert_eq!(set_mode_params(loiter).unwrap()[..3], [1.0, 5.0, 0.0]);
        let auto_loiter = FlightMode::new(Autopilot::Px4, px4::custom_mode(px4::AUTO, px4::AUTO_LOITER));
        assert_eq!(set_mode_params(auto_loiter).unwrap()[..3], [1.0, 4.0, 3.0]);
        assert_eq!(set_mode_params(FlightMode::new(Autopilot::Other(0), 4)), None);
        assert_eq!(takeoff_params(Autopilot::ArduPilot, 10.0, 500.0)[6], 10.0);
        assert_eq!(takeoff_params(Autopilot::Px4, 10.0, 500.0)[6], 510.0);
        assert_eq!(message_interval_params(33, 10.0)[..2], [33.0, 100_000.0]);
    }
}
