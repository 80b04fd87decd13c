//! The `foxhunt` command line: argument parsing and wiring only; every algorithm lives in a crate.

mod cmd;
mod plot;

use std::io::IsTerminal;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "foxhunt", version, about = "Find a radio transmitter with a multirotor UAV")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Monte Carlo studies of the localization algorithm (the paper's simulations and beyond).
    Sim(Box<cmd::sim::SimArgs>),
    /// A full simulated hunt, no hardware needed.
    Demo(Box<cmd::demo::DemoArgs>),
    /// The hunt on a real autopilot over MAVLink (ArduPilot GUIDED / PX4 OFFBOARD), with two dongles or
    /// a virtual transmitter. Exit code 0 located, 2 not localized in time, 3 not found (outside).
    Fly(Box<cmd::fly::FlyArgs>),
    /// The calibration flight: hovering near a known transmitter, hold still (the noise), yaw in place
    /// recording front and rear strength against relative bearing, write the rotation CSV and fit the
    /// antenna model from it (calibrate).
    Rotate(Box<cmd::rotate::RotateArgs>),
    /// Re-run a recorded hunt from its journal: exactly as it was, or under other settings.
    Replay(Box<cmd::replay::ReplayArgs>),
    /// The paper's flight-test validation of journals: the cone model's mistake rate, the antenna
    /// model's σ, per journal and pooled.
    Analyze(Box<cmd::analyze::AnalyzeArgs>),
    /// A journal as MCAP (Foxglove), CSV, GeoJSON or KML (Google Earth).
    Export(Box<cmd::export::ExportArgs>),
    /// A simulated ArduCopter speaking MAVLink (GUIDED velocity setpoints, modes, wind, GPS noise), for
    /// flying with no hardware; MAVProxy, QGroundControl and pymavlink connect to it.
    #[command(name = "sim-vehicle")]
    SimVehicle(cmd::sim_vehicle::SimVehicleArgs),
    /// Before a field day: this board's tick time, radio real-time factor and the highest measurement
    /// rate with 50% headroom, for the configured hunt.
    Bench(Box<cmd::bench::BenchArgs>),
    /// Before a field day: everything fly depends on (dongles, antenna model, autopilot link, disk,
    /// clock, tick budget), checked with fly's settings, one OK/WARN/FAIL line each with the fix.
    /// Exit code 1 on any FAIL.
    Doctor(Box<cmd::doctor::DoctorArgs>),
    #[command(flatten)]
    Radio(cmd::radio::RadioCommand),
    #[command(flatten)]
    Antenna(cmd::antenna::AntennaCommand),
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                // `fly` and `demo` print the flight's events themselves.
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn,foxhunt::event=off")),
        )
        .with_writer(std::io::stderr)
        // Colour codes only for a person at a terminal, not in a log file or a pipe.
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let done = |r: anyhow::Result<()>| r.map(|()| ExitCode::SUCCESS);
    match cli.command {
        Command::Sim(args) => done(cmd::sim::run(*args)),
        Command::Demo(args) => cmd::demo::run(*args),
        Command::Fly(args) => cmd::fly::run(*args),
        Command::Replay(args) => cmd::replay::run(*args),
        Command::Rotate(args) => cmd::rotate::run(*args),
        Command::Analyze(args) => done(cmd::analyze::run(*args)),
        Command::Export(args) => done(cmd::export::run(*args)),
        Command::SimVehicle(args) => done(cmd::sim_vehicle::run(args)),
        Command::Bench(args) => done(cmd::bench::run(*args)),
        Command::Doctor(args) => cmd::doctor::run(*args),
        Command::Radio(command) => done(cmd::radio::run(command)),
        Command::Antenna(command) => done(cmd::antenna::run(command)),
    }
}
