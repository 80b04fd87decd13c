//! `HuntConfig`: every setting a hunt depends on, with the `paper` and `product` presets. It is the
//! only way a `Hunt` is built, so simulation, the demo, real flight and replay cannot disagree about a
//! setting: each adapter reads one `HuntConfig` (from a preset, `foxhunt.toml` and CLI flags) and
//! hands it to `Hunt::new`.
//!
//! Every field has a default (the paper's model); a file or a flag only names what it changes. The
//! TOML keys are the field names below; CLI flags spell them with dashes (`cone_width_deg` is
//! `--cone-width-deg`), and errors name the option that way.

use serde::{Deserialize, Serialize};

use crate::action::ActionSet;
use crate::antenna::AntennaModel;
use crate::error::ConfigError;
use crate::geometry::Ne;
use crate::grid::Grid;
use crate::link::Link;
use crate::planner::Planner;
use crate::sensor::{
    BearingLikelihood, BearingSensor, CalibratedFov, FovSensor, Pattern, SensorModel, SoftSensor,
};

/// Which sensing modality the vehicle carries.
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
    pub const ALL: [SensorKind; 5] =
        [SensorKind::Fov, SensorKind::FovCalibrated, SensorKind::Soft, SensorKind::Ib, SensorKind::Rfb];

    pub fn name(&self) -> &'static str {
        match self {
            SensorKind::Fov => "fov",
            SensorKind::FovCalibrated => "fov-calibrated",
            SensorKind::Soft => "soft",
            SensorKind::Ib => "ib",
            SensorKind::Rfb => "rfb",
        }
    }

    /// Whether two antennas and two dongles can feed it (every sensor but the bearing ones, which need
    /// beam steering or a rotation and a bearing estimator).
    pub fn from_two_antennas(&self) -> bool {
        matches!(self, SensorKind::Fov | SensorKind::FovCalibrated | SensorKind::Soft)
    }
}

impl std::str::FromStr for SensorKind {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, ConfigError> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| ConfigError::new("sensor", "fov, fov-calibrated, soft, ib or rfb", s))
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

impl Preset {
    pub const ALL: [Preset; 2] = [Preset::Paper, Preset::Product];

    pub fn name(&self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Product => "product",
        }
    }
}

impl std::str::FromStr for Preset {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, ConfigError> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| ConfigError::new("preset", "paper or product", s))
    }
}

/// The product preset's approach weight, chosen by a paired sweep (README, "Beyond the paper").
pub const PRODUCT_APPROACH_NATS: f64 = 0.3;

/// The product preset's second-source threshold (`second_source_threshold`), set from simulated
/// single-source hunts (README, "Two transmitters on one frequency").
pub const PRODUCT_SECOND_SOURCE_THRESHOLD: f64 = 10.0;

/// The duties the product preset's link model weighs (`assumed_duty_hypotheses`), set by paired
/// trials (README, "Weak and intermittent transmitters").
pub const PRODUCT_DUTY_HYPOTHESES: [f64; 4] = [1.0, 0.5, 0.25, 0.1];

/// The most channel-offset hypotheses the soft sensor's filter may weigh (`offset_prior_sd_db`).
pub const MAX_OFFSET_HYPOTHESES: i64 = 121;

/// The most flight directions the planner may choose among (a degree apart).
pub const MAX_DIRECTIONS: usize = 360;

/// The most values each other model-hypothesis list may hold (`sd_scale_hypotheses`, `rho_hypotheses`,
/// `mistake_rate_hypotheses`).
pub const MAX_LIST_HYPOTHESES: usize = 16;

/// The largest motion deviation the filter takes (`motion_sd_mps`): a car's speed. Above it a belief
/// blurs over the area in a few ticks and says nothing.
pub const MAX_MOTION_SD_MPS: f64 = 30.0;

/// The most cells the filter may hold (the outside ring and the sub-cells included): 2048², 32 MiB
/// per buffer of the belief, far more than any search area needs at metre resolution.
pub const MAX_FILTER_CELLS: usize = 1 << 22;

