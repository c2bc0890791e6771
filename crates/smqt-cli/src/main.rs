//! `smqt`: scenario files in; Foxglove-ready MCAP logs, summaries and plots out.
//!
//! Exit codes: 0 success; 1 the scenario's pass criteria failed; 2 bad input (usage, scenario
//! file, unknown name, unwritable output); 3 the run failed (diverged, recorder error);
//! 130 interrupted (Ctrl-C), with the log finished and readable.
//!
//! A closed stdout (`smqt check FILE | head -1`, a broken pipe) is a quiet end of the output, not
//! a failure: the command finishes and exits with its own code above (no panic, no message, no
//! 141 or death by SIGPIPE), so a run still writes its log and `set -o pipefail` sees the
//! command's verdict. Any other error writing stdout (a full disk) is printed as `error: …` and
//! turns an exit code of 0 into 2 (unwritable output). See [`print`].
#![forbid(unsafe_code)]
// No unwrap, expect or panic outside tests (issue #21): an error is a value the caller handles.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

mod commands;
mod design_report;
mod envelope_plot;
mod failure;
mod figure;
mod input;
mod log_summary;
mod optimize_report;
mod output;
mod print;
mod signals;
mod xy_figure;

use commands::{
    check, design, fly, plot, recover, run, scenarios, sitl, summary, sweep, sweep_plot, truth,
};

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

const EXAMPLES: &str = "\
Examples:
  smqt scenarios                                   list the built-in scenarios
  smqt run --builtin s2qt-rectangle -o rect.mcap   run the paper's Fig. 5 and log it
  smqt run scenarios/s3qt-pose.toml -o pose.mcap   run a scenario file
  smqt run --builtin s3qt-gust --no-log --json     metrics only, as JSON
  smqt check my-scenario.toml                      validate a file without running it
  smqt design --preset s3qt                        actuation rank, force closure, capability
  smqt design --optimize designs/s3qt-optimize.toml -o best.toml   optimise the attachments
  smqt design --optimize designs/s3qt-optimize.toml --plot-dir plots   and draw the force envelope
  smqt summary rect.mcap                           the end-of-run summary, from a log
  smqt plot rect.mcap -o rect.png                  tracking errors, attitude, thrusts, cone margins

Open a log in Foxglove (app or browser): File > Open local file > LOG.mcap, then
Layout > Import from file > scenarios/foxglove-layout.json for the 3D scene and plots.";

