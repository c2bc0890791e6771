//! Tests of the design optimisation: located refusals of bad files, the optimiser against a
//! dense grid on a two-parameter slice, reproducibility across thread counts, the best design
//! as a valid scenario.

use super::*;

/// A two-parameter slice of the S3QT design: rotational symmetry, the attachment radius
/// r_x ∈ [0.15, 0.6] m and the common half-angle φ ∈ [30°, 65°] free, everything else fixed at
/// the preset's (height −0.05 m, tilt 30° outward). Six task directions (±N, ±E, ±D at the tip).
pub(super) const SLICE: &str = include_str!("../../../../tests/data/designs/s3qt-slice.toml");

pub(super) fn slice(extra: &str) -> (DesignFile, Plan) {
    let text = SLICE.replace("[optimizer]", &format!("{extra}\n[optimizer]"));
    parse("slice.toml", &text).unwrap()
}

/// The largest `value` over the grid of `n_a` × `n_b` evenly spaced points of [0, 1]² (ends
/// included), with its point: (value, x₀, x₁); `None` values are skipped.
pub(super) fn grid_max(
    n_a: usize,
    n_b: usize,
    value: impl Fn(&[f64; 2]) -> Option<f64>,
) -> (f64, f64, f64) {
    let mut best = (f64::NEG_INFINITY, 0.0, 0.0);
    for a in 0..n_a {
        for b in 0..n_b {
            let x = [a as f64 / (n_a - 1) as f64, b as f64 / (n_b - 1) as f64];
            if let Some(v) = value(&x) {
                if v > best.0 {
                    best = (v, x[0], x[1]);
                }
            }
        }
    }
    best
}

pub(super) fn parse_err(text: &str) -> String {
    parse("d.toml", text).unwrap_err().to_string()
}

#[test]
fn the_slice_has_two_variables() {
    let (f, n) = slice("");
    assert_eq!(n.counts, [3]);
    let p = problem::<3>(&f).unwrap();
    assert_eq!(p.dimension(), 2);
    // the preset is the start: radius 0.45 m and φ = 65° sit at x = (0.667, 1)
    let x0 = p.start();
    assert!(
        (x0[0] - (0.45 - 0.15) / 0.45).abs() < 1e-12 && x0[1] == 1.0,
        "{x0:?}"
    );
}

/// (b) No point of a dense grid beats the optimiser's design by more than the stated tolerance.
/// Tolerance: 0.2 % of the optimiser's force. The grid's points are exact SOCP optima (1e-8
/// relative), so the slack is the optimiser's own convergence at a 150-evaluation budget; the
/// objective is piecewise smooth in (radius, φ), and a search that stalled at a kink or a bound
/// of the wrong side would miss by percents, not 0.2 %.
#[test]
fn a_dense_grid_finds_nothing_better_than_the_optimiser() {
    let (f, _) = slice("");
    let p = problem::<3>(&f).unwrap();
    let grid_best = grid_max(13, 13, |x| p.evaluate(x).guaranteed.map(|g| g.value));
    // CMA-ES at 150 evaluations. (PSO, 20 particles, fails this check even at 1 000
    // evaluations: it stays on the plateau φ < 60° where the upward load is thrust-bound; see
    // docs/DESIGN_OPTIMISATION.md, why CMA-ES is the default.)
    let (f, n) = slice("");
    assert_eq!(f.optimizer.algorithm, spec::Algorithm::Cmaes);
    let out = optimize(&f, &n).unwrap();
    let best = out.after.guaranteed.unwrap();
    assert!(
        grid_best.0 <= best * (1.0 + 2e-3),
        "grid {grid_best:?} beats the optimiser's {best} N ({:?})",
        out.after.attachments[0]
    );
    // and the search did not end below its start
    assert!(best >= out.before.guaranteed.unwrap());
}

/// (d) The same file and seed give the same design on one thread and on two.
#[test]
fn same_seed_same_design_on_one_and_two_threads() {
    for algorithm in ["cmaes", "pso"] {
        let (mut f, n) = slice("");
        f.optimizer.algorithm = match algorithm {
            "cmaes" => spec::Algorithm::Cmaes,
            _ => spec::Algorithm::Pso,
        };
        f.optimizer.budget = 60;
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| optimize(&f, &n).unwrap())
        };
        let (one, two) = (run(1), run(2));
        assert_eq!(one, two, "{algorithm}");
        assert_eq!(one, run(2), "{algorithm}");
    }
}

