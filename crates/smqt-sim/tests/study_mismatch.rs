//! `[mismatch]`: the plant's true model differs from the controller's.
//!
//! 1. With the section and no mismatch (every default), the frames are bit for bit those of the
//!    scenario without it: the plant is rebuilt from the same parameters and the frame change
//!    is by a zero offset.
//! 2. A tool-mass error moves the steady-state tip by the first-principles amount (below).
//! 3. A centre-of-mass offset leaves the tool where the controller's model puts it at t = 0.

use smqt_sim::plant::PlantKind;
use smqt_sim::record::Frame;
use smqt_sim::runner::run_to_memory;
use smqt_sim::scenario::{builtin, MismatchSpec, Scenario};

/// Frames equal bit for bit (Debug prints each f64 exactly), except the wall-clock solve time.
fn same_bits(a: &Frame, b: &Frame) -> bool {
    let mut a = a.clone();
    a.solve_time_ns = b.solve_time_ns;
    format!("{a:?}") == format!("{b:?}")
}

#[test]
fn no_mismatch_is_bit_identical_to_no_section() {
    for (name, engine) in [
        ("s3qt-gust", PlantKind::Rapier),
        ("s2qt-rectangle", PlantKind::Rapier),
        ("s3qt-pose", PlantKind::Reduced),
    ] {
        let mut s = builtin(name).unwrap();
        s.duration = 0.5;
        s.engine = engine;
        let (_, plain) = run_to_memory(&s).unwrap();
        s.mismatch = Some(MismatchSpec::default());
        // the section is really used: it round-trips through TOML and compiles to a true model
        let text = s.to_toml_string().unwrap();
        assert!(text.contains("[mismatch]"), "{text}");
        let back = Scenario::from_toml_str(&text).unwrap();
        assert_eq!(back.mismatch, Some(MismatchSpec::default()));
        let (_, with) = run_to_memory(&back).unwrap();
        assert_eq!(plain.len(), 100, "{name}: 0.5 s at 200 Hz");
        assert_eq!(plain.len(), with.len(), "{name}");
        for (a, b) in plain.iter().zip(&with) {
            assert!(same_bits(a, b), "{name}: frame {} differs", a.tick);
        }
    }
}

/// S3QT hovering, the tip at the tool's centre of mass (d = 0), no noise, no gust.
fn hover(engine: PlantKind, tool_mass_scale: Option<f64>) -> Scenario {
    let mut s = builtin("s3qt-gust").unwrap();
    s.engine = engine;
    s.duration = 8.0;
    s.model.tip = Some([0.0, 0.0, 0.0]);
    s.disturbances.wind.gusts.clear();
    s.sensors.noise = false;
    s.mismatch = tool_mass_scale.map(|k| MismatchSpec {
        tool_mass_scale: k,
        ..MismatchSpec::default()
    });
    s
}

/// Mean tip error (world, m) over the frames with t ≥ 7 s.
fn settled_tip_error(s: &Scenario) -> [f64; 3] {
    let (_, frames) = run_to_memory(s).unwrap();
    let late: Vec<&Frame> = frames.iter().filter(|f| f.t >= 7.0).collect();
    assert!(late.len() > 100);
    let mut e = [0.0; 3];
    for f in &late {
        for (ek, fk) in e.iter_mut().zip(f.tip_error_world) {
            *ek += fk / late.len() as f64;
        }
    }
    e
}

