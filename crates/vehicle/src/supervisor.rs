//! Who may fly the aircraft, and what foxhunt sends at any moment: the failsafe and authority state
//! machine. Pure: inputs are stamped with seconds on the flight's monotonic clock by the caller.
//!
//! Rules:
//! - foxhunt never arms, takes off, lands or changes mode on its own (those are explicit calls on the
//!   [`Link`](crate::Link), for `--takeoff-m` and `--on-done`).
//! - It commands only while the autopilot reports ArduPilot GUIDED or PX4 OFFBOARD in HEARTBEAT
//!   `custom_mode`. Any other mode means the pilot took over: it sends nothing, says so, keeps
//!   listening, and resumes when GUIDED/OFFBOARD comes back (unless `resume_on_guided` is off).
//! - Telemetry is judged on the ≈10 Hz position stream (more than `position_timeout_s` without a fix
//!   is a loss), and on heartbeats, which carry the mode: if either is stale, it sends nothing until
//!   both are back.
//! - A radio channel stalled or no signal for `radio_hold_ticks` ticks: hold position (zero
//!   velocity) and keep listening. A verdict or a degenerate belief from the hunt: hold and report.
//! - Shutdown (Ctrl-C / SIGTERM): zero velocity for `shutdown_hold_s`, then nothing.
//! - Every velocity that goes out passes the [`FenceGuard`] against the latest accepted fix.
//!
//! # PX4's OFFBOARD keepalive
//!
//! PX4 refuses a switch into OFFBOARD unless offboard setpoints are already arriving (at 2 Hz or
//! more, the last within about half a second). A foxhunt that stayed silent outside OFFBOARD could
//! therefore never be handed the aircraft: the pilot's switch would bounce. So for PX4 only
//! (`px4_offboard_keepalive`, on by default), while the aircraft is not in OFFBOARD and foxhunt may
//! still be given authority (waiting for the first handover, or after a takeover with
//! `resume_on_guided` on), it streams ZERO-velocity, zero-yaw-rate setpoints at the streamer's rate
//! ([`Output::Keepalive`]). PX4 ignores them in every other mode; on entering OFFBOARD the aircraft
//! hovers until the next tick (100 ms) sends the real command, and before the hunt's first decision
//! it keeps hovering on them rather than fall silent and trip PX4's offboard-loss failsafe. Never for
//! ArduPilot, which takes setpoints in GUIDED only and needs none to enter it. The keepalive stops
//! after a takeover when `resume_on_guided` is off (foxhunt will never command again), after a
//! shutdown, and whenever telemetry is lost (as every other setpoint does). It is never anything but
//! zero: a non-zero velocity goes out only in GUIDED / OFFBOARD (property-tested below).

use foxhunt_core::error::positive;
use foxhunt_core::{Action, ConfigError, Ne};
use serde::{Deserialize, Serialize};

use crate::event::{Event, EventKind, Stream};
use crate::fence_guard::FenceGuard;
use crate::mode::{Autopilot, FlightMode};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SupervisorConfig {
    /// Resume commanding when the pilot selects GUIDED / OFFBOARD again after a takeover.
    pub resume_on_guided: bool,
    /// Longer than this without a position fix is a telemetry loss (the stream runs at ≈10 Hz).
    pub position_timeout_s: f64,
    /// Longer than this without a heartbeat (1 Hz) and the mode is no longer known.
    pub heartbeat_timeout_s: f64,
    /// This many ticks in a row of a stalled radio or no signal, and the aircraft holds position.
    pub radio_hold_ticks: u32,
    /// After a shutdown, zero velocity is streamed this long before falling silent.
    pub shutdown_hold_s: f64,
    /// PX4 only: stream zero-velocity setpoints outside OFFBOARD while foxhunt may be handed the
    /// aircraft, so that PX4 accepts the pilot's switch into OFFBOARD (see the module docs).
    pub px4_offboard_keepalive: bool,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            resume_on_guided: true,
            position_timeout_s: 1.0,
            heartbeat_timeout_s: 3.0,
            radio_hold_ticks: 3,
            shutdown_hold_s: 1.0,
            px4_offboard_keepalive: true,
        }
    }
}

impl SupervisorConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("position-timeout-s", self.position_timeout_s)?;
        positive("heartbeat-timeout-s", self.heartbeat_timeout_s)?;
        positive("shutdown-hold-s", self.shutdown_hold_s)?;
        if self.radio_hold_ticks == 0 {
            return Err(ConfigError::new("radio-hold-ticks", "at least 1 tick", 0));
        }
        Ok(())
    }
}

