//! `foxhunt sim ...`: the paper's simulation study (table, sweeps, trace) and shard merging.

mod plot;

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, Subcommand, ValueEnum};
use foxhunt_sim::studies::{self, TracePoint};
use foxhunt_sim::{Shard, SimConfig, Study, StudyResult};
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
    },
    /// FOV greedy over lists of cone widths and mistake rates, or of sample rates.
    Sweep {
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

/// The model's parameters; every one defaults to the paper's value.
#[derive(Debug, Args)]
struct ModelArgs {
    /// Side of the square search area, m.
    #[arg(long, default_value_t = 200.0)]
    area_m: f64,
    #[arg(long, default_value_t = 5.0)]
    cell_m: f64,
    /// FOV cone width α, degrees (a comma-separated list in `sweep`).
    #[arg(long, value_delimiter = ',', default_value = "120")]
    cone_width_deg: Vec<f64>,
    /// FOV mistake rate μ (a list in `sweep`).
    #[arg(long, value_delimiter = ',', default_value = "0.1")]
    mistake_rate: Vec<f64>,
    /// Observations per second (a list in `sweep`).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    rate_hz: Vec<f64>,
    /// Bearing noise of the IB and RFB sensors, degrees.
    #[arg(long, default_value_t = 5.0)]
    bearing_sd_deg: f64,
    /// Use the exact Gaussian density for bearings instead of the paper's 10° bin mass.
    #[arg(long)]
    bearing_density: bool,
    #[arg(long, default_value_t = 5.0)]
    speed_mps: f64,
    /// Yaw-rate magnitudes, each used in both directions.
    #[arg(long, value_delimiter = ',', default_value = "0,10")]
    yaw_rates_deg_s: Vec<f64>,
    /// Add the three hover actions.
    #[arg(long)]
    hover: bool,
    /// Duration of one rotate-for-bearing rotation, s.
    #[arg(long, default_value_t = 24.0)]
    rotation_s: f64,
    /// Localized when the belief max-norm reaches this.
    #[arg(long, default_value_t = 0.5)]
    threshold: f64,
    /// Trials still running at this time stop and are counted as capped, s.
    #[arg(long, default_value_t = 2000.0)]
    max_time_s: f64,
}

impl ModelArgs {
    /// The configuration with one value per listed parameter (the first of each list).
    fn config(&self) -> SimConfig {
        SimConfig {
            area_m: self.area_m,
            cell_m: self.cell_m,
            cone_width_deg: self.cone_width_deg[0],
            mistake_rate: self.mistake_rate[0],
            bearing_sd_deg: self.bearing_sd_deg,
            bearing_density: self.bearing_density,
            rate_hz: self.rate_hz[0],
            speed_mps: self.speed_mps,
            yaw_rates_deg_s: self.yaw_rates_deg_s.clone(),
            hover: self.hover,
            rotation_s: self.rotation_s,
            threshold: self.threshold,
            max_time_s: self.max_time_s,
        }
    }

    /// Lists are only meaningful for `sweep`.
    fn single(&self) -> anyhow::Result<SimConfig> {
        for (name, list) in [
            ("cone-width-deg", &self.cone_width_deg),
            ("mistake-rate", &self.mistake_rate),
            ("rate-hz", &self.rate_hz),
        ] {
            if list.len() != 1 {
                bail!(
                    "--{name}: expected one value here (lists are for `foxhunt sim sweep`), got {}",
                    list.len()
                );
            }
        }
        Ok(self.config())
    }
}

pub fn run(args: SimArgs) -> anyhow::Result<()> {
    match args.command {
        SimCommand::Table { rows, run, model } => {
            let config = model.single()?;
            config.validate()?;
            let mut study = studies::table(&config, run.seed, run.trials);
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
            let config = model.config();
            let study = studies::sweep(
                &config,
                run.seed,
                run.trials,
                &model.cone_width_deg,
                &model.mistake_rate,
                &model.rate_hz,
            );
            for case in &study.cases {
                case.config.validate()?;
            }
            let name = if model.rate_hz.len() > 1 { "sweep-rate" } else { "sweep-cone" };
            execute(&study, &run, name)
        }
        SimCommand::Trace { seed, out, model } => {
            let config = model.single()?;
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

fn report(result: &StudyResult, format: Format, out: Option<&Path>, name: &str) -> anyhow::Result<()> {
    match format {
        Format::Text => print!("{}", text_table(result)),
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
