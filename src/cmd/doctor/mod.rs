//! `foxhunt doctor`: before a field day, everything `fly` depends on, checked with the settings it will
//! fly with (`--config`'s `[hunt]` and `[fly]` tables and the same flags, merged as `fly` merges them).
//! One line per check: OK, WARN, FAIL or SKIP (no input to check it with), the figure measured and, for
//! WARN and FAIL, the fix. Exit code 1 on any FAIL.
//!
//! The checks, each a function of its own: the settings (`fly` would accept them), the antenna model
//! (present, valid, recently calibrated), the journal's folder (writable, room for the flights), the
//! dongles (found, told apart, the same fixed gain, each sustaining its sample rate), the autopilot
//! link (heartbeat, mode, position stream, GPS fix), the clock, and the tick budget at the configured
//! rate (`foxhunt bench`'s own measurement). The radio and the link are checked at the same time (the
//! radio's seconds are the slow part); the tick budget last, on a quiet machine.

mod link;
mod radio;
mod system;

use std::io::Write;
use std::process::ExitCode;

use anyhow::bail;
use foxhunt_core::HuntConfig;
use serde::Serialize;

use crate::cmd::fly::config::FlyConfig;
use crate::cmd::fly::flight::Flight;
use crate::cmd::fly::{FlyArgs, config_toml};

#[derive(Debug, clap::Args)]
pub struct DoctorArgs {
    /// Every setting of `fly`: --config, --mavlink, --front/--rear (or --radio), --freq-mhz, the hunt
    /// and fly flags. Checked as `fly` would use them.
    #[command(flatten)]
    fly: FlyArgs,
    /// How long each radio channel must sustain its sample rate, s, in (0, 60].
    #[arg(long, default_value_t = 10.0)]
    radio_s: f64,
    /// How long the autopilot's position stream is timed, s, in (0, 60] (after the first position).
    #[arg(long, default_value_t = 5.0)]
    link_s: f64,
    /// Time budget of the tick measurement (as `bench --seconds`), s, in (0, 60].
    #[arg(long, default_value_t = 5.0)]
    bench_s: f64,
    /// An antenna model calibrated longer ago than this fails, days.
    #[arg(long, default_value_t = 30.0)]
    max_model_age_days: f64,
    /// What stdout carries.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// One line per check, printed as each finishes.
    Text,
    /// One JSON object with every check, printed at the end.
    Json,
}

/// A check's verdict, mildest first (the order `worst` goes by).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Ok,
    /// Nothing to check it with (no `--mavlink`, say); the fix says what to give.
    Skip,
    Warn,
    Fail,
}

impl Status {
    fn label(self) -> &'static str {
        match self {
            Self::Ok => "OK",
            Self::Skip => "SKIP",
            Self::Warn => "WARN",
            Self::Fail => "FAIL",
        }
    }
}

/// One line of the report.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// Which check: settings, model, journal, dongles, gain, tuning, front, rear, link, mode,
    /// position, gps, clock, tick-budget.
    pub check: &'static str,
    pub status: Status,
    /// What was found, with the figures.
    pub message: String,
    /// What to do: a command or a setting (WARN and FAIL), or what to give (SKIP).
    pub fix: Option<String>,
    /// The figures measured, for scripts (`--format json`).
    pub figures: serde_json::Value,
}

impl Check {
    fn new(check: &'static str, status: Status, message: String, fix: Option<String>) -> Self {
        Self { check, status, message, fix, figures: serde_json::Value::Null }
    }

    pub fn ok(check: &'static str, message: impl Into<String>) -> Self {
        Self::new(check, Status::Ok, message.into(), None)
    }

    pub fn warn(check: &'static str, message: impl Into<String>, fix: impl Into<String>) -> Self {
        Self::new(check, Status::Warn, message.into(), Some(fix.into()))
    }

    pub fn fail(check: &'static str, message: impl Into<String>, fix: impl Into<String>) -> Self {
        Self::new(check, Status::Fail, message.into(), Some(fix.into()))
    }

    pub fn skip(check: &'static str, message: impl Into<String>, fix: impl Into<String>) -> Self {
        Self::new(check, Status::Skip, message.into(), Some(fix.into()))
    }

    /// The same check with its figures.
    pub fn with(mut self, figures: serde_json::Value) -> Self {
        self.figures = figures;
        self
    }
}

/// Collects the checks; in text mode prints each as it comes, so a slow check shows progress.
struct Report<W: Write> {
    format: Format,
    out: W,
    checks: Vec<Check>,
}

impl<W: Write> Report<W> {
    fn add(&mut self, check: Check) -> std::io::Result<()> {
        if self.format == Format::Text {
            write!(self.out, "{}", text_line(&check))?;
            self.out.flush()?;
        }
        self.checks.push(check);
        Ok(())
    }

    fn count(&self, status: Status) -> usize {
        self.checks.iter().filter(|c| c.status == status).count()
    }

