//! The paper's flight-test validation of a journal: did the flight's observations follow the sensor
//! model the hunt assumed?
//!
//! - The cone model: of the observations with the transmitter in the front or rear cone (α from the
//!   journal's `HuntConfig`), the fraction that was wrong (the front antenna louder with the
//!   transmitter behind, or the rear with it ahead), against the model's mistake rate μ; and of those
//!   between the cones, the fraction with z = 1, against the model's 0.5. The paper measured 13 wrong
//!   of 179 (μ = 0.073) and 111 of 203 with z = 1 (54.7%).
//! - The antenna model: the residuals d − m(b) of the measured dB differences, their sd against the
//!   model's σ, their mean (a channel offset the calibration missed) and their lag-1 autocorrelation
//!   (the filter assumes independent readings).
//!
//! Everything here is arithmetic on a journal already read; the command reads the files and prints.

use foxhunt_core::sensor::fov::ConeEdges;
use foxhunt_core::sensor::{ConeRegion, Pattern};
use foxhunt_core::{GeodesyError, LatLon, LocalFrame, Ne, Observation};
use serde::Serialize;

use crate::reader::Journal;

/// The paper's flight test: observations wrong in the cones, of those in the cones.
pub const PAPER_CONE_WRONG: (u64, u64) = (13, 179);
/// The paper's flight test: observations with z = 1 between the cones, of those between.
pub const PAPER_BETWEEN_FRONT: (u64, u64) = (111, 203);

/// The standard normal quantile of a two-sided 95% interval.
const Z95: f64 = 1.959_963_984_540_054;

/// Why a journal cannot be analysed.
#[derive(Debug, thiserror::Error)]
pub enum AnalyzeError {
    #[error(
        "{}: no transmitter position: the journal records none (a real flight), so it must be given",
        path.display()
    )]
    NoTransmitter { path: std::path::PathBuf },
    #[error(
        "{}: a transmitter given as LAT,LON needs the journal's geodetic origin, and it has none \
         (a Monte Carlo run, whose header holds the true position instead)",
        path.display()
    )]
    NoOrigin { path: std::path::PathBuf },
    #[error("{}: the journal's origin: {source}", path.display())]
    BadOrigin { path: std::path::PathBuf, source: GeodesyError },
    #[error(
        "{}: no tick has a front/rear observation to analyse ({ticks} ticks: {bearings} with a bearing, \
         {none} with none)",
        path.display()
    )]
    NoUsableTicks { path: std::path::PathBuf, ticks: usize, bearings: usize, none: usize },
    #[error("{}: the journal's antenna model or σ: {reason}", path.display())]
    Model { path: std::path::PathBuf, reason: String },
}

/// `k` of `n`, with its Wilson 95% interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Proportion {
    pub k: u64,
    pub n: u64,
    /// k / n (none when n = 0).
    pub rate: Option<f64>,
    /// The Wilson score interval at 95%, which keeps its coverage for small n and rates near 0.
    pub ci95: Option<[f64; 2]>,
}

impl Proportion {
    pub fn new(k: u64, n: u64) -> Self {
        let k = k.min(n);
        Self { k, n, rate: (n > 0).then(|| k as f64 / n as f64), ci95: wilson(k, n, Z95) }
    }

    /// Whether `p` lies in the 95% interval (false when there is none).
    pub fn contains(&self, p: f64) -> bool {
        self.ci95.is_some_and(|[lo, hi]| (lo..=hi).contains(&p))
    }
}

/// The Wilson score interval of `k` successes in `n` trials at normal quantile `z`.
fn wilson(k: u64, n: u64, z: f64) -> Option<[f64; 2]> {
    if n == 0 {
        return None;
    }
    let n = n as f64;
    let p = k as f64 / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Some([(centre - half).max(0.0), (centre + half).min(1.0)])
}

/// One usable observation, placed against the transmitter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub tick: u64,
    /// Bearing to the transmitter from the pose, minus the heading, degrees in (−180, 180].
    pub rel_bearing_deg: f64,
    /// The cone of the journal's model the transmitter was in.
    pub region: ConeRegion,
    /// The bit: the front antenna was louder (for a soft reading, d > 0).
    pub front_louder: bool,
    /// d − m(b), dB, when the tick had a measured difference (a soft observation, or the radio's
    /// difference behind a bit).
    pub residual_db: Option<f64>,
}

impl Sample {
    /// The bit says the transmitter is on the other side from where it was.
    pub fn wrong(&self) -> bool {
        match self.region {
            ConeRegion::Front => !self.front_louder,
            ConeRegion::Rear => self.front_louder,
            ConeRegion::Between => false,
        }
    }
}

