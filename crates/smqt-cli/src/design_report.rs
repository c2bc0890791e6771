//! `smqt design`: what a mechanical design can do — the actuation rank of B(r) and the missing
//! wrench direction (Prop. 1), the attachments and thrust limits, and the hover budget.
//!
//! ## Cost of the capability search, and why fine grids are searched coarse to fine
//! The tilted capability (`smqt_core::design`, module doc) is one clarabel SOCP per load
//! direction (12) and per roll × pitch grid point inside the tilt disc (≈ π/4 · steps²). A solve
//! costs ≈ 0.25 ms (profiled with `perf`: > 90 % inside clarabel's interior-point iterations — KKT
//! factorisation and solves — not in set-up), so the exhaustive grid grows with steps²:
//! 201 steps are 12 · 31,700 ≈ 380,000 solves ≈ 90 s. For `tilt_steps` up to
//! [`EXHAUSTIVE_STEPS`] the grid is searched exhaustively by `smqt_core::design::capability`
//! (unchanged). Beyond, [`capability_rows`] takes that exhaustive coarse grid's best point and
//! searches the requested fine grid around it: every fine point within one coarse cell, then
//! hill climbing over the 8 fine neighbours until no neighbour is better. That is ≈ 12 · (4 r² +
//! a few) solves for a refinement ratio r, 201 steps in ≈ 2 s. The figure is still the exact
//! value at a grid point inside the disc (the best fine point found, or the coarse optimum if
//! that is better and not on the fine grid), so a lower bound of the optimum over the tilt disc;
//! it equals the exhaustive fine grid's best when the load varies unimodally across a coarse
//! cell, which the test `coarse_to_fine_matches_the_exhaustive_grid` checks for the presets.

use std::collections::HashMap;
use std::fmt::Write as _;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use smqt_core::design;
use smqt_core::{SmqtModel, Vec3};
use smqt_sim::presets;

/// Largest `--tilt-steps` searched exhaustively (≈ 12 · 350 SOCPs, about a second).
pub const EXHAUSTIVE_STEPS: usize = 21;
/// Largest `--tilt-steps` accepted: a 0.15° grid at the default 15° bound, far below what the
/// model's accuracy supports; the coarse-to-fine search takes a few seconds there.
pub const MAX_TILT_STEPS: usize = 201;

pub use smqt_sim::sizes::AnyModel;

/// The preset called `name` (from `smqt_sim::presets`), or an error listing the valid names.
pub fn preset(name: &str) -> Result<AnyModel, String> {
    let Some(p) = presets::by_name(name) else {
        let mut msg = presets::unknown_message(name);
        if let Some(c) = smqt_sim::scenario::diagnostic::closest(name, presets::names()) {
            let _ = write!(msg, " (did you mean `{c}`?)");
        }
        return Err(msg);
    };
    p.model()
        .map_err(|e| format!("preset {name} is invalid: {e}"))
}

/// The model of `smqt design`: a preset or a model/scenario file, and its name for the report.
pub fn load(
    model: Option<&std::path::Path>,
    preset_name: Option<&str>,
) -> Result<(AnyModel, String), crate::failure::Failure> {
    match (model, preset_name) {
        (_, Some(p)) => Ok((
            preset(p).map_err(crate::failure::Failure::input)?,
            p.to_owned(),
        )),
        (Some(path), None) => Ok((
            crate::input::load_model(path)?,
            smqt_sim::show_path::show(path).to_string(),
        )),
        (None, None) => Err(crate::failure::Failure::input(
            "give a model file or --preset NAME",
        )),
    }
}

/// One attachment row of the report.
#[derive(Clone, Debug, Serialize)]
pub struct AttachmentRow {
    /// r_i, tool frame (m).
    pub r: [f64; 3],
    /// unit p_i, tool frame.
    pub p: [f64; 3],
    /// φ_i (deg).
    pub phi_deg: f64,
    /// λ_max,i (N).
    pub thrust_max: f64,
}

