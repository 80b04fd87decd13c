//! Radio commands: `observe`, `spectrum`, `rtltcp-serve` (issue 3).

mod spectrum;

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::{Args, Subcommand, ValueEnum};
use foxhunt_core::antenna::{AntennaModel, default_model};
use foxhunt_dsp::{BandSpec, DC_GUARD_BINS, PairConfig, WelchConfig, Window};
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
    /// Only look for the carrier within this bandwidth around `--freq-mhz` (default with
    /// `--freq-mhz`: 50 kHz, the channel ±25 kHz; without it: the whole band minus the bins around DC).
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
    /// Stop after this many windows, at least 1 (default: until a source ends).
    #[arg(long, value_parser = at_least_one_window)]
    max_windows: Option<usize>,
    /// Report a channel stalled after this long without samples.
    #[arg(long, default_value_t = 1.0)]
    stall_s: f64,
}

/// `--max-windows 0` is refused rather than printing nothing: an empty run that exits 0 is what an
/// empty recording used to look like, and asking for no windows is a slip, not a request.
fn at_least_one_window(raw: &str) -> Result<usize, String> {
    match raw.parse::<usize>() {
        Ok(0) => Err("expected at least 1 window (0 would observe nothing)".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("expected a whole number of windows: {e}")),
    }
}

