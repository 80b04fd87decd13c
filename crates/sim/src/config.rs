//! The scenario every simulated hunt runs in, with the paper's defaults.

use foxhunt_core::sensor::{BearingLikelihood, BearingSensor, FovSensor};
use foxhunt_core::{ActionSet, ConfigError, Grid, SensorModel};
use serde::{Deserialize, Serialize};

/// Which sensing modality a simulated UAV carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorKind {
    /// Field of view: the front/rear bit (the paper's sensor).
    Fov,
    /// Instantaneous bearing every tick.
    Ib,
    /// Rotate for bearing: fly to a point, rotate in place, get one bearing.
    Rfb,
}

impl SensorKind {
    pub fn name(&self) -> &'static str {
        match self {
            SensorKind::Fov => "fov",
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
    Random,
}

impl PolicyKind {
    pub fn name(&self) -> &'static str {
        match self {
            PolicyKind::Greedy => "greedy",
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
    /// Time for one RFB rotation, s.
    pub rotation_s: f64,
    /// Localized when the belief max-norm reaches this.
    pub threshold: f64,
    /// Hunts still unlocalized at this time stop and count as capped, s.
    pub max_time_s: f64,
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
            rotation_s: 24.0,
            threshold: 0.5,
            max_time_s: 2000.0,
        }
    }
}

/// A `SimConfig` turned into model objects, every field checked.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub config: SimConfig,
    pub grid: Grid,
    pub fov: FovSensor,
    pub bearing: BearingSensor,
    pub actions: ActionSet,
}

impl SimConfig {
    pub fn validate(&self) -> Result<Scenario, ConfigError> {
        let grid = Grid::square(self.area_m, self.cell_m)?;
        let fov = FovSensor::new(self.cone_width_deg, self.mistake_rate)?;
        let mode = if self.bearing_density { BearingLikelihood::Density } else { BearingLikelihood::Binned };
        let bearing = BearingSensor::new(self.bearing_sd_deg, mode)?;
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return Err(ConfigError::new("rate-hz", "a rate in (0, 1000] Hz", self.rate_hz));
        }
        let actions = ActionSet::new(self.speed_mps, 8, &self.yaw_rates_deg_s, self.hover)?;
        if !(self.rotation_s.is_finite() && self.rotation_s >= 0.0) {
            return Err(ConfigError::new("rotation-s", "a duration >= 0 s", self.rotation_s));
        }
        if !(self.threshold > 0.0 && self.threshold <= 1.0) {
            return Err(ConfigError::new("threshold", "a max-norm in (0, 1]", self.threshold));
        }
        if !(self.max_time_s.is_finite() && self.max_time_s > 0.0) {
            return Err(ConfigError::new("max-time-s", "a finite time > 0 s", self.max_time_s));
        }
        Ok(Scenario { config: self.clone(), grid, fov, bearing, actions })
    }
}

impl Scenario {
    pub fn sensor_model(&self, kind: SensorKind) -> SensorModel {
        match kind {
            SensorKind::Fov => SensorModel::Fov(self.fov),
            SensorKind::Ib | SensorKind::Rfb => SensorModel::Bearing(self.bearing.clone()),
        }
    }

    pub fn dt_s(&self) -> f64 {
        1.0 / self.config.rate_hz
    }
}
