//! `foxhunt sim ...`: the paper's simulation study (table, sweeps, trace) and shard merging.

mod plot;
mod trace_journal;

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use foxhunt_core::Preset;
use foxhunt_sim::paper::TableRow;
use foxhunt_sim::studies::{self, TraceModality, TracePoint};
use foxhunt_sim::{Shard, SimConfig, Study, StudyKind, StudyResult};

use crate::cmd::settings::HuntFlags;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use trace_journal::TraceJournal;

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
        rows: Vec<TableRow>,
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        model: ModelArgs,
    },
    /// One hunt configuration over lists of cone widths and mistake rates, or of sample rates.
    Sweep {
        #[command(flatten)]
        run: RunArgs,
        #[command(flatten)]
        model: ModelArgs,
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
    },
    /// One hunt of IB, FOV and RFB on one target: belief max-norm against time.
    Trace {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Directory for trace.csv and trace.png.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Also write each hunt as a journal, DIR/ib, DIR/fov and DIR/rfb, with the true transmitter
        /// and world in its header (for `foxhunt analyze` and `replay`).
        #[arg(long, value_name = "DIR")]
        journal: Option<PathBuf>,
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
    /// Worker threads (default: all cores; at most 4 per core). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Run only shard K of N (1-based) of the trials; join the shards with `foxhunt sim merge`.
    #[arg(long)]
    shard: Option<Shard>,
}

/// The hunt's settings, and how the simulated world differs from them. Each setting left out takes
/// its value from `--preset`: `paper` (the paper's model exactly; the default of `table`, `sweep` and
/// `trace`, which are the paper's studies) or `product` (the best configuration measured; the default
/// of `compare`).
#[derive(Debug, Clone, Default, Args)]
struct ModelArgs {
    #[command(flatten)]
    hunt: HuntFlags,
    #[command(flatten)]
    world: WorldArgs,
}

/// Where the simulated world differs from the model the hunt assumes.
#[derive(Debug, Clone, Default, Args)]
struct WorldArgs {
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
    /// World: with --target-outside-m, no nearer to the area than this, m.
    #[arg(long)]
    target_outside_min_m: Option<f64>,
    /// World: wind, m/s; the vehicle's velocity is off its command by gusts of a third of it.
    #[arg(long)]
    wind_mps: Option<f64>,
    /// World: GPS error on the pose the filter is given, m (each axis, independent per tick).
    #[arg(long)]
    pose_sd_m: Option<f64>,
    /// World: the transmitter walks at this speed, m/s (a correlated random walk with stops).
    #[arg(long)]
    target_speed_mps: Option<f64>,
    /// Scoring: a hunt succeeds when it claims a location this close to the transmitter, m [10].
    #[arg(long)]
    success_radius_m: Option<f64>,
    /// World: the transmitter is on the air this share of the ticks, in bursts [1].
    #[arg(long)]
    duty: Option<f64>,
    /// World: mean length of a burst on the air, s [3].
    #[arg(long)]
    burst_s: Option<f64>,
    /// World: the louder channel's SNR at 100 m, dB; a tick whose SNR (less path loss and shadowing)
    /// is under the radio's 6 dB margin is a silence [none: always heard when on].
    #[arg(long)]
    ref_snr_db: Option<f64>,
    /// World: path-loss exponent, 10 n dB per decade of distance [2].
    #[arg(long)]
    path_loss_exponent: Option<f64>,
    /// World: tick-to-tick deviation of the SNR, dB [4].
    #[arg(long)]
    shadow_sd_db: Option<f64>,
    /// World: transmitters on the frequency, 1 or 2 (each antenna receives both) [1].
    #[arg(long)]
    targets: Option<usize>,
    /// World: with two, the second's power over the first's, dB [0].
    #[arg(long)]
    second_power_db: Option<f64>,
    /// World: with two, the second at least this far from the first, m [60].
    #[arg(long)]
    target_separation_m: Option<f64>,
    /// World: with two, their carriers' spacing, Hz; within a bin (2344 Hz) their powers add, further
    /// apart each channel reads the larger [0].
    #[arg(long)]
    carrier_spacing_hz: Option<f64>,
}

