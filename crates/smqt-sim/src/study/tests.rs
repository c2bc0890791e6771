//! Study tests that need the crate's internals (the public API is tested in `tests/study_*.rs`).

use super::*;

const BASE: &str = "[study]\nbase = \"builtin:s2qt-rectangle\"\nkeep_logs = \"none\"\n";

fn err(text: &str) -> StudyError {
    Study::from_str(text, "t.toml").unwrap_err()
}

/// Issue #24: huge `samples` without an axis panicked ("capacity overflow") or aborted; a
/// 1e12 grid took 8 TB; a million-point linspace loaded for minutes. Each is refused before
/// anything is allocated or compiled, at the key that crosses the bound, naming `max_runs`.
#[test]
fn astronomical_run_counts_are_refused_at_their_key() {
    let cases = [
        (format!("{BASE}samples = 4611686018427387904\n"), "study.samples", "4611686018427387904 runs"),
        (format!("{BASE}samples = 9223372036854775807\n"), "study.samples", "runs"),
        (
            format!("{BASE}[[axis]]\nkey = \"sensors.latency\"\nlinspace = {{ start = 0.0, stop = 0.01, num = 1000000 }}\n[[axis]]\nkey = \"seed\"\nlinspace = {{ start = 0.0, stop = 1.0, num = 1000000 }}\n"),
            "axis[0].linspace.num",
            "1000000 runs",
        ),
        (
            format!("{BASE}samples = 4000000000\n[[axis]]\nkey = \"sensors.latency\"\nlinspace = {{ start = 0.0, stop = 0.01, num = 9223372036854775807 }}\n"),
            "axis[0].linspace.num",
            "runs",
        ),
    ];
    for (text, at, count) in cases {
        let t = std::time::Instant::now();
        let e = err(&text);
        assert!(t.elapsed().as_secs_f64() < 5.0, "{e}");
        assert_eq!(e.path.as_deref(), Some(at), "{e}");
        assert!(e.location.is_some(), "{e}");
        let m = e.to_string();
        assert!(m.contains("max_runs = 100000") && m.contains(count), "{m}");
    }
    // overflow of the product: said so, not wrapped
    let text = format!("{BASE}[[axis]]\nkey = \"sensors.latency\"\nlinspace = {{ start = 0.0, stop = 0.01, num = 4294967296 }}\n[[axis]]\nkey = \"seed\"\nvalues = [1, 2]\n[[axis]]\nkey = \"duration\"\nlinspace = {{ start = 0.1, stop = 0.2, num = 4294967296 }}\n");
    let m = err(&text).to_string();
    assert!(m.contains("runs") && m.contains("max_runs"), "{m}");
}

/// The bound is a default: `max_runs` raises it; a space of a million points is never
/// materialised (its length is read, its values computed by index).
#[test]
fn max_runs_raises_the_bound() {
    let text = format!("{BASE}max_runs = 2000000\n[[axis]]\nkey = \"sensors.latency\"\nlinspace = {{ start = 0.0, stop = 0.01, num = 1000000 }}\n");
    let t = std::time::Instant::now();
    let s = Study::from_str(&text, "t.toml").unwrap();
    assert!(t.elapsed().as_secs_f64() < 5.0);
    assert_eq!(s.len(), 1_000_000);
    assert_eq!(s.max_runs(), 2_000_000);
    let (v, _) = s.values(999_999);
    assert_eq!(v[0], toml::Value::Float(0.01));
    assert!(err(&format!("{BASE}max_runs = 0\n"))
        .to_string()
        .contains("study.max_runs"));
}

