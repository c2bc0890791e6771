//! The `smqt` binary end to end: every subcommand and every class of bad input.

use std::path::{Path, PathBuf};
use std::process::Command as StdCommand;
use std::time::{Duration, Instant};

use assert_cmd::Command;
use predicates::prelude::*;

fn smqt() -> Command {
    Command::cargo_bin("smqt").unwrap()
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const BUILTINS: [&str; 5] = [
    "s2qt-rectangle",
    "s2qt-impedance",
    "s3qt-pose",
    "s2qt-gust",
    "s3qt-gust",
];

const MINIMAL: &str = "\
name = \"mini\"
duration = 1.0

[model]
preset = \"s3qt\"

[reference]
kind = \"hold\"
tip = [0.0, 0.0, -1.5]
";

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn stderr_of(cmd: &mut Command) -> (i32, String, String) {
    let out = cmd.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn help_has_examples() {
    smqt()
        .arg("--help")
        .assert()
        .success()
        .stdout(predicate::str::contains("Examples:"))
        .stdout(predicate::str::contains(
            "smqt run --builtin s2qt-rectangle",
        ));
    for sub in ["run", "scenarios", "check", "design", "summary", "plot"] {
        smqt()
            .args([sub, "--help"])
            .assert()
            .success()
            .stdout(predicate::str::contains("Example"));
    }
}

#[test]
fn scenarios_lists_the_builtins() {
    let out = smqt()
        .arg("scenarios")
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let text = String::from_utf8(out).unwrap();
    for b in BUILTINS {
        assert!(text.contains(b), "{text}");
    }
    assert_eq!(text.lines().count(), BUILTINS.len());
    let out = smqt()
        .args(["scenarios", "--json"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
    assert_eq!(v.as_array().unwrap().len(), BUILTINS.len());
}

#[test]
fn example_files_pass_check_and_match_the_builtins() {
    for b in BUILTINS {
        let path = repo().join("scenarios").join(format!("{b}.toml"));
        smqt()
            .arg("check")
            .arg(&path)
            .assert()
            .success()
            .stdout(predicate::str::contains(format!("scenario `{b}`")));
        // the file is the built-in written out: `smqt scenarios --toml NAME` prints a scenario
        // that compiles to the same run configuration as the file (drift fails here)
        let file = std::fs::read_to_string(&path).unwrap();
        let printed = smqt()
            .args(["scenarios", "--toml", b])
            .assert()
            .success()
            .get_output()
            .stdout
            .clone();
        let printed = String::from_utf8(printed).unwrap();
        let compile = |text: &str| {
            smqt_sim::scenario::Scenario::from_toml_str(text)
                .and_then(|s| s.compile())
                .unwrap_or_else(|e| panic!("{b}: {e}"))
        };
        assert_eq!(
            compile(&file),
            compile(&printed),
            "scenarios/{b}.toml differs from the built-in; regenerate it with \
             `smqt scenarios --toml {b} > scenarios/{b}.toml`"
        );
        assert_eq!(file, printed, "{b}.toml");
    }
}

#[test]
fn check_unknown_key_gives_line_column_path_and_hint() {
    let dir = tempfile::tempdir().unwrap();
    let text = MINIMAL.replace("[reference]", "[rates]\nphysiks = 1000.0\n\n[reference]");
    let p = write(dir.path(), "bad.toml", &text);
    let (code, _, err) = stderr_of(smqt().arg("check").arg(&p));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("bad.toml:8:1: rates.physiks: unknown field `physiks`"),
        "{err}"
    );
    assert!(err.contains("hint: did you mean `physics`?"), "{err}");
}

#[test]
fn check_wrong_type_is_located() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "bad.toml",
        &MINIMAL.replace("duration = 1.0", "duration = \"long\""),
    );
    let (code, _, err) = stderr_of(smqt().arg("check").arg(&p));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("bad.toml:2:12: duration: invalid type"),
        "{err}"
    );
    assert!(err.contains("hint:"), "{err}");
}

