//! SVG charts (plotters' SVG backend with its naive text layout: no system
//! fonts are needed; text is written as SVG `<text>` and the viewer picks
//! the font).
//!
//! An x-y chart is laid out here, not by plotters' chart builder: the
//! plotting area, the tick labels (readable on log axes: 1, 10, 100, 1k,
//! 1M), the axis titles and a legend *below* the plotting area are placed
//! by [`Layout`], a pure computation on estimated text widths, so the
//! legend never covers data and the y title never runs into the tick
//! numbers. Plotters only draws the primitives.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::LabError;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Markers only.
    Markers,
    /// A line through the points, with markers.
    Line,
    /// A dashed line without markers (targets, baselines).
    Dashed,
}

/// One line (or point set) of a chart.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points `(x, y)`.
    pub points: Vec<(f64, f64)>,
    /// How it is drawn.
    pub style: Style,
}

/// Axes of an x-y chart.
#[derive(Clone, Debug)]
pub struct Axes {
    /// Chart title.
    pub title: String,
    /// X axis label, with its unit.
    pub x_label: String,
    /// Y axis label, with its unit.
    pub y_label: String,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
}

/// A horizontal reference line across the whole plot (a budget, a target),
/// labelled on the plot and in the legend.
#[derive(Clone, Debug)]
pub struct RefLine {
    /// Its label.
    pub label: String,
    /// Its height, in y units.
    pub y: f64,
}

/// One highlighted point (the default configuration): a large diamond with
/// a short tag beside it and a longer label in the legend.
#[derive(Clone, Debug)]
pub struct Mark {
    /// The tag printed beside the marker.
    pub tag: String,
    /// The legend label.
    pub label: String,
    /// Where it is.
    pub point: (f64, f64),
}

/// Everything an x-y chart shows.
#[derive(Clone, Debug)]
pub struct Plot {
    /// Title, axis labels and scales.
    pub axes: Axes,
    /// The series, in legend order.
    pub series: Vec<Series>,
    /// Horizontal reference lines.
    pub ref_lines: Vec<RefLine>,
    /// Highlighted points.
    pub marks: Vec<Mark>,
}

impl Plot {
    /// A plot of `series` with no reference lines or marks.
    pub fn new(axes: Axes, series: Vec<Series>) -> Self {
        Self {
            axes,
            series,
            ref_lines: Vec::new(),
            marks: Vec::new(),
        }
    }
}

fn chart_err(path: &Path) -> impl Fn(String) -> LabError + '_ {
    move |reason| LabError::Chart {
        path: path.to_path_buf(),
        reason,
    }
}

/// Merges series whose style is the same and whose points are within
/// `tol` (x, y; `(0.0, 0.0)`: equal) of the first of a group into it,
/// keeping its place; `join` makes the label from the labels of the merged
/// series. Such series would otherwise hide each other and leave legend
/// entries with nothing visible.
pub fn merge_alike(
    series: Vec<Series>,
    tol: (f64, f64),
    join: impl Fn(&[String]) -> String,
) -> Vec<Series> {
    let same = |a: &Series, b: &Series| {
        a.style == b.style
            && a.points.len() == b.points.len()
            && a.points
                .iter()
                .zip(&b.points)
                .all(|(p, q)| (p.0 - q.0).abs() <= tol.0 && (p.1 - q.1).abs() <= tol.1)
    };
    let mut groups: Vec<(Series, Vec<String>)> = Vec::new();
    for s in series {
        match groups.iter_mut().find(|(g, _)| same(g, &s)) {
            Some((_, labels)) => labels.push(s.label),
            None => {
                let label = s.label.clone();
                groups.push((s, vec![label]));
            }
        }
    }
    groups
        .into_iter()
        .map(|(mut s, labels)| {
            if labels.len() > 1 {
                s.label = join(&labels);
            }
            s
        })
        .collect()
}

/// A tick label: no trailing `.0`, thousands as k, M, G, T (1e9 is `1G`),
/// at most three significant digits below 1000.
pub fn format_tick(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if a >= 999.5 {
        const SUFFIX: [&str; 5] = ["", "k", "M", "G", "T"];
        let mut e = ((a.log10() + 1e-9).floor() as usize / 3).min(SUFFIX.len() - 1);
        let mut m = v / 10f64.powi(3 * e as i32);
        if m.abs() >= 999.5 && e + 1 < SUFFIX.len() {
            e += 1;
            m /= 1000.0;
        }
        return trim(&format!("{m:.2}")) + SUFFIX[e];
    }
    let decimals = (2 - (a.log10() + 1e-9).floor() as i32).clamp(0, 9) as usize;
    trim(&format!("{v:.decimals$}"))
}

