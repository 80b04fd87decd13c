//! foxhunt-vehicle: everything between the hunt loop and the aircraft. The MAVLink link to an
//! ArduPilot or PX4 autopilot, a simulated ArduCopter that speaks the same protocol, WGS84 ↔ local
//! north/east conversion, and the pure safety logic (geofence on commands, failsafes, pilot authority).

pub mod geodesy;
pub mod mode;

pub use geodesy::{GeodesyError, LatLon, LocalFrame};
pub use mode::{Autopilot, FlightMode};
