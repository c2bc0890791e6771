//! The Pareto front of the guaranteed tip force $F$ against a second objective $G$
//! (`[pareto]`, feature `optimize`): the force-closure margin $m$ or the guaranteed tip force
//! $F_2$ over a second direction set.
//!
//! **The closure margin.** $m$ is `smqt_core::design::force_closure`'s angular margin: every
//! cone may narrow by $m$ (rad) and the design keeps force closure (Prop. 2), so it is how much
//! play, wear or a stop set short the joints tolerate before some wrench direction is lost. A
//! wider cone buys both $F$ and $m$, but where a cone's axis points trades them: axes tilted
//! outward hold larger sideways tip loads, axes facing each other give internal forces more
//! room.
//!
//! **A second tip force.** $F_2 = \min_k \alpha_k / w_k$ over the directions of
//! `[pareto.objective.tip-force]` (the keys of `[objective]`), with the file's constraints as
//! for $F$: e.g. the all-direction guarantee $F$ against the force along the task's few
//! directions, which a layout specialised for them holds far more of.
//!
//! **ε-constraint searches** (the classical method for a front that need not be convex, where a
//! weighted sum of the two would find only the convex hull): with $K$ = `pareto.points`,
//! 1. $A$: the design file's search, $\max F$ (the outcome's best design), $G_A$ (0 when $A$
//!    has no closure, or cannot hover);
//! 2. $B$: $\max G$ from $A$; $G_B$;
//! 3. for $k = 1..K-2$: $\max F$ s.t. $G \ge \varepsilon_k$,
//!    $\varepsilon_k = G_A + (G_B - G_A)\,k/(K-1)$, each started from $B$ (feasible for every
//!    floor: a search started below its floor ranks its samples by $G$ alone, as $B$'s does,
//!    until one crosses it) and kept no worse than the previous point (a design below the floor
//!    costs $1 + (\varepsilon_k - m)/(\pi/2)$ or $1 + (\varepsilon_k - F_2)/\varepsilon_k$,
//!    graded: [`Goal`]).
//!
//! Each search has the file's algorithm, seed and budget, so the front costs $K - 1$ searches
//! beyond the main one. An ε-search that finds no design on or above its floor adds no point
//! (so the front may have fewer than $K$). Every design found is scored on both objectives, and a design another
//! one beats on both (≥ on both, > on one) is marked dominated: the searches are heuristics and a
//! later one may find a design that beats an earlier one.

use serde::Serialize;
use smqt_core::Real;

use super::problem::{Goal, Second};

#[cfg(feature = "optimize")]
use super::problem::Problem;
#[cfg(feature = "optimize")]
use super::search::search;
#[cfg(feature = "optimize")]
use super::spec::OptimizerSpec;
use crate::scenario::AttachmentSpec;

/// What a front's second objective is, for its readers (the report, the figure, `--json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrontObjective {
    /// `closure-margin` or `tip-force` (the `[pareto]` objective).
    pub name: String,
    /// What it measures, e.g. "force-closure margin".
    pub label: String,
    /// The unit of [`FrontPoint::second`] and [`FrontPoint::floor`]: `deg` or `N`.
    pub unit: String,
    /// A tip force's directions (world NED, unit); empty for the margin.
    pub directions: Vec<[f64; 3]>,
    /// Their weights.
    pub weights: Vec<f64>,
}

impl FrontObjective {
    /// The description of `second`.
    pub fn of(second: &Second) -> Self {
        match second {
            Second::ClosureMargin => Self {
                name: "closure-margin".into(),
                label: "force-closure margin".into(),
                unit: "deg".into(),
                directions: Vec::new(),
                weights: Vec::new(),
            },
            Second::TipForce(d) => Self {
                name: "tip-force".into(),
                label: format!(
                    "guaranteed tip force over the front's {} direction{}",
                    d.len(),
                    if d.len() == 1 { "" } else { "s" }
                ),
                unit: "N".into(),
                directions: d
                    .iter()
                    .map(|w| [w.direction.x, w.direction.y, w.direction.z])
                    .collect(),
                weights: d.iter().map(|w| w.weight).collect(),
            },
        }
    }
}

/// One design of the front.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrontPoint {
    /// The search's floor on the margin (deg), for a closure-margin front; `None` for the two
    /// ends ($\max F$, $\max m$) and for a tip-force front (its floor: [`Self::floor`]).
    pub floor_deg: Option<f64>,
    /// The guaranteed tip force (N); `None` if the design cannot hover level.
    pub guaranteed: Option<f64>,
    /// The design's force-closure margin (deg); `None` without closure.
    pub closure_margin_deg: Option<f64>,
    /// The second objective in [`FrontObjective::unit`] (deg, N): the margin again for a
    /// closure-margin front, $F_2$ for a tip-force front; `None` when not reached.
    pub second: Option<f64>,
    /// The search's floor on the second objective, in that unit; `None` for the two ends.
    pub floor: Option<f64>,
    /// Another design of the front is at least as good on both objectives and better on one.
    pub dominated: bool,
    /// The design (tool frame: r m, unit p, φ deg).
    pub attachments: Vec<AttachmentSpec>,
}

