//! `foxhunt spectrum`: a hopping survey like rtl_power. Writes rtl_power-compatible CSV (one line per
//! hop: date, time, Hz low, Hz high, Hz step, samples, dB...), a waterfall PNG, and lists the strongest
//! emitters.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Args;
use foxhunt_dsp::{
    Welch, WelchConfig, largest_bin, median_in_place, patch_dc, power_db, strongest, waterfall_row,
};
use foxhunt_sdr::Complex32;
use foxhunt_sdr::observer::MAX_POWER_DB;
use foxhunt_sdr::{IqSource, SdrError};
use plotters::prelude::*;

#[derive(Debug, Args)]
pub struct SpectrumArgs {
    /// Source address; a tunable one (rtlsdr:, rtltcp:, sim:) hops, a recording covers its own band.
    #[arg(long)]
    source: String,
    #[arg(long)]
    from_mhz: f64,
    #[arg(long)]
    to_mhz: f64,
    /// FFT points per hop (bin width = sample rate / fft size).
    #[arg(long, default_value_t = 1024)]
    fft_size: usize,
    /// Samples analysed per hop, in seconds.
    #[arg(long, default_value_t = 0.05)]
    dwell_s: f64,
    /// Full sweeps of the range (rows of the waterfall).
    #[arg(long, default_value_t = 10)]
    sweeps: usize,
    /// Fraction of each hop's band kept (the edges roll off in the tuner's filter).
    #[arg(long, default_value_t = 0.8)]
    crop: f64,
    #[arg(long, default_value = "spectrum.csv")]
    csv: PathBuf,
    #[arg(long, default_value = "spectrum.png")]
    png: PathBuf,
    /// Emitters to list.
    #[arg(long, default_value_t = 5)]
    top: usize,
    /// An emitter must stand this far above the survey's median floor.
    #[arg(long, default_value_t = 10.0)]
    min_snr_db: f32,
}

/// Samples dropped after each retune while the tuner's PLL settles (rtl_power drops a buffer too).
const SETTLE_S: f64 = 0.005;
/// Most hops in one sweep: 6 GHz in 0.2 MHz steps. More is a sample rate or a range that is a slip.
const MAX_HOPS: usize = 30_000;
/// Most samples analysed per hop (256 MiB): 10 s at 3.2 MS/s.
const MAX_DWELL_SAMPLES: usize = 1 << 25;

