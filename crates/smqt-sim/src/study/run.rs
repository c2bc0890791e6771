//! One run of a study: its scenario compiled, run by the one runner entry
//! ([`crate::runner::run_config`]), and summarised as a [`Row`]. A run that fails (an invalid
//! combination of values, a divergence, a plant or recorder error) is a row with its outcome and
//! message, never an error of the study.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use super::axis::AxisValue;
use super::metric::{self, MetricValue};
use super::spec::KeepLogs;
use crate::closed_loop::RunError;
use crate::mcap_log::McapRecorder;
use crate::record::{MemoryRecorder, NullRecorder, Recorder};
use crate::runner::{run_config, Outcome, RunOptions, RunResult};
use crate::scenario::Scenario;

/// How a run of a study ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunOutcome {
    /// The whole duration was simulated.
    Completed,
    /// The run stopped as diverged (NaN or runaway state, tip error or tilt past the bounds).
    Diverged,
    /// The scenario was invalid for this combination of values, or the plant, the controller
    /// or the recorder failed.
    Error,
    /// The study was stopped during the run (such rows are not written).
    Cancelled,
}

impl RunOutcome {
    /// `completed`, `diverged`, `error`, `cancelled`.
    pub fn as_str(self) -> &'static str {
        match self {
            RunOutcome::Completed => "completed",
            RunOutcome::Diverged => "diverged",
            RunOutcome::Error => "error",
            RunOutcome::Cancelled => "cancelled",
        }
    }
}

/// One row of the results table (see [`super::table`] for the columns).
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Run index.
    pub run: u64,
    /// Grid point index.
    pub grid_point: u64,
    /// Sample index at the grid point.
    pub sample: u64,
    /// One value per axis, in the study's axis order.
    pub axis_values: Vec<AxisValue>,
    /// The scenario seed of the run.
    pub seed: u64,
    /// How it ended.
    pub outcome: RunOutcome,
    /// Completed, and every pass criterion held.
    pub pass: bool,
    /// The kept metrics, in the study's order (`None` when the run did not complete).
    pub metrics: Vec<Option<MetricValue>>,
    /// Simulated time reached (s).
    pub simulated_time: f64,
    /// Wall-clock time of the run, compile included (s).
    pub wall_time: f64,
    /// Why it diverged or failed, or the failed criteria.
    pub message: Option<String>,
    /// The kept log.
    pub log_path: Option<String>,
    /// The run's log could not be written whole (an I/O error: a full disk, a folder made
    /// read-only); `message` says why. Not a column: `smqt sweep` exits 3 when any row has it.
    pub log_failed: bool,
}

impl Row {
    /// The row without its wall time (what two runs of the same study share bit for bit).
    pub fn deterministic_eq(&self, other: &Row) -> bool {
        let mut a = self.clone();
        a.wall_time = other.wall_time;
        a == *other
    }
}

/// What running one scenario needs besides it.
pub(crate) struct RunSetup<'a> {
    pub metrics: &'a [String],
    pub keep_logs: KeepLogs,
    pub log_path: PathBuf,
    pub stop: Option<Arc<AtomicBool>>,
}

/// The part of a row a run decides.
pub(crate) struct RunPart {
    pub outcome: RunOutcome,
    pub pass: bool,
    pub metrics: Vec<Option<MetricValue>>,
    pub simulated_time: f64,
    pub wall_time: f64,
    pub message: Option<String>,
    pub log_path: Option<String>,
    pub log_failed: bool,
}

