//! WGS84 latitude/longitude ↔ the hunt's local north/east frame, through `map_3d`'s ENU conversion.
//!
//! The frame is a tangent plane at the search area's centre: `LocalFrame::new(centre, centre_ne)` maps
//! `centre` to the local point `centre_ne` (the hunt's grid has its origin at the area's south-west
//! corner, so `centre_ne` is half the area on each axis). Altitude is ignored: the hunt is planar, and
//! over a few hundred metres the ellipsoid's curvature below the tangent plane is a few millimetres.
//! It lives in core (pure arithmetic, no I/O) because the vehicle link, the journal's exports and the
//! dashboard all convert between the two frames.

use crate::geometry::Ne;
use map_3d::Ellipsoid;
use serde::{Deserialize, Serialize};

/// A WGS84 position, degrees. Read back from a file it is range-checked like [`LatLon::new`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(try_from = "UncheckedLatLon")]
pub struct LatLon {
    pub lat_deg: f64,
    pub lon_deg: f64,
}

/// A `LatLon` as a file spells it, before the range check.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct UncheckedLatLon {
    lat_deg: f64,
    lon_deg: f64,
}

impl TryFrom<UncheckedLatLon> for LatLon {
    type Error = GeodesyError;
    fn try_from(p: UncheckedLatLon) -> Result<Self, GeodesyError> {
        LatLon::new("lat_deg/lon_deg", p.lat_deg, p.lon_deg)
    }
}

/// Why a position was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeodesyError {
    #[error(
        "{what}: expected latitude in [-90, 90] and longitude in [-180, 180] degrees, got {lat_deg}, {lon_deg}"
    )]
    OutOfRange { what: &'static str, lat_deg: f64, lon_deg: f64 },
    #[error("{what}: expected LAT,LON in decimal degrees (e.g. 37.4275,-122.1697), got {text:?}")]
    Parse { what: &'static str, text: String },
}

impl LatLon {
    /// A checked position; `what` names it in the error (an option or a message field).
    pub fn new(what: &'static str, lat_deg: f64, lon_deg: f64) -> Result<Self, GeodesyError> {
        let ok = lat_deg.is_finite()
            && lon_deg.is_finite()
            && (-90.0..=90.0).contains(&lat_deg)
            && (-180.0..=180.0).contains(&lon_deg);
        if ok {
            Ok(Self { lat_deg, lon_deg })
        } else {
            Err(GeodesyError::OutOfRange { what, lat_deg, lon_deg })
        }
    }

    /// From MAVLink's integer degrees × 1e7 (GLOBAL_POSITION_INT, SET_POSITION_TARGET_GLOBAL_INT).
    pub fn from_e7(what: &'static str, lat_e7: i32, lon_e7: i32) -> Result<Self, GeodesyError> {
        Self::new(what, f64::from(lat_e7) * 1e-7, f64::from(lon_e7) * 1e-7)
    }

    /// Degrees × 1e7, rounded, as MAVLink carries them.
    pub fn to_e7(self) -> (i32, i32) {
        ((self.lat_deg * 1e7).round() as i32, (self.lon_deg * 1e7).round() as i32)
    }

    /// Parses `LAT,LON` in decimal degrees.
    pub fn parse(what: &'static str, text: &str) -> Result<Self, GeodesyError> {
        let bad = || GeodesyError::Parse { what, text: text.to_string() };
        let (lat, lon) = text.split_once(',').ok_or_else(bad)?;
        let lat: f64 = lat.trim().parse().map_err(|_| bad())?;
        let lon: f64 = lon.trim().parse().map_err(|_| bad())?;
        Self::new(what, lat, lon)
    }
}

impl std::fmt::Display for LatLon {
    /// Seven decimals: about 1 cm, MAVLink's own resolution.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.7},{:.7}", self.lat_deg, self.lon_deg)
    }
}

/// A local north/east frame tangent to the WGS84 ellipsoid at `centre`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    centre: LatLon,
    centre_ne: Ne,
}

impl LocalFrame {
    /// The frame in which `centre` lies at the local point `centre_ne`.
    pub fn new(centre: LatLon, centre_ne: Ne) -> Self {
        Self { centre, centre_ne }
    }

    pub fn centre(&self) -> LatLon {
        self.centre
    }

