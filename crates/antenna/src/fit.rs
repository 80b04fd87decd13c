//! Calibration of the antenna pair from one or more rotations.
//!
//! 1. Pairing: the difference d = front − rear is formed at common instants (see [`pair`]), so a change of
//!    transmitter power during the turn, which both antennas see, cancels.
//! 2. Channel offset and mean curve: d(b) = offset + m(b) + noise, with m(b) a Fourier series without a
//!    constant term, fitted by least squares. For identical antennas mounted back to back the curve is
//!    antisymmetric, m(b + 180°) = −m(b), so it averages to zero over a full turn and the constant term is
//!    the channel offset. Each rotation gets its own offset (dongle gains drift between sessions); the
//!    harmonics are shared. The number of harmonics K minimises BIC = n ln(RSS/n) + p ln n.
//! 3. σ: the residual standard deviation, √(RSS / (n − p)).
//! 4. Cone width α and mistake rate μ of the paper's FOV model, two ways: maximum likelihood of the
//!    observed bits z = [d − offset > 0] over α on a 1° grid with μ at its closed-form optimum (mistakes /
//!    samples in the cones), and the same criterion applied to the fitted model's probabilities
//!    P(z = 1 | b) = Φ(m(b)/σ) on a 0.5° bearing grid (the cone model closest to the soft model in
//!    Kullback–Leibler divergence).

use foxhunt_core::antenna::{Antenna, AntennaModel, AntennaModelError, SIGMA_RANGE_DB};
use foxhunt_core::geometry::{wrap_180, wrap_360};
use foxhunt_core::normal::normal_cdf;
use foxhunt_core::rotation::{Rotation, Sample};

/// Highest harmonic BIC may choose. Eight harmonics resolve 22° features, finer than the 60° cone
/// edges we care about, and keep at least several samples per parameter for one rotation of ~60 samples.
pub const MAX_HARMONIC: usize = 8;

/// Why a calibration could not be fitted.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    #[error("no rotation given")]
    NoRotations,
    #[error("{samples} paired samples are too few for even one harmonic and {offsets} offsets")]
    TooFewSamples { samples: usize, offsets: usize },
    #[error("the least-squares system is singular (bearings too clustered for {harmonics} harmonics)")]
    Singular { harmonics: usize },
    #[error(
        "{source_name}: front − rear is {diff_db:+.3} dB at every bearing (spread {spread_db:.3} dB, under \
         {min_db} dB): the two antennas read alike, so nothing tells front from rear (one antenna or dongle \
         recorded twice, or a constant column?)"
    )]
    NoContrast { source_name: String, diff_db: f64, spread_db: f64, min_db: f64 },
    #[error(
        "the curve fits the rotation to a residual σ of {sigma_db:.1e} dB, under the {min_db} dB any measured \
         difference has: the readings carry no noise to estimate σ from (synthetic or copied data?)"
    )]
    NoResidual { sigma_db: f64, min_db: f64 },
    #[error("the fitted model is not usable")]
    Model(#[from] AntennaModelError),
    #[error("a mistake rate to inflate σ to must be between 0 and 0.5 (a coin flip), got {mu}")]
    MistakeRateOutOfRange { mu: f64 },
    #[error(
        "m(b) makes a mistake rate of only {rate:.3} in {alpha_deg}° cones even at σ = {sigma_db} dB, \
         the largest a model may have; it cannot be brought to {mu}"
    )]
    MistakeRateUnreachable { mu: f64, alpha_deg: f64, sigma_db: f64, rate: f64 },
}

/// How front and rear were brought onto common instants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Pairing {
    /// Both antennas were read at the same instants (identical bearing sequences): paired row by row.
    SameInstants,
    /// The bearing sequences differ: the other antenna was interpolated onto this one's bearings.
    InterpolatedOnto(Antenna),
}

/// One front/rear pair at a common bearing.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PairedSample {
    /// Wrapped into [0, 360).
    pub rel_bearing_deg: f64,
    pub front_db: f64,
    pub rear_db: f64,
}

impl PairedSample {
    pub fn diff_db(&self) -> f64 {
        self.front_db - self.rear_db
    }
}

/// The paired samples of one rotation.
#[derive(Debug, Clone, PartialEq)]
pub struct Paired {
    pub source: String,
    pub pairing: Pairing,
    /// Rows dropped because they repeat the first row of their antenna (the point that closes a polar
    /// plot, not a new measurement).
    pub closing_rows_dropped: usize,
    pub samples: Vec<PairedSample>,
}

/// Folds a bearing into [0, 180]: the angle off the front axis.
pub fn off_axis_deg(deg: f64) -> f64 {
    wrap_180(deg).abs()
}

