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

/// Odd minimax-like polynomial for atan(t) on [0, 1] (coefficients of t, t³, …, t¹⁷), fitted for this
/// crate; its error is below 6e-9 rad over the interval.
const ATAN_COEFFICIENTS: [f64; 9] = [
    0.999_999_886_381_753_2,
    -0.333_325_970_241_124_3,
    0.199_859_067_340_349_1,
    -0.141_612_291_258_768_37,
    0.104_989_462_554_603_16,
    -0.072_348_584_004_054_8,
    0.039_781_241_526_164_9,
    -0.014_401_371_764_779_028,
    0.002_456_728_619_922_907,
];

/// The most `atan2_deg` may differ from `f64::atan2(y, x).to_degrees()`, degrees (tested).
pub const ATAN2_DEG_MAX_ERROR: f64 = 1e-6;

/// atan2(y, x) in degrees, in [−180, 180], within `ATAN2_DEG_MAX_ERROR` of
/// `y.atan2(x).to_degrees()`; 0 at the origin.
///
/// The filters and planners take one bearing per cell per observation and per candidate position,
/// and libm's atan2 was their largest single cost. This polynomial has no call and no table, so
/// the per-cell loops around it vectorise. 1e-6° moves a cell's m(b) by under 1e-5 dB (σ is
/// decibels) and a bearing-bin mass by under 1e-6 of itself: nothing a hunt can see.
#[inline]
pub fn atan2_deg(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = (ax.min(ay), ax.max(ay));
    let t = if hi > 0.0 { lo / hi } else { 0.0 };
    let t2 = t * t;
    let mut p = ATAN_COEFFICIENTS[8];
    for &c in ATAN_COEFFICIENTS[..8].iter().rev() {
        p = p * t2 + c;
    }
    let mut r = p * t;
    if ay > ax {
        r = std::f64::consts::FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = std::f64::consts::PI - r;
    }
    if y < 0.0 {
        r = -r;
    }
    if x.is_nan() || y.is_nan() {
        return f64::NAN;
    }
    r.to_degrees()
}

/// Wraps an angle into [0, 360).
#[inline]
pub fn wrap_360(deg: f64) -> f64 {
    // The planners call this per cell: the two common cases skip `rem_euclid` (a libm fmod), with
    // the same result it gives (x % 360 is x there, so rem_euclid is x or x + 360).
    if (0.0..360.0).contains(&deg) {
        return deg;
    }
    if deg > -360.0 && deg < 0.0 {
        let w = deg + 360.0;
        return if w >= 360.0 { 0.0 } else { w };
    }
    let w = deg.rem_euclid(360.0);
    // rem_euclid can return 360.0 for tiny negative inputs because of rounding.
    if w >= 360.0 { 0.0 } else { w }
}

/// Wraps an angle into (-180, 180].
#[inline]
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
    fn atan2_deg_is_within_its_bound_of_libm() {
        let check = |y: f64, x: f64| {
            let exact = y.atan2(x).to_degrees();
            let fast = atan2_deg(y, x);
            // ±180 are the same direction (std gives −180 for y = −0).
            let d = (fast - exact).abs();
            let d = d.min((d - 360.0).abs());
            assert!(d <= ATAN2_DEG_MAX_ERROR, "atan2({y}, {x}): {fast} vs {exact}");
        };
        // Every direction, at a fine angular step, at several radii; then near the axes and diagonals.
        for k in 0..=360_000 {
            let a = (k as f64 / 1000.0).to_radians();
            for r in [1e-3, 1.0, 7.5, 1e5] {
                check(r * a.sin(), r * a.cos());
            }
        }
        for (y, x) in [
            (0.0, 1.0),
            (1.0, 0.0),
            (0.0, -1.0),
            (-1.0, 0.0),
            (1.0, 1.0),
            (-1.0, -1.0),
            (1e-300, 1.0),
            (1.0, 1e-300),
            (-0.0, -1.0),
        ] {
            check(y, x);
        }
        assert_eq!(atan2_deg(0.0, 0.0), 0.0);
        assert!(atan2_deg(f64::NAN, 1.0).is_nan() && atan2_deg(1.0, f64::NAN).is_nan());
    }

    proptest::proptest! {
        #[test]
        fn atan2_deg_is_within_its_bound_anywhere(y in -1e6f64..1e6, x in -1e6f64..1e6) {
            let exact = y.atan2(x).to_degrees();
            let d = (atan2_deg(y, x) - exact).abs();
            proptest::prop_assert!(d.min((d - 360.0).abs()) <= ATAN2_DEG_MAX_ERROR);
        }
    }

    #[test]
    fn the_fast_paths_of_wrap_360_are_rem_euclid() {
        let slow = |d: f64| {
            let w = d.rem_euclid(360.0);
            if w >= 360.0 { 0.0 } else { w }
        };
        let mut x = -1000.0f64;
        while x < 1000.0 {
            for d in [x, x.next_up(), x.next_down()] {
                assert_eq!(wrap_360(d).to_bits(), slow(d).to_bits(), "{d}");
            }
            x += 0.37;
        }
        for d in [-360.0, -1e-300, -0.0, 0.0, 359.99999999999994, 360.0, -359.99999999999994] {
            assert_eq!(wrap_360(d).to_bits(), slow(d).to_bits(), "{d}");
        }
    }

    #[test]
    fn relative_bearing_wraps_across_north() {
        let pose = Pose::new(Ne::new(0.0, 0.0), 350.0);
        // Target at bearing 10 deg is 20 deg to the right of a 350 deg heading.
        let target = Ne::unit(10.0) * 50.0;
        assert!((pose.relative_bearing_deg(target) - 20.0).abs() < 1e-9);
    }
}