fn trim(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

/// One tick of an axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Tick {
    /// Its value, in data units.
    pub value: f64,
    /// A major grid line (decades on a log axis).
    pub major: bool,
    /// Its label (`None`: a grid line only).
    pub label: Option<String>,
}

/// The ticks of an axis over `lo..=hi` (data units; `lo > 0` on a log axis).
/// Linear: 4 to 10 steps of 1, 2, 2.5 or 5 × 10^k. Log: a grid line at
/// each m × 10^k (m = 1..9) up to six decades, labels on 1, 2, 3, 5, 7 ×
/// 10^k within 1.5 decades, on 1, 2, 5 × 10^k within four, else on decades only;
/// always at least two labels.
pub fn ticks(lo: f64, hi: f64, log: bool) -> Vec<Tick> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return Vec::new();
    }
    if log {
        let span = (hi / lo).log10();
        let labelled: &[u32] = if span <= 1.5 {
            &[1, 2, 3, 5, 7]
        } else if span <= 4.0 {
            &[1, 2, 5]
        } else {
            &[1]
        };
        let (d0, d1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        let mut out = Vec::new();
        for d in d0..=d1 {
            for m in 1..=9u32 {
                if m > 1 && span > 6.0 {
                    break;
                }
                let v = f64::from(m) * 10f64.powi(d);
                if v < lo * (1.0 - 1e-9) || v > hi * (1.0 + 1e-9) {
                    continue;
                }
                out.push(Tick {
                    value: v,
                    major: m == 1,
                    label: labelled.contains(&m).then(|| format_tick(v)),
                });
            }
        }
        if out.iter().filter(|t| t.label.is_some()).count() < 2 {
            for t in &mut out {
                t.label = Some(format_tick(t.value));
            }
        }
        if out.iter().filter(|t| t.label.is_some()).count() < 2 {
            return vec![
                Tick {
                    value: lo,
                    major: true,
                    label: Some(format_tick(lo)),
                },
                Tick {
                    value: hi,
                    major: true,
                    label: Some(format_tick(hi)),
                },
            ];
        }
        return out;
    }
    let raw = (hi - lo) / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| (hi - lo) / s <= 10.0)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last)
        .map(|i| {
            let v = i as f64 * step;
            let v = if v.abs() < step * 1e-9 { 0.0 } else { v };
            Tick {
                value: v,
                major: true,
                label: Some(format_tick(v)),
            }
        })
        .collect()
}

/// The data range of an axis: every finite value (positive on a log axis),
/// padded (5 % of the span, or a factor 1.25 on a log axis).
pub fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && (!log || *v > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return if log { (0.1, 10.0) } else { (0.0, 1.0) };
    }
    if log {
        let (lo, hi) = if hi / lo < 1.01 {
            (lo / 2.0, hi * 2.0)
        } else {
            (lo, hi)
        };
        (lo / 1.25, hi * 1.25)
    } else {
        let pad = ((hi - lo) * 0.05).max(hi.abs().max(1e-9) * 0.05);
        (lo - pad, hi + pad)
    }
}

/// A pixel rectangle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Left.
    pub x0: f64,
    /// Top.
    pub y0: f64,
    /// Right.
    pub x1: f64,
    /// Bottom.
    pub y1: f64,
}

impl Rect {
    /// Whether the two overlap (touching edges do not).
    pub fn intersects(&self, o: &Self) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }

    /// Whether `o` lies inside this one.
    pub fn contains(&self, o: &Self) -> bool {
        o.x0 >= self.x0 && o.x1 <= self.x1 && o.y0 >= self.y0 && o.y1 <= self.y1
    }
}

/// Font sizes (plotters writes `size / 1.24` px into the SVG).
const TITLE_FONT: f64 = 22.0;
const TICK_FONT: f64 = 14.0;
const DESC_FONT: f64 = 16.0;
const LEGEND_FONT: f64 = 14.0;

/// Estimated width of `text` at plotters font size `size`, px: generous
/// (0.6 em per character of the rendered size, wider than most sans-serif
/// fonts' average), so estimated boxes contain the drawn text.
pub fn text_width(text: &str, size: f64) -> f64 {
    text.chars().count() as f64 * 0.6 * size / 1.24 * 1.1
}

fn text_height(size: f64) -> f64 {
    size / 1.24 * 1.3
}

