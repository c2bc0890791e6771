//! Design optimisation (issue #23, docs/DESIGN_OPTIMISATION.md): where the quadrotors attach to
//! the tool, how their joints point and how wide their cones are, chosen to maximise the
//! guaranteed tip force (`smqt_core::design::guaranteed_tip_force`) over a direction set.
//!
//! - [`spec`]: the design file (`DESIGN.toml`), parsed with `deny_unknown_fields` and refused
//!   with `file:line:column`, key and hint by [`parse`] (the scenario files' machinery,
//!   [`crate::scenario::diagnostic`]);
//! - [`problem`]: the decision variables, symmetry, constraints and the penalised cost;
//! - `search` (feature `optimize`): CMA-ES or particle swarm, seeded, parallel, reproducible;
//! - [`optimize`]: the whole run, its before/after [`Outcome`], and [`scenario_toml`], the best
//!   design as a scenario that `smqt check` and `smqt run` accept.

pub mod clearance;
pub mod envelope;
pub mod front;
pub mod outline;
pub mod problem;
#[cfg(feature = "optimize")]
pub mod search;
pub mod spec;
mod spec_check;
#[cfg(all(test, feature = "optimize"))]
mod tests;
#[cfg(all(test, feature = "optimize"))]
mod tests_bounds;
#[cfg(all(test, feature = "optimize"))]
mod tests_front;
#[cfg(all(test, feature = "optimize"))]
mod tests_symmetry;

use serde::Serialize;
use smqt_core::design;
use smqt_core::model::ModelParams;
use smqt_core::{Rot3, SmqtModel};

use crate::error::ScenarioError;
use crate::scenario::diagnostic::{locate_validation, toml_diagnostic, Diagnostic};
use crate::scenario::{AttachmentSpec, ModelSpec, Scenario};
use crate::sizes::{unsupported_message, AnyModel};
use problem::Problem;
use spec::DesignFile;

/// Where the keys are documented (the hint of every located error outside `[model]`).
pub const DOC: &str = "docs/DESIGN_OPTIMISATION.md";

fn with_doc_hint(mut d: Diagnostic) -> Diagnostic {
    let in_model = d
        .key_path
        .as_deref()
        .is_some_and(|p| p == "model" || p.starts_with("model.") || p.starts_with("model["));
    if !in_model {
        if let Some(h) = &d.hint {
            d.hint = Some(h.replace("scenarios/README.md", DOC));
        }
    }
    d
}

/// The numbers of quadrotors a design file searches, and those of its range left out.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The counts N searched, lowest first (at least one).
    pub counts: Vec<usize>,
    /// Counts of the range not searched, with the reason (odd with `mirror`, odd or 2 with
    /// `dihedral`, over
    /// `constraints.max_total_mass`, cannot lift its weight).
    pub skipped: Vec<(usize, String)>,
}

/// Parses and checks a design file's text: the file and the counts N it searches ([`Plan`]), or
/// the located error (`file:line:column: key: message`, source line, hint), as for scenario
/// files. With one count (`quadrotors = N` or the base model's), a count the constraints refuse is
/// an error; with a range, such counts are skipped with their reason, and a range that leaves none
/// is an error.
pub fn parse(file: &str, text: &str) -> Result<(DesignFile, Plan), Box<Diagnostic>> {
    let f: DesignFile = toml::from_str(text)
        .map_err(|e| Box::new(with_doc_hint(toml_diagnostic(file, text, &e))))?;
    let located = |e: &ScenarioError| Box::new(with_doc_hint(locate_validation(file, text, e, "")));
    let (lo, hi, ranged) = match f.quadrotors {
        Some(q) => {
            let r = q.counts();
            (
                *r.start(),
                *r.end(),
                matches!(q, spec::QuadrotorCount::Range(_)),
            )
        }
        None => {
            let n = f.model.quad_count().map_err(|e| located(&e))? as u64;
            (n, n, false)
        }
    };
    let key = |k: usize| {
        if !ranged && f.quadrotors.is_none() {
            "model.attachments".to_string()
        } else if ranged {
            format!("quadrotors[{k}]")
        } else {
            "quadrotors".to_string()
        }
    };
    for (k, n) in [(0, lo), (1, hi)] {
        let n = usize::try_from(n).unwrap_or(usize::MAX);
        if !crate::sizes::is_supported(n) {
            return Err(located(&ScenarioError::new(key(k), unsupported_message(n))));
        }
    }
    if lo > hi {
        return Err(located(&ScenarioError::new(
            key(1),
            format!("the range's upper end must be ≥ its lower end {lo} (got {hi})"),
        )));
    }
    let mut plan = Plan {
        counts: Vec::new(),
        skipped: Vec::new(),
    };
    for n in lo as usize..=hi as usize {
        if let (true, Some(why)) = (ranged, f.symmetry.refusal(n)) {
            plan.skipped.push((n, why));
            continue;
        }
        f.validate(n).map_err(|e| located(&e))?;
        match count_refusal(&f, n) {
            Ok(()) => plan.counts.push(n),
            Err(e) if ranged => plan.skipped.push((n, e.message.clone())),
            Err(e) => return Err(located(&e)),
        }
    }
    if plan.counts.is_empty() {
        return Err(located(&ScenarioError::new(
            "quadrotors",
            format!(
                "no count of the range can be searched: {}",
                plan.skipped
                    .iter()
                    .map(|(n, why)| format!("N = {n}: {why}"))
                    .collect::<Vec<_>>()
                    .join("; ")
            ),
        )));
    }
    Ok((f, plan))
}

