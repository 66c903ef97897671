//! PNG figures for people (plotters drawing into an RGB buffer, our `png` encoder writing it).
//! Metrics never read these pixels; every plotted number is also in a CSV beside the figure.

use std::path::Path;
use std::sync::Once;

use anyhow::{Context, Result};
use plotters::prelude::*;

/// DejaVu Sans ships with the repository (`assets/fonts`, its licence beside it), so figures
/// have text on machines without system fonts.
static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // Registration only fails on a malformed font, and this one is fixed at build time.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One line of a chart.
pub struct Series<'a> {
    pub name: &'a str,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
}

/// A vertical marker (e.g. the selected epoch).
pub struct Marker<'a> {
    pub x: f64,
    pub label: &'a str,
}

pub const BLUE: RGBColor = RGBColor(31, 119, 180);
pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
pub const GREEN: RGBColor = RGBColor(44, 160, 44);
pub const RED: RGBColor = RGBColor(214, 39, 40);
pub const PURPLE: RGBColor = RGBColor(148, 103, 189);

pub const GREY: RGBColor = RGBColor(127, 127, 127);

/// The `k`-th of an endless sequence of distinct colours: hues a golden angle apart at fixed
/// saturation and lightness (for series beyond a fixed palette).
pub fn colour(k: usize) -> RGBColor {
    let h = (k as f64 * 137.507_764) % 360.0;
    let (s, l) = (0.65, 0.45);
    let c = (1.0 - (2.0 * l - 1.0f64).abs()) * s;
    let x = c * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = match (h / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    let to = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    RGBColor(to(r), to(g), to(b))
}

/// A line chart written as PNG to `path` (atomically; replaced only with `overwrite`).
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    marker: Option<Marker<'_>>,
    overwrite: bool,
) -> Result<()> {
    register_font();
    let (w, h) = (900u32, 560u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let all = series.iter().flat_map(|s| s.points.iter());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for &(x, y) in all {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let pad = ((y1 - y0) * 0.08).max(1e-9);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))?;
        chart.configure_mesh().x_desc(x_label).y_desc(y_label).label_style(("sans-serif", 14)).draw()?;
        for s in series {
            let c = s.color;
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))?
                .label(s.name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            chart.draw_series(s.points.iter().map(|&p| Circle::new(p, 2, c.filled())))?;
        }
        if let Some(m) = marker {
            let style = BLACK.mix(0.6).stroke_width(1);
            chart
                .draw_series(LineSeries::new(vec![(m.x, y0 - pad), (m.x, y1 + pad)], style))?
                .label(m.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
        root.present()?;
    }
    write_png(path, w, h, &buf, overwrite)
}

/// One value with its interval, for [`interval_panels`].
pub struct Estimate {
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
}

/// Side-by-side panels (one per group, e.g. phase), each with one point and 95% error bar per
/// item (e.g. method), on a shared log10 y axis.
pub fn interval_panels(
    path: &Path,
    title: &str,
    y_label: &str,
    groups: &[&str],
    items: &[(&str, RGBColor)],
    values: &[Vec<Estimate>],
    overwrite: bool,
) -> Result<()> {
    register_font();
    let (w, h) = (1400u32, 560u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, rest) = root.split_vertically(40);
        top.titled(title, ("sans-serif", 22))?;
        // The legend flows left to right and wraps, so any number of items stays legible.
        let item_width = |name: &str| 34 + 8 * name.chars().count() as i32;
        let mut rows = 1;
        let mut x = 0;
        for (name, _) in items {
            if x > 0 && x + item_width(name) > w as i32 - 16 {
                rows += 1;
                x = 0;
            }
            x += item_width(name);
        }
        let legend_height = 16 + 24 * rows as u32;
        let (body, legend) = rest.split_vertically(h - 40 - legend_height);
        let all = values.iter().flatten().flat_map(|e| [e.lo, e.hi]).filter(|v| *v > 0.0);
        let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in all {
            y0 = y0.min(v.log10());
            y1 = y1.max(v.log10());
        }
        let panels = body.split_evenly((1, groups.len()));
        for (g, panel) in panels.iter().enumerate() {
            let mut chart = ChartBuilder::on(panel)
                .caption(groups[g], ("sans-serif", 16))
                .margin(8)
                .x_label_area_size(10)
                .y_label_area_size(if g == 0 { 56 } else { 10 })
                .build_cartesian_2d(-0.5..(items.len() as f64 - 0.5), (y0 - 0.1)..(y1 + 0.1))?;
            let mut mesh = chart.configure_mesh();
            mesh.disable_x_mesh().x_labels(0).label_style(("sans-serif", 12));
            if g == 0 {
                mesh.y_desc(y_label);
            } else {
                mesh.y_labels(0);
            }
            mesh.draw()?;
            for (k, ((_, color), e)) in items.iter().zip(&values[g]).enumerate() {
                let x = k as f64;
                let c = *color;
                chart.draw_series(std::iter::once(ErrorBar::new_vertical(
                    x,
                    e.lo.max(1e-300).log10(),
                    e.mean.log10(),
                    e.hi.log10(),
                    c.filled(),
                    10,
                )))?;
                chart.draw_series(std::iter::once(Circle::new((x, e.mean.log10()), 4, c.filled())))?;
            }
        }
        let (mut x, mut y) = (8, 10);
        for (name, color) in items {
            if x > 8 && x + item_width(name) > w as i32 - 16 {
                x = 8;
                y += 24;
            }
            legend.draw(&Circle::new((x + 6, y + 8), 6, color.filled()))?;
            legend.draw(&Text::new(name.to_string(), (x + 18, y), ("sans-serif", 14)))?;
            x += item_width(name);
        }
        root.present()?;
    }
    write_png(path, w, h, &buf, overwrite)
}

