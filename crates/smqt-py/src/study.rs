//! `smqt._native.Study`: a checked study file (`smqt_sim::study::Study`) whose runs Python
//! executors (`smqt.sweep`, local threads or Ray tasks) ask for in batches. Every result crosses
//! as an Arrow IPC stream (`bytes`), read by `pyarrow.ipc.open_stream(b).read_all()`, so that
//! pyarrow sees exactly the Rust schema (`Study.schema_ipc()`), and the GIL is released while runs
//! go on.
//!
//! ```text
//! Study(path_or_text: str | PathLike, origin: str | None = None)
//!     .n_runs: int, .name: str, .axes: list[str], .metrics: list[str], .samples: int
//!     .schema_ipc() -> bytes                     # an IPC stream with the schema, no rows
//!     .run_batch(indices: list[int]) -> bytes    # those runs, one after the other, one batch
//!     .run_all(workers: int | None = None) -> bytes  # every run on `workers` threads (all cores)
//!     .check_all() -> None                       # compile every run's scenario (no run)
//!     .scenario_toml(index: int) -> str          # the scenario of one run
//!     .write_parquet(ipc: list[bytes], path)     # IPC streams -> one Parquet file (atomic)
//! Study.read_parquet(path) -> bytes              # a Parquet file -> an IPC stream (Rust reader)
//! ```

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyBytes;
use smqt_sim::study::{self, RunAllOptions, Study};

use crate::errors;

fn table_error(e: study::TableError) -> PyErr {
    errors::simulation(e.to_string())
}

/// A study file, checked (unknown keys, empty axes, bad distributions and every axis value
/// against the scenario's checks) before any run. `path_or_text` is a path to a study file, or
/// the study's TOML text (then `origin` names it in errors and its folder is where relative
/// paths are found).
#[pyclass(name = "Study", module = "smqt._native", frozen)]
pub struct PyStudy {
    inner: Study,
}

#[pymethods]
impl PyStudy {
    #[new]
    #[pyo3(signature = (path_or_text, origin = None))]
    fn new(path_or_text: &Bound<'_, PyAny>, origin: Option<String>) -> PyResult<Self> {
        let text_or_path: String = match path_or_text.extract::<PathBuf>() {
            Ok(p) => p.to_string_lossy().into_owned(),
            Err(_) => path_or_text.extract()?,
        };
        let is_text = text_or_path.contains('\n') || text_or_path.contains("[study]");
        let inner = if is_text {
            let origin = origin.unwrap_or_else(|| "<study>".into());
            Study::from_str(&text_or_path, &origin)
        } else {
            Study::from_path(&text_or_path)
        }
        .map_err(|e| errors::input(e.to_string()))?;
        Ok(Self { inner })
    }

    /// Number of runs (grid points × samples).
    #[getter]
    fn n_runs(&self) -> usize {
        self.inner.len()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// The study's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name().to_owned()
    }

    /// The axes' key paths (the table's axis columns), in file order.
    #[getter]
    fn axes(&self) -> Vec<String> {
        self.inner
            .axes()
            .iter()
            .map(|a| a.key.as_str().to_owned())
            .collect()
    }

    /// The kept metrics (the table's metric columns).
    #[getter]
    fn metrics(&self) -> Vec<String> {
        self.inner.metrics().to_vec()
    }

    /// Draws of the random axes per grid point.
    #[getter]
    fn samples(&self) -> u64 {
        self.inner.samples()
    }

    /// Rows per record batch the study asks for (`[study] batch_rows`).
    #[getter]
    fn batch_rows(&self) -> usize {
        self.inner.batch_rows()
    }

    /// The results table's schema as an Arrow IPC stream without rows.
    fn schema_ipc<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = study::ipc_stream(&self.inner.schema(), &[]).map_err(table_error)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Runs `indices` one after the other on this thread (GIL released) into one record batch,
    /// as an Arrow IPC stream. A run that fails is a row with its outcome.
    fn run_batch<'py>(
        &self,
        py: Python<'py>,
        indices: Vec<usize>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let n = self.inner.len();
        if let Some(bad) = indices.iter().find(|&&i| i >= n) {
            return Err(errors::input(format!(
                "run index {bad} out of range (the study has {n} runs)"
            )));
        }
        let study = &self.inner;
        let bytes = py
            .detach(|| {
                let batch = study.run_batch(&indices)?;
                study::ipc_stream(&study.schema(), &[batch])
            })
            .map_err(table_error)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Runs every index on `workers` threads (default: all cores; GIL released), as an Arrow
    /// IPC stream of record batches in run order.
    #[pyo3(signature = (workers = None))]
    fn run_all<'py>(
        &self,
        py: Python<'py>,
        workers: Option<usize>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        if workers == Some(0) {
            return Err(errors::input("workers must be ≥ 1"));
        }
        let study = &self.inner;
        let options = RunAllOptions {
            workers,
            ..RunAllOptions::default()
        };
        let bytes = py
            .detach(|| {
                let batches = study.run_all(&options, |_| {})?;
                study::ipc_stream(&study.schema(), &batches)
            })
            .map_err(table_error)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Compiles every run's scenario without running it; the first invalid combination is an
    /// `InputError`.
    fn check_all(&self, py: Python<'_>) -> PyResult<()> {
        let study = &self.inner;
        py.detach(|| study.check_all())
            .map_err(|e| errors::input(e.to_string()))
    }

    /// The scenario of run `index` as TOML (every value set).
    fn scenario_toml(&self, index: usize) -> PyResult<String> {
        if index >= self.inner.len() {
            return Err(errors::input(format!(
                "run index {index} out of range (the study has {} runs)",
                self.inner.len()
            )));
        }
        let s = self.inner.scenario(index).map_err(errors::input)?;
        s.to_toml_string().map_err(|e| errors::input(e.to_string()))
    }

    /// Writes Arrow IPC streams (from `run_batch`, in order) as one Parquet file, atomically
    /// (temporary file, renamed when complete); returns the rows written. Each stream must have
    /// this study's schema.
    fn write_parquet(&self, py: Python<'_>, ipc: Vec<Vec<u8>>, path: PathBuf) -> PyResult<u64> {
        let schema = self.inner.schema();
        py.detach(|| {
            let mut sink = study::ParquetSink::create(&path, schema.clone())?;
            for bytes in &ipc {
                let (s, batches) = study::read_ipc_stream(bytes)?;
                if s.fields() != schema.fields() {
                    return Err(study::TableError::Arrow(arrow_schema_error(
                        "an IPC stream whose schema is not this study's",
                    )));
                }
                for b in &batches {
                    sink.write(b)?;
                }
            }
            sink.finish()
        })
        .map_err(table_error)
    }

    /// Reads a Parquet file with the Rust reader, as an Arrow IPC stream (schema with its
    /// metadata, and every row).
    #[staticmethod]
    fn read_parquet<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = py
            .detach(|| {
                let (schema, batches) = study::read_parquet(&path)?;
                study::ipc_stream(&schema, &batches)
            })
            .map_err(table_error)?;
        Ok(PyBytes::new(py, &bytes))
    }

    fn __repr__(&self) -> String {
        format!(
            "Study(name={:?}, n_runs={}, axes={:?})",
            self.inner.name(),
            self.inner.len(),
            self.axes()
        )
    }
}

fn arrow_schema_error(message: &str) -> smqt_sim::study::ArrowError {
    smqt_sim::study::ArrowError::SchemaError(message.to_owned())
}