pub fn run(args: SpectrumArgs) -> anyhow::Result<()> {
    if !(args.from_mhz > 0.0 && args.to_mhz > args.from_mhz && args.to_mhz <= 6000.0) {
        bail!("--from-mhz {} --to-mhz {}: expected 0 < from < to <= 6000", args.from_mhz, args.to_mhz);
    }
    if !(args.crop > 0.1 && args.crop <= 1.0) {
        bail!("--crop {}: expected a fraction in (0.1, 1]", args.crop);
    }
    if !(args.dwell_s > 0.0 && args.dwell_s <= 10.0) {
        bail!("--dwell-s {}: expected a duration in (0, 10] s", args.dwell_s);
    }
    if args.sweeps == 0 {
        bail!("--sweeps 0: expected at least 1 sweep");
    }
    if !(0.0..=200.0).contains(&args.min_snr_db) {
        bail!("--min-snr-db {}: expected a margin in [0, 200] dB", args.min_snr_db);
    }
    // Before any work: a survey of minutes must not end on a name the PNG encoder refuses.
    crate::cmd::output::prepare_png("--png", &args.png)?;
    let mut source = foxhunt_sdr::open(&args.source).with_context(|| format!("opening {}", args.source))?;
    let rate_hz = source.sample_rate_hz();
    let (from_hz, to_hz) = (args.from_mhz * 1e6, args.to_mhz * 1e6);
    let usable_hz = rate_hz * args.crop;
    let hops = ((to_hz - from_hz) / usable_hz).ceil();
    if hops > MAX_HOPS as f64 {
        bail!(
            "--from-mhz {} --to-mhz {} needs {hops} hops of {usable_hz} Hz ({} at {rate_hz} samples/s); at \
             most {MAX_HOPS}",
            args.from_mhz,
            args.to_mhz,
            args.source
        );
    }
    let hops = hops as usize;
    let centers: Vec<f64> = (0..hops).map(|k| from_hz + usable_hz * (k as f64 + 0.5)).collect();
    let tunable = match source.set_center_freq_hz(centers[0]) {
        Ok(()) => true,
        Err(SdrError::Unsupported { .. }) => false,
        Err(e) => return Err(e).context("tuning"),
    };
    let centers = if tunable {
        centers
    } else {
        let c = source.center_freq_hz();
        if from_hz < c - rate_hz / 2.0 || to_hz > c + rate_hz / 2.0 {
            bail!(
                "{} cannot be retuned; it covers {:.3}-{:.3} MHz only",
                args.source,
                (c - rate_hz / 2.0) / 1e6,
                (c + rate_hz / 2.0) / 1e6
            );
        }
        vec![c]
    };

    let mut welch = Welch::new(WelchConfig { fft_size: args.fft_size, ..WelchConfig::default() })?;
    let n = welch.fft_size();
    let bin_hz = rate_hz / n as f64;
    let dwell = ((args.dwell_s * rate_hz) as usize).max(n);
    if dwell > MAX_DWELL_SAMPLES {
        bail!(
            "--dwell-s {} is {dwell} samples at {rate_hz} samples/s; at most {MAX_DWELL_SAMPLES}",
            args.dwell_s
        );
    }
    let settle = if tunable && source.is_live() { (SETTLE_S * rate_hz) as usize } else { 0 };
    let mut csv = std::io::BufWriter::new(
        std::fs::File::create(&args.csv).with_context(|| format!("creating {}", args.csv.display()))?,
    );
    let mut samples = vec![Complex32::default(); dwell];
    let mut psd = vec![0.0f32; n];
    // Linear power of every kept bin, one row per sweep, and the frequency of each column.
    let mut rows: Vec<Vec<f32>> = Vec::new();
    let mut freqs_hz: Vec<f64> = Vec::new();
    'sweeps: for sweep in 0..args.sweeps {
        let mut row = Vec::new();
        for &center_hz in &centers {
            if tunable {
                source.set_center_freq_hz(center_hz).context("retuning")?;
            }
            if !read_exact(&mut source, settle)? || !fill(&mut source, &mut samples)? {
                tracing::warn!("{} ended after {sweep} sweeps", args.source);
                break 'sweeps;
            }
            welch.psd(&samples, &mut psd)?;
            let max_db = power_db(largest_bin(&psd));
            if max_db.is_nan() || max_db > MAX_POWER_DB {
                let what = if max_db.is_finite() {
                    format!(
                        "a bin at {max_db:+.0} dB full scale, a receiver's stay under {MAX_POWER_DB:+.0} dB"
                    )
                } else {
                    "non-finite power".to_string()
                };
                bail!(
                    "{}: samples out of range in the hop at {:.6} MHz ({what}): not a receiver's spectrum; \
                     is the sample format right?",
                    args.source,
                    center_hz / 1e6
                );
            }
            patch_dc(&mut psd);
            let (lo_hz, hi_hz) = if tunable {
                (center_hz - usable_hz / 2.0, center_hz + usable_hz / 2.0)
            } else {
                (from_hz, to_hz)
            };
            let keep: Vec<usize> = (0..n)
                .filter(|&b| {
                    let f = center_hz + (b as f64 - (n / 2) as f64) * bin_hz;
                    f >= lo_hz.max(from_hz) && f < hi_hz.min(to_hz)
                })
                .collect();
            let (Some(&first), Some(&last)) = (keep.first(), keep.last()) else { continue };
            let f_of = |b: usize| center_hz + (b as f64 - (n / 2) as f64) * bin_hz;
            write_csv_line(
                &mut csv,
                f_of(first),
                f_of(last) + bin_hz,
                bin_hz,
                dwell,
                keep.iter().map(|&b| psd[b]),
            )?;
            row.extend(keep.iter().map(|&b| psd[b]));
            if sweep == 0 {
                freqs_hz.extend(keep.iter().map(|&b| f_of(b)));
            }
        }
        if row.len() == freqs_hz.len() && !row.is_empty() {
            rows.push(row);
        }
    }
    csv.flush()?;
    if rows.is_empty() {
        bail!("{} gave no complete sweep", args.source);
    }
    let emitters = strongest(&rows, &freqs_hz, args.top, args.min_snr_db)?;
    println!(
        "{} sweeps of {:.3}-{:.3} MHz in {} hops, {:.0} Hz bins",
        rows.len(),
        args.from_mhz,
        args.to_mhz,
        centers.len(),
        bin_hz
    );
    if emitters.is_empty() {
        println!("no emitter {:.0} dB above the floor", args.min_snr_db);
    }
    for e in &emitters {
        println!("{:>12.6} MHz  {:7.1} dB  {:+6.1} dB over floor", e.freq_hz / 1e6, e.power_db, e.snr_db);
    }
    draw_waterfall(&args.png, &rows, &freqs_hz).with_context(|| format!("writing {}", args.png.display()))?;
    println!("wrote {} and {}", args.csv.display(), args.png.display());
    Ok(())
}

