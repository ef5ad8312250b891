//! Figures: grid heat maps (with policy arrows and road/hazard marks), line charts with bands,
//! multi-panel line charts and scatter plots. Every figure is written twice, as PNG and SVG,
//! each atomically (temporary file, then rename).
//!
//! Text is drawn with DejaVu Sans, embedded in the binary, so figures render on a machine with no
//! system fonts.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;
use plotters::style::FontStyle;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::files;

/// The embedded font (DejaVu Sans, Bitstream Vera licence: `assets/fonts/LICENSE-DejaVu.txt`).
static FONT: &[u8] = include_bytes!("../../../../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is a compile-time constant: failing to parse it is a build defect.
        if plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_err() {
            eprintln!("warning: the embedded font could not be registered; text may be missing");
        }
    });
}

/// An error while drawing a figure.
#[derive(Debug, thiserror::Error)]
#[error("drawing {path}: {message}")]
pub struct PlotError {
    path: PathBuf,
    message: String,
}

fn perr(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// A categorical palette (Tableau 10), good on white.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Something drawable on any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// One panel of a multi-panel figure ([`Panels`]), drawn into its area.
trait Panel {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Panels under a title, `cols` to a row.
struct Panels<'a, P> {
    title: &'a str,
    panels: &'a [P],
    cols: usize,
    rows: usize,
}

impl<'a, P: Panel> Panels<'a, P> {
    /// `panels` laid out `cols` to a row (at least one, at most all of them).
    fn new(title: &'a str, panels: &'a [P], cols: usize) -> Self {
        let cols = cols.clamp(1, panels.len().max(1));
        let rows = panels.len().div_ceil(cols).max(1);
        Panels {
            title,
            panels,
            cols,
            rows,
        }
    }
}

impl<P: Panel> Figure for Panels<'_, P> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let root = root
            .titled(self.title, (FAMILY, 22))
            .map_err(|e| e.to_string())?;
        let areas = root.split_evenly((self.rows, self.cols));
        for (panel, area) in self.panels.iter().zip(areas.iter()) {
            panel.draw(area)?;
        }
        Ok(())
    }
}

/// Draws `fig` into `<stem>.png` and `<stem>.svg`; returns both paths.
fn both<F: Figure>(stem: &Path, size: (u32, u32), fig: &F) -> Result<Vec<PathBuf>, PlotError> {
    register_font();
    let svg_path = stem.with_extension("svg");
    let png_path = stem.with_extension("png");
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| perr(&svg_path, e))?;
        fig.draw(&root).map_err(|e| perr(&svg_path, e))?;
        root.present().map_err(|e| perr(&svg_path, e))?;
    }
    files::write_atomic(&svg_path, svg.as_bytes()).map_err(|e| perr(&svg_path, e))?;
    let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| perr(&png_path, e))?;
        fig.draw(&root).map_err(|e| perr(&png_path, e))?;
        root.present().map_err(|e| perr(&png_path, e))?;
    }
    let png = encode_png(&buf, size).map_err(|e| perr(&png_path, e))?;
    files::write_atomic(&png_path, &png).map_err(|e| perr(&png_path, e))?;
    Ok(vec![png_path, svg_path])
}

fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(|e| e.to_string())?;
    writer.write_image_data(rgb).map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())?;
    Ok(out)
}

/// A cell mark drawn on a heat map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    /// Nothing.
    None,
    /// A road cell (thin outline).
    Road,
    /// A hazard cell (a cross).
    Hazard,
    /// A wall (filled grey).
    Wall,
    /// Something to collect or reach (a green outline).
    Item,
}

/// An entry of [`GridPanel::arrows`] that draws no arrow (a cell the policy was not seen in).
pub const NO_ARROW: usize = usize::MAX;

/// One square grid panel: values per cell (row-major, row 0 at the top), darker is higher.
#[derive(Clone, Debug)]
pub struct GridPanel {
    /// The panel's title.
    pub title: String,
    /// Side of the grid.
    pub size: usize,
    /// One value per cell.
    pub values: Vec<f64>,
    /// Optional policy: one action per cell (0 up, 1 down, 2 left, 3 right; [`NO_ARROW`]: none).
    pub arrows: Option<Vec<usize>>,
    /// Optional marks per cell.
    pub marks: Option<Vec<Mark>>,
    /// Fixed colour range; `None` scales to the panel's own min and max.
    pub range: Option<(f64, f64)>,
}

