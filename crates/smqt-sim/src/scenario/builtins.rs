//! The built-in scenarios (the paper's Figs. 5–7 and two gust cases); `scenarios/*.toml` are
//! these, written out by `smqt scenarios --toml NAME`.

use super::*;

/// Names of the built-in scenarios.
pub fn builtin_names() -> &'static [&'static str] {
    &[
        "s2qt-rectangle",
        "s2qt-impedance",
        "s3qt-pose",
        "s2qt-gust",
        "s3qt-gust",
    ]
}

/// A built-in scenario by name (see [`builtin_names`]).
pub fn builtin(name: &str) -> Option<Scenario> {
    Some(match name {
        "s2qt-rectangle" => s2qt_rectangle(),
        "s2qt-impedance" => s2qt_impedance(),
        "s3qt-pose" => s3qt_pose(),
        "s2qt-gust" => s2qt_gust(),
        "s3qt-gust" => s3qt_gust(),
        _ => return None,
    })
}

fn base(name: &str, description: &str, preset: Preset, reference: ReferenceSpec) -> Scenario {
    Scenario {
        name: name.into(),
        description: description.into(),
        duration: 10.0,
        max_duration: None,
        seed: 1,
        engine: PlantKind::Rapier,
        model: ModelSpec::preset(preset),
        controller: ControllerSpec::default(),
        allocator: AllocatorSpec::default(),
        attitude: AttitudeSpec::default(),
        reference,
        initial: InitialSpec::default(),
        disturbances: DisturbanceSpec::default(),
        sensors: SensorSpec::default(),
        rates: Rates::default(),
        plant: PlantSpec::default(),
        mismatch: None,
        pass: None,
    }
}

/// Gains of the S2QT scenarios: tip loop $k_y$ = 2.5 1/s, velocity damping $k_x$ = 8 N·s/m
/// (≈ 5.2 1/s on 1.54 kg), $k_e$ = 3 N/m; pointing stiffness $k_R$ = 10 N·m and damping
/// $k_\omega$ = 1.6 N·m·s, i.e. about 7.5 rad/s and ζ ≈ 0.6 on the pitch/yaw inertia
/// $\bar J$ ≈ 0.18 kg·m² — stiff enough that a 2 N force at the 0.75 m tip (1.5 N·m) turns the
/// tool by only a few degrees, and still well below the quadrotors' 20 rad/s attitude loop.
pub fn s2qt_gains() -> GainsSpec {
    GainsSpec {
        k_e: Some(3.0),
        k_y: Some(2.5),
        k_x: Some(8.0),
        k_omega: Some(1.6),
        k_r: Some(10.0),
    }
}

/// Gains of the S3QT scenarios: $k_y$ = 2.5 1/s, $k_x$ = 10 N·s/m (≈ 4.3 1/s on 2.3 kg),
/// $k_\omega$ = 2.5 N·m·s, $k_R$ = 8 N·m.
pub fn s3qt_gains() -> GainsSpec {
    GainsSpec {
        k_e: Some(4.0),
        k_y: Some(2.5),
        k_x: Some(10.0),
        k_omega: Some(2.5),
        k_r: Some(8.0),
    }
}

/// Fig. 5: the S2QT's tip (Theorem 1 geometry, `s2qt-ideal`: joint line and tip through the
/// centre of mass) traces a vertical 0.4 m × 0.3 m rectangle in the North–Down
/// plane (20 s per lap, one lap after 2 s at the first corner) with pitch and yaw held at zero.
pub fn s2qt_rectangle() -> Scenario {
    let mut s = base(
        "s2qt-rectangle",
        "Fig. 5: S2QT tip tracks a vertical rectangle, pitch and yaw held at zero",
        Preset::S2qtIdeal,
        ReferenceSpec::Rectangle {
            centre: [0.0, 0.0, -1.5],
            width: 0.4,
            height: 0.3,
            period: 20.0,
            t0: 2.0,
            plane: PlaneSpec::NorthDown,
            attitude_deg: [0.0, 0.0, 0.0],
        },
    );
    s.duration = 24.0;
    s.controller.gains = s2qt_gains();
    s.pass = Some(PassCriteria {
        after: 0.0,
        max_tip_rms: Some(0.01),
        max_tip_error: Some(0.05),
        ..PassCriteria::default()
    });
    s
}

