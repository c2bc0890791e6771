//! The results table: one row per run, as Arrow record batches, Arrow IPC streams (what Python
//! receives) and Parquet files.
//!
//! Columns, in order (the same from Rust, the CLI and Python):
//!
//! | column | type | meaning |
//! | --- | --- | --- |
//! | `run` | UInt64 | run index, 0 ..< number of runs |
//! | `grid_point` | UInt64 | index of the grid point (product of the grid axes, last fastest) |
//! | `sample` | UInt64 | index of the random draw at that grid point |
//! | one per axis, named by its key path (`sensors.latency`) | Int64 / Float64 / Boolean / Utf8 | the value set (an axis on `seed` is the `seed` column) |
//! | `seed` | UInt64 | the scenario seed of the run (sensor noise) |
//! | `outcome` | Utf8 | `completed`, `diverged` or `error` |
//! | `pass` | Boolean | completed and every pass criterion held (without criteria: completed) |
//! | one per kept metric (`tip_rms`, …) | Float64 / UInt64, null when the run did not complete | the run summary's metric, summary units (m, rad, ns) |
//! | `simulated_time` | Float64 | simulated time reached (s) |
//! | `wall_time` | Float64 | wall-clock time of the run, compile included (s); not reproducible |
//! | `message` | Utf8, nullable | why it diverged / failed, or the failed criteria |
//! | `log_path` | Utf8, nullable | the kept MCAP log |
//!
//! The schema's metadata holds `smqt.study.name`, `smqt.study.toml` (the study file's text) and
//! `smqt.version`.

use std::collections::HashMap;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{
    BooleanBuilder, Float64Builder, Int64Builder, StringBuilder, UInt64Builder,
};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::{ArrowError, DataType, Field, Schema, SchemaRef};

use crate::show_path::show;

use super::axis::{AxisValue, ColumnType};
use super::metric::{self, MetricValue};
use super::run::Row;

