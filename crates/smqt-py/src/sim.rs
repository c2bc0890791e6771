//! `smqt.run` (a whole scenario, GIL released) and the frames → numpy arrays conversion shared
//! with `smqt.Simulation`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use smqt_sim::mcap_log::McapRecorder;
use smqt_sim::record::{Frame, MemoryRecorder, RecordError, Tee};
use smqt_sim::runner::{self, RunError, RunOptions, RunResult};
use smqt_sim::scenario::{self, Scenario};

use crate::convert::{self, arr1, arrn, json_to_py, py_to_json};
use crate::errors;

/// Reads a scenario from a path, a built-in name or a dict (scenario-file keys).
pub fn scenario_arg(obj: &Bound<'_, PyAny>) -> PyResult<Scenario> {
    let py = obj.py();
    if let Ok(d) = obj.cast::<PyDict>() {
        let v = py_to_json(d.as_any(), "")?;
        let s: Scenario =
            serde_json::from_value(v).map_err(|e| errors::config(format!("scenario: {e}")))?;
        return Ok(s);
    }
    // str or os.PathLike
    let fspath = py.import("os")?.getattr("fspath")?;
    let text: String = match fspath.call1((obj,)) {
        Ok(p) => p.extract().map_err(|_| {
            errors::input("scenario: a bytes path is not supported; give a str path")
        })?,
        Err(_) => {
            return Err(errors::input(format!(
                "scenario: expected a path, a built-in name or a dict, got {}",
                convert::type_name(obj)
            )))
        }
    };
    let path = Path::new(&text);
    if path.is_file() {
        let toml = smqt_sim::input_file::text(path)
            .map_err(|e| errors::config(format!("{}: {e}", path.display())))?;
        // located as `smqt check` locates it: FILE:LINE:COL: KEY: REASON, excerpt, hint
        return Scenario::from_toml_source(&path.display().to_string(), &toml)
            .map_err(|d| errors::config(d.to_string()));
    }
    if let Some(s) = scenario::builtin(&text) {
        return Ok(s);
    }
    Err(errors::config(format!(
        "scenario `{text}`: no such file, and not a built-in scenario (built-ins: {})",
        scenario::builtin_names().join(", ")
    )))
}

/// Maps a run error to the Python class: scenario errors are ConfigError, the rest
/// SimulationError; the message is the runner's (as the CLI prints it).
pub fn run_error(e: &RunError) -> PyErr {
    match e {
        RunError::Scenario(_) => errors::config(e.to_string()),
        _ => errors::simulation(e.to_string()),
    }
}

fn put3(v: &mut Vec<f64>, a: &[f64; 3]) {
    v.extend_from_slice(a);
}

