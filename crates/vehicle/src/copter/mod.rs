//! A simulated ArduCopter: flight dynamics (`model`, pure and usable in-process for Monte Carlo
//! runs) and the autopilot around it that speaks MAVLink like ArduCopter in GUIDED.

mod gps;
pub mod model;
mod noise;
mod wind;

pub use gps::GpsNoise;
pub use model::{CopterModel, CopterState, Fix, ModelConfig, VelocityCommand, YawCommand};
pub use wind::Wind;
