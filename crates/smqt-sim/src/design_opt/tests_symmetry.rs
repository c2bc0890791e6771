//! Tests of `symmetry = "dihedral"`: the decoded layout is invariant under its group (checked by
//! applying the group's generators to the decoded attachments and comparing the sets), a search
//! keeps it, the counts it cannot lay out are refused or skipped with their reason, and an
//! outline must have both symmetries.

use super::tests::{parse_err, SLICE};
use super::*;
use smqt_core::model::Attachment;
use smqt_core::{Rot3, Vec3};

/// The slice with `dihedral` symmetry and N quadrotors, the generator free in a box off the
/// mirror plane (y from 0.1 to 0.4 m) with its axis free too: six variables.
fn dihedral(n: usize) -> String {
    SLICE
        .replace("\"rotational\"", "\"dihedral\"")
        .replace(
            "name = \"slice\"",
            &format!("name = \"slice\"\nquadrotors = {n}"),
        )
        .replace("r_min = [0.15, 0.0, -0.05]", "r_min = [0.3, 0.1, -0.1]")
        .replace("r_max = [0.6, 0.0, -0.05]", "r_max = [0.6, 0.4, 0.0]")
        .replace("tilt_deg = [30.0, 30.0]", "tilt_deg = [0.0, 45.0]")
        .replace("azimuth_deg = [0.0, 0.0]", "azimuth_deg = [0.0, 90.0]")
        .replace("min_separation = 0.5", "min_separation = 0.2")
}

/// Whether `map` takes the set of attachments onto itself: every image is one of the set
/// (r and p within `tol`, the same φ).
fn closed_under(a: &[Attachment], map: impl Fn(&Vec3) -> Vec3, tol: f64) -> bool {
    a.iter().all(|x| {
        a.iter().any(|y| {
            (map(&x.r) - y.r).norm() <= tol && (map(&x.p) - y.p).norm() <= tol && x.phi == y.phi
        })
    })
}

/// The group's generators, written here from their definition: the turn by 2π/k about the
/// tool's D axis and the mirror y → −y.
fn generators(k: usize) -> (Rot3, impl Fn(&Vec3) -> Vec3) {
    let rz = Rot3::from_axis_angle(&Vec3::z_axis(), 2.0 * core::f64::consts::PI / k as f64);
    (rz, |v: &Vec3| Vec3::new(v.x, -v.y, v.z))
}

fn distinct_points(a: &[Attachment]) -> bool {
    (0..a.len()).all(|i| (i + 1..a.len()).all(|j| (a[i].r - a[j].r).norm() > 1e-6))
}

fn check_invariant<const N: usize>() {
    let (f, plan) = parse("d.toml", &dihedral(N)).unwrap();
    assert_eq!(plan.counts, [N]);
    let p = problem::<N>(&f).unwrap();
    assert_eq!(p.dimension(), 6, "one generator, six variables");
    let (rz, s) = generators(N / 2);
    for seed in 0..8 {
        let x: Vec<f64> = (0..6)
            .map(|j| ((seed * 7 + j * 3) % 11) as f64 / 10.0)
            .collect();
        let a = p.attachments(&x);
        assert!(distinct_points(&a), "N {N}, x {x:?}: {a:?}");
        assert!(
            closed_under(&a, |v| rz * v, 1e-12),
            "N {N}: not closed under R_z"
        );
        assert!(
            closed_under(&a, &s, 1e-12),
            "N {N}: not closed under the mirror"
        );
        // the documented order: attachment k + j is attachment j mirrored
        for j in 0..N / 2 {
            assert!((a[N / 2 + j].r - s(&a[j].r)).norm() < 1e-15);
        }
        // a mere rotation is not enough: the mirror image of the generator is a new point
        // unless it lies on a mirror plane, which its box excludes
        assert!(a.iter().skip(1).all(|b| (b.r - a[0].r).norm() > 1e-6));
    }
    // the start (N differs from the preset's 3) is a dihedral layout too
    let a0 = p.base().attachments;
    assert!(distinct_points(&a0), "{a0:?}");
    assert!(closed_under(&a0, |v| rz * v, 1e-12) && closed_under(&a0, &s, 1e-12));
}

