//! The journal reader: the header first (a newer major schema is refused before anything else is
//! read), then every record in time order. A file cut mid-line (the writer stopped while writing) is
//! read up to its last whole record, with a warning naming the line; anything else malformed is an
//! error naming the line.

use std::path::{Path, PathBuf};

use crate::schema::{End, Event, Header, Record, SCHEMA, Snapshot, Tick};
use crate::writer::JOURNAL_FILE;

#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    // The I/O error is the `source`, not repeated in the message: `{:#}` prints the chain.
    #[error("{}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: empty: not a foxhunt journal", path.display())]
    Empty { path: PathBuf },
    #[error("{}:1: expected the journal's header record, got {found}", path.display())]
    NoHeader { path: PathBuf, found: String },
    #[error(
        "{}: journal schema {found} is newer than this foxhunt reads ({reads}.x): update foxhunt to read it",
        path.display()
    )]
    Newer { path: PathBuf, found: String, reads: u32 },
    #[error("{}:{line}: {reason}", path.display())]
    BadLine { path: PathBuf, line: usize, reason: String },
    #[error("{}:{line}: record at {t_s} s comes after one at {previous_s} s: records must be in time order", path.display())]
    OutOfOrder { path: PathBuf, line: usize, t_s: f64, previous_s: f64 },
}

/// A journal, read.
#[derive(Debug, Clone, PartialEq)]
pub struct Journal {
    pub path: PathBuf,
    pub header: Header,
    /// Every record after the header, in file order.
    pub records: Vec<Record>,
    /// What was tolerated (a last line cut short).
    pub warnings: Vec<String>,
}

impl Journal {
    /// Reads `path`: a `journal.jsonl`, or a hunt's folder holding one.
    pub fn read(path: &Path) -> Result<Self, ReadError> {
        let path = if path.is_dir() { path.join(JOURNAL_FILE) } else { path.to_path_buf() };
        let bytes = std::fs::read(&path).map_err(|source| ReadError::Io { path: path.clone(), source })?;
        let text = String::from_utf8_lossy(&bytes);
        Self::parse(&path, &text)
    }

    /// Parses a journal's text (`path` names it in errors).
    pub fn parse(path: &Path, text: &str) -> Result<Self, ReadError> {
        let path = path.to_path_buf();
        let complete = text.ends_with('\n');
        let lines: Vec<&str> = text.lines().collect();
        let Some(first) = lines.first() else { return Err(ReadError::Empty { path }) };
        let header = parse_header(&path, first)?;
        let mut records = Vec::with_capacity(lines.len());
        let mut warnings = Vec::new();
        let mut previous_s = 0.0;
        let mut next_tick = 0u64;
        for (i, line) in lines.iter().enumerate().skip(1) {
            let number = i + 1;
            if line.trim().is_empty() {
                continue;
            }
            let record: Record = match serde_json::from_str(line) {
                Ok(r) => r,
                Err(e) if number == lines.len() && !complete => {
                    let warning = format!(
                        "{}:{number}: cut short (the writer stopped mid-record); read up to line {}",
                        path.display(),
                        number - 1
                    );
                    tracing::warn!("{warning}");
                    warnings.push(warning);
                    let _ = e;
                    break;
                }
                Err(e) => return Err(ReadError::BadLine { path, line: number, reason: e.to_string() }),
            };
            let bad = |reason: String| ReadError::BadLine { path: path.clone(), line: number, reason };
            let t_s = record.t_s();
            if !(t_s.is_finite() && t_s >= 0.0) {
                return Err(bad(format!("time {t_s} s: expected a finite time >= 0")));
            }
            if t_s < previous_s {
                return Err(ReadError::OutOfOrder { path, line: number, t_s, previous_s });
            }
            previous_s = t_s;
            match &record {
                Record::Header(_) => return Err(bad("a second header".into())),
                Record::Tick(tick) => {
                    if tick.tick != next_tick {
                        return Err(bad(format!("tick {} where tick {next_tick} was expected", tick.tick)));
                    }
                    next_tick += 1;
                    check_tick(tick).map_err(bad)?;
                }
                Record::Snapshot(s) => {
                    if let Some(&(cell, _)) = s.cells.iter().find(|&&(c, _)| c as usize >= s.grid.len()) {
                        return Err(bad(format!(
                            "snapshot cell {cell} outside its {}-cell grid",
                            s.grid.len()
                        )));
                    }
                }
                Record::Event(_) | Record::End(_) => {}
            }
            records.push(record);
        }
        Ok(Self { path, header, records, warnings })
    }

    pub fn ticks(&self) -> impl Iterator<Item = &Tick> {
        self.records.iter().filter_map(|r| if let Record::Tick(t) = r { Some(t.as_ref()) } else { None })
    }

    pub fn events(&self) -> impl Iterator<Item = &Event> {
        self.records.iter().filter_map(|r| if let Record::Event(e) = r { Some(e) } else { None })
    }

    pub fn snapshots(&self) -> impl Iterator<Item = &Snapshot> {
        self.records.iter().filter_map(|r| if let Record::Snapshot(s) = r { Some(s) } else { None })
    }

    /// The end record, if the hunt got that far.
    pub fn end(&self) -> Option<&End> {
        self.records.iter().find_map(|r| if let Record::End(e) = r { Some(e) } else { None })
    }
}

/// The header, checked for its schema before its fields are read (a newer major may have others).
fn parse_header(path: &Path, line: &str) -> Result<Header, ReadError> {
    let no_header = |found: String| ReadError::NoHeader { path: path.to_path_buf(), found };
    let value: serde_json::Value =
        serde_json::from_str(line).map_err(|e| no_header(format!("a line that is not JSON ({e})")))?;
    if value.get("record").and_then(|r| r.as_str()) != Some("header") {
        return Err(no_header(format!("{:.80}", line)));
    }
    let schema = value.get("schema").and_then(|s| s.as_str()).unwrap_or("");
    let major: Option<u32> = schema.split('.').next().and_then(|m| m.parse().ok());
    match major {
        Some(m) if m > SCHEMA.major => {
            return Err(ReadError::Newer {
                path: path.to_path_buf(),
                found: schema.to_string(),
                reads: SCHEMA.major,
            });
        }
        Some(_) => {}
        None => return Err(no_header(format!("a header without a schema version ({schema:?})"))),
    }
    match serde_json::from_value::<Record>(value) {
        Ok(Record::Header(h)) => Ok(*h),
        Ok(_) => Err(no_header("another record".into())),
        Err(e) => Err(ReadError::BadLine { path: path.to_path_buf(), line: 1, reason: e.to_string() }),
    }
}

/// What serde cannot check: the numbers a tick's consumers rely on.
fn check_tick(t: &Tick) -> Result<(), String> {
    let p = &t.pose;
    if !(p.pos.north_m.is_finite() && p.pos.east_m.is_finite() && p.heading_deg.is_finite()) {
        return Err(format!("tick {}: pose {p:?} is not finite", t.tick));
    }
    let b = &t.belief;
    if !(b.max_norm.is_finite() && (0.0..=1.0 + 1e-9).contains(&b.max_norm)) {
        return Err(format!("tick {}: max-norm {} is not a probability", t.tick, b.max_norm));
    }
    Ok(())
}
