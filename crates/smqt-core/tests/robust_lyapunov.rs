//! The robust layer's guarantee (docs/ROBUST.md, "Proof"): Theorem 2's law with the predictor and
//! the momentum observer, on the reduced model (4) with ideal actuation, a constant measurement
//! latency τ and a constant unknown external wrench F_e. Inside the assumptions (exact model,
//! τ known, F_e constant) the composite function
//!   W = V(x(t)) + (α/2)|F_e − F̂(t)|²,   α = 2 / (k K_o),  k = min(k_x, k_ω)
//! never increases beyond the sampled-data tolerance, and the tip error goes to zero. Outside
//! them (the latency not predicted) W grows: the guarantee ends there. With the second-order
//! observer (r = K₁q + K₂∫q, estimate r + τK₂q) the composite function is
//!   W = V + α ζᵀ(P ⊗ I)ζ,  ζ = (q, ∫q − F_e/K₂),  AᵀP + PA = −I,  α = 2|c|²/k,
//! A = [[−K₁, −K₂], [1, 0]], c = (−(K₁ + τK₂), −K₂) (docs/ROBUST.md, "The second-order observer").
//!
//! Ideal actuation: the allocator is the unconstrained least-norm Γ = Bᵀ(BBᵀ)⁻¹[F_d; M_d] (no cones),
//! held over each control period T; the plant is eq. (4) by RK4 at the same step.
#![allow(clippy::needless_range_loop)]
mod common;

use std::collections::VecDeque;

use common::*;
use rand::Rng;
use smqt_core::alloc::{Allocate, Allocation, AllocationStatus};
use smqt_core::control::{S3qtController, ToolController, ToolReference};
use smqt_core::dynamics::rk4_step;
use smqt_core::robust::{Robust, RobustConfig};
use smqt_core::stack::{Measurement, ToolStack};
use smqt_core::{ExternalWrench, ModelParams, Real, SmqtModel, ToolState, Vec3, Wrench};

/// Least-norm thrusts for a wrench: exact, unconstrained (the "ideal actuation" of the proof).
struct LeastNorm<const N: usize> {
    model: SmqtModel<N>,
}

impl<const N: usize> Allocate<N> for LeastNorm<N> {
    fn allocate(&mut self, wrench: &Wrench) -> Allocation<N> {
        let mut b = nalgebra::DMatrix::<Real>::zeros(6, 3 * N);
        let e = self.model.effectiveness();
        for r in 0..6 {
            for c in 0..3 * N {
                b[(r, c)] = e.entry(r, c);
            }
        }
        let w = nalgebra::DVector::from_column_slice(&[
            wrench.force.x,
            wrench.force.y,
            wrench.force.z,
            wrench.moment.x,
            wrench.moment.y,
            wrench.moment.z,
        ]);
        let bbt = &b * b.transpose();
        let g = b.transpose() * bbt.lu().solve(&w).unwrap_or_else(|| w.clone() * 0.0);
        let gammas = core::array::from_fn(|i| Vec3::new(g[3 * i], g[3 * i + 1], g[3 * i + 2]));
        Allocation {
            gammas,
            status: AllocationStatus::Optimal,
            residual: Wrench::zero(),
            iterations: 0,
            objective: 0.0,
            dual_bound: None,
        }
    }
}

struct Run {
    /// largest rise of W over one control period (J)
    worst_rise: Real,
    w0: Real,
    w_end: Real,
    final_tip_error: Real,
    final_estimate_error: Real,
}

/// One closed loop: latency `tau` (s, a whole number of periods), robust layer `config`
/// (predicting over `predict_latency` measurement ages: the true one inside the assumptions).
/// One random start: the initial state, the reference held, the constant unknown wrench.
#[derive(Clone, Copy)]
struct Case {
    start: ToolState,
    reference: ToolReference,
    fe: ExternalWrench,
}