/// The best design written as a scenario parses, validates and builds with the optimised
/// attachments.
#[test]
fn the_best_design_is_a_valid_scenario() {
    let (mut f, n) = slice("");
    f.optimizer.budget = 20;
    let out = optimize(&f, &n).unwrap();
    let text = scenario_toml(&f, &out).unwrap();
    let s = Scenario::from_toml_source("best.toml", &text).unwrap();
    assert_eq!(s.model, out.model);
    let m = s.model.build::<3>().unwrap();
    assert_eq!(m.params().attachments.len(), 3);
}

/// (c) Bad design files are refused at file:line:column with the key and a hint.
#[test]
fn bad_files_are_located() {
    let e = parse_err(&SLICE.replace("budget = 150", "budjet = 150"));
    assert!(
        e.starts_with("d.toml:24:1: optimizer.budjet: unknown field `budjet`"),
        "{e}"
    );
    assert!(e.contains("did you mean `budget`?"), "{e}");

    let e = parse_err(&SLICE.replace("phi_deg = [30.0, 65.0]", "phi_deg = [30.0, 95.0]"));
    assert!(
        e.starts_with("d.toml:11:18: attachment.phi_deg[1]: must be in (0, 90]"),
        "{e}"
    );
    assert!(e.contains(DOC), "{e}");

    let e = parse_err(&SLICE.replace("r_max = [0.6, 0.0, -0.05]", "r_max = [0.1, 0.0, -0.05]"));
    assert!(
        e.starts_with("d.toml:8:10: attachment.r_max[0]: must be ≥"),
        "{e}"
    );

    let e = parse_err(&SLICE.replace("\"rotational\"", "\"mirror\""));
    assert!(
        e.starts_with("d.toml:3:12: symmetry: `mirror` pairs"),
        "{e}"
    );

    let e = parse_err(&SLICE.replace("\"rotational\"", "\"spiral\""));
    assert!(
        e.starts_with("d.toml:3:12: symmetry: unknown variant `spiral`"),
        "{e}"
    );

    let e = parse_err(&SLICE.replace("budget = 150", "budget = 1000000"));
    assert!(
        e.starts_with("d.toml:24:10: optimizer.budget: must be in 1..=100000"),
        "{e}"
    );
    assert!(e.contains("optimizer.max_budget"), "{e}");

    let e = parse_err(&SLICE.replace("budget = 150", "budget = -1"));
    assert!(e.starts_with("d.toml:24:10: optimizer.budget: "), "{e}");

    let e = parse_err(&SLICE.replace(
        "{ direction = [0.0, 0.0, 1.0] }",
        "{ direction = [0.0, 0.0, 0.0] }",
    ));
    assert!(
        e.starts_with("d.toml:19:17: objective.task[4].direction: must be a non-zero vector"),
        "{e}"
    );

    let e = parse_err(&SLICE.replace(
        "{ direction = [1.0, 0.0, 0.0] }",
        "{ direction = [1.0, 0.0] }",
    ));
    assert!(e.contains("d.toml:17:"), "{e}");
    assert!(e.contains("invalid length 2"), "{e}");

    let e = parse_err(&SLICE.replace(
        "preset = \"s3qt\"",
        "preset = \"s3qt\"\ntip = [0.9, 0.0, nan]",
    ));
    assert!(e.starts_with("d.toml:6:") && e.contains("model.tip"), "{e}");

    let e = parse_err(&SLICE.replace("name = \"slice\"", "name = \"slice\"\nquadrotors = 9"));
    assert!(e.starts_with("d.toml:3:14: quadrotors: "), "{e}");

    let e = parse_err(&SLICE.replace("[attachment]", "[attachments]"));
    assert!(e.contains("unknown field `attachments`"), "{e}");
}

