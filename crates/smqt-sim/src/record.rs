//! The recorder interface: every signal of one tool-control tick as an owned, plain-data [`Frame`],
//! and the [`Recorder`] trait that the runner feeds (implemented by the MCAP writer in
//! [`crate::mcap_log`], by [`MemoryRecorder`] for tests and Python, and by [`NullRecorder`]).
//!
//! ## Conventions (every field of this module)
//! - SI units (m, m/s, rad, rad/s, N, N·m, s); world frame {O} is North-East-Down.
//! - Vectors are `[f64; 3]` in the frame the field names (`_world`, `_tool`, `_body`).
//! - Attitudes are unit quaternions **`[w, x, y, z]`** (Hamilton), body → world (`R₀`, `Rᵢ`).
//!   Foxglove wants `{x, y, z, w}`: the writer reorders.
//! - Angular velocities are in the body's own frame (`ω₀` in {T}, `ωᵢ` in quadrotor `i`'s FRD frame).
//! - Wrenches are `[F_N, F_E, F_D, M_N, M_E, M_D]` in the tool frame, moments about the tool's
//!   centre of mass.
//!
//! The runner calls [`Recorder::begin`] once, [`Recorder::note`] for events (stop reasons), and
//! [`Recorder::finish`] exactly once at the end — also when the run stops early (divergence,
//! cancellation); the closed loop ([`crate::closed_loop::ClosedLoop::step`]) calls
//! [`Recorder::record`] every logged tool tick, in increasing `t`.

use serde::{Deserialize, Serialize};
use smqt_core::{Rot3, ToolState, Vec3};
use std::collections::BTreeMap;

/// Why a recorder failed. The runner stops the run and returns it.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Writing the output failed.
    #[error("recorder I/O error: {0}")]
    Io(#[from] std::io::Error),
    /// Encoding a message failed (serialisation, schema, container format).
    #[error("recorder encoding error: {0}")]
    Encode(String),
    /// The recorder was used out of order (e.g. `record` after `finish`).
    #[error("recorder used out of order: {0}")]
    State(String),
}

/// Geometry of one attachment, for drawing the scene (tool frame).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AttachmentInfo {
    /// Joint point $r_i$ = quadrotor `i`'s centre of mass, tool frame (m).
    pub r_tool: [f64; 3],
    /// Unit cone axis $p_i$, tool frame.
    pub cone_axis_tool: [f64; 3],
    /// Cone half-angle $\phi_i$ (rad).
    pub cone_half_angle: f64,
    /// Distance from the quadrotor's centre to each rotor axis (m); rotors in X configuration at
    /// ±45°, ±135° from the body's forward axis.
    pub arm_length: f64,
    /// Quadrotor mass (kg).
    pub quad_mass: f64,
    /// Largest thrust of one rotor (N).
    pub rotor_thrust_max: f64,
}

/// Static description of one run, given to [`Recorder::begin`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// Scenario name (e.g. `s2qt-rectangle`).
    pub scenario_name: String,
    /// The scenario as TOML text (exactly what was run, defaults filled in).
    pub scenario_toml: String,
    /// Number of quadrotors `N`.
    pub quad_count: usize,
    /// Plant engine (`rapier` or `reduced`).
    pub engine: String,
    /// Tool controller (`s2qt` or `s3qt`).
    pub controller: String,
    /// Allocator (`realtime`, `clarabel`, `closed-form`).
    pub allocator: String,
    /// Random seed of sensors and disturbances.
    pub seed: u64,
    /// Simulated duration asked for (s).
    pub duration: f64,
    /// Physics rate (Hz).
    pub physics_rate: f64,
    /// Attitude-control rate (Hz).
    pub attitude_rate: f64,
    /// Tool-control rate (Hz).
    pub control_rate: f64,
    /// One frame is recorded every this many tool ticks.
    pub log_decimation: u32,
    /// Tool-tip offset $d$, tool frame (m).
    pub tip_tool: [f64; 3],
    /// Tool mass (kg).
    pub tool_mass: f64,
    /// Attachments and quadrotors, one per quadrotor.
    pub attachments: Vec<AttachmentInfo>,
    /// Gravity along the world D axis (m/s²).
    pub gravity: f64,
    /// A rigid contact surface, if the scenario has one.
    pub contact_surface: Option<SurfaceInfo>,
}

