//! `smqt sweep-plot RESULTS.parquet -o FIG.png --x AXIS [--y AXIS2] --metric M`: a study's
//! metric against one axis (the mean over the other axes and the samples, with the min–max
//! spread as a band) or two (a heatmap of the mean, each cell labelled). `--metric pass` plots
//! the pass rate (a pass/fail map for two axes: red 0 → green 1). A metric's mean is over the
//! completed runs only; grey cells had none. PNG or SVG, from the file name.
//!
//! **Any values.** A row whose plotted axis value is not finite (NaN, ±inf) is left out, and
//! said so on stderr; a non-finite metric value counts as no value. Means are running means
//! (finite for any finite values, ±1e308 included). A range plotters cannot lay ticks over —
//! wider than 1e100 in magnitude, narrower than 1e-100, or narrower than 1e-9 of its magnitude
//! (the tick step would be below one ulp: 1e16 to 1e16 + 4 once looped forever, as did ±1e308)
//! — is drawn in normalised coordinates 0..1 with the tick labels mapped back to the values
//! ([`Scale`]).
//!
//! **Output.** The figure is checked before the results are read (its folder present or
//! creatable and writable, not a folder itself), drawn in memory and written atomically by
//! [`crate::output::Output::write_all`] (a device written in place): every error names the path.

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use image::ImageEncoder;
use plotters::coord::Shift;
use plotters::prelude::*;
use smqt_sim::study::arrow_array::{
    Array, BooleanArray, Float64Array, Int64Array, RecordBatch, UInt64Array,
};

use crate::failure::Failure;
use crate::figure::{register_fonts, Format};
use crate::output::Output;

/// What to plot.
#[derive(Debug)]
pub struct SweepPlotOptions<'a> {
    /// The results (written by `smqt sweep` or `smqt.sweep`).
    pub results: &'a Path,
    /// The figure (`.png` or `.svg`).
    pub output: &'a Path,
    /// The horizontal axis's column.
    pub x: &'a str,
    /// The vertical axis's column (a heatmap).
    pub y: Option<&'a str>,
    /// The metric column, or `pass`.
    pub metric: &'a str,
}

/// Numeric values of a column (`None` = null); booleans are 0/1.
fn column(batches: &[RecordBatch], name: &str) -> Result<Vec<Option<f64>>> {
    let mut out = Vec::new();
    for b in batches {
        let Some(c) = b.column_by_name(name) else {
            let names: Vec<String> = b
                .schema()
                .fields()
                .iter()
                .map(|f| smqt_sim::show_path::text(f.name()).to_string())
                .collect();
            bail!(
                "no column `{}` in the table; columns: {}",
                smqt_sim::show_path::text(name),
                names.join(", ")
            );
        };
        let any = c.as_any();
        let get = |i: usize| -> Option<f64> {
            if c.is_null(i) {
                return None;
            }
            if let Some(a) = any.downcast_ref::<Float64Array>() {
                Some(a.value(i))
            } else if let Some(a) = any.downcast_ref::<Int64Array>() {
                Some(a.value(i) as f64)
            } else if let Some(a) = any.downcast_ref::<UInt64Array>() {
                Some(a.value(i) as f64)
            } else {
                any.downcast_ref::<BooleanArray>()
                    .map(|a| f64::from(u8::from(a.value(i))))
            }
        };
        let numeric = any.is::<Float64Array>()
            || any.is::<Int64Array>()
            || any.is::<UInt64Array>()
            || any.is::<BooleanArray>();
        if !numeric {
            bail!("column `{name}` is {}, not numbers", c.data_type());
        }
        out.extend((0..c.len()).map(get));
    }
    Ok(out)
}

/// Mean, min, max and count of the finite values.
#[derive(Clone, Copy, Debug, Default)]
struct Stats {
    mean: f64,
    min: f64,
    max: f64,
    n: usize,
    rows: usize,
}

impl Stats {
    fn push(&mut self, v: Option<f64>) {
        self.rows += 1;
        if let Some(v) = v.filter(|v| v.is_finite()) {
            if self.n == 0 {
                self.min = v;
                self.max = v;
            }
            self.min = self.min.min(v);
            self.max = self.max.max(v);
            self.n += 1;
            // running mean m_n = m_{n-1} (n-1)/n + v/n: a convex combination, finite for finite
            // values (a sum of two 1e308 overflows)
            let n = self.n as f64;
            self.mean = self.mean * ((n - 1.0) / n) + v / n;
        }
    }
    fn mean(&self) -> Option<f64> {
        (self.n > 0).then_some(self.mean)
    }
}