/// Drops a final row that repeats the first (same wrapped bearing and strength).
fn without_closing_row(samples: &[Sample]) -> (&[Sample], usize) {
    match (samples.first(), samples.last()) {
        (Some(first), Some(last))
            if samples.len() > 1
                && (wrap_360(first.rel_bearing_deg) - wrap_360(last.rel_bearing_deg)).abs() < 1e-9
                && first.strength_db == last.strength_db =>
        {
            (&samples[..samples.len() - 1], 1)
        }
        _ => (samples, 0),
    }
}

/// (wrapped bearing, strength) of the samples, sorted by bearing. A [`Rotation`] covers the turn, so
/// neighbours are at most `MAX_GAP_DEG` apart.
fn sorted(samples: &[Sample]) -> Vec<(f64, f64)> {
    let mut sorted: Vec<(f64, f64)> =
        samples.iter().map(|s| (wrap_360(s.rel_bearing_deg), s.strength_db)).collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    sorted
}

/// Linear interpolation around the circle in samples sorted by wrapped bearing.
fn interpolate_circular(sorted: &[(f64, f64)], bearing_deg: f64) -> f64 {
    let b = wrap_360(bearing_deg);
    let upper = sorted.partition_point(|s| s.0 < b);
    let (lo, hi) = match upper {
        0 => ((sorted[sorted.len() - 1].0 - 360.0, sorted[sorted.len() - 1].1), sorted[0]),
        i if i == sorted.len() => (sorted[i - 1], (sorted[0].0 + 360.0, sorted[0].1)),
        i => (sorted[i - 1], sorted[i]),
    };
    let width = hi.0 - lo.0;
    if width <= 0.0 { 0.5 * (lo.1 + hi.1) } else { lo.1 + (hi.1 - lo.1) * (b - lo.0) / width }
}

/// Pairs front and rear at common instants.
///
/// The file has no time column, but each antenna's rows are in time order. When both antennas list the
/// same bearing sequence they were read together, and pairing row by row pairs equal times: a
/// transmitter whose power changes during the turn (the paper's second file) then changes both readings
/// of a pair alike and the difference is unaffected. Otherwise the antenna with more samples is
/// interpolated (linearly, wrapping at 360°) onto the bearings of the other; that pairs equal times only
/// for a steady single turn with a steady transmitter, which is why the pairing is reported.
pub fn pair(rotation: &Rotation) -> Paired {
    let (front, front_dropped) = without_closing_row(rotation.front());
    let (rear, rear_dropped) = without_closing_row(rotation.rear());
    let (front_sorted, rear_sorted) = (sorted(front), sorted(rear));
    let same_instants = front.len() == rear.len()
        && front.iter().zip(rear).all(|(f, r)| (f.rel_bearing_deg - r.rel_bearing_deg).abs() < 1e-9);
    let (pairing, samples) = if same_instants {
        let samples = front
            .iter()
            .zip(rear)
            .map(|(f, r)| PairedSample {
                rel_bearing_deg: wrap_360(f.rel_bearing_deg),
                front_db: f.strength_db,
                rear_db: r.strength_db,
            })
            .collect();
        (Pairing::SameInstants, samples)
    } else if front.len() <= rear.len() {
        let samples = front_sorted
            .iter()
            .map(|&(b, s)| PairedSample {
                rel_bearing_deg: b,
                front_db: s,
                rear_db: interpolate_circular(&rear_sorted, b),
            })
            .collect();
        (Pairing::InterpolatedOnto(Antenna::Front), samples)
    } else {
        let samples = rear_sorted
            .iter()
            .map(|&(b, s)| PairedSample {
                rel_bearing_deg: b,
                front_db: interpolate_circular(&front_sorted, b),
                rear_db: s,
            })
            .collect();
        (Pairing::InterpolatedOnto(Antenna::Rear), samples)
    };
    Paired {
        source: rotation.source().to_string(),
        pairing,
        closing_rows_dropped: front_dropped + rear_dropped,
        samples,
    }
}

/// A fitted cone model and how well it explains the data.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ConeFit {
    pub alpha_deg: f64,
    pub mu: f64,
    /// The α values (1° grid) whose likelihood ties the best; `alpha_deg` is the middle of this run.
    pub alpha_range_deg: (f64, f64),
    /// Log-likelihood at the optimum (natural log; for the model-implied fit, an expectation per
    /// bearing-grid point times the grid size).
    pub log_likelihood: f64,
    /// Points inside the cones at `alpha_deg`, and the (expected) number of wrong bits among them.
    pub in_cones: f64,
    pub mistakes: f64,
}

