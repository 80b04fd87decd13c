//! The hunt's result in words: the closing line. (Its map, `estimate.geojson`, is exported from the
//! journal: `foxhunt_journal::export`.)

use foxhunt_core::Verdict;

use super::flight::{End, Outcome};

/// The closing line: what the hunt concluded, honestly.
pub fn summary(outcome: &Outcome) -> String {
    let e = &outcome.estimate;
    let t = outcome.time_s;
    match outcome.end {
        End::Verdict(Verdict::Located) => format!(
            "located after {t:.0} s: {} ± {:.1} m (95%), {:.1} m N, {:.1} m E of the area's south-west corner, max-norm {:.2}",
            e.lat_lon, e.radius95_m, e.ne.north_m, e.ne.east_m, e.max_norm
        ),
        End::Verdict(Verdict::Outside) => format!(
            "not found after {t:.0} s: the belief puts the transmitter outside the search area (no location claimed)"
        ),
        End::Verdict(Verdict::Capped) => format!(
            "not localized within {t:.0} s (--max-time-s); most probable cell {} (max-norm {:.2}, not a claim)",
            e.lat_lon, e.max_norm
        ),
        End::Interrupted => format!(
            "interrupted after {t:.0} s; most probable cell {} (max-norm {:.2})",
            e.lat_lon, e.max_norm
        ),
        End::RadioFailed => format!(
            "stopped after {t:.0} s: the radio failed; most probable cell {} (max-norm {:.2}, not a claim)",
            e.lat_lon, e.max_norm
        ),
    }
}
