//! foxhunt-sim: Monte Carlo studies of the hunt. A study runs named cases over the same numbered
//! trials (same targets, same random streams per trial), in parallel, deterministically for a seed
//! whatever the thread count, and can be split into shards for a cluster and merged back.

pub mod compare;
pub mod config;
pub mod export;
pub mod paper;
pub mod runner;
pub mod stats;
pub mod studies;
pub mod study;
pub mod truth;

pub use config::{Scenario, SimConfig, TruthConfig};
pub use runner::{TrialOutcome, TrialStreams, run_trial};
pub use stats::Summary;
pub use study::{Case, Row, Shard, Study, StudyError, StudyKind, StudyResult};
