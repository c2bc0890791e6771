//! The design file's value checks ([`DesignFile::validate`]): every key the format has, each
//! error naming it (`attachment.each[1].phi_deg[1]`; the caller locates the key in the file).
//! The structs and their defaults are in [`super::spec`].

use super::spec::*;
use crate::error::ScenarioError;

fn err(path: impl Into<String>, message: impl Into<String>) -> ScenarioError {
    ScenarioError::new(path, message)
}

/// `[lo, hi]` finite, ordered and within `[min, max]` (`min_open`: lo > min).
fn range(
    path: &str,
    r: &[f64; 2],
    min: f64,
    max: f64,
    min_open: bool,
) -> Result<(), ScenarioError> {
    for (k, x) in r.iter().enumerate() {
        let below = if min_open { *x <= min } else { *x < min };
        if !x.is_finite() || below || *x > max {
            let lo = if min_open { "(" } else { "[" };
            return Err(err(
                format!("{path}[{k}]"),
                format!("must be in {lo}{min}, {max}] (got {x})"),
            ));
        }
    }
    if r[0] > r[1] {
        return Err(err(
            format!("{path}[1]"),
            format!(
                "the upper end must be ≥ the lower end {} (got {})",
                r[0], r[1]
            ),
        ));
    }
    Ok(())
}

/// The key of an attachment bound: `attachment.{field}`, or `attachment.each[i].{field}` when
/// free attachment i's table gives it.
#[derive(Clone, Copy)]
struct BoundKeys<'a> {
    each: Option<(usize, &'a AttachmentOverride)>,
}

impl BoundKeys<'_> {
    fn given(&self, field: &str) -> bool {
        self.each.is_some_and(|(_, o)| match field {
            "r_min" => o.r_min.is_some(),
            "r_max" => o.r_max.is_some(),
            "tilt_deg" => o.tilt_deg.is_some(),
            "azimuth_deg" => o.azimuth_deg.is_some(),
            _ => o.phi_deg.is_some(),
        })
    }
    fn of(&self, field: &str) -> String {
        match self.each {
            Some((i, _)) if self.given(field) => format!("attachment.each[{i}].{field}"),
            _ => format!("attachment.{field}"),
        }
    }
}

fn check_box(r_min: &[f64; 3], r_max: &[f64; 3], keys: BoundKeys) -> Result<(), ScenarioError> {
    for k in 0..3 {
        for (name, v) in [("r_min", r_min[k]), ("r_max", r_max[k])] {
            if !(v.is_finite() && v.abs() <= MAX_EXTENT_M) {
                return Err(err(
                    format!("{}[{k}]", keys.of(name)),
                    format!(
                        "must be within ±{MAX_EXTENT_M} m of the tool's centre of mass (got {})",
                        smqt_core::shown::Num(v)
                    ),
                ));
            }
        }
        if r_min[k] > r_max[k] {
            // the key given last is at fault: an attachment's own r_min against the shared r_max
            let (lo, hi) = (keys.of("r_min"), keys.of("r_max"));
            return Err(if keys.given("r_min") && !keys.given("r_max") {
                err(
                    format!("{lo}[{k}]"),
                    format!("must be ≤ {hi}[{k}] = {} (got {})", r_max[k], r_min[k]),
                )
            } else {
                err(
                    format!("{hi}[{k}]"),
                    format!("must be ≥ {lo}[{k}] = {} (got {})", r_min[k], r_max[k]),
                )
            });
        }
    }
    Ok(())
}

/// The angle ranges of one attachment's bounds (`box_too`: and its box).
fn check_bounds(b: &GeneratorBounds, keys: BoundKeys, box_too: bool) -> Result<(), ScenarioError> {
    if box_too {
        check_box(&b.r_box.0, &b.r_box.1, keys)?;
    }
    range(&keys.of("tilt_deg"), &b.tilt_deg, 0.0, 180.0, false)?;
    range(
        &keys.of("azimuth_deg"),
        &b.azimuth_deg,
        -360.0,
        360.0,
        false,
    )?;
    if b.azimuth_deg[1] - b.azimuth_deg[0] > 360.0 {
        return Err(err(
            keys.of("azimuth_deg"),
            "the range may span at most 360 degrees",
        ));
    }
    range(&keys.of("phi_deg"), &b.phi_deg, 0.0, 90.0, true)
}