/// The residuals of the dB differences.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Residuals {
    pub n: usize,
    /// Their mean, dB: a channel offset the calibration left in.
    pub mean_db: f64,
    /// Their standard deviation about that mean (n − 1), dB; none below two residuals.
    pub sd_db: Option<f64>,
    /// Correlation of residuals on consecutive ticks; none without two such pairs.
    pub lag1_autocorrelation: Option<f64>,
    /// Pairs of consecutive ticks that both had a residual.
    pub lag1_pairs: usize,
}

impl Residuals {
    /// The residuals of several runs (journals), each a list of (tick, residual) in tick order: one
    /// mean over all, and lag-1 pairs only within a run, between ticks numbered one apart.
    pub fn of(runs: &[Vec<(u64, f64)>]) -> Option<Self> {
        let n: usize = runs.iter().map(Vec::len).sum();
        if n == 0 {
            return None;
        }
        let mean_db = runs.iter().flatten().map(|&(_, r)| r).sum::<f64>() / n as f64;
        let ss: f64 = runs.iter().flatten().map(|&(_, r)| (r - mean_db).powi(2)).sum();
        let sd_db = (n >= 2).then(|| (ss / (n - 1) as f64).sqrt());
        let mut lag1_pairs = 0;
        let mut lag1_sum = 0.0;
        for run in runs {
            for w in run.windows(2) {
                if w[1].0 == w[0].0 + 1 {
                    lag1_pairs += 1;
                    lag1_sum += (w[0].1 - mean_db) * (w[1].1 - mean_db);
                }
            }
        }
        let lag1_autocorrelation = (lag1_pairs >= 2 && ss > 0.0).then(|| lag1_sum / ss);
        Some(Self { n, mean_db, sd_db, lag1_autocorrelation, lag1_pairs })
    }
}

/// The validation's figures, for one journal or pooled over several.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Journals summarised.
    pub journals: usize,
    pub ticks: usize,
    /// Ticks with a front/rear observation (the bit or the difference).
    pub observations: usize,
    /// The model's cone width α, mistake rate μ and σ of the difference, dB (each none when pooled
    /// journals differ).
    pub cone_width_deg: Option<f64>,
    pub model_mistake_rate: Option<f64>,
    pub model_soft_sd_db: Option<f64>,
    /// Wrong of those in either cone, and per cone.
    pub cone_wrong: Proportion,
    pub front_wrong: Proportion,
    pub rear_wrong: Proportion,
    /// z = 1 of those between the cones.
    pub between_front: Proportion,
    pub residuals: Option<Residuals>,
    /// Distance from the final estimate to the transmitter, m (pooled: the mean over journals).
    pub final_error_m: Option<f64>,
}

/// One journal, analysed.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    pub tx_ne: Ne,
    pub samples: Vec<Sample>,
    pub summary: Summary,
}

/// Where the transmitter was, in the journal's local frame: `tx` (converted through the journal's
/// origin) when given, else the true position a simulated run recorded.
pub fn transmitter_ne(journal: &Journal, tx: Option<LatLon>) -> Result<Ne, AnalyzeError> {
    let path = || journal.path.clone();
    match tx {
        Some(tx) => {
            let origin = journal.header.origin.ok_or_else(|| AnalyzeError::NoOrigin { path: path() })?;
            let centre = LatLon::new("origin", origin.lat_deg, origin.lon_deg)
                .map_err(|source| AnalyzeError::BadOrigin { path: path(), source })?;
            Ok(LocalFrame::new(centre, origin.centre_ne).to_ne(tx))
        }
        None => journal
            .header
            .truth
            .as_ref()
            .map(|t| t.tx_ne)
            .ok_or_else(|| AnalyzeError::NoTransmitter { path: path() }),
    }
}

/// Places every front/rear observation of `journal` against a transmitter at `tx_ne`.
pub fn samples(journal: &Journal, tx_ne: Ne) -> Result<Vec<Sample>, AnalyzeError> {
    let header = &journal.header;
    let pattern = Pattern::new(&header.antenna_model, Some(header.hunt.soft_sd_db))
        .map_err(|e| AnalyzeError::Model { path: journal.path.clone(), reason: e.to_string() })?;
    let alpha = header.hunt.cone_width_deg;
    if !(alpha > 0.0 && alpha <= 180.0) {
        return Err(AnalyzeError::Model {
            path: journal.path.clone(),
            reason: format!("cone width {alpha} deg: expected (0, 180]"),
        });
    }
    let (mut ticks, mut bearings, mut none) = (0, 0, 0);
    let mut out = Vec::new();
    for t in journal.ticks() {
        ticks += 1;
        let (front_louder, diff_db) = match t.observation {
            Some(Observation::Fov { front_louder }) => {
                (front_louder, t.radio.as_ref().and_then(|r| r.diff_db))
            }
            Some(Observation::Soft { diff_db, .. }) => (diff_db > 0.0, Some(diff_db)),
            Some(Observation::Bearing { .. }) => {
                bearings += 1;
                continue;
            }
            None | Some(Observation::Silent) => {
                none += 1;
                continue;
            }
        };
        let rel_bearing_deg = t.pose.relative_bearing_deg(tx_ne);
        let residual_db = diff_db.map(|d| d - pattern.mean_db(rel_bearing_deg)).filter(|r| r.is_finite());
        out.push(Sample {
            tick: t.tick,
            rel_bearing_deg,
            region: ConeEdges::new(&t.pose, alpha).region(tx_ne),
            front_louder,
            residual_db,
        });
    }
    if out.is_empty() {
        return Err(AnalyzeError::NoUsableTicks { path: journal.path.clone(), ticks, bearings, none });
    }
    Ok(out)
}

