//! What the filter does not know about its own sensor, weighed as a small set of hypotheses.
//!
//! Calibration pins the antenna pattern down, but not everything a flight meets: a dongle's gain drifts
//! (a residual channel offset), the noise is wider in the air than on the bench (σ), it is correlated
//! from one period to the next when the aircraft moves slowly through multipath (AR(1) ρ), the bit's
//! mistake rate is not the one assumed (μ), and now and then a reading is simply wrong (an outlier).
//! A filter that assumes one value of each is confidently wrong whenever the world has another. This
//! filter keeps one belief per hypothesis — a combination of offset × σ × ρ for the soft sensor, a
//! mistake rate for the cone model — weighted by how well each explains the readings (its evidence),
//! and reports their mixture. Outliers are part of every hypothesis's likelihood instead: a
//! Gaussian–uniform mixture, so no single reading can decide a hunt.
//!
//! Every likelihood here is a normalised density (or probability), because hypotheses of different σ
//! are compared through their evidence, where a constant factor is not a constant any more.

use crate::config::HuntConfig;
use crate::sensor::{CalibratedFov, FovSensor, SensorModel};

/// One hypothesis about the sensor's noise. Fields that do not apply to the sensor keep the
/// configured value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseHypothesis {
    /// Residual channel offset still in the soft differences, dB.
    pub offset_db: f64,
    /// σ of the noise on the front-minus-rear difference (its marginal deviation), dB.
    pub sd_db: f64,
    /// AR(1) correlation of that noise from one period to the next.
    pub rho: f64,
    /// Mistake rate of the paper's cone model.
    pub mistake_rate: f64,
    /// Scale of the link model's range (`HuntConfig::assumed_range_scales`; 1 without them).
    pub range_scale: f64,
    /// The link model's share of ticks on the air (`HuntConfig::duties`; `assumed_duty` without
    /// duty hypotheses).
    pub duty: f64,
    /// While a located transmitter is explained away (`peel`): a second one's power over it, dB;
    /// `None`: there is no second (or no peel).
    pub second_db: Option<f64>,
    /// Log of the prior weight, up to a constant.
    pub log_prior: f64,
}

impl NoiseHypothesis {
    /// The hypothesis without its link model's part (range, duty) or its prior: what the sensor's
    /// likelihood of a reading depends on.
    pub fn sensor_part(&self) -> Self {
        Self { range_scale: 1.0, duty: 1.0, log_prior: 0.0, ..*self }
    }
}

/// Width of the uniform part of the robust soft likelihood, dB: the span of differences a reading can
/// take (the pattern's range with 4σ on each side), over which a wrong reading is spread evenly.
pub fn outlier_width_db(sensor: &SensorModel) -> f64 {
    match sensor {
        SensorModel::Soft(s) => {
            let (lo, hi) = s.pattern().mean_range_db();
            (hi - lo) + 8.0 * s.pattern().sd_db()
        }
        _ => 1.0,
    }
}

/// The hypotheses `config` asks the filter to weigh, with their log prior weights: the product of
/// the offset, σ-scale and ρ lists for the soft sensor, the σ scales for the calibrated bit, the
/// mistake rates for the cone model; one hypothesis (the configured model) otherwise.
pub fn hypotheses(config: &HuntConfig, sensor: &SensorModel) -> Vec<NoiseHypothesis> {
    let set = sensor_hypotheses(config, sensor);
    // With a link model, each of those under each range scale and each duty, equally likely.
    let links: Vec<(f64, f64)> = match config.assumed_range_m {
        Some(_) => {
            let duties = config.duties();
            let ranges = list_or(&config.assumed_range_scales, 1.0);
            ranges.iter().flat_map(|&r| duties.iter().map(move |&d| (r, d))).collect()
        }
        None => vec![(1.0, config.assumed_duty)],
    };
    set.into_iter()
        .flat_map(|h| {
            links.iter().map(move |&(range_scale, duty)| NoiseHypothesis { range_scale, duty, ..h })
        })
        .collect()
}

