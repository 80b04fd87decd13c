//! The thermal noise of the front-minus-rear difference, derived in `foxhunt_core::snr`, checked
//! against the synthetic radio: a still transmitter 45° off the nose, cardioid antennas (the rear one
//! about 15 dB down), many short windows, the spread of the observer's difference against the
//! deviation it reports, and its mean against the patterns' true difference.
//!
//! Captures at 240 kS/s with a 128-point FFT (as `observer_accuracy`), 0.1 s windows: K = 187
//! segments, so the noise shows at SNRs a hunt meets.

use std::sync::Arc;
use std::time::Duration;

use foxhunt_core::{Ne, Pose};
use foxhunt_dsp::{PairConfig, PulseGating, WelchConfig};
use foxhunt_sdr::sim::{Emission, GainPattern, PoseSource, Scenario};
use foxhunt_sdr::{IqSource, Observer, ObserverConfig};
use num_complex::Complex32;

const RATE_HZ: f64 = 240e3;
const TX_HZ: f64 = 432.7e6;
const CENTER_HZ: f64 = TX_HZ + 50e3;
const BEARING_DEG: f64 = 45.0;
const WINDOW: usize = 24_000;

struct Spread {
    mean_db: f64,
    sd_db: f64,
    /// The mean of the deviation the observer reported, and of the raw (uncorrected) difference.
    reported_sd_db: f64,
    raw_mean_db: f64,
    windows: usize,
}

/// `windows` windows of a transmitter whose louder channel stands `snr_db` above the noise.
fn spread(snr_db: f64, windows: usize, seed: u64) -> Spread {
    let (front, rear) = (GainPattern::cardioid(0.0), GainPattern::cardioid(180.0));
    let louder_db = front.gain_db(BEARING_DEG).max(rear.gain_db(BEARING_DEG));
    let scenario = Arc::new(Scenario {
        tx_pos: Ne::unit(BEARING_DEG) * 100.0,
        tx_freq_hz: TX_HZ,
        snr_db: snr_db - louder_db,
        emission: Emission::Continuous,
        front_pattern: front,
        rear_pattern: rear,
        dc_spike_db: 10.0,
        seed,
        second: None,
    });
    let still: Arc<dyn PoseSource> = Arc::new(|_t: f64| Pose::default());
    let (mut f, mut r) = scenario.pair(still, RATE_HZ, CENTER_HZ, 0.0);
    // A continuous carrier: the whole window is averaged, K fixed.
    let pair = PairConfig {
        welch: WelchConfig { fft_size: 128, ..WelchConfig::default() },
        gating: PulseGating::Off,
        ..PairConfig::default()
    };
    let config = ObserverConfig { pair, snr_margin_db: 0.0, ..ObserverConfig::default() };
    let mut observer = Observer::new(config, RATE_HZ).unwrap();
    let (mut diffs, mut reported, mut raw) = (Vec::new(), 0.0, 0.0);
    for k in 0..windows {
        let (front, rear) = (read(&mut f), read(&mut r));
        let record = observer.observe(k as f64 * 0.1, &front, &rear).unwrap();
        let strength = record.strength.unwrap();
        assert_eq!(strength.segments_averaged, WINDOW / 128);
        diffs.push(record.diff_db.unwrap());
        reported += record.noise_sd_db.unwrap();
        raw += f64::from(record.front_db.unwrap() - record.rear_db.unwrap());
    }
    let n = diffs.len() as f64;
    let mean_db = diffs.iter().sum::<f64>() / n;
    let sd_db = (diffs.iter().map(|d| (d - mean_db).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    Spread { mean_db, sd_db, reported_sd_db: reported / n, raw_mean_db: raw / n, windows }
}

impl std::fmt::Display for Spread {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let truth = true_difference_db();
        write!(
            f,
            "mean {:.3} dB (truth {truth:.3}, raw {:.3}), sd {:.3} dB, reported {:.3} dB, {} windows",
            self.mean_db, self.raw_mean_db, self.sd_db, self.reported_sd_db, self.windows
        )
    }
}

fn read(source: &mut impl IqSource) -> Vec<Complex32> {
    let mut buf = vec![Complex32::default(); WINDOW];
    let mut filled = 0;
    while filled < WINDOW {
        filled += source.read(&mut buf[filled..], Duration::from_secs(1)).expect("sim read");
    }
    buf
}

fn true_difference_db() -> f64 {
    GainPattern::cardioid(0.0).gain_db(BEARING_DEG) - GainPattern::cardioid(180.0).gain_db(BEARING_DEG)
}

#[test]
fn a_weak_channel_s_noise_is_what_the_observer_reports_and_its_mean_is_not_squeezed() {
    // The louder channel at 12 dB, the rear about 3 dB under its noise: the derivation gives about
    // 1 dB of deviation, and the raw strengths (carrier plus noise) squeeze the difference by ~5 dB.
    let s = spread(12.0, 300, 11);
    let truth = true_difference_db();
    eprintln!("12 dB: {s}");
    assert!(s.reported_sd_db > 0.5, "{}", s.reported_sd_db);
    // The sample deviation of 300 windows has a relative standard error of 1/√(2·299) = 4%: within
    // 12% of the reported one is three of them.
    assert!((s.sd_db / s.reported_sd_db - 1.0).abs() < 0.12, "{s}");
    // The mean within 3 standard errors plus 0.3 dB (the delta method's second-order bias).
    let se = s.sd_db / (s.windows as f64).sqrt();
    assert!((s.mean_db - truth).abs() < 3.0 * se + 0.3, "mean {} vs {truth}", s.mean_db);
    assert!(truth - s.raw_mean_db > 3.0, "the raw difference {} is squeezed from {truth}", s.raw_mean_db);
}

#[test]
fn a_strong_signal_s_difference_is_the_raw_one_with_little_noise() {
    let s = spread(35.0, 60, 12);
    let truth = true_difference_db();
    eprintln!("35 dB: {s}");
    assert!(s.reported_sd_db < 0.2 && s.sd_db < 0.2, "{s}");
    assert!((s.mean_db - truth).abs() < 0.2 && (s.raw_mean_db - truth).abs() < 0.5);
    // The 12 dB case's deviation is several times this one: it grows as the SNR falls.
    assert!(spread(12.0, 60, 13).sd_db > 4.0 * s.sd_db);
}
