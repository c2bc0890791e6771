//! `smqt run`: a scenario run to an MCAP log (atomically, also after a signal), with a
//! progress bar, the summary table or `--json`, and the exit code of its outcome.

use smqt_core::shown::{fixed, Num};
use std::path::{Path, PathBuf};

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::sync::Arc;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use smqt_sim::mcap_log::McapRecorder;
use smqt_sim::record::{Frame, RecordError, Recorder, Tee, Unfinished};
use smqt_sim::runner;
use smqt_sim::scenario::Scenario;
use smqt_sim::summary::SummaryAccumulator;

use crate::failure::Failure;
use crate::input;
use crate::log_summary::{self as summary, Summary, SUMMARY_METADATA};
use crate::output::{self, Output};
use crate::signals::{self, StopSignals};

/// What `smqt run` was asked to do.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Scenario file.
    pub scenario: Option<PathBuf>,
    /// Built-in scenario name.
    pub builtin: Option<String>,
    /// Log path.
    pub output: Option<PathBuf>,
    /// No log.
    pub no_log: bool,
    /// Duration override (s).
    pub duration: Option<f64>,
    /// Seed override.
    pub seed: Option<u64>,
    /// JSON summary.
    pub json: bool,
}

/// The live half of the runner's output (beside the log): the streaming summary and the
/// progress bar; no frame is kept.
struct Live {
    summary: SummaryAccumulator,
    progress: Progress,
}

impl Recorder for Live {
    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        self.progress.update(frame.t);
        self.summary.push(frame);
        Ok(())
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        self.progress.done();
        Ok(())
    }
}

/// A progress bar on stderr, shown only when stderr is a terminal, not `--quiet`, and the run
/// has lasted more than about a second.
struct Progress {
    enabled: bool,
    duration: f64,
    start: Instant,
    bar: Option<ProgressBar>,
}

