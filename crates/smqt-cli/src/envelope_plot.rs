//! The force-envelope figures of `smqt design --plot-dir DIR` (docs/DESIGN_OPTIMISATION.md,
//! "Plots"): for one design (the analysis) or two (the start and the best of `--optimize`),
//! the largest tip force α(e) held along each direction e with the tool level
//! (`smqt_sim::design_opt::envelope`), in newtons.
//!
//! - [`POLAR_FILE`]: two polar panels — the horizontal N–E plane seen from above (N up, E
//!   right) and the vertical N–D plane (N right, D down) — each design's α(θ) as a closed
//!   curve, its guaranteed tip force as a dashed circle (every direction of the objective's set
//!   holds at least that; the dense curve may dip below it between the set's points);
//! - [`SPHERE_FILE`]: one 3-D panel per design, the points r(e) = α(e)·e over the Fibonacci
//!   sphere on common N, E, D axes (D down; newtons), far points paler, the guaranteed force's
//!   sphere drawn over them as three dashed great circles.
//!
//! Both are PNG ([`crate::figure::png_figure`]). The two files are prepared (their folder
//! created, checked writable) by [`PlotFiles::prepare`] before any work, and written atomically
//! ([`crate::output::Output`]).

use std::path::{Path, PathBuf};

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use smqt_core::Vec3;
use smqt_sim::design_opt::envelope::{Envelope, Envelopes, PLANE_STEP_DEG};
use smqt_sim::design_opt::front::{FrontObjective, FrontPoint};

use crate::failure::Failure;
use crate::output::Output;
use crate::xy_figure::{self, render_png, Marked, Series, Style, XyFigure};

/// The polar figure's file name in the plot folder.
pub const POLAR_FILE: &str = "envelope-polar.png";
/// The 3-D figure's file name in the plot folder.
pub const SPHERE_FILE: &str = "envelope-3d.png";
/// The polar figure's size (pixels).
pub const POLAR_SIZE: (u32, u32) = (1400, 860);
/// The 3-D figure's size (pixels).
pub const SPHERE_SIZE: (u32, u32) = (1400, 800);

/// One design's colour, in order (matplotlib's tab10 blue, orange).
const COLORS: [RGBColor; 2] = [RGBColor(31, 119, 180), RGBColor(255, 127, 14)];
const GRID: RGBColor = RGBColor(200, 200, 200);
const INK: RGBColor = RGBColor(60, 60, 60);

/// The force a design guarantees and over which directions, for the dashed circle.
#[derive(Clone, Debug)]
pub struct Guaranteed {
    /// The force (N).
    pub value: f64,
    /// Over what, for the legend (e.g. "the objective's 50 directions").
    pub over: String,
}

/// One design to draw.
#[derive(Clone, Debug)]
pub struct PlotDesign<'a> {
    /// Its name in the legend and the 3-D panel's caption (e.g. "start design").
    pub label: String,
    /// Its envelopes.
    pub envelopes: &'a Envelopes,
    /// Its guaranteed tip force, if it has one (a tool that cannot hover has none).
    pub guaranteed: Option<Guaranteed>,
}

/// The Pareto front (`[pareto]`): guaranteed tip force against the second objective (the
/// force-closure margin in deg, or a second tip force in N, `objective`), the non-dominated
/// designs joined in order of it, the dominated ones grey, the report's design (the largest
/// force) marked.
pub fn front_png(front: &[FrontPoint], objective: &FrontObjective, title: &str) -> Result<Vec<u8>> {
    let pts = |dominated: bool| -> Vec<(f64, f64)> {
        front
            .iter()
            .filter(|p| p.dominated == dominated)
            .filter_map(|p| Some((p.second?, p.guaranteed?)))
            .collect()
    };
    let x_label = if objective.name == "tip-force" {
        format!("{} (N)", objective.label)
    } else {
        "force-closure margin (deg): every cone may narrow by it".into()
    };
    let mut line = Series::line("non-dominated designs", RGBColor(31, 119, 180), pts(false));
    line.style = Style::LinePoints;
    let fig = XyFigure {
        title: title.to_string(),
        x_label,
        y_label: "guaranteed tip force (N)".into(),
        series: vec![
            line,
            Series::points("dominated", RGBColor(150, 150, 150), pts(true)),
        ],
        marked: front
            .iter()
            .find_map(|p| Some((p.second?, p.guaranteed?)))
            .map(|point| Marked {
                label: "the report's design (largest force)".into(),
                point,
            })
            .into_iter()
            .collect(),
    };
    render_png(&fig, xy_figure::SIZE)
}