/// Every number a hunt depends on. `Default` is the paper's setting (`Preset::Paper`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HuntConfig {
    /// Sensing modality [paper fov; product soft].
    pub sensor: SensorKind,
    /// Planner [greedy].
    pub planner: Planner,
    /// Side of the square search area, m [200].
    pub area_m: f64,
    /// Cell size, m [5].
    pub cell_m: f64,
    /// FOV cone width α, degrees [120].
    pub cone_width_deg: f64,
    /// FOV mistake rate μ [0.1].
    pub mistake_rate: f64,
    /// Bearing noise σ of the IB and RFB sensors, degrees [5].
    pub bearing_sd_deg: f64,
    /// Use the Gaussian density of a bearing reading instead of the paper's 10° bin mass [false].
    pub bearing_density: bool,
    /// Observations per second (every sensor but RFB) [1].
    pub rate_hz: f64,
    /// Cruise speed, m/s [5].
    pub speed_mps: f64,
    /// Flight directions the planner chooses among, evenly spaced from north [paper 8].
    pub directions: usize,
    /// Yaw-rate magnitudes, each used in both directions, deg/s [paper 0,10; product 0,10,30,60].
    pub yaw_rates_deg_s: Vec<f64>,
    /// Add the hover actions (speed 0) to the action set [false].
    pub hover: bool,
    /// Weight of the planner's bonus for closing on the transmitter, nats (`Approach`; 0: information
    /// only, the paper's planner) [paper 0; product 0.3].
    pub approach_nats: f64,
    /// Time for one RFB rotation, s [24].
    pub rotation_s: f64,
    /// Localized when one cell's belief (the max-norm) reaches this, or with `claim_radius_m` the
    /// belief within that radius of the most probable cell [0.5].
    pub threshold: f64,
    /// Claim "within this many metres of the most probable cell" instead of "in that cell": the
    /// hunt concludes when the mass within the radius reaches `threshold` (0: one cell, the paper's
    /// max-norm rule). For a moving transmitter, whose belief a cell cannot hold [0].
    pub claim_radius_m: f64,
    /// With sub-cells and no claim radius: claim a square of one cell's side at any sub-cell offset
    /// (`square`), not only one of the grid's cells; `threshold` is then the square's mass. A
    /// transmitter near a cell's corner no longer has to be pinned to one side of it (false: the
    /// paper's max-norm, one cell) [paper false; product true].
    pub claim_squares: bool,
    /// A verdict stands only once the same claim (cell, or outside) has held for this many more
    /// observations, where it is contested (`hunt::CONTESTED_OUTSIDE_MASS`,
    /// `contested_wide_noise_weight`) [paper 0; product 1].
    pub confirm_observations: u32,
    /// No location is claimed while the outside ring holds more than this share of the belief
    /// farther than `hunt::VETO_RADIUS_CELLS` cells from it: a transmitter beyond the area was
    /// claimed inside, 30–130 m off, by beliefs that still put 3–37% outside (1: never) [paper 1;
    /// product 0.02].
    pub outside_veto_mass: f64,
    /// A location claimed while the noise hypotheses wider than the narrowest σ hold this much of the
    /// weight is contested too (`confirm_observations`): a square claimed on a few readings of a
    /// noisier sky than the bench's was claimed too soon (σ 8 dB where the model says 5: cred95 0.898;
    /// 0.904 with the rule, README) (1: never) [paper 1; product 0.2].
    pub contested_wide_noise_weight: f64,
    /// A hunt not concluded by this time stops with the verdict "capped", s [2000].
    pub max_time_s: f64,
    /// Noise σ of the front-minus-rear difference (`soft`, `fov-calibrated`), dB [5].
    pub soft_sd_db: f64,
    /// The antenna-pair model of the `soft` and `fov-calibrated` sensors, and the calibrated channel
    /// offset the radio removes from every difference; `None` is the shipped default
    /// (`antenna::default_model`).
    pub antenna_model: Option<AntennaModel>,
    /// Filter samples per cell side: the filter runs on cells this many times finer and reports their
    /// sums (1: the paper's centre-only likelihood) [paper 1; product 4].
    pub subcells: usize,
    /// Ring around the search area holding the "transmitter is outside" hypothesis, m (0: none)
    /// [paper 0; product 50].
    pub outside_margin_m: f64,
    /// Prior probability that the transmitter is in that ring [paper 0; product 0.05].
    pub outside_prior: f64,
    /// The planner keeps the vehicle within the search area grown by this margin, m (none: it may
    /// fly anywhere, as in the paper's simulation) [paper none; product 50].
    pub geofence_margin_m: Option<f64>,
    /// Prior standard deviation of the soft sensor's residual channel offset, dB, marginalised by the
    /// filter (0: the calibrated offset is exact) [paper 0; product 1].
    pub offset_prior_sd_db: f64,
    /// Scales of the noise σ the filter weighs, equally likely a priori (`hypotheses`; empty: σ is
    /// `soft_sd_db` exactly) [paper none; product 1,1.6].
    pub sd_scale_hypotheses: Vec<f64>,
    /// Prior weights of those scales, relative, one per scale (empty: equal) [product 3,1].
    pub sd_scale_weights: Vec<f64>,
    /// AR(1) correlations of the soft noise from one period to the next that the filter weighs,
    /// equally likely a priori (empty: white noise) [none].
    pub rho_hypotheses: Vec<f64>,
    /// Mistake rates of the cone model the filter weighs, equally likely a priori (empty: exactly
    /// `mistake_rate`) [none].
    pub mistake_rate_hypotheses: Vec<f64>,
    /// Share of soft readings (and calibrated bits) that carry no information about the transmitter:
    /// the robust likelihood's uniform part ε [0].
    pub outlier_fraction: f64,
    /// Standard deviation of the error on each horizontal axis of the pose the filter is given, m: it
    /// widens the soft likelihood of cells near the vehicle, whose bearing it makes uncertain [0].
    pub assumed_pose_sd_m: f64,
    /// The transmitter moves: a random walk whose displacement on each axis over Δt has deviation
    /// this × √(Δt / 1 s), m (`motion`; 0: it stands still, the paper's assumption) [0].
    pub motion_sd_mps: f64,
    /// The link model (`link`): the distance at which the transmitter, when on the air, is heard half
    /// the time (the louder channel at the radio's SNR margin). With it a tick of silence (below the
    /// margin) tells the filter the transmitter is unlikely to be close, and a reading that it is
    /// near enough to be heard; the planner weighs each action's information by the chance it is
    /// heard there (none: every tick below the margin is ignored, the paper's assumption) [none].
    pub assumed_range_m: Option<f64>,
    /// Scales of `assumed_range_m` the filter weighs, equally likely a priori, like the σ scales: a
    /// range is rarely known better than a factor of two, and a wrong one misleads (`hypotheses`;
    /// empty: the range exactly) [paper none; product 0.5,1,2].
    pub assumed_range_scales: Vec<f64>,
    /// The link model's path-loss exponent n: 10 n dB per decade of distance (2 in free space) [2].
    pub assumed_path_loss_exponent: f64,
    /// The link model's tick-to-tick deviation of the SNR (fading, shadowing), dB [4].
    pub assumed_shadow_sd_db: f64,
    /// The link model's share of ticks the transmitter is on the air (a duty-cycled or bursty
    /// source) [1].
    pub assumed_duty: f64,
    /// Duties the link model weighs, equally likely a priori, in place of `assumed_duty`: a collar's
    /// or a hiker's radio's duty is rarely known, and one assumed too high reads every tick off the
    /// air as "not within hearing" (`hypotheses`; empty: `assumed_duty` exactly; giving
    /// `assumed_duty` alone empties it) [paper none; product 1,0.5,0.25,0.1].
    pub assumed_duty_hypotheses: Vec<f64>,
    /// Two transmitters on one frequency (`peel`): when a location is claimed, the soft readings so
    /// far are checked against one transmitter there, and when the best second transmitter lowers
    /// their sum of squared standardised residuals by this much or more, the located one is explained
    /// away and the hunt goes on for the other (none: no check, one transmitter assumed; it runs only
    /// with the soft sensor, no link model and a still transmitter, `checks_second_source`) [paper
    /// none; product 10; 0: always look].
    pub second_source_threshold: Option<f64>,
    /// Powers of a second transmitter over the located one's that the check and the peel weigh, dB,
    /// equally likely [-6,0,6].
    pub second_power_hypotheses_db: Vec<f64>,
    /// The longest the hunt looks for a second transmitter once the check has found one, s: past
    /// it, the first stands alone [40].
    pub second_source_look_s: f64,
}