/// Fig. 6: S2QT (tip on the joint line through the centre of mass) holds its tip while 2 N
/// trapezoidal forces push it along N, then E, then D; no force feed-forward (impedance).
pub fn s2qt_impedance() -> Scenario {
    let mut s = base(
        "s2qt-impedance",
        "Fig. 6: S2QT impedance to tip forces along N, E and D",
        Preset::S2qtIdeal,
        ReferenceSpec::Hold {
            tip: [0.0, 0.0, -1.5],
            attitude_deg: [0.0, 0.0, 0.0],
        },
    );
    s.duration = 27.0;
    s.controller.gains = s2qt_gains();
    let pulse = |start: f64, force: [f64; 3]| TipForceSpec {
        start,
        ramp: 0.5,
        hold: 5.0,
        force,
    };
    s.disturbances.tip_force = vec![
        pulse(2.0, [2.0, 0.0, 0.0]),
        pulse(10.0, [0.0, 2.0, 0.0]),
        pulse(18.0, [0.0, 0.0, 2.0]),
    ];
    s.pass = Some(PassCriteria {
        min_cone_margin_deg: Some(0.0),
        ..PassCriteria::default()
    });
    s
}

/// Fig. 7: S3QT full pose tracking — starts 0.15 m and (5°, −5°, 10°) off, then two minimum-jerk
/// pose changes (up to 20° yaw and 10° pitch/roll).
pub fn s3qt_pose() -> Scenario {
    let mut s = base(
        "s3qt-pose",
        "Fig. 7: S3QT tool-tip pose tracking",
        Preset::S3qt,
        ReferenceSpec::Waypoints {
            start: [0.0, 0.0, -1.5],
            start_attitude_deg: [0.0, 0.0, 0.0],
            moves: vec![
                WaypointSpec {
                    t0: 6.0,
                    duration: 4.0,
                    tip: [0.3, 0.2, -1.8],
                    attitude_deg: [0.0, 10.0, 20.0],
                },
                WaypointSpec {
                    t0: 14.0,
                    duration: 4.0,
                    tip: [0.0, -0.2, -1.6],
                    attitude_deg: [10.0, 0.0, -15.0],
                },
            ],
        },
    );
    s.duration = 26.0;
    s.initial = InitialSpec {
        tip_offset: [0.1, -0.1, 0.05],
        attitude_offset_deg: [5.0, -5.0, 10.0],
    };
    s.controller.gains = s3qt_gains();
    s.pass = Some(PassCriteria {
        after: 22.0,
        max_tip_error: Some(0.01),
        max_attitude_error_deg: Some(1.0),
        ..PassCriteria::default()
    });
    s
}

fn gust(mut s: Scenario) -> Scenario {
    // A lateral (East) 1 − cos gust of 6 m/s over 2 s acting on the quadrotors only.
    s.disturbances.wind.gusts = vec![GustSpec {
        start: 3.0,
        duration: 2.0,
        peak: [0.0, 6.0, 0.0],
    }];
    s.disturbances.drag.tool_linear = 0.0;
    s.disturbances.drag.tool_quadratic = 0.0;
    s.duration = 10.0;
    s
}

/// A lateral 6 m/s (1 − cos, 2 s) gust on the S2QT's (`s2qt-ideal`) quadrotors while hovering.
pub fn s2qt_gust() -> Scenario {
    let mut s = gust(base(
        "s2qt-gust",
        "S2QT hover under a lateral gust on the quadrotors",
        Preset::S2qtIdeal,
        ReferenceSpec::Hold {
            tip: [0.0, 0.0, -1.5],
            attitude_deg: [0.0, 0.0, 0.0],
        },
    ));
    s.controller.gains = s2qt_gains();
    s
}

/// A lateral 6 m/s (1 − cos, 2 s) gust on the S3QT's quadrotors while hovering.
pub fn s3qt_gust() -> Scenario {
    let mut s = gust(base(
        "s3qt-gust",
        "S3QT hover under a lateral gust on the quadrotors",
        Preset::S3qt,
        ReferenceSpec::Hold {
            tip: [0.0, 0.0, -1.5],
            attitude_deg: [0.0, 0.0, 0.0],
        },
    ));
    s.controller.gains = s3qt_gains();
    s
}
