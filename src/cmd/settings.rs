//! Where a hunt's settings come from, in increasing precedence: a preset, the `[hunt]` table of
//! `foxhunt.toml`, then command-line flags. Every command that runs a hunt (`sim`, `demo`, `fly`,
//! `replay`) reads its `HuntConfig` through here, so a setting means the same everywhere.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use foxhunt_core::antenna::AntennaModel;
use foxhunt_core::{HuntConfig, Planner, Preset, SensorKind};
use serde::Deserialize;

/// Every `HuntConfig` field as an optional flag; a flag left out keeps the value from the preset and
/// the configuration file.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct HuntFlags {
    /// Starting values for every option below: paper or product.
    #[arg(long)]
    pub preset: Option<Preset>,
    /// Sensing modality: fov, fov-calibrated, soft, ib or rfb [paper fov; product soft].
    #[arg(long)]
    pub sensor: Option<SensorKind>,
    /// Planner: greedy, two-step or random [greedy].
    #[arg(long)]
    pub planner: Option<Planner>,
    /// Side of the square search area, m [200].
    #[arg(long)]
    pub area_m: Option<f64>,
    /// Cell size, m [5].
    #[arg(long)]
    pub cell_m: Option<f64>,
    /// FOV cone width α, degrees [120] (a comma-separated list in `sim sweep`).
    #[arg(long, value_delimiter = ',')]
    pub cone_width_deg: Option<Vec<f64>>,
    /// FOV mistake rate μ [0.1] (a list in `sim sweep`).
    #[arg(long, value_delimiter = ',')]
    pub mistake_rate: Option<Vec<f64>>,
    /// Observations per second [1] (a list in `sim sweep`).
    #[arg(long, value_delimiter = ',')]
    pub rate_hz: Option<Vec<f64>>,
    /// Bearing noise of the IB and RFB sensors, degrees [5].
    #[arg(long)]
    pub bearing_sd_deg: Option<f64>,
    /// Use the exact Gaussian density for bearings instead of the paper's 10° bin mass.
    #[arg(long)]
    pub bearing_density: bool,
    /// Flight directions the planner chooses among [paper 8].
    #[arg(long)]
    pub directions: Option<usize>,
    /// Cruise speed, m/s [5].
    #[arg(long)]
    pub speed_mps: Option<f64>,
    /// Yaw-rate magnitudes, each used in both directions [paper 0,10; product 0,10,30,60].
    #[arg(long, value_delimiter = ',')]
    pub yaw_rates_deg_s: Option<Vec<f64>>,
    /// Add the three hover actions.
    #[arg(long)]
    pub hover: bool,
    /// Planner's bonus for closing on the transmitter, nats [paper 0; product 0.3].
    #[arg(long)]
    pub approach_nats: Option<f64>,
    /// Duration of one rotate-for-bearing rotation, s (> 0) [24].
    #[arg(long)]
    pub rotation_s: Option<f64>,
    /// Localized when the belief max-norm reaches this [0.5].
    #[arg(long)]
    pub threshold: Option<f64>,
    /// A contested verdict stands once its claim has held for this many more observations [paper 0;
    /// product 1].
    #[arg(long)]
    pub confirm_observations: Option<u32>,
    /// Verdict: no location while the outside ring holds more than this share of the belief
    /// beyond 3 cells of it (1: never) [paper 1; product 0.02].
    #[arg(long)]
    pub outside_veto_mass: Option<f64>,
    /// Verdict: a location waits one more observation while the wider σ holds this weight (1:
    /// never) [paper 1; product 0.2].
    #[arg(long)]
    pub contested_wide_noise_weight: Option<f64>,
    /// Hunts still running at this time stop as capped, s [2000].
    #[arg(long)]
    pub max_time_s: Option<f64>,
    /// Noise σ of the front-minus-rear difference for `soft` and `fov-calibrated`, dB [5].
    #[arg(long)]
    pub soft_sd_db: Option<f64>,
    /// Antenna model file (TOML, written by `foxhunt calibrate`) [the shipped default].
    #[arg(long)]
    pub antenna_model: Option<PathBuf>,
    /// Likelihood samples per cell side in the filter [paper 1; product 4].
    #[arg(long)]
    pub subcells: Option<usize>,
    /// Ring around the area for the "transmitter is outside" hypothesis, m [paper 0; product 50].
    #[arg(long)]
    pub outside_margin_m: Option<f64>,
    /// Prior probability of that hypothesis [paper 0; product 0.05].
    #[arg(long)]
    pub outside_prior: Option<f64>,
    /// The planner keeps the vehicle within the area grown by this margin, m [paper: anywhere;
    /// product 50].
    #[arg(long)]
    pub geofence_margin_m: Option<f64>,
    /// Filter: prior deviation of the soft sensor's residual channel offset, marginalised, dB [paper 0;
    /// product 1].
    #[arg(long)]
    pub offset_prior_sd_db: Option<f64>,
    /// Filter: scales of the noise σ it weighs, equally likely (comma-separated) [product 1,1.6].
    #[arg(long, value_delimiter = ',')]
    pub sd_scale_hypotheses: Option<Vec<f64>>,
    /// Filter: prior weights of those scales, relative [product 3,1].
    #[arg(long, value_delimiter = ',')]
    pub sd_scale_weights: Option<Vec<f64>>,
    /// Filter: AR(1) correlations of the soft noise it weighs, equally likely [none: white].
    #[arg(long, value_delimiter = ',')]
    pub rho_hypotheses: Option<Vec<f64>>,
    /// Filter: mistake rates of the cone model it weighs, equally likely [none: --mistake-rate].
    #[arg(long, value_delimiter = ',')]
    pub mistake_rate_hypotheses: Option<Vec<f64>>,
    /// Filter: share of readings that say nothing (the robust likelihood's uniform part) [0].
    #[arg(long)]
    pub outlier_fraction: Option<f64>,
    /// Filter: standard deviation of the pose's horizontal error, m [0].
    #[arg(long)]
    pub assumed_pose_sd_m: Option<f64>,
    /// Verdict: claim "within this radius of the most probable cell" at the threshold, m [0: one cell].
    #[arg(long)]
    pub claim_radius_m: Option<f64>,
    /// Verdict: with sub-cells, claim a square of one cell's side at any sub-cell offset, not only a
    /// grid cell (false: the paper's max-norm) [paper false; product true].
    #[arg(long)]
    pub claim_squares: Option<bool>,
    /// Filter: the transmitter moves, a random walk of this deviation per axis over a second, m
    /// [0: it stands still].
    #[arg(long)]
    pub motion_sd_mps: Option<f64>,
    /// Link model: the transmitter, when on the air, is heard half the time at this distance, m; a
    /// silence then says it is not close [none: silences are ignored].
    #[arg(long)]
    pub assumed_range_m: Option<f64>,
    /// Link model: scales of that range it weighs, equally likely (comma-separated) [paper none;
    /// product 0.5,1,2].
    #[arg(long, value_delimiter = ',')]
    pub assumed_range_scales: Option<Vec<f64>>,
    /// Link model: path-loss exponent, 10 n dB per decade of distance [2].
    #[arg(long)]
    pub assumed_path_loss_exponent: Option<f64>,
    /// Link model: tick-to-tick deviation of the SNR, dB [4].
    #[arg(long)]
    pub assumed_shadow_sd_db: Option<f64>,
    /// Link model: share of ticks the transmitter is on the air, when it is known (the product
    /// weighs several otherwise, --assumed-duty-hypotheses) [1].
    #[arg(long)]
    pub assumed_duty: Option<f64>,
    /// Link model: duties it weighs, equally likely, in place of --assumed-duty, when the duty is
    /// not known (comma-separated; --assumed-duty alone weighs that one) [paper none; product
    /// 1,0.5,0.25,0.1].
    #[arg(long, value_delimiter = ',')]
    pub assumed_duty_hypotheses: Option<Vec<f64>>,
    /// Two transmitters: at a claimed location, look for a second one when it would lower the
    /// readings' squared standardised residuals by this much (0: always look) [paper none;
    /// product 10].
    #[arg(long)]
    pub second_source_threshold: Option<f64>,
    /// Two transmitters: no second-source check (one transmitter assumed).
    #[arg(long, conflicts_with = "second_source_threshold")]
    pub no_second_source_check: bool,
    /// Two transmitters: powers of a second over the located one that the check weighs, dB
    /// (comma-separated) [-6,0,6].
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub second_power_hypotheses_db: Option<Vec<f64>>,
    /// Two transmitters: the longest the hunt looks for a second once the check has found one, s [40].
    #[arg(long)]
    pub second_source_look_s: Option<f64>,
}

