//! The simulated world's observations. By default they come from exactly the model the filter uses;
//! `TruthConfig` makes the world differ from the model (a wrong mistake rate or noise, an uncalibrated
//! channel offset, noise correlated over ticks) to measure robustness.

use foxhunt_core::sensor::Pattern;
use foxhunt_core::sensor::fov::FovSensor;
use foxhunt_core::{Ne, Observation, Pose, SensorKind, SensorModel, normal_cdf, snr};
use rand::Rng;
use rand::distr::Uniform;
use rand_distr::{Distribution, StandardNormal};

use crate::config::{BIN_HZ, GUST_SHARE, GUST_TAU_S, REFERENCE_DISTANCE_M, SNR_MARGIN_DB, Scenario};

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
    /// A second transmitter's power over the first's, dB, the path-loss exponent, and whether their
    /// carriers share an FFT bin (their powers add) or not (each channel reads the larger).
    second_power_db: f64,
    exponent: f64,
    one_bin: bool,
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
            second_power_db: truth.second_power_db,
            exponent: truth.path_loss_exponent,
            one_bin: truth.carrier_spacing_hz < BIN_HZ,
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

    /// The observation the filter receives from `pose` with the transmitter at `target`, and a
    /// second one on the same frequency at `second` (`TruthConfig::targets`; dB worlds only).
    pub fn observe(
        &mut self,
        scenario: &Scenario,
        model: &SensorModel,
        pose: &Pose,
        target: Ne,
        second: Option<Ne>,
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
                let mean_db = match second {
                    None => scenario.pattern.mean_db(pose.relative_bearing_deg(target)),
                    Some(b) => self.pair_mean_db(&scenario.pattern, pose, target, b),
                };
                let d = mean_db + noise + truth.offset_error_db;
                if self.sensor == SensorKind::Soft {
                    Observation::soft(d)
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

    /// The front-minus-rear difference with transmitters at `a` and `b` (of `second_power_db` more
    /// power) both on the air. Each antenna's gain is taken as half the pattern's difference m above
    /// (front) or below (rear) their common gain, the one split that keeps the pattern's difference
    /// and, like the link model, the same louder-channel gain at every bearing; each transmitter's
    /// power falls as r^−n. In one bin the channel reads their power sum, else its larger peak.
    fn pair_mean_db(&self, pattern: &Pattern, pose: &Pose, a: Ne, b: Ne) -> f64 {
        let levels = |t: Ne, power_db: f64| {
            let r_m = pose.pos.distance_m(t).max(1.0);
            let level_db = power_db - 10.0 * self.exponent * r_m.log10();
            let m_db = pattern.mean_db(pose.relative_bearing_deg(t));
            (level_db + 0.5 * m_db, level_db - 0.5 * m_db)
        };
        let ((fa, ra), (fb, rb)) = (levels(a, 0.0), levels(b, self.second_power_db));
        let combine = |x: f64, y: f64| if self.one_bin { power_sum_db(x, y) } else { x.max(y) };
        combine(fa, fb) - combine(ra, rb)
    }
}

/// 10 log10(10^(x/10) + 10^(y/10)), without overflow.
fn power_sum_db(x: f64, y: f64) -> f64 {
    let (hi, lo) = if x >= y { (x, y) } else { (y, x) };
    hi + 10.0 * (1.0 + 10f64.powf((lo - hi) / 10.0)).log10()
}

/// Whether the radio hears the transmitter on a tick: on the air (`TruthConfig::duty`, in bursts) and
/// loud enough (`ref_snr_db`, the path loss to the vehicle and a shadowing draw against the radio's
/// margin). On and off are a two-state Markov chain over ticks whose bursts on the air last
/// `burst_s` on average and whose share of ticks on is the duty; it starts in its stationary state.
/// The world has no pattern in this: the louder channel's gain is the same at every bearing, the
/// filter's link model's assumption, so the link model can be matched to the world exactly.
#[derive(Debug, Clone)]
pub struct Transmitter {
    /// P(on → off) and P(off → on) per tick; `None`: always on.
    switch: Option<(f64, f64)>,
    duty: f64,
    on: Option<bool>,
    ref_snr_db: Option<f64>,
    exponent: f64,
    shadow_sd_db: f64,
}

impl Transmitter {
    pub fn new(scenario: &Scenario) -> Self {
        let t = &scenario.config.truth;
        let d = t.duty;
        let switch = (d < 1.0).then(|| {
            let burst_ticks = (t.burst_s * scenario.config.hunt.rate_hz).max(1.0);
            let off = 1.0 / burst_ticks;
            let on = off * d / (1.0 - d);
            // Gaps shorter than a tick: off for one tick at a time, more rarely, to keep the duty.
            if on > 1.0 { ((1.0 - d) / d, 1.0) } else { (off, on) }
        });
        Self {
            switch,
            duty: d,
            on: None,
            ref_snr_db: t.ref_snr_db,
            exponent: t.path_loss_exponent,
            shadow_sd_db: t.shadow_sd_db,
        }
    }

    /// Whether this tick, with the vehicle at `at` and the transmitter at `target`, is heard, and if
    /// so the louder channel's carrier-to-noise ratio, dB (infinite without `ref_snr_db`). A world
    /// always on and always loud enough draws nothing from `rng`.
    pub fn heard(&mut self, at: Ne, target: Ne, rng: &mut impl Rng) -> Option<f64> {
        if let Some((off, on)) = self.switch {
            let now = match self.on {
                None => rng.random_bool(self.duty),
                Some(true) => !rng.random_bool(off),
                Some(false) => rng.random_bool(on),
            };
            self.on = Some(now);
            if !now {
                return None;
            }
        }
        let Some(ref_db) = self.ref_snr_db else {
            return Some(f64::INFINITY);
        };
        let r_m = at.distance_m(target).max(1.0);
        let shadow: f64 = StandardNormal.sample(rng);
        let snr_db =
            ref_db - 10.0 * self.exponent * (r_m / REFERENCE_DISTANCE_M).log10() + self.shadow_sd_db * shadow;
        (snr_db >= SNR_MARGIN_DB).then_some(snr_db)
    }
}

/// FFT segments a window of one period averages at the radio's defaults (2.4 MS/s, 1024 points).
pub fn segments_per_window(rate_hz: f64) -> usize {
    ((2.4e6 / 1024.0) / rate_hz).floor().max(1.0) as usize
}

/// A soft reading heard at the louder channel's carrier-to-noise `louder_db`: the receivers' thermal
/// noise added (`foxhunt_core::snr`), the weaker channel being as far under the louder as the
/// pattern's mean difference says, and its deviation reported with it as the radio reports it. A
/// reading without a finite SNR (no link in the world), or of another kind, is returned as it is.
pub fn with_thermal_noise(
    obs: Observation,
    louder_db: f64,
    segments: usize,
    rng: &mut impl Rng,
) -> Observation {
    let Observation::Soft { diff_db, .. } = obs else {
        return obs;
    };
    if !louder_db.is_finite() {
        return obs;
    }
    // The radio's SNR is the peak bin over the floor: (S + N) / N.
    let radio_snr_db = |cn_db: f64| 10.0 * (1.0 + 10f64.powf(cn_db / 10.0)).log10();
    let weaker_db = louder_db - diff_db.abs();
    let (front_db, rear_db) = if diff_db >= 0.0 { (louder_db, weaker_db) } else { (weaker_db, louder_db) };
    let sd_db = snr::difference_sd_db(radio_snr_db(front_db), radio_snr_db(rear_db), segments);
    let noise: f64 = StandardNormal.sample(rng);
    Observation::Soft { diff_db: diff_db + sd_db * noise, noise_sd_db: sd_db }
}

/// A transmitter that walks (`TruthConfig::target_speed_mps`): a correlated random walk whose heading
/// persists, turning by a Gaussian of `TURN_SD_DEG` per √s, broken by stops. Walks and stops last
/// exponentially distributed times of mean `MEAN_WALK_S` and `MEAN_STOP_S`, so it walks three quarters
/// of the time; it starts walking or stopped in that proportion, heading anywhere. A collared animal
/// grazing, a hiker resting: neither the filter's random walk nor a straight line.
#[derive(Debug, Clone)]
pub struct Walker {
    pos: Ne,
    heading_deg: f64,
    walking: bool,
    speed_mps: f64,
}

/// The walker's heading change, degrees per √s.
pub const TURN_SD_DEG: f64 = 20.0;
/// Mean durations of a walk and of a stop, s.
pub const MEAN_WALK_S: f64 = 30.0;
pub const MEAN_STOP_S: f64 = 10.0;

impl Walker {
    /// A walker at `start`; with a speed of 0 it never moves and draws nothing from `rng`.
    pub fn new(start: Ne, speed_mps: f64, rng: &mut impl Rng) -> Self {
        let mut w = Self { pos: start, heading_deg: 0.0, walking: false, speed_mps };
        if speed_mps > 0.0 {
            w.heading_deg = rng.sample(Uniform::new(0.0, 360.0).expect("a finite range"));
            w.walking = rng.random_bool(MEAN_WALK_S / (MEAN_WALK_S + MEAN_STOP_S));
        }
        w
    }

    pub fn position(&self) -> Ne {
        self.pos
    }

    /// Where it is `dt_s` later, in steps of at most a second (a rotate-for-bearing interval is
    /// 24 s or more).
    pub fn advance(&mut self, dt_s: f64, rng: &mut impl Rng) {
        if self.speed_mps == 0.0 || dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        let steps = dt_s.ceil().max(1.0) as usize;
        let h_s = dt_s / steps as f64;
        for _ in 0..steps {
            let mean_s = if self.walking { MEAN_WALK_S } else { MEAN_STOP_S };
            if rng.random_bool(1.0 - (-h_s / mean_s).exp()) {
                self.walking = !self.walking;
            }
            if self.walking {
                let turn: f64 = StandardNormal.sample(rng);
                self.heading_deg += TURN_SD_DEG * h_s.sqrt() * turn;
                let (sin, cos) = self.heading_deg.to_radians().sin_cos();
                let step_m = self.speed_mps * h_s;
                self.pos = Ne::new(self.pos.north_m + step_m * cos, self.pos.east_m + step_m * sin);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn scenario(f: impl FnOnce(&mut crate::SimConfig)) -> Scenario {
        let mut c = crate::SimConfig::preset(foxhunt_core::Preset::Product);
        f(&mut c);
        c.validate().unwrap()
    }

    #[test]
    fn a_duty_cycled_transmitter_is_on_its_share_of_ticks_in_bursts_of_its_length() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let s = scenario(|c| {
            c.truth.duty = 0.3;
            c.truth.burst_s = 4.0;
        });
        let (mut on, mut bursts, mut last) = (0, 0, false);
        let ticks = 200_000;
        let mut tx = Transmitter::new(&s);
        for _ in 0..ticks {
            let heard = tx.heard(Ne::new(0.0, 0.0), Ne::new(10.0, 0.0), &mut rng).is_some();
            on += usize::from(heard);
            bursts += usize::from(heard && !last);
            last = heard;
        }
        let share = on as f64 / ticks as f64;
        let mean_burst = on as f64 / bursts as f64;
        assert!((share - 0.3).abs() < 0.01, "on {share}");
        assert!((mean_burst - 4.0).abs() < 0.2, "bursts of {mean_burst} ticks");
        // Always on and loud: nothing drawn.
        let mut a = ChaCha8Rng::seed_from_u64(9);
        let mut always = Transmitter::new(&scenario(|_| {}));
        assert_eq!(always.heard(Ne::new(0.0, 0.0), Ne::new(500.0, 0.0), &mut a), Some(f64::INFINITY));
        assert_eq!(a, ChaCha8Rng::seed_from_u64(9));
    }

    #[test]
    fn a_weak_transmitter_is_heard_half_the_time_where_its_snr_meets_the_margin() {
        // 4 dB at 100 m, n = 2: the margin of 6 dB is met at 79.4 m.
        let s = scenario(|c| c.truth.ref_snr_db = Some(4.0));
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut tx = Transmitter::new(&s);
        let rate = |tx: &mut Transmitter, r_m: f64, rng: &mut ChaCha8Rng| {
            (0..20_000).filter(|_| tx.heard(Ne::new(0.0, 0.0), Ne::new(r_m, 0.0), rng).is_some()).count()
                as f64
                / 20_000.0
        };
        assert!((rate(&mut tx, 79.4, &mut rng) - 0.5).abs() < 0.02);
        assert!(rate(&mut tx, 20.0, &mut rng) > 0.99);
        assert!(rate(&mut tx, 300.0, &mut rng) < 0.01);
        // The louder channel's carrier-to-noise comes with it: at 10 m, 24 dB give or take the shadowing.
        let snr: f64 =
            (0..2000).filter_map(|_| tx.heard(Ne::new(0.0, 0.0), Ne::new(10.0, 0.0), &mut rng)).sum::<f64>()
                / 2000.0;
        assert!((snr - 24.0).abs() < 0.5, "{snr}");
    }

    #[test]
    fn thermal_noise_is_reported_and_added_where_the_weaker_channel_is_faint() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let k = segments_per_window(1.0);
        assert_eq!(k, 2343);
        // Louder at 8 dB, the weaker 20 dB under: its thermal deviation is about 2.4 dB.
        let faint = with_thermal_noise(Observation::soft(20.0), 8.0, k, &mut rng);
        let Observation::Soft { noise_sd_db, .. } = faint else { panic!("{faint:?}") };
        assert!(noise_sd_db > 1.5 && noise_sd_db < 4.0, "{noise_sd_db}");
        // Strong, or without a link, nothing to add; other readings as they are.
        let Observation::Soft { noise_sd_db, .. } =
            with_thermal_noise(Observation::soft(3.0), 40.0, k, &mut rng)
        else {
            panic!()
        };
        assert!(noise_sd_db < 0.01);
        assert_eq!(
            with_thermal_noise(Observation::soft(3.0), f64::INFINITY, k, &mut rng),
            Observation::soft(3.0)
        );
        let bit = Observation::Fov { front_louder: true };
        assert_eq!(with_thermal_noise(bit, 8.0, k, &mut rng), bit);
    }

    #[test]
    fn two_transmitters_add_in_one_bin_and_the_louder_peak_wins_in_two() {
        let pose = Pose::new(Ne::new(0.0, 0.0), 0.0);
        let (ahead, astern) = (Ne::new(50.0, 0.0), Ne::new(-50.0, 0.0));
        let world = |f: &dyn Fn(&mut crate::SimConfig)| {
            let s = scenario(|c| {
                c.truth.targets = 2;
                f(c);
            });
            (World::new(&s), s)
        };
        let (w, s) = world(&|_| {});
        let p = &s.pattern;
        let (m_ahead, m_astern) = (p.mean_db(0.0), p.mean_db(180.0));
        // Alone, each reads its own pattern difference; together and equally far, in one bin each
        // channel reads the sum of both, 10 log10 of (10^(m1/20) + 10^(m2/20)) over (10^(−m1/20) +
        // 10^(−m2/20)): near 0 dB, for the two nearly cancel.
        let lin = |db: f64| 10f64.powf(db / 20.0);
        let sum = 10.0 * ((lin(m_ahead) + lin(m_astern)) / (lin(-m_ahead) + lin(-m_astern))).log10();
        assert!((w.pair_mean_db(p, &pose, ahead, astern) - sum).abs() < 1e-9);
        assert!(sum.abs() < 3.0 && m_ahead > 8.0, "{sum} {m_ahead}");
        // A second 30 dB weaker leaves the first's difference; one 30 dB louder gives its own.
        let (w, _) = world(&|c| c.truth.second_power_db = -30.0);
        assert!((w.pair_mean_db(p, &pose, ahead, astern) - m_ahead).abs() < 0.2);
        let (w, _) = world(&|c| c.truth.second_power_db = 30.0);
        assert!((w.pair_mean_db(p, &pose, ahead, astern) - m_astern).abs() < 0.2);
        // Carriers two bins apart: each channel reads its larger peak, the front the one ahead and
        // the rear the one astern, so the difference is the halves of both differences.
        let (w, _) = world(&|c| c.truth.carrier_spacing_hz = 2.0 * crate::config::BIN_HZ);
        let apart = w.pair_mean_db(p, &pose, ahead, astern);
        assert!((apart - (0.5 * m_ahead - 0.5 * m_astern.abs())).abs() < 1e-9, "{apart}");
        // Path loss: the nearer one dominates (n = 2: 20 dB nearer at a tenth of the distance).
        let (w, _) = world(&|_| {});
        let near = w.pair_mean_db(p, &pose, Ne::new(5.0, 0.0), astern);
        assert!((near - m_ahead).abs() < 0.5, "{near}");
    }

    #[test]
    fn two_transmitters_need_a_db_world_still_and_always_on() {
        let refused = |f: &dyn Fn(&mut crate::SimConfig)| {
            let mut c = crate::SimConfig::preset(foxhunt_core::Preset::Product);
            c.truth.targets = 2;
            f(&mut c);
            c.validate().map(|_| ()).map_err(|e| e.name)
        };
        assert_eq!(refused(&|_| {}), Ok(()));
        assert_eq!(refused(&|c| c.truth.targets = 3), Err("targets"));
        assert_eq!(refused(&|c| c.hunt.sensor = foxhunt_core::SensorKind::Fov), Err("targets"));
        assert_eq!(refused(&|c| c.truth.duty = 0.5), Err("targets"));
        assert_eq!(refused(&|c| c.truth.target_speed_mps = 1.0), Err("targets"));
        assert_eq!(refused(&|c| c.truth.target_separation_m = 150.0), Err("target-separation-m"));
        assert_eq!(refused(&|c| c.truth.second_power_db = f64::NAN), Err("second-power-db"));
        assert_eq!(refused(&|c| c.truth.carrier_spacing_hz = -1.0), Err("carrier-spacing-hz"));
        assert_eq!(
            refused(&|c| {
                c.hunt.sensor = foxhunt_core::SensorKind::Fov;
                c.truth.antenna_world = true;
            }),
            Ok(())
        );
    }

    #[test]
    fn a_walker_walks_at_its_speed_three_quarters_of_the_time_and_keeps_its_heading_a_while() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (mut moving_s, mut total_s, mut net_m) = (0.0, 0.0, 0.0);
        for _ in 0..400 {
            let mut w = Walker::new(Ne::new(0.0, 0.0), 1.5, &mut rng);
            let mut last = w.position();
            for _ in 0..60 {
                w.advance(1.0, &mut rng);
                let step = w.position().distance_m(last);
                assert!(step <= 1.5 + 1e-9, "{step}");
                moving_s += step / 1.5;
                total_s += 1.0;
                last = w.position();
            }
            net_m += w.position().norm_m();
        }
        let share = moving_s / total_s;
        assert!((share - 0.75).abs() < 0.05, "walking {share} of the time");
        // Persistent: after a minute it is much further than a walk of independent 1.5 m steps
        // (√60 × 1.5 × 0.75 ≈ 9 m) would be.
        let mean_net_m = net_m / 400.0;
        assert!(mean_net_m > 25.0, "{mean_net_m} m from the start");
        // Standing still draws nothing.
        let mut a = ChaCha8Rng::seed_from_u64(9);
        let mut still = Walker::new(Ne::new(3.0, 4.0), 0.0, &mut a);
        still.advance(100.0, &mut a);
        assert_eq!(still.position(), Ne::new(3.0, 4.0));
        assert_eq!(a, ChaCha8Rng::seed_from_u64(9));
    }
}