/// The hypotheses of a hunt for a second transmitter beside a located one (`peel`): the sensor's own,
/// each with no second (half the prior) or a second of each of `second_power_hypotheses_db` (the
/// other half, shared equally). The channel offset is not weighed again: it is `offset_db`, what the
/// hunt for the first learnt (its posterior mean). By then it is known to a fraction of σ, and
/// weighing it again would make the second hunt's beliefs seven times as many, each free to explain
/// the first transmitter's share of a reading as an offset.
pub fn peel_hypotheses(config: &HuntConfig, sensor: &SensorModel, offset_db: f64) -> Vec<NoiseHypothesis> {
    let powers = &config.second_power_hypotheses_db;
    let second = |p: f64| (Some(p), (0.5 / powers.len() as f64).ln());
    let options: Vec<(Option<f64>, f64)> =
        std::iter::once((None, 0.5f64.ln())).chain(powers.iter().map(|&p| second(p))).collect();
    // The offset hypotheses are symmetric about 0, whose log prior is 0: keep those at 0, moved.
    sensor_hypotheses(config, sensor)
        .into_iter()
        .filter(|h| h.offset_db == 0.0)
        .map(|h| NoiseHypothesis { offset_db, ..h })
        .flat_map(|h| {
            options.iter().map(move |&(second_db, lp)| NoiseHypothesis {
                second_db,
                log_prior: h.log_prior + lp,
                ..h
            })
        })
        .collect()
}

/// The sensor's own hypotheses (`hypotheses` without the range scales).
fn sensor_hypotheses(config: &HuntConfig, sensor: &SensorModel) -> Vec<NoiseHypothesis> {
    let nominal = NoiseHypothesis {
        offset_db: 0.0,
        sd_db: config.soft_sd_db,
        rho: 0.0,
        mistake_rate: config.mistake_rate,
        range_scale: 1.0,
        duty: config.assumed_duty,
        second_db: None,
        log_prior: 0.0,
    };
    let scales = list_or(&config.sd_scale_hypotheses, 1.0);
    // Prior weights of the scales, relative (`sd_scale_weights`; equal when not given), as logs.
    let scale_log_prior: Vec<f64> = match config.sd_scale_weights.len() {
        n if n == scales.len() => {
            let total: f64 = config.sd_scale_weights.iter().sum();
            config.sd_scale_weights.iter().map(|w| (w / total).ln()).collect()
        }
        _ => vec![0.0; scales.len()],
    };
    match sensor {
        SensorModel::Soft(soft) => {
            let sd_db = soft.pattern().sd_db();
            let offsets = offset_hypotheses_db(sd_db, config.offset_prior_sd_db);
            let rhos = list_or(&config.rho_hypotheses, 0.0);
            let mut out = Vec::with_capacity(offsets.len() * scales.len() * rhos.len());
            for &(offset_db, offset_log_prior) in &offsets {
                for (&scale, &scale_log_prior) in scales.iter().zip(&scale_log_prior) {
                    for &rho in &rhos {
                        let log_prior = offset_log_prior + scale_log_prior;
                        out.push(NoiseHypothesis {
                            offset_db,
                            sd_db: scale * sd_db,
                            rho,
                            log_prior,
                            ..nominal
                        });
                    }
                }
            }
            out
        }
        SensorModel::FovCalibrated(fov) => scales
            .iter()
            .zip(&scale_log_prior)
            .map(|(&s, &log_prior)| NoiseHypothesis {
                sd_db: s * fov.pattern().sd_db(),
                log_prior,
                ..nominal
            })
            .collect(),
        SensorModel::Fov(_) => list_or(&config.mistake_rate_hypotheses, config.mistake_rate)
            .into_iter()
            .map(|mistake_rate| NoiseHypothesis { mistake_rate, ..nominal })
            .collect(),
        SensorModel::Bearing(_) => vec![nominal],
    }
}

fn list_or(list: &[f64], default: f64) -> Vec<f64> {
    if list.is_empty() { vec![default] } else { list.to_vec() }
}

/// The offset hypotheses' spacing as a fraction of the soft noise σ: a hunt of a few dozen
/// observations pins the offset to about σ/5 at best, so finer steps add cost and nothing else.
pub const OFFSET_STEP_SD: f64 = 0.2;
/// The hypotheses span ± this many prior standard deviations.
pub const OFFSET_SPAN_SD: f64 = 3.0;