/// A plotted range `lo..hi` (with a padding of `pad` × its width on each side): in the values
/// themselves when plotters can lay ticks over them, else in normalised coordinates (`lo` at 0,
/// `hi` at 1) with the tick labels mapped back (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Scale {
    lo: f64,
    hi: f64,
    pad: f64,
    raw: bool,
}

impl Scale {
    /// Widest magnitude and narrowest width plotters' tick layout handles (see the module doc).
    const MAX_MAGNITUDE: f64 = 1e100;
    const MIN_WIDTH: f64 = 1e-100;
    /// Narrowest width relative to the magnitude: ten ticks a width apart must step by far more
    /// than one ulp (2.2e-16 relative).
    const MIN_RELATIVE_WIDTH: f64 = 1e-9;

    fn new(lo: f64, hi: f64, pad: f64) -> Self {
        let (mut a, mut b) = (lo, hi);
        if a == b {
            let d = if a.abs() > 1.0 { a.abs() * 0.01 } else { 0.5 };
            (a, b) = (a - d, b + d);
        }
        let p = (b - a) * pad;
        let (a, b) = (a - p, b + p);
        let width = b - a;
        let magnitude = a.abs().max(b.abs());
        let raw = width.is_finite()
            && width >= Self::MIN_WIDTH
            && magnitude <= Self::MAX_MAGNITUDE
            && width >= Self::MIN_RELATIVE_WIDTH * magnitude;
        if raw {
            Self {
                lo: a,
                hi: b,
                pad: 0.0,
                raw,
            }
        } else {
            Self { lo, hi, pad, raw }
        }
    }

    /// The chart's range, in coordinates.
    fn range(&self) -> Range<f64> {
        if self.raw {
            self.lo..self.hi
        } else {
            -self.pad..1.0 + self.pad
        }
    }

    /// Where `v` goes, in coordinates.
    fn coord(&self, v: f64) -> f64 {
        if self.raw {
            v
        } else {
            self.unit(v)
        }
    }

    /// `v`'s place in [lo, hi] as 0..1 (0.5 when lo = hi), computed without overflow.
    fn unit(&self, v: f64) -> f64 {
        let width = self.hi - self.lo;
        if width == 0.0 {
            0.5
        } else if width.is_finite() {
            (v - self.lo) / width
        } else {
            (v / 2.0 - self.lo / 2.0) / (self.hi / 2.0 - self.lo / 2.0)
        }
    }

    /// The value at coordinate `c`.
    fn value(&self, c: f64) -> f64 {
        if self.raw {
            c
        } else {
            self.lo * (1.0 - c) + self.hi * c
        }
    }
}

/// A tick or cell label: 4 decimals, or scientific notation outside [1e-3, 1e4).
fn label_of(v: f64) -> String {
    if v != 0.0 && v.is_finite() && (v.abs() < 1e-3 || v.abs() >= 1e4) {
        format!("{v:.2e}")
    } else {
        format!("{:.4}", v)
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_owned()
    }
}

/// The rows whose `xs` (and `ys`) are finite: (x, y, metric). Also the number left out.
type Points = Vec<(f64, Option<f64>, Option<f64>)>;
fn finite_points(
    xs: &[Option<f64>],
    ys: Option<&[Option<f64>]>,
    ms: &[Option<f64>],
) -> (Points, usize) {
    let mut out = Vec::with_capacity(xs.len());
    let mut left_out = 0;
    for (i, (x, m)) in xs.iter().zip(ms).enumerate() {
        let y = ys.map(|ys| ys.get(i).copied().flatten());
        let Some(x) = x.filter(|x| x.is_finite()) else {
            left_out += 1;
            continue;
        };
        match y {
            Some(Some(y)) if y.is_finite() => out.push((x, Some(y), *m)),
            Some(_) => left_out += 1,
            None => out.push((x, None, *m)),
        }
    }
    (out, left_out)
}

/// Ordered key of an f64 (the plotted values are finite).
fn key(v: f64) -> i64 {
    let b = v.to_bits() as i64;
    if b < 0 {
        b ^ i64::MAX
    } else {
        b
    }
}

