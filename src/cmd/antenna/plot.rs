//! The calibration figure: left, both antennas' strength over relative bearing as a polar plot (front
//! up, bearings clockwise like a compass) with the fitted cones shaded; right, the front-minus-rear
//! difference against bearing with the fitted curve m(b), its ±σ band and the cones.

use std::path::Path;

use foxhunt_antenna::Calibration;
use plotters::prelude::*;

const WIDTH_PX: u32 = 1400;
const HEIGHT_PX: u32 = 650;
const FRONT_COLORS: [RGBColor; 3] = [RGBColor(31, 119, 180), RGBColor(44, 160, 44), RGBColor(148, 103, 189)];
const REAR_COLORS: [RGBColor; 3] = [RGBColor(214, 39, 40), RGBColor(255, 127, 14), RGBColor(140, 86, 75)];
const FRONT_CONE: RGBColor = RGBColor(120, 200, 120);
const REAR_CONE: RGBColor = RGBColor(230, 130, 130);

/// (bearing in degrees, radius) points of one antenna's curve.
type Polar = Vec<(f64, f64)>;

fn to_anyhow<E: std::fmt::Display>(err: E) -> anyhow::Error {
    anyhow::anyhow!("{err}")
}

/// Screen position of (bearing, radius): bearing 0 up, 90° right.
fn polar(bearing_deg: f64, radius: f64) -> (f64, f64) {
    let b = bearing_deg.to_radians();
    (radius * b.sin(), radius * b.cos())
}

pub fn draw(calibration: &Calibration, path: &Path) -> anyhow::Result<()> {
    crate::plot::init_fonts();
    let root = BitMapBackend::new(path, (WIDTH_PX, HEIGHT_PX)).into_drawing_area();
    root.fill(&WHITE).map_err(to_anyhow)?;
    let (left, right) = root.split_horizontally(HEIGHT_PX);
    draw_polar(calibration, &left)?;
    draw_difference(calibration, &right)?;
    root.present().map_err(to_anyhow)?;
    Ok(())
}

