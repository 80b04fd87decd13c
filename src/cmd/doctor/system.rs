//! The checks of this computer and its files: the antenna model, the journal's folder, the clock and
//! the tick budget.

use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use foxhunt_core::HuntConfig;
use foxhunt_core::antenna::AntennaModel;
use time::OffsetDateTime;
use time::format_description::well_known::Rfc3339;

use super::{Check, bytes};
use crate::cmd::bench::{self, Headroom, MIN_TICKS, Radio, RadioSettings, TARGET_LOAD, seconds};
use crate::cmd::fly::config::FlyConfig;
use crate::cmd::settings::read_antenna_model;

/// What `foxhunt calibrate` is, for the fixes.
const CALIBRATE: &str =
    "fly a rotation (foxhunt rotate) or record one, then foxhunt calibrate ROTATION.csv --out";

/// The antenna model in force: a file (`--antenna-model`, `antenna_model_file`), the `[hunt]` table's
/// own, or the shipped default; valid, and calibrated within `max_age_days` of `now`.
pub fn model(
    file: anyhow::Result<Option<PathBuf>>,
    hunt: Option<&HuntConfig>,
    max_age_days: f64,
    now: OffsetDateTime,
) -> Check {
    let file = match file {
        Ok(file) => file,
        Err(_) => return Check::skip("model", "the settings do not read (above)", "fix the settings first"),
    };
    let (model, from) = match (&file, hunt) {
        (Some(path), _) => match read_antenna_model(path) {
            Ok(model) => (model, path.display().to_string()),
            Err(e) => return unreadable_model(path, &e),
        },
        (None, Some(HuntConfig { antenna_model: Some(model), .. })) => {
            (model.clone(), "the [hunt] antenna_model table".to_string())
        }
        (None, Some(_)) => {
            return Check::warn(
                "model",
                "the shipped default model (the paper's UV-5R pair at 432.7 MHz), not your antennas' calibration",
                format!(
                    "{CALIBRATE} antenna.toml, then --antenna-model antenna.toml (or antenna_model_file = \
                     \"antenna.toml\" in foxhunt.toml)"
                ),
            );
        }
        (None, None) => {
            return Check::skip("model", "the settings do not read (above)", "fix the settings first");
        }
    };
    dated(&model, &from, file.as_deref(), max_age_days, now)
}

/// A model file that is missing or does not read: what is wrong and how to get a good one.
fn unreadable_model(path: &Path, error: &anyhow::Error) -> Check {
    let missing = error.chain().any(|e| {
        e.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::NotFound)
    });
    let fix = if missing {
        format!(
            "{CALIBRATE} {} (or point --antenna-model / antenna_model_file at the model you have)",
            path.display()
        )
    } else {
        format!(
            "re-fit it: {CALIBRATE} {} (a hand edit must keep calibrate's fields and ranges)",
            path.display()
        )
    };
    Check::fail("model", format!("{error:#}"), fix)
        .with(serde_json::json!({ "path": path, "missing": missing }))
}

/// A model that reads: its figures, and whether it is recent enough.
fn dated(
    model: &AntennaModel,
    from: &str,
    path: Option<&Path>,
    max_age_days: f64,
    now: OffsetDateTime,
) -> Check {
    let what = format!(
        "{from}: {} harmonics, σ {:.2} dB, channel offset {:+.2} dB",
        model.cos_db.len() - 1,
        model.sigma_db,
        model.offset_db
    );
    let target = path.map_or_else(|| "antenna.toml".to_string(), |p| p.display().to_string());
    let age_days = model.calibrated_at().map(|at| (now - at).as_seconds_f64() / 86_400.0);
    let figures = serde_json::json!({
        "source": from,
        "sigma_db": model.sigma_db,
        "offset_db": model.offset_db,
        "calibrated_utc": model.calibrated_utc,
        "age_days": age_days,
        "max_age_days": max_age_days,
    });
    let at = model.calibrated_utc.as_deref().unwrap_or_default();
    let check = match age_days {
        None => Check::warn(
            "model",
            format!("{what}; no calibration date (calibrated_utc), so its age is unknown"),
            format!(
                "re-fit it, which records the date: {CALIBRATE} {target} (--calibrated-utc gives the rotation's own \
                 date); or add calibrated_utc = \"YYYY-MM-DDTHH:MM:SSZ\" to it if you know when"
            ),
        ),
        Some(days) if days > max_age_days => Check::fail(
            "model",
            format!(
                "{what}; calibrated {at}, {days:.0} days ago, more than --max-model-age-days {max_age_days}"
            ),
            format!(
                "re-calibrate: {CALIBRATE} {target} (and after any change of dongle, cable, gain or antenna)"
            ),
        ),
        // A day's grace: a clock a little off must not call a fresh model one from the future.
        Some(days) if days < -1.0 => Check::warn(
            "model",
            format!("{what}; calibrated {at}, {:.0} days in the future", -days),
            "the clock or the calibration date is wrong: see the clock line; then correct calibrated_utc",
        ),
        Some(days) => Check::ok("model", format!("{what}; calibrated {at} ({days:.0} days ago)")),
    };
    check.with(figures)
}