#[test]
fn check_out_of_range_is_located() {
    let dir = tempfile::tempdir().unwrap();
    let text = MINIMAL.replace(
        "preset = \"s3qt\"",
        "preset = \"s3qt\"\n\n[[model.attachments]]\nr = [0.4, 0.0, 0.0]\np = [0.0, 0.0, 1.0]\nphi_deg = 120.0\n\n[[model.attachments]]\nr = [-0.2, 0.3, 0.0]\np = [0.0, 0.0, 1.0]\nphi_deg = 60.0\n\n[[model.attachments]]\nr = [-0.2, -0.3, 0.0]\np = [0.0, 0.0, 1.0]\nphi_deg = 60.0",
    );
    let p = write(dir.path(), "range.toml", &text);
    let (code, _, err) = stderr_of(smqt().arg("check").arg(&p));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("range.toml:10:11: model.attachments[0].phi_deg: must be in (0, 90] degrees"),
        "{err}"
    );
    assert!(err.contains("hint:"), "{err}");
    // a negative rate
    let p = write(
        dir.path(),
        "rate.toml",
        &MINIMAL.replace("[reference]", "[rates]\ncontrol = -5.0\n\n[reference]"),
    );
    let (code, _, err) = stderr_of(smqt().arg("check").arg(&p));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("rate.toml:8:11: rates.control: must be > 0"),
        "{err}"
    );
}

#[test]
fn check_missing_file_and_syntax_error() {
    let (code, _, err) = stderr_of(smqt().args(["check", "/nonexistent/x.toml"]));
    assert_eq!(code, 2);
    assert!(err.contains("cannot read /nonexistent/x.toml"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "syntax.toml", "duration = = 1\n");
    let (code, _, err) = stderr_of(smqt().arg("check").arg(&p));
    assert_eq!(code, 2);
    assert!(err.contains("syntax.toml:1:"), "{err}");
}

#[test]
fn unknown_builtin_and_preset_list_the_names() {
    let (code, _, err) = stderr_of(smqt().args(["run", "--builtin", "s3qt-pos", "--no-log"]));
    assert_eq!(code, 2);
    assert!(
        err.contains("s2qt-rectangle, s2qt-impedance, s3qt-pose, s2qt-gust, s3qt-gust"),
        "{err}"
    );
    assert!(err.contains("did you mean `s3qt-pose`"), "{err}");
    let (code, _, err) = stderr_of(smqt().args(["design", "--preset", "s4qt"]));
    assert_eq!(code, 2);
    assert!(err.contains("s2qt-prototype, s2qt-ideal, s3qt"), "{err}");
    let (code, _, err) = stderr_of(smqt().args(["scenarios", "--toml", "nope"]));
    assert_eq!(code, 2);
    assert!(err.contains("valid names"), "{err}");
}

#[test]
fn design_reports_rank_and_missing_direction() {
    smqt()
        .args(["design", "--preset", "s2qt-prototype"])
        .assert()
        .success()
        .stdout(predicate::str::contains("rank B(r) = 5"))
        .stdout(predicate::str::contains("missing wrench direction"));
    let out = smqt()
        .args(["design", "--preset", "s3qt", "--json"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
    assert_eq!(v["actuation_rank"], 6);
    assert!(v["missing_direction"].is_null());
    // from a scenario file, and from a bare model file
    smqt()
        .arg("design")
        .arg(repo().join("scenarios/s2qt-impedance.toml"))
        .assert()
        .success()
        .stdout(predicate::str::contains("rank B(r) = 5"));
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "model.toml",
        "preset = \"s3qt\"\ngravity = 9.8\n",
    );
    smqt()
        .arg("design")
        .arg(&p)
        .assert()
        .success()
        .stdout(predicate::str::contains("rank B(r) = 6"));
    let p = write(
        dir.path(),
        "badmodel.toml",
        "preset = \"s3qt\"\ngravty = 9.8\n",
    );
    let (code, _, err) = stderr_of(smqt().arg("design").arg(&p));
    assert_eq!(code, 2);
    assert!(
        err.contains("badmodel.toml:2:1: gravty: unknown field"),
        "{err}"
    );
}

#[test]
fn unwritable_output_fails_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    // a folder that cannot be created (even as root), and a path that is a directory
    let bad: [(PathBuf, &str); 2] = [
        (
            PathBuf::from("/proc/smqt-no-such-dir/x.mcap"),
            "cannot create folder",
        ),
        (dir.path().to_path_buf(), "it is a directory"),
    ];
    for (path, why) in bad {
        let t0 = Instant::now();
        let (code, _, err) = stderr_of(
            smqt()
                .args(["run", "--builtin", "s2qt-rectangle", "-o"])
                .arg(&path),
        );
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("cannot create the log"), "{err}");
        assert!(err.contains(why), "{err}");
        assert!(err.contains(&path.display().to_string()), "{err}");
        // the 24-s scenario did not run
        assert!(t0.elapsed() < Duration::from_secs(10));
    }
    // a missing folder is created
    let nested = dir.path().join("a/b/run.mcap");
    let (code, _, err) = stderr_of(
        smqt()
            .args([
                "run",
                "--builtin",
                "s3qt-gust",
                "--duration",
                "0.2",
                "--quiet",
                "-o",
            ])
            .arg(&nested),
    );
    // s3qt-gust has no pass criteria: a completed run exits 0
    assert_eq!(code, 0, "{err}");
    assert!(nested.exists());
}

