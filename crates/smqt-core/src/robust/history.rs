//! The commands sent in the last control periods: a fixed ring of tool-frame wrenches $[F; M]$,
//! each with the time it starts to act on the tool (sent time + actuation delay), so that the
//! observer and the predictor know the control action $U(t) = \bar R\,[F; M]$ at any recent $t$.

use crate::{Real, Wrench};

/// Capacity of the ring: the last `HISTORY_LEN - 1` entries (with one more for the one acting
/// at the oldest time asked for). Entries come at the control rate, or at the attitude rate when
/// the front end records the thrusts the quadrotors really produce
/// ([`super::Robust::record_applied`]): at 500 Hz that is 250 ms of horizon;
/// [`super::RobustConfig::validate_horizon`] refuses a horizon the ring cannot cover.
pub const HISTORY_LEN: usize = 128;

/// One command: the wrench $[F; M]$ (tool frame; N, N·m) produced by the allocated thrusts, acting
/// from `from` (s) until the next command's `from`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Time the command starts to act (s).
    pub from: Real,
    /// The wrench $B\Gamma$ of the allocated thrusts (tool frame).
    pub wrench: Wrench,
}

/// The ring of the last [`HISTORY_LEN`] commands, oldest overwritten first. Commands are pushed
/// in time order; a command that does not start after the newest replaces it (a front end that
/// ticks twice at one time).
#[derive(Clone, Copy, Debug)]
pub struct WrenchHistory {
    ring: [Command; HISTORY_LEN],
    /// index of the oldest entry
    start: usize,
    len: usize,
}

impl Default for WrenchHistory {
    fn default() -> Self {
        Self::new()
    }
}

impl WrenchHistory {
    /// An empty history: no command has acted yet (the wrench before the first is zero).
    pub const fn new() -> Self {
        Self {
            ring: [Command {
                from: Real::NEG_INFINITY,
                wrench: Wrench {
                    force: nalgebra::Vector3::new(0.0, 0.0, 0.0),
                    moment: nalgebra::Vector3::new(0.0, 0.0, 0.0),
                },
            }; HISTORY_LEN],
            start: 0,
            len: 0,
        }
    }

    /// Number of commands held.
    pub fn len(&self) -> usize {
        self.len
    }
    /// True before the first command.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Ring index of the `k`-th oldest entry (wrapping arithmetic: no overflow check, so no
    /// panic path in the firmware's build).
    fn slot(&self, k: usize) -> usize {
        self.start.wrapping_add(k) % HISTORY_LEN
    }

    /// The `k`-th oldest command held (`k < len`).
    fn nth(&self, k: usize) -> Option<&Command> {
        if k >= self.len {
            return None;
        }
        self.ring.get(self.slot(k))
    }

    /// Appends a command acting from `from` (s); the oldest is dropped when the ring is full.
    pub fn push(&mut self, from: Real, wrench: Wrench) {
        let command = Command { from, wrench };
        if self.len > 0 {
            let newest = self.slot(self.len.wrapping_sub(1));
            if let Some(last) = self.ring.get_mut(newest) {
                if from <= last.from {
                    *last = command;
                    return;
                }
            }
        }
        if self.len < HISTORY_LEN {
            let free = self.slot(self.len);
            if let Some(slot) = self.ring.get_mut(free) {
                *slot = command;
            }
            self.len += 1;
        } else {
            if let Some(slot) = self.ring.get_mut(self.start) {
                *slot = command;
            }
            self.start = self.slot(1);
        }
    }

    /// The wrench acting at time `t`: the newest command with `from ≤ t`; zero before the first
    /// command (and before the oldest held, which a validated horizon never asks for).
    pub fn at(&self, t: Real) -> Wrench {
        let mut k = self.len;
        while k > 0 {
            k -= 1;
            if let Some(c) = self.nth(k) {
                if c.from <= t {
                    return c.wrench;
                }
            }
        }
        Wrench::zero()
    }

    /// The first time after `t` (exclusive) at which the acting command changes, if before
    /// `until`; `None` when the command acting at `t` acts until `until`.
    pub fn next_change(&self, t: Real, until: Real) -> Option<Real> {
        for k in 0..self.len {
            if let Some(c) = self.nth(k) {
                if c.from > t {
                    return (c.from < until).then_some(c.from);
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vec3;

    fn w(x: Real) -> Wrench {
        Wrench::new(Vec3::new(x, 0.0, 0.0), Vec3::zeros())
    }

    #[test]
    fn the_acting_command_is_the_newest_started_one() {
        let mut h = WrenchHistory::new();
        assert_eq!(h.at(0.0), Wrench::zero());
        h.push(0.0, w(1.0));
        h.push(0.005, w(2.0));
        h.push(0.010, w(3.0));
        assert_eq!(h.at(-0.001), Wrench::zero());
        assert_eq!(h.at(0.0), w(1.0));
        assert_eq!(h.at(0.007), w(2.0));
        assert_eq!(h.at(1.0), w(3.0));
        assert_eq!(h.next_change(0.0, 1.0), Some(0.005));
        assert_eq!(h.next_change(0.005, 0.008), None);
        assert_eq!(h.next_change(0.010, 1.0), None);
    }

    #[test]
    fn a_full_ring_drops_the_oldest_and_a_repeated_time_replaces() {
        let mut h = WrenchHistory::new();
        for k in 0..(HISTORY_LEN + 10) {
            h.push(k as Real, w(k as Real));
        }
        assert_eq!(h.len(), HISTORY_LEN);
        assert_eq!(h.at(10.0), w(10.0));
        assert_eq!(h.at(9.5), Wrench::zero()); // older than the ring holds
        let newest = (HISTORY_LEN + 9) as Real;
        h.push(newest, w(-1.0));
        assert_eq!(h.at(newest + 1.0), w(-1.0));
        assert_eq!(h.len(), HISTORY_LEN);
    }
}
