//! Observation accuracy on synthetic captures (issue 3's figures): at 10 dB SNR with the transmitter
//! inside either ±60° cone and a smooth (cardioid) pattern, z is right on >= 99% of windows; for 20 ms
//! pulses at 1 Hz, >= 95%; with no transmitter, no window is ever reported as an observation.
//!
//! "10 dB SNR" here is the carrier-to-noise ratio the louder antenna receives in the simulator's
//! reference bandwidth (2.34 kHz). The captures run at 240 kS/s with a 128-point FFT (1.9 kHz bins,
//! about the resolution of the default 1024 points at 2.4 MS/s) to keep the suite fast.

use std::sync::Arc;

use foxhunt_core::{Ne, Pose};
use foxhunt_dsp::{PairConfig, WelchConfig};
use foxhunt_sdr::sim::{Emission, GainPattern, PoseSource, Scenario, SimSource};
use foxhunt_sdr::{IqSource, Observer, ObserverConfig};
use num_complex::Complex32;
use std::time::Duration;

const RATE_HZ: f64 = 240e3;
const TX_HZ: f64 = 432.7e6;
const CENTER_HZ: f64 = TX_HZ + 50e3;

fn observer_config() -> ObserverConfig {
    let welch = WelchConfig { fft_size: 128, ..WelchConfig::default() };
    ObserverConfig { pair: PairConfig { welch, ..PairConfig::default() }, ..ObserverConfig::default() }
}

/// A scenario with the transmitter `bearing_deg` off the nose, 100 m away, the louder antenna at
/// `snr_db`.
fn scenario(bearing_deg: f64, snr_db: f64, emission: Emission, seed: u64) -> Arc<Scenario> {
    scenario_with(
        bearing_deg,
        snr_db,
        emission,
        seed,
        (GainPattern::cardioid(0.0), GainPattern::cardioid(180.0)),
    )
}

fn scenario_with(
    bearing_deg: f64,
    snr_db: f64,
    emission: Emission,
    seed: u64,
    (front, rear): (GainPattern, GainPattern),
) -> Arc<Scenario> {
    let louder_db = front.gain_db(bearing_deg).max(rear.gain_db(bearing_deg));
    Arc::new(Scenario {
        tx_pos: Ne::unit(bearing_deg) * 100.0,
        tx_freq_hz: TX_HZ,
        snr_db: snr_db - louder_db,
        emission,
        front_pattern: front,
        rear_pattern: rear,
        dc_spike_db: 10.0,
        seed,
        second: None,
    })
}

fn window(source: &mut SimSource, n: usize) -> Vec<Complex32> {
    let mut buf = vec![Complex32::default(); n];
    let mut filled = 0;
    while filled < n {
        filled += source.read(&mut buf[filled..], Duration::from_secs(1)).expect("sim read");
    }
    buf
}

/// Runs one 1 s window per trial, bearings spread evenly over both cones; returns (right, observed, trials).
fn run(trials_per_cone: usize, snr_db: f64, emission: Emission) -> (usize, usize, usize) {
    run_with(trials_per_cone, snr_db, emission, || (GainPattern::cardioid(0.0), GainPattern::cardioid(180.0)))
}

fn run_with(
    trials_per_cone: usize,
    snr_db: f64,
    emission: Emission,
    patterns: impl Fn() -> (GainPattern, GainPattern),
) -> (usize, usize, usize) {
    let still: Arc<dyn PoseSource> = Arc::new(|_t: f64| Pose::default());
    let mut observer = Observer::new(observer_config(), RATE_HZ).unwrap();
    let (mut right, mut observed, mut trials) = (0, 0, 0);
    for k in 0..trials_per_cone {
        let offset_deg = -59.0 + 118.0 * k as f64 / (trials_per_cone - 1).max(1) as f64;
        for (cone_deg, expected_z) in [(0.0, true), (180.0, false)] {
            let bearing = cone_deg + offset_deg;
            let s =
                scenario_with(bearing, snr_db, emission, 1000 + 2 * k as u64 + expected_z as u64, patterns());
            let (mut front, mut rear) = s.pair(still.clone(), RATE_HZ, CENTER_HZ, 0.0);
            let n = RATE_HZ as usize;
            let (f, r) = (window(&mut front, n), window(&mut rear, n));
            let record = observer.observe(0.0, &f, &r).unwrap();
            trials += 1;
            if let Some(z) = record.z {
                observed += 1;
                if z == expected_z {
                    right += 1;
                }
            }
        }
    }
    (right, observed, trials)
}

#[test]
fn continuous_carrier_at_10_db_gives_the_right_z_on_99_percent_of_windows() {
    let (right, observed, trials) = run(100, 10.0, Emission::Continuous);
    eprintln!("continuous 10 dB: {right}/{trials} right, {observed} observed");
    assert!(right as f64 >= 0.99 * trials as f64, "{right}/{trials} right ({observed} observed)");
}

