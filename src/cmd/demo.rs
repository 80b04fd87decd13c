//! `foxhunt demo`: the whole flight stack with no hardware. A simulated ArduCopter (`sim-vehicle`)
//! on a loopback MAVLink socket, a virtual transmitter seen through synthetic front and rear antennas
//! fed the copter's telemetry pose, the radio observer, and exactly the link, loop and safety code of
//! `foxhunt fly`, in real time. It prints the hunt as it goes and writes a picture of the trajectory
//! over the final belief, and the estimate as GeoJSON; `--format json` ends it with one JSON object
//! on stdout (the hunt's lines go to stderr then). The Monte Carlo view of one trial is
//! `foxhunt sim trace`.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use foxhunt_core::{Belief, Grid, Ne, Preset};
use foxhunt_journal::{JOURNAL_FILE, Source};
use foxhunt_sim::SimConfig;
use foxhunt_sim::runner::{TrialStreams, draw_target};
use foxhunt_vehicle::copter::{Endpoint, GpsNoise, SimVehicle, SimVehicleConfig, Wind};
use foxhunt_vehicle::{LatLon, LocalFrame};
use plotters::prelude::*;

use crate::cmd::dash::{self, DashFlags};
use crate::cmd::fly::config::{FlyConfig, OnDone};
use crate::cmd::fly::flight::{Flight, Outcome, Tick};
use crate::cmd::fly::{exit_code, report, stop_on_signal};
use crate::cmd::output;
use crate::cmd::settings::{self, HuntFlags};

/// What `demo` prints on stdout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// The hunt as it goes, and the closing lines.
    Text,
    /// One JSON object at the end (verdict, whether it claims the estimate, time, estimate, error, files);
    /// the hunt's lines go to stderr.
    Json,
}

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Seed of the transmitter position, the radio noise and the copter's wind and GPS error.
    #[arg(long, default_value_t = 3)]
    seed: u64,
    /// Put the transmitter here instead of at random: metres north,east of the area's south-west
    /// corner. With the product preset it may lie outside the area, to see the hunt say "not found".
    #[arg(long, value_name = "N,E", value_delimiter = ',')]
    target_ne_m: Option<Vec<f64>>,
    /// A second virtual transmitter on the same frequency, N,E metres as --target-ne-m, always on and
    /// as loud, its carrier 50 Hz from the first's (their powers add): a rehearsal of a hunt for two
    /// handhelds on one channel.
    #[arg(long, value_name = "N,E", value_delimiter = ',')]
    second_target_ne_m: Option<Vec<f64>>,
    /// The hunt's settings (default: the product preset; `--preset paper` for the paper's FOV hunt).
    #[command(flatten)]
    hunt: HuntFlags,
    /// A `foxhunt.toml` whose `[hunt]` table the flags override.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Where the simulated copter starts, hovering at 10 m in GUIDED: the search area's centre.
    #[arg(long, default_value = "37.4275,-122.1697")]
    home: String,
    /// Wind on the simulated copter, m/s (from the west, gusting).
    #[arg(long, default_value_t = 0.0)]
    wind_mps: f64,
    /// GPS error of the simulated copter's reported position, m (sd).
    #[arg(long, default_value_t = 0.0)]
    gps_sd_m: f64,
    /// Where to write the trajectory picture; the journal and estimate.geojson go beside it (each demo
    /// replaces the last one's there) unless `--journal` says otherwise.
    #[arg(long, default_value = "out/demo.png")]
    out: PathBuf,
    /// The run's folder for the journal and estimate.geojson (a new one: a journal is never
    /// overwritten there).
    #[arg(long)]
    journal: Option<PathBuf>,
    /// World: the paper's cone model with this true mistake rate (with the transmitter in a cone of
    /// the hunt's width, the louder antenna is the wrong one this often; between them, half the time),
    /// as `sim`'s flag. The journal records it.
    #[arg(long, conflicts_with = "true_soft_sd_db")]
    true_mistake_rate: Option<f64>,
    /// World: the antenna model with Gaussian fading of the front-minus-rear difference of this sd, dB,
    /// as `sim`'s flag. The journal records it.
    #[arg(long)]
    true_soft_sd_db: Option<f64>,
    /// What stdout carries: the hunt as text, or one JSON summary at the end.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    /// The live map (on by default; after the hunt it goes on serving the final state until Ctrl-C).
    #[command(flatten)]
    dash: DashFlags,
}

