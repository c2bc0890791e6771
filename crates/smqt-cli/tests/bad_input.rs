//! Issue #11 items 2–6 end to end: `smqt check` and `smqt run` refuse every file of
//! `tests/data/bad` with exit code 2, at the field's `file:line:column`, and a refused run
//! leaves an existing log alone.

use std::path::{Path, PathBuf};

use assert_cmd::Command;

fn smqt() -> Command {
    Command::cargo_bin("smqt").unwrap()
}

fn bad(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/bad")
        .join(format!("{name}.toml"))
}

/// (file, the first line of `smqt check`'s error after the file name).
const CASES: [(&str, &str); 19] = [
    ("duration-tiny", ":2:12: duration: 1e-9 s is shorter than one control period (0.005 s at rates.control = 200 Hz): nothing would be simulated"),
    ("duration-huge", ":2:12: duration: 1000000000 s (31.7 years) is longer than max_duration = 3600 s"),
    ("collinear-s3qt", ":7:1: model.attachments: the model is under-actuated (rank B = 5: the attachment points are collinear)"),
    ("tool-mass-1e308", ":6:17: model.tool.mass: too large (got 1e308)"),
    ("initial-out-of-bounds", ":12:14: initial.tip_offset: the tip starts 10.000 m from the reference, beyond plant.max_tip_error = 5 m"),
    ("gain-1e308", ":12:7: controller.gains.k_e: too large (got 1e308)"),
    ("latency-longer-than-run", ":12:11: sensors.latency: 100 s is longer than the run (duration = 2 s)"),
    ("inertia-triangle", ":6:20: model.tool.inertia: not the inertia of a body: a principal moment exceeds the sum of the other two (triangle inequality)"),
    ("inertia-1e308", ":6:20: model.tool.inertia: too large (got 1e308)"),
    ("quadrotor-arm-length-zero", ":8:14: model.quadrotor.arm_length: must be positive and finite (got 0)"),
    ("quadrotor-mass-zero", ":8:8: model.quadrotor.mass: must be positive and finite (got 0)"),
    ("quadrotor-mass-nan", ":8:8: model.quadrotor.mass: must be finite (got NaN or inf)"),
    ("quadrotor-thrust-max-negative", ":8:20: model.quadrotor.rotor_thrust_max: must be positive and finite (got -1)"),
    ("quadrotor-thrust-max-inf", ":8:20: model.quadrotor.rotor_thrust_max: must be finite (got NaN or inf)"),
    ("quadrotor-inertia-inf", ":8:11: model.quadrotor.inertia: must be finite (got NaN or inf)"),
    ("quadrotor-motor-time-constant-zero", ":8:23: model.quadrotor.motor_time_constant: must be positive and finite (got 0)"),
    ("quadrotor-thrust-coefficient-zero", ":8:28: model.quadrotor.rotor_thrust_coefficient: must be positive and finite (got 0)"),
    ("tip-wrong-length", ":9:7: reference.tip: invalid length 2, expected an array of length 3"),
    ("typo-phi", ":10:1: model.attachments[0].phi: unknown field `phi`, expected one of `r`, `p`, `phi_deg`"),
];

fn output(cmd: &mut Command) -> (i32, String) {
    let out = cmd.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn check_refuses_each_class_at_the_field() {
    for (name, expected) in CASES {
        let p = bad(name);
        let (code, err) = output(smqt().arg("check").arg(&p));
        assert_eq!(code, 2, "{name}: {err}");
        let first = err.lines().next().unwrap_or("");
        let want = format!("error: {}{expected}", p.display());
        assert!(
            first.starts_with(&want),
            "{name}:\n got  {first}\n want {want}…"
        );
        assert!(!err.contains("comes from a default"), "{name}: {err}");
    }
    let (_, err) = output(smqt().arg("check").arg(bad("typo-phi")));
    assert!(err.contains("did you mean `phi_deg`?"), "{err}");
}

/// `run` refuses the same files with the same message and exit code, before the log is opened.
#[test]
fn run_refuses_each_class_before_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("kept.mcap");
    std::fs::write(&log, b"an older log").unwrap();
    for (name, expected) in CASES {
        let p = bad(name);
        let (code, err) = output(smqt().arg("run").arg(&p).arg("-o").arg(&log).arg("-q"));
        assert_eq!(code, 2, "{name}: {err}");
        let reason = expected.split_once(": ").map_or(expected, |(_, r)| r);
        assert!(err.contains(reason), "{name}: {err}");
        assert_eq!(std::fs::read(&log).unwrap(), b"an older log", "{name}");
    }
}