/// Why writing or reading a table failed.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// Arrow refused a batch or a stream.
    #[error("arrow: {0}")]
    Arrow(#[from] ArrowError),
    /// The Parquet writer or reader failed.
    #[error("parquet: {0}")]
    Parquet(#[from] parquet::errors::ParquetError),
    /// A file could not be written, renamed or read.
    #[error("{}: {source}", show(.path))]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        source: std::io::Error,
    },
    /// A target refused before anything was written (a folder, a missing or unwritable folder).
    #[error("cannot write {}: {reason}", show(.path))]
    Target {
        /// The target as given.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// The columns of a study's table (see the module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Axis columns: key path and type (an axis on `seed` is not repeated).
    pub axes: Vec<(String, ColumnType)>,
    /// Kept metric names, in order.
    pub metrics: Vec<String>,
    /// Schema metadata.
    pub metadata: HashMap<String, String>,
}

impl Layout {
    /// The Arrow schema.
    pub fn schema(&self) -> SchemaRef {
        let u64f = |n: &str| Field::new(n, DataType::UInt64, false);
        let mut fields = vec![u64f("run"), u64f("grid_point"), u64f("sample")];
        for (name, t) in &self.axes {
            if name == "seed" {
                continue;
            }
            let dt = match t {
                ColumnType::Int => DataType::Int64,
                ColumnType::Float => DataType::Float64,
                ColumnType::Bool => DataType::Boolean,
                ColumnType::Str | ColumnType::Toml => DataType::Utf8,
            };
            fields.push(Field::new(name, dt, false));
        }
        fields.push(u64f("seed"));
        fields.push(Field::new("outcome", DataType::Utf8, false));
        fields.push(Field::new("pass", DataType::Boolean, false));
        for m in &self.metrics {
            let dt = if metric::is_count(m) == Some(true) {
                DataType::UInt64
            } else {
                DataType::Float64
            };
            fields.push(Field::new(m, dt, true));
        }
        fields.push(Field::new("simulated_time", DataType::Float64, false));
        fields.push(Field::new("wall_time", DataType::Float64, false));
        fields.push(Field::new("message", DataType::Utf8, true));
        fields.push(Field::new("log_path", DataType::Utf8, true));
        Arc::new(Schema::new_with_metadata(fields, self.metadata.clone()))
    }

    /// The rows as one record batch of [`Layout::schema`].
    pub fn batch(&self, rows: &[Row]) -> Result<RecordBatch, TableError> {
        let u64col = |f: &dyn Fn(&Row) -> u64| -> ArrayRef {
            let mut b = UInt64Builder::with_capacity(rows.len());
            for r in rows {
                b.append_value(f(r));
            }
            Arc::new(b.finish())
        };
        let mut cols: Vec<ArrayRef> = vec![
            u64col(&|r| r.run),
            u64col(&|r| r.grid_point),
            u64col(&|r| r.sample),
        ];
        for (k, (name, t)) in self.axes.iter().enumerate() {
            if name == "seed" {
                continue;
            }
            let value = |r: &Row| r.axis_values.get(k).cloned();
            cols.push(match t {
                ColumnType::Int => {
                    let mut b = Int64Builder::with_capacity(rows.len());
                    for r in rows {
                        b.append_value(match value(r) {
                            Some(AxisValue::Int(i)) => i,
                            _ => 0,
                        });
                    }
                    Arc::new(b.finish())
                }
                ColumnType::Float => {
                    let mut b = Float64Builder::with_capacity(rows.len());
                    for r in rows {
                        b.append_value(match value(r) {
                            Some(AxisValue::Float(x)) => x,
                            Some(AxisValue::Int(i)) => i as f64,
                            _ => f64::NAN,
                        });
                    }
                    Arc::new(b.finish())
                }
                ColumnType::Bool => {
                    let mut b = BooleanBuilder::with_capacity(rows.len());
                    for r in rows {
                        b.append_value(matches!(value(r), Some(AxisValue::Bool(true))));
                    }
                    Arc::new(b.finish())
                }
                ColumnType::Str | ColumnType::Toml => {
                    let mut b = StringBuilder::new();
                    for r in rows {
                        match value(r) {
                            Some(AxisValue::Str(s)) => b.append_value(s),
                            other => b.append_value(format!("{other:?}")),
                        }
                    }
                    Arc::new(b.finish())
                }
            });
        }
        cols.push(u64col(&|r| r.seed));
        let mut outcome = StringBuilder::new();
        let mut pass = BooleanBuilder::with_capacity(rows.len());
        for r in rows {
            outcome.append_value(r.outcome.as_str());
            pass.append_value(r.pass);
        }
        cols.push(Arc::new(outcome.finish()));
        cols.push(Arc::new(pass.finish()));
        for (k, name) in self.metrics.iter().enumerate() {
            let value = |r: &Row| r.metrics.get(k).copied().flatten();
            if metric::is_count(name) == Some(true) {
                let mut b = UInt64Builder::with_capacity(rows.len());
                for r in rows {
                    match value(r) {
                        Some(MetricValue::Count(c)) => b.append_value(c),
                        _ => b.append_null(),
                    }
                }
                cols.push(Arc::new(b.finish()));
            } else {
                let mut b = Float64Builder::with_capacity(rows.len());
                for r in rows {
                    match value(r) {
                        Some(MetricValue::Float(x)) => b.append_value(x),
                        Some(MetricValue::Count(c)) => b.append_value(c as f64),
                        None => b.append_null(),
                    }
                }
                cols.push(Arc::new(b.finish()));
            }
        }
        let mut sim = Float64Builder::with_capacity(rows.len());
        let mut wall = Float64Builder::with_capacity(rows.len());
        let mut message = StringBuilder::new();
        let mut log = StringBuilder::new();
        for r in rows {
            sim.append_value(r.simulated_time);
            wall.append_value(r.wall_time);
            message.append_option(r.message.as_deref());
            log.append_option(r.log_path.as_deref());
        }
        cols.push(Arc::new(sim.finish()));
        cols.push(Arc::new(wall.finish()));
        cols.push(Arc::new(message.finish()));
        cols.push(Arc::new(log.finish()));
        Ok(RecordBatch::try_new(self.schema(), cols)?)
    }
}

/// Batches as one Arrow IPC stream (`pyarrow.ipc.open_stream(bytes).read_all()` reads it); no
/// batches give a stream with the schema alone.
pub fn ipc_stream(schema: &SchemaRef, batches: &[RecordBatch]) -> Result<Vec<u8>, TableError> {
    let mut out = Vec::new();
    {
        let mut w = arrow_ipc::writer::StreamWriter::try_new(&mut out, schema)?;
        for b in batches {
            w.write(b)?;
        }
        w.finish()?;
    }
    Ok(out)
}

/// An Arrow IPC stream's schema and batches.
pub fn read_ipc_stream(bytes: &[u8]) -> Result<(SchemaRef, Vec<RecordBatch>), TableError> {
    let r = arrow_ipc::reader::StreamReader::try_new(std::io::Cursor::new(bytes), None)?;
    let schema = r.schema();
    let batches = r.collect::<Result<Vec<_>, _>>()?;
    Ok((schema, batches))
}

/// A Parquet file written batch by batch (one row group each), atomically: the rows go to a
/// temporary file beside the target (`.NAME.PID.K.partial`, created exclusively), which
/// [`ParquetSink::finish`] closes, syncs and renames onto the target. Dropped unfinished, or when
/// a write or the finish fails (a full disk), the temporary file is removed and the target left
/// as it was.
///
/// Decided before anything is written ([`check_target`], which `create` runs first):
/// - a target that exists and is not a regular file (`/dev/null`, `/dev/full`, a FIFO) is
///   written **in place** — renaming onto it would replace the device node;
/// - a symbolic link is followed (the file it points to is replaced, the link stays);
/// - a directory, a path ending in `/`, a missing folder, a folder under a regular file, or an
///   unwritable folder (read-only file system, no permission) is refused with the path and why.
pub struct ParquetSink {
    writer: Option<parquet::arrow::ArrowWriter<File>>,
    /// The temporary file, renamed onto `path` when finished; `None`: written in place.
    tmp: Option<PathBuf>,
    path: PathBuf,
    rows: u64,
}

/// Where a table file is written.
enum Target {
    /// A device or FIFO, written in place.
    InPlace(PathBuf),
    /// A regular file (or none yet), replaced by a finished temporary file made in `dir`.
    Replace { real: PathBuf, dir: PathBuf },
}

fn refuse(path: &Path, reason: impl Into<String>) -> TableError {
    TableError::Target {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Decides how `path` is written (see [`ParquetSink`]), without writing.
fn target(path: &Path) -> Result<Target, TableError> {
    use std::os::unix::ffi::OsStrExt;
    let raw = path.as_os_str().as_bytes();
    if raw.is_empty() {
        return Err(refuse(path, "the path is empty"));
    }
    let mut real = path.to_path_buf();
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) {
        if let Ok(p) = std::fs::canonicalize(path) {
            real = p;
        }
    }
    match std::fs::metadata(&real) {
        Ok(m) if m.is_dir() => return Err(refuse(path, "it is a folder, not a file")),
        Ok(m) if !m.is_file() => return Ok(Target::InPlace(real)),
        _ => {}
    }
    if crate::output_file::names_a_folder(path) || real.file_name().is_none() {
        return Err(refuse(path, "the path names a folder, not a file"));
    }
    let dir = match real.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) => d.to_path_buf(),
        None => PathBuf::from("."),
    };
    check_folder_exists(&dir).map_err(|m| refuse(path, m))?;
    Ok(Target::Replace { real, dir })
}