/// A rigid plane the tool tip may touch, world frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SurfaceInfo {
    /// A point on the plane, world (m).
    pub point_world: [f64; 3],
    /// Unit normal pointing out of the surface (towards the tool), world.
    pub normal_world: [f64; 3],
}

/// Allocation outcome of one tick (mirror of `smqt_core::alloc::AllocationStatus`). The default
/// (for a default [`Frame`]) is `Error`: no allocation happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AllocStatus {
    /// Wrench produced exactly at minimum thrust.
    Optimal,
    /// Wrench not producible: soft-problem answer, residual reported.
    BestEffort,
    /// Iteration bound hit.
    MaxIterations,
    /// No allocator produced the thrusts: a non-finite input or a solver failure (safe command
    /// used), or thrusts given directly (`closed_loop::ToolCommand::Gammas`).
    #[default]
    Error,
}

impl AllocStatus {
    /// Stable lower-case name (`optimal`, `best-effort`, `max-iterations`, `error`).
    pub fn as_str(self) -> &'static str {
        match self {
            AllocStatus::Optimal => "optimal",
            AllocStatus::BestEffort => "best-effort",
            AllocStatus::MaxIterations => "max-iterations",
            AllocStatus::Error => "error",
        }
    }
    /// Small integer code (0..=3, in declaration order), for compact logs.
    pub fn code(self) -> u8 {
        self as u8
    }
    /// Inverse of [`AllocStatus::code`].
    pub fn from_code(code: u8) -> Option<Self> {
        Some(match code {
            0 => AllocStatus::Optimal,
            1 => AllocStatus::BestEffort,
            2 => AllocStatus::MaxIterations,
            3 => AllocStatus::Error,
            _ => return None,
        })
    }
    /// True when the wrench was produced (status `optimal`).
    pub fn is_feasible(self) -> bool {
        self == AllocStatus::Optimal
    }
}

impl From<smqt_core::alloc::AllocationStatus> for AllocStatus {
    fn from(s: smqt_core::alloc::AllocationStatus) -> Self {
        use smqt_core::alloc::AllocationStatus as S;
        match s {
            S::Optimal => AllocStatus::Optimal,
            S::BestEffort => AllocStatus::BestEffort,
            S::MaxIterations => AllocStatus::MaxIterations,
            S::Error => AllocStatus::Error,
        }
    }
}

/// The tool's true state (from the plant).
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct ToolFrame {
    /// $x_0$: centre of mass, world (m).
    pub position_world: [f64; 3],
    /// $\dot x_0$, world (m/s).
    pub velocity_world: [f64; 3],
    /// $R_0$ as a quaternion `[w, x, y, z]`, tool → world.
    pub attitude: [f64; 4],
    /// $\omega_0$, tool frame (rad/s).
    pub omega_tool: [f64; 3],
}