impl DesignFile {
    /// Checks every value the file format has (the model is checked when it is built); the
    /// error names the key.
    pub fn validate(&self, n: usize) -> Result<(), ScenarioError> {
        let b = &self.attachment;
        let shared = BoundKeys { each: None };
        match (b.r_min, b.r_max, b.outline.is_empty()) {
            (Some(lo), Some(hi), true) => check_box(&lo, &hi, shared)?,
            (None, None, false) => self.check_outline(n)?,
            (None, None, true) => {
                return Err(err(
                    "attachment",
                    "give the joint points' box (r_min and r_max) or a tool outline (outline)",
                ))
            }
            (_, _, false) => {
                return Err(err(
                    "attachment.outline",
                    "give a box (r_min, r_max) or an outline, not both",
                ))
            }
            (None, Some(_), true) => {
                return Err(err("attachment.r_min", "missing (r_max is given)"))
            }
            (Some(_), None, true) => {
                return Err(err("attachment.r_max", "missing (r_min is given)"))
            }
        }
        check_bounds(&b.shared(), shared, false)?;
        if let Some(why) = self.symmetry.refusal(n) {
            return Err(err("symmetry", why));
        }
        self.check_each(n)?;
        let c = &self.constraints;
        if !(c.min_separation.is_finite() && (0.0..=2.0 * MAX_EXTENT_M).contains(&c.min_separation))
        {
            return Err(err(
                "constraints.min_separation",
                format!(
                    "must be a distance from 0 to {} m, the widest the attachment box can be (got {})",
                    2.0 * MAX_EXTENT_M,
                    smqt_core::shown::Num(c.min_separation)
                ),
            ));
        }
        if let Some(r) = c.rotor_radius {
            if !(r.is_finite() && r > 0.0 && r <= MAX_EXTENT_M) {
                return Err(err(
                    "constraints.rotor_radius",
                    format!(
                        "must be a propeller radius in (0, {MAX_EXTENT_M}] m (got {})",
                        smqt_core::shown::Num(r)
                    ),
                ));
            }
        }
        if let Some(m) = c.max_total_mass {
            if !(m.is_finite() && m > 0.0) {
                return Err(err(
                    "constraints.max_total_mass",
                    format!("must be a mass > 0 kg (got {})", smqt_core::shown::Num(m)),
                ));
            }
        }
        if let Some(p) = &self.pareto {
            if !(2..=20).contains(&p.points) {
                return Err(err(
                    "pareto.points",
                    format!(
                        "must be in 2..=20 designs, both ends included (got {})",
                        p.points
                    ),
                ));
            }
        }
        validate_directions("objective", &self.objective)?;
        if let Some(ParetoSpec {
            objective: SecondObjective::TipForce(o),
            ..
        }) = &self.pareto
        {
            validate_directions("pareto.objective.tip-force", o)?;
        }
        let o = &self.optimizer;
        if o.budget < 1 || o.budget > o.max_budget {
            return Err(err(
                "optimizer.budget",
                format!(
                    "must be in 1..={} evaluations (got {}); raise optimizer.max_budget for a longer search",
                    o.max_budget, o.budget
                ),
            ));
        }
        if let Some(p) = o.population {
            if p < 2 || p > o.budget {
                return Err(err(
                    "optimizer.population",
                    format!("must be in 2..=budget ({}) (got {p})", o.budget),
                ));
            }
        }
        if !(o.initial_step.is_finite() && o.initial_step > 0.0 && o.initial_step <= 1.0) {
            return Err(err(
                "optimizer.initial_step",
                format!("must be in (0, 1] (got {})", o.initial_step),
            ));
        }
        Ok(())
    }

    /// `[[attachment.each]]`: one table per free attachment, each checked as the shared bounds
    /// are, the errors at its own keys.
    fn check_each(&self, n: usize) -> Result<(), ScenarioError> {
        let b = &self.attachment;
        let free = self.symmetry.free(n);
        if !b.each.is_empty() && b.each.len() != free {
            return Err(err(
                "attachment.each",
                format!(
                    "{} tables, but N = {n} with symmetry `{}` has {free} free attachment{}: \
                     give exactly {free} [[attachment.each]] tables, one per free attachment, or none",
                    b.each.len(),
                    self.symmetry.name(),
                    if free == 1 { "" } else { "s" }
                ),
            ));
        }
        let on_outline = !b.outline.is_empty();
        for (i, o) in b.each.iter().enumerate() {
            let keys = BoundKeys { each: Some((i, o)) };
            if on_outline && (o.r_min.is_some() || o.r_max.is_some()) {
                let field = if o.r_min.is_some() { "r_min" } else { "r_max" };
                return Err(err(
                    keys.of(field),
                    "the joints lie on attachment.outline: an attachment's own box needs the \
                     shared bounds to be a box (r_min, r_max), not an outline",
                ));
            }
            check_bounds(&b.of_generator(i), keys, !on_outline)?;
        }
        Ok(())
    }