#[test]
fn run_summary_and_plot_each_builtin() {
    let dir = tempfile::tempdir().unwrap();
    for b in BUILTINS {
        let log = dir.path().join(format!("{b}.mcap"));
        let (code, out, err) = stderr_of(
            smqt()
                .args(["run", "--builtin", b, "--duration", "1.0", "--json", "-o"])
                .arg(&log),
        );
        // the seeded run's verdict on its first second: the rectangle's and the impedance's
        // criteria (from t = 0) pass with room (tip RMS 0.8 mm of 10, max 1.4 mm of 50, cone
        // margin 31 deg of 0); s3qt-pose's apply from t = 22 s, so no frame is evaluated and
        // they fail (1); the gust scenarios have none
        let (want_code, want_criteria) = match b {
            "s3qt-pose" => (1, serde_json::json!(["no frames to evaluate"])),
            "s2qt-gust" | "s3qt-gust" => (0, serde_json::Value::Null),
            _ => (0, serde_json::json!([])),
        };
        assert_eq!(code, want_code, "{b}: {err}");
        let run: serde_json::Value =
            serde_json::from_str(&out).unwrap_or_else(|e| panic!("{b}: {e}: {out}"));
        assert_eq!(run["criteria"], want_criteria, "{b}");
        assert_eq!(run["outcome"], "completed", "{b}");
        assert!(run["frames"].as_u64().unwrap() > 10);
        // the summary recomputed from the log equals the run's
        let out = smqt()
            .arg("summary")
            .arg(&log)
            .arg("--json")
            .output()
            .unwrap();
        let back: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        for key in [
            "frames",
            "tip_error_rms",
            "tip_error_max",
            "max_swing",
            "min_cone_margin",
            "infeasible_ticks",
            "solve_time_p99_us",
        ] {
            assert_eq!(run[key], back[key], "{b}: {key}");
        }
        assert_eq!(out.status.code(), Some(code), "{b}: summary exit code");
        // a table without --json
        smqt()
            .arg("summary")
            .arg(&log)
            .assert()
            .stdout(predicate::str::contains("tip error RMS / max"));
        for ext in ["png", "svg"] {
            let fig = dir.path().join(format!("{b}.{ext}"));
            smqt()
                .arg("plot")
                .arg(&log)
                .arg("-o")
                .arg(&fig)
                .assert()
                .success();
            let bytes = std::fs::read(&fig).unwrap();
            assert!(bytes.len() > 10_000, "{b}.{ext}: {} bytes", bytes.len());
            if ext == "png" {
                assert_eq!(&bytes[1..4], b"PNG");
            } else {
                assert!(String::from_utf8_lossy(&bytes).contains("<svg"));
            }
        }
    }
    let (code, _, err) = stderr_of(
        smqt()
            .arg("plot")
            .arg(dir.path().join("s3qt-pose.mcap"))
            .args(["-o", "x.jpg"]),
    );
    assert_eq!(code, 2);
    assert!(err.contains(".png or .svg"), "{err}");
}

