//! Antenna commands: `moxon` (design a Moxon rectangle) and `calibrate` (fit the antenna model from a
//! rotation), issue 3. The algorithms live in `foxhunt-antenna`; this module reads files, prints, and
//! draws the calibration plot.

mod plot;

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use clap::{Args, Subcommand, ValueEnum};
use foxhunt_antenna::fit::{self, Calibration, ConeFit, OrderScore, PairedSample};
use foxhunt_antenna::{Awg, Inflation, MoxonDesign, Pairing};
use foxhunt_core::antenna::AntennaModel;
use foxhunt_core::geometry::wrap_180;

/// The cone width and mistake rate the paper chose; calibrate reports the data's mistake rate at that
/// width, and the noise σ at which the fitted curve would make that many mistakes.
const PAPER_ALPHA_DEG: f64 = 120.0;
const PAPER_MU: f64 = 0.1;
/// The mistake rate the paper measured in its flight tests (13 of 179 in-cone observations).
const FLIGHT_MU: f64 = 13.0 / 179.0;

#[derive(Debug, Subcommand)]
pub enum AntennaCommand {
    /// Moxon rectangle dimensions (cm) for a frequency and wire, from Cebik's generator regression.
    Moxon(MoxonArgs),
    /// Fit the antenna model (channel offset, mean front-minus-rear curve, σ) and the paper's cone
    /// width α and mistake rate μ from one or more rotation files.
    Calibrate(CalibrateArgs),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    Text,
    Json,
}

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("wire").required(true).args(["wire_mm", "awg"])))]
pub struct MoxonArgs {
    /// Design frequency, MHz.
    #[arg(long, allow_negative_numbers = true)]
    freq_mhz: f64,
    /// Wire diameter, mm.
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    wire_mm: Option<f64>,
    /// Wire gauge (AWG): 0000 (4/0), 000 (3/0), 00 (2/0), 0 (1/0), 1 … 40.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    awg: Option<String>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    /// Also write a NEC-2 input deck for the design to this file.
    #[arg(long, value_name = "FILE")]
    nec: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Rotation CSV files (columns antenna, relative_bearing_deg, strength). Several files are fitted
    /// jointly: one channel offset per file, one shared curve and σ.
    #[arg(required = true, value_name = "ROTATION.csv")]
    rotations: Vec<PathBuf>,
    /// Write the fitted antenna model (TOML) here.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Draw both antennas' patterns with the fitted cones, and the difference curve, into this PNG.
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
    /// Raise σ in the written model so that the fitted curve makes this mistake rate in the paper's
    /// 120° cones (e.g. 0.0726, the rate the paper measured in flight). A rotation's residual σ
    /// understates the noise in flight.
    #[arg(long, value_name = "MU")]
    inflate_to_mu: Option<f64>,
    /// When the rotations were measured, RFC 3339 (e.g. 2026-12-16T10:30:00Z), written into the model
    /// as `calibrated_utc` for `foxhunt doctor` to judge its age [now: refitting old rotations, give
    /// their date].
    #[arg(long, value_name = "TIME")]
    calibrated_utc: Option<String>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

pub fn run(command: AntennaCommand) -> anyhow::Result<()> {
    match command {
        AntennaCommand::Moxon(args) => moxon(args),
        AntennaCommand::Calibrate(args) => calibrate(args),
    }
}

#[derive(serde::Serialize)]
struct MoxonReport<'a> {
    #[serde(flatten)]
    design: &'a MoxonDesign,
    awg: Option<i32>,
    nec_file: Option<&'a Path>,
}