/// Why N quadrotors cannot be searched, if they cannot: the base model with N of them
/// (the start design) is invalid, cannot lift its weight (the scenarios' rule: the quadrotors,
/// the tool and gravity are not searched), or is over `constraints.max_total_mass`.
fn count_refusal(f: &DesignFile, n: usize) -> Result<(), ScenarioError> {
    let model = AnyModel::from_spec(&start_spec(f, n))?;
    crate::with_model!(&model, m => {
        crate::preflight::check_weight(m.gravity(), m.mass_total(), m.thrust_max().iter().sum())?;
        if let Some(limit) = f.constraints.max_total_mass {
            if m.mass_total() > limit {
                return Err(ScenarioError::new(
                    "constraints.max_total_mass",
                    format!(
                        "the tool and {n} quadrotors weigh {} kg, more than {} kg",
                        smqt_core::shown::Num(m.mass_total()),
                        smqt_core::shown::Num(limit)
                    ),
                ));
            }
        }
        Ok(())
    })
}

/// The start design's model: the base model when it has N quadrotors, else the base with N
/// attachments evenly spaced on a circle about the tool's D axis (the axis of `rotational`
/// symmetry) at the box's mid height: of the radius of the box centre's distance from the axis,
/// or half the box's smaller horizontal side when the box is centred on the axis; axes radial
/// at mid tilt, mid half-angle. This is the evenly spaced layout. With a tool outline the N
/// points are evenly spaced along it instead (arc-length fractions i/N), axes radial. With
/// `dihedral` symmetry the first attachment (the search's generator) is placed half a step on
/// (angle or fraction ½/N), off the mirror plane — on it, its mirror image would coincide with
/// one of its turns — and the others are its images ([`problem::dihedral_image`]); with a box
/// centred on the axis this is the evenly spaced layout again, turned by half a step.
pub fn start_spec(f: &DesignFile, n: usize) -> ModelSpec {
    if f.model.quad_count().ok() == Some(n) {
        return f.model.clone();
    }
    let b = &f.attachment;
    let mid = |r: [f64; 2]| 0.5 * (r[0] + r[1]);
    let (tilt, phi) = (mid(b.tilt_deg).to_radians(), mid(b.phi_deg));
    let (r_min, r_max) = b.r_box();
    let c = [0, 1, 2].map(|k| 0.5 * (r_min[k] + r_max[k]));
    let off_axis = c[0].hypot(c[1]);
    // a centre closer to the axis than 1 µm counts as on it (the model's coincidence bound)
    let (radius, th0) = if off_axis > 1e-6 {
        (off_axis, c[1].atan2(c[0]))
    } else {
        (0.5 * (r_max[0] - r_min[0]).min(r_max[1] - r_min[1]), 0.0)
    };
    let outline = (!b.outline.is_empty()).then(|| outline::Outline::new(&b.outline));
    let half = if f.symmetry == spec::Symmetry::Dihedral {
        0.5
    } else {
        0.0
    };
    let attachments: Vec<AttachmentSpec> = (0..n)
        .map(|i| {
            // (i + 0.0 is i: without `dihedral`, the same numbers as before it existed)
            let th = th0 + 2.0 * core::f64::consts::PI * (i as f64 + half) / (n as f64);
            // on an outline: evenly spaced along it, axes radial from the D axis
            let r = match &outline {
                Some(o) => {
                    let p = o.point((i as f64 + half) / n as f64);
                    [p.x, p.y, p.z]
                }
                None => [radius * th.cos(), radius * th.sin(), c[2]],
            };
            let az = if outline.is_some() {
                r[1].atan2(r[0])
            } else {
                th
            };
            AttachmentSpec {
                r,
                p: [tilt.sin() * az.cos(), tilt.sin() * az.sin(), tilt.cos()],
                phi_deg: phi,
            }
        })
        .collect();
    let attachments = if f.symmetry == spec::Symmetry::Dihedral {
        dihedral_layout(&attachments[0], n)
    } else {
        attachments
    };
    ModelSpec {
        attachments: Some(attachments),
        ..f.model.clone()
    }
}

