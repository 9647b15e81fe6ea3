//! Figures (SVG and PNG) drawn with plotters. Text in PNGs is rasterised from the bundled
//! DejaVu Sans (assets/fonts), so no system font is needed; SVGs name `sans-serif`.

use crate::error::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static INIT: Once = Once::new();

fn init_fonts() {
    INIT.call_once(|| {
        for style in [
            FontStyle::Normal,
            FontStyle::Bold,
            FontStyle::Italic,
            FontStyle::Oblique,
        ] {
            let _ = plotters::style::register_font("sans-serif", style, FONT);
        }
    });
}

/// Colours of successive series.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// One line of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    pub dashed: bool,
    pub markers: bool,
    /// Markers only, no line (a scatter).
    pub points_only: bool,
}

impl Series {
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Series {
            label: label.into(),
            points,
            color,
            dashed: false,
            markers: false,
            points_only: false,
        }
    }
    /// A scatter: markers, no line.
    pub fn points(label: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Series {
            points_only: true,
            markers: true,
            ..Series::line(label, points, color)
        }
    }
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
    pub fn with_markers(mut self) -> Self {
        self.markers = true;
        self
    }
}

/// One set of axes.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub log_x: bool,
    pub log_y: bool,
    /// x-intervals shaded grey (collisions).
    pub shaded: Vec<(f64, f64)>,
    /// Fixed y range (else from the data).
    pub y_range: Option<(f64, f64)>,
}

impl Panel {
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Default::default()
        }
    }
}

fn bounds(p: &Panel) -> ((f64, f64), (f64, f64)) {
    let pts = p
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|(x, y)| {
            x.is_finite() && y.is_finite() && (!p.log_x || *x > 0.0) && (!p.log_y || *y > 0.0)
        });
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in pts {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    if !x0.is_finite() {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    if let Some(r) = p.y_range {
        (y0, y1) = r;
    }
    let pad = |a: f64, b: f64, log: bool| {
        if log {
            (a / 1.3, b * 1.3)
        } else if b - a <= f64::EPSILON * a.abs().max(1e-300) {
            (a - 0.5 * a.abs().max(1e-12), b + 0.5 * b.abs().max(1e-12))
        } else {
            (a - 0.05 * (b - a), b + 0.05 * (b - a))
        }
    };
    (
        if x1 > x0 {
            (x0, x1)
        } else {
            pad(x0, x1, p.log_x)
        },
        pad(y0, y1, p.log_y),
    )
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
) -> std::result::Result<(), String> {
    let ((x0, x1), (y0, y1)) = bounds(p);
    let mut b = ChartBuilder::on(area);
    b.caption(&p.title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(70);
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(p.x_label.as_str())
                .y_desc(p.y_label.as_str())
                .label_style(("sans-serif", 12))
                .axis_desc_style(("sans-serif", 13))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(|e| e.to_string())?;
            for &(a, bb) in &p.shaded {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a.max(x0), y0), (bb.min(x1), y1)],
                        RGBColor(220, 220, 220).mix(0.6).filled(),
                    )))
                    .map_err(|e| e.to_string())?;
            }
            let mut any_label = false;
            for s in &p.series {
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .cloned()
                    .filter(|(x, y)| {
                        x.is_finite()
                            && y.is_finite()
                            && (!p.log_x || *x > 0.0)
                            && (!p.log_y || *y > 0.0)
                    })
                    .collect();
                let style = ShapeStyle {
                    color: s.color.to_rgba(),
                    filled: false,
                    stroke_width: 2,
                };
                let drawn = if s.points_only {
                    chart
                        .draw_series(
                            pts.iter()
                                .map(|&(x, y)| Circle::new((x, y), 3, s.color.mix(0.7).filled())),
                        )
                        .map_err(|e| e.to_string())?
                } else if s.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(pts.clone(), 6, 4, style))
                        .map_err(|e| e.to_string())?
                } else {
                    chart
                        .draw_series(LineSeries::new(pts.clone(), style))
                        .map_err(|e| e.to_string())?
                };
                if !s.label.is_empty() {
                    any_label = true;
                    let c = s.color;
                    drawn.label(s.label.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                    });
                }
                if s.markers && !s.points_only {
                    chart
                        .draw_series(
                            pts.iter()
                                .map(|&(x, y)| Circle::new((x, y), 2, s.color.filled())),
                        )
                        .map_err(|e| e.to_string())?;
                }
            }
            if any_label {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(RGBColor(180, 180, 180))
                    .label_font(("sans-serif", 12))
                    .position(SeriesLabelPosition::UpperRight)
                    .draw()
                    .map_err(|e| e.to_string())?;
            }
        }};
    }
    match (p.log_x, p.log_y) {
        (false, false) => body!(b
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?),
        (true, false) => body!(b
            .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
            .map_err(|e| e.to_string())?),
        (false, true) => body!(b
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
            .map_err(|e| e.to_string())?),
        (true, true) => body!(b
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(|e| e.to_string())?),
    }
    Ok(())
}