/// Runs `smqt sweep-plot`.
pub fn sweep_plot(o: &SweepPlotOptions<'_>, quiet: bool) -> Result<u8, Failure> {
    let format = Format::from_path(o.output).map_err(|e| Failure::input(format!("{e:#}")))?;
    // an unwritable figure fails before the results are read; the prepared output is kept and
    // written (a FIFO's held handle stays open, so its reader sees no early end-of-file)
    let prepared = Output::prepare(o.output, "figure")?;
    let (_, batches) = smqt_sim::study::read_parquet(o.results).map_err(|e| {
        Failure::input(format!(
            "cannot read {}: {e}",
            smqt_sim::show_path::show(o.results)
        ))
    })?;
    let xs = column(&batches, o.x).map_err(|e| Failure::input(format!("--x: {e:#}")))?;
    let ys = match o.y {
        Some(y) => Some(column(&batches, y).map_err(|e| Failure::input(format!("--y: {e:#}")))?),
        None => None,
    };
    let ms = column(&batches, o.metric).map_err(|e| Failure::input(format!("--metric: {e:#}")))?;
    if xs.is_empty() {
        return Err(Failure::input(format!(
            "{}: no rows",
            smqt_sim::show_path::show(o.results)
        )));
    }
    let (points, left_out) = finite_points(&xs, ys.as_deref(), &ms);
    let axes = match o.y {
        Some(y) => format!("`{}` or `{y}`", o.x),
        None => format!("`{}`", o.x),
    };
    if points.is_empty() {
        return Err(Failure::input(format!(
            "{}: no row has a finite value of {axes} (NaN or infinite in all {} rows)",
            smqt_sim::show_path::show(o.results),
            xs.len()
        )));
    }
    if left_out > 0 && !quiet {
        crate::print::eprintln(&format!(
            "note: {left_out} of {} rows left out: their {axes} is NaN or infinite",
            xs.len()
        ));
    }
    register_fonts();
    let label = if o.metric == "pass" {
        "pass rate".to_owned()
    } else {
        o.metric.to_owned()
    };
    let data = Data {
        points: &points,
        label: &label,
    };
    let size = (1000u32, 700u32);
    let drawn = |e: anyhow::Error| {
        Failure::input(format!("{}: {e:#}", smqt_sim::show_path::show(o.output)))
    };
    let bytes = match format {
        Format::Png => {
            let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
            draw(
                BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area(),
                o,
                &data,
            )
            .map_err(drawn)?;
            let mut png = Vec::new();
            image::codecs::png::PngEncoder::new(&mut png)
                .write_image(&rgb, size.0, size.1, image::ColorType::Rgb8)
                .map_err(|e| {
                    Failure::run(format!(
                        "encoding {}: {e}",
                        smqt_sim::show_path::show(o.output)
                    ))
                })?;
            png
        }
        Format::Svg => {
            let mut svg = String::new();
            draw(
                SVGBackend::with_string(&mut svg, size).into_drawing_area(),
                o,
                &data,
            )
            .map_err(drawn)?;
            svg.into_bytes()
        }
    };
    prepared.write_all("figure", &bytes)?;
    if !quiet {
        crate::print::println(&format!("wrote {}", smqt_sim::show_path::show(o.output)));
    }
    Ok(0)
}

/// The rows to draw: (x, y, metric), x and y finite.
struct Data<'a> {
    points: &'a [(f64, Option<f64>, Option<f64>)],
    label: &'a str,
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    o: &SweepPlotOptions<'_>,
    d: &Data<'_>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    match o.y {
        None => line_with_spread(&root, o.x, d.label, d.points),
        Some(y) => heatmap(&root, (o.x, y), d.label, d.points, o.metric == "pass"),
    }?;
    root.present().context("drawing the figure")?;
    Ok(())
}

