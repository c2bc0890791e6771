//! The value checks of the fields that only the file format has (rates, sensors, plant options, disturbances,
//! pass criteria). Model, gains and trajectory values are checked by `smqt-core`'s constructors
//! and their errors mapped to the scenario key (see `model.rs`, `compile.rs`, `reference.rs`).
//! The error, [`ScenarioError`], lives at the bottom of the crate ([`crate::error`]).

use crate::error::ScenarioError;

pub(crate) use crate::error::positive;

pub(super) fn non_negative(path: &str, v: f64) -> Result<(), ScenarioError> {
    if !v.is_finite() {
        return Err(ScenarioError::new(
            path,
            format!("must be finite (got {})", smqt_core::shown::Num(v)),
        ));
    }
    if v < 0.0 {
        return Err(ScenarioError::new(
            path,
            format!("must be ≥ 0 (got {})", smqt_core::shown::Num(v)),
        ));
    }
    Ok(())
}

pub(super) fn finite(path: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ScenarioError::new(
            path,
            format!("must be finite (got {})", smqt_core::shown::Num(v)),
        ))
    }
}

pub(super) fn finite3(path: &str, v: &[f64; 3]) -> Result<(), ScenarioError> {
    for (k, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(ScenarioError::new(
                format!("{path}[{k}]"),
                format!("must be finite (got {})", smqt_core::shown::Num(*x)),
            ));
        }
    }
    Ok(())
}
