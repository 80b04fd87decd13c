//! Calibration on the paper's two rotation files (copied into `data/paper/`), and the shipped default
//! antenna model re-derived from them.

use foxhunt_antenna::fit::{self, Pairing};
use foxhunt_antenna::{Rotation, calibrate, parse_rotation_csv};
use foxhunt_core::antenna::AntennaModel;

const STATIC_TX: &str = include_str!("../data/paper/rotation_uv5r_432MHz.csv");
const ROTATING_TX: &str = include_str!("../data/paper/rotation_uv5r_432MHz_tx_rotating.csv");
const SHIPPED_DEFAULT: &str = include_str!("../../core/data/default_antenna.toml");
/// The mistake rate the paper measured in flight (13 wrong of 179 in-cone observations), rounded as
/// the shipped model was generated with it (`--inflate-to-mu 0.0726`).
const FLIGHT_MU: f64 = 0.0726;

fn paper_files() -> [Rotation; 2] {
    [
        parse_rotation_csv(STATIC_TX.as_bytes(), "rotation_uv5r_432MHz.csv").unwrap(),
        parse_rotation_csv(ROTATING_TX.as_bytes(), "rotation_uv5r_432MHz_tx_rotating.csv").unwrap(),
    ]
}

#[test]
fn both_files_pair_at_equal_times_and_give_the_papers_cones_within_reason() {
    for rotation in paper_files() {
        let cal = calibrate(std::slice::from_ref(&rotation)).unwrap();
        let paired = &cal.paired[0];
        assert_eq!(paired.pairing, Pairing::SameInstants, "{}", rotation.source());
        assert_eq!((paired.samples.len(), paired.closing_rows_dropped), (62, 2));
        // The paper chose α = 120°, μ = 0.1 (conservatively; it measured 0.073 in flight). A rotation
        // close to the transmitter is cleaner than flight, so μ comes out lower.
        for cones in [cal.cones_observed, cal.cones_model] {
            assert!((110.0..=140.0).contains(&cones.alpha_deg), "{}: {cones:?}", rotation.source());
            assert!(cones.mu <= 0.05, "{}: {cones:?}", rotation.source());
        }
        assert!(cal.offsets_db[0].abs() < 0.5, "{:?}", cal.offsets_db);
        assert!((0.5..1.2).contains(&cal.model.sigma_db), "{}", cal.model.sigma_db);
    }
}

/// The transmitter's power changed during the second rotation: each antenna's own curve is distorted,
/// but both saw the change, so the front-minus-rear curves of the two rotations still agree.
#[test]
fn transmitter_power_change_cancels_in_the_difference() {
    let [first, second] = paper_files();
    let fit_one = |r: &Rotation| calibrate(std::slice::from_ref(r)).unwrap().model;
    let (m1, m2) = (fit_one(&first), fit_one(&second));
    let difference_rms =
        ((0..360).map(|b| (m1.mean_db(b as f64) - m2.mean_db(b as f64)).powi(2)).sum::<f64>() / 360.0).sqrt();
    // Each rotation's front readings about their own mean, compared sample by sample: both turns were
    // sampled every ~6° from 0°, so the k-th samples lie within a few degrees of each other.
    let front = |r: &Rotation| -> Vec<f64> {
        let p = fit::pair(r);
        let mean = p.samples.iter().map(|s| s.front_db).sum::<f64>() / p.samples.len() as f64;
        p.samples.iter().map(|s| s.front_db - mean).collect()
    };
    let (f1, f2) = (front(&first), front(&second));
    let front_rms = (f1.iter().zip(&f2).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / f1.len() as f64).sqrt();
    assert!(difference_rms < 1.5, "difference curves differ by {difference_rms:.2} dB rms");
    assert!(front_rms > 2.0 * difference_rms, "front {front_rms:.2} dB vs difference {difference_rms:.2} dB");
}

#[test]
fn shipped_default_model_is_the_joint_fit_of_the_paper_files() {
    let cal = calibrate(&paper_files()).unwrap();
    assert_eq!(cal.model.cos_db.len(), 6, "BIC should pick 5 harmonics for the joint fit");
    let mut refit = cal.model.clone();
    fit::inflate_sigma_to_mistake_rate(&mut refit, 120.0, FLIGHT_MU).unwrap();
    let shipped = AntennaModel::from_toml_str(SHIPPED_DEFAULT).unwrap();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + a.abs());
    assert!(close(refit.sigma_db, shipped.sigma_db), "{} vs {}", refit.sigma_db, shipped.sigma_db);
    assert!(close(refit.offset_db, shipped.offset_db));
    assert_eq!(refit.cos_db.len(), shipped.cos_db.len());
    assert_eq!(refit.sin_db.len(), shipped.sin_db.len());
    for (a, b) in refit.cos_db.iter().zip(&shipped.cos_db).chain(refit.sin_db.iter().zip(&shipped.sin_db)) {
        assert!(close(*a, *b), "{a} vs {b}");
    }
    // The inflated σ reproduces the flight mistake rate, and is near the ~5 dB issue 4 reasons with.
    assert!((fit::model_mistake_rate(&shipped, 120.0, shipped.sigma_db) - FLIGHT_MU).abs() < 1e-6);
    assert!((3.5..5.0).contains(&shipped.sigma_db), "{}", shipped.sigma_db);
    // Front is front: the curve is strongly positive ahead and negative behind.
    assert!(shipped.mean_db(0.0) > 8.0 && shipped.mean_db(180.0) < -8.0);
}
