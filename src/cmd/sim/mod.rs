//! `foxhunt sim ...`: the paper's simulation study (table, sweeps, trace) and shard merging.

mod plot;
mod trace_journal;

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use foxhunt_core::Preset;
use foxhunt_sim::studies::{self, TracePoint};
use foxhunt_sim::{Shard, SimConfig, Study, StudyResult};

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
        rows: Vec<String>,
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
    /// Worker threads (default: all cores). Results do not depend on it.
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

pub fn run(args: SimArgs) -> anyhow::Result<()> {
    match args.command {
        SimCommand::Table { rows, run, model } => {
            let config = model.single(Preset::Paper)?;
            let mut study = studies::table(&config, run.seed, run.trials);
            if let Some(sensor) = model.hunt.sensor {
                study.cases.retain(|c| c.config.hunt.sensor == sensor);
                if study.cases.is_empty() {
                    bail!("--sensor: the table has rows for fov, ib and rfb only");
                }
            }
            if let Some(planner) = model.hunt.planner {
                study.cases.retain(|c| c.config.hunt.planner == planner);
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
        SimCommand::Sweep { run, model } => {
            let config = model.apply(SimConfig::preset(Preset::Paper))?;
            let list = |v: &Option<Vec<f64>>| v.clone().unwrap_or_default();
            let h = &model.hunt;
            let (alphas, mus, rates) = (list(&h.cone_width_deg), list(&h.mistake_rate), list(&h.rate_hz));
            let study = studies::sweep(&config, run.seed, run.trials, &alphas, &mus, &rates);
            for case in &study.cases {
                case.config.validate()?;
            }
            let name = if rates.len() > 1 { "sweep-rate" } else { "sweep-cone" };
            execute(&study, &run, name)
        }
        SimCommand::Compare { variants, run, model } => {
            let base = model.single(Preset::Product)?;
            let mut cases = Vec::new();
            for spec in &variants {
                let (name, flags) = spec
                    .split_once('=')
                    .ok_or_else(|| anyhow::anyhow!("--variant: expected NAME=FLAGS, got {spec:?}"))?;
                let parsed =
                    VariantCli::try_parse_from(std::iter::once("variant").chain(flags.split_whitespace()))
                        .map_err(|e| anyhow::anyhow!("--variant {name}: {e}"))?;
                parsed.model.hunt.check_single().with_context(|| format!("--variant {name}"))?;
                let config = parsed.model.apply(base.clone()).with_context(|| format!("--variant {name}"))?;
                cases.push(foxhunt_sim::Case { label: name.to_string(), config, paper_s: None });
            }
            let study = Study { kind: "compare".into(), seed: run.seed, trials: run.trials, cases };
            execute(&study, &run, "compare")
        }
        SimCommand::Trace { seed, out, journal, model } => {
            let config = model.single(Preset::Paper)?;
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