/// The `dihedral` layout of N attachments generated by `g` (φ in degrees: the map keeps it).
fn dihedral_layout(g: &AttachmentSpec, n: usize) -> Vec<AttachmentSpec> {
    let a = smqt_core::model::Attachment {
        r: g.r.into(),
        p: g.p.into(),
        phi: g.phi_deg,
    };
    (0..n)
        .map(|i| {
            let b = problem::dihedral_image(&a, i, n);
            AttachmentSpec {
                r: b.r.into(),
                p: b.p.into(),
                phi_deg: b.phi,
            }
        })
        .collect()
}

/// One design of the report (the start or the best).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DesignSummary {
    /// The attachments (tool frame: r m, unit p, φ deg).
    pub attachments: Vec<AttachmentSpec>,
    /// The guaranteed tip force $\min_k\alpha_k/w_k$ (N); `None` if infeasible or it cannot
    /// hover level.
    pub guaranteed: Option<f64>,
    /// $\alpha_k$ per direction (N), in the order of [`Outcome::directions`].
    pub per_direction: Vec<f64>,
    /// The binding direction (index into [`Outcome::directions`]).
    pub binding: Option<usize>,
    /// What binds along it at the optimum: `quadrotor i cone` (Γᵢ on its cone, within 1e-4
    /// rad) and `quadrotor i thrust` (|Γᵢ| at λ_max,i, within 1e-5 relative).
    pub binds: Vec<String>,
    /// Smallest distance between two joint points (m).
    pub separation: f64,
    /// Force closure and $s^\star$, when the file requires it.
    pub closure: Option<(bool, f64)>,
    /// Why the design is infeasible, if it is.
    pub infeasible: Option<String>,
}

/// The result of [`optimize`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Outcome {
    /// Number of quadrotors.
    pub quadrotors: usize,
    /// The tool and the N quadrotors (kg).
    pub total_mass: f64,
    /// `cmaes` or `pso`.
    pub algorithm: String,
    /// The seed.
    pub seed: u64,
    /// Searched variables d.
    pub variables: usize,
    /// Objective evaluations spent.
    pub evaluations: u64,
    /// Generations (CMA-ES) or iterations (PSO).
    pub generations: u64,
    /// The objective's directions (world NED, unit).
    pub directions: Vec<[f64; 3]>,
    /// Their weights.
    pub weights: Vec<f64>,
    /// `constraints.min_separation` (m).
    pub min_separation: f64,
    /// `constraints.rotor_radius` (m), when the rotor disks' clearance is checked.
    pub rotor_radius: Option<f64>,
    /// The start design.
    pub before: DesignSummary,
    /// The best design found.
    pub after: DesignSummary,
    /// The best design's variables that sit on a bound.
    pub active_bounds: Vec<String>,
    /// The best design as a scenario `[model]` table.
    pub model: ModelSpec,
    /// Every count of the file's range (one for a single N): its best design's guaranteed force,
    /// or why it was not searched. The outcome above is the count with the largest force.
    pub by_quadrotors: Vec<CountResult>,
    /// With `[pareto]`: the front of the guaranteed force against the second objective for
    /// the best count, by the second objective, lowest first (`front`); empty without.
    pub front: Vec<front::FrontPoint>,
    /// With `[pareto]`: what the front's second objective is (name, unit, directions).
    pub front_objective: Option<front::FrontObjective>,
    /// Evaluations the front's searches spent (beyond `evaluations`).
    pub front_evaluations: u64,
}