fn moxon(args: MoxonArgs) -> anyhow::Result<()> {
    if let Some(path) = &args.nec {
        crate::cmd::output::prepare_file("--nec", path)?;
    }
    let (wire_mm, wire_name, awg) = match (&args.wire_mm, &args.awg) {
        (Some(mm), None) => (*mm, "--wire-mm", None),
        (None, Some(gauge)) => {
            let awg: Awg = gauge.parse()?;
            (awg.diameter_mm(), "--awg", Some(awg))
        }
        // clap's argument group enforces exactly one of the two.
        _ => anyhow::bail!("give exactly one of --wire-mm and --awg"),
    };
    let design = MoxonDesign::new(args.freq_mhz, wire_mm, wire_name)?;
    if let Some(path) = &args.nec {
        std::fs::write(path, design.nec_deck())
            .with_context(|| format!("writing NEC-2 deck to {}", path.display()))?;
    }
    match args.format {
        Format::Json => {
            let report =
                MoxonReport { design: &design, awg: awg.map(Awg::gauge), nec_file: args.nec.as_deref() };
            println!("{}", serde_json::to_string_pretty(&report)?);
        }
        Format::Text => {
            let gauge = awg.map(|awg| format!(" ({awg} AWG)")).unwrap_or_default();
            println!(
                "Moxon rectangle for {} MHz, wire {:.3} mm{gauge}, wavelength {:.2} cm",
                design.freq_mhz, design.wire_diameter_mm, design.wavelength_cm
            );
            println!("  A {:7.2} cm  width of driven element and reflector", design.a_cm);
            println!("  B {:7.2} cm  driven-element tail", design.b_cm);
            println!("  C {:7.2} cm  gap between the tail ends", design.c_cm);
            println!("  D {:7.2} cm  reflector tail", design.d_cm);
            println!("  E {:7.2} cm  depth, B + C + D", design.e_cm);
            if let Some(path) = &args.nec {
                println!("wrote NEC-2 deck to {}", path.display());
            }
        }
    }
    Ok(())
}

#[derive(serde::Serialize)]
struct RotationReport<'a> {
    file: &'a str,
    pairs: usize,
    pairing: Pairing,
    closing_rows_dropped: usize,
    offset_db: f64,
}

#[derive(serde::Serialize)]
struct CalibrationReport<'a> {
    rotations: Vec<RotationReport<'a>>,
    harmonics: usize,
    model: &'a AntennaModel,
    cones_observed: ConeFit,
    /// One-sided 95% upper bound on μ from the observed bits at the fitted α.
    mu_observed_upper_95: f64,
    cones_model: ConeFit,
    paper_alpha_deg: f64,
    mistake_rate_at_paper_alpha: f64,
    samples_in_paper_cones: usize,
    /// σ at which the fitted curve gives the paper's μ = 0.1 at α = 120°, and the flight-test μ.
    sigma_for_paper_mu_db: Option<f64>,
    sigma_for_flight_mu_db: Option<f64>,
    order_selection: &'a [OrderScore],
    inflation: &'a Inflated,
    model_file: Option<&'a Path>,
    plot_file: Option<&'a Path>,
}

/// `foxhunt calibrate ROTATION --out MODEL --plot PNG [--inflate-to-mu MU]`, text report on stdout:
/// what `foxhunt rotate` runs on the rotation it has just flown. The arguments go through calibrate's
/// own parser, so the fit, its checks and its defaults are exactly the command's.
pub fn calibrate_file(
    rotation: &Path,
    out: &Path,
    plot: &Path,
    inflate_to_mu: Option<f64>,
) -> anyhow::Result<()> {
    use clap::FromArgMatches as _;
    let mut argv: Vec<std::ffi::OsString> =
        vec!["calibrate".into(), rotation.into(), "--out".into(), out.into(), "--plot".into(), plot.into()];
    if let Some(mu) = inflate_to_mu {
        argv.extend(["--inflate-to-mu".into(), mu.to_string().into()]);
    }
    let matches = CalibrateArgs::augment_args(clap::Command::new("calibrate")).try_get_matches_from(argv)?;
    calibrate(CalibrateArgs::from_arg_matches(&matches)?)
}

