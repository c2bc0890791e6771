//! `smqt plot`: the paper's Figs. 5-7 style figures from a log — tool-tip position against the
//! reference, tracking errors, tool attitude, thrust magnitudes, cone margins and the external
//! tip force — as PNG or SVG.
//!
//! Fonts: the DejaVu Sans file shipped in `assets/` is embedded and registered with plotters'
//! `ab_glyph` backend, so no system font (fontconfig) is needed.

use std::path::Path;

use anyhow::{bail, Result};
use image::ImageEncoder;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use smqt_sim::record::{Frame, RunInfo};

use crate::failure::Failure;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Image format, from the output file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Portable Network Graphics (bitmap).
    Png,
    /// Scalable Vector Graphics.
    Svg,
}

impl Format {
    /// The format named by `path`'s extension (`.png` or `.svg`, any case).
    pub fn from_path(path: &Path) -> Result<Self> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref()
        {
            Some("png") => Ok(Format::Png),
            Some("svg") => Ok(Format::Svg),
            _ => bail!(
                "{}: unknown image format; the output name must end in .png or .svg",
                smqt_sim::show_path::show(path)
            ),
        }
    }
}

pub(crate) fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            // cannot fail for the embedded file (checked by the unit test below)
            let _ = plotters::style::register_font("sans-serif", style, FONT);
        }
    });
}

/// One curve: a label, a colour and (t, value) points.
struct Curve {
    label: String,
    color: RGBColor,
    dashed: bool,
    points: Vec<(f64, f64)>,
}

struct Panel {
    title: String,
    y_label: String,
    curves: Vec<Curve>,
    /// Horizontal lines (value, colour), e.g. 0 margin, thrust limit.
    hlines: Vec<(f64, RGBColor)>,
}

const AXIS: [RGBColor; 3] = [
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(31, 119, 180),
];
/// One colour per quadrotor (matplotlib's tab10 without red and grey): as many as the largest
/// supported size, so that no two quadrotors share a colour.
const QUAD: [RGBColor; smqt_sim::sizes::MAX_QUADS] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// ZYX Euler angles (roll, pitch, yaw) in degrees of a `[w, x, y, z]` body→world quaternion.
pub fn euler_deg(q: &[f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = *q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll.to_degrees(), pitch.to_degrees(), yaw.to_degrees()]
}

fn series(frames: &[Frame], f: impl Fn(&Frame) -> f64) -> Vec<(f64, f64)> {
    frames
        .iter()
        .map(|fr| (fr.t, f(fr)))
        .filter(|(_, v)| v.is_finite() && v.abs() < 1e12)
        .collect()
}

