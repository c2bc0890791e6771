//! `smqt recover IN -o OUT`: a finished log (summary section, chunk and message indexes,
//! statistics) from whatever a killed run left — typically its `NAME.mcap.XXXXXX.partial`
//! (see [`crate::output`]) — by smqt-sim's [`recover_with`]: every message of the complete
//! chunks copied as it is, the run's metrics recomputed (`smqt.recovered`), and the CLI's
//! end-of-run summary (`smqt.summary`, what `smqt summary` shows) recomputed from the frames
//! when the input has none. A damaged input (a chunk whose CRC does not match, ...) is recovered
//! too: only what passes every check is copied, the dropped chunks are listed on stderr and in
//! the copy's `smqt.recovered` record, and the copy's run summary is recomputed (its outcome
//! says "recovered from a damaged log", so `smqt summary` of the copy exits 3).
//!
//! `OUT` is written like every CLI output: to a temporary file beside it, renamed into place
//! when finished, so `OUT` may even be `IN` (the input is read whole first).

use std::collections::BTreeMap;
use std::path::Path;

use smqt_sim::mcap_log::{recover_with, LogContents, RecoverError};

use crate::failure::Failure;
use crate::log_summary::{summary_of_log, SUMMARY_METADATA};
use crate::output::{self, Output};

/// What the recovered copy's summary says about how the run ended, when the input had none
/// or was damaged (then the run's own summary describes frames the copy does not hold).
fn recovered_outcome(c: &LogContents) -> String {
    let t = c.frames.last().map_or(0.0, |f| f.t);
    let i = &c.integrity;
    if i.is_whole() {
        format!(
            "recovered: the run's log was cut short at t = {t:.2} s (killed, or its writer failed)"
        )
    } else {
        format!(
            "recovered from a damaged log: {} messages in {} of {} chunks dropped{}",
            i.messages_lost(),
            i.damaged.len(),
            i.chunks,
            if c.truncated {
                format!(", and cut short at t = {t:.2} s")
            } else {
                String::new()
            }
        )
    }
}

/// `smqt recover`.
pub fn recover(input: &Path, out: &Path, quiet: bool) -> Result<u8, Failure> {
    if !input.is_file() {
        return Err(Failure::input(format!(
            "cannot recover {}: {}",
            smqt_sim::show_path::show(input),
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
        if c.metadata.contains_key(SUMMARY_METADATA) && c.integrity.is_whole() {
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
            smqt_sim::show_path::show(out)
        )),
        other => Failure::input(other.to_string()),
    })?;
    target.commit()?;
    let damage = report.integrity.describe();
    if !damage.is_empty() {
        // always said, even with --quiet: the copy is not the whole run
        output::print_stderr(&format!(
            "warning: {} is damaged; the copy holds only what passed every check ({} messages dropped):\n  {}",
            smqt_sim::show_path::show(input),
            report.integrity.messages_lost(),
            damage.join("\n  ")
        ));
    }
    if !quiet {
        let span = match span {
            Some((a, b)) => format!("t = {a:.3} .. {b:.3} s"),
            None => "no frames".into(),
        };
        output::print_stdout(&format!(
            "recovered {} -> {}\n  input        {} ({} bytes)\n  messages     {}\n  frames       {} ({span})\n  metadata     {} records copied\n  run summary  {}\n  output       {} bytes, with summary section and indexes\n",
            smqt_sim::show_path::show(input),
            smqt_sim::show_path::show(out),
            if report.input_was_finished {
                "a finished log"
            } else {
                "cut short (no summary section)"
            },
            report.input_bytes,
            report.messages,
            report.frames,
            report.metadata_records,
            if recomputed && !report.integrity.is_whole() {
                "recomputed from the frames that are whole (the input is damaged)"
            } else if recomputed {
                "recomputed from the frames (the input had none)"
            } else {
                "the run's own, copied"
            },
            report.output_bytes,
        ));
    }
    Ok(0)
}
