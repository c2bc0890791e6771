//! The options of an MCAP log: rates, chunking, compression, queue depth, drawing.

/// Options of [`super::McapRecorder`].
#[derive(Clone, Debug, PartialEq)]
pub struct McapOptions {
    /// Largest rate of `/tf` and dynamic `/scene` updates, in simulation time (Hz). Poses and
    /// telemetry are written for every recorded frame.
    pub viz_rate: f64,
    /// Period of the full scene (static geometry, paths) in simulation time (s).
    pub scene_period: f64,
    /// zstd level (1 = fastest). Default 3: on the f32-precision data of a log it gives 3.3 %
    /// smaller chunks than level 1 (1.846 → 1.786 MB for the 10-s `s3qt-pose`; level 5: 1.778).
    pub compression_level: u32,
    /// zstd worker threads besides the writer thread (0, the default: the writer thread
    /// compresses).
    pub compression_threads: u32,
    /// A chunk ends at the first frame boundary where it holds at least this many bytes of
    /// uncompressed records.
    pub chunk_size: u64,
    /// A chunk ends at the first frame boundary at least this long after its first message, in
    /// simulation time (s).
    pub chunk_duration: f64,
    /// Frames (and notes, metadata records) the simulation thread may queue ahead of the writer
    /// thread; when full, `record` waits.
    pub queue_depth: usize,
    /// Length scale of thrust arrows (m/N).
    pub thrust_arrow_scale: f64,
    /// Sampling period of the drawn reference path and tip trail, in simulation time (s).
    pub path_period: f64,
    /// Most points kept in each drawn path (when exceeded, every other point is dropped and the
    /// sampling period doubles).
    pub max_path_points: usize,
    /// Write a message index record per channel after each chunk (default `true`). Optional in
    /// the MCAP specification and 16 bytes per message, but Foxglove needs them: `@mcap/core`'s
    /// indexed reader refuses a chunk without them ("Chunks without message indexes are not
    /// currently supported"). Without them the project's reader (a linear read) still reads
    /// the whole file.
    pub message_indexes: bool,
}

impl Default for McapOptions {
    fn default() -> Self {
        Self {
            viz_rate: 50.0,
            scene_period: 0.5,
            compression_level: 3,
            compression_threads: 0,
            chunk_size: 1 << 20,
            chunk_duration: 1.0,
            queue_depth: 256,
            thrust_arrow_scale: 0.03,
            path_period: 0.05,
            max_path_points: 1000,
            message_indexes: true,
        }
    }
}
