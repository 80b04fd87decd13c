//! The sign convention end to end (issue 8): the synthetic antennas of `sdr::sim`, with the rear dongle
//! reading 3 dB low, turn in place near a transmitter; the rotation is calibrated by the same code as
//! `foxhunt calibrate` (rotation CSV, `foxhunt_antenna::calibrate`); then the same geometry is observed
//! from fixed poses through the `Observer` with the fitted channel offset, each record converted by
//! `RadioRecord::to_observation`, and the soft likelihood over bearings must peak at the true bearing.
//!
//! Convention under test: d = front_db − rear_db − offset_db, positive when the front antenna is
//! louder, d ~ N(m(b), σ²) with b = bearing to the transmitter − heading. A rear dongle 3 dB low is an
//! offset of +3 dB.

use std::sync::Arc;
use std::time::Duration;

use foxhunt_antenna::{Calibration, calibrate, parse_rotation_csv};
use foxhunt_core::antenna::AntennaModel;
use foxhunt_core::geometry::wrap_180;
use foxhunt_core::sensor::{Pattern, SoftSensor};
use foxhunt_core::{Ne, Observation, Pose, SensorModel};
use foxhunt_dsp::{PairConfig, WelchConfig};
use foxhunt_sdr::observer::corrected_db;
use foxhunt_sdr::sim::{Emission, GainPattern, PoseSource, Scenario, SimSource, Turning};
use foxhunt_sdr::{Complex32, IqSource, Observer, ObserverConfig, RadioRecord};

/// 240 kS/s with a 128-point FFT: the resolution of the default 1024 points at 2.4 MS/s, ten times
/// fewer samples.
const RATE_HZ: f64 = 240e3;
const TX_HZ: f64 = 432.7e6;
const CENTER_HZ: f64 = TX_HZ + 50e3;
const WINDOW_S: f64 = 0.1;
/// The rear dongle reads this much low (its gain, dB), so front − rear gains +3 dB by itself.
const REAR_GAIN_DB: f64 = -3.0;
/// The antennas point 20° right of the nose (and 200°): a pattern that is not symmetric about the
/// heading, so a left/right mix-up would show as well as a front/back one.
const BORESIGHT_DEG: f64 = 20.0;
/// Where the transmitter is seen from the vehicle, degrees east of north, 100 m away.
const TX_BEARING_DEG: f64 = 40.0;

fn scenario() -> Arc<Scenario> {
    Arc::new(Scenario {
        tx_pos: Ne::unit(TX_BEARING_DEG) * 100.0,
        tx_freq_hz: TX_HZ,
        snr_db: 30.0,
        emission: Emission::Continuous,
        front_pattern: GainPattern::cardioid(BORESIGHT_DEG),
        rear_pattern: GainPattern::cardioid(BORESIGHT_DEG + 180.0),
        dc_spike_db: 10.0,
        seed: 8,
        second: None,
    })
}

fn observer(channel_offset_db: f64) -> Observer {
    let welch = WelchConfig { fft_size: 128, ..WelchConfig::default() };
    let config = ObserverConfig {
        pair: PairConfig { welch, ..PairConfig::default() },
        channel_offset_db,
        ..Default::default()
    };
    Observer::new(config, RATE_HZ).expect("observer settings")
}

fn read_window(source: &mut SimSource) -> Vec<Complex32> {
    let mut buf = vec![Complex32::default(); (WINDOW_S * RATE_HZ) as usize];
    let mut filled = 0;
    while filled < buf.len() {
        filled += source.read(&mut buf[filled..], Duration::from_secs(1)).expect("sim read");
    }
    buf
}

/// `windows` consecutive records of the vehicle moving as `pose` says, with the given offset.
fn records(pose: Arc<dyn PoseSource>, windows: usize, channel_offset_db: f64) -> Vec<RadioRecord> {
    let (mut front, mut rear) = scenario().pair(pose, RATE_HZ, CENTER_HZ, REAR_GAIN_DB);
    let mut observer = observer(channel_offset_db);
    (0..windows)
        .map(|k| {
            let (f, r) = (read_window(&mut front), read_window(&mut rear));
            observer.observe(k as f64 * WINDOW_S, &f, &r).expect("window analysed")
        })
        .collect()
}