fn check_folder_exists(dir: &Path) -> Result<(), String> {
    if let Some(thing) = not_a_folder_on_the_way(dir) {
        return Err(not_a_folder(thing));
    }
    if !dir.is_dir() {
        return Err(format!("no folder {}", show(dir)));
    }
    Ok(())
}

/// The first existing path among `dir` and its ancestors that is not a folder (a file, a
/// device, a FIFO, a socket; a symbolic link counts as what it points to): nothing can be
/// made inside it, so it is refused before any run rather than failing every run.
fn not_a_folder_on_the_way(dir: &Path) -> Option<&Path> {
    dir.ancestors()
        .filter(|a| !a.as_os_str().is_empty())
        .find(|a| std::fs::metadata(a).is_ok_and(|m| !m.is_dir()))
}

/// The refusal of a path that is on the way to a folder but not one.
fn not_a_folder(thing: &Path) -> String {
    use std::os::unix::fs::FileTypeExt;
    let kind = match std::fs::metadata(thing).map(|m| m.file_type()) {
        Ok(t) if t.is_file() => "a file",
        Ok(t) if t.is_fifo() => "a FIFO",
        Ok(t) if t.is_socket() => "a socket",
        Ok(t) if t.is_char_device() || t.is_block_device() => "a device",
        _ => "not a folder",
    };
    if kind == "not a folder" {
        format!("{} is not a folder", show(thing))
    } else {
        format!("{} is {kind}, not a folder", show(thing))
    }
}