fn calibrate(args: CalibrateArgs) -> anyhow::Result<()> {
    if let Some(path) = &args.out {
        crate::cmd::output::prepare_file("--out", path)?;
    }
    if let Some(path) = &args.plot {
        crate::cmd::output::prepare_png("--plot", path)?;
    }
    let calibrated_at = calibrated_utc(args.calibrated_utc.as_deref())?;
    let rotations = args
        .rotations
        .iter()
        .map(|path| {
            let file = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
            Ok(foxhunt_antenna::parse_rotation_csv(
                std::io::BufReader::new(file),
                &path.display().to_string(),
            )?)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut calibration = foxhunt_antenna::calibrate(&rotations)?;
    calibration.model.calibrated_utc = Some(calibrated_at);
    let rotation_sigma_db = calibration.model.sigma_db;
    let result = args
        .inflate_to_mu
        .map(|mu| fit::inflate_sigma_to_mistake_rate(&mut calibration.model, PAPER_ALPHA_DEG, mu))
        .transpose()
        .context("--inflate-to-mu")?;
    let inflated = Inflated {
        rotation_sigma_db,
        mu: args.inflate_to_mu,
        result,
        cones: matches!(result, Some(Inflation::Raised { .. }))
            .then(|| fit::cones_from_model(&calibration.model)),
    };
    if let Some(path) = &args.out {
        std::fs::write(path, model_file_text(&calibration, &inflated))
            .with_context(|| format!("writing antenna model to {}", path.display()))?;
    }
    if let Some(path) = &args.plot {
        plot::draw(&calibration, path).with_context(|| format!("drawing {}", path.display()))?;
    }
    let (mistake_rate, in_cones) =
        fit::mistake_rate(&calibration.paired, &calibration.offsets_db, PAPER_ALPHA_DEG);
    let harmonics = calibration.model.cos_db.len() - 1;
    let observed = calibration.cones_observed;
    let figures = Figures {
        mistake_rate,
        in_cones,
        mu_observed_upper_95: fit::rate_upper_95(observed.mistakes as u64, observed.in_cones as u64),
        sigma_for_paper_mu_db: fit::sigma_for_mistake_rate(&calibration.model, PAPER_ALPHA_DEG, PAPER_MU),
        sigma_for_flight_mu_db: fit::sigma_for_mistake_rate(&calibration.model, PAPER_ALPHA_DEG, FLIGHT_MU),
    };
    match args.format {
        Format::Json => {
            let report = CalibrationReport {
                rotations: calibration
                    .paired
                    .iter()
                    .zip(&calibration.offsets_db)
                    .map(|(p, &offset_db)| RotationReport {
                        file: &p.source,
                        pairs: p.samples.len(),
                        pairing: p.pairing,
                        closing_rows_dropped: p.closing_rows_dropped,
                        offset_db,
                    })
                    .collect(),
                harmonics,
                model: &calibration.model,
                cones_observed: observed,
                mu_observed_upper_95: figures.mu_observed_upper_95,
                cones_model: calibration.cones_model,
                paper_alpha_deg: PAPER_ALPHA_DEG,
                mistake_rate_at_paper_alpha: figures.mistake_rate,
                samples_in_paper_cones: figures.in_cones,
                sigma_for_paper_mu_db: figures.sigma_for_paper_mu_db,
                sigma_for_flight_mu_db: figures.sigma_for_flight_mu_db,
                order_selection: &calibration.order_scores,
                inflation: &inflated,
                model_file: args.out.as_deref(),
                plot_file: args.plot.as_deref(),
            };
            println!("{}", serde_json::to_string_pretty(&report)?);
        }
        Format::Text => print_text(&calibration, &figures, &inflated, &args),
    }
    Ok(())
}

/// `--calibrated-utc` checked, or now (to the second), as RFC 3339.
fn calibrated_utc(given: Option<&str>) -> anyhow::Result<String> {
    use time::format_description::well_known::Rfc3339;
    let at = match given {
        Some(text) => time::OffsetDateTime::parse(text, &Rfc3339).with_context(|| {
            format!("--calibrated-utc {text:?}: expected an RFC 3339 time such as 2026-12-16T10:30:00Z")
        })?,
        None => time::OffsetDateTime::now_utc().replace_nanosecond(0).context("the clock")?,
    };
    Ok(at.format(&Rfc3339)?)
}

/// What `--inflate-to-mu` changed.
#[derive(serde::Serialize)]
struct Inflated {
    /// σ of the fit, before any inflation; the model's `sigma_db` is the value after.
    rotation_sigma_db: f64,
    mu: Option<f64>,
    /// Raised, or kept because m(b) already makes that many mistakes.
    result: Option<Inflation>,
    /// Cone model closest to the soft model with the raised σ.
    cones: Option<ConeFit>,
}

/// Figures derived from a calibration for the report.
struct Figures {
    mistake_rate: f64,
    in_cones: usize,
    mu_observed_upper_95: f64,
    sigma_for_paper_mu_db: Option<f64>,
    sigma_for_flight_mu_db: Option<f64>,
}

fn file_name(source: &str) -> String {
    Path::new(source).file_name().map_or_else(|| source.to_string(), |n| n.to_string_lossy().into_owned())
}

/// The model TOML with a comment header recording where it came from and the figures the model file
/// has no field for (the parser ignores comments).
fn model_file_text(calibration: &Calibration, inflated: &Inflated) -> String {
    let sources: Vec<String> = calibration.paired.iter().map(|p| file_name(&p.source)).collect();
    let offsets: Vec<String> = calibration.offsets_db.iter().map(|o| format!("{o:+.3}")).collect();
    let (observed, model) = (calibration.cones_observed, calibration.cones_model);
    format!(
        "# foxhunt antenna model, fitted by `foxhunt calibrate` from {}.\n\
         # d = front_db - rear_db = offset_db + m(b) + N(0, sigma_db^2), b = relative bearing,\n\
         # m(b) = sum over k of cos_db[k] cos(k b) + sin_db[k] sin(k b).\n\
         # {} paired samples; {} harmonics (BIC); channel offset per rotation, dB: {}.\n\
         # Cones: alpha = {:.0} deg, mu = {:.3} (max likelihood of the observed bits); \
         alpha = {:.0} deg, mu = {:.3} (closest to the soft model).\n",
        sources.join(", "),
        calibration.sample_count(),
        calibration.model.cos_db.len() - 1,
        offsets.join(", "),
        observed.alpha_deg,
        observed.mu,
        model.alpha_deg,
        model.mu,
    ) + &inflation_comment(inflated)
        + &calibration.model.to_toml_string()
}

fn inflation_comment(inflated: &Inflated) -> String {
    match (inflated.mu, inflated.result, inflated.cones) {
        (Some(mu), Some(Inflation::Raised { from_db, to_db }), Some(cones)) => format!(
            "# sigma_db raised from the rotation residual {from_db:.3} dB to {to_db:.3} dB so that m(b) makes \
             mistake rate {mu} in {PAPER_ALPHA_DEG:.0} deg cones (`--inflate-to-mu {mu}`); closest cones then: \
             alpha = {:.0} deg, mu = {:.3}.\n",
            cones.alpha_deg, cones.mu
        ),
        (Some(mu), Some(Inflation::Kept { sigma_db, mistake_rate }), _) => format!(
            "# sigma_db kept at the rotation residual {sigma_db:.3} dB: m(b) already makes mistake rate \
             {mistake_rate:.3} >= {mu} in {PAPER_ALPHA_DEG:.0} deg cones (`--inflate-to-mu {mu}`).\n"
        ),
        _ => String::new(),
    }
}

fn print_text(calibration: &Calibration, figures: &Figures, inflated: &Inflated, args: &CalibrateArgs) {
    for (paired, offset_db) in calibration.paired.iter().zip(&calibration.offsets_db) {
        let pairing = match paired.pairing {
            Pairing::SameInstants => {
                "front and rear read at the same instants, paired row by row".to_string()
            }
            Pairing::InterpolatedOnto(antenna) => {
                format!("interpolated onto the {antenna:?} antenna's bearings")
            }
        };
        println!("{}: {} pairs ({pairing})", paired.source, paired.samples.len());
        if paired.closing_rows_dropped > 0 {
            println!("  dropped {} closing row(s) repeating the first reading", paired.closing_rows_dropped);
        }
        println!("  channel offset (front − rear, mean over the turn): {offset_db:+.2} dB");
    }
    let model = &calibration.model;
    let harmonics = model.cos_db.len() - 1;
    println!("mean curve m(b): {harmonics} harmonics, chosen by BIC (n = {})", calibration.sample_count());
    for k in 1..=harmonics {
        println!("  k={k}: cos {:+7.3} dB  sin {:+7.3} dB", model.cos_db[k], model.sin_db[k]);
    }
    println!("residual σ: {:.2} dB", inflated.rotation_sigma_db);
    let cone_line = |label: &str, cones: &ConeFit| {
        println!(
            "{label}: α = {:.0}° (likelihood flat over {:.0}°–{:.0}°), μ = {:.3}",
            cones.alpha_deg, cones.alpha_range_deg.0, cones.alpha_range_deg.1, cones.mu
        );
    };
    let observed = &calibration.cones_observed;
    cone_line("cones, max likelihood of the observed bits", observed);
    println!(
        "  {:.0} wrong of {:.0} in the cones; μ ≤ {:.3} with 95% confidence",
        observed.mistakes, observed.in_cones, figures.mu_observed_upper_95
    );
    cone_line("cones, closest to the soft model Φ(m(b)/σ)", &calibration.cones_model);
    println!(
        "at the paper's α = {PAPER_ALPHA_DEG:.0}°: {} samples in the cones, mistake rate {:.3}",
        figures.in_cones, figures.mistake_rate
    );
    let sigma_text =
        |sigma: Option<f64>| sigma.map_or_else(|| "not reached".to_string(), |s| format!("{s:.2} dB"));
    println!(
        "noise σ at which m(b) gives μ = {PAPER_MU} (paper) at α = {PAPER_ALPHA_DEG:.0}°: {}; μ = {FLIGHT_MU:.3} (paper's flights): {}",
        sigma_text(figures.sigma_for_paper_mu_db),
        sigma_text(figures.sigma_for_flight_mu_db)
    );
    println!("order selection:");
    for score in &calibration.order_scores {
        let mark = if score.harmonics == harmonics { " <" } else { "" };
        println!(
            "  K={:2}  p={:2}  σ={:.2} dB  BIC={:8.2}{mark}",
            score.harmonics, score.parameters, score.residual_sd_db, score.bic
        );
    }
    match (inflated.mu, inflated.result, &inflated.cones) {
        (Some(mu), Some(Inflation::Raised { to_db, .. }), Some(cones)) => {
            println!("model σ raised to {to_db:.2} dB to give μ = {mu} at α = {PAPER_ALPHA_DEG:.0}°");
            cone_line("  cones closest to the soft model with that σ", cones);
        }
        (Some(mu), Some(Inflation::Kept { sigma_db, mistake_rate }), _) => println!(
            "model σ kept at {sigma_db:.2} dB: m(b) already gives μ = {mistake_rate:.3} ≥ {mu} at α = {PAPER_ALPHA_DEG:.0}°"
        ),
        _ => {}
    }
    if let Some(path) = &args.out {
        println!("wrote antenna model to {}", path.display());
    }
    if let Some(path) = &args.plot {
        println!("wrote plot to {}", path.display());
    }
}

/// Points of one paired rotation relative to its channel offset: (bearing in (−180, 180], d − offset).
fn centred(samples: &[PairedSample], offset_db: f64) -> Vec<(f64, f64)> {
    samples.iter().map(|s| (wrap_180(s.rel_bearing_deg), s.diff_db() - offset_db)).collect()
}