#[test]
fn run_from_file_quiet_and_table() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "mini.toml", MINIMAL);
    let log = dir.path().join("mini.mcap");
    smqt()
        .arg("run")
        .arg(&p)
        .arg("-o")
        .arg(&log)
        .arg("--quiet")
        .assert()
        .success()
        .stdout("")
        .stderr("");
    assert!(log.exists());
    smqt()
        .arg("run")
        .arg(&p)
        .arg("--no-log")
        .assert()
        .success()
        .stdout(predicate::str::contains("real-time factor"))
        .stdout(predicate::str::contains("solve time p50 / p99"));
}

#[test]
fn failed_pass_criteria_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "{MINIMAL}\n[initial]\ntip_offset = [0.1, 0.0, 0.0]\n\n[pass]\nmax_tip_error = 0.001\n"
    );
    let p = write(dir.path(), "strict.toml", &text);
    let (code, out, err) = stderr_of(smqt().arg("run").arg(&p).arg("--no-log"));
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.contains("FAIL"), "{out}");
}

#[test]
fn diverging_run_stops_cleanly_with_a_readable_log() {
    let dir = tempfile::tempdir().unwrap();
    // the true tool 20 times the controller's model, too heavy for the rotors: it falls past a
    // 5 cm bound (a model that cannot hover, or an initial error beyond the bound, is refused
    // before the run, exit code 2)
    let text =
        format!("{MINIMAL}\n[mismatch]\ntool_mass_scale = 20.0\n\n[plant]\nmax_tip_error = 0.05\n");
    let p = write(dir.path(), "diverge.toml", &text);
    let log = dir.path().join("diverge.mcap");
    let (code, _, err) = stderr_of(smqt().arg("run").arg(&p).arg("-o").arg(&log));
    assert_eq!(code, 3, "{err}");
    assert!(err.to_lowercase().contains("diverge"), "{err}");
    assert!(err.contains("diverge.mcap"), "{err}");
    let c = smqt_sim::mcap_log::read_log(&log).unwrap();
    assert!(!c.truncated);
}

#[test]
fn sigint_mid_run_leaves_a_finished_readable_log() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("int.mcap");
    let child = StdCommand::new(assert_cmd::cargo::cargo_bin("smqt"))
        .args([
            "run",
            "--builtin",
            "s3qt-pose",
            "--duration",
            "600",
            "--quiet",
            "-o",
        ])
        .arg(&log)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // wait until the run has started writing: the log is written to `int.mcap.XXXXXX.partial`
    // beside the target and renamed into place only when finished
    let t0 = Instant::now();
    let started = |dir: &std::path::Path| {
        std::fs::read_dir(dir).is_ok_and(|entries| {
            entries.flatten().any(|e| {
                e.file_name().to_string_lossy().starts_with("int.mcap.")
                    && e.metadata().is_ok_and(|m| m.len() > 0)
            })
        })
    };
    while t0.elapsed() < Duration::from_secs(60) && !started(dir.path()) {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(
        !log.exists(),
        "the final name appears only when the log is finished"
    );
    std::thread::sleep(Duration::from_millis(1500));
    let pid = nix::unistd::Pid::from_raw(child.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    let c = smqt_sim::mcap_log::read_log(&log).unwrap();
    assert!(!c.truncated, "the log was not finished");
    assert!(!c.frames.is_empty());
    assert!(c.frames.last().unwrap().t < 600.0);
    smqt()
        .arg("summary")
        .arg(&log)
        .assert()
        .stdout(predicate::str::contains("interrupted"));
}