#[test]
fn a_dihedral_layout_is_invariant_under_its_group() {
    check_invariant::<4>();
    check_invariant::<6>();
    check_invariant::<8>();
}

/// A short search keeps the symmetry (the written design, in the report's units).
#[test]
fn a_dihedral_search_ends_on_a_dihedral_design() {
    let (mut f, plan) = parse("d.toml", &dihedral(4)).unwrap();
    f.optimizer.budget = 40;
    let out = optimize(&f, &plan).unwrap();
    assert!(out.after.guaranteed.is_some(), "{:?}", out.after.infeasible);
    let a: Vec<Attachment> = out
        .after
        .attachments
        .iter()
        .map(|s| Attachment {
            r: Vec3::from(s.r),
            p: Vec3::from(s.p),
            phi: s.phi_deg,
        })
        .collect();
    let (rz, s) = generators(2);
    assert!(closed_under(&a, |v| rz * v, 1e-12) && closed_under(&a, &s, 1e-12));
    assert!(distinct_points(&a));
}

#[test]
fn counts_dihedral_cannot_lay_out_are_refused_or_skipped() {
    let e = parse_err(&dihedral(5));
    assert!(
        e.starts_with("d.toml:4:12: symmetry: `dihedral` pairs k rotations with their mirror images: it needs N = 2k ≥ 4 quadrotors, not 5"),
        "{e}"
    );
    let e = parse_err(&dihedral(2));
    assert!(
        e.contains("not 2 (for 2, `mirror` is the same layout)"),
        "{e}"
    );
    let text = dihedral(4).replace("quadrotors = 4", "quadrotors = [2, 6]");
    let (_, plan) = parse("d.toml", &text).unwrap();
    assert_eq!(plan.counts, [4, 6]);
    let skipped: Vec<usize> = plan.skipped.iter().map(|s| s.0).collect();
    assert_eq!(skipped, [2, 3, 5]);
    assert!(plan
        .skipped
        .iter()
        .all(|s| s.1.contains("`dihedral` pairs")));
}

/// An outline must map onto itself under both generators: a regular hexagon does (for k = 3),
/// every decoded joint then lies on it; a "pinwheel" hexagon, 3-fold but not mirror
/// symmetric, is refused for `dihedral` and accepted for `rotational`.
#[test]
fn a_dihedral_outline_needs_both_symmetries() {
    let polygon = |angles: &[f64], radius: f64| -> String {
        let v: Vec<String> = angles
            .iter()
            .map(|a| {
                let a = a.to_radians();
                format!("[{}, {}, -0.05]", radius * a.cos(), radius * a.sin())
            })
            .collect();
        format!("outline = [{}]\n", v.join(", "))
    };
    let on = |angles: &[f64], n: usize, symmetry: &str| {
        dihedral(n)
            .replace("\"dihedral\"", symmetry)
            .replace("r_min = [0.3, 0.1, -0.1]\n", &polygon(angles, 0.6))
            .replace("r_max = [0.6, 0.4, 0.0]\n", "")
    };
    let hexagon = [0.0, 60.0, 120.0, 180.0, 240.0, 300.0];
    let (f, _) = parse("d.toml", &on(&hexagon, 6, "\"dihedral\"")).unwrap();
    let p = problem::<6>(&f).unwrap();
    let o = outline::Outline::new(&f.attachment.outline);
    for s in [0.03, 0.1, 0.4, 0.77] {
        let x = [s, 0.2, 0.9, 0.5];
        assert_eq!(p.dimension(), 4);
        for a in p.attachments(&x) {
            assert!(
                o.project(&a.r).1 < 1e-12,
                "s {s}: {:?} off the outline",
                a.r
            );
        }
    }
    let pinwheel = [0.0, 100.0, 120.0, 220.0, 240.0, 340.0];
    let e = parse_err(&on(&pinwheel, 6, "\"dihedral\""));
    assert!(
        e.contains("symmetry: the outline is not 3-fold rotationally and mirror symmetric"),
        "{e}"
    );
    assert!(parse("d.toml", &on(&pinwheel, 3, "\"rotational\"")).is_ok());
}
