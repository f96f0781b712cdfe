//! Pictures of a convergence experiment, drawn with plotters: the log–log plot of relMSE
//! against time (one line per integrator, its min–max band over runs shaded), as PNG and SVG,
//! and the contact sheet PNG (one row per integrator, one column per chosen time point; linear
//! RGB × 2^exposure, clamped, sRGB-encoded; tiles box-downsized to at most `tile_width` pixels).
//!
//! Text needs a TrueType font: the first of `$PATHSPACE_FONT` and a few usual system paths
//! (DejaVu Sans, Liberation Sans, Arial) is registered at run time. Without one the pictures
//! are drawn without text and the caller is told so.

use super::metrics::Metric;
use super::report::{aggregate, PointStats};
use super::{output_err, ConvergeError, Results};
use crate::film::output::linear_to_srgb;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Registers a system font for plotters once; returns whether text can be drawn.
pub fn font_available() -> bool {
    static FONT: OnceLock<bool> = OnceLock::new();
    *FONT.get_or_init(|| {
        let env = std::env::var("PATHSPACE_FONT").ok();
        for path in env
            .iter()
            .map(|s| s.as_str())
            .chain(FONT_CANDIDATES.iter().copied())
        {
            if let Ok(bytes) = std::fs::read(path) {
                // plotters keeps fonts for the whole process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// A number with at most three significant digits and no trailing zeros.
fn short(v: f64) -> String {
    let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

type PlotResult = Result<(), Box<dyn std::error::Error>>;

fn series_color(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

/// (seconds, mean, min, max) of a plotted point.
type PlotPoint = (f64, f64, f64, f64);
/// An integrator's name and its points.
type Curve = (String, Vec<PlotPoint>);

/// The plottable points of a curve.
fn plot_points(pts: &[PointStats], m: Metric) -> Vec<PlotPoint> {
    pts.iter()
        .filter_map(|p| {
            let b = p.band(m);
            (b.mean > 0.0 && b.min > 0.0 && b.mean.is_finite() && p.seconds > 0.0)
                .then_some((p.seconds, b.mean, b.min, b.max))
        })
        .collect()
}

fn draw_error_plot<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    curves: &[Curve],
    title: &str,
    text: bool,
) -> PlotResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let all = curves.iter().flat_map(|c| c.1.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for &(t, _, lo, hi) in all {
        x0 = x0.min(t);
        x1 = x1.max(t);
        y0 = y0.min(lo);
        y1 = y1.max(hi);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        root.present()?;
        return Ok(());
    }
    // Some room around the data, in log space.
    let (x0, x1) = (x0 / 1.3, x1 * 1.3);
    let (y0, y1) = (y0 / 1.5, y1 * 1.5);
    let mut builder = ChartBuilder::on(&root);
    builder.margin(12);
    if text {
        builder
            .caption(title, ("sans-serif", 20))
            .x_label_area_size(40)
            .y_label_area_size(70);
    }
    let mut chart = builder.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
    if text {
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc("relMSE")
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .x_label_formatter(&|v| short(*v))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
    }
    for (i, (name, pts)) in curves.iter().enumerate() {
        let color = series_color(i);
        let band: Vec<(f64, f64)> = pts
            .iter()
            .map(|p| (p.0, p.3))
            .chain(pts.iter().rev().map(|p| (p.0, p.2)))
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.18))))?;
        let line = chart.draw_series(LineSeries::new(
            pts.iter().map(|p| (p.0, p.1)),
            color.stroke_width(2),
        ))?;
        if text {
            line.label(name.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        }
        chart.draw_series(
            pts.iter()
                .map(|p| Circle::new((p.0, p.1), 3, color.filled())),
        )?;
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// Writes the error plot as `png` and `svg` (800×560). Returns false if drawn without text.
pub fn write_error_plot(
    png: &Path,
    svg: &Path,
    results: &Results,
    title: &str,
) -> Result<bool, ConvergeError> {
    let text = font_available();
    let curves: Vec<Curve> = results
        .integrators
        .iter()
        .map(|r| {
            let pts = aggregate(r, &results.time_points);
            (r.name.clone(), plot_points(&pts, Metric::RelMse))
        })
        .collect();
    let (w, h) = (800u32, 560u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw_error_plot(root, &curves, title, text).map_err(|e| output_err(png, e))?;
    }
    write_rgb8_png(png, w, h, &buf)?;
    {
        let root = SVGBackend::new(svg, (w, h)).into_drawing_area();
        draw_error_plot(root, &curves, title, text).map_err(|e| output_err(svg, e))?;
    }
    Ok(text)
}

/// Box-downsizes a linear image by an integer factor (partial blocks at the edges averaged
/// over the pixels they hold).
fn downsize(px: &[crate::math::Rgb], w: u32, h: u32, f: u32) -> (u32, u32, Vec<crate::math::Rgb>) {
    let (ow, oh) = (w.div_ceil(f), h.div_ceil(f));
    let mut out = vec![crate::math::Rgb::ZERO; (ow * oh) as usize];
    for oy in 0..oh {
        for ox in 0..ow {
            let mut s = crate::math::Rgb::ZERO;
            let mut n = 0.0;
            for y in oy * f..((oy + 1) * f).min(h) {
                for x in ox * f..((ox + 1) * f).min(w) {
                    s += px[(y * w + x) as usize];
                    n += 1.0;
                }
            }
            out[(oy * ow + ox) as usize] = s / n;
        }
    }
    (ow, oh, out)
}

/// Writes the contact sheet. Returns false if drawn without text.
pub fn write_contact_sheet(
    path: &Path,
    results: &Results,
    exposure: f32,
    tile_width: u32,
) -> Result<bool, ConvergeError> {
    let text = font_available();
    let f = results.width.div_ceil(tile_width.max(1)).max(1);
    let (tw, th) = (results.width.div_ceil(f), results.height.div_ceil(f));
    let cols = results
        .integrators
        .iter()
        .map(|r| r.contact.len())
        .max()
        .unwrap_or(0)
        .max(1) as u32;
    let rows = results.integrators.len().max(1) as u32;
    let (gap, label_w, header_h) = (4u32, if text { 100 } else { 0 }, if text { 22 } else { 0 });
    let w = label_w + cols * (tw + gap) + gap;
    let h = header_h + rows * (th + gap) + gap;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let scale = 2f32.powf(exposure);
    for (ri, rec) in results.integrators.iter().enumerate() {
        for (ci, c) in rec.contact.iter().enumerate() {
            let (_, _, small) = downsize(&c.pixels, results.width, results.height, f);
            let ox = label_w + gap + ci as u32 * (tw + gap);
            let oy = header_h + gap + ri as u32 * (th + gap);
            for y in 0..th {
                for x in 0..tw {
                    let p = small[(y * tw + x) as usize] * scale;
                    let o = (((oy + y) * w + ox + x) * 3) as usize;
                    for k in 0..3 {
                        let v = if p[k].is_finite() {
                            linear_to_srgb(p[k].clamp(0.0, 1.0))
                        } else {
                            0.0
                        };
                        buf[o + k] = (v * 255.0 + 0.5) as u8;
                    }
                }
            }
        }
    }
    if text {
        let mut labels = || -> PlotResult {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            let style = ("sans-serif", 14).into_font().color(&BLACK);
            for (ri, rec) in results.integrators.iter().enumerate() {
                let y = (header_h + gap + ri as u32 * (th + gap) + th / 2) as i32;
                root.draw_text(&rec.name, &style, (6, y - 7))?;
                if ri == 0 {
                    for (ci, c) in rec.contact.iter().enumerate() {
                        let x = (label_w + gap + ci as u32 * (tw + gap)) as i32;
                        let t = results.time_points[c.point];
                        root.draw_text(&format!("{} s", short(t)), &style, (x + 2, 4))?;
                    }
                }
            }
            root.present()?;
            Ok(())
        };
        labels().map_err(|e| output_err(path, e))?;
    }
    write_rgb8_png(path, w, h, &buf)?;
    Ok(text)
}

fn write_rgb8_png(path: &Path, w: u32, h: u32, rgb: &[u8]) -> Result<(), ConvergeError> {
    let file = std::fs::File::create(path).map_err(|e| output_err(path, e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(|e| output_err(path, e))?;
    writer
        .write_image_data(rgb)
        .map_err(|e| output_err(path, e))?;
    writer.finish().map_err(|e| output_err(path, e))
}
