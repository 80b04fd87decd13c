//! The exports of a journal written here, read back by independent readers: MCAP by Foxglove's
//! Python `mcap` package, KML by Python's xml.etree, CSV by the csv crate's reader, GeoJSON as JSON.

#[path = "../../vehicle/tests/support/mod.rs"]
mod support;

use std::path::{Path, PathBuf};
use std::process::Command as Process;

use foxhunt_core::{Command, Hunt, HuntConfig, LatLon, LocalFrame, Ne, Preset, Square};
use foxhunt_journal::export::{self, ExportError, Format, foxglove, table};
use foxhunt_journal::{
    BeliefStats, End, Event, Header, Journal, JournalWriter, Origin, Radio, Record, SCHEMA, Snapshot, Source,
    Tick,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

const ORIGIN: Origin =
    Origin { lat_deg: 37.4275, lon_deg: -122.1697, centre_ne: Ne { north_m: 100.0, east_m: 100.0 } };
/// Text that XML must escape, in a header field and an event.
const AWKWARD: &str = "pilot <took> over & \"landed\"";
/// An autopilot's status text, NUL-padded and with a bell: characters no XML can hold.
const UNXMLABLE: &str = "battery\u{7} low\u{0}\u{0}";
const CREATED_UTC: &str = "2026-12-16T10:00:00Z";
/// `CREATED_UTC` in Unix nanoseconds.
const CREATED_NS: u64 = 1_797_415_200_000_000_000;

fn header(hunt: HuntConfig, origin: Option<Origin>) -> Header {
    Header {
        schema: SCHEMA,
        source: Source::Demo,
        foxhunt_version: "test".into(),
        git_commit: None,
        created_utc: CREATED_UTC.into(),
        antenna_model: hunt.antenna_model(),
        hunt,
        seed: 7,
        origin,
        truth: None,
        radio: Some(format!("sim:tx=<150&60> {AWKWARD}")),
        snapshot_every: 5,
    }
}

/// A journal of a simulated soft hunt of `n` ticks written through the writer as `fly` does (as
/// tests/journal.rs's `write_hunt`, with radio records, events, a last snapshot and the end).
fn write_hunt(dir: &Path, n: u64, origin: Option<Origin>) -> Journal {
    write_hunt_claiming(dir, n, origin, |_| None)
}

/// `write_hunt`, its end claiming the square `claim` makes of the final belief (a located hunt).
fn write_hunt_claiming(
    dir: &Path,
    n: u64,
    origin: Option<Origin>,
    claim: impl Fn(&foxhunt_core::Belief) -> Option<Square>,
) -> Journal {
    let config = HuntConfig::preset(Preset::Product);
    let mut writer = JournalWriter::create(dir, &header(config.clone(), origin)).unwrap();
    let mut hunt = Hunt::new(&config).unwrap();
    let sensor = hunt.sensor().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut world = ChaCha8Rng::seed_from_u64(99);
    let target = Ne::new(150.0, 60.0);
    let mut pose = hunt.start_pose();
    let mut t_s = 0.0;
    for tick in 0..n {
        t_s = (tick + 1) as f64;
        let observation = (tick % 4 != 3).then(|| sensor.sample(&pose, target, &mut world));
        let radio = Radio {
            front_db: Some(-40.0),
            rear_db: Some(-45.5),
            diff_db: observation.and_then(|o| match o {
                foxhunt_core::Observation::Soft { diff_db, .. } => Some(diff_db),
                _ => None,
            }),
            snr_db: Some(20.0),
            pulse_frames: None,
            reason: observation.is_none().then(|| "below the noise floor".to_string()),
            out_of_band: None,
        };
        let step = hunt.step(t_s, &pose, observation.as_ref(), &mut rng);
        writer
            .write(Record::Tick(Box::new(Tick {
                tick,
                t_s,
                pose,
                lat_deg: None,
                lon_deg: None,
                radio: Some(radio),
                observation,
                refused: None,
                verdict: step.verdict,
                command: step.command,
                belief: BeliefStats::of(hunt.belief()),
                mode: Some("GUIDED".into()),
                filter: Default::default(),
            })))
            .unwrap();
        if tick == 2 {
            let details = serde_json::json!({ "from": "GUIDED", "to": "LOITER" });
            writer
                .write(Record::Event(Event {
                    t_s,
                    kind: "mode_change".into(),
                    text: AWKWARD.into(),
                    details,
                }))
                .unwrap();
        }
        if tick % 5 == 4 {
            writer.write(Record::Snapshot(Snapshot::of(tick, t_s, hunt.belief()))).unwrap();
        }
        match step.command {
            Command::Move(a) => pose = a.apply(&pose, 1.0),
            _ => break,
        }
    }
    let details = serde_json::json!({});
    let text = UNXMLABLE.to_string();
    writer
        .write(Record::Event(Event { t_s, kind: "status_text".into(), text, details: details.clone() }))
        .unwrap();
    writer
        .write(Record::Event(Event { t_s, kind: "capped".into(), text: "time's up".into(), details }))
        .unwrap();
    writer.write(Record::Snapshot(Snapshot::of(n - 1, t_s, hunt.belief()))).unwrap();
    let belief = BeliefStats::of(hunt.belief());
    let claim = claim(hunt.belief());
    writer
        .write(Record::End(End {
            t_s,
            end: if claim.is_some() { "located" } else { "capped" }.into(),
            belief,
            lat_deg: None,
            lon_deg: None,
            claim,
            second: None,
        }))
        .unwrap();
    Journal::read(dir).unwrap()
}

const TICKS: u64 = 12;

/// A journal with an origin, in a fresh folder that also takes the exports.
fn placed() -> (tempfile::TempDir, Journal) {
    let dir = tempfile::tempdir().unwrap();
    let journal = write_hunt(dir.path(), TICKS, Some(ORIGIN));
    assert_eq!(journal.ticks().count() as u64, TICKS);
    (dir, journal)
}

fn export_one(journal: &Journal, format: Format, path: &Path) {
    let written = export::export(journal, &[(format, path)]).unwrap();
    assert_eq!(written.len(), 1);
    assert_eq!(written[0].size_bytes as u64, std::fs::metadata(path).unwrap().len());
}

/// The Python with the `mcap` reader: the pymavlink venv's, which scripts/requirements-test.txt fills.
fn python_with_mcap() -> Option<PathBuf> {
    let python = support::python()?;
    let works = Process::new(&python).args(["-c", "import mcap.reader"]).status().is_ok_and(|s| s.success());
    if works {
        return Some(python);
    }
    let note = format!(
        "the mcap reader is not installed in {} (pip install -r scripts/requirements-test.txt)",
        python.display()
    );
    assert!(std::env::var("CI").as_deref() != Ok("true"), "{note}");
    eprintln!("skipping: {note}");
    None
}

/// Runs `tests/py/<script> <file>` and parses its JSON.
fn run_python(python: &Path, script: &str, file: &Path) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/py").join(script);
    let out = Process::new(python).arg(&script).arg(file).output().unwrap();
    assert!(out.status.success(), "{}: {}", script.display(), String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn mcap_reads_back_in_foxgloves_reader_with_a_message_per_record() {
    let Some(python) = python_with_mcap() else { return };
    let (dir, journal) = placed();
    let path = dir.path().join("hunt.mcap");
    export_one(&journal, Format::Mcap, &path);
    let read = run_python(&python, "read_mcap.py", &path);
    let topics = &read["topics"];
    let ticks = journal.ticks().count() as u64;
    let snapshots = journal.snapshots().count() as u64;
    let events = journal.events().count() as u64;
    assert_eq!((snapshots, events), (3, 3), "the journal written here");
    let expected = [
        (foxglove::Topic::Pose, ticks),
        (foxglove::Topic::Fix, ticks),
        (foxglove::Topic::Observation, ticks),
        (foxglove::Topic::Hunt, ticks),
        (foxglove::Topic::Belief, snapshots),
        (foxglove::Topic::Events, events),
    ];
    assert_eq!(topics.as_object().unwrap().len(), expected.len(), "{topics}");
    for (topic, count) in expected {
        let t = &topics[topic.topic()];
        assert_eq!(t["count"], count, "{}", topic.topic());
        assert_eq!(
            read["summary_counts"][topic.topic()],
            count,
            "{}: the summary's statistics",
            topic.topic()
        );
        assert_eq!(t["schema"], topic.schema_name());
        assert_eq!(t["schema_encoding"], "jsonschema");
        assert_eq!(t["message_encoding"], "json");
        assert_eq!(
            t["undeclared"],
            serde_json::json!([]),
            "{}: fields the schema does not declare",
            topic.topic()
        );
    }
    // Log times: created_utc plus t_s.
    let first = journal.ticks().next().unwrap();
    let pose_times = topics["/pose"]["log_times_ns"].as_array().unwrap();
    assert_eq!(pose_times[0].as_u64().unwrap(), CREATED_NS + (first.t_s * 1e9) as u64);
    let stamp = &topics["/pose"]["first"]["timestamp"];
    assert_eq!(stamp["sec"].as_u64().unwrap(), CREATED_NS / 1_000_000_000 + first.t_s as u64);
    // The pose in frame `hunt`: x east, y north, yaw anticlockwise from east.
    let pose = &topics["/pose"]["first"]["pose"];
    assert_eq!(pose["position"]["x"].as_f64().unwrap(), first.pose.pos.east_m);
    assert_eq!(pose["position"]["y"].as_f64().unwrap(), first.pose.pos.north_m);
    let (qz, qw) = (pose["orientation"]["z"].as_f64().unwrap(), pose["orientation"]["w"].as_f64().unwrap());
    let yaw_deg = (2.0 * qz.atan2(qw)).to_degrees();
    let heading_deg = (90.0 - yaw_deg).rem_euclid(360.0);
    assert!(
        (heading_deg - first.pose.heading_deg).abs() < 1e-9,
        "{heading_deg} vs {}",
        first.pose.heading_deg
    );
    // The fix is the pose placed through the origin.
    let frame = LocalFrame::new(LatLon::new("t", ORIGIN.lat_deg, ORIGIN.lon_deg).unwrap(), ORIGIN.centre_ne);
    let ll = frame.to_lat_lon(first.pose.pos);
    let fix = &topics["/fix"]["first"];
    assert_eq!(
        (fix["latitude"].as_f64().unwrap(), fix["longitude"].as_f64().unwrap()),
        (ll.lat_deg, ll.lon_deg)
    );
    // The hunt's figures, exactly.
    let hunt = &topics["/hunt"]["first"];
    assert_eq!(hunt["max_norm"].as_f64().unwrap(), first.belief.max_norm);
    assert_eq!(hunt["command"]["kind"], "move");
    // The grid: every cell, masses summing to the snapshot's.
    let snap = journal.snapshots().next().unwrap();
    let belief = &topics["/belief"];
    assert_eq!(belief["grid_cells"], snap.grid.len());
    assert_eq!(belief["first"]["column_count"], snap.grid.n_east());
    assert_eq!(belief["first"]["cell_size"]["x"].as_f64().unwrap(), snap.grid.cell_m());
    assert_eq!(belief["first"]["pose"]["position"]["x"].as_f64().unwrap(), snap.grid.origin().east_m);
    let mass: f64 = snap.cells.iter().map(|&(_, m)| f64::from(m)).sum();
    assert!((belief["grid_mass_sum"].as_f64().unwrap() - mass).abs() < 1e-5, "{}", belief["grid_mass_sum"]);
    // The events, as the Log panel shows them, and the header as metadata.
    let log = &topics["/events"]["first"];
    assert_eq!(log["name"], "mode_change");
    assert_eq!(log["message"], AWKWARD);
    let header: Value =
        serde_json::from_str(read["metadata"]["foxhunt"]["header"].as_str().unwrap()).unwrap();
    assert_eq!(header["seed"], 7);
}

/// The KML's placemarks by name.
fn placemark<'a>(kml: &'a Value, name: &str) -> &'a Value {
    let all = kml["placemarks"].as_array().unwrap();
    let found: Vec<_> = all.iter().filter(|p| p["name"] == name).collect();
    assert_eq!(found.len(), 1, "placemark {name:?} in {all:?}");
    found[0]
}

