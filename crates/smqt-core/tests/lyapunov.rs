//! Theorems 1 and 2 on the reduced model (4) with ideal wrench actuation U = R̄[F_d; M_d]:
//! along closed-loop RK4 trajectories the Lyapunov value V never increases beyond integration
//! error, and the errors converge. The controller is evaluated at every RK4 stage (continuous-time
//! law) with the reference at the stage's time.
#![allow(clippy::needless_range_loop)]
mod common;

use common::*;
use rand::Rng;
use smqt_core::control::{Gains, S2qtController, S3qtController, ToolController, ToolReference};
use smqt_core::dynamics::rk4_step;
use smqt_core::so3::exp;
use smqt_core::{ExternalWrench, ModelParams, Real, Rot3, SmqtModel, ToolState, Vec3, Vec6};

/// Closed loop with ideal actuation. Returns the final state, the largest increase of V between
/// steps relative to V(0), and the largest |roll about u| change (S2QT).
fn simulate<const N: usize, C: ToolController<N>, R: Fn(Real) -> ToolReference>(
    ctrl: &C,
    reference: R,
    mut s: ToolState,
    t_end: Real,
    dt: Real,
) -> (ToolState, Real, Vec<Real>) {
    let model = *ctrl.model();
    let law = |t: Real, x: &ToolState| -> Vec6 {
        let (w, _) = ctrl.update(x, &reference(t), None).expect("finite");
        model.control_action_of_wrench(&x.attitude, &w)
    };
    let v = |t: Real, x: &ToolState| ctrl.update(x, &reference(t), None).unwrap().1.lyapunov;
    let v0 = v(0.0, &s);
    let mut v_prev = v0;
    let mut worst_increase: Real = 0.0;
    let mut vs = vec![v0];
    let steps = (t_end / dt).round() as usize;
    for k in 0..steps {
        let t = k as Real * dt;
        s = rk4_step(&model, t, &s, law, &ExternalWrench::zero(), dt);
        let vk = v(t + dt, &s);
        worst_increase = worst_increase.max((vk - v_prev) / v0.max(1e-12));
        v_prev = vk;
        if k % 100 == 0 {
            vs.push(vk);
        }
    }
    (s, worst_increase, vs)
}

fn random_hold_reference(r: &mut impl rand::Rng) -> ToolReference {
    ToolReference::hold(vec3(r, 1.0), rotation(r))
}

/// Theorem 2 from 50 random initial conditions (attitude errors up to ~150°, 1 m/s, 1 rad/s).
#[test]
fn s3qt_lyapunov_decreases_and_pose_converges() {
    let model = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let ctrl = S3qtController::new(model, S3qtController::<3>::default_gains()).unwrap();
    let mut r = rng(21);
    let mut worst_inc: Real = 0.0;
    let (mut worst_pos, mut worst_ang): (Real, Real) = (0.0, 0.0);
    for _ in 0..50 {
        let reference = random_hold_reference(&mut r);
        let offset =
            Rot3::from_scaled_axis(vec3(&mut r, 1.0).normalize() * r.random_range(0.0..2.6));
        let attitude = reference.attitude * offset;
        let tip = reference.tip_position + vec3(&mut r, 1.0);
        let s0 = ToolState {
            position: tip - attitude * model.tip(),
            velocity: vec3(&mut r, 1.0),
            attitude,
            omega: vec3(&mut r, 1.0),
        };
        let (s, inc, _) = simulate(&ctrl, |_| reference, s0, 10.0, 2e-3);
        worst_inc = worst_inc.max(inc);
        let (_, d) = ctrl.update(&s, &reference, None).unwrap();
        worst_pos = worst_pos.max(d.tip_error.norm());
        worst_ang = worst_ang.max(d.attitude_error_angle);
    }
    println!("S3QT: worst V increase {worst_inc:.2e} (rel. V0), final tip error {worst_pos:.2e} m, attitude {worst_ang:.2e} rad");
    assert!(worst_inc < 1e-9, "V increased by {worst_inc} of V0");
    assert!(worst_pos < 1e-4, "tip error {worst_pos}");
    assert!(worst_ang < 1e-4, "attitude error {worst_ang}");
}

