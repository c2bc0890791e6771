//! Studies against independent references: a row's metrics equal a direct run of the scenario
//! with the values substituted in the typed `Scenario` (not through the study's key paths);
//! the table is the same on 1 and 2 workers; the Parquet file reads back as written; bad
//! studies are errors located in the study text before any run; a failing run is a row.

use smqt_sim::runner::run_to_memory;
use smqt_sim::scenario::{builtin, MismatchSpec};
use smqt_sim::study::arrow_array::RecordBatch;
use smqt_sim::study::{read_parquet, AxisValue, MetricValue, RunAllOptions, RunOutcome, Study};

/// The batch without its wall-time column (the only one that differs between two runs).
fn without_wall_time(b: &RecordBatch) -> RecordBatch {
    let mut b = b.clone();
    let i = b.schema().index_of("wall_time").unwrap();
    b.remove_column(i);
    b
}

const STUDY: &str = r#"
[study]
name = "t"
base = "builtin:s3qt-gust"
seed = 7
samples = 2
vary_noise = true
metrics = ["tip_rms", "tip_max", "attitude_max", "infeasible_ticks", "frames"]
keep_logs = "none"
[study.set]
duration = 0.4
engine = "reduced"

[[axis]]
key = "sensors.latency"
values = [0.0, 0.01]

[[axis]]
key = "controller.gains.k_e"
uniform = [3.0, 5.0]
"#;

fn study() -> Study {
    Study::from_str(STUDY, "t.toml").unwrap()
}

fn float(v: &AxisValue) -> f64 {
    match v {
        AxisValue::Float(x) => *x,
        other => panic!("{other:?}"),
    }
}

#[test]
fn rows_equal_direct_runs_of_the_substituted_scenario() {
    let st = study();
    assert_eq!(st.len(), 4);
    let mut draws = Vec::new();
    for i in 0..st.len() {
        let row = st.run(i);
        assert_eq!(row.outcome, RunOutcome::Completed, "{row:?}");
        assert_eq!(
            (row.grid_point, row.sample),
            ((i / 2) as u64, (i % 2) as u64)
        );
        // the reference: the built-in, changed field by field
        let mut s = builtin("s3qt-gust").unwrap();
        s.duration = 0.4;
        s.engine = smqt_sim::plant::PlantKind::Reduced;
        s.sensors.latency = float(&row.axis_values[0]);
        s.controller.gains.k_e = Some(float(&row.axis_values[1]));
        s.seed = row.seed;
        let (r, _) = run_to_memory(&s).unwrap();
        let m = &r.metrics;
        let expect = [
            MetricValue::Float(m.tip_rms),
            MetricValue::Float(m.tip_max),
            MetricValue::Float(m.attitude_max),
            MetricValue::Count(m.infeasible_ticks),
            MetricValue::Count(m.frames),
        ];
        let got: Vec<MetricValue> = row.metrics.iter().map(|x| x.unwrap()).collect();
        assert_eq!(got, expect, "run {i}");
        assert_eq!(m.frames, 80);
        draws.push((float(&row.axis_values[1]), row.seed));
    }
    // grid: latency slowest; sample k draws the same k_e and seed at every grid point
    assert_eq!(draws[0], draws[2]);
    assert_eq!(draws[1], draws[3]);
    assert_ne!(draws[0], draws[1]);
    assert!(draws.iter().all(|(k, _)| (3.0..5.0).contains(k)));
    // same study text, same draws
    assert_eq!(study().values(3), st.values(3));
}

#[test]
fn a_mismatch_axis_is_the_mismatch_section() {
    let text = r#"
[study]
base = "builtin:s3qt-gust"
metrics = ["tip_rms", "tip_final"]
keep_logs = "none"
[study.set]
duration = 0.3
engine = "reduced"
[[axis]]
key = "mismatch.tool_mass_scale"
values = [1.0, 1.25]
"#;
    let st = Study::from_str(text, "m.toml").unwrap();
    for i in 0..2 {
        let row = st.run(i);
        let mut s = builtin("s3qt-gust").unwrap();
        s.duration = 0.3;
        s.engine = smqt_sim::plant::PlantKind::Reduced;
        s.mismatch = Some(MismatchSpec {
            tool_mass_scale: [1.0, 1.25][i],
            ..MismatchSpec::default()
        });
        let (r, _) = run_to_memory(&s).unwrap();
        assert_eq!(
            row.metrics,
            vec![
                Some(MetricValue::Float(r.metrics.tip_rms)),
                Some(MetricValue::Float(r.metrics.tip_final))
            ]
        );
    }
    assert_ne!(st.run(0).metrics, st.run(1).metrics);
}

