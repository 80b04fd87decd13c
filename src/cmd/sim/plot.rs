//! Figures for `sim` results, with the paper's values overlaid where it has them.

use std::path::Path;

use anyhow::Context;
use foxhunt_sim::studies::{TraceModality, TracePoint};
use foxhunt_sim::{StudyKind, StudyResult};
use plotters::prelude::*;

use crate::plot::{COLOURS, err};

/// The figure of each kind of study: the table as bars (mean ± standard error, log scale) with the
/// paper's values as black dots; a comparison as bars of its variants; a sweep as lines with the
/// paper's points.
pub fn study(result: &StudyResult, path: &Path) -> anyhow::Result<()> {
    crate::plot::init_fonts();
    match result.kind {
        StudyKind::Table => bars(result, path, Scale::Log),
        StudyKind::Compare => bars(result, path, Scale::Linear),
        StudyKind::SweepCone => sweep(result, path, false),
        StudyKind::SweepRate => sweep(result, path, true),
    }
    .with_context(|| format!("writing {}", path.display()))
}

/// The top of a row's error bar or its paper value, whichever is higher, s.
fn row_top(r: &foxhunt_sim::Row) -> f64 {
    let m = r.summary.mean_s.unwrap_or(0.0) + 2.0 * r.summary.stderr_s.unwrap_or(0.0);
    m.max(r.paper_s.unwrap_or(0.0))
}

#[derive(Clone, Copy, PartialEq)]
enum Scale {
    /// The table's rows span 17 s to 500 s.
    Log,
    /// Variants of one hunt differ by seconds.
    Linear,
}

fn bars(result: &StudyResult, path: &Path, scale: Scale) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let n = result.rows.len();
    let top = result.rows.iter().map(row_top).fold(1.0, f64::max);
    let caption = match scale {
        Scale::Log => {
            format!("Mean localization time, {} trials (bars: foxhunt ± se, ●: paper)", result.trials)
        }
        Scale::Linear => {
            format!(
                "Mean localization time, {} trials paired on the same targets (bars: ± se)",
                result.trials
            )
        }
    };
    let floor = if scale == Scale::Log { 5.0 } else { 0.0 };
    let x_range = -0.5f64..n as f64 - 0.5;
    let mut builder = ChartBuilder::on(&root);
    builder.caption(caption, ("sans-serif", 20)).margin(15).x_label_area_size(40).y_label_area_size(60);
    match scale {
        Scale::Log => {
            let chart = builder.build_cartesian_2d(x_range, (floor..top * 1.5).log_scale()).map_err(err)?;
            draw_bars(result, chart, floor, "time to localize, s (log)")?;
        }
        Scale::Linear => {
            let chart = builder.build_cartesian_2d(x_range, floor..top * 1.15).map_err(err)?;
            draw_bars(result, chart, floor, "time to localize, s")?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

fn draw_bars<'a, Y>(
    result: &StudyResult,
    mut chart: ChartContext<'a, BitMapBackend<'a>, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    floor: f64,
    y_desc: &str,
) -> anyhow::Result<()>
where
    Y: Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>,
{
    let n = result.rows.len();
    let labels: Vec<String> = result.rows.iter().map(|r| r.label.clone()).collect();
    chart
        .configure_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| {
            let i = x.round() as usize;
            if (x - x.round()).abs() < 1e-6 {
                labels.get(i).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc(y_desc)
        .disable_x_mesh()
        .draw()
        .map_err(err)?;
    for (i, r) in result.rows.iter().enumerate() {
        // A shard's case with no trials has no mean to draw.
        let Some(m) = r.summary.mean_s else { continue };
        let x = i as f64;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x - 0.3, floor), (x + 0.3, m.max(floor))],
                COLOURS[i % 5].filled(),
            )))
            .map_err(err)?;
        if let Some(se) = r.summary.stderr_s {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x, (m - se).max(floor)), (x, (m + se).max(floor))],
                    BLACK.stroke_width(2),
                )))
                .map_err(err)?;
        }
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{m:.1}"),
                (x - 0.15, (m * 1.12).max(floor)),
                ("sans-serif", 15),
            )))
            .map_err(err)?;
        if let Some(p) = r.paper_s {
            chart.draw_series(std::iter::once(Circle::new((x + 0.2, p), 6, BLACK.filled()))).map_err(err)?;
        }
    }
    Ok(())
}