/// Maximum-likelihood cone fit. `points` are (bearing, probability that z = 1); observed bits give
/// probabilities 0 or 1, which makes this the likelihood of the bits, while model probabilities make it
/// the expected log-likelihood.
fn fit_cones(points: &[(f64, f64)]) -> ConeFit {
    let evaluate = |alpha_deg: f64| -> (f64, f64, f64, f64) {
        let half = alpha_deg / 2.0;
        let mut in_cones = 0.0;
        let mut mistakes = 0.0;
        let mut between = 0.0;
        for &(bearing, p_one) in points {
            let off = off_axis_deg(bearing);
            if off <= half {
                in_cones += 1.0;
                mistakes += 1.0 - p_one;
            } else if off >= 180.0 - half {
                in_cones += 1.0;
                mistakes += p_one;
            } else {
                between += 1.0;
            }
        }
        // A rate above one half would mean the antennas are swapped; the model caps it at a coin flip.
        let mu = if in_cones > 0.0 { (mistakes / in_cones).min(0.5) } else { 0.5 };
        let xlogy = |x: f64, y: f64| if x > 0.0 { x * y.ln() } else { 0.0 };
        let correct = in_cones - mistakes;
        let log_likelihood = xlogy(correct, 1.0 - mu) + xlogy(mistakes, mu) + between * 0.5f64.ln();
        (mu, log_likelihood, in_cones, mistakes)
    };
    let grid: Vec<(f64, f64, f64)> = (0..=180)
        .map(|a| {
            let alpha_deg = a as f64;
            let (mu, ll, _, _) = evaluate(alpha_deg);
            (alpha_deg, mu, ll)
        })
        .collect();
    let best_ll = grid.iter().map(|g| g.2).fold(f64::NEG_INFINITY, f64::max);
    let tolerance = 1e-9 * best_ll.abs().max(1.0);
    let first = grid.iter().position(|g| g.2 >= best_ll - tolerance).unwrap_or(0);
    let run = grid[first..].iter().take_while(|g| g.2 >= best_ll - tolerance).count();
    let last = first + run - 1;
    let alpha_deg = ((grid[first].0 + grid[last].0) / 2.0).round();
    let (mu, log_likelihood, in_cones, mistakes) = evaluate(alpha_deg);
    ConeFit {
        alpha_deg,
        mu,
        alpha_range_deg: (grid[first].0, grid[last].0),
        log_likelihood,
        in_cones,
        mistakes,
    }
}

/// One-sided 95% upper confidence bound (Clopper–Pearson) on a rate after `mistakes` in `trials`:
/// the rate at which seeing at most that many mistakes has probability 0.05. Zero observed mistakes in
/// 40 trials still allows a rate up to 0.072.
pub fn rate_upper_95(mistakes: u64, trials: u64) -> f64 {
    if trials == 0 || mistakes >= trials {
        return 1.0;
    }
    let cdf = |p: f64| -> f64 {
        // P(X <= mistakes) for X ~ Binomial(trials, p), summed in logs to stay finite for large n.
        let (n, ln_p, ln_q) = (trials as f64, p.ln(), (1.0 - p).ln());
        let mut ln_choose = 0.0;
        let mut total = 0.0;
        for k in 0..=mistakes {
            if k > 0 {
                ln_choose += ((n - k as f64 + 1.0) / k as f64).ln();
            }
            total += (ln_choose + k as f64 * ln_p + (n - k as f64) * ln_q).exp();
        }
        total
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) > 0.05 { lo = mid } else { hi = mid }
    }
    hi
}

/// Mistake rate the soft model implies inside cones of width `alpha_deg` when the noise is `sigma_db`:
/// the mean over bearings in the cones of P(wrong bit) = Φ(∓m(b)/σ).
pub fn model_mistake_rate(model: &AntennaModel, alpha_deg: f64, sigma_db: f64) -> f64 {
    let half = alpha_deg / 2.0;
    let mut in_cones = 0.0;
    let mut mistakes = 0.0;
    for i in 0..720 {
        let bearing = i as f64 * 0.5;
        let off = off_axis_deg(bearing);
        let p_one = normal_cdf(model.mean_db(bearing) / sigma_db);
        if off <= half {
            in_cones += 1.0;
            mistakes += 1.0 - p_one;
        } else if off >= 180.0 - half {
            in_cones += 1.0;
            mistakes += p_one;
        }
    }
    if in_cones > 0.0 { mistakes / in_cones } else { 0.0 }
}

/// The noise σ (dB) at which the soft model's mistake rate in cones of `alpha_deg` equals `mu`, by
/// bisection over the σ a model may have ([`SIGMA_RANGE_DB`], 0.01–100 dB); `None` if no σ in that
/// range reaches it. This links a rotation, whose noise is low, to the higher mistake rates seen in
/// flight.
pub fn sigma_for_mistake_rate(model: &AntennaModel, alpha_deg: f64, mu: f64) -> Option<f64> {
    let (mut lo, mut hi) = SIGMA_RANGE_DB;
    let excess = |sigma: f64| model_mistake_rate(model, alpha_deg, sigma) - mu;
    if excess(lo) > 0.0 || excess(hi) < 0.0 {
        return None;
    }
    for _ in 0..60 {
        // Bisect in log σ: the range spans four decades.
        let mid = (lo * hi).sqrt();
        if excess(mid) < 0.0 { lo = mid } else { hi = mid }
    }
    Some((lo * hi).sqrt())
}

