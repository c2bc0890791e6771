//! `smqt run` never loses or damages a log (issue #12): safe default names, an existing log
//! replaced only by a finished one, no temporary file left, SIGTERM/SIGHUP finish the log with
//! exit 128 + signal, `smqt recover` errors and copies. The fault tests with the independent
//! Python reader (SIGKILL, full disk, concurrent writers) are tests/python/test_log_faults.py.

use std::path::{Path, PathBuf};
use std::process::{Command as StdCommand, Stdio};
use std::time::{Duration, Instant};

use assert_cmd::Command;

fn smqt() -> Command {
    Command::cargo_bin("smqt").unwrap()
}

fn out_of(cmd: &mut Command) -> (i32, String, String) {
    let out = cmd.timeout(Duration::from_secs(300)).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Every file under `dir`, recursively, relative to it.
fn tree(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

fn scenario_named(name: &str) -> String {
    format!(
        "name = {}\nduration = 0.2\n\n[model]\npreset = \"s3qt\"\n\n[reference]\nkind = \"hold\"\ntip = [0.0, 0.0, -1.5]\n",
        toml::Value::String(name.to_owned())
    )
}

#[test]
fn default_log_name_stays_in_the_current_directory() {
    let cases = [
        ("../escaped", "escaped.mcap"),
        ("/tmp/smqt-abs-name", "tmp_smqt-abs-name.mcap"),
        ("", "smqt-run.mcap"),
        ("a\nb", "a_b.mcap"),
        (".hidden", "hidden.mcap"),
        ("plain", "plain.mcap"),
    ];
    for (name, want) in cases {
        let root = tempfile::tempdir().unwrap();
        let cwd = root.path().join("cwd");
        std::fs::create_dir(&cwd).unwrap();
        let file = root.path().join("s.toml");
        std::fs::write(&file, scenario_named(name)).unwrap();
        let (code, _, err) = out_of(smqt().current_dir(&cwd).arg("run").arg(&file));
        let files = tree(root.path());
        // whatever happens: nothing outside the current directory, no hidden file
        for f in &files {
            if f == Path::new("s.toml") {
                continue;
            }
            assert!(f.starts_with("cwd"), "{name:?}: wrote {}", f.display());
            let base = f.file_name().unwrap().to_string_lossy();
            assert!(!base.starts_with('.'), "{name:?}: hidden file {base}");
        }
        // every name is accepted (the log is renamed, not the run refused), and the scenario
        // has no pass criteria: a completed run exits 0
        assert_eq!(code, 0, "{name:?}: {err}");
        assert_eq!(
            files,
            vec![PathBuf::from("cwd").join(want), PathBuf::from("s.toml")],
            "{name:?}: {err}"
        );
        if name != "plain" {
            assert!(err.contains(want), "{name:?}: the renaming is said: {err}");
        }
    }
}

#[test]
fn a_refused_or_failed_run_leaves_the_existing_log_alone() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("keep.mcap");
    std::fs::write(&log, b"the previous log").unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "name = \"x\"\nduraton = 1\n").unwrap();
    let (code, _, err) = out_of(smqt().arg("run").arg(&bad).arg("-o").arg(&log));
    assert_eq!(code, 2, "{err}");
    assert_eq!(std::fs::read(&log).unwrap(), b"the previous log");
    assert_eq!(tree(dir.path()).len(), 2, "{:?}", tree(dir.path()));
    // a finished run replaces it whole, and leaves no temporary file
    let (code, _, err) = out_of(
        smqt()
            .args([
                "run",
                "--builtin",
                "s2qt-gust",
                "--duration",
                "0.3",
                "-q",
                "-o",
            ])
            .arg(&log),
    );
    // s2qt-gust has no pass criteria: a completed run exits 0
    assert_eq!(code, 0, "{err}");
    let c = smqt_sim::mcap_log::read_log(&log).unwrap();
    assert!(!c.truncated);
    assert_eq!(tree(dir.path()).len(), 2, "{:?}", tree(dir.path()));
}

