//! Tests of `[[attachment.each]]`, the per-attachment bounds: a bound an attachment fixes is
//! fixed in every decoded design and in the search's result, the others stay inside their own
//! ranges, tables that override nothing change nothing, and bad tables are refused at
//! file:line:column with the key and its index.

use super::tests::parse_err;
use super::*;

/// Three free attachments (no symmetry): attachment 1 shared bounds, attachment 2 with its joint
/// point and half-angle fixed, attachment 3 with its tilt fixed and its azimuth narrowed.
const EACH: &str = r#"name = "each"
symmetry = "none"
[model]
preset = "s3qt"
[attachment]
r_min = [-0.6, -0.6, -0.05]
r_max = [0.6, 0.6, -0.05]
tilt_deg = [0.0, 45.0]
azimuth_deg = [-180.0, 180.0]
phi_deg = [30.0, 65.0]
[[attachment.each]]
[[attachment.each]]
r_min = [-0.45, 0.0, -0.05]
r_max = [-0.45, 0.0, -0.05]
phi_deg = [40.0, 40.0]
[[attachment.each]]
azimuth_deg = [0.0, 90.0]
tilt_deg = [10.0, 10.0]
[constraints]
min_separation = 0.3
[objective]
directions = "tasks"
task = [
  { direction = [1.0, 0.0, 0.0] }, { direction = [-1.0, 0.0, 0.0] },
  { direction = [0.0, 1.0, 0.0] }, { direction = [0.0, -1.0, 0.0] },
  { direction = [0.0, 0.0, 1.0] }, { direction = [0.0, 0.0, -1.0] },
]
[optimizer]
seed = 1
budget = 60
"#;

/// Every decoded attachment inside the bounds the file gives it (written here from the file's
/// numbers, not from the problem's ranges).
fn check_inside(a: &[smqt_core::model::Attachment; 3]) {
    let fixed = smqt_core::Vec3::new(-0.45, 0.0, -0.05);
    assert_eq!(a[1].r, fixed, "attachment 2's joint point is fixed");
    assert!((a[1].phi.to_degrees() - 40.0).abs() < 1e-12, "{}", a[1].phi);
    let p = a[2].p.normalize();
    assert!((p.z - 10f64.to_radians().cos()).abs() < 1e-12, "tilt {p:?}");
    let az = p.y.atan2(p.x).to_degrees();
    assert!((-1e-9..=90.0 + 1e-9).contains(&az), "azimuth {az}");
    for i in [0, 2] {
        let r = a[i].r;
        assert!(
            r.x.abs() <= 0.6 && r.y.abs() <= 0.6 && r.z == -0.05,
            "{r:?}"
        );
        let phi = a[i].phi.to_degrees();
        assert!((30.0 - 1e-9..=65.0 + 1e-9).contains(&phi), "{phi}");
    }
}

#[test]
fn a_bound_an_attachment_fixes_is_fixed_and_the_search_respects_it() {
    let (f, plan) = parse("each.toml", EACH).unwrap();
    let p = problem::<3>(&f).unwrap();
    // free: attachment 1 r_x, r_y, tilt, azimuth, φ; 2 tilt, azimuth; 3 r_x, r_y, azimuth, φ
    assert_eq!(p.dimension(), 5 + 2 + 4);
    let count = |g: usize| p.variables.iter().filter(|v| v.generator == g).count();
    assert_eq!((count(0), count(1), count(2)), (5, 2, 4));
    for seed in 0..6 {
        let x: Vec<f64> = (0..p.dimension())
            .map(|j| ((seed * 5 + j * 7) % 13) as f64 / 12.0)
            .collect();
        check_inside(&p.attachments(&x));
    }
    let out = optimize(&f, &plan).unwrap();
    assert!(out.after.guaranteed.is_some(), "{:?}", out.after.infeasible);
    let best = problem::<3>(&f).unwrap().params(core::array::from_fn(|i| {
        let s = &out.after.attachments[i];
        smqt_core::model::Attachment {
            r: s.r.into(),
            p: s.p.into(),
            phi: s.phi_deg.to_radians(),
        }
    }));
    check_inside(&best.attachments);
}

