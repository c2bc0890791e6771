//! `smqt sweep-plot RESULTS.parquet -o FIG.png --x AXIS [--y AXIS2] --metric M`: a study's
//! metric against one axis (the mean over the other axes and the samples, with the min–max
//! spread as a band) or two (a heatmap of the mean, each cell labelled). `--metric pass` plots
//! the pass rate (a pass/fail map for two axes: red 0 → green 1). A metric's mean is over the
//! completed runs only; grey cells had none. PNG or SVG, from the file name.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use smqt_sim::study::arrow_array::{
    Array, BooleanArray, Float64Array, Int64Array, RecordBatch, UInt64Array,
};

use crate::failure::Failure;
use crate::figure::{register_fonts, Format};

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
                .map(|f| f.name().clone())
                .collect();
            bail!(
                "no column `{name}` in the table; columns: {}",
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

/// Mean, min, max and count of the non-null values.
#[derive(Clone, Copy, Debug, Default)]
struct Stats {
    sum: f64,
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
            self.sum += v;
            self.n += 1;
        }
    }
    fn mean(&self) -> Option<f64> {
        (self.n > 0).then(|| self.sum / self.n as f64)
    }
}

/// Ordered key of an f64 (the table's values are finite).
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
    let (_, batches) = smqt_sim::study::read_parquet(o.results)
        .map_err(|e| Failure::input(format!("cannot read {}: {e}", o.results.display())))?;
    let xs = column(&batches, o.x).map_err(|e| Failure::input(format!("--x: {e:#}")))?;
    let ys = match o.y {
        Some(y) => Some(column(&batches, y).map_err(|e| Failure::input(format!("--y: {e:#}")))?),
        None => None,
    };
    let ms = column(&batches, o.metric).map_err(|e| Failure::input(format!("--metric: {e:#}")))?;
    if xs.is_empty() {
        return Err(Failure::input(format!("{}: no rows", o.results.display())));
    }
    register_fonts();
    let label = if o.metric == "pass" {
        "pass rate".to_owned()
    } else {
        o.metric.to_owned()
    };
    let data = Data {
        xs: &xs,
        ys: ys.as_deref(),
        ms: &ms,
        label: &label,
    };
    let size = (1000, 700);
    let r = match format {
        Format::Png => draw(
            BitMapBackend::new(o.output, size).into_drawing_area(),
            o,
            &data,
        ),
        Format::Svg => draw(
            SVGBackend::new(o.output, size).into_drawing_area(),
            o,
            &data,
        ),
    };
    r.map_err(|e| Failure::run(format!("{}: {e:#}", o.output.display())))?;
    if !quiet {
        crate::print::println(&format!("wrote {}", o.output.display()));
    }
    Ok(0)
}

/// The columns to draw.
struct Data<'a> {
    xs: &'a [Option<f64>],
    ys: Option<&'a [Option<f64>]>,
    ms: &'a [Option<f64>],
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
    match d.ys {
        None => line_with_spread(&root, o.x, d.label, d.xs, d.ms),
        Some(ys) => heatmap(
            &root,
            (o.x, o.y.unwrap_or("")),
            d.label,
            (d.xs, ys),
            d.ms,
            o.metric == "pass",
        ),
    }?;
    root.present().context("drawing the figure")?;
    Ok(())
}

fn line_with_spread<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    x_name: &str,
    label: &str,
    xs: &[Option<f64>],
    ms: &[Option<f64>],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut groups: BTreeMap<i64, (f64, Stats)> = BTreeMap::new();
    for (x, m) in xs.iter().zip(ms) {
        let Some(x) = *x else { continue };
        groups
            .entry(key(x))
            .or_insert((x, Stats::default()))
            .1
            .push(*m);
    }
    let pts: Vec<(f64, Stats)> = groups.into_values().collect();
    let have: Vec<&(f64, Stats)> = pts.iter().filter(|(_, s)| s.n > 0).collect();
    if have.is_empty() {
        bail!("no completed run has a value of `{label}`");
    }
    let (x0, x1) = (pts[0].0, pts[pts.len() - 1].0);
    let (x0, x1) = if x0 == x1 {
        (x0 - 0.5, x1 + 0.5)
    } else {
        (x0, x1)
    };
    let lo = have
        .iter()
        .map(|(_, s)| s.min)
        .fold(f64::INFINITY, f64::min);
    let hi = have
        .iter()
        .map(|(_, s)| s.max)
        .fold(f64::NEG_INFINITY, f64::max);
    let pad = ((hi - lo) * 0.05).max(1e-12);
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
        .build_cartesian_2d(x0..x1, (lo - pad)..(hi + pad))
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc(x_name)
        .y_desc(label)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    let blue = RGBColor(31, 119, 180);
    let mut band: Vec<(f64, f64)> = have.iter().map(|(x, s)| (*x, s.max)).collect();
    band.extend(have.iter().rev().map(|(x, s)| (*x, s.min)));
    chart
        .draw_series(std::iter::once(Polygon::new(band, blue.mix(0.2).filled())))
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .draw_series(LineSeries::new(
            have.iter().filter_map(|(x, s)| s.mean().map(|m| (*x, m))),
            blue.stroke_width(2),
        ))
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .draw_series(
            have.iter()
                .filter_map(|(x, s)| s.mean().map(|m| Circle::new((*x, m), 3, blue.filled()))),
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
    (xs, ys): (&[Option<f64>], &[Option<f64>]),
    ms: &[Option<f64>],
    pass_map: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut xv: BTreeMap<i64, f64> = BTreeMap::new();
    let mut yv: BTreeMap<i64, f64> = BTreeMap::new();
    let mut cells: BTreeMap<(i64, i64), Stats> = BTreeMap::new();
    for ((x, y), m) in xs.iter().zip(ys).zip(ms) {
        let (Some(x), Some(y)) = (*x, *y) else {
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
    let (lo, hi) = if pass_map {
        (0.0, 1.0)
    } else {
        let lo = means.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = means.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, if hi > lo { hi } else { lo + 1e-12 })
    };
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let (main, bar) = root.split_horizontally(880);
    let fmt = |v: f64| {
        if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e4) {
            format!("{v:.2e}")
        } else {
            format!("{:.4}", v)
                .trim_end_matches('0')
                .trim_end_matches('.')
                .to_owned()
        }
    };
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
            fmt(vals[i as usize])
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
                Some(m) => colour((m - lo) / (hi - lo), pass_map),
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
                let t = (m - lo) / (hi - lo);
                let ink = if pass_map || t > 0.6 { BLACK } else { WHITE };
                chart
                    .draw_series(std::iter::once(Text::new(
                        fmt(m),
                        (x + 0.15, y + 0.6),
                        ("sans-serif", 12).into_font().color(&ink),
                    )))
                    .map_err(|e| anyhow!("{e}"))?;
            }
        }
    }
    // colour bar
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(60)
        .margin_bottom(70)
        .margin_right(10)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(|e| anyhow!("{e}"))?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_formatter(&|v| fmt(*v))
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    let steps = 64;
    cb.draw_series((0..steps).map(|k| {
        let a = lo + (hi - lo) * k as f64 / steps as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / steps as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            colour(k as f64 / (steps - 1) as f64, pass_map).filled(),
        )
    }))
    .map_err(|e| anyhow!("{e}"))?;
    Ok(())
}