impl HuntFlags {
    /// `base` with every flag given here applied on top (the first value of a list), validated.
    /// `--preset` replaces `base` by that preset first.
    pub fn apply(&self, mut c: HuntConfig) -> anyhow::Result<HuntConfig> {
        if let Some(p) = self.preset {
            c = HuntConfig::preset(p);
        }
        let first = |v: &Option<Vec<f64>>| v.as_ref().and_then(|l| l.first().copied());
        macro_rules! set {
            ($($field:ident),*) => {$(
                if let Some(v) = self.$field {
                    c.$field = v;
                }
            )*};
        }
        set!(sensor, planner, area_m, cell_m, bearing_sd_deg, speed_mps, rotation_s, threshold, max_time_s);
        set!(soft_sd_db, subcells, outside_margin_m, outside_prior, approach_nats, offset_prior_sd_db);
        set!(outlier_fraction, assumed_pose_sd_m, confirm_observations, directions, motion_sd_mps);
        set!(claim_radius_m, assumed_path_loss_exponent, assumed_shadow_sd_db, assumed_duty);
        set!(second_source_look_s, claim_squares, outside_veto_mass, contested_wide_noise_weight);
        if self.assumed_range_m.is_some() {
            c.assumed_range_m = self.assumed_range_m;
        }
        if self.second_source_threshold.is_some() {
            c.second_source_threshold = self.second_source_threshold;
        }
        if self.no_second_source_check {
            c.second_source_threshold = None;
        }
        c.follow_given(|field| match field {
            "sd_scale_hypotheses" => self.sd_scale_hypotheses.is_some(),
            "sd_scale_weights" => self.sd_scale_weights.is_some(),
            "assumed_duty" => self.assumed_duty.is_some(),
            "assumed_duty_hypotheses" => self.assumed_duty_hypotheses.is_some(),
            _ => false,
        });
        for (list, field) in [
            (&self.sd_scale_hypotheses, &mut c.sd_scale_hypotheses),
            (&self.sd_scale_weights, &mut c.sd_scale_weights),
            (&self.rho_hypotheses, &mut c.rho_hypotheses),
            (&self.mistake_rate_hypotheses, &mut c.mistake_rate_hypotheses),
            (&self.assumed_range_scales, &mut c.assumed_range_scales),
            (&self.assumed_duty_hypotheses, &mut c.assumed_duty_hypotheses),
            (&self.second_power_hypotheses_db, &mut c.second_power_hypotheses_db),
        ] {
            if let Some(v) = list {
                field.clone_from(v);
            }
        }
        if self.geofence_margin_m.is_some() {
            c.geofence_margin_m = self.geofence_margin_m;
        }
        if let Some(v) = first(&self.cone_width_deg) {
            c.cone_width_deg = v;
        }
        if let Some(v) = first(&self.mistake_rate) {
            c.mistake_rate = v;
        }
        if let Some(v) = first(&self.rate_hz) {
            c.rate_hz = v;
        }
        if let Some(v) = &self.yaw_rates_deg_s {
            c.yaw_rates_deg_s = v.clone();
        }
        c.bearing_density |= self.bearing_density;
        c.hover |= self.hover;
        if let Some(path) = &self.antenna_model {
            c.antenna_model = Some(read_antenna_model(path)?);
        }
        c.validate()?;
        Ok(c)
    }