impl Default for HuntConfig {
    fn default() -> Self {
        Self {
            sensor: SensorKind::Fov,
            planner: Planner::Greedy,
            area_m: 200.0,
            cell_m: 5.0,
            cone_width_deg: 120.0,
            mistake_rate: 0.1,
            bearing_sd_deg: 5.0,
            bearing_density: false,
            rate_hz: 1.0,
            speed_mps: 5.0,
            directions: 8,
            yaw_rates_deg_s: vec![0.0, 10.0],
            hover: false,
            approach_nats: 0.0,
            rotation_s: 24.0,
            threshold: 0.5,
            claim_radius_m: 0.0,
            claim_squares: false,
            confirm_observations: 0,
            outside_veto_mass: 1.0,
            contested_wide_noise_weight: 1.0,
            max_time_s: 2000.0,
            soft_sd_db: 5.0,
            antenna_model: None,
            subcells: 1,
            outside_margin_m: 0.0,
            outside_prior: 0.0,
            geofence_margin_m: None,
            offset_prior_sd_db: 0.0,
            sd_scale_hypotheses: Vec::new(),
            sd_scale_weights: Vec::new(),
            rho_hypotheses: Vec::new(),
            mistake_rate_hypotheses: Vec::new(),
            outlier_fraction: 0.0,
            assumed_pose_sd_m: 0.0,
            motion_sd_mps: 0.0,
            assumed_range_m: None,
            assumed_range_scales: Vec::new(),
            assumed_path_loss_exponent: 2.0,
            assumed_shadow_sd_db: 4.0,
            assumed_duty: 1.0,
            assumed_duty_hypotheses: Vec::new(),
            second_source_threshold: None,
            second_power_hypotheses_db: vec![-6.0, 0.0, 6.0],
            second_source_look_s: 40.0,
        }
    }
}

