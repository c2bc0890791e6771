//! `smqt check FILE`: a scenario file validated and compiled, nothing run.

use std::path::Path;

use crate::failure::Failure;
use crate::{input, print};

/// `smqt check`.
pub fn check(path: &Path, quiet: bool) -> Result<u8, Failure> {
    let (s, _) = input::load_scenario(path)?;
    if !quiet {
        let n = s.quad_count().map_err(|e| Failure::run(e.to_string()))?;
        let kind = s
            .controller_kind()
            .map_err(|e| Failure::run(e.to_string()))?;
        print::println(&format!(
            "ok: {}: scenario `{}` ({n} quadrotors, {} controller, {} allocator, {} engine, {} s{})",
            smqt_sim::show_path::show(path),
            smqt_sim::show_path::text(&s.name),
            kind.as_str(),
            s.allocator.kind.as_str(),
            format!("{:?}", s.engine).to_lowercase(),
            smqt_core::shown::Num(s.duration),
            if s.pass.is_some() { ", with pass criteria" } else { "" }
        ));
    }
    Ok(0)
}