/// Theorem 2 with a moving reference (tip on a circle, attitude swinging about a fixed axis):
/// V still never increases — this checks the ω_d, ω̇_d and ẍ_d feed-forward terms of the law.
#[test]
fn s3qt_lyapunov_decreases_on_moving_reference() {
    let model = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let ctrl = S3qtController::new(model, S3qtController::<3>::default_gains()).unwrap();
    let mut r = rng(5);
    for _ in 0..10 {
        let axis = vec3(&mut r, 1.0).normalize();
        let base = rotation(&mut r);
        let (a, w) = (r.random_range(0.1..0.6), r.random_range(0.5..1.5));
        let centre = vec3(&mut r, 1.0);
        let reference = move |t: Real| {
            let th = a * (w * t).sin();
            let th_d = a * w * (w * t).cos();
            let th_dd = -a * w * w * (w * t).sin();
            let rd = base * exp(&(axis * th));
            ToolReference {
                tip_position: centre
                    + Vec3::new((w * t).cos(), (w * t).sin(), 0.2 * (2.0 * w * t).sin()) * 0.5,
                tip_velocity: Vec3::new(-(w * t).sin(), (w * t).cos(), 0.4 * (2.0 * w * t).cos())
                    * (0.5 * w),
                tip_acceleration: Vec3::new(
                    -(w * t).cos(),
                    -(w * t).sin(),
                    -0.8 * (2.0 * w * t).sin(),
                ) * (0.5 * w * w),
                attitude: rd,
                omega: axis * th_d,
                omega_dot: axis * th_dd,
                pointing: rd * Vec3::x(),
            }
        };
        let r0 = reference(0.0);
        let s0 = ToolState {
            position: r0.tip_position - r0.attitude * model.tip() + vec3(&mut r, 0.5),
            velocity: vec3(&mut r, 0.5),
            attitude: r0.attitude * Rot3::from_scaled_axis(vec3(&mut r, 0.8)),
            omega: vec3(&mut r, 0.5),
        };
        let (s, inc, _) = simulate(&ctrl, reference, s0, 12.0, 2e-3);
        assert!(inc < 1e-9, "V increased by {inc} of V0");
        let (_, d) = ctrl.update(&s, &reference(12.0), None).unwrap();
        assert!(
            d.tip_error.norm() < 1e-4,
            "tracking error {}",
            d.tip_error.norm()
        );
        assert!(
            d.attitude_error_angle < 1e-4,
            "attitude {}",
            d.attitude_error_angle
        );
    }
}

