//! Tests of a Pareto front whose second objective is a tip force over a second direction set
//! (`[pareto.objective.tip-force]`): its end A is the main search's design, its end B holds the
//! most of the second force (and no dense grid beats it beyond the search's convergence), every
//! point's two forces equal `smqt_core::design::guaranteed_tip_force` over direction sets written
//! here, floors hold, dominance is pairwise, and bad tables are located.

use super::tests::{grid_max, parse_err, SLICE};
use super::*;
use smqt_core::design::WeightedDirection;
use smqt_core::Vec3;

/// The slice's front against the force along the tip's axis (+N) and, at twice the demand,
/// sideways (+E; the direction's length is normalised away).
fn with_second(points: u64) -> String {
    format!(
        "{SLICE}\n[pareto]\npoints = {points}\n[pareto.objective.tip-force]\ndirections = \"tasks\"\n\
         task = [{{ direction = [1.0, 0.0, 0.0] }}, {{ direction = [0.0, 3.0, 0.0], weight = 2.0 }}]\n"
    )
}

/// `with_second(3)` with `from` replaced by `to` in the `[pareto]` part only.
fn second_with(from: &str, to: &str) -> String {
    let text = with_second(3);
    let at = text.find("[pareto]").unwrap();
    format!("{}{}", &text[..at], text[at..].replace(from, to))
}

fn wd(d: [f64; 3], weight: f64) -> WeightedDirection {
    WeightedDirection {
        direction: Vec3::from(d).normalize(),
        weight,
    }
}

/// The guaranteed force of a written design over `dirs`, from the core alone (0 if it cannot
/// hover level).
fn force_of(p: &problem::Problem<3>, a: &[AttachmentSpec], dirs: &[WeightedDirection]) -> f64 {
    let params = p.params(core::array::from_fn(|i| smqt_core::model::Attachment {
        r: a[i].r.into(),
        p: a[i].p.into(),
        phi: a[i].phi_deg.to_radians(),
    }));
    let m = smqt_core::SmqtModel::new(params).unwrap();
    design::guaranteed_tip_force(&m, &smqt_core::Rot3::identity(), dirs)
        .unwrap()
        .map_or(0.0, |g| g.value)
}

#[test]
fn a_front_against_a_second_tip_force() {
    let (f, plan) = parse("t.toml", &with_second(4)).unwrap();
    let mut plain_file = f.clone();
    plain_file.pareto = None;
    let plain = optimize(&plain_file, &plan).unwrap();
    let out = optimize(&f, &plan).unwrap();
    assert_eq!(
        out.after, plain.after,
        "the front does not change the main search"
    );
    let obj = out.front_objective.clone().unwrap();
    assert_eq!((obj.name.as_str(), obj.unit.as_str()), ("tip-force", "N"));
    assert_eq!(obj.weights, [1.0, 2.0]);
    let main: Vec<WeightedDirection> = [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
    ]
    .into_iter()
    .map(|d| wd(d, 1.0))
    .collect();
    let second = [wd([1.0, 0.0, 0.0], 1.0), wd([0.0, 1.0, 0.0], 2.0)];
    let p = problem::<3>(&f).unwrap();
    let front = &out.front;
    // (printed for the record: `cargo test … a_front_against -- --nocapture`)
    for q in front {
        eprintln!(
            "front: F {:?} N, F2 {:?} N, floor {:?} N, margin {:?} deg, dominated {}",
            q.guaranteed, q.second, q.floor, q.closure_margin_deg, q.dominated
        );
    }
    assert!((1..=4).contains(&front.len()), "{front:?}");
    // A: the main search's design
    assert_eq!(front[0].attachments, plain.after.attachments);
    assert_eq!(front[0].guaranteed, plain.after.guaranteed);
    let b = front.last().unwrap().second.unwrap();
    for q in front {
        let (g, s) = (q.guaranteed.unwrap(), q.second.unwrap());
        // both objectives against the core over the sets written above (the written design's
        // φ in degrees and back: rounding only)
        let (g0, s0) = (
            force_of(&p, &q.attachments, &main),
            force_of(&p, &q.attachments, &second),
        );
        assert!((g - g0).abs() <= 1e-9 * g0.max(1.0), "{g} against {g0}");
        assert!((s - s0).abs() <= 1e-9 * s0.max(1.0), "{s} against {s0}");
        assert!(b >= s, "B's {b} N below a point's {s} N");
        assert_eq!(q.floor_deg, None, "a tip-force front has no margin floor");
        if let Some(floor) = q.floor {
            assert!(s >= floor - 1e-9, "{q:?}");
        }
        let beaten = front.iter().any(|r| {
            let (g1, s1) = (r.guaranteed.unwrap(), r.second.unwrap());
            g1 >= g && s1 >= s && (g1 > g || s1 > s)
        });
        assert_eq!(q.dominated, beaten, "{q:?}");
    }
    // B against a 13 × 13 grid of the second force (2 %: the search's convergence)
    let grid = grid_max(13, 13, |x| {
        let m = smqt_core::SmqtModel::new(p.params(p.attachments(x))).ok()?;
        (problem::min_separation(&m.params().attachments) >= 0.5).then_some(())?;
        design::guaranteed_tip_force(&m, &smqt_core::Rot3::identity(), &second)
            .ok()?
            .map(|g| g.value)
    });
    assert!(b >= grid.0 * 0.98, "B {b} N, grid {grid:?}");
    // and B holds more of it than A unless A is already on top
    assert!(b >= front[0].second.unwrap());
}

