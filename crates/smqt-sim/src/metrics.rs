//! Run metrics computed from recorded [`Frame`]s only, so that a log can be re-summarised exactly
//! (the CLI's `summary LOG.mcap`): [`Metrics::from_frames`], or [`MetricsAccumulator`] to stream.
//!
//! Angles are in radians in the struct (helpers give degrees); lengths in metres; solve times in
//! nanoseconds (wall clock, so not reproducible between runs).

// `!(x <= limit)` is deliberate: a NaN metric must fail a criterion (and be skipped as a time).
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use serde::{Deserialize, Serialize};

use crate::record::{norm3, AllocStatus, Frame};

/// Pass criteria on the metrics of the frames with `t ≥ after`, in SI units (angles in rad; a
/// scenario file gives them in degrees, `crate::scenario::PassCriteria`). Unset: not checked.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Criteria {
    /// Ignore frames before this time (s).
    pub after: f64,
    /// Largest RMS tip error (m).
    pub max_tip_rms: Option<f64>,
    /// Largest tip error (m).
    pub max_tip_error: Option<f64>,
    /// Largest attitude error angle (rad).
    pub max_attitude_error: Option<f64>,
    /// Largest joint swing (rad).
    pub max_swing: Option<f64>,
    /// Smallest cone margin (rad; negative allows excursions).
    pub min_cone_margin: Option<f64>,
    /// Largest number of tool ticks whose allocation was not `optimal`.
    pub max_infeasible_ticks: Option<u64>,
}

/// An angle (rad) in degrees for a message, rounded to 9 decimals so that a limit given in
/// degrees prints as given (75° → "75", not "75.00000000000001").
fn deg(rad: f64) -> f64 {
    (rad.to_degrees() * 1e9).round() / 1e9
}

/// Summary of a run (or of the frames with `t ≥ after`).
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// Frames used.
    pub frames: u64,
    /// First and last frame time used (s).
    pub t_start: f64,
    /// Last frame time used (s).
    pub t_end: f64,
    /// RMS of |y − y_d| (m).
    pub tip_rms: f64,
    /// Largest |y − y_d| (m).
    pub tip_max: f64,
    /// |y − y_d| at the last frame (m).
    pub tip_final: f64,
    /// Mean of |y − y_d| over the frames of the last [`FINAL_WINDOW_S`] of the run,
    /// $t \in [t_{end} - 1\,\mathrm{s},\ t_{end}]$ (m): the steady-state error, where
    /// `tip_final`, one sample, carries the noise-driven motion of that instant.
    #[serde(default)]
    pub tip_final_mean: f64,
    /// RMS of the tip error as the sensors see it, |ŷ − y_d| ([`measured_tip_error`]; m): the
    /// figure a flight, which knows only its motion capture, can report, to compare a
    /// simulation with a flight like for like.
    #[serde(default)]
    pub tip_measured_rms: f64,
    /// RMS of the controller's attitude error angle (rad) — full attitude (S3QT) or pointing (S2QT).
    pub attitude_rms: f64,
    /// Largest attitude error angle (rad).
    pub attitude_max: f64,
    /// Attitude error angle at the last frame (rad).
    pub attitude_final: f64,
    /// Largest angle of the full relative rotation $R_d^\top R_0$ (rad), whatever the controller.
    pub rotation_from_reference_max: f64,
    /// Largest tilt of the tool's D axis from the reference's D axis (rad).
    pub tool_tilt_max: f64,
    /// Largest tilt of any quadrotor's thrust axis from the world's D axis (rad).
    pub quad_tilt_max: f64,
    /// Largest joint swing (rad).
    pub swing_max: f64,
    /// Smallest cone margin φᵢ − swing (rad); negative = an excursion.
    pub cone_margin_min: f64,
    /// Frames with some joint outside its cone.
    pub cone_excursion_frames: u64,
    /// Frames whose allocation was not `optimal`.
    pub infeasible_ticks: u64,
    /// Frames whose allocation status was `error`.
    pub error_ticks: u64,
    /// Largest wrench-residual norm (mixed N, N·m).
    pub residual_max: f64,
    /// Median allocation solve time (ns).
    pub solve_p50_ns: u64,
    /// 99th-percentile solve time (ns).
    pub solve_p99_ns: u64,
    /// Largest solve time (ns).
    pub solve_max_ns: u64,
    /// Mean allocation iterations.
    pub iterations_mean: f64,
    /// Largest Lyapunov value.
    pub lyapunov_max: f64,
    /// Simulated seconds per wall-clock second (set by the runner; not recoverable from frames).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub real_time_factor: Option<f64>,
}