/// Half the number of offset hypotheses for a prior deviation `sd_db` with noise σ `sigma_db`: they
/// are spaced `OFFSET_STEP_SD`·σ over ±`OFFSET_SPAN_SD`·`sd_db`. `None` for a known offset (`sd_db` 0).
pub(crate) fn offset_half_span(sd_db: f64, sigma_db: f64) -> Option<i64> {
    let half = (OFFSET_SPAN_SD * sd_db / (OFFSET_STEP_SD * sigma_db)).ceil();
    (sd_db.is_finite() && sd_db > 0.0 && half.is_finite()).then(|| half.min(i64::MAX as f64 / 4.0) as i64)
}

/// The channel-offset hypotheses, (offset dB, log prior weight) under a Gaussian prior of deviation
/// `sd_db`; one, at 0, for a known offset.
fn offset_hypotheses_db(sigma_db: f64, sd_db: f64) -> Vec<(f64, f64)> {
    let Some(half) = offset_half_span(sd_db, sigma_db) else {
        return vec![(0.0, 0.0)];
    };
    let step_db = OFFSET_STEP_SD * sigma_db;
    (-half..=half)
        .map(|k| {
            let offset_db = k as f64 * step_db;
            let z = offset_db / sd_db;
            (offset_db, -0.5 * z * z)
        })
        .collect()
}

/// The sensor model hypothesis `h` describes, for the bit sensors (cone or calibrated), whose
/// likelihood is not computed here; `None` for the soft sensor (`soft_likelihood`) and the bearing
/// sensors (the configured model), which then need no copy of their tables per hypothesis.
pub fn sensor_for(sensor: &SensorModel, h: &NoiseHypothesis, outlier_fraction: f64) -> Option<SensorModel> {
    match sensor {
        SensorModel::Fov(f) => {
            Some(SensorModel::Fov(FovSensor::new(f.cone_width_deg(), h.mistake_rate).unwrap_or(*f)))
        }
        SensorModel::FovCalibrated(f) => {
            let pattern = crate::sensor::Pattern::new(f.pattern().model(), Some(h.sd_db))
                .unwrap_or_else(|_| f.pattern().clone());
            Some(SensorModel::FovCalibrated(CalibratedFov::with_outliers(pattern, outlier_fraction)))
        }
        SensorModel::Soft(_) | SensorModel::Bearing(_) => None,
    }
}

/// The soft reading before this one, for the AR(1) innovation: its difference, the per-cell means it
/// was compared with, and how many periods ago it was taken.
pub struct PreviousReading<'a> {
    pub diff_db: f64,
    pub means_db: &'a [f64],
    pub periods_ago: f64,
}