/// One quadrotor at one tick.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct QuadFrame {
    /// Centre of mass (= joint point), world (m).
    pub position_world: [f64; 3],
    /// Velocity, world (m/s).
    pub velocity_world: [f64; 3],
    /// $R_i$ as a quaternion `[w, x, y, z]`, body (FRD) → world.
    pub attitude: [f64; 4],
    /// $\omega_i$, body frame (rad/s).
    pub omega_body: [f64; 3],
    /// Commanded thrust $\Gamma_i$ from the allocator, tool frame (N).
    pub gamma_tool: [f64; 3],
    /// Commanded collective thrust $\lambda_i$ (N) of the thrust-direction controller.
    pub lambda_cmd: f64,
    /// Actual collective thrust (sum of the four rotor thrusts) (N).
    pub lambda: f64,
    /// Actual thrust direction in the tool frame, $R_0^\top R_i e_3$ (unit).
    pub thrust_axis_tool: [f64; 3],
    /// Joint swing: angle between $R_0^\top R_i e_3$ and the cone axis $p_i$ (rad).
    pub swing: f64,
    /// Cone margin $\phi_i$ − swing (rad): negative = outside the joint range.
    pub cone_margin: f64,
    /// Angular margin of the *commanded* $\Gamma_i$ to its cone (rad): $\phi_i - \angle(\Gamma_i, p_i)$.
    pub gamma_cone_margin: f64,
    /// Actual rotor thrusts (N), rotors 1..4 in the mixer's numbering.
    pub rotor_thrusts: [f64; 4],
    /// Commanded rotor thrusts after saturation (N).
    pub rotor_commands: [f64; 4],
    /// Commanded body torque $\tau_i$ from the attitude controller, body frame (N·m).
    pub torque_cmd_body: [f64; 3],
}

/// The robust layer at one tick (`[controller.robust]`, docs/ROBUST.md): what the law was given
/// and what the observer estimates. Logged on `/telemetry/robust` only by runs that have the
/// layer.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct RobustFrame {
    /// The prediction horizon $h = t + \tau_a - t_m$ (s; 0 without prediction).
    pub horizon: f64,
    /// The state the law was given: the measurement predicted over $h$ (or the measurement).
    pub predicted: ToolFrame,
    /// Its tip position $\hat x_0 + \hat R_0 d$, world (m).
    pub predicted_tip_world: [f64; 3],
    /// The observer's estimate of the external force beyond the measured tip force, world (N).
    pub estimate_force_world: [f64; 3],
    /// Its estimate of the external torque about the centre of mass, tool frame (N·m).
    pub estimate_torque_tool: [f64; 3],
    /// The part of the force estimate the law compensates (clipped), world (N).
    pub compensated_force_world: [f64; 3],
    /// The part of the torque estimate the law compensates, tool frame (N·m).
    pub compensated_torque_tool: [f64; 3],
    /// S2QT: the estimated moment about the joint line (N·m), reported, not fed back; 0 for a
    /// fully actuated tool.
    pub unactuated_moment: f64,
}

/// Every signal of one tool-control tick.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct Frame {
    /// Simulation time (s).
    pub t: f64,
    /// Tool-control tick index (0, 1, …), counting every tick, logged or not.
    pub tick: u64,
    /// The tool's true state.
    pub tool: ToolFrame,
    /// The tool's state as measured by the sensors (what the controller saw).
    pub tool_measured: ToolFrame,
    /// True tool-tip position $y = x_0 + R_0 d$, world (m).
    pub tip_position_world: [f64; 3],
    /// True tool-tip velocity, world (m/s).
    pub tip_velocity_world: [f64; 3],
    /// Reference tip position $y_d$, world (m).
    pub tip_ref_position_world: [f64; 3],
    /// Reference tip velocity $\dot y_d$, world (m/s).
    pub tip_ref_velocity_world: [f64; 3],
    /// Reference attitude $R_d$ `[w, x, y, z]`, tool → world.
    pub ref_attitude: [f64; 4],
    /// True tip error $y - y_d$, world (m).
    pub tip_error_world: [f64; 3],
    /// True attitude error angle (rad): angle of $R_d^\top R_0$ (S3QT) or between $R_0 e_1$ and
    /// $\gamma_d$ (S2QT, the paper's pointing objective).
    pub attitude_error_angle: f64,
    /// The controller's attitude error vector (from measured state), tool frame.
    pub attitude_error_tool: [f64; 3],
    /// The controller's velocity error $\dot e_x$ (from measured state), world (m/s).
    pub velocity_error_world: [f64; 3],
    /// Desired wrench $[F_d; M_d]$, tool frame (N, N·m).
    pub wrench_desired: [f64; 6],
    /// Wrench residual $B\Gamma - [F_d; M_d]$ of the allocation, tool frame (N, N·m).
    pub wrench_residual: [f64; 6],
    /// Allocation outcome.
    pub alloc_status: AllocStatus,
    /// Allocation iterations.
    pub alloc_iterations: u32,
    /// Wall-clock time of the allocation solve (ns). **Not deterministic**: exclude it when
    /// comparing runs (see [`Frame::deterministic_eq`]).
    pub solve_time_ns: u64,
    /// Lyapunov value V of the controller (from measured state).
    pub lyapunov: f64,
    /// True external force at the tool tip (profile + contact), world (N).
    pub tip_force_world: [f64; 3],
    /// Measured tip force given to the controller, world (N) (zeros when not fed forward).
    pub tip_force_measured_world: [f64; 3],
    /// Wind velocity at the tool, world (m/s).
    pub wind_world: [f64; 3],
    /// The quadrotors, index `i` = attachment `i`.
    pub quads: Vec<QuadFrame>,
    /// The robust layer's prediction and estimate (`None` without `[controller.robust]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust: Option<RobustFrame>,
}

