//! `smqt recover IN -o OUT`: a finished log (summary section, chunk and message indexes,
//! statistics) from whatever a killed run left — typically its `NAME.mcap.XXXXXX.partial`
//! (see [`crate::output`]) — by smqt-sim's [`recover_with`]: every message of the complete
//! chunks copied as it is, the run's metrics recomputed (`smqt.recovered`), and the CLI's
//! end-of-run summary (`smqt.summary`, what `smqt summary` shows) recomputed from the frames
//! when the input has none.
//!
//! `OUT` is written like every CLI output: to a temporary file beside it, renamed into place
//! when finished, so `OUT` may even be `IN` (the input is read whole first).

use std::collections::BTreeMap;
use std::path::Path;

use smqt_sim::mcap_log::{recover_with, LogContents, RecoverError};

use crate::failure::Failure;
use crate::log_summary::{summary_of_log, SUMMARY_METADATA};
use crate::output::{self, Output};

/// What the recovered copy's summary says about how the run ended, when the input had none.
fn recovered_outcome(c: &LogContents) -> String {
    let t = c.frames.last().map_or(0.0, |f| f.t);
    format!("recovered: the run's log was cut short at t = {t:.2} s (killed, or its writer failed)")
}

/// `smqt recover`.
pub fn recover(input: &Path, out: &Path, quiet: bool) -> Result<u8, Failure> {
    if !input.is_file() {
        return Err(Failure::input(format!(
            "cannot recover {}: {}",
            input.display(),
            match std::fs::metadata(input) {
                Ok(_) => "not a regular file".to_owned(),
                Err(e) => output::cause(&e),
            }
        )));
    }
    let target = Output::prepare(out, "recovered log")?;
    let mut span = None;
    let mut recomputed = false;
    let report = recover_with(input, target.write_path(), |c| {
        span = c
            .frames
            .first()
            .zip(c.frames.last())
            .map(|(a, b)| (a.t, b.t));
        if c.metadata.contains_key(SUMMARY_METADATA) {
            return Vec::new();
        }
        recomputed = true;
        let mut s = summary_of_log(c);
        s.outcome = Some(recovered_outcome(c));
        let json = serde_json::to_string(&s).unwrap_or_default();
        vec![(
            SUMMARY_METADATA.to_owned(),
            BTreeMap::from([("json".to_owned(), json)]),
        )]
    })
    .map_err(|e| match e {
        RecoverError::Read(r) => Failure::input(format!("cannot recover: {r}")),
        RecoverError::Write { source, .. } => Failure::run(format!(
            "writing the recovered log {} failed: {source}; nothing was written under that name",
            out.display()
        )),
        other => Failure::input(other.to_string()),
    })?;
    target.commit()?;
    if !quiet {
        let span = match span {
            Some((a, b)) => format!("t = {a:.3} .. {b:.3} s"),
            None => "no frames".into(),
        };
        output::print_stdout(&format!(
            "recovered {} -> {}\n  input        {} ({} bytes)\n  messages     {}\n  frames       {} ({span})\n  metadata     {} records copied\n  run summary  {}\n  output       {} bytes, with summary section and indexes\n",
            input.display(),
            out.display(),
            if report.input_was_finished {
                "a finished log"
            } else {
                "cut short (no summary section)"
            },
            report.input_bytes,
            report.messages,
            report.frames,
            report.metadata_records,
            if recomputed {
                "recomputed from the frames (the input had none)"
            } else {
                "the run's own, copied"
            },
            report.output_bytes,
        ));
    }
    Ok(0)
}