/// The figures of a plot folder, prepared before the work that feeds them.
#[derive(Debug)]
pub struct PlotFiles {
    polar: (PathBuf, Output),
    sphere: (PathBuf, Output),
    front: Option<(PathBuf, Output)>,
}

/// The Pareto-front figure's file name (with `[pareto]`).
pub const FRONT_FILE: &str = "pareto-front.png";

impl PlotFiles {
    /// Prepares `DIR/`[`POLAR_FILE`] and `DIR/`[`SPHERE_FILE`] (missing folders created; a
    /// path under a file, an unwritable folder, an empty path: exit 2, naming the path).
    pub fn prepare(dir: &Path) -> Result<Self, Failure> {
        Self::prepare_with_front(dir, false)
    }

    /// [`prepare`](Self::prepare), and `DIR/`[`FRONT_FILE`] too when `front` (a design file
    /// with `[pareto]`).
    pub fn prepare_with_front(dir: &Path, front: bool) -> Result<Self, Failure> {
        if dir.as_os_str().is_empty() {
            return Err(Failure::input(
                "--plot-dir: the path is empty; give a folder, e.g. --plot-dir plots",
            ));
        }
        let one = |name: &str| -> Result<(PathBuf, Output), Failure> {
            let p = dir.join(name);
            let out = Output::prepare(&p, "figure")?;
            Ok((p, out))
        };
        Ok(Self {
            polar: one(POLAR_FILE)?,
            sphere: one(SPHERE_FILE)?,
            front: if front { Some(one(FRONT_FILE)?) } else { None },
        })
    }

    /// Draws and writes both figures of `designs` (one or two) under `title`; returns the
    /// paths written.
    pub fn write(
        self,
        designs: &[PlotDesign<'_>],
        title: &str,
        front: &[FrontPoint],
        front_objective: Option<&FrontObjective>,
        front_title: &str,
    ) -> Result<Vec<PathBuf>, Failure> {
        let mut written = Vec::new();
        let mut emit = |(path, out): (PathBuf, Output), bytes: Result<Vec<u8>>| {
            let bytes = bytes.map_err(|e| {
                Failure::run(format!(
                    "drawing {}: {e:#}",
                    smqt_sim::show_path::show(&path)
                ))
            })?;
            out.write_all("figure", &bytes)?;
            written.push(path);
            Ok::<(), Failure>(())
        };
        emit(self.polar, polar_png(designs, title))?;
        emit(self.sphere, sphere_png(designs, title))?;
        if let (Some(file), Some(objective), false) =
            (self.front, front_objective, front.is_empty())
        {
            emit(file, front_png(front, objective, front_title))?;
        }
        Ok(written)
    }
}

/// A plane of the polar figure: how a world direction lands on the page.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Plane {
    /// N–E, seen from above: page (x, y) = (E, N).
    Horizontal,
    /// N–D: page (x, y) = (N, −D) (down is down).
    Vertical,
}

impl Plane {
    fn page(self, v: &Vec3) -> (f64, f64) {
        match self {
            Plane::Horizontal => (v.y, v.x),
            Plane::Vertical => (v.x, -v.z),
        }
    }
    fn envelope(self, e: &Envelopes) -> &Envelope {
        match self {
            Plane::Horizontal => &e.horizontal,
            Plane::Vertical => &e.vertical,
        }
    }
    fn title(self) -> &'static str {
        match self {
            Plane::Horizontal => "Horizontal plane N–E, seen from above (θ from N towards E)",
            Plane::Vertical => "Vertical plane N–D (θ from N towards D, down)",
        }
    }
    /// The label of the spoke at θ (deg, a multiple of 30).
    fn spoke(self, theta_deg: u32) -> String {
        match (self, theta_deg) {
            (Plane::Horizontal, 0) | (Plane::Vertical, 0) => "+N".into(),
            (Plane::Horizontal, 90) => "+E".into(),
            (Plane::Horizontal, 180) | (Plane::Vertical, 180) => "−N".into(),
            (Plane::Horizontal, 270) => "−E".into(),
            (Plane::Vertical, 90) => "+D (down)".into(),
            (Plane::Vertical, 270) => "−D (up)".into(),
            (_, t) => format!("{t}°"),
        }
    }
    /// The world direction at θ (deg) of this plane's great circle.
    fn direction(self, theta_deg: f64) -> Vec3 {
        let (s, c) = theta_deg.to_radians().sin_cos();
        match self {
            Plane::Horizontal => Vec3::new(c, s, 0.0),
            Plane::Vertical => Vec3::new(c, 0.0, s),
        }
    }
}

