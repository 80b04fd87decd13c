//! `foxhunt bench`: what a user runs on their own board (a companion computer) before a field day.
//! For the configured hunt it times `Hunt::step` (the observation update plus the planner's decision)
//! over simulated hunts, and `Observer::observe` on synthetic front/rear windows at the user's radio
//! settings, and turns the two into the highest measurement rate that leaves half of one core free.
//! It measures through the crates' public entry points only, the ones `fly` calls, so it follows
//! them as they get faster. The criterion benches (`cargo bench`) stay the developers' view.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use foxhunt_core::{Command, Hunt, HuntConfig, Ne, Pose, Preset, SensorKind};
use foxhunt_dsp::{PairConfig, WelchConfig, Window};
use foxhunt_sdr::{Complex32, IqSource, Observer, ObserverConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::cmd::radio::{DEFAULT_CHANNEL_KHZ, open_pair};
use crate::cmd::settings::{self, HuntFlags, SettingsFile};

/// What `bench` prints on stdout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// A few lines for a person.
    Text,
    /// One JSON object with every figure, the configuration and the machine.
    Json,
}

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// The hunt to time (default: the product preset, as `fly`).
    #[command(flatten)]
    hunt: HuntFlags,
    /// A `foxhunt.toml` whose `[hunt]` table the flags override, as `fly --config`.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Time budget of the measurements, s, in (0, 60]: 70% for the hunt's ticks, 30% for the radio.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    #[command(flatten)]
    radio: RadioSettings,
    /// What stdout carries.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

/// The radio analysis to time (`doctor` gives its sources' rate and `fly`'s analysis).
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct RadioSettings {
    /// The dongles' sample rate, samples/s, in [1000, 100e6].
    #[arg(long, default_value_t = 2.4e6)]
    pub sample_rate_hz: f64,
    /// Points per FFT segment, as `observe --fft-size`.
    #[arg(long, default_value_t = 1024)]
    pub fft_size: usize,
    /// FFT window: hann, hamming, blackman-harris, rect.
    #[arg(long, default_value = "hann")]
    pub window: String,
    /// Samples analysed per observation, s [the hunt's period, 1 / rate-hz, as `fly` analyses].
    #[arg(long)]
    pub window_s: Option<f64>,
    /// The channel the carrier is looked for in, kHz [50: ±25 kHz, as `fly` and `observe --freq-mhz`].
    #[arg(long)]
    pub band_khz: Option<f64>,
}

/// The load both measurements together may put on the one core: half of it, the rest left for the
/// autopilot link, the capture threads, the journal and a slower moment in the air.
pub(crate) const TARGET_LOAD: f64 = 0.5;
/// Shares of `--seconds`: ticks vary from tick to tick (a spread belief is the slowest), the radio's
/// cost hardly at all, so the ticks get most of it.
const TICK_SHARE: f64 = 0.7;
/// Below this many ticks the p99 is little more than the slowest tick; the output says so.
pub(crate) const MIN_TICKS: usize = 100;
/// A bound on the ticks kept (8 MB of durations), reached only by a tiny hunt in a long budget.
const MAX_TICKS: usize = 1 << 20;
/// Synthetic signal analysed over and over, s: enough distinct windows that the samples come from
/// memory, as a live capture's do, not from the cache.
const SIGNAL_POOL_S: f64 = 0.5;
/// At most this many samples per channel are synthesised (128 MB for both channels): a longer
/// window costs the same per second of signal, and a slow board should not spend its budget making it.
const MAX_POOL_SAMPLES: usize = 1 << 23;
/// The same hunts and signal on every board, so two boards' figures compare like for like.
const SEED: u64 = 1;

pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    if !(args.seconds > 0.0 && args.seconds <= 60.0) {
        bail!("--seconds {}: expected a time budget in (0, 60] s", args.seconds);
    }
    let started = Instant::now();
    let (config, preset) = hunt_config(&args)?;
    // Every radio setting is checked, and the signal made, before anything is timed.
    let mut radio = Radio::new(&args.radio, &config)?;
    let budget = Duration::from_secs_f64(args.seconds);
    if args.format == Format::Text {
        eprintln!("measuring for about {} s on one thread...", args.seconds);
    }
    let (ticks, rtf) = measure(&config, &mut radio, budget)?;
    let figures = Figures { ticks, radio: rtf, elapsed_s: started.elapsed().as_secs_f64() };
    match args.format {
        Format::Text => print!("{}", text(&args, &config, preset, &radio, &figures)),
        Format::Json => {
            println!("{}", serde_json::to_string_pretty(&json(&args, &config, preset, &radio, &figures))?)
        }
    }
    Ok(())
}

