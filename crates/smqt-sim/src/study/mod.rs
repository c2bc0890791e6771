//! Studies: parameter sweeps and Monte Carlo over scenario keys, run on all cores, one results
//! row per run (Arrow record batches, Arrow IPC, Parquet).
//!
//! A study file (TOML; `studies/README.md` documents every key) names a base scenario and its
//! axes:
//!
//! ```toml
//! [study]
//! name = "gust-latency"
//! base = "builtin:s2qt-gust"      # or a scenario file, relative to the study file
//! seed = 1                        # seed of the random draws
//! samples = 4                     # draws of the random axes per grid point
//! metrics = ["tip_rms", "tip_max"]
//! keep_logs = "failing"           # "none" | "failing" (default) | "all"
//! [study.set]                     # merged into the base before the axes
//! duration = 5.0
//! [study.pass]                    # the scenario's [pass] keys, for every run
//! max_tip_rms = 0.05
//!
//! [[axis]]
//! key = "sensors.latency"
//! linspace = { start = 0.0, stop = 0.02, num = 5 }
//! [[axis]]
//! key = "mismatch.tool_mass_scale"
//! uniform = [0.7, 1.3]
//! ```
//!
//! **Runs.** The grid is the product of the grid axes (`values`, `linspace`, `logspace`; file
//! order, the last axis fastest); each grid point has `samples` draws of the random axes
//! (`uniform`, `normal`, `log_uniform`; default one sample). Run `i` is grid point
//! `i / samples`, sample `i % samples`. Sample `k` draws its values from a ChaCha8 stream seeded
//! by `(study.seed, k)` — the same draws at every grid point (common random numbers, so that a
//! difference along a grid axis is not a difference of draws), and the same whatever the
//! number of workers or the batches a run falls in.
//!
//! **Run count.** The number of runs, grid points × samples, is computed from the axes'
//! lengths (a `linspace` is never materialised) with checked arithmetic before anything else is
//! done with the axes, and must be at most `max_runs` (default [`DEFAULT_MAX_RUNS`]; the error
//! names the key that crosses it and how to raise it). Runs are enumerated by index, never as a
//! list of all runs: memory is flat in the run count.
//!
//! **Where it writes.** A study's `name` is a plain file-name stem (no `/`, `\`, control
//! character, `.` or `..`; at most [`MAX_NAME_BYTES`]), and its `log_dir` a relative path
//! without `..`: kept logs stay inside the study file's folder. [`Study::check_log_dir`] finds an
//! unwritable log folder before the first run (the CLI's `--log-dir` may point anywhere).
//!
//! **Values.** Each run's values are set in the base scenario's TOML tree (every default filled
//! in) at the axis's key path (`[*]` sets every element) and the tree goes through the normal
//! scenario deserialisation and compile: the scenario's own checks judge every value. Before
//! any run, [`Study::from_str`] checks the study itself (unknown keys, empty axes, bad
//! distribution parameters, unknown metrics), and then each axis alone: every listed value, and
//! a distribution's ends (μ and μ ± 3σ for a normal), is set in the base and compiled; an
//! unknown key path or an out-of-range value is an error located at the study file's text.
//! A combination of values that is invalid only together is a row with outcome `error`.
//!
//! **Running.** [`Study::run`] runs one index through the runner's compiled-scenario entry
//! ([`crate::runner::run_config`]); [`Study::run_batch`] makes a record batch of some indices;
//! [`Study::run_each`] runs indices on a pool of worker threads (each run is single-threaded),
//! handing back rows in index order, and [`Study::run_to_parquet`] streams them to a Parquet file
//! in batches of `batch_rows` (memory flat in the number of runs; a run's frames are held only
//! while `keep_logs = "failing"` decides about its log).
//!
//! ```no_run
//! use smqt_sim::study::Study;
//! let study = Study::from_path("studies/s2qt-gust-latency.toml").unwrap();
//! println!("{} runs", study.len());
//! let row = study.run(0);
//! let batch = study.run_batch(&[0, 1, 2]).unwrap();
//! assert_eq!(batch.schema(), study.schema());
//! let summary = study
//!     .run_to_parquet("results.parquet", &smqt_sim::study::RunAllOptions::default(), |_| {})
//!     .unwrap();
//! # let _ = (row, summary);
//! ```