/// The robust soft likelihood of `diff_db` for every cell under `h` at each of `offsets_db` in turn
/// (`h`'s own offset is not used; one offset, or several equally spaced, ascending), into `outs`
/// (one per offset), from the cells' means m(b) (`SoftSensor::mean_db_per_cell`) and, where the pose
/// is uncertain, the variance that uncertainty adds to each cell's mean (`pose_var_db2`):
///
/// L = (1 − ε) · N(u; 0, v) + ε / W,
///
/// where u is the reading's residual r = d − offset − m (or, under AR(1) noise with a previous
/// reading k periods ago, the innovation r − ρᵏ r_prev, whose variance is σ²(1 − ρ²ᵏ)), v that
/// variance plus the pose's, ε `outlier_fraction` and W `width_db`.
///
/// Why a ladder: the offset hypotheses were half the product's filter work, one exp per cell each.
/// The residual is linear in the offset, u_j = a − j·s, so along equally spaced offsets the
/// Gaussian's exponent is a quadratic in j and each exp follows from the last by two products:
/// g_{j+1} = g_j·t_j, t_{j+1} = t_j·w, with t_0 = exp((a − s/2)·s/v) and w = exp(−s²/v). A cell
/// costs two exps for all its offsets (three with the pose's variance, whose w is the cell's own).
/// The exponent is concave in j, so once g underflows it only falls; a cell whose first exponent is
/// under `LADDER_FLOOR` (a reading hundreds of dB off, or a tiny v) takes each exp directly.
#[allow(clippy::too_many_arguments)]
pub fn soft_likelihoods(
    h: &NoiseHypothesis,
    offsets_db: &[f64],
    (diff_db, thermal_var_db2): (f64, f64),
    means_db: &[f64],
    previous: Option<&PreviousReading>,
    pose_var_db2: Option<&[f64]>,
    (outlier_fraction, width_db): (f64, f64),
    outs: &mut [Vec<f64>],
) {
    debug_assert!(!offsets_db.is_empty() && outs.len() == offsets_db.len());
    debug_assert!(outs.iter().all(|o| o.len() == means_db.len()));
    let uniform = outlier_fraction / width_db;
    let gauss = (1.0 - outlier_fraction) / (2.0 * std::f64::consts::PI).sqrt();
    // Without a previous reading (or under white noise) the innovation is the residual itself: ρᵏ = 0
    // times the current cells' own residual, so one loop serves both and the cell loop has no branch.
    let (rho_k, prev_d, prev_means) = match previous {
        Some(p) if h.rho > 0.0 && p.periods_ago.is_finite() => {
            (h.rho.powf(p.periods_ago), p.diff_db, p.means_db)
        }
        _ => (0.0, 0.0, means_db),
    };
    // The reading's thermal noise (`Observation::Soft::noise_sd_db`) is white and adds to the innovation.
    let noise_var = h.sd_db * h.sd_db * (1.0 - rho_k * rho_k) + thermal_var_db2;
    // The offset enters both readings of the innovation: u = u₀ − offset·(1 − ρᵏ).
    let shrink = 1.0 - rho_k;
    let first_db = offsets_db[0] * shrink;
    let step_db = offsets_db.get(1).map_or(0.0, |o| (o - offsets_db[0]) * shrink);
    debug_assert!(equally_spaced(offsets_db), "offsets {offsets_db:?} are not equally spaced");
    let residual = |i: usize| (diff_db - means_db[i]) - rho_k * (prev_d - prev_means[i]) - first_db;
    let terms = Terms { gauss, uniform, step_db };
    // One loop per case, so that the cell loop has no branch on the case.
    match (pose_var_db2, outs) {
        (None, [out]) => {
            let (inv_var, norm) = (1.0 / noise_var, gauss / noise_var.sqrt());
            for (i, o) in out.iter_mut().enumerate() {
                let u = residual(i);
                *o = norm * (-0.5 * u * u * inv_var).exp() + uniform;
            }
        }
        (Some(pose_var), [out]) => {
            for (i, o) in out.iter_mut().enumerate() {
                let (u, v) = (residual(i), noise_var + pose_var[i]);
                *o = gauss / v.sqrt() * (-0.5 * u * u / v).exp() + uniform;
            }
        }
        (None, outs) => {
            let w = (-step_db * step_db / noise_var).exp();
            for i in 0..means_db.len() {
                terms.ladder(residual(i), noise_var, w, i, outs);
            }
        }
        (Some(pose_var), outs) => {
            for (i, &pose_var_db2) in pose_var.iter().enumerate() {
                let v = noise_var + pose_var_db2;
                terms.ladder(residual(i), v, (-step_db * step_db / v).exp(), i, outs);
            }
        }
    }
}

/// What every cell of a ladder shares: the Gaussian's and the uniform's weights, and the step.
struct Terms {
    gauss: f64,
    uniform: f64,
    step_db: f64,
}

impl Terms {
    /// Cell `i` of every offset's likelihood, from its residual `a` at the first offset, its variance
    /// `v` and the ratio of ratios `w` = exp(−s²/v).
    #[inline]
    fn ladder(&self, a: f64, v: f64, w: f64, i: usize, outs: &mut [Vec<f64>]) {
        let Self { gauss, uniform, step_db } = *self;
        let norm = gauss / v.sqrt();
        let exponent = -0.5 * a * a / v;
        if exponent >= LADDER_FLOOR {
            let mut g = exponent.exp();
            let mut t = ((a - 0.5 * step_db) * step_db / v).exp();
            for out in outs.iter_mut() {
                out[i] = norm * g + uniform;
                g *= t;
                t *= w;
            }
        } else {
            for (j, out) in outs.iter_mut().enumerate() {
                let u = a - j as f64 * step_db;
                out[i] = norm * (-0.5 * u * u / v).exp() + uniform;
            }
        }
    }
}

/// Whether `offsets_db` (ascending) are equally spaced, as `soft_likelihoods` needs (to 1e-9).
pub fn equally_spaced(offsets_db: &[f64]) -> bool {
    let step_db = offsets_db.get(1).map_or(0.0, |b| b - offsets_db[0]);
    offsets_db.windows(2).all(|w| ((w[1] - w[0]) - step_db).abs() <= 1e-9 * (1.0 + step_db.abs()))
}