#[test]
fn kml_is_kml_2_2_with_the_track_and_escapes_every_text() {
    let Some(python) = support::python() else { return };
    let (dir, journal) = placed();
    let path = dir.path().join("hunt.kml");
    export_one(&journal, Format::Kml, &path);
    let kml = run_python(&python, "read_kml.py", &path);
    assert_eq!(kml["root"], "{http://www.opengis.net/kml/2.2}kml");
    // Text with < & > and quotes reads back as written.
    assert!(kml["description"].as_str().unwrap().contains(AWKWARD), "{}", kml["description"]);
    let event = placemark(&kml, "mode_change");
    assert_eq!(event["description"], AWKWARD);
    assert_eq!(event["geometry"], "Point");
    // Characters XML cannot hold are replaced, not written (expat would refuse the file).
    assert_eq!(placemark(&kml, "status_text")["description"], "battery\u{fffd} low\u{fffd}\u{fffd}");
    let track = placemark(&kml, "track");
    assert_eq!(track["geometry"], "LineString");
    let tuples = track["tuples"][0].as_array().unwrap();
    assert_eq!(tuples.len() as u64, TICKS);
    // lon,lat,alt: the first tuple is the first pose placed through the origin.
    let frame = LocalFrame::new(LatLon::new("t", ORIGIN.lat_deg, ORIGIN.lon_deg).unwrap(), ORIGIN.centre_ne);
    let first = frame.to_lat_lon(journal.ticks().next().unwrap().pose.pos);
    let (lon, lat) = (tuples[0][0].as_f64().unwrap(), tuples[0][1].as_f64().unwrap());
    assert!(
        (lon - first.lon_deg).abs() < 1e-7 && (lat - first.lat_deg).abs() < 1e-7,
        "{lon},{lat} vs {first}"
    );
    // The estimate, its circle and the area.
    assert_eq!(placemark(&kml, "most probable cell (not a claim)")["geometry"], "Point");
    let circle = placemark(&kml, "95% credible circle");
    assert_eq!(circle["geometry"], "Polygon");
    let ring = circle["tuples"][0].as_array().unwrap();
    assert_eq!(ring.first(), ring.last(), "a closed ring");
    assert_eq!(placemark(&kml, "search area")["tuples"][0].as_array().unwrap().len(), 5);
}

