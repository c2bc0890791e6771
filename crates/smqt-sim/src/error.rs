//! The crate's errors, at the bottom of its layers: [`ScenarioError`] (a value of a scenario or
//! of its run configuration is invalid; it names the scenario key) and [`RunError`] (why a run
//! failed), shared by the configuration, the tick, the closed loop and the runner.

use crate::plant::SimError;
use crate::record::RecordError;

/// A scenario value is invalid; `path` names the field (dotted, with `[i]` indices).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ScenarioError {
    /// The field, e.g. `rates.physics`.
    pub path: String,
    /// What is wrong, with the offending value.
    pub message: String,
}

impl ScenarioError {
    /// An error at `path`.
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            message: message.into(),
        }
    }
}

impl ScenarioError {
    /// An error at `path` from a `smqt-core` error, whose `Display` starts with its own field
    /// name (`"{field}: …"`): that prefix is replaced by the scenario key `path`.
    pub(crate) fn from_core(path: impl Into<String>, error: &impl core::fmt::Display) -> Self {
        let text = error.to_string();
        let message = match text.split_once(": ") {
            Some((_, m)) => m.to_owned(),
            None => text,
        };
        Self::new(path, message)
    }
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario is invalid (names the field).
    #[error("invalid scenario: {0}")]
    Scenario(#[from] ScenarioError),
    /// The control stack could not be built from valid-looking values.
    #[error("cannot build the controller: {0}")]
    Build(String),
    /// The plant refused its configuration or an input.
    #[error("plant: {0}")]
    Plant(SimError),
    /// The simulation diverged (NaN, runaway state, tip error or tilt past the bounds).
    #[error("run diverged at t = {} s: {what}", smqt_core::shown::fixed(*.time, 4))]
    Diverged {
        /// simulated time (s)
        time: f64,
        /// what diverged
        what: String,
    },
    /// A [`ClosedLoop`] was stepped after it stopped (a failed period, or the end of its
    /// duration); `what` says why it stopped.
    #[error("the closed loop stopped at t = {} s ({what}); build a new one to run again", smqt_core::shown::fixed(*.time, 4))]
    Halted {
        /// simulated time of the stop (s)
        time: f64,
        /// why it stopped (the first error's message)
        what: String,
    },
    /// The recorder failed.
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// `v` must be finite and > 0; the error names `path`.
pub(crate) fn positive(path: &str, v: f64) -> Result<(), ScenarioError> {
    if !v.is_finite() {
        return Err(ScenarioError::new(
            path,
            format!("must be finite (got {})", smqt_core::shown::Num(v)),
        ));
    }
    if v <= 0.0 {
        return Err(ScenarioError::new(
            path,
            format!("must be > 0 (got {})", smqt_core::shown::Num(v)),
        ));
    }
    Ok(())
}