impl HuntConfig {
    pub fn preset(preset: Preset) -> Self {
        match preset {
            Preset::Paper => Self::default(),
            Preset::Product => Self {
                // The same two antennas and dongles; the difference keeps what the bit throws away.
                sensor: SensorKind::Soft,
                yaw_rates_deg_s: vec![0.0, 10.0, 30.0, 60.0],
                approach_nats: PRODUCT_APPROACH_NATS,
                subcells: 4,
                outside_margin_m: 50.0,
                outside_prior: 0.05,
                geofence_margin_m: Some(50.0),
                // Honest when the sky is noisier than the bench (issue 14): σ or 1.6 σ, 3 : 1.
                sd_scale_hypotheses: vec![1.0, 1.6],
                sd_scale_weights: vec![3.0, 1.0],
                // A dongle's gain drifts after its calibration: a residual channel offset of about
                // 1 dB, weighed as 7 hypotheses 1 dB apart (README, "The channel offset weighed").
                offset_prior_sd_db: 1.0,
                // Weighed only with a link model (`assumed_range_m`): a range given as a guess, and
                // a duty not known at all (README, "Weak and intermittent transmitters").
                assumed_range_scales: vec![0.5, 1.0, 2.0],
                assumed_duty_hypotheses: PRODUCT_DUTY_HYPOTHESES.to_vec(),
                // A location claimed while the outside hypothesis still holds 1% must hold for one
                // more observation.
                confirm_observations: 1,
                // Claim the best-placed cell-sized square, but not while the ring far from it
                // still holds 2% (README, "A claimed square").
                claim_squares: true,
                outside_veto_mass: 0.02,
                contested_wide_noise_weight: 0.2,
                second_source_threshold: Some(PRODUCT_SECOND_SOURCE_THRESHOLD),
                ..Self::default()
            },
        }
    }

    /// Parses a TOML table of fields, each one missing taken from `base` (a preset, say), and
    /// checks the result. Unknown keys are errors.
    pub fn from_toml_over(base: &HuntConfig, text: &str) -> Result<Self, ConfigFileError> {
        let patch: toml::Table = toml::from_str(text)?;
        Self::from_table_over(base, patch)
    }

    /// `base` with the fields of `patch` replaced, checked.
    pub fn from_table_over(base: &HuntConfig, patch: toml::Table) -> Result<Self, ConfigFileError> {
        let mut table = toml::Table::try_from(base).map_err(|e| ConfigFileError::Write(e.to_string()))?;
        let given: Vec<String> = patch.keys().cloned().collect();
        for (key, value) in patch {
            table.insert(key, value);
        }
        let mut config: HuntConfig = table.try_into()?;
        config.follow_given(|key| given.iter().any(|k| k == key));
        config.validate()?;
        Ok(config)
    }

    /// Settings that belong to others follow them, for flags and files alike (`given`: whether a
    /// field, by its name here, was given): new `sd_scale_hypotheses` given without `sd_scale_weights`
    /// are weighed equally, not by the weights of the list they replace; an `assumed_duty` given
    /// without `assumed_duty_hypotheses` is the duty, exactly, not one the product's list replaces.
    pub fn follow_given(&mut self, given: impl Fn(&str) -> bool) {
        if given("sd_scale_hypotheses") && !given("sd_scale_weights") {
            self.sd_scale_weights.clear();
        }
        if given("assumed_duty") && !given("assumed_duty_hypotheses") {
            self.assumed_duty_hypotheses.clear();
        }
    }

    /// The TOML text `from_toml_over` reads back (every field; `None`s left out).
    pub fn to_toml_string(&self) -> Result<String, ConfigFileError> {
        toml::to_string(self).map_err(|e| ConfigFileError::Write(e.to_string()))
    }

    /// The antenna model in force: the configured one or the shipped default.
    pub fn antenna_model(&self) -> AntennaModel {
        self.antenna_model.clone().unwrap_or_else(crate::antenna::default_model)
    }

    /// The antenna model tabulated with the configured noise σ (what `soft` and `fov-calibrated` use).
    pub fn pattern(&self) -> Result<Pattern, ConfigError> {
        Pattern::new(&self.antenna_model(), Some(self.soft_sd_db))
    }

    /// The paper's cone model with the configured α and μ.
    /// The link model, if `assumed_range_m` sets one; its other fields are checked either way.
    pub fn link(&self) -> Result<Option<Link>, ConfigError> {
        self.link_at(1.0, self.assumed_duty)
    }

    /// The duties the link model weighs: `assumed_duty_hypotheses`, or `assumed_duty` alone.
    pub fn duties(&self) -> Vec<f64> {
        match self.assumed_duty_hypotheses.is_empty() {
            true => vec![self.assumed_duty],
            false => self.assumed_duty_hypotheses.clone(),
        }
    }

    /// Whether the second-source check runs: it reads soft differences, and its peel's model has no
    /// silences or motion in it, so with another sensor, a link model or a moving transmitter it is
    /// off (the product preset keeps its threshold through such changes).
    pub fn checks_second_source(&self) -> bool {
        self.second_source_threshold.is_some()
            && self.sensor == SensorKind::Soft
            && self.assumed_range_m.is_none()
            && self.motion_sd_mps == 0.0
    }

    /// The link model with its range scaled by `scale` and on the air a share `duty` of the ticks (a
    /// range and a duty hypothesis, `assumed_range_scales` and `assumed_duty_hypotheses`).
    pub fn link_at(&self, scale: f64, duty: f64) -> Result<Option<Link>, ConfigError> {
        let link = Link::new(
            scale * self.assumed_range_m.unwrap_or(100.0),
            self.assumed_path_loss_exponent,
            self.assumed_shadow_sd_db,
            duty,
        )?;
        Ok(self.assumed_range_m.is_some().then_some(link))
    }

    pub fn fov_sensor(&self) -> Result<FovSensor, ConfigError> {
        FovSensor::new(self.cone_width_deg, self.mistake_rate)
    }

