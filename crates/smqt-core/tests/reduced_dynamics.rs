//! Eq. (4) against the full constrained Newton–Euler model of eq. (3), and the energy of eq. (4).
//!
//! The reference solves eq. (3) directly: unknowns are the tool's accelerations (ẍ₀, ω̇₀), each
//! quadrotor's ẍᵢ and the constraint forces Nᵢ (a KKT system with the joint constraint (2)
//! differentiated twice, ẍᵢ = ẍ₀ + R₀(ω̇₀ × rᵢ) + R₀(ω₀ × (ω₀ × rᵢ))), solved by a dense LU.
#![allow(clippy::needless_range_loop)]
mod common;

use common::*;
use nalgebra::{DMatrix, DVector};
use smqt_core::dynamics::rk4_step;
use smqt_core::so3::skew;
use smqt_core::{ExternalWrench, Mat3, SmqtModel, ToolState, Vec3, Vec6};

/// Newton–Euler with constraint forces, eq. (3). Returns (ẍ₀ world, ω̇₀ tool).
fn newton_euler<const N: usize>(
    model: &SmqtModel<N>,
    s: &ToolState,
    gammas: &[Vec3; N],
    ext: &ExternalWrench,
) -> (Vec3, Vec3) {
    let p = model.params();
    let g = model.gravity();
    let r0 = *s.attitude.matrix();
    let w = s.omega;
    let n = 6 + 6 * N; // [ẍ₀, ω̇₀, ẍ_1..ẍ_N, N_1..N_N]
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut b = DVector::<f64>::zeros(n);
    let e3 = Vec3::z();
    let xi = |i: usize| 6 + 3 * i;
    let ni = |i: usize| 6 + 3 * N + 3 * i;
    // tool translation: m₀ẍ₀ + Σ Nᵢ = m₀ g e₃ + f_e
    a.view_mut((0, 0), (3, 3))
        .copy_from(&(Mat3::identity() * p.tool.mass));
    for i in 0..N {
        a.view_mut((0, ni(i)), (3, 3)).copy_from(&Mat3::identity());
    }
    b.rows_mut(0, 3)
        .copy_from(&(e3 * p.tool.mass * g + ext.force_world));
    // tool rotation: J₀ω̇₀ + Σ S(rᵢ)R₀ᵀNᵢ = −ω₀×J₀ω₀ + τ_e
    a.view_mut((3, 3), (3, 3)).copy_from(&p.tool.inertia);
    for i in 0..N {
        a.view_mut((3, ni(i)), (3, 3))
            .copy_from(&(skew(&p.attachments[i].r) * r0.transpose()));
    }
    b.rows_mut(3, 3)
        .copy_from(&(-w.cross(&(p.tool.inertia * w)) + ext.torque_tool));
    for i in 0..N {
        let mi = p.quadrotors[i].mass;
        let ri = p.attachments[i].r;
        // quadrotor translation: mᵢẍᵢ − Nᵢ = −λᵢRᵢe₃ + mᵢ g e₃, with λᵢRᵢe₃ = R₀Γᵢ
        let row = 6 + 3 * i;
        a.view_mut((row, xi(i)), (3, 3))
            .copy_from(&(Mat3::identity() * mi));
        a.view_mut((row, ni(i)), (3, 3))
            .copy_from(&(-Mat3::identity()));
        b.rows_mut(row, 3)
            .copy_from(&(-(r0 * gammas[i]) + e3 * mi * g));
        // constraint: ẍᵢ − ẍ₀ − R₀(ω̇₀ × rᵢ) = R₀(ω₀ × (ω₀ × rᵢ)); R₀(ω̇₀×rᵢ) = −R₀S(rᵢ)ω̇₀
        let row = 6 + 3 * N + 3 * i;
        a.view_mut((row, xi(i)), (3, 3))
            .copy_from(&Mat3::identity());
        a.view_mut((row, 0), (3, 3)).copy_from(&(-Mat3::identity()));
        a.view_mut((row, 3), (3, 3)).copy_from(&(r0 * skew(&ri)));
        b.rows_mut(row, 3).copy_from(&(r0 * w.cross(&w.cross(&ri))));
    }
    let sol = a.lu().solve(&b).expect("KKT system is non-singular");
    (
        Vec3::new(sol[0], sol[1], sol[2]),
        Vec3::new(sol[3], sol[4], sol[5]),
    )
}