/// Bytes a tick's record takes in the journal, at most: demo journals average 730.
const TICK_BYTES: f64 = 1_000.0;
/// Bytes a cell takes in a belief snapshot when it holds mass (`[index,mass],`): a spread belief, early
/// in a hunt, holds mass everywhere, so this times every cell is a snapshot's worst case.
const SNAPSHOT_CELL_BYTES: f64 = 24.0;
/// A field day: this many flights' worth of room, or a warning.
const FLIGHTS_A_DAY: f64 = 10.0;

/// The most a flight of `hunt` writes to its journal: every tick of the longest flight (`max_time_s`)
/// and a worst-case snapshot every `snapshot_every` ticks.
pub fn journal_bytes(hunt: &HuntConfig, snapshot_every: u32) -> f64 {
    let side_cells = ((hunt.area_m + 2.0 * hunt.outside_margin_m) / hunt.cell_m).ceil();
    let ticks = (hunt.rate_hz * hunt.max_time_s).ceil();
    ticks * (TICK_BYTES + side_cells * side_cells * SNAPSHOT_CELL_BYTES / f64::from(snapshot_every.max(1)))
}

/// The journal's folder (`[fly] journal`, else `runs/` where fly makes one folder per flight): it can
/// be made and written, and its filesystem has room for the flights.
pub fn journal(fly: &FlyConfig, hunt: Option<&HuntConfig>) -> Check {
    let (dir, what) = match &fly.journal {
        Some(dir) => (dir.clone(), dir.display().to_string()),
        None => (PathBuf::from("runs"), "runs/ (fly makes a folder per flight there)".to_string()),
    };
    let fix_place = format!(
        "choose a writable folder on a disk with room: --journal DIR or [fly] journal = \"DIR\" (fly creates it); \
         or make {} writable by this user",
        dir.display()
    );
    if let Err(e) = probe_write(&dir) {
        return Check::fail("journal", format!("{what}: cannot write there: {e}"), fix_place)
            .with(serde_json::json!({ "path": dir, "writable": false }));
    }
    let free = match free_space(&dir) {
        Ok(free) => free,
        Err(e) => {
            return Check::warn(
                "journal",
                format!("{what}: writable; free space not measured: {e}"),
                "check the free space by hand: df -h",
            );
        }
    };
    if free.read_only {
        return Check::fail("journal", format!("{what}: a read-only filesystem"), fix_place);
    }
    let Some(hunt) = hunt else {
        return Check::ok("journal", format!("{what}: writable, {} free", bytes(free.bytes as f64)));
    };
    let flight = journal_bytes(hunt, fly.snapshot_every);
    let flights = free.bytes as f64 / flight;
    let message = format!(
        "{what}: writable, {} free; a {} s flight writes at most {} (room for {:.0})",
        bytes(free.bytes as f64),
        hunt.max_time_s,
        bytes(flight),
        flights.floor()
    );
    let figures = serde_json::json!({
        "path": dir,
        "writable": true,
        "free_bytes": free.bytes,
        "flight_bytes": flight,
        "flights": flights.floor(),
    });
    let make_room = format!(
        "make room on that filesystem (old flights: foxhunt export them, then delete), or {}",
        fix_place.trim_start_matches("choose ")
    );
    let check = if flights < 1.0 {
        Check::fail("journal", message, make_room)
    } else if flights < FLIGHTS_A_DAY {
        Check::warn("journal", format!("{message}: fewer than a field day's {FLIGHTS_A_DAY}"), make_room)
    } else {
        Check::ok("journal", message)
    };
    check.with(figures)
}

