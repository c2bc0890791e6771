//! The scenario layer's error ([`ScenarioError`], which names the field) and the value checks
//! of the fields that only the file format has (rates, sensors, plant options, disturbances,
//! pass criteria). Model, gains and trajectory values are checked by `smqt-core`'s constructors
//! and their errors mapped to the scenario key (see `model.rs`, `compile.rs`, `reference.rs`).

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

pub(crate) fn positive(path: &str, v: f64) -> Result<(), ScenarioError> {
    if !v.is_finite() {
        return Err(ScenarioError::new(
            path,
            format!("must be finite (got {v})"),
        ));
    }
    if v <= 0.0 {
        return Err(ScenarioError::new(path, format!("must be > 0 (got {v})")));
    }
    Ok(())
}

pub(super) fn non_negative(path: &str, v: f64) -> Result<(), ScenarioError> {
    if !v.is_finite() {
        return Err(ScenarioError::new(
            path,
            format!("must be finite (got {v})"),
        ));
    }
    if v < 0.0 {
        return Err(ScenarioError::new(path, format!("must be ≥ 0 (got {v})")));
    }
    Ok(())
}

pub(super) fn finite(path: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ScenarioError::new(
            path,
            format!("must be finite (got {v})"),
        ))
    }
}

pub(super) fn finite3(path: &str, v: &[f64; 3]) -> Result<(), ScenarioError> {
    for (k, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(ScenarioError::new(
                format!("{path}[{k}]"),
                format!("must be finite (got {x})"),
            ));
        }
    }
    Ok(())
}
