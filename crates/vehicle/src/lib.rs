//! foxhunt-vehicle: everything between the hunt loop and the aircraft. The MAVLink link to an
//! ArduPilot or PX4 autopilot, a simulated ArduCopter that speaks the same protocol, WGS84 ↔ local
//! north/east conversion, and the pure safety logic (geofence on commands, failsafes, pilot authority).
//!
//! # How the fly loop uses it
//!
//! 1. [`Link::open`] an address (`udpin:0.0.0.0:14550`, `tcp:HOST:PORT`, `serial:/dev/ttyACM0:921600`
//!    …), then [`Link::wait_for_vehicle`]: the link locks onto the first autopilot it hears and
//!    asks for position and attitude at 10 Hz. [`Link::wait_for_position`] gives the first fix, the
//!    search area's default centre.
//! 2. [`Streamer::start`] with the area's [`LocalFrame`] and its box: from then on a thread feeds
//!    telemetry into a [`PoseHistory`] and the [`Supervisor`], and re-sends the current decision at
//!    10 Hz, each send gated by the supervisor (GUIDED / OFFBOARD only, fresh telemetry) and clipped
//!    by the [`FenceGuard`]. Nothing is sent before the first decision, except to PX4: zero-velocity
//!    setpoints outside OFFBOARD, without which PX4 refuses the pilot's switch into it.
//! 3. Each measurement period (1 s): the radio window's mid-time (on [`Link::clock`]) gives the pose
//!    ([`Streamer::pose_at`]); the hunt steps (`hunt.step(pose, Option<Observation>)`, in core); its
//!    result becomes a [`Plan`] (a command, or a hold for a verdict or a degenerate belief), handed to
//!    [`Streamer::update`] with the radio's [`RadioState`]. Print and journal
//!    [`Link::drain_events`].
//! 4. The end, Ctrl-C or SIGTERM: [`Streamer::shutdown`] (zero velocity, then silence). RTL and LAND
//!    happen only by explicit calls ([`Link::return_to_launch`], [`Link::land`]), for `--on-done`;
//!    [`Link::set_mode`], [`Link::arm`] and [`Link::takeoff`] serve `--takeoff-m`.
//!
//! ```no_run
//! use std::time::Duration;
//! use foxhunt_core::{Action, Geofence, Ne, Pose};
//! use foxhunt_vehicle::{Clock, HoldReason, Link, LinkOptions, LocalFrame, Plan, RadioState, Streamer, StreamerConfig};
//!
//! # struct Window { start_s: f64, end_s: f64, radio: RadioState }
//! # fn measure(_clock: &Clock) -> Window { unimplemented!() }
//! # fn hunt_step(_pose: Pose, _window: &Window) -> Option<Action> { unimplemented!() }
//! fn fly() -> Result<(), Box<dyn std::error::Error>> {
//!     let link = Link::open("udpin:0.0.0.0:14550", LinkOptions::default())?;
//!     link.wait_for_vehicle(Duration::from_secs(30))?;
//!     let start = link.wait_for_position(Duration::from_secs(30))?;
//!     let area_m = 200.0;
//!     let frame = LocalFrame::new(start.lat_lon, Ne::new(area_m / 2.0, area_m / 2.0));
//!     let area = Geofence::new(Ne::new(0.0, 0.0), Ne::new(area_m, area_m));
//!     let streamer = Streamer::start(&link, frame, area, &StreamerConfig::default())?;
//!     loop {
//!         let window = measure(&link.clock());
//!         // Stale telemetry: no pose, and the supervisor is silent already; try the next window.
//!         let Ok(pose) = streamer.pose_at(0.5 * (window.start_s + window.end_s)) else { continue };
//!         let plan = match hunt_step(pose, &window) {
//!             Some(action) => Plan::Command(action),
//!             None => Plan::Hold(HoldReason::Located),
//!         };
//!         streamer.update(window.radio, plan);
//!         for event in link.drain_events() {
//!             println!("{event}");
//!         }
//!         if let Plan::Hold(_) = plan {
//!             break;
//!         }
//!     }
//!     streamer.shutdown();
//!     Ok(())
//! }
//! ```

pub mod clock;
pub mod event;
pub mod fence_guard;
pub mod link;
pub mod mode;
pub mod pose_history;
pub mod streamer;
pub mod supervisor;

pub use clock::Clock;
pub use event::{Event, EventKind};
pub use fence_guard::{FenceConfig, FenceGuard};
/// Geodesy lives in core (the journal and dashboard use it too); re-exported where the link needs it.
pub use foxhunt_core::geodesy::{self, GeodesyError, LatLon, LocalFrame};
pub use link::{
    Link, LinkAddress, LinkError, LinkOptions, PositionFix, ProtocolVersion, Snapshot, Telemetry, VehicleInfo,
};
pub use mode::{Autopilot, FlightMode};
pub use pose_history::{FixRejected, PoseError, PoseHistory, PoseHistoryConfig};
pub use streamer::{Poses, SentSetpoint, Streamer, StreamerConfig};
pub use supervisor::{HoldReason, Output, Plan, RadioState, Silence, Supervisor, SupervisorConfig};
pub mod copter;