/// `weight` scales the observer's part of W (1: the composite function; 0: W = V, the law's
/// function alone).
fn run(
    ctrl: &S3qtController<3>,
    config: RobustConfig,
    case: &Case,
    tau: Real,
    t_end: Real,
    period: Real,
    weight: Real,
) -> Run {
    let Case {
        start,
        reference,
        fe,
    } = *case;
    let reference = &reference;
    let model = *ctrl.model();
    let mut stack = ToolStack::new(*ctrl, LeastNorm { model })
        .with_robust(Robust::new(config).expect("valid config"));
    let gains = ctrl.gains();
    let k = gains.k_x.min(gains.k_omega);
    let alpha = weight * 2.0 / (k * config.observer_gain);
    let (k1, k2, lead) = (
        config.observer_gain,
        config.observer_integral_gain,
        config.observer_lead,
    );
    // P of AᵀP + PA = −I for A = [[−K₁, −K₂], [1, 0]] (solved by hand: docs/ROBUST.md)
    let (p11, p12, p22) = if k2 > 0.0 {
        let p12 = 1.0 / (2.0 * k2);
        let p11 = (1.0 + 2.0 * p12) / (2.0 * k1);
        (p11, p12, k1 * p12 + k2 * p11)
    } else {
        (0.0, 0.0, 0.0)
    };
    let c2 = (k1 + lead * k2).powi(2) + k2 * k2;
    let alpha2 = weight * 2.0 * c2 / k;
    let delay = (tau / period).round() as usize;
    let mut past: VecDeque<(Real, ToolState)> = VecDeque::new();
    let mut x = start;
    let mut gammas = [Vec3::zeros(); 3];
    let steps = (t_end / period).round() as usize;
    let composite = |x: &ToolState, est: &ExternalWrench, stack: &ToolStack<3, _, _>| {
        let v = ctrl.update(x, reference, None).expect("finite").1.lyapunov;
        if k2 > 0.0 {
            let (q, q_int) = stack.robust().expect("robust layer").observer().stages();
            let qt = q_int - fe.to_vector() / k2;
            let quad: Real = (0..6)
                .map(|i| p11 * q[i] * q[i] + 2.0 * p12 * q[i] * qt[i] + p22 * qt[i] * qt[i])
                .sum();
            v + alpha2 * quad
        } else {
            let e = fe.to_vector() - est.to_vector();
            v + 0.5 * alpha * e.norm_squared()
        }
    };
    let mut estimate = ExternalWrench::zero();
    let w0 = composite(&x, &estimate, &stack);
    let mut w_prev = w0;
    let mut worst_rise: Real = 0.0;
    for k in 0..steps {
        let t = k as Real * period;
        past.push_back((t, x));
        // the newest measurement at least τ old (the oldest held before τ has passed)
        while past.len() > delay + 1 {
            past.pop_front();
        }
        let (t_m, x_m) = past[0];
        let m = Measurement {
            state: x_m,
            time: t_m,
            tip_force_world: None,
        };
        let tick = stack.tick_measured(t, &m, reference, false);
        gammas = tick.allocation.gammas;
        estimate = tick.robust.expect("robust layer on").estimate;
        // the composite is evaluated once the measurement is τ old (before that the observer
        // has not started: the loop runs open on the initial state's prediction)
        let w = composite(&x, &estimate, &stack);
        if t >= tau + 2.0 * period {
            worst_rise = worst_rise.max(w - w_prev);
        }
        w_prev = w;
        let g = gammas;
        x = rk4_step(
            &model,
            t,
            &x,
            |_, s: &ToolState| model.control_action(&s.attitude, &g),
            &fe,
            period,
        );
    }
    let _ = gammas;
    let tip = x.tip_position(&model.tip()) - reference.tip_position;
    Run {
        worst_rise,
        w0,
        w_end: w_prev,
        final_tip_error: tip.norm(),
        final_estimate_error: (fe.to_vector() - estimate.to_vector()).norm(),
    }
}

fn s3qt() -> S3qtController<3> {
    let model = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    S3qtController::new(model, S3qtController::<3>::default_gains()).unwrap()
}

fn robust(k_o: Real) -> RobustConfig {
    RobustConfig {
        predict: true,
        observer_gain: k_o,
        max_force: 1e3,
        max_torque: 1e3,
        ..RobustConfig::default()
    }
}

fn random_case(r: &mut impl Rng, model: &SmqtModel<3>) -> Case {
    let reference = ToolReference::hold(Vec3::new(0.0, 0.0, -2.0), smqt_core::Rot3::identity());
    let mut start = ToolState::at_rest(
        reference.tip_position - model.tip(),
        smqt_core::Rot3::identity(),
    );
    start.position += vec3(r, 0.3);
    start.attitude = smqt_core::Rot3::from_scaled_axis(vec3(r, 0.35)); // up to ~35° about each axis
    start.velocity = vec3(r, 0.3);
    start.omega = vec3(r, 0.3);
    let fe = ExternalWrench {
        force_world: vec3(r, 3.0),
        torque_tool: vec3(r, 0.3),
    };
    Case {
        start,
        reference,
        fe,
    }
}