fn shade(t: f64) -> RGBColor {
    // White → dark blue, like the paper's "darker is higher".
    let t = t.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(lerp(247.0, 8.0), lerp(251.0, 48.0), lerp(255.0, 107.0))
}

/// Draws grid panels side by side (`cols` per row) into `<stem>.png` and `<stem>.svg`.
pub fn grid_panels(
    stem: &Path,
    title: &str,
    panels: &[GridPanel],
    cols: usize,
) -> Result<Vec<PathBuf>, PlotError> {
    let fig = Panels::new(title, panels, cols);
    let cell_px = 340u32;
    let size = (
        fig.cols as u32 * cell_px,
        fig.rows as u32 * (cell_px + 30) + 40,
    );
    both(stem, size, &fig)
}

impl Panel for GridPanel {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let n = self.size as i32;
        let (lo, hi) = self.range.unwrap_or_else(|| {
            let lo = self.values.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = self
                .values
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
            (lo, hi)
        });
        let span = if hi - lo > 1e-12 { hi - lo } else { 1.0 };
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FAMILY, 15))
            .margin(8)
            .build_cartesian_2d(0..n, 0..n)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .disable_axes()
            .draw()
            .map_err(e)?;
        // Cell `i`'s lower-left corner (column, y): row 0 is the top, at plot y = n - 1.
        let corner = |i: usize| ((i as i32) % n, n - 1 - (i as i32) / n);
        let square = |(c, y): (i32, i32), style: ShapeStyle| {
            std::iter::once(Rectangle::new([(c, y), (c + 1, y + 1)], style))
        };
        for (i, v) in self.values.iter().enumerate() {
            let color = shade((v - lo) / span);
            chart
                .draw_series(square(corner(i), color.filled()))
                .map_err(e)?;
        }
        let grid_style = RGBColor(200, 200, 200).stroke_width(1);
        for k in 0..=n {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(k, 0), (k, n)],
                    grid_style,
                )))
                .map_err(e)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(0, k), (n, k)],
                    grid_style,
                )))
                .map_err(e)?;
        }
        if let Some(marks) = &self.marks {
            for (i, m) in marks.iter().enumerate() {
                let (c, y) = corner(i);
                // A road, a wall or an item is a square on its cell; a hazard is a cross.
                let square_style = match m {
                    Mark::None | Mark::Hazard => None,
                    Mark::Road => Some(RGBColor(230, 150, 20).stroke_width(2)),
                    Mark::Wall => Some(RGBColor(90, 90, 90).filled()),
                    Mark::Item => Some(RGBColor(20, 150, 60).stroke_width(3)),
                };
                if let Some(style) = square_style {
                    chart.draw_series(square((c, y), style)).map_err(e)?;
                }
                if *m == Mark::Hazard {
                    let st = RGBColor(200, 20, 20).stroke_width(3);
                    chart
                        .draw_series([
                            PathElement::new(vec![(c, y), (c + 1, y + 1)], st),
                            PathElement::new(vec![(c, y + 1), (c + 1, y)], st),
                        ])
                        .map_err(e)?;
                }
            }
        }
        if let Some(arrows) = &self.arrows {
            // Arrows in a coordinate system with sub-cell resolution.
            let area_px = chart.plotting_area().dim_in_pixel();
            let cell = (area_px.0.min(area_px.1) as f64 / n as f64).max(1.0);
            let len = (cell * 0.32) as i32;
            for (i, &a) in arrows.iter().enumerate() {
                if a == NO_ARROW {
                    continue;
                }
                let (c, y) = corner(i);
                let centre = chart.backend_coord(&(c, y + 1));
                let cx = centre.0 + (cell / 2.0) as i32;
                let cy = centre.1 + (cell / 2.0) as i32;
                let (dx, dy) = match a {
                    0 => (0, -len),
                    1 => (0, len),
                    2 => (-len, 0),
                    _ => (len, 0),
                };
                let tip = (cx + dx, cy + dy);
                let tail = (cx - dx, cy - dy);
                let head = (len / 2).max(2);
                let (h1, h2) = match a {
                    0 => ((tip.0 - head, tip.1 + head), (tip.0 + head, tip.1 + head)),
                    1 => ((tip.0 - head, tip.1 - head), (tip.0 + head, tip.1 - head)),
                    2 => ((tip.0 + head, tip.1 - head), (tip.0 + head, tip.1 + head)),
                    _ => ((tip.0 - head, tip.1 - head), (tip.0 - head, tip.1 + head)),
                };
                let st = RGBColor(220, 60, 0).stroke_width(2);
                let backend = chart.plotting_area().strip_coord_spec();
                let base = backend.get_base_pixel();
                let shift = |p: (i32, i32)| (p.0 - base.0, p.1 - base.1);
                backend
                    .draw(&PathElement::new(vec![shift(tail), shift(tip)], st))
                    .map_err(e)?;
                backend
                    .draw(&PathElement::new(
                        vec![shift(h1), shift(tip), shift(h2)],
                        st,
                    ))
                    .map_err(e)?;
            }
        }
        Ok(())
    }
}