#[test]
fn geojson_has_the_track_estimate_region_and_area_in_lon_lat_order() {
    let (dir, journal) = placed();
    let path = dir.path().join("hunt.geojson");
    export_one(&journal, Format::GeoJson, &path);
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(doc["type"], "FeatureCollection");
    let features = doc["features"].as_array().unwrap();
    let kinds: Vec<&str> = features.iter().map(|f| f["properties"]["kind"].as_str().unwrap()).collect();
    assert_eq!(kinds, ["estimate", "credible95", "area", "track", "event", "event", "event"]);
    let geometry = |kind: &str| &features[kinds.iter().position(|&k| k == kind).unwrap()]["geometry"];
    for f in features {
        assert_eq!(f["type"], "Feature");
    }
    // [lon, lat]: at Stanford the longitude is about -122 and the latitude about 37.
    let frame = LocalFrame::new(LatLon::new("t", ORIGIN.lat_deg, ORIGIN.lon_deg).unwrap(), ORIGIN.centre_ne);
    let end = journal.end().unwrap();
    let at = frame.to_lat_lon(end.belief.estimate);
    let point = &geometry("estimate");
    assert_eq!(point["type"], "Point");
    assert_eq!(point["coordinates"], serde_json::json!([at.lon_deg, at.lat_deg]));
    let track = geometry("track");
    assert_eq!(track["type"], "LineString");
    let positions = track["coordinates"].as_array().unwrap();
    assert_eq!(positions.len() as u64, TICKS);
    for p in positions {
        let (lon, lat) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
        assert!((lon + 122.17).abs() < 0.01 && (lat - 37.43).abs() < 0.01, "{p}");
    }
    for kind in ["credible95", "area"] {
        let polygon = geometry(kind);
        assert_eq!(polygon["type"], "Polygon");
        let ring = polygon["coordinates"][0].as_array().unwrap();
        assert!(ring.len() >= 5 && ring.first() == ring.last(), "{kind}: a closed ring");
    }
    // The circle's radius: its points are radius95_m from the estimate.
    let ring = geometry("credible95")["coordinates"][0].as_array().unwrap();
    let p = LatLon::new("t", ring[5][1].as_f64().unwrap(), ring[5][0].as_f64().unwrap()).unwrap();
    let distance_m = frame.to_ne(p).distance_m(end.belief.estimate);
    assert!((distance_m - end.belief.radius95_m).abs() < 0.01, "{distance_m} vs {}", end.belief.radius95_m);
}

