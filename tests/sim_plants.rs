//! Cross-checks of the two plants of `smqt::sim::plant`:
//!
//! (a) open loop: the same rotor-command law in both engines gives the same tool trajectory;
//! (b) the joints: anchors stay together; commanded far beyond the cone, the swing stays ≤ φ + 1°;
//! (c) rapier with no rotors and g = 0 conserves momentum and energy (a check of the mass
//!     properties), and free fall is exact;
//! (d) bad inputs and divergence give errors, not panics;
//! (e) rapier's direct multibody stepping (smqt's rapier patch) equals rapier's pipeline, and the
//!     patched mass matrix equals upstream's algorithm.
//!
//! Run: `cargo test -p smqt --test sim_plants -- --nocapture` (prints the figures).

use smqt::core::mixer::{Mixer, ThrustTorque};
use smqt::core::model::{ModelParams, SmqtModel};
use smqt::core::so3::{angle_between, attitude_error, exp};
use smqt::core::{Real, Rot3, ToolState, Vec3};
use smqt::sim::plant::rapier::{RapierPlant, RapierStepping};
use smqt::sim::plant::reduced::ReducedPlant;
use smqt::sim::plant::{
    hover_thrusts, DisturbanceInput, Plant, PlantConfig, PlantInit, RotorArray, SimError,
};

/// Attitude PD per quadrotor, computed from the plant's own state: τ = −k_R e_R − k_ω ω + ω×Jω
/// (gains from a 4 Hz, ζ = 0.8 second-order response), mixed by `smqt_core::mixer`.
fn pd_commands<const N: usize>(
    plant: &dyn Plant<N>,
    desired: &[Rot3; N],
    thrust: &[Real; N],
) -> RotorArray<N> {
    let s = plant.state();
    let p = plant.model().params();
    let wn = 2.0 * std::f64::consts::PI * 4.0;
    let mut out = [[0.0; 4]; N];
    for i in 0..N {
        let q = &p.quadrotors[i];
        let qs = &s.quadrotors[i];
        let e_r = attitude_error(&qs.attitude, &desired[i]);
        let w = qs.omega;
        let tau = -(q.inertia * e_r) * (wn * wn) - (q.inertia * w) * (2.0 * 0.8 * wn)
            + w.cross(&(q.inertia * w));
        let mixer = Mixer::new(q).unwrap();
        out[i] = mixer
            .mix(&ThrustTorque {
                thrust: thrust[i],
                torque: tau,
            })
            .rotor_thrusts;
    }
    out
}

/// The desired attitudes and thrusts of the open-loop test at time t: small sinusoidal tilts
/// (≤ 8°, inside the cones) about world N and E with per-quadrotor phases, and ±5 % thrust.
fn open_loop_reference<const N: usize>(t: Real, hover: &[Real; N]) -> ([Rot3; N], [Real; N]) {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut r = [Rot3::identity(); N];
    let mut l = [0.0; N];
    for i in 0..N {
        let ph = i as Real * 1.3;
        let roll = 6f64.to_radians() * (two_pi * 0.6 * t + ph).sin();
        let pitch = 5f64.to_radians() * (two_pi * 0.45 * t + 2.0 * ph).sin();
        let yaw = 4f64.to_radians() * (two_pi * 0.3 * t + ph).sin();
        r[i] = exp(&Vec3::new(roll, pitch, yaw));
        l[i] = hover[i] * (1.0 + 0.05 * (two_pi * 0.8 * t + ph).sin());
    }
    (r, l)
}

struct Agreement {
    max_position: Real,
    max_angle_deg: Real,
    max_swing_deg: Real,
}