fn fill(source: &mut Box<dyn IqSource>, buf: &mut [Complex32]) -> anyhow::Result<bool> {
    let mut filled = 0;
    while filled < buf.len() {
        match source.read(&mut buf[filled..], Duration::from_secs(2)) {
            Ok(0) => return Ok(false),
            Ok(k) => filled += k,
            Err(SdrError::Timeout) => bail!("{}: no samples for 2 s", source.describe()),
            Err(e) => return Err(e.into()),
        }
    }
    Ok(true)
}

fn read_exact(source: &mut Box<dyn IqSource>, n: usize) -> anyhow::Result<bool> {
    let mut buf = vec![Complex32::default(); n];
    fill(source, &mut buf)
}

fn write_csv_line(
    out: &mut impl Write,
    low_hz: f64,
    high_hz: f64,
    step_hz: f64,
    samples: usize,
    powers: impl Iterator<Item = f32>,
) -> anyhow::Result<()> {
    let (date, time) = utc_now()?;
    write!(out, "{date}, {time}, {low_hz:.0}, {high_hz:.0}, {step_hz:.2}, {samples}")?;
    for p in powers {
        write!(out, ", {:.2}", power_db(p))?;
    }
    writeln!(out)?;
    Ok(())
}

/// UTC date and time as rtl_power prints them (`2024-05-01`, `12:00:00`).
fn utc_now() -> anyhow::Result<(String, String)> {
    let now = time::OffsetDateTime::now_utc();
    let date = now.format(time::macros::format_description!("[year]-[month]-[day]"))?;
    let time = now.format(time::macros::format_description!("[hour]:[minute]:[second]"))?;
    Ok((date, time))
}

fn colour(t: f32) -> RGBColor {
    // Dark blue -> purple -> orange -> yellow: readable for weak and strong emitters alike.
    const STOPS: [(f32, [f32; 3]); 5] = [
        (0.0, [13.0, 8.0, 135.0]),
        (0.3, [126.0, 3.0, 168.0]),
        (0.55, [204.0, 71.0, 120.0]),
        (0.8, [248.0, 149.0, 64.0]),
        (1.0, [240.0, 249.0, 33.0]),
    ];
    let t = t.clamp(0.0, 1.0);
    let k = STOPS.iter().position(|s| s.0 >= t).unwrap_or(STOPS.len() - 1).max(1);
    let (a, b) = (STOPS[k - 1], STOPS[k]);
    let f = (t - a.0) / (b.0 - a.0);
    let mix = |i: usize| (a.1[i] + (b.1[i] - a.1[i]) * f) as u8;
    RGBColor(mix(0), mix(1), mix(2))
}

fn draw_waterfall(path: &std::path::Path, rows: &[Vec<f32>], freqs_hz: &[f64]) -> anyhow::Result<()> {
    crate::plot::init_fonts();
    let columns = freqs_hz.len().min(1000);
    let db_rows: Vec<Vec<f32>> = rows.iter().map(|r| waterfall_row(r, columns)).collect();
    let mut all: Vec<f32> = db_rows.iter().flatten().copied().collect();
    let low = median_in_place(&mut all) - 3.0;
    let high = all.iter().copied().fold(f32::NEG_INFINITY, f32::max).max(low + 10.0);
    let (f0, f1) = (freqs_hz[0] / 1e6, freqs_hz[freqs_hz.len() - 1] / 1e6);
    let root = BitMapBackend::new(path, (1100, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("waterfall {f0:.3}-{f1:.3} MHz ({low:.0} to {high:.0} dB)"), ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(f0..f1, 0.0..rows.len() as f64)?;
    chart.configure_mesh().disable_mesh().x_desc("frequency (MHz)").y_desc("sweep").draw()?;
    let step = (f1 - f0) / columns as f64;
    chart.draw_series(db_rows.iter().enumerate().flat_map(|(r, row)| {
        row.iter().enumerate().map(move |(c, &db)| {
            let x = f0 + c as f64 * step;
            let y = r as f64;
            Rectangle::new([(x, y), (x + step, y + 1.0)], colour((db - low) / (high - low)).filled())
        })
    }))?;
    root.present()?;
    Ok(())
}
