//! Running many runs of a study at once: a pool of worker threads, each taking the next run
//! index from a shared counter and running it alone (every run is single-threaded), and the
//! caller's thread receiving the rows and handing them on **in index order**. At most one row
//! per worker waits out of order, so memory stays flat in the number of runs; the runs of a whole
//! study are enumerated by position (`0..len`), never collected into a list.
//!
//! **Stopped early** (the stop flag): the rows handed on are always a contiguous prefix of the
//! runs asked for, in order — a row that finished after a gap (a run cancelled in progress) is
//! dropped with the gap, so that row `k` of a stopped study's table is always run `k`.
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
    /// Rows whose log could not be written whole ([`Row::log_failed`]).
    pub log_failed: usize,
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
        on_row: impl FnMut(Row),
    ) -> bool {
        self.run_positions(
            indices.len(),
            &|pos| indices.get(pos).copied(),
            options,
            on_row,
        )
    }

    /// [`Study::run_each`] of positions `0..count`, position `pos` being run `index_of(pos)`.
    fn run_positions(
        &self,
        count: usize,
        index_of: &(dyn Fn(usize) -> Option<usize> + Sync),
        options: &RunAllOptions,
        mut on_row: impl FnMut(Row),
    ) -> bool {
        let stop = options.stop.clone();
        let stopped = || stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed));
        let workers = options.worker_count().min(count.max(1));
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
                    if pos >= count {
                        break;
                    }
                    let Some(index) = index_of(pos) else {
                        break;
                    };
                    let row = self.run_with_stop(index, stop.clone());
                    if tx.send((pos, row)).is_err() {
                        break;
                    }
                });
            }
            drop(tx);
            let mut order = InOrder::default();
            for (pos, row) in rx {
                order.push(pos, row, &mut on_row);
            }
            // what is still waiting lies beyond a gap (a run never sent or cancelled): dropped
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
        self.run_batched_positions(self.len(), &|p| Some(p), options, progress, |b| {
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
        let summary = self.run_into(&mut sink, options, progress)?;
        sink.finish()?;
        Ok(summary)
    }

    /// Runs every index into `sink` (created beforehand, e.g. so that an unwritable target is
    /// refused before the first run); the caller finishes it.
    pub fn run_into(
        &self,
        sink: &mut ParquetSink,
        options: &RunAllOptions,
        progress: impl FnMut(&Progress),
    ) -> Result<RunAllSummary, TableError> {
        self.run_batched_positions(self.len(), &|p| Some(p), options, progress, |b| {
            sink.write(&b)
        })
    }

    /// Runs `indices`, handing record batches of `batch_rows` rows to `sink` in order.
    pub fn run_batched(
        &self,
        indices: &[usize],
        options: &RunAllOptions,
        progress: impl FnMut(&Progress),
        sink: impl FnMut(RecordBatch) -> Result<(), TableError>,
    ) -> Result<RunAllSummary, TableError> {
        let index_of = |pos: usize| indices.get(pos).copied();
        self.run_batched_positions(indices.len(), &index_of, options, progress, sink)
    }

    fn run_batched_positions(
        &self,
        count: usize,
        index_of: &(dyn Fn(usize) -> Option<usize> + Sync),
        options: &RunAllOptions,
        mut progress: impl FnMut(&Progress),
        mut sink: impl FnMut(RecordBatch) -> Result<(), TableError>,
    ) -> Result<RunAllSummary, TableError> {
        let start = Instant::now();
        let batch_rows = options.batch_rows.unwrap_or(self.batch_rows).max(1);
        let mut rows: Vec<Row> = Vec::with_capacity(batch_rows.min(count).min(4096));
        let mut failure: Option<TableError> = None;
        let mut s = RunAllSummary {
            rows: 0,
            passed: 0,
            not_completed: 0,
            log_failed: 0,
            stopped: false,
            elapsed: Duration::ZERO,
        };
        let stopped = self.run_positions(count, index_of, options, |row| {
            s.rows += 1;
            s.passed += usize::from(row.pass);
            s.not_completed += usize::from(row.outcome != RunOutcome::Completed);
            s.log_failed += usize::from(row.log_failed);
            rows.push(row);
            progress(&Progress {
                done: s.rows,
                total: count,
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

/// Rows arriving by position, in any order, handed on in position order: a row waits until
/// every earlier position has arrived. A cancelled row is a gap: nothing after it is handed on
/// (see the module doc), so the rows handed on are always positions `0..k`.
#[derive(Default)]
struct InOrder {
    waiting: BTreeMap<usize, Row>,
    want: usize,
    gap: bool,
}

impl InOrder {
    fn push(&mut self, pos: usize, row: Row, on_row: &mut impl FnMut(Row)) {
        if self.gap {
            return;
        }
        self.waiting.insert(pos, row);
        while let Some(row) = self.waiting.remove(&self.want) {
            if row.outcome == RunOutcome::Cancelled {
                self.gap = true;
                self.waiting.clear();
                return;
            }
            on_row(row);
            self.want += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(run: u64, outcome: RunOutcome) -> Row {
        Row {
            run,
            grid_point: run,
            sample: 0,
            axis_values: vec![],
            seed: 0,
            outcome,
            pass: true,
            metrics: vec![],
            simulated_time: 0.0,
            wall_time: 0.0,
            message: None,
            log_path: None,
            log_failed: false,
        }
    }

    /// Issue #24: a Ctrl-C left row 1059 holding run 1060 (the rows finished beyond a cancelled
    /// run were written after the gap). The rows handed on are a contiguous prefix, in order.
    #[test]
    fn rows_beyond_a_gap_are_not_handed_on() {
        use RunOutcome::{Cancelled, Completed};
        let mut got = Vec::new();
        let mut on_row = |r: Row| got.push(r.run);
        let mut order = InOrder::default();
        // two workers: 0 and 2 finish, 1 is cancelled in progress, 3 finished after it
        order.push(2, row(2, Completed), &mut on_row);
        order.push(0, row(0, Completed), &mut on_row);
        order.push(3, row(3, Completed), &mut on_row);
        order.push(1, row(1, Cancelled), &mut on_row);
        order.push(4, row(4, Completed), &mut on_row);
        assert_eq!(got, vec![0]);
        // without a gap everything comes, in order
        let mut got = Vec::new();
        let mut on_row = |r: Row| got.push(r.run);
        let mut order = InOrder::default();
        for p in [3usize, 1, 0, 2, 5, 4] {
            order.push(p, row(p as u64, Completed), &mut on_row);
        }
        assert_eq!(got, vec![0, 1, 2, 3, 4, 5]);
    }
}
