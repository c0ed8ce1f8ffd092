//! SVG charts (plotters' SVG backend with its naive text layout: no system
//! fonts are needed; text is written as SVG `<text>` and the viewer picks
//! the font).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::LabError;

/// One line (or point set) of a chart.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points `(x, y)`.
    pub points: Vec<(f64, f64)>,
    /// Draw a line through the points (else only markers).
    pub line: bool,
}

/// Axes of an x-y chart.
#[derive(Clone, Debug)]
pub struct Axes {
    /// Chart title.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
}

fn chart_err(path: &Path) -> impl Fn(String) -> LabError + '_ {
    move |reason| LabError::Chart {
        path: path.to_path_buf(),
        reason,
    }
}

fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && (!log || *v > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return if log { (0.1, 10.0) } else { (0.0, 1.0) };
    }
    if log {
        (lo / 1.5, hi * 1.5)
    } else {
        let pad = ((hi - lo) * 0.05).max(1e-9);
        (lo - pad, hi + pad)
    }
}

const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(60, 60, 60),
];

/// Where the legend goes (pick a corner the data leaves empty).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Legend {
    /// Upper right (the default of [`xy`]).
    UpperRight,
    /// Upper left.
    UpperLeft,
    /// Lower right.
    LowerRight,
    /// Lower left.
    LowerLeft,
}

/// Draws an x-y chart of several series into an SVG file.
pub fn xy(path: &Path, axes: &Axes, series: &[Series]) -> Result<(), LabError> {
    xy_legend(path, axes, series, Legend::UpperRight)
}

/// [`xy`] with the legend at `legend`.
pub fn xy_legend(
    path: &Path,
    axes: &Axes,
    series: &[Series],
    legend: Legend,
) -> Result<(), LabError> {
    let err = chart_err(path);
    let root = SVGBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let all = || series.iter().flat_map(|s| s.points.iter());
    let (x0, x1) = range(all().map(|p| p.0), axes.log_x);
    let (y0, y1) = range(all().map(|p| p.1), axes.log_y);
    match (axes.log_x, axes.log_y) {
        (false, false) => draw_xy(&root, axes, series, legend, x0..x1, y0..y1),
        (true, false) => draw_xy(&root, axes, series, legend, (x0..x1).log_scale(), y0..y1),
        (false, true) => draw_xy(&root, axes, series, legend, x0..x1, (y0..y1).log_scale()),
        (true, true) => draw_xy(
            &root,
            axes,
            series,
            legend,
            (x0..x1).log_scale(),
            (y0..y1).log_scale(),
        ),
    }
    .map_err(&err)?;
    root.present().map_err(|e| err(e.to_string()))
}

fn draw_xy<X, Y>(
    root: &DrawingArea<SVGBackend<'_>, Shift>,
    axes: &Axes,
    series: &[Series],
    legend: Legend,
    xr: X,
    yr: Y,
) -> Result<(), String>
where
    X: plotters::coord::ranged1d::AsRangedCoord<Value = f64>,
    Y: plotters::coord::ranged1d::AsRangedCoord<Value = f64>,
    X::CoordDescType: plotters::coord::ranged1d::ValueFormatter<f64>,
    Y::CoordDescType: plotters::coord::ranged1d::ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(root)
        .caption(&axes.title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(xr, yr)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(axes.x_label.as_str())
        .y_desc(axes.y_label.as_str())
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, s) in series.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        let anno = if s.line {
            chart
                .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled())))
                .map_err(|e| e.to_string())?
        } else {
            chart
                .draw_series(
                    pts.iter()
                        .map(|&p| Circle::new(p, 3, colour.mix(0.6).filled())),
                )
                .map_err(|e| e.to_string())?
        };
        anno.label(s.label.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(match legend {
            Legend::UpperRight => SeriesLabelPosition::UpperRight,
            Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
            Legend::LowerRight => SeriesLabelPosition::LowerRight,
            Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
        })
        .draw()
        .map_err(|e| e.to_string())
}

/// Outcome classes of a heat-map cell, with their colours and legend names.
pub const CLASSES: [(&str, RGBColor); 5] = [
    ("stable", RGBColor(102, 187, 106)),
    ("energy +10 %", RGBColor(255, 167, 38)),
    ("deviation", RGBColor(171, 71, 188)),
    ("NaN/Inf", RGBColor(229, 57, 53)),
    ("not run", RGBColor(200, 200, 200)),
];

/// A categorical heat map: `cells[row][col]` is an index into [`CLASSES`];
/// `notes[row][col]` is printed in the cell (may be empty).
pub fn heat_map(
    path: &Path,
    title: &str,
    col_labels: &[String],
    row_labels: &[String],
    cells: &[Vec<usize>],
    notes: &[Vec<String>],
) -> Result<(), LabError> {
    let err = chart_err(path);
    let (w, h) = (1000u32, 140 + 34 * row_labels.len() as u32);
    let root = SVGBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let draw = || -> Result<(), String> {
        let text = |s: &str, x: i32, y: i32, size: i32| {
            root.draw(&Text::new(s.to_string(), (x, y), ("sans-serif", size)))
                .map_err(|e| e.to_string())
        };
        text(title, 20, 10, 20)?;
        let (left, top) = (190i32, 60i32);
        let cw = ((w as i32 - left - 20) / col_labels.len().max(1) as i32).max(10);
        let ch = 34i32;
        for (c, l) in col_labels.iter().enumerate() {
            text(l, left + c as i32 * cw + 4, top - 20, 13)?;
        }
        for (r, l) in row_labels.iter().enumerate() {
            let y = top + r as i32 * ch;
            text(l, 10, y + 10, 13)?;
            for c in 0..col_labels.len() {
                let class = cells
                    .get(r)
                    .and_then(|row| row.get(c))
                    .copied()
                    .unwrap_or(CLASSES.len() - 1)
                    .min(CLASSES.len() - 1);
                let x = left + c as i32 * cw;
                root.draw(&Rectangle::new(
                    [(x, y), (x + cw - 2, y + ch - 2)],
                    CLASSES[class].1.filled(),
                ))
                .map_err(|e| e.to_string())?;
                if let Some(n) = notes.get(r).and_then(|row| row.get(c)) {
                    if !n.is_empty() {
                        text(n, x + 4, y + 10, 11)?;
                    }
                }
            }
        }
        let ly = top + row_labels.len() as i32 * ch + 20;
        for (i, (name, colour)) in CLASSES.iter().enumerate() {
            let x = left + i as i32 * 150;
            root.draw(&Rectangle::new(
                [(x, ly), (x + 16, ly + 16)],
                colour.filled(),
            ))
            .map_err(|e| e.to_string())?;
            text(name, x + 22, ly + 2, 13)?;
        }
        Ok(())
    };
    draw().map_err(&err)?;
    root.present().map_err(|e| err(e.to_string()))
}
