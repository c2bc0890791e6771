//! A whole run: a scenario is compiled once ([`Scenario::compile`] → a [`RunConfig`] for its
//! number of quadrotors, dispatched by [`crate::with_run_config!`]), and its [`ClosedLoop`] is
//! stepped with the scenario's own controller, one control period per
//! [`ClosedLoop::step`], until the duration is simulated or the stop flag is raised.
//!
//! What one period does (tool tick, attitude ticks, divergence bounds, frame, physics steps) is
//! [`crate::closed_loop`]'s business; the runner owns the recorder's life: [`Recorder::begin`]
//! with the run info before the first period, a warning note when cancelled, an error note when
//! a period fails (the loop stops with [`RunError::Diverged`], never a panic, when the plant
//! reports a NaN or runaway state or the tip error / tool tilt pass the scenario's bounds), and
//! [`Recorder::finish`] in every case.
//!
//! **Determinism.** Everything but the solve-time field and the wall time is a function of the
//! scenario and its seed (see [`crate::closed_loop`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use smqt_core::Real;

pub use crate::closed_loop::RunError;
use crate::closed_loop::{ClosedLoop, ToolCommand};
use crate::metrics::Metrics;
use crate::plant::Excursion;
use crate::record::{Frame, NoteLevel, Recorder};
use crate::scenario::{RunConfig, Scenario};

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The whole duration was simulated.
    Completed,
    /// The stop flag was raised.
    Cancelled,
}

/// What a run returns.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// How it ended.
    pub outcome: Outcome,
    /// Simulated time reached (s).
    pub simulated_time: f64,
    /// Wall-clock time of the loop.
    pub wall_time: Duration,
    /// Tool ticks run.
    pub tool_ticks: u64,
    /// Metrics of the recorded frames with `t ≥ pass.after` (0 without pass criteria).
    pub metrics: Metrics,
    /// Failed pass criteria (`None` without criteria; empty = passed).
    pub pass_failures: Option<Vec<String>>,
    /// Joint excursions beyond φᵢ reported by the plant.
    pub excursions: Vec<Excursion>,
    /// Largest swing per joint over every physics step (rad).
    pub max_swing: Vec<f64>,
}

impl RunResult {
    /// True when there were criteria and all passed.
    pub fn passed(&self) -> bool {
        matches!(&self.pass_failures, Some(f) if f.is_empty())
    }
}

/// Options of a run besides the scenario.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Raised by the caller (e.g. on Ctrl-C) to end the run cleanly; checked before every control
    /// period.
    pub stop: Option<Arc<AtomicBool>>,
}

/// Runs `scenario` (compiled first) for its number of quadrotors.
pub fn run_scenario(
    scenario: &Scenario,
    recorder: &mut dyn Recorder,
    options: &RunOptions,
) -> Result<RunResult, RunError> {
    let compiled = scenario.compile()?;
    crate::with_run_config!(&compiled, N, c => run_config::<N>(c, recorder, options), else Err(
        RunError::Build(crate::sizes::unsupported_message(compiled.quad_count())),
    ))
}

/// Runs `scenario` into memory: the result and every recorded frame.
pub fn run_to_memory(scenario: &Scenario) -> Result<(RunResult, Vec<Frame>), RunError> {
    let mut rec = crate::record::MemoryRecorder::new();
    let r = run_scenario(scenario, &mut rec, &RunOptions::default())?;
    Ok((r, rec.frames))
}

/// Runs a compiled scenario with its own controller and allocator: [`ClosedLoop::step`] with
/// [`ToolCommand::Controller`] until the loop is done. Nothing is recorded when the loop cannot
/// be built.
pub fn run_config<const N: usize>(
    config: &RunConfig<N>,
    recorder: &mut dyn Recorder,
    options: &RunOptions,
) -> Result<RunResult, RunError> {
    let mut lp = ClosedLoop::new(config.clone())?;
    recorder.begin(&config.run_info())?;
    let start = Instant::now();
    let mut outcome = Outcome::Completed;
    let mut failure = None;
    while !lp.is_done() {
        if options
            .stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
        {
            outcome = Outcome::Cancelled;
            break;
        }
        if let Err(e) = lp.step(ToolCommand::Controller, recorder) {
            failure = Some(e);
            break;
        }
    }
    let wall = start.elapsed();
    // Finish the recorder in every case; a loop error wins over a finish error.
    if let Some(e) = failure {
        let t = match &e {
            RunError::Diverged { time, .. } => *time,
            _ => lp.plant().time(),
        };
        let _ = recorder.note(t, NoteLevel::Error, &e.to_string());
        let _ = recorder.finish();
        return Err(e);
    }
    let sim_t = lp.time();
    if outcome == Outcome::Cancelled {
        recorder.note(sim_t, NoteLevel::Warning, "run cancelled")?;
    }
    recorder.finish()?;
    let mut metrics = lp.metrics();
    metrics.real_time_factor = Some(sim_t / wall.as_secs_f64().max(1e-12));
    let pass_failures = config.pass.map(|p| metrics.check(&p));
    let jl = lp.joint_limits();
    Ok(RunResult {
        outcome,
        simulated_time: sim_t,
        wall_time: wall,
        tool_ticks: lp.tool_ticks(),
        metrics,
        pass_failures,
        excursions: jl.excursions.clone(),
        max_swing: jl.max_swing.to_vec(),
    })
}

/// Simulated time (s) per wall-clock second of a result.
pub fn real_time_factor(r: &RunResult) -> Real {
    r.simulated_time / r.wall_time.as_secs_f64().max(1e-12)
}
