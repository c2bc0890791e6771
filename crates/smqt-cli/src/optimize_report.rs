//! The text report of `smqt design --optimize` (docs/DESIGN_OPTIMISATION.md): the search, the
//! guaranteed tip force and the force per direction before and after, what binds, separation
//! margins and the bounds the best design sits on.

use std::fmt::Write as _;

use smqt_sim::design_opt::{DesignSummary, Outcome};

use crate::design_report::num;

fn force(v: Option<f64>) -> String {
    v.map_or("none".into(), |x| format!("{} N", num(x, 3, false)))
}

fn summary_lines(s: &mut String, label: &str, d: &DesignSummary, o: &Outcome) {
    let _ = writeln!(s, "  {label}: guaranteed tip force {}", force(d.guaranteed));
    if let Some(why) = &d.infeasible {
        let _ = writeln!(s, "    infeasible: {why}");
    }
    if let Some(k) = d.binding {
        let dir = o.directions[k];
        let _ = writeln!(
            s,
            "    binding direction {} ({}, {}, {}){}",
            k + 1,
            num(dir[0], 3, true),
            num(dir[1], 3, true),
            num(dir[2], 3, true),
            if d.binds.is_empty() {
                String::new()
            } else {
                format!(": {} at their limit", d.binds.join(", "))
            }
        );
    }
    let margin = d.separation - o.min_separation;
    let _ = writeln!(
        s,
        "    joint points at least {} m apart (margin {} m over constraints.min_separation)",
        num(d.separation, 3, false),
        num(margin, 3, true)
    );
    if let (Some(r), None) = (o.rotor_radius, &d.infeasible) {
        let _ = writeln!(
            s,
            "    rotor disks (arm + {} m) clear of each other at every tilt inside the cones",
            num(r, 3, false)
        );
    }
    if let Some((holds, m)) = d.closure {
        let _ = writeln!(
            s,
            "    force closure: {} (s* = {})",
            if holds { "holds" } else { "does not hold" },
            num(m, 4, false)
        );
    }
    let _ = writeln!(
        s,
        "    {:<3} {:<26} {:<26} {:>9}",
        "i", "r_i (m)", "p_i", "phi (deg)"
    );
    for (i, a) in d.attachments.iter().enumerate() {
        let v = |x: &[f64; 3]| {
            format!(
                "({}, {}, {})",
                num(x[0], 3, true),
                num(x[1], 3, true),
                num(x[2], 3, true)
            )
        };
        let _ = writeln!(
            s,
            "    {:<3} {:<26} {:<26} {:>9}",
            i + 1,
            v(&a.r),
            v(&a.p),
            num(a.phi_deg, 2, false)
        );
    }
}

/// The report.
pub fn render(o: &Outcome, name: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "design optimisation: {} ({} quadrotors, {} variables, {} directions)",
        smqt_sim::show_path::text(name),
        o.quadrotors,
        o.variables,
        o.directions.len()
    );
    let _ = writeln!(
        s,
        "  search: {} seed {}, {} evaluations in {} generations",
        o.algorithm, o.seed, o.evaluations, o.generations
    );
    if o.by_quadrotors.len() > 1 {
        let _ = writeln!(s, "  counts searched (the best kept):");
        for c in &o.by_quadrotors {
            let what = match (&c.skipped, c.total_mass) {
                (Some(why), _) => format!("not searched: {why}"),
                (None, Some(m)) => format!(
                    "{} kg in all, guaranteed {} ({} evaluations)",
                    num(m, 3, false),
                    force(c.guaranteed),
                    c.evaluations
                ),
                (None, None) => force(c.guaranteed),
            };
            let mark = if c.quadrotors == o.quadrotors {
                "*"
            } else {
                " "
            };
            let _ = writeln!(s, "   {mark} N = {}: {what}", c.quadrotors);
        }
    }
    summary_lines(&mut s, "before (start design)", &o.before, o);
    summary_lines(&mut s, "after (best found)", &o.after, o);
    if o.active_bounds.is_empty() {
        let _ = writeln!(s, "  no variable of the best design sits on a bound");
    } else {
        let _ = writeln!(s, "  on a bound: {}", o.active_bounds.join("; "));
    }
    let second = o.front_objective.as_ref();
    if !o.front.is_empty() {
        let label = second.map_or("force-closure margin", |g| g.label.as_str());
        let _ = writeln!(
            s,
            "  Pareto front, guaranteed force against {label} ({} more evaluations):",
            o.front_evaluations
        );
        let tip_force = second.is_some_and(|g| g.name == "tip-force");
        for (k, p) in o.front.iter().enumerate() {
            let unit = if tip_force { "N" } else { "deg" };
            let floor = p.floor.map_or(String::new(), |f| {
                format!(" (floor {} {unit})", num(f, 3, false))
            });
            let margin = p.closure_margin_deg.map_or("no closure".into(), |m| {
                format!("margin {} deg", num(m, 3, false))
            });
            // a tip-force front: the second force first, the design's margin beside it
            let margin = if tip_force {
                format!(
                    "second {}, {margin}",
                    p.second
                        .map_or("none".into(), |v| format!("{} N", num(v, 3, false)))
                )
            } else {
                margin
            };
            let _ = writeln!(
                s,
                "    {:>2} {}, {}{}{}",
                k + 1,
                force(p.guaranteed),
                margin,
                floor,
                if p.dominated { ", dominated" } else { "" }
            );
        }
    }
    let _ = writeln!(
        s,
        "  tip force held per direction (N; weight; before -> after):"
    );
    for (k, d) in o.directions.iter().enumerate() {
        let at = |x: &DesignSummary| {
            x.per_direction
                .get(k)
                .map_or("-".into(), |v| num(*v, 3, false))
        };
        let _ = writeln!(
            s,
            "    {:>4} ({}, {}, {})  w {}  {:>9} -> {:>9}",
            k + 1,
            num(d[0], 3, true),
            num(d[1], 3, true),
            num(d[2], 3, true),
            num(o.weights[k], 2, false),
            at(&o.before),
            at(&o.after)
        );
    }
    s
}
