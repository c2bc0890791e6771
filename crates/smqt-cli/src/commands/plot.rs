//! `smqt plot LOG -o FIG`: the figures of a run ([`crate::figure`]) from its log.

use std::path::Path;

use crate::failure::Failure;
use crate::figure;
use crate::log_summary;
use crate::output::{self, Output};

/// `smqt plot`: the output is checked (extension, folder) before the log is read.
pub fn plot(log: &Path, out: &Path, quiet: bool) -> Result<u8, Failure> {
    figure::Format::from_path(out).map_err(|e| Failure::input(format!("{e:#}")))?;
    // fail on an unwritable output before reading the log; the prepared output is kept and
    // written (a FIFO's held handle stays open, so its reader sees no early end-of-file)
    let prepared = Output::prepare(out, "figure")?;
    let c = log_summary::read(log, quiet)?;
    figure::plot(&c.frames, c.info.as_ref(), out, prepared)?;
    if !quiet {
        output::print_stderr(&format!("wrote {}", smqt_sim::show_path::show(out)));
    }
    Ok(0)
}