impl Metrics {
    /// Metrics of every frame with `t ≥ after` (s).
    pub fn from_frames(frames: &[Frame], after: f64) -> Self {
        let mut acc = MetricsAccumulator::new(after);
        for f in frames {
            acc.push(f);
        }
        acc.finish()
    }

    /// The failed criteria, as readable lines; empty when everything passes. The metrics must
    /// have been computed with `after = criteria.after`.
    pub fn check(&self, criteria: &Criteria) -> Vec<String> {
        let mut out = Vec::new();
        let mut le = |name: &str, value: f64, limit: Option<f64>, unit: &str| {
            if let Some(l) = limit {
                if !(value <= l) {
                    out.push(format!("{name} = {value:.6} {unit} exceeds {l} {unit}"));
                }
            }
        };
        le("tip_rms", self.tip_rms, criteria.max_tip_rms, "m");
        le("tip_max", self.tip_max, criteria.max_tip_error, "m");
        let mut le_rad = |name: &str, value: f64, limit: Option<f64>| {
            if let Some(l) = limit {
                if !(value <= l) {
                    out.push(format!(
                        "{name} = {:.6} deg exceeds {} deg",
                        value.to_degrees(),
                        deg(l)
                    ));
                }
            }
        };
        le_rad(
            "attitude_max",
            self.attitude_max,
            criteria.max_attitude_error,
        );
        le_rad("swing_max", self.swing_max, criteria.max_swing);
        if let Some(l) = criteria.min_cone_margin {
            if !(self.cone_margin_min >= l) {
                out.push(format!(
                    "cone_margin_min = {:.4} deg is below {} deg",
                    self.cone_margin_min.to_degrees(),
                    deg(l)
                ));
            }
        }
        if let Some(l) = criteria.max_infeasible_ticks {
            if self.infeasible_ticks > l {
                out.push(format!(
                    "infeasible_ticks = {} exceeds {l}",
                    self.infeasible_ticks
                ));
            }
        }
        if self.frames == 0 {
            out.push("no frames to evaluate".into());
        }
        out
    }
}

/// The outcome of a run that simulated its whole duration, as the CLI's summary and Python's
/// result state it: `completed`, or, when every recorded tool tick's allocation was not
/// `optimal` (the thrusts were best effort or a safe command throughout: the wrench asked for was
/// never produced), `completed, but every allocation was infeasible (k of k ticks)`.
pub fn completed_outcome(infeasible_ticks: u64, ticks: u64) -> String {
    if ticks > 0 && infeasible_ticks >= ticks {
        format!(
            "completed, but every allocation was infeasible ({infeasible_ticks} of {ticks} ticks)"
        )
    } else {
        "completed".to_owned()
    }
}

/// The exit code of a run by its outcome (the one rule of `smqt run` and `smqt summary`): 0 when
/// it `completed` (or was `interrupted` by a signal with its log finished) and every pass
/// criterion holds, 1 when one failed; 3 for any other outcome — diverged, a recorder error,
/// `completed, but every allocation was infeasible` (the wrench asked for was never produced),
/// a recovered copy — and for no outcome at all (a log cut short).
pub fn outcome_exit_code(outcome: Option<&str>, passed: bool) -> u8 {
    match outcome {
        Some(o) if o == "completed" || o.starts_with("interrupted") => u8::from(!passed),
        _ => 3,
    }
}

impl Metrics {
    /// [`completed_outcome`] of these metrics' frames.
    pub fn completed_outcome(&self) -> String {
        completed_outcome(self.infeasible_ticks, self.frames)
    }
}