/// One turn in place at 36°/s, recorded raw (no offset) and calibrated from its rotation CSV.
fn calibrate_on_a_rotation() -> Calibration {
    let turning = Turning { pose: Pose::new(Ne::default(), 0.0), rate_deg_s: 36.0 };
    let windows = (360.0 / turning.rate_deg_s / WINDOW_S).round() as usize;
    let records = records(Arc::new(turning), windows, 0.0);
    let mut csv = String::from("antenna,relative_bearing_deg,strength\n");
    let mut rear_rows = String::new();
    for record in &records {
        assert!(record.reason.is_none(), "every rotation window is usable: {record:?}");
        // The bearing at mid-window, as the calibration needs it.
        let pose = turning.pose_at(record.t_s + WINDOW_S / 2.0);
        let b = pose.relative_bearing_deg(scenario().tx_pos);
        // Each strength less its noise floor, as `foxhunt rotate` records them.
        let strength = record.strength.as_ref().expect("measured");
        let k = strength.segments_averaged;
        let (front, rear) = (corrected_db(&strength.front, k), corrected_db(&strength.rear, k));
        csv.push_str(&format!("front,{b},{front}\n"));
        rear_rows.push_str(&format!("rear,{b},{rear}\n"));
    }
    csv.push_str(&rear_rows);
    let rotation = parse_rotation_csv(csv.as_bytes(), "synthetic rotation").expect("rotation CSV");
    assert_eq!(rotation.front().len(), windows);
    calibrate(&[rotation]).expect("calibration")
}

/// The poses of the observation phase: the vehicle at the origin, turned so that the transmitter is at
/// these relative bearings.
const RELATIVE_BEARINGS_DEG: [f64; 4] = [0.0, 60.0, 150.0, 250.0];
const WINDOWS_PER_POSE: usize = 4;

fn heading_for(rel_bearing_deg: f64) -> f64 {
    TX_BEARING_DEG - rel_bearing_deg
}

/// The soft readings (`Observation::Soft`) of each pose, observed with `channel_offset_db`.
fn soft_readings(sensor: &SensorModel, channel_offset_db: f64) -> Vec<Vec<f64>> {
    RELATIVE_BEARINGS_DEG
        .iter()
        .map(|&b| {
            let still = Turning { pose: Pose::new(Ne::default(), heading_for(b)), rate_deg_s: 0.0 };
            records(Arc::new(still), WINDOWS_PER_POSE, channel_offset_db)
                .iter()
                .map(|record| match record.to_observation(sensor) {
                    Some(Observation::Soft { diff_db, .. }) => diff_db,
                    other => panic!("pose at {b}°: expected a soft reading, got {other:?} from {record:?}"),
                })
                .collect()
        })
        .collect()
}

/// log N(d; m(b), σ²) summed over readings, up to a constant.
fn log_likelihood(pattern: &Pattern, readings: &[f64], rel_bearing_deg: f64) -> f64 {
    let m = pattern.mean_db(rel_bearing_deg);
    let var = pattern.sd_db() * pattern.sd_db();
    readings.iter().map(|d| -0.5 * (d - m) * (d - m) / var).sum()
}

/// The bearing in [0, 360) on a 0.1° grid where `f` is largest, and that largest value.
fn argmax_deg(f: impl Fn(f64) -> f64) -> (f64, f64) {
    (0..3600)
        .map(|k| k as f64 * 0.1)
        .map(|bearing| (bearing, f(bearing)))
        .fold((f64::NAN, f64::NEG_INFINITY), |best, (b, v)| if v > best.1 { (b, v) } else { best })
}

/// The absolute bearing where all poses' readings together are likeliest.
fn combined_peak_deg(pattern: &Pattern, readings: &[Vec<f64>]) -> f64 {
    argmax_deg(|bearing_deg| {
        RELATIVE_BEARINGS_DEG
            .iter()
            .zip(readings)
            .map(|(&b, r)| log_likelihood(pattern, r, bearing_deg - heading_for(b)))
            .sum()
    })
    .0
}

/// The relative bearing where the fitted m(b) is largest, in (-180, 180].
fn fitted_peak_deg(model: &AntennaModel) -> f64 {
    wrap_180(argmax_deg(|b| model.mean_db(b)).0)
}