#[test]
fn pulsed_collar_at_10_db_gives_the_right_z_on_95_percent_of_windows() {
    let pulses = Emission::Pulsed { pulse_s: 0.02, period_s: 1.0, phase_s: 0.4 };
    let (right, observed, trials) = run(50, 10.0, pulses);
    eprintln!("pulsed 10 dB: {right}/{trials} right, {observed} observed");
    assert!(right as f64 >= 0.95 * trials as f64, "{right}/{trials} right ({observed} observed)");
}

#[test]
fn noise_alone_is_never_an_observation() {
    let (_, observed, trials) = run(25, 10.0, Emission::Off);
    assert_eq!(observed, 0, "{observed} of {trials} noise-only windows reported as observations");
    // The same through the pulse path: a pulse too weak to find must not become an observation either.
    let faint = Emission::Pulsed { pulse_s: 0.02, period_s: 1.0, phase_s: 0.4 };
    let (_, observed, trials) = run(25, -15.0, faint);
    assert_eq!(observed, 0, "{observed} of {trials} windows with a -15 dB pulse reported as observations");
}

#[test]
fn a_marginal_pulse_is_never_observed_wrongly() {
    // At 8 dB the SNR margin drops some windows (docs/radio.md: 79 of 100); those it keeps are right.
    // The count is asserted too, so "all right" cannot pass on no observations at all.
    let pulses = Emission::Pulsed { pulse_s: 0.02, period_s: 1.0, phase_s: 0.4 };
    let (right, observed, trials) = run(25, 8.0, pulses);
    eprintln!("pulsed 8 dB: {right}/{observed} observed right, of {trials}");
    assert!(observed >= trials / 2, "{observed} of {trials} observed");
    assert_eq!(right, observed, "every observation made at 8 dB is right");
}

#[test]
fn a_dongle_gain_offset_is_removed_by_the_calibrated_offset() {
    // The rear dongle reads 12 dB hot; uncalibrated, a transmitter 60° off the nose (9.3 dB louder in
    // front) looks behind.
    let still: Arc<dyn PoseSource> = Arc::new(|_t: f64| Pose::default());
    let s = scenario(60.0, 20.0, Emission::Continuous, 5);
    let n = RATE_HZ as usize / 2;
    let (mut front, mut rear) = s.pair(still, RATE_HZ, CENTER_HZ, 12.0);
    let (f, r) = (window(&mut front, n), window(&mut rear, n));
    let raw = Observer::new(observer_config(), RATE_HZ).unwrap().observe(0.0, &f, &r).unwrap();
    assert_eq!(raw.z, Some(false));
    // The offset is front minus rear: a rear dongle 12 dB hot is an offset of -12 dB.
    let calibrated = ObserverConfig { channel_offset_db: -12.0, ..observer_config() };
    let corrected = Observer::new(calibrated, RATE_HZ).unwrap().observe(0.0, &f, &r).unwrap();
    assert_eq!(corrected.z, Some(true));
    assert_eq!((corrected.front_db, corrected.rear_db), (raw.front_db, raw.rear_db), "raw strengths kept");
    let shift_db = corrected.diff_db.unwrap() - raw.diff_db.unwrap();
    assert!((shift_db - 12.0).abs() < 1e-9, "{shift_db}");
}

#[test]
fn bursty_phone_power_changes_hit_both_channels_alike() {
    // A new level every 10 ms, up to 20 dB down: both channels are analysed on the same frames, so the
    // comparison holds although the power moves much faster than the window.
    let bursty = Emission::Bursty { block_s: 0.01, depth_db: 20.0 };
    let (right, observed, trials) = run(25, 15.0, bursty);
    eprintln!("bursty 15 dB: {right}/{trials} right, {observed} observed");
    assert!(right as f64 >= 0.98 * trials as f64, "{right}/{trials} right ({observed} observed)");
}

#[test]
fn the_papers_measured_patterns_give_mostly_right_z_inside_the_cones() {
    // The UV-5R rotation data, each antenna normalised to its own peak. Unlike the cardioid it has
    // lobes and a near-tie at the cone edge (237°), the kind of antenna error the paper's μ stands for.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../antenna/data/paper/rotation_uv5r_432MHz.csv");
    let patterns =
        || GainPattern::from_rotation_csv(std::path::Path::new(path)).expect("paper rotation data");
    let (right, observed, trials) = run_with(30, 10.0, Emission::Continuous, patterns);
    eprintln!("paper pattern 10 dB: {right}/{trials} right, {observed} observed");
    assert!(right as f64 >= 0.9 * trials as f64, "{right}/{trials} right ({observed} observed)");
}
