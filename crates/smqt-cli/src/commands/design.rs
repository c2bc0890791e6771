//! `smqt design`: actuation rank, force closure and capability of a model ([`crate::design_report`]);
//! `smqt design --optimize DESIGN.toml`: the design optimisation ([`smqt_sim::design_opt`],
//! report [`crate::optimize_report`]).

use std::path::Path;

use crate::design_report as dz;
use crate::failure::Failure;
use crate::output::Output;
use crate::{input, optimize_report, print};

/// `smqt design`.
pub fn design(
    model: Option<&Path>,
    preset: Option<&str>,
    json: bool,
    opts: &dz::AnalysisOptions,
) -> Result<u8, Failure> {
    if !(opts.max_tilt_deg >= 0.0 && opts.max_tilt_deg < 90.0) || opts.tilt_steps < 2 {
        return Err(Failure::input(
            "--max-tilt-deg must be in [0, 90) and --tilt-steps at least 2",
        ));
    }
    let (m, name) = match (model, preset) {
        (_, Some(p)) => (dz::preset(p).map_err(Failure::input)?, p.to_owned()),
        (Some(path), None) => (
            input::load_model(path)?,
            smqt_sim::show_path::show(path).to_string(),
        ),
        (None, None) => return Err(Failure::input("give a model file or --preset NAME")),
    };
    let r = dz::report(&m, opts);
    if json {
        print::println(&serde_json::to_string_pretty(&r).map_err(|e| Failure::run(e.to_string()))?);
    } else {
        print::write_stdout(&dz::render(&r, &name));
    }
    // an analysis the solver could not finish is a failed run (exit 3), after its report
    if let Some(why) = &r.analysis_error {
        return Err(Failure::run(format!(
            "the analysis of {name} failed: {why}"
        )));
    }
    Ok(0)
}

/// `smqt design --optimize FILE [-o best.toml] [--json]`: exit 2 for a bad design file or an
/// unwritable output (checked before the search), 3 if the search fails.
pub fn optimize(
    path: &Path,
    output: Option<&Path>,
    json: bool,
    quiet: bool,
) -> Result<u8, Failure> {
    let text = input::read_text(path)?;
    let file = smqt_sim::show_path::show(path).to_string();
    let (spec, plan) =
        smqt_sim::design_opt::parse(&file, &text).map_err(|d| Failure::input(d.to_string()))?;
    let out = output
        .map(|p| Output::prepare(p, "design scenario"))
        .transpose()?;
    let outcome = smqt_sim::design_opt::optimize(&spec, &plan).map_err(Failure::run)?;
    if let (Some(out), Some(target)) = (out, output) {
        let text = smqt_sim::design_opt::scenario_toml(&spec, &outcome).map_err(Failure::run)?;
        std::fs::write(out.write_path(), text).map_err(|e| {
            Failure::run(format!(
                "writing the design scenario {} failed: {}",
                smqt_sim::show_path::show(target),
                crate::output::cause(&e)
            ))
        })?;
        out.commit()?;
    }
    if json {
        print::println(
            &serde_json::to_string_pretty(&outcome).map_err(|e| Failure::run(e.to_string()))?,
        );
    } else if !quiet {
        print::write_stdout(&optimize_report::render(&outcome, &spec.name));
    }
    Ok(0)
}
