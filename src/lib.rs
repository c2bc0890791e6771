//! # smqt
//!
//! Facade of the smqt workspace: re-exports the crates so that cross-crate tests, benchmarks and
//! users can depend on one package.
//!
//! - [`core`] (`smqt-core`): model, reduced dynamics, actuation analysis, controllers, allocation,
//!   thrust-direction control — `no_std`, allocation-free.
//! - [`sim`] (`smqt-sim`): rapier and reduced-model plants, closed-loop runner, scenarios, MCAP logs.
#![forbid(unsafe_code)]

pub use smqt_core as core;
pub use smqt_sim as sim;
