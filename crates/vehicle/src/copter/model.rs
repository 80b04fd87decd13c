//! The simulated copter's flight dynamics: pure (no I/O, no clock), stepped by the caller with an
//! explicit `dt_s` and a random source, so the same seed gives the same flight.
//!
//! It is shaped like ArduCopter's position controller, not like its physics:
//! - A demanded velocity (from a setpoint, or from a position error through a square-root
//!   controller) is shaped into a reference that changes at no more than `accel_max_mps2`; yaw rate
//!   likewise, up to `yaw_rate_max_deg_s`.
//! - The airframe follows the reference through a PI velocity loop with feed-forward. Its thrust
//!   (tilt) is limited to `tilt_max_deg`; air pushes on it with quadratic drag on the air-relative
//!   velocity. The controller compensates drag as if the air were still, so wind is a disturbance
//!   the integrator absorbs only with lag: a gust or a change of course in wind makes it drift for a
//!   second or two, as a real copter does. In calm air it tracks the reference exactly.
//! - A velocity setpoint older than `setpoint_timeout_s` is replaced by zero velocity and zero yaw
//!   rate (ArduPilot GUIDED stops after 3 s without a setpoint).
//! - GPS error is added to the reported fix only; the controller flies the true position, as a
//!   good EKF would let it.

use foxhunt_core::geometry::{wrap_180, wrap_360};
use foxhunt_core::{Action, ConfigError, Ne, Pose};
use rand::Rng;

use super::gps::{GpsError, GpsNoise};
use super::non_negative;
use super::wind::{Wind, WindField};

pub const GRAVITY_MPS2: f64 = 9.80665;

/// Velocity loop gains: overdamped, poles at 1 and 3 rad/s (a disturbance dies out in a few seconds).
const VELOCITY_KP_PER_S: f64 = 4.0;
const VELOCITY_KI_PER_S2: f64 = 3.0;
/// Position, altitude and heading loops (ArduCopter's PSC_POSXY_P, PSC_POSZ_P are 1).
const POSITION_KP_PER_S: f64 = 1.0;
const ALTITUDE_KP_PER_S: f64 = 1.0;
const YAW_KP_PER_S: f64 = 2.0;
/// Longer steps are split, so a caller stepping once a second gets the same dynamics.
const MAX_SUBSTEP_S: f64 = 0.02;
/// LAND descends at `descent_max_mps` above this height and at `land_speed_mps` below it
/// (ArduCopter's LAND_ALT_LOW).
const LAND_SLOW_BELOW_M: f64 = 10.0;

/// The airframe and controller limits, and the environment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelConfig {
    /// Horizontal acceleration of the velocity reference (ArduCopter's PSC_ACC_XY / WPNAV_ACCEL).
    pub accel_max_mps2: f64,
    /// Horizontal speed limit on any demand.
    pub speed_max_mps: f64,
    pub yaw_rate_max_deg_s: f64,
    pub yaw_accel_max_deg_s2: f64,
    pub climb_max_mps: f64,
    pub descent_max_mps: f64,
    /// LAND's final descent rate (ArduCopter's LAND_SPEED).
    pub land_speed_mps: f64,
    pub vertical_accel_max_mps2: f64,
    /// A velocity setpoint older than this is replaced by a stop.
    pub setpoint_timeout_s: f64,
    /// Lean angle limit (ArduCopter's ANGLE_MAX); bounds the thrust's horizontal acceleration.
    pub tilt_max_deg: f64,
    /// Quadratic drag: acceleration = `drag_per_m` × |v_air| × v_air. 0.03 gives 3 m/s² at 10 m/s.
    pub drag_per_m: f64,
    pub wind: Wind,
    pub gps: GpsNoise,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            accel_max_mps2: 3.0,
            speed_max_mps: 10.0,
            yaw_rate_max_deg_s: 90.0,
            yaw_accel_max_deg_s2: 180.0,
            climb_max_mps: 2.5,
            descent_max_mps: 1.5,
            land_speed_mps: 0.5,
            vertical_accel_max_mps2: 2.5,
            setpoint_timeout_s: 3.0,
            tilt_max_deg: 35.0,
            drag_per_m: 0.03,
            wind: Wind::CALM,
            gps: GpsNoise::NONE,
        }
    }
}

