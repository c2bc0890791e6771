//! Issue #11, items 2–6: inputs that can be known bad before the run are refused by
//! `Scenario::compile` (what `smqt check`, `smqt run`, `smqt.run` and `smqt.Simulation` call), at
//! the field that is wrong; and a property test: every scenario that compiles runs its first
//! control period without a run failure.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use smqt_core::{Vec3, Wrench};
use smqt_sim::closed_loop::{ClosedLoop, RunError, ToolCommand};
use smqt_sim::metrics::completed_outcome;
use smqt_sim::record::{MemoryRecorder, NullRecorder};
use smqt_sim::scenario::{
    builtin, builtin_names, AttachmentSpec, InertiaSpec, QuadSpec, RigidBodySpec, Scenario,
    ScenarioError, DEFAULT_MAX_DURATION,
};

fn pose() -> Scenario {
    builtin("s3qt-pose").unwrap()
}

fn refused(s: &Scenario) -> ScenarioError {
    match s.compile() {
        Ok(_) => panic!("compiled: {s:?}"),
        Err(e) => e,
    }
}

#[track_caller]
fn assert_refused(s: &Scenario, path: &str, words: &[&str]) {
    let e = refused(s);
    assert_eq!(e.path, path, "{e}");
    for w in words {
        assert!(e.message.contains(w), "`{w}` not in: {e}");
    }
}

#[test]
fn item2_fewer_than_one_control_period_is_refused_at_duration() {
    for d in [1e-9, 0.0005, 0.004] {
        let mut s = pose();
        s.duration = d;
        assert_refused(
            &s,
            "duration",
            &["shorter than one control period", "0.005 s"],
        );
    }
    // exactly one period is a run
    let mut s = pose();
    s.duration = 0.005;
    s.compile().unwrap();
}

#[test]
fn item2_a_run_longer_than_max_duration_needs_the_override() {
    let mut s = pose();
    s.duration = 1e9;
    assert_refused(
        &s,
        "duration",
        &[
            "max_duration = 3600 s",
            "TB of log",
            "31.7 years",
            "set `max_duration",
        ],
    );
    s.duration = DEFAULT_MAX_DURATION;
    s.compile().unwrap();
    s.duration = 1e9;
    s.max_duration = Some(1e9);
    s.compile().unwrap();
    s.max_duration = Some(-1.0);
    assert_refused(&s, "max_duration", &["must be > 0"]);
}

#[test]
fn item3_collinear_attachments_with_s3qt_are_refused_at_the_attachments() {
    let mut s = pose();
    let at = |x: f64| AttachmentSpec {
        r: [x, 0.0, 0.0],
        p: [0.0, 0.0, -1.0],
        phi_deg: 30.0,
    };
    s.model.attachments = Some(vec![at(0.3), at(0.0), at(-0.3)]);
    assert_refused(
        &s,
        "model.attachments",
        &["under-actuated", "rank B = 5", "collinear"],
    );
}

#[test]
fn item3_a_tool_mass_of_1e308_is_too_large() {
    let mut s = pose();
    s.model.tool = Some(RigidBodySpec {
        mass: Some(1e308),
        inertia: None,
    });
    assert_refused(&s, "model.tool.mass", &["too large (got 1e308)"]);
}

#[test]
fn item3_an_initial_state_out_of_the_bounds_is_refused() {
    let mut s = pose();
    s.initial.tip_offset = [10.0, 0.0, 0.0];
    assert_refused(
        &s,
        "initial.tip_offset",
        &["10.000 m", "plant.max_tip_error = 5 m", "t = 0"],
    );
    let mut s = pose();
    s.initial.attitude_offset_deg = [80.0, 0.0, 0.0];
    assert_refused(
        &s,
        "initial.attitude_offset_deg",
        &["80.000 deg", "plant.max_tilt_deg = 75 deg"],
    );
    let mut s = pose();
    s.plant.max_position = 1.0;
    assert_refused(
        &s,
        "plant.max_position",
        &["beyond plant.max_position = 1 m"],
    );
}