/// The steady-state sag under a tool-mass error.
///
/// Theorem 2's law at rest ($\dot x_0 = 0$, $\omega_0 = 0$, $R_0 = R_d$, constant reference) with
/// $d = 0$: $\dot x_d = -k_y e_y$, so $\dot e_x = k_y e_y$ and
/// $F_d = R_0^\top\big((k_e + k_x k_y)\,e_y + m g e_3\big)$, $m$ the model's total mass. The
/// rotors push the tool with $-R_0 F_d$ (world), gravity with $(m + \Delta m) g e_3$, so the
/// equilibrium is
/// $$e_y = \frac{\Delta m\, g}{k_e + k_x k_y}\, e_3$$
/// (down, NED). The extra weight acts at the centre of mass, so no moment: $R_0 = R_d$ holds.
/// With the S3QT gains (k_e 4, k_y 2.5, k_x 10: K = 29 N/m) and the preset's 0.5 kg tool,
/// $s_m = 1.3$ gives $\Delta m = 0.15$ kg and 50.7 mm. The translational mode
/// ($m_{tot}\ddot e + k_x \dot e + K e = 0$, $m_{tot}$ = 2.3 kg) decays as $e^{-2.2 t}$: at 7 s the
/// transient is below 1e-6 of the sag. The tolerance (0.5 %) is for what the linear estimate
/// leaves out (none at equilibrium) and the plant's integration (rapier's joint compliance).
#[test]
fn a_tool_mass_error_sags_the_tip_by_delta_m_g_over_the_stiffness() {
    let s = hover(PlantKind::Reduced, None);
    let g = 9.81;
    let m_tool = 0.5;
    let stiffness = 4.0 + 10.0 * 2.5;
    let base = settled_tip_error(&s);
    assert!(base.iter().all(|e| e.abs() < 1e-6), "no mismatch: {base:?}");
    for (engine, scale) in [
        (PlantKind::Reduced, 1.3),
        (PlantKind::Reduced, 0.7),
        (PlantKind::Rapier, 1.3),
    ] {
        let e = settled_tip_error(&hover(engine, Some(scale)));
        let expected = (scale - 1.0) * m_tool * g / stiffness;
        assert!(
            (e[2] - expected).abs() < 5e-3 * expected.abs(),
            "{engine:?} x{scale}: sag {:.6} m, estimate {expected:.6} m",
            e[2]
        );
        assert!(
            e[0].abs() < 1e-3 * expected.abs() && e[1].abs() < 1e-3 * expected.abs(),
            "{engine:?} x{scale}: {e:?}"
        );
    }
}

#[test]
fn a_centre_of_mass_offset_starts_where_the_model_says() {
    let mut s = builtin("s3qt-pose").unwrap();
    s.duration = 0.1;
    let (_, plain) = run_to_memory(&s).unwrap();
    s.mismatch = Some(MismatchSpec {
        tool_com_offset: [0.03, -0.02, 0.04],
        tool_mass_scale: 1.1,
        ..MismatchSpec::default()
    });
    let (_, off) = run_to_memory(&s).unwrap();
    // t = 0: the tool (at the model's centre of mass) and the tip are where the model puts them
    for k in 0..3 {
        let a = plain[0].tool.position_world[k];
        let b = off[0].tool.position_world[k];
        assert!((a - b).abs() < 1e-12, "{k}: {a} vs {b}");
        // (s3qt-pose starts offset from its reference: the same offset)
        assert!((off[0].tip_error_world[k] - plain[0].tip_error_world[k]).abs() < 1e-12);
        for (qa, qb) in plain[0].quads.iter().zip(&off[0].quads) {
            assert!((qa.position_world[k] - qb.position_world[k]).abs() < 1e-12);
        }
    }
    // and then the loops differ (the true tool is heavier and its weight acts elsewhere)
    assert!(plain.last().unwrap().tip_error_world != off.last().unwrap().tip_error_world);
    // out-of-range values are the scenario's errors, named
    s.mismatch = Some(MismatchSpec {
        phi_deg_delta: 80.0,
        ..MismatchSpec::default()
    });
    let e = s.compile().unwrap_err();
    assert_eq!(e.path, "mismatch.phi_deg_delta", "{e}");
    s.mismatch = Some(MismatchSpec {
        tool_mass_scale: 0.0,
        ..MismatchSpec::default()
    });
    assert_eq!(s.compile().unwrap_err().path, "mismatch.tool_mass_scale");
}
