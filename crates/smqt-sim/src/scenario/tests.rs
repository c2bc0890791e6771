use super::*;
use smqt_core::model::ModelParams;

#[test]
fn builtins_validate_and_round_trip_through_toml() {
    for name in builtin_names() {
        let s = builtin(name).unwrap();
        s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        let text = s.to_toml_string().unwrap();
        let back = Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        assert_eq!(s, back, "{name}");
    }
    assert!(builtin("nope").is_none());
}

#[test]
fn minimal_toml_takes_defaults() {
    let s = Scenario::from_toml_str(
        r#"
        duration = 2.0
        [model]
        preset = "s3qt"
        [reference]
        kind = "hold"
        tip = [0.0, 0.0, -1.0]
        "#,
    )
    .unwrap();
    assert_eq!(s.rates, Rates::default());
    assert_eq!(s.controller_kind().unwrap(), ControllerKind::S3qt);
    assert_eq!(s.quad_count().unwrap(), 3);
}

#[test]
fn unknown_keys_are_rejected() {
    let e = Scenario::from_toml_str(
        r#"
        duration = 2.0
        [model]
        preset = "s3qt"
        [reference]
        kind = "hold"
        tip = [0.0, 0.0, -1.0]
        [rates]
        physicz = 1000.0
        "#,
    )
    .unwrap_err();
    assert!(e.message.contains("physicz"), "{e}");
    let e = Scenario::from_toml_str(
        r#"
        duration = 2.0
        [model]
        preset = "s3qt"
        [reference]
        kind = "hold"
        tip = [0.0, 0.0, -1.0]
        speed = 3
        "#,
    )
    .unwrap_err();
    assert!(e.message.contains("speed"), "{e}");
}

fn err_path(f: impl FnOnce(&mut Scenario)) -> String {
    let mut s = s2qt_rectangle();
    f(&mut s);
    s.validate().unwrap_err().path
}

#[test]
fn bad_values_name_the_field() {
    assert_eq!(err_path(|s| s.rates.physics = -1.0), "rates.physics");
    assert_eq!(err_path(|s| s.rates.control = f64::NAN), "rates.control");
    assert_eq!(err_path(|s| s.rates.physics = 100.0), "rates.physics");
    assert_eq!(err_path(|s| s.rates.control = 300.0), "rates.control");
    assert_eq!(err_path(|s| s.duration = 0.0), "duration");
    assert_eq!(err_path(|s| s.duration = f64::NAN), "duration");
    assert_eq!(err_path(|s| s.sensors.latency = -0.1), "sensors.latency");
    assert_eq!(err_path(|s| s.sensors.rate = 300.0), "sensors.rate");
    assert_eq!(
        err_path(|s| s.controller.gains.k_x = Some(-2.0)),
        "controller.gains.k_x"
    );
    assert_eq!(
        err_path(|s| s.controller.roll_damping = Some(-0.1)),
        "controller.roll_damping"
    );
    assert_eq!(
        err_path(|s| {
            s.controller.tip_force_feedforward = true;
            s.controller.tip_force_filter = Some(-0.05);
        }),
        "controller.tip_force_filter"
    );
    assert_eq!(
        err_path(|s| s.controller.tip_force_filter = Some(0.05)),
        "controller.tip_force_filter"
    );
    // a prediction alone takes no tip force either; an observer does (its known wrench)
    let robust = |observer_gain: f64| smqt_core::robust::RobustConfig {
        predict: true,
        observer_gain,
        ..Default::default()
    };
    assert_eq!(
        err_path(|s| {
            s.controller.robust = Some(robust(0.0));
            s.controller.tip_force_filter = Some(0.5);
        }),
        "controller.tip_force_filter"
    );
    let mut s = s2qt_rectangle();
    s.controller.robust = Some(robust(5.0));
    s.controller.tip_force_filter = Some(0.5);
    s.validate()
        .expect("a filtered known force for the observer");
    let floor = |c: f64| QuadSpec {
        min_axial_thrust: Some(c),
        ..QuadSpec::default()
    };
    assert_eq!(
        err_path(|s| s.model.quadrotor = Some(floor(-1.0))),
        "model.quadrotor.min_axial_thrust"
    );
    assert_eq!(
        err_path(|s| {
            s.allocator.kind = AllocatorKind::ClosedForm;
            s.model.quadrotor = Some(floor(1.0));
        }),
        "allocator.kind"
    );
    assert_eq!(
        err_path(|s| s.controller.kind = Some(ControllerKind::S3qt)),
        "controller.kind"
    );
    assert_eq!(
        err_path(|s| s.model.quadrotors = Some(vec![
            QuadSpec::default(),
            QuadSpec {
                mass: Some(-1.0),
                ..QuadSpec::default()
            }
        ])),
        "model.quadrotors[1].mass"
    );
    assert_eq!(
        err_path(|s| s.model.tool = Some(RigidBodySpec {
            mass: Some(f64::NAN),
            inertia: None
        })),
        "model.tool.mass"
    );
    assert_eq!(
        err_path(|s| s.disturbances.tip_force = vec![TipForceSpec {
            start: 1.0,
            ramp: 0.0,
            hold: -1.0,
            force: [1.0, 0.0, 0.0]
        }]),
        "disturbances.tip_force[0].hold"
    );
    assert_eq!(
        err_path(|s| s.model.attachments = Some(vec![
            AttachmentSpec {
                r: [-0.3, 0.0, 0.0],
                p: [0.0, 0.0, 1.0],
                phi_deg: 30.0
            },
            AttachmentSpec {
                r: [0.3, 0.0, 0.0],
                p: [0.0, 0.0, 1.0],
                phi_deg: 95.0
            },
        ])),
        "model.attachments[1].phi_deg"
    );
    assert_eq!(
        err_path(|s| {
            s.engine = PlantKind::Reduced;
            s.disturbances.contact = Some(ContactSpec {
                point: [1.0, 0.0, 0.0],
                normal: [-1.0, 0.0, 0.0],
                friction: 0.3,
                tip_radius: 0.01,
            });
        }),
        "disturbances.contact"
    );
}