    /// Refuses lists where one value is expected (lists are for `foxhunt sim sweep`).
    pub fn check_single(&self) -> anyhow::Result<()> {
        for (name, list) in [
            ("cone-width-deg", &self.cone_width_deg),
            ("mistake-rate", &self.mistake_rate),
            ("rate-hz", &self.rate_hz),
        ] {
            if list.as_ref().is_some_and(|l| l.len() != 1) {
                bail!("--{name}: expected one value here (lists are for `foxhunt sim sweep`)");
            }
        }
        Ok(())
    }

    /// The preset these flags start from, `default` unless `--preset` is given.
    pub fn preset_or(&self, default: Preset) -> Preset {
        self.preset.unwrap_or(default)
    }
}

/// Reads an antenna model written by `foxhunt calibrate`.
pub fn read_antenna_model(path: &Path) -> anyhow::Result<AntennaModel> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    AntennaModel::from_toml_str(&text).with_context(|| format!("{}", path.display()))
}

/// `foxhunt.toml`: every table optional, every key inside optional.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SettingsFile {
    /// The preset the `[hunt]` table and the flags start from.
    pub preset: Option<Preset>,
    /// A model file for `antenna_model`, relative to the configuration file.
    pub antenna_model_file: Option<PathBuf>,
    /// `HuntConfig` fields.
    pub hunt: Option<toml::Table>,
    /// `foxhunt fly`'s settings (`cmd::fly::config::FlyConfig`).
    pub fly: Option<toml::Table>,
}