/// Aerial tool operation with quadrotors as rotating thrust generators: run scenarios to
/// Foxglove-ready MCAP logs, check scenario files, analyse designs, summarise and plot logs.
#[derive(Parser, Debug)]
#[command(name = "smqt", version, about, after_help = EXAMPLES)]
struct Cli {
    /// Print nothing but errors: no progress bar, no table or report on stdout; output asked for
    /// with `--json` or `--toml` is still printed.
    #[arg(short, long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scenario (a TOML file or a built-in) and log it to MCAP.
    #[command(
        after_help = "Examples:\n  smqt run --builtin s2qt-rectangle -o rect.mcap\n  smqt run scenarios/s3qt-pose.toml -o pose.mcap --duration 5\n  smqt run --builtin s2qt-gust --no-log --json"
    )]
    Run(RunArgs),
    /// List the built-in scenarios, one line each.
    #[command(
        after_help = "Examples:\n  smqt scenarios\n  smqt scenarios --toml s3qt-pose > my-pose.toml"
    )]
    Scenarios {
        /// Print as JSON.
        #[arg(long)]
        json: bool,
        /// Print one built-in as a scenario file (every default filled in).
        #[arg(long, value_name = "NAME")]
        toml: Option<String>,
    },
    /// Validate a scenario file without running it.
    #[command(after_help = "Example:\n  smqt check scenarios/s2qt-rectangle.toml")]
    Check {
        /// The scenario file.
        scenario: PathBuf,
    },
    /// Actuation rank and missing direction (Prop. 1), force closure and capability of a design.
    #[command(
        after_help = "Examples:\n  smqt design --preset s2qt-prototype\n  smqt design scenarios/s3qt-pose.toml --json\n  smqt design --optimize designs/s3qt-optimize.toml -o best.toml --plot-dir plots"
    )]
    Design(DesignArgs),
    /// The end-of-run summary, recomputed from a log.
    #[command(after_help = "Example:\n  smqt summary rect.mcap --json")]
    Summary {
        /// The log (written by `smqt run`).
        log: PathBuf,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Plot tracking errors, tool attitude, thrust magnitudes and cone margins (like Figs. 5-7).
    #[command(
        after_help = "Examples:\n  smqt plot rect.mcap -o rect.png\n  smqt plot rect.mcap -o rect.svg"
    )]
    Plot {
        /// The log (written by `smqt run`).
        log: PathBuf,
        /// The figure: FIG.png or FIG.svg.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Finish a log cut short (a killed run's NAME.mcap.XXXXXX.partial): a copy with summary
    /// section, indexes and the run summary.
    #[command(
        after_help = "Example:\n  smqt recover pose.mcap.k3J9aB.partial -o pose.mcap\n  smqt summary pose.mcap"
    )]
    Recover {
        /// The log to recover (cut short or finished).
        input: PathBuf,
        /// The finished copy (written beside as a temporary file, renamed when done).
        #[arg(short, long, value_name = "OUT.mcap")]
        output: PathBuf,
    },
    /// The true tip error of a flight's mission, from the log of the SITL it flew against
    /// (both logs written with `-o`; the flight's mocap clock offset pairs their clocks).
    #[command(
        after_help = "Example:\n  smqt sitl --builtin s2qt-rectangle -o sitl.mcap &\n  smqt fly flight.toml -o flight.mcap\n  smqt truth flight.mcap --sitl sitl.mcap --json"
    )]
    Truth {
        /// The flight's log (written by `smqt fly -o`).
        flight: PathBuf,
        /// The log of the SITL it flew against (written by `smqt sitl -o`).
        #[arg(long, value_name = "SITL.mcap")]
        sitl: PathBuf,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Run every run of a study (a parameter sweep or Monte Carlo) to a Parquet table.
    #[command(
        after_help = "Examples:\n  smqt sweep studies/s2qt-robustness.toml -o robust.parquet\n  smqt sweep STUDY.toml -o r.parquet --workers 2\n  smqt sweep STUDY.toml --check\n\nCtrl-C keeps the finished rows: the table is finished and valid.\nStudy files: studies/README.md."
    )]
    Sweep(SweepArgs),
    /// Plot a study's metric against one axis (line with spread) or two (heatmap); `--metric
    /// pass` draws the pass rate (pass/fail map).
    #[command(
        name = "sweep-plot",
        after_help = "Examples:\n  smqt sweep-plot r.parquet -o r.png --x sensors.latency --metric tip_rms\n  smqt sweep-plot r.parquet -o r.svg --x disturbances.wind.gusts[0].peak[1] --y sensors.latency --metric pass"
    )]
    SweepPlot {
        /// The results (written by `smqt sweep` or `smqt.sweep`).
        results: PathBuf,
        /// The figure: FIG.png or FIG.svg.
        #[arg(short, long)]
        output: PathBuf,
        /// The horizontal axis (a column: an axis's key path).
        #[arg(long, value_name = "AXIS")]
        x: String,
        /// A vertical axis: a heatmap of the metric over both.
        #[arg(long, value_name = "AXIS")]
        y: Option<String>,
        /// The metric column (e.g. tip_rms), or `pass` for the pass rate.
        #[arg(long, value_name = "METRIC")]
        metric: String,
    },
    /// Software in the loop: the scenario's plant in real time (or lock-step), each quadrotor a
    /// MAVLink vehicle on its own UDP port behaving like PX4 in offboard.
    #[command(after_help = sitl::AFTER_HELP)]
    Sitl(sitl::SitlArgs),
    /// Fly a tool with real (or SITL) vehicles over MAVLink: preflight, arm, offboard, ramp,
    /// mission, land; aborts to land on any safety limit. Logged to MCAP like a simulation.
    #[command(after_help = fly::AFTER_HELP)]
    Fly(fly::FlyArgs),
}