/// Tables that give no key are the shared bounds: the same variables and the same designs.
#[test]
fn empty_tables_change_nothing() {
    let plain = EACH
        .split("[[attachment.each]]")
        .next()
        .unwrap()
        .to_string()
        + &EACH[EACH.find("[constraints]").unwrap()..];
    let empty = plain.replace(
        "[constraints]",
        "[[attachment.each]]\n[[attachment.each]]\n[[attachment.each]]\n[constraints]",
    );
    let (a, _) = parse("a.toml", &plain).unwrap();
    let (b, _) = parse("b.toml", &empty).unwrap();
    assert_eq!(b.attachment.each.len(), 3);
    let (pa, pb) = (problem::<3>(&a).unwrap(), problem::<3>(&b).unwrap());
    assert_eq!(pa.variables, pb.variables);
    let x: Vec<f64> = (0..pa.dimension())
        .map(|j| (j as f64 * 0.37) % 1.0)
        .collect();
    assert_eq!(pa.attachments(&x), pb.attachments(&x));
    assert_eq!(pa.start(), pb.start());
}

#[test]
fn bad_tables_are_located_at_their_keys() {
    let e = parse_err(&EACH.replace("phi_deg = [40.0, 40.0]", "phi_deg = [40.0, 95.0]"));
    assert!(
        e.starts_with("d.toml:15:18: attachment.each[1].phi_deg[1]: must be in (0, 90]"),
        "{e}"
    );
    assert!(e.contains(DOC), "{e}");
    // one table too few for three free attachments
    let two = EACH.replacen("[[attachment.each]]\n", "", 1);
    let e = parse_err(&two);
    assert!(
        e.contains(
            ": attachment.each: 2 tables, but N = 3 with symmetry `none` has 3 free attachments"
        ),
        "{e}"
    );
    assert!(e.starts_with("d.toml:11:"), "{e}");
    // an attachment's own upper corner below the shared lower one; its own lower corner above
    // the shared upper one (the override is named, not the shared key)
    let e = parse_err(&EACH.replace(
        "tilt_deg = [10.0, 10.0]",
        "tilt_deg = [10.0, 10.0]\nr_max = [-0.7, 0.6, -0.05]",
    ));
    assert!(
        e.starts_with("d.toml:19:10: attachment.each[2].r_max[0]: must be ≥ attachment.r_min[0] = -0.6 (got -0.7)"),
        "{e}"
    );
    let e = parse_err(&EACH.replace(
        "tilt_deg = [10.0, 10.0]",
        "tilt_deg = [10.0, 10.0]\nr_min = [0.0, 0.7, -0.05]",
    ));
    assert!(
        e.starts_with("d.toml:19:15: attachment.each[2].r_min[1]: must be ≤ attachment.r_max[1] = 0.6 (got 0.7)"),
        "{e}"
    );
    let e = parse_err(&EACH.replace("azimuth_deg = [0.0, 90.0]", "azimuth_deg = [0.0, 400.0]"));
    assert!(
        e.starts_with("d.toml:17:21: attachment.each[2].azimuth_deg[1]: must be in [-360, 360]"),
        "{e}"
    );
    let e = parse_err(&EACH.replace("tilt_deg = [10.0, 10.0]", "tilt_deg = [10.0, 5.0]"));
    assert!(
        e.starts_with("d.toml:18:19: attachment.each[2].tilt_deg[1]: the upper end must be ≥"),
        "{e}"
    );
    let e = parse_err(&EACH.replace("phi_deg = [40.0, 40.0]", "phi = [40.0, 40.0]"));
    assert!(
        e.contains("attachment.each[1].phi: unknown field `phi`")
            || e.contains("unknown field `phi`"),
        "{e}"
    );
    assert!(e.starts_with("d.toml:15:"), "{e}");
    // a shared error is still the shared key's
    let e = parse_err(&EACH.replace("phi_deg = [30.0, 65.0]", "phi_deg = [30.0, 95.0]"));
    assert!(e.starts_with("d.toml:10:18: attachment.phi_deg[1]"), "{e}");
    // with rotational symmetry one table
    let e = parse_err(&EACH.replace("symmetry = \"none\"", "symmetry = \"rotational\""));
    assert!(
        e.contains("attachment.each: 3 tables, but N = 3 with symmetry `rotational` has 1 free attachment: give exactly 1"),
        "{e}"
    );
    // on an outline, an attachment's own box is refused at its key
    let outline = EACH.replace(
        "r_min = [-0.6, -0.6, -0.05]\nr_max = [0.6, 0.6, -0.05]\n",
        "outline = [[0.6, 0.0, -0.05], [-0.3, 0.5, -0.05], [-0.3, -0.5, -0.05]]\n",
    );
    let e = parse_err(&outline);
    assert!(
        e.starts_with(
            "d.toml:12:9: attachment.each[1].r_min: the joints lie on attachment.outline"
        ),
        "{e}"
    );
}