/// A ring spacing of 1, 2 or 5 × 10^k giving 3 to 6 rings up to `r` (N).
fn ring_step(r: f64) -> f64 {
    if !(r.is_finite() && r > 0.0) {
        return 1.0;
    }
    let mut step = 10f64.powf((r / 5.0).log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if r / (step * m) <= 6.0 {
            step *= m;
            break;
        }
    }
    step
}

/// The largest force to show: every envelope point and guaranteed force, at least 1 N.
fn extent(designs: &[PlotDesign<'_>], planes: bool) -> f64 {
    designs
        .iter()
        .flat_map(|d| {
            let e = d.envelopes;
            let m = if planes {
                e.horizontal.max().max(e.vertical.max())
            } else {
                e.sphere.max()
            };
            [m, d.guaranteed.as_ref().map_or(0.0, |g| g.value)]
        })
        .fold(1.0, f64::max)
}

fn circle(r: f64, n: usize) -> Vec<(f64, f64)> {
    (0..=n)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / n as f64;
            (r * t.cos(), r * t.sin())
        })
        .collect()
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("{e}")
}

fn centred(size: u32) -> TextStyle<'static> {
    TextStyle::from(("sans-serif", size).into_font()).pos(Pos::new(HPos::Center, VPos::Center))
}

fn polar_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    plane: Plane,
    designs: &[PlotDesign<'_>],
    r_max: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let area = area
        .titled(plane.title(), ("sans-serif", 19))
        .map_err(err)?;
    let (w, h) = area.dim_in_pixel();
    let side = w.min(h).saturating_sub(10);
    let (dx, dy) = ((w - side) / 2, (h - side) / 2);
    let square = area.margin(dy, h - side - dy, dx, w - side - dx);
    let step = ring_step(r_max);
    let rings = (r_max / step).ceil().max(1.0) as usize;
    let rim = rings as f64 * step;
    let r = rim * 1.16;
    let mut chart = ChartBuilder::on(&square)
        .build_cartesian_2d(-r..r, -r..r)
        .map_err(err)?;
    // grid: rings every `step` newtons, spokes every 30°, labelled
    for k in 1..=rings {
        let rk = k as f64 * step;
        chart
            .draw_series(LineSeries::new(circle(rk, 180), GRID.stroke_width(1)))
            .map_err(err)?;
        let (s, c) = 15f64.to_radians().sin_cos();
        let at = match plane {
            Plane::Horizontal => (rk * s, rk * c),
            Plane::Vertical => (rk * c, rk * s),
        };
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{} N", crate::design_report::num(rk, 0, false)),
                at,
                TextStyle::from(("sans-serif", 13).into_font()).color(&INK),
            )))
            .map_err(err)?;
    }
    for t in (0..360).step_by(30) {
        let end = plane.page(&(plane.direction(f64::from(t)) * rim));
        chart
            .draw_series(LineSeries::new([(0.0, 0.0), end], GRID.stroke_width(1)))
            .map_err(err)?;
        let label = plane.page(&(plane.direction(f64::from(t)) * (rim * 1.08)));
        let bold = t % 90 == 0;
        chart
            .draw_series(std::iter::once(Text::new(
                plane.spoke(t),
                label,
                centred(if bold { 16 } else { 13 }).color(&if bold { BLACK } else { INK }),
            )))
            .map_err(err)?;
    }
    // the envelopes (filled lightly, outlined) and the guaranteed circles, dashed
    for (d, color) in designs.iter().zip(COLORS) {
        let env = plane.envelope(d.envelopes);
        let pts: Vec<(f64, f64)> = env.points().iter().map(|p| plane.page(p)).collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                pts.clone(),
                color.mix(0.12).filled(),
            )))
            .map_err(err)?;
        // a dot per direction: a spike one direction wide (an S2QT's ±N) stays visible
        chart
            .draw_series(pts.iter().map(|p| Circle::new(*p, 2, color.filled())))
            .map_err(err)?;
        let mut closed = pts;
        if let Some(first) = closed.first().copied() {
            closed.push(first);
        }
        chart
            .draw_series(LineSeries::new(closed, color.stroke_width(3)))
            .map_err(err)?;
        if let Some(g) = &d.guaranteed {
            chart
                .draw_series(DashedLineSeries::new(
                    circle(g.value, 180),
                    8,
                    5,
                    color.stroke_width(2),
                ))
                .map_err(err)?;
        }
    }
    // the least force in this plane, per design (top left)
    let least: Vec<String> = designs
        .iter()
        .map(|d| {
            let (a, k) = plane.envelope(d.envelopes).min().unwrap_or((0.0, 0));
            format!(
                "{}: least {a:.2} N (θ = {}°)",
                d.label,
                crate::design_report::num(k as f64 * PLANE_STEP_DEG, 1, false)
            )
        })
        .collect();
    for (i, (line, color)) in least.iter().zip(COLORS).enumerate() {
        square
            .draw(&Text::new(
                line.clone(),
                (6, 6 + 20 * i as i32),
                ("sans-serif", 15).into_font().color(&color),
            ))
            .map_err(err)?;
    }
    Ok(())
}