/// The design report (also printed as JSON with `--json`).
#[derive(Clone, Debug, Serialize)]
pub struct DesignReport {
    /// Number of quadrotors.
    pub quadrotors: usize,
    /// rank of B(r) (Prop. 1).
    pub actuation_rank: usize,
    /// True when rank B = 6.
    pub fully_actuated: bool,
    /// The unit wrench direction n with nᵀB = 0 (rank 5), `[F_N, F_E, F_D, M_N, M_E, M_D]`.
    pub missing_direction: Option<[f64; 6]>,
    /// The joint line (point, unit direction), tool frame, for rank 5.
    pub joint_line: Option<([f64; 3], [f64; 3])>,
    /// Attachments.
    pub attachments: Vec<AttachmentRow>,
    /// Total mass (kg).
    pub mass_total: f64,
    /// Weight m g (N).
    pub weight: f64,
    /// Σ λ_max,i (N).
    pub thrust_max_total: f64,
    /// Thrust-to-weight ratio.
    pub thrust_to_weight: f64,
    /// Force closure under the joint cones (Prop. 2), from `smqt_core::design::force_closure`.
    pub force_closure: Option<ClosureRow>,
    /// Tilt bound of the capability search (deg).
    pub capability_max_tilt_deg: f64,
    /// The capability table (`smqt_core::design::capability`): largest load held while hovering.
    pub capability: Vec<CapabilityRow>,
    /// Why an analysis could not be done, if one failed.
    pub analysis_error: Option<String>,
}

/// Force closure (Prop. 2).
#[derive(Clone, Debug, Serialize)]
pub struct ClosureRow {
    /// Every wrench direction can be produced under the cones (thrust unbounded).
    pub holds: bool,
    /// s*: cone residual per newton of the best internal force (dimensionless).
    pub internal_force_margin: f64,
    /// How much every cone could shrink (positive) or must widen (negative) for closure (deg).
    pub angle_margin_deg: Option<f64>,
}

/// One line of the capability table.
#[derive(Clone, Debug, Serialize)]
pub struct CapabilityRow {
    /// `+force N`, `-moment D`, …
    pub load: String,
    /// `N` or `N·m`.
    pub unit: &'static str,
    /// Largest load with the tool level; `None` if it cannot hover level.
    pub level: Option<f64>,
    /// Largest load over the tilt grid.
    pub tilted: Option<f64>,
    /// Roll, pitch of the best tilted attitude (deg).
    pub tilted_roll_pitch_deg: Option<(f64, f64)>,
}

/// Options of the capability analysis.
#[derive(Clone, Copy, Debug)]
pub struct AnalysisOptions {
    /// Tilt bound (deg).
    pub max_tilt_deg: f64,
    /// Roll × pitch grid points per side, in 2..=[`MAX_TILT_STEPS`].
    pub tilt_steps: usize,
    /// Show a progress bar on stderr for the fine-grid search (drawn only on a terminal).
    pub progress: bool,
}