impl SettingsFile {
    pub fn read(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Self::parse(&text, path)
    }

    /// The file's text as read from `path` (which names it in errors and anchors relative paths).
    pub fn parse(text: &str, path: &Path) -> anyhow::Result<Self> {
        let mut file: SettingsFile = toml::from_str(text).with_context(|| format!("{}", path.display()))?;
        if let Some(model) = &file.antenna_model_file {
            let resolved = path.parent().map_or_else(|| model.clone(), |dir| dir.join(model));
            file.antenna_model_file = Some(resolved);
        }
        Ok(file)
    }

    /// The hunt configuration: the preset (`--preset`, else the file's, else `default`), the file's
    /// `[hunt]` table over it, then the flags.
    pub fn hunt_config(&self, flags: &HuntFlags, default: Preset, path: &Path) -> anyhow::Result<HuntConfig> {
        let preset = flags.preset.or(self.preset).unwrap_or(default);
        let mut config = HuntConfig::preset(preset);
        if let Some(table) = &self.hunt {
            config = HuntConfig::from_table_over(&config, table.clone())
                .with_context(|| format!("{}: [hunt]", path.display()))?;
        }
        if let Some(model) = &self.antenna_model_file {
            config.antenna_model = Some(read_antenna_model(model)?);
        }
        // The preset has been applied; the flags add only what they name.
        HuntFlags { preset: None, ..flags.clone() }.apply(config)
    }
}

/// The hunt configuration of a command: from `config_file` if given, else the preset and the flags.
pub fn hunt_config(
    flags: &HuntFlags,
    config_file: Option<&Path>,
    default: Preset,
) -> anyhow::Result<HuntConfig> {
    flags.check_single()?;
    match config_file {
        Some(path) => SettingsFile::read(path)?.hunt_config(flags, default, path),
        None => flags.apply(HuntConfig::preset(flags.preset_or(default))),
    }
}

