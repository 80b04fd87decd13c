//! Which frames the link lets through: it locks onto one autopilot and rejects everything from any
//! other system, and it drops telemetry older than what it already has (a duplicated or reordered
//! packet must not move the aircraft back in time).

use std::collections::{BTreeMap, BTreeSet};

use mavlink::dialects::ardupilotmega::{HEARTBEAT_DATA, MavAutopilot, MavMessage, MavType};

/// A vehicle timestamp this far behind the latest is a reboot, not a stale packet.
const REBOOT_BACKSTEP_MS: u32 = 10_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Admit {
    /// The first heartbeat of the autopilot to lock onto.
    Lock,
    Accept,
    /// Telemetry no newer than what was already accepted (a duplicate, or out of order).
    Stale,
    /// Another system than the locked (or targeted) one; `first` once per system id.
    Foreign {
        first: bool,
    },
    /// Before lock, or another component of the vehicle's own system (a camera, a gimbal).
    Ignore,
}

#[derive(Debug, Clone, Default)]
pub(crate) struct Gate {
    target_system: Option<u8>,
    vehicle: Option<(u8, u8)>,
    warned: BTreeSet<u32>,
    heard: BTreeSet<u32>,
    latest_boot_ms: BTreeMap<u32, u32>,
}

/// A flight controller's heartbeat: not a ground station, a companion computer or a peripheral.
pub(crate) fn is_autopilot(hb: &HEARTBEAT_DATA) -> bool {
    hb.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
        && !matches!(
            hb.mavtype,
            MavType::MAV_TYPE_GCS
                | MavType::MAV_TYPE_ONBOARD_CONTROLLER
                | MavType::MAV_TYPE_GIMBAL
                | MavType::MAV_TYPE_ADSB
                | MavType::MAV_TYPE_CAMERA
                | MavType::MAV_TYPE_ANTENNA_TRACKER
        )
}

/// The vehicle's own timestamp, for the messages whose order matters.
fn boot_ms(msg: &MavMessage) -> Option<u32> {
    match msg {
        MavMessage::GLOBAL_POSITION_INT(m) => Some(m.time_boot_ms),
        MavMessage::ATTITUDE(m) => Some(m.time_boot_ms),
        MavMessage::LOCAL_POSITION_NED(m) => Some(m.time_boot_ms),
        _ => None,
    }
}

impl Gate {
    pub(crate) fn new(target_system: Option<u8>) -> Self {
        Self { target_system, ..Default::default() }
    }

    pub(crate) fn vehicle(&self) -> Option<(u8, u8)> {
        self.vehicle
    }

    /// System ids heard so far, for a "no vehicle" error that says what was there instead.
    pub(crate) fn heard(&self) -> &BTreeSet<u32> {
        &self.heard
    }

    pub(crate) fn admit(&mut self, system_id: u32, component_id: u8, msg: &MavMessage, msg_id: u32) -> Admit {
        self.heard.insert(system_id);
        let foreign = |gate: &mut Self| Admit::Foreign { first: gate.warned.insert(system_id) };
        match self.vehicle {
            None => {
                if self.target_system.is_some_and(|t| u32::from(t) != system_id) {
                    return foreign(self);
                }
                match (msg, u8::try_from(system_id)) {
                    (MavMessage::HEARTBEAT(hb), Ok(sys)) if is_autopilot(hb) => {
                        self.vehicle = Some((sys, component_id));
                        Admit::Lock
                    }
                    _ => Admit::Ignore,
                }
            }
            Some((sys, comp)) => {
                if u32::from(sys) != system_id {
                    return foreign(self);
                }
                if comp != component_id {
                    return Admit::Ignore;
                }
                let Some(now_ms) = boot_ms(msg) else { return Admit::Accept };
                match self.latest_boot_ms.get(&msg_id) {
                    Some(&latest) if now_ms <= latest && latest - now_ms <= REBOOT_BACKSTEP_MS => {
                        Admit::Stale
                    }
                    _ => {
                        self.latest_boot_ms.insert(msg_id, now_ms);
                        Admit::Accept
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{GLOBAL_POSITION_INT_DATA, MavModeFlag, MavState};

    fn heartbeat(mavtype: MavType, autopilot: MavAutopilot) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 4,
            mavtype,
            autopilot,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    fn position(time_boot_ms: u32) -> MavMessage {
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA { time_boot_ms, ..Default::default() })
    }

    const GPI: u32 = 33;
    const HB: u32 = 0;

    #[test]
    fn locks_onto_the_first_autopilot_and_rejects_other_systems_once_each() {
        let mut g = Gate::new(None);
        let copter = heartbeat(MavType::MAV_TYPE_QUADROTOR, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
        let gcs = heartbeat(MavType::MAV_TYPE_GCS, MavAutopilot::MAV_AUTOPILOT_INVALID);
        assert_eq!(g.admit(255, 190, &gcs, HB), Admit::Ignore, "a ground station is not a vehicle");
        assert_eq!(g.admit(1, 1, &position(5), GPI), Admit::Ignore, "nothing before the heartbeat");
        assert_eq!(g.admit(1, 1, &copter, HB), Admit::Lock);
        assert_eq!(g.vehicle(), Some((1, 1)));
        assert_eq!(g.admit(1, 1, &copter, HB), Admit::Accept);
        assert_eq!(g.admit(2, 1, &copter, HB), Admit::Foreign { first: true });
        assert_eq!(g.admit(2, 1, &position(9), GPI), Admit::Foreign { first: false });
        assert_eq!(g.admit(255, 190, &gcs, HB), Admit::Foreign { first: true });
        assert_eq!(g.admit(1, 154, &gcs, HB), Admit::Ignore, "the vehicle's gimbal or camera");
        assert_eq!(g.heard().iter().copied().collect::<Vec<_>>(), vec![1, 2, 255]);
    }

    #[test]
    fn a_target_system_waits_for_that_one() {
        let mut g = Gate::new(Some(7));
        let copter = heartbeat(MavType::MAV_TYPE_QUADROTOR, MavAutopilot::MAV_AUTOPILOT_PX4);
        assert_eq!(g.admit(1, 1, &copter, HB), Admit::Foreign { first: true });
        assert_eq!(g.admit(7, 1, &copter, HB), Admit::Lock);
    }

    #[test]
    fn duplicates_and_reordered_telemetry_are_stale_but_a_reboot_is_not() {
        let mut g = Gate::new(None);
        g.admit(1, 1, &heartbeat(MavType::MAV_TYPE_QUADROTOR, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA), HB);
        assert_eq!(g.admit(1, 1, &position(20_000), GPI), Admit::Accept);
        assert_eq!(g.admit(1, 1, &position(20_000), GPI), Admit::Stale, "duplicate");
        assert_eq!(g.admit(1, 1, &position(20_200), GPI), Admit::Accept);
        assert_eq!(g.admit(1, 1, &position(20_100), GPI), Admit::Stale, "out of order");
        assert_eq!(g.admit(1, 1, &position(300), GPI), Admit::Accept, "rebooted");
        assert_eq!(g.admit(1, 1, &position(400), GPI), Admit::Accept);
    }
}