impl ModelConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, value) in [
            ("accel-max-mps2", self.accel_max_mps2),
            ("speed-max-mps", self.speed_max_mps),
            ("yaw-rate-max-deg-s", self.yaw_rate_max_deg_s),
            ("yaw-accel-max-deg-s2", self.yaw_accel_max_deg_s2),
            ("climb-max-mps", self.climb_max_mps),
            ("descent-max-mps", self.descent_max_mps),
            ("land-speed-mps", self.land_speed_mps),
            ("vertical-accel-max-mps2", self.vertical_accel_max_mps2),
            ("setpoint-timeout-s", self.setpoint_timeout_s),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ConfigError::new(name, "a finite value > 0", value));
            }
        }
        non_negative("drag-per-m", self.drag_per_m)?;
        // The thrust must at least cover the reference's acceleration, or even calm-air tracking fails.
        if !(self.tilt_max_deg.is_finite()
            && self.tilt_max_deg < 80.0
            && self.tilt_accel_max_mps2() > self.accel_max_mps2)
        {
            return Err(ConfigError::new(
                "tilt-max-deg",
                format!("below 80° and steep enough to exceed accel-max-mps2 ({})", self.accel_max_mps2),
                self.tilt_max_deg,
            ));
        }
        self.wind.validate()?;
        self.gps.validate()
    }

    fn tilt_accel_max_mps2(&self) -> f64 {
        GRAVITY_MPS2 * self.tilt_max_deg.to_radians().tan()
    }

    fn drag(&self, v_air: Ne) -> Ne {
        v_air * (self.drag_per_m * v_air.norm_m())
    }
}

/// How the heading is commanded along with a velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YawCommand {
    /// Keep the current heading.
    Hold,
    /// Turn at this rate; positive is clockwise seen from above (heading increases).
    Rate { yaw_rate_deg_s: f64 },
    /// Turn the short way to this heading.
    Heading { heading_deg: f64 },
}

/// A velocity setpoint, as GUIDED takes it from SET_POSITION_TARGET_LOCAL_NED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityCommand {
    pub velocity_ne_mps: Ne,
    /// Positive up (MAVLink's vz is positive down).
    pub climb_mps: f64,
    pub yaw: YawCommand,
}

impl VelocityCommand {
    /// Level flight at `velocity_ne_mps` turning at `yaw_rate_deg_s`: what the planner commands.
    pub fn level(velocity_ne_mps: Ne, yaw_rate_deg_s: f64) -> Self {
        Self { velocity_ne_mps, climb_mps: 0.0, yaw: YawCommand::Rate { yaw_rate_deg_s } }
    }

    fn is_finite(&self) -> bool {
        let yaw = match self.yaw {
            YawCommand::Hold => 0.0,
            YawCommand::Rate { yaw_rate_deg_s } => yaw_rate_deg_s,
            YawCommand::Heading { heading_deg } => heading_deg,
        };
        [self.velocity_ne_mps.north_m, self.velocity_ne_mps.east_m, self.climb_mps, yaw]
            .iter()
            .all(|v| v.is_finite())
    }
}

impl From<Action> for VelocityCommand {
    fn from(action: Action) -> Self {
        Self::level(action.velocity_mps, action.yaw_rate_deg_s)
    }
}

/// Where the copter really is and what it is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CopterState {
    pub pos_ne: Ne,
    pub vel_ne_mps: Ne,
    /// Height above home.
    pub alt_m: f64,
    /// Positive up.
    pub climb_mps: f64,
    pub heading_deg: f64,
    pub yaw_rate_deg_s: f64,
    /// The thrust's horizontal acceleration: the copter leans this way (ATTITUDE's roll and pitch).
    pub tilt_accel_ne_mps2: Ne,
    pub landed: bool,
}

impl CopterState {
    pub fn pose(&self) -> Pose {
        Pose::new(self.pos_ne, self.heading_deg)
    }
}

/// What the autopilot reports: the true state seen through the GPS (position only; velocity,
/// altitude and heading come from sensors accurate enough to take as true here).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    pub pos_ne: Ne,
    pub alt_m: f64,
    pub vel_ne_mps: Ne,
    pub climb_mps: f64,
    pub heading_deg: f64,
}

impl Fix {
    pub fn pose(&self) -> Pose {
        Pose::new(self.pos_ne, self.heading_deg)
    }
}

/// What the copter is flying to.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    Velocity {
        command: VelocityCommand,
        age_s: f64,
    },
    Position {
        target_ne: Ne,
        alt_m: f64,
    },
    /// Hold this point and descend until touchdown.
    Land {
        target_ne: Ne,
    },
    /// Level attitude, altitude held, no position control (STABILIZE / ALT_HOLD, sticks centred).
    Level {
        alt_m: f64,
    },
}