/// Makes `dir` as fly would (`create_dir_all`), writes, syncs and removes a file in it, then removes
/// the folders it made: the check leaves nothing behind.
fn probe_write(dir: &Path) -> std::io::Result<()> {
    let made: Vec<&Path> = dir.ancestors().filter(|d| !d.as_os_str().is_empty() && !d.exists()).collect();
    std::fs::create_dir_all(dir)?;
    let probe = dir.join(format!(".foxhunt-doctor-{}", std::process::id()));
    let written = (|| {
        use std::io::Write as _;
        let mut file = std::fs::File::create(&probe)?;
        // One record's worth, synced as the journal syncs each record.
        file.write_all(&[b'\n'; 4096])?;
        file.sync_all()
    })();
    let removed = std::fs::remove_file(&probe);
    for made in made {
        let _ = std::fs::remove_dir(made);
    }
    written.and(removed)
}

struct FreeSpace {
    /// Available to this (unprivileged) user.
    bytes: u64,
    read_only: bool,
}

/// The filesystem holding `dir` (or, before fly makes it, its nearest existing parent).
#[cfg(unix)]
fn free_space(dir: &Path) -> std::io::Result<FreeSpace> {
    let existing =
        dir.ancestors().find(|d| d.exists() && !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let stat = rustix::fs::statvfs(existing)?;
    Ok(FreeSpace {
        bytes: stat.f_bavail.saturating_mul(stat.f_frsize),
        read_only: stat.f_flag.contains(rustix::fs::StatVfsMountFlags::RDONLY),
    })
}

#[cfg(not(unix))]
fn free_space(_dir: &Path) -> std::io::Result<FreeSpace> {
    Err(std::io::Error::other("not measured on this operating system"))
}

/// What the autopilot's clock (SYSTEM_TIME) said.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AutopilotTime {
    /// No `--mavlink`, or no vehicle.
    NoLink,
    /// The vehicle was found but sent no SYSTEM_TIME.
    NotHeard,
    /// It did, with 0: it has no UTC yet (no GPS time).
    NoUtc,
    /// This computer's clock minus the autopilot's, s.
    Offset { system_minus_autopilot_s: f64 },
}

/// Beyond this the two clocks disagree: the journal's times and its RFC 3339 `created_utc` are this
/// computer's, and a flight is matched to the autopilot's own log by them.
const CLOCK_TOLERANCE_S: f64 = 2.0;

/// When this binary was built (or installed): its file's modification time. A clock earlier than that
/// is certainly wrong (a board without a real-time clock that booted without network time).
pub fn built_at() -> Option<SystemTime> {
    std::env::current_exe().and_then(std::fs::metadata).and_then(|m| m.modified()).ok()
}

fn rfc3339(t: SystemTime) -> String {
    OffsetDateTime::from(t)
        .replace_nanosecond(0)
        .ok()
        .and_then(|t| t.format(&Rfc3339).ok())
        .unwrap_or_default()
}