impl Frame {
    /// Field-by-field equality except the wall-clock `solve_time_ns` (bit-exact on floats: NaN ≠ NaN,
    /// so compare `to_bits` where NaN may occur).
    pub fn deterministic_eq(&self, other: &Frame) -> bool {
        let mut a = self.clone();
        a.solve_time_ns = other.solve_time_ns;
        a == *other
    }

    /// Euclidean norm of the tip error (m).
    pub fn tip_error_norm(&self) -> f64 {
        norm3(&self.tip_error_world)
    }

    /// Smallest cone margin over the quadrotors (rad); +∞ with no quadrotors.
    pub fn min_cone_margin(&self) -> f64 {
        self.quads
            .iter()
            .map(|q| q.cone_margin)
            .fold(f64::INFINITY, f64::min)
    }

    /// Largest joint swing over the quadrotors (rad); 0 with no quadrotors.
    pub fn max_swing(&self) -> f64 {
        self.quads.iter().map(|q| q.swing).fold(0.0, f64::max)
    }
}

pub(crate) fn norm3(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Severity of a [`Recorder::note`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoteLevel {
    /// Informational (run started, finished).
    Info,
    /// Something to look at (cone excursion, infeasible allocation streak, cancellation).
    Warning,
    /// The run failed (divergence).
    Error,
}

/// Where the runner sends what it produces.
///
/// Implementations must accept `record` calls in increasing `t` after `begin`, and `finish` once.
pub trait Recorder {
    /// Called once before the first frame. The default does nothing.
    fn begin(&mut self, info: &RunInfo) -> Result<(), RecordError> {
        let _ = info;
        Ok(())
    }
    /// One tool-control tick.
    fn record(&mut self, frame: &Frame) -> Result<(), RecordError>;
    /// A text event at simulation time `t` (s). The default drops it.
    fn note(&mut self, t: f64, level: NoteLevel, message: &str) -> Result<(), RecordError> {
        let _ = (t, level, message);
        Ok(())
    }
    /// A JSON message on its own `topic` at time `t` (s), described by `channel` (e.g. a
    /// flight's link states); the default drops it. The MCAP recorder writes it with message
    /// encoding `json` and the channel's JSON Schema (Foxglove plots its fields).
    fn json(&mut self, t: f64, channel: &JsonChannel, json: &str) -> Result<(), RecordError> {
        let _ = (t, channel, json);
        Ok(())
    }
    /// A named metadata record of `entries` (e.g. a flight's clock offset, `smqt.flight`),
    /// written before [`Self::finish`]; the default drops it. The MCAP recorder writes an MCAP
    /// metadata record.
    fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        let _ = (name, entries);
        Ok(())
    }
    /// Flush and close. Called exactly once, also after an early stop.
    fn finish(&mut self) -> Result<(), RecordError>;
}

/// A JSON channel beside the telemetry: its topic, schema name and JSON Schema text.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JsonChannel {
    /// Topic, e.g. `/flight/links`.
    pub topic: &'static str,
    /// Schema name, e.g. `smqt.flight.Links`.
    pub schema_name: &'static str,
    /// The JSON Schema (draft 2020-12) of the messages.
    pub schema: &'static str,
}