/// Theorem 1 on the S2QT of its assumptions (joint line through the centre of mass, tip on it),
/// 50 random initial conditions: V₁ never increases, the tip converges, the joint line points at
/// γ_d, and the unactuated roll about the joint line stays where it started (no initial roll rate).
#[test]
fn s2qt_lyapunov_decreases_and_tip_converges() {
    let model = SmqtModel::new(ModelParams::<2>::s2qt_ideal()).unwrap();
    let ctrl = S2qtController::new(model, S2qtController::default_gains()).unwrap();
    let u = ctrl.pointing_axis();
    let mut r = rng(33);
    let mut worst_inc: Real = 0.0;
    let (mut worst_pos, mut worst_ang, mut worst_roll): (Real, Real, Real) = (0.0, 0.0, 0.0);
    for _ in 0..50 {
        // desired pointing within 60° of level N, tip anywhere within 1 m
        let yaw = r.random_range(-3.0..3.0);
        let pitch = r.random_range(-1.0..1.0);
        let rd = Rot3::from_euler_angles(0.0, pitch, yaw);
        let reference = ToolReference::hold(vec3(&mut r, 1.0), rd);
        let attitude = rd
            * Rot3::from_euler_angles(
                r.random_range(-0.5..0.5),
                r.random_range(-0.8..0.8),
                r.random_range(-0.8..0.8),
            );
        let mut omega = vec3(&mut r, 1.0);
        omega -= u * u.dot(&omega); // no initial roll rate about the unactuated axis
        let s0 = ToolState {
            position: reference.tip_position + vec3(&mut r, 0.8) - attitude * model.tip(),
            velocity: vec3(&mut r, 1.0),
            attitude,
            omega,
        };
        // roll about the line: the angle of the tool's E axis about u relative to the start is
        // measured by the rate about u, which must stay zero
        let (s, inc, _) = simulate(&ctrl, |_| reference, s0, 10.0, 2e-3);
        worst_inc = worst_inc.max(inc);
        let (_, d) = ctrl.update(&s, &reference, None).unwrap();
        worst_pos = worst_pos.max(d.tip_error.norm());
        worst_ang = worst_ang.max(d.attitude_error_angle);
        worst_roll = worst_roll.max(u.dot(&s.omega).abs());
    }
    println!("S2QT: worst V increase {worst_inc:.2e}, tip {worst_pos:.2e} m, pointing {worst_ang:.2e} rad, roll rate {worst_roll:.2e} rad/s");
    assert!(worst_inc < 1e-9, "V increased by {worst_inc} of V0");
    assert!(worst_pos < 1e-4, "tip error {worst_pos}");
    assert!(worst_ang < 1e-3, "pointing error {worst_ang}");
    assert!(worst_roll < 1e-9, "roll rate {worst_roll}");
}

/// The paper's sign errors matter: with Theorem 2's k_R term as printed,
/// $k_R[R_0^\top R_d - R_d^\top R_0]^\vee = -2k_R e_R$, the attitude is driven away from R_d and
/// V grows, so the tests above can fail.
#[test]
fn paper_sign_of_k_r_would_increase_v() {
    let model = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let gains = S3qtController::<3>::default_gains();
    let ctrl = S3qtController::new(model, gains).unwrap();
    let reference = ToolReference::hold(Vec3::zeros(), Rot3::identity());
    let s0 = ToolState {
        position: -model.tip(),
        velocity: Vec3::zeros(),
        attitude: Rot3::from_euler_angles(0.3, 0.0, 0.0),
        omega: Vec3::zeros(),
    };
    let run = |printed: bool| {
        let law = |_t: Real, x: &ToolState| {
            let (mut w, d) = ctrl.update(x, &reference, None).unwrap();
            if printed {
                // replace +k_R e_R by the printed −2 k_R e_R
                w.moment -= d.attitude_error * (3.0 * gains.k_r);
            }
            model.control_action_of_wrench(&x.attitude, &w)
        };
        let mut s = s0;
        for k in 0..1000 {
            s = rk4_step(
                &model,
                k as Real * 1e-3,
                &s,
                law,
                &ExternalWrench::zero(),
                1e-3,
            );
        }
        ctrl.update(&s, &reference, None).unwrap().1
    };
    let v0 = ctrl.update(&s0, &reference, None).unwrap().1.lyapunov;
    let corrected = run(false);
    let printed = run(true);
    assert!(
        corrected.lyapunov < v0,
        "corrected law: V {v0} -> {}",
        corrected.lyapunov
    );
    assert!(
        printed.lyapunov > v0,
        "printed law: V {v0} -> {}",
        printed.lyapunov
    );
    assert!(
        printed.attitude_error_angle > 0.3,
        "printed law: attitude error {}",
        printed.attitude_error_angle
    );
}