/// Runs `scenario` (compiled here); `scenario` is `Err` when the study's values did not make a
/// valid scenario.
pub(crate) fn run_one(scenario: Result<Scenario, String>, setup: &RunSetup<'_>) -> RunPart {
    let start = Instant::now();
    let failed = |message: String, start: Instant| RunPart {
        outcome: RunOutcome::Error,
        pass: false,
        metrics: vec![None; setup.metrics.len()],
        simulated_time: 0.0,
        wall_time: start.elapsed().as_secs_f64(),
        message: Some(message),
        log_path: None,
        log_failed: false,
    };
    let scenario = match scenario {
        Ok(s) => s,
        Err(m) => return failed(m, start),
    };
    let compiled = match scenario.compile() {
        Ok(c) => c,
        Err(e) => return failed(format!("invalid scenario: {e}"), start),
    };
    let options = RunOptions {
        stop: setup.stop.clone(),
    };
    let log_path = setup.log_path.display().to_string();
    // The result, and whether a log was written (kept).
    let (result, kept): (Result<RunResult, RunError>, bool) = match setup.keep_logs {
        KeepLogs::None => (
            crate::with_run_config!(&compiled, N, c => run_config::<N>(c, &mut NullRecorder, &options),
                else Err(RunError::Build(crate::sizes::unsupported_message(compiled.quad_count())))),
            false,
        ),
        KeepLogs::All => match create_log(&setup.log_path) {
            Ok(mut rec) => (
                crate::with_run_config!(&compiled, N, c => run_config::<N>(c, &mut rec, &options),
                    else Err(RunError::Build(crate::sizes::unsupported_message(compiled.quad_count())))),
                true,
            ),
            Err(e) => (Err(RunError::Record(e)), false),
        },
        KeepLogs::Failing => {
            // The frames are held until the run's fate is known, then written only if it failed.
            let mut mem = MemoryRecorder::new();
            let r = crate::with_run_config!(&compiled, N, c => run_config::<N>(c, &mut mem, &options),
                else Err(RunError::Build(crate::sizes::unsupported_message(compiled.quad_count()))));
            let failing = match &r {
                Ok(res) => {
                    res.outcome == Outcome::Completed
                        && !res.pass_failures.as_ref().is_none_or(|f| f.is_empty())
                }
                Err(_) => true,
            };
            let cancelled = matches!(&r, Ok(res) if res.outcome == Outcome::Cancelled);
            if failing && !cancelled && mem.info.is_some() {
                match replay(&mem, &setup.log_path) {
                    Ok(()) => (r, true),
                    Err(e) => (r.and(Err(RunError::Record(e))), false),
                }
            } else {
                (r, false)
            }
        }
    };
    let wall_time = start.elapsed().as_secs_f64();
    let log_path = kept.then_some(log_path);
    match result {
        Ok(res) => {
            let outcome = match res.outcome {
                Outcome::Completed => RunOutcome::Completed,
                Outcome::Cancelled => RunOutcome::Cancelled,
            };
            let failures = res.pass_failures.clone().unwrap_or_default();
            RunPart {
                outcome,
                pass: outcome == RunOutcome::Completed && failures.is_empty(),
                metrics: setup
                    .metrics
                    .iter()
                    .map(|m| metric::value(&res.metrics, m))
                    .collect(),
                simulated_time: res.simulated_time,
                wall_time,
                message: (!failures.is_empty()).then(|| failures.join("; ")),
                log_path,
                log_failed: false,
            }
        }
        Err(e) => {
            let (outcome, simulated_time) = match &e {
                RunError::Diverged { time, .. } => (RunOutcome::Diverged, *time),
                _ => (RunOutcome::Error, 0.0),
            };
            // a recorder error is about the log file: say which, and what is left of it
            let log_failed = matches!(e, RunError::Record(_));
            let message = if log_failed {
                let left = if kept {
                    " (the file holds what was written before the failure, without its \
                     summary; `smqt recover` finishes it)"
                } else {
                    ""
                };
                format!(
                    "writing the log {}: {e}{left}",
                    crate::show_path::show(&setup.log_path)
                )
            } else {
                e.to_string()
            };
            RunPart {
                outcome,
                pass: false,
                metrics: vec![None; setup.metrics.len()],
                simulated_time,
                wall_time,
                message: Some(message),
                log_path,
                log_failed,
            }
        }
    }
}

fn create_log(path: &std::path::Path) -> Result<McapRecorder, crate::record::RecordError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    McapRecorder::create(path)
}

/// Writes a held run (info, frames in order, notes at their times) as an MCAP log.
fn replay(mem: &MemoryRecorder, path: &std::path::Path) -> Result<(), crate::record::RecordError> {
    let mut rec = create_log(path)?;
    if let Some(info) = &mem.info {
        rec.begin(info)?;
    }
    let mut notes = mem.notes.iter().peekable();
    for f in &mem.frames {
        while let Some(n) = notes.next_if(|n| n.t <= f.t) {
            rec.note(n.t, n.level, &n.message)?;
        }
        rec.record(f)?;
    }
    for n in notes {
        rec.note(n.t, n.level, &n.message)?;
    }
    rec.finish()
}
