//! `foxhunt demo`: one simulated hunt end to end, no hardware. Runs the product configuration by
//! default (the dB-difference sensor, the honest sub-cell filter, the "outside the area" hypothesis
//! and the approach-weighted planner) or the paper's with `--preset paper`. Prints the hunt as it goes
//! and writes a picture of the trajectory over the final belief.

use std::path::PathBuf;

use anyhow::Context;
use foxhunt_core::{Belief, Ne, Observation, Pose};
use foxhunt_core::{Preset, Verdict};
use foxhunt_sim::SimConfig;

use crate::cmd::settings::{self, HuntFlags};
use foxhunt_sim::runner::{Observer, TrialStreams, draw_target, run_trial};
use plotters::prelude::*;

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Seed of the transmitter position and the sensor noise.
    #[arg(long, default_value_t = 3)]
    seed: u64,
    /// Put the transmitter here instead of at random: metres north,east of the area's south-west
    /// corner. With the product preset it may lie outside the area, to see the hunt say "not found".
    #[arg(long, value_name = "N,E", value_delimiter = ',')]
    target_ne_m: Option<Vec<f64>>,
    /// The hunt's settings (default: the product preset; `--preset paper` for the paper's FOV hunt).
    #[command(flatten)]
    hunt: HuntFlags,
    /// A `foxhunt.toml` whose `[hunt]` table the flags override.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Where to write the trajectory picture.
    #[arg(long, default_value = "out/demo.png")]
    out: PathBuf,
}

struct Step {
    pose: Pose,
    front_louder: bool,
}

/// Prints each tick and keeps what the picture needs.
struct Printer {
    steps: Vec<Step>,
    last: Option<Belief>,
}

impl Observer for Printer {
    fn on_observation(&mut self, time_s: f64, pose: &Pose, obs: &Observation, belief: &Belief) {
        let (front_louder, shown) = match *obs {
            Observation::Fov { front_louder } => (front_louder, format!("z={}", u8::from(front_louder))),
            Observation::Soft { diff_db } => (diff_db > 0.0, format!("d={diff_db:+.1} dB")),
            Observation::Bearing { bearing_deg } => (true, format!("{bearing_deg:.0}°")),
        };
        let s = belief.summary();
        println!(
            "{:>6.1} {:>7.1},{:>8.1} {:>8.1} {:>14} {:>9.3} {:>10.0}",
            time_s,
            pose.pos.north_m,
            pose.pos.east_m,
            pose.heading_deg.rem_euclid(360.0),
            shown,
            s.max_norm,
            s.region95_area_m2
        );
        self.steps.push(Step { pose: *pose, front_louder });
        self.last = Some(belief.clone());
    }
}

pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    let hunt = settings::hunt_config(&args.hunt, args.config.as_deref(), Preset::Product)?;
    let preset = args.hunt.preset_or(Preset::Product);
    let config = SimConfig { hunt, ..SimConfig::default() };
    let scenario = config.validate()?;
    let mut streams = TrialStreams::new(args.seed, 0);
    let target = match &args.target_ne_m {
        Some(v) => {
            let &[north_m, east_m] = v.as_slice() else {
                anyhow::bail!("--target-ne-m: expected two numbers N,E in metres, got {} values", v.len());
            };
            let t = Ne::new(north_m, east_m);
            let finite = t.north_m.is_finite() && t.east_m.is_finite();
            // Without the outside ring a transmitter outside the area can only be misplaced inside it.
            if !finite || (config.hunt.outside_margin_m == 0.0 && !scenario.area().contains(t)) {
                anyhow::bail!(
                    "--target-ne-m: expected a point inside the {0} m × {0} m area (the paper preset has \
                     no outside hypothesis), got {1},{2}",
                    config.hunt.area_m,
                    north_m,
                    east_m
                );
            }
            t
        }
        None => draw_target(&scenario, &mut streams.target),
    };
    match preset {
        Preset::Paper => println!(
            "foxhunt demo, paper preset: FOV bit (α = {}°, μ = {}), greedy planner, {} m area in {} m \
             cells, {} Hz",
            config.hunt.cone_width_deg,
            config.hunt.mistake_rate,
            config.hunt.area_m,
            config.hunt.cell_m,
            config.hunt.rate_hz
        ),
        Preset::Product => println!(
            "foxhunt demo, product preset: front-minus-rear difference (σ = {} dB, shipped antenna \
             model), greedy planner with approach weight {} nats, yaw rates ±{:?}°/s, {} m area in {} m \
             cells ({}×{} sub-cells), {} m outside ring (prior {}), {} Hz",
            config.hunt.soft_sd_db,
            config.hunt.approach_nats,
            config.hunt.yaw_rates_deg_s,
            config.hunt.area_m,
            config.hunt.cell_m,
            config.hunt.subcells,
            config.hunt.subcells,
            config.hunt.outside_margin_m,
            config.hunt.outside_prior,
            config.hunt.rate_hz
        ),
    }
    println!(
        "transmitter hidden at {:.1} m N, {:.1} m E (seed {})",
        target.north_m, target.east_m, args.seed
    );
    println!(
        "{:>6} {:>16} {:>8} {:>14} {:>9} {:>10}",
        "t s", "UAV N,E m", "hdg deg", "observation", "max-norm", "95% m²"
    );
    let mut printer = Printer { steps: Vec::new(), last: None };
    let outcome = run_trial(&scenario, target, &mut streams, &mut printer);
    let belief = printer.last.context("the hunt ended before its first observation")?;
    let s = belief.summary();
    let time_s = outcome.time_s;
    match outcome.verdict {
        Verdict::Located => println!(
            "localized after {time_s:.0} s: estimate {:.1} m N, {:.1} m E (max-norm {:.2}), error {:.1} m; \
             95% region {:.0} m²",
            s.max_cell_centre.north_m,
            s.max_cell_centre.east_m,
            s.max_norm,
            outcome.error_m,
            s.region95_area_m2
        ),
        Verdict::Outside => println!(
            "not found after {time_s:.0} s: the belief puts the transmitter outside the search area \
             (most probable cell {:.1} m N, {:.1} m E)",
            s.max_cell_centre.north_m, s.max_cell_centre.east_m
        ),
        Verdict::Capped => {
            println!("not localized within {time_s:.0} s; best guess error {:.1} m", outcome.error_m)
        }
    }
    draw(&args.out, &belief, scenario.area(), &printer.steps, target)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!("wrote {}", args.out.display());
    Ok(())
}

