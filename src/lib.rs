//! # smqt
//!
//! Facade of the smqt workspace: re-exports the crates so that cross-crate tests, benchmarks and
//! users can depend on one package.
//!
//! - [`core`] (`smqt-core`): model, reduced dynamics, actuation analysis, controllers, allocation,
//!   thrust-direction control — `no_std`, allocation-free.
//! - [`sim`] (`smqt-sim`): rapier and reduced-model plants, closed-loop runner, scenarios, MCAP logs.
#![forbid(unsafe_code)]
// No unwrap, expect or panic outside tests (issue #21): an error is a value the caller handles.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub use smqt_core as core;
pub use smqt_sim as sim;