fn check_random<const N: usize>(seed: u64, count: usize) -> f64 {
    let mut r = rng(seed);
    let mut worst: f64 = 0.0;
    for _ in 0..count {
        let model: SmqtModel<N> = random_model(&mut r);
        let s = random_state(&mut r, 3.0, 4.0);
        let mut gammas = [Vec3::zeros(); N];
        for g in gammas.iter_mut() {
            *g = vec3(&mut r, 15.0);
        }
        let ext = ExternalWrench {
            force_world: vec3(&mut r, 5.0),
            torque_tool: vec3(&mut r, 1.0),
        };
        let (xdd, wd) = newton_euler(&model, &s, &gammas, &ext);
        let acc = model.forward_dynamics(&s, &gammas, &ext);
        let reference = Vec6::new(xdd.x, xdd.y, xdd.z, wd.x, wd.y, wd.z);
        let rel = (acc - reference).norm() / reference.norm().max(1.0);
        worst = worst.max(rel);
        // eq. (4) residual with M, C, G as printed
        let lhs = model.mass_matrix(&s.attitude) * reference
            + model.coriolis(&s.attitude, &s.omega)
            + model.gravity_term(&s.attitude);
        let rhs = model.control_action(&s.attitude, &gammas) + ext.to_vector();
        assert!(
            (lhs - rhs).norm() <= 1e-9 * rhs.norm().max(1.0),
            "eq. (4) residual {}",
            (lhs - rhs).norm()
        );
    }
    worst
}

#[test]
fn eq4_matches_newton_euler_kkt() {
    let w2 = check_random::<2>(1, 100);
    let w3 = check_random::<3>(2, 100);
    let w4 = check_random::<4>(3, 50);
    let w6 = check_random::<6>(4, 50);
    let worst = w2.max(w3).max(w4).max(w6);
    println!(
        "eq. (4) vs Newton-Euler KKT: worst relative error {worst:.2e} over 300 random states"
    );
    assert!(worst < 1e-9, "worst relative error {worst}");
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut r = rng(7);
    for _ in 0..200 {
        let model: SmqtModel<3> = random_model(&mut r);
        let m = model.mass_matrix(&rotation(&mut r));
        assert!((m - m.transpose()).norm() < 1e-12 * m.norm());
        let eig = m.symmetric_eigen().eigenvalues;
        assert!(eig.min() > 0.0, "eigenvalues {eig}");
    }
}

/// The momentum in closed form equals $M(R_0)\,\xi$ from the formed matrix (random models and
/// states; the two differ by the round-off of 6×6 products: 1e-12 relative).
#[test]
fn momentum_is_the_mass_matrix_times_xi() {
    let mut r = rng(8);
    for _ in 0..200 {
        let model: SmqtModel<3> = random_model(&mut r);
        let s = random_state(&mut r, 2.0, 3.0);
        let reference = model.mass_matrix(&s.attitude) * s.xi();
        let p = model.momentum(&s);
        assert!(
            (p - reference).norm() <= 1e-12 * reference.norm().max(1.0),
            "{p} vs {reference}"
        );
    }
}

/// With U = 0, F_e = 0 and g = 0 the kinetic energy ½ξᵀMξ is conserved; with g ≠ 0 the total
/// energy (kinetic + potential) is. RK4 error bounds the drift.
#[test]
fn energy_is_conserved_without_input() {
    let mut r = rng(11);
    for gravity in [0.0, 9.81] {
        for _ in 0..5 {
            let mut model: SmqtModel<3> = random_model(&mut r);
            let mut p = *model.params();
            p.gravity = gravity;
            model = SmqtModel::new(p).unwrap();
            let mut s = random_state(&mut r, 1.0, 3.0);
            let e0 = model.energy(&s);
            let dt = 1e-3;
            let mut worst: f64 = 0.0;
            for k in 0..2000 {
                s = rk4_step(
                    &model,
                    k as f64 * dt,
                    &s,
                    |_, _| Vec6::zeros(),
                    &ExternalWrench::zero(),
                    dt,
                );
                worst = worst.max((model.energy(&s) - e0).abs());
            }
            let scale = model
                .kinetic_energy(&random_state(&mut r, 1.0, 3.0))
                .max(e0.abs())
                .max(1.0);
            assert!(worst < 1e-7 * scale, "energy drift {worst} (g = {gravity})");
        }
    }
}

/// The quadrotor attitude dynamics (5): torque-free rotation conserves the rotational energy and
/// the angular momentum in the world frame.
#[test]
fn quadrotor_attitude_torque_free_invariants() {
    let model = SmqtModel::new(smqt_core::ModelParams::<2>::s2qt_prototype()).unwrap();
    let j = model.params().quadrotors[0].inertia;
    let mut r_i = smqt_core::Rot3::identity();
    let mut w = Vec3::new(0.3, 2.0, -1.0);
    let e0 = 0.5 * w.dot(&(j * w));
    let h0 = r_i * (j * w);
    for _ in 0..5000 {
        let (rn, wn) =
            smqt_core::dynamics::quad_attitude_step(&model, 0, &r_i, &w, &Vec3::zeros(), 1e-4);
        r_i = rn;
        w = wn;
    }
    let e1 = 0.5 * w.dot(&(j * w));
    let h1 = r_i * (j * w);
    assert!((e1 - e0).abs() < 1e-8 * e0, "energy {e0} -> {e1}");
    assert!((h1 - h0).norm() < 1e-5 * h0.norm(), "momentum {h0} -> {h1}");
}
