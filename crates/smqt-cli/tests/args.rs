//! Command-line arguments (issue #11, item 7): negative and out-of-range values get a message
//! about the value, `-q` silences `design` and `scenarios`, `design --tilt-steps` is bounded and
//! fast, and huge model values print readably.

use std::path::Path;
use std::time::Instant;

mod common;

use common::{run as out, smqt};

#[test]
fn negative_duration_and_seed_are_refused_for_their_value() {
    for (args, expect) in [
        (
            vec!["run", "--builtin", "s2qt-gust", "--no-log", "--duration", "-1"],
            "invalid value '-1' for '--duration <SECONDS>': the duration must be a positive, finite number of seconds",
        ),
        (
            vec!["run", "--builtin", "s2qt-gust", "--no-log", "--duration", "0"],
            "the duration must be a positive",
        ),
        (
            vec!["run", "--builtin", "s2qt-gust", "--no-log", "--duration", "inf"],
            "the duration must be a positive",
        ),
        (
            vec!["run", "--builtin", "s2qt-gust", "--no-log", "--duration", "abc"],
            "expected a number of seconds",
        ),
        (
            vec!["run", "--builtin", "s2qt-gust", "--no-log", "--seed", "-1"],
            "invalid value '-1' for '--seed <SEED>': the seed must be an integer from 0 to 18446744073709551615",
        ),
        (
            vec!["run", "--builtin", "s2qt-gust", "--no-log", "--seed", "1.5"],
            "the seed must be an integer",
        ),
        (
            vec!["design", "--preset", "s3qt", "--max-tilt-deg", "-5"],
            "the tilt bound must be in [0, 90) degrees",
        ),
        (
            vec!["design", "--preset", "s3qt", "--tilt-steps", "-3"],
            "the number of grid points per side must be between 2 and 201",
        ),
    ] {
        let (code, stdout, err) = out(smqt().args(&args));
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
        assert!(!err.contains("unexpected argument"), "{args:?}: {err}");
        assert!(stdout.is_empty(), "{args:?}: {stdout}");
    }
}

#[test]
fn tilt_steps_are_bounded_with_a_reason() {
    let (code, _, err) = out(smqt().args(["design", "--preset", "s3qt", "--tilt-steps", "100000"]));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("between 2 and 201 (each grid point costs 12 SOCP solves"),
        "{err}"
    );
}

/// Coarse to fine, 201 tilt steps cost ≈ 12 · 450 SOCPs (an exhaustive grid, quadratic in the
/// steps, ≈ 380,000: 86 s in a debug build). The 60 s bound is not a speed figure (that is
/// criterion's, docs/BENCHMARKS.md): it only catches a search that is quadratic in the steps.
#[test]
fn design_at_201_steps_is_fast() {
    let t = Instant::now();
    let (code, stdout, err) = out(smqt().args([
        "design",
        "--preset",
        "s2qt-prototype",
        "--tilt-steps",
        "201",
        "--json",
    ]));
    let secs = t.elapsed().as_secs_f64();
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["capability"].as_array().unwrap().len(), 12);
    assert!(secs < 60.0, "{secs} s");
    // not a terminal: no progress bar in the captured stderr
    assert!(err.is_empty(), "{err}");
}

#[test]
fn quiet_silences_design_and_scenarios() {
    for args in [
        vec!["-q", "design", "--preset", "s3qt"],
        vec!["design", "--preset", "s3qt", "--quiet"],
        vec!["-q", "scenarios"],
    ] {
        let (code, stdout, err) = out(smqt().args(&args));
        assert_eq!(code, 0, "{args:?}: {err}");
        assert!(
            stdout.is_empty() && err.is_empty(),
            "{args:?}: {stdout}{err}"
        );
    }
    // what is asked for explicitly is still printed, and errors are too
    let (code, stdout, _) = out(smqt().args([
        "-q",
        "design",
        "--preset",
        "s3qt",
        "--json",
        "--tilt-steps",
        "3",
    ]));
    assert_eq!(code, 0);
    assert!(stdout.contains("\"actuation_rank\": 6"), "{stdout}");
    let (code, stdout, _) = out(smqt().args(["-q", "scenarios", "--json"]));
    assert_eq!(code, 0);
    assert!(stdout.contains("s3qt-pose"), "{stdout}");
    let (code, _, err) = out(smqt().args(["-q", "design", "--preset", "s4qt"]));
    assert_eq!(code, 2);
    assert!(err.contains("s4qt"), "{err}");
}