mod axis;
mod error;
mod key;
mod metric;
mod pool;
mod run;
mod spec;
mod table;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use arrow_array::RecordBatch;
use arrow_schema::SchemaRef;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

/// The Arrow crates of the results table (so that users need no version of their own).
pub use arrow_array;
pub use arrow_schema;
pub use arrow_schema::ArrowError;
pub use axis::{Axis, AxisKind, AxisValue, ColumnType, Dist, Spacing};
pub use error::{number, StudyError};
pub use key::{KeyPath, Segment};
pub use metric::{MetricValue, DEFAULT_METRICS, METRICS};
pub use pool::{Progress, RunAllOptions, RunAllSummary};
pub use run::{Row, RunOutcome};
pub use spec::KeepLogs;
pub use table::{
    check_folder, check_target, ipc_stream, read_ipc_stream, read_parquet, write_parquet, Layout,
    ParquetSink, TableError,
};

use crate::scenario::Scenario;
use error::Source;

/// Default bound on a study's runs (`[study] max_runs` raises it): at 20–40 ms of CPU per run of
/// a 5-s scenario (docs/STUDIES.md, throughput) 100,000 runs are 35–70 CPU-minutes and a Parquet
/// table of some tens of MB — beyond that a study is more likely a typo (`num = 1000000`) than
/// a plan, and should say so with `max_runs`.
pub const DEFAULT_MAX_RUNS: u64 = 100_000;

/// Longest study `name` (bytes): kept logs are named `NAME-run000123.mcap` in `NAME-logs`, and a
/// file name has at most 255 bytes.
pub const MAX_NAME_BYTES: usize = 200;

/// A checked study: its base scenario tree, axes and settings. Immutable and `Sync`: runs of
/// one study may go on in many threads at once.
#[derive(Clone, Debug)]
pub struct Study {
    name: String,
    description: String,
    base: toml::Table,
    axes: Vec<Axis>,
    samples: u64,
    grid_points: u64,
    max_runs: u64,
    seed: u64,
    vary_noise: bool,
    base_seed: u64,
    metrics: Vec<String>,
    keep_logs: KeepLogs,
    log_dir: PathBuf,
    batch_rows: usize,
    layout: Layout,
    source: Source,
}

impl Study {
    /// Reads and checks a study file (a relative `base` or `log_dir` is relative to the file's
    /// folder).
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, StudyError> {
        let path = path.as_ref();
        let file = crate::show_path::show(path).to_string();
        let text = crate::input_file::text(path).map_err(|e| StudyError {
            file: file.clone(),
            location: None,
            path: None,
            message: format!("cannot read the study: {e}"),
        })?;
        let dir = path.parent().unwrap_or_else(|| Path::new("")).to_path_buf();
        Self::parse(&file, &text, &dir)
    }

    /// Checks a study given as text; `origin` names it in errors and, when it is a path, its
    /// folder is where a relative `base` or `log_dir` is found (else the current folder).
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(text: &str, origin: &str) -> Result<Self, StudyError> {
        let dir = Path::new(origin)
            .parent()
            .unwrap_or_else(|| Path::new(""))
            .to_path_buf();
        Self::parse(origin, text, &dir)
    }