fn line_with_spread<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    x_name: &str,
    label: &str,
    points: &[(f64, Option<f64>, Option<f64>)],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut groups: BTreeMap<i64, (f64, Stats)> = BTreeMap::new();
    for (x, _, m) in points {
        groups
            .entry(key(*x))
            .or_insert((*x, Stats::default()))
            .1
            .push(*m);
    }
    let pts: Vec<(f64, Stats)> = groups.into_values().collect();
    let have: Vec<&(f64, Stats)> = pts.iter().filter(|(_, s)| s.n > 0).collect();
    let (Some(first), Some(last)) = (pts.first(), pts.last()) else {
        bail!("no row to plot");
    };
    if have.is_empty() {
        bail!("no completed run has a value of `{label}`");
    }
    let sx = Scale::new(first.0, last.0, 0.0);
    let lo = have
        .iter()
        .map(|(_, s)| s.min)
        .fold(f64::INFINITY, f64::min);
    let hi = have
        .iter()
        .map(|(_, s)| s.max)
        .fold(f64::NEG_INFINITY, f64::max);
    let sy = Scale::new(lo, hi, 0.05);
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let per = pts.iter().map(|(_, s)| s.rows).max().unwrap_or(0);
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("{label} vs {x_name} (mean; band: min-max over {per} rows per point)"),
            ("sans-serif", 22),
        )
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(sx.range(), sy.range())
        .map_err(|e| anyhow!("{e}"))?;
    let x_label = |c: &f64| label_of(sx.value(*c));
    let y_label = |c: &f64| label_of(sy.value(*c));
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x_name)
        .y_desc(label)
        .label_style(("sans-serif", 15));
    if !sx.raw {
        mesh.x_label_formatter(&x_label);
    }
    if !sy.raw {
        mesh.y_label_formatter(&y_label);
    }
    mesh.draw().map_err(|e| anyhow!("{e}"))?;
    let at = |x: f64, y: f64| (sx.coord(x), sy.coord(y));
    let blue = RGBColor(31, 119, 180);
    let mut band: Vec<(f64, f64)> = have.iter().map(|(x, s)| at(*x, s.max)).collect();
    band.extend(have.iter().rev().map(|(x, s)| at(*x, s.min)));
    chart
        .draw_series(std::iter::once(Polygon::new(band, blue.mix(0.2).filled())))
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .draw_series(LineSeries::new(
            have.iter().filter_map(|(x, s)| s.mean().map(|m| at(*x, m))),
            blue.stroke_width(2),
        ))
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .draw_series(
            have.iter()
                .filter_map(|(x, s)| s.mean().map(|m| Circle::new(at(*x, m), 3, blue.filled()))),
        )
        .map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// Viridis-like colour of `t` in [0, 1] (5 anchors, linear between).