/// The smallest first exponent `soft_likelihoods` runs its recurrence from: above it exp(x) stays a
/// normal number, and the first ratio t₀ (at most e^700 there) stays finite.
const LADDER_FLOOR: f64 = -700.0;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Preset;

    fn soft_config(f: impl FnOnce(&mut HuntConfig)) -> (HuntConfig, SensorModel) {
        let mut c = HuntConfig::preset(Preset::Product);
        f(&mut c);
        let sensor = c.build().unwrap().sensor;
        (c, sensor)
    }

    #[test]
    fn the_soft_set_is_the_product_of_its_lists() {
        let (c, s) = soft_config(|c| {
            c.offset_prior_sd_db = 1.0;
            c.sd_scale_hypotheses = vec![1.0, 1.6];
            c.sd_scale_weights = Vec::new();
            c.rho_hypotheses = vec![0.0, 0.7];
        });
        let h = hypotheses(&c, &s);
        // ±3 dB in steps of 1 dB (0.2 σ): 7 offsets, × 2 σ × 2 ρ.
        assert_eq!(h.len(), 28);
        assert!(h.iter().any(|h| h.offset_db == -3.0 && h.sd_db == 8.0 && h.rho == 0.7));
        let centre = h.iter().find(|h| h.offset_db == 0.0).unwrap();
        assert_eq!(centre.log_prior, 0.0);
        let edge = h.iter().find(|h| h.offset_db == 3.0).unwrap();
        assert!((edge.log_prior + 4.5).abs() < 1e-12);
    }

    #[test]
    fn scale_weights_set_the_prior() {
        let (c, s) = soft_config(|c| {
            c.sd_scale_hypotheses = vec![1.0, 1.6];
            c.sd_scale_weights = vec![3.0, 1.0];
            c.offset_prior_sd_db = 0.0;
        });
        let h = hypotheses(&c, &s);
        assert!(
            (h[0].log_prior - 0.75f64.ln()).abs() < 1e-12 && (h[1].log_prior - 0.25f64.ln()).abs() < 1e-12
        );
    }

    #[test]
    fn without_lists_there_is_one_hypothesis_the_configured_model() {
        let unweighed = |c: &mut HuntConfig| {
            c.sd_scale_hypotheses.clear();
            c.sd_scale_weights.clear();
            c.offset_prior_sd_db = 0.0;
        };
        let (c, s) = soft_config(unweighed);
        let h = hypotheses(&c, &s);
        assert_eq!(h.len(), 1);
        assert_eq!((h[0].offset_db, h[0].sd_db, h[0].rho), (0.0, c.soft_sd_db, 0.0));
        let (mut c, _) = soft_config(unweighed);
        c.sensor = crate::SensorKind::Fov;
        c.mistake_rate_hypotheses = vec![0.1, 0.2, 0.3];
        let s = c.build().unwrap().sensor;
        let mu: Vec<f64> = hypotheses(&c, &s).iter().map(|h| h.mistake_rate).collect();
        assert_eq!(mu, [0.1, 0.2, 0.3]);
    }

    #[test]
    fn a_peel_weighs_no_second_as_likely_as_all_the_powers_together() {
        let mut c = HuntConfig::preset(crate::Preset::Product);
        c.second_power_hypotheses_db = vec![-6.0, 0.0, 6.0];
        let s = c.build().unwrap().sensor;
        let set = peel_hypotheses(&c, &s, 0.4);
        // Two σ scales, each with none and three powers, at the offset the first hunt learnt (the
        // product weighs seven offsets while it hunts the first).
        assert_eq!(hypotheses(&c, &s).len(), 7 * 2);
        assert_eq!(set.len(), 2 * 4);
        assert!(set.iter().all(|h| h.offset_db == 0.4), "{set:?}");
        let weight = |f: &dyn Fn(&NoiseHypothesis) -> bool| -> f64 {
            set.iter().filter(|h| f(h)).map(|h| h.log_prior.exp()).sum()
        };
        let total = weight(&|_| true);
        assert!((weight(&|h| h.second_db.is_none()) / total - 0.5).abs() < 1e-12);
        assert!((weight(&|h| h.second_db == Some(6.0)) / total - 0.5 / 3.0).abs() < 1e-12);
        // The σ scales keep their own prior (3 : 1) under each.
        let big = set.iter().filter(|h| h.sd_db > 6.0).map(|h| h.log_prior.exp()).sum::<f64>();
        assert!((big / total - 0.25).abs() < 1e-12);
    }

    /// `soft_likelihoods` at `h`'s own offset alone.
    fn soft_likelihood(
        h: &NoiseHypothesis,
        reading: (f64, f64),
        means_db: &[f64],
        previous: Option<&PreviousReading>,
        pose_var_db2: Option<&[f64]>,
        outliers: (f64, f64),
        out: &mut [f64],
    ) {
        let mut outs = [vec![0.0; out.len()]];
        soft_likelihoods(h, &[h.offset_db], reading, means_db, previous, pose_var_db2, outliers, &mut outs);
        out.copy_from_slice(&outs[0]);
    }

    /// The ladder against each offset's likelihood written out directly, over readings near the
    /// means and hundreds of dB off them, σ from 0.05 dB to 8 dB, white and AR(1) noise, with and
    /// without the pose's variance: the same to 1e-12 of the peak density.
    #[test]
    fn the_offset_ladder_is_each_offsets_likelihood() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let offsets_db = [-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0];
        let cells = 400;
        for trial in 0..300 {
            let sd_db = [0.05, 0.5, 5.0, 8.0][trial % 4];
            let rho = if trial % 3 == 0 { 0.7 } else { 0.0 };
            let h = NoiseHypothesis { sd_db, rho, ..nominal() };
            let spread_db = [2.0, 30.0, 400.0][(trial / 4) % 3];
            let means: Vec<f64> = (0..cells).map(|_| rng.random_range(-15.0..15.0)).collect();
            let prev_means: Vec<f64> = (0..cells).map(|_| rng.random_range(-15.0..15.0)).collect();
            let pose_var: Vec<f64> = (0..cells).map(|_| rng.random_range(0.0..4.0)).collect();
            let diff_db = rng.random_range(-spread_db..spread_db);
            let prev = PreviousReading {
                diff_db: rng.random_range(-20.0..20.0),
                means_db: &prev_means,
                periods_ago: 2.0,
            };
            let thermal = rng.random_range(0.0..0.5);
            let with_pose = trial % 2 == 0;
            let outliers = if trial % 5 == 0 { (0.0, 1.0) } else { (0.02, 60.0) };
            let mut outs = vec![vec![0.0; cells]; offsets_db.len()];
            let pose = with_pose.then_some(pose_var.as_slice());
            soft_likelihoods(
                &h,
                &offsets_db,
                (diff_db, thermal),
                &means,
                Some(&prev),
                pose,
                outliers,
                &mut outs,
            );
            let rho_k = if rho > 0.0 { rho * rho } else { 0.0 };
            for (j, &offset_db) in offsets_db.iter().enumerate() {
                for i in 0..cells {
                    let u =
                        (diff_db - offset_db - means[i]) - rho_k * (prev.diff_db - offset_db - prev_means[i]);
                    let v = sd_db * sd_db * (1.0 - rho_k * rho_k)
                        + thermal
                        + if with_pose { pose_var[i] } else { 0.0 };
                    let gauss = (1.0 - outliers.0) * (-0.5 * u * u / v).exp()
                        / (2.0 * std::f64::consts::PI * v).sqrt();
                    let direct = gauss + outliers.0 / outliers.1;
                    let peak = 1.0 / (2.0 * std::f64::consts::PI * v).sqrt();
                    let got = outs[j][i];
                    assert!(
                        got.is_finite() && (got - direct).abs() <= 1e-12 * peak,
                        "{trial} {j} {i}: {got} {direct}"
                    );
                }
            }
        }
    }

    fn nominal() -> NoiseHypothesis {
        NoiseHypothesis {
            offset_db: 0.0,
            sd_db: 5.0,
            rho: 0.0,
            mistake_rate: 0.1,
            range_scale: 1.0,
            duty: 1.0,
            second_db: None,
            log_prior: 0.0,
        }
    }

    #[test]
    fn the_soft_likelihood_is_a_normalised_density() {
        let h = NoiseHypothesis {
            offset_db: 0.5,
            sd_db: 4.0,
            rho: 0.0,
            mistake_rate: 0.1,
            range_scale: 1.0,
            duty: 1.0,
            second_db: None,
            log_prior: 0.0,
        };
        // Integrate over the reading for one cell of mean 2 dB: the density sums to 1 over the
        // Gaussian part and the uniform part over its width.
        let (eps, width) = (0.05, 80.0);
        let step = 0.01;
        let mut total = 0.0;
        let mut out = [0.0];
        let mut d = -38.0;
        while d < 42.0 {
            soft_likelihood(&h, (d, 0.0), &[2.0], None, None, (eps, width), &mut out);
            total += out[0] * step;
            d += step;
        }
        assert!((total - 1.0).abs() < 1e-3, "{total}");
        // At the mean, the Gaussian's peak (1 − ε)/(σ√2π) plus ε/W.
        soft_likelihood(&h, (2.5, 0.0), &[2.0], None, None, (eps, width), &mut out);
        let peak = 0.95 / (4.0 * (2.0 * std::f64::consts::PI).sqrt()) + eps / width;
        assert!((out[0] - peak).abs() < 1e-12);
    }

    #[test]
    fn the_ar1_likelihood_scores_the_innovation() {
        let h = NoiseHypothesis {
            offset_db: 0.0,
            sd_db: 5.0,
            rho: 0.8,
            mistake_rate: 0.1,
            range_scale: 1.0,
            duty: 1.0,
            second_db: None,
            log_prior: 0.0,
        };
        // A cell whose mean was 1 dB and is 3 dB; readings 6 dB then 7 dB: residuals 5 and 4, the
        // innovation 4 − 0.8·5 = 0, with variance 25·(1 − 0.64) = 9.
        let prev = PreviousReading { diff_db: 6.0, means_db: &[1.0], periods_ago: 1.0 };
        let mut out = [0.0];
        soft_likelihood(&h, (7.0, 0.0), &[3.0], Some(&prev), None, (0.0, 1.0), &mut out);
        let expected = 1.0 / (3.0 * (2.0 * std::f64::consts::PI).sqrt());
        assert!((out[0] - expected).abs() < 1e-12, "{}", out[0]);
        // Two periods ago the correlation is ρ² = 0.64: innovation 4 − 3.2 = 0.8, variance 25·(1 − 0.4096).
        let prev = PreviousReading { periods_ago: 2.0, ..prev };
        soft_likelihood(&h, (7.0, 0.0), &[3.0], Some(&prev), None, (0.0, 1.0), &mut out);
        let v: f64 = 25.0 * (1.0 - 0.4096);
        let expected = (-0.5 * 0.64 / v).exp() / (v.sqrt() * (2.0 * std::f64::consts::PI).sqrt());
        assert!((out[0] - expected).abs() < 1e-12);
        // Under ρ = 0 the previous reading is ignored.
        let white = NoiseHypothesis { rho: 0.0, ..h };
        soft_likelihood(&white, (7.0, 0.0), &[3.0], Some(&prev), None, (0.0, 1.0), &mut out);
        let expected = (-0.5 * 16.0 / 25.0f64).exp() / (5.0 * (2.0 * std::f64::consts::PI).sqrt());
        assert!((out[0] - expected).abs() < 1e-12);
        // A reading's thermal variance (11 dB²) adds to σ²: 36 dB² in all.
        soft_likelihood(&white, (7.0, 11.0), &[3.0], Some(&prev), None, (0.0, 1.0), &mut out);
        let expected = (-0.5 * 16.0 / 36.0f64).exp() / (6.0 * (2.0 * std::f64::consts::PI).sqrt());
        assert!((out[0] - expected).abs() < 1e-12);
    }

    #[test]
    fn an_outlier_costs_a_bounded_factor() {
        // A 10σ reading: the Gaussian alone would make the cell e^-50 times less likely than one at the
        // mean; with ε = 0.02 over 60 dB the ratio is bounded near ε/W against the peak.
        let h = NoiseHypothesis {
            offset_db: 0.0,
            sd_db: 5.0,
            rho: 0.0,
            mistake_rate: 0.1,
            range_scale: 1.0,
            duty: 1.0,
            second_db: None,
            log_prior: 0.0,
        };
        let mut out = [0.0; 2];
        soft_likelihood(&h, (50.0, 0.0), &[0.0, 50.0], None, None, (0.02, 60.0), &mut out);
        let ratio = out[0] / out[1];
        assert!(ratio > 4e-3 && ratio < 5e-3, "{ratio}");
    }
}