#[test]
fn item4_a_gain_of_1e308_is_refused_at_the_gain() {
    for (name, set) in [
        (
            "k_e",
            (|s: &mut Scenario| s.controller.gains.k_e = Some(1e308)) as fn(&mut Scenario),
        ),
        ("k_x", |s| s.controller.gains.k_x = Some(1e308)),
        ("k_y", |s| s.controller.gains.k_y = Some(1e200)),
        ("k_omega", |s| s.controller.gains.k_omega = Some(1e308)),
        ("k_r", |s| s.controller.gains.k_r = Some(1e308)),
    ] {
        let mut s = pose();
        set(&mut s);
        assert_refused(
            &s,
            &format!("controller.gains.{name}"),
            &["too large", "overflows"],
        );
    }
}

/// Rotors too weak to carry the tool (what `smqt design` reports as thrust/weight below 1): no
/// allocation of the run could hold it, so `compile` (`smqt check`) refuses it at `model` —
/// before, `smqt check` accepted it and `smqt run` "completed, but every allocation was
/// infeasible".
#[test]
fn item4_a_tool_that_cannot_hover_is_refused_at_the_model() {
    let mut s = builtin("s2qt-rectangle").unwrap();
    s.model.quadrotor = Some(QuadSpec {
        rotor_thrust_max: Some(1.0),
        ..QuadSpec::default()
    });
    assert_refused(
        &s,
        "model",
        &["cannot hover", "thrust/weight", "below the weight"],
    );
    // cone axes pointing up (NED: −z), enough thrust: the cones cannot hold the weight
    let mut s = pose();
    let up = |r: [f64; 3]| AttachmentSpec {
        r,
        p: [0.0, 0.0, -1.0],
        phi_deg: 30.0,
    };
    s.model.attachments = Some(vec![
        up([0.3, 0.0, 0.0]),
        up([-0.15, 0.26, 0.0]),
        up([-0.15, -0.26, 0.0]),
    ]);
    assert_refused(&s, "model", &["cannot hover", "joint cones", "smqt design"]);
    // no gravity: nothing to drive the tool down against (issue #24: check 0, every allocation
    // of the run infeasible; smqt-core's model admits g = 0 for its conservation tests)
    let mut s = pose();
    for g in [0.0, 1e-300, 1e-3] {
        s.model.gravity = Some(g);
        assert_refused(
            &s,
            "model.gravity",
            &["must be at least 0.1 m/s²", "downward"],
        );
    }
    s.model.gravity = Some(1.62); // the Moon's
    s.compile().unwrap();
    s.model.gravity = Some(-9.81);
    assert_refused(&s, "model.gravity", &["must be positive"]);
    // the outcome's words, and a built-in's plain "completed"
    assert_eq!(
        completed_outcome(20, 20),
        "completed, but every allocation was infeasible (20 of 20 ticks)"
    );
    let mut s = pose();
    s.duration = 0.1;
    let (_, frames) = smqt_sim::runner::run_to_memory(&s).unwrap();
    let m = smqt_sim::metrics::Metrics::from_frames(&frames, 0.0);
    assert_eq!(m.completed_outcome(), "completed");
    assert_eq!(completed_outcome(0, 0), "completed");
}

/// A physics rate whose step count is astronomical is refused at `rates.physics` (the duration
/// bound is in seconds; `smqt check` ran its dry control period for ten minutes at 1e9 Hz).
#[test]
fn item2_an_astronomical_physics_step_count_is_refused_at_the_rate() {
    let mut s = pose();
    s.rates.physics = 1e9;
    s.rates.attitude = 1e9;
    assert_refused(
        &s,
        "rates.physics",
        &["physics steps", "per control period"],
    );
}

/// A non-finite wrench (given to the loop, as Python's `Simulation.step(wrench=…)` can) stops the
/// loop as diverged; nothing non-finite is recorded.
#[test]
fn item4_non_finite_values_never_reach_the_recorder() {
    let s = pose();
    let compiled = s.compile().unwrap();
    let c = compiled.get::<3>().unwrap().clone();
    let mut lp = ClosedLoop::new(c).unwrap();
    let mut rec = MemoryRecorder::new();
    lp.step(ToolCommand::Controller, &mut rec).unwrap();
    let w = Wrench::new(Vec3::new(f64::INFINITY, 0.0, 0.0), Vec3::zeros());
    let e = lp.step(ToolCommand::Wrench(w), &mut rec).unwrap_err();
    match &e {
        RunError::Diverged { what, .. } => assert!(what.contains("not finite"), "{e}"),
        other => panic!("{other:?}"),
    }
    assert_eq!(rec.frames.len(), 1);
}