/// The final belief as a heat map, the flight path with the observations on it, truth and estimate.
fn draw(
    path: &std::path::Path,
    belief: &Belief,
    area: &foxhunt_core::Grid,
    steps: &[Step],
    target: Ne,
) -> anyhow::Result<()> {
    crate::plot::init_fonts();
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("drawing: {e}");
    let grid = belief.grid();
    let (lo, hi) = (grid.origin(), grid.far_corner());
    let root = BitMapBackend::new(path, (760, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption("foxhunt demo: final belief and flight path", ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(lo.east_m..hi.east_m, lo.north_m..hi.north_m)
        .map_err(|e| err(&e))?;
    chart.configure_mesh().x_desc("east, m").y_desc("north, m").disable_mesh().draw().map_err(|e| err(&e))?;
    let max = belief.max_norm().max(f64::MIN_POSITIVE);
    let c = grid.cell_m() / 2.0;
    chart
        .draw_series((0..grid.len()).map(|i| {
            let p = grid.centre(i);
            // Square-root scale so the faint tails of the belief stay visible.
            let v = (belief.mass()[i] / max).sqrt();
            let shade = (255.0 * (1.0 - v)) as u8;
            Rectangle::new(
                [(p.east_m - c, p.north_m - c), (p.east_m + c, p.north_m + c)],
                RGBColor(255, shade, shade).filled(),
            )
        }))
        .map_err(|e| err(&e))?;
    chart
        .draw_series(LineSeries::new(
            steps.iter().map(|s| (s.pose.pos.east_m, s.pose.pos.north_m)),
            BLUE.stroke_width(2),
        ))
        .map_err(|e| err(&e))?
        .label("flight path (● front louder, ○ rear louder)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart
        .draw_series(steps.iter().map(|s| {
            let at = (s.pose.pos.east_m, s.pose.pos.north_m);
            let style = if s.front_louder { BLUE.filled() } else { BLUE.stroke_width(1) };
            Circle::new(at, 3, style)
        }))
        .map_err(|e| err(&e))?;
    if area.len() != grid.len() {
        let (a, b) = (area.origin(), area.far_corner());
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a.east_m, a.north_m), (b.east_m, b.north_m)],
                BLACK.stroke_width(1),
            )))
            .map_err(|e| err(&e))?
            .label("search area (outside it: the \"not here\" ring)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    }
    chart
        .draw_series(std::iter::once(TriangleMarker::new((target.east_m, target.north_m), 9, BLACK.filled())))
        .map_err(|e| err(&e))?
        .label("transmitter (truth)")
        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, BLACK.filled()));
    let est = grid.centre(belief.argmax());
    chart
        .draw_series(std::iter::once(Cross::new((est.east_m, est.north_m), 9, GREEN.stroke_width(3))))
        .map_err(|e| err(&e))?
        .label("estimate (most probable cell)")
        .legend(|(x, y)| Cross::new((x + 10, y), 6, GREEN.stroke_width(3)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