/// Fraction of paired samples inside cones of width `alpha_deg` whose bit z = [d − offset > 0] is wrong.
pub fn mistake_rate(paired: &[Paired], offsets_db: &[f64], alpha_deg: f64) -> (f64, usize) {
    let half = alpha_deg / 2.0;
    let mut in_cones = 0usize;
    let mut mistakes = 0usize;
    for (rotation, offset) in paired.iter().zip(offsets_db) {
        for s in &rotation.samples {
            let front_louder = s.diff_db() - offset > 0.0;
            let off = off_axis_deg(s.rel_bearing_deg);
            if off <= half {
                in_cones += 1;
                mistakes += usize::from(!front_louder);
            } else if off >= 180.0 - half {
                in_cones += 1;
                mistakes += usize::from(front_louder);
            }
        }
    }
    (if in_cones > 0 { mistakes as f64 / in_cones as f64 } else { 0.0 }, in_cones)
}

/// One row of the order-selection table.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OrderScore {
    pub harmonics: usize,
    pub parameters: usize,
    pub residual_sd_db: f64,
    pub bic: f64,
}

/// Everything `foxhunt calibrate` reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The mean curve and σ, with `offset_db` the sample-weighted mean of the per-rotation offsets.
    pub model: AntennaModel,
    pub paired: Vec<Paired>,
    /// Channel offset of each rotation, dB, in the order given.
    pub offsets_db: Vec<f64>,
    pub order_scores: Vec<OrderScore>,
    /// Cone fit to the observed bits.
    pub cones_observed: ConeFit,
    /// Cone fit to the soft model's P(z = 1 | b) = Φ(m(b)/σ).
    pub cones_model: ConeFit,
}

impl Calibration {
    pub fn sample_count(&self) -> usize {
        self.paired.iter().map(|p| p.samples.len()).sum()
    }
}

struct LeastSquares {
    coefficients: Vec<f64>,
    rss: f64,
}

/// Columns: one indicator per rotation (its offset), then cos(kb), sin(kb) for k = 1..=harmonics.
fn design_row(rotation_index: usize, rotations: usize, bearing_deg: f64, harmonics: usize) -> Vec<f64> {
    let b = bearing_deg.to_radians();
    let mut row = vec![0.0; rotations + 2 * harmonics];
    row[rotation_index] = 1.0;
    for k in 1..=harmonics {
        row[rotations + 2 * (k - 1)] = (k as f64 * b).cos();
        row[rotations + 2 * (k - 1) + 1] = (k as f64 * b).sin();
    }
    row
}

/// Least squares by the normal equations and a Cholesky factorisation. Hand-written because the system
/// is at most 20 × 20 and well conditioned (sines and cosines over a covered circle); a linear-algebra
/// crate would add a large dependency for thirty lines.
fn least_squares(paired: &[Paired], harmonics: usize) -> Result<LeastSquares, FitError> {
    let p = paired.len() + 2 * harmonics;
    let mut normal = vec![vec![0.0; p]; p];
    let mut rhs = vec![0.0; p];
    for (index, rotation) in paired.iter().enumerate() {
        for s in &rotation.samples {
            let row = design_row(index, paired.len(), s.rel_bearing_deg, harmonics);
            for i in 0..p {
                rhs[i] += row[i] * s.diff_db();
                for j in 0..=i {
                    normal[i][j] += row[i] * row[j];
                }
            }
        }
    }
    // In-place Cholesky: normal = L Lᵀ, L stored in the lower triangle.
    for j in 0..p {
        let diagonal = normal[j][j] - (0..j).map(|k| normal[j][k] * normal[j][k]).sum::<f64>();
        if diagonal <= 1e-9 * (1.0 + normal[j][j].abs()) {
            return Err(FitError::Singular { harmonics });
        }
        normal[j][j] = diagonal.sqrt();
        for i in j + 1..p {
            let dot: f64 = (0..j).map(|k| normal[i][k] * normal[j][k]).sum();
            normal[i][j] = (normal[i][j] - dot) / normal[j][j];
        }
    }
    let mut y = vec![0.0; p];
    for i in 0..p {
        y[i] = (rhs[i] - (0..i).map(|k| normal[i][k] * y[k]).sum::<f64>()) / normal[i][i];
    }
    let mut coefficients = vec![0.0; p];
    for i in (0..p).rev() {
        coefficients[i] =
            (y[i] - (i + 1..p).map(|k| normal[k][i] * coefficients[k]).sum::<f64>()) / normal[i][i];
    }
    let mut rss = 0.0;
    for (index, rotation) in paired.iter().enumerate() {
        for s in &rotation.samples {
            let row = design_row(index, paired.len(), s.rel_bearing_deg, harmonics);
            let fitted: f64 = row.iter().zip(&coefficients).map(|(x, c)| x * c).sum();
            rss += (s.diff_db() - fitted).powi(2);
        }
    }
    Ok(LeastSquares { coefficients, rss })
}