    fn parse(file: &str, text: &str, dir: &Path) -> Result<Self, StudyError> {
        let src = Source::new(file, text);
        let spec: spec::StudyFile = toml::from_str(text).map_err(|e| src.toml_error(&e))?;
        let s = &spec.study;

        // The base scenario, every default filled in.
        let base_scenario = if let Some(name) = s.base.strip_prefix("builtin:") {
            crate::scenario::builtin(name).ok_or_else(|| {
                let names = crate::scenario::builtin_names();
                let mut m = format!(
                    "unknown built-in scenario `{}`; valid names: {}",
                    crate::show_path::text(name),
                    names.join(", ")
                );
                if let Some(c) = error::closest(name, names.iter().copied()) {
                    m.push_str(&format!(" (did you mean `builtin:{c}`?)"));
                }
                src.at("study.base", m)
            })?
        } else {
            let path = dir.join(&s.base);
            let t = crate::input_file::text(&path).map_err(|e| {
                src.at(
                    "study.base",
                    format!(
                        "cannot read the base scenario {}: {e} (a built-in is `builtin:NAME`)",
                        crate::show_path::show(&path)
                    ),
                )
            })?;
            Scenario::from_toml_str(&t).map_err(|e| {
                src.at(
                    "study.base",
                    format!(
                        "the base scenario {} is invalid: {e}",
                        crate::show_path::show(&path)
                    ),
                )
            })?
        };
        let base_text = base_scenario
            .to_toml_string()
            .map_err(|e| src.at("study.base", e.to_string()))?;
        let mut base: toml::Table = toml::from_str(&base_text)
            .map_err(|e| src.at("study.base", format!("cannot re-read the base: {e}")))?;
        if let Some(set) = &s.set {
            merge(&mut base, set);
        }
        if let Some(pass) = &s.pass {
            let v = toml::Value::try_from(pass).map_err(|e| src.at("study.pass", e.to_string()))?;
            base.insert("pass".into(), v);
        }
        let base_checked = to_scenario(&base).and_then(|sc| {
            sc.compile()
                .map(|_| sc)
                .map_err(|e| format!("{}: {}", e.path, e.message))
        });
        let base_seed = match base_checked {
            Ok(sc) => sc.seed,
            Err(m) => {
                let at = if s.set.is_some() {
                    "study.set"
                } else if s.pass.is_some() {
                    "study.pass"
                } else {
                    "study.base"
                };
                return Err(src.at(
                    at,
                    format!("the base scenario with these values is invalid: {m}"),
                ));
            }
        };

        // Axes: their own checks, then the run count, then each axis alone on the base (the
        // probes compile scenarios, so they come after the count).
        let mut axes = Vec::with_capacity(spec.axis.len());
        for (i, a) in spec.axis.iter().enumerate() {
            let axis = Axis::from_spec(a, i, &src)?;
            if axes.iter().any(|b: &Axis| b.key == axis.key) {
                return Err(src.at(
                    &format!("axis[{i}].key"),
                    format!("`{}` is already an axis", axis.key),
                ));
            }
            axes.push(axis);
        }
        let has_random = axes.iter().any(Axis::is_random);
        let samples = match s.samples {
            Some(0) => return Err(src.at("study.samples", "must be ≥ 1")),
            Some(k) => k,
            None => 1,
        };
        if has_random && s.samples.is_none() {
            return Err(src.at(
                "study",
                "the study has random axes: say how many draws per grid point with `samples = K`",
            ));
        }
        let max_runs = match s.max_runs {
            Some(0) => return Err(src.at("study.max_runs", "must be ≥ 1")),
            Some(m) => m,
            None => DEFAULT_MAX_RUNS,
        };
        let grid_points = run_count(&axes, samples, max_runs, &src)?;
        for axis in &axes {
            probe(&base, axis, &src)?;
        }

        let metrics = match &s.metrics {
            None => DEFAULT_METRICS.iter().map(|m| (*m).to_owned()).collect(),
            Some(list) => {
                if list.is_empty() {
                    return Err(src.at("study.metrics", "empty: name at least one metric"));
                }
                for (k, m) in list.iter().enumerate() {
                    if metric::is_count(m).is_none() {
                        let mut msg = format!("unknown metric `{m}`");
                        if let Some(c) = error::closest(m, METRICS.iter().map(|(n, _)| *n)) {
                            msg.push_str(&format!(" (did you mean `{c}`?)"));
                        }
                        msg.push_str(&format!(
                            "; the summary's metrics: {}",
                            METRICS
                                .iter()
                                .map(|(n, _)| *n)
                                .collect::<Vec<_>>()
                                .join(", ")
                        ));
                        return Err(src.at(&format!("study.metrics[{k}]"), msg));
                    }
                    if list[..k].contains(m) {
                        return Err(src.at(
                            &format!("study.metrics[{k}]"),
                            format!("`{m}` is listed twice"),
                        ));
                    }
                }
                list.clone()
            }
        };
        let name = match &s.name {
            Some(n) => {
                check_name(n).map_err(|m| src.at("study.name", m))?;
                n.clone()
            }
            // the file's stem, made safe (`study` if nothing is left)
            None => {
                let stem = Path::new(file)
                    .file_stem()
                    .map(|f| f.to_string_lossy().into_owned())
                    .unwrap_or_default();
                if check_name(&stem).is_ok() {
                    stem
                } else {
                    "study".into()
                }
            }
        };
        let log_dir = match &s.log_dir {
            Some(d) => {
                check_log_dir_key(d).map_err(|m| src.at("study.log_dir", m))?;
                dir.join(d)
            }
            None => dir.join(format!("{name}-logs")),
        };
        let batch_rows = match s.batch_rows {
            Some(0) => return Err(src.at("study.batch_rows", "must be ≥ 1")),
            Some(b) => b,
            None => 256,
        };
        let mut metadata = HashMap::new();
        metadata.insert("smqt.study.name".to_owned(), name.clone());
        metadata.insert("smqt.study.toml".to_owned(), text.to_owned());
        metadata.insert(
            "smqt.version".to_owned(),
            env!("CARGO_PKG_VERSION").to_owned(),
        );
        let layout = Layout {
            axes: axes
                .iter()
                .map(|a| (a.key.as_str().to_owned(), a.column))
                .collect(),
            metrics: metrics.clone(),
            metadata,
        };
        Ok(Self {
            name,
            description: s.description.clone(),
            base,
            axes,
            samples,
            grid_points,
            max_runs,
            seed: s.seed,
            vary_noise: s.vary_noise,
            base_seed,
            metrics,
            keep_logs: s.keep_logs,
            log_dir,
            batch_rows,
            layout,
            source: src,
        })
    }

