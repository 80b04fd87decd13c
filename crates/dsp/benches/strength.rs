//! Dual-channel strength estimation at 2.4 MS/s per channel: criterion timing plus the real-time factor
//! (seconds of two-channel signal analysed per second of one core).

use std::f32::consts::PI;
use std::time::Instant;

use criterion::{Criterion, Throughput};
use foxhunt_dsp::{PairAnalyzer, PairConfig};
use num_complex::Complex32;
use rand::{Rng, SeedableRng, rngs::SmallRng};
use rand_distr::StandardNormal;

const SAMPLE_RATE_HZ: f64 = 2.4e6;

fn one_second(seed: u64, amplitude: f32) -> Vec<Complex32> {
    let mut rng = SmallRng::seed_from_u64(seed);
    let n = SAMPLE_RATE_HZ as usize;
    (0..n)
        .map(|i| {
            let noise = Complex32::new(rng.sample(StandardNormal), rng.sample(StandardNormal)) * 0.01;
            noise + Complex32::from_polar(amplitude, 2.0 * PI * 0.1 * i as f32)
        })
        .collect()
}

fn main() {
    let front = one_second(1, 0.01);
    let rear = one_second(2, 0.003);
    let mut analyzer = PairAnalyzer::new(PairConfig::default(), SAMPLE_RATE_HZ).expect("default config");

    let mut criterion = Criterion::default().configure_from_args().sample_size(20);
    let mut group = criterion.benchmark_group("dual_channel_strength");
    group.throughput(Throughput::Elements(2 * front.len() as u64));
    group.bench_function("1s_at_2.4MSps_fft1024_hann", |b| {
        b.iter(|| {
            analyzer.analyze(std::hint::black_box(&front), std::hint::black_box(&rear)).expect("analyze")
        })
    });
    group.finish();
    criterion.final_summary();

    // Real-time factor from a plain timing loop, so the figure is printed however criterion is invoked.
    // The median round, so a burst of other work on a shared machine does not set the figure.
    let mut rounds_s: Vec<f64> = (0..30)
        .map(|_| {
            let start = Instant::now();
            std::hint::black_box(analyzer.analyze(&front, &rear).expect("analyze"));
            start.elapsed().as_secs_f64()
        })
        .collect();
    rounds_s.sort_by(f64::total_cmp);
    let per_window_s = rounds_s[rounds_s.len() / 2];
    println!(
        "dual-channel strength, 2 x 2.4 MS/s, 1 s windows: median {:.1} ms per window, real-time factor {:.0}x \
         (one core)",
        per_window_s * 1e3,
        1.0 / per_window_s
    );
}
