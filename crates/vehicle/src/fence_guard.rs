//! The geofence as a hard limit on every velocity sent, not only on what the planner chooses.
//!
//! The fence is the search area grown by a margin (20 m by default for `fly`; the product preset's
//! 50 m outside ring belongs to the belief, not to the fence). From inside, a command is clipped so
//! that holding it for `horizon_s` (2 s: longer than the autopilot takes to act on the next one)
//! keeps the aircraft inside: per axis, since the box is axis-aligned, only the outward component is
//! cut. From outside (wind, a GPS shift), whatever was planned is replaced by a bounded-speed
//! command towards the nearest point inside.

use foxhunt_core::error::positive;
use foxhunt_core::{ConfigError, Geofence, Ne};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FenceConfig {
    /// Added to the search area on every side.
    pub margin_m: f64,
    /// A command is checked by holding it this long from the latest position.
    pub horizon_s: f64,
    /// Speed of the command that brings an aircraft outside the fence back in.
    pub return_speed_mps: f64,
}

impl Default for FenceConfig {
    fn default() -> Self {
        Self { margin_m: 20.0, horizon_s: 2.0, return_speed_mps: 3.0 }
    }
}

/// Clips velocity commands to a fence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FenceGuard {
    fence: Geofence,
    horizon_s: f64,
    return_speed_mps: f64,
}

impl FenceGuard {
    /// The guard for `area` grown by `config.margin_m`.
    pub fn new(area: Geofence, config: &FenceConfig) -> Result<Self, ConfigError> {
        let (sw, ne) = (area.south_west, area.north_east);
        let finite = [sw.north_m, sw.east_m, ne.north_m, ne.east_m].iter().all(|v| v.is_finite());
        if !finite || sw.north_m > ne.north_m || sw.east_m > ne.east_m {
            return Err(ConfigError::new(
                "area",
                "a finite box with its south-west corner south and west of its north-east one",
                format!("{sw:?} .. {ne:?}"),
            ));
        }
        if !(config.margin_m.is_finite() && config.margin_m >= 0.0) {
            return Err(ConfigError::new("fence-margin-m", "a finite value >= 0", config.margin_m));
        }
        let m = Ne::new(config.margin_m, config.margin_m);
        Ok(Self {
            fence: Geofence::new(sw - m, ne + m),
            horizon_s: positive("fence-horizon-s", config.horizon_s)?,
            return_speed_mps: positive("fence-return-speed-mps", config.return_speed_mps)?,
        })
    }

    /// The hard limit: the area plus the margin.
    pub fn fence(&self) -> Geofence {
        self.fence
    }

    pub fn horizon_s(&self) -> f64 {
        self.horizon_s
    }

    /// The velocity to send instead of `velocity_mps` with the aircraft at `pos`.
    pub fn guard(&self, pos: Ne, velocity_mps: Ne) -> Ne {
        if !(pos.north_m.is_finite() && pos.east_m.is_finite()) {
            return Ne::default();
        }
        if self.fence.contains(pos) { self.clip_inside(pos, velocity_mps) } else { self.back_in(pos) }
    }

    fn clip_inside(&self, pos: Ne, v: Ne) -> Ne {
        let (sw, ne, h) = (self.fence.south_west, self.fence.north_east, self.horizon_s);
        // A non-finite request is no request: hold.
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        let mut clipped = Ne::new(
            finite(v.north_m).clamp((sw.north_m - pos.north_m) / h, (ne.north_m - pos.north_m) / h),
            finite(v.east_m).clamp((sw.east_m - pos.east_m) / h, (ne.east_m - pos.east_m) / h),
        );
        // Right at an edge the bound and the sum can round a hair outside; shrink until the very
        // check the property test makes holds. Zero always passes: `pos` is inside.
        for _ in 0..8 {
            if self.fence.contains(pos + clipped * h) {
                return clipped;
            }
            clipped = clipped * 0.5;
        }
        Ne::default()
    }

