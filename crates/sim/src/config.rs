//! The scenario every simulated hunt runs in: a `HuntConfig` (the paper's by default) and the world.

use foxhunt_core::sensor::{FovSensor, Pattern};
use foxhunt_core::{ConfigError, Grid, Hunt, HuntConfig, Preset};
use serde::{Deserialize, Serialize};

/// The largest uncalibrated channel offset a robustness study may leave in the differences, dB.
pub const MAX_OFFSET_ERROR_DB: f64 = 100.0;
/// How far outside the area a robustness study may put the transmitter, m.
pub const TARGET_OUTSIDE_M: std::ops::RangeInclusive<f64> = 1.0..=foxhunt_core::grid::MAX_EXTENT_M;

/// A simulated hunt: the hunt's own configuration, and how the simulated world differs from the model
/// the hunt assumes.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    pub hunt: HuntConfig,
    pub truth: TruthConfig,
}

/// How the simulated world differs from the filter's model (robustness studies). Defaults: none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TruthConfig {
    /// Draw FOV bits from the antenna model's dB differences instead of the paper's cone model.
    pub antenna_world: bool,
    /// True mistake rate of the cone model (default: the modelled one).
    pub mistake_rate: Option<f64>,
    /// True noise σ of the dB difference (default: the modelled one).
    pub soft_sd_db: Option<f64>,
    /// Uncalibrated front-minus-rear channel offset left in the differences, dB.
    pub offset_error_db: f64,
    /// AR(1) correlation of the noise from one tick to the next.
    pub noise_rho: f64,
    /// Put the transmitter this far (uniformly up to it) outside the search area instead of inside, m.
    pub target_outside_m: Option<f64>,
    /// With `target_outside_m`: no nearer to the area than this, m [0].
    pub target_outside_min_m: f64,
    /// Gusts: the vehicle's ground velocity differs from the command by a gust error, each horizontal
    /// axis a Gauss–Markov process of deviation `GUST_SHARE` × this and time constant `GUST_TAU_S`
    /// (what a multirotor's velocity loop leaves of a wind this strong), m/s [0].
    pub wind_mps: f64,
    /// The pose the filter is given is the true one plus GPS error of this deviation on each
    /// horizontal axis, independent from tick to tick, m [0].
    pub pose_sd_m: f64,
    /// The transmitter walks at this speed, m/s (`truth::Walker`: a correlated random walk with
    /// stops; 0: it stands still) [0].
    pub target_speed_mps: f64,
    /// How a trial is scored: a hunt succeeds when it claims a location within this distance of where
    /// the transmitter is at that moment, m [10].
    pub success_radius_m: f64,
    /// The transmitter is on the air this share of the ticks, in bursts (`truth::Transmitter`); a
    /// tick off the air is a silence [1].
    pub duty: f64,
    /// Mean length of a burst on the air, s [3].
    pub burst_s: f64,
    /// The louder channel's SNR with the transmitter 100 m away, dB: a tick is heard only if that,
    /// less the path loss beyond 100 m and a shadowing draw, reaches the radio's margin
    /// (`SNR_MARGIN_DB`) (none: always heard when on) [none].
    pub ref_snr_db: Option<f64>,
    /// Path-loss exponent n of the world: 10 n dB per decade of distance [2].
    pub path_loss_exponent: f64,
    /// Tick-to-tick deviation of the SNR (shadowing, fading), dB [4].
    pub shadow_sd_db: f64,
    /// How many transmitters share the frequency: 1, or 2 (`truth::World::observe`: each antenna
    /// receives both) [1].
    pub targets: usize,
    /// With two: the second's power over the first's, dB [0].
    pub second_power_db: f64,
    /// With two: the second is drawn uniformly over the area at least this far from the first, m
    /// [60].
    pub target_separation_m: f64,
    /// With two: their carriers' spacing, Hz. Within one FFT bin (`BIN_HZ`) a channel's strength is
    /// their power sum; further apart, the larger of the two peaks [0].
    pub carrier_spacing_hz: f64,
}

/// The success radius a trial is scored with unless told otherwise (`TruthConfig::success_radius_m`).
pub const DEFAULT_SUCCESS_RADIUS_M: f64 = 10.0;