    fn check_outline(&self, n: usize) -> Result<(), ScenarioError> {
        let o = &self.attachment.outline;
        if o.len() < 3 || o.len() > MAX_OUTLINE_VERTICES {
            return Err(err(
                "attachment.outline",
                format!(
                    "a closed polygon needs 3 to {MAX_OUTLINE_VERTICES} vertices (got {})",
                    o.len()
                ),
            ));
        }
        for (j, v) in o.iter().enumerate() {
            for (k, x) in v.iter().enumerate() {
                if !(x.is_finite() && x.abs() <= MAX_EXTENT_M) {
                    return Err(err(
                        format!("attachment.outline[{j}][{k}]"),
                        format!(
                            "must be within ±{MAX_EXTENT_M} m of the tool's centre of mass (got {})",
                            smqt_core::shown::Num(*x)
                        ),
                    ));
                }
            }
            let next = &o[(j + 1) % o.len()];
            // consecutive vertices 1 µm apart at least (the model's coincidence bound)
            if (0..3).map(|k| (next[k] - v[k]).powi(2)).sum::<f64>().sqrt() < 1e-6 {
                return Err(err(
                    format!("attachment.outline[{}]", (j + 1) % o.len()),
                    format!("coincides with vertex {j}: an edge needs two distinct ends"),
                ));
            }
        }
        // a symmetry's derived joints stay on the tool only if it maps the outline onto itself
        // (to 1 µm, the model's coincidence bound)
        let outline = super::outline::Outline::new(o);
        let fits = match self.symmetry {
            Symmetry::None => true,
            Symmetry::Rotational => outline.has_rotational_symmetry(n, 1e-6),
            Symmetry::Mirror => outline.has_mirror_symmetry(1e-6),
            Symmetry::Dihedral => {
                outline.has_rotational_symmetry(n / 2, 1e-6) && outline.has_mirror_symmetry(1e-6)
            }
        };
        if !fits {
            return Err(err(
                "symmetry",
                format!(
                    "the outline is not {} symmetric: the derived joint points would leave it",
                    match self.symmetry {
                        Symmetry::Rotational => format!("{n}-fold rotationally"),
                        Symmetry::Dihedral => format!("{}-fold rotationally and mirror", n / 2),
                        _ => "mirror".into(),
                    }
                ),
            ));
        }
        Ok(())
    }
}

/// Checks a direction set (`[objective]`, or a Pareto front's second tip force
/// `[pareto.objective.tip-force]`, which has the same keys): the errors name the key under
/// `prefix`.
fn validate_directions(prefix: &str, o: &ObjectiveSpec) -> Result<(), ScenarioError> {
    let nonzero = |path: &str, v: &[f64; 3]| -> Result<(), ScenarioError> {
        for (k, x) in v.iter().enumerate() {
            if !x.is_finite() {
                return Err(err(
                    format!("{path}[{k}]"),
                    format!("must be finite (got {x})"),
                ));
            }
        }
        // a direction is normalised: 1e-9 of a unit is below any meaningful input
        if v.iter().map(|x| x * x).sum::<f64>().sqrt() < 1e-9 {
            return Err(err(path, "must be a non-zero vector"));
        }
        Ok(())
    };
    match o.directions {
        DirectionKind::Sphere | DirectionKind::Hemisphere => {
            if o.points < 1 || o.points > o.max_points {
                return Err(err(
                    format!("{prefix}.points"),
                    format!(
                        "must be in 1..={} (got {}); raise {prefix}.max_points for a finer set",
                        o.max_points, o.points
                    ),
                ));
            }
            if !o.task.is_empty() {
                return Err(err(
                    format!("{prefix}.task"),
                    "task directions are used with `directions = \"tasks\"` only",
                ));
            }
            if o.directions == DirectionKind::Hemisphere {
                nonzero(&format!("{prefix}.axis"), &o.axis)?;
            }
        }
        DirectionKind::Tasks => {
            if o.task.is_empty() {
                return Err(err(
                    format!("{prefix}.task"),
                    format!("`directions = \"tasks\"` needs at least one [[{prefix}.task]]"),
                ));
            }
            if o.task.len() as u64 > o.max_points {
                return Err(err(
                    format!("{prefix}.task"),
                    format!(
                        "at most {prefix}.max_points = {} tasks (got {})",
                        o.max_points,
                        o.task.len()
                    ),
                ));
            }
            for (k, t) in o.task.iter().enumerate() {
                nonzero(&format!("{prefix}.task[{k}].direction"), &t.direction)?;
                if !(t.weight.is_finite() && t.weight > 0.0) {
                    return Err(err(
                        format!("{prefix}.task[{k}].weight"),
                        format!("must be a finite number > 0 (got {})", t.weight),
                    ));
                }
            }
        }
    }
    Ok(())
}
