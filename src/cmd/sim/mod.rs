//! `foxhunt sim ...`: the paper's simulation study (table, sweeps, trace) and shard merging.

mod plot;

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use foxhunt_core::antenna::AntennaModel;
use foxhunt_sim::studies::{self, TracePoint};
use foxhunt_sim::{PolicyKind, Preset, SensorKind, Shard, SimConfig, Study, StudyResult};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

#[derive(Debug, Args)]
pub struct SimArgs {
    #[command(subcommand)]
    command: SimCommand,
}

#[derive(Debug, Subcommand)]
enum SimCommand {
    /// The paper's table: FOV greedy/random, IB greedy/random, RFB greedy on the same trials.
    Table {
        /// Only these rows, e.g. `fov-greedy,ib-random` (default: all five).
        #[arg(long, value_delimiter = ',')]
        rows: Vec<String>,
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        hunt: HuntArgs,
    },
    /// One hunt configuration over lists of cone widths and mistake rates, or of sample rates.
    Sweep {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        hunt: HuntArgs,
    },
    /// Named variants on the same trials: each one's mean and its paired difference to the first.
    ///
    /// Example: `foxhunt sim compare --preset paper --variant paper= --variant yaw30='--yaw-rates-deg-s 0,10,30'`.
    /// Options given outside `--variant` apply to every variant; a variant's own flags override them.
    Compare {
        /// NAME=FLAGS, FLAGS being `sim` options (quoted, space-separated); repeat for each variant.
        #[arg(long = "variant", required = true)]
        variants: Vec<String>,
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        hunt: HuntArgs,
    },
    /// One hunt of IB, FOV and RFB on one target: belief max-norm against time.
    Trace {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Directory for trace.csv and trace.png.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        #[command(flatten)]
        model: ModelArgs,
    },
    /// Joins shard results (`--shard K/N` runs) into one result.
    Merge {
        /// The shards' JSON files (written by `--out` or `--format json`).
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    Text,
    Json,
    Csv,
}

/// A variant's own flags, parsed like the command line's.
#[derive(Debug, Parser)]
struct VariantCli {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    hunt: HuntArgs,
}

/// How many trials, where the results go, how to split the work.
#[derive(Debug, Args)]
struct RunArgs {
    #[arg(long, default_value_t = 1000)]
    trials: u64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    /// Directory for the JSON and CSV results and the PNG figure.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Run only shard K of N (1-based) of the trials; join the shards with `foxhunt sim merge`.
    #[arg(long)]
    shard: Option<Shard>,
}

/// The model's parameters. Each one left out takes its value from `--preset`: `paper` (the paper's
/// model exactly; the default of `table`, `sweep` and `trace`, which are the paper's studies) or
/// `product` (the best configuration measured; the default of `compare`).
#[derive(Debug, Clone, Default, Args)]
struct ModelArgs {
    /// Starting values for every option below.
    #[arg(long, value_enum)]
    preset: Option<PresetArg>,
    /// Side of the square search area, m [200].
    #[arg(long)]
    area_m: Option<f64>,
    /// Cell size, m [5].
    #[arg(long)]
    cell_m: Option<f64>,
    /// FOV cone width α, degrees [120] (a comma-separated list in `sweep`).
    #[arg(long, value_delimiter = ',')]
    cone_width_deg: Option<Vec<f64>>,
    /// FOV mistake rate μ [0.1] (a list in `sweep`).
    #[arg(long, value_delimiter = ',')]
    mistake_rate: Option<Vec<f64>>,
    /// Observations per second [1] (a list in `sweep`).
    #[arg(long, value_delimiter = ',')]
    rate_hz: Option<Vec<f64>>,
    /// Bearing noise of the IB and RFB sensors, degrees [5].
    #[arg(long)]
    bearing_sd_deg: Option<f64>,
    /// Use the exact Gaussian density for bearings instead of the paper's 10° bin mass.
    #[arg(long)]
    bearing_density: bool,
    /// Cruise speed, m/s [5].
    #[arg(long)]
    speed_mps: Option<f64>,
    /// Yaw-rate magnitudes, each used in both directions [paper 0,10; product 0,10,30,60].
    #[arg(long, value_delimiter = ',')]
    yaw_rates_deg_s: Option<Vec<f64>>,
    /// Add the three hover actions.
    #[arg(long)]
    hover: bool,
    /// Planner's bonus for closing on the transmitter, nats [paper 0; product 0.3].
    #[arg(long)]
    approach_nats: Option<f64>,
    /// Duration of one rotate-for-bearing rotation, s [24].
    #[arg(long)]
    rotation_s: Option<f64>,
    /// Localized when the belief max-norm reaches this [0.5].
    #[arg(long)]
    threshold: Option<f64>,
    /// Trials still running at this time stop and are counted as capped, s [2000].
    #[arg(long)]
    max_time_s: Option<f64>,
    /// Noise σ of the front-minus-rear difference for `soft` and `fov-calibrated`, dB [5].
    #[arg(long)]
    soft_sd_db: Option<f64>,
    /// Antenna model file (TOML, written by `foxhunt calibrate`) [the shipped default].
    #[arg(long)]
    antenna_model: Option<PathBuf>,
    /// Likelihood samples per cell side in the filter [paper 1; product 4].
    #[arg(long)]
    subcells: Option<usize>,
    /// Ring around the area for the "transmitter is outside" hypothesis, m [paper 0; product 50].
    #[arg(long)]
    outside_margin_m: Option<f64>,
    /// Prior probability of that hypothesis [paper 0; product 0.05].
    #[arg(long)]
    outside_prior: Option<f64>,
    /// The vehicle stays within the area grown by this margin, m [paper: anywhere; product 50].
    #[arg(long)]
    geofence_margin_m: Option<f64>,
    /// Filter: prior deviation of the soft sensor's residual channel offset, marginalised, dB [0].
    #[arg(long)]
    offset_prior_sd_db: Option<f64>,
    /// World: draw FOV bits from the antenna model's dB differences, not the cone model.
    #[arg(long)]
    antenna_world: bool,
    /// World: the true cone-model mistake rate (default: the modelled one).
    #[arg(long)]
    true_mistake_rate: Option<f64>,
    /// World: the true noise σ of the difference, dB (default: the modelled one).
    #[arg(long)]
    true_soft_sd_db: Option<f64>,
    /// World: an uncalibrated channel offset left in every difference, dB.
    #[arg(long)]
    offset_error_db: Option<f64>,
    /// World: AR(1) correlation of the noise from tick to tick.
    #[arg(long)]
    noise_rho: Option<f64>,
    /// World: put the transmitter up to this far outside the search area, m.
    #[arg(long)]
    target_outside_m: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PresetArg {
    Paper,
    Product,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SensorArg {
    Fov,
    FovCalibrated,
    Soft,
    Ib,
    Rfb,
}

impl From<SensorArg> for SensorKind {
    fn from(s: SensorArg) -> Self {
        match s {
            SensorArg::Fov => SensorKind::Fov,
            SensorArg::FovCalibrated => SensorKind::FovCalibrated,
            SensorArg::Soft => SensorKind::Soft,
            SensorArg::Ib => SensorKind::Ib,
            SensorArg::Rfb => SensorKind::Rfb,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PlannerArg {
    Greedy,
    TwoStep,
    Random,
}

impl From<PlannerArg> for PolicyKind {
    fn from(p: PlannerArg) -> Self {
        match p {
            PlannerArg::Greedy => PolicyKind::Greedy,
            PlannerArg::TwoStep => PolicyKind::TwoStep,
            PlannerArg::Random => PolicyKind::Random,
        }
    }
}

/// Which sensor and planner (for `sweep`, `compare` and filtering `table` rows).
#[derive(Debug, Clone, Default, Args)]
struct HuntArgs {
    /// Sensing modality [paper fov; product soft].
    #[arg(long, value_enum)]
    sensor: Option<SensorArg>,
    /// Planner [greedy].
    #[arg(long, value_enum)]
    planner: Option<PlannerArg>,
}

impl ModelArgs {
    /// `base` with every option given here applied on top.
    fn apply(&self, mut c: SimConfig) -> anyhow::Result<SimConfig> {
        if let Some(p) = self.preset {
            c = SimConfig::preset(match p {
                PresetArg::Paper => Preset::Paper,
                PresetArg::Product => Preset::Product,
            });
        }
        let first = |v: &Option<Vec<f64>>| v.as_ref().and_then(|l| l.first().copied());
        macro_rules! set {
            ($field:ident) => {
                if let Some(v) = self.$field {
                    c.$field = v;
                }
            };
        }
        set!(area_m);
        set!(cell_m);
        set!(bearing_sd_deg);
        set!(speed_mps);
        set!(rotation_s);
        set!(threshold);
        set!(max_time_s);
        set!(soft_sd_db);
        set!(subcells);
        set!(outside_margin_m);
        set!(outside_prior);
        set!(approach_nats);
        set!(offset_prior_sd_db);
        if self.geofence_margin_m.is_some() {
            c.geofence_margin_m = self.geofence_margin_m;
        }
        if let Some(v) = first(&self.cone_width_deg) {
            c.cone_width_deg = v;
        }
        if let Some(v) = first(&self.mistake_rate) {
            c.mistake_rate = v;
        }
        if let Some(v) = first(&self.rate_hz) {
            c.rate_hz = v;
        }
        if let Some(v) = &self.yaw_rates_deg_s {
            c.yaw_rates_deg_s = v.clone();
        }
        c.bearing_density |= self.bearing_density;
        c.hover |= self.hover;
        if let Some(path) = &self.antenna_model {
            let text =
                std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
            let model = AntennaModel::from_toml_str(&text).with_context(|| format!("{}", path.display()))?;
            c.antenna_model = Some(model);
        }
        c.truth.antenna_world |= self.antenna_world;
        if self.true_mistake_rate.is_some() {
            c.truth.mistake_rate = self.true_mistake_rate;
        }
        if self.true_soft_sd_db.is_some() {
            c.truth.soft_sd_db = self.true_soft_sd_db;
        }
        if let Some(v) = self.offset_error_db {
            c.truth.offset_error_db = v;
        }
        if let Some(v) = self.noise_rho {
            c.truth.noise_rho = v;
        }
        if self.target_outside_m.is_some() {
            c.truth.target_outside_m = self.target_outside_m;
        }
        c.validate()?;
        Ok(c)
    }

    /// The configuration starting from preset `default` (unless `--preset` is given); lists are only
    /// meaningful for `sweep`.
    fn single(&self, default: Preset) -> anyhow::Result<SimConfig> {
        for (name, list) in [
            ("cone-width-deg", &self.cone_width_deg),
            ("mistake-rate", &self.mistake_rate),
            ("rate-hz", &self.rate_hz),
        ] {
            if list.as_ref().is_some_and(|l| l.len() != 1) {
                bail!("--{name}: expected one value here (lists are for `foxhunt sim sweep`)");
            }
        }
        self.apply(SimConfig::preset(default))
    }

    /// The preset these options start from.
    fn preset_or(&self, default: Preset) -> Preset {
        match self.preset {
            Some(PresetArg::Paper) => Preset::Paper,
            Some(PresetArg::Product) => Preset::Product,
            None => default,
        }
    }
}

pub fn run(args: SimArgs) -> anyhow::Result<()> {
    match args.command {
        SimCommand::Table { rows, run, model, hunt } => {
            let config = model.single(Preset::Paper)?;
            let mut study = studies::table(&config, run.seed, run.trials);
            if let Some(sensor) = hunt.sensor {
                let sensor = SensorKind::from(sensor);
                study.cases.retain(|c| c.sensor == sensor);
                if study.cases.is_empty() {
                    bail!("--sensor: the table has rows for fov, ib and rfb only");
                }
            }
            if let Some(planner) = hunt.planner {
                let planner = PolicyKind::from(planner);
                study.cases.retain(|c| c.policy == planner);
            }
            if !rows.is_empty() {
                let known: Vec<String> = study.cases.iter().map(|c| c.label.replace(' ', "-")).collect();
                if let Some(bad) = rows.iter().find(|r| !known.contains(r)) {
                    bail!("--rows: expected some of {}, got {bad:?}", known.join(","));
                }
                study.cases.retain(|c| rows.contains(&c.label.replace(' ', "-")));
            }
            execute(&study, &run, "table")
        }
        SimCommand::Sweep { run, model, hunt } => {
            let config = model.apply(SimConfig::preset(Preset::Paper))?;
            let list = |v: &Option<Vec<f64>>| v.clone().unwrap_or_default();
            let (alphas, mus, rates) =
                (list(&model.cone_width_deg), list(&model.mistake_rate), list(&model.rate_hz));
            let mut study = studies::sweep(&config, run.seed, run.trials, &alphas, &mus, &rates);
            for case in &mut study.cases {
                case.sensor =
                    hunt.sensor.map_or(model.preset_or(Preset::Paper).default_sensor(), SensorKind::from);
                case.policy = hunt.planner.map_or(PolicyKind::Greedy, PolicyKind::from);
                case.config.validate()?;
            }
            let name = if rates.len() > 1 { "sweep-rate" } else { "sweep-cone" };
            execute(&study, &run, name)
        }
        SimCommand::Compare { variants, run, model, hunt } => {
            let base = model.single(Preset::Product)?;
            let mut cases = Vec::new();
            for spec in &variants {
                let (name, flags) = spec
                    .split_once('=')
                    .ok_or_else(|| anyhow::anyhow!("--variant: expected NAME=FLAGS, got {spec:?}"))?;
                let parsed =
                    VariantCli::try_parse_from(std::iter::once("variant").chain(flags.split_whitespace()))
                        .map_err(|e| anyhow::anyhow!("--variant {name}: {e}"))?;
                let config = parsed.model.apply(base.clone()).with_context(|| format!("--variant {name}"))?;
                let pick = |v: &HuntArgs| v.sensor.map(SensorKind::from);
                let preset = parsed.model.preset_or(model.preset_or(Preset::Product));
                let sensor = pick(&parsed.hunt).or(pick(&hunt)).unwrap_or(preset.default_sensor());
                let policy =
                    parsed.hunt.planner.or(hunt.planner).map_or(PolicyKind::Greedy, PolicyKind::from);
                cases.push(foxhunt_sim::Case {
                    label: name.to_string(),
                    sensor,
                    policy,
                    config,
                    paper_s: None,
                });
            }
            let study = Study { kind: "compare".into(), seed: run.seed, trials: run.trials, cases };
            execute(&study, &run, "compare")
        }
        SimCommand::Trace { seed, out, model } => {
            let config = model.single(Preset::Paper)?;
            let points = studies::trace(&config, seed)?;
            write_trace(&points, &out)
        }
        SimCommand::Merge { inputs, format, out } => {
            let parts = inputs
                .iter()
                .map(|p| {
                    let text =
                        std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
                    serde_json::from_str::<StudyResult>(&text).with_context(|| {
                        format!("{}: not a foxhunt sim result (JSON written by --out)", p.display())
                    })
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            let merged = StudyResult::merge(&parts)?;
            let name = parts[0].kind.clone();
            report(&merged, format, out.as_deref(), &name)
        }
    }
}

fn execute(study: &Study, run: &RunArgs, name: &str) -> anyhow::Result<()> {
    if run.trials == 0 {
        bail!("--trials: expected at least 1");
    }
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = run.threads {
        if n == 0 {
            bail!("--threads: expected at least 1");
        }
        pool = pool.num_threads(n);
    }
    let pool = pool.build().context("starting worker threads")?;
    let total: u64 = study.cases.len() as u64
        * (0..study.trials).filter(|t| run.shard.is_none_or(|s| s.contains(*t))).count() as u64;
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} trials, {elapsed} elapsed, ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(name.to_string());
    let result = pool.install(|| study.run(run.shard, &|| bar.inc(1)))?;
    bar.finish_and_clear();
    report(&result, run.format, run.out.as_deref(), name)
}

fn csv_text(result: &StudyResult) -> String {
    let mut s = String::from(
        "label,sensor,policy,cone_width_deg,mistake_rate,rate_hz,trials,mean_s,stderr_s,median_s,p95_s,capped,hit_rate,mean_max_norm,cred95_coverage,mean_error_m,paper_s\n",
    );
    for r in &result.rows {
        let m = &r.summary;
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{},{:.4},{:.4},{:.4},{:.4},{}\n",
            r.label,
            r.sensor.name(),
            r.policy.name(),
            r.cone_width_deg,
            r.mistake_rate,
            r.rate_hz,
            m.trials,
            m.mean_s,
            m.stderr_s,
            m.median_s,
            m.p95_s,
            m.capped,
            m.hit_rate,
            m.mean_max_norm,
            m.cred95_coverage,
            m.mean_error_m,
            r.paper_s.map(|v| v.to_string()).unwrap_or_default()
        ));
    }
    s
}

fn text_table(result: &StudyResult) -> String {
    let mut s = format!(
        "{} — seed {}, {} trials{}\n",
        result.kind,
        result.seed,
        result.trials,
        result.shard.map(|sh| format!(", shard {}/{}", sh.index, sh.count)).unwrap_or_default()
    );
    s.push_str(&format!(
        "{:<28} {:>6} {:>9} {:>7} {:>8} {:>8} {:>6} {:>8} {:>7}  {}\n",
        "case",
        "trials",
        "mean s",
        "± se",
        "median",
        "p95",
        "capped",
        "paper s",
        "vs pap",
        "hit/maxnorm/cred95/err m"
    ));
    for r in &result.rows {
        let m = &r.summary;
        let (paper, ratio) = match r.paper_s {
            Some(p) => (format!("{p:.1}"), format!("{:+.1}%", 100.0 * (m.mean_s / p - 1.0))),
            None => (String::from("-"), String::from("-")),
        };
        s.push_str(&format!(
            "{:<28} {:>6} {:>9.2} {:>7.2} {:>8.1} {:>8.1} {:>6} {:>8} {:>7}  {:.2}/{:.2}/{:.2}/{:.1}\n",
            r.label,
            m.trials,
            m.mean_s,
            m.stderr_s,
            m.median_s,
            m.p95_s,
            m.capped,
            paper,
            ratio,
            m.hit_rate,
            m.mean_max_norm,
            m.cred95_coverage,
            m.mean_error_m
        ));
    }
    s
}

/// The JSON a user reads: the summary rows, and the per-trial records that `merge` needs.
fn json_text(result: &StudyResult) -> anyhow::Result<String> {
    Ok(serde_json::to_string_pretty(result)?)
}

fn compare_text(result: &StudyResult) -> String {
    let mut s = format!(
        "compare — seed {}, {} trials, paired on the same targets and streams\n",
        result.seed, result.trials
    );
    s.push_str(&format!(
        "{:<22} {:>9} {:>7} {:>10} {:>7} {:>7} {:>9} {:>7} {:>7} {:>6} {:>7}\n",
        "variant",
        "mean s",
        "± se",
        "diff s",
        "± se",
        "hit",
        "max-norm",
        "cred95",
        "err m",
        "capped",
        "outside"
    ));
    for v in foxhunt_sim::compare::compare(result) {
        s.push_str(&format!(
            "{:<22} {:>9.2} {:>7.2} {:>+10.2} {:>7.2} {:>7.3} {:>9.3} {:>7.3} {:>7.1} {:>6} {:>7}\n",
            v.name,
            v.mean_s,
            v.stderr_s,
            v.diff_s,
            if v.diff_stderr_s.is_nan() { 0.0 } else { v.diff_stderr_s },
            v.hit_rate,
            v.mean_max_norm,
            v.cred95_coverage,
            v.mean_error_m,
            v.capped,
            v.outside
        ));
    }
    s
}

fn report(result: &StudyResult, format: Format, out: Option<&Path>, name: &str) -> anyhow::Result<()> {
    let compare = result.kind == "compare";
    match format {
        Format::Text if compare => print!("{}", compare_text(result)),
        Format::Text => print!("{}", text_table(result)),
        Format::Json if compare => println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "seed": result.seed,
                "trials": result.trials,
                "variants": foxhunt_sim::compare::compare(result),
            }))?
        ),
        Format::Json => println!("{}", json_text(result)?),
        Format::Csv => print!("{}", csv_text(result)),
    }
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let stem = match result.shard {
            Some(s) => format!("{name}-shard{}of{}", s.index, s.count),
            None => name.to_string(),
        };
        let write = |ext: &str, text: String| -> anyhow::Result<PathBuf> {
            let path = dir.join(format!("{stem}.{ext}"));
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            Ok(path)
        };
        let json = write("json", json_text(result)?)?;
        let csv = write("csv", csv_text(result))?;
        let png = dir.join(format!("{stem}.png"));
        plot::study(result, &png)?;
        eprintln!("wrote {}, {}, {}", json.display(), csv.display(), png.display());
    }
    Ok(())
}

fn write_trace(points: &[TracePoint], dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut csv = String::from("modality,time_s,max_norm\n");
    for p in points {
        csv.push_str(&format!("{},{},{}\n", p.modality, p.time_s, p.max_norm));
    }
    let csv_path = dir.join("trace.csv");
    std::fs::write(&csv_path, csv).with_context(|| format!("writing {}", csv_path.display()))?;
    let png = dir.join("trace.png");
    plot::trace(points, &png)?;
    for m in ["IB", "FOV", "RFB"] {
        let last = points.iter().rfind(|p| p.modality == m);
        if let Some(p) = last {
            println!("{m}: max-norm {:.3} at {:.1} s", p.max_norm, p.time_s);
        }
    }
    eprintln!("wrote {}, {}", csv_path.display(), png.display());
    Ok(())
}
