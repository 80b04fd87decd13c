//! `foxhunt replay JOURNAL`: the recorded poses and observations through `Hunt::step` again. Under
//! the recorded configuration it must reproduce every recorded decision exactly (and says so, or
//! where it did not); under another it says how that hunt would have concluded on the same flight.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use foxhunt_core::{HuntConfig, LatLon, Ne};
use foxhunt_journal::{Journal, first_difference, replay_each};
use plotters::prelude::*;

use crate::cmd::dash::{self, DashFlags};
use crate::cmd::settings::{HuntFlags, SettingsFile};

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The journal: a journal.jsonl, or the run folder holding it.
    journal: PathBuf,
    /// A foxhunt.toml whose [hunt] table overrides the recorded configuration.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Settings to change from the recorded ones (e.g. `--sensor fov` for the bit on the same flight).
    #[command(flatten)]
    hunt: HuntFlags,
    /// Draw the flight: the trajectory over belief snapshots at four times (the paper's flight-test
    /// figure), with the transmitter when it is known.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// The transmitter's true position, LAT,LON [a simulated journal's own].
    #[arg(long)]
    tx: Option<String>,
    /// `--dash [HOST:PORT]`: scrub through the hunt on the live map, with a time slider and play/pause
    /// (served until Ctrl-C).
    #[command(flatten)]
    dash: DashFlags,
}