/// A σ(x, t) map with its colour bar.
#[derive(Debug, Clone)]
pub struct Heatmap {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// z[i][j] at (x[j], y[i]).
    pub z: Vec<Vec<f64>>,
}

fn colormap(v: f64) -> RGBColor {
    // diverging blue–white–red on [−1, 1]
    let v = v.clamp(-1.0, 1.0);
    let lerp = |a: u8, b: u8, t: f64| (a as f64 + (b as f64 - a as f64) * t) as u8;
    if v < 0.0 {
        let t = -v;
        RGBColor(lerp(255, 33, t), lerp(255, 102, t), lerp(255, 172, t))
    } else {
        RGBColor(lerp(255, 178, v), lerp(255, 24, v), lerp(255, 43, v))
    }
}

fn draw_heatmaps<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    maps: &[Heatmap],
    bar_label: &str,
) -> std::result::Result<(), String> {
    let zmax = maps
        .iter()
        .flat_map(|m| m.z.iter().flatten())
        .fold(0.0f64, |a, v| a.max(v.abs()))
        .max(1e-300);
    let (main, bar) = root.split_horizontally(root.dim_in_pixel().0.saturating_sub(110));
    let areas = main.split_evenly((1, maps.len().max(1)));
    for (m, area) in maps.iter().zip(&areas) {
        let (Some((&x0, &x1)), Some((&y0, &y1))) =
            (m.x.first().zip(m.x.last()), m.y.first().zip(m.y.last()))
        else {
            continue;
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&m.title, ("sans-serif", 15))
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(m.x_label.as_str())
            .y_desc(m.y_label.as_str())
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
        let mut cells = vec![];
        for i in 0..m.y.len().saturating_sub(1) {
            for j in 0..m.x.len().saturating_sub(1) {
                let v =
                    0.25 * (m.z[i][j] + m.z[i][j + 1] + m.z[i + 1][j] + m.z[i + 1][j + 1]) / zmax;
                cells.push(Rectangle::new(
                    [(m.x[j], m.y[i]), (m.x[j + 1], m.y[i + 1])],
                    colormap(v).filled(),
                ));
            }
        }
        chart.draw_series(cells).map_err(|e| e.to_string())?;
    }
    let mut cb = ChartBuilder::on(&bar)
        .margin(8)
        .margin_top(40)
        .margin_bottom(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, -zmax..zmax)
        .map_err(|e| e.to_string())?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(bar_label)
        .label_style(("sans-serif", 11))
        .draw()
        .map_err(|e| e.to_string())?;
    let n = 100;
    cb.draw_series((0..n).map(|k| {
        let a = -zmax + 2.0 * zmax * k as f64 / n as f64;
        let b = -zmax + 2.0 * zmax * (k + 1) as f64 / n as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            colormap(0.5 * (a + b) / zmax).filled(),
        )
    }))
    .map_err(|e| e.to_string())?;
    Ok(())
}

fn render(
    stem: &Path,
    size: (u32, u32),
    draw: impl Fn(&DrawingArea<SVGBackend, Shift>) -> std::result::Result<(), String>,
    draw_png: impl Fn(&DrawingArea<BitMapBackend, Shift>) -> std::result::Result<(), String>,
) -> Result<()> {
    init_fonts();
    let err = |e: String| Error::file(stem, format!("cannot draw figure: {e}"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        draw(&root).map_err(err)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    super::write_atomic(&stem.with_extension("svg"), svg.as_bytes())?;
    let tmp = stem.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        draw_png(&root).map_err(err)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    std::fs::rename(&tmp, stem.with_extension("png"))
        .map_err(|e| Error::file(stem, format!("cannot write figure: {e}")))
}

/// Panels on a grid of `cols` columns, written as `stem.svg` and `stem.png`.
pub fn panels(stem: &Path, ps: &[Panel], cols: usize, panel_size: (u32, u32)) -> Result<()> {
    let cols = cols.max(1);
    let rows = ps.len().div_ceil(cols);
    let size = (panel_size.0 * cols as u32, panel_size.1 * rows as u32);
    macro_rules! d {
        () => {
            |root| {
                let areas = root.split_evenly((rows, cols));
                for (p, a) in ps.iter().zip(&areas) {
                    draw_panel(a, p)?;
                }
                Ok(())
            }
        };
    }
    render(stem, size, d!(), d!())
}

/// Heat maps side by side with one colour bar, as `stem.svg` and `stem.png`.
pub fn heatmaps(
    stem: &Path,
    maps: &[Heatmap],
    bar_label: &str,
    panel_size: (u32, u32),
) -> Result<()> {
    let size = (panel_size.0 * maps.len() as u32 + 110, panel_size.1);
    render(
        stem,
        size,
        |r| draw_heatmaps(r, maps, bar_label),
        |r| draw_heatmaps(r, maps, bar_label),
    )
}