/// `--duration` goes through the same bounds as the file's `duration`.
#[test]
fn the_duration_option_is_bounded_too() {
    for (d, words) in [
        ("1e-9", "shorter than one control period"),
        ("1e9", "longer than max_duration = 3600 s"),
    ] {
        let (code, err) = output(
            smqt()
                .args([
                    "run",
                    "--builtin",
                    "s3qt-pose",
                    "--no-log",
                    "-q",
                    "--duration",
                ])
                .arg(d),
        );
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(words), "{err}");
    }
}

/// `smqt fly`: what the flight file names and cannot be used is bad input too (exit 2, the
/// flight file and the cause), before any socket opens or any vehicle is commanded: a signing
/// key file of the wrong length, and one that does not exist (located at `signing_key_file`).
#[test]
fn fly_refuses_a_bad_signing_key_file_with_exit_2() {
    let dir = std::env::temp_dir().join(format!("smqt-fly-bad-key-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("short.key"), [7u8; 31]).unwrap();
    for (key, cause) in [
        (
            "short.key",
            "expected 32 raw bytes or 64 hex digits (31 bytes read)",
        ),
        ("missing.key", "cannot read signing key file"),
    ] {
        let flight = dir.join(format!("flight-{key}.toml"));
        std::fs::write(
            &flight,
            format!(
                r#"[flight]
signing_key_file = "{key}"
[scenario]
builtin = "s2qt-rectangle"
[mocap]
url = "udp://127.0.0.1:9"
system_id = 200
[[vehicles]]
system_id = 1
url = "udp://127.0.0.1:9"
thrust_curve = {{ kind = "scenario" }}
[[vehicles]]
system_id = 2
url = "udp://127.0.0.1:9"
thrust_curve = {{ kind = "scenario" }}
"#
            ),
        )
        .unwrap();
        let (code, err) = output(smqt().arg("fly").arg(&flight).arg("--no-log"));
        assert_eq!(code, 2, "{key}: {err}");
        let first = err.lines().next().unwrap_or("");
        // the key is read when the file is validated: located at the key (file:line:column)
        assert!(
            first.starts_with(&format!("error: {}:2:", flight.display()))
                && first.contains("flight.signing_key_file")
                && first.contains(cause),
            "{key}: {first}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `smqt truth` refuses, with exit 2 and the file named, what is not the pair it needs: a file
/// that is not a log, and a simulation's log as the flight's (no `smqt.flight` record). (The
/// records' values: `flight::truth`'s unit tests; a real pair: the SITL flight tests.)
#[test]
fn truth_refuses_logs_that_are_not_a_flight_and_its_sitl() {
    let dir = std::env::temp_dir().join(format!("smqt-truth-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run_log = dir.join("run.mcap");
    let (code, err) = output(
        smqt()
            .args([
                "run",
                "--builtin",
                "s2qt-rectangle",
                "--duration",
                "0.1",
                "--quiet",
                "-o",
            ])
            .arg(&run_log),
    );
    assert!(code == 0 || code == 1, "{code} {err}");
    let text = dir.join("not-a-log.mcap");
    std::fs::write(&text, "duration = 1\n").unwrap();
    let (code, err) = output(smqt().arg("truth").arg(&text).arg("--sitl").arg(&run_log));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("not-a-log.mcap") && err.contains("is not an MCAP file"),
        "{err}"
    );
    let (code, err) = output(
        smqt()
            .arg("truth")
            .arg(&run_log)
            .arg("--sitl")
            .arg(&run_log),
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("run.mcap: no `smqt.flight` metadata: not a log of `smqt fly`"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
