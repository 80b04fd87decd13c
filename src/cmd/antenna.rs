//! Antenna commands: `moxon`, `calibrate` (issue 3).

use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum AntennaCommand {}

pub fn run(command: AntennaCommand) -> anyhow::Result<()> {
    match command {}
}