/// Runs both engines for `duration` with commands updated at 1 kHz (held) and `substeps`
/// physics steps per command (physics step 1 ms / substeps); returns the largest tool position
/// and attitude difference over the run.
fn open_loop<const N: usize>(params: ModelParams<N>, substeps: usize, duration: Real) -> Agreement {
    let model = SmqtModel::new(params).unwrap();
    let tool0 = ToolState::at_rest(Vec3::new(0.0, 0.0, -2.0), Rot3::identity());
    let init = PlantInit::hover(&model, tool0);
    let config = PlantConfig::default();
    let mut a = RapierPlant::new(model, &config, &init).unwrap();
    let mut b = ReducedPlant::new(model, &config, &init).unwrap();
    let hover = hover_thrusts(&model);
    let control_dt = 1e-3;
    let dt = control_dt / substeps as Real;
    let ticks = (duration / control_dt).round() as usize;
    let mut out = Agreement {
        max_position: 0.0,
        max_angle_deg: 0.0,
        max_swing_deg: 0.0,
    };
    for k in 0..ticks {
        let t = k as Real * control_dt;
        let (r_d, lambda) = open_loop_reference(t, &hover);
        let ca = pd_commands(&a, &r_d, &lambda);
        let cb = pd_commands(&b, &r_d, &lambda);
        a.set_rotor_commands(&ca).unwrap();
        b.set_rotor_commands(&cb).unwrap();
        for _ in 0..substeps {
            a.step(dt).unwrap();
            b.step(dt).unwrap();
        }
        let (sa, sb) = (a.state(), b.state());
        out.max_position = out
            .max_position
            .max((sa.tool.position - sb.tool.position).norm());
        out.max_angle_deg = out
            .max_angle_deg
            .max(angle_between(&sa.tool.attitude, &sb.tool.attitude).to_degrees());
        for i in 0..N {
            out.max_swing_deg = out.max_swing_deg.max(sa.swing[i].to_degrees());
        }
    }
    let (sa, sb) = (a.state(), b.state());
    eprintln!(
        "open loop N={N}, dt = {:.2e} s: tool moved {:.3} m, turned {:.2} deg; max |dx0| = {:.3e} m, max angle = {:.3e} deg, max swing {:.1} deg",
        dt,
        (sb.tool.position - tool0.position).norm(),
        angle_between(&sb.tool.attitude, &tool0.attitude).to_degrees(),
        out.max_position,
        out.max_angle_deg,
        out.max_swing_deg,
    );
    let _ = sa;
    out
}

/// Largest tool and quadrotor pose and velocity differences between two plants.
fn state_gap<const N: usize>(a: &dyn Plant<N>, b: &dyn Plant<N>) -> (Real, Real) {
    let (sa, sb) = (a.state(), b.state());
    let mut pos: Real = (sa.tool.position - sb.tool.position).norm();
    // attitude gap as |Ra − Rb| (Frobenius): an acos-based angle has a sqrt(eps) ≈ 1e-8 floor
    let att = |a: &Rot3, b: &Rot3| (a.matrix() - b.matrix()).norm();
    let mut rest: Real = att(&sa.tool.attitude, &sb.tool.attitude)
        .max((sa.tool.velocity - sb.tool.velocity).norm())
        .max((sa.tool.omega - sb.tool.omega).norm());
    for i in 0..N {
        let (qa, qb) = (&sa.quadrotors[i], &sb.quadrotors[i]);
        pos = pos.max((qa.position - qb.position).norm());
        rest = rest
            .max(att(&qa.attitude, &qb.attitude))
            .max((qa.velocity - qb.velocity).norm())
            .max((qa.omega - qb.omega).norm());
    }
    (pos, rest)
}