impl Progress {
    fn new(enabled: bool, duration: f64) -> Self {
        Self {
            enabled: enabled && std::io::stderr().is_terminal(),
            duration,
            start: Instant::now(),
            bar: None,
        }
    }
    fn update(&mut self, t: f64) {
        if !self.enabled {
            return;
        }
        if self.bar.is_none() && self.start.elapsed() > Duration::from_millis(1000) {
            let bar = ProgressBar::with_draw_target(
                Some((self.duration * 1000.0).round() as u64),
                ProgressDrawTarget::stderr(),
            )
            .with_elapsed(self.start.elapsed());
            if let Ok(style) = ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {wide_bar} {msg} (eta {eta})",
            ) {
                bar.set_style(style);
            }
            self.bar = Some(bar);
        }
        if let Some(b) = &self.bar {
            b.set_position((t * 1000.0).round() as u64);
            b.set_message(format!(
                "{} / {} s simulated",
                fixed(t, 1),
                fixed(self.duration, 1)
            ));
        }
    }
    fn done(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

/// Loads the scenario to run (file or built-in) with the command line's overrides applied.
fn scenario_to_run(opts: &RunOptions) -> Result<Scenario, Failure> {
    let mut s = input::scenario_from(opts.scenario.as_deref(), opts.builtin.as_deref())?;
    if let Some(d) = opts.duration {
        s.duration = input::check_duration(d)?;
    }
    if let Some(seed) = opts.seed {
        s.seed = seed;
    }
    s.validate().map_err(|e| Failure::input(format!("{e}")))?;
    Ok(s)
}

/// The cause of a recorder error: the OS's words for an I/O error (`no space left on device
/// (os error 28)`), else the recorder's message.
fn record_cause(e: &RecordError) -> String {
    match e {
        RecordError::Io(io) => output::cause(io),
        other => other.to_string(),
    }
}

/// The log of a run being written: its [`Output`] (temporary file, final name) and the
/// recorder writing the temporary file.
struct Log {
    output: Output,
    recorder: McapRecorder,
}

/// Prepares the log at `path` (folders, temporary file beside it) and starts the recorder, so
/// that an unwritable path fails before the run (exit 2) and no existing file is touched.
fn create_log(path: &Path) -> Result<Log, Failure> {
    let output = Output::prepare(path, "log")?;
    let recorder = McapRecorder::create(output.write_path()).map_err(|e| {
        let message = format!(
            "cannot create the log {}: {}",
            smqt_sim::show_path::show(path),
            record_cause(&e)
        );
        // a full disk is a failure of the run's output (exit 3, as when it fills later and as
        // `recover`, `plot` and `sweep` say), not bad input
        let full = matches!(&e, RecordError::Io(io) if io.kind() == std::io::ErrorKind::StorageFull
            || io.kind() == std::io::ErrorKind::QuotaExceeded);
        if full {
            Failure::run(message)
        } else {
            Failure::input(message)
        }
    })?;
    Ok(Log { output, recorder })
}

/// Adds the summary to the log, finishes it and renames it into place; on failure the
/// temporary file is removed and the error names the cause.
fn finish_log(log: Log, summary: &Summary) -> Result<(), String> {
    let Log {
        output,
        mut recorder,
    } = log;
    let mut md = BTreeMap::new();
    md.insert(
        "json".to_owned(),
        serde_json::to_string(summary).unwrap_or_default(),
    );
    let written = recorder
        .add_metadata(SUMMARY_METADATA, md)
        .and_then(|_| recorder.finish());
    drop(recorder);
    match written {
        Ok(()) => output.commit().map_err(|f| f.message),
        Err(e) => Err(record_cause(&e)),
    }
}

/// The log path of a run: `-o`, else [`output::default_log_name`] of the scenario's name (with a
/// note when the name had to be changed).
fn log_path(opts: &RunOptions, scenario: &Scenario, quiet: bool) -> Option<PathBuf> {
    if opts.no_log {
        return None;
    }
    if let Some(p) = &opts.output {
        return Some(p.clone());
    }
    let p = output::default_log_name(&scenario.name);
    if !quiet && p.as_os_str() != std::ffi::OsString::from(format!("{}.mcap", scenario.name)) {
        output::print_stderr(&format!(
            "note: the log is named {} (the scenario name {:?} is not a plain file name)",
            smqt_sim::show_path::show(&p),
            scenario.name
        ));
    }
    Some(p)
}

/// `smqt run`.
///
/// The log goes to a temporary file beside its target and is renamed into place when finished
/// ([`crate::output`]): also after SIGINT, SIGTERM or SIGHUP ([`crate::signals`]; exit
/// 128 + signal) and after a diverged run (exit 3). A run refused before its first frame
/// (invalid scenario, controller that cannot be built) and a failed write (full disk) leave no
/// file under the log's name, and an existing log there untouched.
pub fn run(opts: &RunOptions, quiet: bool) -> Result<u8, Failure> {
    let scenario = scenario_to_run(opts)?;
    let log_path = log_path(opts, &scenario, quiet);
    let mut log = match &log_path {
        Some(p) => Some(create_log(p)?),
        None => None,
    };
    let signals = StopSignals::install();
    // the log (if any) first, then the live summary; the log's `finish` is deferred: the
    // summary is added to it first, and `McapRecorder`'s `Drop` finishes it on any other path
    let mut rec = Tee(
        Unfinished(log.as_mut().map(|l| &mut l.recorder)),
        Live {
            summary: SummaryAccumulator::new(Some(&scenario), &scenario.name),
            progress: Progress::new(!quiet, scenario.duration),
        },
    );
    let started = Instant::now();
    let result = runner::run_scenario(
        &scenario,
        &mut rec,
        &runner::RunOptions {
            stop: Some(Arc::clone(&signals.stop)),
        },
    );
    rec.1.progress.done();
    let wall = started.elapsed().as_secs_f64();
    let acc = rec.1.summary;
    let mut summary = acc.summary();
    let sim_t = acc.last_time();
    let frames = acc.frames();
    let signal = signals.received();
    let mut cancelled = false;
    let (code, outcome, problem) = match &result {
        Ok(r) => {
            summary.wall_time = Some(r.wall_time.as_secs_f64());
            summary.real_time_factor = Some(runner::real_time_factor(r));
            match r.outcome {
                runner::Outcome::Completed => {
                    let outcome = smqt_sim::metrics::completed_outcome(
                        summary.infeasible_ticks as u64,
                        summary.ticks as u64,
                    );
                    // the rule `smqt summary` applies to the log (one function)
                    let code =
                        smqt_sim::metrics::outcome_exit_code(Some(&outcome), summary.passed());
                    (code, outcome, None)
                }
                runner::Outcome::Cancelled => {
                    cancelled = true;
                    (
                        signals::exit_code(signal),
                        format!(
                            "interrupted at t = {} s of {} s",
                            fixed(r.simulated_time, 2),
                            Num(scenario.duration)
                        ),
                        Some(format!(
                            "interrupted by {} at t = {} s of {} s",
                            signals::name(signal),
                            fixed(r.simulated_time, 2),
                            Num(scenario.duration)
                        )),
                    )
                }
            }
        }
        Err(e) => {
            summary.wall_time = Some(wall);
            summary.real_time_factor = Some(sim_t / wall.max(1e-12));
            let code = match e {
                runner::RunError::Scenario(_) => 2,
                _ => 3,
            };
            (code, format!("{e}"), Some(format!("{e}")))
        }
    };
    summary.outcome = Some(outcome);

    // the summary goes into the log, then the log is finished and renamed into place (also
    // after a failed run, unless it failed before its first frame or failed writing the log)
    let mut log_note = String::new();
    let mut log_failure = None;
    if let (Some(l), Some(p)) = (log.take(), &log_path) {
        let write_failed = match &result {
            Err(runner::RunError::Record(e)) => Some(record_cause(e)),
            _ => None,
        };
        let refused_at_start = result.is_err() && frames == 0;
        let in_place = !l.output.is_replaced_atomically();
        let kept_note = if in_place {
            String::new()
        } else {
            format!(
                "; nothing was written under that name{}",
                if p.exists() {
                    " (the existing file is left as it was)"
                } else {
                    ""
                }
            )
        };
        if let Some(cause) = write_failed {
            drop(l); // removes the temporary file
            log_failure = Some(format!(
                "writing the log {} failed: {cause}{kept_note}",
                smqt_sim::show_path::show(p)
            ));
        } else if refused_at_start {
            drop(l);
            log_note = format!("none: the run stopped before its first frame{kept_note}");
        } else {
            match finish_log(l, &summary) {
                Ok(()) => {
                    let size = std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
                    log_note = format!(
                        "{} ({:.2} MiB, {frames} frames)",
                        smqt_sim::show_path::show(p),
                        size as f64 / 1048576.0,
                    );
                }
                Err(cause) => {
                    log_failure = Some(format!(
                        "writing the log {} failed: {cause}{kept_note}",
                        smqt_sim::show_path::show(p)
                    ));
                }
            }
        }
    }

    if opts.json {
        let text =
            serde_json::to_string_pretty(&summary).map_err(|e| Failure::run(e.to_string()))?;
        output::print_stdout(&format!("{text}\n"));
    } else if !quiet {
        let extra = if log_note.is_empty() {
            Vec::new()
        } else {
            vec![("log".to_owned(), log_note.clone())]
        };
        output::print_stdout(&summary::table(&summary, &extra));
    }
    if let Some(f) = log_failure {
        if let Some(p) = &problem {
            output::print_stderr(&format!("error: {p}"));
        }
        return Err(Failure::run(f));
    }
    match problem {
        Some(p) => {
            let tail = if log_note.is_empty() || result.is_err() && frames == 0 {
                String::new()
            } else {
                format!("; the log {log_note} is finished and readable up to the stop")
            };
            output::print_stderr(&format!(
                "{}: {p}{tail}",
                if cancelled { "stopped" } else { "error" }
            ));
            Ok(code)
        }
        None => {
            if code == 1 && !opts.json && quiet {
                output::print_stderr("error: the scenario's pass criteria failed");
            }
            Ok(code)
        }
    }
}