impl<R: Recorder + ?Sized> Recorder for &mut R {
    fn begin(&mut self, info: &RunInfo) -> Result<(), RecordError> {
        (**self).begin(info)
    }
    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        (**self).record(frame)
    }
    fn note(&mut self, t: f64, level: NoteLevel, message: &str) -> Result<(), RecordError> {
        (**self).note(t, level, message)
    }
    fn json(&mut self, t: f64, channel: &JsonChannel, json: &str) -> Result<(), RecordError> {
        (**self).json(t, channel, json)
    }
    fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        (**self).metadata(name, entries)
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        (**self).finish()
    }
}

impl<R: Recorder + ?Sized> Recorder for Box<R> {
    fn begin(&mut self, info: &RunInfo) -> Result<(), RecordError> {
        (**self).begin(info)
    }
    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        (**self).record(frame)
    }
    fn note(&mut self, t: f64, level: NoteLevel, message: &str) -> Result<(), RecordError> {
        (**self).note(t, level, message)
    }
    fn json(&mut self, t: f64, channel: &JsonChannel, json: &str) -> Result<(), RecordError> {
        (**self).json(t, channel, json)
    }
    fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        (**self).metadata(name, entries)
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        (**self).finish()
    }
}

/// Two recorders as one: every call goes to `.0`, then to `.1`; the first error stops the call
/// (the second recorder does not see a frame the first refused). The one fan-out of the
/// front ends: the CLI's log and live summary, Python's frames in memory and its log.
#[derive(Debug, Default)]
pub struct Tee<A, B>(pub A, pub B);

impl<A: Recorder, B: Recorder> Recorder for Tee<A, B> {
    fn begin(&mut self, info: &RunInfo) -> Result<(), RecordError> {
        self.0.begin(info)?;
        self.1.begin(info)
    }
    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        self.0.record(frame)?;
        self.1.record(frame)
    }
    fn note(&mut self, t: f64, level: NoteLevel, message: &str) -> Result<(), RecordError> {
        self.0.note(t, level, message)?;
        self.1.note(t, level, message)
    }
    fn json(&mut self, t: f64, channel: &JsonChannel, json: &str) -> Result<(), RecordError> {
        self.0.json(t, channel, json)?;
        self.1.json(t, channel, json)
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        self.0.finish()?;
        self.1.finish()
    }
}

/// An optional recorder: `None` takes everything and does nothing (a run without a log).
impl<R: Recorder> Recorder for Option<R> {
    fn begin(&mut self, info: &RunInfo) -> Result<(), RecordError> {
        self.as_mut().map_or(Ok(()), |r| r.begin(info))
    }
    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        self.as_mut().map_or(Ok(()), |r| r.record(frame))
    }
    fn note(&mut self, t: f64, level: NoteLevel, message: &str) -> Result<(), RecordError> {
        self.as_mut().map_or(Ok(()), |r| r.note(t, level, message))
    }
    fn json(&mut self, t: f64, channel: &JsonChannel, json: &str) -> Result<(), RecordError> {
        self.as_mut().map_or(Ok(()), |r| r.json(t, channel, json))
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        self.as_mut().map_or(Ok(()), |r| r.finish())
    }
}

/// A recorder whose `finish` is left to its owner: the run's `finish` does nothing, so that the
/// owner can still add to it (the CLI adds the run's summary to its log, then finishes it).
#[derive(Debug)]
pub struct Unfinished<R>(pub R);