/// The virtual transmitter's address: at `tx`, seeded, in the world the flags ask for (the cone
/// world with the model's cone width).
fn radio_address(args: &DemoArgs, tx: LatLon, second: Option<LatLon>, cone_width_deg: f64) -> String {
    let mut address = format!("sim:tx={tx}&seed={}", args.seed);
    if let Some(tx2) = second {
        address.push_str(&format!("&tx2={tx2}"));
    }
    if let Some(mu) = args.true_mistake_rate {
        address.push_str(&format!("&mistake_rate={mu}&cone_width_deg={cone_width_deg}"));
    }
    if let Some(sd) = args.true_soft_sd_db {
        address.push_str(&format!("&sd_db={sd}"));
    }
    address
}

pub fn run(args: DemoArgs) -> anyhow::Result<ExitCode> {
    let hunt = settings::hunt_config(&args.hunt, args.config.as_deref(), Preset::Product)?;
    let preset = args.hunt.preset_or(Preset::Product);
    let scenario = SimConfig { hunt: hunt.clone(), ..SimConfig::default() }.validate()?;
    let target = match &args.target_ne_m {
        Some(v) => {
            let t = parse_ne("--target-ne-m", v)?;
            let Ne { north_m, east_m } = t;
            // Without the outside ring a transmitter outside the area can only be misplaced inside it.
            if hunt.outside_margin_m == 0.0 && !scenario.area().contains(t) {
                bail!(
                    "--target-ne-m: expected a point inside the {0} m × {0} m area (this configuration has \
                     no outside hypothesis), got {1},{2}",
                    hunt.area_m,
                    north_m,
                    east_m
                );
            }
            t
        }
        None => draw_target(&scenario, &mut TrialStreams::new(args.seed, 0).target),
    };
    let second_target =
        args.second_target_ne_m.as_deref().map(|v| parse_ne("--second-target-ne-m", v)).transpose()?;
    // Where the picture goes is checked before the flight, not after it.
    output::prepare_png("--out", &args.out)?;
    let home = LatLon::parse("--home", &args.home)?;
    let frame = LocalFrame::new(home, Ne::new(hunt.area_m / 2.0, hunt.area_m / 2.0));
    let endpoint = Endpoint::parse("udpin:127.0.0.1:0").context("the simulated copter's socket")?;
    let mut copter = SimVehicleConfig::new(endpoint, home);
    copter.model.wind = Wind::new(args.wind_mps, 270.0);
    copter.model.gps = GpsNoise::new(args.gps_sd_m);
    copter.start_alt_m = 10.0;
    copter.seed = args.seed;
    copter.model.validate().context("--wind-mps / --gps-sd-m")?;
    let copter = SimVehicle::spawn(copter).context("starting the simulated copter")?;

    // With `--format json` stdout holds only the summary; the hunt's lines go to stderr.
    let json = args.format == Format::Json;
    let mut lines: Box<dyn Write> =
        if json { Box::new(std::io::stderr()) } else { Box::new(std::io::stdout()) };
    writeln!(
        lines,
        "foxhunt demo, {} preset: {} sensor, {} planner, {} m area in {} m cells{}, {} Hz",
        preset.name(),
        hunt.sensor.name(),
        hunt.planner.name(),
        hunt.area_m,
        hunt.cell_m,
        if hunt.outside_margin_m > 0.0 {
            format!(", {} m outside ring", hunt.outside_margin_m)
        } else {
            String::new()
        },
        hunt.rate_hz
    )?;
    writeln!(
        lines,
        "simulated ArduCopter in GUIDED at {home} ({}), virtual transmitter hidden at {:.1} m N, {:.1} m E (seed {})",
        copter.peer_address(),
        target.north_m,
        target.east_m,
        args.seed
    )?;
    let run_dir = args.journal.clone().unwrap_or_else(|| run_dir_of(&args.out));
    let fly = FlyConfig {
        mavlink: Some(copter.peer_address()),
        radio: Some(radio_address(
            &args,
            frame.to_lat_lon(target),
            second_target.map(|t| frame.to_lat_lon(t)),
            hunt.cone_width_deg,
        )),
        on_done: OnDone::Exit,
        journal: Some(run_dir.clone()),
        wait_s: 10.0,
        seed: args.seed,
        dash: args.dash.dash.clone().unwrap_or_else(|| dash::DEFAULT_BIND.into()),
        dash_token: args.dash.dash_token.clone(),
        basemap: args.dash.basemap.clone(),
        ..FlyConfig::default()
    };
    let mut flight = Flight::new(hunt, fly)?;
    flight.source = Source::Demo;
    // Each demo replaces the last demo's journal in its folder (a flight's is never overwritten).
    if args.journal.is_none() {
        let old_journal = run_dir.join(JOURNAL_FILE);
        if old_journal.exists() {
            std::fs::remove_file(&old_journal)
                .with_context(|| format!("removing {}", old_journal.display()))?;
        }
    }
    let stop = stop_on_signal()?;
    let outcome = flight.run(&stop, &mut lines)?;
    copter.shutdown().context("stopping the simulated copter")?;
    let error_m = outcome.estimate.ne.distance_m(target);
    writeln!(lines, "{}", report::summary(&outcome))?;
    match second_target {
        None => writeln!(lines, "error {error_m:.1} m from the hidden transmitter")?,
        Some(second) => writeln!(lines, "{}", two_errors(&outcome.located, target, second))?,
    }
    let targets: Vec<Ne> = std::iter::once(target).chain(second_target).collect();
    draw(&args.out, &outcome.belief, &outcome.area, &outcome.ticks, (&targets, &outcome.located))
        .with_context(|| format!("writing {}", args.out.display()))?;
    let geojson = outcome.run_dir.join("estimate.geojson");
    writeln!(lines, "wrote {} and {}", args.out.display(), geojson.display())?;
    if json {
        let summary = summary_json(&outcome, (target, second_target), error_m, &args, preset, &geojson);
        println!("{}", serde_json::to_string_pretty(&summary)?);
    }
    if let Some(map) = &outcome.dash
        && !stop.load(std::sync::atomic::Ordering::SeqCst)
    {
        dash::linger(map, &stop, &mut lines)?;
    }
    Ok(exit_code(outcome.end))
}

