//! The journal writer: one JSON object per line, each written whole with one `write` and synced, so a
//! crash (`kill -9`, a power cut) loses at most the record being written, and a reader finds every
//! record before it intact.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::schema::{Header, Record};

/// The file name inside a hunt's folder.
pub const JOURNAL_FILE: &str = "journal.jsonl";

#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    // The I/O error is the `source`, not repeated in the message: `{:#}` prints the chain.
    #[error("{}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: cannot encode a {what} record: {source}", path.display())]
    Encode { path: PathBuf, what: &'static str, source: serde_json::Error },
}

/// Appends records to `DIR/journal.jsonl`. Records must come in time order; the writer keeps them so
/// (a record stamped earlier than the last one is written at the last one's time).
pub struct JournalWriter {
    path: PathBuf,
    file: File,
    last_t_s: f64,
    records: u64,
}

impl JournalWriter {
    /// Creates `dir/journal.jsonl` (the folder too), refusing to overwrite a journal already there,
    /// and writes the header.
    pub fn create(dir: &Path, header: &Header) -> Result<Self, WriteError> {
        let path = dir.join(JOURNAL_FILE);
        let io = |source| WriteError::Io { path: path.clone(), source };
        std::fs::create_dir_all(dir).map_err(io)?;
        let file = File::options().write(true).create_new(true).open(&path).map_err(io)?;
        let mut writer = Self { path, file, last_t_s: 0.0, records: 0 };
        writer.write(Record::Header(Box::new(header.clone())))?;
        Ok(writer)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Records written so far, the header included.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Writes one record as one line, and syncs it to the disk.
    pub fn write(&mut self, mut record: Record) -> Result<(), WriteError> {
        let t_s = record.t_s();
        if t_s < self.last_t_s {
            set_t_s(&mut record, self.last_t_s);
        }
        self.last_t_s = self.last_t_s.max(t_s);
        let what = kind(&record);
        let mut line = serde_json::to_string(&record).map_err(|source| WriteError::Encode {
            path: self.path.clone(),
            what,
            source,
        })?;
        line.push('\n');
        let io = |source| WriteError::Io { path: self.path.clone(), source };
        self.file.write_all(line.as_bytes()).map_err(io)?;
        self.file.sync_data().map_err(io)?;
        self.records += 1;
        Ok(())
    }
}

fn kind(record: &Record) -> &'static str {
    match record {
        Record::Header(_) => "header",
        Record::Tick(_) => "tick",
        Record::Event(_) => "event",
        Record::Snapshot(_) => "snapshot",
        Record::End(_) => "end",
    }
}

fn set_t_s(record: &mut Record, t_s: f64) {
    match record {
        Record::Header(_) => {}
        Record::Tick(t) => t.t_s = t_s,
        Record::Event(e) => e.t_s = t_s,
        Record::Snapshot(s) => s.t_s = t_s,
        Record::End(e) => e.t_s = t_s,
    }
}
