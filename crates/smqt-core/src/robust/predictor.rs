//! The tool state predicted over the latency (docs/ROBUST.md, "The predictor"): eq. (4)
//! integrated from the measurement's time to the time the next command starts to act, under the
//! commands that act in that window (from the history), the estimated external wrench and the
//! measured tip force, both held constant over the window. The whole state is predicted, so for an
//! S2QT the roll about the joint line that the law does not control is predicted too.
//!
//! **The commands inside one step.** The window is cut into $n = \lceil h/h_{max}\rceil$ equal
//! RK4 steps (`max_step` = $h_{max}$), not at every change of command: the piecewise-constant
//! commands $w(s)$ acting over a step $[a, a+\delta]$ are replaced by the line
//! $$\bar w(s) = w_0 + w_1\,(s - c),\qquad c = a + \tfrac{\delta}{2},\quad
//! w_0 = \tfrac1\delta\!\int_a^{a+\delta}\! w\,ds,\quad
//! w_1 = \tfrac{12}{\delta^3}\!\int_a^{a+\delta}\!(s - c)\,w\,ds,$$
//! the least-squares line, which has the same impulse $\int w$ and the same first moment
//! $\int (s-c)\,w$ as the commands. Along a translation, $\ddot x = U/m + \dots$ with $U$ linear
//! in $w$, the step's velocity change is the impulse and its position change
//! $\int_a^{a+\delta}(a+\delta-s)\,\ddot x\,ds$ is impulse and first moment: both exact for the
//! line, and RK4 integrates a forcing linear in time exactly. What is left is the coupling of
//! the commands' within-step variation with the attitude's change, $O(\delta\,|\omega|\,|\Delta w|)$
//! — measured in `tests/robust_observer.rs` against the exact piecewise integration. One step
//! covers a 30 ms horizon where splitting at every command took six or more (the cost, docs/ROBUST.md).

use super::history::{WrenchHistory, HISTORY_LEN};
use crate::dynamics::rk4_step;
use crate::{ExternalWrench, Real, SmqtModel, ToolState, Wrench};

/// Most RK4 steps one prediction takes, whatever it is asked (a validated horizon at the
/// default `max_step` needs one to seven).
pub const MAX_STEPS: usize = 4 * HISTORY_LEN;

/// The commands acting over `[a, a + delta]` as the line $w_0 + w_1 (s - c)$ of the module doc:
/// `(w_0, w_1)` (tool frame; N, N·m and N/s, N·m/s). At most one pass over the commands held.
pub fn commands_as_line(history: &WrenchHistory, a: Real, delta: Real) -> (Wrench, Wrench) {
    // a step shorter than a nanosecond (a remainder of round-off) takes the command acting at
    // its start: the mean's 1/δ and the slope's 12/δ³ would overflow there, and a line changes
    // nothing at that length
    if delta.is_nan() || delta < MIN_LINE_STEP {
        return (history.at(a), Wrench::zero());
    }
    let end = a + delta;
    let c = a + 0.5 * delta;
    let (mut impulse, mut moment) = (Wrench::zero(), Wrench::zero());
    let mut t = a;
    for _ in 0..=HISTORY_LEN {
        if t >= end {
            break;
        }
        let (w, change) = history.segment(t, end);
        let b = change.unwrap_or(end);
        // ∫_t^b w ds and ∫_t^b (s − c) w ds for the constant w
        let (u, v) = (t - c, b - c);
        impulse = impulse + scaled(&w, b - t);
        moment = moment + scaled(&w, 0.5 * (v * v - u * u));
        t = b;
    }
    (
        scaled(&impulse, 1.0 / delta),
        scaled(&moment, 12.0 / (delta * delta * delta)),
    )
}

/// Shortest step (s) whose commands enter as their line; a shorter one takes the command acting
/// at its start.
const MIN_LINE_STEP: Real = 1e-9;

fn scaled(w: &Wrench, k: Real) -> Wrench {
    Wrench::new(w.force * k, w.moment * k)
}

/// Integrates eq. (4) from `state` at `from` to `to` (s) by $\lceil (to - from)/$`max_step`$\rceil$
/// equal RK4 steps, the commands of each step as their least-squares line (module doc). Returns
/// `state` unchanged when `to ≤ from`. The number of steps is bounded by [`MAX_STEPS`].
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
    let horizon = to - from;
    // ⌈horizon / max_step⌉ in [1, MAX_STEPS] (no_std: no `ceil`); a float-to-int cast
    // truncates and saturates, so there is no panic path
    let whole = (horizon / max_step) as usize;
    let steps = if (whole as Real) * max_step < horizon {
        whole.saturating_add(1)
    } else {
        whole
    }
    .clamp(1, MAX_STEPS);
    let delta = horizon / steps as Real;
    for k in 0..steps {
        let a = from + delta * k as Real;
        let (w0, w1) = commands_as_line(history, a, delta);
        let c = a + 0.5 * delta;
        x = rk4_step(
            model,
            a,
            &x,
            |s, st: &ToolState| {
                let w = w0 + scaled(&w1, s - c);
                model.control_action_of_wrench(&st.attitude, &w)
            },
            external,
            delta,
        );
    }
    x
}
