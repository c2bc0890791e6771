//! # smqt-sim
//!
//! Closed-loop simulation of SmQT aerial tools (see `smqt-core` for the model and conventions:
//! NED world, FRD bodies, body→world rotations, body-frame angular velocities, SI units).
//!
//! - [`plant`]: the physics engines behind one interface — rapier3d multibody (reduced-coordinate
//!   spherical joints, cone limits enforced physically) and the reduced model (eqs. 4 + 5, RK4).
//! - [`actuator`], [`disturbance`], [`sensor`]: rotors with motor dynamics, tip forces, contact,
//!   wind and gusts, motion-capture-like sensing with noise and latency.
//! - [`scenario`], [`runner`], [`metrics`], [`record`]: scenario files (serde), the multi-rate
//!   closed-loop runner, metrics, and the recorder interface (implemented by [`mcap_log`]).
//! - [`mcap_log`]: the Foxglove-ready MCAP log, one file per job — the recorder (channels,
//!   rates, metadata), the 3D scene geometry (`/tf`, `/scene`, poses), the JSON telemetry and its
//!   inferred schemas, and the reader that rebuilds the frames.
#![forbid(unsafe_code)]

pub mod actuator;
pub mod disturbance;
pub mod mcap_log;
pub mod metrics;
pub mod plant;
pub mod presets;
pub mod record;
pub mod runner;
pub mod scenario;
pub mod sensor;
pub mod sizes;
