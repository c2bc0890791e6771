//! A generic x–y figure: series of points and lines with a legend, and points marked with a
//! label — e.g. a Pareto front (every design as a point, the non-dominated ones as a line, the
//! chosen one marked). PNG, in the style of the other figures ([`crate::figure`]: the embedded
//! DejaVu Sans, white background, light grid, tab10 colours).
//!
//! Points that are not finite are left out (a series with none is drawn empty); the axes span
//! the finite points of every series and mark with 5 % padding. Axes are linear.
//!
//! ```ignore
//! let fig = XyFigure {
//!     title: "Pareto front".into(),
//!     x_label: "guaranteed tip force (N)".into(),
//!     y_label: "closure margin s*".into(),
//!     series: vec![Series::points("designs", GREY, all), Series::line("front", BLUE, front)],
//!     marked: vec![Marked { label: "chosen".into(), point: best }],
//! };
//! let png = xy_figure::render_png(&fig, xy_figure::SIZE)?;
//! ```

use anyhow::{anyhow, bail, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Default figure size in pixels (width, height).
pub const SIZE: (u32, u32) = (1000, 700);

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// A filled circle at each point (radius 4 px).
    Points,
    /// A line through the points in their order (2 px).
    Line,
    /// Both.
    LinePoints,
}

/// One series: its legend label (empty: not in the legend), colour, style and (x, y) points.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text; empty for none.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Points, a line, or both.
    pub style: Style,
    /// The points, in the data's units.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A scatter series.
    pub fn points(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            color,
            style: Style::Points,
            points,
        }
    }

    /// A line series.
    pub fn line(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            color,
            style: Style::Line,
            points,
        }
    }
}

/// A point to single out: a ring of [`MARK`] with its label beside it.
#[derive(Clone, Debug)]
pub struct Marked {
    /// Text beside the ring.
    pub label: String,
    /// Where, in the data's units.
    pub point: (f64, f64),
}

/// Colour of the marked points' rings (matplotlib's tab10 red).
pub const MARK: RGBColor = RGBColor(214, 39, 40);

/// A figure: title, axis labels (with units), series and marked points.
#[derive(Clone, Debug)]
pub struct XyFigure {
    /// Caption above the plot.
    pub title: String,
    /// Horizontal axis label (say the unit).
    pub x_label: String,
    /// Vertical axis label (say the unit).
    pub y_label: String,
    /// The series, drawn in order (later ones on top).
    pub series: Vec<Series>,
    /// Marked points, drawn last.
    pub marked: Vec<Marked>,
}

/// `lo..hi` of `values` padded by 5 % (a single value: ±1 % of it, or ±0.5 when it is 0);
/// `None` without a finite value.
fn padded_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    if lo == hi {
        let d = if lo == 0.0 { 0.5 } else { 0.01 * lo.abs() };
        return Some((lo - d, hi + d));
    }
    let p = 0.05 * (hi - lo);
    Some((lo - p, hi + p))
}

/// Draws `fig` on `area` (a whole figure or one panel of one).
pub fn draw<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, fig: &XyFigure) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let all = || {
        fig.series
            .iter()
            .flat_map(|s| s.points.iter())
            .chain(fig.marked.iter().map(|m| &m.point))
            .filter(finite)
    };
    let (Some(xr), Some(yr)) = (
        padded_range(all().map(|p| p.0)),
        padded_range(all().map(|p| p.1)),
    ) else {
        bail!("nothing to plot: no finite point");
    };
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e}");
    let mut chart = ChartBuilder::on(area)
        .caption(&fig.title, ("sans-serif", 22))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(fig.x_label.as_str())
        .y_desc(fig.y_label.as_str())
        .label_style(("sans-serif", 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(e)?;
    let mut labelled = false;
    for s in &fig.series {
        let pts: Vec<(f64, f64)> = s.points.iter().filter(finite).copied().collect();
        let color = s.color;
        if matches!(s.style, Style::Line | Style::LinePoints) {
            let drawn = chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(e)?;
            if !s.label.is_empty() {
                labelled = true;
                drawn.label(s.label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
                });
            }
        }
        if matches!(s.style, Style::Points | Style::LinePoints) {
            let drawn = chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 4, color.filled())))
                .map_err(e)?;
            if !s.label.is_empty() && s.style == Style::Points {
                labelled = true;
                drawn
                    .label(s.label.as_str())
                    .legend(move |(x, y)| Circle::new((x + 8, y), 4, color.filled()));
            }
        }
    }
    for m in fig.marked.iter().filter(|m| finite(&&m.point)) {
        chart
            .draw_series(std::iter::once(Circle::new(
                m.point,
                9,
                MARK.stroke_width(3),
            )))
            .map_err(e)?;
        chart
            .draw_series(std::iter::once(
                EmptyElement::at(m.point)
                    + Text::new(m.label.clone(), (12, -22), ("sans-serif", 15)),
            ))
            .map_err(e)?;
    }
    if labelled {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(e)?;
    }
    Ok(())
}