/// The cone counts of some samples: (wrong, of) in the front cone, the rear cone, and z = 1 between.
fn cone_counts(samples: &[Sample]) -> [(u64, u64); 3] {
    let mut c = [(0u64, 0u64); 3];
    for s in samples {
        let (slot, hit) = match s.region {
            ConeRegion::Front => (0, s.wrong()),
            ConeRegion::Rear => (1, s.wrong()),
            ConeRegion::Between => (2, s.front_louder),
        };
        c[slot].0 += u64::from(hit);
        c[slot].1 += 1;
    }
    c
}

/// The one value all of `values` share, if they do.
fn common(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let mut it = values.into_iter();
    let first = it.next()?;
    it.all(|v| v == first).then_some(first)
}

/// The figures of several journals' samples taken together. `models` holds each journal's (α, μ, σ),
/// `errors_m` each final error known.
fn summarise(runs: &[&[Sample]], ticks: usize, models: &[(f64, f64, f64)], errors_m: &[f64]) -> Summary {
    let mut counts = [(0u64, 0u64); 3];
    for run in runs {
        for (total, c) in counts.iter_mut().zip(cone_counts(run)) {
            total.0 += c.0;
            total.1 += c.1;
        }
    }
    let [front, rear, between] = counts;
    let residual_runs: Vec<Vec<(u64, f64)>> = runs
        .iter()
        .map(|run| run.iter().filter_map(|s| s.residual_db.map(|r| (s.tick, r))).collect())
        .collect();
    Summary {
        journals: runs.len(),
        ticks,
        observations: runs.iter().map(|r| r.len()).sum(),
        cone_width_deg: common(models.iter().map(|m| m.0)),
        model_mistake_rate: common(models.iter().map(|m| m.1)),
        model_soft_sd_db: common(models.iter().map(|m| m.2)),
        cone_wrong: Proportion::new(front.0 + rear.0, front.1 + rear.1),
        front_wrong: Proportion::new(front.0, front.1),
        rear_wrong: Proportion::new(rear.0, rear.1),
        between_front: Proportion::new(between.0, between.1),
        residuals: Residuals::of(&residual_runs),
        final_error_m: (!errors_m.is_empty()).then(|| errors_m.iter().sum::<f64>() / errors_m.len() as f64),
    }
}

/// Analyses one journal against a transmitter at `tx_ne`.
pub fn analyze(journal: &Journal, tx_ne: Ne) -> Result<Analysis, AnalyzeError> {
    let samples = samples(journal, tx_ne)?;
    let h = &journal.header.hunt;
    let estimate = journal
        .end()
        .map(|e| e.belief.estimate)
        .or_else(|| journal.ticks().last().map(|t| t.belief.estimate));
    let errors: Vec<f64> = estimate.map(|e| e.distance_m(tx_ne)).into_iter().collect();
    let summary = summarise(
        &[&samples],
        journal.ticks().count(),
        &[(h.cone_width_deg, h.mistake_rate, h.soft_sd_db)],
        &errors,
    );
    Ok(Analysis { tx_ne, samples, summary })
}

