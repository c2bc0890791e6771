//! `smqt.design.optimize` (python/smqt/design.py): the design optimisation of
//! `smqt design --optimize` ([`smqt_sim::design_opt`]), its result the CLI's `--json` object.

use std::path::Path;

use pyo3::prelude::*;

use crate::errors;

/// Optimises the design of `source`: a design file's path, or, with `text`, the name its
/// messages give to the design text `text`. Returns the outcome as JSON (the object
/// `smqt design --optimize --json` prints) and the best design as a scenario file (what `-o`
/// writes). A bad design file raises ConfigError with the CLI's located message
/// (`FILE:LINE:COL: key: reason`, excerpt, hint); a failed search SimulationError.
#[pyfunction]
#[pyo3(signature = (source, text=None))]
pub fn design_optimize(
    py: Python<'_>,
    source: std::path::PathBuf,
    text: Option<String>,
) -> PyResult<(String, String)> {
    let (name, text) = match text {
        Some(t) => (source.display().to_string(), t),
        None => {
            let path: &Path = &source;
            let t = smqt_sim::input_file::text(path)
                .map_err(|e| errors::config(format!("{}: {e}", smqt_sim::show_path::show(path))))?;
            (smqt_sim::show_path::show(path).to_string(), t)
        }
    };
    let (spec, plan) =
        smqt_sim::design_opt::parse(&name, &text).map_err(|d| errors::config(d.to_string()))?;
    let outcome = py
        .detach(|| smqt_sim::design_opt::optimize(&spec, &plan))
        .map_err(errors::simulation)?;
    let scenario =
        smqt_sim::design_opt::scenario_toml(&spec, &outcome).map_err(errors::simulation)?;
    let json = serde_json::to_string(&outcome).map_err(|e| errors::simulation(e.to_string()))?;
    Ok((json, scenario))
}