/// (e) The direct multibody step (`Multibody::smqt_step_free`) against rapier's
/// `PhysicsPipeline::step`: the same command law for 2 s, 1 and 4 substeps, S2QT and S3QT.
/// Both run rapier's multibody dynamics; they must agree to round-off (1e-9 over 2000 steps,
/// where a one-step lag in the velocities or a missed force would be ~1e-3).
fn direct_matches_pipeline<const N: usize>(
    params: ModelParams<N>,
    substeps: usize,
    quad_spin: Real,
) -> (Real, Real) {
    let model = SmqtModel::new(params).unwrap();
    let tool0 = ToolState {
        omega: Vec3::new(0.3, -0.2, 0.5),
        velocity: Vec3::new(0.2, 0.1, -0.1),
        ..ToolState::at_rest(Vec3::new(0.0, 0.0, -2.0), Rot3::identity())
    };
    let mut init = PlantInit::hover(&model, tool0);
    for w in init.quad_omegas.iter_mut() {
        *w = Vec3::new(0.0, 0.0, quad_spin);
    }
    let config = PlantConfig::default();
    let mut a = RapierPlant::new(model, &config, &init).unwrap();
    let mut b = RapierPlant::new(model, &config, &init).unwrap();
    assert_eq!(a.stepping(), RapierStepping::Direct);
    b.set_stepping(RapierStepping::Pipeline).unwrap();
    a.set_substeps(substeps);
    b.set_substeps(substeps);
    let hover = hover_thrusts(&model);
    let mut worst = (0.0 as Real, 0.0 as Real);
    for k in 0..2000 {
        let t = k as Real * 1e-3;
        let (r_d, lambda) = open_loop_reference(t, &hover);
        let cmd = pd_commands(&b, &r_d, &lambda);
        let disturbance = DisturbanceInput {
            tip_force_world: Vec3::new(0.5 * t.sin(), -0.3, 0.2),
            wind_world: Vec3::new(1.0, 0.5, 0.0),
        };
        a.set_rotor_commands(&cmd).unwrap();
        b.set_rotor_commands(&cmd).unwrap();
        a.set_disturbance(&disturbance).unwrap();
        b.set_disturbance(&disturbance).unwrap();
        a.step(1e-3).unwrap();
        b.step(1e-3).unwrap();
        let g = state_gap(&a, &b);
        worst = (worst.0.max(g.0), worst.1.max(g.1));
    }
    eprintln!(
        "direct vs pipeline N={N}, {substeps} substep(s), yaw spin {quad_spin} rad/s: max position gap {:.2e} m, max attitude/velocity gap {:.2e}",
        worst.0, worst.1
    );
    worst
}

#[test]
fn direct_stepping_equals_rapier_pipeline() {
    // spin 0: rates ≲ 1 rad/s; spin 20 rad/s: rapier's implicit-Coriolis energy guard runs
    // every step (dt·|v| ≥ 1e-3), computed from the bodies in the direct step and from the
    // formed mass matrix in the pipeline
    for (substeps, spin) in [(1, 0.0), (4, 0.0), (1, 20.0)] {
        let (p, r) = direct_matches_pipeline(ModelParams::s2qt_prototype(), substeps, spin);
        assert!(p < 1e-9 && r < 1e-9, "S2QT {substeps}: {p:e} m, {r:e}");
        let (p, r) = direct_matches_pipeline(ModelParams::s3qt(), substeps, spin);
        assert!(p < 1e-9 && r < 1e-9, "S3QT {substeps}: {p:e} m, {r:e}");
    }
}