/// The cone model closest to the soft model's P(z = 1 | b) = Φ(m(b)/σ) (maximum expected
/// log-likelihood over a 0.5° bearing grid, the same grid as [`model_mistake_rate`]).
pub fn cones_from_model(model: &AntennaModel) -> ConeFit {
    let implied: Vec<(f64, f64)> = (0..720)
        .map(|i| {
            let bearing = i as f64 * 0.5;
            (bearing, normal_cdf(model.mean_db(bearing) / model.sigma_db))
        })
        .collect();
    fit_cones(&implied)
}

/// What [`inflate_sigma_to_mistake_rate`] did to σ.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum Inflation {
    /// σ was raised from the rotation's residual to reach the mistake rate.
    Raised { from_db: f64, to_db: f64 },
    /// The model already makes at least that mistake rate at its σ (`mistake_rate`); σ is unchanged.
    Kept { sigma_db: f64, mistake_rate: f64 },
}

/// Raises `model.sigma_db` so that the model's mistake rate in cones of `alpha_deg` is `mu` (in (0, 0.5));
/// leaves σ alone when the model already makes that many mistakes, and never lowers it.
/// A rotation is recorded close to the transmitter with the vehicle still, so its residual σ understates
/// the noise of a difference measured in flight; matching a mistake rate measured in flight carries the
/// rotation's curve over to flight conditions.
pub fn inflate_sigma_to_mistake_rate(
    model: &mut AntennaModel,
    alpha_deg: f64,
    mu: f64,
) -> Result<Inflation, FitError> {
    if !(mu > 0.0 && mu < 0.5) {
        return Err(FitError::MistakeRateOutOfRange { mu });
    }
    let from_db = model.sigma_db;
    let rate = model_mistake_rate(model, alpha_deg, from_db);
    if rate >= mu {
        return Ok(Inflation::Kept { sigma_db: from_db, mistake_rate: rate });
    }
    match sigma_for_mistake_rate(model, alpha_deg, mu) {
        Some(to_db) if to_db > from_db => {
            model.sigma_db = to_db;
            Ok(Inflation::Raised { from_db, to_db })
        }
        // The bisection's last step can land a hair below σ when the rate at σ is a hair below μ.
        Some(_) => Ok(Inflation::Kept { sigma_db: from_db, mistake_rate: rate }),
        None => {
            let sigma_db = SIGMA_RANGE_DB.1;
            Err(FitError::MistakeRateUnreachable {
                mu,
                alpha_deg,
                sigma_db,
                rate: model_mistake_rate(model, alpha_deg, sigma_db),
            })
        }
    }
}

/// The spread of front − rear below which a rotation cannot tell front from rear: the smallest σ a
/// model may have, since the residual of such a rotation is smaller still.
const MIN_CONTRAST_DB: f64 = SIGMA_RANGE_DB.0;

/// Refuses a rotation whose two antennas read alike (front − rear the same at every bearing).
fn check_contrast(paired: &Paired) -> Result<(), FitError> {
    let (lo, hi) = paired
        .samples
        .iter()
        .map(PairedSample::diff_db)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), d| (lo.min(d), hi.max(d)));
    if hi - lo < MIN_CONTRAST_DB {
        return Err(FitError::NoContrast {
            source_name: paired.source.clone(),
            // Rounded so that a difference of −1e−17 does not print as −0.000.
            diff_db: (0.5 * (lo + hi) * 1e3).round() / 1e3 + 0.0,
            spread_db: hi - lo,
            min_db: MIN_CONTRAST_DB,
        });
    }
    Ok(())
}