fn draw_polar<DB: DrawingBackend>(
    calibration: &Calibration,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let cones = calibration.cones_observed;
    // Each rotation's strengths are relative; draw them from that rotation's weakest reading.
    let curves: Vec<(String, Polar, Polar)> = calibration
        .paired
        .iter()
        .map(|p| {
            let floor = p.samples.iter().flat_map(|s| [s.front_db, s.rear_db]).fold(f64::INFINITY, f64::min);
            let front = p.samples.iter().map(|s| (s.rel_bearing_deg, s.front_db - floor)).collect();
            let rear = p.samples.iter().map(|s| (s.rel_bearing_deg, s.rear_db - floor)).collect();
            (super::file_name(&p.source), front, rear)
        })
        .collect();
    let r_max = curves.iter().flat_map(|(_, f, r)| f.iter().chain(r).map(|p| p.1)).fold(1.0, f64::max).ceil();
    let extent = r_max * 1.12;
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("Front/rear strength, cones α = {:.0}°, μ = {:.2}", cones.alpha_deg, cones.mu),
            ("sans-serif", 20),
        )
        .margin(15)
        .build_cartesian_2d(-extent..extent, -extent..extent)
        .map_err(to_anyhow)?;
    let half = cones.alpha_deg / 2.0;
    for (center_deg, color) in [(0.0, FRONT_CONE), (180.0, REAR_CONE)] {
        let mut sector = vec![(0.0, 0.0)];
        sector.extend((0..=60).map(|i| polar(center_deg - half + cones.alpha_deg * i as f64 / 60.0, r_max)));
        chart.draw_series(std::iter::once(Polygon::new(sector, color.mix(0.25)))).map_err(to_anyhow)?;
    }
    let grid = BLACK.mix(0.2);
    for ring in 1..=4 {
        let radius = r_max * ring as f64 / 4.0;
        let circle: Vec<(f64, f64)> = (0..=120).map(|i| polar(i as f64 * 3.0, radius)).collect();
        chart.draw_series(std::iter::once(PathElement::new(circle, grid))).map_err(to_anyhow)?;
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{radius:.0}"),
                polar(15.0, radius),
                ("sans-serif", 12).into_font().color(&BLACK.mix(0.6)),
            )))
            .map_err(to_anyhow)?;
    }
    for spoke in 0..12 {
        let bearing = spoke as f64 * 30.0;
        chart
            .draw_series(std::iter::once(PathElement::new(vec![(0.0, 0.0), polar(bearing, r_max)], grid)))
            .map_err(to_anyhow)?;
        let (x, y) = polar(bearing, r_max * 1.07);
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{bearing:.0}°"),
                (x - r_max * 0.03, y + r_max * 0.02),
                ("sans-serif", 13),
            )))
            .map_err(to_anyhow)?;
    }
    for (index, (label, front, rear)) in curves.iter().enumerate() {
        for (points, color, antenna) in
            [(front, FRONT_COLORS[index % 3], "front"), (rear, REAR_COLORS[index % 3], "rear")]
        {
            let mut closed: Vec<(f64, f64)> = points.iter().map(|&(b, r)| polar(b, r)).collect();
            closed.extend(closed.first().copied());
            chart
                .draw_series(LineSeries::new(closed, color.stroke_width(2)))
                .map_err(to_anyhow)?
                .label(format!("{antenna}: {label}"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(to_anyhow)?;
    Ok(())
}

fn draw_difference<DB: DrawingBackend>(
    calibration: &Calibration,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let model = &calibration.model;
    let points: Vec<(String, Vec<(f64, f64)>)> = calibration
        .paired
        .iter()
        .zip(&calibration.offsets_db)
        .map(|(p, &offset)| (super::file_name(&p.source), super::centred(&p.samples, offset)))
        .collect();
    let curve: Vec<(f64, f64)> =
        (0..=360).map(|i| (i as f64 - 180.0, model.mean_db(i as f64 - 180.0))).collect();
    let y_abs = points
        .iter()
        .flat_map(|(_, p)| p.iter().map(|q| q.1.abs()))
        .chain(curve.iter().map(|q| q.1.abs() + model.sigma_db))
        .fold(1.0, f64::max)
        * 1.1;
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("Front − rear − offset; m(b) with ±σ = {:.1} dB", model.sigma_db),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-180.0..180.0, -y_abs..y_abs)
        .map_err(to_anyhow)?;
    chart
        .configure_mesh()
        .x_desc("relative bearing, degrees")
        .y_desc("difference, dB")
        .x_labels(13)
        .light_line_style(WHITE)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(to_anyhow)?;
    let half = calibration.cones_observed.alpha_deg / 2.0;
    let shade = |x0: f64, x1: f64, color: RGBColor| {
        Rectangle::new([(x0, -y_abs), (x1, y_abs)], color.mix(0.2).filled())
    };
    chart
        .draw_series([
            shade(-half, half, FRONT_CONE),
            shade(-180.0, -180.0 + half, REAR_CONE),
            shade(180.0 - half, 180.0, REAR_CONE),
        ])
        .map_err(to_anyhow)?;
    chart
        .draw_series(std::iter::once(PathElement::new(vec![(-180.0, 0.0), (180.0, 0.0)], BLACK.mix(0.5))))
        .map_err(to_anyhow)?;
    let mut band: Vec<(f64, f64)> = curve.iter().map(|&(b, m)| (b, m + model.sigma_db)).collect();
    band.extend(curve.iter().rev().map(|&(b, m)| (b, m - model.sigma_db)));
    chart.draw_series(std::iter::once(Polygon::new(band, BLACK.mix(0.08)))).map_err(to_anyhow)?;
    chart
        .draw_series(LineSeries::new(curve, BLACK.stroke_width(2)))
        .map_err(to_anyhow)?
        .label("m(b)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    for (index, (label, samples)) in points.iter().enumerate() {
        let color = FRONT_COLORS[index % 3];
        chart
            .draw_series(samples.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(to_anyhow)?
            .label(label.clone())
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(to_anyhow)?;
    Ok(())
}
