//! SVG analogues of the thesis figures (plotters, SVG backend): DOF evolution (Fig. 8), bending-q errors
//! (Figs. 9–10), linkage errors against u_r (Fig. 11) and rod shapes (Fig. 12).

use crate::error::ExperimentError;
use crate::stats::ErrorStats;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One curve of a line chart.
#[derive(Debug, Clone)]
pub struct Curve {
    /// Legend label (empty: no legend entry).
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Dashed line (otherwise solid).
    pub dashed: bool,
    /// Draw a dot at each point.
    pub dots: bool,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
}

impl Curve {
    /// A solid curve.
    pub fn solid(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            color,
            dashed: false,
            dots: false,
            points,
        }
    }

    /// A dashed curve.
    pub fn dashed(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self {
            dashed: true,
            ..Self::solid(label, color, points)
        }
    }

    /// This curve with dots at its points.
    pub fn with_dots(mut self) -> Self {
        self.dots = true;
        self
    }
}

/// The reference rod's colour (red, as the thesis).
pub const REFERENCE_COLOR: RGBColor = RGBColor(214, 39, 40);
/// The baseline rod's colour (blue, as the thesis' Fig. 12).
pub const BASELINE_COLOR: RGBColor = RGBColor(31, 119, 180);
/// The plant rod's colour (green, as the thesis' Fig. 12).
pub const PLANT_COLOR: RGBColor = RGBColor(44, 160, 44);
/// Colours of successive linkages or coordinates.
pub const PALETTE: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

const SIZE_PX: (u32, u32) = (1000, 700);
const FONT: &str = "sans-serif";

fn bounds(curves: &[Curve]) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for p in curves.iter().flat_map(|c| &c.points) {
        if p.0.is_finite() && p.1.is_finite() {
            x = (x.0.min(p.0), x.1.max(p.0));
            y = (y.0.min(p.1), y.1.max(p.1));
        }
    }
    (pad(x), pad(y))
}

/// A range with 5 % margins (or ±1 around a single value).
fn pad((lo, hi): (f64, f64)) -> (f64, f64) {
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let m = if hi > lo {
        0.05 * (hi - lo)
    } else {
        1e-3f64.max(lo.abs() * 0.05)
    };
    (lo - m, hi + m)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

fn draw_err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> ExperimentError + '_ {
    move |e| ExperimentError::output(path, e)
}

/// Draws `curves` in one panel with axis labels; `equal_aspect` makes x and y share a scale.
fn panel(
    area: &Area,
    path: &Path,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    curves: &[Curve],
    equal_aspect: bool,
) -> Result<(), ExperimentError> {
    let (mut xr, mut yr) = bounds(curves);
    if equal_aspect {
        let (w, h) = area.dim_in_pixel();
        let (sx, sy) = ((xr.1 - xr.0) / f64::from(w), (yr.1 - yr.0) / f64::from(h));
        let s = sx.max(sy);
        let (cx, cy) = ((xr.0 + xr.1) / 2.0, (yr.0 + yr.1) / 2.0);
        xr = (cx - s * f64::from(w) / 2.0, cx + s * f64::from(w) / 2.0);
        yr = (cy - s * f64::from(h) / 2.0, cy + s * f64::from(h) / 2.0);
    }
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 16))
        .margin(8)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(draw_err(path))?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .light_line_style(WHITE)
        .draw()
        .map_err(draw_err(path))?;
    let mut any_label = false;
    for c in curves {
        let style = c.color.stroke_width(2);
        let legend_style = style;
        let series = if c.dashed {
            chart
                .draw_series(DashedLineSeries::new(c.points.iter().copied(), 6, 4, style))
                .map_err(draw_err(path))?
        } else {
            chart
                .draw_series(LineSeries::new(c.points.iter().copied(), style))
                .map_err(draw_err(path))?
        };
        if !c.label.is_empty() {
            any_label = true;
            series
                .label(c.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], legend_style));
        }
        if c.dots {
            chart
                .draw_series(c.points.iter().map(|p| Circle::new(*p, 3, c.color.filled())))
                .map_err(draw_err(path))?;
        }
    }
    if any_label {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((FONT, 12))
            .draw()
            .map_err(draw_err(path))?;
    }
    Ok(())
}

/// A figure of `panels` (each: title, x label, y label, curves) on a grid of `rows` × `cols`, saved at `path`.
pub fn grid_figure(
    path: &Path,
    title: &str,
    (rows, cols): (usize, usize),
    panels: &[(String, String, String, Vec<Curve>)],
    equal_aspect: bool,
) -> Result<(), ExperimentError> {
    crate::atomic::write_via_temp(path, |tmp| {
        let root = SVGBackend::new(tmp, SIZE_PX).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err(path))?;
        let root = root.titled(title, (FONT, 20)).map_err(draw_err(path))?;
        let areas = root.split_evenly((rows, cols));
        for (area, (t, xd, yd, curves)) in areas.iter().zip(panels) {
            panel(area, path, t, xd, yd, curves, equal_aspect)?;
        }
        root.present().map_err(draw_err(path))
    })
}

/// Mean ± std error bars per u_r, one panel per bending coordinate (thesis Figs. 9–10).
pub fn bending_error_figure(
    path: &Path,
    title: &str,
    u_refs: &[f64],
    stats: &[&ErrorStats],
) -> Result<(), ExperimentError> {
    let nb = stats.first().map_or(0, |s| s.mean.len());
    crate::atomic::write_via_temp(path, |tmp| {
        let root = SVGBackend::new(tmp, SIZE_PX).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err(path))?;
        let root = root.titled(title, (FONT, 20)).map_err(draw_err(path))?;
        let areas = root.split_evenly((1, nb.max(1)));
        for (j, area) in areas.iter().enumerate().take(nb) {
            let lo: Vec<f64> = stats.iter().map(|s| s.mean[j] - s.std[j]).collect();
            let hi: Vec<f64> = stats.iter().map(|s| s.mean[j] + s.std[j]).collect();
            let pts: Vec<(f64, f64)> = u_refs
                .iter()
                .zip(&lo)
                .chain(u_refs.iter().zip(&hi))
                .map(|(a, b)| (*a, *b))
                .collect();
            let (xr, yr) = bounds(&[Curve::solid("", BLACK, pts)]);
            let mut chart = ChartBuilder::on(area)
                .caption(format!("q{j} (bending): q_p − q_r"), (FONT, 16))
                .margin(8)
                .x_label_area_size(35)
                .y_label_area_size(70)
                .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
                .map_err(draw_err(path))?;
            chart
                .configure_mesh()
                .x_desc("u_r (N)")
                .y_desc("error (rad)")
                .light_line_style(WHITE)
                .draw()
                .map_err(draw_err(path))?;
            let color = PALETTE[j % PALETTE.len()];
            chart
                .draw_series(u_refs.iter().enumerate().map(|(k, &u)| {
                    ErrorBar::new_vertical(u, lo[k], stats[k].mean[j], hi[k], color.stroke_width(2), 8)
                }))
                .map_err(draw_err(path))?;
        }
        root.present().map_err(draw_err(path))
    })
}