impl std::fmt::Display for Metrics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "frames {} over t = {:.3}..{:.3} s",
            self.frames, self.t_start, self.t_end
        )?;
        writeln!(
            f,
            "tip error: rms {:.2} mm, max {:.2} mm, final {:.2} mm",
            self.tip_rms * 1e3,
            self.tip_max * 1e3,
            self.tip_final * 1e3
        )?;
        writeln!(
            f,
            "attitude error: rms {:.3} deg, max {:.3} deg, final {:.3} deg; full rotation from reference max {:.3} deg, tool tilt max {:.3} deg",
            self.attitude_rms.to_degrees(),
            self.attitude_max.to_degrees(),
            self.attitude_final.to_degrees(),
            self.rotation_from_reference_max.to_degrees(),
            self.tool_tilt_max.to_degrees()
        )?;
        writeln!(
            f,
            "quadrotor tilt max {:.2} deg; swing max {:.2} deg; cone margin min {:.2} deg; excursion frames {}",
            self.quad_tilt_max.to_degrees(),
            self.swing_max.to_degrees(),
            self.cone_margin_min.to_degrees(),
            self.cone_excursion_frames
        )?;
        writeln!(
            f,
            "allocation: {} not optimal ({} errors), residual max {:.3e}, iterations mean {:.2}, solve p50 {:.2} us, p99 {:.2} us, max {:.2} us",
            self.infeasible_ticks,
            self.error_ticks,
            self.residual_max,
            self.iterations_mean,
            self.solve_p50_ns as f64 * 1e-3,
            self.solve_p99_ns as f64 * 1e-3,
            self.solve_max_ns as f64 * 1e-3
        )?;
        if let Some(r) = self.real_time_factor {
            writeln!(f, "real-time factor {r:.1}x")?;
        }
        Ok(())
    }
}

/// Solve times (ns) below this are counted in one bin each.
const SMALL_NS: usize = 1 << 16;

/// A multiset of solve times (ns) with exact nearest-rank percentiles in fixed memory while the
/// solves are fast: one counter per value below 65.536 µs (256 KiB, allocated with the first
/// time; the real-time allocators' solves), 8 bytes per slower solve. So a long run's metrics
/// keep no per-frame list.
#[derive(Clone, Debug, Default)]
pub struct SolveTimes {
    small: Vec<u32>,
    /// The smallest and largest bin of `small` in use (a percentile scans only that range).
    small_range: Option<(usize, usize)>,
    large: Vec<u64>,
    n: u64,
    max: u64,
}

impl SolveTimes {
    /// Adds one time (ns).
    pub fn push(&mut self, ns: u64) {
        self.n += 1;
        self.max = self.max.max(ns);
        match usize::try_from(ns) {
            Ok(i) if i < SMALL_NS => {
                if self.small.is_empty() {
                    self.small = vec![0; SMALL_NS];
                }
                if let Some(c) = self.small.get_mut(i) {
                    *c = c.saturating_add(1);
                }
                self.small_range = Some(match self.small_range {
                    Some((lo, hi)) => (lo.min(i), hi.max(i)),
                    None => (i, i),
                });
            }
            _ => self.large.push(ns),
        }
    }