fn panels(frames: &[Frame], info: Option<&RunInfo>) -> Vec<Panel> {
    let n = frames.iter().map(|f| f.quads.len()).max().unwrap_or(0);
    let names = ["N", "E", "D"];
    let mut out = Vec::new();

    let mut tip = Panel {
        title: "Tool-tip position y (solid) and reference y_d (dashed)".into(),
        y_label: "m".into(),
        curves: Vec::new(),
        hlines: Vec::new(),
    };
    for k in 0..3 {
        tip.curves.push(Curve {
            label: format!("y_{}", names[k]),
            color: AXIS[k],
            dashed: false,
            points: series(frames, |f| f.tip_position_world[k]),
        });
        tip.curves.push(Curve {
            label: format!("y_d,{}", names[k]),
            color: AXIS[k],
            dashed: true,
            points: series(frames, |f| f.tip_ref_position_world[k]),
        });
    }
    out.push(tip);

    let mut err = Panel {
        title: "Tool-tip tracking error y - y_d".into(),
        y_label: "cm".into(),
        curves: Vec::new(),
        hlines: vec![(0.0, BLACK)],
    };
    for k in 0..3 {
        err.curves.push(Curve {
            label: format!("e_{}", names[k]),
            color: AXIS[k],
            dashed: false,
            points: series(frames, |f| 100.0 * f.tip_error_world[k]),
        });
    }
    err.curves.push(Curve {
        label: "|e|".into(),
        color: BLACK,
        dashed: false,
        points: series(frames, |f| 100.0 * f.tip_error_norm()),
    });
    out.push(err);

    let mut att = Panel {
        title: "Tool attitude (ZYX Euler; dashed: reference)".into(),
        y_label: "deg".into(),
        curves: Vec::new(),
        hlines: Vec::new(),
    };
    for (k, name) in ["roll", "pitch", "yaw"].iter().enumerate() {
        att.curves.push(Curve {
            label: (*name).into(),
            color: AXIS[k],
            dashed: false,
            points: series(frames, |f| euler_deg(&f.tool.attitude)[k]),
        });
        att.curves.push(Curve {
            label: format!("{name}_d"),
            color: AXIS[k],
            dashed: true,
            points: series(frames, |f| euler_deg(&f.ref_attitude)[k]),
        });
    }
    att.curves.push(Curve {
        label: "attitude error".into(),
        color: BLACK,
        dashed: false,
        points: series(frames, |f| f.attitude_error_angle.to_degrees()),
    });
    out.push(att);

    let mut thrust = Panel {
        title: "Thrust magnitudes lambda_i (dashed: commanded)".into(),
        y_label: "N".into(),
        curves: Vec::new(),
        hlines: Vec::new(),
    };
    for i in 0..n {
        let c = QUAD[i % QUAD.len()];
        thrust.curves.push(Curve {
            label: format!("lambda_{}", i + 1),
            color: c,
            dashed: false,
            points: series(frames, |f| f.quads.get(i).map_or(f64::NAN, |q| q.lambda)),
        });
        thrust.curves.push(Curve {
            label: format!("lambda_cmd,{}", i + 1),
            color: c,
            dashed: true,
            points: series(frames, |f| {
                f.quads.get(i).map_or(f64::NAN, |q| q.lambda_cmd)
            }),
        });
    }
    if let Some(info) = info {
        if let Some(a) = info.attachments.first() {
            thrust
                .hlines
                .push((4.0 * a.rotor_thrust_max, RGBColor(120, 120, 120)));
        }
    }
    out.push(thrust);

    let mut cone = Panel {
        title: "Joint-cone margins phi_i - swing_i".into(),
        y_label: "deg".into(),
        curves: Vec::new(),
        hlines: vec![(0.0, RED)],
    };
    for i in 0..n {
        cone.curves.push(Curve {
            label: format!("quad {}", i + 1),
            color: QUAD[i % QUAD.len()],
            dashed: false,
            points: series(frames, |f| {
                f.quads
                    .get(i)
                    .map_or(f64::NAN, |q| q.cone_margin.to_degrees())
            }),
        });
    }
    out.push(cone);

    let mut ext = Panel {
        title: "External tip force (solid) and wrench residual |B Gamma - w| (black)".into(),
        y_label: "N".into(),
        curves: Vec::new(),
        hlines: Vec::new(),
    };
    for k in 0..3 {
        ext.curves.push(Curve {
            label: format!("f_{}", names[k]),
            color: AXIS[k],
            dashed: false,
            points: series(frames, |f| f.tip_force_world[k]),
        });
    }
    ext.curves.push(Curve {
        label: "residual".into(),
        color: BLACK,
        dashed: false,
        points: series(frames, |f| {
            f.wrench_residual.iter().map(|x| x * x).sum::<f64>().sqrt()
        }),
    });
    out.push(ext);
    out
}

fn range(curves: &[Curve], hlines: &[(f64, RGBColor)]) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for c in curves {
        for (_, v) in &c.points {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
    }
    for (v, _) in hlines {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    // a flat signal still gets a readable axis (at least 1e-3 of its unit)
    let span = (hi - lo).max(1e-3);
    if hi - lo < 1e-3 {
        let mid = 0.5 * (hi + lo);
        return (mid - 0.6 * span, mid + 0.6 * span);
    }
    (lo - 0.08 * span, hi + 0.08 * span)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    t_end: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (lo, hi) = range(&panel.curves, &panel.hlines);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 17))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t_end.max(1e-3), lo..hi)
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(panel.y_label.as_str())
        .label_style(("sans-serif", 12))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    for (v, c) in &panel.hlines {
        chart
            .draw_series(LineSeries::new([(0.0, *v), (t_end, *v)], c.stroke_width(1)))
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    }
    for c in &panel.curves {
        if c.points.is_empty() {
            continue;
        }
        let style = c.color.stroke_width(if c.dashed { 1 } else { 2 });
        let s = if c.dashed {
            chart.draw_series(DashedLineSeries::new(c.points.iter().copied(), 6, 4, style))
        } else {
            chart.draw_series(LineSeries::new(c.points.iter().copied(), style))
        }
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        let color = c.color;
        if c.dashed {
            s.label(c.label.as_str()).legend(move |(x, y)| {
                DashedPathElement::new(vec![(x, y), (x + 16, y)], 4, 3, color.stroke_width(2))
            });
        } else {
            s.label(c.label.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
            });
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(RGBColor(180, 180, 180))
        .label_font(("sans-serif", 11))
        .draw()
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    frames: &[Frame],
    info: Option<&RunInfo>,
    title: &str,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    let t_end = frames.last().map_or(1.0, |f| f.t);
    let panels = panels(frames, info);
    let areas = root.split_evenly((3, 2));
    for (area, panel) in areas.iter().zip(&panels) {
        draw_panel(area, panel, t_end)?;
    }
    root.present().map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    Ok(())
}

