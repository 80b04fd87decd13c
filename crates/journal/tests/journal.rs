//! The journal's faults: a file cut mid-line, garbage, a newer schema, a missing header, NaN,
//! records out of order; and the round trip and replay of a journal written here.

use foxhunt_core::antenna::default_model;
use foxhunt_core::{Command, Hunt, HuntConfig, Ne, Preset};
use foxhunt_journal::{
    BeliefStats, Header, Journal, JournalWriter, ReadError, Record, SCHEMA, Snapshot, Source, Tick,
    first_difference, replay,
};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn header(hunt: HuntConfig) -> Header {
    Header {
        schema: SCHEMA,
        source: Source::Sim,
        foxhunt_version: "test".into(),
        git_commit: None,
        created_utc: "2026-12-16T00:00:00Z".into(),
        antenna_model: hunt.antenna_model(),
        hunt,
        seed: 7,
        origin: None,
        truth: None,
        radio: None,
        snapshot_every: 5,
    }
}

/// A journal of a simulated soft hunt of `n` ticks, written through the writer as `fly` does.
fn write_hunt(dir: &std::path::Path, n: u64) -> Journal {
    let config = HuntConfig::preset(Preset::Product);
    let mut writer = JournalWriter::create(dir, &header(config.clone())).unwrap();
    let mut hunt = Hunt::new(&config).unwrap();
    let sensor = hunt.sensor().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut world = ChaCha8Rng::seed_from_u64(99);
    let target = Ne::new(150.0, 60.0);
    let mut pose = hunt.start_pose();
    for tick in 0..n {
        let t_s = (tick + 1) as f64;
        let observation = (tick % 4 != 3).then(|| sensor.sample(&pose, target, &mut world));
        let step = hunt.step(t_s, &pose, observation.as_ref(), &mut rng);
        writer
            .write(Record::Tick(Box::new(Tick {
                tick,
                t_s,
                pose,
                lat_deg: None,
                lon_deg: None,
                radio: None,
                observation,
                refused: None,
                verdict: step.verdict,
                command: step.command,
                belief: BeliefStats::of(hunt.belief()),
                mode: None,
                filter: Default::default(),
            })))
            .unwrap();
        if tick % 5 == 4 {
            writer.write(Record::Snapshot(Snapshot::of(tick, t_s, hunt.belief()))).unwrap();
        }
        match step.command {
            Command::Move(a) => pose = a.apply(&pose, 1.0),
            _ => break,
        }
    }
    Journal::read(dir).unwrap()
}

#[test]
fn a_written_journal_reads_back_and_replays_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let journal = write_hunt(dir.path(), 12);
    assert_eq!(journal.ticks().count(), 12);
    assert_eq!(journal.snapshots().count(), 2);
    assert!(journal.warnings.is_empty());
    let replayed = replay(&journal, &journal.header.hunt).unwrap();
    assert_eq!(first_difference(&journal, &replayed), None);
    // Another model on the same flight is another hunt, and the comparison says where.
    let bit = HuntConfig { sensor: foxhunt_core::SensorKind::Fov, ..journal.header.hunt.clone() };
    let other = replay(&journal, &bit).unwrap();
    assert!(first_difference(&journal, &other).is_some());
    // A snapshot keeps the cells that matter.
    let snap = journal.snapshots().last().unwrap();
    let total: f64 = snap.masses().iter().sum();
    assert!(total > 0.999 && snap.cells.len() < snap.grid.len(), "{total}, {} cells", snap.cells.len());
}

#[test]
fn a_journal_cut_mid_line_reads_up_to_its_last_whole_record() {
    let dir = tempfile::tempdir().unwrap();
    let journal = write_hunt(dir.path(), 6);
    let text = std::fs::read_to_string(&journal.path).unwrap();
    let cut = &text[..text.len() - 40];
    let lines = cut.lines().count();
    let read = Journal::parse(&journal.path, cut).unwrap();
    assert_eq!(read.records.len(), journal.records.len() - 1);
    assert_eq!(read.warnings.len(), 1);
    assert!(read.warnings[0].contains(&format!(":{lines}: cut short")), "{:?}", read.warnings);
}