/// The hunt configuration exactly as `fly` reads it (preset, then `--config`'s `[hunt]`, then the
/// flags), and the preset it started from.
fn hunt_config(args: &BenchArgs) -> anyhow::Result<(HuntConfig, Preset)> {
    match &args.config {
        Some(path) => {
            let file = SettingsFile::read(path)?;
            args.hunt.check_single()?;
            let config = file.hunt_config(&args.hunt, Preset::Product, path)?;
            Ok((config, args.hunt.preset.or(file.preset).unwrap_or(Preset::Product)))
        }
        None => Ok((
            settings::hunt_config(&args.hunt, None, Preset::Product)?,
            args.hunt.preset_or(Preset::Product),
        )),
    }
}

/// Both measurements within `budget`, one after the other on this thread: the hunt's ticks for
/// [`TICK_SHARE`] of it, the radio for the rest. `bench` prints them; `doctor` judges the rate by them.
pub(crate) fn measure(
    config: &HuntConfig,
    radio: &mut Radio,
    budget: Duration,
) -> anyhow::Result<(Ticks, RealTime)> {
    let ticks = measure_ticks(config, budget.mul_f64(TICK_SHARE))?;
    let rtf = radio.measure(budget.mul_f64(1.0 - TICK_SHARE))?;
    Ok((ticks, rtf))
}

/// The durations of `Hunt::step`, and what they were taken over.
pub(crate) struct Ticks {
    /// Sorted, shortest first.
    pub sorted: Vec<Duration>,
    /// Hunts started (the last one is usually cut short by the budget).
    pub hunts: usize,
    /// `Hunt::new`: what `fly` spends before its first tick.
    setup: Duration,
    /// Cells of the hunt's belief (the outside ring included) and actions the planner weighs.
    pub cells: usize,
    actions: usize,
}

impl Ticks {
    /// Nearest-rank quantile: the smallest tick at least a fraction `q` of the ticks do not exceed.
    fn quantile_s(&self, q: f64) -> f64 {
        let n = self.sorted.len();
        let rank = ((q * n as f64).ceil() as usize).clamp(1, n);
        self.sorted[rank - 1].as_secs_f64()
    }

    pub fn median_s(&self) -> f64 {
        self.quantile_s(0.5)
    }

    pub fn p99_s(&self) -> f64 {
        self.quantile_s(0.99)
    }
}

/// Simulated hunts of `config`, one after another until `budget` is spent (at least one tick), each
/// tick's `Hunt::step` timed alone. A hunt that concludes is followed by a fresh one, so the first
/// ticks of a hunt, over a spread belief and the slowest, are in the figures as in the field.
fn measure_ticks(config: &HuntConfig, budget: Duration) -> anyhow::Result<Ticks> {
    let started = Instant::now();
    let fresh = Hunt::new(config).context("building the hunt")?;
    let setup = started.elapsed();
    let deadline = started + budget;
    let dt_s = config.dt_s();
    let rotate_for_bearing = config.sensor == SensorKind::Rfb;
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut sorted = Vec::new();
    let mut hunts = 0;
    'hunts: loop {
        let mut hunt = fresh.clone();
        hunts += 1;
        let (lo, hi) = (hunt.area().origin(), hunt.area().far_corner());
        let target =
            Ne::new(rng.random_range(lo.north_m..hi.north_m), rng.random_range(lo.east_m..hi.east_m));
        let mut pose = hunt.start_pose();
        let mut time_s = 0.0;
        loop {
            // Time as the sim adapter counts it (crates/sim runner): a period per observation, a
            // rotation per bearing plus the flight to it. `step` reads it only against the cap.
            time_s += if rotate_for_bearing { config.rotation_s } else { dt_s };
            let obs = hunt.sensor().sample(&pose, target, &mut rng);
            let tick = Instant::now();
            let step = hunt.step(time_s, &pose, Some(&obs), &mut rng);
            sorted.push(tick.elapsed());
            if Instant::now() >= deadline || sorted.len() >= MAX_TICKS {
                break 'hunts;
            }
            match step.command {
                _ if step.verdict.is_some() => continue 'hunts,
                Command::Move(action) => pose = action.apply(&pose, dt_s),
                Command::MeasureAt { at } => {
                    time_s += pose.pos.distance_m(at) / config.speed_mps;
                    pose = Pose::new(at, pose.heading_deg);
                }
                Command::Hold => continue 'hunts,
            }
        }
    }
    sorted.sort_unstable();
    let (cells, actions) = (fresh.belief().grid().len(), fresh.actions().actions().len());
    Ok(Ticks { sorted, hunts, setup, cells, actions })
}

