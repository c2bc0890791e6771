//! Foxglove-ready MCAP logs: [`McapRecorder`] (a [`Recorder`]) writes them, [`read_log`] reads
//! them back into [`Frame`]s, [`recover`] finishes what a killed run left.
//!
//! ## What a log holds
//! Log time = publish time = **simulation time** (ns, [`time_ns`]). zstd-compressed chunks.
//! Every channel is protobuf with its schema embedded (schema encoding `protobuf`, a
//! FileDescriptorSet): Foxglove's well-known schemas (from the `foxglove` crate) for the 3D panel,
//! smqt's own (`proto/smqt/telemetry.proto`, [`DESCRIPTOR_SET`]) for the telemetry:
//!
//! | topic | schema | content |
//! | --- | --- | --- |
//! | `/tf` | `foxglove.FrameTransforms` | `world` → `ned` (fixed: 180° about X, so the root is right-handed Z-up), `ned` → `tool`, `ned` → `quad_i`, `ned` → `tool_reference` |
//! | `/scene` | `foxglove.SceneUpdate` | tool body and tip, quadrotors, thrust arrows (actual and commanded), joint cones, reference path and tip trail, contact surface |
//! | `/tool/pose` | `foxglove.PoseInFrame` | the tool's centre of mass and attitude $R_0$ (frame `ned`) |
//! | `/tool/tip` | `foxglove.PoseInFrame` | the measured (true) tool tip $y$ with $R_0$ |
//! | `/tool/tip_reference` | `foxglove.PoseInFrame` | the desired tool tip $y_d$ with $R_d$ |
//! | `/telemetry/tool` | `smqt.telemetry.Tool` | [`Frame`]'s state fields (true and measured tool state, tip and reference) |
//! | `/telemetry/errors` | `smqt.telemetry.Errors` | tip error (vector and norm), attitude error, velocity error, Lyapunov V |
//! | `/telemetry/wrench` | `smqt.telemetry.Wrench` | desired wrench, allocation residual (and its norm) |
//! | `/telemetry/allocation` | `smqt.telemetry.Allocation` | status (enum and code), iterations, solve time |
//! | `/telemetry/quads` | `smqt.telemetry.Quads` | per quadrotor: Γᵢ, λᵢ (commanded, actual), swing, cone margins, rotor thrusts, torques |
//! | `/telemetry/external` | `smqt.telemetry.External` | external tip force (true, measured), wind |
//! | `/smqt/notes` | `foxglove.Log` | the runner's notes (stop reasons, warnings) |
//!
//! Beside these, a caller may add JSON channels ([`Recorder::json`](crate::record::Recorder::json):
//! message encoding `json`, schema encoding `jsonschema`), e.g. a flight's `/flight/links`
//! (smqt-mavlink); the reader counts them and otherwise leaves them alone.
//!
//! Every `/telemetry/*` message carries `t` and `tick`; together they hold every field of a
//! [`Frame`], which is how [`read_log`] rebuilds the frames. Two fields are wall-clock, not
//! simulation: `/telemetry/allocation.solve_time_ns` and `.solve_time_us` (everything else is
//! identical between two runs with one seed). Metadata records: `smqt` (version, scenario name,
//! the scenario TOML, the [`RunInfo`] as JSON), and whatever the caller adds with
//! [`McapRecorder::add_metadata`] (the CLI stores its end-of-run summary as `smqt.summary`).
//!
//! Frames follow the record module's conventions: NED world, body → world quaternions
//! `[w, x, y, z]` (reordered to Foxglove's `{x, y, z, w}` by the scene module).
//!
//! **Precision.** The `/telemetry/*` channels hold `f32` (times `t` as `f64`). Foxglove's
//! schemas hold `f64`; smqt writes their positions, quaternions and lengths at the same `f32`
//! precision (rounded to nearest, relative error ≤ 2⁻²⁴: 0.06 µm at 1 m; the scene module's
//! `f32_precision`), which makes the low 29 mantissa bits zero and the log ≈ 9 % smaller.
//!
//! **Non-finite values.** Protobuf doubles hold NaN and ±inf bit-exactly, so the writer records
//! every value as computed and replaces nothing (a non-finite value in a log is a fact about the
//! run, not an encoding artefact; the JSON channels of earlier versions wrote `null`, which lost
//! it). Keeping non-finite values out of a run is the job of scenario validation and the runner's
//! divergence checks (issue #11), not of the log.
//!
//! ## Cost: the simulation thread only copies
//! [`Recorder::record`] copies the frame into a bounded queue ([`McapOptions::queue_depth`]
//! frames); one writer thread builds every message (scene, transforms, poses, telemetry),
//! encodes, compresses and writes. Memory is bounded by the queue, one chunk
//! ([`McapOptions::chunk_size`] bytes, compressed in memory) and the drawn paths
//! ([`McapOptions::max_path_points`]); it does not grow with the run's duration. A writer-thread
//! error (disk full, …) is returned, with its cause and the path, by the next `record`, `note`,
//! `add_metadata` or `finish`.
//!
//! ## Never losing a log: the chunk and flush policy
//! - A chunk ends at a **frame boundary** (a frame's messages are never split across chunks)
//!   once it holds ≥ [`McapOptions::chunk_size`] bytes of uncompressed records (1 MiB) **or**
//!   spans ≥ [`McapOptions::chunk_duration`] of simulation time (1 s), and at every metadata
//!   record.
//! - A chunk is compressed in memory and written **whole**, with its message indexes, in one
//!   write, followed by a provisional footer (no summary section); the next chunk overwrites
//!   that footer. So whenever the process dies, the file is a valid MCAP file holding every
//!   chunk completed before (see the `sink` module): the Python `mcap` package's `make_reader`
//!   reads it linearly, its `NonSeekingReader` and [`read_log`] read every message of those
//!   chunks. At most the last second of simulation (or 1 MiB) is lost; the file is cut inside a
//!   chunk only if the kill lands during that one write.
//! - [`Recorder::finish`] writes the summary section (schemas, channels, statistics, chunk and
//!   metadata indexes) and the real footer; the runner calls it on every exit path, and `Drop`
//!   finishes the file as a fallback. No fsync (the OS has the data).
//! - [`recover`] writes a finished copy (summary section, indexes, recomputed metrics) of what
//!   a killed run left.
//!
//! ## Layout of this module
//! - `recorder`: [`McapRecorder`] and [`McapOptions`] — the simulation-thread side: the queue,
//!   the writer thread, errors.
//! - `writer`: the writer thread's state — channels and metadata, which topic is written at
//!   which rate, where chunks end, finishing the file.
//! - `sink`: the file written in whole commits, each ending in a provisional footer.
//! - `scene`: the Foxglove 3D geometry of a frame — `/tf` transforms, `/scene` entities, the
//!   `/tool/*` poses, the reference path and tip trail ([`quad_frame_id`] names the frames).
//! - `telemetry`: the `/telemetry/*` protobuf messages ([`TELEMETRY_TOPICS`], [`pb`]) both ways.
//! - `reader`: [`read_log`] / [`read_log_bytes`] into [`LogContents`], or a [`ReadError`] that
//!   says why a file is not an smqt log.
//! - `verify`: every record of a log with its CRCs and structure checked; what is damaged, chunk
//!   by chunk ([`Integrity`]). `read_log` refuses a damaged log, `recover` copies what is whole.
//! - `recover`: [`recover`] / [`recover_with`].
//!
//! [`Frame`]: crate::record::Frame
//! [`Recorder`]: crate::record::Recorder
//! [`Recorder::record`]: crate::record::Recorder::record
//! [`Recorder::finish`]: crate::record::Recorder::finish
//! [`RunInfo`]: crate::record::RunInfo

mod guard;
mod options;
mod reader;
mod recorder;
mod recover;
mod scene;
mod sink;
mod telemetry;
mod verify;
mod writer;

pub use options::McapOptions;
pub use reader::{read_log, read_log_bytes, LogContents, ReadError};
pub use recorder::McapRecorder;
pub use recover::{recover, recover_with, RecoverError, RecoverReport, RECOVERED_METADATA};
pub use scene::quad_frame_id;
pub use telemetry::{pb, DESCRIPTOR_SET, TELEMETRY_SCHEMAS, TELEMETRY_TOPICS};
pub use verify::{Crc, DamagedChunk, Integrity};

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