/// Several journals' analyses taken together: counts summed, residuals pooled (lag-1 pairs only
/// within a journal), the final error averaged.
pub fn pool(parts: &[Analysis]) -> Summary {
    let runs: Vec<&[Sample]> = parts.iter().map(|a| a.samples.as_slice()).collect();
    let models: Vec<(f64, f64, f64)> = parts
        .iter()
        .map(|a| {
            let s = &a.summary;
            (
                s.cone_width_deg.unwrap_or(f64::NAN),
                s.model_mistake_rate.unwrap_or(f64::NAN),
                s.model_soft_sd_db.unwrap_or(f64::NAN),
            )
        })
        .collect();
    let errors: Vec<f64> = parts.iter().filter_map(|a| a.summary.final_error_m).collect();
    let ticks = parts.iter().map(|a| a.summary.ticks).sum();
    summarise(&runs, ticks, &models, &errors)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(tick: u64, region: ConeRegion, front_louder: bool, residual_db: Option<f64>) -> Sample {
        Sample { tick, rel_bearing_deg: 0.0, region, front_louder, residual_db }
    }

    #[test]
    fn wilson_interval_matches_hand_computation() {
        // 13 of 179, z = 1.96: p = 0.072626, z²/n = 0.021461; centre (p + z²/2n)/(1 + z²/n) = 0.081605;
        // half-width z/(1 + z²/n)·√(p(1−p)/n + z²/4n²) = 0.038674: [0.042931, 0.120278].
        let p = Proportion::new(13, 179);
        let [lo, hi] = p.ci95.unwrap();
        assert!((lo - 0.042_931).abs() < 1e-5 && (hi - 0.120_278).abs() < 1e-5, "{lo} {hi}");
        assert!((p.rate.unwrap() - 0.072_626).abs() < 1e-6);
        // 0 of 10: [0, z²/(n + z²)] = [0, 0.277533].
        let [lo, hi] = Proportion::new(0, 10).ci95.unwrap();
        assert!(lo == 0.0 && (hi - 0.277_533).abs() < 1e-5, "{hi}");
        // 10 of 10 mirrors it.
        let [lo, hi] = Proportion::new(10, 10).ci95.unwrap();
        assert!((lo - 0.722_467).abs() < 1e-5 && (hi - 1.0).abs() < 1e-12, "{lo}");
        let none = Proportion::new(0, 0);
        assert!(none.rate.is_none() && none.ci95.is_none() && !none.contains(0.0));
        assert!(p.contains(0.073) && !p.contains(0.3));
    }

    #[test]
    fn cone_counts_score_each_region() {
        use ConeRegion::*;
        let s = [
            sample(0, Front, true, None),
            sample(1, Front, false, None), // wrong
            sample(2, Rear, false, None),
            sample(3, Rear, true, None), // wrong
            sample(4, Rear, false, None),
            sample(5, Between, true, None),
            sample(6, Between, false, None),
            sample(7, Between, true, None),
        ];
        let sum = summarise(&[&s], 8, &[(120.0, 0.1, 5.0)], &[]);
        assert_eq!((sum.front_wrong.k, sum.front_wrong.n), (1, 2));
        assert_eq!((sum.rear_wrong.k, sum.rear_wrong.n), (1, 3));
        assert_eq!((sum.cone_wrong.k, sum.cone_wrong.n), (2, 5));
        assert_eq!((sum.between_front.k, sum.between_front.n), (2, 3));
        assert_eq!(sum.observations, 8);
        assert!(sum.residuals.is_none() && sum.final_error_m.is_none());
        assert_eq!(sum.cone_width_deg, Some(120.0));
    }

    #[test]
    fn residual_statistics_by_hand() {
        // Residuals 1, 3, 2, 6 on ticks 0, 1, 2, 4: mean 3; deviations −2, 0, −1, 3; ss = 14;
        // sd = √(14/3); lag-1 pairs (0,1) and (1,2) only (tick 4 follows 2): (−2·0 + 0·−1)/14 = 0.
        let run = vec![(0, 1.0), (1, 3.0), (2, 2.0), (4, 6.0)];
        let r = Residuals::of(&[run]).unwrap();
        assert_eq!(r.n, 4);
        assert!((r.mean_db - 3.0).abs() < 1e-12);
        assert!((r.sd_db.unwrap() - (14.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(r.lag1_pairs, 2);
        assert!(r.lag1_autocorrelation.unwrap().abs() < 1e-12);
        // 1, 2, 3, 4 consecutive: mean 2.5, deviations −1.5, −.5, .5, 1.5, ss = 5;
        // lag products .75 − .25 + .75 = 1.25: r1 = 0.25.
        let r = Residuals::of(&[vec![(0, 1.0), (1, 2.0), (2, 3.0), (3, 4.0)]]).unwrap();
        assert!((r.lag1_autocorrelation.unwrap() - 0.25).abs() < 1e-12);
        // Two runs: no pair across them, one shared mean.
        let r = Residuals::of(&[vec![(0, 1.0), (1, 2.0)], vec![(2, 3.0), (3, 4.0)]]).unwrap();
        assert_eq!(r.lag1_pairs, 2);
        // (−1.5·−.5 + .5·1.5)/5 = 0.3.
        assert!((r.lag1_autocorrelation.unwrap() - 0.3).abs() < 1e-12);
        assert!(Residuals::of(&[vec![]]).is_none());
        let one = Residuals::of(&[vec![(0, 2.0)]]).unwrap();
        assert!(one.sd_db.is_none() && one.lag1_autocorrelation.is_none());
    }

    #[test]
    fn pooled_models_that_differ_are_not_named() {
        assert_eq!(common([120.0, 120.0]), Some(120.0));
        assert_eq!(common([120.0, 140.0]), None);
        assert_eq!(common(std::iter::empty()), None);
    }
}
