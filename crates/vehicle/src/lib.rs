//! foxhunt-vehicle: everything between the hunt loop and the aircraft. The MAVLink link to an
//! ArduPilot or PX4 autopilot, a simulated ArduCopter that speaks the same protocol, WGS84 ↔ local
//! north/east conversion, and the pure safety logic (geofence on commands, failsafes, pilot authority).

pub mod clock;
pub mod event;
pub mod fence_guard;
pub mod geodesy;
pub mod link;
pub mod mode;
pub mod pose_history;
pub mod streamer;
pub mod supervisor;

pub use clock::Clock;
pub use event::{Event, EventKind};
pub use fence_guard::{FenceConfig, FenceGuard};
pub use geodesy::{GeodesyError, LatLon, LocalFrame};
pub use link::{
    Link, LinkAddress, LinkError, LinkOptions, ProtocolVersion, Snapshot, Telemetry, VehicleInfo,
};
pub use mode::{Autopilot, FlightMode};
pub use pose_history::{FixRejected, PoseError, PoseHistory, PoseHistoryConfig};
pub use streamer::{Streamer, StreamerConfig};
pub use supervisor::{HoldReason, Output, Plan, RadioState, Silence, Supervisor, SupervisorConfig};
pub mod copter;
