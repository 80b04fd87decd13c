//! foxhunt-journal: the flight journal. One folder per hunt holding `journal.jsonl` (a header, then a
//! record per tick, per event and per belief snapshot, then the end) and the hunt's artefacts. The
//! writer makes every record durable as it is written; the reader tolerates a journal cut mid-line and
//! refuses a newer schema; replay feeds the recorded poses and observations through `Hunt::step`
//! again. The schema is documented in `docs/journal.md`.

pub mod reader;
pub mod replay;
pub mod schema;
pub mod writer;

pub use reader::{Journal, ReadError};
pub use replay::{Replay, ReplayedTick, first_difference, replay, replay_each};
pub use schema::{
    BeliefStats, DEFAULT_SNAPSHOT_EVERY, End, Event, FilterState, Header, Origin, OutOfBand, Radio, Record,
    SCHEMA, Schema, SecondEnd, Snapshot, Source, Tick, Truth,
};
pub use writer::{JOURNAL_FILE, JournalWriter, WriteError};
pub mod analyze;
pub mod export;
