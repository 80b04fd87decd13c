//! `foxhunt sim-vehicle`: the simulated ArduCopter on a MAVLink socket, in the foreground, for
//! flying foxhunt (or MAVProxy, QGroundControl, a pymavlink script) with no hardware.

use anyhow::Context;
use clap::Args;
use foxhunt_vehicle::LatLon;
use foxhunt_vehicle::copter::{Endpoint, GpsNoise, SimVehicle, SimVehicleConfig, Wind};

#[derive(Debug, Args)]
pub struct SimVehicleArgs {
    /// Where to talk MAVLink: udpin:HOST:PORT (reply to the last sender, as ArduPilot SITL does),
    /// udpout:HOST:PORT, tcpin:HOST:PORT or tcp:HOST:PORT.
    #[arg(long, default_value = "udpin:127.0.0.1:14560")]
    listen: String,
    /// Home (and start) position, decimal degrees, e.g. 37.4275,-122.1697.
    #[arg(long, allow_hyphen_values = true)]
    home: String,
    /// Start airborne this high, armed, in GUIDED (0: landed, disarmed, in STABILIZE).
    #[arg(long, default_value_t = 0.0)]
    airborne_m: f64,
    /// Heading at the start, degrees east of north.
    #[arg(long, default_value_t = 0.0)]
    heading_deg: f64,
    /// Steady wind speed; gusts of a fifth of it (per axis, lasting about 3 s) ride on top.
    #[arg(long, default_value_t = 0.0)]
    wind_mps: f64,
    /// Where the wind blows from, degrees east of north.
    #[arg(long, default_value_t = 270.0)]
    wind_from_deg: f64,
    /// Gust strength (per axis), overriding the fifth of --wind-mps.
    #[arg(long)]
    gust_sd_mps: Option<f64>,
    /// GPS error on the reported position (per axis): most of it wanders over about 10 s, the rest
    /// is fix-to-fix jitter.
    #[arg(long, default_value_t = 0.0)]
    gps_sd_m: f64,
    /// Seeds the gusts and the GPS error.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

pub fn run(args: SimVehicleArgs) -> anyhow::Result<()> {
    let endpoint = Endpoint::parse(&args.listen).context("--listen")?;
    let home = LatLon::parse("--home", &args.home)?;
    let mut config = SimVehicleConfig::new(endpoint, home);
    let mut wind = Wind::new(args.wind_mps, args.wind_from_deg);
    if let Some(gust_sd_mps) = args.gust_sd_mps {
        wind.gust_sd_mps = gust_sd_mps;
    }
    config.model.wind = wind;
    config.model.gps = GpsNoise::new(args.gps_sd_m);
    config.start_alt_m = args.airborne_m;
    config.start_heading_deg = args.heading_deg;
    config.seed = args.seed;
    let copter = SimVehicle::spawn(config).context("starting the simulated copter")?;
    println!(
        "sim-vehicle: ArduCopter, system 1, on {} (home {home}); connect with {}; Ctrl-C to stop",
        copter.endpoint(),
        copter.peer_address()
    );
    copter.wait().context("simulated copter")
}
