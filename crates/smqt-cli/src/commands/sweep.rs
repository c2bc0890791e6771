//! `smqt sweep STUDY.toml -o results.parquet`: every run of a study on all cores (or
//! `--workers N`), a progress bar with runs/s and ETA, rows streamed to a Parquet file in
//! batches and the file renamed into place when complete — also on Ctrl-C (SIGINT, SIGTERM,
//! SIGHUP), when it holds the finished rows and the exit code is 128 + the signal.
//! `--check` checks the study and compiles every run's scenario without running any.
//!
//! Every place a sweep writes is checked before the first run (exit 2, the path named): the
//! results file (`-o`: not a folder, its folder present and writable; a device such as
//! `/dev/null` is written in place, never replaced) and, when logs are kept, the log folder.
//! `--check` checks them too when given, creating nothing. A write that fails during the runs
//! (a full disk) exits 3, the temporary file removed and the target as it was.

use std::path::PathBuf;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use smqt_sim::study::{self, KeepLogs, ParquetSink, RunAllOptions, Study, TableError};

use crate::failure::Failure;
use crate::signals::{self, StopSignals};

/// What `smqt sweep` was asked.
#[derive(Debug)]
pub struct SweepOptions {
    /// The study file.
    pub study: PathBuf,
    /// The Parquet file to write (required unless `check`).
    pub output: Option<PathBuf>,
    /// Worker threads (default: all cores).
    pub workers: Option<usize>,
    /// Check only.
    pub check: bool,
    /// Override `[study] keep_logs`.
    pub keep_logs: Option<String>,
    /// Override `[study] log_dir` (relative to the current folder).
    pub log_dir: Option<PathBuf>,
}

/// Runs `smqt sweep`; returns the exit code.
pub fn sweep(o: &SweepOptions, quiet: bool) -> Result<u8, Failure> {
    let mut study = Study::from_path(&o.study).map_err(|e| Failure::input(e.to_string()))?;
    if let Some(k) = &o.keep_logs {
        study.set_keep_logs(match k.as_str() {
            "none" => KeepLogs::None,
            "failing" => KeepLogs::Failing,
            "all" => KeepLogs::All,
            other => {
                return Err(Failure::input(format!(
                    "--keep-logs {other}: expected none, failing or all"
                )))
            }
        });
    }
    if let Some(d) = &o.log_dir {
        study.set_log_dir(d.clone());
    }
    if o.workers == Some(0) {
        return Err(Failure::input("--workers must be ≥ 1"));
    }
    let axes: Vec<&str> = study.axes().iter().map(|a| a.key.as_str()).collect();
    let log_dir_ok = || {
        study
            .check_log_dir()
            .map_err(|e| Failure::input(e.to_string()))
    };
    if o.check {
        if let Some(output) = &o.output {
            study::check_target(output).map_err(|e| Failure::input(e.to_string()))?;
        }
        log_dir_ok()?;
        study
            .check_all()
            .map_err(|e| Failure::input(e.to_string()))?;
        if !quiet {
            crate::print::println(&format!(
                "{}: valid, {} runs (axes: {}; {} sample(s) per grid point)",
                smqt_sim::show_path::show(&o.study),
                study.len(),
                if axes.is_empty() {
                    "none".to_owned()
                } else {
                    axes.join(", ")
                },
                study.samples()
            ));
        }
        return Ok(0);
    }
    let output = o
        .output
        .as_deref()
        .ok_or_else(|| Failure::input("give the results file: -o RESULTS.parquet"))?;
    // every output place before the first run
    let mut sink =
        ParquetSink::create(output, study.schema()).map_err(|e| Failure::input(e.to_string()))?;
    log_dir_ok()?;
    let write_failed = |e: TableError, atomic: bool| {
        let cause = match &e {
            TableError::Io { source, .. } => source.to_string(),
            other => other.to_string(),
        };
        Failure::run(format!(
            "writing the results {} failed: {cause}{}",
            smqt_sim::show_path::show(output),
            if atomic {
                " (its temporary file was removed; the file under that name is as it was)"
            } else {
                ""
            }
        ))
    };
    let atomic = sink.replaces_atomically();

    let signals = StopSignals::install();
    let options = RunAllOptions {
        workers: o.workers,
        stop: Some(signals.stop.clone()),
        batch_rows: None,
    };
    let total = study.len() as u64;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
        if let Ok(style) = ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} runs, {per_sec}, eta {eta} {msg}",
        ) {
            b.set_style(style);
        }
        b.enable_steady_tick(Duration::from_millis(200));
        b
    };
    if !quiet {
        crate::print::eprintln(&format!(
            "{}: {} runs on {} worker(s) -> {}",
            smqt_sim::show_path::text(study.name()),
            total,
            options.worker_count(),
            smqt_sim::show_path::show(output)
        ));
    }
    let ran = study.run_into(&mut sink, &options, |p| {
        bar.set_position(p.done as u64);
        if p.failed > 0 {
            bar.set_message(format!("({} not passed)", p.failed));
        }
    });
    bar.finish_and_clear();
    let summary = ran.map_err(|e| write_failed(e, atomic))?;
    sink.finish().map_err(|e| write_failed(e, atomic))?;
    let secs = summary.elapsed.as_secs_f64().max(1e-9);
    if !quiet {
        crate::print::println(&format!(
            "{} rows -> {} ({} passed, {} diverged or failed) in {:.1} s ({:.2} runs/s)",
            summary.rows,
            smqt_sim::show_path::show(output),
            summary.passed,
            summary.not_completed,
            secs,
            summary.rows as f64 / secs
        ));
    }
    if summary.stopped {
        let signal = signals.received();
        crate::print::eprintln(&format!(
            "stopped by {}: {} of {} runs in the table",
            signals::name(signal),
            summary.rows,
            total
        ));
        return Ok(signals::exit_code(signal));
    }
    if summary.log_failed > 0 {
        // the table is whole, but logs asked for are not: a run failure (exit 3), not a result
        crate::print::eprintln(&format!(
            "error: {} of {} runs could not write their logs (a full disk, an unwritable folder); \
             each such row's message says why",
            summary.log_failed, summary.rows
        ));
        return Ok(3);
    }
    Ok(0)
}
