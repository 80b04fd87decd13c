//! Flight modes as the autopilots report them in HEARTBEAT, and the one question foxhunt asks of
//! them: may we command velocity now?
//!
//! The answer comes from `custom_mode` for the autopilot at hand, never from `base_mode` flags:
//! ArduCopter keeps MAV_MODE_FLAG_GUIDED_ENABLED set in LOITER, so the flag says nothing about who is
//! flying. ArduCopter's custom mode is its mode number (GUIDED = 4). PX4 packs its main mode into bits
//! 16–23 of `custom_mode` and its sub mode into bits 24–31 (OFFBOARD is main mode 6).

use serde::{Deserialize, Serialize};

/// The autopilot family on the other end, from HEARTBEAT `autopilot` (MAV_AUTOPILOT).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Autopilot {
    /// MAV_AUTOPILOT_ARDUPILOTMEGA (3).
    ArduPilot,
    /// MAV_AUTOPILOT_PX4 (12).
    Px4,
    /// Anything else: foxhunt never commands it.
    Other(u8),
}

impl Autopilot {
    pub const ARDUPILOTMEGA: u8 = 3;
    pub const PX4: u8 = 12;

    pub fn from_mav_autopilot(value: u8) -> Self {
        match value {
            Self::ARDUPILOTMEGA => Autopilot::ArduPilot,
            Self::PX4 => Autopilot::Px4,
            other => Autopilot::Other(other),
        }
    }
}

/// ArduCopter mode numbers (`custom_mode`), the ones foxhunt names.
pub mod arducopter {
    pub const STABILIZE: u32 = 0;
    pub const ALT_HOLD: u32 = 2;
    pub const AUTO: u32 = 3;
    pub const GUIDED: u32 = 4;
    pub const LOITER: u32 = 5;
    pub const RTL: u32 = 6;
    pub const LAND: u32 = 9;
    pub const POSHOLD: u32 = 16;
    pub const BRAKE: u32 = 17;
}

/// PX4 main modes (bits 16–23 of `custom_mode`).
pub mod px4 {
    pub const MANUAL: u8 = 1;
    pub const ALTCTL: u8 = 2;
    pub const POSCTL: u8 = 3;
    pub const AUTO: u8 = 4;
    pub const ACRO: u8 = 5;
    pub const OFFBOARD: u8 = 6;
    pub const STABILIZED: u8 = 7;
    /// AUTO sub modes (bits 24–31).
    pub const AUTO_LOITER: u8 = 3;
    pub const AUTO_RTL: u8 = 5;
    pub const AUTO_LAND: u8 = 6;

    /// `custom_mode` of a main and sub mode.
    pub const fn custom_mode(main: u8, sub: u8) -> u32 {
        ((main as u32) << 16) | ((sub as u32) << 24)
    }
}

/// One HEARTBEAT's mode, decoded for its autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FlightMode {
    pub autopilot: Autopilot,
    pub custom_mode: u32,
}

impl FlightMode {
    pub fn new(autopilot: Autopilot, custom_mode: u32) -> Self {
        Self { autopilot, custom_mode }
    }

    /// ArduPilot GUIDED or PX4 OFFBOARD: the pilot has handed velocity control to foxhunt.
    pub fn accepts_commands(&self) -> bool {
        match self.autopilot {
            Autopilot::ArduPilot => self.custom_mode == arducopter::GUIDED,
            Autopilot::Px4 => self.px4_main() == px4::OFFBOARD,
            Autopilot::Other(_) => false,
        }
    }

    fn px4_main(&self) -> u8 {
        ((self.custom_mode >> 16) & 0xff) as u8
    }

    fn px4_sub(&self) -> u8 {
        ((self.custom_mode >> 24) & 0xff) as u8
    }

    /// The mode's name as the autopilot's ground stations show it.
    pub fn name(&self) -> String {
        match self.autopilot {
            Autopilot::ArduPilot => match self.custom_mode {
                arducopter::STABILIZE => "STABILIZE".into(),
                1 => "ACRO".into(),
                arducopter::ALT_HOLD => "ALT_HOLD".into(),
                arducopter::AUTO => "AUTO".into(),
                arducopter::GUIDED => "GUIDED".into(),
                arducopter::LOITER => "LOITER".into(),
                arducopter::RTL => "RTL".into(),
                7 => "CIRCLE".into(),
                arducopter::LAND => "LAND".into(),
                11 => "DRIFT".into(),
                13 => "SPORT".into(),
                arducopter::POSHOLD => "POSHOLD".into(),
                arducopter::BRAKE => "BRAKE".into(),
                20 => "GUIDED_NOGPS".into(),
                21 => "SMART_RTL".into(),
                other => format!("MODE({other})"),
            },
            Autopilot::Px4 => match (self.px4_main(), self.px4_sub()) {
                (px4::MANUAL, _) => "MANUAL".into(),
                (px4::ALTCTL, _) => "ALTCTL".into(),
                (px4::POSCTL, _) => "POSCTL".into(),
                (px4::AUTO, px4::AUTO_LOITER) => "AUTO.LOITER".into(),
                (px4::AUTO, px4::AUTO_RTL) => "AUTO.RTL".into(),
                (px4::AUTO, px4::AUTO_LAND) => "AUTO.LAND".into(),
                (px4::AUTO, sub) => format!("AUTO({sub})"),
                (px4::ACRO, _) => "ACRO".into(),
                (px4::OFFBOARD, _) => "OFFBOARD".into(),
                (px4::STABILIZED, _) => "STABILIZED".into(),
                (main, sub) => format!("PX4({main}.{sub})"),
            },
            Autopilot::Other(a) => format!("autopilot {a} mode {}", self.custom_mode),
        }
    }
}

impl std::fmt::Display for FlightMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guided_and_offboard_accept_commands_nothing_else_does() {
        let ap = |m| FlightMode::new(Autopilot::ArduPilot, m);
        assert!(ap(arducopter::GUIDED).accepts_commands());
        for m in [arducopter::STABILIZE, arducopter::LOITER, arducopter::RTL, arducopter::LAND, 20] {
            assert!(!ap(m).accepts_commands(), "{}", ap(m));
        }
        let p = |main, sub| FlightMode::new(Autopilot::Px4, px4::custom_mode(main, sub));
        assert!(p(px4::OFFBOARD, 0).accepts_commands());
        assert_eq!(px4::custom_mode(px4::OFFBOARD, 0), 6 << 16);
        assert!(!p(px4::POSCTL, 0).accepts_commands());
        assert!(!p(px4::AUTO, px4::AUTO_LOITER).accepts_commands());
        // ArduCopter's GUIDED number means nothing to PX4, and an unknown autopilot is never commanded.
        assert!(!FlightMode::new(Autopilot::Px4, arducopter::GUIDED).accepts_commands());
        assert!(!FlightMode::new(Autopilot::Other(0), arducopter::GUIDED).accepts_commands());
        assert_eq!(p(px4::AUTO, px4::AUTO_RTL).name(), "AUTO.RTL");
        assert_eq!(ap(arducopter::LOITER).name(), "LOITER");
    }
}
