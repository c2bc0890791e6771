//! # smqt-sim
//!
//! Closed-loop simulation of SmQT aerial tools (see `smqt-core` for the model and conventions:
//! NED world, FRD bodies, body→world rotations, body-frame angular velocities, SI units).
//!
//! - [`plant`]: the physics engines behind one interface — rapier3d multibody (reduced-coordinate
//!   spherical joints, cone limits enforced physically) and the reduced model (eqs. 4 + 5, RK4).
//! - [`actuator`], [`disturbance`], [`sensor`]: rotors with motor dynamics, tip forces, contact,
//!   wind and gusts, motion-capture-like sensing with noise and latency.
//! - [`scenario`], [`runner`], [`closed_loop`], [`tick`], [`metrics`], [`summary`], [`record`]:
//!   scenario files (serde) and their compilation, the runner, the one closed loop, the one
//!   control tick (shared with `smqt fly`), metrics and the end-of-run summary (one accumulator
//!   each), and the recorder interface (implemented by [`mcap_log`]).
//! - [`mcap_log`]: the Foxglove-ready MCAP log, one file per job — the recorder (channels,
//!   rates, metadata), the 3D scene geometry (`/tf`, `/scene`, poses), the JSON telemetry and its
//!   inferred schemas, and the reader that rebuilds the frames.
//!
//! ## From a scenario to a run
//! 1. **A scenario becomes a run configuration** in [`scenario`]: a file or built-in is parsed
//!    into a [`scenario::Scenario`] (serde, the file format), and
//!    [`scenario::Scenario::compile`] validates it once into a [`scenario::CompiledScenario`] —
//!    the typed [`scenario::RunConfig`]`<N>` for its number of quadrotors (the size dispatch is
//!    [`sizes`]' `with_quad_count!`, reached through `with_run_config!`).
//! 2. **A run steps** in [`closed_loop`]: [`closed_loop::ClosedLoop`]`<N>` is built from a
//!    `RunConfig` and owns the plant, the sensors, the disturbances, the scenario's controller and
//!    allocator, the attitude loop and the metrics; [`closed_loop::ClosedLoop::step`] is one
//!    control period for a [`closed_loop::ToolCommand`] (the scenario's controller, a wrench, or
//!    thrusts Γ) and returns its [`record::Frame`]. Nothing else steps a plant in closed loop.
//! 3. **The runner** ([`runner::run_scenario`], [`runner::run_to_memory`]) compiles, loops over
//!    `step` with the scenario's controller until the duration is simulated (or the stop flag is
//!    raised), and gives the recorder its run info, notes and finish. The CLI's `smqt run`,
//!    Python's `smqt.run` and the benchmarks call the runner; Python's `smqt.Simulation` calls
//!    `ClosedLoop::step` itself.
#![forbid(unsafe_code)]
// No unwrap, expect or panic outside tests (issue #21): an error is a value the caller handles.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod actuator;
pub mod closed_loop;
pub mod config;
pub mod design_opt;
pub mod disturbance;
pub mod error;
pub mod input_file;
pub mod mcap_log;
pub mod metrics;
pub mod output_file;
pub mod plant;
pub mod preflight;
pub mod presets;
pub mod record;
pub mod runner;
pub mod scenario;
pub mod sensor;
pub mod show_path;
pub mod sizes;
#[cfg(feature = "study")]
pub mod study;
pub mod summary;
pub mod tick;