/// The copter: state, target and environment. See the module documentation for the dynamics.
#[derive(Debug, Clone)]
pub struct CopterModel {
    config: ModelConfig,
    pos_ne: Ne,
    vel_ne_mps: Ne,
    vel_ref_ne_mps: Ne,
    /// Integral of the velocity error (m): the loop's estimate of the wind it must lean against.
    vel_error_integral_ne_m: Ne,
    tilt_accel_ne_mps2: Ne,
    alt_m: f64,
    climb_mps: f64,
    heading_deg: f64,
    yaw_rate_deg_s: f64,
    landed: bool,
    target: Target,
    wind: WindField,
    gps: GpsError,
}

impl CopterModel {
    /// A copter at `pose`, `alt_m` above home. Airborne (`alt_m` > 0) it hovers there, already leaning
    /// into the steady wind as if it had been holding the point for a while; at 0 it sits landed.
    /// Gusts and GPS wander start from their stationary distributions.
    pub fn new(config: ModelConfig, pose: Pose, alt_m: f64, rng: &mut impl Rng) -> Result<Self, ConfigError> {
        config.validate()?;
        non_negative("alt-m", alt_m)?;
        if !(pose.pos.north_m.is_finite() && pose.pos.east_m.is_finite() && pose.heading_deg.is_finite()) {
            return Err(ConfigError::new("pose", "a finite position and heading", format!("{pose:?}")));
        }
        let wind = WindField::new(&config.wind, rng);
        let gps = GpsError::new(&config.gps, rng);
        let landed = alt_m == 0.0;
        // Hovering in wind w needs thrust = drag(−w); at rest only the integrator supplies it.
        let vel_error_integral_ne_m = if landed {
            Ne::default()
        } else {
            config.drag(Ne::default() - wind.now_ne_mps()) * (1.0 / VELOCITY_KI_PER_S2)
        };
        Ok(Self {
            config,
            pos_ne: pose.pos,
            vel_ne_mps: Ne::default(),
            vel_ref_ne_mps: Ne::default(),
            vel_error_integral_ne_m,
            tilt_accel_ne_mps2: Ne::default(),
            alt_m,
            climb_mps: 0.0,
            heading_deg: pose.heading_deg,
            yaw_rate_deg_s: 0.0,
            landed,
            target: Target::Position { target_ne: pose.pos, alt_m },
            wind,
            gps,
        })
    }

    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// Fly this velocity until the next command, or stop once it is `setpoint_timeout_s` old. On the
    /// ground only a climb does anything (taking off is the autopilot's business). A non-finite
    /// command is refused and the previous target kept.
    pub fn set_velocity_command(&mut self, command: VelocityCommand) -> Result<(), ConfigError> {
        if !command.is_finite() {
            return Err(ConfigError::new("velocity command", "finite values", format!("{command:?}")));
        }
        self.target = Target::Velocity { command, age_s: 0.0 };
        Ok(())
    }

    /// Brake to the stopping point and hold it and the current altitude (LOITER, BRAKE, GUIDED's entry).
    pub fn hold_position(&mut self) {
        self.target = Target::Position { target_ne: self.stopping_point_ne(), alt_m: self.alt_m };
    }

    /// Fly to a point at an altitude and hold it (takeoff, RTL's return, position setpoints).
    pub fn fly_to(&mut self, target_ne: Ne, alt_m: f64) -> Result<(), ConfigError> {
        if !(target_ne.north_m.is_finite()
            && target_ne.east_m.is_finite()
            && alt_m.is_finite()
            && alt_m >= 0.0)
        {
            return Err(ConfigError::new(
                "position target",
                "a finite point at a finite altitude >= 0",
                format!("{target_ne:?} at {alt_m} m"),
            ));
        }
        self.target = Target::Position { target_ne, alt_m };
        Ok(())
    }

    /// Brake, hold the stopping point and descend until touchdown (LAND).
    pub fn land(&mut self) {
        self.target = Target::Land { target_ne: self.stopping_point_ne() };
    }

    /// Level attitude at the current altitude with no position control: the wind carries it away.
    pub fn level(&mut self) {
        self.target = Target::Level { alt_m: self.alt_m };
    }

    /// Where braking at `accel_max_mps2` from the current velocity ends.
    pub fn stopping_point_ne(&self) -> Ne {
        self.pos_ne + self.vel_ne_mps * (self.vel_ne_mps.norm_m() / (2.0 * self.config.accel_max_mps2))
    }