/// The recorded signals as numpy arrays (K frames, N quadrotors), into `d`.
pub fn frames_to_dict(
    py: Python<'_>,
    frames: &[Frame],
    n: usize,
    d: &Bound<'_, PyDict>,
) -> PyResult<()> {
    let k = frames.len();
    macro_rules! series {
        ($name:expr, $width:expr, |$f:ident, $v:ident| $body:expr) => {{
            let mut $v: Vec<f64> = Vec::with_capacity(k * $width);
            for $f in frames {
                $body;
            }
            let shape: Vec<usize> = if $width == 1 {
                vec![k]
            } else {
                vec![k, $width]
            };
            d.set_item($name, arrn(py, &shape, $v)?)?;
        }};
    }
    macro_rules! per_quad {
        ($name:expr, $width:expr, |$q:ident, $v:ident| $body:expr) => {{
            let mut $v: Vec<f64> = Vec::with_capacity(k * n * $width);
            for f in frames {
                for i in 0..n {
                    match f.quads.get(i) {
                        Some($q) => $body,
                        None => $v.extend(std::iter::repeat_n(f64::NAN, $width)),
                    }
                }
            }
            let shape: Vec<usize> = if $width == 1 {
                vec![k, n]
            } else {
                vec![k, n, $width]
            };
            d.set_item($name, arrn(py, &shape, $v)?)?;
        }};
    }
    series!("t", 1, |f, v| v.push(f.t));
    series!("tool_position", 3, |f, v| put3(
        &mut v,
        &f.tool.position_world
    ));
    series!("tool_velocity", 3, |f, v| put3(
        &mut v,
        &f.tool.velocity_world
    ));
    series!("tool_quaternion", 4, |f, v| v
        .extend_from_slice(&f.tool.attitude));
    series!("tool_omega", 3, |f, v| put3(&mut v, &f.tool.omega_tool));
    series!("tool_position_measured", 3, |f, v| put3(
        &mut v,
        &f.tool_measured.position_world
    ));
    series!("tool_quaternion_measured", 4, |f, v| v
        .extend_from_slice(&f.tool_measured.attitude));
    series!("tip_position", 3, |f, v| put3(
        &mut v,
        &f.tip_position_world
    ));
    series!("tip_velocity", 3, |f, v| put3(
        &mut v,
        &f.tip_velocity_world
    ));
    series!("tip_reference", 3, |f, v| put3(
        &mut v,
        &f.tip_ref_position_world
    ));
    series!("tip_reference_velocity", 3, |f, v| put3(
        &mut v,
        &f.tip_ref_velocity_world
    ));
    series!("reference_quaternion", 4, |f, v| v
        .extend_from_slice(&f.ref_attitude));
    series!("tip_error", 3, |f, v| put3(&mut v, &f.tip_error_world));
    series!("attitude_error_angle", 1, |f, v| v
        .push(f.attitude_error_angle));
    series!("attitude_error", 3, |f, v| put3(
        &mut v,
        &f.attitude_error_tool
    ));
    series!("velocity_error", 3, |f, v| put3(
        &mut v,
        &f.velocity_error_world
    ));
    series!("wrench_desired", 6, |f, v| v
        .extend_from_slice(&f.wrench_desired));
    series!("wrench_residual", 6, |f, v| v
        .extend_from_slice(&f.wrench_residual));
    series!("alloc_iterations", 1, |f, v| v
        .push(f64::from(f.alloc_iterations)));
    series!("solve_time", 1, |f, v| v
        .push(f.solve_time_ns as f64 * 1e-9));
    series!("lyapunov", 1, |f, v| v.push(f.lyapunov));
    series!("tip_force", 3, |f, v| put3(&mut v, &f.tip_force_world));
    series!("tip_force_measured", 3, |f, v| put3(
        &mut v,
        &f.tip_force_measured_world
    ));
    series!("wind", 3, |f, v| put3(&mut v, &f.wind_world));
    // the robust layer's signals, for runs that have it (every frame has it then)
    if !frames.is_empty() && frames.iter().all(|f| f.robust.is_some()) {
        let none = smqt_sim::record::RobustFrame::default();
        // every frame has it (checked above); `none` only satisfies the type
        fn r<'a>(
            f: &'a Frame,
            none: &'a smqt_sim::record::RobustFrame,
        ) -> &'a smqt_sim::record::RobustFrame {
            f.robust.as_ref().unwrap_or(none)
        }
        series!("robust_horizon", 1, |f, v| v.push(r(f, &none).horizon));
        series!("robust_predicted_tip", 3, |f, v| put3(
            &mut v,
            &r(f, &none).predicted_tip_world
        ));
        series!("robust_force_estimate", 3, |f, v| put3(
            &mut v,
            &r(f, &none).estimate_force_world
        ));
        series!("robust_torque_estimate", 3, |f, v| put3(
            &mut v,
            &r(f, &none).estimate_torque_tool
        ));
        series!("robust_force_compensated", 3, |f, v| put3(
            &mut v,
            &r(f, &none).compensated_force_world
        ));
        series!("robust_torque_compensated", 3, |f, v| put3(
            &mut v,
            &r(f, &none).compensated_torque_tool
        ));
        series!("robust_unactuated_moment", 1, |f, v| v
            .push(r(f, &none).unactuated_moment));
    }
    let status: Vec<&str> = frames.iter().map(|f| f.alloc_status.as_str()).collect();
    d.set_item("alloc_status", PyList::new(py, status)?)?;
    per_quad!("gammas", 3, |q, v| put3(&mut v, &q.gamma_tool));
    per_quad!("swing", 1, |q, v| v.push(q.swing));
    per_quad!("cone_margin", 1, |q, v| v.push(q.cone_margin));
    per_quad!("gamma_cone_margin", 1, |q, v| v.push(q.gamma_cone_margin));
    per_quad!("thrust", 1, |q, v| v.push(q.lambda));
    per_quad!("thrust_command", 1, |q, v| v.push(q.lambda_cmd));
    per_quad!("rotor_thrusts", 4, |q, v| v
        .extend_from_slice(&q.rotor_thrusts));
    per_quad!("rotor_commands", 4, |q, v| v
        .extend_from_slice(&q.rotor_commands));
    per_quad!("quad_position", 3, |q, v| put3(&mut v, &q.position_world));
    per_quad!("quad_velocity", 3, |q, v| put3(&mut v, &q.velocity_world));
    per_quad!("quad_quaternion", 4, |q, v| v
        .extend_from_slice(&q.attitude));
    per_quad!("quad_omega", 3, |q, v| put3(&mut v, &q.omega_body));
    per_quad!("thrust_axis", 3, |q, v| put3(&mut v, &q.thrust_axis_tool));
    per_quad!("torque_command", 3, |q, v| put3(&mut v, &q.torque_cmd_body));
    Ok(())
}