fn error(text: &str) -> String {
    Journal::parse(std::path::Path::new("j.jsonl"), text).unwrap_err().to_string()
}

#[test]
fn bad_journals_are_errors_naming_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let journal = write_hunt(dir.path(), 4);
    let text = std::fs::read_to_string(&journal.path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let join = |v: &[&str]| v.join("\n") + "\n";
    // Garbage in the middle (not the cut last line).
    let garbage = join(&[lines[0], lines[1], "{not json", lines[2]]);
    assert!(error(&garbage).contains("j.jsonl:3:"), "{}", error(&garbage));
    // No header.
    assert!(error(&join(&lines[1..])).contains("expected the journal's header"));
    assert!(matches!(Journal::parse("x".as_ref(), ""), Err(ReadError::Empty { .. })));
    // A newer major schema: refused before its fields are read; a newer minor is read.
    let this = format!("\"schema\":\"{}\"", foxhunt_journal::SCHEMA);
    assert!(lines[0].contains(&this), "{}", lines[0]);
    let newer = lines[0].replace(&this, "\"schema\":\"2.0\"");
    assert!(error(&join(&[&newer, lines[1]])).contains("newer than this foxhunt"));
    let minor = lines[0].replace(&this, &format!("\"schema\":\"1.{}\"", foxhunt_journal::SCHEMA.minor + 5));
    // A newer minor's added fields are ignored.
    let added = lines[1].replacen("{\"record\":\"tick\",", "{\"record\":\"tick\",\"added_in_1_7\":3,", 1);
    assert!(Journal::parse("x".as_ref(), &join(&[&minor, &added])).is_ok());
    // NaN is written by serde as null, which no number field accepts.
    let nan = lines[1].replacen("\"max_norm\":", "\"max_norm\":null,\"x\":", 1);
    assert!(error(&join(&[lines[0], &nan])).contains("j.jsonl:2:"));
    // Out of order: the second tick before the first.
    let swapped = join(&[lines[0], lines[2], lines[1]]);
    let e = error(&swapped);
    assert!(e.contains("j.jsonl:") && (e.contains("time order") || e.contains("expected")), "{e}");
}

/// One small journal's text and record count, written once for the property tests.
fn small_journal() -> &'static (String, usize) {
    static JOURNAL: std::sync::OnceLock<(String, usize)> = std::sync::OnceLock::new();
    JOURNAL.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let journal = write_hunt(dir.path(), 4);
        (std::fs::read_to_string(&journal.path).unwrap(), journal.records.len())
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Whatever the bytes, reading gives a journal or an error, never a panic.
    #[test]
    fn any_bytes_read_or_error(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = Journal::parse("fuzz.jsonl".as_ref(), &text);
    }

    /// A valid journal with one line mangled anywhere: a journal or an error naming a line.
    #[test]
    fn a_mangled_line_is_an_error_or_tolerated(line in 0usize..6, at in 0usize..200, byte in any::<u8>()) {
        let (text, records) = small_journal();
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        let l = line % lines.len();
        let mut b = lines[l].clone().into_bytes();
        let i = at % b.len().max(1);
        if !b.is_empty() { b[i] = byte; }
        lines[l] = String::from_utf8_lossy(&b).into_owned();
        match Journal::parse("m.jsonl".as_ref(), &(lines.join("\n") + "\n")) {
            Ok(j) => prop_assert!(j.records.len() <= *records),
            Err(e) => prop_assert!(e.to_string().starts_with("m.jsonl"), "{e}"),
        }
    }
}

#[test]
fn a_header_round_trips_with_the_shipped_model() {
    let h = header(HuntConfig::preset(Preset::Paper));
    assert_eq!(h.antenna_model, default_model());
    let text = serde_json::to_string(&Record::Header(Box::new(h.clone()))).unwrap();
    assert_eq!(serde_json::from_str::<Record>(&text).unwrap(), Record::Header(Box::new(h)));
}