/// The legend strip under the polar panels: per design a solid sample (the envelope) and a
/// dashed one (its guaranteed force).
fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    designs: &[PlotDesign<'_>],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let font = ("sans-serif", 16).into_font();
    for (i, (d, color)) in designs.iter().zip(COLORS).enumerate() {
        let y = 18 + 52 * i as i32;
        let x = 40;
        area.draw(&PathElement::new(
            vec![(x, y), (x + 40, y)],
            color.stroke_width(3),
        ))
        .map_err(err)?;
        area.draw(&Text::new(
            format!(
                "{}: α(θ), the largest tip force held along each direction, tool level (N; every {PLANE_STEP_DEG}°)",
                d.label
            ),
            (x + 52, y - 9),
            font.clone(),
        ))
        .map_err(err)?;
        let y = y + 24;
        area.draw(&DashedPathElement::new(
            vec![(x, y), (x + 40, y)],
            8,
            5,
            color.stroke_width(2),
        ))
        .map_err(err)?;
        let text = match &d.guaranteed {
            Some(g) => format!(
                "{}: guaranteed tip force {:.2} N, the least over {}",
                d.label, g.value, g.over
            ),
            None => format!("{}: no guaranteed force (it cannot hover level)", d.label),
        };
        area.draw(&Text::new(text, (x + 52, y - 9), font.clone()))
            .map_err(err)?;
    }
    Ok(())
}