/// One count N of a design file's range.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CountResult {
    /// N.
    pub quadrotors: usize,
    /// The tool and N quadrotors (kg).
    pub total_mass: Option<f64>,
    /// The guaranteed tip force of the best design with N (N); `None` if none was feasible.
    pub guaranteed: Option<f64>,
    /// Objective evaluations spent on N.
    pub evaluations: u64,
    /// Why N was not searched (then the other fields are empty).
    pub skipped: Option<String>,
}

fn attachment_specs<const N: usize>(p: &ModelParams<N>) -> Vec<AttachmentSpec> {
    p.attachments
        .iter()
        .map(|a| {
            let u = a.p.normalize();
            AttachmentSpec {
                r: [a.r.x, a.r.y, a.r.z],
                p: [u.x, u.y, u.z],
                phi_deg: a.phi.to_degrees(),
            }
        })
        .collect()
}

fn summary<const N: usize>(problem: &Problem<N>, params: &ModelParams<N>) -> DesignSummary {
    let e = problem.evaluate_params(params);
    let mut binds = Vec::new();
    if let (Some(g), Ok(m)) = (&e.guaranteed, SmqtModel::new(*params)) {
        let dir = &problem.directions[g.binding].direction;
        let w = design::tip_force_direction(&m, &Rot3::identity(), dir);
        if let Ok(Some((_, gammas))) = design::max_load_thrusts(&m, &Rot3::identity(), &w) {
            for (i, gi) in gammas.iter().enumerate() {
                let c = &m.cones()[i];
                let norm = gi.norm();
                if norm > 1e-9 {
                    let angle = (c.axis.dot(gi) / norm).clamp(-1.0, 1.0).acos();
                    if angle >= c.half_angle - 1e-4 {
                        binds.push(format!("quadrotor {} cone", i + 1));
                    }
                }
                if norm >= m.thrust_max()[i] * (1.0 - 1e-5) {
                    binds.push(format!("quadrotor {} thrust", i + 1));
                }
            }
        }
    }
    DesignSummary {
        attachments: attachment_specs(params),
        guaranteed: e.guaranteed.as_ref().map(|g| g.value),
        per_direction: e
            .guaranteed
            .as_ref()
            .map(|g| g.per_direction.clone())
            .unwrap_or_default(),
        binding: e.guaranteed.as_ref().map(|g| g.binding),
        binds,
        separation: e.separation,
        closure: e.closure,
        infeasible: e.infeasible,
    }
}

/// Runs the optimisation of a parsed file ([`parse`]) for each of its counts N, one after the
/// other (each search uses every core), and returns the outcome of the N with the largest
/// guaranteed force (the lowest N of equals), with every count's result.
#[cfg(feature = "optimize")]
pub fn optimize(f: &DesignFile, plan: &Plan) -> Result<Outcome, String> {
    let mut best: Option<(Outcome, Vec<f64>)> = None;
    let mut results = Vec::new();
    for &n in &plan.counts {
        let (o, x) =
            crate::with_quad_count!(n, N => optimize_n::<N>(f), else Err(unsupported_message(n)))?;
        results.push(CountResult {
            quadrotors: n,
            total_mass: Some(o.total_mass),
            guaranteed: o.after.guaranteed,
            evaluations: o.evaluations,
            skipped: None,
        });
        let better = match &best {
            None => true,
            Some((b, _)) => o.after.guaranteed.unwrap_or(-1.0) > b.after.guaranteed.unwrap_or(-1.0),
        };
        if better {
            best = Some((o, x));
        }
    }
    for (n, why) in &plan.skipped {
        results.push(CountResult {
            quadrotors: *n,
            total_mass: None,
            guaranteed: None,
            evaluations: 0,
            skipped: Some(why.clone()),
        });
    }
    results.sort_by_key(|r| r.quadrotors);
    let (mut best, x) = best.ok_or("the design file searches no count of quadrotors")?;
    best.by_quadrotors = results;
    if let Some(p) = &f.pareto {
        let n = best.quadrotors;
        let points = usize::try_from(p.points).unwrap_or(2);
        let (front, objective, spent) = crate::with_quad_count!(n, N => front_n::<N>(f, &x, points),
            else Err(unsupported_message(n)))?;
        best.front = front;
        best.front_objective = Some(objective);
        best.front_evaluations = spent;
    }
    Ok(best)
}

