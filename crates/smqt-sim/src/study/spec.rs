//! The study file format (serde): `[study]` and `[[axis]]` tables, every table
//! `deny_unknown_fields`. Checked and turned into a [`super::Study`] in `mod.rs`; the keys are
//! documented in `studies/README.md`.

use serde::Deserialize;

use crate::scenario::PassCriteria;

/// A whole study file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct StudyFile {
    pub study: StudySection,
    #[serde(default)]
    pub axis: Vec<AxisSpec>,
}

/// Which runs keep their MCAP log.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KeepLogs {
    /// No run.
    None,
    /// The runs that fail (not completed, or a pass criterion failed) — the default.
    #[default]
    Failing,
    /// Every run.
    All,
}

/// `[study]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct StudySection {
    pub name: Option<String>,
    #[serde(default)]
    pub description: String,
    /// `builtin:NAME` or a scenario file, relative to the study file.
    pub base: String,
    /// Seed of the random axes' draws (and of the per-sample noise seeds).
    #[serde(default)]
    pub seed: u64,
    /// Draws of the random axes per grid point.
    pub samples: Option<u64>,
    /// The most runs the study may have (default [`super::DEFAULT_MAX_RUNS`]).
    pub max_runs: Option<u64>,
    /// Give every sample its own sensor-noise seed (`seed` column), derived from `seed`.
    #[serde(default)]
    pub vary_noise: bool,
    /// Metric names (the summary's); default [`super::DEFAULT_METRICS`].
    pub metrics: Option<Vec<String>>,
    /// Pass criteria for every run (replace the base scenario's `[pass]`).
    pub pass: Option<PassCriteria>,
    /// Values merged into the base scenario before the axes (nested tables merge, other values
    /// replace), e.g. `[study.set] duration = 5.0`.
    pub set: Option<toml::Table>,
    #[serde(default)]
    pub keep_logs: KeepLogs,
    /// Where kept logs go, relative to the study file (default `NAME-logs`).
    pub log_dir: Option<String>,
    /// Rows per Arrow record batch / Parquet row group (default 256).
    pub batch_rows: Option<usize>,
}

/// `linspace = {start, stop, num}` / `logspace = {…}`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Space {
    pub start: f64,
    pub stop: f64,
    pub num: u64,
}

/// One `[[axis]]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct AxisSpec {
    pub key: String,
    pub values: Option<Vec<toml::Value>>,
    pub linspace: Option<Space>,
    pub logspace: Option<Space>,
    pub uniform: Option<[f64; 2]>,
    pub normal: Option<[f64; 2]>,
    pub log_uniform: Option<[f64; 2]>,
}
