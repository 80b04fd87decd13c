//! One module per group of subcommands; each turns its clap arguments into a validated config and
//! calls into the crates.

pub mod analyze;
pub mod antenna;
pub mod bench;
pub mod dash;
pub mod demo;
pub mod doctor;
pub mod export;
pub mod fly;
pub mod output;
pub mod radio;
pub mod replay;
pub mod rotate;
pub mod settings;
pub mod sim;
pub mod sim_vehicle;
