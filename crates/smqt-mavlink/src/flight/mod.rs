//! `smqt fly`: a flight as a state machine with safety limits and aborts.
//!
//! - [`config`]: the flight file (FLIGHT.toml): vehicles, mocap, scenario, safety limits.
//! - [`reference`]: the ramp from the measured rest pose to the mission's reference and back.
//! - [`machine`]: the flight's state machine, pure (time and observations passed in), every
//!   transition with its reason.
//! - [`links_log`]: the links' state as the log's `/flight/links` channel (JSON, 10 Hz).
//! - [`run`]: the real-time loop over the links: mocap → controller → allocator → setpoints,
//!   the machine's commands, the log.
//! - [`truth`]: a flight's true tip error from the log of the SITL it flew against (`smqt truth`).

pub mod config;
pub mod links_log;
pub mod machine;
pub mod phase;
pub mod reference;
pub mod run;
pub mod truth;
