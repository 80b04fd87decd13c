//! foxhunt-antenna: the antenna side of foxhunt. Moxon rectangle design (dimensions and a NEC-2 deck),
//! and the calibration that turns a rotation ([`foxhunt_core::rotation`], the one reader of rotation
//! files) into the antenna model ([`foxhunt_core::antenna::AntennaModel`]) and the paper's cone width
//! and mistake rate. Pure: values in, values out; plotting and files live in the binary.

pub mod fit;
pub mod moxon;

pub use fit::{Calibration, ConeFit, FitError, Inflation, Pairing, calibrate};
pub use foxhunt_core::antenna::Antenna;
pub use foxhunt_core::rotation::{Rotation, RotationError, Sample, parse_csv as parse_rotation_csv};
pub use moxon::{Awg, MoxonDesign, MoxonError};