#[test]
fn bad_inputs_give_errors_not_panics() {
    let model = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let ctrl = S3qtController::new(model, S3qtController::<3>::default_gains()).unwrap();
    let reference = ToolReference::hold(Vec3::zeros(), Rot3::identity());
    let mut s = ToolState::default();
    s.velocity.x = Real::NAN;
    assert!(ctrl.update(&s, &reference, None).is_err());
    let s = ToolState::default();
    let mut bad = reference;
    bad.tip_acceleration.z = Real::INFINITY;
    assert!(ctrl.update(&s, &bad, None).is_err());
    assert!(ctrl
        .update(&s, &reference, Some(Vec3::new(Real::NAN, 0.0, 0.0)))
        .is_err());
    let huge = ToolState {
        position: Vec3::repeat(1e300),
        ..ToolState::default()
    };
    assert!(ctrl.update(&huge, &reference, None).is_err());
    // gains and models are validated with the field named
    let bad_gains = Gains {
        k_x: -1.0,
        ..S3qtController::<3>::default_gains()
    };
    let e = S3qtController::new(model, bad_gains).unwrap_err();
    assert!(format!("{e}").starts_with("gains.k_x"));
    let s2 = SmqtModel::new(ModelParams::<2>::s2qt_prototype()).unwrap();
    assert!(S3qtController::new(s2, S3qtController::<3>::default_gains()).is_err());
}

/// Tracking the paper's Fig. 5 rectangle (S2QT, pointing held level North) and a circle (S3QT,
/// attitude held): with ideal actuation V never increases and the tracking error vanishes.
#[test]
fn rectangle_and_circle_tracking_converge() {
    use smqt_core::trajectory::{Circle, Plane, Rectangle, Trajectory};
    let rect = Rectangle {
        centre: Vec3::new(0.0, 0.0, -1.5),
        width: 1.0,
        height: 0.6,
        period: 8.0,
        t0: 0.0,
        plane: Plane::NorthDown,
        attitude: Rot3::identity(),
    };
    rect.validate().unwrap();
    let model = SmqtModel::new(ModelParams::<2>::s2qt_ideal()).unwrap();
    let ctrl = S2qtController::new(model, S2qtController::default_gains()).unwrap();
    let r0 = rect.sample(0.0);
    let s0 = ToolState::at_rest(
        r0.tip_position + Vec3::new(0.2, -0.1, 0.1) - model.tip(),
        Rot3::from_euler_angles(0.0, 0.1, -0.1),
    );
    let (s, inc, _) = simulate(&ctrl, |t| rect.sample(t), s0, 16.0, 2e-3);
    let (_, d) = ctrl.update(&s, &rect.sample(16.0), None).unwrap();
    println!(
        "S2QT rectangle: V increase {inc:.2e}, tip error after 2 periods {:.2e} m",
        d.tip_error.norm()
    );
    assert!(inc < 1e-9, "V increased by {inc} of V0");
    assert!(
        d.tip_error.norm() < 1e-4,
        "tip error {}",
        d.tip_error.norm()
    );
    assert!(d.attitude_error_angle < 1e-3);

    let circle = Circle {
        centre: Vec3::new(0.0, 0.0, -1.5),
        radius: 0.5,
        period: 6.0,
        t0: 0.0,
        phase: 0.0,
        plane: Plane::NorthEast,
        attitude: Rot3::from_euler_angles(0.0, 0.0, 0.5),
    };
    circle.validate().unwrap();
    let model = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let ctrl = S3qtController::new(model, S3qtController::<3>::default_gains()).unwrap();
    let c0 = circle.sample(0.0);
    let s0 = ToolState::at_rest(
        c0.tip_position - model.tip() + Vec3::new(0.3, 0.2, -0.1),
        Rot3::identity(),
    );
    let (s, inc, _) = simulate(&ctrl, |t| circle.sample(t), s0, 12.0, 2e-3);
    let (_, d) = ctrl.update(&s, &circle.sample(12.0), None).unwrap();
    println!(
        "S3QT circle: V increase {inc:.2e}, tip error after 2 periods {:.2e} m",
        d.tip_error.norm()
    );
    assert!(inc < 1e-9, "V increased by {inc} of V0");
    assert!(
        d.tip_error.norm() < 1e-4,
        "tip error {}",
        d.tip_error.norm()
    );
    assert!(d.attitude_error_angle < 1e-4);
}
