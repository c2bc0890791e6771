//! `smqt design`: actuation rank, force closure and capability of a model ([`crate::design_report`]);
//! `smqt design --optimize DESIGN.toml`: the design optimisation ([`smqt_sim::design_opt`],
//! report [`crate::optimize_report`]). With `--plot-dir DIR`, either also draws the force
//! envelope ([`crate::envelope_plot`]): of the model, or of the start and best designs.

use std::path::{Path, PathBuf};

use smqt_sim::design_opt::envelope::{self, SPHERE_POINTS};

use crate::design_report as dz;
use crate::envelope_plot::{Guaranteed, PlotDesign, PlotFiles};
use crate::failure::Failure;
use crate::output::Output;
use crate::{input, optimize_report, print};

/// Says which figures were written (on stdout, after the report; not with `--json` or `-q`).
fn say_written(paths: &[PathBuf], json: bool, quiet: bool) {
    if !(json || quiet) {
        for p in paths {
            print::println(&format!("wrote {}", smqt_sim::show_path::show(p)));
        }
    }
}

/// `smqt design [--plot-dir DIR]`: quiet without `--json`, the report is not computed (only
/// the envelope, when asked for).
pub fn design(
    model: Option<&Path>,
    preset: Option<&str>,
    (json, quiet): (bool, bool),
    plot_dir: Option<&Path>,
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
    // the figures' folder is checked before the analysis
    let plots = plot_dir.map(PlotFiles::prepare).transpose()?;
    let r = (json || !quiet).then(|| dz::report(&m, opts));
    if let Some(r) = &r {
        if json {
            print::println(
                &serde_json::to_string_pretty(r).map_err(|e| Failure::run(e.to_string()))?,
            );
        } else {
            print::write_stdout(&dz::render(r, &name));
        }
    }
    if let Some(plots) = plots {
        let e = envelope::envelopes(&m).map_err(Failure::run)?;
        let least = e.sphere.min().map(|(a, _)| a);
        let design = PlotDesign {
            label: name.clone(),
            envelopes: &e,
            guaranteed: least.filter(|_| e.sphere.hovers).map(|value| Guaranteed {
                value,
                over: format!("the {SPHERE_POINTS}-point sphere"),
            }),
        };
        let title = format!("Force envelope of {name} (tool level)");
        say_written(&plots.write(&[design], &title, &[], None, "")?, json, quiet);
    }
    // an analysis the solver could not finish is a failed run (exit 3), after its report
    if let Some(why) = r.as_ref().and_then(|r| r.analysis_error.as_ref()) {
        return Err(Failure::run(format!(
            "the analysis of {name} failed: {why}"
        )));
    }
    Ok(0)
}

/// `smqt design --optimize FILE [-o best.toml] [--plot-dir DIR] [--json]`: exit 2 for a bad
/// design file or an unwritable output or plot folder (checked before the search), 3 if the
/// search fails.
pub fn optimize(
    path: &Path,
    (output, plot_dir): (Option<&Path>, Option<&Path>),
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
    let plots = plot_dir
        .map(|d| PlotFiles::prepare_with_front(d, spec.pareto.is_some()))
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
    if let Some(plots) = plots {
        let written = plot_optimisation(plots, &spec, outcome.quadrotors, &outcome)?;
        say_written(&written, json, quiet);
    }
    Ok(0)
}

/// The envelopes of the start and the best design, their guaranteed forces the report's.
fn plot_optimisation(
    plots: PlotFiles,
    spec: &smqt_sim::design_opt::spec::DesignFile,
    n: usize,
    outcome: &smqt_sim::design_opt::Outcome,
) -> Result<Vec<PathBuf>, Failure> {
    let start = smqt_sim::design_opt::start_spec(spec, n);
    let before = envelope::envelopes_of_spec(&start).map_err(Failure::run)?;
    let after = envelope::envelopes_of_spec(&outcome.model).map_err(Failure::run)?;
    let over = format!("the objective's {} directions", outcome.directions.len());
    let guaranteed = |g: Option<f64>| {
        g.map(|value| Guaranteed {
            value,
            over: over.clone(),
        })
    };
    let designs = [
        PlotDesign {
            label: "start design".into(),
            envelopes: &before,
            guaranteed: guaranteed(outcome.before.guaranteed),
        },
        PlotDesign {
            label: "best design".into(),
            envelopes: &after,
            guaranteed: guaranteed(outcome.after.guaranteed),
        },
    ];
    let title = format!(
        "Force envelope of {} before and after optimisation ({}, seed {}, {} evaluations; tool level)",
        smqt_sim::show_path::text(&spec.name),
        outcome.algorithm,
        outcome.seed,
        outcome.evaluations
    );
    let front_title = format!(
        "Pareto front of {}: guaranteed tip force against {} ({}, N = {})",
        smqt_sim::show_path::text(&spec.name),
        outcome
            .front_objective
            .as_ref()
            .map_or("force-closure margin", |g| g.label.as_str()),
        outcome.algorithm,
        outcome.quadrotors
    );
    plots.write(
        &designs,
        &title,
        &outcome.front,
        outcome.front_objective.as_ref(),
        &front_title,
    )
}