/// The SNR margin of the simulated radio, dB: the observer's default (`sdr::ObserverConfig`).
pub const SNR_MARGIN_DB: f64 = 6.0;

/// The distance at which `TruthConfig::ref_snr_db` holds, m (as in the synthetic radio).
pub const REFERENCE_DISTANCE_M: f64 = 100.0;

/// The radio's FFT bin at its defaults (2.4 MS/s, 1024 points), Hz: two carriers closer than this
/// fall in one bin.
pub const BIN_HZ: f64 = 2.4e6 / 1024.0;

/// The share of the wind speed left as the standard deviation of the gust velocity error.
pub const GUST_SHARE: f64 = 1.0 / 3.0;
/// The gust velocity error's correlation time, s.
pub const GUST_TAU_S: f64 = 2.0;

impl Default for TruthConfig {
    fn default() -> Self {
        Self {
            antenna_world: false,
            mistake_rate: None,
            soft_sd_db: None,
            offset_error_db: 0.0,
            noise_rho: 0.0,
            target_outside_m: None,
            target_outside_min_m: 0.0,
            wind_mps: 0.0,
            pose_sd_m: 0.0,
            target_speed_mps: 0.0,
            success_radius_m: DEFAULT_SUCCESS_RADIUS_M,
            duty: 1.0,
            burst_s: 3.0,
            ref_snr_db: None,
            path_loss_exponent: 2.0,
            shadow_sd_db: 4.0,
            targets: 1,
            second_power_db: 0.0,
            target_separation_m: 60.0,
            carrier_spacing_hz: 0.0,
        }
    }
}

impl SimConfig {
    pub fn preset(preset: Preset) -> Self {
        Self { hunt: HuntConfig::preset(preset), truth: TruthConfig::default() }
    }
}

/// A `SimConfig` turned into model objects, every field checked: the hunt every trial starts from
/// (cloned per trial) and what the simulated world needs to draw observations.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub config: SimConfig,
    /// A hunt at its start, cloned for each trial.
    pub hunt: Hunt,
    /// The antenna model the world draws dB differences from.
    pub pattern: Pattern,
    /// The paper's cone model, as configured.
    pub fov: FovSensor,
}

impl SimConfig {
    pub fn validate(&self) -> Result<Scenario, ConfigError> {
        let h = &self.hunt;
        let hunt = Hunt::new(h)?;
        let t = &self.truth;
        if let Some(mu) = t.mistake_rate {
            FovSensor::new(h.cone_width_deg, mu)
                .map_err(|_| ConfigError::new("true-mistake-rate", "a probability in [0, 0.5)", mu))?;
        }
        if let Some(sd) = t.soft_sd_db {
            foxhunt_core::error::positive("true-soft-sd-db", sd)?;
        }
        if !(t.offset_error_db.is_finite() && t.offset_error_db.abs() <= MAX_OFFSET_ERROR_DB) {
            return Err(ConfigError::new(
                "offset-error-db",
                format!("an offset within ±{MAX_OFFSET_ERROR_DB} dB"),
                t.offset_error_db,
            ));
        }
        if !(t.noise_rho >= 0.0 && t.noise_rho < 1.0) {
            return Err(ConfigError::new("noise-rho", "a correlation in [0, 1)", t.noise_rho));
        }
        // The target is drawn by rejection from the area grown by the band: a band much thinner than a
        // metre would almost never be hit, and one wider than a grid would overflow the draw.
        if let Some(d) = t.target_outside_m
            && !TARGET_OUTSIDE_M.contains(&d)
        {
            return Err(ConfigError::new(
                "target-outside-m",
                format!("a band of {} to {} m", TARGET_OUTSIDE_M.start(), TARGET_OUTSIDE_M.end()),
                d,
            ));
        }
        let max_m = t.target_outside_m.unwrap_or(0.0);
        if !(t.target_outside_min_m >= 0.0
            && (t.target_outside_min_m == 0.0 || t.target_outside_min_m < max_m))
        {
            return Err(ConfigError::new(
                "target-outside-min-m",
                "a distance >= 0 m, below target-outside-m when it is given",
                t.target_outside_min_m,
            ));
        }
        if !(t.success_radius_m > 0.0 && t.success_radius_m <= 1e4) {
            return Err(ConfigError::new(
                "success-radius-m",
                "a distance in (0, 10000] m",
                t.success_radius_m,
            ));
        }
        for (name, v) in
            [("wind-mps", t.wind_mps), ("pose-sd-m", t.pose_sd_m), ("target-speed-mps", t.target_speed_mps)]
        {
            if !(v.is_finite() && (0.0..=100.0).contains(&v)) {
                return Err(ConfigError::new(name, "a value from 0 to 100", v));
            }
        }
        if !(t.duty > 0.0 && t.duty <= 1.0) {
            return Err(ConfigError::new("duty", "a share of ticks in (0, 1]", t.duty));
        }
        if !(t.burst_s.is_finite() && t.burst_s > 0.0 && t.burst_s <= 3600.0) {
            return Err(ConfigError::new("burst-s", "a mean burst in (0, 3600] s", t.burst_s));
        }
        if let Some(snr) = t.ref_snr_db
            && !(snr.is_finite() && snr.abs() <= 200.0)
        {
            return Err(ConfigError::new("ref-snr-db", "an SNR within ±200 dB", snr));
        }
        if !(t.path_loss_exponent.is_finite() && (1.0..=6.0).contains(&t.path_loss_exponent)) {
            return Err(ConfigError::new(
                "path-loss-exponent",
                "an exponent from 1 to 6",
                t.path_loss_exponent,
            ));
        }
        if !(t.shadow_sd_db.is_finite() && (0.0..=20.0).contains(&t.shadow_sd_db)) {
            return Err(ConfigError::new("shadow-sd-db", "a deviation from 0 to 20 dB", t.shadow_sd_db));
        }
        check_two_targets(self)?;
        Ok(Scenario { config: self.clone(), hunt, pattern: h.pattern()?, fov: h.fov_sensor()? })
    }
}