/// The metrics as a dict (the keys of `smqt_sim::metrics::Metrics`).
pub fn metrics_to_py<'py>(
    py: Python<'py>,
    m: &smqt_sim::metrics::Metrics,
) -> PyResult<Bound<'py, PyAny>> {
    let v = serde_json::to_value(m).map_err(|e| errors::simulation(e.to_string()))?;
    json_to_py(py, &v)
}

/// The end-of-run summary with the keys of `smqt run --json` / `smqt summary --json`
/// (smqt-sim's one [`smqt_sim::summary::SummaryAccumulator`] over every frame), less the
/// run-level keys (wall time, real-time factor, outcome, criteria) that the result gives apart.
pub fn summary_to_py<'py>(
    py: Python<'py>,
    name: &str,
    frames: &[Frame],
    scenario: &Scenario,
) -> PyResult<Bound<'py, PyDict>> {
    let s = smqt_sim::summary::summary_of_frames(Some(scenario), name, frames);
    let d = PyDict::new(py);
    d.set_item("scenario", &s.scenario)?;
    d.set_item("sim_time", s.sim_time)?;
    d.set_item("frames", s.frames)?;
    d.set_item("tip_error_rms", s.tip_error_rms)?;
    d.set_item("tip_error_max", s.tip_error_max)?;
    d.set_item("tip_error_rms_settled", s.tip_error_rms_settled)?;
    d.set_item("tip_error_measured_rms", s.tip_error_measured_rms)?;
    d.set_item("settle_time", s.settle_time)?;
    d.set_item("attitude_error_rms", s.attitude_error_rms)?;
    d.set_item("attitude_error_max", s.attitude_error_max)?;
    d.set_item("max_swing", s.max_swing)?;
    d.set_item("min_cone_margin", s.min_cone_margin)?;
    d.set_item("infeasible_ticks", s.infeasible_ticks)?;
    d.set_item("ticks", s.ticks)?;
    d.set_item("solve_time_p50_us", s.solve_time_p50_us)?;
    d.set_item("solve_time_p99_us", s.solve_time_p99_us)?;
    d.set_item("max_residual", s.max_residual)?;
    Ok(d)
}