/// The polar figure (module doc).
pub fn polar_png(designs: &[PlotDesign<'_>], title: &str) -> Result<Vec<u8>> {
    let r_max = extent(designs, true);
    crate::figure::png_figure(POLAR_SIZE, |root| {
        let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
        let legend_h = 20 + 52 * designs.len() as u32;
        let (_, h) = root.dim_in_pixel();
        let (body, strip) = root.split_vertically(h.saturating_sub(legend_h));
        let panels = body.split_evenly((1, 2));
        for (area, plane) in panels.iter().zip([Plane::Horizontal, Plane::Vertical]) {
            polar_panel(area, plane, designs, r_max)?;
        }
        legend(&strip, designs)
    })
}

/// The view of the 3-D panels (plotters' projection: yaw and pitch, rad).
const YAW: f64 = 0.65;
const PITCH: f64 = 0.35;

fn sphere_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    d: &PlotDesign<'_>,
    color: RGBColor,
    r: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let env = &d.envelopes.sphere;
    let (least, _) = env.min().unwrap_or((0.0, 0));
    let caption = format!(
        "{}: r(e) = α(e)·e (N), {} directions, {} held; least {least:.2} N, largest {:.2} N",
        d.label,
        env.directions.len(),
        env.force.iter().filter(|a| **a > 0.0).count(),
        env.max()
    );
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 17))
        .margin(12)
        .build_cartesian_3d(-r..r, -r..r, -r..r)
        .map_err(err)?;
    chart.with_projection(|mut p| {
        p.yaw = YAW;
        p.pitch = PITCH;
        p.scale = 0.85;
        p.into_matrix()
    });
    // page axes: x = N, y = up = −D, z = E (a right-handed N, up, E, so the view is no mirror)
    let down = |v: &f64| crate::design_report::num(-*v, 0, false);
    let plain = |v: &f64| crate::design_report::num(*v, 0, false);
    chart
        .configure_axes()
        .light_grid_style(RGBColor(235, 235, 235))
        .max_light_lines(2)
        .label_style(("sans-serif", 12))
        .x_formatter(&plain)
        .y_formatter(&down)
        .z_formatter(&plain)
        .draw()
        .map_err(err)?;
    let at = |v: &Vec3| (v.x, -v.z, v.y);
    // the body axes through the origin, labelled at their positive ends (newtons)
    for (axis, name) in [
        (Vec3::x(), "+N"),
        (Vec3::y(), "+E"),
        (Vec3::z(), "+D (down)"),
    ] {
        chart
            .draw_series(LineSeries::new(
                [at(&(axis * -r)), at(&(axis * r))],
                INK.stroke_width(1),
            ))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                name.to_string(),
                at(&(axis * (r * 1.06))),
                centred(15).color(&BLACK),
            )))
            .map_err(err)?;
    }
    // the points, far to near (plotters: a larger projected depth is farther), the far ones paler
    let coord = chart.as_coord_spec();
    let mut pts: Vec<((f64, f64, f64), i32)> = env
        .points()
        .iter()
        .map(|p| {
            let q = at(p);
            (q, coord.projected_depth(&q.0, &q.1, &q.2))
        })
        .collect();
    pts.sort_by_key(|(_, depth)| std::cmp::Reverse(*depth));
    let (near, far) = (
        pts.last().map_or(0, |p| p.1),
        pts.first().map_or(0, |p| p.1),
    );
    let span = f64::from((far - near).max(1));
    chart
        .draw_series(pts.iter().map(|(q, depth)| {
            // 0 nearest, 1 farthest; mixed with white up to 65 %
            let t = f64::from(depth - near) / span;
            let mix = |c: u8| (f64::from(c) + (255.0 - f64::from(c)) * 0.65 * t).round() as u8;
            let c = RGBColor(mix(color.0), mix(color.1), mix(color.2));
            Circle::new(*q, 4, c.filled())
        }))
        .map_err(err)?;
    // the guaranteed force's sphere over the points: three great circles, dashed (every other arc)
    if let Some(g) = &d.guaranteed {
        for (u, v) in [
            (Vec3::x(), Vec3::y()),
            (Vec3::x(), Vec3::z()),
            (Vec3::y(), Vec3::z()),
        ] {
            for k in (0..72).step_by(2) {
                let arc = (k..=k + 1).map(|j| {
                    let t = std::f64::consts::TAU * f64::from(j) / 72.0;
                    at(&((u * t.cos() + v * t.sin()) * g.value))
                });
                chart
                    .draw_series(LineSeries::new(arc, INK.stroke_width(2)))
                    .map_err(err)?;
            }
        }
    }
    if let Some(g) = &d.guaranteed {
        area.draw(&Text::new(
            format!(
                "dashed: guaranteed tip force {:.2} N (the least over {})",
                g.value, g.over
            ),
            (20, area.dim_in_pixel().1 as i32 - 28),
            ("sans-serif", 15).into_font().color(&INK),
        ))
        .map_err(err)?;
    }
    Ok(())
}

/// The 3-D figure (module doc).
pub fn sphere_png(designs: &[PlotDesign<'_>], title: &str) -> Result<Vec<u8>> {
    // the axes hold every design's largest force, so the panels share one scale
    let r = extent(designs, false) * 1.05;
    crate::figure::png_figure(SPHERE_SIZE, |root| {
        let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
        let panels = root.split_evenly((1, designs.len().max(1)));
        for ((area, d), color) in panels.iter().zip(designs).zip(COLORS) {
            sphere_panel(area, d, color, r)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_steps_give_three_to_six_rings() {
        for r in [0.7, 1.0, 3.3, 5.68, 9.44, 16.5, 35.4, 120.0] {
            let s = ring_step(r);
            let n = (r / s).ceil();
            assert!((1.0..=6.0).contains(&n), "{r}: step {s}, {n} rings");
            assert!(r / s >= 1.0 || r < 1.0, "{r}: step {s}");
        }
        assert_eq!(ring_step(16.5), 5.0);
        assert_eq!(ring_step(9.44), 2.0);
    }

    #[test]
    fn planes_put_north_up_or_right_and_down_down() {
        assert_eq!(Plane::Horizontal.page(&Vec3::x()), (0.0, 1.0));
        assert_eq!(Plane::Horizontal.page(&Vec3::y()), (1.0, 0.0));
        assert_eq!(Plane::Vertical.page(&Vec3::x()), (1.0, 0.0));
        assert_eq!(Plane::Vertical.page(&Vec3::z()), (0.0, -1.0));
    }
}