/// The distance from `at` of a ring's `k`th point, `[lon, lat]`.
fn ring_distance_m(frame: &LocalFrame, ring: &[Value], k: usize, at: Ne) -> f64 {
    let p = LatLon::new("t", ring[k][1].as_f64().unwrap(), ring[k][0].as_f64().unwrap()).unwrap();
    frame.to_ne(p).distance_m(at)
}

#[test]
fn a_claimed_square_is_drawn_with_the_95_circle_about_its_own_centre() {
    let Some(python) = support::python() else { return };
    let dir = tempfile::tempdir().unwrap();
    // A square 2.3 m north and 1.7 m west of the most probable cell's centre.
    let offset = Ne::new(2.3, -1.7);
    let square = |b: &foxhunt_core::Belief| {
        let centre = b.grid().centre(b.argmax()) + offset;
        Some(Square { centre, side_m: b.grid().cell_m(), mass: 0.42 })
    };
    let mut journal = write_hunt_claiming(dir.path(), TICKS, Some(ORIGIN), square);
    let end = journal.end().unwrap().clone();
    let claim = end.claim.unwrap();
    let final_belief = journal.snapshots().last().unwrap();
    let final_belief =
        foxhunt_core::Belief::from_weights(final_belief.grid.clone(), final_belief.masses()).unwrap();
    let about_square_m = final_belief.radius_containing_m(claim.centre, 0.95);
    assert!(
        (about_square_m - end.belief.radius95_m).abs() > 0.1,
        "the test needs the two radii to differ: {about_square_m} vs {}",
        end.belief.radius95_m
    );
    let frame = LocalFrame::new(LatLon::new("t", ORIGIN.lat_deg, ORIGIN.lon_deg).unwrap(), ORIGIN.centre_ne);
    // GeoJSON: the estimate at the square's centre, the circle about it with the radius about it, the
    // square itself.
    let path = dir.path().join("hunt.geojson");
    export_one(&journal, Format::GeoJson, &path);
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let features = doc["features"].as_array().unwrap();
    let kinds: Vec<&str> = features.iter().map(|f| f["properties"]["kind"].as_str().unwrap()).collect();
    let feature = |kind: &str| &features[kinds.iter().position(|&k| k == kind).unwrap()];
    let circle = feature("credible95");
    assert_eq!(circle["properties"]["radius_m"].as_f64().unwrap(), about_square_m);
    let ring = circle["geometry"]["coordinates"][0].as_array().unwrap();
    assert!((ring_distance_m(&frame, ring, 5, claim.centre) - about_square_m).abs() < 0.01);
    let square_ring = feature("claim")["geometry"]["coordinates"][0].as_array().unwrap();
    assert_eq!(square_ring.len(), 5);
    let half_diagonal_m = claim.side_m / std::f64::consts::SQRT_2;
    assert!((ring_distance_m(&frame, square_ring, 0, claim.centre) - half_diagonal_m).abs() < 0.01);
    // KML: the same circle and the square, read back by an independent parser.
    let path = dir.path().join("hunt.kml");
    export_one(&journal, Format::Kml, &path);
    let kml = run_python(&python, "read_kml.py", &path);
    assert_eq!(placemark(&kml, "transmitter estimate")["geometry"], "Point");
    let square = placemark(&kml, "claimed square");
    assert_eq!(square["geometry"], "Polygon");
    assert_eq!(square["description"], "5.0 m on a side, holding 0.42 of the belief");
    let tuples = |p: &Value| -> Vec<Value> {
        p["tuples"][0].as_array().unwrap().iter().map(|t| serde_json::json!([t[0], t[1]])).collect()
    };
    let square_ring = tuples(square);
    assert_eq!(square_ring.len(), 5);
    assert!((ring_distance_m(&frame, &square_ring, 2, claim.centre) - half_diagonal_m).abs() < 0.01);
    let circle = tuples(placemark(&kml, "95% credible circle"));
    assert!((ring_distance_m(&frame, &circle, 9, claim.centre) - about_square_m).abs() < 0.01);
    // Without the final snapshot, the cell's radius widened by the centres' distance: a circle that
    // holds at least as much.
    journal.records.retain(|r| !matches!(r, Record::Snapshot(s) if s.t_s == end.t_s));
    let doc = foxhunt_journal::export::render(&journal, Format::GeoJson).unwrap();
    let doc: Value = serde_json::from_slice(&doc).unwrap();
    let radius_m =
        doc["features"].as_array().unwrap().iter().find(|f| f["properties"]["kind"] == "credible95").unwrap()
            ["properties"]["radius_m"]
            .as_f64()
            .unwrap();
    let widened_m = end.belief.radius95_m + offset.norm_m();
    assert!((radius_m - widened_m).abs() < 1e-9, "{radius_m} vs {widened_m}");
    assert!(radius_m >= about_square_m);
}

