//! The live map end to end in a real browser: `foxhunt demo` serves it, headless Chromium (Debian
//! `chromium`, installed by scripts/test.sh) opens it through `tests/dash_browser.py` (Playwright, in the
//! project venv), waits for the localization and reads the page's state; then `foxhunt replay --dash`
//! serves the same journal over an MBTiles basemap and the slider is moved. What the page shows must be
//! what the journal holds.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Output, Stdio};

use foxhunt_journal::Journal;
use serde_json::Value;

#[path = "../crates/vehicle/tests/support/mod.rs"]
mod support;

const CHROMIUM: &str = "/usr/bin/chromium";
const HOME: (f64, f64) = (37.4275, -122.1697);

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The venv's Python with Playwright, and Chromium. Missing: a failure under CI=true, a skip otherwise.
fn browser() -> Option<PathBuf> {
    let python = support::python()?;
    let playwright = Command::new(&python)
        .args(["-c", "import playwright.sync_api"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    let note = match (playwright, Path::new(CHROMIUM).exists()) {
        (true, true) => return Some(python),
        (false, _) => {
            format!("Playwright is not installed in {} (scripts/test.sh installs it)", python.display())
        }
        (_, false) => format!("{CHROMIUM} not found (apt-get install chromium; scripts/test.sh does)"),
    };
    assert!(std::env::var("CI").as_deref() != Ok("true"), "{note}");
    eprintln!("skipping: {note}");
    None
}

/// A running foxhunt that serves the live map; its stdout is read up to the map's address.
struct Serving {
    child: Child,
    stdout: BufReader<ChildStdout>,
    url: String,
    lines: Vec<String>,
}

impl Serving {
    fn start(args: &[&str]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_foxhunt"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("runs foxhunt");
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut lines = Vec::new();
        let url = loop {
            let line = read_line(&mut stdout).expect("foxhunt printed the live map's address");
            lines.push(line.clone());
            if let Some(url) = line.strip_prefix("live map: ") {
                break url.trim().to_string();
            }
        };
        Self { child, stdout, url, lines }
    }

    /// Reads stdout until a line containing `what`.
    fn wait_for_line(&mut self, what: &str) -> String {
        loop {
            let line = read_line(&mut self.stdout)
                .unwrap_or_else(|| panic!("no line with {what:?}: {:?}", self.lines));
            self.lines.push(line.clone());
            if line.contains(what) {
                return line;
            }
        }
    }

    /// Ctrl-C, as the operator ends the serving; the exit code.
    fn interrupt(mut self) -> Option<i32> {
        let pid = self.child.id().to_string();
        assert!(Command::new("kill").args(["-INT", &pid]).status().unwrap().success());
        self.child.wait().unwrap().code()
    }
}

fn read_line(r: &mut impl BufRead) -> Option<String> {
    let mut line = String::new();
    (r.read_line(&mut line).ok()? > 0).then_some(line)
}

/// The driver's report of the page.
fn drive(python: &Path, url: &str, screenshot: &Path, extra: &[&str]) -> Value {
    let out: Output = Command::new(python)
        .arg(root().join("tests/dash_browser.py"))
        .arg(url)
        .arg("--screenshot")
        .arg(screenshot)
        .args(extra)
        .output()
        .expect("runs the browser driver");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the browser driver failed: {stderr}");
    let report: Value = serde_json::from_slice(&out.stdout).expect("the driver prints one JSON object");
    assert_eq!(report["console_errors"], serde_json::json!([]), "the page logged errors: {stderr}");
    let png = std::fs::read(screenshot).expect("a screenshot");
    assert!(png.starts_with(b"\x89PNG") && png.len() > 20_000, "a real screenshot: {} bytes", png.len());
    report
}

/// An MBTiles file of 256 px tiles over the demo's area at zooms 16 to 18, each a flat colour.
fn basemap(path: &Path, scratch: &Path) -> usize {
    use plotters::prelude::*;
    let tile_png = scratch.join("tile.png");
    {
        let area = BitMapBackend::new(&tile_png, (256, 256)).into_drawing_area();
        area.fill(&RGBColor(120, 170, 120)).unwrap();
        area.present().unwrap();
    }
    let png = std::fs::read(&tile_png).unwrap();
    let db = rusqlite::Connection::open(path).unwrap();
    db.execute_batch(
        "CREATE TABLE metadata (name TEXT, value TEXT);
         CREATE TABLE tiles (zoom_level INTEGER, tile_column INTEGER, tile_row INTEGER, tile_data BLOB);
         INSERT INTO metadata VALUES ('format', 'png'), ('name', 'test field');",
    )
    .unwrap();
    let mut count = 0;
    for z in 16..=18u32 {
        let n = f64::from(1u32 << z);
        let x_of = |lon: f64| ((lon + 180.0) / 360.0 * n).floor() as i64;
        let y_of = |lat: f64| {
            let r = lat.to_radians();
            ((1.0 - (r.tan() + 1.0 / r.cos()).ln() / std::f64::consts::PI) / 2.0 * n).floor() as i64
        };
        // 0.005 degrees either way covers the 300 m grid with room.
        let (x0, x1) = (x_of(HOME.1 - 0.005), x_of(HOME.1 + 0.005));
        let (y0, y1) = (y_of(HOME.0 + 0.005), y_of(HOME.0 - 0.005));
        for x in x0..=x1 {
            for y in y0..=y1 {
                let tms = (1i64 << z) - 1 - y;
                db.execute("INSERT INTO tiles VALUES (?1, ?2, ?3, ?4)", rusqlite::params![z, x, tms, png])
                    .unwrap();
                count += 1;
            }
        }
    }
    count
}

#[test]
fn the_live_map_shows_the_journals_estimate_live_and_in_replay() {
    let Some(python) = browser() else { return };
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let picture = run.join("demo.png");
    // The product claims a square (`claim_squares`), which the page shows as the estimate once it ends.
    let demo = ["demo", "--seed", "3", "--dash", "127.0.0.1:0", "--out", picture.to_str().unwrap()];
    let mut serving = Serving::start(&demo);
    let shot = dir.path().join("live.png");
    let live = drive(&python, &serving.url, &shot, &["--wait", "located", "--timeout-s", "180"]);
    serving.wait_for_line("the live map goes on showing the final state");
    // Opened late, the page still has the final state.
    let late = drive(&python, &serving.url, &dir.path().join("late.png"), &["--wait", "located"]);
    assert_eq!(serving.interrupt(), Some(0), "located, then Ctrl-C ends the serving with the verdict's code");

    let journal = Journal::read(&run).unwrap();
    let end = journal.end().expect("an end record");
    assert_eq!(end.end, "located");
    let (lat, lon) = (end.lat_deg.unwrap(), end.lon_deg.unwrap());
    for report in [&live, &late] {
        let state = &report["state"];
        assert_eq!(
            report["estimate_text"],
            format!("{lat:.7}, {lon:.7}"),
            "the estimate shown is the journal's"
        );
        assert_eq!(state["end"]["end"], "located");
        assert_eq!(state["tick"]["verdict"], "located");
        // The heat map's peak is at the estimate: its cell is drawn at the top level. A claimed
        // square astride two cells ends the hunt with both near-equal, so they may tie at the top
        // level and the page's first peak be the neighbour (CI's run: 167.5 m E against 172.5).
        let estimate = end.belief.estimate;
        assert_eq!(state["estimate_cell_level"], 63, "{state}");
        let off_m = |key: &str, at: f64| (state["peak"][key].as_f64().unwrap() - at).abs();
        let cell_m = journal.header.hunt.cell_m;
        assert!(
            off_m("north_m", estimate.north_m) <= cell_m && off_m("east_m", estimate.east_m) <= cell_m,
            "the peak is the estimate's cell or a neighbour: {state}"
        );
        let last = journal.ticks().last().unwrap();
        assert_eq!(state["tick"]["tick"].as_u64(), Some(last.tick), "the last tick is on the screen");
        assert_eq!(state["tick"]["pose"]["north_m"].as_f64(), Some(last.pose.pos.north_m));
    }
    let radius = format!("{:.1}", end.belief.radius95_m);
    assert!(live["radius_text"].as_str().unwrap().contains(&radius), "{} vs {radius}", live["radius_text"]);
    // The claimed square sits at a sub-cell offset: its centre is the estimate shown above (the
    // end's lat/lon), and the card says how much of the belief it holds.
    let claim = end.claim.expect("the product claims a square");
    let says = format!("{:.2} in the {} m square about it", claim.mass, claim.side_m);
    assert!(live["radius_text"].as_str().unwrap().contains(&says), "{} vs {says}", live["radius_text"]);

    // The same journal in replay, over a basemap, the slider moved to tick 5.
    let tiles = dir.path().join("field.mbtiles");
    assert!(basemap(&tiles, dir.path()) > 4);
    let replay =
        ["replay", run.to_str().unwrap(), "--dash", "127.0.0.1:0", "--basemap", tiles.to_str().unwrap()];
    let serving = Serving::start(&replay);
    assert!(serving.lines.iter().any(|l| l.contains("reproduced exactly")), "{:?}", serving.lines);
    let report =
        drive(&python, &serving.url, &dir.path().join("replay.png"), &["--wait", "replay", "--seek", "5"]);
    assert_eq!(serving.interrupt(), Some(0));
    let state = &report["state"];
    assert_eq!(state["mode"], "replay");
    let tick5 = journal.ticks().nth(5).unwrap();
    assert_eq!(state["tick"]["tick"], 5);
    assert_eq!(state["tick"]["pose"]["east_m"].as_f64(), Some(tick5.pose.pos.east_m));
    assert_eq!(
        state["tick"]["max_norm"].as_f64(),
        Some(tick5.belief.max_norm),
        "the replayed belief is the recorded one"
    );
    assert_eq!(report["missing_tiles"], 0, "every tile the page asked for was in the basemap");

    // Keep the screenshot for the docs when asked (FOXHUNT_SCREENSHOT=docs/dashboard.png).
    if let Ok(keep) = std::env::var("FOXHUNT_SCREENSHOT") {
        std::fs::copy(&shot, root().join(keep)).unwrap();
    }
}