    /// Advances the copter by `dt_s` (split into steps of at most 20 ms). Nothing happens for a
    /// non-positive or non-finite `dt_s`.
    pub fn step(&mut self, dt_s: f64, rng: &mut impl Rng) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let n = (dt_s / MAX_SUBSTEP_S).ceil().max(1.0) as usize;
        let h = dt_s / n as f64;
        for _ in 0..n {
            self.substep(h, rng);
        }
    }

    pub fn true_state(&self) -> CopterState {
        CopterState {
            pos_ne: self.pos_ne,
            vel_ne_mps: self.vel_ne_mps,
            alt_m: self.alt_m,
            climb_mps: self.climb_mps,
            heading_deg: self.heading_deg,
            yaw_rate_deg_s: self.yaw_rate_deg_s,
            tilt_accel_ne_mps2: self.tilt_accel_ne_mps2,
            landed: self.landed,
        }
    }

    /// One GPS fix: the true position plus the current error (its jitter is drawn from `rng`).
    pub fn reported_fix(&self, rng: &mut impl Rng) -> Fix {
        Fix {
            pos_ne: self.pos_ne + self.gps.sample(rng),
            alt_m: self.alt_m,
            vel_ne_mps: self.vel_ne_mps,
            climb_mps: self.climb_mps,
            heading_deg: self.heading_deg,
        }
    }

    /// The wind now, steady plus gust (where the air moves to).
    pub fn wind_ne_mps(&self) -> Ne {
        self.wind.now_ne_mps()
    }

    fn substep(&mut self, dt_s: f64, rng: &mut impl Rng) {
        self.wind.advance(dt_s, rng);
        self.gps.advance(dt_s, rng);
        let timed_out =
            matches!(self.target, Target::Velocity { age_s, .. } if age_s > self.config.setpoint_timeout_s);
        self.step_vertical(dt_s, timed_out);
        if self.landed {
            self.rest_on_ground();
        } else {
            self.step_horizontal(dt_s, timed_out);
            self.step_yaw(dt_s, timed_out);
        }
        if let Target::Velocity { age_s, .. } = &mut self.target {
            *age_s += dt_s;
        }
    }

    fn step_vertical(&mut self, dt_s: f64, timed_out: bool) {
        let c = &self.config;
        let vertical_accel = c.vertical_accel_max_mps2;
        let demand_mps = match self.target {
            Target::Velocity { .. } if timed_out => 0.0,
            Target::Velocity { command, .. } => command.climb_mps,
            Target::Position { alt_m, .. } | Target::Level { alt_m } => {
                sqrt_controller(alt_m - self.alt_m, ALTITUDE_KP_PER_S, vertical_accel)
            }
            Target::Land { .. } if self.alt_m > LAND_SLOW_BELOW_M => -c.descent_max_mps,
            Target::Land { .. } => -c.land_speed_mps,
        }
        .clamp(-c.descent_max_mps, c.climb_max_mps);
        if self.landed && demand_mps <= 0.0 {
            return;
        }
        self.landed = false;
        self.climb_mps += (demand_mps - self.climb_mps).clamp(-vertical_accel * dt_s, vertical_accel * dt_s);
        self.alt_m += self.climb_mps * dt_s;
        if self.alt_m <= 0.0 {
            self.alt_m = 0.0;
            self.landed = true;
        }
    }

    fn rest_on_ground(&mut self) {
        self.climb_mps = 0.0;
        self.vel_ne_mps = Ne::default();
        self.vel_ref_ne_mps = Ne::default();
        self.vel_error_integral_ne_m = Ne::default();
        self.tilt_accel_ne_mps2 = Ne::default();
        self.yaw_rate_deg_s = 0.0;
    }

    fn step_horizontal(&mut self, dt_s: f64, timed_out: bool) {
        let c = self.config;
        let wind = self.wind.now_ne_mps();
        let demand_mps = match self.target {
            Target::Velocity { .. } if timed_out => Some(Ne::default()),
            Target::Velocity { command, .. } => Some(command.velocity_ne_mps),
            Target::Position { target_ne, .. } | Target::Land { target_ne } => {
                Some(sqrt_controller_ne(target_ne - self.pos_ne, POSITION_KP_PER_S, c.accel_max_mps2))
            }
            Target::Level { .. } => None,
        };
        let thrust = match demand_mps {
            Some(demand) => {
                let demand = clamp_norm(demand, c.speed_max_mps);
                let dv = clamp_norm(demand - self.vel_ref_ne_mps, c.accel_max_mps2 * dt_s);
                let error = self.vel_ref_ne_mps - self.vel_ne_mps;
                let wanted = dv * (1.0 / dt_s)
                    + c.drag(self.vel_ne_mps)
                    + error * VELOCITY_KP_PER_S
                    + self.vel_error_integral_ne_m * VELOCITY_KI_PER_S2;
                let limit = c.tilt_accel_max_mps2();
                self.vel_ref_ne_mps = self.vel_ref_ne_mps + dv;
                if wanted.norm_m() > limit {
                    // Saturated: lean as far as allowed and stop integrating (anti-windup).
                    wanted * (limit / wanted.norm_m())
                } else {
                    self.vel_error_integral_ne_m = self.vel_error_integral_ne_m + error * dt_s;
                    wanted
                }
            }
            None => {
                // Bumpless hand-back: the reference starts from wherever the wind has taken it.
                self.vel_ref_ne_mps = self.vel_ne_mps;
                self.vel_error_integral_ne_m = Ne::default();
                Ne::default()
            }
        };
        let accel = thrust - c.drag(self.vel_ne_mps - wind);
        self.tilt_accel_ne_mps2 = thrust;
        self.vel_ne_mps = self.vel_ne_mps + accel * dt_s;
        self.pos_ne = self.pos_ne + self.vel_ne_mps * dt_s;
    }

    fn step_yaw(&mut self, dt_s: f64, timed_out: bool) {
        let c = &self.config;
        let demand_deg_s = match self.target {
            Target::Velocity { command, .. } if !timed_out => match command.yaw {
                YawCommand::Hold => 0.0,
                YawCommand::Rate { yaw_rate_deg_s } => yaw_rate_deg_s,
                YawCommand::Heading { heading_deg } => sqrt_controller(
                    wrap_180(heading_deg - self.heading_deg),
                    YAW_KP_PER_S,
                    c.yaw_accel_max_deg_s2,
                ),
            },
            _ => 0.0,
        }
        .clamp(-c.yaw_rate_max_deg_s, c.yaw_rate_max_deg_s);
        let max_change = c.yaw_accel_max_deg_s2 * dt_s;
        self.yaw_rate_deg_s += (demand_deg_s - self.yaw_rate_deg_s).clamp(-max_change, max_change);
        self.heading_deg = wrap_360(self.heading_deg + self.yaw_rate_deg_s * dt_s);
    }
}