/// Two transmitters are drawn in a world of dB differences, still, always on and inside the area: the
/// cone world has no strengths to add, and the other departures are measured one at a time.
fn check_two_targets(c: &SimConfig) -> Result<(), ConfigError> {
    let t = &c.truth;
    if !(1..=2).contains(&t.targets) {
        return Err(ConfigError::new("targets", "1 or 2 transmitters", t.targets));
    }
    if !(t.second_power_db.is_finite() && t.second_power_db.abs() <= 60.0) {
        return Err(ConfigError::new("second-power-db", "a power ratio within ±60 dB", t.second_power_db));
    }
    // The separation is checked against the area only where a second is drawn: a small area of one
    // transmitter keeps the default.
    let room_m = if t.targets == 2 { c.hunt.area_m / 2.0 } else { f64::MAX };
    if !(t.target_separation_m.is_finite() && (0.0..=room_m).contains(&t.target_separation_m)) {
        return Err(ConfigError::new(
            "target-separation-m",
            format!("a distance from 0 to half the area ({} m)", c.hunt.area_m / 2.0),
            t.target_separation_m,
        ));
    }
    if !(t.carrier_spacing_hz.is_finite() && t.carrier_spacing_hz >= 0.0) {
        return Err(ConfigError::new("carrier-spacing-hz", "a spacing >= 0 Hz", t.carrier_spacing_hz));
    }
    if t.targets == 1 {
        return Ok(());
    }
    use foxhunt_core::SensorKind::{Fov, FovCalibrated, Soft};
    let db_world = matches!(c.hunt.sensor, Soft | FovCalibrated) || (c.hunt.sensor == Fov && t.antenna_world);
    if !db_world {
        return Err(ConfigError::new(
            "targets",
            "one transmitter with this sensor: two need a world of dB differences (soft, fov-calibrated, \
             or fov with --antenna-world)",
            t.targets,
        ));
    }
    let alone =
        t.duty == 1.0 && t.ref_snr_db.is_none() && t.target_speed_mps == 0.0 && t.target_outside_m.is_none();
    if !alone {
        return Err(ConfigError::new(
            "targets",
            "one transmitter with --duty, --ref-snr-db, --target-speed-mps or --target-outside-m \
             (two are still, always on and inside the area)",
            t.targets,
        ));
    }
    Ok(())
}

impl Scenario {
    /// The search area.
    pub fn area(&self) -> &Grid {
        self.hunt.area()
    }
}
