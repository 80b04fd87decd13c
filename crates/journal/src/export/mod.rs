//! A journal handed on in the formats teams already use: MCAP for Foxglove, CSV for spreadsheets and
//! scripts, GeoJSON for GIS tools and phones, KML for Google Earth.
//!
//! Each format renders the whole file in memory first (a flight's export is a few MB at most), so a
//! journal that cannot be exported writes nothing, and a failed write names the output path alone.

pub mod foxglove;
pub mod geojson;
pub mod kml;
pub mod map;
pub mod table;

use std::path::{Path, PathBuf};

use foxhunt_core::{GeodesyError, LatLon, LocalFrame};

use crate::reader::Journal;

pub use map::{HuntMap, MapEstimate, MapEvent};

/// An export format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Mcap,
    Csv,
    GeoJson,
    Kml,
}

impl Format {
    pub fn name(self) -> &'static str {
        match self {
            Format::Mcap => "MCAP",
            Format::Csv => "CSV",
            Format::GeoJson => "GeoJSON",
            Format::Kml => "KML",
        }
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Why an export failed. Each message names what failed; the cause is its `source()` (printed after
/// it by `{:#}` in the CLI), not repeated in the message.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(
        "{format}: the journal has no geodetic origin (a simulated Monte Carlo run is not placed on the Earth): export it as CSV or MCAP instead"
    )]
    NoOrigin { format: Format },
    #[error("the journal's origin")]
    BadOrigin(#[from] GeodesyError),
    #[error("{}: is the journal being exported: choose another output path", path.display())]
    OverwritesJournal { path: PathBuf },
    #[error("cannot write {}", path.display())]
    Output { path: PathBuf, source: std::io::Error },
    #[error("writing MCAP")]
    Mcap(#[from] mcap::McapError),
    #[error("writing CSV")]
    Csv(#[from] csv::Error),
    #[error("writing {format}")]
    Encode { format: Format, source: std::io::Error },
}

/// The journal's local frame on the Earth, if it has one.
pub fn frame(journal: &Journal) -> Result<Option<LocalFrame>, ExportError> {
    let Some(origin) = journal.header.origin else { return Ok(None) };
    let centre = LatLon::new("origin", origin.lat_deg, origin.lon_deg)?;
    Ok(Some(LocalFrame::new(centre, origin.centre_ne)))
}

/// The journal in `format`, as the file's bytes.
pub fn render(journal: &Journal, format: Format) -> Result<Vec<u8>, ExportError> {
    match format {
        Format::Mcap => foxglove::render(journal),
        Format::Csv => table::render(journal),
        Format::GeoJson => Ok(geojson::render(&HuntMap::of_journal(journal, format)?)),
        Format::Kml => kml::render(&HuntMap::of_journal(journal, format)?),
    }
}

/// One file written.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    pub format: Format,
    pub path: PathBuf,
    pub size_bytes: usize,
}

/// Renders every requested output, then writes them: a journal that one format refuses (no origin
/// for a map) writes no file at all.
pub fn export(journal: &Journal, outputs: &[(Format, &Path)]) -> Result<Vec<Written>, ExportError> {
    let mut rendered = Vec::with_capacity(outputs.len());
    for &(format, path) in outputs {
        if is_same_file(path, &journal.path) {
            return Err(ExportError::OverwritesJournal { path: path.to_path_buf() });
        }
        rendered.push((format, path, render(journal, format)?));
    }
    rendered
        .into_iter()
        .map(|(format, path, bytes)| {
            std::fs::write(path, &bytes)
                .map_err(|source| ExportError::Output { path: path.to_path_buf(), source })?;
            Ok(Written { format, path: path.to_path_buf(), size_bytes: bytes.len() })
        })
        .collect()
}

/// Whether `output` is the file `journal` (an output that does not exist yet is not).
fn is_same_file(output: &Path, journal: &Path) -> bool {
    match (std::fs::canonicalize(output), std::fs::canonicalize(journal)) {
        (Ok(o), Ok(j)) => o == j,
        _ => false,
    }
}
