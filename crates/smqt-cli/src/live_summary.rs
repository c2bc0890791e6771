//! The end-of-run summary computed while the run goes, so that `smqt run` keeps no frame in
//! memory: [`SummaryAccumulator`] feeds each frame to smqt-sim's streaming
//! [`MetricsAccumulator`]s and gives the same [`Summary`] as
//! [`crate::run::summary_for`] over every frame (the path of `smqt summary LOG`), number for
//! number (the tests compare both on every built-in).
//!
//! Memory: two accumulators, whose only per-frame state is smqt-sim's list of solve times for
//! the exact percentiles (8 bytes a frame each); no frame is kept.

use smqt_sim::metrics::MetricsAccumulator;
use smqt_sim::record::Frame;
use smqt_sim::scenario::{PassCriteria, Scenario};

use crate::run::DEFAULT_SETTLE_TIME;
use crate::summary::Summary;

/// Streaming [`Summary`] of a run (see the module doc).
#[derive(Clone, Debug)]
pub struct SummaryAccumulator {
    name: String,
    settle: f64,
    pass: Option<PassCriteria>,
    /// Every frame.
    all: MetricsAccumulator,
    /// Frames with `t ≥ settle`; `settle` is `pass.after` when there are criteria, so this also
    /// gives the criteria's metrics.
    settled: MetricsAccumulator,
    frames: usize,
    t_first: Option<f64>,
    t_last: f64,
}

impl SummaryAccumulator {
    /// For a run of `scenario` (its pass criteria, or none), named `name`.
    pub fn new(scenario: Option<&Scenario>, name: &str) -> Self {
        let pass = scenario.and_then(|s| s.pass);
        let settle = pass.map_or(DEFAULT_SETTLE_TIME, |p| p.after);
        Self {
            name: name.to_owned(),
            settle,
            pass,
            all: MetricsAccumulator::new(f64::NEG_INFINITY),
            settled: MetricsAccumulator::new(settle),
            frames: 0,
            t_first: None,
            t_last: 0.0,
        }
    }

    /// Adds one frame.
    pub fn push(&mut self, f: &Frame) {
        self.all.push(f);
        self.settled.push(f);
        self.frames += 1;
        self.t_first.get_or_insert(f.t);
        self.t_last = f.t;
    }

    /// Frames so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Simulated time of the last frame (s; 0 before any).
    pub fn last_time(&self) -> f64 {
        self.t_last
    }

    /// The summary of the frames so far (wall time, real-time factor and outcome unset).
    pub fn summary(&self) -> Summary {
        let m = self.all.finish();
        let settled = self.settled.finish();
        Summary {
            scenario: self.name.clone(),
            sim_time: self.t_last - self.t_first.unwrap_or(0.0),
            frames: self.frames,
            tip_error_rms: m.tip_rms,
            tip_error_max: m.tip_max,
            tip_error_rms_settled: (settled.frames > 0).then_some(settled.tip_rms),
            settle_time: self.settle,
            attitude_error_rms: m.attitude_rms,
            attitude_error_max: m.attitude_max,
            max_swing: m.swing_max,
            min_cone_margin: m.cone_margin_min,
            infeasible_ticks: m.infeasible_ticks as usize,
            ticks: self.frames,
            solve_time_p50_us: m.solve_p50_ns as f64 * 1e-3,
            solve_time_p99_us: m.solve_p99_ns as f64 * 1e-3,
            max_residual: m.residual_max,
            wall_time: None,
            real_time_factor: None,
            outcome: None,
            criteria: self.pass.map(|p| settled.check(&p.criteria())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::summary_for;
    use crate::summary::table;

    /// The streamed summary equals the one computed from every frame (the previous way, and
    /// `smqt summary`'s), field for field and in the printed table, on every built-in: whole
    /// runs shortened to `pass.after + 1 s` (so the settled part and the criteria are used),
    /// and a 0.5-s prefix (no settled frame yet).
    #[test]
    fn streamed_summary_equals_the_summary_of_all_frames() {
        for name in smqt_sim::scenario::builtin_names() {
            let mut s = smqt_sim::scenario::builtin(name).unwrap();
            let after = s.pass.map_or(DEFAULT_SETTLE_TIME, |p| p.after);
            s.duration = s.duration.min(after + 1.0);
            let (_, frames) = smqt_sim::runner::run_to_memory(&s).unwrap();
            assert!(frames.len() > 100, "{name}");
            for cut in [
                frames.len(),
                frames.iter().take_while(|f| f.t < 0.5).count(),
            ] {
                let frames = &frames[..cut];
                let mut acc = SummaryAccumulator::new(Some(&s), &s.name);
                for f in frames {
                    acc.push(f);
                }
                let streamed = acc.summary();
                let reference = summary_for(Some(&s), &s.name, frames);
                assert_eq!(streamed, reference, "{name}, {cut} frames");
                assert_eq!(table(&streamed, &[]), table(&reference, &[]), "{name}");
            }
            // and without a scenario (a log whose scenario cannot be read)
            let mut acc = SummaryAccumulator::new(None, "x");
            for f in &frames {
                acc.push(f);
            }
            assert_eq!(acc.summary(), summary_for(None, "x", &frames), "{name}");
        }
    }

    #[test]
    fn empty_run() {
        let acc = SummaryAccumulator::new(None, "x");
        assert_eq!(acc.summary(), summary_for(None, "x", &[]));
    }
}