/// The radio's analysis at the user's settings, and synthetic front/rear windows to feed it.
pub(crate) struct Radio {
    observer: Observer,
    /// Distinct front/rear windows, analysed in turn.
    windows: Vec<(Vec<Complex32>, Vec<Complex32>)>,
    window_s: f64,
    band_khz: f64,
}

/// How fast the radio analysed.
pub(crate) struct RealTime {
    /// Seconds of signal (both channels) analysed per second of compute.
    pub factor: f64,
    /// Windows analysed (timed).
    windows: usize,
}

impl Radio {
    /// Checks the radio options and synthesises the signal: a carrier with thermal noise and the
    /// dongles' DC spike, from `foxhunt_sdr`'s simulated antennas, opened and tuned as `fly` opens
    /// its dongles (so the channel is the one `fly` looks in).
    pub fn new(args: &RadioSettings, config: &HuntConfig) -> anyhow::Result<Self> {
        let rate = args.sample_rate_hz;
        if !(1e3..=100e6).contains(&rate) {
            bail!("--sample-rate-hz {rate}: expected a sample rate in [1000, 100e6] samples/s");
        }
        let window = Window::from_name(&args.window).with_context(|| {
            format!("--window {:?}: expected hann, hamming, blackman-harris or rect", args.window)
        })?;
        let window_s = args.window_s.unwrap_or(config.dt_s());
        if !(window_s > 0.0 && window_s <= 60.0) {
            bail!("--window-s {window_s}: expected a duration in (0, 60] s");
        }
        let samples = (window_s * rate).round();
        if samples < args.fft_size as f64 {
            let whose = if args.window_s.is_some() { "" } else { " (the hunt's period, 1 / rate-hz)" };
            bail!(
                "--window-s {window_s}{whose} holds {samples} samples at {rate} samples/s, fewer than one \
                 --fft-size {} segment",
                args.fft_size
            );
        }
        if samples > MAX_POOL_SAMPLES as f64 {
            bail!(
                "--window-s {window_s} at --sample-rate-hz {rate} is {samples} samples a window; the bench \
                 analyses at most {MAX_POOL_SAMPLES} (a shorter window costs the same per second of signal)"
            );
        }
        let band_khz = args.band_khz.unwrap_or(DEFAULT_CHANNEL_KHZ);
        // The simulated antennas' transmitter frequency; tuned a quarter of the rate (at most 250 kHz,
        // `fly`'s tuning offset) above it, so the carrier is in the band at any rate.
        let tx_mhz = 432.7;
        let offset_khz = (rate / 4.0).min(250e3) / 1e3;
        let address = |antenna| format!("sim:{antenna}?rate_hz={rate}&tx_mhz={tx_mhz}&seed={SEED}");
        let (mut front, mut rear, band) =
            open_pair(&address("front"), &address("rear"), Some(tx_mhz), offset_khz, Some(band_khz))
                .with_context(|| format!("--band-khz {band_khz} at --sample-rate-hz {rate}"))?;
        let observer_config = ObserverConfig {
            pair: PairConfig {
                welch: WelchConfig { fft_size: args.fft_size, window, ..WelchConfig::default() },
                band,
                ..PairConfig::default()
            },
            ..ObserverConfig::default()
        };
        let observer = Observer::new(observer_config, rate).with_context(|| {
            format!("radio settings (--fft-size {}, --sample-rate-hz {rate})", args.fft_size)
        })?;
        let samples = samples as usize;
        let count =
            ((SIGNAL_POOL_S / window_s).ceil() as usize).clamp(1, (MAX_POOL_SAMPLES / samples).max(1));
        let mut windows = Vec::with_capacity(count);
        for _ in 0..count {
            windows.push((read_window(&mut *front, samples)?, read_window(&mut *rear, samples)?));
        }
        Ok(Self { observer, windows, window_s, band_khz })
    }

    /// Analyses the windows in turn until `budget` is spent (at least two, after one untimed to warm
    /// the analyser's buffers), each `observe` timed alone.
    fn measure(&mut self, budget: Duration) -> anyhow::Result<RealTime> {
        let deadline = Instant::now() + budget;
        let (front, rear) = &self.windows[0];
        self.observer.observe(0.0, front, rear).context("analysing a synthetic window")?;
        let mut compute = Duration::ZERO;
        let mut done = 0usize;
        while done < 2 || Instant::now() < deadline {
            let (front, rear) = &self.windows[done % self.windows.len()];
            let t_s = done as f64 * self.window_s;
            let start = Instant::now();
            self.observer.observe(t_s, front, rear).context("analysing a synthetic window")?;
            compute += start.elapsed();
            done += 1;
        }
        let factor = done as f64 * self.window_s / compute.as_secs_f64().max(f64::MIN_POSITIVE);
        Ok(RealTime { factor, windows: done })
    }
}

