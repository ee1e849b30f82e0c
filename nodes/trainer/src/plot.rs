//! Line plots (PNG) of training curves and diagnostics.

use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;

/// One named series of (x, y) points.
pub struct Series<'a> {
    pub name: &'a str,
    pub points: Vec<(f64, f64)>,
}

/// Draws `series` against a shared x axis into `path` (800×500 PNG).
pub fn line_plot(path: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<()> {
    let finite: Vec<(f64, f64)> =
        series.iter().flat_map(|s| s.points.iter().copied()).filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
    if finite.is_empty() {
        return Err(anyhow!("nothing to plot for {}", path.display()));
    }
    let (x0, x1) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (x, _)| (a.min(*x), b.max(*x)));
    let (y0, y1) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, y)| (a.min(*y), b.max(*y)));
    let pad = ((y1 - y0).abs() * 0.05).max(1e-6);
    let root = BitMapBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))
        .map_err(|e| anyhow!("{e}"))?;
    chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw().map_err(|e| anyhow!("{e}"))?;
    for (i, s) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
            .map_err(|e| anyhow!("{e}"))?
            .label(s.name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        chart.draw_series(pts.iter().map(|p| Circle::new(*p, 3, color.filled()))).map_err(|e| anyhow!("{e}"))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    root.present().map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// One bar: a label, a mean and the half-width of its interval.
pub struct Bar {
    pub label: String,
    pub mean: f64,
    pub half_width: f64,
}

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("{e}")
}

