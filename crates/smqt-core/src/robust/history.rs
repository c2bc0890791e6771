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
/// ticks twice at one time), and any older ones that do not start before it either, so the held
/// start times are strictly increasing from the oldest to the newest. That order is what lets
/// [`Self::at`] and [`Self::next_change`] find their command by bisection (⌈log₂ 128⌉ = 7
/// comparisons) instead of a scan of the ring.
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
    /// The newest commands that do not start before `from` are replaced by it (module doc: the
    /// start times stay strictly increasing). A `from` that is not a number is ignored.
    pub fn push(&mut self, from: Real, wrench: Wrench) {
        if from.is_nan() {
            return;
        }
        while let Some(last) = self.len.checked_sub(1).and_then(|k| self.nth(k)) {
            if from > last.from {
                break;
            }
            self.len -= 1;
        }
        let command = Command { from, wrench };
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

    /// The command measured to act from `from` on, in place of every held one that starts in
    /// `(after, from]`, keeping those that start after `from`: a flight's thrusts, measured from
    /// the vehicles' attitudes at `from` (the previous measurement at `after`), which arrive
    /// after the commands sent for later times. On a full ring the oldest is dropped first; a
    /// command older than every one held then is dropped instead.
    pub fn insert_measured(&mut self, after: Real, from: Real, wrench: Wrench) {
        if from.is_nan() || after.is_nan() {
            return;
        }
        let hi = self.started_by(from);
        let lo = self.started_by(after).min(hi);
        let command = Command { from, wrench };
        if hi > lo {
            // overwrite the first of the replaced, close the gap of the others
            let gap = hi - lo - 1;
            let slot = self.slot(lo);
            if let Some(c) = self.ring.get_mut(slot) {
                *c = command;
            }
            let mut k = lo + 1;
            while k + gap < self.len {
                let (to, src) = (self.slot(k), self.slot(k + gap));
                if let Some(c) = self.ring.get(src).copied() {
                    if let Some(t) = self.ring.get_mut(to) {
                        *t = c;
                    }
                }
                k += 1;
            }
            self.len -= gap;
            return;
        }
        let mut k = lo;
        if self.len >= HISTORY_LEN {
            if k == 0 {
                return;
            }
            self.start = self.slot(1);
            self.len -= 1;
            k -= 1;
        }
        // shift the entries k.. one place towards the newest end, then write entry k
        let mut j = self.len;
        while j > k {
            let (to, src) = (self.slot(j), self.slot(j - 1));
            if let Some(c) = self.ring.get(src).copied() {
                if let Some(t) = self.ring.get_mut(to) {
                    *t = c;
                }
            }
            j -= 1;
        }
        let slot = self.slot(k);
        if let Some(c) = self.ring.get_mut(slot) {
            *c = command;
        }
        self.len += 1;
    }

    /// The number of held commands that start at or before `t`: the index of the first that
    /// starts after it (0 for a `t` before all, or not a number). By bisection over the strictly
    /// increasing start times (module doc).
    fn started_by(&self, t: Real) -> usize {
        // `len <= HISTORY_LEN` always; the explicit bound keeps `lo + hi` (≤ 2·128) visibly free
        // of overflow, so the firmware's build (overflow checks on, panic-never link) has no
        // panic path here.
        let (mut lo, mut hi) = (0, self.len.min(HISTORY_LEN));
        // invariant: entries < lo start at or before t, entries >= hi after it (or t is NaN)
        while lo < hi {
            let mid = (lo + hi) / 2;
            match self.nth(mid) {
                Some(c) if c.from <= t => lo = mid + 1,
                _ => hi = mid,
            }
        }
        lo
    }

    /// The wrench acting at time `t`: the newest command with `from ≤ t`; zero before the first
    /// command (and before the oldest held, which a validated horizon never asks for).
    pub fn at(&self, t: Real) -> Wrench {
        self.segment(t, t).0
    }

    /// The first time after `t` (exclusive) at which the acting command changes, if before
    /// `until`; `None` when the command acting at `t` acts until `until`.
    pub fn next_change(&self, t: Real, until: Real) -> Option<Real> {
        self.change_after(self.started_by(t), t, until)
    }

    /// [`Self::at`] and [`Self::next_change`] together, from one bisection: the wrench acting at
    /// `t` and the time it stops acting, if before `until` (what one integration segment needs).
    pub fn segment(&self, t: Real, until: Real) -> (Wrench, Option<Real>) {
        let k = self.started_by(t);
        let acting = k
            .checked_sub(1)
            .and_then(|j| self.nth(j))
            .map_or_else(Wrench::zero, |c| c.wrench);
        (acting, self.change_after(k, t, until))
    }

    /// The start of entry `k` (the first after `t`), if it is after `t` and before `until`.
    fn change_after(&self, k: usize, t: Real, until: Real) -> Option<Real> {
        let c = self.nth(k)?;
        (c.from > t && c.from < until).then_some(c.from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vec3;

    fn w(x: Real) -> Wrench {
        Wrench::new(Vec3::new(x, 0.0, 0.0), Vec3::zeros())
    }

    /// A measured command replaces those since the previous measurement and keeps the later
    /// ones (reference: the same history pushed in time order without the replaced); on a full
    /// ring it drops the oldest, and one older than all held is dropped.
    #[test]
    fn a_measured_command_keeps_the_later_commands() {
        let pushed = |entries: &[(Real, Real)]| {
            let mut h = WrenchHistory::new();
            for &(t, x) in entries {
                h.push(t, w(x));
            }
            h
        };
        let same = |h: &WrenchHistory, r: &WrenchHistory| {
            assert_eq!(h.len(), r.len());
            for k in 0..70 {
                let t = 0.001 * k as Real;
                assert_eq!(h.at(t), r.at(t), "t {t}");
                assert_eq!(h.next_change(t, 1.0), r.next_change(t, 1.0), "t {t}");
            }
        };
        let mut h = pushed(&[
            (0.0, 0.0),
            (0.01, 1.0),
            (0.02, 2.0),
            (0.03, 3.0),
            (0.04, 4.0),
            (0.05, 5.0),
        ]);
        // measured at 0.025, the previous measurement at 0.005: replaces 0.01 and 0.02
        h.insert_measured(0.005, 0.025, w(10.0));
        same(
            &h,
            &pushed(&[
                (0.0, 0.0),
                (0.025, 10.0),
                (0.03, 3.0),
                (0.04, 4.0),
                (0.05, 5.0),
            ]),
        );
        // one replaced each: 0.03 by 0.035, 0.04 by 0.045; 0.05 kept
        h.insert_measured(0.025, 0.035, w(20.0));
        h.insert_measured(0.035, 0.045, w(30.0));
        same(
            &h,
            &pushed(&[
                (0.0, 0.0),
                (0.025, 10.0),
                (0.035, 20.0),
                (0.045, 30.0),
                (0.05, 5.0),
            ]),
        );
        // none held in (0.045, 0.047]: inserted between two held
        h.insert_measured(0.045, 0.047, w(40.0));
        same(
            &h,
            &pushed(&[
                (0.0, 0.0),
                (0.025, 10.0),
                (0.035, 20.0),
                (0.045, 30.0),
                (0.047, 40.0),
                (0.05, 5.0),
            ]),
        );
        let mut full = WrenchHistory::new();
        for k in 0..HISTORY_LEN {
            full.push(k as Real, w(k as Real));
        }
        full.insert_measured(-2.0, -1.0, w(-1.0));
        assert_eq!(full.len(), HISTORY_LEN);
        assert_eq!(full.at(0.5), w(0.0));
        full.insert_measured(5.0, 5.5, w(55.0));
        assert_eq!(full.len(), HISTORY_LEN);
        assert_eq!(full.at(0.5), Wrench::zero()); // the oldest (0) dropped
        assert_eq!(full.at(5.7), w(55.0));
        assert_eq!(full.at(6.2), w(6.0));
        assert_eq!(full.at(HISTORY_LEN as Real), w((HISTORY_LEN - 1) as Real));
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

    /// The reference for the bisection: the ring as it was first written (a command that does
    /// not start after the newest replaces the newest only; `at` the newest command with
    /// `from ≤ t` and `next_change` the oldest with `from > t`, each by a scan of every entry).
    struct Scanned(Vec<Command>);

    impl Scanned {
        fn push(&mut self, from: Real, wrench: Wrench) {
            match self.0.last_mut() {
                Some(last) if from <= last.from => *last = Command { from, wrench },
                _ => {
                    self.0.push(Command { from, wrench });
                    if self.0.len() > HISTORY_LEN {
                        self.0.remove(0);
                    }
                }
            }
        }
        fn at(&self, t: Real) -> Wrench {
            self.0
                .iter()
                .rev()
                .find(|c| c.from <= t)
                .map_or_else(Wrench::zero, |c| c.wrench)
        }
        fn next_change(&self, t: Real, until: Real) -> Option<Real> {
            let c = self.0.iter().find(|c| c.from > t)?;
            (c.from < until).then_some(c.from)
        }
    }

    /// The bisection answers as the scan of every entry did, for the pushes a front end makes:
    /// commands at the control rate, each `τ_a` ahead, interleaved with the thrusts as produced at
    /// the attitude rate (which replace a command pushed ahead of them), repeated times, and more
    /// than a ring's worth so that the ring wraps. Queried at every held start time, just before
    /// and after it, between entries, before the oldest and after the newest, and at NaN.
    #[test]
    fn the_bisection_finds_what_a_scan_of_the_ring_finds() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(22);
        for case in 0..40 {
            let (mut h, mut reference) = (WrenchHistory::new(), Scanned(Vec::new()));
            let control = [0.005, 0.01, 0.02][case % 3];
            let attitude = [0.002, 0.001, 0.004][case % 3];
            let delay = [0.0, 0.02, 0.003, 0.05][case % 4];
            let (mut t_control, mut t_attitude, mut k, mut last) = (0.0, 0.0, 0.0, 0.0);
            for _ in 0..(3 * HISTORY_LEN) {
                k += 1.0;
                let from = if k > 1.0 && rng.random_bool(0.05) {
                    // now and then a second push at the previous push's time
                    last
                } else if t_attitude <= t_control {
                    // the earlier of the two next events, as a front end's loop runs them
                    t_attitude += attitude;
                    t_attitude - attitude
                } else {
                    t_control += control;
                    t_control - control + delay
                };
                last = from;
                h.push(from, w(k));
                reference.push(from, w(k));
                assert_eq!(h.len(), reference.0.len(), "case {case}");
                let mut queries: Vec<Real> = vec![Real::NAN, -1.0, 1e9];
                for c in &reference.0 {
                    queries.extend([
                        c.from,
                        c.from - 1e-4,
                        c.from + 1e-4,
                        c.from + 0.5 * attitude,
                    ]);
                }
                for t in queries {
                    assert_eq!(h.at(t), reference.at(t), "case {case} at({t})");
                    for until in [t + 0.5 * attitude, t + 0.05, Real::INFINITY] {
                        let expected = reference.next_change(t, until);
                        assert_eq!(
                            h.next_change(t, until),
                            expected,
                            "case {case} next_change({t}, {until})"
                        );
                        assert_eq!(h.segment(t, until), (reference.at(t), expected));
                    }
                }
            }
        }
    }

    /// A command pushed before the two newest replaces both, so the start times stay increasing; a
    /// NaN time is ignored.
    #[test]
    fn a_command_older_than_several_replaces_them_all() {
        let mut h = WrenchHistory::new();
        for k in 0..5 {
            h.push(k as Real, w(k as Real));
        }
        h.push(2.5, w(-1.0));
        assert_eq!(h.len(), 4); // 0, 1, 2, 2.5: the 3 and the 4 are gone
        assert_eq!(h.at(2.4), w(2.0));
        assert_eq!(h.at(3.5), w(-1.0));
        assert_eq!(h.at(10.0), w(-1.0));
        assert_eq!(h.next_change(1.0, 10.0), Some(2.0));
        assert_eq!(h.next_change(2.0, 10.0), Some(2.5));
        assert_eq!(h.next_change(2.5, 10.0), None);
        h.push(Real::NAN, w(7.0));
        assert_eq!(h.len(), 4);
        assert_eq!(h.at(10.0), w(-1.0));
    }
}
