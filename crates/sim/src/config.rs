//! The scenario every simulated hunt runs in, with the paper's defaults.

use foxhunt_core::antenna::AntennaModel;
use foxhunt_core::sensor::{BearingLikelihood, BearingSensor, CalibratedFov, FovSensor, Pattern, SoftSensor};
use foxhunt_core::{ActionSet, ConfigError, Grid, Ne, SensorModel};
use serde::{Deserialize, Serialize};

/// Which sensing modality a simulated UAV carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorKind {
    /// Field of view: the front/rear bit with the paper's cone likelihood.
    Fov,
    /// The front/rear bit with the likelihood Φ(m(b)/σ) of the antenna model.
    FovCalibrated,
    /// The front-minus-rear difference in dB with likelihood N(m(b), σ²).
    Soft,
    /// Instantaneous bearing every tick.
    Ib,
    /// Rotate for bearing: fly to a point, rotate in place, get one bearing.
    Rfb,
}

impl SensorKind {
    pub fn name(&self) -> &'static str {
        match self {
            SensorKind::Fov => "fov",
            SensorKind::FovCalibrated => "fov-calibrated",
            SensorKind::Soft => "soft",
            SensorKind::Ib => "ib",
            SensorKind::Rfb => "rfb",
        }
    }
}

/// Which controller chooses the next move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    Greedy,
    TwoStep,
    Random,
}

impl PolicyKind {
    pub fn name(&self) -> &'static str {
        match self {
            PolicyKind::Greedy => "greedy",
            PolicyKind::TwoStep => "two-step",
            PolicyKind::Random => "random",
        }
    }
}

/// Every number a simulated hunt depends on. `Default` is the paper's setting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Side of the square search area, m.
    pub area_m: f64,
    pub cell_m: f64,
    /// FOV cone width α, degrees.
    pub cone_width_deg: f64,
    /// FOV mistake rate μ.
    pub mistake_rate: f64,
    /// Bearing noise σ of the IB and RFB sensors, degrees.
    pub bearing_sd_deg: f64,
    /// Use the Gaussian density of the bearing reading instead of the 10° bin mass.
    pub bearing_density: bool,
    /// Observations per second (FOV and IB).
    pub rate_hz: f64,
    pub speed_mps: f64,
    /// Yaw-rate magnitudes, each used in both directions.
    pub yaw_rates_deg_s: Vec<f64>,
    /// Add the hover actions (speed 0) to the action set.
    pub hover: bool,
    /// Weight of the planner's bonus for closing on the transmitter, nats (`foxhunt_core::Approach`;
    /// 0: information only, the paper's planner).
    pub approach_nats: f64,
    /// Time for one RFB rotation, s.
    pub rotation_s: f64,
    /// Localized when the belief max-norm reaches this.
    pub threshold: f64,
    /// Hunts still unlocalized at this time stop and count as capped, s.
    pub max_time_s: f64,
    /// Noise σ of the soft difference (and of the bit it gives), dB.
    pub soft_sd_db: f64,
    /// The antenna-pair model of the `soft` and `fov-calibrated` sensors and of the simulated world's
    /// dB differences; `None` is the shipped default.
    pub antenna_model: Option<AntennaModel>,
    /// Likelihood samples per cell along each axis in the filter (1: at the centre, the paper).
    pub subcells: usize,
    /// Extra ring around the search area holding the "transmitter is outside" hypothesis, m (0: none).
    pub outside_margin_m: f64,
    /// Prior probability that the transmitter is in that ring.
    pub outside_prior: f64,
    /// The vehicle stays within the search area grown by this margin, m (`None`: it may fly anywhere,
    /// as in the paper's simulation).
    pub geofence_margin_m: Option<f64>,
    /// Prior standard deviation of the soft sensor's residual channel offset, dB, marginalised by the
    /// filter (`Hunt::with_offset_prior`; 0: the calibrated offset is exact).
    pub offset_prior_sd_db: f64,
    /// The simulated world, where it differs from the model the filter assumes.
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
}