#[test]
fn core_checks_name_the_scenario_key() {
    // values checked once by smqt-core (trajectories, allocator settings, attitude gains)
    assert_eq!(
        err_path(
            |s| if let ReferenceSpec::Rectangle { period, .. } = &mut s.reference {
                *period = 0.0;
            }
        ),
        "reference.period"
    );
    assert_eq!(
        err_path(
            |s| if let ReferenceSpec::Rectangle { attitude_deg, .. } = &mut s.reference {
                attitude_deg[1] = f64::NAN;
            }
        ),
        "reference.attitude_deg"
    );
    assert_eq!(
        err_path(|s| s.allocator.weights = Some(vec![1.0, -1.0])),
        "allocator.weights[1]"
    );
    assert_eq!(
        err_path(|s| s.allocator.rho = Some(f64::INFINITY)),
        "allocator.rho"
    );
    assert_eq!(err_path(|s| s.attitude.k_omega = 0.0), "attitude.k_omega");
    assert_eq!(
        err_path(|s| s.controller.gains.k_r = Some(f64::NAN)),
        "controller.gains.k_r"
    );
    let e = {
        let mut s = s2qt_rectangle();
        s.controller.gains.k_x = Some(-2.0);
        s.validate().unwrap_err()
    };
    assert_eq!(e.message, "must be positive and finite (got -2)");
    let pose_err = |f: &dyn Fn(&mut Vec<WaypointSpec>)| {
        let mut s = s3qt_pose();
        if let ReferenceSpec::Waypoints { moves, .. } = &mut s.reference {
            f(moves);
        }
        s.validate().unwrap_err().path
    };
    assert_eq!(
        pose_err(&|m| m[1].duration = -1.0),
        "reference.moves[1].duration"
    );
    assert_eq!(
        pose_err(&|m| m[0].tip[2] = f64::NAN),
        "reference.moves[0].tip"
    );
    assert_eq!(
        pose_err(&|m| m[1].attitude_deg[0] = f64::INFINITY),
        "reference.moves[1].attitude_deg"
    );
    assert_eq!(pose_err(&|m| m[1].t0 = 7.0), "reference.moves[1].t0");
    // the cone half-angle, checked by SmqtModel::new in rad, is reported in the file's degrees
    let mut s = s3qt_pose();
    s.model.attachments = Some(
        ModelParams::<3>::s3qt()
            .attachments
            .iter()
            .map(|a| AttachmentSpec {
                r: [a.r.x, a.r.y, a.r.z],
                p: [a.p.x, a.p.y, a.p.z],
                phi_deg: 120.0,
            })
            .collect(),
    );
    let e = s.validate().unwrap_err();
    assert_eq!(e.path, "model.attachments[0].phi_deg");
    assert_eq!(e.message, "must be in (0, 90] degrees (got 120)");
    // the robust layer's second-order observer: each setting at its key
    let robust = |f: &dyn Fn(&mut smqt_core::robust::RobustConfig)| {
        err_path(|s| {
            let mut r = smqt_core::robust::RobustConfig {
                predict: true,
                observer_gain: 40.0,
                observer_integral_gain: 400.0,
                observer_lead: 0.03,
                ..Default::default()
            };
            f(&mut r);
            s.controller.robust = Some(r);
        })
    };
    assert_eq!(
        robust(&|r| r.observer_gain = 0.0),
        "controller.robust.observer_integral_gain"
    );
    assert_eq!(
        robust(&|r| r.observer_integral_gain = f64::NAN),
        "controller.robust.observer_integral_gain"
    );
    assert_eq!(
        robust(&|r| {
            r.observer_integral_gain = 0.0;
        }),
        "controller.robust.observer_lead"
    );
    assert_eq!(
        robust(&|r| r.observer_lead = -0.01),
        "controller.robust.observer_lead"
    );
    // K₂T ≥ 2K₁ at the 200 Hz control rate: 16,000 × 0.005 = 80 = 2 × 40
    assert_eq!(
        robust(&|r| r.observer_integral_gain = 16_000.0),
        "controller.robust.observer_integral_gain"
    );
}