fn result_to_py<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    r: &RunResult,
    memory: &MemoryRecorder,
    log: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let n = memory
        .info
        .as_ref()
        .map(|i| i.quad_count)
        .or_else(|| scenario.quad_count().ok())
        .unwrap_or(0);
    let d = PyDict::new(py);
    frames_to_dict(py, &memory.frames, n, &d)?;
    d.set_item("metrics", metrics_to_py(py, &r.metrics)?)?;
    d.set_item(
        "summary",
        summary_to_py(py, &scenario.name, &memory.frames, scenario)?,
    )?;
    d.set_item(
        "outcome",
        match r.outcome {
            // the CLI's words (`smqt run`): "completed", or "completed, but every allocation
            // was infeasible (k of k ticks)" over the same frames as the summary
            runner::Outcome::Completed => {
                smqt_sim::metrics::Metrics::from_frames(&memory.frames, f64::NEG_INFINITY)
                    .completed_outcome()
            }
            runner::Outcome::Cancelled => "cancelled".to_owned(),
        },
    )?;
    d.set_item("simulated_time", r.simulated_time)?;
    d.set_item("wall_time", r.wall_time.as_secs_f64())?;
    d.set_item("tool_ticks", r.tool_ticks)?;
    d.set_item("pass_failures", r.pass_failures.clone())?;
    d.set_item("passed", r.passed())?;
    d.set_item("max_swing", arr1(py, &r.max_swing))?;
    let exc = PyList::empty(py);
    for e in &r.excursions {
        let x = PyDict::new(py);
        x.set_item("joint", e.joint)?;
        x.set_item("start", e.start)?;
        x.set_item("end", e.end)?;
        x.set_item("peak_overshoot", e.peak_overshoot)?;
        exc.append(x)?;
    }
    d.set_item("excursions", exc)?;
    let notes = PyList::empty(py);
    for note in &memory.notes {
        notes.append((
            note.t,
            format!("{:?}", note.level).to_lowercase(),
            note.message.clone(),
        ))?;
    }
    d.set_item("notes", notes)?;
    let sv = serde_json::to_value(scenario).map_err(|e| errors::config(e.to_string()))?;
    d.set_item("scenario", json_to_py(py, &sv)?)?;
    d.set_item(
        "scenario_toml",
        scenario.to_toml_string().unwrap_or_default(),
    )?;
    d.set_item("name", PyString::new(py, &scenario.name))?;
    d.set_item("n", n)?;
    d.set_item("log", log)?;
    Ok(d)
}

/// The log of `smqt.run(..., log=PATH)`, written like the CLI's: to a temporary file beside
/// `PATH` (`PATH.XXXXXX.partial`, created with `O_EXCL`), renamed onto `PATH` when finished, so
/// that a reader never sees a half-written log under `PATH`, two concurrent runs never
/// interleave, and an existing log is replaced only by a finished one. Dropped without
/// [`PyLog::commit`] (a run refused at start, a failed write) it removes its temporary file.
/// An existing `PATH` that is not a regular file (`/dev/null`, a FIFO) is written in place; a
/// symbolic link is followed.
struct PyLog {
    target: PathBuf,
    /// The temporary file, `None` when written in place.
    temp: Option<PathBuf>,
}

/// The OS's words for an I/O error, e.g. `no space left on device (os error 28)`.
fn io_cause(e: &std::io::Error) -> String {
    let s = e.to_string();
    let mut c = s.chars();
    match c.next() {
        Some(first) => first.to_lowercase().chain(c).collect(),
        None => "unknown I/O error".into(),
    }
}

/// The cause of a recorder error (the OS's words for an I/O error).
fn record_cause(e: &RecordError) -> String {
    match e {
        RecordError::Io(io) => io_cause(io),
        other => other.to_string(),
    }
}

impl PyLog {
    /// Creates the temporary file beside `target`.
    fn prepare(target: &Path) -> std::io::Result<Self> {
        let mut real = target.to_path_buf();
        if std::fs::symlink_metadata(target).is_ok_and(|m| m.file_type().is_symlink()) {
            if let Ok(p) = std::fs::canonicalize(target) {
                real = p;
            }
        }
        match std::fs::metadata(&real) {
            Ok(m) if m.is_dir() => {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::IsADirectory,
                    "it is a directory",
                ))
            }
            Ok(m) if !m.is_file() => {
                return Ok(Self {
                    target: real,
                    temp: None,
                })
            }
            _ => {}
        }
        let name = real.file_name().ok_or_else(|| {
            std::io::Error::new(std::io::ErrorKind::InvalidInput, "the path names no file")
        })?;
        let dir = real
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let seed = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64)
            ^ (u64::from(std::process::id()) << 24);
        let mut last = None;
        // a bounded number of names: each attempt mixes in its index
        for attempt in 0u64..64 {
            let tag = (seed ^ attempt.wrapping_mul(0x9e37_79b9_7f4a_7c15)) & 0xff_ffff;
            let mut file = name.to_owned();
            file.push(format!(".{tag:06x}.partial"));
            let path = dir.join(file);
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(_) => {
                    return Ok(Self {
                        target: real,
                        temp: Some(path),
                    })
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
                Err(e) => return Err(e),
            }
        }
        Err(last.unwrap_or_else(|| std::io::Error::other("no free temporary name")))
    }

    /// Where the recorder writes.
    fn write_path(&self) -> &Path {
        self.temp.as_deref().unwrap_or(&self.target)
    }

    /// Renames the finished file onto the target.
    fn commit(mut self) -> std::io::Result<()> {
        match self.temp.take() {
            Some(t) => std::fs::rename(&t, &self.target).inspect_err(|_| {
                let _ = std::fs::remove_file(&t);
            }),
            None => Ok(()),
        }
    }
}

