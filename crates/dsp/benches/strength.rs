//! Dual-channel strength estimation at 2.4 MS/s per channel: criterion timing plus the real-time factor
//! (seconds of two-channel signal analysed per second of one core).
//!
//! Two cases, both 1 s windows of two channels, 1024-point Hann, pulse detection on (the default
//! `PulseGating::Auto`):
//! - `1s_at_2.4MSps_fft1024_hann`: `PairConfig::default()` (no overlap) on a continuous carrier, the
//!   original case, kept so older figures stay comparable.
//! - `1s_at_2.4MSps_fft1024_hann_overlap50_pulsed`: the radio row, 50% Welch overlap on a 20 ms
//!   pulse (a collar's), so the gated average runs too: every step of the radio front end's window.

use std::f32::consts::PI;
use std::time::Instant;

use criterion::{Criterion, Throughput};
use foxhunt_dsp::{PairAnalyzer, PairConfig, WelchConfig};
use num_complex::Complex32;
use rand::{Rng, SeedableRng, rngs::SmallRng};
use rand_distr::StandardNormal;

const SAMPLE_RATE_HZ: f64 = 2.4e6;

/// One second of noise plus a carrier of `amplitude` wherever `on(sample index)`.
fn one_second(seed: u64, amplitude: f32, on: impl Fn(usize) -> bool) -> Vec<Complex32> {
    let mut rng = SmallRng::seed_from_u64(seed);
    let n = SAMPLE_RATE_HZ as usize;
    (0..n)
        .map(|i| {
            let noise = Complex32::new(rng.sample(StandardNormal), rng.sample(StandardNormal)) * 0.01;
            if on(i) { noise + Complex32::from_polar(amplitude, 2.0 * PI * 0.1 * i as f32) } else { noise }
        })
        .collect()
}

/// This thread's time on a CPU so far, seconds, where Linux reports it (`/proc/thread-self/schedstat`):
/// on a shared machine the wall clock also counts the time other work held the CPU.
fn on_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(stat.split_whitespace().next()?.parse::<f64>().ok()? * 1e-9)
}

/// Seconds per window over 30 plain rounds, so the figure is printed however criterion is invoked:
/// the median wall-clock round (a burst of other work on a shared machine does not set it), and the
/// mean time on a CPU (the kernel updates that count only now and then, so it is read over all rounds).
fn window_s(analyzer: &mut PairAnalyzer, front: &[Complex32], rear: &[Complex32]) -> (f64, Option<f64>) {
    const ROUNDS: usize = 30;
    let cpu_start = on_cpu_s();
    let mut rounds_s: Vec<f64> = (0..ROUNDS)
        .map(|_| {
            let start = Instant::now();
            std::hint::black_box(analyzer.analyze(front, rear).expect("analyze"));
            start.elapsed().as_secs_f64()
        })
        .collect();
    let cpu_s = cpu_start.zip(on_cpu_s()).map(|(start, end)| (end - start) / ROUNDS as f64);
    rounds_s.sort_by(f64::total_cmp);
    (rounds_s[ROUNDS / 2], cpu_s)
}

fn main() {
    let continuous = (one_second(1, 0.01, |_| true), one_second(2, 0.003, |_| true));
    // A 20 ms pulse starting at 300 ms, 10 dB louder per bin than the carrier above.
    let rate = SAMPLE_RATE_HZ as usize;
    let pulse = |i: usize| (rate * 300 / 1000..rate * 320 / 1000).contains(&i);
    let pulsed = (one_second(3, 0.03, pulse), one_second(4, 0.01, pulse));
    let overlap50 =
        PairConfig { welch: WelchConfig { overlap: 0.5, ..WelchConfig::default() }, ..PairConfig::default() };
    let mut cases = [
        ("1s_at_2.4MSps_fft1024_hann", PairConfig::default(), continuous),
        ("1s_at_2.4MSps_fft1024_hann_overlap50_pulsed", overlap50, pulsed),
    ]
    .map(|(name, config, (front, rear))| {
        let analyzer = PairAnalyzer::new(config, SAMPLE_RATE_HZ).expect("bench config");
        (name, analyzer, front, rear)
    });
    // The pulsed case must take the gated path, or it would not time what it says.
    let gated = cases[1].1.analyze(&cases[1].2, &cases[1].3).expect("analyze");
    assert!(gated.pulse_frames.is_some(), "the pulsed bench window is not gated: {gated:?}");

    let mut criterion = Criterion::default().configure_from_args().sample_size(20);
    let mut group = criterion.benchmark_group("dual_channel_strength");
    for (name, analyzer, front, rear) in cases.iter_mut() {
        group.throughput(Throughput::Elements(2 * front.len() as u64));
        group.bench_function(*name, |b| {
            b.iter(|| {
                analyzer.analyze(std::hint::black_box(front), std::hint::black_box(rear)).expect("analyze")
            })
        });
    }
    group.finish();
    criterion.final_summary();

    for (name, analyzer, front, rear) in cases.iter_mut() {
        let (wall_s, cpu_s) = window_s(analyzer, front, rear);
        let on_cpu = cpu_s.map_or(String::new(), |cpu_s| {
            format!("; on the CPU {:.2} ms per window, real-time factor {:.0}x", cpu_s * 1e3, 1.0 / cpu_s)
        });
        println!(
            "{name}: 2 x 2.4 MS/s, 1 s windows, one core: wall clock median {:.2} ms per window, real-time \
             factor {:.0}x{on_cpu}",
            wall_s * 1e3,
            1.0 / wall_s
        );
    }
}