/// Figure size in pixels (width, height).
pub const SIZE: (u32, u32) = (1500, 1200);

/// Draws `frames` to `out`, prepared by the caller (format from `path`'s extension). The figure
/// is drawn in memory and written through `out` ([`crate::output::Output::write_all`]): a
/// failed write (full disk, unwritable folder) names the cause and the path and leaves no
/// partial file under `path`.
pub fn plot(
    frames: &[Frame],
    info: Option<&RunInfo>,
    path: &Path,
    out: crate::output::Output,
) -> Result<(), Failure> {
    let bytes = render(frames, info, path)?;
    out.write_all("figure", &bytes)
}

/// The figure's bytes, PNG or SVG as `out`'s extension says.
fn render(frames: &[Frame], info: Option<&RunInfo>, out: &Path) -> Result<Vec<u8>, Failure> {
    let format = Format::from_path(out).map_err(|e| Failure::input(format!("{e:#}")))?;
    if frames.is_empty() {
        return Err(Failure::input(format!(
            "cannot plot {}: the log has no frames to plot",
            smqt_sim::show_path::show(out)
        )));
    }
    register_fonts();
    let title = match info {
        Some(i) => format!(
            "smqt {} — {} controller, {} allocator, {} plant",
            i.scenario_name, i.controller, i.allocator, i.engine
        ),
        None => "smqt run".to_owned(),
    };
    match format {
        Format::Png => {
            let (w, h) = SIZE;
            let mut rgb = vec![0u8; w as usize * h as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
                draw(root, frames, info, &title)?;
            }
            let mut png = Vec::new();
            image::codecs::png::PngEncoder::new(&mut png)
                .write_image(&rgb, w, h, image::ColorType::Rgb8)
                .map_err(|e| {
                    Failure::run(format!("encoding {}: {e}", smqt_sim::show_path::show(out)))
                })?;
            Ok(png)
        }
        Format::Svg => {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
                draw(root, frames, info, &title)?;
            }
            Ok(svg.into_bytes())
        }
    }
}

/// A PNG figure of `size` (width, height in pixels) drawn by `draw` on a white bitmap in memory,
/// fonts registered: the encoder shared by the figures that are PNG only (the force envelopes
/// of `smqt design --plot-dir`, [`crate::xy_figure`]). Errors are messages for the caller to
/// prefix with the file.
pub fn png_figure(
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>,
) -> Result<Vec<u8>> {
    register_fonts();
    let (w, h) = size;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
        draw(&root)?;
        root.present().map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&rgb, w, h, image::ColorType::Rgb8)
        .map_err(|e| anyhow::anyhow!("encoding the PNG: {e}"))?;
    Ok(png)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_font_is_valid() {
        assert!(plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok());
    }

    #[test]
    fn euler_of_identity_and_yaw() {
        assert_eq!(euler_deg(&[1.0, 0.0, 0.0, 0.0]), [0.0, 0.0, 0.0]);
        let h = (0.5f64).sqrt();
        let e = euler_deg(&[h, 0.0, 0.0, h]);
        assert!((e[2] - 90.0).abs() < 1e-9);
    }

    #[test]
    fn format_from_extension() {
        assert_eq!(Format::from_path(Path::new("a.PNG")).unwrap(), Format::Png);
        assert_eq!(Format::from_path(Path::new("a.svg")).unwrap(), Format::Svg);
        assert!(Format::from_path(Path::new("a.jpg")).is_err());
    }
}
