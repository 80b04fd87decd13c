//! Radio commands: `observe`, `spectrum`, `rtltcp-serve` (issue 3).

use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum RadioCommand {}

pub fn run(command: RadioCommand) -> anyhow::Result<()> {
    match command {}
}