/// One line with an optional band, e.g. a mean over specs with a band of one standard deviation.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// `(x, y, band_low, band_high)` points, x ascending.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// A horizontal reference line (e.g. the oracle's optimum or the random policy).
#[derive(Clone, Debug)]
pub struct RefLine {
    /// Legend label.
    pub label: String,
    /// Its height.
    pub y: f64,
}

/// One panel of line charts.
#[derive(Clone, Debug)]
pub struct LinePanel {
    /// Title of the panel.
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// Y-axis label.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Reference levels, drawn dashed.
    pub refs: Vec<RefLine>,
}

/// Draws one or more line-chart panels (`cols` per row) into `<stem>.png` and `<stem>.svg`.
pub fn line_panels(
    stem: &Path,
    title: &str,
    panels: &[LinePanel],
    cols: usize,
) -> Result<Vec<PathBuf>, PlotError> {
    let fig = Panels::new(title, panels, cols);
    let (pw, ph) = if panels.len() == 1 {
        (900, 560)
    } else {
        (480, 360)
    };
    // Wide enough for the title too (a single column of panels is narrower than it at 22 px,
    // about 11 px a character).
    let title_width = 11 * title.chars().count() as u32 + 40;
    let size = (
        (fig.cols as u32 * pw).max(title_width),
        fig.rows as u32 * ph + 40,
    );
    both(stem, size, &fig)
}

impl Panel for LinePanel {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let xs = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0));
        let (x0, x1) = min_max(xs).unwrap_or((0.0, 1.0));
        let ys = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().flat_map(|p| [p.1, p.2, p.3]))
            .chain(self.refs.iter().map(|r| r.y));
        let (y0, y1) = min_max(ys).unwrap_or((0.0, 1.0));
        let pad = ((y1 - y0) * 0.05).max(1e-6);
        let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FAMILY, 16))
            .margin(10)
            .margin_right(28)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .label_style((FAMILY, 12))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        for (i, s) in self.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            if s.points.iter().any(|p| p.3 > p.2) {
                let band: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .map(|p| (p.0, p.3))
                    .chain(s.points.iter().rev().map(|p| (p.0, p.2)))
                    .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        band,
                        color.mix(0.18).filled(),
                    )))
                    .map_err(e)?;
            }
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().map(|p| (p.0, p.1)),
                    color.stroke_width(2),
                ))
                .map_err(e)?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
        }
        for (j, r) in self.refs.iter().enumerate() {
            let color = if j == 0 {
                RGBColor(0, 0, 0)
            } else {
                RGBColor(120, 120, 120)
            };
            let y = r.y;
            let dashes: Vec<PathElement<(f64, f64)>> = dash_segments(x0, x1, 40)
                .into_iter()
                .map(|(a, b)| PathElement::new(vec![(a, y), (b, y)], color.stroke_width(1)))
                .collect();
            chart
                .draw_series(dashes)
                .map_err(e)?
                .label(r.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(1))
                });
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        Ok(())
    }
}