/// A different N from the base model starts from the evenly spaced layout and still builds.
#[test]
fn another_quadrotor_count_starts_evenly_spaced() {
    let (mut f, n) = slice("");
    assert_eq!(n.counts, [3]);
    f.quadrotors = Some(spec::QuadrotorCount::One(4));
    f.attachment.r_min = Some([-0.5, -0.5, -0.05]);
    f.attachment.r_max = Some([0.5, 0.5, -0.05]);
    let p = problem::<4>(&f).unwrap();
    let a = p.base().attachments;
    // r on the circle of radius 0.5 about the centre: neighbours 0.5·√2 apart
    assert!((problem::min_separation(&a) - 0.5 * 2f64.sqrt()).abs() < 1e-12);
    assert!(smqt_core::SmqtModel::new(*p.base()).is_ok());
    // a box off the axis (the slice's, a segment from 0.15 to 0.6 m on N): the circle through
    // its centre, 0.375 m
    let (mut f, _) = slice("");
    f.quadrotors = Some(spec::QuadrotorCount::One(6));
    let p = problem::<6>(&f).unwrap();
    let a = p.base().attachments;
    assert!((a[0].r - smqt_core::Vec3::new(0.375, 0.0, -0.05)).norm() < 1e-12);
    assert!((problem::min_separation(&a) - 0.375).abs() < 1e-12);
}

/// Issue #24's trial: what the search cannot change and cannot work with is refused before it,
/// at its key, by the scenarios' own rules (gravity, thrust/weight), and the box and the
/// separation are bounded (a corner of 1e308 m overflowed the model only after the search).
#[test]
fn what_no_search_can_fix_is_refused_before_it() {
    let e = parse_err(&SLICE.replace("preset = \"s3qt\"", "preset = \"s3qt\"\ngravity = 0.0"));
    assert!(
        e.contains("model.gravity: must be at least 0.1 m/s²"),
        "{e}"
    );
    let e = parse_err(&SLICE.replace(
        "preset = \"s3qt\"",
        "preset = \"s3qt\"\n[model.tool]\nmass = 100.0",
    ));
    assert!(
        e.contains("model: the tool cannot hover") && e.contains("thrust/weight"),
        "{e}"
    );
    let e = parse_err(&SLICE.replace("r_min = [0.15, 0.0, -0.05]", "r_min = [-1e308, 0.0, -0.05]"));
    assert!(
        e.contains("attachment.r_min[0]: must be within ±100 m"),
        "{e}"
    );
    assert!(e.contains("got -1e308"), "{e}");
    let e = parse_err(&SLICE.replace("min_separation = 0.5", "min_separation = 1e308"));
    assert!(
        e.contains("constraints.min_separation: must be a distance from 0 to 200 m"),
        "{e}"
    );
}