#[test]
fn csv_has_its_header_and_a_row_per_tick() {
    let (dir, journal) = placed();
    let path = dir.path().join("hunt.csv");
    export_one(&journal, Format::Csv, &path);
    let mut reader = csv::Reader::from_path(&path).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(str::to_string).collect();
    assert_eq!(header, table::COLUMNS);
    let column = |name: &str| header.iter().position(|h| h == name).unwrap();
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(rows.len() as u64, TICKS);
    for (row, tick) in rows.iter().zip(journal.ticks()) {
        assert_eq!(row[column("tick")].parse::<u64>().unwrap(), tick.tick);
        assert_eq!(row[column("t_s")].parse::<f64>().unwrap(), tick.t_s);
        assert_eq!(row[column("max_norm")].parse::<f64>().unwrap(), tick.belief.max_norm, "exact");
        assert_eq!(row[column("mode")], *"GUIDED");
        assert!(row[column("lat_deg")].parse::<f64>().is_ok_and(|lat| (lat - 37.43).abs() < 0.01));
    }
    // Tick 3 had no observation: its reason, and empty observation cells.
    assert_eq!(&rows[3][column("reason")], "below the noise floor");
    assert_eq!(&rows[3][column("observation")], "");
    assert_eq!(&rows[0][column("observation")], "soft");
}