/// The radio's state this tick, as the observer reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RadioState {
    /// A usable observation.
    Observation,
    /// A channel delivered no samples in time.
    Stalled,
    /// Both channels ran, but nothing was heard above the noise.
    NoSignal,
}

/// Why the hunt asks to hold instead of moving.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HoldReason {
    /// Verdict: the transmitter is located.
    Located,
    /// Verdict: the transmitter is most likely outside the search area; report, do not claim a
    /// location.
    Outside,
    /// Verdict: the time or step budget ran out.
    Capped,
    /// The belief collapsed (an observation contradicting it everywhere): hold rather than act on it.
    DegenerateBelief,
}

/// What the hunt wants this measurement period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Plan {
    Command(Action),
    Hold(HoldReason),
}

/// Why nothing is sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Silence {
    /// Not GUIDED / OFFBOARD (the pilot has it, or has not handed over yet), or no heartbeat yet.
    NoAuthority,
    /// Position or heartbeat telemetry is stale, or there has been no fix yet.
    TelemetryLost,
    /// The hunt has not decided anything yet.
    NoPlan,
    /// Shut down: the zero-velocity hold is over.
    Finished,
}

/// What to send now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Output {
    /// This setpoint, already through the fence guard.
    Velocity(Action),
    /// PX4 outside OFFBOARD: a zero-velocity setpoint, so that the pilot can select OFFBOARD.
    Keepalive,
    Silent(Silence),
}

impl Output {
    /// The setpoint to send, if any.
    pub fn setpoint(&self) -> Option<Action> {
        match *self {
            Output::Velocity(action) => Some(action),
            Output::Keepalive => Some(HOLD),
            Output::Silent(_) => None,
        }
    }
}