#[cfg(feature = "optimize")]
fn front_n<const N: usize>(
    f: &DesignFile,
    best: &[f64],
    points: usize,
) -> Result<(Vec<front::FrontPoint>, front::FrontObjective, u64), String> {
    let problem = problem::<N>(f)?;
    let (front, spent) = front::front(&problem, &f.optimizer, best, points, |x| {
        attachment_specs(&problem.params(problem.attachments(x)))
    })?;
    Ok((front, front::FrontObjective::of(&problem.second), spent))
}

/// The problem of a parsed file for N quadrotors (the start design is its base).
pub fn problem<const N: usize>(f: &DesignFile) -> Result<Problem<N>, String> {
    let base = start_spec(f, N)
        .params::<N>()
        .map_err(|e| format!("{}: {}", e.path, e.message))?;
    Ok(Problem::new(f, base))
}

#[cfg(feature = "optimize")]
fn optimize_n<const N: usize>(f: &DesignFile) -> Result<(Outcome, Vec<f64>), String> {
    let problem = problem::<N>(f)?;
    let start = problem.start();
    let result = search::search(&problem, &f.optimizer, &start)?;
    let best = problem.params(problem.attachments(&result.x));
    let before = summary(&problem, problem.base());
    let after = summary(&problem, &best);
    let model = ModelSpec {
        attachments: Some(attachment_specs(&best)),
        ..f.model.clone()
    };
    let total_mass = best.tool.mass + best.quadrotors.iter().map(|q| q.mass).sum::<f64>();
    let outcome = Outcome {
        quadrotors: N,
        total_mass,
        algorithm: match f.optimizer.algorithm {
            spec::Algorithm::Cmaes => "cmaes".into(),
            spec::Algorithm::Pso => "pso".into(),
        },
        seed: f.optimizer.seed,
        variables: problem.dimension(),
        evaluations: result.evaluations,
        generations: result.generations,
        directions: problem
            .directions
            .iter()
            .map(|d| [d.direction.x, d.direction.y, d.direction.z])
            .collect(),
        weights: problem.directions.iter().map(|d| d.weight).collect(),
        min_separation: f.constraints.min_separation,
        rotor_radius: f.constraints.rotor_radius,
        before,
        after,
        active_bounds: problem.active_bounds(&result.x),
        model,
        by_quadrotors: Vec::new(),
        front: Vec::new(),
        front_objective: None,
        front_evaluations: 0,
    };
    Ok((outcome, result.x))
}

/// The best design as a scenario file (a 5-s hover at 1.5 m, every other key at its default)
/// that `smqt check` and `smqt run` accept: the base `[model]` with the optimised attachments.
pub fn scenario_toml(f: &DesignFile, outcome: &Outcome) -> Result<String, String> {
    const HOVER: &str = "duration = 5.0\n[model]\npreset = \"s3qt\"\n[reference]\nkind = \"hold\"\ntip = [0.0, 0.0, -1.5]\n";
    let mut s: Scenario = toml::from_str(HOVER).map_err(|e| e.to_string())?;
    s.name = f.name.clone();
    s.description = format!(
        "optimised by `smqt design --optimize` ({}, seed {}, {} evaluations): guaranteed tip force {} N over {} directions",
        outcome.algorithm,
        outcome.seed,
        outcome.evaluations,
        outcome
            .after
            .guaranteed
            .map_or("none".to_string(), |g| format!("{g:.3}")),
        outcome.directions.len()
    );
    s.model = outcome.model.clone();
    s.validate().map_err(|e| {
        format!(
            "the optimised design is not a valid scenario: {}: {}",
            e.path, e.message
        )
    })?;
    let body = s.to_toml_string().map_err(|e| e.to_string())?;
    Ok(format!(
        "# {}: the best design of `smqt design --optimize`, as a scenario (hover at 1.5 m).\n# \
         Every key is documented in scenarios/README.md; the design file's in {DOC}.\n\n{body}",
        crate::show_path::text(&s.name)
    ))
}