/// The 50 random starts of the module doc with `config`: every W goes to zero and every estimate
/// to F_e; returns the largest rise of W over one period relative to W(0) and the largest final
/// tip error (m).
fn fifty_starts(config: RobustConfig, tau: Real, period: Real) -> (Real, Real) {
    let ctrl = s3qt();
    let model = *ctrl.model();
    let mut r = rng(22);
    let mut worst_rel: Real = 0.0;
    let mut worst_tip: Real = 0.0;
    for k in 0..50 {
        let case = random_case(&mut r, &model);
        let out = run(&ctrl, config, &case, tau, 12.0, period, 1.0);
        worst_rel = worst_rel.max(out.worst_rise / out.w0);
        worst_tip = worst_tip.max(out.final_tip_error);
        assert!(
            out.w_end < 1e-6 * out.w0,
            "case {k}: W did not go to zero ({} → {})",
            out.w0,
            out.w_end
        );
        assert!(
            out.final_estimate_error < 1e-6,
            "case {k}: F̂ − F_e = {}",
            out.final_estimate_error
        );
    }
    (worst_rel, worst_tip)
}

#[test]
fn inside_the_assumptions_the_composite_function_never_rises_and_the_tip_converges() {
    let (worst_rel, worst_tip) = fifty_starts(robust(5.0), 0.030, 0.001);
    println!("worst rise of W per period / W(0): {worst_rel:.3e}; worst final tip error {worst_tip:.3e} m");
    assert!(
        worst_rel < 1e-6,
        "W rose by {worst_rel:e} of W(0) in one period"
    );
    assert!(worst_tip < 1e-6, "tip error {worst_tip} m after 12 s");
}

/// The same with the second-order observer of the gust rows (docs/ROBUST.md): K₁ = 40 1/s,
/// K₂ = 400 1/s², lead τ = 30 ms; W of the module doc never rises beyond the same tolerance.
#[test]
fn with_the_second_order_observer_the_composite_function_never_rises() {
    let config = RobustConfig {
        observer_integral_gain: 400.0,
        observer_lead: 0.03,
        ..robust(40.0)
    };
    assert_fifty_starts_converge("second order", config);
    // the observer's part is what keeps W from rising: from rest on the reference the unknown
    // wrench first pushes the tool away, so V alone rises (V(0) = 0) while W does not
    let ctrl = s3qt();
    let mut r = rng(23);
    let mut case = random_case(&mut r, ctrl.model());
    case.start = ToolState::at_rest(
        case.reference.tip_position - ctrl.model().tip(),
        smqt_core::Rot3::identity(),
    );
    let w = run(&ctrl, config, &case, 0.030, 4.0, 0.001, 1.0);
    let v = run(&ctrl, config, &case, 0.030, 4.0, 0.001, 0.0);
    println!(
        "from rest on the reference: W rises at most {:.3e} of W(0); V alone rises by {:.3e} J (W(0) = {:.3e} J)",
        w.worst_rise / w.w0,
        v.worst_rise,
        w.w0
    );
    assert!(w.worst_rise < 1e-6 * w.w0);
    // V alone fails the tolerance W passes (measured: by 3.8×)
    assert!(
        v.worst_rise > 1e-6 * w.w0,
        "V alone rose by only {} J",
        v.worst_rise
    );
}

/// The same proof at the one setting's gains (docs/ROBUST.md, "One setting for every goal"):
/// K₁ = 15 1/s, K₂ = 400 1/s², lead 30 ms — an under-damped observer (damping 0.375), the
/// composite function's $P$ and $\alpha$ from the same formulas.
#[test]
fn at_the_one_settings_gains_the_composite_function_never_rises() {
    let config = RobustConfig {
        observer_integral_gain: 400.0,
        observer_lead: 0.03,
        ..robust(15.0)
    };
    assert_fifty_starts_converge("one setting", config);
}

/// The 50 starts of [`fifty_starts`] with `config` at 30 ms of latency: W never rises beyond
/// round-off (1e-6 of W(0) per period) and the tip error is below 1 µm after 12 s.
fn assert_fifty_starts_converge(name: &str, config: RobustConfig) {
    let (worst_rel, worst_tip) = fifty_starts(config, 0.030, 0.001);
    println!("{name}: worst rise of W per period / W(0): {worst_rel:.3e}; worst final tip error {worst_tip:.3e} m");
    assert!(
        worst_rel < 1e-6,
        "{name}: W rose by {worst_rel:e} of W(0) in one period"
    );
    assert!(
        worst_tip < 1e-6,
        "{name}: tip error {worst_tip} m after 12 s"
    );
}