/// A transmitter position given on the command line as N,E metres.
fn parse_ne(flag: &str, v: &[f64]) -> anyhow::Result<Ne> {
    let &[north_m, east_m] = v else {
        bail!("{flag}: expected two numbers N,E in metres, got {} values", v.len());
    };
    if !(north_m.is_finite() && east_m.is_finite()) {
        bail!("{flag}: N,E must be finite numbers of metres, got {north_m},{east_m}");
    }
    Ok(Ne::new(north_m, east_m))
}

/// How far each location is from the hidden transmitters, with two of them: the pairing that fits
/// best (the hunt does not know which is which).
fn two_errors(located: &[Ne], first: Ne, second: Ne) -> String {
    match located {
        [a, b] => {
            let (ea, eb) = best_pairing(*a, *b, first, second);
            format!("errors {ea:.1} m and {eb:.1} m from the two hidden transmitters")
        }
        [a] => format!(
            "error {:.1} m from the nearer hidden transmitter; the other was not located",
            a.distance_m(first).min(a.distance_m(second))
        ),
        _ => "no transmitter located".to_string(),
    }
}

/// The errors of locations `a` and `b` against transmitters `p` and `q`, paired the way whose larger
/// error is smaller.
fn best_pairing(a: Ne, b: Ne, p: Ne, q: Ne) -> (f64, f64) {
    let straight = (a.distance_m(p), b.distance_m(q));
    let crossed = (a.distance_m(q), b.distance_m(p));
    if straight.0.max(straight.1) <= crossed.0.max(crossed.1) { straight } else { crossed }
}

