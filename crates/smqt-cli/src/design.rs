//! `smqt design`: what a mechanical design can do — the actuation rank of B(r) and the missing
//! wrench direction (Prop. 1), the attachments and thrust limits, and the hover budget.

use std::fmt::Write as _;

use serde::Serialize;
use smqt_core::design;
use smqt_core::{SmqtModel, Vec3};
use smqt_sim::presets;

pub use smqt_sim::sizes::AnyModel;

/// The preset called `name` (from `smqt_sim::presets`), or an error listing the valid names.
pub fn preset(name: &str) -> Result<AnyModel, String> {
    let Some(p) = presets::by_name(name) else {
        let mut msg = presets::unknown_message(name);
        if let Some(c) = crate::diag::closest(name, presets::names()) {
            let _ = write!(msg, " (did you mean `{c}`?)");
        }
        return Err(msg);
    };
    p.model()
        .map_err(|e| format!("preset {name} is invalid: {e}"))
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
    /// Roll × pitch grid points per side.
    pub tilt_steps: usize,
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
    let copts = design::CapabilityOptions {
        max_tilt: opts.max_tilt_deg.to_radians(),
        tilt_steps: opts.tilt_steps,
    };
    match design::capability(m, &copts) {
        Ok(cap) => {
            r.capability = cap
                .entries
                .iter()
                .map(|e| CapabilityRow {
                    load: format!("{}{}", if e.sign > 0 { "+" } else { "-" }, e.axis.name()),
                    unit: if e.axis.is_force() { "N" } else { "N·m" },
                    level: e.level,
                    tilted: e.tilted.map(|t| t.value),
                    tilted_roll_pitch_deg: e
                        .tilted
                        .map(|t| (t.roll.to_degrees(), t.pitch.to_degrees())),
                })
                .collect()
        }
        Err(e) => errors.push(format!("capability: {e}")),
    }
    if !errors.is_empty() {
        r.analysis_error = Some(errors.join("; "));
    }
    r
}

/// The report of any model.
pub fn report(m: &AnyModel, opts: &AnalysisOptions) -> DesignReport {
    smqt_sim::with_model!(m, m => report_n(m, opts))
}

fn v(a: &[f64]) -> String {
    let parts: Vec<String> = a.iter().map(|x| format!("{:+.3}", x + 0.0)).collect();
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
            "    {:<3} {:<26} {:<26} {:>8.1} {:>10.1}",
            i + 1,
            v(&a.r),
            v(&a.p),
            a.phi_deg,
            a.thrust_max
        );
    }
    let _ = writeln!(
        s,
        "  mass {:.3} kg, weight {:.2} N, total thrust {:.1} N, thrust/weight {:.2}",
        r.mass_total, r.weight, r.thrust_max_total, r.thrust_to_weight
    );
    if let Some(fc) = &r.force_closure {
        let margin = match fc.angle_margin_deg {
            Some(a) if a >= 0.0 => format!("; every cone could shrink by {a:.2} deg and keep it"),
            Some(a) => format!("; every cone would have to widen by {:.2} deg", -a),
            None => String::new(),
        };
        let _ = writeln!(
            s,
            "  force closure (Prop. 2): {} (internal-force margin s* = {:.4}{margin})",
            if fc.holds {
                "holds: every wrench direction can be produced under the cones"
            } else {
                "does not hold"
            },
            fc.internal_force_margin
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
            v.map_or("cannot hover".to_owned(), |x| format!("{x:.2} {unit}"))
        };
        for c in &r.capability {
            let rp = c
                .tilted_roll_pitch_deg
                .map_or(String::new(), |(a, b)| format!("{a:+.1}, {b:+.1}"));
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

    #[test]
    fn unknown_preset_lists_names() {
        let e = preset("s3qtt").unwrap_err();
        assert!(e.contains("s2qt-prototype, s2qt-ideal, s3qt"), "{e}");
        assert!(e.contains("did you mean `s3qt`"), "{e}");
    }
}
