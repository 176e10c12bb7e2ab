//! PNG line plots (plotters, bitmap backend, the bundled DejaVu Sans font), written
//! atomically: to a temporary file next to the target, then renamed.

use anyhow::{Context, Result};
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
        // A failure leaves text unrendered but the plot intact; the font is bundled and valid.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// One line of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// `(x, y)` points.
    pub points: Vec<(f64, f64)>,
    /// Dashed reference line instead of a solid one.
    pub dashed: bool,
}

/// One chart of a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Chart title.
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// Y-axis label.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// The same scale on both axes (a path in the ground plane).
    pub equal_axes: bool,
}

/// Distinct colours for up to eight series, then they repeat.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(60, 60, 60),
];

fn bounds(panel: &Panel) -> (f64, f64, f64, f64) {
    let mut b = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for s in &panel.series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                b = (b.0.min(x), b.1.max(x), b.2.min(y), b.3.max(y));
            }
        }
    }
    if !b.0.is_finite() {
        return (0.0, 1.0, -1.0, 1.0);
    }
    if panel.equal_axes {
        // A square box about the data's centre (the figure's panels are drawn square).
        let half = 0.55 * (b.1 - b.0).max(b.3 - b.2).max(1e-6);
        let (cx, cy) = (0.5 * (b.0 + b.1), 0.5 * (b.2 + b.3));
        return (cx - half, cx + half, cy - half, cy + half);
    }
    let pad = ((b.3 - b.2) * 0.05).max(1e-6);
    (b.0, b.1.max(b.0 + 1e-9), b.2 - pad, b.3 + pad)
}

/// Draws `panels` in a grid of `columns` columns into the PNG `path` (`width` x `height`).
pub fn write_figure(
    path: &Path,
    title: &str,
    panels: &[Panel],
    columns: usize,
    size: (u32, u32),
) -> Result<()> {
    write_png(path, title, size, |root| {
        let rows = panels.len().div_ceil(columns.max(1));
        let areas = root.split_evenly((rows.max(1), columns.max(1)));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            draw_panel(area, panel)?;
        }
        Ok(())
    })
}

/// A chart on `area` with the project's captions, label areas and light grid, over the
/// given ranges.
fn line_chart<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
) -> Result<
    ChartContext<
        'a,
        BitMapBackend<'b>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(52)
        .build_cartesian_2d(x, y)
        .context("building chart")?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 12))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .context("drawing axes")?;
    Ok(chart)
}

fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    panel: &Panel,
) -> Result<()> {
    let (x0, x1, y0, y1) = bounds(panel);
    let mut chart = line_chart(
        area,
        &panel.title,
        &panel.x_label,
        &panel.y_label,
        x0..x1,
        y0..y1,
    )?;
    for (i, s) in panel.series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let style = ShapeStyle::from(&color).stroke_width(if s.dashed { 1 } else { 2 });
        let points = s
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite());
        if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(points, 6, 4, style))
                .context("drawing series")?
                .label(&s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
        } else {
            chart
                .draw_series(LineSeries::new(points, style))
                .context("drawing series")?
                .label(&s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .context("drawing legend")?;
    Ok(())
}

/// One heatmap: a value per (x, y) cell, `None` for no value; `lost` cells are marked.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatPanel {
    /// Chart title.
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// Y-axis label.
    pub y_label: String,
    /// Column labels (x values).
    pub xs: Vec<String>,
    /// Row labels (y values).
    pub ys: Vec<String>,
    /// `values[row][col]`.
    pub values: Vec<Vec<Option<f64>>>,
    /// `lost[row][col]`: a run of the cell lost control.
    pub lost: Vec<Vec<bool>>,
    /// The value the colour scale saturates at.
    pub max_value: f64,
}