#[test]
fn a_journal_without_an_origin_has_csv_and_mcap_but_no_map() {
    let dir = tempfile::tempdir().unwrap();
    let journal = write_hunt(dir.path(), 4, None);
    let csv_path = dir.path().join("hunt.csv");
    for format in [Format::GeoJson, Format::Kml] {
        let e = export::export(&journal, &[(Format::Csv, &csv_path), (format, &dir.path().join("map"))])
            .unwrap_err();
        assert!(matches!(e, ExportError::NoOrigin { format: f } if f == format), "{e}");
        assert!(e.to_string().contains("no geodetic origin"), "{e}");
        assert!(!csv_path.exists(), "a refused export writes nothing");
    }
    let rows = export::render(&journal, Format::Csv).unwrap();
    let text = String::from_utf8(rows).unwrap();
    assert_eq!(text.lines().count(), 1 + journal.ticks().count());
    assert!(text.lines().nth(1).unwrap().contains(",,"), "lat/lon left empty: {text}");
    assert!(!export::render(&journal, Format::Mcap).unwrap().is_empty());
}

#[test]
fn an_unwritable_output_or_the_journal_itself_is_refused_by_name() {
    let (dir, journal) = placed();
    let missing = dir.path().join("no such folder").join("hunt.kml");
    let e = export::export(&journal, &[(Format::Kml, &missing)]).unwrap_err();
    assert!(matches!(e, ExportError::Output { .. }), "{e}");
    assert!(e.to_string().contains(&missing.display().to_string()), "{e}");
    let before = std::fs::read(&journal.path).unwrap();
    let e = export::export(&journal, &[(Format::Csv, &journal.path)]).unwrap_err();
    assert!(matches!(e, ExportError::OverwritesJournal { .. }), "{e}");
    assert_eq!(std::fs::read(&journal.path).unwrap(), before);
}