/// The one-object summary of `--format json`.
fn summary_json(
    outcome: &Outcome,
    (target, second_target): (Ne, Option<Ne>),
    error_m: f64,
    args: &DemoArgs,
    preset: Preset,
    geojson: &std::path::Path,
) -> serde_json::Value {
    let e = &outcome.estimate;
    serde_json::json!({
        "verdict": outcome.end.name(),
        // Whether the verdict claims the estimate (a location, or a cell of the outside ring).
        "claimed": outcome.claimed_cell,
        "time_s": outcome.time_s,
        "seed": args.seed,
        "preset": preset.name(),
        "estimate": {
            "north_m": e.ne.north_m,
            "east_m": e.ne.east_m,
            "lat_deg": e.lat_lon.lat_deg,
            "lon_deg": e.lat_lon.lon_deg,
            "radius95_m": e.radius95_m,
            "max_norm": e.max_norm,
            "claim_side_m": e.square_side_m,
        },
        "target": { "north_m": target.north_m, "east_m": target.east_m },
        "second_target": second_target.map(|t| serde_json::json!({ "north_m": t.north_m, "east_m": t.east_m })),
        "located": outcome.located.iter().map(|p| serde_json::json!({ "north_m": p.north_m, "east_m": p.east_m })).collect::<Vec<_>>(),
        "error_m": error_m,
        "ticks": outcome.ticks.len(),
        "picture": args.out,
        "journal_dir": outcome.run_dir,
        "estimate_geojson": geojson,
    })
}

/// The demo's run folder: the picture's.
fn run_dir_of(picture: &std::path::Path) -> PathBuf {
    picture.parent().filter(|d| !d.as_os_str().is_empty()).map_or_else(|| PathBuf::from("."), PathBuf::from)
}

/// The final belief as a heat map, the flight path with the observations on it, the transmitters and
/// the estimates (the located ones; else the most probable cell).
fn draw(
    path: &std::path::Path,
    belief: &Belief,
    area: &Grid,
    ticks: &[Tick],
    (targets, located): (&[Ne], &[Ne]),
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
            ticks.iter().map(|s| (s.pose.pos.east_m, s.pose.pos.north_m)),
            BLUE.stroke_width(2),
        ))
        .map_err(|e| err(&e))?
        .label("flight path (● front louder, ○ rear louder)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart
        .draw_series(ticks.iter().filter_map(|s| {
            let at = (s.pose.pos.east_m, s.pose.pos.north_m);
            let style = if s.diff_db? > 0.0 { BLUE.filled() } else { BLUE.stroke_width(1) };
            Some(Circle::new(at, 3, style))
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
        .draw_series(targets.iter().map(|t| TriangleMarker::new((t.east_m, t.north_m), 9, BLACK.filled())))
        .map_err(|e| err(&e))?
        .label("transmitter (truth)")
        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, BLACK.filled()));
    let peak = [grid.centre(belief.argmax())];
    let estimates = if located.is_empty() { &peak[..] } else { located };
    chart
        .draw_series(estimates.iter().map(|e| Cross::new((e.east_m, e.north_m), 9, GREEN.stroke_width(3))))
        .map_err(|e| err(&e))?
        .label(if located.is_empty() { "most probable cell (not a claim)" } else { "estimate" })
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
