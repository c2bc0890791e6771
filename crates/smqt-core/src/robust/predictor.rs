//! The tool state predicted over the latency (docs/ROBUST.md, "The predictor"): eq. (4)
//! integrated from the measurement's time to the time the next command starts to act, under the
//! commands that act in that window (from the history), the estimated external wrench and the
//! measured tip force, both held constant over the window. The whole state is predicted, so for an
//! S2QT the roll about the joint line that the law does not control is predicted too.

use super::history::{WrenchHistory, HISTORY_LEN};
use crate::dynamics::rk4_step;
use crate::{ExternalWrench, Real, SmqtModel, ToolState};

/// Most RK4 steps one prediction takes, whatever it is asked (a validated horizon needs far
/// fewer: 315 ms at 5 ms steps is 63 plus the command boundaries).
pub const MAX_STEPS: usize = 4 * HISTORY_LEN;

/// Integrates eq. (4) from `state` at `from` to `to` (s) by classical RK4 steps, split at every
/// change of command and at most `max_step` (s) long. Returns `state` unchanged when `to ≤ from`.
/// The number of steps is bounded (the horizon over `max_step` plus one per command held).
pub fn predict<const N: usize>(
    model: &SmqtModel<N>,
    history: &WrenchHistory,
    state: &ToolState,
    from: Real,
    to: Real,
    external: &ExternalWrench,
    max_step: Real,
) -> ToolState {
    let mut x = *state;
    if !(to > from && max_step > 0.0) {
        return x;
    }
    let mut t = from;
    // steps: ⌈horizon / max_step⌉ plus one per command boundary; the horizon was validated
    // (RobustConfig::validate_horizon) to fit the history.
    let bound = (((to - from) / max_step) as usize)
        .saturating_add(HISTORY_LEN + 1)
        .min(MAX_STEPS);
    for _ in 0..bound {
        if t >= to {
            break;
        }
        let (w, change) = history.segment(t, to);
        let end = change.unwrap_or(to);
        let h = (end - t).min(max_step);
        x = rk4_step(
            model,
            t,
            &x,
            |_, s: &ToolState| model.control_action_of_wrench(&s.attitude, &w),
            external,
            h,
        );
        t += h;
    }
    x
}
