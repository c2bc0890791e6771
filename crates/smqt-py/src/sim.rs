//! `smqt.run` (a whole scenario, GIL released) and the frames → numpy arrays conversion shared
//! with `smqt.Simulation`.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use smqt_sim::mcap_log::McapRecorder;
use smqt_sim::record::{Frame, MemoryRecorder, NoteLevel, RecordError, Recorder, RunInfo};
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
        let toml = std::fs::read_to_string(path)
            .map_err(|e| errors::config(format!("{}: {e}", path.display())))?;
        return Scenario::from_toml_str(&toml)
            .map_err(|e| errors::config(format!("{}: {e}", path.display())));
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

/// Frames in memory, plus an optional MCAP log.
struct Tee {
    memory: MemoryRecorder,
    mcap: Option<McapRecorder>,
}

impl Recorder for Tee {
    fn begin(&mut self, info: &RunInfo) -> Result<(), RecordError> {
        self.memory.begin(info)?;
        if let Some(m) = &mut self.mcap {
            m.begin(info)?;
        }
        Ok(())
    }
    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        self.memory.record(frame)?;
        if let Some(m) = &mut self.mcap {
            m.record(frame)?;
        }
        Ok(())
    }
    fn note(&mut self, t: f64, level: NoteLevel, message: &str) -> Result<(), RecordError> {
        self.memory.note(t, level, message)?;
        if let Some(m) = &mut self.mcap {
            m.note(t, level, message)?;
        }
        Ok(())
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        self.memory.finish()?;
        if let Some(m) = &mut self.mcap {
            m.finish()?;
        }
        Ok(())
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

/// Settling time excluded from `tip_error_rms_settled` when the scenario has no pass criteria (s);
/// the CLI's default.
pub const DEFAULT_SETTLE_TIME: f64 = 1.0;

/// The end-of-run summary with the keys and formulas of `smqt run --json` / `smqt summary --json`
/// (smqt-sim's `Metrics::from_frames` over every frame, and after the settling time).
pub fn summary_to_py<'py>(
    py: Python<'py>,
    name: &str,
    frames: &[Frame],
    scenario: &Scenario,
) -> PyResult<Bound<'py, PyDict>> {
    use smqt_sim::metrics::Metrics;
    let settle = scenario.pass.map_or(DEFAULT_SETTLE_TIME, |p| p.after);
    let m = Metrics::from_frames(frames, f64::NEG_INFINITY);
    let settled = Metrics::from_frames(frames, settle);
    let t0 = frames.first().map_or(0.0, |f| f.t);
    let t1 = frames.last().map_or(0.0, |f| f.t);
    let d = PyDict::new(py);
    d.set_item("scenario", name)?;
    d.set_item("sim_time", t1 - t0)?;
    d.set_item("frames", frames.len())?;
    d.set_item("tip_error_rms", m.tip_rms)?;
    d.set_item("tip_error_max", m.tip_max)?;
    d.set_item(
        "tip_error_rms_settled",
        (settled.frames > 0).then_some(settled.tip_rms),
    )?;
    d.set_item("settle_time", settle)?;
    d.set_item("attitude_error_rms", m.attitude_rms)?;
    d.set_item("attitude_error_max", m.attitude_max)?;
    d.set_item("max_swing", m.swing_max)?;
    d.set_item("min_cone_margin", m.cone_margin_min)?;
    d.set_item("infeasible_ticks", m.infeasible_ticks)?;
    d.set_item("ticks", frames.len())?;
    d.set_item("solve_time_p50_us", m.solve_p50_ns as f64 * 1e-3)?;
    d.set_item("solve_time_p99_us", m.solve_p99_ns as f64 * 1e-3)?;
    d.set_item("max_residual", m.residual_max)?;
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
            runner::Outcome::Completed => "completed",
            runner::Outcome::Cancelled => "cancelled",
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

/// Runs a scenario (path, built-in name or dict); returns a dict of numpy arrays, the metrics and
/// the run's outcome (wrapped by `smqt.run` into a `RunResult`). The GIL is released during the
/// run and Ctrl-C stops it cleanly (the log is finished), raising KeyboardInterrupt.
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
    let mcap = match &log {
        Some(p) => Some(McapRecorder::create(p).map_err(|e| {
            errors::simulation(format!("{}: cannot write the log: {e}", p.display()))
        })?),
        None => None,
    };
    let mut tee = Tee {
        memory: MemoryRecorder::new(),
        mcap,
    };
    let stop = Arc::new(AtomicBool::new(false));
    let options = RunOptions {
        stop: Some(stop.clone()),
    };
    let mut interrupted: Option<PyErr> = None;
    let result = std::thread::scope(|s| {
        let handle = s.spawn(|| runner::run_scenario(&sc, &mut tee, &options));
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
    let result = result.map_err(|_| errors::simulation("the simulation thread panicked"))?;
    if let Some(e) = interrupted {
        return Err(e);
    }
    let r = result.map_err(|e| run_error(&e))?;
    let log_text = log.as_ref().map(|p| p.display().to_string());
    result_to_py(py, &sc, &r, &tee.memory, log_text.as_deref())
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
