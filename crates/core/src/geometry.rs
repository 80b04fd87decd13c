//! Planar geometry in a local tangent frame: metres north and east of an origin, headings and
//! bearings in degrees east of north.

use serde::{Deserialize, Serialize};

/// A point in the local frame, metres north and east of the origin.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Ne {
    pub north_m: f64,
    pub east_m: f64,
}

impl Ne {
    pub const fn new(north_m: f64, east_m: f64) -> Self {
        Self { north_m, east_m }
    }

    /// Unit vector pointing along `heading_deg` (degrees east of north).
    pub fn unit(heading_deg: f64) -> Self {
        let (sin, cos) = heading_deg.to_radians().sin_cos();
        Self { north_m: cos, east_m: sin }
    }

    pub fn dot(self, other: Ne) -> f64 {
        self.north_m * other.north_m + self.east_m * other.east_m
    }

    pub fn norm_m(self) -> f64 {
        self.north_m.hypot(self.east_m)
    }

    pub fn distance_m(self, other: Ne) -> f64 {
        (other - self).norm_m()
    }

    /// Bearing from `self` to `to`, degrees east of north in [0, 360). A zero offset has bearing 0.
    pub fn bearing_deg_to(self, to: Ne) -> f64 {
        let d = to - self;
        wrap_360(d.east_m.atan2(d.north_m).to_degrees())
    }
}

impl std::ops::Add for Ne {
    type Output = Ne;
    fn add(self, rhs: Ne) -> Ne {
        Ne::new(self.north_m + rhs.north_m, self.east_m + rhs.east_m)
    }
}

impl std::ops::Sub for Ne {
    type Output = Ne;
    fn sub(self, rhs: Ne) -> Ne {
        Ne::new(self.north_m - rhs.north_m, self.east_m - rhs.east_m)
    }
}

impl std::ops::Mul<f64> for Ne {
    type Output = Ne;
    fn mul(self, k: f64) -> Ne {
        Ne::new(self.north_m * k, self.east_m * k)
    }
}

/// Where the vehicle is and which way its front antenna points.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    pub pos: Ne,
    /// Heading of the front antenna, degrees east of north in [0, 360).
    pub heading_deg: f64,
}

impl Pose {
    pub fn new(pos: Ne, heading_deg: f64) -> Self {
        Self { pos, heading_deg: wrap_360(heading_deg) }
    }

    /// Bearing of `target` relative to the heading, degrees in (-180, 180].
    pub fn relative_bearing_deg(&self, target: Ne) -> f64 {
        wrap_180(self.pos.bearing_deg_to(target) - self.heading_deg)
    }
}

/// Wraps an angle into [0, 360).
pub fn wrap_360(deg: f64) -> f64 {
    let w = deg.rem_euclid(360.0);
    // rem_euclid can return 360.0 for tiny negative inputs because of rounding.
    if w >= 360.0 { 0.0 } else { w }
}

/// Wraps an angle into (-180, 180].
pub fn wrap_180(deg: f64) -> f64 {
    let w = wrap_360(deg);
    if w > 180.0 { w - 360.0 } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bearing_is_east_of_north() {
        let o = Ne::new(0.0, 0.0);
        assert!((o.bearing_deg_to(Ne::new(1.0, 0.0)) - 0.0).abs() < 1e-12);
        assert!((o.bearing_deg_to(Ne::new(0.0, 1.0)) - 90.0).abs() < 1e-12);
        assert!((o.bearing_deg_to(Ne::new(-1.0, 0.0)) - 180.0).abs() < 1e-12);
        assert!((o.bearing_deg_to(Ne::new(0.0, -1.0)) - 270.0).abs() < 1e-12);
    }

    #[test]
    fn wrap_at_plus_minus_180() {
        assert_eq!(wrap_180(180.0), 180.0);
        assert_eq!(wrap_180(-180.0), 180.0);
        assert!((wrap_180(190.0) + 170.0).abs() < 1e-12);
        assert!((wrap_180(-190.0) - 170.0).abs() < 1e-12);
        assert_eq!(wrap_360(-1e-18), 0.0);
        assert!((wrap_360(-10.0) - 350.0).abs() < 1e-12);
    }

    #[test]
    fn relative_bearing_wraps_across_north() {
        let pose = Pose::new(Ne::new(0.0, 0.0), 350.0);
        // Target at bearing 10 deg is 20 deg to the right of a 350 deg heading.
        let target = Ne::unit(10.0) * 50.0;
        assert!((pose.relative_bearing_deg(target) - 20.0).abs() < 1e-9);
    }
}