    /// The time between observations (for RFB: between planning decisions is variable), s.
    pub fn dt_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// The search area: a square of `area_m` with its south-west corner at the local origin.
    pub fn area(&self) -> Result<Grid, ConfigError> {
        Grid::square(self.area_m, self.cell_m)
    }

    /// The box the vehicle may fly in, if any: the area grown by `geofence_margin_m`.
    pub fn geofence(&self) -> Option<crate::Geofence> {
        let m = self.geofence_margin_m?;
        Some(crate::Geofence::new(Ne::new(-m, -m), Ne::new(self.area_m + m, self.area_m + m)))
    }

    /// The largest offset prior deviation whose hypotheses fit the bounds, dB (for the error that
    /// refuses a larger one).
    fn max_offset_prior_sd_db(&self, sigma_db: f64, filter_cells: f64) -> f64 {
        use crate::hypotheses::{OFFSET_SPAN_SD, OFFSET_STEP_SD};
        let by_cells = ((MAX_FILTER_CELLS as f64 * 16.0 / filter_cells).floor() as i64 - 1) / 2;
        let half = ((MAX_OFFSET_HYPOTHESES - 1) / 2).min(by_cells).max(0);
        half as f64 * OFFSET_STEP_SD * sigma_db / OFFSET_SPAN_SD
    }

    /// The model-hypothesis lists (`hypotheses`): each value in range, at most `MAX_LIST_HYPOTHESES`
    /// long; their product is bounded in `build`, on the set the filter will weigh.
    fn check_hypothesis_lists(&self) -> Result<(), ConfigError> {
        let (sd_min, sd_max) = crate::antenna::SIGMA_RANGE_DB;
        check_list(
            "sd-scale-hypotheses",
            &self.sd_scale_hypotheses,
            "scales of soft-sd-db that keep σ within the antenna model's bounds",
            |s| (sd_min..=sd_max).contains(&(s * self.soft_sd_db)),
        )?;
        check_list("assumed-range-scales", &self.assumed_range_scales, "scales from 0.1 to 10", |s| {
            (0.1..=10.0).contains(&s)
        })?;
        check_list(
            "assumed-duty-hypotheses",
            &self.assumed_duty_hypotheses,
            "shares of ticks in (0, 1]",
            |d| d > 0.0 && d <= 1.0,
        )?;
        // Both given: one of them would be ignored without a word.
        if !self.assumed_duty_hypotheses.is_empty() && self.assumed_duty != 1.0 {
            return Err(ConfigError::new(
                "assumed-duty",
                "either assumed-duty (a known duty) or assumed-duty-hypotheses (duties weighed), not both",
                self.assumed_duty,
            ));
        }
        check_list("rho-hypotheses", &self.rho_hypotheses, "correlations in [0, 1)", |r| {
            (0.0..1.0).contains(&r)
        })?;
        check_list(
            "mistake-rate-hypotheses",
            &self.mistake_rate_hypotheses,
            "probabilities in [0, 0.5)",
            |m| (0.0..0.5).contains(&m),
        )?;
        let weights = &self.sd_scale_weights;
        if !weights.is_empty()
            && (weights.len() != self.sd_scale_hypotheses.len()
                || weights.iter().any(|w| !(w.is_finite() && *w > 0.0)))
        {
            return Err(ConfigError::new(
                "sd-scale-weights",
                format!("{} weights > 0, one per sd-scale-hypotheses value", self.sd_scale_hypotheses.len()),
                format!("{weights:?}"),
            ));
        }
        if !(0.0..0.5).contains(&self.outlier_fraction) {
            return Err(ConfigError::new("outlier-fraction", "a share in [0, 0.5)", self.outlier_fraction));
        }
        if !(self.assumed_pose_sd_m.is_finite() && self.assumed_pose_sd_m >= 0.0) {
            return Err(ConfigError::new("assumed-pose-sd-m", "a deviation >= 0 m", self.assumed_pose_sd_m));
        }
        self.check_second_source()
    }

    /// The second-source check's settings.
    fn check_second_source(&self) -> Result<(), ConfigError> {
        let powers = &self.second_power_hypotheses_db;
        check_list("second-power-hypotheses-db", powers, "powers within ±30 dB", |p| {
            (-30.0..=30.0).contains(&p)
        })?;
        let look_s = self.second_source_look_s;
        if !(look_s.is_finite() && look_s > 0.0) {
            return Err(ConfigError::new("second-source-look-s", "a time > 0 s", look_s));
        }
        let Some(threshold) = self.second_source_threshold else {
            return Ok(());
        };
        if !(threshold.is_finite() && threshold >= 0.0) {
            return Err(ConfigError::new("second-source-threshold", "a threshold >= 0", threshold));
        }
        if powers.is_empty() {
            return Err(ConfigError::new(
                "second-power-hypotheses-db",
                "at least one power with second-source-threshold",
                "none",
            ));
        }
        Ok(())
    }