/// Zero velocity, zero yaw rate.
const HOLD: Action = Action { velocity_mps: Ne { north_m: 0.0, east_m: 0.0 }, yaw_rate_deg_s: 0.0 };

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Authority {
    /// No GUIDED / OFFBOARD seen yet.
    Waiting,
    Commanding,
    /// The pilot took over; GUIDED / OFFBOARD again resumes.
    PilotHasControl,
    /// The pilot took over and `resume_on_guided` is off: never again this flight.
    Relinquished,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Freshness {
    NotYet,
    Fresh,
    Lost,
}

/// The state machine. Feed it with `on_*`, ask it with [`Supervisor::output`] before every send.
#[derive(Debug, Clone)]
pub struct Supervisor {
    config: SupervisorConfig,
    fence: FenceGuard,
    authority: Authority,
    accepting: bool,
    /// From the latest heartbeat.
    autopilot: Option<Autopilot>,
    last_heartbeat_s: Option<f64>,
    last_fix: Option<(f64, Ne)>,
    freshness: Freshness,
    radio_bad_ticks: u32,
    radio_hold: Option<RadioState>,
    plan: Option<Plan>,
    outside: bool,
    shutdown_at_s: Option<f64>,
}

impl Supervisor {
    pub fn new(config: SupervisorConfig, fence: FenceGuard) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            fence,
            authority: Authority::Waiting,
            accepting: false,
            autopilot: None,
            last_heartbeat_s: None,
            last_fix: None,
            freshness: Freshness::NotYet,
            radio_bad_ticks: 0,
            radio_hold: None,
            plan: None,
            outside: false,
            shutdown_at_s: None,
        })
    }

    pub fn fence(&self) -> &FenceGuard {
        &self.fence
    }

    /// A HEARTBEAT from the locked autopilot.
    pub fn on_heartbeat(&mut self, time_s: f64, mode: FlightMode) -> Vec<Event> {
        self.last_heartbeat_s = Some(time_s);
        self.autopilot = Some(mode.autopilot);
        let accepts = mode.accepts_commands();
        let newly_selected = accepts && !self.accepting;
        self.accepting = accepts;
        let kind = match (self.authority, accepts) {
            (Authority::Waiting, true) => {
                self.authority = Authority::Commanding;
                Some(EventKind::CommandingStarted { mode })
            }
            (Authority::Commanding, false) => {
                self.authority = if self.config.resume_on_guided {
                    Authority::PilotHasControl
                } else {
                    Authority::Relinquished
                };
                Some(EventKind::PilotTookOver { mode })
            }
            (Authority::PilotHasControl, true) => {
                self.authority = Authority::Commanding;
                Some(EventKind::ResumedCommanding { mode })
            }
            (Authority::Relinquished, true) if newly_selected => Some(EventKind::ResumeDeclined { mode }),
            _ => None,
        };
        kind.map(|kind| Event { time_s, kind }).into_iter().collect()
    }

    /// An accepted position fix (GPS jumps are rejected before they get here).
    pub fn on_fix(&mut self, time_s: f64, pos: Ne) -> Vec<Event> {
        self.last_fix = Some((time_s, pos));
        let outside = !self.fence.fence().contains(pos);
        let kind = match (self.outside, outside) {
            (false, true) => Some(EventKind::OutsideFence { pos }),
            (true, false) => Some(EventKind::BackInsideFence),
            _ => None,
        };
        self.outside = outside;
        kind.map(|kind| Event { time_s, kind }).into_iter().collect()
    }

    /// The radio's state this measurement tick.
    pub fn on_radio(&mut self, time_s: f64, radio: RadioState) -> Vec<Event> {
        let kind = match radio {
            RadioState::Observation => {
                self.radio_bad_ticks = 0;
                self.radio_hold.take().map(|_| EventKind::RadioRecovered)
            }
            bad => {
                self.radio_bad_ticks = self.radio_bad_ticks.saturating_add(1);
                let hold_now = self.radio_bad_ticks >= self.config.radio_hold_ticks;
                let was_holding = self.radio_hold.is_some();
                if hold_now {
                    self.radio_hold = Some(bad);
                }
                (hold_now && !was_holding)
                    .then_some(EventKind::RadioHold { radio: bad, ticks: self.radio_bad_ticks })
            }
        };
        kind.map(|kind| Event { time_s, kind }).into_iter().collect()
    }

    /// The hunt's decision this measurement period; it stands until the next.
    pub fn on_plan(&mut self, time_s: f64, plan: Plan) -> Vec<Event> {
        let kind = match plan {
            Plan::Hold(reason) if self.plan != Some(plan) => Some(EventKind::Holding { reason }),
            _ => None,
        };
        self.plan = Some(plan);
        kind.map(|kind| Event { time_s, kind }).into_iter().collect()
    }

    /// Ctrl-C / SIGTERM or the loop's end.
    pub fn on_shutdown(&mut self, time_s: f64) -> Vec<Event> {
        if self.shutdown_at_s.is_some() {
            return Vec::new();
        }
        self.shutdown_at_s = Some(time_s);
        vec![Event { time_s, kind: EventKind::Shutdown }]
    }

    /// The latest accepted fix: when it arrived and where it put the aircraft. Every velocity that
    /// goes out was fenced against it.
    pub fn last_fix(&self) -> Option<(f64, Ne)> {
        self.last_fix
    }

    /// After a shutdown, once its zero-velocity hold is over.
    pub fn is_finished(&self, time_s: f64) -> bool {
        self.shutdown_at_s.is_some_and(|t0| time_s - t0 >= self.config.shutdown_hold_s)
    }

    /// What to send at `time_s`, and the events the passing of time caused (telemetry lost or back).
    pub fn output(&mut self, time_s: f64) -> (Output, Vec<Event>) {
        let events = self.check_freshness(time_s);
        (self.decide(time_s), events)
    }

    fn decide(&self, time_s: f64) -> Output {
        if self.is_finished(time_s) {
            return Output::Silent(Silence::Finished);
        }
        if self.authority != Authority::Commanding {
            let may_be_handed_over =
                matches!(self.authority, Authority::Waiting | Authority::PilotHasControl);
            return if may_be_handed_over && self.px4_keepalive() {
                Output::Keepalive
            } else {
                Output::Silent(Silence::NoAuthority)
            };
        }
        let Some((_, pos)) = self.last_fix.filter(|_| self.freshness == Freshness::Fresh) else {
            return Output::Silent(Silence::TelemetryLost);
        };
        let wanted = if self.shutdown_at_s.is_some() || self.radio_hold.is_some() {
            HOLD
        } else {
            match self.plan {
                // PX4 in OFFBOARD before the hunt's first decision: keep it hovering.
                None if self.px4_keepalive() => HOLD,
                None => return Output::Silent(Silence::NoPlan),
                Some(Plan::Hold(_)) => HOLD,
                Some(Plan::Command(action)) => action,
            }
        };
        let yaw_rate_deg_s = if wanted.yaw_rate_deg_s.is_finite() { wanted.yaw_rate_deg_s } else { 0.0 };
        Output::Velocity(Action { velocity_mps: self.fence.guard(pos, wanted.velocity_mps), yaw_rate_deg_s })
    }

    /// Whether a PX4 keepalive may go out now, authority aside: PX4, enabled, fresh telemetry, no
    /// shutdown.
    fn px4_keepalive(&self) -> bool {
        self.config.px4_offboard_keepalive
            && self.autopilot == Some(Autopilot::Px4)
            && self.freshness == Freshness::Fresh
            && self.shutdown_at_s.is_none()
    }

    /// The first stale stream at `time_s`, with how long it has been silent.
    fn stale(&self, time_s: f64) -> Option<(Stream, f64)> {
        let silent = |last: Option<f64>| last.map_or(f64::INFINITY, |t| time_s - t);
        let position_s = silent(self.last_fix.map(|(t, _)| t));
        let heartbeat_s = silent(self.last_heartbeat_s);
        if position_s.is_nan() || position_s > self.config.position_timeout_s {
            Some((Stream::Position, position_s))
        } else if heartbeat_s.is_nan() || heartbeat_s > self.config.heartbeat_timeout_s {
            Some((Stream::Heartbeat, heartbeat_s))
        } else {
            None
        }
    }

    fn check_freshness(&mut self, time_s: f64) -> Vec<Event> {
        let stale = self.stale(time_s);
        let (next, kind) = match (self.freshness, stale) {
            (Freshness::Fresh, Some((stream, silent_s))) => {
                (Freshness::Lost, Some(EventKind::TelemetryLost { stream, silent_s }))
            }
            (Freshness::Lost, None) => (Freshness::Fresh, Some(EventKind::TelemetryRestored)),
            (Freshness::NotYet, None) => (Freshness::Fresh, None),
            (state, _) => (state, None),
        };
        self.freshness = next;
        kind.map(|kind| Event { time_s, kind }).into_iter().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fence_guard::FenceConfig;
    use crate::mode::{Autopilot, arducopter, px4};
    use foxhunt_core::Geofence;
    use proptest::prelude::*;

    const GUIDED: FlightMode =
        FlightMode { autopilot: Autopilot::ArduPilot, custom_mode: arducopter::GUIDED };
    const LOITER: FlightMode =
        FlightMode { autopilot: Autopilot::ArduPilot, custom_mode: arducopter::LOITER };
    const OFFBOARD: FlightMode =
        FlightMode { autopilot: Autopilot::Px4, custom_mode: px4::custom_mode(px4::OFFBOARD, 0) };
    const POSCTL: FlightMode =
        FlightMode { autopilot: Autopilot::Px4, custom_mode: px4::custom_mode(px4::POSCTL, 0) };

    fn fence() -> FenceGuard {
        FenceGuard::new(Geofence::new(Ne::new(0.0, 0.0), Ne::new(200.0, 200.0)), &FenceConfig::default())
            .unwrap()
    }

    fn supervisor(config: SupervisorConfig) -> Supervisor {
        Supervisor::new(config, fence()).unwrap()
    }

    fn east(speed_mps: f64) -> Action {
        Action { velocity_mps: Ne::new(0.0, speed_mps), yaw_rate_deg_s: 10.0 }
    }

    fn kinds(events: Vec<Event>) -> Vec<EventKind> {
        events.into_iter().map(|e| e.kind).collect()
    }

    /// GUIDED with fresh telemetry and a plan: the plan goes out.
    fn commanding() -> Supervisor {
        let mut s = supervisor(SupervisorConfig::default());
        assert_eq!(kinds(s.on_heartbeat(0.0, GUIDED)), vec![EventKind::CommandingStarted { mode: GUIDED }]);
        s.on_fix(0.0, Ne::new(100.0, 100.0));
        s.on_plan(0.0, Plan::Command(east(5.0)));
        assert_eq!(s.output(0.05).0, Output::Velocity(east(5.0)));
        s
    }

    #[test]
    fn silent_until_guided_telemetry_and_a_plan() {
        let mut s = supervisor(SupervisorConfig::default());
        assert_eq!(s.output(0.0).0, Output::Silent(Silence::NoAuthority));
        s.on_heartbeat(0.0, LOITER);
        s.on_fix(0.0, Ne::new(100.0, 100.0));
        s.on_plan(0.0, Plan::Command(east(5.0)));
        assert_eq!(s.output(0.1).0, Output::Silent(Silence::NoAuthority), "LOITER before GUIDED");
        s.on_heartbeat(0.2, GUIDED);
        assert_eq!(s.output(0.3).0, Output::Velocity(east(5.0)));
        let mut s = supervisor(SupervisorConfig::default());
        s.on_heartbeat(0.0, GUIDED);
        assert_eq!(s.output(0.1).0, Output::Silent(Silence::TelemetryLost), "no fix yet");
        s.on_fix(0.1, Ne::new(100.0, 100.0));
        assert_eq!(s.output(0.2).0, Output::Silent(Silence::NoPlan));
    }

    #[test]
    fn a_takeover_silences_at_once_and_guided_resumes() {
        let mut s = commanding();
        assert_eq!(kinds(s.on_heartbeat(1.0, LOITER)), vec![EventKind::PilotTookOver { mode: LOITER }]);
        assert_eq!(s.output(1.0).0, Output::Silent(Silence::NoAuthority));
        s.on_fix(1.05, Ne::new(100.0, 100.0));
        assert!(s.on_heartbeat(2.0, LOITER).is_empty(), "said once");
        assert_eq!(kinds(s.on_heartbeat(3.0, GUIDED)), vec![EventKind::ResumedCommanding { mode: GUIDED }]);
        s.on_fix(3.0, Ne::new(100.0, 100.0));
        assert_eq!(s.output(3.05).0, Output::Velocity(east(5.0)));
    }

    #[test]
    fn without_resume_on_guided_a_takeover_is_for_good() {
        let mut s = supervisor(SupervisorConfig { resume_on_guided: false, ..Default::default() });
        s.on_heartbeat(0.0, GUIDED);
        s.on_fix(0.0, Ne::new(100.0, 100.0));
        s.on_plan(0.0, Plan::Command(east(5.0)));
        s.on_heartbeat(1.0, LOITER);
        assert_eq!(kinds(s.on_heartbeat(2.0, GUIDED)), vec![EventKind::ResumeDeclined { mode: GUIDED }]);
        assert!(s.on_heartbeat(2.5, GUIDED).is_empty());
        s.on_fix(2.5, Ne::new(100.0, 100.0));
        assert_eq!(s.output(2.6).0, Output::Silent(Silence::NoAuthority));
    }

    #[test]
    fn px4_offboard_is_commanded_and_position_control_is_a_takeover() {
        let mut s = supervisor(SupervisorConfig::default());
        s.on_heartbeat(0.0, OFFBOARD);
        s.on_fix(0.0, Ne::new(100.0, 100.0));
        s.on_plan(0.0, Plan::Command(east(5.0)));
        assert!(matches!(s.output(0.1).0, Output::Velocity(_)));
        assert_eq!(kinds(s.on_heartbeat(0.2, POSCTL)), vec![EventKind::PilotTookOver { mode: POSCTL }]);
        assert_eq!(s.output(0.2).0, Output::Keepalive, "no command: only PX4's zero keepalive");
    }

    #[test]
    fn position_silence_over_a_second_stops_commands_until_fixes_return() {
        let mut s = commanding();
        s.on_heartbeat(0.9, GUIDED);
        assert!(matches!(s.output(1.0).0, Output::Velocity(_)), "1.0 s since the fix: not yet lost");
        let (out, events) = s.output(1.01);
        assert_eq!(out, Output::Silent(Silence::TelemetryLost));
        assert!(matches!(kinds(events)[..], [EventKind::TelemetryLost { stream: Stream::Position, .. }]));
        assert!(s.output(1.5).1.is_empty(), "said once");
        s.on_fix(1.6, Ne::new(100.0, 100.0));
        let (out, events) = s.output(1.65);
        assert_eq!(kinds(events), vec![EventKind::TelemetryRestored]);
        assert_eq!(out, Output::Velocity(east(5.0)));
    }

    #[test]
    fn heartbeat_silence_stops_commands_too() {
        let mut s = commanding();
        for i in 1..=35 {
            let t = f64::from(i) * 0.1;
            s.on_fix(t, Ne::new(100.0, 100.0));
            let (out, events) = s.output(t);
            if t <= 3.0 + 1e-9 {
                assert!(matches!(out, Output::Velocity(_)), "{t}");
            } else {
                assert_eq!(out, Output::Silent(Silence::TelemetryLost), "{t}");
                if !events.is_empty() {
                    assert!(matches!(
                        kinds(events)[..],
                        [EventKind::TelemetryLost { stream: Stream::Heartbeat, .. }]
                    ));
                }
            }
        }
    }

    #[test]
    fn radio_trouble_for_n_ticks_holds_position_then_resumes() {
        let mut s = commanding();
        let zero = Action { velocity_mps: Ne::default(), yaw_rate_deg_s: 0.0 };
        assert!(s.on_radio(0.1, RadioState::NoSignal).is_empty());
        assert!(s.on_radio(0.2, RadioState::Stalled).is_empty());
        assert_eq!(s.output(0.25).0, Output::Velocity(east(5.0)), "two ticks are not yet a hold");
        assert_eq!(
            kinds(s.on_radio(0.3, RadioState::NoSignal)),
            vec![EventKind::RadioHold { radio: RadioState::NoSignal, ticks: 3 }]
        );
        assert_eq!(s.output(0.35).0, Output::Velocity(zero));
        assert!(s.on_radio(0.4, RadioState::NoSignal).is_empty());
        assert_eq!(kinds(s.on_radio(0.5, RadioState::Observation)), vec![EventKind::RadioRecovered]);
        assert_eq!(s.output(0.55).0, Output::Velocity(east(5.0)));
    }

    #[test]
    fn verdicts_and_degenerate_beliefs_hold_and_report_once() {
        let mut s = commanding();
        let zero = Action { velocity_mps: Ne::default(), yaw_rate_deg_s: 0.0 };
        for reason in [HoldReason::Outside, HoldReason::DegenerateBelief, HoldReason::Located] {
            assert_eq!(kinds(s.on_plan(0.1, Plan::Hold(reason))), vec![EventKind::Holding { reason }]);
            assert!(s.on_plan(0.2, Plan::Hold(reason)).is_empty());
            assert_eq!(s.output(0.3).0, Output::Velocity(zero));
        }
    }

    #[test]
    fn shutdown_streams_zero_then_falls_silent() {
        let mut s = commanding();
        assert_eq!(kinds(s.on_shutdown(0.5)), vec![EventKind::Shutdown]);
        assert!(s.on_shutdown(0.6).is_empty());
        s.on_fix(0.9, Ne::new(100.0, 100.0));
        s.on_heartbeat(0.9, GUIDED);
        let zero = Action { velocity_mps: Ne::default(), yaw_rate_deg_s: 0.0 };
        assert_eq!(s.output(1.0).0, Output::Velocity(zero));
        assert!(!s.is_finished(1.4));
        assert!(s.is_finished(1.5));
        assert_eq!(s.output(1.5).0, Output::Silent(Silence::Finished));
    }

    #[test]
    fn outside_the_fence_it_is_sent_back_and_says_so() {
        let mut s = commanding();
        assert_eq!(
            kinds(s.on_fix(0.1, Ne::new(250.0, 100.0))),
            vec![EventKind::OutsideFence { pos: Ne::new(250.0, 100.0) }]
        );
        let Output::Velocity(a) = s.output(0.15).0 else { panic!("silent") };
        assert!(a.velocity_mps.north_m < -2.9 && a.velocity_mps.east_m.abs() < 1e-9, "{a:?}");
        assert!(s.on_fix(0.2, Ne::new(249.0, 100.0)).is_empty());
        assert_eq!(kinds(s.on_fix(0.3, Ne::new(219.0, 100.0))), vec![EventKind::BackInsideFence]);
        assert!(s.fence().fence().contains(Ne::new(219.0, 100.0)));
    }

    #[test]
    fn px4_gets_zero_setpoints_outside_offboard_so_the_pilot_can_hand_over() {
        let mut s = supervisor(SupervisorConfig::default());
        s.on_heartbeat(0.0, POSCTL);
        assert_eq!(s.output(0.0).0, Output::Silent(Silence::NoAuthority), "no fix yet");
        s.on_fix(0.05, Ne::new(100.0, 100.0));
        assert_eq!(s.output(0.1).0, Output::Keepalive, "before the hunt's first decision too");
        assert_eq!(
            Output::Keepalive.setpoint(),
            Some(Action { velocity_mps: Ne::default(), yaw_rate_deg_s: 0.0 })
        );
        s.on_plan(0.2, Plan::Command(east(5.0)));
        assert_eq!(s.output(0.25).0, Output::Keepalive, "the plan waits for OFFBOARD");
        assert_eq!(
            kinds(s.on_heartbeat(0.3, OFFBOARD)),
            vec![EventKind::CommandingStarted { mode: OFFBOARD }]
        );
        assert_eq!(s.output(0.35).0, Output::Velocity(east(5.0)));
        // A takeover with resume on: the keepalive again, so that OFFBOARD can be selected again.
        s.on_heartbeat(0.5, POSCTL);
        assert_eq!(s.output(0.55).0, Output::Keepalive);
        // Telemetry lost: nothing at all.
        s.on_heartbeat(1.5, POSCTL);
        assert_eq!(s.output(1.6).0, Output::Silent(Silence::NoAuthority), "no fix for 1.55 s");
        s.on_fix(1.7, Ne::new(100.0, 100.0));
        assert_eq!(s.output(1.75).0, Output::Keepalive, "telemetry back");
        // Shutdown: nothing at all.
        s.on_shutdown(1.8);
        assert_eq!(s.output(1.85).0, Output::Silent(Silence::NoAuthority));
    }

    #[test]
    fn px4_in_offboard_before_the_first_decision_hovers_instead_of_falling_silent() {
        let mut s = supervisor(SupervisorConfig::default());
        s.on_heartbeat(0.0, OFFBOARD);
        s.on_fix(0.0, Ne::new(100.0, 100.0));
        assert_eq!(
            s.output(0.1).0,
            Output::Velocity(Action { velocity_mps: Ne::default(), yaw_rate_deg_s: 0.0 })
        );
        let mut s = supervisor(SupervisorConfig { px4_offboard_keepalive: false, ..Default::default() });
        s.on_heartbeat(0.0, OFFBOARD);
        s.on_fix(0.0, Ne::new(100.0, 100.0));
        assert_eq!(s.output(0.1).0, Output::Silent(Silence::NoPlan));
    }

    #[test]
    fn no_keepalive_for_ardupilot_when_switched_off_or_after_a_final_takeover() {
        let fix = |s: &mut Supervisor, t| s.on_fix(t, Ne::new(100.0, 100.0));
        let mut s = supervisor(SupervisorConfig::default());
        s.on_heartbeat(0.0, LOITER);
        fix(&mut s, 0.0);
        s.on_plan(0.0, Plan::Command(east(5.0)));
        assert_eq!(s.output(0.1).0, Output::Silent(Silence::NoAuthority), "ArduPilot LOITER");
        let mut s = supervisor(SupervisorConfig { px4_offboard_keepalive: false, ..Default::default() });
        s.on_heartbeat(0.0, POSCTL);
        fix(&mut s, 0.0);
        assert_eq!(s.output(0.1).0, Output::Silent(Silence::NoAuthority), "switched off");
        let mut s = supervisor(SupervisorConfig { resume_on_guided: false, ..Default::default() });
        s.on_heartbeat(0.0, POSCTL);
        fix(&mut s, 0.0);
        assert_eq!(s.output(0.1).0, Output::Keepalive, "the first handover is still to come");
        s.on_heartbeat(0.2, OFFBOARD);
        s.on_plan(0.2, Plan::Command(east(5.0)));
        assert_eq!(s.output(0.3).0, Output::Velocity(east(5.0)));
        s.on_heartbeat(0.4, POSCTL);
        assert_eq!(s.output(0.5).0, Output::Silent(Silence::NoAuthority), "taken over for good");
    }

    #[derive(Debug, Clone)]
    enum Input {
        Heartbeat(FlightMode),
        Fix(Ne),
        Radio(RadioState),
        Plan(Plan),
        Shutdown,
        Tick,
    }

    fn input() -> impl Strategy<Value = (f64, Input)> {
        let mode = prop_oneof![
            Just(GUIDED),
            Just(LOITER),
            Just(OFFBOARD),
            Just(POSCTL),
            (0u32..30).prop_map(|m| FlightMode::new(Autopilot::ArduPilot, m)),
            (0u8..10).prop_map(|m| FlightMode::new(Autopilot::Px4, px4::custom_mode(m, 0))),
        ];
        let radio =
            prop_oneof![Just(RadioState::Observation), Just(RadioState::Stalled), Just(RadioState::NoSignal)];
        let plan = prop_oneof![
            (-15.0..15.0f64, -15.0..15.0f64, -30.0..30.0f64).prop_map(|(n, e, y)| Plan::Command(Action {
                velocity_mps: Ne::new(n, e),
                yaw_rate_deg_s: y
            })),
            Just(Plan::Hold(HoldReason::Located)),
            Just(Plan::Hold(HoldReason::DegenerateBelief)),
        ];
        let what = prop_oneof![
            3 => mode.prop_map(Input::Heartbeat),
            6 => (-80.0..280.0f64, -80.0..280.0f64).prop_map(|(n, e)| Input::Fix(Ne::new(n, e))),
            2 => radio.prop_map(Input::Radio),
            2 => plan.prop_map(Input::Plan),
            1 => Just(Input::Shutdown),
            8 => Just(Input::Tick),
        ];
        (0.0..0.6f64, what)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(500))]
        /// Whatever arrives in whatever order: a setpoint goes out only with fresh telemetry; a
        /// non-zero one only in GUIDED / OFFBOARD, never leaving the fence from inside, always heading
        /// back in from outside, and zero while holding; outside GUIDED / OFFBOARD only PX4's zero
        /// keepalive, and only while foxhunt may still be handed the aircraft.
        #[test]
        fn no_setpoint_without_authority_fresh_telemetry_and_the_fence(
            inputs in proptest::collection::vec(input(), 1..200),
            resume_on_guided in any::<bool>(),
            px4_offboard_keepalive in any::<bool>(),
        ) {
            let config = SupervisorConfig { resume_on_guided, px4_offboard_keepalive, ..Default::default() };
            let mut s = supervisor(config);
            let f = s.fence().fence();
            let (mut t, mut mode, mut last_hb, mut last_fix): (f64, Option<FlightMode>, f64, Option<(f64, Ne)>) =
                (0.0, None, f64::NEG_INFINITY, None);
            let (mut taken_over, mut radio_bad, mut holding_plan, mut shutdown) = (false, 0u32, false, false);
            for (dt, input) in inputs {
                t += dt;
                match input {
                    Input::Heartbeat(m) => {
                        if mode.is_some_and(|old| old.accepts_commands()) && !m.accepts_commands() {
                            taken_over = true;
                        }
                        mode = Some(m);
                        last_hb = t;
                        s.on_heartbeat(t, m);
                    }
                    Input::Fix(p) => { last_fix = Some((t, p)); s.on_fix(t, p); }
                    Input::Radio(r) => {
                        radio_bad = if r == RadioState::Observation { 0 } else { radio_bad + 1 };
                        s.on_radio(t, r);
                    }
                    Input::Plan(p) => { holding_plan = matches!(p, Plan::Hold(_)); s.on_plan(t, p); }
                    Input::Shutdown => { shutdown = true; s.on_shutdown(t); }
                    Input::Tick => {}
                }
                let (out, _) = s.output(t);
                let Some(a) = out.setpoint() else { continue };
                let m = mode.expect("a setpoint without a heartbeat");
                prop_assert!(t - last_hb <= 3.0);
                let (fix_t, pos) = last_fix.expect("a setpoint without a fix");
                prop_assert!(t - fix_t <= 1.0);
                prop_assert!(resume_on_guided || !taken_over, "a setpoint after a final takeover");
                if !m.accepts_commands() {
                    prop_assert_eq!(out, Output::Keepalive, "commanding in {}", m);
                    prop_assert_eq!(a, Action { velocity_mps: Ne::default(), yaw_rate_deg_s: 0.0 });
                    prop_assert!(m.autopilot == Autopilot::Px4 && px4_offboard_keepalive && !shutdown, "{}", m);
                }
                if let Output::Velocity(a) = out {
                    prop_assert!(m.accepts_commands(), "commanding in {m}");
                    let v = a.velocity_mps;
                    if f.contains(pos) {
                        prop_assert!(f.contains(pos + v * 2.0), "{pos:?} + 2 s of {v:?} leaves");
                        if radio_bad >= 3 || holding_plan || shutdown {
                            prop_assert_eq!(v, Ne::default());
                        }
                    } else {
                        let nearest = Ne::new(pos.north_m.clamp(-20.0, 220.0), pos.east_m.clamp(-20.0, 220.0));
                        prop_assert!(v.dot(nearest - pos) > 0.0, "outside at {pos:?}, sent {v:?}");
                    }
                }
            }
        }
    }
}