    fn ready(&self) -> bool {
        self.count(Status::Fail) == 0
    }

    /// The last line (text) or the whole report (JSON).
    fn finish(mut self) -> anyhow::Result<ExitCode> {
        let counts = [Status::Fail, Status::Warn, Status::Ok, Status::Skip]
            .map(|s| format!("{} {}", self.count(s), s.label()))
            .join(", ");
        match self.format {
            Format::Text => {
                let verdict = if self.ready() {
                    "ready to fly (read any WARN above)"
                } else {
                    "NOT ready to fly: fix the FAIL lines"
                };
                writeln!(self.out, "{counts}: {verdict}")?;
            }
            Format::Json => {
                let count = |s| self.count(s);
                let doc = serde_json::json!({
                    "foxhunt_version": env!("CARGO_PKG_VERSION"),
                    "ready": self.ready(),
                    "counts": {
                        "ok": count(Status::Ok),
                        "warn": count(Status::Warn),
                        "fail": count(Status::Fail),
                        "skip": count(Status::Skip),
                    },
                    "checks": self.checks,
                });
                writeln!(self.out, "{}", serde_json::to_string_pretty(&doc)?)?;
            }
        }
        self.out.flush()?;
        Ok(if self.ready() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
    }
}

/// `WARN gain         front 30 dB, rear 20 dB` and, indented under it, `fix: ...`.
fn text_line(check: &Check) -> String {
    let mut line = format!("{:<4} {:<11} {}\n", check.status.label(), check.check, check.message);
    if let Some(fix) = &check.fix
        && check.status != Status::Ok
    {
        line += &format!("{:16}fix: {fix}\n", "");
    }
    line
}

impl DoctorArgs {
    fn validate(&self) -> anyhow::Result<()> {
        for (name, value) in
            [("--radio-s", self.radio_s), ("--link-s", self.link_s), ("--bench-s", self.bench_s)]
        {
            if !(value > 0.0 && value <= 60.0) {
                bail!("{name} {value}: expected a duration in (0, 60] s");
            }
        }
        if !(self.max_model_age_days > 0.0 && self.max_model_age_days.is_finite()) {
            bail!("--max-model-age-days {}: expected a number of days > 0", self.max_model_age_days);
        }
        Ok(())
    }
}

pub fn run(args: DoctorArgs) -> anyhow::Result<ExitCode> {
    args.validate()?;
    if args.fly.print_config() {
        print!("{}", config_toml(&args.fly.flight()?)?);
        return Ok(ExitCode::SUCCESS);
    }
    let stdout = std::io::stdout();
    let mut report = Report { format: args.format, out: stdout.lock(), checks: Vec::new() };
    if args.format == Format::Text {
        writeln!(
            report.out,
            "foxhunt doctor {} on {} ({} cores): the settings fly would use, checked",
            env!("CARGO_PKG_VERSION"),
            std::env::consts::ARCH,
            std::thread::available_parallelism().map_or(1, usize::from)
        )?;
    }
    let settings = Settings::merge(&args.fly);
    report.add(settings.check())?;
    report.add(system::model(
        args.fly.antenna_model_file(),
        settings.hunt.as_ref(),
        args.max_model_age_days,
        time::OffsetDateTime::now_utc(),
    ))?;
    report.add(match &settings.fly {
        Some(fly) => system::journal(fly, settings.hunt.as_ref()),
        None => Check::skip("journal", "the settings do not read (above)", "fix the settings first"),
    })?;
    let fly = settings.fly.clone().unwrap_or_default();
    // The link waits on the autopilot while the radio counts samples: both at once, and neither costs
    // the other much CPU. The radio's lines are printed as they come; the link's after them.
    let (radio, link) = std::thread::scope(|scope| -> std::io::Result<_> {
        let link = scope.spawn(|| link::check(settings.fly.as_ref(), args.link_s));
        let mut failed = None;
        let radio = radio::check(settings.fly.as_ref(), args.radio_s, &mut |check| {
            if let Err(e) = report.add(check) {
                failed.get_or_insert(e);
            }
        });
        if let Some(e) = failed {
            return Err(e);
        }
        let link = link.join().unwrap_or_else(|_| link::Outcome::crashed());
        Ok((radio, link))
    })?;
    for check in link.checks {
        report.add(check)?;
    }
    report.add(system::clock(std::time::SystemTime::now(), system::built_at(), link.autopilot_time))?;
    report.add(match &settings.hunt {
        Some(hunt) => system::tick_budget(hunt, radio.sample_rate_hz, fly.band_khz, args.bench_s),
        None => Check::skip("tick-budget", "the settings do not read (above)", "fix the settings first"),
    })?;
    report.finish()
}

/// The settings as `fly` merges them, each part kept when it reads, so one bad part leaves the other
/// checks running.
struct Settings {
    /// The hunt as fly runs it (its planner kept inside the fence, what bench should time) when fly
    /// accepts the whole; else as merged.
    hunt: Option<HuntConfig>,
    fly: Option<FlyConfig>,
    /// The flight fly would fly, or why it would not.
    verdict: Result<Flight, String>,
}

impl Settings {
    fn merge(args: &FlyArgs) -> Self {
        let (hunt, fly) = (args.hunt_config(), args.fly_config());
        let verdict = match (&hunt, &fly) {
            (Err(e), _) | (_, Err(e)) => Err(format!("the settings do not read: {e:#}")),
            (Ok(hunt), Ok(fly)) => Flight::new(hunt.clone(), with_placeholders(fly))
                .map_err(|e| format!("fly would refuse them: {e:#}")),
        };
        let hunt = match &verdict {
            Ok(flight) => Some(flight.hunt.clone()),
            Err(_) => hunt.ok(),
        };
        Self { hunt, fly: fly.ok(), verdict }
    }