    /// Checks every field, naming the option of the first one out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.build().map(|_| ())
    }

    /// The model objects of this configuration, every field checked.
    pub(crate) fn build(&self) -> Result<Built, ConfigError> {
        let area = self.area()?;
        let margin = self.outside_margin_m;
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(ConfigError::new("outside-margin-m", "a distance >= 0 m", margin));
        }
        let grid = if margin > 0.0 {
            let side = self.area_m + 2.0 * margin;
            Grid::new(Ne::new(-margin, -margin), side, side, self.cell_m).map_err(|e| {
                ConfigError::new(
                    "outside-margin-m",
                    format!("a ring that keeps the grid whole ({}: {})", e.name, e.expected),
                    margin,
                )
            })?
        } else {
            area.clone()
        };
        // The filter's size, named by the setting that made it too big: the area, its ring, or the
        // sub-cells.
        let too_many = |what: &str, cells: f64| format!("at most {MAX_FILTER_CELLS} {what}, not {cells}");
        if area.len() > MAX_FILTER_CELLS {
            return Err(ConfigError::new(
                "area-m",
                too_many(&format!("cells of cell-m {} m in the area", self.cell_m), area.len() as f64),
                self.area_m,
            ));
        }
        if grid.len() > MAX_FILTER_CELLS {
            return Err(ConfigError::new(
                "outside-margin-m",
                too_many("cells with the outside ring", grid.len() as f64),
                margin,
            ));
        }
        let filter_cells = grid.len() as f64 * (self.subcells as f64).powi(2);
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
        if filter_cells > MAX_FILTER_CELLS as f64 {
            return Err(ConfigError::new(
                "subcells",
                too_many(&format!("fine cells ({} cells × subcells²)", grid.len()), filter_cells),
                self.subcells,
            ));
        }
        // The antenna model's own bounds on σ: outside them the soft likelihood's 1/σ² and its
        // planner's tables leave the range where they are finite and small.
        let (sd_min, sd_max) = crate::antenna::SIGMA_RANGE_DB;
        if !(sd_min..=sd_max).contains(&self.soft_sd_db) {
            return Err(ConfigError::new(
                "soft-sd-db",
                format!("a deviation from {sd_min} to {sd_max} dB"),
                self.soft_sd_db,
            ));
        }
        let pattern = self.pattern()?;
        if self.sensor == SensorKind::Soft
            && let Some(half) = crate::hypotheses::offset_half_span(self.offset_prior_sd_db, pattern.sd_db())
        {
            let hypotheses = 2 * half + 1;
            if hypotheses > MAX_OFFSET_HYPOTHESES
                || hypotheses as f64 * filter_cells > MAX_FILTER_CELLS as f64 * 16.0
            {
                return Err(ConfigError::new(
                    "offset-prior-sd-db",
                    format!(
                        "a deviation of at most {} dB with soft-sd-db {} dB ({MAX_OFFSET_HYPOTHESES} offset hypotheses, \
                         {} fine cells each)",
                        self.max_offset_prior_sd_db(pattern.sd_db(), filter_cells),
                        pattern.sd_db(),
                        filter_cells
                    ),
                    self.offset_prior_sd_db,
                ));
            }
        }
        self.check_hypothesis_lists()?;
        let fov = self.fov_sensor()?;
        let mode = if self.bearing_density { BearingLikelihood::Density } else { BearingLikelihood::Binned };
        let bearing = BearingSensor::new(self.bearing_sd_deg, mode)?;
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return Err(ConfigError::new("rate-hz", "a rate in (0, 1000] Hz", self.rate_hz));
        }
        if !(1..=MAX_DIRECTIONS).contains(&self.directions) {
            return Err(ConfigError::new(
                "directions",
                format!("1 to {MAX_DIRECTIONS} directions"),
                self.directions,
            ));
        }
        let actions = ActionSet::new(self.speed_mps, self.directions, &self.yaw_rates_deg_s, self.hover)?;
        if let Some(m) = self.geofence_margin_m
            && !(m.is_finite() && m >= 0.0)
        {
            return Err(ConfigError::new("geofence-margin-m", "a distance >= 0 m", m));
        }
        if !(self.offset_prior_sd_db.is_finite() && self.offset_prior_sd_db >= 0.0) {
            return Err(ConfigError::new(
                "offset-prior-sd-db",
                "a deviation >= 0 dB",
                self.offset_prior_sd_db,
            ));
        }
        if !(0.0..=1.0).contains(&self.outside_veto_mass) {
            return Err(ConfigError::new(
                "outside-veto-mass",
                "a share of the belief from 0 to 1 (1: never vetoes)",
                self.outside_veto_mass,
            ));
        }
        if !(0.0..=1.0).contains(&self.contested_wide_noise_weight) {
            return Err(ConfigError::new(
                "contested-wide-noise-weight",
                "a posterior weight from 0 to 1 (1: never contests)",
                self.contested_wide_noise_weight,
            ));
        }
        if !(0.0..=self.area_m).contains(&self.claim_radius_m) {
            return Err(ConfigError::new(
                "claim-radius-m",
                format!("a radius from 0 to the area's side, {} m", self.area_m),
                self.claim_radius_m,
            ));
        }
        if !(0.0..=MAX_MOTION_SD_MPS).contains(&self.motion_sd_mps) {
            return Err(ConfigError::new(
                "motion-sd-mps",
                format!("a deviation from 0 to {MAX_MOTION_SD_MPS} m per √s"),
                self.motion_sd_mps,
            ));
        }
        self.link()?;
        if !(self.approach_nats.is_finite() && self.approach_nats >= 0.0) {
            return Err(ConfigError::new("approach-nats", "a weight >= 0 nats", self.approach_nats));
        }
        // A rotation that took no time would let a rotate-for-bearing hunt stand still for ever.
        if !(self.rotation_s.is_finite() && self.rotation_s > 0.0) {
            return Err(ConfigError::new("rotation-s", "a duration > 0 s", self.rotation_s));
        }
        if !(self.threshold > 0.0 && self.threshold <= 1.0) {
            return Err(ConfigError::new("threshold", "a max-norm in (0, 1]", self.threshold));
        }
        if !(self.max_time_s.is_finite() && self.max_time_s > 0.0) {
            return Err(ConfigError::new("max-time-s", "a finite time > 0 s", self.max_time_s));
        }
        // A cap shorter than the first observation would end every hunt past its own cap.
        let (period_s, period) = if self.sensor == SensorKind::Rfb {
            (self.rotation_s, "one rotation, rotation-s")
        } else {
            (self.dt_s(), "one observation period, 1 / rate-hz")
        };
        if self.max_time_s < period_s {
            return Err(ConfigError::new(
                "max-time-s",
                format!("a cap of at least {period} = {period_s} s"),
                self.max_time_s,
            ));
        }
        if self.sensor == SensorKind::Rfb && self.planner != Planner::Greedy {
            return Err(ConfigError::new(
                "planner",
                "greedy for the rfb sensor (it chooses a measurement point, not a move)",
                self.planner.name(),
            ));
        }
        let sensor = match self.sensor {
            SensorKind::Fov => SensorModel::Fov(fov),
            SensorKind::FovCalibrated => SensorModel::FovCalibrated(CalibratedFov::new(pattern.clone())),
            SensorKind::Soft => SensorModel::Soft(SoftSensor::new(pattern.clone())),
            SensorKind::Ib | SensorKind::Rfb => SensorModel::Bearing(bearing),
        };
        // Counted from the set the filter will weigh, so that this bound and the filter cannot drift
        // apart when a list is added to one of them.
        let total = crate::hypotheses::hypotheses(self, &sensor).len() as f64;
        if total * filter_cells > MAX_FILTER_CELLS as f64 * 16.0 {
            return Err(ConfigError::new(
                "sd-scale-hypotheses",
                format!(
                    "fewer model hypotheses: {total} of {filter_cells} fine cells each is more than {} cells",
                    MAX_FILTER_CELLS * 16
                ),
                format!("{:?}", self.sd_scale_hypotheses),
            ));
        }
        Ok(Built { area, grid, sensor, actions })
    }
}

