//! Running many runs of a study at once: a pool of worker threads, each taking the next run
//! index from a shared counter and running it alone (every run is single-threaded), and the
//! caller's thread receiving the rows and handing them on **in index order**. At most one row
//! per worker waits out of order, so memory stays flat in the number of runs.
//!
//! The table does not depend on the number of workers: a row is a function of the study and its
//! index (see the module doc of [`super`]), the wall time aside.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use arrow_array::RecordBatch;

use super::run::{Row, RunOutcome};
use super::table::{ParquetSink, TableError};
use super::Study;

/// How to run a batch of runs.
#[derive(Clone, Debug, Default)]
pub struct RunAllOptions {
    /// Worker threads (default: every core, `std::thread::available_parallelism`).
    pub workers: Option<usize>,
    /// Raised by the caller (e.g. on Ctrl-C): no new run starts, the runs in progress stop
    /// cancelled and are not written; the finished rows are.
    pub stop: Option<Arc<AtomicBool>>,
    /// Rows per record batch (default: the study's `batch_rows`).
    pub batch_rows: Option<usize>,
}

impl RunAllOptions {
    /// The number of workers in effect.
    pub fn worker_count(&self) -> usize {
        self.workers
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .max(1)
    }
}

/// Where a batch of runs is, after each row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Rows finished.
    pub done: usize,
    /// Rows asked for.
    pub total: usize,
    /// Finished rows that did not pass.
    pub failed: usize,
    /// Since the start.
    pub elapsed: Duration,
}

/// What a batch of runs did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunAllSummary {
    /// Rows written.
    pub rows: usize,
    /// Rows that passed.
    pub passed: usize,
    /// Rows whose run did not complete (diverged or error).
    pub not_completed: usize,
    /// True when the stop flag ended it early.
    pub stopped: bool,
    /// Wall-clock time.
    pub elapsed: Duration,
}

impl Study {
    /// Runs `indices` on `options.worker_count()` threads and calls `on_row` with each finished
    /// row, in the order of `indices` (cancelled runs are left out). Returns true when the stop
    /// flag ended it early.
    pub fn run_each(
        &self,
        indices: &[usize],
        options: &RunAllOptions,
        mut on_row: impl FnMut(Row),
    ) -> bool {
        let stop = options.stop.clone();
        let stopped = || stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed));
        let workers = options.worker_count().min(indices.len().max(1));
        let next = AtomicUsize::new(0);
        let (tx, rx) = mpsc::channel::<(usize, Row)>();
        std::thread::scope(|scope| {
            for _ in 0..workers {
                let tx = tx.clone();
                let next = &next;
                let stop = options.stop.clone();
                let stopped = &stopped;
                scope.spawn(move || loop {
                    if stopped() {
                        break;
                    }
                    let pos = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&index) = indices.get(pos) else {
                        break;
                    };
                    let row = self.run_with_stop(index, stop.clone());
                    if tx.send((pos, row)).is_err() {
                        break;
                    }
                });
            }
            drop(tx);
            // Hand rows on in order; at most one per worker waits here.
            let mut waiting = BTreeMap::new();
            let mut want = 0usize;
            for (pos, row) in rx {
                waiting.insert(pos, row);
                while let Some(row) = waiting.remove(&want) {
                    if row.outcome != RunOutcome::Cancelled {
                        on_row(row);
                    }
                    want += 1;
                }
            }
            // Stopped: what finished beyond a gap, still in order.
            for (_, row) in waiting {
                if row.outcome != RunOutcome::Cancelled {
                    on_row(row);
                }
            }
        });
        stopped()
    }

    /// Runs every index into record batches of `batch_rows` rows (the whole table in memory;
    /// see [`Study::run_to_parquet`] for a file).
    pub fn run_all(
        &self,
        options: &RunAllOptions,
        progress: impl FnMut(&Progress),
    ) -> Result<Vec<RecordBatch>, TableError> {
        let mut batches = Vec::new();
        let indices: Vec<usize> = (0..self.len()).collect();
        self.run_batched(&indices, options, progress, |b| {
            batches.push(b);
            Ok(())
        })?;
        Ok(batches)
    }

    /// Runs every index and writes the rows to a Parquet file at `path`, `batch_rows` rows per
    /// row group, atomically (a temporary file renamed when finished — also when the stop flag
    /// ends the study early: the file then holds the finished rows). `progress` is called after
    /// each row.
    pub fn run_to_parquet(
        &self,
        path: impl AsRef<Path>,
        options: &RunAllOptions,
        progress: impl FnMut(&Progress),
    ) -> Result<RunAllSummary, TableError> {
        let mut sink = ParquetSink::create(path, self.schema())?;
        let indices: Vec<usize> = (0..self.len()).collect();
        let summary = self.run_batched(&indices, options, progress, |b| sink.write(&b))?;
        sink.finish()?;
        Ok(summary)
    }

    /// Runs `indices`, handing record batches of `batch_rows` rows to `sink` in order.
    pub fn run_batched(
        &self,
        indices: &[usize],
        options: &RunAllOptions,
        mut progress: impl FnMut(&Progress),
        mut sink: impl FnMut(RecordBatch) -> Result<(), TableError>,
    ) -> Result<RunAllSummary, TableError> {
        let start = Instant::now();
        let batch_rows = options.batch_rows.unwrap_or(self.batch_rows).max(1);
        let mut rows: Vec<Row> = Vec::with_capacity(batch_rows.min(indices.len()));
        let mut failure: Option<TableError> = None;
        let mut s = RunAllSummary {
            rows: 0,
            passed: 0,
            not_completed: 0,
            stopped: false,
            elapsed: Duration::ZERO,
        };
        let stopped = self.run_each(indices, options, |row| {
            s.rows += 1;
            s.passed += usize::from(row.pass);
            s.not_completed += usize::from(row.outcome != RunOutcome::Completed);
            rows.push(row);
            progress(&Progress {
                done: s.rows,
                total: indices.len(),
                failed: s.rows - s.passed,
                elapsed: start.elapsed(),
            });
            if rows.len() >= batch_rows && failure.is_none() {
                let r = self.batch(&rows).and_then(&mut sink);
                rows.clear();
                if let Err(e) = r {
                    failure = Some(e);
                    if let Some(stop) = &options.stop {
                        stop.store(true, Ordering::Relaxed);
                    }
                }
            }
        });
        if let Some(e) = failure {
            return Err(e);
        }
        if !rows.is_empty() {
            sink(self.batch(&rows)?)?;
        }
        s.stopped = stopped;
        s.elapsed = start.elapsed();
        Ok(s)
    }
}
