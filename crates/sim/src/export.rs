//! Results and traces as CSV, written by the `csv` crate so that a case label with a comma or a
//! quote (a `sim compare --variant` name, say) stays one field. A statistic the trials cannot give
//! is an empty field.

use crate::StudyResult;
use crate::studies::TracePoint;

/// The columns of `result_csv`.
pub const RESULT_COLUMNS: [&str; 22] = [
    "label",
    "sensor",
    "policy",
    "cone_width_deg",
    "mistake_rate",
    "rate_hz",
    "trials",
    "mean_s",
    "stderr_s",
    "median_s",
    "p95_s",
    "capped",
    "hit_rate",
    "mean_max_norm",
    "cred95_coverage",
    "mean_error_m",
    "paper_s",
    "outside",
    "max_located_error_m",
    "success_rate",
    "within_radius_rate",
    "mean_radius_mass",
];

fn to_string(write: impl FnOnce(&mut csv::Writer<Vec<u8>>) -> csv::Result<()>) -> csv::Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    write(&mut w)?;
    let bytes = w.into_inner().map_err(|e| csv::Error::from(e.into_error()))?;
    String::from_utf8(bytes)
        .map_err(|e| csv::Error::from(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))
}

/// One line per row of `result`, the figures to four decimals.
pub fn result_csv(result: &StudyResult) -> csv::Result<String> {
    let f4 = |v: Option<f64>| v.map(|v| format!("{v:.4}")).unwrap_or_default();
    to_string(|w| {
        w.write_record(RESULT_COLUMNS)?;
        for r in &result.rows {
            let m = &r.summary;
            w.write_record([
                r.label.clone(),
                r.sensor.name().to_string(),
                r.policy.name().to_string(),
                r.cone_width_deg.to_string(),
                r.mistake_rate.to_string(),
                r.rate_hz.to_string(),
                m.trials.to_string(),
                f4(m.mean_s),
                f4(m.stderr_s),
                f4(m.median_s),
                f4(m.p95_s),
                m.capped.to_string(),
                f4(m.hit_rate),
                f4(m.mean_max_norm),
                f4(m.cred95_coverage),
                f4(m.mean_error_m),
                r.paper_s.map(|v| v.to_string()).unwrap_or_default(),
                m.outside.to_string(),
                f4(m.max_located_error_m),
                f4(m.success_rate),
                f4(m.within_radius_rate),
                f4(m.mean_radius_mass),
            ])?;
        }
        Ok(())
    })
}

/// `modality,time_s,max_norm`, a line per point.
pub fn trace_csv(points: &[TracePoint]) -> csv::Result<String> {
    to_string(|w| {
        w.write_record(["modality", "time_s", "max_norm"])?;
        for p in points {
            w.write_record([p.modality.name().to_string(), p.time_s.to_string(), p.max_norm.to_string()])?;
        }
        Ok(())
    })
}