#[derive(Args, Debug)]
struct SweepArgs {
    /// The study file (TOML; see studies/README.md).
    study: PathBuf,
    /// The Parquet table to write (one row per run).
    #[arg(
        short,
        long,
        value_name = "RESULTS.parquet",
        required_unless_present = "check"
    )]
    output: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    workers: Option<usize>,
    /// Check the study and compile every run's scenario; run nothing.
    #[arg(long)]
    check: bool,
    /// Which runs keep their MCAP log (overrides the study): none, failing, all.
    #[arg(long, value_name = "WHICH")]
    keep_logs: Option<String>,
    /// Where kept logs go (overrides the study's log_dir).
    #[arg(long, value_name = "DIR")]
    log_dir: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct RunArgs {
    /// The scenario file (TOML; see scenarios/README.md).
    #[arg(required_unless_present = "builtin", conflicts_with = "builtin")]
    scenario: Option<PathBuf>,
    /// Run a built-in scenario instead (see `smqt scenarios`).
    #[arg(long, value_name = "NAME")]
    builtin: Option<String>,
    /// The MCAP log to write (default: NAME.mcap in the current directory).
    #[arg(short, long, value_name = "LOG.mcap")]
    output: Option<PathBuf>,
    /// Do not write a log (metrics only).
    #[arg(long, conflicts_with = "output")]
    no_log: bool,
    /// Override the scenario's duration (s, > 0).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true, value_parser = positive_seconds)]
    duration: Option<f64>,
    /// Override the scenario's random seed (an integer from 0 to 2^64 - 1).
    #[arg(long, allow_negative_numbers = true, value_parser = seed)]
    seed: Option<u64>,
    /// Print the summary as JSON (on stdout).
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct DesignArgs {
    /// A model or scenario file (TOML).
    #[arg(required_unless_present_any = ["preset", "optimize"], conflicts_with = "preset")]
    model: Option<PathBuf>,
    /// Optimise the attachment geometry of a design file instead (docs/DESIGN_OPTIMISATION.md).
    #[arg(long, value_name = "DESIGN.toml", conflicts_with_all = ["model", "preset"])]
    optimize: Option<PathBuf>,
    /// With --optimize: write the best design here, as a scenario file.
    #[arg(short, long, value_name = "FILE", requires = "optimize")]
    output: Option<PathBuf>,
    /// Draw the force envelope (the largest tip force held along each direction, tool level)
    /// into this folder: envelope-polar.png and envelope-3d.png; with --optimize, the start and
    /// the best design.
    #[arg(long, value_name = "DIR")]
    plot_dir: Option<PathBuf>,
    /// A model preset instead: s2qt-prototype, s2qt-ideal, s3qt.
    #[arg(long, value_name = "NAME")]
    preset: Option<String>,
    /// Print as JSON.
    #[arg(long)]
    json: bool,
    /// Tilt bound of the capability search (deg, in [0, 90)).
    #[arg(long, default_value_t = 15.0, value_name = "DEG", allow_negative_numbers = true, value_parser = tilt_deg)]
    max_tilt_deg: f64,
    /// Roll × pitch grid points per side of the capability search (odd includes level; 2 to 201,
    /// exhaustive up to 21, coarse to fine beyond).
    #[arg(long, default_value_t = 11, value_name = "N", allow_negative_numbers = true, value_parser = tilt_steps)]
    tilt_steps: usize,
}

/// `--duration`: a finite number of seconds > 0.
fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(_) => Err("the duration must be a positive, finite number of seconds".into()),
        Err(_) => Err("expected a number of seconds, e.g. 2.5".into()),
    }
}

/// `--seed`: an unsigned 64-bit integer.
fn seed(s: &str) -> Result<u64, String> {
    s.trim().parse::<u64>().map_err(|_| {
        format!(
            "the seed must be an integer from 0 to {} (no sign, no fraction)",
            u64::MAX
        )
    })
}

/// `--max-tilt-deg`: in [0, 90).
fn tilt_deg(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if (0.0..90.0).contains(&x) => Ok(x),
        Ok(_) => Err("the tilt bound must be in [0, 90) degrees".into()),
        Err(_) => Err("expected a number of degrees, e.g. 15".into()),
    }
}

