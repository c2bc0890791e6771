//! N = 5, 7 and 8 quadrotors end to end through the `smqt` binary: `check`, `design` (rank 6,
//! force closure) and `run` on both plants (rapier and reduced), for the scenario files in
//! `tests/data/sizes/` (Hummingbirds on a circle or an ellipse around the tool, cones tilted 30°
//! outwards with φ = 65°, a 2-s hold from an offset start).
//!
//! The run must converge: after `AFTER` s the tip error must stay under a bound computed here,
//! independently of the simulator, from the gains, the model's M(I) and the initial offset — the
//! linearisation of Theorem 2's closed loop about the hover (ideal actuation):
//!
//! ė_y = −k_y e_y + ė_x − S(d) e_ω,  θ̇ = e_ω,
//! M [ë_x; ė_ω] = [−k_e e_y − k_x ė_x;  −k_e S(d) e_y − k_ω e_ω − k_R θ],
//!
//! from e_y(0) = the tip offset, ė_x(0) = k_y e_y(0) (the tool starts at rest), θ(0) = the
//! attitude offset, e_ω(0) = 0, integrated by RK4. What the linearisation leaves out (the
//! quadrotors' attitude loops and motors, sensor latency, the plant's nonlinearity) is allowed
//! for by `LAG_FACTOR`, the sensor noise by `NOISE_FLOOR_SIGMAS` standard deviations of the
//! measured position in each axis.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use nalgebra::{SMatrix, SVector, Vector3};
use smqt_core::{Mat3, Rot3};
use smqt_sim::sizes::AnyModel;

fn smqt() -> Command {
    Command::cargo_bin("smqt").unwrap()
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../tests/data/sizes/{name}.toml"))
}

/// (file stem, N)
const FILES: [(&str, usize); 3] = [("n5-ring", 5), ("n7-ellipse", 7), ("n8-ring", 8)];

/// The tip error is checked from this time on (s).
const AFTER: f64 = 1.5;
/// Allowance for the dynamics the linearisation leaves out (×).
const LAG_FACTOR: f64 = 1.5;
/// Allowance for the motion-capture noise, in standard deviations of |position noise|.
const NOISE_FLOOR_SIGMAS: f64 = 4.0;

fn skew(v: &Vector3<f64>) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

fn f(t: &toml::Table, path: &[&str]) -> f64 {
    let mut v = t.get(path[0]).unwrap();
    for k in &path[1..] {
        v = v.get(k).unwrap_or_else(|| panic!("{path:?}"));
    }
    v.as_float().unwrap()
}

fn vec3(t: &toml::Table, path: &[&str]) -> Vector3<f64> {
    let mut v = t.get(path[0]).unwrap();
    for k in &path[1..] {
        v = v.get(k).unwrap();
    }
    let a = v.as_array().unwrap();
    Vector3::new(
        a[0].as_float().unwrap(),
        a[1].as_float().unwrap(),
        a[2].as_float().unwrap(),
    )
}

/// The largest |e_y(t)| for t in [AFTER, duration] of the linearised closed loop, and |e_y(0)|
/// (m).
fn linear_tip_error(text: &str) -> (f64, f64) {
    let t: toml::Table = toml::from_str(text).unwrap();
    let scenario: smqt_sim::scenario::Scenario = toml::from_str(text).unwrap();
    let model = AnyModel::from_spec(&scenario.model).unwrap();
    let (m6, d) = smqt_sim::with_model!(&model, m => (m.mass_matrix(&Rot3::identity()), m.tip()));
    let m_inv = m6.try_inverse().unwrap();
    let g = |k: &str| f(&t, &["controller", "gains", k]);
    let (ke, ky, kx, kw, kr) = (g("k_e"), g("k_y"), g("k_x"), g("k_omega"), g("k_r"));
    let i3 = Mat3::identity();
    let sd = skew(&d);
    // state x = [e_y, ė_x, θ, e_ω]
    let mut a = SMatrix::<f64, 12, 12>::zeros();
    a.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-ky * i3));
    a.fixed_view_mut::<3, 3>(0, 3).copy_from(&i3);
    a.fixed_view_mut::<3, 3>(0, 9).copy_from(&(-sd));
    a.fixed_view_mut::<3, 3>(6, 9).copy_from(&i3);
    let mut force = SMatrix::<f64, 6, 12>::zeros();
    force.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-ke * i3));
    force.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-kx * i3));
    force.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-ke * sd));
    force.fixed_view_mut::<3, 3>(3, 6).copy_from(&(-kr * i3));
    force.fixed_view_mut::<3, 3>(3, 9).copy_from(&(-kw * i3));
    let acc = m_inv * force;
    a.fixed_view_mut::<3, 12>(3, 0)
        .copy_from(&acc.fixed_rows::<3>(0));
    a.fixed_view_mut::<3, 12>(9, 0)
        .copy_from(&acc.fixed_rows::<3>(3));
    let ey0 = vec3(&t, &["initial", "tip_offset"]);
    let th0 = vec3(&t, &["initial", "attitude_offset_deg"]).map(f64::to_radians);
    let mut x = SVector::<f64, 12>::zeros();
    x.fixed_rows_mut::<3>(0).copy_from(&ey0);
    x.fixed_rows_mut::<3>(3).copy_from(&(ky * ey0));
    x.fixed_rows_mut::<3>(6).copy_from(&th0);
    let duration = f(&t, &["duration"]);
    let dt = 1e-3;
    let steps = (duration / dt).round() as usize;
    let mut worst: f64 = 0.0;
    for k in 0..=steps {
        if k as f64 * dt >= AFTER - 1e-9 {
            worst = worst.max(x.fixed_rows::<3>(0).norm());
        }
        let k1 = a * x;
        let k2 = a * (x + 0.5 * dt * k1);
        let k3 = a * (x + 0.5 * dt * k2);
        let k4 = a * (x + dt * k3);
        x += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    (worst, ey0.norm())
}