fn concat(batches: &[RecordBatch]) -> Vec<RecordBatch> {
    batches.iter().map(without_wall_time).collect()
}

#[test]
fn one_or_two_workers_give_the_same_table_and_parquet_reads_back() {
    let st = study();
    let one = st
        .run_all(
            &RunAllOptions {
                workers: Some(1),
                batch_rows: Some(3),
                ..RunAllOptions::default()
            },
            |_| {},
        )
        .unwrap();
    let mut seen = Vec::new();
    let two = st
        .run_all(
            &RunAllOptions {
                workers: Some(2),
                batch_rows: Some(3),
                ..RunAllOptions::default()
            },
            |p| seen.push(p.done),
        )
        .unwrap();
    assert_eq!(seen, vec![1, 2, 3, 4]);
    assert_eq!(
        one.iter().map(|b| b.num_rows()).collect::<Vec<_>>(),
        vec![3, 1]
    );
    assert_eq!(concat(&one), concat(&two));
    // the batch of run_batch is the same rows
    let direct = st.run_batch(&[0, 1, 2]).unwrap();
    assert_eq!(without_wall_time(&direct), concat(&one)[0]);
    assert_eq!(direct.schema(), st.schema());

    let dir = std::env::temp_dir().join(format!("smqt-study-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("r.parquet");
    let summary = st
        .run_to_parquet(&path, &RunAllOptions::default(), |_| {})
        .unwrap();
    assert_eq!((summary.rows, summary.stopped), (4, false));
    let (schema, back) = read_parquet(&path).unwrap();
    assert_eq!(schema.fields(), st.schema().fields());
    assert_eq!(
        schema.metadata().get("smqt.study.toml").map(String::as_str),
        Some(STUDY)
    );
    // one row group (batch_rows 256), read back as one batch
    assert_eq!(back.len(), 1);
    let ref_all = st.run_batch(&[0, 1, 2, 3]).unwrap();
    // (the reader's batches carry the fields; the metadata is on the file's schema, above)
    let (got, want) = (without_wall_time(&back[0]), without_wall_time(&ref_all));
    assert_eq!(got.schema().fields(), want.schema().fields());
    assert_eq!(got.columns(), want.columns());
    // only the finished file is left (the temporary one was renamed)
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["r.parquet".to_owned()]);
    // a stop flag raised before the start: a valid file with no rows
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let s = st
        .run_to_parquet(
            &path,
            &RunAllOptions {
                stop: Some(stop),
                ..RunAllOptions::default()
            },
            |_| {},
        )
        .unwrap();
    assert_eq!((s.rows, s.stopped), (0, true));
    assert_eq!(
        read_parquet(&path).unwrap().0.fields(),
        st.schema().fields()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `(study text, the error's start, a part of its message)`.
fn bad(text: &str) -> String {
    match Study::from_str(text, "s.toml") {
        Ok(s) => panic!("accepted ({} runs): {text}", s.len()),
        Err(e) => e.to_string(),
    }
}

const HEAD: &str = "[study]\nbase = \"builtin:s3qt-gust\"\n";

#[test]
fn bad_studies_are_located_before_any_run() {
    let cases: &[(&str, &str, &str)] = &[
        // unknown key path: the scenario's own "unknown field", at the axis's key
        (
            "[[axis]]\nkey = \"sensors.latncy\"\nvalues = [0.0]\n",
            "s.toml:4:7: axis[0].key: ",
            "unknown field `latncy`",
        ),
        (
            "[[axis]]\nkey = \"disturbances.wind.gusts[3].peak[1]\"\nvalues = [1.0]\n",
            "s.toml:4:7: axis[0].key: ",
            "index out of range",
        ),
        // empty axes
        ("[[axis]]\nkey = \"seed\"\nvalues = []\n", "s.toml:5:10: axis[0].values: ", "empty axis"),
        (
            "[[axis]]\nkey = \"sensors.latency\"\nlinspace = { start = 0.0, stop = 1.0, num = 0 }\n",
            "s.toml:5:12: axis[0].linspace: ",
            "empty axis",
        ),
        // a value out of the key's range: located at that value
        (
            "[[axis]]\nkey = \"sensors.latency\"\nvalues = [0.0, 0.01, -0.1]\n",
            "s.toml:5:22: axis[0].values[2]: ",
            "sensors.latency = -0.1 is out of range: sensors.latency: must be ≥ 0",
        ),
        (
            "[[axis]]\nkey = \"seed\"\nvalues = [1.5]\n",
            "s.toml:5:11: axis[0].values[0]: ",
            "invalid type",
        ),
        // a distribution's ends are checked too
        (
            "[study.x]\n",
            "s.toml:",
            "unknown field `x`",
        ),
        (
            "samples = 3\n[[axis]]\nkey = \"model.tool.mass\"\nuniform = [-0.1, 0.5]\n",
            "s.toml:6:11: axis[0].uniform: ",
            "out of range",
        ),
        // bad distribution parameters
        (
            "samples = 3\n[[axis]]\nkey = \"model.tool.mass\"\nnormal = [0.5, 0.0]\n",
            "s.toml:6:10: axis[0].normal: ",
            "sigma > 0",
        ),
        (
            "samples = 3\n[[axis]]\nkey = \"model.tool.mass\"\nuniform = [0.6, 0.5]\n",
            "s.toml:6:11: axis[0].uniform: ",
            "a < b",
        ),
        (
            "samples = 3\n[[axis]]\nkey = \"model.tool.mass\"\nlog_uniform = [0.0, 0.5]\n",
            "s.toml:6:15: axis[0].log_uniform: ",
            "0 < a < b",
        ),
        (
            "[[axis]]\nkey = \"model.tool.mass\"\nuniform = [0.4, 0.5]\n",
            "s.toml:1:1: study: ",
            "samples = K",
        ),
        (
            "[[axis]]\nkey = \"model.tool.mass\"\nvalues = [0.4]\nuniform = [0.4, 0.5]\n",
            "s.toml:3:1: axis[0]: ",
            "exactly one of",
        ),
        (
            "metrics = [\"tip_rsm\"]\n",
            "s.toml:3:12: study.metrics[0]: ",
            "did you mean `tip_rms`?",
        ),
        (
            "keep_logs = \"some\"\n",
            "s.toml:3:13: study.keep_logs: ",
            "unknown variant",
        ),
    ];
    for (tail, start, part) in cases {
        let text = format!("{HEAD}{tail}");
        let e = bad(&text);
        assert!(e.starts_with(start), "{e}\n--- for ---\n{text}");
        assert!(e.contains(part), "{e}\n--- for ---\n{text}");
    }
    let e = bad("[study]\nbase = \"builtin:s3qt-gus\"\n");
    assert!(e.starts_with("s.toml:2:8: study.base: "), "{e}");
    assert!(e.contains("did you mean `builtin:s3qt-gust`"), "{e}");
    let e = bad("[study]\nbase = \"no-such.toml\"\n");
    assert!(e.contains("cannot read the base scenario"), "{e}");
}

#[test]
fn a_failing_run_is_a_row_and_keeps_its_log() {
    let dir = std::env::temp_dir().join(format!("smqt-study-logs-{}", std::process::id()));
    let text = r#"
[study]
base = "builtin:s3qt-gust"
metrics = ["tip_max"]
[study.set]
duration = 0.6
engine = "reduced"
[study.pass]
max_tip_error = 0.5
[[axis]]
key = "plant.max_tip_error"
values = [5.0, 0.0001]
"#;
    // a study file's log_dir stays in its folder (issue #24); elsewhere is the caller's choice
    let mut st = Study::from_str(text, "f.toml").unwrap();
    st.set_log_dir(&dir);
    let rows: Vec<_> = (0..2).map(|i| st.run(i)).collect();
    assert_eq!(rows[0].outcome, RunOutcome::Completed);
    assert!(rows[0].pass && rows[0].log_path.is_none() && rows[0].message.is_none());
    let r = &rows[1];
    assert_eq!(r.outcome, RunOutcome::Diverged, "{r:?}");
    assert!(!r.pass && r.metrics == vec![None]);
    assert!(
        r.message
            .as_deref()
            .unwrap()
            .contains("plant.max_tip_error"),
        "{r:?}"
    );
    let log = r.log_path.as_deref().unwrap();
    let contents = smqt_sim::mcap_log::read_log(log).unwrap();
    assert!(!contents.frames.is_empty());
    assert!(r.simulated_time > 0.0 && r.simulated_time < 0.6);
    // the table: null metric, outcome text
    let b = st.batch(&rows).unwrap();
    let m = b.column_by_name("tip_max").unwrap();
    assert_eq!((m.null_count(), m.len()), (1, 2));
    std::fs::remove_dir_all(&dir).unwrap();
}