/// (e) The patched multibody mass matrix (non-zero Jacobian columns only) against upstream
/// rapier's algorithm, along the open-loop run with spinning quadrotors (so that the gyroscopic
/// and Coriolis terms of the augmented matrix are non-zero): equal to round-off.
#[test]
fn patched_mass_matrix_equals_upstream() {
    fn worst<const N: usize>(params: ModelParams<N>) -> Real {
        let model = SmqtModel::new(params).unwrap();
        let tool0 = ToolState {
            omega: Vec3::new(0.4, -0.3, 0.6),
            ..ToolState::at_rest(Vec3::new(0.0, 0.0, -2.0), Rot3::identity())
        };
        let mut init = PlantInit::hover(&model, tool0);
        for (i, w) in init.quad_omegas.iter_mut().enumerate() {
            *w = Vec3::new(1.0 + i as Real, -2.0, 3.0 - i as Real);
        }
        let mut plant = RapierPlant::new(model, &PlantConfig::default(), &init).unwrap();
        let hover = hover_thrusts(&model);
        let mut worst: Real = 0.0;
        for k in 0..500 {
            let (r_d, lambda) = open_loop_reference(k as Real * 1e-3, &hover);
            let cmd = pd_commands(&plant, &r_d, &lambda);
            plant.set_rotor_commands(&cmd).unwrap();
            plant.step(1e-3).unwrap();
            if k % 50 == 0 {
                worst = worst.max(plant.mass_matrix_patch_gap(1e-3));
            }
        }
        eprintln!("patched vs upstream mass matrix, N={N}: worst relative gap {worst:.2e}");
        worst
    }
    assert!(worst(ModelParams::s2qt_prototype()) < 1e-13);
    assert!(worst(ModelParams::s3qt()) < 1e-13);
}

/// (a) S2QT: rapier multibody vs reduced model (eqs. 4 + 5) for 2 s, same command law.
///
/// The reduced engine integrates with RK4 (error O(dt⁴), negligible here) and rapier with a
/// first-order (semi-implicit Euler) step, so the gap between them is rapier's error and must
/// shrink in proportion to the physics step: halving dt halves it. The ratios are checked in
/// [1.8, 2.2] per halving (first order gives 2, measured 2.00; a second-order error would give
/// 4, an error that does not come from the step size 1).
#[test]
fn open_loop_engines_agree_s2qt() {
    let r = open_loop(ModelParams::s2qt_prototype(), 1, 2.0);
    let r2 = open_loop(ModelParams::s2qt_prototype(), 2, 2.0);
    let r4 = open_loop(ModelParams::s2qt_prototype(), 4, 2.0);
    // the assertion at the runner's physics step, 1 ms
    assert!(
        r.max_swing_deg < 32.0,
        "the test must stay inside the cones"
    );
    assert!(
        r.max_position < 1e-3,
        "position differs by {} m",
        r.max_position
    );
    assert!(
        r.max_angle_deg < 0.1,
        "attitude differs by {} deg",
        r.max_angle_deg
    );
    // first-order convergence of the gap in the physics step
    for (coarse, fine, what) in [
        (r.max_position, r2.max_position, "1 → 0.5 ms"),
        (r2.max_position, r4.max_position, "0.5 → 0.25 ms"),
    ] {
        let ratio = coarse / fine;
        eprintln!("position gap ratio {what}: {ratio:.2}");
        assert!(
            (1.8..=2.2).contains(&ratio),
            "halving the step ({what}) divided the gap by {ratio} (first order: 2)"
        );
    }
}

/// (a) S3QT, same check.
#[test]
fn open_loop_engines_agree_s3qt() {
    let r = open_loop(ModelParams::s3qt(), 1, 2.0);
    assert!(
        r.max_swing_deg < 65.0,
        "the test must stay inside the cones"
    );
    assert!(
        r.max_position < 1e-3,
        "position differs by {} m",
        r.max_position
    );
    assert!(
        r.max_angle_deg < 0.1,
        "attitude differs by {} deg",
        r.max_angle_deg
    );
}