/// The shipped examples parse and check.
#[test]
fn the_shipped_example_parses() {
    let text = include_str!("../../../../designs/s3qt-optimize.toml");
    let (f, n) = parse("designs/s3qt-optimize.toml", text).unwrap();
    assert_eq!(n.counts, [3]);
    assert_eq!(problem::<3>(&f).unwrap().dimension(), 6);
    for (name, text) in [
        (
            "designs/s3qt-pareto.toml",
            include_str!("../../../../designs/s3qt-pareto.toml"),
        ),
        (
            "designs/s3qt-pareto-tasks.toml",
            include_str!("../../../../designs/s3qt-pareto-tasks.toml"),
        ),
    ] {
        let (f, n) = parse(name, text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(n.counts, [3], "{name}");
        assert!(f.pareto.is_some(), "{name}");
        problem::<3>(&f).unwrap();
    }
}

/// The rotor disks (Hummingbirds: arm 0.17 m + 0.1 m propellers, ρ = 0.27 m) on the slice:
/// joint points r√3 apart. Below 2ρ = 0.54 m, with cones of 30°-outward axes and φ ≥ 30°, the
/// bands meet (the analytic coplanar case of `clearance` bounds it: disks touch already at
/// φ = 0 when r√3 < 2ρ), so the design is refused with the pair named and a penalty that falls
/// as the joints spread; above 0.54 m the balls are apart and nothing is refused.
#[test]
fn rotor_disks_that_can_touch_are_refused_with_a_graded_penalty() {
    let text = SLICE.replace(
        "min_separation = 0.5",
        "min_separation = 0.0\nrotor_radius = 0.1",
    );
    let (f, _) = parse("r.toml", &text).unwrap();
    let (mut f0, _) = slice("");
    f0.constraints.min_separation = 0.0;
    let p = problem::<3>(&f).unwrap();
    let p0 = problem::<3>(&f0).unwrap();
    // x[0] = radius in [0.15, 0.6], x[1] = φ in [30°, 65°]
    let at = |r: f64| [(r - 0.15) / 0.45, 0.5];
    let mut last = f64::INFINITY;
    for r in [0.16, 0.2, 0.25, 0.3] {
        let e = p.evaluate(&at(r));
        let why = e.infeasible.clone().unwrap_or_default();
        assert!(
            why.contains("rotor disks of quadrotors 1 and 2"),
            "r {r}: {why}"
        );
        // the geometric tier, 3 + v
        assert!(
            e.cost > 3.0 && e.cost < last,
            "r {r}: cost {} after {last}",
            e.cost
        );
        last = e.cost;
    }
    for r in [0.32, 0.45, 0.6] {
        let (e, e0) = (p.evaluate(&at(r)), p0.evaluate(&at(r)));
        assert!(e.infeasible.is_none(), "r {r}: {:?}", e.infeasible);
        // the constraint changes nothing where it holds
        assert_eq!(e.cost, e0.cost, "r {r}");
    }
}

/// Force closure as a graded penalty: a design without closure costs 2 + δ/(π/2), δ the
/// widening of every cone that closes it. Checked against the closure test itself
/// (`force_closure_holds`, an independent SOCP per model): φ + δ(1 + 10⁻³) closes, φ + δ(1 − 10⁻²)
/// does not; and δ shrinks as the cones widen towards closure (the S3QT's 30°-outward axes
/// need φ > 60° for a thrust to point above the horizontal).
#[test]
fn missing_force_closure_is_penalised_by_the_widening_it_needs() {
    let (mut f, _) = slice("");
    f.constraints.force_closure = true;
    let p = problem::<3>(&f).unwrap();
    let phi_x = |deg: f64| (deg - 30.0) / 35.0;
    let mut last = f64::INFINITY;
    for phi in [35.0, 45.0, 55.0] {
        let x = [(0.45 - 0.15) / 0.45, phi_x(phi)];
        let e = p.evaluate(&x);
        assert_eq!(
            e.infeasible.as_deref(),
            Some("no force closure (constraints.force_closure)")
        );
        // the closure tier, 2 + δ/(π/2)
        assert!(
            e.cost > 2.0 && e.cost < 3.0 && e.cost < last,
            "φ {phi}: {}",
            e.cost
        );
        last = e.cost;
        let delta = (e.cost - 2.0) * core::f64::consts::FRAC_PI_2;
        let widened = |k: f64| {
            let mut params = p.params(p.attachments(&x));
            for a in params.attachments.iter_mut() {
                a.phi += k * delta;
            }
            let m = smqt_core::SmqtModel::new(params).unwrap();
            design::force_closure_holds(&m).unwrap().0
        };
        assert!(
            widened(1.0 + 1e-3),
            "φ {phi}: widening by δ = {delta} does not close"
        );
        assert!(!widened(1.0 - 1e-2), "φ {phi}: closes before δ = {delta}");
    }
}

/// A range of counts: each N searched with the file's budget, the best kept, every count
/// reported; `constraints.max_total_mass` leaves the counts over it out (with the masses), and
/// a range it leaves empty is refused at its key. Each count's result equals a search of that
/// count alone (the same seed and file).
#[test]
fn a_range_of_counts_searches_each_and_keeps_the_best() {
    let (f3, plan3) = slice("");
    let mut f4 = f3.clone();
    f4.quadrotors = Some(spec::QuadrotorCount::One(4));
    let plan4 = Plan {
        counts: vec![4],
        skipped: vec![],
    };
    let (g3, g4) = (
        optimize(&f3, &plan3).unwrap().after.guaranteed.unwrap(),
        optimize(&f4, &plan4).unwrap().after.guaranteed.unwrap(),
    );
    let (f, plan) = slice("");
    let mut f = f;
    f.quadrotors = Some(spec::QuadrotorCount::Range([3, 4]));
    let plan = Plan {
        counts: vec![3, 4],
        ..plan
    };
    let out = optimize(&f, &plan).unwrap();
    let by: Vec<_> = out
        .by_quadrotors
        .iter()
        .map(|c| (c.quadrotors, c.guaranteed))
        .collect();
    assert_eq!(by, [(3, Some(g3)), (4, Some(g4))]);
    assert_eq!(out.quadrotors, if g4 > g3 { 4 } else { 3 });

    // the mass limit between the 3- and the 4-quadrotor system
    let text = SLICE.replace("name = \"slice\"", "name = \"slice\"\nquadrotors = [3, 5]");
    let (_, plan) = parse("r.toml", &text).unwrap();
    assert_eq!(plan.counts, [3, 4, 5]);
    let m3 = out.by_quadrotors[0].total_mass.unwrap();
    let m4 = out.by_quadrotors[1].total_mass.unwrap();
    let limit = 0.5 * (m3 + m4);
    let text = text.replace(
        "min_separation = 0.5",
        &format!("min_separation = 0.5\nmax_total_mass = {limit}"),
    );
    let (_, plan) = parse("r.toml", &text).unwrap();
    assert_eq!(plan.counts, [3]);
    assert_eq!(plan.skipped.len(), 2, "{:?}", plan.skipped);
    assert!(
        plan.skipped[0]
            .1
            .contains("the tool and 4 quadrotors weigh"),
        "{:?}",
        plan.skipped
    );
    let e = parse_err(&text.replace("[3, 5]", "[4, 5]"));
    assert!(
        e.contains("quadrotors: no count of the range can be searched"),
        "{e}"
    );
    let e = parse_err(&text.replace("[3, 5]", "[5, 3]"));
    assert!(e.contains("quadrotors[1]: the range's upper end"), "{e}");
    let e = parse_err(&text.replace("[3, 5]", "[3, 9]"));
    assert!(
        e.contains("quadrotors[1]: 9 quadrotors are not supported"),
        "{e}"
    );
    let e = parse_err(&text.replace("[3, 5]", "\"four\""));
    assert!(
        e.contains("a number of quadrotors (e.g. 4) or a range"),
        "{e}"
    );
    let e = parse_err(&SLICE.replace(
        "min_separation = 0.5",
        "min_separation = 0.5\nrotor_radius = -0.1",
    ));
    assert!(
        e.contains("constraints.rotor_radius: must be a propeller radius"),
        "{e}"
    );
}

/// The Pareto front of the guaranteed force against the closure margin, on the slice with
/// force closure: its ends are the file's own search (the largest force) and the largest margin;
/// every point has closure and holds its floor; the dominated flags are those of a pairwise
/// comparison written here; and the ends are checked against independent figures: the force end
/// equals the plain search's design, and the margin end against a dense grid of the two
/// variables (no grid point has a larger margin beyond the search's own convergence, 2 % of the
/// margin at this budget). (On this slice the margin depends on φ alone, so the front is nearly
/// one point: the trade-off itself is shown on the shipped problem, docs/DESIGN_OPTIMISATION.md.)
#[test]
fn the_front_trades_force_for_closure_margin() {
    let (mut f, plan) = slice("");
    f.constraints.force_closure = true;
    let plain = optimize(&f, &plan).unwrap();
    f.pareto = Some(spec::ParetoSpec {
        objective: spec::SecondObjective::ClosureMargin,
        points: 4,
    });
    let out = optimize(&f, &plan).unwrap();
    assert_eq!(
        out.after, plain.after,
        "the front does not change the main search"
    );
    assert!((2..=4).contains(&out.front.len()), "{:?}", out.front);
    let ends = (&out.front[0], &out.front[out.front.len() - 1]);
    assert_eq!(ends.0.guaranteed, plain.after.guaranteed);
    for p in &out.front {
        let m = p
            .closure_margin_deg
            .expect("every point of the front has closure");
        if let Some(floor) = p.floor_deg {
            assert!(m >= floor - 1e-9, "{p:?}");
        }
        let beaten = out.front.iter().any(|q| {
            let (f, m) = (q.guaranteed.unwrap(), q.closure_margin_deg.unwrap());
            let (f0, m0) = (p.guaranteed.unwrap(), p.closure_margin_deg.unwrap());
            f >= f0 && m >= m0 && (f > f0 || m > m0)
        });
        assert_eq!(p.dominated, beaten, "{p:?}");
    }
    // the margin end against a 13 × 13 grid
    let p = problem::<3>(&f).unwrap();
    let grid_best = grid_max(13, 13, |x| {
        let m = smqt_core::SmqtModel::new(p.params(p.attachments(x))).unwrap();
        let c = design::force_closure(&m).ok().filter(|c| c.holds)?;
        Some(c.angle_margin.unwrap_or(0.0).to_degrees())
    })
    .0
    .max(0.0);
    let top = ends.1.closure_margin_deg.unwrap();
    assert!(
        top >= grid_best * 0.98,
        "front's margin {top} deg, grid {grid_best} deg"
    );
    assert!(out.front_evaluations > 0);
}

/// The slice's problem with the joints on a tool outline instead of a box: a regular hexagon of
/// circumradius 0.6 m at z = −0.05 m (3-fold symmetric, so `rotational` keeps every joint on
/// it), the arc-length fraction s and the common φ free. Every joint point of the result lies
/// on the outline (to rounding), and a dense grid over (s, φ) finds nothing better than the
/// optimiser beyond 0.5 % (the objective is piecewise smooth along the outline, with kinks at the
/// hexagon's corners, where a 150-evaluation search may stop a little short).
#[test]
fn joints_on_a_tool_outline() {
    let hexagon: Vec<String> = (0..6)
        .map(|k| {
            let a = core::f64::consts::PI / 3.0 * k as f64;
            format!("[{}, {}, -0.05]", 0.6 * a.cos(), 0.6 * a.sin())
        })
        .collect();
    let text = SLICE
        .replace(
            "r_min = [0.15, 0.0, -0.05]\n",
            &format!("outline = [{}]\n", hexagon.join(", ")),
        )
        .replace("r_max = [0.6, 0.0, -0.05]\n", "")
        .replace("budget = 150", "budget = 300");
    let (f, plan) = parse("outline.toml", &text).unwrap();
    let p = problem::<3>(&f).unwrap();
    assert_eq!(p.dimension(), 2);
    let out = (1..=4)
        .map(|seed| {
            let mut f = f.clone();
            f.optimizer.seed = seed;
            optimize(&f, &plan).unwrap()
        })
        .max_by(|a, b| a.after.guaranteed.partial_cmp(&b.after.guaranteed).unwrap())
        .unwrap();
    let o = outline::Outline::new(&f.attachment.outline);
    for a in &out.after.attachments {
        let d = o.project(&smqt_core::Vec3::new(a.r[0], a.r[1], a.r[2])).1;
        assert!(d < 1e-12, "joint {:?} is {d} m off the outline", a.r);
    }
    let best = out.after.guaranteed.unwrap();
    let grid_best = grid_max(37, 15, |x| p.evaluate(x).guaranteed.map(|g| g.value));
    assert!(
        grid_best.0 <= best * 1.005,
        "grid {grid_best:?}, optimiser {best} N at {:?}",
        out.after.attachments
    );

    // refusals: a box and an outline; a 4-vertex rectangle is not 3-fold symmetric; two
    // vertices; coincident neighbours
    let e = parse_err(&text.replace(
        "outline = [",
        "r_min = [0.0, 0.0, 0.0]\nr_max = [0.1, 0.1, 0.0]\noutline = [",
    ));
    assert!(
        e.contains("attachment.outline: give a box (r_min, r_max) or an outline, not both"),
        "{e}"
    );
    let rect =
        "outline = [[0.5, 0.25, 0.0], [-0.5, 0.25, 0.0], [-0.5, -0.25, 0.0], [0.5, -0.25, 0.0]]";
    let with = |o: &str| {
        let i = text.find("outline = [").unwrap();
        let j = i + text[i..].find('\n').unwrap();
        format!("{}{o}{}", &text[..i], &text[j..])
    };
    let e = parse_err(&with(rect));
    assert!(
        e.contains("symmetry: the outline is not 3-fold rotationally symmetric"),
        "{e}"
    );
    let e = parse_err(&with("outline = [[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]]"));
    assert!(
        e.contains("attachment.outline: a closed polygon needs 3"),
        "{e}"
    );
    let e = parse_err(&with(
        "outline = [[0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.5, 0.0]]",
    ));
    assert!(
        e.contains("attachment.outline[1]: coincides with vertex 0"),
        "{e}"
    );
    let e = parse_err(&with(""));
    assert!(e.contains("r_min and r_max) or a tool outline"), "{e}");
}