    /// The study's name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Its description.
    pub fn description(&self) -> &str {
        &self.description
    }
    /// Number of runs: grid points × samples.
    pub fn len(&self) -> usize {
        (self.grid_points * self.samples) as usize
    }
    /// True for a study without runs (never: every axis has a value).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The axes, in file order.
    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }
    /// Draws of the random axes per grid point.
    pub fn samples(&self) -> u64 {
        self.samples
    }
    /// The bound on the number of runs in force (`max_runs`, default [`DEFAULT_MAX_RUNS`]).
    pub fn max_runs(&self) -> u64 {
        self.max_runs
    }
    /// The kept metrics.
    pub fn metrics(&self) -> &[String] {
        &self.metrics
    }
    /// Which logs are kept, and where.
    pub fn logs(&self) -> (KeepLogs, &Path) {
        (self.keep_logs, &self.log_dir)
    }
    /// Rows per record batch of [`Study::run_to_parquet`].
    pub fn batch_rows(&self) -> usize {
        self.batch_rows
    }
    /// Where kept logs go (relative paths: to the study file's folder).
    pub fn set_log_dir(&mut self, dir: impl Into<PathBuf>) {
        self.log_dir = dir.into();
    }
    /// Overrides which logs are kept.
    pub fn set_keep_logs(&mut self, keep: KeepLogs) {
        self.keep_logs = keep;
    }
    /// The results table's columns.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
    /// The results table's Arrow schema.
    pub fn schema(&self) -> SchemaRef {
        self.layout.schema()
    }

    /// (grid point, sample) of run `index`.
    pub fn coordinates(&self, index: usize) -> (u64, u64) {
        let i = index as u64;
        (i / self.samples, i % self.samples)
    }

    /// The axis values (TOML, as applied) and the scenario seed of run `index`.
    pub fn values(&self, index: usize) -> (Vec<toml::Value>, u64) {
        let (g, k) = self.coordinates(index);
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(k);
        // grid coordinates: mixed radix, the last grid axis fastest
        let mut rest = g;
        let mut grid_idx = vec![0u64; self.axes.len()];
        for (j, a) in self.axes.iter().enumerate().rev() {
            let n = a.grid_len().max(1);
            grid_idx[j] = rest % n;
            rest /= n;
        }
        let mut values = Vec::with_capacity(self.axes.len());
        for (j, a) in self.axes.iter().enumerate() {
            values.push(match &a.kind {
                AxisKind::Random(d) => toml::Value::Float(d.draw(&mut rng)),
                // grid_idx[j] < grid_len() by construction; a random axis never gets here
                _ => a
                    .grid_value(grid_idx[j])
                    .unwrap_or(toml::Value::Boolean(false)),
            });
        }
        let mut seed = if self.vary_noise {
            rng.random::<u32>() as u64
        } else {
            self.base_seed
        };
        for (a, v) in self.axes.iter().zip(&values) {
            if a.key.as_str() == "seed" {
                if let toml::Value::Integer(s) = v {
                    seed = *s as u64;
                }
            }
        }
        (values, seed)
    }

    /// The scenario of run `index` (`Err`: the values do not make a valid scenario file).
    pub fn scenario(&self, index: usize) -> Result<Scenario, String> {
        let (values, seed) = self.values(index);
        let mut tree = self.base.clone();
        tree.insert("seed".into(), toml::Value::Integer(seed as i64));
        for (a, v) in self.axes.iter().zip(&values) {
            a.key
                .set(&mut tree, v)
                .map_err(|m| format!("{}: {m}", a.key))?;
        }
        to_scenario(&tree)
    }

    /// Compiles every run's scenario (no run): the first invalid combination, located at the
    /// study's axes.
    pub fn check_all(&self) -> Result<(), StudyError> {
        for i in 0..self.len() {
            let r = self.scenario(i).and_then(|s| {
                s.compile()
                    .map(|_| ())
                    .map_err(|e| format!("{}: {}", e.path, e.message))
            });
            if let Err(m) = r {
                let (values, _) = self.values(i);
                let shown: Vec<String> = self
                    .axes
                    .iter()
                    .zip(&values)
                    .map(|(a, v)| format!("{} = {}", a.key, axis::shown(v)))
                    .collect();
                return Err(self.source.at(
                    "axis",
                    format!("run {i} ({}) is invalid: {m}", shown.join(", ")),
                ));
            }
        }
        Ok(())
    }

    /// Checks, before any run, that kept logs can be written: when any are kept, the log folder
    /// (created by the first kept log) must be a folder or creatable, and writable. Nothing is
    /// created: a temporary file is made and removed in the nearest existing folder on the way.
    /// The error names the folder.
    pub fn check_log_dir(&self) -> Result<(), StudyError> {
        if self.keep_logs == KeepLogs::None {
            return Ok(());
        }
        let dir = &self.log_dir;
        let fail = |m: String| StudyError {
            file: self.source.file.clone(),
            location: None,
            path: None,
            message: format!(
                "cannot write the kept logs in {}: {m}",
                crate::show_path::show(dir)
            ),
        };
        table::check_folder(dir).map_err(fail)
    }

    /// Where run `index`'s log goes when kept.
    pub fn log_path(&self, index: usize) -> PathBuf {
        self.log_dir
            .join(format!("{}-run{index:06}.mcap", self.name))
    }

    /// Runs index `index` (see the module doc); a failed run is a row with its outcome.
    pub fn run(&self, index: usize) -> Row {
        self.run_with_stop(index, None)
    }

    pub(crate) fn run_with_stop(
        &self,
        index: usize,
        stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    ) -> Row {
        let (g, k) = self.coordinates(index);
        let (values, seed) = self.values(index);
        let part = run::run_one(
            self.scenario(index),
            &run::RunSetup {
                metrics: &self.metrics,
                keep_logs: self.keep_logs,
                log_path: self.log_path(index),
                stop,
            },
        );
        Row {
            run: index as u64,
            grid_point: g,
            sample: k,
            axis_values: self
                .axes
                .iter()
                .zip(&values)
                .map(|(a, v)| a.column_value(v))
                .collect(),
            seed,
            outcome: part.outcome,
            pass: part.pass,
            metrics: part.metrics,
            simulated_time: part.simulated_time,
            wall_time: part.wall_time,
            message: part.message,
            log_path: part.log_path,
            log_failed: part.log_failed,
        }
    }

    /// Runs `indices` one after the other (on this thread) into one record batch.
    pub fn run_batch(&self, indices: &[usize]) -> Result<RecordBatch, TableError> {
        let rows: Vec<Row> = indices.iter().map(|&i| self.run(i)).collect();
        self.layout.batch(&rows)
    }

    /// The rows as a record batch of [`Study::schema`].
    pub fn batch(&self, rows: &[Row]) -> Result<RecordBatch, TableError> {
        self.layout.batch(rows)
    }
}

