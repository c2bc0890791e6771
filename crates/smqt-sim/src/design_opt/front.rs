//! The Pareto front of the guaranteed tip force $F$ against the force-closure margin $m$
//! (`[pareto]`, feature `optimize`).
//!
//! **The second objective.** $m$ is `smqt_core::design::force_closure`'s angular margin: every
//! cone may narrow by $m$ (rad) and the design keeps force closure (Prop. 2), so it is how much
//! play, wear or a stop set short the joints tolerate before some wrench direction is lost. A
//! wider cone buys both $F$ and $m$, but where a cone's axis points trades them: axes tilted
//! outward hold larger sideways tip loads, axes facing each other give internal forces more
//! room.
//!
//! **ε-constraint searches** (the classical method for a front that need not be convex, where a
//! weighted sum of the two would find only the convex hull): with $K$ = `pareto.points`,
//! 1. $A$: the design file's search, $\max F$ (the outcome's best design), margin $m_A$ (0
//!    when $A$ has no closure);
//! 2. $B$: $\max m$ from $A$; margin $m_B$;
//! 3. for $k = 1..K-2$: $\max F$ s.t. $m \ge \varepsilon_k$,
//!    $\varepsilon_k = m_A + (m_B - m_A)\,k/(K-1)$, each started from $B$ (feasible for every
//!    floor: a search started below its floor ranks its samples by $m$ alone, as $B$'s does,
//!    until one crosses it) and kept no worse than the previous point (a design below the floor costs $1 + (\varepsilon_k - m)/(\pi/2)$,
//!    graded: [`Goal`]).
//!
//! Each search has the file's algorithm, seed and budget, so the front costs $K - 1$ searches
//! beyond the main one. An ε-search that finds no design on or above its floor adds no point
//! (so the front may have fewer than $K$). Every design found is scored on both objectives, and a design another
//! one beats on both (≥ on both, > on one) is marked dominated: the searches are heuristics and a
//! later one may find a design that beats an earlier one.

use serde::Serialize;
use smqt_core::Real;

use super::problem::Goal;

#[cfg(feature = "optimize")]
use super::problem::Problem;
#[cfg(feature = "optimize")]
use super::search::search;
#[cfg(feature = "optimize")]
use super::spec::OptimizerSpec;
use crate::scenario::AttachmentSpec;

/// One design of the front.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrontPoint {
    /// The search's floor on the margin (deg); `None` for the two ends ($\max F$, $\max m$).
    pub floor_deg: Option<f64>,
    /// The guaranteed tip force (N); `None` if the design cannot hover level.
    pub guaranteed: Option<f64>,
    /// The force-closure margin (deg); `None` without closure.
    pub closure_margin_deg: Option<f64>,
    /// Another design of the front is at least as good on both objectives and better on one.
    pub dominated: bool,
    /// The design (tool frame: r m, unit p, φ deg).
    pub attachments: Vec<AttachmentSpec>,
}

/// Both objectives of the point `x` (force, margin in rad).
#[cfg(feature = "optimize")]
fn score<const N: usize>(problem: &Problem<N>, x: &[Real]) -> (Option<Real>, Option<Real>) {
    let mut both = problem.clone();
    both.goal = super::problem::Goal::ForceWithMargin {
        floor: Real::NEG_INFINITY,
    };
    let e = both.evaluate(x);
    if e.infeasible.is_some() && e.margin.is_none() {
        // no closure: the force without it (the file's own constraints)
        let mut plain = problem.clone();
        plain.goal = Goal::Force;
        let e = plain.evaluate(x);
        return (e.guaranteed.map(|g| g.value), None);
    }
    (e.guaranteed.map(|g| g.value), e.margin)
}

/// The front ([`FrontPoint`]s by the margin, lowest first: $A$ first; a design found by two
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
    margin_only.goal = Goal::Margin;
    let b = keep_start_if_better(&margin_only, search(&margin_only, opt, best)?, best);
    spent += b.evaluations;
    let m_b = score(problem, &b.x).1.unwrap_or(0.0);
    let mut from = best.to_vec();
    for k in 1..points.saturating_sub(1) {
        let floor = m_a + (m_b - m_a) * (k as Real) / ((points - 1) as Real);
        let mut p = problem.clone();
        p.goal = Goal::ForceWithMargin { floor };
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
            FrontPoint {
                floor_deg: floor.map(Real::to_degrees),
                guaranteed: *f,
                closure_margin_deg: m.map(Real::to_degrees),
                dominated,
                attachments: attachments(x),
            }
        })
        .collect();
    let mut out = out;
    // by the margin, A first (every other point's margin is at least A's: its floor, or B's
    // search kept no worse than A)
    out.sort_by(|a, b| {
        let m = |p: &FrontPoint| p.closure_margin_deg.unwrap_or(-1.0);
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