/// The hunt in a phrase, for the live map's title: sensor, planner, area, and a walking transmitter's
/// motion model when the filter predicts one.
pub fn describe_hunt(h: &HuntConfig) -> String {
    let mut s = format!("{} sensor, {} planner, {} m area", h.sensor.name(), h.planner.name(), h.area_m);
    if h.motion_sd_mps > 0.0 {
        s.push_str(&format!(", moving transmitter (random walk {} m/√s)", h.motion_sd_mps));
    }
    if let Some(range_m) = h.assumed_range_m {
        let duties = h.duties();
        let (lo, hi) = duties.iter().fold((1.0f64, 0.0f64), |(lo, hi), &d| (lo.min(d), hi.max(d)));
        match duties.len() {
            1 => s.push_str(&format!(", heard to {range_m} m, on {:.0}% of ticks", 100.0 * h.assumed_duty)),
            _ => s.push_str(&format!(
                ", heard to {range_m} m, on {:.0}–{:.0}% of ticks (weighed)",
                100.0 * lo,
                100.0 * hi
            )),
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/foxhunt.toml")
    }

    #[test]
    fn the_example_file_lists_every_hunt_field_at_the_product_default() {
        let file = SettingsFile::read(&example()).unwrap();
        assert_eq!(file.preset, Some(Preset::Product));
        let listed: Vec<&String> = file.hunt.as_ref().unwrap().keys().collect();
        let product = HuntConfig::preset(Preset::Product);
        let fields = toml::Table::try_from(&product).unwrap();
        // Every field but the antenna model (a file, named at the top level) is listed.
        for key in fields.keys().filter(|k| *k != "antenna_model") {
            assert!(listed.contains(&key), "examples/foxhunt.toml does not list [hunt] {key}");
        }
        assert_eq!(listed.len(), fields.len() - usize::from(fields.contains_key("antenna_model")));
        let read = file.hunt_config(&HuntFlags::default(), Preset::Paper, &example()).unwrap();
        assert_eq!(read, product);
    }

    #[test]
    fn flags_override_the_file_and_the_file_overrides_the_preset() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.toml");
        std::fs::write(&path, "preset = \"paper\"\n[hunt]\narea_m = 400\nsubcells = 2\n").unwrap();
        let flags = HuntFlags { subcells: Some(3), ..HuntFlags::default() };
        let c = hunt_config(&flags, Some(&path), Preset::Product).unwrap();
        let expected = HuntConfig { area_m: 400.0, subcells: 3, ..HuntConfig::preset(Preset::Paper) };
        assert_eq!(c, expected);
        // `--preset` on the command line wins over the file's.
        let flags = HuntFlags { preset: Some(Preset::Product), ..HuntFlags::default() };
        let c = hunt_config(&flags, Some(&path), Preset::Paper).unwrap();
        assert_eq!(c.sensor, SensorKind::Soft);
        assert_eq!(c.area_m, 400.0);
    }

    #[test]
    fn a_bad_file_names_the_file_and_the_key() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.toml");
        for (text, expect) in [
            ("[hunt]\narea_mm = 3\n", "area_mm"),
            ("[hunt]\nsubcells = 0\n", "subcells"),
            ("[hnut]\n", "hnut"),
            ("preset = \"fast\"\n", "preset"),
        ] {
            std::fs::write(&path, text).unwrap();
            let err = format!(
                "{:#}",
                hunt_config(&HuntFlags::default(), Some(&path), Preset::Product).unwrap_err()
            );
            assert!(err.contains("bad.toml") && err.contains(expect), "{text}: {err}");
        }
    }

    /// The `[hunt]` keys, as `foxhunt.toml` spells them.
    fn hunt_keys() -> Vec<String> {
        let mut keys: Vec<String> =
            toml::Table::try_from(HuntConfig::preset(Preset::Product)).unwrap().keys().cloned().collect();
        keys.push("antenna_model".into());
        keys
    }

    /// The keys an error about `key` may name instead: the settings checked together with it.
    fn partners(key: &str) -> &'static [&'static str] {
        match key {
            // A bigger ring or finer cells can make too many fine cells, or too many for the
            // model hypotheses' beliefs (named by the σ list, which every soft hunt of the product has).
            "outside_margin_m" => &["outside-prior", "subcells", "sd-scale-hypotheses"],
            "outside_prior" => &["outside-margin-m"],
            "rate_hz" => &["max-time-s"],
            "sensor" => &["planner", "max-time-s"],
            "planner" => &["sensor"],
            "cell_m" => &["area-m", "outside-margin-m", "subcells", "sd-scale-hypotheses"],
            "area_m" => &["cell-m", "outside-margin-m", "subcells", "sd-scale-hypotheses"],
            "subcells" | "rho_hypotheses" | "offset_prior_sd_db" => &["sd-scale-hypotheses"],
            // σ scales are checked against σ.
            "soft_sd_db" => &["sd-scale-hypotheses", "offset-prior-sd-db"],
            _ => &[],
        }
    }

    fn toml_value() -> impl Strategy<Value = toml::Value> {
        let float = prop_oneof![
            any::<f64>(),
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(-0.0),
            Just(1e30),
            // The ends of f64, where capacities and sums overflow.
            Just(f64::MAX),
            Just(-f64::MAX),
            Just(1e-308),
            Just(f64::MIN_POSITIVE),
            -1e4..1e4f64,
            0.0..1.0f64,
        ];
        let leaf = prop_oneof![
            float.prop_map(toml::Value::Float),
            any::<i64>().prop_map(toml::Value::Integer),
            (-100i64..100_000).prop_map(toml::Value::Integer),
            any::<bool>().prop_map(toml::Value::Boolean),
            "[a-z -]{0,12}".prop_map(toml::Value::String),
            Just(toml::Value::String("rfb".into())),
            Just(toml::Value::String("two-step".into())),
        ];
        leaf.prop_recursive(2, 12, 4, |inner| {
            prop_oneof![
                proptest::collection::vec(inner.clone(), 0..4).prop_map(toml::Value::Array),
                proptest::collection::btree_map("[a-z_]{1,8}", inner, 0..3)
                    .prop_map(|m| toml::Value::Table(m.into_iter().collect())),
            ]
        })
    }

    use proptest::prelude::*;

    /// `default` cases, or `PROPTEST_CASES` for a longer search by hand.
    fn cases(default: u32) -> u32 {
        std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
    }

    proptest! {
        // 512 cases of any text, 512 of TOML-shaped lines: about a second each.
        #![proptest_config(ProptestConfig { cases: cases(512), ..ProptestConfig::default() })]

        /// Any text as `foxhunt.toml` is read or refused, never a panic.
        #[test]
        fn any_text_never_panics(text in "(?s).{0,300}") {
            let path = Path::new("any.toml");
            if let Ok(file) = SettingsFile::parse(&text, path) {
                let _ = file.hunt_config(&HuntFlags::default(), Preset::Product, path);
            }
        }

        /// Lines that look like the file's (known tables and keys, any values) never panic either.
        #[test]
        fn toml_shaped_text_never_panics(
            lines in proptest::collection::vec(
                (
                    prop_oneof![Just("[hunt]"), Just("[fly]"), Just(""), Just("[hunt.x]")],
                    prop_oneof![
                        Just("preset".to_string()),
                        Just("antenna_model_file".to_string()),
                        proptest::sample::select(hunt_keys()),
                    ],
                    toml_value(),
                ),
                0..6,
            ),
        ) {
            let mut text = String::new();
            for (table, key, value) in &lines {
                text.push_str(&format!("{table}\n{key} = {value}\n"));
            }
            let path = Path::new("shaped.toml");
            if let Ok(file) = SettingsFile::parse(&text, path) {
                let _ = file.hunt_config(&HuntFlags::default(), Preset::Product, path);
            }
        }

        /// Any value for one `[hunt]` key over either preset: accepted, or an error that names the
        /// file and the key (or a setting checked together with it), never a panic.
        #[test]
        fn any_hunt_value_is_taken_or_named(
            key in proptest::sample::select(hunt_keys()),
            value in toml_value(),
            product in any::<bool>(),
        ) {
            let preset = if product { Preset::Product } else { Preset::Paper };
            let mut hunt = toml::Table::new();
            hunt.insert(key.clone(), value.clone());
            let mut file = toml::Table::new();
            file.insert("hunt".into(), toml::Value::Table(hunt));
            let text = toml::to_string(&file).unwrap();
            let path = Path::new("values.toml");
            let result = SettingsFile::parse(&text, path)
                .and_then(|f| f.hunt_config(&HuntFlags::default(), preset, path));
            if let Err(e) = result {
                let message = format!("{e:#}");
                let dashed = key.replace('_', "-");
                let named = message.contains(&key)
                    || message.contains(&dashed)
                    || partners(&key).iter().any(|p| message.contains(p));
                prop_assert!(message.contains("values.toml"), "{key} = {value}: {message}");
                prop_assert!(named, "{key} = {value} over {preset:?}: {message}");
            }
        }
    }
}