/// Where everything of an x-y chart goes, px.
#[derive(Clone, Debug)]
pub struct Layout {
    /// Canvas size.
    pub size: (u32, u32),
    /// The plotting area (data, grid, reference lines, marks).
    pub plot: Rect,
    /// The y tick labels' column, left of the plot.
    pub y_ticks: Rect,
    /// The y title's column (rotated text), left of the tick labels.
    pub y_title: Rect,
    /// The x tick labels' row, below the plot.
    pub x_ticks: Rect,
    /// The x title's row, below the tick labels.
    pub x_title: Rect,
    /// The legend's box, below everything else.
    pub legend: Rect,
    /// Each legend entry's box (swatch and text), in order.
    pub entries: Vec<Rect>,
}

const CANVAS_W: f64 = 1000.0;
const PLOT_H: f64 = 470.0;
const MARGIN: f64 = 15.0;
const SWATCH: f64 = 30.0;
const ROW_H: f64 = 22.0;

impl Layout {
    /// The layout of a chart whose y tick labels are `y_labels` and whose
    /// legend entries are `legend` (labels, in order).
    pub fn new(y_labels: &[String], legend: &[String]) -> Self {
        let title_h = text_height(TITLE_FONT) + 2.0 * MARGIN;
        let y_title = Rect {
            x0: MARGIN,
            y0: title_h,
            x1: MARGIN + text_height(DESC_FONT),
            y1: title_h + PLOT_H,
        };
        let tick_w = y_labels
            .iter()
            .map(|l| text_width(l, TICK_FONT))
            .fold(0.0, f64::max);
        let y_ticks = Rect {
            x0: y_title.x1 + 10.0,
            y0: title_h - text_height(TICK_FONT),
            x1: y_title.x1 + 10.0 + tick_w,
            y1: title_h + PLOT_H + text_height(TICK_FONT),
        };
        let plot = Rect {
            x0: y_ticks.x1 + 10.0,
            y0: title_h,
            x1: CANVAS_W - 3.0 * MARGIN,
            y1: title_h + PLOT_H,
        };
        let x_ticks = Rect {
            x0: (plot.x0 - 30.0).max(0.0),
            y0: plot.y1 + 8.0,
            x1: CANVAS_W - MARGIN,
            y1: plot.y1 + 8.0 + text_height(TICK_FONT),
        };
        let x_title = Rect {
            x0: plot.x0,
            y0: x_ticks.y1 + 8.0,
            x1: plot.x1,
            y1: x_ticks.y1 + 8.0 + text_height(DESC_FONT),
        };
        let entry_w = legend
            .iter()
            .map(|l| SWATCH + 8.0 + text_width(l, LEGEND_FONT) + 16.0)
            .fold(0.0, f64::max);
        let avail = CANVAS_W - 2.0 * MARGIN - 16.0;
        let cols = ((avail / entry_w.max(1.0)).floor() as usize).clamp(1, legend.len().max(1));
        let rows = legend.len().div_ceil(cols);
        let top = x_title.y1 + 14.0;
        let legend_box = Rect {
            x0: MARGIN,
            y0: top,
            x1: CANVAS_W - MARGIN,
            y1: top + rows as f64 * ROW_H + 12.0,
        };
        let entries = (0..legend.len())
            .map(|i| {
                let (r, c) = (i / cols, i % cols);
                let x0 = legend_box.x0 + 8.0 + c as f64 * entry_w;
                let y0 = legend_box.y0 + 6.0 + r as f64 * ROW_H;
                Rect {
                    x0,
                    y0,
                    x1: x0 + entry_w - 8.0,
                    y1: y0 + ROW_H,
                }
            })
            .collect();
        let height = if legend.is_empty() {
            x_title.y1 + MARGIN
        } else {
            legend_box.y1 + MARGIN
        };
        Self {
            size: (CANVAS_W as u32, height.ceil() as u32),
            plot,
            y_ticks,
            y_title,
            x_ticks,
            x_title,
            legend: legend_box,
            entries,
        }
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
const REF_COLOUR: RGBColor = RGBColor(200, 30, 30);
const MARK_COLOUR: RGBColor = RGBColor(255, 200, 0);

/// One axis: data to pixels.
#[derive(Clone, Copy, Debug)]
struct Scale {
    lo: f64,
    hi: f64,
    log: bool,
    p0: f64,
    p1: f64,
}

impl Scale {
    fn px(&self, v: f64) -> f64 {
        let t = if self.log {
            (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        self.p0 + t * (self.p1 - self.p0)
    }
}

/// Draws an x-y chart into an SVG file.
pub fn xy(path: &Path, plot: &Plot) -> Result<(), LabError> {
    let err = chart_err(path);
    let svg = xy_svg(plot).map_err(&err)?;
    std::fs::write(path, svg).map_err(LabError::io(path))
}

/// An x-y chart as SVG text.
pub fn xy_svg(plot: &Plot) -> Result<String, String> {
    let axes = &plot.axes;
    let xs = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .chain(plot.marks.iter().map(|m| m.point.0));
    let ys = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .chain(plot.marks.iter().map(|m| m.point.1))
        .chain(plot.ref_lines.iter().map(|r| r.y));
    let (x0, x1) = range(xs, axes.log_x);
    let (y0, y1) = range(ys, axes.log_y);
    let xt = ticks(x0, x1, axes.log_x);
    let yt = ticks(y0, y1, axes.log_y);
    let y_labels: Vec<String> = yt.iter().filter_map(|t| t.label.clone()).collect();
    let legend: Vec<String> = plot
        .series
        .iter()
        .map(|s| s.label.clone())
        .chain(plot.ref_lines.iter().map(|r| r.label.clone()))
        .chain(plot.marks.iter().map(|m| m.label.clone()))
        .collect();
    let lay = Layout::new(&y_labels, &legend);
    let sx = Scale {
        lo: x0,
        hi: x1,
        log: axes.log_x,
        p0: lay.plot.x0,
        p1: lay.plot.x1,
    };
    let sy = Scale {
        lo: y0,
        hi: y1,
        log: axes.log_y,
        p0: lay.plot.y1,
        p1: lay.plot.y0,
    };
    let px = |p: (f64, f64)| (sx.px(p.0).round() as i32, sy.px(p.1).round() as i32);
    let ok = |p: &(f64, f64)| {
        p.0.is_finite()
            && p.1.is_finite()
            && (!axes.log_x || p.0 > 0.0)
            && (!axes.log_y || p.1 > 0.0)
    };
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, lay.size).into_drawing_area();
        root.fill(&WHITE).map_err(e)?;
        let font = |size: f64| ("sans-serif", size).into_font();
        let text = |s: &str, at: (f64, f64), size: f64, pos: Pos| {
            Text::new(
                s.to_string(),
                (at.0.round() as i32, at.1.round() as i32),
                font(size).into_text_style(&root).pos(pos),
            )
        };
        root.draw(&text(
            &axes.title,
            (CANVAS_W / 2.0, MARGIN),
            TITLE_FONT,
            Pos::new(HPos::Center, VPos::Top),
        ))
        .map_err(e)?;
        let (pl, pt, pr, pb) = (
            lay.plot.x0.round() as i32,
            lay.plot.y0.round() as i32,
            lay.plot.x1.round() as i32,
            lay.plot.y1.round() as i32,
        );
        // Grid and ticks.
        for t in &xt {
            let x = sx.px(t.value).round() as i32;
            let grey = if t.major { 205 } else { 235 };
            root.draw(&PathElement::new(
                vec![(x, pt), (x, pb)],
                RGBColor(grey, grey, grey),
            ))
            .map_err(e)?;
            if let Some(l) = &t.label {
                root.draw(&PathElement::new(vec![(x, pb), (x, pb + 5)], BLACK))
                    .map_err(e)?;
                root.draw(&text(
                    l,
                    (f64::from(x), lay.x_ticks.y0),
                    TICK_FONT,
                    Pos::new(HPos::Center, VPos::Top),
                ))
                .map_err(e)?;
            }
        }
        for t in &yt {
            let y = sy.px(t.value).round() as i32;
            let grey = if t.major { 205 } else { 235 };
            root.draw(&PathElement::new(
                vec![(pl, y), (pr, y)],
                RGBColor(grey, grey, grey),
            ))
            .map_err(e)?;
            if let Some(l) = &t.label {
                root.draw(&PathElement::new(vec![(pl - 5, y), (pl, y)], BLACK))
                    .map_err(e)?;
                root.draw(&text(
                    l,
                    (lay.y_ticks.x1, f64::from(y)),
                    TICK_FONT,
                    Pos::new(HPos::Right, VPos::Center),
                ))
                .map_err(e)?;
            }
        }
        root.draw(&Rectangle::new([(pl, pt), (pr, pb)], BLACK.stroke_width(1)))
            .map_err(e)?;
        // Axis titles.
        root.draw(&text(
            &axes.x_label,
            ((lay.x_title.x0 + lay.x_title.x1) / 2.0, lay.x_title.y0),
            DESC_FONT,
            Pos::new(HPos::Center, VPos::Top),
        ))
        .map_err(e)?;
        root.draw(&Text::new(
            axes.y_label.clone(),
            (
                lay.y_title.x0.round() as i32,
                ((lay.y_title.y0 + lay.y_title.y1) / 2.0).round() as i32,
            ),
            font(DESC_FONT)
                .transform(FontTransform::Rotate270)
                .into_text_style(&root)
                .pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(e)?;
        // Series.
        for (i, s) in plot.series.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let pts: Vec<(i32, i32)> = s.points.iter().filter(|p| ok(p)).map(|&p| px(p)).collect();
            match s.style {
                Style::Markers => {
                    for &p in &pts {
                        root.draw(&Circle::new(p, 4, colour.mix(0.7).filled()))
                            .map_err(e)?;
                    }
                }
                Style::Line => {
                    root.draw(&PathElement::new(pts.clone(), colour.stroke_width(2)))
                        .map_err(e)?;
                    for &p in &pts {
                        root.draw(&Circle::new(p, 3, colour.filled())).map_err(e)?;
                    }
                }
                Style::Dashed => {
                    for w in pts.windows(2) {
                        dashed(&root, w[0], w[1], colour.stroke_width(2)).map_err(e)?;
                    }
                }
            }
        }
        // What labels on the plot should not cover: every marker, and the
        // lines sampled every 4 px.
        let mut taken: Vec<(f64, f64)> = Vec::new();
        for s in &plot.series {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| ok(p))
                .map(|&(x, y)| (sx.px(x), sy.px(y)))
                .collect();
            taken.extend(&pts);
            if s.style != Style::Markers {
                for w in pts.windows(2) {
                    let n = ((w[1].0 - w[0].0).hypot(w[1].1 - w[0].1) / 4.0)
                        .ceil()
                        .max(1.0);
                    for i in 1..n as usize {
                        let t = i as f64 / n;
                        taken.push((
                            w[0].0 + t * (w[1].0 - w[0].0),
                            w[0].1 + t * (w[1].1 - w[0].1),
                        ));
                    }
                }
            }
        }
        taken.extend(
            plot.marks
                .iter()
                .filter(|m| ok(&m.point))
                .map(|m| (sx.px(m.point.0), sy.px(m.point.1))),
        );
        let label_box = |r: &Rect| {
            Rectangle::new(
                [
                    (r.x0.round() as i32 - 2, r.y0.round() as i32),
                    (r.x1.round() as i32 + 2, r.y1.round() as i32),
                ],
                WHITE.mix(0.85).filled(),
            )
        };
        let h = text_height(LEGEND_FONT);
        // Reference lines, labelled at an end, above or below the line,
        // where the fewest data are.
        for r in &plot.ref_lines {
            if !ok(&(sx.lo, r.y)) {
                continue;
            }
            let y = sy.px(r.y).round() as i32;
            dashed(&root, (pl, y), (pr, y), REF_COLOUR.stroke_width(2)).map_err(e)?;
            let w = text_width(&r.label, LEGEND_FONT);
            let yf = f64::from(y);
            let (left, right) = (lay.plot.x0 + 8.0, lay.plot.x1 - 8.0 - w);
            let cands = [
                Rect {
                    x0: right,
                    y0: yf - 4.0 - h,
                    x1: right + w,
                    y1: yf - 4.0,
                },
                Rect {
                    x0: left,
                    y0: yf - 4.0 - h,
                    x1: left + w,
                    y1: yf - 4.0,
                },
                Rect {
                    x0: right,
                    y0: yf + 4.0,
                    x1: right + w,
                    y1: yf + 4.0 + h,
                },
                Rect {
                    x0: left,
                    y0: yf + 4.0,
                    x1: left + w,
                    y1: yf + 4.0 + h,
                },
            ];
            let b = cands[least_covered(&cands, &taken)];
            root.draw(&label_box(&b)).map_err(e)?;
            root.draw(&Text::new(
                r.label.clone(),
                (b.x0.round() as i32, ((b.y0 + b.y1) / 2.0).round() as i32),
                font(LEGEND_FONT)
                    .into_text_style(&root)
                    .color(&REF_COLOUR)
                    .pos(Pos::new(HPos::Left, VPos::Center)),
            ))
            .map_err(e)?;
        }
        // Marks: a diamond, its tag beside it where the fewest data are.
        for m in &plot.marks {
            if !ok(&m.point) {
                continue;
            }
            let (x, y) = px(m.point);
            root.draw(&diamond((x, y), 9, MARK_COLOUR.filled()))
                .map_err(e)?;
            root.draw(&outline((x, y), 9)).map_err(e)?;
            let w = text_width(&m.tag, LEGEND_FONT);
            let (xf, yf) = (f64::from(x), f64::from(y));
            let cands = [
                Rect {
                    x0: xf + 14.0,
                    y0: yf - h / 2.0,
                    x1: xf + 14.0 + w,
                    y1: yf + h / 2.0,
                },
                Rect {
                    x0: xf - 14.0 - w,
                    y0: yf - h / 2.0,
                    x1: xf - 14.0,
                    y1: yf + h / 2.0,
                },
                Rect {
                    x0: xf - w / 2.0,
                    y0: yf - 14.0 - h,
                    x1: xf + w / 2.0,
                    y1: yf - 14.0,
                },
                Rect {
                    x0: xf - w / 2.0,
                    y0: yf + 14.0,
                    x1: xf + w / 2.0,
                    y1: yf + 14.0 + h,
                },
            ];
            let inside: Vec<Rect> = cands
                .iter()
                .copied()
                .filter(|c| lay.plot.contains(c))
                .collect();
            let b = if inside.is_empty() {
                cands[0]
            } else {
                inside[least_covered(&inside, &taken)]
            };
            root.draw(&label_box(&b)).map_err(e)?;
            root.draw(&text(
                &m.tag,
                (b.x0, (b.y0 + b.y1) / 2.0),
                LEGEND_FONT,
                Pos::new(HPos::Left, VPos::Center),
            ))
            .map_err(e)?;
        }
        // Legend, below the plot.
        if !lay.entries.is_empty() {
            let l = lay.legend;
            root.draw(&Rectangle::new(
                [
                    (l.x0.round() as i32, l.y0.round() as i32),
                    (l.x1.round() as i32, l.y1.round() as i32),
                ],
                RGBColor(120, 120, 120).stroke_width(1),
            ))
            .map_err(e)?;
        }
        let n_series = plot.series.len();
        let n_ref = plot.ref_lines.len();
        for (i, (r, label)) in lay.entries.iter().zip(&legend).enumerate() {
            let cy = ((r.y0 + r.y1) / 2.0).round() as i32;
            let (sx0, sx1) = (r.x0.round() as i32, (r.x0 + SWATCH).round() as i32);
            if i < n_series {
                let colour = COLOURS[i % COLOURS.len()];
                match plot.series[i].style {
                    Style::Markers => {
                        root.draw(&Circle::new(((sx0 + sx1) / 2, cy), 4, colour.filled()))
                            .map_err(e)?;
                    }
                    Style::Line => {
                        root.draw(&PathElement::new(
                            vec![(sx0, cy), (sx1, cy)],
                            colour.stroke_width(2),
                        ))
                        .map_err(e)?;
                        root.draw(&Circle::new(((sx0 + sx1) / 2, cy), 3, colour.filled()))
                            .map_err(e)?;
                    }
                    Style::Dashed => {
                        dashed(&root, (sx0, cy), (sx1, cy), colour.stroke_width(2)).map_err(e)?;
                    }
                }
            } else if i < n_series + n_ref {
                dashed(&root, (sx0, cy), (sx1, cy), REF_COLOUR.stroke_width(2)).map_err(e)?;
            } else {
                let c = ((sx0 + sx1) / 2, cy);
                root.draw(&diamond(c, 7, MARK_COLOUR.filled())).map_err(e)?;
                root.draw(&outline(c, 7)).map_err(e)?;
            }
            root.draw(&text(
                label,
                (r.x0 + SWATCH + 8.0, f64::from(cy)),
                LEGEND_FONT,
                Pos::new(HPos::Left, VPos::Center),
            ))
            .map_err(e)?;
        }
        root.present().map_err(e)?;
    }
    Ok(svg)
}

fn diamond(c: (i32, i32), r: i32, style: impl Into<ShapeStyle>) -> Polygon<(i32, i32)> {
    Polygon::new(
        vec![
            (c.0, c.1 - r),
            (c.0 + r, c.1),
            (c.0, c.1 + r),
            (c.0 - r, c.1),
        ],
        style,
    )
}

fn outline(c: (i32, i32), r: i32) -> PathElement<(i32, i32)> {
    PathElement::new(
        vec![
            (c.0, c.1 - r),
            (c.0 + r, c.1),
            (c.0, c.1 + r),
            (c.0 - r, c.1),
            (c.0, c.1 - r),
        ],
        BLACK.stroke_width(2),
    )
}

/// Of the candidate boxes for a label, the first that covers the fewest of
/// `points` (pixels; a point counts within 5 px of a box).
pub fn least_covered(candidates: &[Rect], points: &[(f64, f64)]) -> usize {
    let covered = |r: &Rect| {
        points
            .iter()
            .filter(|p| {
                p.0 >= r.x0 - 5.0 && p.0 <= r.x1 + 5.0 && p.1 >= r.y0 - 5.0 && p.1 <= r.y1 + 5.0
            })
            .count()
    };
    let mut best = (usize::MAX, 0);
    for (i, r) in candidates.iter().enumerate() {
        let c = covered(r);
        if c < best.0 {
            best = (c, i);
        }
    }
    best.1
}

fn dashed<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    a: (i32, i32),
    b: (i32, i32),
    style: ShapeStyle,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    const DASH: f64 = 8.0;
    const GAP: f64 = 5.0;
    let (dx, dy) = (f64::from(b.0 - a.0), f64::from(b.1 - a.1));
    let len = dx.hypot(dy);
    if len < 1.0 {
        return Ok(());
    }
    let mut t = 0.0;
    while t < len {
        let t1 = (t + DASH).min(len);
        let p = |t: f64| {
            (
                (f64::from(a.0) + dx * t / len).round() as i32,
                (f64::from(a.1) + dy * t / len).round() as i32,
            )
        };
        root.draw(&PathElement::new(vec![p(t), p(t1)], style))?;
        t = t1 + GAP;
    }
    Ok(())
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
/// `notes[row][col]` is printed in the cell (may be empty). `col_title`
/// names the columns, `row_title` the rows.
#[allow(clippy::too_many_arguments)]
pub fn heat_map(
    path: &Path,
    title: &str,
    col_title: &str,
    row_title: &str,
    col_labels: &[String],
    row_labels: &[String],
    cells: &[Vec<usize>],
    notes: &[Vec<String>],
) -> Result<(), LabError> {
    let err = chart_err(path);
    let (w, h) = (1000u32, 170 + 34 * row_labels.len() as u32);
    let root = SVGBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let draw = || -> Result<(), String> {
        let text = |s: &str, x: i32, y: i32, size: i32| {
            root.draw(&Text::new(s.to_string(), (x, y), ("sans-serif", size)))
                .map_err(|e| e.to_string())
        };
        text(title, 20, 10, 20)?;
        let (left, top) = (190i32, 84i32);
        text(col_title, left, top - 46, 15)?;
        text(row_title, 10, top - 46, 13)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_are_short() {
        assert_eq!(format_tick(1e9), "1G");
        assert_eq!(format_tick(1_000_000.0), "1M");
        assert_eq!(format_tick(63_095_040.0), "63.1M");
        assert_eq!(format_tick(2_500.0), "2.5k");
        assert_eq!(format_tick(100_000.0), "100k");
        assert_eq!(format_tick(999_999.0), "1M");
        assert_eq!(format_tick(100.0), "100");
        assert_eq!(format_tick(1.0), "1");
        assert_eq!(format_tick(0.01), "0.01");
        assert_eq!(format_tick(0.35), "0.35");
        assert_eq!(format_tick(0.30000000000000004), "0.3");
        assert_eq!(format_tick(0.0), "0");
        assert_eq!(format_tick(-20.0), "-20");
        let t = ticks(1e3, 1e9, true);
        let labels: Vec<&str> = t.iter().filter_map(|t| t.label.as_deref()).collect();
        assert_eq!(labels, ["1k", "10k", "100k", "1M", "10M", "100M", "1G"]);
        for t in ticks(0.004, 30.0, true)
            .iter()
            .chain(&ticks(1.0, 2000.0, true))
            .chain(&ticks(0.0, 0.8, false))
            .chain(&ticks(3.0, 105.0, false))
        {
            let l = t.label.clone().unwrap_or_default();
            assert!(!l.ends_with(".0") && l.len() <= 5, "{l}");
        }
    }

    #[test]
    fn narrow_log_axis_still_has_numbers() {
        // The real car's tradeoff: 40..130 mm, less than one decade.
        let t = ticks(35.0, 160.0, true);
        let labels: Vec<&str> = t.iter().filter_map(|t| t.label.as_deref()).collect();
        assert_eq!(labels, ["50", "70", "100"]);
        let t = ticks(41.0, 48.0, true);
        assert!(t.iter().filter(|t| t.label.is_some()).count() >= 2);
    }

    #[test]
    fn linear_ticks_are_round() {
        let t = ticks(-0.04, 0.8, false);
        let labels: Vec<&str> = t.iter().filter_map(|t| t.label.as_deref()).collect();
        assert_eq!(
            labels,
            ["0", "0.1", "0.2", "0.3", "0.4", "0.5", "0.6", "0.7", "0.8"]
        );
        let t = ticks(2.0, 107.0, false);
        let labels: Vec<&str> = t.iter().filter_map(|t| t.label.as_deref()).collect();
        assert_eq!(labels, ["20", "40", "60", "80", "100"]);
    }

    #[test]
    fn legend_and_titles_leave_the_plot_clear() {
        let long: Vec<String> = (0..12)
            .map(|i| {
                format!("cordo_kitcar, cordo_super500, cordo_wrc {i}: b0 5.4, b1 120, R² 0.99")
            })
            .collect();
        for legend in [vec![], vec!["N = 12".to_string(); 7], long] {
            for y in [vec!["1G".to_string()], vec!["0.001".into(), "100k".into()]] {
                let l = Layout::new(&y, &legend);
                let canvas = Rect {
                    x0: 0.0,
                    y0: 0.0,
                    x1: f64::from(l.size.0),
                    y1: f64::from(l.size.1),
                };
                for (name, r) in [
                    ("y title", l.y_title),
                    ("y ticks", l.y_ticks),
                    ("x ticks", l.x_ticks),
                    ("x title", l.x_title),
                ] {
                    assert!(!r.intersects(&l.plot), "{name} {r:?} on {:?}", l.plot);
                    assert!(canvas.contains(&r), "{name} off the canvas");
                }
                assert!(
                    !l.y_title.intersects(&l.y_ticks),
                    "y title on the tick numbers"
                );
                assert!(!l.x_title.intersects(&l.x_ticks));
                if legend.is_empty() {
                    continue;
                }
                assert!(canvas.contains(&l.legend));
                for other in [l.plot, l.x_ticks, l.x_title, l.y_ticks, l.y_title] {
                    assert!(
                        !l.legend.intersects(&other),
                        "legend {:?} on {other:?}",
                        l.legend
                    );
                }
                assert_eq!(l.entries.len(), legend.len());
                for (i, (r, label)) in l.entries.iter().zip(&legend).enumerate() {
                    assert!(l.legend.contains(r), "entry {i} outside the legend");
                    assert!(r.x1 - r.x0 >= SWATCH + text_width(label, LEGEND_FONT));
                    for s in &l.entries[i + 1..] {
                        assert!(!r.intersects(s), "legend entries overlap");
                    }
                }
            }
        }
    }

    #[test]
    fn labels_go_where_the_data_are_not() {
        let r = |x0: f64| Rect {
            x0,
            y0: 0.0,
            x1: x0 + 10.0,
            y1: 10.0,
        };
        let pts = [(5.0, 5.0), (105.0, 5.0), (106.0, 6.0)];
        assert_eq!(least_covered(&[r(0.0), r(100.0), r(200.0)], &pts), 2);
        assert_eq!(least_covered(&[r(100.0), r(0.0)], &pts), 1);
    }

    #[test]
    fn alike_series_merge() {
        let s = |label: &str, y: f64| Series {
            label: label.into(),
            points: vec![(0.0, 1.0), (1.0, y)],
            style: Style::Line,
        };
        let all = || vec![s("a", 2.0), s("b", 3.0), s("c", 2.0), s("d", 2.001)];
        let merged = merge_alike(all(), (0.0, 0.0), |l| l.join(" = "));
        let labels: Vec<&str> = merged.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels, ["a = c", "b", "d"]);
        let merged = merge_alike(all(), (0.0, 0.01), |l| l.join(" = "));
        let labels: Vec<&str> = merged.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels, ["a = c = d", "b"]);
    }

    #[test]
    fn svg_has_titles_ticks_budget_and_default() {
        let mut plot = Plot::new(
            Axes {
                title: "T".into(),
                x_label: "cost per car per tick, µs".into(),
                y_label: "RMS error, mm".into(),
                log_x: true,
                log_y: true,
            },
            vec![Series {
                label: "N = 60".into(),
                points: vec![(100.0, 60.0), (1e9, 70.0)],
                style: Style::Markers,
            }],
        );
        plot.ref_lines.push(RefLine {
            label: "error budget 10 mm".into(),
            y: 10.0,
        });
        plot.marks.push(Mark {
            tag: "default".into(),
            label: "default: N = 60".into(),
            point: (1000.0, 63.0),
        });
        let svg = xy_svg(&plot).unwrap_or_else(|e| panic!("{e}"));
        for s in [
            "cost per car per tick, µs",
            "RMS error, mm",
            "\n1G\n",
            "\n100\n",
            "error budget 10 mm",
            "\ndefault\n",
            "default: N = 60",
            "<polygon",
        ] {
            assert!(svg.contains(s), "no {s} in the SVG");
        }
        assert!(!svg.contains("1000000000"), "long tick number");
    }
}