impl<R: Recorder> Recorder for Unfinished<R> {
    fn begin(&mut self, info: &RunInfo) -> Result<(), RecordError> {
        self.0.begin(info)
    }
    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        self.0.record(frame)
    }
    fn note(&mut self, t: f64, level: NoteLevel, message: &str) -> Result<(), RecordError> {
        self.0.note(t, level, message)
    }
    fn json(&mut self, t: f64, channel: &JsonChannel, json: &str) -> Result<(), RecordError> {
        self.0.json(t, channel, json)
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        Ok(())
    }
}

/// Drops everything (benchmarks, metric-only runs).
#[derive(Clone, Copy, Debug, Default)]
pub struct NullRecorder;

impl Recorder for NullRecorder {
    fn record(&mut self, _frame: &Frame) -> Result<(), RecordError> {
        Ok(())
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        Ok(())
    }
}

/// A recorded note.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Note {
    /// Simulation time (s).
    pub t: f64,
    /// Severity.
    pub level: NoteLevel,
    /// Text.
    pub message: String,
}

/// Keeps everything in memory (tests, Python).
#[derive(Clone, Debug, Default)]
pub struct MemoryRecorder {
    /// The run description, once `begin` was called.
    pub info: Option<RunInfo>,
    /// Every recorded frame, in order.
    pub frames: Vec<Frame>,
    /// Every note, in order.
    pub notes: Vec<Note>,
    /// True once `finish` was called.
    pub finished: bool,
}

impl MemoryRecorder {
    /// An empty recorder.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Recorder for MemoryRecorder {
    fn begin(&mut self, info: &RunInfo) -> Result<(), RecordError> {
        self.info = Some(info.clone());
        Ok(())
    }
    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        if self.finished {
            return Err(RecordError::State("record after finish".into()));
        }
        self.frames.push(frame.clone());
        Ok(())
    }
    fn note(&mut self, t: f64, level: NoteLevel, message: &str) -> Result<(), RecordError> {
        self.notes.push(Note {
            t,
            level,
            message: message.to_owned(),
        });
        Ok(())
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        if self.finished {
            return Err(RecordError::State("finish called twice".into()));
        }
        self.finished = true;
        Ok(())
    }
}

/// A vector as the `[x, y, z]` array the frames store.
pub fn arr3(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// A rotation as the `[w, x, y, z]` unit quaternion the frames store (same rotation, body→world).
pub fn quat_wxyz(r: &Rot3) -> [f64; 4] {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(r);
    [q.w, q.i, q.j, q.k]
}

/// The recorded form of a tool state.
pub fn tool_frame(s: &ToolState) -> ToolFrame {
    ToolFrame {
        position_world: arr3(&s.position),
        velocity_world: arr3(&s.velocity),
        attitude: quat_wxyz(&s.attitude),
        omega_tool: arr3(&s.omega),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_recorder_keeps_order_and_refuses_after_finish() {
        let mut r = MemoryRecorder::new();
        let mut f = Frame::default();
        r.record(&f).unwrap();
        f.t = 0.01;
        r.record(&f).unwrap();
        r.finish().unwrap();
        assert_eq!(r.frames.len(), 2);
        assert!(r.record(&f).is_err());
        assert!(r.finish().is_err());
    }

    #[test]
    fn deterministic_eq_ignores_solve_time() {
        let a = Frame {
            solve_time_ns: 5,
            ..Frame::default()
        };
        let mut b = a.clone();
        b.solve_time_ns = 900;
        assert!(a.deterministic_eq(&b));
        b.t = 1e-300;
        assert!(!a.deterministic_eq(&b));
    }

    #[test]
    fn status_codes_round_trip() {
        for s in [
            AllocStatus::Optimal,
            AllocStatus::BestEffort,
            AllocStatus::MaxIterations,
            AllocStatus::Error,
        ] {
            assert_eq!(AllocStatus::from_code(s.code()), Some(s));
        }
        assert_eq!(AllocStatus::from_code(9), None);
    }
}
