//! Golden belief sequences: one per sensor (the FOV bit, the soft difference, the instantaneous
//! bearing) over a fixed 20-tick trajectory with fixed observations, through `Hunt::step`, pinned
//! cell by cell to a relative 1e-12 against CSV files checked in beside this test. The other tests
//! compare fast paths with brute-force ones; a likelihood bug both share would pass them, but not
//! this.
//!
//! The observations are computed, not drawn, so the fixtures depend on no random-number stream:
//! the FOV bit is "the transmitter is ahead" with two ticks flipped, the difference is the model's
//! m(b) plus a fixed ripple, the bearing is the true one plus a fixed ripple. The antenna model is
//! written out here (the shipped default when the fixtures were made), so a new default does not
//! move them.
//!
//! A deliberate change of the model's maths changes the fixtures: check the change, then
//! regenerate them with
//!
//! ```text
//! FOXHUNT_REGENERATE_GOLDEN=1 cargo test -p foxhunt-core --test golden
//! ```
//!
//! and commit the new CSV files with the change that explains them.

use std::path::PathBuf;

use foxhunt_core::antenna::AntennaModel;
use foxhunt_core::{Hunt, HuntConfig, Ne, Observation, Pose, SensorKind};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const TICKS: usize = 20;
const TARGET: Ne = Ne::new(62.0, 151.0);
/// Relative tolerance of every cell's mass.
const TOLERANCE: f64 = 1e-12;

fn model() -> AntennaModel {
    AntennaModel {
        sigma_db: 4.164245884851917,
        offset_db: -0.14536091587421968,
        cos_db: vec![
            0.0,
            9.474438332656936,
            0.7351473200212698,
            1.2781017502739962,
            -0.49741194084024476,
            -0.33440333496641056,
        ],
        sin_db: vec![
            0.0,
            -0.6287244476327623,
            2.6829047395217875,
            1.723539341871061,
            -0.7912604101684944,
            0.2044369435699852,
        ],
        calibrated_utc: None,
    }
}

/// The paper's 200 m area in 20 m cells (100 cells, so the fixtures stay small), never localized
/// or capped within the 20 ticks.
fn config(sensor: SensorKind) -> HuntConfig {
    HuntConfig {
        sensor,
        area_m: 200.0,
        cell_m: 20.0,
        threshold: 1.0,
        antenna_model: Some(model()),
        ..HuntConfig::default()
    }
}

/// Tick `k`'s pose: a loop about the area's centre, turning as it goes.
fn pose(k: usize) -> Pose {
    let a = 0.4 * k as f64;
    Pose::new(Ne::new(100.0 + 35.0 * a.cos(), 100.0 + 35.0 * a.sin()), (37.0 * k as f64) % 360.0)
}

/// Tick `k`'s observation for `sensor`, from the geometry alone.
fn observation(sensor: SensorKind, k: usize, pose: &Pose) -> Observation {
    let rel_deg = pose.relative_bearing_deg(TARGET);
    let ripple = (2.3 * k as f64).sin();
    match sensor {
        SensorKind::Fov => {
            let ahead = rel_deg.to_radians().cos() > 0.0;
            Observation::Fov { front_louder: ahead != (k == 5 || k == 13) }
        }
        SensorKind::Soft => Observation::soft(model().mean_db(rel_deg) + 4.0 * ripple),
        _ => Observation::Bearing { bearing_deg: pose.pos.bearing_deg_to(TARGET) + 6.0 * ripple },
    }
}

/// `tick,cell,mass` for every cell after every tick.
fn sequence(sensor: SensorKind) -> Vec<(usize, usize, f64)> {
    let mut hunt = Hunt::new(&config(sensor)).expect("the fixture's configuration is valid");
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut rows = Vec::new();
    for k in 0..TICKS {
        let p = pose(k);
        let obs = observation(sensor, k, &p);
        let step = hunt.step(k as f64 + 1.0, &p, Some(&obs), &mut rng);
        assert_eq!(step.refused, None, "{sensor:?} tick {k}: {obs}");
        assert_eq!(step.verdict, None, "{sensor:?} tick {k}: the fixture must run all {TICKS} ticks");
        rows.extend(hunt.belief().mass().iter().enumerate().map(|(cell, &m)| (k, cell, m)));
    }
    rows
}

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(format!("{name}.csv"))
}

fn check(sensor: SensorKind, name: &str) {
    let rows = sequence(sensor);
    let path = fixture(name);
    if std::env::var_os("FOXHUNT_REGENERATE_GOLDEN").is_some() {
        let mut w = csv::Writer::from_path(&path).unwrap();
        w.write_record(["tick", "cell", "mass"]).unwrap();
        for (k, cell, m) in &rows {
            // `{:?}` is the shortest text that reads back to the same f64.
            w.write_record([k.to_string(), cell.to_string(), format!("{m:?}")]).unwrap();
        }
        w.flush().unwrap();
        eprintln!("regenerated {}", path.display());
    }
    let mut r = csv::Reader::from_path(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (regenerate as this file's doc says)", path.display()));
    let pinned: Vec<(usize, usize, f64)> = r.deserialize().map(|row| row.unwrap()).collect();
    assert_eq!(pinned.len(), rows.len(), "{}: {TICKS} ticks × 100 cells", path.display());
    assert_eq!(rows.len(), TICKS * 100);
    for (&(k, cell, m), &(pk, pcell, pm)) in rows.iter().zip(&pinned) {
        assert_eq!((k, cell), (pk, pcell), "{}: rows out of order", path.display());
        let scale = m.abs().max(pm.abs());
        assert!(
            (m - pm).abs() <= TOLERANCE * scale,
            "{name}: tick {k} cell {cell}: mass {m:e}, pinned {pm:e} (relative {:e})",
            (m - pm).abs() / scale
        );
    }
    // The sequence is one worth pinning: the belief moved, and towards the transmitter.
    let last = &rows[(TICKS - 1) * 100..];
    let best = last.iter().max_by(|a, b| a.2.total_cmp(&b.2)).unwrap();
    let grid = foxhunt_core::Grid::square(200.0, 20.0).unwrap();
    assert!(best.2 > 0.05, "{name}: max-norm {} after {TICKS} ticks", best.2);
    assert!(grid.centre(best.1).distance_m(TARGET) < 60.0, "{name}: best cell {}", best.1);
}

#[test]
fn fov_belief_sequence_is_pinned() {
    check(SensorKind::Fov, "fov");
}

#[test]
fn soft_belief_sequence_is_pinned() {
    check(SensorKind::Soft, "soft");
}

#[test]
fn bearing_belief_sequence_is_pinned() {
    check(SensorKind::Ib, "bearing");
}
