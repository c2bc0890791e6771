//! The momentum observer and the predictor against independent references: the observer's
//! estimate of a constant unknown wrench follows the first-order response r(t) = F_e (1 − e^{−K_o t})
//! that its derivation gives (docs/ROBUST.md), on the reduced model (4) driven by arbitrary
//! commands; the predictor reproduces the plant's own RK4 trajectory under the same commands.
mod common;

use common::*;
use smqt_core::dynamics::rk4_step;
use smqt_core::robust::history::WrenchHistory;
use smqt_core::robust::observer::MomentumObserver;
use smqt_core::robust::predictor::predict;
use smqt_core::{ExternalWrench, ModelParams, Real, SmqtModel, ToolState, Vec3, Wrench};

/// Weight support in the tool frame (so the tool does not fall away) plus a slowly turning
/// excitation (N, N·m) at step `k` of 5 ms.
fn commands(k: usize, model: &SmqtModel<3>, attitude: &smqt_core::Rot3) -> Wrench {
    let t = k as Real * 0.005;
    let w = model.mass_total() * model.gravity();
    let excitation = Vec3::new(
        0.8 * (1.3 * t).sin(),
        0.5 * (0.7 * t).cos(),
        0.4 * (2.1 * t).sin(),
    );
    Wrench::new(
        attitude.inverse() * Vec3::new(0.0, 0.0, w) + excitation,
        Vec3::new(
            0.05 * (0.9 * t).sin(),
            0.04 * (1.7 * t).cos(),
            0.03 * (0.5 * t).sin(),
        ),
    )
}

/// The largest deviation, over 4 s and 5 random cases, of the discrete observer's estimate from
/// the continuous first-order response $F_e(1 - e^{-K_o t})$, relative to $|F_e|$, at period `period`.
fn observer_error(period: Real) -> Real {
    let model = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let mut r = rng(5);
    let k_o = 5.0;
    let steps_per_command = (0.005 / period).round() as usize;
    let mut worst: Real = 0.0;
    for _ in 0..5 {
        let fe = ExternalWrench {
            force_world: vec3(&mut r, 3.0),
            torque_tool: vec3(&mut r, 0.3),
        };
        let mut x = ToolState::at_rest(
            Vec3::new(0.0, 0.0, -2.0),
            smqt_core::Rot3::from_scaled_axis(vec3(&mut r, 0.3)),
        );
        x.omega = vec3(&mut r, 0.3);
        x.velocity = vec3(&mut r, 0.3);
        let mut history = WrenchHistory::new();
        let mut obs = MomentumObserver::new(k_o);
        for k in 0..((4.0 / period).round() as usize) {
            let t = k as Real * period;
            let est = obs.update(&model, &history, &x, t, &ExternalWrench::zero());
            let expected = fe.to_vector() * (1.0 - (-k_o * t).exp());
            worst = worst.max((est.to_vector() - expected).norm() / fe.to_vector().norm());
            if k % steps_per_command == 0 {
                history.push(t, commands(k / steps_per_command, &model, &x.attitude));
            }
            let w = history.at(t);
            x = rk4_step(
                &model,
                t,
                &x,
                |_, s: &ToolState| model.control_action_of_wrench(&s.attitude, &w),
                &fe,
                period,
            );
        }
    }
    worst
}

/// The discrete observer (trapezoid rule on β and U, explicit in r) against the continuous
/// first-order response its derivation gives, while the tool turns at up to 6 rad/s: the
/// deviation is first order in the period (it halves when the period halves: measured 4.1e-2,
/// 2.1e-2 of |F_e| at 1 and 0.5 ms), so the test checks that order (ratio 1.6–2.4) and the
/// size at 1 ms (< 5e-2). A wrong term of β or of U would leave an error that does not shrink.
#[test]
fn the_estimate_of_a_constant_wrench_converges_to_the_first_order_response() {
    let coarse = observer_error(0.001);
    let fine = observer_error(0.0005);
    println!("deviation from the first-order response: {coarse:.3e} at 1 ms, {fine:.3e} at 0.5 ms");
    assert!(coarse < 5e-2, "{coarse}");
    let ratio = coarse / fine;
    assert!(
        (1.6..2.4).contains(&ratio),
        "not first order in the period: ratio {ratio}"
    );
}

/// The prediction over 40 ms of recorded commands equals the plant's trajectory under the same
/// commands and wrench (the same RK4 with the same steps: equal to round-off, 1e-12 m).
#[test]
fn the_prediction_is_the_plant_under_the_same_commands() {
    let model = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let mut r = rng(6);
    let fe = ExternalWrench {
        force_world: vec3(&mut r, 3.0),
        torque_tool: vec3(&mut r, 0.3),
    };
    let period = 0.005;
    let start = {
        let mut x = ToolState::at_rest(Vec3::new(0.0, 0.0, -2.0), rotation(&mut r));
        x.omega = vec3(&mut r, 0.5);
        x.velocity = vec3(&mut r, 0.5);
        x
    };
    let mut history = WrenchHistory::new();
    let mut x = start;
    for k in 0..8 {
        let t = k as Real * period;
        let w = commands(k, &model, &x.attitude);
        history.push(t, w);
        x = rk4_step(
            &model,
            t,
            &x,
            |_, s: &ToolState| model.control_action_of_wrench(&s.attitude, &w),
            &fe,
            period,
        );
    }
    let p = predict(&model, &history, &start, 0.0, 8.0 * period, &fe, period);
    assert!(
        (p.position - x.position).norm() < 1e-12,
        "{}",
        (p.position - x.position).norm()
    );
    assert!((p.velocity - x.velocity).norm() < 1e-12);
    assert!((p.omega - x.omega).norm() < 1e-12);
    assert!((p.attitude.matrix() - x.attitude.matrix()).norm() < 1e-12);
    // and it is not the trivial answer
    assert!((p.position - start.position).norm() > 1e-4);
}

