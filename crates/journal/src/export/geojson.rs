//! GeoJSON (RFC 7946) of a hunt's map: the estimate, its 95% circle, the search area, the track and
//! the events, for GIS tools and phones. Positions are `[lon, lat]`, GeoJSON's order.
//!
//! Written with serde_json: a few features of fixed shape need no geometry library.

use foxhunt_core::LatLon;
use serde_json::{Value, json};

use super::map::HuntMap;

fn position(p: LatLon) -> Value {
    json!([p.lon_deg, p.lat_deg])
}

fn positions(ring: &[LatLon]) -> Value {
    Value::Array(ring.iter().map(|&p| position(p)).collect())
}

fn feature(properties: Value, geometry: Value) -> Value {
    json!({ "type": "Feature", "properties": properties, "geometry": geometry })
}

/// The map as a FeatureCollection. Features carry `name` and `kind` (`estimate`, `credible95`,
/// `claim` (the square a hunt with sub-cells claimed), `area`, `track`, `event`; with two transmitters
/// an estimate and a circle each); the estimate's
/// `details` hold the verdict and the figures behind it. A
/// track of fewer than two positions is left out (a LineString needs two).
pub fn document(map: &HuntMap) -> Value {
    let mut features = Vec::new();
    for (name, e) in map.estimates() {
        let at = map.place(e.ne);
        let details = json!({
            "verdict": e.verdict,
            "located": e.located,
            "lat_deg": at.lat_deg,
            "lon_deg": at.lon_deg,
            "radius95_m": e.radius95_m,
            "max_norm": e.max_norm,
            "claim_side_m": e.claim_side_m,
            "time_s": e.time_s,
            "sensor": map.sensor,
        });
        features.push(feature(
            json!({ "name": name, "kind": "estimate", "details": details }),
            json!({ "type": "Point", "coordinates": position(at) }),
        ));
        features.push(feature(
            json!({ "name": "95% credible circle", "kind": "credible95", "radius_m": map.region95_radius_m(e) }),
            json!({ "type": "Polygon", "coordinates": [positions(&map.region95_ring(e))] }),
        ));
        if let (Some(side_m), Some(ring)) = (e.claim_side_m, map.claim_ring(e)) {
            features.push(feature(
                json!({ "name": "claimed square", "kind": "claim", "side_m": side_m, "mass": e.max_norm }),
                json!({ "type": "Polygon", "coordinates": [positions(&ring)] }),
            ));
        }
    }
    let (lo, hi) = map.area;
    features.push(feature(
        json!({ "name": "search area", "kind": "area", "side_m": (hi.north_m - lo.north_m).max(hi.east_m - lo.east_m) }),
        json!({ "type": "Polygon", "coordinates": [positions(&map.area_ring())] }),
    ));
    let track = map.track();
    if track.len() >= 2 {
        features.push(feature(
            json!({ "name": "track", "kind": "track", "positions": track.len() }),
            json!({ "type": "LineString", "coordinates": positions(&track) }),
        ));
    }
    for event in &map.events {
        features.push(feature(
            json!({ "name": event.kind, "kind": "event", "text": event.text, "t_s": event.t_s }),
            json!({ "type": "Point", "coordinates": position(map.place(event.ne)) }),
        ));
    }
    json!({
        "type": "FeatureCollection",
        "name": map.name,
        "description": map.description,
        "features": features,
    })
}

/// The document as a file's bytes.
pub fn render(map: &HuntMap) -> Vec<u8> {
    // `{:#}`: serde_json's pretty form, for a file people open in an editor too.
    format!("{:#}\n", document(map)).into_bytes()
}