/// Draws a chart's legend in the project's style.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .label_font((FAMILY, 12))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .position(position)
        .draw()
        .map_err(|e| e.to_string())
}

/// A short axis label: `25k`, `1.5M`, `0.25`, `30` (no trailing `.0`).
fn tick(v: f64) -> String {
    let trim = |x: f64| {
        let s = format!("{x:.2}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".to_string()
        } else {
            s.to_string()
        }
    };
    match v.abs() {
        a if a >= 1e6 => format!("{}M", trim(v / 1e6)),
        a if a >= 1e3 => format!("{}k", trim(v / 1e3)),
        _ => trim(v),
    }
}

fn dash_segments(x0: f64, x1: f64, n: usize) -> Vec<(f64, f64)> {
    let step = (x1 - x0) / n as f64;
    (0..n)
        .step_by(2)
        .map(|i| (x0 + step * i as f64, x0 + step * (i as f64 + 1.0)))
        .collect()
}

fn min_max(it: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    it.filter(|v| v.is_finite()).fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((a, b)) => Some((a.min(v), b.max(v))),
    })
}

/// A grouped bar chart: one group of bars per category, one bar per series in each group, each
/// bar labelled with its value.
#[derive(Clone, Debug)]
pub struct BarChart {
    /// The figure's title.
    pub title: String,
    /// Y-axis label.
    pub y_label: String,
    /// The categories along the x-axis.
    pub categories: Vec<String>,
    /// Legend label and one value per category (NaN: no bar).
    pub series: Vec<(String, Vec<f64>)>,
}

/// Draws a grouped bar chart into `<stem>.png` and `<stem>.svg`.
pub fn bars(stem: &Path, chart: &BarChart) -> Result<Vec<PathBuf>, PlotError> {
    let width = (160 * chart.categories.len() as u32).clamp(600, 1600);
    both(stem, (width, 560), chart)
}

impl Figure for BarChart {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let n = self.categories.len().max(1);
        let m = self.series.len().max(1);
        let values = self.series.iter().flat_map(|s| s.1.iter().copied());
        let (lo, hi) = min_max(values.filter(|v| v.is_finite())).unwrap_or((0.0, 1.0));
        // Bars start at 0; the headroom above 1 holds the legend.
        let (y0, y1) = (lo.min(0.0), hi.max(1.0) * 1.3);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FAMILY, 20))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), y0..y1)
            .map_err(e)?;
        let categories = &self.categories;
        let name = |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < categories.len() {
                categories[i as usize].clone()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&name)
            .y_label_formatter(&|v| tick(*v))
            .y_desc(&self.y_label)
            .label_style((FAMILY, 12))
            .light_line_style(RGBColor(240, 240, 240))
            .draw()
            .map_err(e)?;
        let width = 0.8 / m as f64;
        let value_style =
            TextStyle::from((FAMILY, 10).into_font()).pos(Pos::new(HPos::Center, VPos::Bottom));
        for (j, (label, vals)) in self.series.iter().enumerate() {
            let color = PALETTE[j % PALETTE.len()];
            let bars: Vec<(f64, f64)> = vals
                .iter()
                .enumerate()
                .filter(|(_, v)| v.is_finite())
                .map(|(i, &v)| (i as f64 - 0.4 + j as f64 * width, v))
                .collect();
            chart
                .draw_series(bars.iter().map(|&(x, v)| {
                    Rectangle::new([(x + 0.01, 0.0), (x + width - 0.01, v)], color.filled())
                }))
                .map_err(e)?
                .label(label.clone())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled())
                });
            chart
                .draw_series(bars.iter().map(|&(x, v)| {
                    Text::new(
                        format!("{v:.2}"),
                        (x + width / 2.0, v.max(0.0)),
                        value_style.clone(),
                    )
                }))
                .map_err(e)?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    }
}

/// A labelled group of 2-D points for a scatter plot.
#[derive(Clone, Debug)]
pub struct PointGroup {
    /// Legend label.
    pub label: String,
    /// The points.
    pub points: Vec<(f64, f64)>,
}