/// A model with a 1e308-kg tool is refused by validation (exit 2): its weight overflows a 64-bit
/// float (smqt-core's `ModelError::TooLarge`; tests/data/bad/tool-mass-1e308.toml in `check`).
/// A 1e300-kg tool is analysed (exit 3: the capability SOCP fails), and its report prints the huge values in scientific
/// notation, never the 301 digits of `{:.3}`.
#[test]
fn huge_mass_prints_no_300_digit_number() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("huge.toml");
    std::fs::write(&p, "preset = \"s3qt\"\n[tool]\nmass = 1e308\n").unwrap();
    let (code, stdout, err) = out(smqt().arg("design").arg(&p).args(["--tilt-steps", "3"]));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(":3:8: model.tool.mass: too large (got 1e308)"),
        "{err}"
    );
    assert!(stdout.is_empty(), "{stdout}");
    assert!(Path::new(&p).exists());

    std::fs::write(&p, "preset = \"s3qt\"\n[tool]\nmass = 1e300\n").unwrap();
    let (code, stdout, err) = out(smqt().arg("design").arg(&p).args(["--tilt-steps", "3"]));
    // the report is printed; the capability SOCP cannot be solved at that scale: exit 3
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("the analysis of"), "{err}");
    let longest = stdout
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .map(str::len)
        .max()
        .unwrap_or(0);
    assert!(longest < 20, "a {longest}-character number:\n{stdout}");
    assert!(
        stdout.contains("mass 1.000e300 kg, weight 9.810e300 N"),
        "{stdout}"
    );
}

/// The longest run of digits and dots in `text`.
fn longest_number(text: &str) -> usize {
    text.split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .map(str::len)
        .max()
        .unwrap_or(0)
}

/// Every message quotes a huge value in scientific notation (`smqt_core::shown`, the one number
/// rule): Rust's `{}` and `{:.3}` write 1e300 as 301 digits. One case per message family the
/// rule reaches: the `--duration` bound, the hover check (weight, gravity), the rates, a
/// scenario-level duration past `max_duration`.
#[test]
fn huge_values_in_messages_are_short() {
    let dir = tempfile::tempdir().unwrap();
    let base = "name = \"huge\"\nduration = 1.0\n[model]\npreset = \"s3qt\"\n\
                [reference]\nkind = \"hold\"\ntip = [0.0, 0.0, -1.5]\n";
    let cases = [
        (
            base.replace("duration = 1.0", "duration = 1e300"),
            "duration: 1e300 s",
        ),
        (
            base.replace("preset = \"s3qt\"", "preset = \"s3qt\"\ntool.mass = 1e300"),
            "(1.000e300 kg at gravity 9.81 m/s²)",
        ),
        (
            base.replace("preset = \"s3qt\"", "preset = \"s3qt\"\ngravity = 1e300"),
            "at gravity 1e300 m/s²",
        ),
        (format!("{base}[rates]\nphysics = 1e300\n"), "1e300"),
    ];
    for (text, want) in cases {
        let p = dir.path().join("huge.toml");
        std::fs::write(&p, &text).unwrap();
        let (code, _, err) = out(smqt().arg("check").arg(&p));
        assert_eq!(code, 2, "{text}\n{err}");
        assert!(err.contains(want), "want {want:?} in\n{err}");
        assert!(longest_number(&err) < 25, "a long number in\n{err}");
    }
    let (code, _, err) = out(smqt().args([
        "run",
        "--builtin",
        "s3qt-pose",
        "--no-log",
        "--duration",
        "1e300",
    ]));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("1e300 s"), "{err}");
    assert!(longest_number(&err) < 25, "a long number in\n{err}");
}