impl ModelArgs {
    /// `base` with every option given here applied on top.
    fn apply(&self, mut c: SimConfig) -> anyhow::Result<SimConfig> {
        c.hunt = self.hunt.apply(c.hunt)?;
        let (w, t) = (&self.world, &mut c.truth);
        t.antenna_world |= w.antenna_world;
        if w.true_mistake_rate.is_some() {
            t.mistake_rate = w.true_mistake_rate;
        }
        if w.true_soft_sd_db.is_some() {
            t.soft_sd_db = w.true_soft_sd_db;
        }
        if let Some(v) = w.offset_error_db {
            t.offset_error_db = v;
        }
        if let Some(v) = w.noise_rho {
            t.noise_rho = v;
        }
        if w.target_outside_m.is_some() {
            t.target_outside_m = w.target_outside_m;
        }
        if w.ref_snr_db.is_some() {
            t.ref_snr_db = w.ref_snr_db;
        }
        if let Some(n) = w.targets {
            t.targets = n;
        }
        for (v, field) in [
            (w.target_outside_min_m, &mut t.target_outside_min_m),
            (w.wind_mps, &mut t.wind_mps),
            (w.pose_sd_m, &mut t.pose_sd_m),
            (w.target_speed_mps, &mut t.target_speed_mps),
            (w.success_radius_m, &mut t.success_radius_m),
            (w.duty, &mut t.duty),
            (w.burst_s, &mut t.burst_s),
            (w.path_loss_exponent, &mut t.path_loss_exponent),
            (w.shadow_sd_db, &mut t.shadow_sd_db),
            (w.second_power_db, &mut t.second_power_db),
            (w.target_separation_m, &mut t.target_separation_m),
            (w.carrier_spacing_hz, &mut t.carrier_spacing_hz),
        ] {
            if let Some(v) = v {
                *field = v;
            }
        }
        c.validate()?;
        Ok(c)
    }

    /// The configuration starting from preset `default` (unless `--preset` is given); lists are only
    /// meaningful for `sweep`.
    fn single(&self, default: Preset) -> anyhow::Result<SimConfig> {
        self.hunt.check_single()?;
        self.apply(SimConfig::preset(default))
    }
}

/// Worker threads per core that `--threads` may ask for: enough to cover a core's waits, and no
/// more, so that a typo like `--threads 5000` is an error, not minutes of thread spawning.
const THREADS_PER_CORE: usize = 4;