    /// The `k`-th smallest time (1-based), 0 when empty.
    fn kth(&self, k: u64) -> u64 {
        let mut seen = 0u64;
        if let Some((lo, hi)) = self.small_range {
            for (v, &c) in self.small.iter().enumerate().take(hi + 1).skip(lo) {
                seen += u64::from(c);
                if seen >= k {
                    return v as u64;
                }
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

    /// Nearest-rank percentile `p` in [0, 1] ($\lceil p n \rceil$-th smallest, at least the
    /// first), 0 when empty.
    pub fn percentile(&self, p: f64) -> u64 {
        if self.n == 0 {
            return 0;
        }
        let rank = (p * self.n as f64).ceil() as u64;
        self.kth(rank.clamp(1, self.n))
    }

    /// The largest time (ns), 0 when empty.
    pub fn max(&self) -> u64 {
        self.max
    }
}

/// The window of [`Metrics::tip_final_mean`] (s).
pub const FINAL_WINDOW_S: f64 = 1.0;

/// Streaming computation of [`Metrics`]: the one implementation of the metrics, used by runs,
/// live summaries and flights.
#[derive(Clone, Debug)]
pub struct MetricsAccumulator {
    after: f64,
    m: Metrics,
    /// (t, |y − y_d|) of the frames of the last [`FINAL_WINDOW_S`], oldest first.
    final_window: std::collections::VecDeque<(f64, f64)>,
    tip_sq: f64,
    tip_measured_sq: f64,
    att_sq: f64,
    iterations: u64,
    solve: SolveTimes,
}

impl MetricsAccumulator {
    /// Uses the frames with `t ≥ after` (s).
    pub fn new(after: f64) -> Self {
        Self {
            after,
            m: Metrics {
                cone_margin_min: f64::INFINITY,
                ..Metrics::default()
            },
            final_window: std::collections::VecDeque::new(),
            tip_sq: 0.0,
            tip_measured_sq: 0.0,
            att_sq: 0.0,
            iterations: 0,
            solve: SolveTimes::default(),
        }
    }

    /// Adds one frame.
    pub fn push(&mut self, f: &Frame) {
        if !(f.t >= self.after) {
            return;
        }
        let m = &mut self.m;
        if m.frames == 0 {
            m.t_start = f.t;
        }
        m.frames += 1;
        m.t_end = f.t;
        let e = norm3(&f.tip_error_world);
        self.tip_sq += e * e;
        m.tip_max = nan_max(m.tip_max, e);
        m.tip_final = e;
        self.final_window.push_back((f.t, e));
        while let Some(&(t0, _)) = self.final_window.front() {
            if t0 >= f.t - FINAL_WINDOW_S - 1e-9 {
                break;
            }
            self.final_window.pop_front();
        }
        let em = measured_tip_error(f);
        self.tip_measured_sq += em * em;
        let a = f.attitude_error_angle;
        self.att_sq += a * a;
        m.attitude_max = nan_max(m.attitude_max, a);
        m.attitude_final = a;
        let rel = quat_angle_between(&f.tool.attitude, &f.ref_attitude);
        m.rotation_from_reference_max = nan_max(m.rotation_from_reference_max, rel);
        let tilt = vec_angle(
            &quat_rotate(&f.tool.attitude, &[0.0, 0.0, 1.0]),
            &quat_rotate(&f.ref_attitude, &[0.0, 0.0, 1.0]),
        );
        m.tool_tilt_max = nan_max(m.tool_tilt_max, tilt);
        let mut outside = false;
        for q in &f.quads {
            let qt = vec_angle(
                &quat_rotate(&q.attitude, &[0.0, 0.0, 1.0]),
                &[0.0, 0.0, 1.0],
            );
            m.quad_tilt_max = nan_max(m.quad_tilt_max, qt);
            m.swing_max = nan_max(m.swing_max, q.swing);
            m.cone_margin_min = m.cone_margin_min.min(q.cone_margin);
            outside |= q.cone_margin < 0.0;
        }
        if outside {
            m.cone_excursion_frames += 1;
        }
        if f.alloc_status != AllocStatus::Optimal {
            m.infeasible_ticks += 1;
        }
        if f.alloc_status == AllocStatus::Error {
            m.error_ticks += 1;
        }
        let r = f.wrench_residual.iter().map(|x| x * x).sum::<f64>().sqrt();
        m.residual_max = nan_max(m.residual_max, r);
        self.iterations += u64::from(f.alloc_iterations);
        self.solve.push(f.solve_time_ns);
        m.lyapunov_max = nan_max(m.lyapunov_max, f.lyapunov);
    }

    /// The metrics so far.
    pub fn finish(&self) -> Metrics {
        let mut m = self.m.clone();
        if m.frames > 0 {
            let n = m.frames as f64;
            m.tip_rms = (self.tip_sq / n).sqrt();
            m.tip_measured_rms = (self.tip_measured_sq / n).sqrt();
            m.attitude_rms = (self.att_sq / n).sqrt();
            m.iterations_mean = self.iterations as f64 / n;
            let w = self.final_window.iter().map(|&(_, e)| e).sum::<f64>();
            m.tip_final_mean = w / self.final_window.len().max(1) as f64;
            m.solve_p50_ns = self.solve.percentile(0.50);
            m.solve_p99_ns = self.solve.percentile(0.99);
            m.solve_max_ns = self.solve.max();
        } else {
            m.cone_margin_min = 0.0;
        }
        if m.cone_margin_min == f64::INFINITY {
            m.cone_margin_min = 0.0;
        }
        m
    }
}

/// The tip error as the sensors see it (m): $|\hat y - y_d|$ with $\hat y = \hat x_0 + \hat R_0 d$
/// the tip of the *measured* tool pose, and $d = R_0^\top (y - x_0)$ the tip offset in the tool
/// frame, recovered from the true pose of the same frame. Mocap noise enters twice in a closed
/// loop — through the controller (in `tip_error_world` too) and in the reading itself — so this
/// is larger than the true error by about the noise of $\hat y$. A flight's log, whose true and
/// measured states are both the mocap's, gives the same value as its true-error RMS.
pub fn measured_tip_error(f: &Frame) -> f64 {
    let x0 = &f.tool.position_world;
    let y = &f.tip_position_world;
    let q = &f.tool.attitude;
    let q_conj = [q[0], -q[1], -q[2], -q[3]];
    let d_tool = quat_rotate(&q_conj, &[y[0] - x0[0], y[1] - x0[1], y[2] - x0[2]]);
    let m = &f.tool_measured;
    let d_world = quat_rotate(&m.attitude, &d_tool);
    let e: [f64; 3] =
        core::array::from_fn(|k| m.position_world[k] + d_world[k] - f.tip_ref_position_world[k]);
    norm3(&e)
}

/// Max that lets a NaN through (a NaN error must not look like a small one).
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// Rotates `v` by the unit quaternion `q = [w, x, y, z]`.
pub fn quat_rotate(q: &[f64; 4], v: &[f64; 3]) -> [f64; 3] {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    // t = 2 q_v × v ; v' = v + w t + q_v × t
    let t = [
        2.0 * (y * v[2] - z * v[1]),
        2.0 * (z * v[0] - x * v[2]),
        2.0 * (x * v[1] - y * v[0]),
    ];
    [
        v[0] + w * t[0] + (y * t[2] - z * t[1]),
        v[1] + w * t[1] + (z * t[0] - x * t[2]),
        v[2] + w * t[2] + (x * t[1] - y * t[0]),
    ]
}

/// Angle (rad) of the rotation between two unit quaternions `[w, x, y, z]`.
pub fn quat_angle_between(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let dot = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]).abs();
    2.0 * dot.min(1.0).acos()
}

fn vec_angle(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let c = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    norm3(&c).atan2(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::QuadFrame;

    fn frame(t: f64, e: f64, ns: u64) -> Frame {
        Frame {
            t,
            tip_error_world: [e, 0.0, 0.0],
            solve_time_ns: ns,
            tool: crate::record::ToolFrame {
                attitude: [1.0, 0.0, 0.0, 0.0],
                ..Default::default()
            },
            ref_attitude: [1.0, 0.0, 0.0, 0.0],
            quads: vec![QuadFrame {
                attitude: [1.0, 0.0, 0.0, 0.0],
                swing: 0.1,
                cone_margin: 0.4,
                ..Default::default()
            }],
            ..Frame::default()
        }
    }

    /// The final-second mean against the mean written out: frames every 10 ms for 3 s with an
    /// error e(t) = 2 − t/2 (m) and a spike at the last frame; the window holds t = 2.00 … 3.00
    /// (101 frames, the one at t = 2.00 exactly 1 s before the end, kept by the 1e-9-s
    /// allowance for the rounding of k · 0.01); `tip_final` is the spike alone.
    #[test]
    fn tip_final_mean_is_the_mean_of_the_last_second() {
        let mut acc = MetricsAccumulator::new(0.0);
        let mut window = Vec::new();
        for k in 0..=300 {
            let t = k as f64 * 0.01;
            let e = if k == 300 { 0.9 } else { 2.0 - t / 2.0 };
            acc.push(&frame(t, e, 0));
            if t >= 3.0 - 1.0 - 1e-9 {
                window.push(e);
            }
        }
        let m = acc.finish();
        assert_eq!(window.len(), 101);
        let want = window.iter().sum::<f64>() / window.len() as f64;
        assert!(
            (m.tip_final_mean - want).abs() < 1e-15,
            "{} {want}",
            m.tip_final_mean
        );
        assert_eq!(m.tip_final, 0.9);
        // a run shorter than the window: the mean of every frame
        let mut short = MetricsAccumulator::new(0.0);
        for (t, e) in [(0.0, 1.0), (0.5, 3.0)] {
            short.push(&frame(t, e, 0));
        }
        assert_eq!(short.finish().tip_final_mean, 2.0);
    }

    /// ŷ from nalgebra's quaternion algebra, independently of the hand-written rotation: the
    /// two differ only by rounding (a few ulp of the 1–2 m lengths: 1e-14 m).
    #[test]
    fn measured_tip_error_is_the_tip_of_the_measured_pose() {
        use nalgebra::{Quaternion, UnitQuaternion, Vector3};
        let q = |w, x, y, z| UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        let wxyz = |u: &UnitQuaternion<f64>| [u.w, u.i, u.j, u.k];
        let (r_true, r_meas) = (q(0.9, 0.1, -0.3, 0.2), q(0.88, 0.12, -0.29, 0.21));
        let (x_true, x_meas) = (
            Vector3::new(0.3, -0.2, -1.1),
            Vector3::new(0.302, -0.199, -1.097),
        );
        let d_tool = Vector3::new(0.0, 0.0, 0.6);
        let y_true = x_true + r_true * d_tool;
        let y_ref = Vector3::new(0.31, -0.18, -0.52);
        let f = Frame {
            tool: crate::record::ToolFrame {
                position_world: x_true.into(),
                attitude: wxyz(&r_true),
                ..Default::default()
            },
            tool_measured: crate::record::ToolFrame {
                position_world: x_meas.into(),
                attitude: wxyz(&r_meas),
                ..Default::default()
            },
            tip_position_world: y_true.into(),
            tip_ref_position_world: y_ref.into(),
            tip_error_world: (y_true - y_ref).into(),
            ..Frame::default()
        };
        let expected = (x_meas + r_meas * d_tool - y_ref).norm();
        assert!((measured_tip_error(&f) - expected).abs() < 1e-14);
        // a perfect sensor sees the true error (same rounding bound)
        let perfect = Frame {
            tool_measured: f.tool.clone(),
            ..f.clone()
        };
        let e_true = norm3(&f.tip_error_world);
        assert!((measured_tip_error(&perfect) - e_true).abs() < 1e-14);
        assert!((expected - e_true).abs() > 1e-3, "the poses differ by mm");
    }

    #[test]
    fn rms_max_percentiles() {
        let frames: Vec<Frame> = (0..100)
            .map(|k| frame(k as f64 * 0.01, if k % 2 == 0 { 0.03 } else { 0.04 }, k + 1))
            .collect();
        let m = Metrics::from_frames(&frames, 0.0);
        assert_eq!(m.frames, 100);
        assert!((m.tip_rms - (0.5f64 * (0.03f64.powi(2) + 0.04f64.powi(2))).sqrt()).abs() < 1e-12);
        assert_eq!(m.tip_max, 0.04);
        assert_eq!(m.solve_p50_ns, 50);
        assert_eq!(m.solve_p99_ns, 99);
        assert_eq!(m.solve_max_ns, 100);
        assert_eq!(m.cone_margin_min, 0.4);
        let late = Metrics::from_frames(&frames, 0.5);
        assert_eq!(late.frames, 50);
        let pass = Criteria {
            max_tip_rms: Some(0.01),
            ..Criteria::default()
        };
        assert_eq!(m.check(&pass).len(), 1);
        // angles are radians inside, degrees in the message
        let pass = Criteria {
            max_swing: Some(5f64.to_radians()),
            min_cone_margin: Some(30f64.to_radians()),
            ..Criteria::default()
        };
        let failed = m.check(&pass);
        assert_eq!(failed.len(), 2, "{failed:?}");
        assert!(
            failed[0].starts_with("swing_max = 5.729578 deg exceeds 5 deg"),
            "{failed:?}"
        );
        assert!(failed[1].contains("is below 30 deg"), "{failed:?}");
        assert!(m
            .check(&Criteria {
                max_swing: Some(0.1),
                min_cone_margin: Some(0.4),
                ..Criteria::default()
            })
            .is_empty());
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
                2 => SMALL_NS as u64 - 1 + (x >> 60),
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
                assert_eq!(st.max(), *s.last().unwrap());
            }
        }
        assert_eq!(SolveTimes::default().percentile(0.5), 0);
        assert_eq!(SolveTimes::default().max(), 0);
    }

    #[test]
    fn quaternion_helpers() {
        let h = std::f64::consts::FRAC_PI_4;
        // 90° about x
        let q = [h.cos(), h.sin(), 0.0, 0.0];
        let v = quat_rotate(&q, &[0.0, 1.0, 0.0]);
        assert!((v[2] - 1.0).abs() < 1e-12 && v[1].abs() < 1e-12);
        assert!((quat_angle_between(&q, &[1.0, 0.0, 0.0, 0.0]) - 2.0 * h).abs() < 1e-12);
    }
}