impl Default for TruthConfig {
    fn default() -> Self {
        Self {
            antenna_world: false,
            mistake_rate: None,
            soft_sd_db: None,
            offset_error_db: 0.0,
            noise_rho: 0.0,
            target_outside_m: None,
        }
    }
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            area_m: 200.0,
            cell_m: 5.0,
            cone_width_deg: 120.0,
            mistake_rate: 0.1,
            bearing_sd_deg: 5.0,
            bearing_density: false,
            rate_hz: 1.0,
            speed_mps: 5.0,
            yaw_rates_deg_s: vec![0.0, 10.0],
            hover: false,
            approach_nats: 0.0,
            rotation_s: 24.0,
            threshold: 0.5,
            max_time_s: 2000.0,
            soft_sd_db: 5.0,
            antenna_model: None,
            subcells: 1,
            outside_margin_m: 0.0,
            outside_prior: 0.0,
            offset_prior_sd_db: 0.0,
            geofence_margin_m: None,
            truth: TruthConfig::default(),
        }
    }
}

/// A named starting point for every option: `Paper` is the paper's model exactly; `Product` is the
/// best configuration measured (see the README's "Beyond the paper").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    Paper,
    Product,
}

/// The product preset's approach weight, chosen by a paired sweep (README, "Beyond the paper").
pub const PRODUCT_APPROACH_NATS: f64 = 0.3;

impl Preset {
    /// The sensor a study uses when none is named: the paper's bit, or the product's dB difference
    /// (the same two antennas and dongles; it keeps what the bit throws away).
    pub fn default_sensor(&self) -> SensorKind {
        match self {
            Preset::Paper => SensorKind::Fov,
            Preset::Product => SensorKind::Soft,
        }
    }
}

impl SimConfig {
    pub fn preset(preset: Preset) -> Self {
        match preset {
            Preset::Paper => Self::default(),
            Preset::Product => Self {
                yaw_rates_deg_s: vec![0.0, 10.0, 30.0, 60.0],
                approach_nats: PRODUCT_APPROACH_NATS,
                subcells: 4,
                outside_margin_m: 50.0,
                outside_prior: 0.05,
                geofence_margin_m: Some(50.0),
                ..Self::default()
            },
        }
    }
}

/// A `SimConfig` turned into model objects, every field checked.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub config: SimConfig,
    /// The search area.
    pub area: Grid,
    /// The filter's grid: the search area plus the outside ring, if any.
    pub grid: Grid,
    pub fov: FovSensor,
    pub bearing: BearingSensor,
    pub pattern: Pattern,
    pub actions: ActionSet,
    /// Per filter cell: inside the search area (not in the outside ring). Read every tick by the
    /// termination test, so computed once.
    in_area: Vec<bool>,
}