    /// The local point of a geodetic position.
    pub fn to_ne(&self, p: LatLon) -> Ne {
        let (east_m, north_m, _) = map_3d::geodetic2enu(
            p.lat_deg.to_radians(),
            p.lon_deg.to_radians(),
            0.0,
            self.centre.lat_deg.to_radians(),
            self.centre.lon_deg.to_radians(),
            0.0,
            Ellipsoid::WGS84,
        );
        self.centre_ne + Ne::new(north_m, east_m)
    }

    /// The geodetic position of a local point.
    pub fn to_lat_lon(&self, p: Ne) -> LatLon {
        let d = p - self.centre_ne;
        let (lat, lon, _) = map_3d::enu2geodetic(
            d.east_m,
            d.north_m,
            0.0,
            self.centre.lat_deg.to_radians(),
            self.centre.lon_deg.to_radians(),
            0.0,
            Ellipsoid::WGS84,
        );
        LatLon { lat_deg: lat.to_degrees(), lon_deg: lon.to_degrees() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stanford() -> LatLon {
        LatLon::new("test", 37.4275, -122.1697).unwrap()
    }

    #[test]
    fn centre_maps_to_its_local_point_and_back() {
        let frame = LocalFrame::new(stanford(), Ne::new(100.0, 100.0));
        let c = frame.to_ne(stanford());
        assert!((c.north_m - 100.0).abs() < 1e-6 && (c.east_m - 100.0).abs() < 1e-6, "{c:?}");
        for p in [Ne::new(0.0, 0.0), Ne::new(200.0, 200.0), Ne::new(-350.0, 820.0)] {
            // The tangent plane rises above the ellipsoid away from the centre (7 cm at 1 km); dropping
            // that height on the way back costs millimetres, far below GPS accuracy.
            let back = frame.to_ne(frame.to_lat_lon(p));
            assert!(back.distance_m(p) < 0.01, "{p:?} -> {back:?}");
        }
    }

    #[test]
    fn a_degree_of_latitude_is_about_111_km_and_north_is_north() {
        let frame = LocalFrame::new(stanford(), Ne::default());
        // WGS84 meridian arc at 37.4°: about 110.99 km per degree.
        let p = frame.to_ne(LatLon::new("test", 37.4375, -122.1697).unwrap());
        assert!((p.north_m - 1109.9).abs() < 2.0 && p.east_m.abs() < 0.05, "{p:?}");
        // A parallel degree is cos(lat) shorter: 0.01° of longitude ≈ 885 m east at 37.4°.
        let q = frame.to_ne(LatLon::new("test", 37.4275, -122.1597).unwrap());
        assert!((q.east_m - 885.2).abs() < 2.0 && q.north_m.abs() < 0.1, "{q:?}");
    }

    #[test]
    fn parse_and_range() {
        assert_eq!(
            LatLon::parse("home", " 37.5, -122.25").unwrap(),
            LatLon { lat_deg: 37.5, lon_deg: -122.25 }
        );
        assert!(matches!(LatLon::parse("home", "37.5"), Err(GeodesyError::Parse { what: "home", .. })));
        assert!(matches!(LatLon::parse("home", "91,0"), Err(GeodesyError::OutOfRange { .. })));
        assert!(LatLon::new("x", f64::NAN, 0.0).is_err());
        let e7 = stanford().to_e7();
        assert_eq!(e7, (374_275_000, -1_221_697_000));
        assert_eq!(LatLon::from_e7("x", e7.0, e7.1).unwrap().to_e7(), e7);
    }

    #[test]
    fn serialises_and_is_range_checked_when_read_back() {
        let json = serde_json::to_string(&stanford()).unwrap();
        assert_eq!(json, r#"{"lat_deg":37.4275,"lon_deg":-122.1697}"#);
        assert_eq!(serde_json::from_str::<LatLon>(&json).unwrap(), stanford());
        let e = serde_json::from_str::<LatLon>(r#"{"lat_deg":91.0,"lon_deg":0.0}"#).unwrap_err();
        assert!(e.to_string().contains("latitude in [-90, 90]"), "{e}");
        assert!(serde_json::from_str::<LatLon>(r#"{"lat_deg":1.0,"lon":0.0}"#).is_err());
    }
}
