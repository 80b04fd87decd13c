//! A simulated ArduCopter: flight dynamics (`model`, pure, also used in-process for Monte Carlo
//! runs), the autopilot's MAVLink behaviour around it (`firmware`, pure), and a thread that serves it
//! on a real socket in real time (`server`).

pub mod endpoint;
pub mod firmware;
mod gps;
pub mod model;
mod noise;
pub mod server;
mod wind;

pub use endpoint::{Endpoint, EndpointError};
pub use firmware::{CopterStatus, Firmware};
pub use gps::GpsNoise;
pub use model::{CopterModel, CopterState, Fix, ModelConfig, VelocityCommand, YawCommand};
pub use server::{SimVehicle, SimVehicleConfig, SimVehicleError};
pub use wind::Wind;

/// The settings check shared by the model's parts: a finite value, zero allowed.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<(), foxhunt_core::ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(foxhunt_core::ConfigError::new(name, "a finite value >= 0", value))
    }
}