/// A row of bar charts with interval whiskers, one panel per `(metric, bars)`.
pub fn bar_panels(path: &Path, title: &str, panels: &[(String, Vec<Bar>)]) -> Result<()> {
    let root = BitMapBackend::new(path, (360 * panels.len().max(1) as u32, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
    for (area, (metric, bars)) in root.split_evenly((1, panels.len().max(1))).iter().zip(panels) {
        let lo = bars.iter().map(|b| (b.mean - b.half_width).min(0.0)).fold(0.0, f64::min);
        let hi = bars.iter().map(|b| (b.mean + b.half_width).max(0.0)).fold(0.0, f64::max);
        let pad = ((hi - lo) * 0.08).max(1e-6);
        let n = bars.len();
        let mut chart = ChartBuilder::on(area)
            .caption(metric, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(70)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..n as f64, (lo - pad)..(hi + pad))
            .map_err(err)?;
        let labels: Vec<String> = bars.iter().map(|b| b.label.clone()).collect();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n * 2 + 1)
            .x_label_formatter(&|x| {
                let i = x.floor() as usize;
                if (x - x.floor() - 0.5).abs() < 0.01 && i < labels.len() {
                    labels[i].clone()
                } else {
                    String::new()
                }
            })
            .x_label_style(("sans-serif", 11).into_font().transform(FontTransform::Rotate90))
            .draw()
            .map_err(err)?;
        for (i, b) in bars.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            let x = i as f64;
            chart
                .draw_series(std::iter::once(Rectangle::new([(x + 0.15, 0.0), (x + 0.85, b.mean)], color.filled())))
                .map_err(err)?;
            if b.half_width.is_finite() && b.half_width > 0.0 {
                let (y0, y1) = (b.mean - b.half_width, b.mean + b.half_width);
                chart
                    .draw_series([
                        PathElement::new(vec![(x + 0.5, y0), (x + 0.5, y1)], BLACK.stroke_width(1)),
                        PathElement::new(vec![(x + 0.35, y0), (x + 0.65, y0)], BLACK.stroke_width(1)),
                        PathElement::new(vec![(x + 0.35, y1), (x + 0.65, y1)], BLACK.stroke_width(1)),
                    ])
                    .map_err(err)?;
            }
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// A row of line charts sharing an x axis, one panel per `(metric, series)`.
pub fn line_panels(path: &Path, title: &str, x_label: &str, panels: &[(String, Vec<Series>)]) -> Result<()> {
    let root = BitMapBackend::new(path, (380 * panels.len().max(1) as u32, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
    for (pi, (area, (metric, series))) in root.split_evenly((1, panels.len().max(1))).iter().zip(panels).enumerate() {
        let pts: Vec<(f64, f64)> = series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        if pts.is_empty() {
            continue;
        }
        let (x0, x1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (x, _)| (a.min(*x), b.max(*x)));
        let (y0, y1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, y)| (a.min(*y), b.max(*y)));
        let pad = ((y1 - y0).abs() * 0.06).max(1e-6);
        let mut chart = ChartBuilder::on(area)
            .caption(metric, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))
            .map_err(err)?;
        chart.configure_mesh().x_desc(x_label).draw().map_err(err)?;
        for (i, s) in series.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            let p: Vec<(f64, f64)> = s.points.iter().copied().filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
            let drawn = chart.draw_series(LineSeries::new(p.clone(), color.stroke_width(2))).map_err(err)?;
            if pi == 0 {
                drawn
                    .label(s.name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2)));
            }
            chart.draw_series(p.iter().map(|q| Circle::new(*q, 3, color.filled()))).map_err(err)?;
        }
        if pi == 0 {
            chart
                .configure_series_labels()
                .label_font(("sans-serif", 11))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Labelled points (x, y).
pub fn scatter(path: &Path, title: &str, x_label: &str, y_label: &str, points: &[(String, f64, f64)]) -> Result<()> {
    let finite: Vec<&(String, f64, f64)> = points.iter().filter(|(_, x, y)| x.is_finite() && y.is_finite()).collect();
    if finite.is_empty() {
        return Err(anyhow!("nothing to plot for {}", path.display()));
    }
    let (x0, x1) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (y0, y1) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.2), b.max(p.2)));
    let (px, py) = (((x1 - x0) * 0.1).max(0.01), ((y1 - y0) * 0.1).max(0.01));
    let root = BitMapBackend::new(path, (800, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((x0 - px)..(x1 + px), (y0 - py)..(y1 + py))
        .map_err(err)?;
    chart.configure_mesh().x_desc(x_label).y_desc(y_label).draw().map_err(err)?;
    for (i, (label, x, y)) in finite.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart.draw_series(std::iter::once(Circle::new((*x, *y), 6, color.filled()))).map_err(err)?;
        chart
            .draw_series(std::iter::once(Text::new(label.clone(), (*x, *y), ("sans-serif", 13).into_font())))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// One rollout's paths: UAVs in 3-D, users and targets on the ground, per slot.
pub struct Trajectory {
    pub area: (f64, f64),
    pub altitude: (f64, f64),
    pub roads: Vec<Vec<[f64; 2]>>,
    pub uavs: Vec<Vec<[f64; 3]>>,
    pub users: Vec<Vec<[f64; 2]>>,
    pub targets: Vec<Vec<[f64; 2]>>,
}

/// The paper's Fig. 8 form: a top-down panel (roads, ground paths, UAV paths, start marks) and a 3-D panel.
pub fn trajectory_plot(path: &Path, title: &str, t: &Trajectory) -> Result<()> {
    let root = BitMapBackend::new(path, (1500, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
    let (left, right) = root.split_horizontally(720);
    top_down_view(&left, t)?;
    three_d_view(&right, t)?;
    root.present().map_err(err)?;
    Ok(())
}

const ROAD_COLOR: RGBColor = RGBColor(170, 170, 170);
const USER_COLOR: RGBColor = RGBColor(30, 110, 220);
const TARGET_COLOR: RGBColor = RGBColor(220, 60, 40);
/// UAV colours kept apart from the users' blue and the targets' red.
const UAV_COLORS: [RGBColor; 8] = [
    RGBColor(255, 150, 0),
    RGBColor(0, 160, 80),
    RGBColor(140, 60, 200),
    RGBColor(120, 80, 30),
    RGBColor(230, 0, 160),
    RGBColor(0, 170, 170),
    RGBColor(90, 90, 90),
    RGBColor(180, 180, 0),
];

fn uav_color(i: usize) -> RGBAColor {
    UAV_COLORS[i % UAV_COLORS.len()].to_rgba()
}

/// The roads, every user's and target's walk (a dot at its start) and every UAV's flight (a triangle at
/// its start, a black one at its end), seen from above, with a legend.
fn top_down_view<DB: DrawingBackend>(area: &DrawingArea<DB, plotters::coord::Shift>, t: &Trajectory) -> Result<()> {
    let mut top = ChartBuilder::on(area)
        .caption("top-down", ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(0.0..t.area.0, 0.0..t.area.1)
        .map_err(err)?;
    top.configure_mesh().x_desc("x (m)").y_desc("y (m)").disable_mesh().draw().map_err(err)?;
    for road in &t.roads {
        let points = road.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>();
        top.draw_series(std::iter::once(PathElement::new(points, ROAD_COLOR.stroke_width(1)))).map_err(err)?;
    }
    for (paths, color, name) in [(&t.users, USER_COLOR, "users"), (&t.targets, TARGET_COLOR, "targets")] {
        for (i, p) in paths.iter().enumerate() {
            let pts: Vec<(f64, f64)> = p.iter().map(|q| (q[0], q[1])).collect();
            let drawn = top.draw_series(LineSeries::new(pts.clone(), color.stroke_width(3))).map_err(err)?;
            if i == 0 {
                drawn
                    .label(name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(3)));
            }
            if let Some(&start) = pts.first() {
                top.draw_series(std::iter::once(Circle::new(start, 4, color.filled()))).map_err(err)?;
            }
        }
    }
    for (i, p) in t.uavs.iter().enumerate() {
        let color = uav_color(i);
        let pts: Vec<(f64, f64)> = p.iter().map(|q| (q[0], q[1])).collect();
        top.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
            .map_err(err)?
            .label(format!("UAV {}", i + 1))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2)));
        if let (Some(&start), Some(&end)) = (pts.first(), pts.last()) {
            top.draw_series([
                TriangleMarker::new(start, 7, color.filled()),
                TriangleMarker::new(end, 7, BLACK.filled()),
            ])
            .map_err(err)?;
        }
    }
    top.configure_series_labels()
        .label_font(("sans-serif", 12))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// The same in 3-D, with drop lines from each UAV's start and end to the ground to show its altitude.
fn three_d_view<DB: DrawingBackend>(area: &DrawingArea<DB, plotters::coord::Shift>, t: &Trajectory) -> Result<()> {
    // plotters' y axis is the vertical one, so world (x, y, z) is drawn as (x, z, y).
    let mut chart = ChartBuilder::on(area)
        .caption("3-D", ("sans-serif", 16))
        .margin(10)
        .build_cartesian_3d(0.0..t.area.0, 0.0..t.altitude.1, 0.0..t.area.1)
        .map_err(err)?;
    chart.with_projection(|mut p| {
        p.yaw = 0.6;
        p.pitch = 0.35;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart.configure_axes().light_grid_style(WHITE.mix(0.0)).max_light_lines(3).draw().map_err(err)?;
    for road in &t.roads {
        let points = road.iter().map(|p| (p[0], 0.0, p[1])).collect::<Vec<_>>();
        chart.draw_series(std::iter::once(PathElement::new(points, ROAD_COLOR.stroke_width(1)))).map_err(err)?;
    }
    for (paths, color) in [(&t.users, USER_COLOR), (&t.targets, TARGET_COLOR)] {
        for p in paths.iter() {
            chart
                .draw_series(LineSeries::new(p.iter().map(|q| (q[0], 0.0, q[1])), color.stroke_width(3)))
                .map_err(err)?;
        }
    }
    for (i, p) in t.uavs.iter().enumerate() {
        let color = uav_color(i);
        chart.draw_series(LineSeries::new(p.iter().map(|q| (q[0], q[2], q[1])), color.stroke_width(2))).map_err(err)?;
        for q in [p.first(), p.last()].into_iter().flatten() {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(q[0], 0.0, q[1]), (q[0], q[2], q[1])],
                    color.mix(0.4).stroke_width(1),
                )))
                .map_err(err)?;
        }
    }
    Ok(())
}