/// The band looked for around a named frequency without `--band-khz`: ±25 kHz, a narrowband FM channel
/// (±12.5 kHz) plus the dongles' frequency error at UHF (25 ppm is ±11 kHz at 433 MHz). A transmitter
/// elsewhere in the captured band then cannot decide z.
pub(crate) const DEFAULT_CHANNEL_KHZ: f64 = 50.0;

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
/// the carrier in: with `freq_mhz`, `band_khz` (default [`DEFAULT_CHANNEL_KHZ`]) around it; without,
/// the whole band minus the bins around DC. Two `sim:` antennas must share their scenario.
pub(crate) fn open_pair(
    front: &str,
    rear: &str,
    freq_mhz: Option<f64>,
    tune_offset_khz: f64,
    band_khz: Option<f64>,
) -> anyhow::Result<SourcePair> {
    if let Some(mhz) = freq_mhz
        && !(mhz > 0.0 && mhz <= 6000.0)
    {
        bail!("--freq-mhz {mhz}: expected a frequency in (0, 6000] MHz");
    }
    if !(-50_000.0..=50_000.0).contains(&tune_offset_khz) {
        bail!("--tune-offset-khz {tune_offset_khz}: expected an offset within ±50000 kHz");
    }
    if let Some(khz) = band_khz
        && !(khz > 0.0 && khz <= 100_000.0)
    {
        bail!("--band-khz {khz}: expected a bandwidth in (0, 100000] kHz");
    }
    if band_khz.is_some() && freq_mhz.is_none() {
        bail!("--band-khz needs --freq-mhz: the band is centred on the transmitter's frequency");
    }
    foxhunt_sdr::sim::check_pair(front, rear).context("--front and --rear")?;
    let freq_hz = freq_mhz.map(|f| f * 1e6);
    let offset_hz = tune_offset_khz * 1e3;
    let front = open_tuned(front, freq_hz, offset_hz)?;
    let rear = open_tuned(rear, freq_hz, offset_hz)?;
    let center_hz = front.center_freq_hz();
    if (center_hz - rear.center_freq_hz()).abs() > 1.0 {
        bail!(
            "front is tuned to {:.6} MHz but rear to {:.6} MHz; they must watch the same band",
            center_hz / 1e6,
            rear.center_freq_hz() / 1e6
        );
    }
    let band = match freq_hz {
        None => BandSpec::default(),
        Some(target_hz) => {
            let half_rate_hz = front.sample_rate_hz() / 2.0;
            let inside = (target_hz - center_hz).abs() < half_rate_hz; // false for NaN
            if !inside {
                bail!(
                    "--freq-mhz {:.6} lies outside the band the sources capture, {:.6} ± {:.6} MHz",
                    target_hz / 1e6,
                    center_hz / 1e6,
                    half_rate_hz / 1e6
                );
            }
            BandSpec::AroundOffset {
                offset_hz: target_hz - center_hz,
                half_width_hz: band_khz.unwrap_or(DEFAULT_CHANNEL_KHZ) * 1e3 / 2.0,
                dc_guard_bins: DC_GUARD_BINS,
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
    if !(args.snr_margin_db >= 0.0 && args.snr_margin_db <= 100.0) {
        bail!("--snr-margin-db {}: expected a margin in [0, 100] dB", args.snr_margin_db);
    }
    let (front, rear, band) =
        open_pair(&args.front, &args.rear, args.freq_mhz, args.tune_offset_khz, args.band_khz)?;
    let sample_rate_hz = front.sample_rate_hz();
    let center_hz = front.center_freq_hz();
    let window_samples = (args.window_s * sample_rate_hz).round();
    if window_samples < args.fft_size as f64 {
        bail!(
            "--window-s {} holds {window_samples} samples at {sample_rate_hz} samples/s, fewer than one \
             --fft-size {} segment",
            args.window_s,
            args.fft_size
        );
    }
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
        writeln!(out, "{}", CSV_HEADER)?;
    }
    let mut windows = 0usize;
    let mut warned_out_of_band = false;
    for (index, event) in capture.enumerate() {
        let record = match event {
            CaptureEvent::Window { t_s, front, rear } => {
                windows += 1;
                let record = observer.observe(t_s, &front, &rear)?;
                if let (Some(o), false) = (record.out_of_band, warned_out_of_band) {
                    warned_out_of_band = true;
                    tracing::warn!(
                        "{} channel: a signal {:.1} dB louder than the channel at {:.6} MHz, outside it; \
                         it is not taken as the strength (out_of_band_db in the records; --band-khz widens \
                         the channel)",
                        o.channel,
                        o.above_channel_db,
                        (center_hz + o.offset_hz) / 1e6
                    );
                }
                record
            }
            CaptureEvent::Stalled { t_s, channel, silent_s } => {
                RadioRecord::none(t_s, NoObservation::Stalled { channel, silent_s })
            }
            CaptureEvent::Ended { t_s, channel, error: Some(error) } => {
                let record = RadioRecord::none(
                    t_s,
                    NoObservation::ChannelFailed { channel, message: error.to_string() },
                );
                write_record(&mut out, args.format, center_hz, &record)?;
                return Err(error).with_context(|| format!("{channel} channel"));
            }
            CaptureEvent::Ended { channel, error: None, .. } if windows == 0 => {
                bail!(
                    "{channel} source ended before the first window: recording shorter than one window \
                     (--window-s {} is {window_samples} samples at {sample_rate_hz} samples/s)",
                    args.window_s
                );
            }
            CaptureEvent::Ended { channel, error: None, .. } => {
                tracing::info!("{channel} source ended");
                break;
            }
        };
        write_record(&mut out, args.format, center_hz, &record)?;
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

/// The CSV header: [`Printed`]'s fields, in order.
const CSV_HEADER: &str = "t_s,front_db,rear_db,diff_db,snr_db,z,reason,out_of_band_db,out_of_band_mhz";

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
    /// A louder signal outside the channel: how much louder, dB, and where, MHz.
    out_of_band_db: Option<f64>,
    out_of_band_mhz: Option<f64>,
}

fn write_record(
    out: &mut impl Write,
    format: RecordFormat,
    center_hz: f64,
    record: &RadioRecord,
) -> anyhow::Result<()> {
    // A number that is not finite is printed as no number (null, an empty CSV field), never "inf".
    let round = |v: Option<f64>| v.filter(|v| v.is_finite()).map(|v| (v * 100.0).round() / 100.0);
    let printed = Printed {
        t_s: record.t_s,
        front_db: round(record.front_db.map(f64::from)),
        rear_db: round(record.rear_db.map(f64::from)),
        diff_db: round(record.diff_db),
        snr_db: round(record.snr_db.map(f64::from)),
        z: record.z.map(u8::from),
        reason: record.reason.as_ref().map(|r| r.to_string()),
        out_of_band_db: round(record.out_of_band.map(|o| f64::from(o.above_channel_db))),
        out_of_band_mhz: record.out_of_band.map(|o| ((center_hz + o.offset_hz) / 1e3).round() / 1e3),
    };
    match format {
        RecordFormat::Json => writeln!(out, "{}", serde_json::to_string(&printed)?)?,
        RecordFormat::Csv => {
            // The csv crate quotes a reason that holds a comma or a quote (device errors can).
            let mut row = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
            row.serialize(&printed)?;
            out.write_all(&row.into_inner().map_err(|e| anyhow::anyhow!("{}", e.error()))?)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn csv_of(reason: &str) -> String {
        let record = RadioRecord::none(
            1.5,
            NoObservation::ChannelFailed {
                channel: foxhunt_core::antenna::Antenna::Front,
                message: reason.into(),
            },
        );
        let mut out = Vec::new();
        write_record(&mut out, RecordFormat::Csv, 433.92e6, &record).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn csv_header_names_every_printed_field_in_order() {
        let mut with_header = csv::Writer::from_writer(Vec::new());
        with_header
            .serialize(Printed {
                t_s: 0.0,
                front_db: None,
                rear_db: None,
                diff_db: None,
                snr_db: None,
                z: None,
                reason: None,
                out_of_band_db: None,
                out_of_band_mhz: None,
            })
            .unwrap();
        let text = String::from_utf8(with_header.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), CSV_HEADER);
    }

    #[test]
    fn a_reason_with_commas_and_quotes_stays_one_field() {
        let line = csv_of("usb: error, \"pipe\" broke");
        let mut reader = csv::ReaderBuilder::new().has_headers(false).from_reader(line.as_bytes());
        let row = reader.records().next().unwrap().unwrap();
        assert_eq!(row.len(), CSV_HEADER.split(',').count(), "{line}");
        assert!(row[6].contains("usb: error, \"pipe\" broke"), "{line}");
    }
}
