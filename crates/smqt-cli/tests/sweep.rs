//! `smqt sweep` and `smqt sweep-plot` end to end: the same table on 1 and 2 workers (wall time
//! aside), `--check`, a bad study located (exit 2), Ctrl-C keeps the finished rows in a valid
//! file, the plots written.

use std::path::Path;
use std::process::Command as StdCommand;
use std::time::{Duration, Instant};

use assert_cmd::Command;
use smqt_sim::study::arrow_array::RecordBatch;
use smqt_sim::study::read_parquet;

fn smqt() -> Command {
    Command::cargo_bin("smqt").unwrap()
}

fn study(dir: &Path, duration: f64, runs_per_axis: usize) -> std::path::PathBuf {
    let text = format!(
        r#"[study]
name = "cli"
base = "builtin:s3qt-gust"
seed = 5
samples = 2
vary_noise = true
metrics = ["tip_rms", "tip_max", "infeasible_ticks"]
keep_logs = "none"
batch_rows = 3
[study.set]
duration = {duration}
engine = "reduced"
[study.pass]
max_tip_rms = 0.01
[[axis]]
key = "sensors.latency"
linspace = {{ start = 0.0, stop = 0.02, num = {runs_per_axis} }}
[[axis]]
key = "mismatch.tool_mass_scale"
uniform = [0.8, 1.2]
"#
    );
    let p = dir.join("study.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn without_wall_time(batches: &[RecordBatch]) -> Vec<RecordBatch> {
    batches
        .iter()
        .map(|b| {
            let mut b = b.clone();
            b.remove_column(b.schema().index_of("wall_time").unwrap());
            b
        })
        .collect()
}

#[test]
fn workers_do_not_change_the_table_and_plots_are_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let s = study(dir.path(), 0.3, 3);
    smqt()
        .args(["sweep"])
        .arg(&s)
        .arg("--check")
        .assert()
        .success();
    let one = dir.path().join("one.parquet");
    let two = dir.path().join("two.parquet");
    smqt()
        .arg("sweep")
        .arg(&s)
        .arg("-o")
        .arg(&one)
        .args(["--workers", "1"])
        .assert()
        .success();
    smqt()
        .arg("sweep")
        .arg(&s)
        .arg("-o")
        .arg(&two)
        .args(["--workers", "2"])
        .assert()
        .success();
    let (sa, a) = read_parquet(&one).unwrap();
    let (sb, b) = read_parquet(&two).unwrap();
    assert_eq!(sa, sb);
    assert_eq!(a.iter().map(|x| x.num_rows()).sum::<usize>(), 6);
    let (a, b) = (without_wall_time(&a), without_wall_time(&b));
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.columns(), y.columns());
    }
    for (args, out) in [
        (
            vec!["--x", "sensors.latency", "--metric", "tip_rms"],
            "line.png",
        ),
        (
            vec![
                "--x",
                "sensors.latency",
                "--y",
                "mismatch.tool_mass_scale",
                "--metric",
                "pass",
            ],
            "pass.svg",
        ),
    ] {
        let fig = dir.path().join(out);
        smqt()
            .arg("sweep-plot")
            .arg(&one)
            .arg("-o")
            .arg(&fig)
            .args(&args)
            .assert()
            .success();
        assert!(std::fs::metadata(&fig).unwrap().len() > 1000, "{out}");
    }
    let bad = smqt()
        .arg("sweep-plot")
        .arg(&one)
        .args(["-o", "x.png", "--x", "nope", "--metric", "tip_rms"])
        .assert()
        .code(2);
    let err = String::from_utf8_lossy(&bad.get_output().stderr).into_owned();
    assert!(err.contains("no column `nope`"), "{err}");
}

#[test]
fn a_bad_study_is_located_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    std::fs::write(
        &p,
        "[study]\nbase = \"builtin:s3qt-gust\"\n[[axis]]\nkey = \"sensors.latency\"\nvalues = [0.0, -1.0]\n",
    )
    .unwrap();
    let out = dir.path().join("r.parquet");
    let a = smqt()
        .arg("sweep")
        .arg(&p)
        .arg("-o")
        .arg(&out)
        .assert()
        .code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).into_owned();
    assert!(err.contains("bad.toml:5:16: axis[0].values[1]: "), "{err}");
    assert!(!out.exists());
}

#[test]
fn ctrl_c_keeps_the_finished_rows() {
    use nix::sys::signal::{kill, Signal};
    let dir = tempfile::tempdir().unwrap();
    // 2 x 200 runs of 3 s: far longer than the wait below
    let s = study(dir.path(), 3.0, 200);
    let out = dir.path().join("r.parquet");
    let mut child = StdCommand::new(assert_cmd::cargo::cargo_bin("smqt"))
        .arg("sweep")
        .arg(&s)
        .arg("-o")
        .arg(&out)
        .args(["--workers", "2", "-q"])
        .spawn()
        .unwrap();
    // wait for some rows (a row group is flushed every 3 rows), then SIGINT
    std::thread::sleep(Duration::from_millis(1500));
    kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        Signal::SIGINT,
    )
    .unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no exit after SIGINT"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(status.code(), Some(130));
    let (_, batches) = read_parquet(&out).unwrap();
    let rows: usize = batches.iter().map(|b| b.num_rows()).sum();
    assert!(rows < 400, "{rows}");
    // the finished rows are the first ones, in order (two workers: at most one gap)
    let runs: Vec<u64> = batches
        .iter()
        .flat_map(|b| {
            let c = b
                .column_by_name("run")
                .unwrap()
                .as_any()
                .downcast_ref::<smqt_sim::study::arrow_array::UInt64Array>()
                .unwrap()
                .clone();
            c.values().to_vec()
        })
        .collect();
    assert!(runs.windows(2).all(|w| w[0] < w[1]), "{runs:?}");
    // no temporary file left beside it
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.ends_with(".partial")), "{names:?}");
}
