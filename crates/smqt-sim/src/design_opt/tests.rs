//! Tests of the design optimisation: located refusals of bad files, the optimiser against a
//! dense grid on a two-parameter slice, reproducibility across thread counts, the best design
//! as a valid scenario.

use super::*;

/// A two-parameter slice of the S3QT design: rotational symmetry, the attachment radius
/// r_x ∈ [0.15, 0.6] m and the common half-angle φ ∈ [30°, 65°] free, everything else fixed at
/// the preset's (height −0.05 m, tilt 30° outward). Six task directions (±N, ±E, ±D at the tip).
const SLICE: &str = include_str!("../../../../tests/data/designs/s3qt-slice.toml");

fn slice(extra: &str) -> (DesignFile, usize) {
    let text = SLICE.replace("[optimizer]", &format!("{extra}\n[optimizer]"));
    parse("slice.toml", &text).unwrap()
}

fn parse_err(text: &str) -> String {
    parse("d.toml", text).unwrap_err().to_string()
}

#[test]
fn the_slice_has_two_variables() {
    let (f, n) = slice("");
    assert_eq!(n, 3);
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
    let steps = 13;
    let mut grid_best = (f64::NEG_INFINITY, 0.0, 0.0);
    for a in 0..steps {
        for b in 0..steps {
            let x = [a as f64 / (steps - 1) as f64, b as f64 / (steps - 1) as f64];
            if let Some(g) = p.evaluate(&x).guaranteed {
                if g.value > grid_best.0 {
                    grid_best = (g.value, x[0], x[1]);
                }
            }
        }
    }
    // CMA-ES at 150 evaluations. (PSO, 20 particles, fails this check even at 1 000
    // evaluations: it stays on the plateau φ < 60° where the upward load is thrust-bound; see
    // docs/DESIGN_OPTIMISATION.md, why CMA-ES is the default.)
    let (f, n) = slice("");
    assert_eq!(f.optimizer.algorithm, spec::Algorithm::Cmaes);
    let out = optimize(&f, n).unwrap();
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
                .install(|| optimize(&f, n).unwrap())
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
    let out = optimize(&f, n).unwrap();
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
    assert_eq!(n, 3);
    f.quadrotors = Some(4);
    f.attachment.r_min = [-0.5, -0.5, -0.05];
    f.attachment.r_max = [0.5, 0.5, -0.05];
    let p = problem::<4>(&f).unwrap();
    let a = p.base().attachments;
    // r on the circle of radius 0.5 about the centre: neighbours 0.5·√2 apart
    assert!((problem::min_separation(&a) - 0.5 * 2f64.sqrt()).abs() < 1e-12);
    assert!(smqt_core::SmqtModel::new(*p.base()).is_ok());
    // a box off the axis (the slice's, a segment from 0.15 to 0.6 m on N): the circle through
    // its centre, 0.375 m
    let (mut f, _) = slice("");
    f.quadrotors = Some(6);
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

/// The shipped example parses and checks.
#[test]
fn the_shipped_example_parses() {
    let text = include_str!("../../../../designs/s3qt-optimize.toml");
    let (f, n) = parse("designs/s3qt-optimize.toml", text).unwrap();
    assert_eq!(n, 3);
    assert_eq!(problem::<3>(&f).unwrap().dimension(), 6);
}