/// Deserialises a scenario tree (the scenario's own checks follow in `compile`).
fn to_scenario(tree: &toml::Table) -> Result<Scenario, String> {
    Scenario::deserialize(toml::Value::Table(tree.clone()))
        .map_err(|e| crate::scenario::diagnostic::shorten_numbers(e.message()))
}

/// Merges `over` into `base`: tables merge key by key, other values replace.
fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// The number of grid points (the product of the axes' lengths), checked: grid points ×
/// `samples` must be at most `max_runs` (the error names the axis or `study.samples` that
/// crosses it, and the key that raises it).
fn run_count(axes: &[Axis], samples: u64, max_runs: u64, src: &Source) -> Result<u64, StudyError> {
    let too_many = |at: &str, runs: Option<u64>| {
        let factors: Vec<String> = axes
            .iter()
            .filter(|a| !a.is_random())
            .map(|a| a.grid_len().to_string())
            .chain((samples > 1).then(|| format!("{samples} samples")))
            .collect();
        let runs = match runs {
            Some(r) => format!("{r} runs"),
            None => "more than 2^64 runs".to_owned(),
        };
        src.at(
            at,
            format!(
                "the study has {runs} ({}), more than max_runs = {max_runs}; set `max_runs` in \
                 [study] to allow more (each run is a closed-loop simulation)",
                factors.join(" × ")
            ),
        )
    };
    let mut grid_points: u64 = 1;
    for a in axes {
        let at = a.len_path();
        grid_points = grid_points
            .checked_mul(a.grid_len())
            .ok_or_else(|| too_many(&at, None))?;
        let runs = grid_points.checked_mul(samples);
        if runs.is_none_or(|r| r > max_runs) {
            return Err(too_many(&at, runs));
        }
    }
    match grid_points.checked_mul(samples) {
        Some(r) if r <= max_runs && usize::try_from(r).is_ok() => Ok(grid_points),
        r => Err(too_many("study.samples", r)),
    }
}

