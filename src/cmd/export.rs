//! `foxhunt export JOURNAL --mcap|--csv|--geojson|--kml OUT`: the journal in the formats teams
//! already use (Foxglove, spreadsheets, GIS tools, Google Earth); several at once.

use std::path::PathBuf;

use foxhunt_journal::Journal;
use foxhunt_journal::export::{self, Format};

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("output").required(true).multiple(true)))]
pub struct ExportArgs {
    /// The journal: a journal.jsonl, or the run folder holding it.
    journal: PathBuf,
    /// MCAP for Foxglove: pose, GPS fix, radio and observations, the hunt's state, the belief as a
    /// grid, events.
    #[arg(long, value_name = "OUT.mcap", group = "output")]
    mcap: Option<PathBuf>,
    /// CSV, one row per tick.
    #[arg(long, value_name = "OUT.csv", group = "output")]
    csv: Option<PathBuf>,
    /// GeoJSON: the track, the estimate, its 95% circle, the search area, the events (needs the
    /// journal's geodetic origin).
    #[arg(long, value_name = "OUT.geojson", group = "output")]
    geojson: Option<PathBuf>,
    /// KML 2.2 for Google Earth, the same features as --geojson.
    #[arg(long, value_name = "OUT.kml", group = "output")]
    kml: Option<PathBuf>,
}

pub fn run(args: ExportArgs) -> anyhow::Result<()> {
    let journal = Journal::read(&args.journal)?;
    for warning in &journal.warnings {
        eprintln!("warning: {warning}");
    }
    let requested = [
        (Format::Mcap, &args.mcap),
        (Format::Csv, &args.csv),
        (Format::GeoJson, &args.geojson),
        (Format::Kml, &args.kml),
    ];
    let outputs: Vec<_> = requested.iter().filter_map(|(f, p)| p.as_deref().map(|p| (*f, p))).collect();
    println!(
        "{}: {} ticks, {} belief snapshots, {} events",
        journal.path.display(),
        journal.ticks().count(),
        journal.snapshots().count(),
        journal.events().count()
    );
    for written in export::export(&journal, &outputs)? {
        println!("wrote {} ({}, {} bytes)", written.path.display(), written.format, written.size_bytes);
    }
    Ok(())
}