/// Issue #24: a `name` or `log_dir` with `..` or an absolute path wrote outside the study's
/// folder. Refused at the key, with file:line:column.
#[test]
fn names_and_log_dirs_stay_in_the_study_folder() {
    for (line, key) in [
        ("name = \"../escaped\"", "study.name"),
        ("name = \"/tmp/abs\"", "study.name"),
        ("name = \"a/b\"", "study.name"),
        ("name = \"\"", "study.name"),
        ("name = \"..\"", "study.name"),
        ("name = \"a\\nb\"", "study.name"),
        ("log_dir = \"../../outside\"", "study.log_dir"),
        ("log_dir = \"/tmp/abs-logs\"", "study.log_dir"),
        ("log_dir = \"a/../../x\"", "study.log_dir"),
        ("log_dir = \"\"", "study.log_dir"),
    ] {
        let text = BASE.replace("[study]\n", &format!("[study]\n{line}\n"));
        let e = err(&text);
        assert_eq!(e.path.as_deref(), Some(key), "{line}: {e}");
        assert_eq!(e.location.map(|l| l.0), Some(2), "{line}: {e}");
    }
    let ok = BASE.replace(
        "[study]\n",
        "[study]\nname = \"gust-latency\"\nlog_dir = \"out/logs\"\n",
    );
    let s = Study::from_str(&ok, "dir/t.toml").unwrap();
    assert_eq!(s.logs().1, Path::new("dir/out/logs"));
}

/// Issue #24: an unwritable log folder was found run by run (every row "recorder I/O error"
/// without the path). `check_log_dir` finds it before any run, naming the folder, creating
/// nothing.
#[test]
fn an_unwritable_log_folder_is_found_before_any_run() {
    let dir = std::env::temp_dir().join(format!("smqt-study-logdir-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("afile");
    std::fs::write(&file, b"x").unwrap();
    let mut s = Study::from_str(&BASE.replace("\"none\"", "\"all\""), "t.toml").unwrap();
    s.set_log_dir(file.join("logs"));
    let e = s.check_log_dir().unwrap_err().to_string();
    assert!(
        e.contains(&file.display().to_string()) && e.contains("not a folder"),
        "{e}"
    );
    s.set_log_dir(dir.join("new/logs"));
    s.check_log_dir().unwrap();
    assert!(!dir.join("new").exists(), "the check created the folder");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue #24: `-o /dev/full` as root replaced the device node with a Parquet file. A target
/// that is not a regular file is written in place; a folder is refused before anything is
/// written.
#[test]
fn parquet_targets_that_are_not_regular_files() {
    let s = Study::from_str(BASE, "t.toml").unwrap();
    let sink = ParquetSink::create("/dev/null", s.schema()).unwrap();
    assert!(!sink.replaces_atomically());
    sink.finish().unwrap();
    assert!(!std::fs::metadata("/dev/null").unwrap().is_file());
    let dir = std::env::temp_dir();
    let e = ParquetSink::create(&dir, s.schema())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("folder"), "{e}");
    let e = check_target(Path::new("no-such-folder/x.parquet"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no folder no-such-folder"), "{e}");
    let e = check_target(Path::new("newdir/")).unwrap_err().to_string();
    assert!(e.contains("folder"), "{e}");
}

/// Issue #24: numbers in study messages are short (1e300, not 301 digits; -1e308 from a probe,
/// not inf).
#[test]
fn numbers_in_messages_are_short() {
    for axis in [
        "uniform = [1e300, 1e300]",
        "normal = [0.0, 1e308]",
        "linspace = { start = -1e308, stop = 1e308, num = 3 }",
        "log_uniform = [-1e300, 1.0]",
    ] {
        let text = format!("{BASE}samples = 2\n[[axis]]\nkey = \"sensors.latency\"\n{axis}\n");
        let full = err(&text).to_string();
        // what the study writes (the scenario's own message after "out of range" is not the
        // study's: scenario/error.rs prints its values with `{}`)
        let m = full.split(" is out of range").next().unwrap_or_default();
        assert!(m.len() < 600, "{axis}: {m}");
        assert!(!m.contains("000000000000"), "{axis}: {m}");
        assert!(!m.contains("inf"), "{axis}: {m}");
    }
}