/// Issue #24: noise, wind and drag the run cannot survive were accepted by `check` and failed
/// the run (noise 1e300: exit 3), or were refused later at `[plant]` where the dry control
/// period overflowed (drag 1.7e308, wind 1e300). Each is refused at its own key, by the plant's
/// stop bounds and by the explicit step's stability ((c_lin + c_quad s) dt / m ≤ 1).
#[test]
fn item5_noise_wind_and_drag_beyond_what_the_run_can_take_are_refused_at_their_keys() {
    type Case = (fn(&mut Scenario), &'static str, &'static [&'static str]);
    let cases: [Case; 8] = [
        (
            |s| s.sensors.position_std = 1e300,
            "sensors.position_std",
            &["plant.max_position = 10000 m", "got 1e300"],
        ),
        (
            |s| s.sensors.velocity_std = 1e300,
            "sensors.velocity_std",
            &["plant.max_speed"],
        ),
        (
            |s| s.sensors.gyro_std = 1e300,
            "sensors.gyro_std",
            &["plant.max_angular_rate"],
        ),
        (
            |s| s.sensors.attitude_std_deg = 1e300,
            "sensors.attitude_std_deg",
            &["at most 180 deg"],
        ),
        (
            |s| s.disturbances.wind.steady = [1e300, 0.0, 0.0],
            "disturbances.wind.steady",
            &["faster than plant.max_speed"],
        ),
        (
            |s| s.disturbances.drag.quad_linear = 1.7e308,
            "disturbances.drag.quad_linear",
            &["within one physics step", "the lightest quadrotor"],
        ),
        (
            |s| s.disturbances.drag.tool_quadratic = 1e3,
            "disturbances.drag.tool_quadratic",
            &["within one physics step", "the tool"],
        ),
        (
            |s| s.disturbances.drag.quad_quadratic = f64::MAX,
            "disturbances.drag.quad_quadratic",
            &["within one physics step"],
        ),
    ];
    for (set, key, words) in cases {
        let mut s = pose();
        set(&mut s);
        assert_refused(&s, key, words);
    }
    // a tip-force pulse that would push the tool past plant.max_speed in one physics step; a
    // reference that takes the tip beyond plant.max_position (issue #24's trial: both ran to a
    // divergence at once)
    let mut s = pose();
    s.disturbances.tip_force = vec![smqt_sim::scenario::TipForceSpec {
        start: 0.1,
        ramp: 0.0,
        hold: 0.1,
        force: [1e300, 0.0, 0.0],
    }];
    assert_refused(
        &s,
        "disturbances.tip_force[0].force",
        &["past plant.max_speed", "one physics step"],
    );
    s.disturbances.tip_force[0].force = [1e6, 0.0, 0.0]; // 1e6 N: a run, however short
    s.compile().unwrap();
    let mut s = builtin("s2qt-rectangle").unwrap();
    s.reference = toml::from_str(
        "kind = \"waypoints\"\nstart = [0.0, 0.0, -1.5]\n\
         moves = [{ t0 = 1.0, duration = 2.0, tip = [1e300, 0.0, -1.5] }]",
    )
    .unwrap();
    assert_refused(
        &s,
        "reference",
        &["beyond plant.max_position = 10000 m", "at t = 1.0"],
    );
    // a noise above the tip-error bound is a legitimate (study) way to fail a run: accepted
    let mut s = pose();
    s.plant.max_tip_error = 0.2; // the pose starts 0.15 m off
    s.sensors.position_std = 0.5;
    s.compile().unwrap();
    // every built-in is inside the bounds
    for name in builtin_names() {
        builtin(name).unwrap().compile().unwrap();
    }
}

#[test]
fn item5_a_latency_not_shorter_than_the_run_is_refused() {
    for latency in [26.5, 100.0, 1e300] {
        let mut s = pose();
        s.sensors.latency = latency;
        assert_refused(&s, "sensors.latency", &["never see a measurement"]);
    }
    let mut s = pose();
    s.sensors.latency = 26.0;
    s.compile().unwrap();
}

#[test]
fn item5_an_inertia_violating_the_triangle_inequality_is_refused() {
    let mut s = pose();
    s.model.tool = Some(RigidBodySpec {
        mass: None,
        inertia: Some(InertiaSpec::Diagonal([1.0, 0.1, 0.1])),
    });
    assert_refused(&s, "model.tool.inertia", &["triangle inequality"]);
    // a full 3×3 matrix: diag(1, 0.1, 0.1) rotated 45° about D
    let (a, b) = (0.55, 0.45);
    s.model.tool = Some(RigidBodySpec {
        mass: None,
        inertia: Some(InertiaSpec::Full([
            [a, b, 0.0],
            [b, a, 0.0],
            [0.0, 0.0, 0.1],
        ])),
    });
    assert_refused(&s, "model.tool.inertia", &["triangle inequality"]);
    s.model.quadrotor = Some(QuadSpec {
        inertia: Some(InertiaSpec::Diagonal([0.01, 0.01, 0.03])),
        ..QuadSpec::default()
    });
    s.model.tool = None;
    assert_refused(&s, "model.quadrotor.inertia", &["triangle inequality"]);
}

#[test]
fn item6_model_quadrotor_values_are_reported_at_model_quadrotor() {
    type Set = fn(&mut QuadSpec);
    let cases: [(&str, Set, &str); 10] = [
        ("arm_length", |q| q.arm_length = Some(0.0), "got 0"),
        ("mass", |q| q.mass = Some(0.0), "got 0"),
        ("mass", |q| q.mass = Some(f64::NAN), "finite"),
        (
            "rotor_thrust_max",
            |q| q.rotor_thrust_max = Some(-1.0),
            "got -1",
        ),
        (
            "rotor_thrust_max",
            |q| q.rotor_thrust_max = Some(f64::INFINITY),
            "finite",
        ),
        (
            "inertia",
            |q| q.inertia = Some(InertiaSpec::Diagonal([f64::INFINITY, 1.0, 1.0])),
            "finite",
        ),
        (
            "motor_time_constant",
            |q| q.motor_time_constant = Some(0.0),
            "got 0",
        ),
        (
            "rotor_thrust_coefficient",
            |q| q.rotor_thrust_coefficient = Some(0.0),
            "got 0",
        ),
        (
            "min_axial_thrust",
            |q| q.min_axial_thrust = Some(-1.0),
            "from 0 to",
        ),
        (
            // above 4 × 5 N × cos 65° = 8.45 N (the pose scenario's quadrotors and cones)
            "min_axial_thrust",
            |q| q.min_axial_thrust = Some(9.0),
            "not 9",
        ),
    ];
    for (key, set, word) in cases {
        let mut s = pose();
        let mut q = QuadSpec::default();
        set(&mut q);
        s.model.quadrotor = Some(q);
        assert_refused(&s, &format!("model.quadrotor.{key}"), &[word]);
        // the same value in `quadrotors[1]` is reported there
        let mut s = pose();
        s.model.quadrotors = Some(vec![QuadSpec::default(), q, QuadSpec::default()]);
        assert_refused(&s, &format!("model.quadrotors[1].{key}"), &[word]);
    }
}

#[test]
fn item6_an_inertia_of_1e308_is_too_large_not_not_spd() {
    let mut s = pose();
    s.model.tool = Some(RigidBodySpec {
        mass: None,
        inertia: Some(InertiaSpec::Diagonal([1e308; 3])),
    });
    let e = refused(&s);
    assert_eq!(e.path, "model.tool.inertia");
    assert!(e.message.contains("too large"), "{e}");
    assert!(!e.message.contains("positive definite"), "{e}");
}

/// One mutation of a built-in: a field and a value drawn in range or out of range.
#[derive(Clone, Debug)]
enum Mutation {
    Duration(f64),
    Control(f64),
    Physics(f64),
    Latency(f64),
    ToolMass(f64),
    ToolInertia([f64; 3]),
    Gain(usize, f64),
    TipOffset(f64),
    TiltOffset(f64),
    MaxTipError(f64),
    Arm(f64),
    RotorMax(f64),
    Tip(f64),
    Gravity(f64),
}

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => 0.0..3.0f64,
        1 => prop::sample::select(vec![
            0.0, -1.0, 1e-9, 1e-300, 1e9, 1e100, 1e200, 1e308, f64::NAN, f64::INFINITY,
            -f64::INFINITY, 5e-4, 0.005, 26.0, 1e6,
        ]),
        1 => (-30.0..30.0f64).prop_map(|x| 10f64.powf(x)),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        value().prop_map(Mutation::Duration),
        prop::sample::select(vec![1.0, 50.0, 100.0, 200.0, 250.0, 1000.0, 2000.0, 1e-3])
            .prop_map(Mutation::Control),
        prop::sample::select(vec![200.0, 400.0, 1000.0, 2000.0, 1e-3, 3.0])
            .prop_map(Mutation::Physics),
        value().prop_map(Mutation::Latency),
        value().prop_map(Mutation::ToolMass),
        [value(), value(), value()].prop_map(Mutation::ToolInertia),
        (0..5usize, value()).prop_map(|(k, v)| Mutation::Gain(k, v)),
        value().prop_map(Mutation::TipOffset),
        (0.0..180.0f64).prop_map(Mutation::TiltOffset),
        value().prop_map(Mutation::MaxTipError),
        value().prop_map(Mutation::Arm),
        value().prop_map(Mutation::RotorMax),
        value().prop_map(Mutation::Tip),
        value().prop_map(Mutation::Gravity),
    ]
}

