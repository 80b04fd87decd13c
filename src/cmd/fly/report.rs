//! The hunt's result as files and words: `estimate.geojson` (the estimate, its 95% circle and the
//! search area, for GIS tools, Google Earth and phones) and the closing line.
//!
//! GeoJSON is written with serde_json: three features with fixed shapes need no geometry library.

use anyhow::Context;
use foxhunt_core::{HuntConfig, Ne, Verdict};
use serde_json::{Value, json};

use super::flight::{End, Outcome};

/// Points on the 95% circle's polygon.
const CIRCLE_POINTS: usize = 64;

/// `[lon, lat]`, GeoJSON's order.
fn position(outcome: &Outcome, p: Ne) -> Value {
    let ll = outcome.frame.to_lat_lon(p);
    json!([ll.lon_deg, ll.lat_deg])
}

/// Writes `estimate.geojson` into the run folder: the estimate (a claim only when located), the
/// circle about it holding 95% of the belief, and the search area.
pub fn write_geojson(outcome: &Outcome, hunt: &HuntConfig) -> anyhow::Result<()> {
    let e = &outcome.estimate;
    let located = outcome.end == End::Verdict(Verdict::Located);
    let radius_m = if e.radius95_m.is_finite() { e.radius95_m } else { hunt.area_m };
    let circle: Vec<Value> = (0..=CIRCLE_POINTS)
        .map(|k| {
            let heading = 360.0 * k as f64 / CIRCLE_POINTS as f64;
            position(outcome, e.ne + Ne::unit(heading) * radius_m)
        })
        .collect();
    let (lo, hi) = (outcome.area.origin(), outcome.area.far_corner());
    let corners = [lo, Ne::new(lo.north_m, hi.east_m), hi, Ne::new(hi.north_m, lo.east_m), lo];
    let area: Vec<Value> = corners.iter().map(|&p| position(outcome, p)).collect();
    let properties = json!({
        "verdict": outcome.end.name(),
        "located": located,
        "lat_deg": e.lat_lon.lat_deg,
        "lon_deg": e.lat_lon.lon_deg,
        "radius95_m": e.radius95_m,
        "max_norm": e.max_norm,
        "time_s": outcome.time_s,
        "sensor": hunt.sensor.name(),
    });
    let doc = json!({
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": { "name": if located { "transmitter estimate" } else { "most probable cell (not a claim)" }, "kind": "estimate", "details": properties },
                "geometry": { "type": "Point", "coordinates": position(outcome, e.ne) }
            },
            {
                "type": "Feature",
                "properties": { "name": "95% credible circle", "kind": "credible95", "radius_m": e.radius95_m },
                "geometry": { "type": "Polygon", "coordinates": [circle] }
            },
            {
                "type": "Feature",
                "properties": { "name": "search area", "kind": "area", "side_m": hunt.area_m },
                "geometry": { "type": "Polygon", "coordinates": [area] }
            }
        ]
    });
    let path = outcome.run_dir.join("estimate.geojson");
    let text = serde_json::to_string_pretty(&doc)?;
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
}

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