#[test]
fn overrides_apply() {
    let mut m = ModelSpec::preset(Preset::S2qtPrototype);
    m.quadrotor = Some(QuadSpec {
        rotor_thrust_max: Some(6.0),
        ..QuadSpec::default()
    });
    m.tip = Some([1.0, 0.0, 0.0]);
    let p = m.params::<2>().unwrap();
    assert_eq!(p.quadrotors[1].rotor_thrust_max, 6.0);
    assert_eq!(p.tip, Vec3::new(1.0, 0.0, 0.0));
    assert_eq!(
        p.attachments,
        ModelParams::<2>::s2qt_prototype().attachments
    );
    assert!(m.params::<3>().is_err());
}

#[test]
fn waypoints_sample_in_order() {
    let s = s3qt_pose();
    let r = s.reference.build();
    use smqt_core::trajectory::Trajectory;
    let a = r.sample(0.0);
    let b = r.sample(12.0);
    let c = r.sample(100.0);
    assert!((a.tip_position - Vec3::new(0.0, 0.0, -1.5)).norm() < 1e-12);
    assert!((b.tip_position - Vec3::new(0.3, 0.2, -1.8)).norm() < 1e-12);
    assert!((c.tip_position - Vec3::new(0.0, -0.2, -1.6)).norm() < 1e-12);
}

/// `scenarios/*.toml`, read from the repository.
fn shipped(name: &str) -> String {
    let path = format!("{}/../../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

#[test]
fn shipped_files_compile_to_the_builtins() {
    let dir = format!("{}/../../scenarios", env!("CARGO_MANIFEST_DIR"));
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.ok()?.path();
            (p.extension()? == "toml").then(|| p.file_stem()?.to_str().map(str::to_owned))?
        })
        .collect();
    files.sort();
    let mut names: Vec<String> = builtin_names().iter().map(|n| n.to_string()).collect();
    names.sort();
    assert_eq!(files, names, "one file per built-in in scenarios/");
    for name in builtin_names() {
        let text = shipped(name);
        let from_file = Scenario::from_toml_str(&text)
            .unwrap_or_else(|e| panic!("{name}.toml: {e}"))
            .compile()
            .unwrap();
        let b = builtin(name).unwrap();
        assert_eq!(
            from_file,
            b.compile().unwrap(),
            "scenarios/{name}.toml is not the built-in: regenerate it with \
             `smqt scenarios --toml {name} > scenarios/{name}.toml`"
        );
        assert_eq!(text, b.to_commented_toml().unwrap(), "{name}.toml");
    }
}

#[test]
fn compiled_equality_sees_a_changed_value() {
    // what the shipped files once drifted by: a gain, a cone-limit frequency, the preset
    let text = shipped("s2qt-impedance");
    let good = Scenario::from_toml_str(&text).unwrap().compile().unwrap();
    let edits: [(&str, &str); 3] = [
        ("k_omega = 1.6", "k_omega = 0.5"),
        ("cone_limit_hz = 60.0", "cone_limit_hz = 40.0"),
        ("preset = \"s2qt-ideal\"", "preset = \"s2qt-prototype\""),
    ];
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        let edited = Scenario::from_toml_str(&text.replace(from, to))
            .unwrap()
            .compile()
            .unwrap();
        assert_ne!(edited, good, "{to}");
    }
}

#[test]
fn commented_toml_parses_back() {
    for name in builtin_names() {
        let s = builtin(name).unwrap();
        let text = s.to_commented_toml().unwrap();
        assert!(text.starts_with(&format!("# {name}: ")), "{text}");
        assert!(text.contains("\n# The tool controller"), "{text}");
        assert_eq!(Scenario::from_toml_str(&text).unwrap(), s);
    }
}
