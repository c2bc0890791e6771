//! Scenario and model files: TOML in, located errors out (see [`smqt_sim::scenario::diagnostic`]).
//!
//! Parsing keeps the `toml` crate's spans, so an unknown key or a wrong type points at the text;
//! validation (`Scenario::validate`, which names the field) is mapped back to the text through a
//! [`diag::SpanIndex`]. Every error carries `file:line:column`, the key path and a hint. The
//! locating is the library's ([`Scenario::from_toml_source`]), shared with Python.

use std::path::Path;

use serde::Deserialize;
use smqt_sim::scenario::{self, ModelSpec, Scenario, ScenarioError};
use smqt_sim::sizes::AnyModel;

use crate::failure::Failure;
use smqt_sim::scenario::diagnostic::{self as diag, locate_validation, toml_diagnostic};

/// Reads a file (at most `SMQT_MAX_INPUT_BYTES`: [`smqt_sim::input_file`]), or fails with a
/// clear message (exit code 2).
pub fn read_text(path: &Path) -> Result<String, Failure> {
    smqt_sim::input_file::read_text(path, smqt_sim::input_file::Kind::Text)
        .map_err(|e| Failure::input(e.to_string()))
}

/// Parses and validates a scenario file. The error is the located diagnostic (exit code 2).
pub fn load_scenario(path: &Path) -> Result<(Scenario, String), Failure> {
    let text = read_text(path)?;
    let file = smqt_sim::show_path::show(path).to_string();
    let s = parse_scenario(&file, &text)?;
    Ok((s, text))
}

/// [`load_scenario`] on text.
pub fn parse_scenario(file: &str, text: &str) -> Result<Scenario, Failure> {
    Scenario::from_toml_source(file, text).map_err(|d| Failure::input(d.to_string()))
}

/// The built-in called `name`, or an error listing the valid names.
pub fn builtin(name: &str) -> Result<Scenario, Failure> {
    scenario::builtin(name).ok_or_else(|| {
        let names = scenario::builtin_names();
        let mut msg = format!(
            "unknown built-in scenario `{}`; valid names: {}",
            smqt_sim::show_path::text(name),
            names.join(", ")
        );
        if let Some(c) = diag::closest(name, names.iter().copied()) {
            msg.push_str(&format!(" (did you mean `{c}`?)"));
        }
        Failure::input(msg)
    })
}

/// The scenario a command names: `--builtin NAME` (which wins) or a scenario file.
pub fn scenario_from(file: Option<&Path>, builtin_name: Option<&str>) -> Result<Scenario, Failure> {
    match (file, builtin_name) {
        (_, Some(name)) => builtin(name),
        (Some(path), None) => Ok(load_scenario(path)?.0),
        (None, None) => Err(Failure::input("give a scenario file or --builtin NAME")),
    }
}

/// `--duration`: a positive, finite number of seconds.
pub fn check_duration(d: f64) -> Result<f64, Failure> {
    if d.is_finite() && d > 0.0 {
        Ok(d)
    } else {
        Err(Failure::input(format!(
            "--duration must be a positive number of seconds (got {})",
            smqt_core::shown::Num(d)
        )))
    }
}

#[derive(Deserialize)]
struct WithModel {
    model: ModelSpec,
}

/// Loads a model for `smqt design`: a scenario file (its `[model]` table) or a file holding the
/// model keys at the top level (`preset`, `attachments`, `tool`, …).
pub fn load_model(path: &Path) -> Result<AnyModel, Failure> {
    let text = read_text(path)?;
    let file = smqt_sim::show_path::show(path).to_string();
    let has_model_table = toml::from_str::<toml::Table>(&text)
        .map_err(|e| Failure::input(diag::from_toml_error(&file, &text, &e).to_string()))?
        .get("model")
        .is_some_and(|v| v.is_table());
    let (spec, prefix) = if has_model_table {
        let w: WithModel = toml::from_str(&text)
            .map_err(|e| Failure::input(toml_diagnostic(&file, &text, &e).to_string()))?;
        (w.model, "")
    } else {
        let m: ModelSpec = toml::from_str(&text)
            .map_err(|e| Failure::input(diag::from_toml_error(&file, &text, &e).to_string()))?;
        (m, "model.")
    };
    let located =
        |e: ScenarioError| Failure::input(locate_validation(&file, &text, &e, prefix).to_string());
    AnyModel::from_spec(&spec).map_err(located)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        parse_scenario("t.toml", text).unwrap_err().message
    }

    const GOOD: &str = "duration = 2.0\n[model]\npreset = \"s3qt\"\n[reference]\nkind = \"hold\"\ntip = [0.0, 0.0, -1.0]\n";

    #[test]
    fn good_file_parses() {
        assert!(parse_scenario("t.toml", GOOD).is_ok());
    }

    #[test]
    fn unknown_key_has_line_column_path_hint() {
        let text = GOOD.replace("[reference]", "[rates]\nphysiks = 1000.0\n[reference]");
        let e = err(&text);
        assert!(
            e.starts_with("t.toml:5:1: rates.physiks: unknown field `physiks`"),
            "{e}"
        );
        assert!(e.contains("did you mean `physics`?"), "{e}");
    }

    #[test]
    fn wrong_type_is_located() {
        let text = GOOD.replace("duration = 2.0", "duration = \"long\"");
        let e = err(&text);
        assert!(e.starts_with("t.toml:1:12: duration: invalid type"), "{e}");
    }

    #[test]
    fn out_of_range_is_located() {
        let text = GOOD.replace("[reference]", "[rates]\ncontrol = -5.0\n[reference]");
        let e = err(&text);
        assert!(
            e.starts_with("t.toml:5:11: rates.control: must be > 0"),
            "{e}"
        );
        assert!(e.contains("hint"), "{e}");
    }

    /// Issue #11 item 6: a wrong-length vector in the tagged `[reference]` table points at its
    /// key, not at the table's header.
    #[test]
    fn wrong_length_tip_points_at_the_key() {
        let text = GOOD.replace("tip = [0.0, 0.0, -1.0]", "tip = [0.0, -1.0]");
        let e = err(&text);
        assert!(
            e.starts_with(
                "t.toml:6:7: reference.tip: invalid length 2, expected an array of length 3"
            ),
            "{e}"
        );
    }

    /// Issue #11 item 6: `[model.quadrotor]` values point at their key (no "comes from a
    /// default"); a typo `phi` is offered `phi_deg`.
    #[test]
    fn model_quadrotor_values_point_at_the_key_and_phi_gets_phi_deg() {
        let text = GOOD.replace(
            "preset = \"s3qt\"",
            "preset = \"s3qt\"\n[model.quadrotor]\narm_length = 0.0",
        );
        let e = err(&text);
        assert!(
            e.starts_with(
                "t.toml:5:14: model.quadrotor.arm_length: must be positive and finite (got 0)"
            ),
            "{e}"
        );
        assert!(!e.contains("comes from a default"), "{e}");
        let text = GOOD.replace(
            "preset = \"s3qt\"",
            "preset = \"s3qt\"\n[[model.attachments]]\nr = [0.3, 0.0, 0.0]\np = [0.0, 0.0, -1.0]\nphi = 30.0",
        );
        let e = err(&text);
        assert!(e.contains("did you mean `phi_deg`?"), "{e}");
    }

    #[test]
    fn unknown_builtin_lists_names() {
        let e = builtin("s3qt-pos").unwrap_err().message;
        assert!(
            e.contains("s2qt-rectangle") && e.contains("did you mean `s3qt-pose`"),
            "{e}"
        );
    }
}