    fn check(&self) -> Check {
        let flight = match &self.verdict {
            Ok(flight) => flight,
            Err(why) => {
                return Check::fail(
                    "settings",
                    why.clone(),
                    "correct the setting named, in --config's file or the flag (foxhunt fly --print-config \
                     prints the merged settings once they read)",
                );
            }
        };
        let h = &flight.hunt;
        Check::ok(
            "settings",
            format!(
                "fly accepts them: {} sensor, {} planner, {} m area in {} m cells, {} Hz, at most {} s",
                h.sensor.name(),
                h.planner.name(),
                h.area_m,
                h.cell_m,
                h.rate_hz,
                h.max_time_s
            ),
        )
        .with(serde_json::json!({
            "sensor": h.sensor.name(),
            "planner": h.planner.name(),
            "area_m": h.area_m,
            "cell_m": h.cell_m,
            "rate_hz": h.rate_hz,
            "max_time_s": h.max_time_s,
        }))
    }
}

/// `fly` as configured, with a stand-in for the autopilot address and the radio when they are not
/// given, so that everything else is still checked by fly's own rules (their own checks say SKIP).
fn with_placeholders(fly: &FlyConfig) -> FlyConfig {
    let mut checked = fly.clone();
    if checked.mavlink.is_none() {
        checked.mavlink = Some("udpin:0.0.0.0:14550".into());
    }
    if checked.radio.is_none() && checked.front.is_none() && checked.rear.is_none() {
        checked.radio = Some("sim:tx=0,0".into());
    }
    checked
}

/// Bytes in the unit that keeps them readable (SI, as disk sizes are sold).
pub fn bytes(n: f64) -> String {
    match n {
        n if n >= 1e9 => format!("{:.1} GB", n / 1e9),
        n if n >= 1e6 => format!("{:.1} MB", n / 1e6),
        n if n >= 1e3 => format!("{:.0} kB", n / 1e3),
        n => format!("{n:.0} B"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_name_the_check_and_put_the_fix_under_it() {
        let ok = text_line(&Check::ok("journal", "runs: writable"));
        assert_eq!(ok, "OK   journal     runs: writable\n");
        let fail = text_line(&Check::fail("gain", "front 30 dB, rear 20 dB", "gain_db=30 on both"));
        assert_eq!(
            fail,
            "FAIL gain        front 30 dB, rear 20 dB\n                fix: gain_db=30 on both\n"
        );
    }

    #[test]
    fn the_worst_status_decides() {
        let mut report = Report { format: Format::Json, out: Vec::new(), checks: Vec::new() };
        report.add(Check::ok("a", "")).unwrap();
        report.add(Check::warn("b", "", "")).unwrap();
        report.add(Check::skip("c", "", "")).unwrap();
        assert!(report.ready());
        report.add(Check::fail("d", "", "")).unwrap();
        assert!(!report.ready());
        assert!(Status::Fail > Status::Warn && Status::Warn > Status::Skip && Status::Skip > Status::Ok);
    }

    #[test]
    fn placeholders_fill_only_what_is_missing() {
        let given = FlyConfig {
            mavlink: Some("tcp:1.2.3.4:5760".into()),
            front: Some("rtltcp:a:1".into()),
            ..FlyConfig::default()
        };
        let checked = with_placeholders(&given);
        assert_eq!(checked.mavlink.as_deref(), Some("tcp:1.2.3.4:5760"));
        // Half a pair stays half a pair: fly refuses it, and so does the settings check.
        assert_eq!((checked.radio, checked.rear), (None, None));
        let none = with_placeholders(&FlyConfig::default());
        assert!(none.mavlink.is_some() && none.radio.is_some());
    }

    #[test]
    fn byte_counts_read() {
        assert_eq!(
            (bytes(512.0), bytes(30.4e6), bytes(25.31e9)),
            ("512 B".into(), "30.4 MB".into(), "25.3 GB".into())
        );
    }
}