impl Drop for PyLog {
    fn drop(&mut self) {
        if let Some(t) = self.temp.take() {
            let _ = std::fs::remove_file(t);
        }
    }
}

/// Python-level handlers for SIGINT, SIGTERM and SIGHUP installed for the duration of one
/// `smqt.run`: each raises the run's stop flag and records the signal (run by
/// `py.check_signals()` in the polling loop). [`RunSignals::restore`] puts the previous handlers
/// back. Signals whose previous handler is `SIG_IGN` are left ignored; outside the main thread
/// (where Python allows no handler) nothing is installed.
struct RunSignals {
    previous: Vec<(i32, Py<PyAny>)>,
    which: Arc<std::sync::atomic::AtomicI32>,
}

impl RunSignals {
    fn install(py: Python<'_>, stop: &Arc<AtomicBool>) -> PyResult<Self> {
        let which = Arc::new(std::sync::atomic::AtomicI32::new(0));
        let mut previous = Vec::new();
        let signal = py.import("signal")?;
        let threading = py.import("threading")?;
        let main = threading.call_method0("main_thread")?;
        let current = threading.call_method0("current_thread")?;
        if !main.is(&current) {
            return Ok(Self { previous, which });
        }
        let ignore = signal.getattr("SIG_IGN")?;
        let (stop2, which2) = (stop.clone(), which.clone());
        let handler = pyo3::types::PyCFunction::new_closure(
            py,
            Some(c"smqt_run_stop"),
            Some(c"Stops the running smqt.run (its log is finished)."),
            move |args: &Bound<'_, pyo3::types::PyTuple>,
                  _kw: Option<&Bound<'_, PyDict>>|
                  -> PyResult<()> {
                let sig: i32 = args.get_item(0)?.extract()?;
                which2.store(sig, Ordering::SeqCst);
                stop2.store(true, Ordering::SeqCst);
                Ok(())
            },
        )?;
        for name in ["SIGINT", "SIGTERM", "SIGHUP"] {
            let Ok(sig) = signal.getattr(name) else {
                continue;
            };
            let prev = signal.call_method1("getsignal", (&sig,))?;
            if prev.eq(&ignore)? {
                continue;
            }
            signal.call_method1("signal", (&sig, &handler))?;
            previous.push((sig.extract()?, prev.unbind()));
        }
        Ok(Self { previous, which })
    }

    /// The signal that stopped the run, if any.
    fn received(&self) -> Option<i32> {
        match self.which.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s),
        }
    }

    /// Puts the previous handlers back (`None`, a handler not set from Python, becomes
    /// `SIG_DFL`).
    fn restore(&mut self, py: Python<'_>) -> PyResult<()> {
        let signal = py.import("signal")?;
        let default = signal.getattr("SIG_DFL")?;
        for (sig, prev) in self.previous.drain(..) {
            let prev = prev.bind(py);
            let h = if prev.is_none() { &default } else { prev };
            signal.call_method1("signal", (sig, h))?;
        }
        Ok(())
    }
}

