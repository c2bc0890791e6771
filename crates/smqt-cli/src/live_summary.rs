//! The end-of-run summary computed while the run goes, so that `smqt run` keeps no frame in
//! memory: [`SummaryAccumulator`] gives the same [`Summary`] as [`crate::run::summary_for`] over
//! every frame (smqt-sim's `Metrics::from_frames`, the path of `smqt summary LOG`), number for
//! number — the tests compare both, field by field and as printed, on every built-in.
//!
//! Why not smqt-sim's `MetricsAccumulator`: it keeps every solve time (8 bytes a frame, for
//! exact percentiles), twice here (every frame, and after the settling time), which made a
//! 600-s run's peak memory 1.3x a 60-s run's. The few metrics the summary shows are accumulated
//! here with the same formulas, in the same order (so the same bits), and the solve-time
//! percentiles come from [`SolveTimes`]: exact, in fixed memory while solves take less than
//! 65.536 µs (the real-time allocators), 8 bytes per slower solve.

use smqt_sim::metrics::Metrics;
use smqt_sim::record::{AllocStatus, Frame};
use smqt_sim::scenario::{PassCriteria, Scenario};

use crate::run::DEFAULT_SETTLE_TIME;
use crate::summary::Summary;

/// Solve times (ns) below this are counted in one bin each.
const SMALL: usize = 1 << 16;

/// A multiset of solve times (ns) with exact nearest-rank percentiles: one counter per value
/// below [`SMALL`] ns (256 KiB, allocated with the first time), the slower ones listed.
#[derive(Clone, Debug, Default)]
pub struct SolveTimes {
    small: Vec<u32>,
    large: Vec<u64>,
    n: u64,
}

impl SolveTimes {
    /// Adds one time (ns).
    pub fn push(&mut self, ns: u64) {
        self.n += 1;
        match usize::try_from(ns) {
            Ok(i) if i < SMALL => {
                if self.small.is_empty() {
                    self.small = vec![0; SMALL];
                }
                self.small[i] = self.small[i].saturating_add(1);
            }
            _ => self.large.push(ns),
        }
    }

    /// The `k`-th smallest time (1-based), 0 when empty.
    fn kth(&self, k: u64) -> u64 {
        let mut seen = 0u64;
        for (v, &c) in self.small.iter().enumerate() {
            seen += u64::from(c);
            if seen >= k {
                return v as u64;
            }
        }
        let mut large = self.large.clone();
        large.sort_unstable();
        let i = usize::try_from(k.saturating_sub(seen)).unwrap_or(usize::MAX);
        large
            .get(i.saturating_sub(1))
            .or(large.last())
            .copied()
            .unwrap_or(0)
    }

    /// Nearest-rank percentile `p` in [0, 1] (as smqt-sim's metrics), 0 when empty.
    pub fn percentile(&self, p: f64) -> u64 {
        if self.n == 0 {
            return 0;
        }
        let rank = (p * self.n as f64).ceil() as u64;
        self.kth(rank.clamp(1, self.n))
    }
}

/// Max that lets a NaN through (smqt-sim's metrics rule: a NaN error must not look small).
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// The metrics the summary shows, over the frames with `t ≥ after` (smqt-sim's formulas).
#[derive(Clone, Debug)]
struct Window {
    after: f64,
    frames: u64,
    tip_sq: f64,
    tip_measured_sq: f64,
    tip_max: f64,
    att_sq: f64,
    attitude_max: f64,
    swing_max: f64,
    cone_margin_min: f64,
    infeasible_ticks: u64,
    residual_max: f64,
}

impl Window {
    fn new(after: f64) -> Self {
        Self {
            after,
            frames: 0,
            tip_sq: 0.0,
            tip_measured_sq: 0.0,
            tip_max: 0.0,
            att_sq: 0.0,
            attitude_max: 0.0,
            swing_max: 0.0,
            cone_margin_min: f64::INFINITY,
            infeasible_ticks: 0,
            residual_max: 0.0,
        }
    }

