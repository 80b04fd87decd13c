//! The NEC-2 decks `foxhunt moxon --nec` writes, run through a real NEC-2 engine (Debian's `nec2c`,
//! installed by scripts/test.sh): each must simulate, present about 50 Ω at the feed, and radiate
//! forward with a large front-to-back ratio, as a Moxon rectangle should.

use std::process::Command;

use foxhunt_antenna::{Awg, MoxonDesign};

/// (φ in degrees, total gain in dBi) of the θ = 90° rows of a nec2c report's RADIATION PATTERNS table.
fn pattern(report: &str) -> Vec<(f64, f64)> {
    report
        .lines()
        .skip_while(|l| !l.contains("RADIATION PATTERNS"))
        .filter_map(|l| {
            let fields: Vec<f64> = l.split_whitespace().take(5).filter_map(|f| f.parse().ok()).collect();
            (fields.len() == 5 && fields[0] == 90.0).then(|| (fields[1], fields[4]))
        })
        .collect()
}

/// (R, X) in ohms from the ANTENNA INPUT PARAMETERS table.
fn feed_impedance(report: &str) -> (f64, f64) {
    let row = report
        .lines()
        .skip_while(|l| !l.contains("ANTENNA INPUT PARAMETERS"))
        .find(|l| l.split_whitespace().next().is_some_and(|f| f == "1"))
        .expect("input parameter row for tag 1");
    let fields: Vec<f64> = row.split_whitespace().map(|f| f.parse().unwrap()).collect();
    (fields[6], fields[7])
}

#[test]
fn paper_antennas_simulate_as_moxons_in_nec2c() {
    if Command::new("nec2c").arg("-h").output().is_err() {
        assert!(std::env::var("CI").is_err(), "nec2c is missing on CI (scripts/test.sh installs it)");
        eprintln!("warning: nec2c not installed; skipping the NEC-2 check (apt-get install nec2c)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for freq_mhz in [217.335, 432.7, 782.0] {
        let design = MoxonDesign::new(freq_mhz, Awg::new(14).unwrap().diameter_mm(), "--awg").unwrap();
        let deck = dir.path().join(format!("moxon_{freq_mhz}.nec"));
        let out = dir.path().join(format!("moxon_{freq_mhz}.out"));
        std::fs::write(&deck, design.nec_deck()).unwrap();
        let status = Command::new("nec2c").arg("-i").arg(&deck).arg("-o").arg(&out).status().unwrap();
        assert!(status.success(), "nec2c failed on the {freq_mhz} MHz deck");
        let report = std::fs::read_to_string(&out).unwrap();
        let (r_ohm, x_ohm) = feed_impedance(&report);
        assert!(
            (40.0..65.0).contains(&r_ohm) && x_ohm.abs() < 20.0,
            "{freq_mhz} MHz: Z = {r_ohm} {x_ohm:+}j"
        );
        let gains = pattern(&report);
        assert_eq!(gains.len(), 361, "{freq_mhz} MHz: expected the full horizontal pattern");
        let gain_at = |phi: f64| gains.iter().find(|g| g.0 == phi).map_or(f64::NAN, |g| g.1);
        let peak_dbi = gains.iter().map(|g| g.1).fold(f64::NEG_INFINITY, f64::max);
        assert!(
            gain_at(0.0) >= peak_dbi - 0.05,
            "{freq_mhz} MHz: main lobe not forward (peak {peak_dbi} dBi)"
        );
        assert!(gain_at(0.0) > 5.0, "{freq_mhz} MHz: forward gain {} dBi", gain_at(0.0));
        let front_to_back_db = gain_at(0.0) - gain_at(180.0);
        assert!(front_to_back_db > 20.0, "{freq_mhz} MHz: front/back {front_to_back_db} dB");
    }
}