impl SimConfig {
    pub fn validate(&self) -> Result<Scenario, ConfigError> {
        let area = Grid::square(self.area_m, self.cell_m)?;
        let margin = self.outside_margin_m;
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(ConfigError::new("outside-margin-m", "a distance >= 0 m", margin));
        }
        let grid = if margin > 0.0 {
            let side = self.area_m + 2.0 * margin;
            Grid::new(Ne::new(-margin, -margin), side, side, self.cell_m)
                .map_err(|e| ConfigError::new("outside-margin-m", "a whole number of cells", e.value))?
        } else {
            area.clone()
        };
        if !(0.0..1.0).contains(&self.outside_prior) || (margin > 0.0) != (self.outside_prior > 0.0) {
            return Err(ConfigError::new(
                "outside-prior",
                "a probability in (0, 1) with a margin, 0 without one",
                self.outside_prior,
            ));
        }
        if !(1..=16).contains(&self.subcells) {
            return Err(ConfigError::new("subcells", "1 to 16 samples per cell side", self.subcells));
        }
        let model = self.antenna_model.clone().unwrap_or_else(foxhunt_core::antenna::default_model);
        let pattern = Pattern::new(&model, Some(self.soft_sd_db))?;
        let t = &self.truth;
        if let Some(mu) = t.mistake_rate {
            FovSensor::new(self.cone_width_deg, mu)
                .map_err(|_| ConfigError::new("true-mistake-rate", "a probability in [0, 0.5)", mu))?;
        }
        if let Some(sd) = t.soft_sd_db {
            foxhunt_core::error::positive("true-soft-sd-db", sd)?;
        }
        if !t.offset_error_db.is_finite() {
            return Err(ConfigError::new("offset-error-db", "a finite value", t.offset_error_db));
        }
        if !(t.noise_rho >= 0.0 && t.noise_rho < 1.0) {
            return Err(ConfigError::new("noise-rho", "a correlation in [0, 1)", t.noise_rho));
        }
        if let Some(d) = t.target_outside_m {
            foxhunt_core::error::positive("target-outside-m", d)?;
        }
        let fov = FovSensor::new(self.cone_width_deg, self.mistake_rate)?;
        let mode = if self.bearing_density { BearingLikelihood::Density } else { BearingLikelihood::Binned };
        let bearing = BearingSensor::new(self.bearing_sd_deg, mode)?;
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return Err(ConfigError::new("rate-hz", "a rate in (0, 1000] Hz", self.rate_hz));
        }
        let actions = ActionSet::new(self.speed_mps, 8, &self.yaw_rates_deg_s, self.hover)?;
        if let Some(m) = self.geofence_margin_m {
            if !(m.is_finite() && m >= 0.0) {
                return Err(ConfigError::new("geofence-margin-m", "a distance >= 0 m", m));
            }
        }
        if !(self.offset_prior_sd_db.is_finite() && self.offset_prior_sd_db >= 0.0) {
            return Err(ConfigError::new(
                "offset-prior-sd-db",
                "a deviation >= 0 dB",
                self.offset_prior_sd_db,
            ));
        }
        if !(self.approach_nats.is_finite() && self.approach_nats >= 0.0) {
            return Err(ConfigError::new("approach-nats", "a weight >= 0 nats", self.approach_nats));
        }
        if !(self.rotation_s.is_finite() && self.rotation_s >= 0.0) {
            return Err(ConfigError::new("rotation-s", "a duration >= 0 s", self.rotation_s));
        }
        if !(self.threshold > 0.0 && self.threshold <= 1.0) {
            return Err(ConfigError::new("threshold", "a max-norm in (0, 1]", self.threshold));
        }
        if !(self.max_time_s.is_finite() && self.max_time_s > 0.0) {
            return Err(ConfigError::new("max-time-s", "a finite time > 0 s", self.max_time_s));
        }
        let in_area = (0..grid.len()).map(|i| area.contains(grid.centre(i))).collect();
        Ok(Scenario { config: self.clone(), area, grid, fov, bearing, pattern, actions, in_area })
    }
}

impl Scenario {
    pub fn sensor_model(&self, kind: SensorKind) -> SensorModel {
        match kind {
            SensorKind::Fov => SensorModel::Fov(self.fov),
            SensorKind::FovCalibrated => SensorModel::FovCalibrated(CalibratedFov::new(self.pattern.clone())),
            SensorKind::Soft => SensorModel::Soft(SoftSensor::new(self.pattern.clone())),
            SensorKind::Ib | SensorKind::Rfb => SensorModel::Bearing(self.bearing.clone()),
        }
    }

    pub fn dt_s(&self) -> f64 {
        1.0 / self.config.rate_hz
    }

    /// The filter's prior: uniform over the search area, `outside_prior` spread evenly over the ring.
    pub fn prior(&self) -> foxhunt_core::Belief {
        if self.config.outside_margin_m == 0.0 {
            return foxhunt_core::Belief::uniform(self.grid.clone());
        }
        let inside = (0..self.grid.len()).filter(|&i| self.in_area(i)).count() as f64;
        let outside = self.grid.len() as f64 - inside;
        let p_out = self.config.outside_prior;
        let weights = (0..self.grid.len())
            .map(|i| if self.in_area(i) { (1.0 - p_out) / inside } else { p_out / outside })
            .collect();
        // Positive finite weights, one per cell: cannot fail.
        foxhunt_core::Belief::from_weights(self.grid.clone(), weights).expect("valid prior")
    }

    /// The box the vehicle may fly in, if any.
    pub fn geofence(&self) -> Option<foxhunt_core::Geofence> {
        let m = self.config.geofence_margin_m?;
        let (lo, hi) = (self.area.origin(), self.area.far_corner());
        Some(foxhunt_core::Geofence::new(lo - Ne::new(m, m), hi + Ne::new(m, m)))
    }

    /// Whether filter cell `i` lies inside the search area (not in the outside ring).
    pub fn in_area(&self, i: usize) -> bool {
        self.in_area[i]
    }
}