/// A study name is a plain file-name stem: it names the kept logs (`NAME-logs/NAME-run….mcap`).
fn check_name(name: &str) -> Result<(), String> {
    let why = if name.is_empty() {
        "is empty"
    } else if name == "." || name == ".." {
        "is `.` or `..`"
    } else if name.contains(['/', '\\']) {
        "has a path separator (`/` or `\\`)"
    } else if name.chars().any(char::is_control) {
        "has a control character"
    } else if name.len() > MAX_NAME_BYTES {
        "is too long"
    } else {
        return Ok(());
    };
    Err(format!(
        "{why}: the name names the kept logs (NAME-logs/NAME-run000000.mcap), so it must be a plain \
         file name of 1 to {MAX_NAME_BYTES} bytes, e.g. \"gust-latency\" (got {name:?})"
    ))
}

/// A study's `log_dir` stays in the study file's folder: relative, no `..`.
fn check_log_dir_key(dir: &str) -> Result<(), String> {
    use std::path::Component;
    let p = Path::new(dir);
    let why = if dir.is_empty() {
        "is empty"
    } else if dir.chars().any(char::is_control) {
        "has a control character"
    } else if p.is_absolute() || p.components().any(|c| matches!(c, Component::Prefix(_))) {
        "is an absolute path"
    } else if p.components().any(|c| c == Component::ParentDir) {
        "has a `..`"
    } else {
        return Ok(());
    };
    Err(format!(
        "{why}: kept logs go inside the study file's folder, so `log_dir` is a relative path \
         without `..` (e.g. \"logs\"); to write them elsewhere, give `smqt sweep --log-dir DIR` \
         (got {dir:?})"
    ))
}

/// Sets each of `axis`'s probe values alone in `base` and compiles; the first failure is an
/// error at the value (or the key, when the path itself is wrong).
fn probe(base: &toml::Table, axis: &Axis, src: &Source) -> Result<(), StudyError> {
    let probes = axis.probes();
    let key_at = format!("{}.key", axis.origin);
    for (at, value) in probes {
        let mut tree = base.clone();
        axis.key
            .set(&mut tree, &value)
            .map_err(|m| src.at(&key_at, m))?;
        let shown = axis::shown(&value);
        let scenario = to_scenario(&tree).map_err(|m| {
            // A key the scenario does not have is the key's fault; a wrong type the value's.
            if m.contains("unknown field") {
                src.at(
                    &key_at,
                    format!("`{}` is not a scenario key: {m}", axis.key),
                )
            } else {
                src.at(&at, format!("{} = {shown}: {m}", axis.key))
            }
        })?;
        scenario.compile().map_err(|e| {
            src.at(
                &at,
                format!(
                    "{} = {shown} is out of range: {}: {}",
                    axis.key, e.path, e.message
                ),
            )
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