/// Draws a scatter plot of point groups into `<stem>.png` and `<stem>.svg`.
pub fn scatter(stem: &Path, title: &str, groups: &[PointGroup]) -> Result<Vec<PathBuf>, PlotError> {
    both(stem, (900, 720), &ScatterFig { title, groups })
}

struct ScatterFig<'a> {
    title: &'a str,
    groups: &'a [PointGroup],
}

impl Figure for ScatterFig<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let ScatterFig { title, groups } = *self;
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let (x0, x1) =
            min_max(groups.iter().flat_map(|g| g.points.iter().map(|p| p.0))).unwrap_or((0.0, 1.0));
        let (y0, y1) =
            min_max(groups.iter().flat_map(|g| g.points.iter().map(|p| p.1))).unwrap_or((0.0, 1.0));
        let (px, py) = (((x1 - x0) * 0.05).max(1e-6), ((y1 - y0) * 0.05).max(1e-6));
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FAMILY, 20))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(44)
            .build_cartesian_2d((x0 - px)..(x1 + px), (y0 - py)..(y1 + py))
            .map_err(e)?;
        chart
            .configure_mesh()
            .label_style((FAMILY, 12))
            .light_line_style(RGBColor(240, 240, 240))
            .draw()
            .map_err(e)?;
        for (i, g) in groups.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            chart
                .draw_series(
                    g.points
                        .iter()
                        .map(|&(x, y)| Circle::new((x, y), 3, color.mix(0.8).filled())),
                )
                .map_err(e)?
                .label(g.label.clone())
                .legend(move |(x, y)| Circle::new((x + 6, y), 4, color.filled()));
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn is_png(p: &Path) -> bool {
        std::fs::read(p)
            .map(|b| b.starts_with(&[0x89, b'P', b'N', b'G']))
            .unwrap_or(false)
    }

    #[test]
    fn ticks_are_short() {
        let cases = [
            (0.0, "0"),
            (-0.001, "0"),
            (0.25, "0.25"),
            (30.0, "30"),
            (35.5, "35.5"),
            (-2.0, "-2"),
            (10_000.0, "10k"),
            (12_500.0, "12.5k"),
            (100_000.0, "100k"),
            (1_500_000.0, "1.5M"),
        ];
        for (v, want) in cases {
            assert_eq!(tick(v), want, "tick({v})");
        }
    }

    #[test]
    fn writes_png_and_svg_with_text() {
        let dir = tempfile::tempdir().unwrap();
        let panel = GridPanel {
            title: "o3".into(),
            size: 3,
            values: (0..9).map(f64::from).collect(),
            arrows: Some(vec![0, 1, 2, 3, 0, 1, 2, 3, 0]),
            marks: Some(vec![
                Mark::Road,
                Mark::None,
                Mark::Hazard,
                Mark::None,
                Mark::None,
                Mark::None,
                Mark::None,
                Mark::None,
                Mark::None,
            ]),
            range: None,
        };
        let files = grid_panels(&dir.path().join("grid"), "test", &[panel], 1).unwrap();
        assert!(is_png(&files[0]));
        let svg = std::fs::read_to_string(&files[1]).unwrap();
        assert!(svg.contains("<svg") && svg.contains("o3"));
        let lp = LinePanel {
            title: "curve".into(),
            x_label: "steps".into(),
            y_label: "score".into(),
            series: vec![Series {
                label: "a".into(),
                points: vec![(0.0, 1.0, 0.5, 1.5), (10.0, 2.0, 1.5, 2.5)],
            }],
            refs: vec![RefLine {
                label: "optimum".into(),
                y: 3.0,
            }],
        };
        let files = line_panels(&dir.path().join("line"), "t", &[lp.clone(), lp], 2).unwrap();
        assert!(is_png(&files[0]));
        let files = scatter(
            &dir.path().join("sc"),
            "t",
            &[PointGroup {
                label: "g".into(),
                points: vec![(0.0, 0.0), (1.0, 1.0)],
            }],
        )
        .unwrap();
        assert!(is_png(&files[0]));
        // No temporary files are left behind.
        let leftovers: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains("tmp"))
            .collect();
        assert!(leftovers.is_empty());
    }
}