#[test]
fn an_unreadable_creation_time_starts_mcap_times_from_zero() {
    let (_dir, mut journal) = placed();
    assert_eq!(foxglove::time_base_ns(&journal), Some(CREATED_NS));
    journal.header.created_utc = "yesterday".into();
    assert_eq!(foxglove::time_base_ns(&journal), None);
}

/// XML 1.0's `Char` production: what a document may hold at all, escaped or not.
fn xml_char(c: char) -> bool {
    matches!(c as u32, 0x9 | 0xA | 0xD | 0x20..=0xD7FF | 0xE000..=0xFFFD | 0x10000..=0x10FFFF)
}

/// The text of each `<description>`, unescaped by hand (the five predefined entities, which is all
/// the writer may use).
fn descriptions(kml: &str) -> Vec<String> {
    kml.split("<description>")
        .skip(1)
        .map(|rest| {
            let raw = &rest[..rest.find("</description>").unwrap()];
            raw.replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&quot;", "\"")
                .replace("&apos;", "'")
                .replace("&amp;", "&")
        })
        .collect()
}

proptest::proptest! {
    /// Whatever an event says, the KML holds only characters XML allows, and says it back.
    #[test]
    fn any_event_text_gives_valid_kml_that_says_it(kind in ".{0,20}", text in proptest::prelude::any::<String>()) {
        let frame = LocalFrame::new(LatLon::new("t", ORIGIN.lat_deg, ORIGIN.lon_deg).unwrap(), ORIGIN.centre_ne);
        let map = export::HuntMap {
            name: kind.clone(),
            description: String::new(),
            frame,
            area: (Ne::default(), Ne::new(200.0, 200.0)),
            sensor: "soft".into(),
            track_ne: vec![Ne::default(), Ne::new(10.0, 10.0)],
            estimate: None,
            second: None,
            events: vec![export::MapEvent { ne: Ne::new(5.0, 5.0), t_s: 1.0, kind, text: text.clone() }],
        };
        let kml = String::from_utf8(export::kml::render(&map).unwrap()).unwrap();
        proptest::prop_assert!(kml.chars().all(xml_char), "{kml:?}");
        let said = descriptions(&kml);
        let expected: String = text.chars().map(|c| if xml_char(c) { c } else { '\u{fffd}' }).collect();
        proptest::prop_assert!(text.is_empty() || said.contains(&expected), "{said:?} vs {expected:?}");
    }
}
