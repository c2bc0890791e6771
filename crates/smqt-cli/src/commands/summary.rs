//! `smqt summary LOG`: the summary of a log ([`log_summary::of_log`]), its exit code, `--quiet`.

use std::path::Path;

use crate::failure::Failure;
use crate::log_summary::{self, exit_code, table, Source};
use crate::print;

/// `smqt summary LOG`: the table (or `--json`) of the log's summary ([`of_log`]: the run's own
/// when stored, else recomputed from the frames, and said so: a `summary` row in the table, a
/// note on stderr), and [`exit_code`]. What is not an smqt log (empty, random bytes, TOML, an
/// MCAP file of another tool, unreadable) or damaged (a CRC that does not match: what is lost,
/// chunk by chunk) is bad input: exit 2 with the reader's message.
/// `quiet` prints nothing but errors (`--json` is still printed: it was asked for).
pub fn command(log: &Path, json: bool, quiet: bool) -> Result<u8, Failure> {
    let c = log_summary::read(log, quiet)?;
    let (s, source) = log_summary::of_log(&c);
    if json {
        if source == Source::Recomputed && !quiet {
            print::eprintln(&format!(
                "note: the log holds no run summary: {}",
                source.describe()
            ));
        }
        print::println(&serde_json::to_string_pretty(&s).map_err(|e| Failure::run(e.to_string()))?);
    } else if !quiet {
        print::write_stdout(&table(&s, &[("summary".into(), source.describe().into())]));
    }
    let code = exit_code(&s);
    if quiet && !json {
        match code {
            1 => print::eprintln("error: the run's pass criteria failed"),
            3 => print::eprintln(&format!(
                "error: the run did not complete: {}",
                s.outcome
                    .as_deref()
                    .unwrap_or("the log holds no run summary")
            )),
            _ => {}
        }
    }
    Ok(code)
}
