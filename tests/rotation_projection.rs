//! The rotation projection the Python bindings apply to every rotation matrix they are given
//! (`smqt_core::so3::nearest_rotation`) on 10,000 seeded random rotations, and the eq. (4)
//! reference values that `tests/python/test_rotations.py` compares the bindings with.
//!
//! Reference for the projection: the input itself (a rotation built from a unit quaternion is
//! orthonormal to round-off, so the rotation used must equal it), and nalgebra's SVD polar
//! factor U Vᵀ for perturbed inputs (an independent algorithm).

use std::fmt::Write as _;
use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use smqt_core::so3::{nearest_rotation, orthonormality_error, ORTHONORMAL_ROUND_OFF};
use smqt_core::{ExternalWrench, Mat3, ModelParams, Rot3, SmqtModel, ToolState, Vec3};

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let (u1, u2): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A uniformly random rotation: a normalised Gaussian quaternion (w, x, y, z), Hamilton, as a
/// matrix by the textbook formula (orthonormal to round-off).
fn random_rotation(rng: &mut ChaCha8Rng) -> Rot3 {
    let q: [f64; 4] = std::array::from_fn(|_| gaussian(rng));
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    let [w, x, y, z] = q.map(|c| c / n);
    Rot3::from_matrix_unchecked(Mat3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    ))
}

fn random_axis(rng: &mut ChaCha8Rng) -> Vec3 {
    Vec3::from_fn(|_, _| gaussian(rng)).normalize()
}

/// `i`-th rotation of the seeded set: a tenth within 1e-6 of 180°, a tenth exactly 180°
/// (R = 2uuᵀ − I), the rest uniform.
fn rotation_case(rng: &mut ChaCha8Rng, i: usize) -> Rot3 {
    match i % 10 {
        0 => {
            let u = random_axis(rng);
            let angle = std::f64::consts::PI - 1e-6 * rng.random::<f64>();
            Rot3::from_scaled_axis(u * angle)
        }
        1 => {
            let u = random_axis(rng);
            Rot3::from_matrix_unchecked(u * u.transpose() * 2.0 - Mat3::identity())
        }
        _ => random_rotation(rng),
    }
}

#[test]
fn orthonormal_inputs_are_used_unchanged() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut worst = 0.0f64;
    let mut worst_old = 0.0f64;
    for i in 0..10_000 {
        let r = rotation_case(&mut rng, i);
        let m = *r.matrix();
        let p = nearest_rotation(&m).expect("a rotation is accepted");
        let d = (p.matrix() - m).abs().max();
        worst = worst.max(d);
        assert!(d <= 1e-15, "case {i}: moved by {d:e}\n{m}");
        assert!(orthonormality_error(p.matrix()) <= ORTHONORMAL_ROUND_OFF);
        // the projection this replaces (for the record: it is what the test would catch)
        let old = Rot3::from_matrix_eps(&m, 1e-12, 20, Rot3::identity());
        worst_old = worst_old.max((old.matrix() - m).abs().max());
    }
    eprintln!("largest change of an orthonormal input: {worst:e} (old projection: {worst_old:e})");
    assert!(
        worst_old > 1e-9,
        "the old projection was wrong for large rotations"
    );
}

/// Polar factor U Vᵀ from nalgebra's SVD (det > 0 here, so no sign fix is needed).
fn svd_polar(m: &Mat3) -> Mat3 {
    let svd = m.svd(true, true);
    svd.u.unwrap() * svd.v_t.unwrap()
}