/// One line with its spread: `(x, mean, low, high)` points.
#[derive(Debug, Clone, PartialEq)]
pub struct SpreadLine {
    /// Legend label.
    pub label: String,
    /// `(x, mean, low, high)`.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// A chart of lines with error bars.
#[derive(Debug, Clone, PartialEq)]
pub struct SpreadPanel {
    /// Chart title.
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// Y-axis label.
    pub y_label: String,
    /// The lines.
    pub lines: Vec<SpreadLine>,
}

/// A titled white PNG of `size` at `path`, drawn by `draw`, written atomically (to a
/// temporary file next to it, then renamed).
fn write_png(
    path: &Path,
    title: &str,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> Result<()>,
) -> Result<()> {
    register_font();
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let tmp = path.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).context("drawing")?;
        let root = root
            .titled(title, ("sans-serif", 22))
            .context("drawing title")?;
        draw(&root)?;
        root.present().context("encoding PNG")?;
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

/// Heatmaps in a grid of `columns`, each cell coloured white to red up to its panel's
/// `max_value` and labelled with its value; cells that lost control are dark and say so.
pub fn write_heatmaps(
    path: &Path,
    title: &str,
    panels: &[HeatPanel],
    columns: usize,
    size: (u32, u32),
) -> Result<()> {
    write_png(path, title, size, |root| {
        let rows = panels.len().div_ceil(columns.max(1));
        let areas = root.split_evenly((rows.max(1), columns.max(1)));
        for (p, area) in panels.iter().zip(areas.iter()) {
            let (nx, ny) = (p.xs.len().max(1), p.ys.len().max(1));
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, ("sans-serif", 16))
                .margin(8)
                .x_label_area_size(32)
                .y_label_area_size(52)
                .build_cartesian_2d(-0.5..nx as f64 - 0.5, -0.5..ny as f64 - 0.5)
                .context("building chart")?;
            let label = |labels: &[String], v: f64| {
                let i = v.round();
                if (v - i).abs() < 1e-6 && i >= 0.0 {
                    labels.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            };
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc(&p.x_label)
                .y_desc(&p.y_label)
                .x_labels(nx)
                .y_labels(ny)
                .x_label_formatter(&|v| label(&p.xs, *v))
                .y_label_formatter(&|v| label(&p.ys, *v))
                .label_style(("sans-serif", 12))
                .draw()
                .context("drawing axes")?;
            for (r, row) in p.values.iter().enumerate() {
                for (c, v) in row.iter().enumerate() {
                    let lost = p
                        .lost
                        .get(r)
                        .and_then(|l| l.get(c))
                        .copied()
                        .unwrap_or(false);
                    let (fill, text) = match (lost, v) {
                        (true, _) => (RGBColor(40, 40, 40), "LOST".to_string()),
                        (false, Some(v)) => {
                            let f = (v / p.max_value.max(1e-12)).clamp(0.0, 1.0);
                            let g = (255.0 * (1.0 - 0.85 * f)) as u8;
                            (RGBColor(255, g, g), format!("{v:.2}"))
                        }
                        (false, None) => (RGBColor(220, 220, 220), "-".to_string()),
                    };
                    let (x, y) = (c as f64, r as f64);
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                            fill.filled(),
                        )))
                        .context("drawing cell")?;
                    let colour = if lost { WHITE } else { BLACK };
                    chart
                        .draw_series(std::iter::once(Text::new(
                            text,
                            (x - 0.2, y + 0.1),
                            ("sans-serif", 13).into_font().color(&colour),
                        )))
                        .context("drawing label")?;
                }
            }
        }
        Ok(())
    })
}

/// Lines with vertical error bars (their spread), one panel per entry, `columns` wide.
pub fn write_spread_curves(
    path: &Path,
    title: &str,
    panels: &[SpreadPanel],
    columns: usize,
    size: (u32, u32),
) -> Result<()> {
    write_png(path, title, size, |root| {
        let rows = panels.len().div_ceil(columns.max(1));
        let areas = root.split_evenly((rows.max(1), columns.max(1)));
        for (p, area) in panels.iter().zip(areas.iter()) {
            let pts = p.lines.iter().flat_map(|l| l.points.iter());
            let (mut x0, mut x1, mut y0, mut y1) =
                (f64::INFINITY, f64::NEG_INFINITY, 0.0_f64, f64::NEG_INFINITY);
            for &(x, _, lo, hi) in
                pts.filter(|q| q.0.is_finite() && q.2.is_finite() && q.3.is_finite())
            {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(lo);
                y1 = y1.max(hi);
            }
            if !x0.is_finite() {
                (x0, x1, y1) = (0.0, 1.0, 1.0);
            }
            let pad_x = ((x1 - x0) * 0.05).max(1e-6);
            let pad_y = ((y1 - y0) * 0.05).max(1e-6);
            let mut chart = line_chart(
                area,
                &p.title,
                &p.x_label,
                &p.y_label,
                x0 - pad_x..x1 + pad_x,
                y0..y1 + pad_y,
            )?;
            for (i, l) in p.lines.iter().enumerate() {
                let colour = PALETTE[i % PALETTE.len()];
                let style = ShapeStyle::from(&colour).stroke_width(2);
                let finite: Vec<(f64, f64, f64, f64)> = l
                    .points
                    .iter()
                    .copied()
                    .filter(|q| q.0.is_finite() && q.1.is_finite())
                    .collect();
                chart
                    .draw_series(LineSeries::new(finite.iter().map(|q| (q.0, q.1)), style))
                    .context("drawing line")?
                    .label(&l.label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
                chart
                    .draw_series(
                        finite.iter().map(|q| {
                            ErrorBar::new_vertical(q.0, q.2, q.1, q.3, colour.filled(), 6)
                        }),
                    )
                    .context("drawing spread")?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .context("drawing legend")?;
        }
        Ok(())
    })
}