/// `fig` as a PNG of `size` pixels.
pub fn render_png(fig: &XyFigure, size: (u32, u32)) -> Result<Vec<u8>> {
    crate::figure::png_figure(size, |root| draw(root, fig))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Centroid (column, row) of the pixels of exactly `c`, and their count.
    fn centroid(img: &image::RgbImage, c: RGBColor) -> (f64, f64, usize) {
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
        for (x, y, p) in img.enumerate_pixels() {
            if p.0 == [c.0, c.1, c.2] {
                sx += f64::from(x);
                sy += f64::from(y);
                n += 1;
            }
        }
        (sx / n as f64, sy / n as f64, n)
    }

    /// Three unlabelled points of distinct colours and a marked point: the PNG has the asked
    /// size, and the drawn positions follow the axes' affine map (independent of the layout):
    /// the point at the data midpoint of two others is drawn at their pixel midpoint, the
    /// marked ring's centre at the pixel of its data point, x to the right, y up. Tolerance
    /// 1 px: the markers are rasterised on whole pixels.
    #[test]
    fn points_are_drawn_where_the_axes_put_them() {
        let (a, b, c) = (
            RGBColor(10, 200, 10),
            RGBColor(10, 10, 200),
            RGBColor(200, 150, 10),
        );
        let fig = XyFigure {
            title: "test".into(),
            x_label: "x (m)".into(),
            y_label: "y (N)".into(),
            series: vec![
                Series::points("", a, vec![(0.0, 0.0)]),
                Series::points("", b, vec![(10.0, 100.0), (f64::NAN, 1e9)]),
                Series::points("", c, vec![(5.0, 50.0)]),
            ],
            marked: vec![Marked {
                label: "chosen".into(),
                point: (2.5, 75.0),
            }],
        };
        let png = render_png(&fig, SIZE).unwrap();
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), SIZE);
        let (pa, pb, pc) = (centroid(&img, a), centroid(&img, b), centroid(&img, c));
        for p in [pa, pb, pc] {
            assert!(p.2 > 20, "{p:?}");
        }
        assert!(pb.0 > pa.0 + 500.0 && pb.1 < pa.1 - 300.0, "{pa:?} {pb:?}");
        assert!((pc.0 - 0.5 * (pa.0 + pb.0)).abs() <= 1.0, "{pc:?}");
        assert!((pc.1 - 0.5 * (pa.1 + pb.1)).abs() <= 1.0, "{pc:?}");
        // the ring about (2.5, 75): a quarter of the way in x, three quarters in y
        let ring = centroid(&img, MARK);
        assert!(
            (ring.0 - (pa.0 + 0.25 * (pb.0 - pa.0))).abs() <= 1.0,
            "{ring:?}"
        );
        assert!(
            (ring.1 - (pa.1 + 0.75 * (pb.1 - pa.1))).abs() <= 1.0,
            "{ring:?}"
        );
    }

    #[test]
    fn nothing_finite_is_an_error_and_single_values_get_a_range() {
        let mut fig = XyFigure {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            series: vec![Series::line("l", MARK, vec![(f64::NAN, 1.0)])],
            marked: Vec::new(),
        };
        assert!(render_png(&fig, (300, 200)).is_err());
        fig.series[0].points = vec![(3.0, 0.0)];
        assert!(render_png(&fig, (300, 200)).is_ok());
        assert_eq!(padded_range([0.0].into_iter()), Some((-0.5, 0.5)));
        assert_eq!(padded_range([0.0, 10.0].into_iter()), Some((-0.5, 10.5)));
    }
}