/// (b) Each quadrotor commanded to 70° from the tool's D axis (cone 32°): the limit torque holds
/// the swing within φ + 1°, every excursion is recorded, and the anchors stay together.
#[test]
fn joint_cone_is_enforced_and_anchors_hold() {
    let model = SmqtModel::new(ModelParams::s2qt_prototype()).unwrap();
    let phi = model.cones()[0].half_angle;
    let tool0 = ToolState::at_rest(Vec3::new(0.0, 0.0, -5.0), Rot3::identity());
    let init = PlantInit::hover(&model, tool0);
    let mut plant = RapierPlant::new(model, &PlantConfig::default(), &init).unwrap();
    let hover = hover_thrusts(&model);
    let dt = 1e-3;
    let mut max_swing: Real = 0.0;
    let mut max_anchor: Real = 0.0;
    for k in 0..2000 {
        let t = k as Real * dt;
        // push the quadrotors out in changing directions: 70° tilts about rotating axes
        let a0 = Vec3::new((3.0 * t).cos(), (3.0 * t).sin(), 0.0) * 70f64.to_radians();
        let a1 = Vec3::new(-(2.0 * t).sin(), (2.0 * t).cos(), 0.0) * 70f64.to_radians();
        let tool_r = plant.state().tool.attitude;
        let desired = [tool_r * exp(&a0), tool_r * exp(&a1)];
        let c = pd_commands(&plant, &desired, &hover);
        plant.set_rotor_commands(&c).unwrap();
        plant.step(dt).unwrap();
        let s = plant.state();
        for i in 0..2 {
            max_swing = max_swing.max(s.swing[i]);
        }
        for e in plant.joint_anchor_errors() {
            max_anchor = max_anchor.max(e);
        }
    }
    let log = plant.joint_limits();
    let overshoot_deg = (max_swing - phi).to_degrees();
    eprintln!(
        "cone: phi = {:.1} deg, max swing = {:.3} deg (overshoot {:.3} deg), {} excursions, time outside {:?} s; max anchor gap {:.2e} m",
        phi.to_degrees(),
        max_swing.to_degrees(),
        overshoot_deg,
        log.excursions.len(),
        log.time_outside,
        max_anchor
    );
    assert!(overshoot_deg > 0.0, "the command must reach the limit");
    assert!(overshoot_deg < 1.0, "overshoot {overshoot_deg} deg");
    assert!(!log.excursions.is_empty());
    assert!(log
        .excursions
        .iter()
        .all(|e| e.peak_overshoot <= max_swing - phi + 1e-15));
    assert!(max_anchor < 1e-9, "anchor gap {max_anchor} m");
}

/// (c) rapier, no rotors, g = 0: linear and angular momentum and kinetic energy are conserved
/// (with the model's masses and inertias — a check that rapier uses those mass properties), and
/// the swing stays inside the (widened) cones so no limit torque acts.
#[test]
fn rapier_conserves_momentum_and_energy_without_forces() {
    let mut params = ModelParams::s3qt();
    params.gravity = 0.0;
    for a in params.attachments.iter_mut() {
        a.phi = std::f64::consts::FRAC_PI_2;
    }
    let model = SmqtModel::new(params).unwrap();
    let r0 = exp(&Vec3::new(0.1, -0.2, 0.3));
    let mut tool0 = ToolState::at_rest(Vec3::new(1.0, -2.0, -3.0), r0);
    tool0.velocity = Vec3::new(0.5, 0.1, -0.2);
    tool0.omega = Vec3::new(0.15, -0.1, 0.4);
    let mut init = PlantInit::hover(&model, tool0);
    init.rotor_thrusts = [[0.0; 4]; 3];
    for (i, w) in init.quad_omegas.iter_mut().enumerate() {
        *w += Vec3::new(0.05 * i as Real, -0.1, 1.0 + 0.5 * i as Real);
    }
    let mut plant = RapierPlant::new(model, &PlantConfig::default(), &init).unwrap();
    plant.set_rotor_commands(&[[0.0; 4]; 3]).unwrap();
    let (p0, l0) = plant.momentum();
    let e0 = plant.kinetic_energy();
    // the initial velocities are those asked for
    let s = plant.state();
    assert!((s.tool.velocity - tool0.velocity).norm() < 1e-12);
    assert!((s.tool.omega - tool0.omega).norm() < 1e-12);
    for i in 0..3 {
        assert!((s.quadrotors[i].omega - init.quad_omegas[i]).norm() < 1e-12);
    }
    let dt = 1e-3;
    let (mut dp, mut dl, mut de): (Real, Real, Real) = (0.0, 0.0, 0.0);
    for _ in 0..2000 {
        plant.step(dt).unwrap();
        let (p, l) = plant.momentum();
        dp = dp.max((p - p0).norm() / p0.norm());
        dl = dl.max((l - l0).norm() / l0.norm());
        de = de.max((plant.kinetic_energy() - e0).abs() / e0);
        assert!(plant.cone_torques().iter().all(|t| t.norm() == 0.0));
    }
    eprintln!(
        "free multibody, dt = 1 ms, 2 s: rel. drift linear momentum {dp:.2e}, angular momentum {dl:.2e}, kinetic energy {de:.2e}"
    );
    assert!(dp < 1e-4, "linear momentum drift {dp}");
    assert!(dl < 1e-4, "angular momentum drift {dl}");
    assert!(de < 1e-4, "energy drift {de}");
}