fn write_png(path: &Path, w: u32, h: u32, rgb: &[u8], overwrite: bool) -> Result<()> {
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.write_header()?.write_image_data(rgb)?;
    }
    datagen::tensorfile::write_atomic(path, &png_bytes, overwrite)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// A grid of image tiles (all the same size) with a title, a label above each column and one
/// left of each row: what a contact sheet of estimates needs to be read without its caption.
pub fn labelled_sheet(
    path: &Path,
    title: &str,
    column_labels: &[String],
    row_labels: &[String],
    tiles: &[datagen::image::Image],
) -> Result<()> {
    register_font();
    let (cols, rows) = (column_labels.len(), row_labels.len());
    anyhow::ensure!(
        cols * rows == tiles.len() && !tiles.is_empty(),
        "{} tiles for a {rows} x {cols} sheet",
        tiles.len()
    );
    let (tw, th) = (tiles[0].width, tiles[0].height);
    anyhow::ensure!(tiles.iter().all(|t| t.width == tw && t.height == th), "tiles differ in size");
    let gap = 4usize;
    let left = 12 + 8 * row_labels.iter().map(|l| l.chars().count()).max().unwrap_or(0).min(40);
    // Column labels may have several lines ('\n'); 17 px each below the title.
    let label_lines = column_labels.iter().map(|l| l.lines().count()).max().unwrap_or(1);
    let top = 40 + 17 * label_lines + 4;
    let w = (left + cols * (tw + gap) + gap).max(12 + 9 * title.chars().count()) as u32;
    let h = (top + rows * (th + gap) + gap) as u32;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    for (k, t) in tiles.iter().enumerate() {
        let (x0, y0) = (left + gap + (k % cols) * (tw + gap), top + gap + (k / cols) * (th + gap));
        for y in 0..th {
            let dst = ((y0 + y) * w as usize + x0) * 3;
            buf[dst..dst + tw * 3].copy_from_slice(&t.rgb[y * tw * 3..(y + 1) * tw * 3]);
        }
    }
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let font = |size: u32| ("sans-serif", size).into_font().color(&BLACK);
        root.draw(&Text::new(title.to_string(), (12, 10), font(20)))?;
        for (c, l) in column_labels.iter().enumerate() {
            for (k, line) in l.lines().enumerate() {
                root.draw(&Text::new(
                    line.to_string(),
                    ((left + gap + c * (tw + gap)) as i32, 40 + 17 * k as i32),
                    font(15),
                ))?;
            }
        }
        for (r, l) in row_labels.iter().enumerate() {
            let y = top + gap + r * (th + gap) + th / 2 - 8;
            root.draw(&Text::new(l.clone(), (8, y as i32), font(15)))?;
        }
        root.present()?;
    }
    write_png(path, w, h, &buf, true)
}