#[test]
fn calibrate_on_a_rotation_then_the_soft_likelihood_peaks_at_the_true_bearing() {
    let calibration = calibrate_on_a_rotation();
    let model = &calibration.model;
    eprintln!(
        "fitted offset {:+.3} dB (rear dongle {REAR_GAIN_DB:+} dB), σ {:.2} dB, {} harmonics, m(b) peaks at {:+.1}°",
        model.offset_db,
        model.sigma_db,
        model.cos_db.len() - 1,
        fitted_peak_deg(model)
    );
    // The offset is front minus rear: a rear dongle 3 dB low is +3 dB.
    assert!((model.offset_db - (-REAR_GAIN_DB)).abs() < 0.5, "fitted offset {} dB", model.offset_db);
    // The fitted curve is largest where the front antenna points: the sim, the rotation's bearings and
    // the fit agree on which way bearings turn.
    assert!(
        (fitted_peak_deg(model) - BORESIGHT_DEG).abs() < 5.0,
        "m(b) peaks at {}°",
        fitted_peak_deg(model)
    );

    let pattern = Pattern::new(model, None).expect("fitted model is valid");
    let sensor = SensorModel::Soft(SoftSensor::new(pattern.clone()));
    let readings = soft_readings(&sensor, model.offset_db);
    for (&b, r) in RELATIVE_BEARINGS_DEG.iter().zip(&readings) {
        assert_eq!(r.len(), WINDOWS_PER_POSE);
        let at_truth = log_likelihood(&pattern, r, b);
        let (peak, best) = argmax_deg(|bearing| log_likelihood(&pattern, r, bearing));
        let behind = log_likelihood(&pattern, r, b + 180.0);
        eprintln!(
            "transmitter at {b:5.1}° relative: d = {:+.2} dB (m = {:+.2}), likelihood peaks at {peak:5.1}°; \
             log L at truth {at_truth:.1}, at the peak {best:.1}, at truth + 180° {behind:.0}",
            r.iter().sum::<f64>() / r.len() as f64,
            pattern.mean_db(b),
        );
        // One reading cannot tell the true bearing from its mirror image about the antennas' axis
        // (same m(b) on the other side); the likelihood peaks at one of the two, and the bearing behind
        // the truth is far less likely.
        let mirror = 2.0 * BORESIGHT_DEG - b;
        let off_deg = wrap_180(peak - b).abs().min(wrap_180(peak - mirror).abs());
        assert!(off_deg <= 3.0, "{b}°: likelihood peaks at {peak}°, {off_deg}° from the truth or its mirror");
        assert!(at_truth - behind > 20.0, "{b}°: truth {at_truth} vs behind {behind}");
    }
    // All poses together leave one bearing: the true one.
    let peak_deg = combined_peak_deg(&pattern, &readings);
    eprintln!("combined likelihood peaks at {peak_deg:.1}°, transmitter at {TX_BEARING_DEG}°");
    assert!(wrap_180(peak_deg - TX_BEARING_DEG).abs() <= 3.0, "peak at {peak_deg}°");

    // Observed with the offset's sign flipped (added instead of subtracted), the readings are 6 dB off
    // the model and far less likely at the truth: the test tells the convention from its mirror.
    let flipped = soft_readings(&sensor, -model.offset_db);
    let flipped_peak_deg = combined_peak_deg(&pattern, &flipped);
    let at_truth = |r: &[Vec<f64>]| -> f64 {
        RELATIVE_BEARINGS_DEG.iter().zip(r).map(|(&b, r)| log_likelihood(&pattern, r, b)).sum()
    };
    eprintln!(
        "offset sign flipped: peak at {flipped_peak_deg:.1}°, log L at truth {:.1} instead of {:.1}",
        at_truth(&flipped),
        at_truth(&readings)
    );
    assert!(
        at_truth(&readings) - at_truth(&flipped) > 20.0,
        "a flipped offset must cost likelihood at the truth"
    );
}

#[test]
fn the_bit_follows_the_corrected_difference() {
    // Seen through the 3 dB rear deficit, a transmitter at 115° relative (95° off the front
    // boresight, where the rear antenna is about 1.5 dB louder) reads front-louder raw, rear-louder
    // once the offset is removed; the bit follows the corrected difference and feeds the FOV sensor.
    let still = Turning { pose: Pose::new(Ne::default(), heading_for(115.0)), rate_deg_s: 0.0 };
    let fov = SensorModel::Fov(foxhunt_core::sensor::FovSensor::new(120.0, 0.1).expect("fov sensor"));
    for (offset_db, front_louder) in [(0.0, true), (-REAR_GAIN_DB, false)] {
        for record in records(Arc::new(still), 2, offset_db) {
            let d = record.diff_db.expect("measured");
            let strength = record.strength.as_ref().expect("measured");
            let k = strength.segments_averaged;
            let corrected = corrected_db(&strength.front, k) - corrected_db(&strength.rear, k);
            assert!((d - (corrected - offset_db)).abs() < 1e-9, "{record:?}");
            // Both channels well above their floors: the correction is small against the raw.
            let raw =
                f64::from(record.front_db.expect("measured")) - f64::from(record.rear_db.expect("measured"));
            assert!((corrected - raw).abs() < 0.5, "{record:?}");
            assert_eq!(record.z, Some(front_louder), "offset {offset_db}: {record:?}");
            assert_eq!(record.to_observation(&fov), Some(Observation::Fov { front_louder }));
        }
    }
}
