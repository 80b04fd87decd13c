//! foxhunt-antenna: the antenna side of foxhunt. Moxon rectangle design (dimensions and a NEC-2 deck),
//! rotation files, and the calibration that turns a rotation into the antenna model
//! ([`foxhunt_core::antenna::AntennaModel`]) and the paper's cone width and mistake rate. Pure: text and
//! readers in, values out; plotting and files live in the binary.

pub mod fit;
pub mod moxon;
pub mod rotation;

pub use fit::{Calibration, ConeFit, FitError, Pairing, calibrate};
pub use moxon::{Awg, MoxonDesign, MoxonError};
pub use rotation::{Antenna, Rotation, RotationError, parse_rotation_csv};