/// A new, exclusively created temporary file in `dir` named after `name`.
fn temp_file(dir: &Path, name: &std::ffi::OsStr) -> std::io::Result<(PathBuf, File)> {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    loop {
        let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let tmp = dir.join(format!(
            ".{}.{}.{k}.partial",
            name.to_string_lossy(),
            std::process::id()
        ));
        match File::options().write(true).create_new(true).open(&tmp) {
            Ok(f) => return Ok((tmp, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
}

/// Checks that a table can be written at `path` (see [`ParquetSink`]), before any run: nothing
/// is left behind (a writable folder is shown so by a temporary file made and removed at once;
/// a device is opened for writing).
pub fn check_target(path: &Path) -> Result<(), TableError> {
    match target(path)? {
        Target::InPlace(real) => crate::output_file::open_for_writing(&real)
            .map(drop)
            .map_err(|e| refuse(path, e.to_string())),
        Target::Replace { real, dir } => {
            let name = real.file_name().unwrap_or_default();
            let (tmp, _) = temp_file(&dir, name)
                .map_err(|e| refuse(path, format!("cannot write in folder {}: {e}", show(&dir))))?;
            let _ = std::fs::remove_file(&tmp);
            Ok(())
        }
    }
}

/// Checks that files can be written in folder `dir` (created by the writer if missing), before
/// any run, creating nothing: the nearest existing folder on the way must be writable (shown
/// by a temporary file made and removed at once), and nothing on the way a file.
pub fn check_folder(dir: &Path) -> Result<(), String> {
    if let Some(thing) = not_a_folder_on_the_way(dir) {
        return Err(not_a_folder(thing));
    }
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let existing = dir
        .ancestors()
        .find(|a| a.is_dir())
        .filter(|a| !a.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let (tmp, _) = temp_file(existing, std::ffi::OsStr::new("smqt-write-check"))
        .map_err(|e| format!("cannot write in folder {}: {e}", show(existing)))?;
    let _ = std::fs::remove_file(&tmp);
    Ok(())
}

impl ParquetSink {
    /// Starts `path` (Snappy-compressed columns); refusals (see the type's doc) come before
    /// anything is written.
    pub fn create(path: impl AsRef<Path>, schema: SchemaRef) -> Result<Self, TableError> {
        let given = path.as_ref();
        let (file, tmp, real) = match target(given)? {
            Target::InPlace(real) => {
                // a FIFO only when a process reads it (else refused at once, never a blocking
                // open); the Parquet writer needs only `Write`, so a stream works
                let (f, _) = crate::output_file::open_for_writing(&real)
                    .map_err(|e| refuse(given, e.to_string()))?;
                (f, None, real)
            }
            Target::Replace { real, dir } => {
                let name = real.file_name().unwrap_or_default().to_owned();
                let (tmp, f) = temp_file(&dir, &name).map_err(|e| {
                    refuse(given, format!("cannot write in folder {}: {e}", show(&dir)))
                })?;
                (f, Some(tmp), real)
            }
        };
        let props = parquet::file::properties::WriterProperties::builder()
            .set_compression(parquet::basic::Compression::SNAPPY)
            .build();
        let mut sink = Self {
            writer: None,
            tmp,
            path: real,
            rows: 0,
        };
        // on an error here, dropping `sink` removes the temporary file
        sink.writer = Some(parquet::arrow::ArrowWriter::try_new(
            file,
            schema,
            Some(props),
        )?);
        Ok(sink)
    }

    /// Appends a batch (flushed as its own row group, so that memory stays flat). On an error
    /// (a full disk) the sink is spent: its temporary file is removed when it is dropped.
    pub fn write(&mut self, batch: &RecordBatch) -> Result<(), TableError> {
        if let Some(w) = self.writer.as_mut() {
            let r = w.write(batch).and_then(|_| w.flush());
            if let Err(e) = r {
                return Err(self.io_error(e));
            }
            self.rows += batch.num_rows() as u64;
        }
        Ok(())
    }

    /// A Parquet error, as an I/O error with the path when it is one (ENOSPC, EIO).
    fn io_error(&self, e: parquet::errors::ParquetError) -> TableError {
        match e {
            parquet::errors::ParquetError::External(inner) => match inner
                .downcast::<std::io::Error>()
            {
                Ok(io) => TableError::Io {
                    path: self.path.clone(),
                    source: *io,
                },
                Err(other) => TableError::Parquet(parquet::errors::ParquetError::External(other)),
            },
            other => TableError::Parquet(other),
        }
    }

    /// True when the rows go to a temporary file renamed onto the target when finished (false:
    /// a device or FIFO written in place).
    pub fn replaces_atomically(&self) -> bool {
        self.tmp.is_some()
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Closes the file and renames it onto the target (a target written in place is only
    /// flushed); returns the rows written. On an error the temporary file is removed.
    pub fn finish(mut self) -> Result<u64, TableError> {
        let Some(w) = self.writer.take() else {
            return Ok(self.rows);
        };
        let r = self.close(w);
        if r.is_err() {
            if let Some(tmp) = &self.tmp {
                let _ = std::fs::remove_file(tmp);
            }
        }
        r.map(|_| self.rows)
    }

    fn close(&self, w: parquet::arrow::ArrowWriter<File>) -> Result<(), TableError> {
        let mut file = w.into_inner().map_err(|e| self.io_error(e))?;
        let io = |source| TableError::Io {
            path: self.path.clone(),
            source,
        };
        file.flush().map_err(io)?;
        let Some(tmp) = &self.tmp else {
            // a device or FIFO: nothing to sync (fsync of /dev/null is EINVAL) or rename
            return Ok(());
        };
        file.sync_all().map_err(io)?;
        std::fs::rename(tmp, &self.path).map_err(io)
    }
}

impl Drop for ParquetSink {
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            if let Some(tmp) = &self.tmp {
                let _ = std::fs::remove_file(tmp);
            }
        }
    }
}

/// Opens `path` for reading if it is a regular file. A Parquet table is read by position from
/// its end (the footer first), so a FIFO, device or socket is refused at once rather than read
/// into memory: a FIFO with no writer would block the open forever, one with a writer could
/// stream without end. The open is non-blocking (which changes nothing for a regular file) and
/// the kind is checked on the opened handle, so nothing can be swapped in between.
fn open_regular(path: &Path) -> std::io::Result<File> {
    let mut options = File::options();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path)?;
    let meta = file.metadata()?;
    if meta.is_dir() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "it is a folder, not a Parquet file",
        ));
    }
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "it is not a regular file (a FIFO, device or socket): a Parquet table is read by \
             position from its end, so give a file (save a stream to one first)",
        ));
    }
    Ok(file)
}

/// Writes `batches` to a Parquet file (atomically, see [`ParquetSink`]).
pub fn write_parquet(
    path: impl AsRef<Path>,
    schema: SchemaRef,
    batches: &[RecordBatch],
) -> Result<u64, TableError> {
    let mut sink = ParquetSink::create(path, schema)?;
    for b in batches {
        sink.write(b)?;
    }
    sink.finish()
}

/// Reads a Parquet file: its Arrow schema (with the metadata) and batches.
pub fn read_parquet(path: impl AsRef<Path>) -> Result<(SchemaRef, Vec<RecordBatch>), TableError> {
    let path = path.as_ref();
    let io = |source| TableError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = open_regular(path).map_err(io)?;
    let builder = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)?;
    let schema = builder.schema().clone();
    let batches = builder.build()?.collect::<Result<Vec<_>, _>>()?;
    Ok((schema, batches))
}
