//! What happened on the way to the aircraft, as typed events: each failsafe, each change of who is
//! flying, each rejected input. They are printed as they happen and kept for the journal, so a flight
//! can be explained afterwards from its log alone.

use foxhunt_core::Ne;
use serde::{Deserialize, Serialize};

use crate::mode::FlightMode;
use crate::supervisor::{HoldReason, RadioState};

/// One event, stamped on the flight's [`Clock`](crate::Clock).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub time_s: f64,
    #[serde(flatten)]
    pub kind: EventKind,
}

/// The telemetry stream whose silence stopped the commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stream {
    /// GLOBAL_POSITION_INT, ≈10 Hz: silent for more than `position_timeout_s`.
    Position,
    /// HEARTBEAT, 1 Hz: silent for more than `heartbeat_timeout_s`, so the mode is no longer known.
    Heartbeat,
}

/// How the position and attitude streams were asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StreamRequest {
    /// MAV_CMD_SET_MESSAGE_INTERVAL (511) per message, in COMMAND_LONG.
    MessageInterval,
    /// The older REQUEST_DATA_STREAM, for autopilots that did not acknowledge the first or did not
    /// start streaming after it.
    DataStream,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum EventKind {
    /// The link locked onto this autopilot; everything from any other system is rejected from now on.
    VehicleFound {
        system_id: u8,
        component_id: u8,
        mode: FlightMode,
        mavlink_version: u8,
    },
    /// A message from another system id than the locked vehicle's: rejected (logged once per id).
    ForeignSystemRejected {
        system_id: u32,
    },
    StreamsRequested {
        method: StreamRequest,
        rate_hz: f64,
    },
    /// The pilot selected GUIDED / OFFBOARD for the first time: foxhunt commands from now on.
    CommandingStarted {
        mode: FlightMode,
    },
    /// Any mode other than GUIDED / OFFBOARD: the pilot has taken over and foxhunt sends nothing.
    PilotTookOver {
        mode: FlightMode,
    },
    /// GUIDED / OFFBOARD came back after a takeover and `resume_on_guided` is set.
    ResumedCommanding {
        mode: FlightMode,
    },
    /// GUIDED / OFFBOARD came back after a takeover, but `resume_on_guided` is off: still silent.
    ResumeDeclined {
        mode: FlightMode,
    },
    /// Telemetry went silent: foxhunt stops commanding until it returns.
    TelemetryLost {
        stream: Stream,
        silent_s: f64,
    },
    TelemetryRestored,
    /// The radio stalled or heard nothing for `ticks` ticks: holding position, still listening.
    RadioHold {
        radio: RadioState,
        ticks: u32,
    },
    RadioRecovered,
    /// A fix further from the last one than the aircraft can fly: rejected, the pose history
    /// keeps the old one.
    GpsJumpRejected {
        distance_m: f64,
        dt_s: f64,
        speed_mps: f64,
    },
    /// The hunt said stop (a verdict, or a belief it cannot act on): holding position, reporting.
    Holding {
        reason: HoldReason,
    },
    /// The aircraft is outside the fence (wind, GPS): it is commanded back towards the nearest point in.
    OutsideFence {
        pos: Ne,
    },
    BackInsideFence,
    /// Ctrl-C / SIGTERM, or the loop's own end: zero velocity, then silence.
    Shutdown,
}

impl std::fmt::Display for Event {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{:8.2} s] ", self.time_s)?;
        match &self.kind {
            EventKind::VehicleFound { system_id, component_id, mode, mavlink_version } => write!(
                f,
                "vehicle found: system {system_id} component {component_id}, mode {mode}, MAVLink {mavlink_version}"
            ),
            EventKind::ForeignSystemRejected { system_id } => {
                write!(f, "rejecting messages from system {system_id}: not the vehicle foxhunt locked onto")
            }
            EventKind::StreamsRequested { method, rate_hz } => {
                let how = match method {
                    StreamRequest::MessageInterval => "SET_MESSAGE_INTERVAL",
                    StreamRequest::DataStream => "REQUEST_DATA_STREAM",
                };
                write!(f, "requested position and attitude at {rate_hz} Hz by {how}")
            }
            EventKind::CommandingStarted { mode } => write!(f, "{mode}: foxhunt is commanding"),
            EventKind::PilotTookOver { mode } => {
                write!(f, "pilot took over ({mode}): foxhunt stopped commanding, still listening")
            }
            EventKind::ResumedCommanding { mode } => write!(f, "{mode} again: foxhunt resumed commanding"),
            EventKind::ResumeDeclined { mode } => {
                write!(f, "{mode} again, but resume-on-guided is off: foxhunt stays silent")
            }
            EventKind::TelemetryLost { stream, silent_s } => {
                let what = match stream {
                    Stream::Position => "position",
                    Stream::Heartbeat => "heartbeat",
                };
                write!(f, "{what} telemetry lost ({silent_s:.2} s silent): foxhunt stopped commanding")
            }
            EventKind::TelemetryRestored => write!(f, "telemetry restored"),
            EventKind::RadioHold { radio, ticks } => {
                let what = match radio {
                    RadioState::Observation => "observing",
                    RadioState::Stalled => "a radio channel stalled",
                    RadioState::NoSignal => "no signal",
                };
                write!(f, "{what} for {ticks} ticks: holding position, still listening")
            }
            EventKind::RadioRecovered => write!(f, "radio observing again"),
            EventKind::GpsJumpRejected { distance_m, dt_s, speed_mps } => write!(
                f,
                "GPS jump rejected: {distance_m:.1} m in {dt_s:.2} s ({speed_mps:.0} m/s, beyond what the aircraft can fly)"
            ),
            EventKind::Holding { reason } => {
                let why = match reason {
                    HoldReason::Located => "located",
                    HoldReason::Outside => "the transmitter looks outside the search area",
                    HoldReason::Capped => "out of time",
                    HoldReason::DegenerateBelief => "the belief is degenerate",
                };
                write!(f, "holding position: {why}")
            }
            EventKind::OutsideFence { pos } => write!(
                f,
                "outside the fence at ({:.1} N, {:.1} E): commanding back in",
                pos.north_m, pos.east_m
            ),
            EventKind::BackInsideFence => write!(f, "back inside the fence"),
            EventKind::Shutdown => write!(f, "shutting down: zero velocity, then silence"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mode::{Autopilot, arducopter};

    #[test]
    fn events_serialise_flat_with_their_kind_and_print_what_happened() {
        let e = Event {
            time_s: 12.5,
            kind: EventKind::PilotTookOver {
                mode: FlightMode::new(Autopilot::ArduPilot, arducopter::LOITER),
            },
        };
        let json = serde_json::to_value(&e).unwrap();
        assert_eq!(json["event"], "pilot_took_over");
        assert_eq!(json["time_s"], 12.5);
        assert_eq!(json["mode"]["custom_mode"], 5);
        let text = e.to_string();
        assert!(text.contains("LOITER") && text.contains("stopped commanding"), "{text}");
        assert_eq!(serde_json::from_value::<Event>(json).unwrap(), e, "read back from the journal");
        let unit = Event { time_s: 1.0, kind: EventKind::TelemetryRestored };
        assert_eq!(serde_json::from_str::<Event>(&serde_json::to_string(&unit).unwrap()).unwrap(), unit);
    }
}