/// A sweep's lines: against the sample rate (the rate figure, a series per cone width and mistake
/// rate) or the cone width (a series per mistake rate).
fn sweep(result: &StudyResult, path: &Path, by_rate: bool) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let x_of = |r: &foxhunt_sim::Row| if by_rate { r.rate_hz } else { r.cone_width_deg };
    let mut groups: Vec<((f64, f64), Vec<&foxhunt_sim::Row>)> = Vec::new();
    for r in &result.rows {
        let key = if by_rate { (r.cone_width_deg, r.mistake_rate) } else { (r.mistake_rate, r.rate_hz) };
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(r),
            None => groups.push((key, vec![r])),
        }
    }
    let xs: Vec<f64> = result.rows.iter().map(x_of).collect();
    let (x0, x1) = xs.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    let pad = ((x1 - x0) * 0.05).max(1.0);
    let y1 = result.rows.iter().map(row_top).fold(1.0, f64::max) * 1.15;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{} {}, {} trials per point (lines: foxhunt ± se, ●: paper)",
                result.rows.first().map_or("", |r| r.sensor.name()),
                result.rows.first().map_or("", |r| r.policy.name()),
                result.trials
            ),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(x0 - pad..x1 + pad, 0.0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(if by_rate { "sample rate, Hz" } else { "cone width α, degrees" })
        .y_desc("mean localization time, s")
        .draw()
        .map_err(err)?;
    for (g, ((a, b), rows)) in groups.iter().enumerate() {
        let colour = COLOURS[g % 5];
        let label = if by_rate { format!("α = {a}°, μ = {b}") } else { format!("μ = {a}") };
        let points: Vec<(f64, f64, Option<f64>, Option<f64>)> = rows
            .iter()
            .filter_map(|r| Some((x_of(r), r.summary.mean_s?, r.summary.stderr_s, r.paper_s)))
            .collect();
        chart
            .draw_series(LineSeries::new(points.iter().map(|p| (p.0, p.1)), colour.stroke_width(2)))
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        for &(x, m, se, paper) in &points {
            if let Some(se) = se {
                chart
                    .draw_series(std::iter::once(PathElement::new(vec![(x, m - se), (x, m + se)], colour)))
                    .map_err(err)?;
            }
            if let Some(p) = paper {
                chart.draw_series(std::iter::once(Circle::new((x, p), 5, colour.filled()))).map_err(err)?;
            }
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Max-norm against time for each modality, the paper's snapshot dashed behind.
pub fn trace(points: &[TracePoint], path: &Path) -> anyhow::Result<()> {
    crate::plot::init_fonts();
    let draw = || -> anyhow::Result<()> {
        let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let t_max = points.iter().map(|p| p.time_s).fold(120.0, f64::max).min(400.0);
        let mut chart = ChartBuilder::on(&root)
            .caption("Belief max-norm during one hunt (solid: foxhunt, dashed: paper)", ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t_max, 0.0..1.0)
            .map_err(err)?;
        chart.configure_mesh().x_desc("time, s").y_desc("belief max-norm").draw().map_err(err)?;
        let paper = foxhunt_sim::paper::snapshot();
        for (i, m) in TraceModality::ALL.into_iter().enumerate() {
            let colour = COLOURS[i];
            // RFB's max-norm only changes after a rotation: draw it as steps.
            let mut ours: Vec<(f64, f64)> = Vec::new();
            for p in points.iter().filter(|p| p.modality == m) {
                if m.is_stepwise()
                    && let Some(&(_, last)) = ours.last()
                {
                    ours.push((p.time_s, last));
                }
                ours.push((p.time_s, p.max_norm));
            }
            chart
                .draw_series(LineSeries::new(ours, colour.stroke_width(2)))
                .map_err(err)?
                .label(m.name())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
            let theirs: Vec<(f64, f64)> =
                paper.iter().filter(|(pm, _, _)| *pm == m).map(|(_, t, v)| (*t, *v)).collect();
            chart
                .draw_series(DashedLineSeries::new(theirs, 6, 4, colour.mix(0.6).stroke_width(1)))
                .map_err(err)?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
        Ok(())
    };
    draw().with_context(|| format!("writing {}", path.display()))
}
