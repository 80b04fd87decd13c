//! `foxhunt demo`: one simulated FOV hunt end to end, no hardware. Prints the hunt as it goes and
//! writes a picture of the trajectory over the final belief.

use std::path::PathBuf;

use anyhow::Context;
use foxhunt_core::{Belief, Hunt, Ne, Planner, Pose, SensorModel};
use foxhunt_sim::SimConfig;
use foxhunt_sim::runner::{TrialStreams, draw_target, start_pose};
use plotters::prelude::*;

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Seed of the transmitter position and the sensor noise.
    #[arg(long, default_value_t = 3)]
    seed: u64,
    /// Put the transmitter here instead of at random: metres north,east of the area's south-west corner.
    #[arg(long, value_name = "N,E", value_delimiter = ',', num_args = 2)]
    target_ne_m: Option<Vec<f64>>,
    /// Where to write the trajectory picture.
    #[arg(long, default_value = "out/demo.png")]
    out: PathBuf,
}

struct Step {
    pose: Pose,
    front_louder: bool,
}

pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    let config = SimConfig::default();
    let scenario = config.validate()?;
    let mut streams = TrialStreams::new(args.seed, 0);
    let target = match &args.target_ne_m {
        Some(v) => {
            let t = Ne::new(v[0], v[1]);
            if !scenario.grid.contains(t) {
                anyhow::bail!(
                    "--target-ne-m: expected a point inside the {0} m × {0} m area, got {1},{2}",
                    config.area_m,
                    v[0],
                    v[1]
                );
            }
            t
        }
        None => draw_target(&scenario, &mut streams.target),
    };
    let sensor = SensorModel::Fov(scenario.fov);
    let mut hunt =
        Hunt::new(scenario.grid.clone(), sensor.clone(), Planner::Greedy, scenario.actions.clone());
    let dt_s = scenario.dt_s();
    let mut pose = start_pose(&scenario);
    let mut steps = Vec::new();
    println!(
        "foxhunt demo: FOV sensor (α = {}°, μ = {}), greedy planner, {} m area in {} m cells, {} Hz",
        config.cone_width_deg, config.mistake_rate, config.area_m, config.cell_m, config.rate_hz
    );
    println!(
        "transmitter hidden at {:.1} m N, {:.1} m E (seed {})",
        target.north_m, target.east_m, args.seed
    );
    println!(
        "{:>6} {:>16} {:>8} {:>3} {:>9} {:>10}",
        "t s", "UAV N,E m", "hdg deg", "z", "max-norm", "95% m²"
    );
    let mut time_s = 0.0;
    let localized = loop {
        let obs = sensor.sample(&pose, target, &mut streams.observations);
        hunt.observe(&pose, &obs).context("updating the belief")?;
        time_s += dt_s;
        let front_louder = matches!(obs, foxhunt_core::Observation::Fov { front_louder: true });
        steps.push(Step { pose, front_louder });
        let s = hunt.belief().summary();
        println!(
            "{:>6.1} {:>7.1},{:>8.1} {:>8.1} {:>3} {:>9.3} {:>10.0}",
            time_s,
            pose.pos.north_m,
            pose.pos.east_m,
            pose.heading_deg,
            u8::from(front_louder),
            s.max_norm,
            s.region95_area_m2
        );
        if s.max_norm >= config.threshold {
            break true;
        }
        if time_s >= config.max_time_s {
            break false;
        }
        pose = hunt.next_action(&pose, dt_s, &mut streams.policy).apply(&pose, dt_s);
    };
    let s = hunt.belief().summary();
    let error_m = s.max_cell_centre.distance_m(target);
    if localized {
        println!(
            "localized after {time_s:.0} s: estimate {:.1} m N, {:.1} m E, error {error_m:.1} m; 95% region {:.0} m²",
            s.max_cell_centre.north_m, s.max_cell_centre.east_m, s.region95_area_m2
        );
    } else {
        println!("not localized within {time_s:.0} s; best guess error {error_m:.1} m");
    }
    draw(&args.out, hunt.belief(), &steps, target)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!("wrote {}", args.out.display());
    Ok(())
}

/// The final belief as a heat map, the flight path with the observations on it, truth and estimate.
fn draw(path: &std::path::Path, belief: &Belief, steps: &[Step], target: Ne) -> anyhow::Result<()> {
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
        .label("flight path (● z=1 front louder, ○ z=0)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart
        .draw_series(steps.iter().map(|s| {
            let at = (s.pose.pos.east_m, s.pose.pos.north_m);
            let style = if s.front_louder { BLUE.filled() } else { BLUE.stroke_width(1) };
            Circle::new(at, 3, style)
        }))
        .map_err(|e| err(&e))?;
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