/// A model-hypothesis list: at most `MAX_LIST_HYPOTHESES` values, each one `ok`.
fn check_list(
    name: &'static str,
    list: &[f64],
    expected: &str,
    ok: impl Fn(f64) -> bool,
) -> Result<(), ConfigError> {
    if list.len() > MAX_LIST_HYPOTHESES {
        return Err(ConfigError::new(name, format!("at most {MAX_LIST_HYPOTHESES} values"), list.len()));
    }
    match list.iter().find(|&&v| !ok(v)) {
        Some(bad) => Err(ConfigError::new(name, expected, bad)),
        None => Ok(()),
    }
}

/// A configuration turned into model objects (`HuntConfig::build`).
#[derive(Debug, Clone)]
pub(crate) struct Built {
    pub area: Grid,
    /// The filter's grid: the search area plus the outside ring, if any.
    pub grid: Grid,
    pub sensor: SensorModel,
    pub actions: ActionSet,
}

/// Why a configuration file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    /// The parser's message names the key; it is said once (no error source under it).
    #[error("not valid TOML, or a field has the wrong type or an unknown name: {0}")]
    Parse(toml::de::Error),
    #[error(transparent)]
    Invalid(#[from] ConfigError),
    #[error("cannot write the configuration as TOML: {0}")]
    Write(String),
}