fn arr(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn report_n<const N: usize>(m: &SmqtModel<N>, opts: &AnalysisOptions) -> DesignReport {
    let act = m.actuation();
    let attachments = (0..N)
        .map(|i| AttachmentRow {
            r: arr(&m.r(i)),
            p: arr(&m.cones()[i].axis),
            phi_deg: m.cones()[i].half_angle.to_degrees(),
            thrust_max: m.thrust_max()[i],
        })
        .collect();
    let thrust_max_total: f64 = m.thrust_max().iter().sum();
    let weight = m.mass_total() * m.gravity();
    let mut r = DesignReport {
        quadrotors: N,
        actuation_rank: act.rank,
        fully_actuated: act.fully_actuated(),
        missing_direction: act
            .missing_direction
            .map(|n| [n[0], n[1], n[2], n[3], n[4], n[5]]),
        joint_line: act.joint_line.map(|(p, u)| (arr(&p), arr(&u))),
        attachments,
        mass_total: m.mass_total(),
        weight,
        thrust_max_total,
        thrust_to_weight: if weight > 0.0 {
            thrust_max_total / weight
        } else {
            f64::INFINITY
        },
        force_closure: None,
        capability_max_tilt_deg: opts.max_tilt_deg,
        capability: Vec::new(),
        analysis_error: None,
    };
    let mut errors = Vec::new();
    match design::force_closure(m) {
        Ok(fc) => {
            r.force_closure = Some(ClosureRow {
                holds: fc.holds,
                internal_force_margin: fc.internal_force_margin,
                angle_margin_deg: fc.angle_margin.map(f64::to_degrees),
            })
        }
        Err(e) => errors.push(format!("force closure: {e}")),
    }
    match capability_rows(m, opts) {
        Ok(rows) => r.capability = rows,
        Err(e) => errors.push(format!("capability: {e}")),
    }
    if !errors.is_empty() {
        r.analysis_error = Some(errors.join("; "));
    }
    r
}

/// The grid coordinate `k` of `steps` points over [−θ, θ] (the grid of `smqt_core::design`).
fn grid_angle(th: f64, k: usize, steps: usize) -> f64 {
    -th + 2.0 * th * (k as f64) / ((steps - 1) as f64)
}

fn capability_row(e: &design::CapabilityEntry) -> CapabilityRow {
    CapabilityRow {
        load: format!("{}{}", if e.sign > 0 { "+" } else { "-" }, e.axis.name()),
        unit: if e.axis.is_force() { "N" } else { "N·m" },
        level: e.level,
        tilted: e.tilted.map(|t| t.value),
        tilted_roll_pitch_deg: e
            .tilted
            .map(|t| (t.roll.to_degrees(), t.pitch.to_degrees())),
    }
}

/// The capability table: exhaustive up to [`EXHAUSTIVE_STEPS`], coarse to fine beyond (module doc).
pub fn capability_rows<const N: usize>(
    m: &SmqtModel<N>,
    opts: &AnalysisOptions,
) -> Result<Vec<CapabilityRow>, String> {
    let th = opts.max_tilt_deg.to_radians();
    let coarse_steps = opts.tilt_steps.min(EXHAUSTIVE_STEPS);
    let coarse = design::capability(
        m,
        &design::CapabilityOptions {
            max_tilt: th,
            tilt_steps: coarse_steps,
        },
    )
    .map_err(|e| e.to_string())?;
    if opts.tilt_steps == coarse_steps {
        return Ok(coarse.entries.iter().map(capability_row).collect());
    }
    let steps = opts.tilt_steps;
    // half-width of one coarse cell in fine grid steps
    let reach = (steps - 1).div_ceil(coarse_steps - 1);
    let bar = if opts.progress {
        let bar = ProgressBar::with_draw_target(
            Some(coarse.entries.len() as u64),
            ProgressDrawTarget::stderr(),
        );
        if let Ok(style) = ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} load directions (eta {eta})",
        ) {
            bar.set_style(style);
        }
        bar
    } else {
        ProgressBar::hidden()
    };
    let mut rows = Vec::with_capacity(coarse.entries.len());
    for e in &coarse.entries {
        let mut e = *e;
        if let Some(t) = e.tilted {
            e.tilted = Some(refine(m, &e, t, th, steps, reach).map_err(|e| e.to_string())?);
        }
        rows.push(capability_row(&e));
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(rows)
}

/// The fine-grid search around the coarse optimum `start` for one load direction.
fn refine<const N: usize>(
    m: &SmqtModel<N>,
    e: &design::CapabilityEntry,
    start: design::TiltedCapability,
    th: f64,
    steps: usize,
    reach: usize,
) -> Result<design::TiltedCapability, design::DesignError> {
    let mut memo: HashMap<(usize, usize), Option<f64>> = HashMap::new();
    let mut value = |a: usize, b: usize| -> Result<Option<f64>, design::DesignError> {
        if let Some(v) = memo.get(&(a, b)) {
            return Ok(*v);
        }
        let (roll, pitch) = (grid_angle(th, a, steps), grid_angle(th, b, steps));
        let r0 = design::roll_pitch(roll, pitch);
        // the tilt disc of smqt_core::design::capability
        let tilt = (r0 * Vec3::z()).z.clamp(-1.0, 1.0).acos();
        let v = if tilt <= th + 1e-12 {
            design::max_load(m, &r0, &design::load_direction(m, &r0, e.axis, e.sign))?
        } else {
            None
        };
        memo.insert((a, b), v);
        Ok(v)
    };
    let index =
        |x: f64| (((x + th) / (2.0 * th) * (steps - 1) as f64).round() as usize).min(steps - 1);
    let (a0, b0) = if th > 0.0 {
        (index(start.roll), index(start.pitch))
    } else {
        (0, 0)
    };
    let window = |c: usize| c.saturating_sub(reach)..=(c + reach).min(steps - 1);
    let mut best: Option<(f64, usize, usize)> = None;
    let better = |v: f64, best: &Option<(f64, usize, usize)>| best.is_none_or(|(bv, _, _)| v > bv);
    for a in window(a0) {
        for b in window(b0) {
            if let Some(v) = value(a, b)? {
                if better(v, &best) {
                    best = Some((v, a, b));
                }
            }
        }
    }
    // hill climbing over the 8 fine neighbours
    while let Some((v, a, b)) = best {
        let mut next = None;
        for na in window_of(a, steps) {
            for nb in window_of(b, steps) {
                if let Some(nv) = value(na, nb)? {
                    if nv > v && better(nv, &next) {
                        next = Some((nv, na, nb));
                    }
                }
            }
        }
        match next {
            Some(n) => best = Some(n),
            None => break,
        }
    }
    Ok(match best {
        Some((v, a, b)) if v >= start.value => design::TiltedCapability {
            value: v,
            roll: grid_angle(th, a, steps),
            pitch: grid_angle(th, b, steps),
        },
        // the coarse point is not on the fine grid and beats every fine point found: keep it
        // (also an exact value at an attitude inside the disc)
        _ => start,
    })
}

