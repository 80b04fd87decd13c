//! foxhunt-core: the pure model of a transmitter hunt. Geometry in a local north/east frame, the search
//! grid and its belief (a histogram Bayes filter), sensor models, the vehicle's action set and the
//! planners that choose among actions. No I/O, no clock, no global random state: every stochastic
//! function takes `&mut impl Rng`, and time arrives as arguments.

pub mod action;
pub mod antenna;
pub mod belief;
pub mod config;
pub mod error;
pub mod geodesy;
pub mod geofence;
pub mod geometry;
pub mod grid;
pub mod hunt;
pub mod hypotheses;
pub mod link;
pub mod motion;
pub mod normal;
pub mod peel;
pub mod planner;
pub mod rotation;
pub mod sensor;
pub mod snr;
pub mod square;
pub mod two_step;

pub use action::{Action, ActionSet};
pub use belief::{Belief, BeliefSummary};
pub use config::{ConfigFileError, HuntConfig, Preset, SensorKind};
pub use error::{ConfigError, UpdateError};
pub use geodesy::{GeodesyError, LatLon, LocalFrame};
pub use geofence::Geofence;
pub use geometry::{Ne, Pose};
pub use grid::Grid;
pub use hunt::{Command, Hunt, NoiseEstimate, Step, Verdict};
pub use normal::normal_cdf;
pub use planner::{Approach, Decision, Planner};
pub use sensor::{Observation, SensorModel};
pub use square::Square;