fn colour(t: f64, pass_map: bool) -> RGBColor {
    let anchors: &[(u8, u8, u8)] = if pass_map {
        &[(214, 39, 40), (255, 221, 87), (44, 160, 44)]
    } else {
        &[
            (68, 1, 84),
            (59, 82, 139),
            (33, 145, 140),
            (94, 201, 98),
            (253, 231, 37),
        ]
    };
    let t = t.clamp(0.0, 1.0) * (anchors.len() - 1) as f64;
    let k = (t.floor() as usize).min(anchors.len() - 2);
    let f = t - k as f64;
    let lerp = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
    let (a, b) = (anchors[k], anchors[k + 1]);
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

fn heatmap<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x_name, y_name): (&str, &str),
    label: &str,
    points: &[(f64, Option<f64>, Option<f64>)],
    pass_map: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut xv: BTreeMap<i64, f64> = BTreeMap::new();
    let mut yv: BTreeMap<i64, f64> = BTreeMap::new();
    let mut cells: BTreeMap<(i64, i64), Stats> = BTreeMap::new();
    for (x, y, m) in points {
        let (x, Some(y)) = (*x, *y) else {
            continue;
        };
        xv.insert(key(x), x);
        yv.insert(key(y), y);
        cells.entry((key(x), key(y))).or_default().push(*m);
    }
    let xk: Vec<i64> = xv.keys().copied().collect();
    let yk: Vec<i64> = yv.keys().copied().collect();
    let means: Vec<f64> = cells.values().filter_map(Stats::mean).collect();
    if means.is_empty() {
        bail!("no completed run has a value of `{label}`");
    }
    let scale = if pass_map {
        Scale::new(0.0, 1.0, 0.0)
    } else {
        let lo = means.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = means.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Scale::new(lo, hi, 0.0)
    };
    // a mean's place in the colour map, 0..1
    let t_of = |m: f64| scale.unit(m);
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let (main, bar) = root.split_horizontally(880);
    let per = cells.values().map(|s| s.rows).max().unwrap_or(0);
    let mut chart = ChartBuilder::on(&main)
        .caption(
            format!("{label}: mean over {per} rows per cell (grey: no completed run)"),
            ("sans-serif", 20),
        )
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..xk.len() as f64, 0.0..yk.len() as f64)
        .map_err(|e| anyhow!("{e}"))?;
    let x_vals: Vec<f64> = xv.values().copied().collect();
    let y_vals: Vec<f64> = yv.values().copied().collect();
    let tick = |vals: &[f64], v: f64| -> String {
        let i = (v - 0.5).round();
        if (v - 0.5 - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < vals.len() {
            label_of(vals[i as usize])
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(x_name)
        .y_desc(y_name)
        .x_labels(2 * xk.len() + 1)
        .y_labels(2 * yk.len() + 1)
        .x_label_formatter(&|v| tick(&x_vals, *v))
        .y_label_formatter(&|v| tick(&y_vals, *v))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    let annotate = xk.len() <= 16 && yk.len() <= 24;
    for (i, kx) in xk.iter().enumerate() {
        for (j, ky) in yk.iter().enumerate() {
            let mean = cells.get(&(*kx, *ky)).and_then(Stats::mean);
            let fill = match mean {
                Some(m) => colour(t_of(m), pass_map),
                None => RGBColor(200, 200, 200),
            };
            let (x, y) = (i as f64, j as f64);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x, y), (x + 1.0, y + 1.0)],
                    fill.filled(),
                )))
                .map_err(|e| anyhow!("{e}"))?;
            if let (true, Some(m)) = (annotate, mean) {
                let ink = if pass_map || t_of(m) > 0.6 {
                    BLACK
                } else {
                    WHITE
                };
                chart
                    .draw_series(std::iter::once(Text::new(
                        label_of(m),
                        (x + 0.15, y + 0.6),
                        ("sans-serif", 12).into_font().color(&ink),
                    )))
                    .map_err(|e| anyhow!("{e}"))?;
            }
        }
    }
    // colour bar, in the scale's coordinates
    let range = scale.range();
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(60)
        .margin_bottom(70)
        .margin_right(10)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, range.clone())
        .map_err(|e| anyhow!("{e}"))?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_formatter(&|c| label_of(scale.value(*c)))
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    let steps = 64;
    let (c0, c1) = (range.start, range.end);
    cb.draw_series((0..steps).map(|k| {
        let a = c0 * (1.0 - k as f64 / steps as f64) + c1 * (k as f64 / steps as f64);
        let b = c0 * (1.0 - (k + 1) as f64 / steps as f64) + c1 * ((k + 1) as f64 / steps as f64);
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            colour(k as f64 / (steps - 1) as f64, pass_map).filled(),
        )
    }))
    .map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue #24: ±1e308, 1e16..1e16+4 and a subnormal width once looped forever in plotters'
    /// tick layout; such ranges are normalised, ordinary ones are not.
    #[test]
    fn ranges_plotters_cannot_tick_are_normalised() {
        for (lo, hi) in [
            (-1e308, 1e308),
            (-f64::MAX, f64::MAX),
            (1e16, 1e16 + 4.0),
            (0.0, 5e-324),
            (1e200, 1e200),
            (f64::MAX, f64::MAX),
        ] {
            let s = Scale::new(lo, hi, 0.05);
            assert!(!s.raw, "{lo} {hi}");
            let r = s.range();
            assert!(r.start.is_finite() && r.end.is_finite() && r.end - r.start >= 1.0);
            // the ends map to coordinates inside the range and back
            for v in [lo, hi] {
                let c = s.coord(v);
                assert!(
                    c.is_finite() && (r.start..=r.end).contains(&c),
                    "{v} -> {c}"
                );
            }
            assert!(s.value(0.0).is_finite() && s.value(1.0).is_finite());
        }
        for (lo, hi) in [
            (0.0, 0.025),
            (1.3, 7.9),
            (-5.0, 5.0),
            (3.0, 3.0),
            (1e-6, 2e-6),
        ] {
            let s = Scale::new(lo, hi, 0.05);
            assert!(s.raw, "{lo} {hi}");
            assert_eq!(s.coord(lo), lo);
        }
    }

    #[test]
    fn running_means_of_huge_values_are_finite() {
        let mut s = Stats::default();
        for v in [1e308, 1e308, -1e308, f64::INFINITY] {
            s.push(Some(v));
        }
        assert_eq!(s.n, 3);
        let m = s.mean().unwrap();
        assert!(m.is_finite() && (m - 1e308 / 3.0).abs() < 1e293, "{m}");
    }
}
