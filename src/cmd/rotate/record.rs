//! The turn's samples, and the rotation CSV they become: the file `foxhunt calibrate` reads
//! (`foxhunt_core::rotation`, the one reader).

use foxhunt_core::geometry::wrap_360;

/// One radio window of the turn, heard by both antennas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The window's mid-time, seconds since the radio started.
    pub t_s: f64,
    /// The aircraft's heading at that time, from the telemetry.
    pub heading_deg: f64,
    /// Bearing from the aircraft to the transmitter minus the heading.
    pub rel_bearing_deg: f64,
    pub distance_m: f64,
    /// Raw strengths as measured (no channel offset removed: calibrate fits it).
    pub front_db: f64,
    pub rear_db: f64,
    pub front_snr_db: f64,
    pub rear_snr_db: f64,
}

/// The CSV: the front block, then the rear block, row for row the same windows, so that calibrate pairs
/// them at the same instants (its `SameInstants` pairing, which cancels a transmitter's power change
/// during the turn). Bearings are wrapped into [0, 360) and written identically in both blocks; the
/// columns after the three calibrate reads (time, heading, distance, SNR) are for people and plots.
pub fn rotation_csv(samples: &[Sample]) -> String {
    let mut text = String::from("antenna,relative_bearing_deg,strength,t_s,heading_deg,distance_m,snr_db\n");
    for antenna in ["front", "rear"] {
        for s in samples {
            let (strength, snr) =
                if antenna == "front" { (s.front_db, s.front_snr_db) } else { (s.rear_db, s.rear_snr_db) };
            text.push_str(&format!(
                "{antenna},{:.3},{strength:.3},{:.3},{:.2},{:.1},{snr:.1}\n",
                // 359.9996 would print as 360.000: wrap what is written, not only what is computed.
                wrap_360((s.rel_bearing_deg * 1e3).round() / 1e3),
                s.t_s,
                s.heading_deg,
                s.distance_m,
            ));
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxhunt_antenna::fit::{Pairing, pair};

    #[test]
    fn the_csv_reads_back_through_the_rotation_reader_paired_at_the_same_instants() {
        let samples: Vec<Sample> = (0..40)
            .map(|i| {
                let b = -179.9998 + i as f64 * 9.0;
                Sample {
                    t_s: i as f64 * 0.25,
                    heading_deg: wrap_360(40.0 - b),
                    rel_bearing_deg: b,
                    distance_m: 60.0,
                    front_db: -30.0 + 6.0 * b.to_radians().cos(),
                    rear_db: -31.0 - 6.0 * b.to_radians().cos(),
                    front_snr_db: 30.0,
                    rear_snr_db: 29.0,
                }
            })
            .collect();
        let text = rotation_csv(&samples);
        let rotation = foxhunt_core::rotation::parse_csv(text.as_bytes(), "r.csv").unwrap();
        assert_eq!((rotation.front().len(), rotation.rear().len()), (40, 40));
        assert!(rotation.front().iter().all(|s| (0.0..360.0).contains(&s.rel_bearing_deg)));
        let paired = pair(&rotation);
        assert_eq!((paired.pairing, paired.samples.len()), (Pairing::SameInstants, 40));
        assert!((paired.samples[0].diff_db() + 11.0).abs() < 1e-2, "{:?}", paired.samples[0]);
    }
}
