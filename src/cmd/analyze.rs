//! `foxhunt analyze JOURNAL...`: the paper's flight-test validation. Did the flight's observations
//! follow the sensor model the hunt assumed (the cone model's mistake rate, the antenna model's σ)?
//! Per journal and pooled, as a table or JSON, and a figure of the residuals against bearing. The
//! statistics are `foxhunt_journal::analyze`'s; this reads the files and prints.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use foxhunt_core::LatLon;
use foxhunt_journal::analyze::{self, Analysis, PAPER_BETWEEN_FRONT, PAPER_CONE_WRONG, Proportion, Summary};
use foxhunt_journal::{Journal, Source, Truth};
use plotters::prelude::*;

use crate::plot::{COLOURS, err};
use serde::Serialize;

#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// Journals: journal.jsonl files, or the run folders holding them.
    #[arg(required = true)]
    journals: Vec<PathBuf>,
    /// The transmitter's position, LAT,LON (a real flight's; a simulated journal records its own).
    #[arg(long)]
    tx: Option<String>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    /// Plot the residuals d − m(b) of the dB differences against the relative bearing.
    #[arg(long, value_name = "OUT.png")]
    png: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Format {
    Text,
    Json,
}

/// One journal's figures, as `--format json` writes them.
#[derive(Serialize)]
struct JournalReport<'a> {
    path: &'a Path,
    source: Source,
    /// The transmitter the observations were scored against, local metres.
    tx_ne: foxhunt_core::Ne,
    /// What the journal records of the world (simulated runs).
    truth: Option<&'a Truth>,
    #[serde(flatten)]
    summary: &'a Summary,
}

#[derive(Serialize)]
struct Report<'a> {
    journals: Vec<JournalReport<'a>>,
    pooled: &'a Summary,
    paper: PaperReport,
}

/// The paper's flight-test figures, for comparison.
#[derive(Serialize)]
struct PaperReport {
    cone_wrong: Proportion,
    between_front: Proportion,
}

pub fn run(args: AnalyzeArgs) -> anyhow::Result<()> {
    let tx = args.tx.as_deref().map(|t| LatLon::parse("--tx", t)).transpose()?;
    let mut journals = Vec::new();
    let mut analyses = Vec::new();
    for path in &args.journals {
        let journal = Journal::read(path)?;
        for warning in &journal.warnings {
            eprintln!("warning: {warning}");
        }
        let tx_ne = analyze::transmitter_ne(&journal, tx).map_err(|e| match e {
            analyze::AnalyzeError::NoTransmitter { .. } => {
                anyhow::Error::new(e).context("give the transmitter's position with --tx LAT,LON")
            }
            other => anyhow::Error::new(other).context("--tx"),
        })?;
        analyses.push(analyze::analyze(&journal, tx_ne)?);
        journals.push(journal);
    }
    let pooled = analyze::pool(&analyses);
    let paper = PaperReport {
        cone_wrong: Proportion::new(PAPER_CONE_WRONG.0, PAPER_CONE_WRONG.1),
        between_front: Proportion::new(PAPER_BETWEEN_FRONT.0, PAPER_BETWEEN_FRONT.1),
    };
    match args.format {
        Format::Text => print!("{}", text(&journals, &analyses, &pooled, &paper)),
        Format::Json => {
            let report = Report {
                journals: journals
                    .iter()
                    .zip(&analyses)
                    .map(|(j, a)| JournalReport {
                        path: &j.path,
                        source: j.header.source,
                        tx_ne: a.tx_ne,
                        truth: j.header.truth.as_ref(),
                        summary: &a.summary,
                    })
                    .collect(),
                pooled: &pooled,
                paper,
            };
            println!("{}", serde_json::to_string_pretty(&report)?);
        }
    }
    if let Some(png) = &args.png {
        plot(png, &journals, &analyses, &pooled).with_context(|| format!("--png {}", png.display()))?;
        eprintln!("wrote {}", png.display());
    }
    Ok(())
}

fn or_dash<T>(v: Option<T>, f: impl Fn(T) -> String) -> String {
    v.map_or_else(|| "-".to_string(), f)
}

fn interval(p: &Proportion) -> String {
    or_dash(p.ci95, |[lo, hi]| format!("[{lo:.3}, {hi:.3}]"))
}

fn row(label: &str, width: usize, s: &Summary) -> String {
    let r = s.residuals.as_ref();
    format!(
        "{label:<width$} {:>6} {:>6} {:>9} {:>6} {:>16} {:>9} {:>6} {:>16} {:>6} {:>7} {:>6} {:>6} {:>7}\n",
        s.ticks,
        s.observations,
        format!("{}/{}", s.cone_wrong.k, s.cone_wrong.n),
        or_dash(s.cone_wrong.rate, |v| format!("{v:.3}")),
        interval(&s.cone_wrong),
        format!("{}/{}", s.between_front.k, s.between_front.n),
        or_dash(s.between_front.rate, |v| format!("{v:.3}")),
        interval(&s.between_front),
        or_dash(r, |r| r.n.to_string()),
        or_dash(r, |r| format!("{:+.2}", r.mean_db)),
        or_dash(r.and_then(|r| r.sd_db), |v| format!("{v:.2}")),
        or_dash(r.and_then(|r| r.lag1_autocorrelation), |v| format!("{v:+.2}")),
        or_dash(s.final_error_m, |v| format!("{v:.1}")),
    )
}