/// (c) Free fall with zero thrust: the system's centre of mass follows ½ g t²: rapier's
/// symplectic Euler with s substeps gives x_n = ½ g t_n² (1 + 1/(s n)); RK4 is exact.
#[test]
fn free_fall_is_exact() {
    let model = SmqtModel::new(ModelParams::s2qt_prototype()).unwrap();
    let tool0 = ToolState::at_rest(Vec3::zeros(), Rot3::identity());
    let mut init = PlantInit::hover(&model, tool0);
    init.rotor_thrusts = [[0.0; 4]; 2];
    let config = PlantConfig::default();
    let mut a = RapierPlant::new(model, &config, &init).unwrap();
    let mut b = ReducedPlant::new(model, &config, &init).unwrap();
    let dt = 1e-3;
    let n = 500;
    for _ in 0..n {
        a.step(dt).unwrap();
        b.step(dt).unwrap();
    }
    let t = n as Real * dt;
    let g = model.gravity();
    let za = a.state().tool.position.z;
    let zb = b.state().tool.position.z;
    let s = a.substeps() as Real;
    let euler = 0.5 * g * t * t * (1.0 + 1.0 / (s * n as Real));
    assert!((za - euler).abs() < 1e-9, "rapier {za} vs {euler}");
    assert!((zb - 0.5 * g * t * t).abs() < 1e-12, "reduced {zb}");
    assert!(a.state().tool.position.xy().norm() < 1e-12);
}

/// (d) NaN inputs are refused without effect; a bad step size and a runaway state are errors.
#[test]
fn bad_inputs_are_errors_not_panics() {
    let model = SmqtModel::new(ModelParams::s2qt_prototype()).unwrap();
    let tool0 = ToolState::at_rest(Vec3::zeros(), Rot3::identity());
    let init = PlantInit::hover(&model, tool0);
    let mut config = PlantConfig::default();
    config.limits.max_speed = 0.5;
    let mut plants: Vec<Box<dyn Plant<2>>> = vec![
        Box::new(RapierPlant::new(model, &config, &init).unwrap()),
        Box::new(ReducedPlant::new(model, &config, &init).unwrap()),
    ];
    for plant in plants.iter_mut() {
        let mut cmd = [[1.0; 4]; 2];
        cmd[1][2] = f64::NAN;
        match plant.set_rotor_commands(&cmd) {
            Err(SimError::NonFiniteCommand {
                quad: 1,
                rotor: 2,
                value,
            }) => assert!(value.is_nan()),
            other => panic!("expected NonFiniteCommand, got {other:?}"),
        }
        // the refused command had no effect: the thrusts stay at hover
        let before = plant.rotor_thrusts();
        plant.step(1e-3).unwrap();
        let after = plant.rotor_thrusts();
        for i in 0..2 {
            for k in 0..4 {
                assert!((after[i][k] - before[i][k]).abs() < 1e-9);
            }
        }
        assert!(matches!(
            plant.set_disturbance(&DisturbanceInput {
                tip_force_world: Vec3::new(0.0, f64::INFINITY, 0.0),
                wind_world: Vec3::zeros(),
            }),
            Err(SimError::NonFiniteInput { .. })
        ));
        assert!(matches!(
            plant.step(f64::NAN),
            Err(SimError::InvalidStep(_))
        ));
        assert!(matches!(plant.step(-1e-3), Err(SimError::InvalidStep(_))));
        // zero thrust: it falls and passes the 0.5 m/s runaway bound after ~50 ms
        plant.set_rotor_commands(&[[0.0; 4]; 2]).unwrap();
        let mut result = Ok(());
        for _ in 0..500 {
            result = plant.step(1e-3);
            if result.is_err() {
                break;
            }
        }
        match result {
            Err(SimError::Diverged { what, time }) => {
                assert!(what.contains("velocity"), "{what}");
                assert!(time > 0.03 && time < 0.2, "{time}");
            }
            other => panic!("expected divergence, got {other:?}"),
        }
    }
}