fn apply(s: &mut Scenario, m: &Mutation) {
    match *m {
        Mutation::Duration(v) => s.duration = v,
        Mutation::Control(v) => s.rates.control = v,
        Mutation::Physics(v) => s.rates.physics = v,
        Mutation::Latency(v) => s.sensors.latency = v,
        Mutation::ToolMass(v) => {
            s.model.tool = Some(RigidBodySpec {
                mass: Some(v),
                inertia: None,
            })
        }
        Mutation::ToolInertia(j) => {
            s.model.tool = Some(RigidBodySpec {
                mass: None,
                inertia: Some(InertiaSpec::Diagonal(j)),
            })
        }
        Mutation::Gain(k, v) => {
            let g = &mut s.controller.gains;
            *[
                &mut g.k_e,
                &mut g.k_y,
                &mut g.k_x,
                &mut g.k_omega,
                &mut g.k_r,
            ][k] = Some(v);
        }
        Mutation::TipOffset(v) => s.initial.tip_offset = [v, -v / 2.0, 0.0],
        Mutation::TiltOffset(v) => s.initial.attitude_offset_deg = [v, 0.0, 0.0],
        Mutation::MaxTipError(v) => s.plant.max_tip_error = v,
        Mutation::Arm(v) => {
            s.model.quadrotor = Some(QuadSpec {
                arm_length: Some(v),
                ..s.model.quadrotor.unwrap_or_default()
            })
        }
        Mutation::RotorMax(v) => {
            s.model.quadrotor = Some(QuadSpec {
                rotor_thrust_max: Some(v),
                ..s.model.quadrotor.unwrap_or_default()
            })
        }
        Mutation::Tip(v) => s.model.tip = Some([v, 0.0, v / 3.0]),
        Mutation::Gravity(v) => s.model.gravity = Some(v),
    }
}