/// This computer's clock: after the binary's build, and within [`CLOCK_TOLERANCE_S`] of the
/// autopilot's GPS time when the autopilot tells it.
pub fn clock(now: SystemTime, built: Option<SystemTime>, autopilot: AutopilotTime) -> Check {
    let set_it = "set it: sudo timedatectl set-ntp true (with a network), or sudo date -u -s 'YYYY-MM-DD HH:MM:SS' \
                  from a GPS or phone";
    // The build time is rounded to whole seconds by some filesystems and copies.
    if let Some(built) = built
        && now + Duration::from_secs(60) < built
    {
        return Check::fail(
            "clock",
            format!("the clock says {}, before this foxhunt was built ({})", rfc3339(now), rfc3339(built)),
            set_it,
        );
    }
    let compared = match autopilot {
        AutopilotTime::NoLink => "not compared with the autopilot (no link)".to_string(),
        AutopilotTime::NotHeard => "not compared with the autopilot (it sent no SYSTEM_TIME)".to_string(),
        AutopilotTime::NoUtc => "not compared with the autopilot (it has no GPS time yet)".to_string(),
        AutopilotTime::Offset { system_minus_autopilot_s: off } if off.abs() > CLOCK_TOLERANCE_S => {
            let (way, command) = if off > 0.0 {
                ("ahead of", format!("sudo date -s '{:.0} seconds ago'", off.abs()))
            } else {
                ("behind", format!("sudo date -s '{:.0} seconds'", off.abs()))
            };
            return Check::warn(
                "clock",
                format!(
                    "{}: {:.1} s {way} the autopilot's GPS time (journal times and created_utc come from this clock)",
                    rfc3339(now),
                    off.abs()
                ),
                format!("{command}, or keep it synced: chrony/gpsd with the GPS, or timedatectl set-ntp true"),
            )
            .with(serde_json::json!({ "system_minus_autopilot_s": off }));
        }
        AutopilotTime::Offset { system_minus_autopilot_s: off } => {
            format!("{off:+.1} s from the autopilot's GPS time")
        }
    };
    let after = built.map(|b| format!(", after this foxhunt's build ({})", rfc3339(b))).unwrap_or_default();
    let offset = match autopilot {
        AutopilotTime::Offset { system_minus_autopilot_s } => Some(system_minus_autopilot_s),
        _ => None,
    };
    Check::ok("clock", format!("{}{after}; {compared}", rfc3339(now)))
        .with(serde_json::json!({ "system_minus_autopilot_s": offset }))
}

/// `foxhunt bench`'s measurement of this board for `hunt` (its ticks, and the radio at the sources'
/// rate `sample_rate_hz`), judged at the configured rate.
pub fn tick_budget(
    hunt: &HuntConfig,
    sample_rate_hz: Option<f64>,
    band_khz: Option<f64>,
    bench_s: f64,
) -> Check {
    let settings = RadioSettings {
        // Without dongles to read it from, bench's default: the rate fly's dongles usually run at.
        sample_rate_hz: sample_rate_hz.unwrap_or(2.4e6),
        // fly's analysis: `WelchConfig::default()`.
        fft_size: foxhunt_dsp::WelchConfig::default().fft_size,
        window: "hann".into(),
        window_s: None,
        band_khz,
    };
    let measured = Radio::new(&settings, hunt)
        .and_then(|mut radio| bench::measure(hunt, &mut radio, Duration::from_secs_f64(bench_s)));
    let (ticks, rtf) = match measured {
        Ok(m) => m,
        Err(e) => {
            return Check::fail(
                "tick-budget",
                format!("not measured: {e:#}"),
                "correct the setting named (the same check as foxhunt bench)",
            );
        }
    };
    let h = Headroom::new(ticks.p99_s(), rtf.factor, hunt.rate_hz);
    let over = if h.rate_fits() {
        String::new()
    } else {
        format!(", over the {:.0}% the hunt loop may take", 100.0 * TARGET_LOAD)
    };
    let message = format!(
        "{} Hz takes {:.1}% of one core{over} (tick p99 {} over {} ticks, radio {:.1}% at {} samples/s); {}",
        hunt.rate_hz,
        100.0 * h.load_at_rate,
        seconds(ticks.p99_s()),
        ticks.sorted.len(),
        100.0 * h.radio_load,
        settings.sample_rate_hz,
        match h.max_rate_hz {
            Some(r) => format!(
                "up to {} Hz fits with {:.0}% headroom",
                suggested_rate(r),
                100.0 * (1.0 - TARGET_LOAD)
            ),
            None => "no rate fits: the radio alone is over the budget".to_string(),
        }
    );
    let figures = serde_json::json!({
        "rate_hz": hunt.rate_hz,
        "load_at_rate": h.load_at_rate,
        "tick_p99_ms": ticks.p99_s() * 1e3,
        "tick_median_ms": ticks.median_s() * 1e3,
        "ticks": ticks.sorted.len(),
        "radio_load": h.radio_load,
        "max_rate_hz": h.max_rate_hz,
        "rate_fits": h.rate_fits(),
    });
    let check = match h.max_rate_hz {
        _ if h.rate_fits() && ticks.sorted.len() < MIN_TICKS => Check::warn(
            "tick-budget",
            format!("{message}; only {} ticks measured: the p99 is about the slowest", ticks.sorted.len()),
            "a longer --bench-s gives a firmer figure",
        ),
        _ if h.rate_fits() => Check::ok("tick-budget", message),
        Some(max) => Check::fail(
            "tick-budget",
            message,
            format!(
                "--rate-hz {} or less ([hunt] rate_hz), or cheaper ticks: a smaller --area-m, a coarser \
                 --cell-m, fewer --subcells",
                suggested_rate(max)
            ),
        ),
        None => Check::fail(
            "tick-budget",
            message,
            "a lower sample rate (rate_hz= in both source addresses) or a faster board",
        ),
    };
    check.with(figures)
}

