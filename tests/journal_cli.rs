//! The flight journal through the built binary: the demo writes one, `replay` reproduces it exactly,
//! a journal cut mid-line (or left by `kill -9`) still reads and replays, and another sensor replays
//! on the same flight.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

use foxhunt_journal::{Journal, Source};

fn foxhunt() -> Command {
    Command::new(env!("CARGO_BIN_EXE_foxhunt"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn demo(seed: u64, dir: &Path, extra: &[&str]) -> String {
    let out = foxhunt()
        .args(["demo", "--dash", "off", "--seed", &seed.to_string(), "--out"])
        .arg(dir.join("demo.png"))
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.code().is_some_and(|c| c == 0 || c == 3),
        "{}\n{}",
        text(&out.stdout),
        text(&out.stderr)
    );
    text(&out.stdout)
}

fn replay(args: &[&str]) -> (Option<i32>, String) {
    let out = foxhunt().arg("replay").args(args).output().unwrap();
    (out.status.code(), text(&out.stdout) + &text(&out.stderr))
}

fn replays_exactly(seed: u64, extra: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let stdout = demo(seed, dir.path(), extra);
    let journal = Journal::read(dir.path()).unwrap();
    assert_eq!(journal.header.source, Source::Demo);
    assert!(journal.header.truth.is_some() && journal.header.origin.is_some());
    let ticks = journal.ticks().count();
    let printed = stdout.lines().filter(|l| l.contains(" d=")).count();
    assert_eq!(ticks, printed, "one journalled tick per printed one");
    assert!(journal.end().is_some() && journal.snapshots().count() >= ticks / 5);
    let (code, out) = replay(&[dir.path().to_str().unwrap()]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains(&format!("replayed {ticks} ticks")) && out.contains("exactly"), "{out}");
}

#[test]
fn replay_reproduces_the_demo_exactly_seed_1() {
    replays_exactly(1, &[]);
}

#[test]
fn replay_reproduces_the_demo_exactly_seed_4_with_a_moving_transmitter_filter() {
    // The prediction step depends on the time between ticks, which the journal keeps.
    replays_exactly(4, &["--motion-sd-mps", "1.5", "--claim-radius-m", "10", "--threshold", "0.9"]);
}

#[test]
fn demo_journal_goes_where_asked_and_is_never_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let runs = dir.path().join("runs/one");
    std::fs::create_dir_all(&runs).unwrap();
    std::fs::write(runs.join("journal.jsonl"), "precious\n").unwrap();
    let out = foxhunt()
        .args(["demo", "--dash", "off", "--journal"])
        .arg(&runs)
        .arg("--out")
        .arg(dir.path().join("demo.png"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("journal.jsonl"), "{}", text(&out.stderr));
    assert_eq!(std::fs::read_to_string(runs.join("journal.jsonl")).unwrap(), "precious\n");
}

#[test]
fn a_hand_cut_journal_and_another_sensor_replay_too() {
    let dir = tempfile::tempdir().unwrap();
    demo(2, dir.path(), &[]);
    let path = dir.path().join("journal.jsonl");
    let full = std::fs::read_to_string(&path).unwrap();
    // Cut in the middle of a tick record about halfway through.
    let lines: Vec<&str> = full.lines().collect();
    let keep = lines.len() / 2;
    let cut_at = lines[..keep].iter().map(|l| l.len() + 1).sum::<usize>() + lines[keep].len() / 2;
    let cut = dir.path().join("cut.jsonl");
    std::fs::write(&cut, &full[..cut_at]).unwrap();
    let (code, out) = replay(&[cut.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains(&format!("cut.jsonl:{}: cut short", keep + 1)), "{out}");
    assert!(out.contains("reproduced exactly"), "{out}");
    // The bit on the same flight: a different hunt, said so.
    let (code, out) = replay(
        &[path.to_str().unwrap(), "--sensor", "fov", "--plot"]
            .into_iter()
            .chain([dir.path().join("replay.png").to_str().unwrap()])
            .collect::<Vec<_>>(),
    );
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("poses stay as recorded") && out.contains("from the transmitter"), "{out}");
    let png = std::fs::read(dir.path().join("replay.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG") && png.len() > 20_000);
    // Bad journals name the file and line.
    std::fs::write(&cut, format!("{}\n{{garbage\n{}\n", lines[0], lines[1])).unwrap();
    let (code, out) = replay(&[cut.to_str().unwrap()]);
    assert_eq!(code, Some(1));
    assert!(out.contains("cut.jsonl:2:") && !out.contains("panicked"), "{out}");
}

#[test]
fn kill_9_mid_hunt_loses_at_most_the_record_being_written() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = foxhunt()
        .args(["demo", "--dash", "off", "--seed", "5", "--out"])
        .arg(dir.path().join("demo.png"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let mut printed = 0;
    for line in stdout.lines().map_while(Result::ok) {
        if line.contains(" d=") {
            printed += 1;
            if printed == 8 {
                break;
            }
        }
    }
    child.kill().unwrap(); // SIGKILL: no handler runs
    child.wait().unwrap();
    let journal = Journal::read(dir.path()).unwrap();
    assert!(journal.warnings.len() <= 1, "{:?}", journal.warnings);
    let ticks = journal.ticks().count();
    // Every tick printed was journalled first; the one being written may be lost.
    assert!(ticks >= printed - 1, "{ticks} ticks journalled, {printed} printed");
    assert!(journal.end().is_none());
    let (code, out) = replay(&[dir.path().to_str().unwrap()]);
    assert_eq!(code, Some(0), "{out}");
}