pub fn run(args: SimArgs) -> anyhow::Result<()> {
    match args.command {
        SimCommand::Table { rows, run, model } => {
            let config = model.single(Preset::Paper)?;
            let mut chosen: Vec<TableRow> = TableRow::ALL.to_vec();
            if let Some(sensor) = model.hunt.sensor {
                chosen.retain(|r| r.sensor() == sensor);
                if chosen.is_empty() {
                    bail!("--sensor: the table has rows for fov, ib and rfb only");
                }
            }
            if let Some(planner) = model.hunt.planner {
                chosen.retain(|r| r.planner() == planner);
            }
            if !rows.is_empty() {
                chosen.retain(|r| rows.contains(r));
            }
            if chosen.is_empty() {
                let names: Vec<String> = TableRow::ALL.iter().map(|r| r.name()).collect();
                bail!("--rows / --sensor / --planner: no row of the table ({}) is left", names.join(", "));
            }
            execute(&studies::table(&config, run.seed, run.trials, &chosen), &run)
        }
        SimCommand::Sweep { run, model } => {
            let config = model.apply(SimConfig::preset(Preset::Paper))?;
            let list = |v: &Option<Vec<f64>>| v.clone().unwrap_or_default();
            let h = &model.hunt;
            let (alphas, mus, rates) = (list(&h.cone_width_deg), list(&h.mistake_rate), list(&h.rate_hz));
            let study = studies::sweep(&config, run.seed, run.trials, &alphas, &mus, &rates);
            for case in &study.cases {
                case.config.validate()?;
            }
            execute(&study, &run)
        }
        SimCommand::Compare { variants, run, model } => {
            let base = model.single(Preset::Product)?;
            let mut cases: Vec<foxhunt_sim::Case> = Vec::new();
            for spec in &variants {
                let (name, flags) = spec
                    .split_once('=')
                    .ok_or_else(|| anyhow::anyhow!("--variant: expected NAME=FLAGS, got {spec:?}"))?;
                if name.trim().is_empty() {
                    bail!("--variant {spec:?}: the variant needs a name before '='");
                }
                if cases.iter().any(|c| c.label == name) {
                    bail!("--variant {name}: two variants are named {name:?}; each needs its own name");
                }
                let parsed =
                    VariantCli::try_parse_from(std::iter::once("variant").chain(flags.split_whitespace()))
                        .map_err(|e| anyhow::anyhow!("--variant {name}: {e}"))?;
                parsed.model.hunt.check_single().with_context(|| format!("--variant {name}"))?;
                let config = parsed.model.apply(base.clone()).with_context(|| format!("--variant {name}"))?;
                cases.push(foxhunt_sim::Case { label: name.to_string(), config, paper_s: None });
            }
            let study = Study { kind: StudyKind::Compare, seed: run.seed, trials: run.trials, cases };
            execute(&study, &run)
        }
        SimCommand::Trace { seed, out, journal, model } => {
            let config = model.single(Preset::Paper)?;
            crate::cmd::output::prepare_dir("--out", &out)?;
            if let Some(dir) = &journal {
                crate::cmd::output::prepare_dir("--journal", dir)?;
            }
            let points = match &journal {
                None => studies::trace(&config, seed)?,
                Some(dir) => {
                    let (points, journals) =
                        studies::trace_observed(&config, seed, |run| TraceJournal::create(dir, run, seed))?;
                    for j in journals {
                        eprintln!("wrote {}", j.finish()?.display());
                    }
                    points
                }
            };
            write_trace(&points, &out)
        }
        SimCommand::Merge { inputs, format, out } => {
            if let Some(dir) = &out {
                crate::cmd::output::prepare_dir("--out", dir)?;
            }
            let parts = inputs.iter().map(|p| read_result(p)).collect::<anyhow::Result<Vec<_>>>()?;
            let merged = StudyResult::merge(&parts).map_err(|e| match e {
                // Every input was checked on reading: what is left is how they fit together.
                foxhunt_sim::StudyError::Input { input, reason } => {
                    anyhow::anyhow!("{}: {reason}", inputs[input - 1].display())
                }
                other => other.into(),
            })?;
            report(&merged, format, out.as_deref())
        }
    }
}

/// A result written by `--out` or `--format json`, checked whole; errors name the file.
fn read_result(path: &Path) -> anyhow::Result<StudyResult> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let result = serde_json::from_str::<StudyResult>(&text).with_context(|| {
        format!("{}: not a foxhunt sim result (JSON written by --out or --format json)", path.display())
    })?;
    result.check().with_context(|| format!("{}: not a result a study can have produced", path.display()))?;
    Ok(result)
}

/// The worker pool `--threads` asks for, refused beyond `THREADS_PER_CORE` per core.
fn worker_pool(threads: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let most = THREADS_PER_CORE * cores;
        if n == 0 || n > most {
            bail!(
                "--threads: expected 1 to {most} ({THREADS_PER_CORE} per core, {cores} cores here), got {n}"
            );
        }
        pool = pool.num_threads(n);
    }
    pool.build().context("starting worker threads")
}

fn execute(study: &Study, run: &RunArgs) -> anyhow::Result<()> {
    if run.trials == 0 {
        bail!("--trials: expected at least 1");
    }
    if run.trials > foxhunt_sim::study::MAX_HUNTS {
        bail!("--trials: expected at most {}, got {}", foxhunt_sim::study::MAX_HUNTS, run.trials);
    }
    let pool = worker_pool(run.threads)?;
    if let Some(dir) = &run.out {
        crate::cmd::output::prepare_dir("--out", dir)?;
    }
    let total = (study.cases.len() as u64)
        .saturating_mul(run.shard.map_or(study.trials, |s| s.trials_of(study.trials)));
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} trials, {elapsed} elapsed, ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(study.kind.name());
    let result = pool.install(|| study.run(run.shard, &|| bar.inc(1)))?;
    bar.finish_and_clear();
    report(&result, run.format, run.out.as_deref())
}

/// A figure to `decimals` places, `-` where the trials cannot give it.
fn fixed(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.decimals$}"))
}