/// Both objectives of the point `x` (force N, the second objective in SI: rad, N).
#[cfg(feature = "optimize")]
fn score<const N: usize>(problem: &Problem<N>, x: &[Real]) -> (Option<Real>, Option<Real>) {
    let mut both = problem.clone();
    both.goal = Goal::ForceWithFloor {
        floor: Real::NEG_INFINITY,
    };
    let e = both.evaluate(x);
    if e.infeasible.is_some() && e.second.is_none() {
        // no closure: the force without it (the file's own constraints)
        let mut plain = problem.clone();
        plain.goal = Goal::Force;
        let e = plain.evaluate(x);
        return (e.guaranteed.map(|g| g.value), None);
    }
    (e.guaranteed.map(|g| g.value), e.second)
}

/// The closure margin of the point `x` (rad), `None` without closure: for a tip-force front,
/// whose score does not compute it.
#[cfg(feature = "optimize")]
fn margin_of<const N: usize>(problem: &Problem<N>, x: &[Real]) -> Option<Real> {
    let model = smqt_core::SmqtModel::new(problem.params(problem.attachments(x))).ok()?;
    let c = smqt_core::design::force_closure(&model).ok()?;
    c.holds.then(|| c.angle_margin.unwrap_or(0.0))
}

/// The front ([`FrontPoint`]s by the second objective, lowest first: $A$ first; a design found by two
/// searches once) from the main search's best point `best` (module doc). Returns the points and the evaluations spent.
#[cfg(feature = "optimize")]
pub fn front<const N: usize>(
    problem: &Problem<N>,
    opt: &OptimizerSpec,
    best: &[Real],
    points: usize,
    attachments: impl Fn(&[Real]) -> Vec<AttachmentSpec>,
) -> Result<(Vec<FrontPoint>, u64), String> {
    let mut spent = 0;
    let mut found: Vec<(Option<Real>, Vec<Real>)> = vec![(None, best.to_vec())];
    let m_a = score(problem, best).1.unwrap_or(0.0);
    let mut margin_only = problem.clone();
    margin_only.goal = Goal::Second;
    let b = keep_start_if_better(&margin_only, search(&margin_only, opt, best)?, best);
    spent += b.evaluations;
    let m_b = score(problem, &b.x).1.unwrap_or(0.0);
    let mut from = best.to_vec();
    for k in 1..points.saturating_sub(1) {
        let floor = m_a + (m_b - m_a) * (k as Real) / ((points - 1) as Real);
        let mut p = problem.clone();
        p.goal = Goal::ForceWithFloor { floor };
        // from B, which meets every floor (a search started below its floor ranks its samples
        // by the margin alone until one crosses it: it repeats B's ascent), and no worse than
        // the previous point when that one meets this floor too
        let r = keep_start_if_better(&p, search(&p, opt, &b.x)?, &from);
        spent += r.evaluations;
        if r.cost > 0.0 {
            // no design of the search reached the floor: no point of the front (a floor close
            // to m_B is a narrow target)
            continue;
        }
        from = r.x.clone();
        found.push((Some(floor), r.x));
    }
    found.push((None, b.x));
    // a later search may end on an earlier point's design: once each
    let mut unique: Vec<(Option<Real>, Vec<Real>)> = Vec::new();
    for p in found {
        if !unique.iter().any(|q| q.1 == p.1) {
            unique.push(p);
        }
    }
    let scored: Vec<_> = unique
        .into_iter()
        .map(|(floor, x)| {
            let (f, m) = score(problem, &x);
            (floor, f, m, x)
        })
        .collect();
    let key = |f: Option<Real>, m: Option<Real>| (f.unwrap_or(-1.0), m.unwrap_or(-1.0));
    let out: Vec<FrontPoint> = scored
        .iter()
        .map(|(floor, f, m, x)| {
            let (fi, mi) = key(*f, *m);
            let dominated = scored.iter().any(|(_, g, n, _)| {
                let (gj, nj) = key(*g, *n);
                gj >= fi && nj >= mi && (gj > fi || nj > mi)
            });
            // the unit of the second objective: deg for the margin, N for a tip force
            let (second, floor, margin) = match problem.second {
                Second::ClosureMargin => (
                    m.map(Real::to_degrees),
                    floor.map(Real::to_degrees),
                    m.map(Real::to_degrees),
                ),
                Second::TipForce(_) => (*m, *floor, margin_of(problem, x).map(Real::to_degrees)),
            };
            FrontPoint {
                floor_deg: (problem.second == Second::ClosureMargin)
                    .then_some(floor)
                    .flatten(),
                guaranteed: *f,
                closure_margin_deg: margin,
                second,
                floor,
                dominated,
                attachments: attachments(x),
            }
        })
        .collect();
    let mut out = out;
    // by the second objective, A first (every other point's is at least A's: its floor, or B's
    // search kept no worse than A)
    out.sort_by(|a, b| {
        let m = |p: &FrontPoint| p.second.unwrap_or(-1.0);
        m(a).total_cmp(&m(b))
    });
    Ok((out, spent))
}

/// A search's result, or its start when the start scores better (CMA-ES samples about its
/// start and may never score the start itself: a front's search must not end worse than the
/// design it began from).
#[cfg(feature = "optimize")]
fn keep_start_if_better<const N: usize>(
    problem: &Problem<N>,
    r: super::search::SearchResult,
    start: &[Real],
) -> super::search::SearchResult {
    let cost = problem.evaluate(start).cost;
    if cost < r.cost {
        super::search::SearchResult {
            x: start.to_vec(),
            cost,
            evaluations: r.evaluations + 1,
            ..r
        }
    } else {
        r
    }
}