/// ArduPilot's square-root controller: proportional near the target, and far from it the speed from
/// which braking at `accel` ends exactly on the target, so an approach never overshoots by design.
fn sqrt_controller(error: f64, kp: f64, accel: f64) -> f64 {
    let linear = accel / (kp * kp);
    if error.abs() <= linear {
        kp * error
    } else {
        error.signum() * (2.0 * accel * (error.abs() - linear / 2.0)).sqrt()
    }
}

fn sqrt_controller_ne(error: Ne, kp: f64, accel: f64) -> Ne {
    let distance = error.norm_m();
    if distance == 0.0 { Ne::default() } else { error * (sqrt_controller(distance, kp, accel) / distance) }
}

fn clamp_norm(v: Ne, max: f64) -> Ne {
    let n = v.norm_m();
    if n > max { v * (max / n) } else { v }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sqrt_controller_is_continuous_and_brakes_at_accel() {
        let (kp, a) = (1.0, 3.0);
        let at = |e: f64| sqrt_controller(e, kp, a);
        assert!((at(3.0 - 1e-9) - at(3.0 + 1e-9)).abs() < 1e-6);
        // Far away, the demand is the speed that brakes to a stop at the target (plus the linear part).
        let e = 100.0;
        let v = at(e);
        assert!((v * v / (2.0 * a) - (e - 1.5)).abs() < 1e-9, "{v}");
        assert_eq!(at(-e), -v);
        assert_eq!(sqrt_controller_ne(Ne::default(), kp, a), Ne::default());
    }

    #[test]
    fn config_errors_name_the_field() {
        let bad = ModelConfig { accel_max_mps2: 0.0, ..ModelConfig::default() };
        assert_eq!(bad.validate().unwrap_err().name, "accel-max-mps2");
        let bad = ModelConfig { tilt_max_deg: 5.0, ..ModelConfig::default() };
        assert_eq!(bad.validate().unwrap_err().name, "tilt-max-deg");
        let bad = ModelConfig { gps: GpsNoise::new(-1.0), ..ModelConfig::default() };
        assert_eq!(bad.validate().unwrap_err().name, "gps-sd-m");
        assert!(ModelConfig::default().validate().is_ok());
    }
}