#[test]
fn perturbed_inputs_are_projected_to_the_polar_factor_or_refused() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for i in 0..2_000 {
        let r = rotation_case(&mut rng, i);
        let scale = [1e-12, 1e-9, 3e-7][i % 3];
        let noise = Mat3::from_fn(|_, _| scale * (2.0 * rng.random::<f64>() - 1.0));
        let m = r.matrix() + noise;
        let p = nearest_rotation(&m).expect("within the tolerance");
        assert!(
            orthonormality_error(p.matrix()) <= ORTHONORMAL_ROUND_OFF,
            "case {i}"
        );
        // the SVD's own round-off is a few 1e-16 per entry
        let d = (p.matrix() - svd_polar(&m)).abs().max();
        assert!(
            d <= 2e-15,
            "case {i} (noise {scale:e}): {d:e} from the SVD polar factor"
        );
    }
    // beyond the tolerance, and reflections, are refused
    let m = Mat3::identity() * (1.0 + 1e-5);
    let e = nearest_rotation(&m).unwrap_err();
    assert!((e.orthonormality_error - 2e-5).abs() < 1e-9, "{e:?}");
    let mut flip = Mat3::identity();
    flip[(2, 2)] = -1.0;
    assert!(nearest_rotation(&flip).unwrap_err().determinant < 0.0);
}

/// Cases for the Python comparison: the S3QT preset, 64 seeded rotations (the first ones near and
/// at 180°), ω₀ and Γ random; per line R (9, rows), ω₀ (3), Γ (9), then M(R) (36, rows), C (6),
/// G (6), ξ̇ (6) of eq. (4), each as Rust prints an f64 (shortest text that reads back exactly).
fn eq4_reference() -> String {
    let model = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let mut out = String::from(
        "# tests/rotation_projection.rs: S3QT; R(9 rows) omega0(3) gammas(9) | M(36 rows) C(6) G(6) xi_dot(6)\n",
    );
    let put = |out: &mut String, x: f64| {
        let _ = write!(out, "{x:?} ");
    };
    for i in 0..64 {
        let r = rotation_case(&mut rng, i);
        let omega = Vec3::from_fn(|_, _| 4.0 * rng.random::<f64>() - 2.0);
        let gammas: [Vec3; 3] = std::array::from_fn(|_| {
            Vec3::from_fn(|k, _| [4.0, 4.0, -12.0][k] * rng.random::<f64>())
        });
        let state = ToolState {
            position: Vec3::zeros(),
            velocity: Vec3::zeros(),
            attitude: r,
            omega,
        };
        let mm = model.mass_matrix(&r);
        let c = model.coriolis(&r, &omega);
        let g = model.gravity_term(&r);
        let xi = model.forward_dynamics(&state, &gammas, &ExternalWrench::default());
        for j in 0..3 {
            for k in 0..3 {
                put(&mut out, r.matrix()[(j, k)]);
            }
        }
        omega.iter().for_each(|x| put(&mut out, *x));
        gammas
            .iter()
            .flat_map(|v| v.iter())
            .for_each(|x| put(&mut out, *x));
        out.push_str("| ");
        for j in 0..6 {
            for k in 0..6 {
                put(&mut out, mm[(j, k)]);
            }
        }
        for v in [c, g, xi] {
            v.iter().for_each(|x| put(&mut out, *x));
        }
        out.pop();
        out.push('\n');
    }
    out
}

/// The committed reference file is what Rust computes now (rewrite it with `SMQT_BLESS=1`).
#[test]
fn eq4_reference_file_is_current() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/rotations_eq4.txt");
    let now = eq4_reference();
    if std::env::var_os("SMQT_BLESS").is_some() {
        std::fs::write(&path, &now).unwrap();
    }
    let stored =
        std::fs::read_to_string(&path).expect("tests/data/rotations_eq4.txt (SMQT_BLESS=1)");
    let parse = |s: &str| -> Vec<f64> {
        s.lines()
            .filter(|l| !l.starts_with('#'))
            .flat_map(|l| l.split_whitespace())
            .filter(|t| *t != "|")
            .map(|t| t.parse().unwrap())
            .collect()
    };
    let (a, b) = (parse(&now), parse(&stored));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        // the same code on the same doubles: equal but for a compiler's freedom (none in Rust
        // without fast-math), so 1 ulp-scale slack only
        assert!(
            (x - y).abs() <= 1e-15 * y.abs().max(1.0),
            "{x} vs stored {y}"
        );
    }
}
