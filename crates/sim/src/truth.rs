//! The simulated world's observations. By default they come from exactly the model the filter uses;
//! `TruthConfig` makes the world differ from the model (a wrong mistake rate or noise, an uncalibrated
//! channel offset, noise correlated over ticks) to measure robustness.

use foxhunt_core::sensor::fov::FovSensor;
use foxhunt_core::sensor::pattern::difference_db;
use foxhunt_core::{Ne, Observation, Pose, SensorKind, SensorModel, normal_cdf};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::config::{GUST_SHARE, GUST_TAU_S, Scenario};

/// Generates one hunt's observations, carrying the AR(1) noise state from tick to tick.
pub struct World {
    sensor: SensorKind,
    rho: f64,
    /// Standard-normal AR(1) state: g_t = ρ g_{t−1} + √(1−ρ²) w_t, so every g_t is N(0, 1).
    state: Option<f64>,
    /// The gust velocity error now, m/s north and east, and its stationary deviation.
    gust_mps: Ne,
    gust_sd_mps: f64,
    pose_sd_m: f64,
}

impl World {
    pub fn new(scenario: &Scenario) -> Self {
        let truth = &scenario.config.truth;
        Self {
            sensor: scenario.config.hunt.sensor,
            rho: truth.noise_rho,
            state: None,
            gust_mps: Ne::new(0.0, 0.0),
            gust_sd_mps: GUST_SHARE * truth.wind_mps,
            pose_sd_m: truth.pose_sd_m,
        }
    }

    /// Where the vehicle ends up after flying `dt_s` from `pos` on its command: the command's
    /// displacement (already in `pos`) plus what the gust error adds. The error is a Gauss–Markov
    /// process, advanced exactly over the step and held over it.
    pub fn gust(&mut self, pos: Ne, dt_s: f64, rng: &mut impl Rng) -> Ne {
        if self.gust_sd_mps == 0.0 {
            return pos;
        }
        let a = (-dt_s / GUST_TAU_S).exp();
        let kick = self.gust_sd_mps * (1.0 - a * a).sqrt();
        let (wn, we): (f64, f64) = (StandardNormal.sample(rng), StandardNormal.sample(rng));
        self.gust_mps = Ne::new(a * self.gust_mps.north_m + kick * wn, a * self.gust_mps.east_m + kick * we);
        Ne::new(pos.north_m + self.gust_mps.north_m * dt_s, pos.east_m + self.gust_mps.east_m * dt_s)
    }

    /// The pose the filter is given for the true `pose`: the GPS error added to its position.
    pub fn reported_pose(&self, pose: &Pose, rng: &mut impl Rng) -> Pose {
        if self.pose_sd_m == 0.0 {
            return *pose;
        }
        let (en, ee): (f64, f64) = (StandardNormal.sample(rng), StandardNormal.sample(rng));
        let pos = Ne::new(pose.pos.north_m + self.pose_sd_m * en, pose.pos.east_m + self.pose_sd_m * ee);
        Pose::new(pos, pose.heading_deg)
    }

    fn next_normal(&mut self, rng: &mut impl Rng) -> f64 {
        let w: f64 = StandardNormal.sample(rng);
        let g = match self.state {
            None => w,
            Some(prev) => self.rho * prev + (1.0 - self.rho * self.rho).sqrt() * w,
        };
        self.state = Some(g);
        g
    }

    /// The observation the filter receives from `pose` with the transmitter at `target`.
    pub fn observe(
        &mut self,
        scenario: &Scenario,
        model: &SensorModel,
        pose: &Pose,
        target: Ne,
        rng: &mut impl Rng,
    ) -> Observation {
        let truth = &scenario.config.truth;
        let db_world = matches!(self.sensor, SensorKind::Soft | SensorKind::FovCalibrated)
            || (self.sensor == SensorKind::Fov && truth.antenna_world);
        match self.sensor {
            SensorKind::Ib | SensorKind::Rfb => model.sample(pose, target, rng),
            _ if db_world => {
                let sd = truth.soft_sd_db.unwrap_or(scenario.config.hunt.soft_sd_db);
                let noise = sd * self.next_normal(rng);
                let d = difference_db(&scenario.pattern, pose, target, noise) + truth.offset_error_db;
                if self.sensor == SensorKind::Soft {
                    Observation::Soft { diff_db: d }
                } else {
                    Observation::Fov { front_louder: d > 0.0 }
                }
            }
            _ => {
                // The paper's cone model, its mistakes drawn through a Gaussian copula so that they can
                // be correlated over ticks while each tick keeps the right marginal probability.
                let mu = truth.mistake_rate.unwrap_or(scenario.config.hunt.mistake_rate);
                let cones = FovSensor::new(scenario.config.hunt.cone_width_deg, mu).unwrap_or(scenario.fov);
                let p = cones.p_front(cones.edges(pose).region(target));
                Observation::Fov { front_louder: normal_cdf(self.next_normal(rng)) < p }
            }
        }
    }
}