fn text(journals: &[Journal], analyses: &[Analysis], pooled: &Summary, paper: &PaperReport) -> String {
    let labels: Vec<String> = journals.iter().map(|j| j.path.display().to_string()).collect();
    let width = labels.iter().map(|l| l.chars().count()).chain([24]).max().unwrap_or(24);
    let mut s = String::from(
        "The sensor model against the flight (the paper's flight-test validation). Cones: observations \
         with the transmitter\nin the front or rear cone that were wrong; between: those between the \
         cones with z = 1; residuals: d − m(b), dB.\n",
    );
    s.push_str(&format!(
        "{:<width$} {:>6} {:>6} {:>9} {:>6} {:>16} {:>9} {:>6} {:>16} {:>6} {:>7} {:>6} {:>6} {:>7}\n",
        "journal",
        "ticks",
        "obs",
        "cones",
        "wrong",
        "95% interval",
        "between",
        "z=1",
        "95% interval",
        "resid",
        "mean",
        "sd",
        "lag-1",
        "error m"
    ));
    for (label, a) in labels.iter().zip(analyses) {
        s.push_str(&row(label, width, &a.summary));
    }
    if analyses.len() > 1 {
        s.push_str(&row(&format!("pooled ({} journals)", analyses.len()), width, pooled));
    }
    let p = |x: &Proportion| or_dash(x.rate, |v| format!("{v:.3}"));
    s.push_str(&format!(
        "{:<width$} {:>6} {:>6} {:>9} {:>6} {:>16} {:>9} {:>6} {:>16}\n",
        "the paper's flight test",
        "",
        "",
        format!("{}/{}", paper.cone_wrong.k, paper.cone_wrong.n),
        p(&paper.cone_wrong),
        interval(&paper.cone_wrong),
        format!("{}/{}", paper.between_front.k, paper.between_front.n),
        p(&paper.between_front),
        interval(&paper.between_front),
    ));
    s.push_str(&format!(
        "the model: cone width α {}, mistake rate μ {}, σ of the difference {} dB (between the cones it \
         says z = 1 half the time)\n",
        or_dash(pooled.cone_width_deg, |v| format!("{v}°")),
        or_dash(pooled.model_mistake_rate, |v| format!("{v}")),
        or_dash(pooled.model_soft_sd_db, |v| format!("{v}")),
    ));
    let truths: Vec<&Truth> = journals.iter().filter_map(|j| j.header.truth.as_ref()).collect();
    let world = |f: fn(&Truth) -> Option<f64>| {
        let values: Vec<Option<f64>> = truths.iter().map(|t| f(t)).collect();
        (!values.is_empty() && values.iter().all(|v| *v == values[0])).then(|| values[0]).flatten()
    };
    if let Some(mu) = world(|t| t.mistake_rate) {
        s.push_str(&format!("the simulated world: cone model with mistake rate μ {mu}\n"));
    }
    if let Some(sd) = world(|t| t.soft_sd_db) {
        s.push_str(&format!("the simulated world: σ of the difference {sd} dB\n"));
    }
    s
}

/// The residuals against relative bearing, a colour per journal, with the model's ±σ.
fn plot(path: &Path, journals: &[Journal], analyses: &[Analysis], pooled: &Summary) -> anyhow::Result<()> {
    let Some(residuals) = pooled.residuals else {
        bail!(
            "no journal has a measured dB difference (a soft observation, or the radio's difference \
             behind a bit): no residuals to plot"
        );
    };
    crate::plot::init_fonts();
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let points: Vec<Vec<(f64, f64)>> = analyses
        .iter()
        .map(|a| a.samples.iter().filter_map(|s| Some((s.rel_bearing_deg, s.residual_db?))).collect())
        .collect();
    let sigma = pooled.model_soft_sd_db;
    let reach =
        points.iter().flatten().map(|p| p.1.abs()).chain(sigma.map(|s| 3.0 * s)).fold(1.0, f64::max) * 1.1;
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let caption = format!(
        "Residual d − m(b): n {}, mean {:+.2} dB, sd {} dB (model σ {} dB)",
        residuals.n,
        residuals.mean_db,
        or_dash(residuals.sd_db, |v| format!("{v:.2}")),
        or_dash(sigma, |v| format!("{v}"))
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(-180.0f64..180.0, -reach..reach)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("relative bearing of the transmitter, deg (0: ahead)")
        .y_desc("residual, dB")
        .draw()
        .map_err(err)?;
    chart.draw_series(LineSeries::new([(-180.0, 0.0), (180.0, 0.0)], BLACK)).map_err(err)?;
    if let Some(s) = sigma {
        let style = RGBColor(255, 127, 14).stroke_width(2);
        chart
            .draw_series(LineSeries::new([(-180.0, s), (180.0, s)], style))
            .map_err(err)?
            .label("the model's ±σ")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        chart.draw_series(LineSeries::new([(-180.0, -s), (180.0, -s)], style)).map_err(err)?;
    }
    for (k, (journal, pts)) in journals.iter().zip(&points).enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled())))
            .map_err(err)?
            .label(journal.path.display().to_string())
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