/// The motion-capture position noise std (m): the scenario's, or the default.
fn position_std(text: &str) -> f64 {
    let scenario: smqt_sim::scenario::Scenario = toml::from_str(text).unwrap();
    if scenario.sensors.noise {
        scenario.sensors.position_std
    } else {
        0.0
    }
}

fn json(out: &[u8]) -> serde_json::Value {
    serde_json::from_slice(out).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(out)))
}

#[test]
fn check_accepts_every_size() {
    for (name, n) in FILES {
        let out = smqt().arg("check").arg(data(name)).assert().success();
        let stdout = String::from_utf8_lossy(&out.get_output().stdout).into_owned();
        assert!(
            stdout.contains(&format!("({n} quadrotors, s3qt controller")),
            "{stdout}"
        );
    }
}

#[test]
fn design_is_fully_actuated_with_force_closure() {
    for (name, n) in FILES {
        let out = smqt()
            .args(["design", "--json"])
            .arg(data(name))
            .assert()
            .success();
        let r = json(&out.get_output().stdout);
        assert_eq!(r["quadrotors"], n, "{name}");
        assert_eq!(r["actuation_rank"], 6, "{name}");
        assert_eq!(r["fully_actuated"], true, "{name}");
        assert_eq!(r["attachments"].as_array().unwrap().len(), n, "{name}");
        let fc = &r["force_closure"];
        assert_eq!(fc["holds"], true, "{name}: {fc}");
        // Every cone axis is 30° from e₃ with φ = 65°, so each cone reaches 95° from e₃: the
        // binding direction is the one against e₃, which every cone reaches by 5°.
        let margin = fc["angle_margin_deg"].as_f64().unwrap();
        assert!(
            (margin - (30.0 + 65.0 - 90.0)).abs() < 0.05,
            "{name}: {margin}"
        );
        // hover: m g / Σλ_max
        let ttw = r["thrust_to_weight"].as_f64().unwrap();
        let weight = r["weight"].as_f64().unwrap();
        assert!((ttw - 20.0 * n as f64 / weight).abs() < 1e-9, "{name}");
        assert!(ttw > 2.0, "{name}: {ttw}");
    }
}

#[test]
fn run_converges_on_both_plants() {
    let dir = tempfile::tempdir().unwrap();
    for (name, n) in FILES {
        let text = std::fs::read_to_string(data(name)).unwrap();
        let (linear, initial) = linear_tip_error(&text);
        let floor = NOISE_FLOOR_SIGMAS * 3f64.sqrt() * position_std(&text);
        let bound = LAG_FACTOR * linear + floor;
        // the bound must mean something: well under the initial offset
        assert!(
            bound < 0.3 * initial,
            "{name}: bound {bound}, initial {initial}"
        );
        let mut rms = Vec::new();
        for engine in ["rapier", "reduced"] {
            let variant = text.replace("engine = \"rapier\"", &format!("engine = \"{engine}\""))
                + &format!(
                    "\n[pass]\nafter = {AFTER}\nmax_tip_error = {bound}\nmax_attitude_error_deg = 90.0\n"
                );
            assert!(variant.contains(&format!("engine = \"{engine}\"")));
            let p = dir.path().join(format!("{name}-{engine}.toml"));
            std::fs::write(&p, variant).unwrap();
            let out = smqt()
                .args(["run", "--no-log", "--json"])
                .arg(&p)
                .output()
                .unwrap();
            let r = json(&out.stdout);
            eprintln!(
                "{name} ({n} quadrotors, {engine}): linear bound {:.2} mm (linearised {:.2} mm), \
                 tip RMS after {AFTER} s {:.2} mm, criteria {}",
                bound * 1e3,
                linear * 1e3,
                r["tip_error_rms_settled"].as_f64().unwrap_or(f64::NAN) * 1e3,
                r["criteria"]
            );
            assert!(
                out.status.success(),
                "{name} {engine}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            assert_eq!(r["outcome"], "completed", "{name} {engine}");
            assert_eq!(r["criteria"], serde_json::json!([]), "{name} {engine}");
            assert_eq!(r["infeasible_ticks"], 0, "{name} {engine}");
            assert!(
                r["min_cone_margin"].as_f64().unwrap() > 0.0,
                "{name} {engine}"
            );
            rms.push(r["tip_error_rms_settled"].as_f64().unwrap());
        }
        // the two plants model the same system: their settled errors agree to 10 %
        assert!(
            (rms[0] - rms[1]).abs() <= 0.1 * rms[1],
            "{name}: rapier {} vs reduced {}",
            rms[0],
            rms[1]
        );
    }
}