#[test]
fn plot_output_errors_are_clear_and_early() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("p.mcap");
    let (code, _, err) = out_of(
        smqt()
            .args([
                "run",
                "--builtin",
                "s2qt-gust",
                "--duration",
                "0.3",
                "-q",
                "-o",
            ])
            .arg(&log),
    );
    assert_eq!(code, 0, "{err}"); // s2qt-gust: no pass criteria
    let file = dir.path().join("f");
    std::fs::write(&file, b"").unwrap();
    let fig = file.join("x.png");
    let (code, _, err) = out_of(smqt().arg("plot").arg(&log).arg("-o").arg(&fig));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("is a file, not a folder"), "{err}");
    assert!(err.contains(&fig.display().to_string()), "{err}");
    assert!(!err.contains("ImageError"), "{err}");
    // a missing folder is created (as for `run -o`); the figure is replaced whole
    let fig = dir.path().join("new/x.svg");
    for _ in 0..2 {
        let (code, _, err) = out_of(smqt().arg("plot").arg(&log).arg("-o").arg(&fig));
        assert_eq!(code, 0, "{err}");
        let svg = std::fs::read_to_string(&fig).unwrap();
        assert!(svg.trim_end().ends_with("</svg>"));
    }
    assert_eq!(tree(&dir.path().join("new")), vec![PathBuf::from("x.svg")]);
    // a full device: the cause and the path
    let (code, _, err) = out_of(smqt().arg("plot").arg(&log).arg("-o").arg("/dev/full"));
    assert!(code == 2 || code == 3, "{err}");
}

/// SIGTERM and SIGHUP as SIGINT (tests/cli.rs): exit 128 + signal, the log finished.
#[test]
fn sigterm_and_sighup_finish_the_log() {
    use nix::sys::signal::Signal;
    for (sig, code) in [(Signal::SIGTERM, 143), (Signal::SIGHUP, 129)] {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("sig.mcap");
        let mut child = StdCommand::new(assert_cmd::cargo::cargo_bin("smqt"))
            .args(["run", "--builtin", "s3qt-pose", "--duration", "600", "-o"])
            .arg(&log)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // running: its temporary file exists (and nothing under the final name)
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(60) && tree(dir.path()).is_empty() {
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(700));
        assert!(!log.exists());
        let pid = nix::unistd::Pid::from_raw(child.id() as i32);
        nix::sys::signal::kill(pid, sig).unwrap();
        let t1 = Instant::now();
        while t1.elapsed() < Duration::from_secs(120) && child.try_wait().unwrap().is_none() {
            std::thread::sleep(Duration::from_millis(20));
        }
        if child.try_wait().unwrap().is_none() {
            let _ = child.kill();
        }
        let out = child.wait_with_output().unwrap();
        let (stdout, err) = (
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr),
        );
        assert_eq!(out.status.code(), Some(code), "{sig}: {err}");
        assert!(err.contains("interrupted by"), "{err}");
        assert!(stdout.contains("interrupted at t ="), "{stdout}");
        let c = smqt_sim::mcap_log::read_log(&log).unwrap();
        assert!(!c.truncated, "{sig}: the log was not finished");
        assert!(!c.frames.is_empty());
        assert_eq!(tree(dir.path()), vec![PathBuf::from("sig.mcap")]);
    }
}

#[test]
fn recover_errors_and_a_finished_copy() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.mcap");
    let out = dir.path().join("out.mcap");
    let (code, _, err) = out_of(smqt().arg("recover").arg(&missing).arg("-o").arg(&out));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("missing.mcap"), "{err}");
    assert!(err.contains("no such file"), "{err}");
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    let (code, _, err) = out_of(smqt().arg("recover").arg(&junk).arg("-o").arg(&out));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("junk.mcap"), "{err}");
    assert!(!out.exists());
    // a finished log: copied, its own summary kept
    let log = dir.path().join("whole.mcap");
    let (code, _, err) = out_of(
        smqt()
            .args([
                "run",
                "--builtin",
                "s2qt-gust",
                "--duration",
                "0.5",
                "-q",
                "-o",
            ])
            .arg(&log),
    );
    assert_eq!(code, 0, "{err}"); // s2qt-gust: no pass criteria
    let (code, stdout, err) = out_of(smqt().arg("recover").arg(&log).arg("-o").arg(&out));
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("a finished log"), "{stdout}");
    assert!(stdout.contains("the run's own"), "{stdout}");
    let a = smqt_sim::mcap_log::read_log(&log).unwrap();
    let b = smqt_sim::mcap_log::read_log(&out).unwrap();
    assert!(!b.truncated);
    assert_eq!(a.frames, b.frames);
    let s1 = out_of(smqt().arg("summary").arg(&log).arg("--json")).1;
    let s2 = out_of(smqt().arg("summary").arg(&out).arg("--json")).1;
    assert_eq!(s1, s2);
}