/// Outside assumption A: the same loop with the latency not predicted. At 100 ms (control period
/// 2 ms: 50 commands in the horizon, inside the history's 62) the predicted loop still converges
/// with W never rising; without the prediction W rises by 4.7 % of W(0) within one period (the
/// loop still settles, slowly: W(12 s) is half of W(0) instead of 1e-18 of it).
#[test]
fn without_the_prediction_a_long_latency_breaks_the_guarantee() {
    let ctrl = s3qt();
    let model = *ctrl.model();
    let mut r = rng(22);
    let case = random_case(&mut r, &model);
    let (period, tau, k_o) = (0.002, 0.1, 5.0);
    let config = robust(k_o);
    config
        .validate_horizon(tau, period, period)
        .expect("inside the history");
    let inside = run(&ctrl, config, &case, tau, 12.0, period, 1.0);
    let outside = run(
        &ctrl,
        RobustConfig {
            predict: false,
            ..config
        },
        &case,
        tau,
        12.0,
        period,
        1.0,
    );
    println!(
        "tau {tau} s: predicted: worst rise/W(0) {:.3e}, W(12 s)/W(0) {:.3e}; not predicted: worst rise/W(0) {:.3e}, W(12 s)/W(0) {:.3e}",
        inside.worst_rise / inside.w0,
        inside.w_end / inside.w0,
        outside.worst_rise / outside.w0,
        outside.w_end / outside.w0
    );
    assert!(inside.worst_rise < 1e-6 * inside.w0);
    assert!(inside.w_end < 1e-6 * inside.w0);
    // the guarantee is W never rising: without the prediction it rises by percents of W(0)
    assert!(
        outside.worst_rise > 1e-2 * outside.w0,
        "W rose by only {:e} of W(0) without the prediction",
        outside.worst_rise / outside.w0
    );
}

/// The observer's known wrench is the tip force the controller uses: with a tip-force filter,
/// the filtered one (`ToolStack::tick_measured`; docs/ROBUST.md, "The known wrench"). The
/// reference is the derivation: the observer estimates $F_e - F_k$, here with no true external
/// wrench and a measured tip force that steps to $F$ at $t_0$ (a sensor offset), so its
/// estimate is $-F_k$ through its first-order response. Unfiltered that is
/// $-F(1 - e^{-K_o s})$, $s = t - t_0$; through the filter's lag $1/(\tau s + 1)$ it is the two
/// lags in cascade, $-F\big(1 - \frac{a e^{-bs} - b e^{-as}}{a - b}\big)$ with $a = K_o$,
/// $b = 1/\tau$. Tolerance 5e-3 of $|F|$: the observer's left-rule recursion deviates from the
/// continuous lag by about $K_oT/2$ = 2.5e-3 relative at $T$ = 1 ms (the filter is discretised
/// exactly), measured below it. With the raw force in the observer (the rule before) the
/// filtered case deviates by 0.54 of $|F|$.
#[test]
fn the_observer_takes_the_filtered_tip_force_as_known() {
    let ctrl = s3qt();
    let model = *ctrl.model();
    let (k_o, tau, period, t0): (Real, Real, Real, Real) = (5.0, 0.5, 0.001, 0.1);
    let f = Vec3::new(1.5, -1.0, 0.5);
    let config = RobustConfig {
        predict: false,
        ..robust(k_o)
    };
    let reference = ToolReference::hold(Vec3::new(0.0, 0.0, -2.0), smqt_core::Rot3::identity());
    for filtered in [false, true] {
        let mut stack = ToolStack::new(ctrl, LeastNorm { model })
            .with_robust(Robust::new(config).expect("valid config"));
        if filtered {
            stack = stack.with_tip_force_filter(
                smqt_core::tip_force_filter::TipForceFilter::new(tau).expect("valid τ"),
            );
        }
        let mut x = ToolState::at_rest(
            reference.tip_position - model.tip(),
            smqt_core::Rot3::identity(),
        );
        let mut worst: Real = 0.0;
        for k in 0..((2.0 / period).round() as usize) {
            let t = k as Real * period;
            let m = Measurement {
                state: x,
                time: t,
                tip_force_world: Some(if t >= t0 - 1e-12 { f } else { Vec3::zeros() }),
            };
            let tick = stack.tick_measured(t, &m, &reference, false);
            let estimate = tick.robust.expect("robust layer on").estimate.force_world;
            let s = t - t0;
            let response = if s < 0.0 {
                0.0
            } else if filtered {
                let (a, b) = (k_o, 1.0 / tau);
                1.0 - (a * (-b * s).exp() - b * (-a * s).exp()) / (a - b)
            } else {
                1.0 - (-k_o * s).exp()
            };
            worst = worst.max((estimate + f * response).norm() / f.norm());
            let g = tick.allocation.gammas;
            x = rk4_step(
                &model,
                t,
                &x,
                |_, s: &ToolState| model.control_action(&s.attitude, &g),
                &ExternalWrench::zero(),
                period,
            );
        }
        println!(
            "filtered {filtered}: largest deviation from the derived response {worst:.2e} of |F|"
        );
        assert!(worst < 5e-3, "filtered {filtered}: {worst}");
    }
}