fn text_table(result: &StudyResult) -> String {
    let mut s = format!(
        "{} — seed {}, {} trials{}\n",
        result.kind.name(),
        result.seed,
        result.trials,
        result.shard.map(|sh| format!(", shard {}/{}", sh.index(), sh.count())).unwrap_or_default()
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
            Some(p) => (
                format!("{p:.1}"),
                m.mean_s.map_or_else(|| "-".into(), |mean| format!("{:+.1}%", 100.0 * (mean / p - 1.0))),
            ),
            None => (String::from("-"), String::from("-")),
        };
        s.push_str(&format!(
            "{:<28} {:>6} {:>9} {:>7} {:>8} {:>8} {:>6} {:>8} {:>7}  {}/{}/{}/{}\n",
            r.label,
            m.trials,
            fixed(m.mean_s, 2),
            fixed(m.stderr_s, 2),
            fixed(m.median_s, 1),
            fixed(m.p95_s, 1),
            m.capped,
            paper,
            ratio,
            fixed(m.hit_rate, 2),
            fixed(m.mean_max_norm, 2),
            fixed(m.cred95_coverage, 2),
            fixed(m.mean_error_m, 1)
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
        "{:<22} {:>9} {:>7} {:>10} {:>7} {:>7} {:>9} {:>7} {:>7} {:>7} {:>6} {:>7} {:>7} {:>6} {:>6} {:>6}\n",
        "variant",
        "mean s",
        "± se",
        "diff s",
        "± se",
        "hit",
        "max-norm",
        "cred95",
        "err m",
        "worst m",
        "capped",
        "outside",
        "success",
        "in R",
        "R mass",
        "2nd"
    ));
    for v in foxhunt_sim::compare::compare(result) {
        let m = &v.summary;
        s.push_str(&format!(
            "{:<22} {:>9} {:>7} {:>10} {:>7} {:>7} {:>9} {:>7} {:>7} {:>7} {:>6} {:>7} {:>7} {:>6} {:>6} {:>6}\n",
            v.name,
            fixed(m.mean_s, 2),
            fixed(m.stderr_s, 2),
            v.diff_s.map_or_else(|| "-".into(), |d| format!("{d:+.2}")),
            fixed(v.diff_stderr_s, 2),
            fixed(m.hit_rate, 3),
            fixed(m.mean_max_norm, 3),
            fixed(m.cred95_coverage, 3),
            fixed(m.mean_error_m, 1),
            fixed(m.max_located_error_m, 1),
            m.capped,
            m.outside,
            fixed(m.success_rate, 3),
            fixed(m.within_radius_rate, 3),
            fixed(m.mean_radius_mass, 3),
            fixed(m.second_rate, 3)
        ));
    }
    s
}

fn report(result: &StudyResult, format: Format, out: Option<&Path>) -> anyhow::Result<()> {
    let compare = result.kind == StudyKind::Compare;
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
        Format::Csv => print!("{}", foxhunt_sim::export::result_csv(result)?),
    }
    if let Some(dir) = out {
        let name = result.kind.name();
        let stem = match result.shard {
            Some(s) => format!("{name}-shard{}of{}", s.index(), s.count()),
            None => name.to_string(),
        };
        let write = |ext: &str, text: String| -> anyhow::Result<PathBuf> {
            let path = dir.join(format!("{stem}.{ext}"));
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            Ok(path)
        };
        let json = write("json", json_text(result)?)?;
        let csv = write("csv", foxhunt_sim::export::result_csv(result)?)?;
        let png = dir.join(format!("{stem}.png"));
        plot::study(result, &png)?;
        eprintln!("wrote {}, {}, {}", json.display(), csv.display(), png.display());
    }
    Ok(())
}

fn write_trace(points: &[TracePoint], dir: &Path) -> anyhow::Result<()> {
    let csv_path = dir.join("trace.csv");
    std::fs::write(&csv_path, foxhunt_sim::export::trace_csv(points)?)
        .with_context(|| format!("writing {}", csv_path.display()))?;
    let png = dir.join("trace.png");
    plot::trace(points, &png)?;
    for m in TraceModality::ALL {
        if let Some(p) = points.iter().rfind(|p| p.modality == m) {
            println!("{}: max-norm {:.3} at {:.1} s", m.name(), p.max_norm, p.time_s);
        }
    }
    eprintln!("wrote {}, {}", csv_path.display(), png.display());
    Ok(())
}