/// `len` samples from `source`, which may deliver them in pieces.
fn read_window(source: &mut dyn IqSource, len: usize) -> anyhow::Result<Vec<Complex32>> {
    let mut buf = vec![Complex32::default(); len];
    let mut filled = 0;
    while filled < len {
        let n = source.read(&mut buf[filled..], Duration::from_secs(1)).context("synthesising the signal")?;
        if n == 0 {
            bail!("the simulated antenna ended after {filled} samples");
        }
        filled += n;
    }
    Ok(buf)
}

struct Figures {
    ticks: Ticks,
    radio: RealTime,
    elapsed_s: f64,
}

/// The headroom arithmetic: per second at measurement rate r the hunt loop costs r · p99 and the
/// radio 1 / RTF (it analyses every second of both channels, whatever the rate).
pub(crate) struct Headroom {
    /// Fraction of one core the radio takes.
    pub radio_load: f64,
    /// The highest rate within [`TARGET_LOAD`]; `None` when the radio alone exceeds it.
    pub max_rate_hz: Option<f64>,
    /// Fraction of one core the configured rate takes, radio included.
    pub load_at_rate: f64,
}

impl Headroom {
    pub fn new(p99_s: f64, real_time_factor: f64, rate_hz: f64) -> Self {
        let radio_load = 1.0 / real_time_factor;
        let spare = TARGET_LOAD - radio_load;
        // A tick under the clock's resolution (1 ns) would read as zero and make the rate infinite.
        let p99_s = p99_s.max(1e-9);
        let max_rate_hz = (spare > 0.0).then(|| spare / p99_s);
        Self { radio_load, max_rate_hz, load_at_rate: rate_hz * p99_s + radio_load }
    }

    pub fn rate_fits(&self) -> bool {
        self.load_at_rate <= TARGET_LOAD
    }
}

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, usize::from)
}

/// A duration in the unit that keeps it readable: µs for the paper's ticks, ms for the product's.
pub(crate) fn seconds(s: f64) -> String {
    match s {
        s if s >= 1.0 => format!("{s:.2} s"),
        s if s >= 1e-3 => format!("{:.2} ms", s * 1e3),
        s => format!("{:.1} µs", s * 1e6),
    }
}

/// About three significant figures, never in exponent form (2434, 16.2, 0.874).
fn three_figures(v: f64) -> String {
    let decimals = 2i32.saturating_sub(v.abs().log10().floor() as i32).clamp(0, 6) as usize;
    format!("{v:.decimals$}")
}

fn text(args: &BenchArgs, config: &HuntConfig, preset: Preset, radio: &Radio, f: &Figures) -> String {
    let t = &f.ticks;
    let h = Headroom::new(t.p99_s(), f.radio.factor, config.rate_hz);
    let mut out = format!(
        "foxhunt bench {} on {} ({} cores available; measured on one thread, as the hunt loop runs)\n",
        env!("CARGO_PKG_VERSION"),
        std::env::consts::ARCH,
        cores()
    );
    out += &format!(
        "hunt: {} preset, {} sensor, {} planner, {} m area in {} m cells ({} cells{}{}), {} actions, {} Hz\n",
        preset.name(),
        config.sensor.name(),
        config.planner.name(),
        config.area_m,
        config.cell_m,
        t.cells,
        if config.outside_margin_m > 0.0 {
            format!(" with the {} m outside ring", config.outside_margin_m)
        } else {
            String::new()
        },
        if config.subcells > 1 {
            format!(", {0}×{0} sub-cells each", config.subcells)
        } else {
            String::new()
        },
        t.actions,
        config.rate_hz
    );
    out += &format!(
        "tick time (Hunt::step: update + planner): median {}, p99 {} over {} ticks of {} hunts (setup {})\n",
        seconds(t.median_s()),
        seconds(t.p99_s()),
        t.sorted.len(),
        t.hunts,
        seconds(t.setup.as_secs_f64())
    );
    if t.sorted.len() < MIN_TICKS {
        out += &format!(
            "  only {} ticks within the budget (fewer than {MIN_TICKS}): the p99 is about the slowest tick; \
             a longer --seconds gives a firmer figure\n",
            t.sorted.len()
        );
    }
    out += &format!(
        "radio real-time factor: {:.1}x ({} samples/s, {}-point {} FFT, {} s windows, {} kHz channel, two \
         channels; {} windows): {:.1}% of one core\n",
        f.radio.factor,
        args.radio.sample_rate_hz,
        args.radio.fft_size,
        args.radio.window,
        radio.window_s,
        radio.band_khz,
        f.radio.windows,
        100.0 * h.radio_load
    );
    match h.max_rate_hz {
        Some(r) => {
            out += &format!(
                "max measurement rate with 50% headroom: {} Hz (rate x p99 tick + radio <= 50% of one core)\n",
                three_figures(r)
            )
        }
        None => {
            out += &format!(
                "max measurement rate with 50% headroom: none: the radio alone takes {:.0}% of one core, over the \
                 50%; lower --sample-rate-hz or use a faster board\n",
                100.0 * h.radio_load
            )
        }
    }
    out += &format!(
        "configured rate {} Hz: {:.1}% of one core, {}\n",
        config.rate_hz,
        100.0 * h.load_at_rate,
        if h.rate_fits() { "fits" } else { "does NOT fit within 50% headroom" }
    );
    out += &format!("measured in {:.1} s\n", f.elapsed_s);
    out
}