/// `--tilt-steps`: in 2..=`design_report::MAX_TILT_STEPS`.
fn tilt_steps(s: &str) -> Result<usize, String> {
    let range = format!(
        "between 2 and {} (each grid point costs 12 SOCP solves; the search is exhaustive up to {} \
         and coarse to fine beyond)",
        design_report::MAX_TILT_STEPS,
        design_report::EXHAUSTIVE_STEPS
    );
    match s.trim().parse::<i128>() {
        Ok(n) if (2..=design_report::MAX_TILT_STEPS as i128).contains(&n) => Ok(n as usize),
        Ok(_) => Err(format!(
            "the number of grid points per side must be {range}"
        )),
        Err(_) => Err(format!("expected an integer {range}")),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(a) => run::run(
            &run::RunOptions {
                scenario: a.scenario,
                builtin: a.builtin,
                output: a.output,
                no_log: a.no_log,
                duration: a.duration,
                seed: a.seed,
                json: a.json,
            },
            cli.quiet,
        ),
        // quiet: the list is the report, so nothing is printed (--json/--toml still are)
        Command::Scenarios {
            json: false,
            toml: None,
        } if cli.quiet => Ok(0),
        Command::Scenarios { json, toml } => scenarios::list_scenarios(json, toml.as_deref()),
        Command::Check { scenario } => check::check(&scenario, cli.quiet),
        // clap's `requires` on `-o` is not enforced beside the `conflicts_with` of the others
        Command::Design(a) if a.output.is_some() && a.optimize.is_none() => {
            Err(crate::failure::Failure::input(format!(
                "-o/--output writes the best design of --optimize; `smqt design {}` analyses a \
                 design and prints it: there is nothing to write",
                a.model.as_deref().map_or_else(
                    || format!("--preset {}", a.preset.as_deref().unwrap_or("")),
                    |p| smqt_sim::show_path::show(p).to_string()
                )
            )))
        }
        Command::Design(a) if a.optimize.is_some() => match a.optimize.as_deref() {
            Some(f) => design::optimize(
                f,
                (a.output.as_deref(), a.plot_dir.as_deref()),
                a.json,
                cli.quiet,
            ),
            None => Ok(0),
        },
        // quiet: the model is loaded and validated (exit 2 if bad), no analysis, nothing printed
        Command::Design(a) if cli.quiet && !a.json && a.plot_dir.is_none() => {
            design_report::load(a.model.as_deref(), a.preset.as_deref()).map(|_| 0)
        }
        Command::Design(a) => design::design(
            a.model.as_deref(),
            a.preset.as_deref(),
            (a.json, cli.quiet),
            a.plot_dir.as_deref(),
            &design_report::AnalysisOptions {
                max_tilt_deg: a.max_tilt_deg,
                tilt_steps: a.tilt_steps,
                progress: !cli.quiet,
            },
        ),
        Command::Summary { log, json } => summary::command(&log, json, cli.quiet),
        Command::Plot { log, output } => plot::plot(&log, &output, cli.quiet),
        Command::Recover { input, output } => recover::recover(&input, &output, cli.quiet),
        Command::Truth { flight, sitl, json } => truth::command(&flight, &sitl, json, cli.quiet),
        Command::Sweep(a) => sweep::sweep(
            &sweep::SweepOptions {
                study: a.study,
                output: a.output,
                workers: a.workers,
                check: a.check,
                keep_logs: a.keep_logs,
                log_dir: a.log_dir,
            },
            cli.quiet,
        ),
        Command::SweepPlot {
            results,
            output,
            x,
            y,
            metric,
        } => sweep_plot::sweep_plot(
            &sweep_plot::SweepPlotOptions {
                results: &results,
                output: &output,
                x: &x,
                y: y.as_deref(),
                metric: &metric,
            },
            cli.quiet,
        ),
        Command::Sitl(a) => sitl::command(a, cli.quiet),
        Command::Fly(a) => fly::command(a, cli.quiet),
    };
    let code = match result {
        Ok(code) => code,
        Err(f) => {
            print::eprintln(&format!("error: {}", f.message));
            f.code
        }
    };
    match print::stdout_error() {
        Some(e) => {
            print::eprintln(&format!("error: writing to stdout failed: {e}"));
            ExitCode::from(if code == 0 { 2 } else { code })
        }
        None => ExitCode::from(code),
    }
}
