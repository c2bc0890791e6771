//! `smqt scenarios`: the built-in scenarios, one line each, as JSON, or one as a scenario file.

use smqt_sim::scenario;

use crate::failure::Failure;
use crate::{input, print};

/// `smqt scenarios`: one line each, or JSON, or one built-in as TOML.
pub fn list_scenarios(json: bool, toml_of: Option<&str>) -> Result<u8, Failure> {
    if let Some(name) = toml_of {
        let s = input::builtin(name)?;
        let text = s
            .to_commented_toml()
            .map_err(|e| Failure::run(e.to_string()))?;
        print::write_stdout(&text);
        return Ok(0);
    }
    let mut rows = Vec::new();
    for name in scenario::builtin_names() {
        let s = input::builtin(name)?;
        let n = s.quad_count().map_err(|e| Failure::run(e.to_string()))?;
        let kind = s
            .controller_kind()
            .map_err(|e| Failure::run(e.to_string()))?;
        rows.push(serde_json::json!({
            "name": s.name,
            "description": s.description,
            "quadrotors": n,
            "controller": kind.as_str(),
            "allocator": s.allocator.kind.as_str(),
            "duration": s.duration,
        }));
    }
    if json {
        print::println(
            &serde_json::to_string_pretty(&rows).map_err(|e| Failure::run(e.to_string()))?,
        );
    } else {
        let w = rows
            .iter()
            .map(|r| r["name"].as_str().unwrap_or("").len())
            .max()
            .unwrap_or(0);
        for r in &rows {
            print::println(&format!(
                "{:<w$}  {} quads, {}, {:>4} s  {}",
                r["name"].as_str().unwrap_or(""),
                r["quadrotors"],
                r["controller"].as_str().unwrap_or(""),
                r["duration"],
                r["description"].as_str().unwrap_or("")
            ));
        }
    }
    Ok(0)
}