impl From<toml::de::Error> for ConfigFileError {
    fn from(e: toml::de::Error) -> Self {
        Self::Parse(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_changes_only_what_it_names() {
        let base = HuntConfig::preset(Preset::Product);
        let c = HuntConfig::from_toml_over(&base, "area_m = 400\nsensor = \"fov\"").unwrap();
        assert_eq!(c.area_m, 400.0);
        assert_eq!(c.sensor, SensorKind::Fov);
        assert_eq!(HuntConfig { area_m: base.area_m, sensor: base.sensor, ..c }, base);
    }

    #[test]
    fn every_preset_round_trips_through_toml() {
        for p in Preset::ALL {
            assert_eq!(p.name().parse::<Preset>(), Ok(p));
            // serde spells it as `name` does.
            assert_eq!(toml::Value::try_from(p).unwrap().as_str(), Some(p.name()));
        }
        for p in Preset::ALL {
            let c = HuntConfig::preset(p);
            let text = c.to_toml_string().unwrap();
            assert_eq!(HuntConfig::from_toml_over(&HuntConfig::default(), &text).unwrap(), c, "{text}");
        }
    }

    #[test]
    fn bad_files_name_the_field() {
        let base = HuntConfig::default();
        let err = HuntConfig::from_toml_over(&base, "area_mm = 3").unwrap_err().to_string();
        assert!(err.contains("area_mm"), "{err}");
        let err = HuntConfig::from_toml_over(&base, "subcells = 99").unwrap_err().to_string();
        assert!(err.contains("subcells"), "{err}");
        let err = HuntConfig::from_toml_over(&base, "rate_hz = \"fast\"").unwrap_err().to_string();
        assert!(err.contains("rate_hz"), "{err}");
        let err = HuntConfig::from_toml_over(&base, "sensor = \"rfb\"\nplanner = \"random\"").unwrap_err();
        assert!(err.to_string().contains("planner"), "{err}");
    }

    #[test]
    fn sizes_and_caps_name_the_option_at_fault() {
        let name = |c: HuntConfig| c.validate().unwrap_err().name;
        let paper = HuntConfig::default();
        assert_eq!(name(HuntConfig { area_m: 1e30, ..paper.clone() }), "area-m");
        assert_eq!(name(HuntConfig { area_m: 20_000.0, ..paper.clone() }), "area-m");
        assert_eq!(name(HuntConfig { area_m: 2000.0, subcells: 16, ..paper.clone() }), "subcells");
        assert_eq!(
            name(HuntConfig { outside_margin_m: 1e30, outside_prior: 0.1, ..paper.clone() }),
            "outside-margin-m"
        );
        assert_eq!(
            name(HuntConfig { outside_margin_m: 30e3, outside_prior: 0.1, ..paper.clone() }),
            "outside-margin-m"
        );
        // A ring the cells do not divide names the ring, and says what the cells must do.
        let ring = HuntConfig { cell_m: 40.0, ..HuntConfig::preset(Preset::Product) }.validate().unwrap_err();
        assert!(ring.name == "outside-margin-m" && ring.expected.contains("cell-m"), "{ring}");
        // A cap under one period: the first observation would already end past it.
        assert_eq!(name(HuntConfig { rate_hz: 1e-9, max_time_s: 0.5, ..paper.clone() }), "max-time-s");
        let rfb = HuntConfig { sensor: SensorKind::Rfb, max_time_s: 20.0, ..paper.clone() };
        assert_eq!(name(rfb.clone()), "max-time-s");
        assert!(HuntConfig { max_time_s: 24.0, ..rfb }.validate().is_ok());
        assert!(HuntConfig { rate_hz: 2.0, max_time_s: 0.5, ..paper }.validate().is_ok());
        // Offset hypotheses are bounded: a prior wide against the noise would mean millions of beliefs.
        let product = HuntConfig::preset(Preset::Product);
        assert!(HuntConfig { offset_prior_sd_db: 3.0, ..product.clone() }.validate().is_ok());
        let wide = HuntConfig { offset_prior_sd_db: 1e6, ..product.clone() }.validate().unwrap_err();
        assert_eq!(wide.name, "offset-prior-sd-db", "{wide}");
        let quiet = HuntConfig { offset_prior_sd_db: 3.0, soft_sd_db: 0.01, ..product.clone() };
        assert_eq!(name(quiet), "offset-prior-sd-db");
        assert_eq!(name(HuntConfig { soft_sd_db: 1e308, ..product.clone() }), "soft-sd-db");
        assert_eq!(name(HuntConfig { soft_sd_db: 1e-308, ..product.clone() }), "soft-sd-db");
        // Only the soft sensor weighs offsets.
        assert!(
            HuntConfig { offset_prior_sd_db: 1e6, sensor: SensorKind::Fov, ..product }.validate().is_ok()
        );
    }

    #[test]
    fn the_bound_on_hypotheses_counts_the_set_the_filter_weighs() {
        // 16 σ scales × 16 ρ × 60² cells × 16² sub-cells: 236 M cells of belief, over the 67 M bound.
        let lists = HuntConfig {
            subcells: 16,
            sd_scale_hypotheses: (1..=16).map(|k| 1.0 + 0.02 * k as f64).collect(),
            sd_scale_weights: Vec::new(),
            rho_hypotheses: (0..16).map(|k| 0.05 * k as f64).collect(),
            offset_prior_sd_db: 0.0,
            ..HuntConfig::preset(Preset::Product)
        };
        let e = lists.validate().unwrap_err();
        assert!(e.name == "sd-scale-hypotheses" && e.expected.contains("256 of"), "{e}");
        // The same lists on a bearing sensor, which weighs none of them: one belief, accepted.
        assert!(HuntConfig { sensor: SensorKind::Ib, ..lists.clone() }.validate().is_ok());
        // The cone model weighs its mistake rates only: 16 σ scales and 16 ρ are one hypothesis to it.
        assert!(HuntConfig { sensor: SensorKind::Fov, ..lists }.validate().is_ok());
    }
}