/// Contact: the tool falls (no thrust) onto a rough horizontal floor, tip first, sliding. The
/// reported (normal) contact force pushes up and is vertical; its impulse balances the vertical
/// momentum change of the system minus gravity's impulse (friction is horizontal here); the tip
/// does not sink.
#[test]
fn tip_contact_force_balances_momentum() {
    use smqt::sim::plant::ContactSurface;
    let model = SmqtModel::new(ModelParams::s2qt_prototype()).unwrap();
    let p = model.params();
    let tilt = exp(&Vec3::new(0.0, -0.3, 0.0)); // tip (forward, +N) lowered
    let mut tool0 = ToolState::at_rest(Vec3::zeros(), tilt);
    tool0.velocity = Vec3::new(0.3, 0.2, 0.0);
    let tip_z = tool0.tip_position(&model.tip()).z;
    let radius = 0.01;
    let config = PlantConfig {
        contact: Some(ContactSurface {
            point: Vec3::new(0.0, 0.0, tip_z + radius + 0.005),
            normal: -Vec3::z(),
            friction: 0.6,
            tip_radius: radius,
        }),
        ..PlantConfig::default()
    };
    let mut init = PlantInit::hover(&model, tool0);
    init.rotor_thrusts = [[0.0; 4]; 2];
    let mut plant = RapierPlant::new(model, &config, &init).unwrap();
    plant.set_rotor_commands(&[[0.0; 4]; 2]).unwrap();
    let dt = 1e-3;
    let (p0, _) = plant.momentum();
    let mut impulse = Vec3::zeros();
    let mut contacts = 0;
    let mut max_sink: Real = 0.0;
    let n = 200;
    for _ in 0..n {
        plant.step(dt).unwrap();
        if let Some(f) = plant.tip_contact_force() {
            assert!(f.z <= 1e-9, "the floor pulls: {f:?}");
            assert!(
                f.xy().norm() <= 1e-9 * (1.0 + f.norm()),
                "not normal: {f:?}"
            );
            impulse += f * dt;
            contacts += 1;
        }
        let tip = plant.state().tool.tip_position(&p.tip);
        max_sink = max_sink.max(tip.z + radius - (tip_z + radius + 0.005));
    }
    let (p1, _) = plant.momentum();
    let gravity_impulse = Vec3::z() * (model.mass_total() * model.gravity() * n as Real * dt);
    let expected = p1 - p0 - gravity_impulse;
    eprintln!(
        "contact: {contacts} steps in contact, impulse {impulse:?} N s vs momentum balance {expected:?} N s, max penetration {max_sink:.2e} m"
    );
    assert!(contacts > 50);
    assert!(impulse.z < -0.1);
    assert!((impulse.z - expected.z).abs() < 0.02 * expected.z.abs() + 1e-3);
    // friction acted: the sliding tool lost horizontal momentum
    assert!(expected.xy().norm() > 0.05);
    assert!(max_sink < 5e-3);
}
