//! `foxhunt fly`: the hunt on a real autopilot (ArduPilot GUIDED or PX4 OFFBOARD) over MAVLink, with
//! two dongles or a virtual transmitter. foxhunt never arms, takes off, lands or changes mode on its
//! own: the pilot selects GUIDED/OFFBOARD and foxhunt commands until the verdict, a takeover or Ctrl-C.

pub mod config;
pub mod flight;
pub mod log;
pub mod report;
pub mod virtual_radio;

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use foxhunt_core::{HuntConfig, Preset, Verdict};

use self::config::{FlyConfig, MavlinkVersion, OnDone};
use self::flight::{End, Flight};
use crate::cmd::dash::DashFlags;
use crate::cmd::settings::{self, HuntFlags, SettingsFile};

/// Exit codes besides 0 (located) and 1 (an error).
pub const EXIT_CAPPED: u8 = 2;
pub const EXIT_OUTSIDE: u8 = 3;
pub const EXIT_RADIO_FAILED: u8 = 4;
pub const EXIT_INTERRUPTED: u8 = 130;

#[derive(Debug, clap::Args)]
pub struct FlyArgs {
    /// The autopilot's MAVLink address: udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT,
    /// tcpin:HOST:PORT or serial:/dev/ttyACM0:921600.
    #[arg(long)]
    mavlink: Option<String>,
    /// The front antenna's source: rtlsdr:serial=FRONT, rtltcp:HOST:PORT, file:... (see `observe`).
    #[arg(long)]
    front: Option<String>,
    /// The rear antenna's source.
    #[arg(long)]
    rear: Option<String>,
    /// The transmitter's frequency, MHz.
    #[arg(long)]
    freq_mhz: Option<f64>,
    /// A virtual transmitter instead of the dongles, for rehearsing with a real aircraft:
    /// sim:tx=LAT,LON[&snr_db=30][&pulse_ms=20&period_s=1][&seed=N].
    #[arg(long)]
    radio: Option<String>,
    /// A foxhunt.toml (see examples/foxhunt.toml); flags override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print the merged configuration this run would use, as TOML (a valid --config file), and exit.
    #[arg(long)]
    print_config: bool,
    #[command(flatten)]
    hunt: HuntFlags,
    #[command(flatten)]
    fly: FlyFlags,
}

/// `[fly]` settings as flags; each one given overrides the file.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct FlyFlags {
    /// MAVLink version: auto (the vehicle's), 1 or 2 [auto].
    #[arg(long, value_enum)]
    mavlink_version: Option<MavlinkVersion>,
    /// Our MAVLink system id [1].
    #[arg(long)]
    system_id: Option<u8>,
    /// Follow only this autopilot system id [the first heard].
    #[arg(long)]
    target_system: Option<u8>,
    /// Seconds to wait for the vehicle and its first position [30].
    #[arg(long)]
    wait_s: Option<f64>,
    /// Tune the dongles this far above --freq-mhz, kHz [250].
    #[arg(long)]
    tune_offset_khz: Option<f64>,
    /// Look for the carrier only within this bandwidth around --freq-mhz, kHz [50: the channel ±25 kHz].
    #[arg(long)]
    band_khz: Option<f64>,
    /// SNR the louder channel needs for an observation, dB [6].
    #[arg(long)]
    snr_margin_db: Option<f32>,
    /// Centre of the search area, LAT,LON [where the aircraft is when the hunt starts].
    #[arg(long)]
    centre: Option<String>,
    /// Hard fence: the area plus this margin, m; no setpoint leaves it within 2 s [20].
    #[arg(long)]
    fence_margin_m: Option<f64>,
    /// After the verdict: hold (hover until the pilot changes mode), rtl, land or exit [hold].
    #[arg(long, value_enum)]
    on_done: Option<OnDone>,
    /// Resume commanding when GUIDED/OFFBOARD comes back after a takeover [true].
    #[arg(long)]
    resume_on_guided: Option<bool>,
    /// Take off to this height first (sets GUIDED/OFFBOARD and arms: only when asked), m.
    #[arg(long)]
    takeoff_m: Option<f64>,
    /// The run's folder for estimate.geojson (and the journal) [runs/<UTC time>].
    #[arg(long)]
    journal: Option<PathBuf>,
    /// Seed of the random planner's stream [0].
    #[arg(long)]
    seed: Option<u64>,
    /// Keep a belief snapshot in the journal every this many ticks [5].
    #[arg(long)]
    snapshot_every: Option<u32>,
    /// Begin the hunt only once the pilot selects GUIDED/OFFBOARD, waiting without limit (for a
    /// service started at boot) [false].
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    wait_for_mode: Option<bool>,
    #[command(flatten)]
    dash: DashFlags,
}

impl FlyArgs {
    /// The hunt and fly settings this run uses: preset, then `--config`'s tables, then the flags.
    pub fn flight(&self) -> anyhow::Result<Flight> {
        // The file is read once for both tables.
        let file = self.settings_file()?;
        Flight::new(self.hunt_from(file.as_ref())?, self.fly_from(file)?)
    }