    /// Adds a frame; true when it counts (`t ≥ after`).
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // a NaN time is skipped, as in smqt-sim
    fn push(&mut self, f: &Frame) -> bool {
        if !(f.t >= self.after) {
            return false;
        }
        self.frames += 1;
        let v = &f.tip_error_world;
        let e = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        self.tip_sq += e * e;
        let em = smqt_sim::metrics::measured_tip_error(f);
        self.tip_measured_sq += em * em;
        self.tip_max = nan_max(self.tip_max, e);
        let a = f.attitude_error_angle;
        self.att_sq += a * a;
        self.attitude_max = nan_max(self.attitude_max, a);
        for q in &f.quads {
            self.swing_max = nan_max(self.swing_max, q.swing);
            self.cone_margin_min = self.cone_margin_min.min(q.cone_margin);
        }
        if f.alloc_status != AllocStatus::Optimal {
            self.infeasible_ticks += 1;
        }
        let r = f.wrench_residual.iter().map(|x| x * x).sum::<f64>().sqrt();
        self.residual_max = nan_max(self.residual_max, r);
        true
    }

    /// As smqt-sim's `Metrics` (the fields the summary and the criteria use).
    fn metrics(&self) -> Metrics {
        let n = self.frames as f64;
        let rms = |sq: f64| {
            if self.frames > 0 {
                (sq / n).sqrt()
            } else {
                0.0
            }
        };
        let cone = if self.frames == 0 || self.cone_margin_min == f64::INFINITY {
            0.0
        } else {
            self.cone_margin_min
        };
        Metrics {
            frames: self.frames,
            tip_rms: rms(self.tip_sq),
            tip_measured_rms: rms(self.tip_measured_sq),
            tip_max: self.tip_max,
            attitude_rms: rms(self.att_sq),
            attitude_max: self.attitude_max,
            swing_max: self.swing_max,
            cone_margin_min: cone,
            infeasible_ticks: self.infeasible_ticks,
            residual_max: self.residual_max,
            ..Metrics::default()
        }
    }
}

/// Streaming [`Summary`] of a run (see the module doc).
#[derive(Clone, Debug)]
pub struct SummaryAccumulator {
    name: String,
    settle: f64,
    pass: Option<PassCriteria>,
    /// Every frame.
    all: Window,
    /// Solve times of every frame.
    solve: SolveTimes,
    /// Frames with `t ≥ settle`; `settle` is `pass.after` when there are criteria, so this also
    /// gives the criteria's metrics.
    settled: Window,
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
            all: Window::new(f64::NEG_INFINITY),
            solve: SolveTimes::default(),
            settled: Window::new(settle),
            frames: 0,
            t_first: None,
            t_last: 0.0,
        }
    }

    /// Adds one frame.
    pub fn push(&mut self, f: &Frame) {
        if self.all.push(f) {
            self.solve.push(f.solve_time_ns);
        }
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
        let m = self.all.metrics();
        let settled = self.settled.metrics();
        Summary {
            scenario: self.name.clone(),
            sim_time: self.t_last - self.t_first.unwrap_or(0.0),
            frames: self.frames,
            tip_error_rms: m.tip_rms,
            tip_error_max: m.tip_max,
            tip_error_rms_settled: (settled.frames > 0).then_some(settled.tip_rms),
            tip_error_measured_rms: Some(m.tip_measured_rms),
            settle_time: self.settle,
            attitude_error_rms: m.attitude_rms,
            attitude_error_max: m.attitude_max,
            max_swing: m.swing_max,
            min_cone_margin: m.cone_margin_min,
            infeasible_ticks: m.infeasible_ticks as usize,
            ticks: self.frames,
            solve_time_p50_us: self.solve.percentile(0.50) as f64 * 1e-3,
            solve_time_p99_us: self.solve.percentile(0.99) as f64 * 1e-3,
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

    /// Exact percentiles against sorting, across the small/large boundary.
    #[test]
    fn solve_time_percentiles_are_exact() {
        let mut x: u64 = 12345;
        let mut all = Vec::new();
        let mut st = SolveTimes::default();
        for k in 0..5000u64 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let v = match k % 4 {
                0 => (x >> 33) % 1000,
                1 => (x >> 33) % 200_000,
                2 => SMALL as u64 - 1 + (x >> 60),
                _ => (x >> 20) % 70_000,
            };
            all.push(v);
            st.push(v);
            if k % 997 == 0 || k == 4999 {
                let mut s = all.clone();
                s.sort_unstable();
                for p in [0.0, 0.01, 0.5, 0.99, 1.0] {
                    let rank = ((p * s.len() as f64).ceil() as usize).clamp(1, s.len());
                    assert_eq!(st.percentile(p), s[rank - 1], "p = {p}, {} values", s.len());
                }
            }
        }
        assert_eq!(SolveTimes::default().percentile(0.5), 0);
    }

    #[test]
    fn empty_run() {
        let acc = SummaryAccumulator::new(None, "x");
        assert_eq!(acc.summary(), summary_for(None, "x", &[]));
    }
}