/// Every scenario that `compile` (= `smqt check`) accepts runs its first control period without a
/// run failure (what the CLI reports with exit code 3). Deterministic: a fixed ChaCha seed, 96
/// cases of 1–3 mutations of a random built-in, both engines.
#[test]
fn property_every_accepted_scenario_runs_its_first_control_period() {
    let names = builtin_names();
    let strategy = (
        0..names.len(),
        prop::collection::vec(mutation(), 1..=3),
        any::<bool>(),
    );
    let config = Config {
        cases: 96,
        failure_persistence: None,
        ..Config::default()
    };
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &[11; 32]);
    let mut runner = TestRunner::new_with_rng(config, rng);
    let accepted = std::cell::Cell::new(0u32);
    let refused = std::cell::Cell::new(0u32);
    runner
        .run(&strategy, |(k, mutations, reduced)| {
            let mut s = builtin(names[k]).unwrap();
            if reduced {
                s.engine = smqt_sim::plant::PlantKind::Reduced;
            }
            for m in &mutations {
                apply(&mut s, m);
            }
            let Ok(compiled) = s.compile() else {
                refused.set(refused.get() + 1);
                return Ok(());
            };
            accepted.set(accepted.get() + 1);
            let first = smqt_sim::with_run_config!(&compiled, N, c => {
                ClosedLoop::<N>::new(c.clone())
                    .and_then(|mut lp| lp.step(ToolCommand::Controller, &mut NullRecorder).map(|_| ()))
                    .map_err(|e| e.to_string())
            }, else Err("no size".into()));
            prop_assert!(first.is_ok(), "{}: {mutations:?}: {first:?}", names[k]);
            Ok(())
        })
        .unwrap();
    // both sides of the check are exercised
    let (a, r) = (accepted.get(), refused.get());
    assert!(a >= 10 && r >= 10, "accepted {a}, refused {r}");
}
