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
pub use axis::{Axis, AxisKind, AxisValue, ColumnType, Dist};
pub use error::StudyError;
pub use key::{KeyPath, Segment};
pub use metric::{MetricValue, DEFAULT_METRICS, METRICS};
pub use pool::{Progress, RunAllOptions, RunAllSummary};
pub use run::{Row, RunOutcome};
pub use spec::KeepLogs;
pub use table::{
    ipc_stream, read_ipc_stream, read_parquet, write_parquet, Layout, ParquetSink, TableError,
};

use crate::scenario::Scenario;
use error::Source;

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
        let file = path.display().to_string();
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
                    "unknown built-in scenario `{name}`; valid names: {}",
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
                        path.display()
                    ),
                )
            })?;
            Scenario::from_toml_str(&t).map_err(|e| {
                src.at(
                    "study.base",
                    format!("the base scenario {} is invalid: {e}", path.display()),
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

        // Axes, each checked alone on the base.
        let mut axes = Vec::with_capacity(spec.axis.len());
        for (i, a) in spec.axis.iter().enumerate() {
            let axis = Axis::from_spec(a, i, &src)?;
            if axes.iter().any(|b: &Axis| b.key == axis.key) {
                return Err(src.at(
                    &format!("axis[{i}].key"),
                    format!("`{}` is already an axis", axis.key),
                ));
            }
            probe(&base, &axis, &src)?;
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
        let mut grid_points: u64 = 1;
        for a in &axes {
            grid_points = grid_points
                .checked_mul(a.grid_len() as u64)
                .filter(|&g| g.saturating_mul(samples) <= 1 << 40)
                .ok_or_else(|| src.at(&a.origin, "the study has more than 2^40 runs"))?;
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
        let name = s.name.clone().unwrap_or_else(|| {
            Path::new(file)
                .file_stem()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_else(|| "study".into())
        });
        let log_dir = dir.join(s.log_dir.clone().unwrap_or_else(|| format!("{name}-logs")));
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
        let mut grid_idx = vec![0usize; self.axes.len()];
        for (j, a) in self.axes.iter().enumerate().rev() {
            let n = a.grid_len() as u64;
            grid_idx[j] = (rest % n) as usize;
            rest /= n;
        }
        let mut values = Vec::with_capacity(self.axes.len());
        for (j, a) in self.axes.iter().enumerate() {
            values.push(match &a.kind {
                AxisKind::Grid(v) => a.applied(&v[grid_idx[j]]),
                AxisKind::Random(d) => toml::Value::Float(d.draw(&mut rng)),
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
                    .map(|(a, v)| format!("{} = {}", a.key, axis::inline_toml(v)))
                    .collect();
                return Err(self.source.at(
                    "axis",
                    format!("run {i} ({}) is invalid: {m}", shown.join(", ")),
                ));
            }
        }
        Ok(())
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
    Scenario::deserialize(toml::Value::Table(tree.clone())).map_err(|e| e.message().to_owned())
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

/// Sets each of `axis`'s probe values alone in `base` and compiles; the first failure is an
/// error at the value (or the key, when the path itself is wrong).
fn probe(base: &toml::Table, axis: &Axis, src: &Source) -> Result<(), StudyError> {
    let probes: Vec<(String, toml::Value)> = match &axis.kind {
        AxisKind::Grid(v) => {
            let mut seen: Vec<&toml::Value> = Vec::new();
            v.iter()
                .enumerate()
                .filter(|(_, x)| {
                    let new = !seen.contains(x);
                    seen.push(x);
                    new
                })
                .map(|(j, x)| {
                    let at = if axis.values_path.ends_with(".values") {
                        format!("{}[{j}]", axis.values_path)
                    } else {
                        axis.values_path.clone()
                    };
                    (at, axis.applied(x))
                })
                .collect()
        }
        AxisKind::Random(d) => d
            .probes()
            .into_iter()
            .map(|x| (axis.values_path.clone(), toml::Value::Float(x)))
            .collect(),
    };
    let key_at = format!("{}.key", axis.origin);
    for (at, value) in probes {
        let mut tree = base.clone();
        axis.key
            .set(&mut tree, &value)
            .map_err(|m| src.at(&key_at, m))?;
        let shown = axis::inline_toml(&value);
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