fn json(
    args: &BenchArgs,
    config: &HuntConfig,
    preset: Preset,
    radio: &Radio,
    f: &Figures,
) -> serde_json::Value {
    let t = &f.ticks;
    let h = Headroom::new(t.p99_s(), f.radio.factor, config.rate_hz);
    serde_json::json!({
        "foxhunt_version": env!("CARGO_PKG_VERSION"),
        "machine": {
            "arch": std::env::consts::ARCH,
            "os": std::env::consts::OS,
            "cores": cores(),
            "threads_used": 1,
        },
        "config": {
            "preset": preset.name(),
            "sensor": config.sensor.name(),
            "planner": config.planner.name(),
            "area_m": config.area_m,
            "cell_m": config.cell_m,
            "cells": t.cells,
            "subcells": config.subcells,
            "actions": t.actions,
            "rate_hz": config.rate_hz,
        },
        "budget_s": args.seconds,
        "elapsed_s": f.elapsed_s,
        "tick": {
            "median_ms": t.median_s() * 1e3,
            "p99_ms": t.p99_s() * 1e3,
            "ticks": t.sorted.len(),
            "hunts": t.hunts,
            "min_ticks": MIN_TICKS,
            "enough_ticks": t.sorted.len() >= MIN_TICKS,
            "setup_ms": t.setup.as_secs_f64() * 1e3,
        },
        "radio": {
            "sample_rate_hz": args.radio.sample_rate_hz,
            "fft_size": args.radio.fft_size,
            "window": args.radio.window,
            "window_s": radio.window_s,
            "band_khz": radio.band_khz,
            "windows": f.radio.windows,
            "real_time_factor": f.radio.factor,
            "load": h.radio_load,
        },
        "headroom": {
            "target_load": TARGET_LOAD,
            "max_rate_hz": h.max_rate_hz,
            "radio_alone_exceeds": h.max_rate_hz.is_none(),
            "rate_hz": config.rate_hz,
            "load_at_rate": h.load_at_rate,
            "rate_fits": h.rate_fits(),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headroom_follows_the_formula_and_says_when_the_radio_alone_is_over() {
        // 2 ms p99, the radio at 10x real time (10% of a core): (0.5 - 0.1) / 0.002 = 200 Hz.
        let h = Headroom::new(0.002, 10.0, 20.0);
        assert!((h.max_rate_hz.unwrap() - 200.0).abs() < 1e-9);
        assert!((h.load_at_rate - 0.14).abs() < 1e-12 && h.rate_fits());
        assert!(!Headroom::new(0.002, 10.0, 250.0).rate_fits());
        // At 1.5x real time the radio takes 67% of the core: no rate fits.
        let over = Headroom::new(0.002, 1.5, 1.0);
        assert_eq!(over.max_rate_hz, None);
        assert!(!over.rate_fits());
    }

    #[test]
    fn quantiles_are_nearest_rank() {
        let ticks = Ticks {
            sorted: (1..=200).map(Duration::from_millis).collect(),
            hunts: 1,
            setup: Duration::ZERO,
            cells: 1,
            actions: 1,
        };
        assert_eq!(ticks.median_s(), 0.1);
        assert_eq!(ticks.p99_s(), 0.198);
        let one = Ticks { sorted: vec![Duration::from_millis(7)], ..ticks };
        assert_eq!((one.median_s(), one.p99_s()), (0.007, 0.007));
    }
}
