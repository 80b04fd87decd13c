//! Radio commands: `observe`, `spectrum`, `rtltcp-serve` (issue 3).

mod spectrum;

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::{Args, Subcommand, ValueEnum};
use foxhunt_core::antenna::{AntennaModel, default_model};
use foxhunt_dsp::{BandSpec, PairConfig, WelchConfig, Window};
use foxhunt_sdr::{
    CaptureConfig, CaptureEvent, DualCapture, IqSource, NoObservation, Observer, ObserverConfig, RadioRecord,
};

#[derive(Debug, Subcommand)]
pub enum RadioCommand {
    /// Front/rear records, one per window: raw strengths, the offset-corrected difference
    /// d = front − rear − offset, and z = 1 when d > 0 (the front antenna is louder).
    Observe(ObserveArgs),
    /// Hopping spectrum survey like rtl_power: CSV, waterfall PNG and the strongest emitters.
    Spectrum(spectrum::SpectrumArgs),
    /// Serve any source over the rtl_tcp protocol (for gqrx, SDR++, GNU Radio, or `rtltcp:` itself).
    #[command(name = "rtltcp-serve")]
    RtlTcpServe(ServeArgs),
}

pub fn run(command: RadioCommand) -> anyhow::Result<()> {
    match command {
        RadioCommand::Observe(args) => observe(args),
        RadioCommand::Spectrum(args) => spectrum::run(args),
        RadioCommand::RtlTcpServe(args) => serve(args),
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RecordFormat {
    Json,
    Csv,
}

#[derive(Debug, Args)]
pub struct ObserveArgs {
    /// Front antenna's source address (file:, rtltcp:, rtlsdr:, sim:).
    #[arg(long)]
    front: String,
    /// Rear antenna's source address.
    #[arg(long)]
    rear: String,
    /// Transmitter frequency. Tunable sources are tuned `--tune-offset-khz` above it, so the carrier
    /// sits clear of the RTL-SDR's DC spike.
    #[arg(long)]
    freq_mhz: Option<f64>,
    #[arg(long, default_value_t = 250.0)]
    tune_offset_khz: f64,
    /// Only look for the carrier within this bandwidth around `--freq-mhz` (default: the whole band
    /// minus the bins around DC).
    #[arg(long)]
    band_khz: Option<f64>,
    /// Measurement window (one record each).
    #[arg(long, default_value_t = 1.0)]
    window_s: f64,
    #[arg(long, value_enum, default_value_t = RecordFormat::Json)]
    format: RecordFormat,
    #[arg(long, default_value_t = 1024)]
    fft_size: usize,
    /// FFT window: hann, hamming, blackman-harris, rect.
    #[arg(long, default_value = "hann")]
    window: String,
    /// The louder channel must be this far above its noise floor for an observation.
    #[arg(long, default_value_t = 6.0)]
    snr_margin_db: f32,
    /// Antenna model (TOML written by `foxhunt calibrate --out`); its `offset_db`, the front-minus-rear
    /// gain difference of the dongles and cables, is subtracted from every difference. Default: the
    /// shipped model.
    #[arg(long, value_name = "FILE")]
    antenna_model: Option<PathBuf>,
    /// Use this front-minus-rear channel offset instead of the antenna model's.
    #[arg(long, value_name = "DB", allow_hyphen_values = true)]
    channel_offset_db: Option<f64>,
    /// Stop after this many windows (default: until a source ends).
    #[arg(long)]
    max_windows: Option<usize>,
    /// Report a channel stalled after this long without samples.
    #[arg(long, default_value_t = 1.0)]
    stall_s: f64,
}

/// Opens a source and tunes it `offset_hz` above `freq_hz` when it can be tuned.
pub(crate) fn open_tuned(
    address: &str,
    freq_hz: Option<f64>,
    offset_hz: f64,
) -> anyhow::Result<Box<dyn IqSource>> {
    let mut source = foxhunt_sdr::open(address).with_context(|| format!("opening {address}"))?;
    if let Some(freq_hz) = freq_hz {
        match source.set_center_freq_hz(freq_hz + offset_hz) {
            Ok(()) => {}
            Err(foxhunt_sdr::SdrError::Unsupported { .. }) => {
                tracing::info!("{address} cannot be tuned; using its recorded centre frequency");
            }
            Err(e) => return Err(e).with_context(|| format!("tuning {address}")),
        }
    }
    Ok(source)
}

/// A front and a rear source, and the band their carrier is looked for in.
pub(crate) type SourcePair = (Box<dyn IqSource>, Box<dyn IqSource>, BandSpec);

/// Opens the front and rear sources of a pair, tuned alike (`open_tuned`), and the band to look for
/// the carrier in: `band_khz` around `freq_mhz`, or the whole band minus the bins around DC.
pub(crate) fn open_pair(
    front: &str,
    rear: &str,
    freq_mhz: Option<f64>,
    tune_offset_khz: f64,
    band_khz: Option<f64>,
) -> anyhow::Result<SourcePair> {
    let freq_hz = freq_mhz.map(|f| f * 1e6);
    let offset_hz = tune_offset_khz * 1e3;
    let front = open_tuned(front, freq_hz, offset_hz)?;
    let rear = open_tuned(rear, freq_hz, offset_hz)?;
    if (front.center_freq_hz() - rear.center_freq_hz()).abs() > 1.0 {
        bail!(
            "front is tuned to {:.6} MHz but rear to {:.6} MHz; they must watch the same band",
            front.center_freq_hz() / 1e6,
            rear.center_freq_hz() / 1e6
        );
    }
    let band = match band_khz {
        None => BandSpec::default(),
        Some(khz) => {
            let target_hz = freq_hz.context("--band-khz needs --freq-mhz")?;
            BandSpec::AroundOffset {
                offset_hz: target_hz - front.center_freq_hz(),
                half_width_hz: khz * 1e3 / 2.0,
                dc_guard_bins: 3,
            }
        }
    };
    Ok((front, rear, band))
}

fn observe(args: ObserveArgs) -> anyhow::Result<()> {
    let window = Window::from_name(&args.window).with_context(|| {
        format!("--window {:?}: expected hann, hamming, blackman-harris or rect", args.window)
    })?;
    if !(args.window_s > 0.0 && args.window_s <= 60.0) {
        bail!("--window-s {}: expected a duration in (0, 60] s", args.window_s);
    }
    if !(args.stall_s > 0.0 && args.stall_s <= 60.0) {
        bail!("--stall-s {}: expected a duration in (0, 60] s", args.stall_s);
    }
    let (front, rear, band) =
        open_pair(&args.front, &args.rear, args.freq_mhz, args.tune_offset_khz, args.band_khz)?;
    let sample_rate_hz = front.sample_rate_hz();
    let welch = WelchConfig { fft_size: args.fft_size, window, ..WelchConfig::default() };
    let channel_offset_db = channel_offset_db(args.antenna_model.as_deref(), args.channel_offset_db)?;
    let config = ObserverConfig {
        pair: PairConfig { welch, band, ..PairConfig::default() },
        channel_offset_db,
        snr_margin_db: args.snr_margin_db,
    };
    let mut observer = Observer::new(config, sample_rate_hz).context("observer settings")?;
    let capture_config = CaptureConfig {
        window_s: args.window_s,
        stall_timeout: Duration::from_secs_f64(args.stall_s),
        ..CaptureConfig::default()
    };
    let capture = DualCapture::start(front, rear, capture_config).context("starting the capture")?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    if args.format == RecordFormat::Csv {
        writeln!(out, "t_s,front_db,rear_db,diff_db,snr_db,z,reason")?;
    }
    for (index, event) in capture.enumerate() {
        let record = match event {
            CaptureEvent::Window { t_s, front, rear } => observer.observe(t_s, &front, &rear)?,
            CaptureEvent::Stalled { t_s, channel, silent_s } => {
                RadioRecord::none(t_s, NoObservation::Stalled { channel, silent_s })
            }
            CaptureEvent::Ended { t_s, channel, error: Some(error) } => {
                let record = RadioRecord::none(
                    t_s,
                    NoObservation::ChannelFailed { channel, message: error.to_string() },
                );
                write_record(&mut out, args.format, &record)?;
                return Err(error).with_context(|| format!("{channel} channel"));
            }
            CaptureEvent::Ended { channel, error: None, .. } => {
                tracing::info!("{channel} source ended");
                break;
            }
        };
        write_record(&mut out, args.format, &record)?;
        if args.max_windows.is_some_and(|max| index + 1 >= max) {
            break;
        }
    }
    Ok(())
}

/// The channel offset to subtract: `--channel-offset-db` if given, else the antenna model's (the
/// shipped one without `--antenna-model`).
fn channel_offset_db(model_path: Option<&std::path::Path>, override_db: Option<f64>) -> anyhow::Result<f64> {
    let model = match model_path {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading --antenna-model {}", path.display()))?;
            AntennaModel::from_toml_str(&text)
                .with_context(|| format!("--antenna-model {}", path.display()))?
        }
        None => default_model(),
    };
    let offset_db = override_db.unwrap_or(model.offset_db);
    if !offset_db.is_finite() {
        bail!("--channel-offset-db {offset_db}: expected a finite number of dB");
    }
    let from = match (override_db, model_path) {
        (Some(_), _) => "--channel-offset-db".to_string(),
        (None, Some(path)) => path.display().to_string(),
        (None, None) => "the shipped antenna model".to_string(),
    };
    tracing::info!("channel offset (front − rear) {offset_db:+.2} dB, from {from}");
    Ok(offset_db)
}

/// One record as printed, fields in the documented order.
#[derive(serde::Serialize)]
struct Printed {
    t_s: f64,
    front_db: Option<f64>,
    rear_db: Option<f64>,
    diff_db: Option<f64>,
    snr_db: Option<f64>,
    z: Option<u8>,
    reason: Option<String>,
}

fn write_record(out: &mut impl Write, format: RecordFormat, record: &RadioRecord) -> anyhow::Result<()> {
    let round = |v: Option<f64>| v.map(|v| (v * 100.0).round() / 100.0);
    let printed = Printed {
        t_s: record.t_s,
        front_db: round(record.front_db.map(f64::from)),
        rear_db: round(record.rear_db.map(f64::from)),
        diff_db: round(record.diff_db),
        snr_db: round(record.snr_db.map(f64::from)),
        z: record.z.map(u8::from),
        reason: record.reason.as_ref().map(|r| r.to_string()),
    };
    match format {
        RecordFormat::Json => writeln!(out, "{}", serde_json::to_string(&printed)?)?,
        RecordFormat::Csv => {
            let num = |v: Option<f64>| v.map(|v| format!("{v:.2}")).unwrap_or_default();
            // Reasons contain no commas or quotes except from device errors; quote to be safe.
            let reason = printed.reason.map(|r| format!("\"{}\"", r.replace('"', "'"))).unwrap_or_default();
            let z = printed.z.map(|z| z.to_string()).unwrap_or_default();
            writeln!(
                out,
                "{},{},{},{},{},{z},{reason}",
                printed.t_s,
                num(printed.front_db),
                num(printed.rear_db),
                num(printed.diff_db),
                num(printed.snr_db)
            )?;
        }
    }
    out.flush()?;
    Ok(())
}

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// The source to serve (file:, sim:, rtlsdr:, even rtltcp:).
    #[arg(long)]
    source: String,
    #[arg(long, default_value = "127.0.0.1:1234")]
    listen: String,
    /// Serve one client, then exit.
    #[arg(long)]
    once: bool,
    /// Stream recordings and simulations as fast as the client reads (default: at the sample rate).
    #[arg(long)]
    no_throttle: bool,
}

fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let source = foxhunt_sdr::open(&args.source).with_context(|| format!("opening {}", args.source))?;
    let mut server = foxhunt_sdr::rtltcp::RtlTcpServer::bind(&args.listen, source)?;
    if args.no_throttle {
        server = server.without_throttle();
    }
    // Print the bound address (port 0 picks a free one) so scripts and tests can connect.
    println!("rtl_tcp listening on {}", server.local_addr()?);
    std::io::stdout().flush()?;
    loop {
        let end = server.serve_one()?;
        if args.once || end == foxhunt_sdr::rtltcp::ServeEnd::SourceEnded {
            return Ok(());
        }
    }
}