    /// The hunt's settings as `flight` merges them, before fly's own checks (`doctor` reports each
    /// part on its own line).
    pub fn hunt_config(&self) -> anyhow::Result<HuntConfig> {
        self.hunt_from(self.settings_file()?.as_ref())
    }

    /// The `[fly]` settings as `flight` merges them, not yet checked (`FlyConfig::validate`).
    pub fn fly_config(&self) -> anyhow::Result<FlyConfig> {
        self.fly_from(self.settings_file()?)
    }

    fn hunt_from(&self, file: Option<&(SettingsFile, PathBuf)>) -> anyhow::Result<HuntConfig> {
        match file {
            Some((file, path)) => {
                self.hunt.check_single()?;
                file.hunt_config(&self.hunt, Preset::Product, path)
            }
            None => settings::hunt_config(&self.hunt, None, Preset::Product),
        }
    }

    fn fly_from(&self, file: Option<(SettingsFile, PathBuf)>) -> anyhow::Result<FlyConfig> {
        let mut fly = match file {
            Some((SettingsFile { fly: Some(table), .. }, path)) => {
                table.try_into::<FlyConfig>().with_context(|| format!("{}: [fly]", path.display()))?
            }
            _ => FlyConfig::default(),
        };
        self.fly_overrides(&mut fly);
        Ok(fly)
    }

    /// The antenna model file in force: `--antenna-model`, else `--config`'s `antenna_model_file`.
    pub fn antenna_model_file(&self) -> anyhow::Result<Option<PathBuf>> {
        match &self.hunt.antenna_model {
            Some(path) => Ok(Some(path.clone())),
            None => Ok(self.settings_file()?.and_then(|(file, _)| file.antenna_model_file)),
        }
    }

    /// `--print-config` was given.
    pub fn print_config(&self) -> bool {
        self.print_config
    }

    fn settings_file(&self) -> anyhow::Result<Option<(SettingsFile, PathBuf)>> {
        self.config.as_ref().map(|path| Ok((SettingsFile::read(path)?, path.clone()))).transpose()
    }

    fn fly_overrides(&self, c: &mut FlyConfig) {
        let (f, a) = (&self.fly, self);
        macro_rules! some {
            ($src:expr => $($field:ident),*) => {$(
                if let Some(v) = $src.$field.clone() {
                    c.$field = Some(v);
                }
            )*};
        }
        macro_rules! value {
            ($src:expr => $($field:ident),*) => {$(
                if let Some(v) = $src.$field.clone() {
                    c.$field = v;
                }
            )*};
        }
        some!(a => mavlink, front, rear, freq_mhz, radio);
        some!(f => target_system, band_khz, centre, takeoff_m, journal);
        value!(f => mavlink_version, system_id, wait_s, tune_offset_khz, snr_margin_db, fence_margin_m);
        value!(f => on_done, resume_on_guided, seed, snapshot_every, wait_for_mode);
        some!(f.dash => dash_token, basemap);
        value!(f.dash => dash);
    }
}

/// The merged configuration as a `--config` file.
pub fn config_toml(flight: &Flight) -> anyhow::Result<String> {
    let mut doc = toml::Table::new();
    doc.insert("hunt".into(), toml::Value::Table(toml::Table::try_from(&flight.hunt)?));
    doc.insert("fly".into(), toml::Value::Table(toml::Table::try_from(&flight.fly)?));
    Ok(toml::to_string(&doc)?)
}

/// Ctrl-C and SIGTERM set the returned flag: the loop then streams zero velocity and lets go.
pub fn stop_on_signal() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .context("installing the Ctrl-C handler")?;
    Ok(stop)
}

/// The exit code of a flight's end: 0 located, 2 capped, 3 outside (not found), 4 the radio failed,
/// 130 interrupted.
pub fn exit_code(end: End) -> ExitCode {
    match end {
        End::Verdict(Verdict::Located) => ExitCode::SUCCESS,
        End::Verdict(Verdict::Capped) => ExitCode::from(EXIT_CAPPED),
        End::Verdict(Verdict::Outside) => ExitCode::from(EXIT_OUTSIDE),
        End::RadioFailed => ExitCode::from(EXIT_RADIO_FAILED),
        End::Interrupted => ExitCode::from(EXIT_INTERRUPTED),
    }
}

pub fn run(args: FlyArgs) -> anyhow::Result<ExitCode> {
    let flight = args.flight()?;
    if args.print_config {
        print!("{}", config_toml(&flight)?);
        return Ok(ExitCode::SUCCESS);
    }
    let stop = stop_on_signal()?;
    let stdout = std::io::stdout();
    let outcome = flight.run(&stop, &mut stdout.lock())?;
    println!("{}", report::summary(&outcome));
    println!("wrote {}", outcome.run_dir.join("estimate.geojson").display());
    Ok(exit_code(outcome.end))
}