pub fn run(args: ReplayArgs) -> anyhow::Result<ExitCode> {
    let journal = Journal::read(&args.journal)?;
    for warning in &journal.warnings {
        eprintln!("warning: {warning}");
    }
    let recorded = journal.header.hunt.clone();
    let mut config = recorded.clone();
    if let Some(path) = &args.config {
        let file = SettingsFile::read(path)?;
        if let Some(table) = file.hunt {
            config = HuntConfig::from_table_over(&config, table)
                .with_context(|| format!("{}: [hunt]", path.display()))?;
        }
    }
    args.hunt.check_single()?;
    let config = args.hunt.apply(config)?;
    let dash_config = args.dash.config("off")?;
    // The origin, range-checked as the exports check it.
    let frame = foxhunt_journal::export::frame(&journal)?;
    // The map needs every tick's belief, which only the replay itself has.
    let mut recording = foxhunt_dash::Recording::new(frame);
    let replayed = replay_each(&journal, &config, |recorded, replayed, hunt| {
        if dash_config.is_some() {
            let view = dash::tick_view(
                recorded,
                hunt.belief(),
                &replayed.belief,
                &replayed.filter,
                replayed.verdict,
                replayed.command,
            );
            recording.push_tick(&view);
        }
    })?;
    let ticks = journal.ticks().count();
    let place = |p: Ne| match &frame {
        Some(f) => format!("{} ({:.1} m N, {:.1} m E)", f.to_lat_lon(p), p.north_m, p.east_m),
        None => format!("{:.1} m N, {:.1} m E", p.north_m, p.east_m),
    };
    let truth = match (&args.tx, &journal.header.truth, &frame) {
        (Some(text), _, Some(f)) => Some(f.to_ne(LatLon::parse("--tx", text)?)),
        (Some(_), _, None) => anyhow::bail!("--tx: this journal has no geodetic origin to place it"),
        (None, Some(t), _) => Some(t.tx_ne),
        (None, None, _) => None,
    };
    let second_truth = journal.header.truth.as_ref().and_then(|t| t.second_tx_ne);
    let code = if config == recorded {
        match first_difference(&journal, &replayed) {
            None => {
                println!(
                    "replayed {ticks} ticks under the recorded configuration: every max-norm, estimate, \
                     95% area, command and verdict reproduced exactly"
                );
                ExitCode::SUCCESS
            }
            Some(difference) => {
                println!("the replay differs from the journal: {difference}");
                ExitCode::FAILURE
            }
        }
    } else {
        println!(
            "poses stay as recorded: a different plan cannot be re-flown, so this is the other model on the same flight"
        );
        let last = |verdict: Option<foxhunt_core::Verdict>, t_s: f64, b: &foxhunt_journal::BeliefStats| {
            let how = verdict.map_or("no verdict".to_string(), |v| format!("{} at {t_s:.0} s", v.name()));
            let error = truth.map_or(String::new(), |t| {
                format!(", {:.1} m from the transmitter", b.estimate.distance_m(t))
            });
            format!("{how}: {} ± {:.1} m, max-norm {:.2}{error}", place(b.estimate), b.radius95_m, b.max_norm)
        };
        let rec = journal.ticks().last().context("the journal has no ticks")?;
        println!("recorded: {}", last(rec.verdict, rec.t_s, &rec.belief));
        let rep = replayed.ticks.last().context("the journal has no ticks")?;
        let within = if replayed.verdict().is_none() { " (within the recorded flight)" } else { "" };
        println!("replayed: {}{within}", last(rep.verdict, rep.t_s, &rep.belief));
        println!("the estimates are {:.1} m apart", rec.belief.estimate.distance_m(rep.belief.estimate));
        ExitCode::SUCCESS
    };
    if let Some(path) = &args.plot {
        plot(&journal, truth, path).with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    if let Some(dash_config) = dash_config {
        serve(&journal, &config, &replayed, recording, frame, (truth, second_truth), &dash_config)?;
    }
    Ok(code)
}

/// `--dash`: the replayed hunt on the live map, until Ctrl-C.
fn serve(
    journal: &Journal,
    config: &HuntConfig,
    replayed: &foxhunt_journal::Replay,
    mut recording: foxhunt_dash::Recording,
    frame: Option<foxhunt_core::LocalFrame>,
    (truth, second_truth): (Option<Ne>, Option<Ne>),
    dash_config: &foxhunt_dash::DashConfig,
) -> anyhow::Result<()> {
    anyhow::ensure!(!recording.is_empty(), "--dash: the journal has no ticks to show");
    let last_t_s = replayed.ticks.last().map_or(0.0, |t| t.t_s);
    for e in journal.events().filter(|e| e.t_s <= last_t_s) {
        recording.push_event(e.t_s, &e.kind, e.text.trim());
    }
    // Under the recorded configuration the recorded end; under another, the replay's own verdict.
    let end = match (replayed.verdict(), journal.end()) {
        (Some(v), _) => Some((v.name().to_string(), replayed.hunt.claimed_square())),
        (None, Some(e)) if config == &journal.header.hunt => Some((e.end.clone(), e.claim)),
        (None, _) => None,
    };
    if let Some((end, claim)) = end {
        recording.set_end(last_t_s, &end, claim.as_ref());
    }
    let hunt = &replayed.hunt;
    let setup = foxhunt_dash::Setup {
        title: format!(
            "replay of {}: {}",
            journal.path.display(),
            crate::cmd::settings::describe_hunt(config)
        ),
        grid: hunt.belief().grid().clone(),
        area: hunt.area().clone(),
        frame,
        cone_width_deg: config.cone_width_deg,
        truth,
        second_truth,
    };
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let map = dash::start_replay(dash_config, setup, recording, &mut out)?;
    let stop = crate::cmd::fly::stop_on_signal()?;
    dash::linger(&map, &stop, &mut out)
}

/// Four panels: the trajectory so far over the belief snapshot nearest a quarter, half, three
/// quarters and all of the flight.
fn plot(journal: &Journal, truth: Option<Ne>, path: &Path) -> anyhow::Result<()> {
    crate::plot::init_fonts();
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("drawing: {e}");
    let snapshots: Vec<_> = journal.snapshots().collect();
    anyhow::ensure!(!snapshots.is_empty(), "the journal has no belief snapshots to draw");
    let picks: Vec<_> =
        [1, 2, 3, 4].iter().map(|q| snapshots[(q * snapshots.len()).div_ceil(4).saturating_sub(1)]).collect();
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let root = BitMapBackend::new(path, (1200, 1260)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let panels = root.split_evenly((2, 2));
    let ticks: Vec<_> = journal.ticks().collect();
    for (panel, snap) in panels.iter().zip(picks) {
        let grid = &snap.grid;
        let (lo, hi) = (grid.origin(), grid.far_corner());
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("t = {:.0} s", snap.t_s), ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(lo.east_m..hi.east_m, lo.north_m..hi.north_m)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("east, m")
            .y_desc("north, m")
            .disable_mesh()
            .draw()
            .map_err(|e| err(&e))?;
        let masses = snap.masses();
        let max = masses.iter().copied().fold(f64::MIN_POSITIVE, f64::max);
        let c = grid.cell_m() / 2.0;
        chart
            .draw_series(masses.iter().enumerate().filter(|(_, m)| **m > 0.0).map(|(i, m)| {
                let p = grid.centre(i);
                let shade = (255.0 * (1.0 - (m / max).sqrt())) as u8;
                Rectangle::new(
                    [(p.east_m - c, p.north_m - c), (p.east_m + c, p.north_m + c)],
                    RGBColor(255, shade, shade).filled(),
                )
            }))
            .map_err(|e| err(&e))?;
        let track =
            ticks.iter().take_while(|t| t.tick <= snap.tick).map(|t| (t.pose.pos.east_m, t.pose.pos.north_m));
        chart.draw_series(LineSeries::new(track, BLUE.stroke_width(2))).map_err(|e| err(&e))?;
        if let Some(t) = truth {
            chart
                .draw_series(std::iter::once(TriangleMarker::new((t.east_m, t.north_m), 8, BLACK.filled())))
                .map_err(|e| err(&e))?;
        }
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
