//! Foxglove-ready MCAP logs: [`McapRecorder`] (a [`Recorder`]) writes them, [`read_log`] reads
//! them back into [`Frame`]s.
//!
//! ## What a log holds
//! Log time = publish time = **simulation time** (ns, [`time_ns`]). zstd-compressed chunks.
//! Foxglove's well-known protobuf schemas (from the `foxglove` crate) for the 3D panel, JSON with a
//! JSON schema for the Plot panel:
//!
//! | topic | schema | content |
//! | --- | --- | --- |
//! | `/tf` | `foxglove.FrameTransforms` | `world` → `ned` (fixed: 180° about X, so the root is right-handed Z-up), `ned` → `tool`, `ned` → `quad_i`, `ned` → `tool_reference` |
//! | `/scene` | `foxglove.SceneUpdate` | tool body and tip, quadrotors, thrust arrows (actual and commanded), joint cones, reference path and tip trail, contact surface |
//! | `/tool/pose` | `foxglove.PoseInFrame` | the tool's centre of mass and attitude $R_0$ (frame `ned`) |
//! | `/tool/tip` | `foxglove.PoseInFrame` | the measured (true) tool tip $y$ with $R_0$ |
//! | `/tool/tip_reference` | `foxglove.PoseInFrame` | the desired tool tip $y_d$ with $R_d$ |
//! | `/telemetry/tool` | JSON | [`Frame`]'s state fields (true and measured tool state, tip and reference) |
//! | `/telemetry/errors` | JSON | tip error (vector and norm), attitude error, velocity error, Lyapunov V |
//! | `/telemetry/wrench` | JSON | desired wrench, allocation residual (and its norm) |
//! | `/telemetry/allocation` | JSON | status (name and code), iterations, solve time |
//! | `/telemetry/quads` | JSON | per quadrotor: Γᵢ, λᵢ (commanded, actual), swing, cone margins, rotor thrusts, torques |
//! | `/telemetry/external` | JSON | external tip force (true, measured), wind |
//! | `/smqt/notes` | `foxglove.Log` | the runner's notes (stop reasons, warnings) |
//!
//! Every `/telemetry/*` message carries `t` and `tick`; together they hold every field of a
//! [`Frame`], which is how [`read_log`] rebuilds the frames. Metadata records: `smqt` (version,
//! scenario name, the scenario TOML, the [`RunInfo`] as JSON), and whatever the caller adds with
//! [`McapRecorder::add_metadata`] (the CLI stores its end-of-run summary as `smqt.summary`).
//!
//! Frames follow the record module's conventions: NED world, body → world quaternions
//! `[w, x, y, z]` (reordered to Foxglove's `{x, y, z, w}` by the scene module).
//!
//! ## Never losing a log
//! [`Recorder::finish`] writes the summary section and flushes the file; the runner calls it on
//! every exit path. If it is never called (a panic unwinding, an early `?`), `Drop` finishes the
//! file as a fallback. A file cut short anyway (killed process) is still readable up to its last
//! complete chunk by [`read_log`], which tolerates a missing summary.
//!
//! ## Layout of this module
//! - `recorder`: [`McapRecorder`] and [`McapOptions`] — the file, its channels, the metadata, the
//!   rates at which each topic is written, finishing the file.
//! - `scene`: the Foxglove 3D geometry of a frame — `/tf` transforms, `/scene` entities, the
//!   `/tool/*` poses, the reference path and tip trail ([`quad_frame_id`] names the frames).
//! - `telemetry`: the `/telemetry/*` JSON messages ([`TELEMETRY_TOPICS`]), which fields of a
//!   [`Frame`] each carries, and the JSON schema inferred from a first message
//!   ([`infer_json_schema`]).
//! - `reader`: [`read_log`] / [`read_log_bytes`] into [`LogContents`].
//!
//! [`Frame`]: crate::record::Frame
//! [`Recorder`]: crate::record::Recorder
//! [`Recorder::finish`]: crate::record::Recorder::finish
//! [`RunInfo`]: crate::record::RunInfo

mod reader;
mod recorder;
mod scene;
mod telemetry;

pub use reader::{read_log, read_log_bytes, LogContents, ReadError};
pub use recorder::{McapOptions, McapRecorder};
pub use scene::quad_frame_id;
pub use telemetry::{infer_json_schema, TELEMETRY_TOPICS};

/// The smqt version written into every log.
pub const SMQT_VERSION: &str = env!("CARGO_PKG_VERSION");
/// MCAP profile string of smqt logs (empty profile = no ROS conventions).
pub const PROFILE: &str = "";
/// Name of the main metadata record.
pub const METADATA_NAME: &str = "smqt";

/// Simulation time (s) → nanoseconds (clamped at 0).
pub fn time_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round() as u64
    } else {
        0
    }
}

/// Euclidean norm of a vector.
fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}