/// A rate to suggest: the highest that fits, rounded down to whole Hz (tenths below 10 Hz).
fn suggested_rate(max_hz: f64) -> String {
    if max_hz >= 10.0 {
        format!("{:.0}", max_hz.floor())
    } else {
        format!("{:.1}", (max_hz * 10.0).floor() / 10.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxhunt_core::Preset;

    fn at(text: &str) -> OffsetDateTime {
        OffsetDateTime::parse(text, &Rfc3339).unwrap()
    }

    fn model_dated(date: Option<&str>) -> AntennaModel {
        AntennaModel { calibrated_utc: date.map(str::to_string), ..foxhunt_core::antenna::default_model() }
    }

    #[test]
    fn a_model_passes_within_its_age_and_fails_beyond() {
        let now = at("2026-12-16T12:00:00Z");
        let check = |date| dated(&model_dated(date), "m.toml", None, 30.0, now);
        assert_eq!(check(Some("2026-12-01T12:00:00Z")).status, super::super::Status::Ok);
        let old = check(Some("2026-10-01T12:00:00Z"));
        assert_eq!(old.status, super::super::Status::Fail);
        assert!(old.message.contains("76 days ago") && old.fix.unwrap().contains("foxhunt calibrate"));
        let undated = check(None);
        assert_eq!(undated.status, super::super::Status::Warn);
        assert!(undated.message.contains("no calibration date"));
        assert_eq!(check(Some("2027-02-01T00:00:00Z")).status, super::super::Status::Warn);
    }

    #[test]
    fn the_suggested_rate_never_rounds_up() {
        assert_eq!(
            (suggested_rate(14.5), suggested_rate(9.87), suggested_rate(0.26)),
            ("14".into(), "9.8".into(), "0.2".into())
        );
    }

    #[test]
    fn the_journal_estimate_counts_ticks_and_worst_snapshots() {
        let product = HuntConfig::preset(Preset::Product);
        // 2000 ticks of 1 kB, plus 400 snapshots of 3600 cells at 24 B.
        let expected = 2000.0 * 1000.0 + 400.0 * 3600.0 * 24.0;
        assert!((journal_bytes(&product, 5) - expected).abs() < 1.0, "{}", journal_bytes(&product, 5));
    }

    #[test]
    fn the_clock_fails_before_the_build_and_warns_off_the_autopilot() {
        let built = SystemTime::UNIX_EPOCH + Duration::from_secs(1_797_000_000);
        let early =
            clock(SystemTime::UNIX_EPOCH + Duration::from_secs(12), Some(built), AutopilotTime::NoLink);
        assert_eq!(early.status, super::super::Status::Fail);
        assert!(early.message.contains("1970-01-01T00:00:12Z"), "{}", early.message);
        let now = built + Duration::from_secs(3600);
        let off = |s| clock(now, Some(built), AutopilotTime::Offset { system_minus_autopilot_s: s });
        assert_eq!(off(0.4).status, super::super::Status::Ok);
        let ahead = off(37.2);
        assert_eq!(ahead.status, super::super::Status::Warn);
        assert!(ahead.fix.unwrap().contains("sudo date -s '37 seconds ago'"));
        assert!(off(-5.0).fix.unwrap().contains("sudo date -s '5 seconds'"));
        assert_eq!(clock(now, Some(built), AutopilotTime::NotHeard).status, super::super::Status::Ok);
    }

    #[test]
    fn the_probe_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let deep = dir.path().join("a/b/c");
        probe_write(&deep).unwrap();
        assert!(!dir.path().join("a").exists(), "the folders it made are gone");
        probe_write(dir.path()).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        assert!(probe_write(Path::new("/proc/foxhunt-doctor/runs")).is_err());
    }
}