/// The plant of [`predict`]'s reference: RK4 at `fine` s steps, split at every command, the
/// commands held as recorded.
fn exact_piecewise(
    model: &SmqtModel<3>,
    history: &WrenchHistory,
    start: &ToolState,
    horizon: Real,
    fe: &ExternalWrench,
    fine: Real,
) -> ToolState {
    let mut x = *start;
    let mut t = 0.0;
    while t < horizon - 1e-15 {
        let (w, change) = history.segment(t, horizon);
        let h = (change.unwrap_or(horizon) - t).min(fine);
        x = rk4_step(
            model,
            t,
            &x,
            |_, s: &ToolState| model.control_action_of_wrench(&s.attitude, &w),
            fe,
            h,
        );
        t += h;
    }
    x
}

/// Commands every `period` over `horizon`: [`commands`] plus a random jump per command (up to
/// `jump` N and `jump`/10 N·m per axis), as a noisy measurement makes the law's commands jump.
fn jumpy_history(
    model: &SmqtModel<3>,
    r: &mut impl rand::Rng,
    start: &ToolState,
    period: Real,
    horizon: Real,
    jump: Real,
) -> WrenchHistory {
    let mut history = WrenchHistory::new();
    let n = (horizon / period).ceil() as usize;
    for k in 0..=n {
        let w = commands(k, model, &start.attitude);
        let j = Wrench::new(vec3(r, jump), vec3(r, 0.1 * jump));
        history.push(k as Real * period - 0.37 * period, w + j);
    }
    history
}

/// The prediction in few steps, the commands of a step as their least-squares line
/// (`robust::predictor`, module doc), against the commands integrated exactly (RK4 at 0.1 ms
/// split at every command): the largest tip-position error over random starts (0.5 m/s,
/// 1 rad/s), command periods of 2 and 5 ms with random jumps of 1 N between commands.
///
/// Bound: 10 µm at the tip for horizons to 100 ms at the default `max_step` (50 ms), 1/50 of
/// the motion capture's position noise (0.5 mm std) the prediction starts from, so invisible in
/// the loop. Measured (2026-12-24): 0.02 / 0.38 / 2.1 / 3.5 µm at 10 / 30 / 50 / 100 ms; the
/// line's slope with the wrong sign gives 21 / 172 / 359 / 592 µm (the test fails), i.e. the
/// first moment is what makes one step enough.
#[test]
fn few_steps_with_the_commands_as_a_line_match_the_exact_integration() {
    let model = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let d = model.tip();
    let mut r = rng(7);
    let default_step = smqt_core::robust::RobustConfig::default().max_step;
    assert_eq!(default_step, 0.05);
    for (horizon, max_step) in [
        (0.01, default_step),
        (0.03, default_step),
        (0.05, default_step),
        (0.1, default_step),
        (0.03, 0.005),
    ] {
        let mut worst: Real = 0.0;
        let mut worst_v: Real = 0.0;
        for period in [0.002, 0.005] {
            for _ in 0..20 {
                let fe = ExternalWrench {
                    force_world: vec3(&mut r, 3.0),
                    torque_tool: vec3(&mut r, 0.3),
                };
                let mut start = ToolState::at_rest(Vec3::new(0.0, 0.0, -2.0), rotation(&mut r));
                start.omega = vec3(&mut r, 1.0);
                start.velocity = vec3(&mut r, 0.5);
                let history = jumpy_history(&model, &mut r, &start, period, horizon, 1.0);
                let exact = exact_piecewise(&model, &history, &start, horizon, &fe, 1e-4);
                let p = predict(&model, &history, &start, 0.0, horizon, &fe, max_step);
                worst = worst.max((p.tip_position(&d) - exact.tip_position(&d)).norm());
                worst_v = worst_v.max((p.tip_velocity(&d) - exact.tip_velocity(&d)).norm());
            }
        }
        println!("horizon {horizon} max_step {max_step}: tip error {worst:.3e} m, tip velocity {worst_v:.3e} m/s");
        assert!(worst < 1e-5, "horizon {horizon}: tip error {worst} m");
        assert!(
            worst_v < 1e-4,
            "horizon {horizon}: tip velocity error {worst_v} m/s"
        );
    }
}

/// A horizon of round-off length (down to the smallest subnormal) predicts a finite state equal
/// to the start to within that step: no overflow of the line's slope, no NaN.
#[test]
fn a_vanishing_horizon_predicts_the_start() {
    let model = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let mut r = rng(9);
    let mut start = ToolState::at_rest(Vec3::new(0.0, 0.0, -2.0), rotation(&mut r));
    start.omega = vec3(&mut r, 1.0);
    start.velocity = vec3(&mut r, 0.5);
    let history = jumpy_history(&model, &mut r, &start, 0.005, 0.03, 1.0);
    for horizon in [1e-6, 1e-12, 1e-100, 1e-300, 5e-324] {
        let p = predict(
            &model,
            &history,
            &start,
            0.0,
            horizon,
            &ExternalWrench::zero(),
            0.05,
        );
        assert!(p.is_finite(), "horizon {horizon}");
        assert!(
            (p.position - start.position).norm() <= 1e-5,
            "horizon {horizon}"
        );
    }
}
