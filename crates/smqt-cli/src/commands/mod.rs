//! One module per subcommand: each holds the command's body (its arguments are parsed in
//! `main`, except `sitl`'s and `fly`'s, which own their clap structs). A command uses the
//! modules beside `commands` (failure, print, output, input, signals, log_summary, figure,
//! design_report), never another command.

pub mod check;
pub mod design;
pub mod fly;
pub mod plot;
pub mod recover;
pub mod run;
pub mod scenarios;
pub mod sitl;
pub mod summary;
pub mod sweep;
pub mod sweep_plot;
pub mod truth;