fn window_of(c: usize, steps: usize) -> std::ops::RangeInclusive<usize> {
    c.saturating_sub(1)..=(c + 1).min(steps - 1)
}

/// The report of any model.
pub fn report(m: &AnyModel, opts: &AnalysisOptions) -> DesignReport {
    smqt_sim::with_model!(m, m => report_n(m, opts))
}

/// `x` with `decimals` decimals where readable, else in scientific notation (`smqt_core::shown`,
/// the one number rule); `sign` forces a `+`.
pub fn num(x: f64, decimals: usize, sign: bool) -> String {
    smqt_core::shown::Fixed {
        value: x,
        decimals,
        sign,
    }
    .to_string()
}

fn v(a: &[f64]) -> String {
    let parts: Vec<String> = a.iter().map(|x| num(*x, 3, true)).collect();
    format!("({})", parts.join(", "))
}

/// The human-readable report.
pub fn render(r: &DesignReport, name: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "design: {name} ({} quadrotors)", r.quadrotors);
    let _ = writeln!(
        s,
        "  actuation (Prop. 1): rank B(r) = {} -> {}",
        r.actuation_rank,
        if r.fully_actuated {
            "fully actuated"
        } else {
            "under-actuated"
        }
    );
    if let Some(n) = &r.missing_direction {
        let _ = writeln!(
            s,
            "  missing wrench direction n = {} [F_N F_E F_D M_N M_E M_D]",
            v(n)
        );
        if let Some((p, u)) = &r.joint_line {
            let _ = writeln!(
                s,
                "    = the moment about the joint line through {} m along {} (no thrusts can produce it)",
                v(p),
                v(u)
            );
        }
    }
    let _ = writeln!(s, "  attachments (tool frame):");
    let _ = writeln!(
        s,
        "    {:<3} {:<26} {:<26} {:>8} {:>10}",
        "i", "r_i (m)", "p_i", "phi (deg)", "lmax (N)"
    );
    for (i, a) in r.attachments.iter().enumerate() {
        let _ = writeln!(
            s,
            "    {:<3} {:<26} {:<26} {:>8} {:>10}",
            i + 1,
            v(&a.r),
            v(&a.p),
            num(a.phi_deg, 1, false),
            num(a.thrust_max, 1, false)
        );
    }
    let _ = writeln!(
        s,
        "  mass {} kg, weight {} N, total thrust {} N, thrust/weight {}",
        num(r.mass_total, 3, false),
        num(r.weight, 2, false),
        num(r.thrust_max_total, 1, false),
        num(r.thrust_to_weight, 2, false)
    );
    if let Some(fc) = &r.force_closure {
        let margin = match fc.angle_margin_deg {
            Some(a) if a >= 0.0 => format!(
                "; every cone could shrink by {} deg and keep it",
                num(a, 2, false)
            ),
            Some(a) => format!(
                "; every cone would have to widen by {} deg",
                num(-a, 2, false)
            ),
            None => String::new(),
        };
        let _ = writeln!(
            s,
            "  force closure (Prop. 2): {} (internal-force margin s* = {}{margin})",
            if fc.holds {
                "holds: every wrench direction can be produced under the cones"
            } else {
                "does not hold"
            },
            num(fc.internal_force_margin, 4, false)
        );
    }
    if !r.capability.is_empty() {
        let _ = writeln!(
            s,
            "  capability: largest external load held while hovering (force at the tip, or pure moment; world axes)"
        );
        let _ = writeln!(
            s,
            "    {:<12} {:>10} {:>22}  at roll, pitch (deg)",
            "load",
            "level",
            format!("tilt <= {:.0} deg", r.capability_max_tilt_deg),
        );
        let f = |v: Option<f64>, unit: &str| {
            v.map_or("cannot hover".to_owned(), |x| {
                format!("{} {unit}", num(x, 2, false))
            })
        };
        for c in &r.capability {
            let rp = c.tilted_roll_pitch_deg.map_or(String::new(), |(a, b)| {
                format!("{}, {}", num(a, 1, true), num(b, 1, true))
            });
            let _ = writeln!(
                s,
                "    {:<12} {:>10} {:>22}  {rp}",
                c.load,
                f(c.level, c.unit),
                f(c.tilted, c.unit)
            );
        }
    }
    if let Some(e) = &r.analysis_error {
        let _ = writeln!(s, "  analysis error: {e}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_report_their_rank() {
        let o = AnalysisOptions {
            max_tilt_deg: 10.0,
            tilt_steps: 3,
            progress: false,
        };
        let r = report(&preset("s2qt-prototype").unwrap(), &o);
        assert_eq!(r.actuation_rank, 5);
        assert!(r.missing_direction.is_some());
        assert!(!r.force_closure.unwrap().holds);
        let r = report(&preset("s3qt").unwrap(), &o);
        assert!(r.force_closure.as_ref().unwrap().holds);
        assert_eq!(r.capability.len(), 12);
        assert_eq!(r.actuation_rank, 6);
        assert!(render(&r, "s3qt").contains("fully actuated"));
    }

    /// The coarse-to-fine search against the exhaustive grid of `smqt_core::design::capability`
    /// (the independent reference) at the same number of steps: the same best value, to the
    /// solver's reproducibility (the same SOCP at the same attitude gives the same bits; 1e-9
    /// relative allows for a tie resolved at another grid point).
    #[test]
    fn coarse_to_fine_matches_the_exhaustive_grid() {
        for (name, steps, tilt) in [("s2qt-prototype", 41, 15.0), ("s3qt", 31, 25.0)] {
            let m = preset(name).unwrap();
            let opts = AnalysisOptions {
                max_tilt_deg: tilt,
                tilt_steps: steps,
                progress: false,
            };
            let fast = report(&m, &opts).capability;
            let full = smqt_sim::with_model!(&m, m => design::capability(
                m,
                &design::CapabilityOptions { max_tilt: f64::to_radians(tilt), tilt_steps: steps },
            ))
            .unwrap();
            assert_eq!(fast.len(), full.entries.len());
            for (f, e) in fast.iter().zip(&full.entries) {
                assert_eq!(f.level, e.level, "{name} {}", f.load);
                let (a, b) = (f.tilted, e.tilted.map(|t| t.value));
                match (a, b) {
                    (Some(a), Some(b)) => assert!(
                        (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                        "{name} {}: {a} vs exhaustive {b}",
                        f.load
                    ),
                    _ => assert_eq!(a, b, "{name} {}", f.load),
                }
            }
        }
    }

    #[test]
    fn huge_numbers_print_in_scientific_notation() {
        assert_eq!(num(1e308, 3, false), "1.000e308");
        assert_eq!(num(-2.5e-7, 2, true), "-2.500e-7");
        assert_eq!(num(15.107, 2, false), "15.11");
        assert_eq!(num(-0.0, 1, true), "+0.0");
        assert_eq!(num(f64::INFINITY, 2, false), "inf");
    }

    #[test]
    fn unknown_preset_lists_names() {
        let e = preset("s3qtt").unwrap_err();
        assert!(e.contains("s2qt-prototype, s2qt-ideal, s3qt"), "{e}");
        assert!(e.contains("did you mean `s3qt`"), "{e}");
    }
}
