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

pub mod envelope;
pub mod problem;
#[cfg(feature = "optimize")]
pub mod search;
pub mod spec;
#[cfg(all(test, feature = "optimize"))]
mod tests;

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

/// Parses and checks a design file's text: the file, its number of quadrotors N, or the located
/// error (`file:line:column: key: message`, source line, hint), as for scenario files.
pub fn parse(file: &str, text: &str) -> Result<(DesignFile, usize), Box<Diagnostic>> {
    let f: DesignFile = toml::from_str(text)
        .map_err(|e| Box::new(with_doc_hint(toml_diagnostic(file, text, &e))))?;
    let located = |e: &ScenarioError| Box::new(with_doc_hint(locate_validation(file, text, e, "")));
    let n = match f.quadrotors {
        Some(q) => usize::try_from(q).unwrap_or(usize::MAX),
        None => f.model.quad_count().map_err(|e| located(&e))?,
    };
    if !crate::sizes::is_supported(n) {
        return Err(located(&ScenarioError::new(
            if f.quadrotors.is_some() {
                "quadrotors"
            } else {
                "model.attachments"
            },
            unsupported_message(n),
        )));
    }
    f.validate(n).map_err(|e| located(&e))?;
    let model = AnyModel::from_spec(&start_spec(&f, n)).map_err(|e| located(&e))?;
    // the quadrotors, the tool and gravity are not searched: a base model that cannot lift its
    // weight is refused here, before the search, by the scenarios' rule
    crate::with_model!(&model, m => crate::preflight::check_weight(
        m.gravity(),
        m.mass_total(),
        m.thrust_max().iter().sum(),
    ))
    .map_err(|e| located(&e))?;
    Ok((f, n))
}

/// The start design's model: the base model when it has N quadrotors, else the base with N
/// attachments evenly spaced on a circle about the tool's D axis (the axis of `rotational`
/// symmetry) at the box's mid height: of the radius of the box centre's distance from the axis,
/// or half the box's smaller horizontal side when the box is centred on the axis; axes radial
/// at mid tilt, mid half-angle. This is the evenly spaced layout.
pub fn start_spec(f: &DesignFile, n: usize) -> ModelSpec {
    if f.model.quad_count().ok() == Some(n) {
        return f.model.clone();
    }
    let b = &f.attachment;
    let mid = |r: [f64; 2]| 0.5 * (r[0] + r[1]);
    let c = [0, 1, 2].map(|k| 0.5 * (b.r_min[k] + b.r_max[k]));
    let off_axis = c[0].hypot(c[1]);
    // a centre closer to the axis than 1 µm counts as on it (the model's coincidence bound)
    let (radius, th0) = if off_axis > 1e-6 {
        (off_axis, c[1].atan2(c[0]))
    } else {
        (
            0.5 * (b.r_max[0] - b.r_min[0]).min(b.r_max[1] - b.r_min[1]),
            0.0,
        )
    };
    let (tilt, phi) = (mid(b.tilt_deg).to_radians(), mid(b.phi_deg));
    let attachments = (0..n)
        .map(|i| {
            let th = th0 + 2.0 * core::f64::consts::PI * (i as f64) / (n as f64);
            AttachmentSpec {
                r: [radius * th.cos(), radius * th.sin(), c[2]],
                p: [tilt.sin() * th.cos(), tilt.sin() * th.sin(), tilt.cos()],
                phi_deg: phi,
            }
        })
        .collect();
    ModelSpec {
        attachments: Some(attachments),
        ..f.model.clone()
    }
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
    /// The start design.
    pub before: DesignSummary,
    /// The best design found.
    pub after: DesignSummary,
    /// The best design's variables that sit on a bound.
    pub active_bounds: Vec<String>,
    /// The best design as a scenario `[model]` table.
    pub model: ModelSpec,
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

/// Runs the optimisation of a parsed file ([`parse`]) for its N quadrotors.
#[cfg(feature = "optimize")]
pub fn optimize(f: &DesignFile, n: usize) -> Result<Outcome, String> {
    crate::with_quad_count!(n, N => optimize_n::<N>(f), else Err(unsupported_message(n)))
}

/// The problem of a parsed file for N quadrotors (the start design is its base).
pub fn problem<const N: usize>(f: &DesignFile) -> Result<Problem<N>, String> {
    let base = start_spec(f, N)
        .params::<N>()
        .map_err(|e| format!("{}: {}", e.path, e.message))?;
    Ok(Problem::new(f, base))
}

#[cfg(feature = "optimize")]
fn optimize_n<const N: usize>(f: &DesignFile) -> Result<Outcome, String> {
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
    Ok(Outcome {
        quadrotors: N,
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
        before,
        after,
        active_bounds: problem.active_bounds(&result.x),
        model,
    })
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
