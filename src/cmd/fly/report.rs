//! The hunt's result in words: the closing line. (Its map, `estimate.geojson`, is exported from the
//! journal: `foxhunt_journal::export`.)

use foxhunt_core::{Hunt, LocalFrame, NoiseEstimate, SensorKind, Verdict};

use super::flight::{End, Outcome};

/// The filter's estimate of its own sensor's noise (issue 14's model hypotheses), in words: σ, and the
/// offset and correlation where they were weighed, for the dB sensors; the mistake rate for the cone
/// model.
pub fn noise_note(n: &NoiseEstimate, sensor: SensorKind) -> String {
    let what = match sensor {
        SensorKind::Fov => format!("mistake rate {:.2}", n.mistake_rate),
        _ => {
            let mut s = format!("σ {:.1} dB", n.sd_db);
            if n.offset_sd_db > 0.0 {
                s.push_str(&format!(", residual offset {:+.1} ± {:.1} dB", n.offset_db, n.offset_sd_db));
            }
            if n.rho > 0.0 {
                s.push_str(&format!(", correlation {:.2}", n.rho));
            }
            s
        }
    };
    let what = match n.range_m {
        Some(range_m) => format!("{what}, heard half the time at about {range_m:.0} m"),
        None => what,
    };
    let what = match n.duty {
        Some(duty) => format!("{what}, on the air {:.0}% of the time", 100.0 * duty),
        None => what,
    };
    format!("the filter's noise estimate over {} hypotheses: {what}", n.hypotheses)
}

/// What the second-source check found (`HuntConfig::second_source_threshold`), when it found that
/// the readings do not fit one transmitter: where the second is, or that it was not located.
pub fn second_note(hunt: &Hunt, frame: &LocalFrame) -> Option<String> {
    let check = hunt.second_check()?;
    hunt.peeled_at()?;
    let why = format!(
        "the readings do not fit one transmitter (a second lowers their squared residuals by {:.1} over {} readings)",
        check.statistic, check.readings
    );
    // Where the second's belief peaks, as the journal's end record and estimate.geojson put it.
    let peak = hunt.belief().grid().centre(hunt.belief().argmax());
    Some(match hunt.located().get(1).map(|_| peak) {
        Some(at) => format!(
            "{why}: a second transmitter on the frequency located at {}, {:.1} m N, {:.1} m E",
            frame.to_lat_lon(at),
            at.north_m,
            at.east_m
        ),
        None => format!("{why}; a second transmitter was looked for and not located"),
    })
}

/// The closing line: what the hunt concluded, honestly (and what the filter learnt of its noise, and
/// of a second transmitter).
pub fn summary(outcome: &Outcome) -> String {
    let mut lines = vec![verdict_line(outcome)];
    lines.extend(outcome.second.clone());
    lines.extend(outcome.noise.clone());
    lines.join("\n")
}

fn verdict_line(outcome: &Outcome) -> String {
    let e = &outcome.estimate;
    let t = outcome.time_s;
    // What a claim says: the cell's share, the claimed square's, or with a claim radius the share
    // within it.
    let claim = match (e.within, e.square_side_m) {
        (Some((r, mass)), _) => format!("{mass:.2} within {r} m"),
        (None, Some(side_m)) => format!("{:.2} in the {side_m} m square about it", e.max_norm),
        (None, None) => format!("max-norm {:.2}", e.max_norm),
    };
    match outcome.end {
        End::Verdict(Verdict::Located) => format!(
            "located after {t:.0} s: {} ± {:.1} m (95%), {:.1} m N, {:.1} m E of the area's south-west corner, {claim}",
            e.lat_lon, e.radius95_m, e.ne.north_m, e.ne.east_m
        ),
        End::Verdict(Verdict::Outside) if outcome.claimed_cell => format!(
            "found outside the search area after {t:.0} s: {} ± {:.1} m (95%), {:.1} m N, {:.1} m E of the area's south-west corner, {claim}",
            e.lat_lon, e.radius95_m, e.ne.north_m, e.ne.east_m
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