/// The closure-margin front keeps its fields: `second` and `floor` repeat the margin's.
#[test]
fn a_closure_margin_front_names_its_second_objective_in_degrees() {
    let text = format!("{SLICE}\n[pareto]\npoints = 2\n").replace(
        "min_separation = 0.5",
        "min_separation = 0.5\nforce_closure = true",
    );
    let (mut f, plan) = parse("m.toml", &text).unwrap();
    f.optimizer.budget = 40;
    let out = optimize(&f, &plan).unwrap();
    let obj = out.front_objective.unwrap();
    assert_eq!(
        (obj.name.as_str(), obj.unit.as_str()),
        ("closure-margin", "deg")
    );
    for q in &out.front {
        assert_eq!(q.second, q.closure_margin_deg);
        assert_eq!(q.floor, q.floor_deg);
    }
}

#[test]
fn bad_second_objectives_are_located() {
    let line_of = |text: &str, start: &str| {
        1 + text
            .lines()
            .position(|l| l.starts_with(start))
            .unwrap_or_else(|| panic!("{start}"))
    };
    let text = format!("{SLICE}\n[pareto]\nobjective = \"tip-force\"\n");
    let e = parse_err(&text);
    let at = line_of(&text, "objective = \"tip-force\"");
    assert!(
        e.starts_with(&format!(
            "d.toml:{at}:13: pareto.objective: the tip force needs its direction set"
        )),
        "{e}"
    );
    let text = second_with(
        "directions = \"tasks\"",
        "directions = \"sphere\"\npoints = 0",
    );
    let e = parse_err(&text);
    let at = line_of(&text, "points = 0");
    assert!(
        e.starts_with(&format!(
            "d.toml:{at}:10: pareto.objective.tip-force.points: must be in 1..=2000 (got 0); raise pareto.objective.tip-force.max_points"
        )),
        "{e}"
    );
    let text = second_with("direction = [0.0, 3.0, 0.0]", "direction = [0.0, 0.0, 0.0]");
    let e = parse_err(&text);
    assert!(
        e.contains("pareto.objective.tip-force.task[1].direction: must be a non-zero vector"),
        "{e}"
    );
    let at = line_of(
        &text,
        "task = [{ direction = [1.0, 0.0, 0.0] }, { direction = [0.0, 0.0",
    );
    assert!(e.starts_with(&format!("d.toml:{at}:")), "{e}");
    let text = second_with("directions = \"tasks\"", "direction = \"tasks\"");
    let e = parse_err(&text);
    assert!(e.contains("unknown field `direction`"), "{e}");
    assert!(e.contains("did you mean `directions`?"), "{e}");
    let text = format!("{SLICE}\n[pareto]\n[pareto.objective.tip-force]\ndirections = \"tasks\"\n");
    let e = parse_err(&text);
    assert!(
        e.contains("pareto.objective.tip-force.task: `directions = \"tasks\"` needs at least one [[pareto.objective.tip-force.task]]"),
        "{e}"
    );
    let e = parse_err(&format!("{SLICE}\n[pareto]\nobjective = \"spiral\"\n"));
    assert!(e.contains("unknown variant `spiral`"), "{e}");
}