/// Runs a scenario (path, built-in name or dict); returns a dict of numpy arrays, the metrics and
/// the run's outcome (wrapped by `smqt.run` into a `RunResult`). The GIL is released during the
/// run.
///
/// SIGINT, SIGTERM and SIGHUP stop the run cleanly: for the duration of the run a handler raises
/// the stop flag; the log is finished and renamed into place (see [`PyLog`]); then the previous
/// handlers are restored and the signal is raised again under them, so that it does what it
/// would have done — Python's default SIGINT handler raises KeyboardInterrupt (from this call),
/// SIGTERM/SIGHUP with their default action end the process (after the log is finished), a
/// handler of the caller's runs (and if it returns, the run's result is returned with outcome
/// `cancelled`).
#[pyfunction]
#[pyo3(signature = (scenario, log=None, duration=None, seed=None))]
pub fn run_raw<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    log: Option<std::path::PathBuf>,
    duration: Option<f64>,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut sc = scenario_arg(scenario)?;
    if let Some(d) = duration {
        sc.duration = d;
    }
    if let Some(s) = seed {
        sc.seed = s;
    }
    sc.validate()
        .map_err(|e| errors::config(format!("invalid scenario: {e}")))?;
    let cannot_write = |p: &Path, why: String| {
        errors::simulation(format!("{}: cannot write the log: {why}", p.display()))
    };
    let (py_log, mcap) = match &log {
        Some(p) => {
            let l = PyLog::prepare(p).map_err(|e| cannot_write(p, io_cause(&e)))?;
            let m = McapRecorder::create(l.write_path())
                .map_err(|e| cannot_write(p, record_cause(&e)))?;
            (Some(l), Some(m))
        }
        None => (None, None),
    };
    // frames in memory, then the optional MCAP log (finished with the run)
    let mut tee = Tee(MemoryRecorder::new(), mcap);
    let stop = Arc::new(AtomicBool::new(false));
    let options = RunOptions {
        stop: Some(stop.clone()),
    };
    let mut signals = RunSignals::install(py, &stop)?;
    let mut interrupted: Option<PyErr> = None;
    let result = std::thread::scope(|s| {
        let handle = s.spawn(|| runner::run_scenario(&sc, &mut tee, &options));
        // bounded by the run: the thread ends when the duration is simulated or on the stop flag
        while !handle.is_finished() {
            py.detach(|| std::thread::sleep(std::time::Duration::from_millis(10)));
            if interrupted.is_none() {
                if let Err(e) = py.check_signals() {
                    stop.store(true, Ordering::Relaxed);
                    interrupted = Some(e);
                }
            }
        }
        handle.join()
    });
    // the runner has finished the MCAP file; rename it into place (or remove it)
    let frames = tee.0.frames.len();
    drop(tee.1.take());
    let log_outcome = match (py_log, &result) {
        (None, _) => Ok(()),
        (Some(l), Ok(Err(RunError::Record(e)))) => {
            let cause = record_cause(e);
            let p = l.target.clone();
            drop(l);
            Err(cannot_write(&p, cause))
        }
        // refused before its first frame, or the thread panicked: no log, nothing replaced
        (Some(l), Ok(Err(_))) if frames == 0 => {
            drop(l);
            Ok(())
        }
        (Some(l), Err(_)) => {
            drop(l);
            Ok(())
        }
        (Some(l), Ok(_)) => {
            let p = l.target.clone();
            l.commit().map_err(|e| cannot_write(&p, io_cause(&e)))
        }
    };
    let received = signals.received();
    signals.restore(py)?;
    let result = result.map_err(|_| errors::simulation("the simulation thread panicked"))?;
    if let Some(e) = interrupted {
        return Err(e);
    }
    log_outcome?;
    if let Some(sig) = received {
        // under the restored handler: KeyboardInterrupt, the default action, or the caller's
        py.import("signal")?.call_method1("raise_signal", (sig,))?;
        py.check_signals()?;
    }
    let r = result.map_err(|e| run_error(&e))?;
    let log_text = log.as_ref().map(|p| p.display().to_string());
    result_to_py(py, &sc, &r, &tee.0, log_text.as_deref())
}

/// The names of the built-in scenarios.
#[pyfunction]
pub fn scenarios() -> Vec<&'static str> {
    scenario::builtin_names().to_vec()
}

/// A scenario (path, built-in name or dict) as a dict with the scenario file's keys, defaults
/// filled in; edit it and pass it to `smqt.run`.
#[pyfunction]
pub fn scenario_dict<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let sc = scenario_arg(scenario)?;
    let v = serde_json::to_value(&sc).map_err(|e| errors::config(e.to_string()))?;
    json_to_py(py, &v)
}

/// A scenario as TOML text (the file format of `smqt run FILE`).
#[pyfunction]
pub fn scenario_toml(scenario: &Bound<'_, PyAny>) -> PyResult<String> {
    let sc = scenario_arg(scenario)?;
    sc.to_toml_string()
        .map_err(|e| errors::config(e.to_string()))
}