/// Fits the antenna model, the channel offsets and the cone model to one or more rotations.
pub fn calibrate(rotations: &[Rotation]) -> Result<Calibration, FitError> {
    if rotations.is_empty() {
        return Err(FitError::NoRotations);
    }
    let paired: Vec<Paired> = rotations.iter().map(pair).collect();
    paired.iter().try_for_each(check_contrast)?;
    let n: usize = paired.iter().map(|p| p.samples.len()).sum();
    let offsets = paired.len();
    // Keep at least three samples per parameter so σ has degrees of freedom left.
    let max_harmonic = MAX_HARMONIC.min(n.saturating_sub(3 * offsets) / 6);
    if max_harmonic == 0 {
        return Err(FitError::TooFewSamples { samples: n, offsets });
    }
    let mut order_scores = Vec::new();
    let mut best: Option<(f64, usize, LeastSquares)> = None;
    for harmonics in 1..=max_harmonic {
        let fit = least_squares(&paired, harmonics)?;
        let parameters = offsets + 2 * harmonics;
        let n_f = n as f64;
        // Guard the log against an exact fit.
        let bic = n_f * (fit.rss / n_f).max(1e-300).ln() + parameters as f64 * n_f.ln();
        order_scores.push(OrderScore {
            harmonics,
            parameters,
            residual_sd_db: (fit.rss / (n - parameters) as f64).sqrt(),
            bic,
        });
        if best.as_ref().is_none_or(|(b, _, _)| bic < *b) {
            best = Some((bic, harmonics, fit));
        }
    }
    let Some((_, harmonics, fit)) = best else {
        return Err(FitError::TooFewSamples { samples: n, offsets });
    };
    let parameters = offsets + 2 * harmonics;
    let offsets_db = fit.coefficients[..offsets].to_vec();
    let mut cos_db = vec![0.0];
    let mut sin_db = vec![0.0];
    for k in 0..harmonics {
        cos_db.push(fit.coefficients[offsets + 2 * k]);
        sin_db.push(fit.coefficients[offsets + 2 * k + 1]);
    }
    let offset_db =
        paired.iter().zip(&offsets_db).map(|(p, o)| o * p.samples.len() as f64).sum::<f64>() / n as f64;
    let sigma_db = (fit.rss / (n - parameters) as f64).sqrt();
    if sigma_db < SIGMA_RANGE_DB.0 {
        return Err(FitError::NoResidual { sigma_db, min_db: SIGMA_RANGE_DB.0 });
    }
    // The date is the caller's to give (`foxhunt calibrate` knows when the rotations were made).
    let model = AntennaModel { sigma_db, offset_db, cos_db, sin_db, calibrated_utc: None };
    model.validate()?;

    let observed: Vec<(f64, f64)> = paired
        .iter()
        .zip(&offsets_db)
        .flat_map(|(p, offset)| {
            p.samples
                .iter()
                .map(move |s| (s.rel_bearing_deg, f64::from(u8::from(s.diff_db() - offset > 0.0))))
        })
        .collect();
    let cones_observed = fit_cones(&observed);
    let cones_model = cones_from_model(&model);
    Ok(Calibration { model, paired, offsets_db, order_scores, cones_observed, cones_model })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn rotation(front: &[(f64, f64)], rear: &[(f64, f64)]) -> Rotation {
        let samples = |v: &[(f64, f64)]| {
            v.iter().map(|&(rel_bearing_deg, strength_db)| Sample { rel_bearing_deg, strength_db }).collect()
        };
        Rotation::new("test", samples(front), samples(rear)).unwrap()
    }

    /// Deterministic noise, uniform in ±`amplitude_db` (a measured rotation always has some).
    fn noise(seed: u64, amplitude_db: f64) -> impl FnMut() -> f64 {
        let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            amplitude_db * (2.0 * (state >> 11) as f64 / (1u64 << 53) as f64 - 1.0)
        }
    }

    /// A synthetic pair: cardioid-like patterns, a 2 dB channel offset, a transmitter whose power ramps
    /// by 10 dB during the turn (seen by both antennas), and front readings with `noise_db` of noise.
    fn synthetic(n: usize, offset_db: f64, noise_db: f64) -> Rotation {
        let mut noise = noise(7, noise_db);
        let front: Vec<(f64, f64)> = (0..n)
            .map(|i| {
                let b = i as f64 * 360.0 / n as f64;
                let ramp = 10.0 * i as f64 / n as f64;
                let pattern = 6.0 * b.to_radians().cos() + 1.5 * (3.0 * b.to_radians()).cos();
                (b, ramp + pattern + offset_db + noise())
            })
            .collect();
        let rear: Vec<(f64, f64)> = (0..n)
            .map(|i| {
                let b = i as f64 * 360.0 / n as f64;
                let ramp = 10.0 * i as f64 / n as f64;
                (b, ramp - 6.0 * b.to_radians().cos() - 1.5 * (3.0 * b.to_radians()).cos())
            })
            .collect();
        rotation(&front, &rear)
    }

    #[test]
    fn recovers_offset_and_curve_despite_power_ramp() {
        let cal = calibrate(&[synthetic(72, 2.0, 0.2)]).unwrap();
        assert_eq!(cal.paired[0].pairing, Pairing::SameInstants);
        // Uniform ±0.2 dB noise has σ 0.115 dB; 72 samples pin each coefficient to about 0.02 dB.
        assert!((cal.offsets_db[0] - 2.0).abs() < 0.05, "{:?}", cal.offsets_db);
        assert!((cal.model.cos_db[1] - 12.0).abs() < 0.05 && (cal.model.cos_db[3] - 3.0).abs() < 0.05);
        assert!((cal.model.mean_db(180.0) + 15.0).abs() < 0.2);
        assert!((0.08..0.15).contains(&cal.model.sigma_db), "{}", cal.model.sigma_db);
    }

    /// Rotations that cannot give a model are refused with the reason, never fitted to σ = 0.
    #[test]
    fn degenerate_rotations_are_refused() {
        let bearings = |n: usize| (0..n).map(move |i| i as f64 * 360.0 / n as f64);
        let mut wobble = noise(3, 2.0);
        let front: Vec<(f64, f64)> =
            bearings(36).map(|b| (b, 10.0 * b.to_radians().cos() + wobble())).collect();
        let shifted: Vec<(f64, f64)> = front.iter().map(|&(b, s)| (b, s - 3.0)).collect();
        let constant: Vec<(f64, f64)> = bearings(36).map(|b| (b, -40.0)).collect();
        for (front, rear, want) in [
            (&front, &front, "front − rear is +0.000 dB at every bearing"),
            (&front, &shifted, "front − rear is +3.000 dB at every bearing"),
            (&constant, &constant, "the two antennas read alike"),
        ] {
            let err = calibrate(&[rotation(front, rear)]).unwrap_err();
            assert!(matches!(err, FitError::NoContrast { .. }) && err.to_string().contains(want), "{err}");
        }
        // One file without contrast spoils a joint fit too, and is named.
        let good = synthetic(72, 0.0, 0.2);
        let err = calibrate(&[good, rotation(&front, &front)]).unwrap_err().to_string();
        assert!(err.starts_with("test: front − rear"), "{err}");
        // Readings without noise fit exactly: no σ to estimate.
        let err = calibrate(&[synthetic(72, 2.0, 0.0)]).unwrap_err();
        assert!(matches!(err, FitError::NoResidual { .. }) && err.to_string().contains("no noise"), "{err}");
    }

    #[test]
    fn inflation_raises_keeps_or_refuses() {
        let mut model = AntennaModel {
            sigma_db: 1.0,
            offset_db: 0.0,
            cos_db: vec![0.0, 10.0],
            sin_db: vec![0.0, 0.0],
            calibrated_utc: None,
        };
        let raised = inflate_sigma_to_mistake_rate(&mut model, 120.0, 0.1).unwrap();
        let Inflation::Raised { from_db, to_db } = raised else { panic!("{raised:?}") };
        assert_eq!((from_db, to_db), (1.0, model.sigma_db));
        assert!((model_mistake_rate(&model, 120.0, to_db) - 0.1).abs() < 1e-6);
        // Already noisy enough: σ stays, and the report says so.
        let kept = inflate_sigma_to_mistake_rate(&mut model, 120.0, 0.05).unwrap();
        assert!(
            matches!(kept, Inflation::Kept { sigma_db, mistake_rate } if sigma_db == to_db && mistake_rate > 0.05)
        );
        assert_eq!(model.sigma_db, to_db);
        for mu in [0.0, 0.5, -1.0, f64::NAN] {
            let err = inflate_sigma_to_mistake_rate(&mut model, 120.0, mu).unwrap_err();
            assert!(matches!(err, FitError::MistakeRateOutOfRange { .. }), "{mu}: {err}");
        }
        // A curve so strong that even the largest σ leaves fewer mistakes than asked.
        let mut strong = AntennaModel {
            sigma_db: 1.0,
            offset_db: 0.0,
            cos_db: vec![0.0, 150.0],
            sin_db: vec![0.0, 0.0],
            calibrated_utc: None,
        };
        let err = inflate_sigma_to_mistake_rate(&mut strong, 120.0, 0.45).unwrap_err();
        assert!(err.to_string().contains("cannot be brought to 0.45"), "{err}");
        assert_eq!(strong.sigma_db, 1.0);
    }

    #[test]
    fn closing_row_is_dropped_and_interleaved_bearings_are_interpolated() {
        let rot = synthetic(36, 0.0, 0.0);
        let closed = |samples: &[Sample]| samples.iter().chain(samples.first()).copied().collect::<Vec<_>>();
        let rot = Rotation::new("test", closed(rot.front()), closed(rot.rear())).unwrap();
        let paired = pair(&rot);
        assert_eq!((paired.closing_rows_dropped, paired.samples.len()), (2, 36));

        // Rear read half-way between front readings of a static transmitter: interpolation onto the
        // front's bearings recovers the difference up to the interpolation error of a smooth curve.
        let front: Vec<(f64, f64)> =
            (0..72).map(|i| (i as f64 * 5.0, 6.0 * (i as f64 * 5f64).to_radians().cos())).collect();
        let rear: Vec<(f64, f64)> = (0..72)
            .map(|i| (i as f64 * 5.0 + 2.5, -6.0 * (i as f64 * 5.0 + 2.5).to_radians().cos()))
            .collect();
        let paired = pair(&rotation(&front, &rear));
        assert_eq!(paired.pairing, Pairing::InterpolatedOnto(Antenna::Front));
        for s in &paired.samples {
            assert!((s.diff_db() - 12.0 * s.rel_bearing_deg.to_radians().cos()).abs() < 0.03, "{s:?}");
        }
    }

    #[test]
    fn cone_fit_recovers_a_sampled_cone_model() {
        // Bits drawn deterministically from α = 100°, μ = 0.2: every fifth sample in a cone is wrong,
        // samples between the cones alternate.
        let mut points = Vec::new();
        let mut in_cone = 0;
        let mut between = 0;
        for i in 0..3600 {
            let b = i as f64 * 0.1;
            let off = off_axis_deg(b);
            let truth_front = off <= 50.0;
            let truth_rear = off >= 130.0;
            let z = if truth_front || truth_rear {
                in_cone += 1;
                let wrong = in_cone % 5 == 0;
                truth_front != wrong
            } else {
                between += 1;
                between % 2 == 0
            };
            points.push((b, f64::from(u8::from(z))));
        }
        let fit = fit_cones(&points);
        assert!((fit.alpha_deg - 100.0).abs() <= 1.0, "{fit:?}");
        assert!((fit.mu - 0.2).abs() < 0.01, "{fit:?}");
    }

    #[test]
    fn upper_bound_matches_clopper_pearson() {
        // Zero mistakes has the closed form 1 − 0.05^(1/n); 3 of 50 is the Beta(4, 47) 95% quantile,
        // 0.147837 (checked with an independent exact binomial sum).
        assert!((rate_upper_95(0, 40) - (1.0 - 0.05f64.powf(1.0 / 40.0))).abs() < 1e-9);
        assert!((rate_upper_95(3, 50) - 0.147837).abs() < 1e-5, "{}", rate_upper_95(3, 50));
        assert_eq!(rate_upper_95(5, 5), 1.0);
    }

    #[test]
    fn sigma_for_mistake_rate_inverts_the_model() {
        let model = AntennaModel {
            sigma_db: 1.0,
            offset_db: 0.0,
            cos_db: vec![0.0, 10.0],
            sin_db: vec![0.0, 0.0],
            calibrated_utc: None,
        };
        let sigma = sigma_for_mistake_rate(&model, 120.0, 0.1).unwrap();
        assert!((model_mistake_rate(&model, 120.0, sigma) - 0.1).abs() < 1e-6);
        // More noise, more mistakes.
        assert!(model_mistake_rate(&model, 120.0, 2.0 * sigma) > 0.1);
        assert!(sigma_for_mistake_rate(&model, 120.0, 0.6).is_none());
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

        /// Any rotation, however odd its readings: calibrate refuses it with a reason, or gives a model
        /// that `--antenna-model` accepts; inflating that model's σ keeps it valid.
        #[test]
        fn calibrate_gives_a_valid_model_or_a_reason(
            n in 12usize..60,
            front_back_db in prop_oneof![Just(0.0), 0.0..40.0f64],
            noise_db in prop_oneof![Just(0.0), Just(1e-6), 0.0..10.0f64],
            seed in any::<u64>(),
            wild in prop::option::weighted(0.1, (0usize..12, -1000.0..1000.0f64)),
            copy_rear in prop::bool::weighted(0.2),
            mu in 0.01..0.49f64,
        ) {
            let mut noise = noise(seed, noise_db);
            let mut reading = |b: f64, sign: f64| sign * front_back_db / 2.0 * b.to_radians().cos() + noise();
            let bearings: Vec<f64> = (0..n).map(|i| i as f64 * 360.0 / n as f64).collect();
            let mut front: Vec<(f64, f64)> = bearings.iter().map(|&b| (b, reading(b, 1.0))).collect();
            if let Some((i, value)) = wild {
                front[i].1 = value;
            }
            let rear: Vec<(f64, f64)> =
                if copy_rear { front.clone() } else { bearings.iter().map(|&b| (b, reading(b, -1.0))).collect() };
            match calibrate(&[rotation(&front, &rear)]) {
                Ok(mut cal) => {
                    prop_assert!(!copy_rear);
                    prop_assert!(cal.model.validate().is_ok(), "{:?}", cal.model);
                    if inflate_sigma_to_mistake_rate(&mut cal.model, 120.0, mu).is_ok() {
                        prop_assert!(cal.model.validate().is_ok(), "{:?}", cal.model);
                    }
                }
                // A copied column has no contrast whatever the readings; other refusals say why.
                Err(err) => prop_assert!(
                    !copy_rear || matches!(err, FitError::NoContrast { .. }),
                    "{err}"
                ),
            }
        }
    }
}