    fn back_in(&self, pos: Ne) -> Ne {
        let (sw, ne) = (self.fence.south_west, self.fence.north_east);
        let nearest =
            Ne::new(pos.north_m.clamp(sw.north_m, ne.north_m), pos.east_m.clamp(sw.east_m, ne.east_m));
        let towards = nearest - pos;
        let d = towards.norm_m();
        if d > 0.0 { towards * (self.return_speed_mps / d) } else { Ne::default() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn guard() -> FenceGuard {
        FenceGuard::new(Geofence::new(Ne::new(0.0, 0.0), Ne::new(200.0, 200.0)), &FenceConfig::default())
            .unwrap()
    }

    #[test]
    fn the_fence_is_the_area_plus_the_margin() {
        let f = guard().fence();
        assert_eq!((f.south_west, f.north_east), (Ne::new(-20.0, -20.0), Ne::new(220.0, 220.0)));
        let bad = FenceConfig { margin_m: -1.0, ..Default::default() };
        let e = FenceGuard::new(Geofence::new(Ne::default(), Ne::new(1.0, 1.0)), &bad).unwrap_err();
        assert_eq!(e.name, "fence-margin-m");
        let flipped = Geofence::new(Ne::new(5.0, 0.0), Ne::new(0.0, 5.0));
        assert_eq!(FenceGuard::new(flipped, &FenceConfig::default()).unwrap_err().name, "area");
    }

    #[test]
    fn only_the_outward_component_is_cut_near_an_edge() {
        let g = guard();
        // 4 m from the north edge, flying north-east at 5 m/s each way: 2 m/s north is all 2 s allow.
        let v = g.guard(Ne::new(216.0, 100.0), Ne::new(5.0, 5.0));
        assert!((v.north_m - 2.0).abs() < 1e-6 && (v.east_m - 5.0).abs() < 1e-12, "{v:?}");
        // Flying away from the edge is untouched.
        assert_eq!(g.guard(Ne::new(216.0, 100.0), Ne::new(-5.0, 0.0)), Ne::new(-5.0, 0.0));
        // Outside to the north-east: straight back towards the corner at the return speed.
        let v = g.guard(Ne::new(230.0, 230.0), Ne::new(5.0, 0.0));
        assert!((v.norm_m() - 3.0).abs() < 1e-9 && v.north_m < 0.0 && (v.north_m - v.east_m).abs() < 1e-9);
        assert_eq!(g.guard(Ne::new(f64::NAN, 0.0), Ne::new(1.0, 1.0)), Ne::default());
        assert_eq!(g.guard(Ne::new(10.0, 10.0), Ne::new(f64::INFINITY, 1.0)), Ne::new(0.0, 1.0));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// From inside, the command sent never leaves the fence within the horizon; from outside, it
        /// always closes on the fence at the return speed.
        #[test]
        fn commands_never_leave_and_always_point_back_in(
            n in -60.0..260.0f64, e in -60.0..260.0f64, vn in -20.0..20.0f64, ve in -20.0..20.0f64,
            edge in 0usize..4,
        ) {
            let g = guard();
            let f = g.fence();
            // Also start exactly on each edge, where rounding bites.
            let pos = match edge {
                0 => Ne::new(n, e),
                1 => Ne::new(f.north_east.north_m, e.clamp(-20.0, 220.0)),
                2 => Ne::new(n.clamp(-20.0, 220.0), f.south_west.east_m),
                _ => Ne::new(n, e) * (1.0 + 1e-12),
            };
            let v = g.guard(pos, Ne::new(vn, ve));
            if f.contains(pos) {
                prop_assert!(f.contains(pos + v * g.horizon_s()), "{pos:?} + {v:?}");
                prop_assert!(v.norm_m() <= Ne::new(vn, ve).norm_m() + 1e-9);
            } else {
                let nearest = Ne::new(pos.north_m.clamp(-20.0, 220.0), pos.east_m.clamp(-20.0, 220.0));
                prop_assert!(v.dot(nearest - pos) > 0.0, "{pos:?} -> {v:?}");
                prop_assert!((v.norm_m() - 3.0).abs() < 1e-9);
                let after = pos + v * 0.1;
                prop_assert!(after.distance_m(Ne::new(after.north_m.clamp(-20.0, 220.0), after.east_m.clamp(-20.0, 220.0)))
                    < pos.distance_m(nearest));
            }
        }
    }
}
