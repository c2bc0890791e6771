//! The lock-step rule of N SITL instances on one plant: when a round of physics is due, and what
//! each arriving servo packet asks for. No sockets, no clock: [`super::ardupilot_server`] feeds it.
//!
//! Each SITL instance sends one servo packet per frame and waits for the reply; without a reply
//! for a second it sends the same frame again (same `frame_count`); a restarted SITL counts
//! from 0 again ([`FrameCounter`]). The physics of N coupled vehicles takes one step for all:
//!
//! - a **new frame** of instance $i$ is held as $i$'s pending frame (its PWM the newest; a later
//!   new frame before the round replaces it: one step, the newest command);
//! - the **round** is due when every instance has a pending frame: the plant steps once with
//!   them all, every instance gets its reply, no frame is pending;
//! - a **resent frame** (the count already seen) is not a new step: if its reply was sent, the
//!   same reply goes again; if it is still pending (waiting for another instance), nothing;
//! - a **restart** (count lower than the last) resets the physics (the coupled plant cannot
//!   restart one vehicle alone: every vehicle goes back to the stand, time to 0; the others read
//!   a timestamp that went back, which SITL treats as a physics reset) and the frame is pending;
//! - an instance whose process **exited** ([`Lockstep::retire`]) is no longer waited for: its
//!   vehicle's frame in every later round is [`ServoPacket::motors_off`] (PWM 0: every motor below
//!   `MOT_SPIN_MIN`, no thrust), as a quadrotor whose autopilot died; the plant goes on with
//!   the others, which is what lets a ground station see the failure and land the rest. Its
//!   packets, should any still arrive, are ignored. No round is due once every instance retired.

use super::ardupilot_json::{FrameAction, FrameCounter, ServoPacket};

/// What to do after a packet arrived.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arrival {
    /// Nothing yet (waiting for other instances' frames, or a resend of a pending frame).
    Wait,
    /// Send instance's last reply again.
    Resend,
    /// Every instance has a new frame: take the round ([`Lockstep::take_round`]).
    Ready,
    /// The instance restarted: reset the physics; then `Ready` if `ready`.
    Restart {
        /// Every instance has a pending frame after this one.
        ready: bool,
    },
}

/// Counters of the rule.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LockstepCounters {
    /// Rounds taken.
    pub rounds: u64,
    /// Resent frames answered again.
    pub resends: u64,
    /// Resent frames still pending (no reply yet).
    pub pending_resends: u64,
    /// New frames that replaced a pending one before its round (frames lost to the round).
    pub replaced: u64,
    /// Restarts seen.
    pub restarts: u64,
}

/// The lock-step state of N instances.
#[derive(Clone, Debug)]
pub struct Lockstep<const N: usize> {
    counters: [FrameCounter; N],
    pending: [Option<ServoPacket>; N],
    replied: [bool; N],
    retired: [bool; N],
    stats: LockstepCounters,
}

impl<const N: usize> Default for Lockstep<N> {
    fn default() -> Self {
        Self {
            counters: [FrameCounter::default(); N],
            pending: [None; N],
            replied: [false; N],
            retired: [false; N],
            stats: LockstepCounters::default(),
        }
    }
}

impl<const N: usize> Lockstep<N> {
    /// Classifies instance `i`'s packet (`i < N`; a larger index is ignored: `Wait`).
    pub fn accept(&mut self, i: usize, packet: ServoPacket) -> Arrival {
        if i >= N || self.retired[i] {
            return Arrival::Wait;
        }
        match self.counters[i].accept(packet.frame_count) {
            FrameAction::Step => {
                if self.pending[i].replace(packet).is_some() {
                    self.stats.replaced += 1;
                }
                if self.all_pending() {
                    Arrival::Ready
                } else {
                    Arrival::Wait
                }
            }
            FrameAction::Resend => {
                if self.pending[i].is_some() || !self.replied[i] {
                    self.stats.pending_resends += 1;
                    Arrival::Wait
                } else {
                    self.stats.resends += 1;
                    Arrival::Resend
                }
            }
            FrameAction::Restart => {
                self.stats.restarts += 1;
                self.pending[i] = Some(packet);
                self.replied[i] = false;
                Arrival::Restart {
                    ready: self.all_pending(),
                }
            }
        }
    }

    /// Every live instance has a pending frame, and one is live.
    fn all_pending(&self) -> bool {
        self.live() > 0
            && self
                .pending
                .iter()
                .zip(self.retired)
                .all(|(p, r)| r || p.is_some())
    }

    /// Instance `i` exited (`i < N`; a larger index is ignored): no longer waited for, its
    /// motors off from the next round on (module doc). Returns whether a round is now due.
    pub fn retire(&mut self, i: usize) -> bool {
        if i < N {
            self.retired[i] = true;
            self.pending[i] = None;
        }
        self.all_pending()
    }

    /// Instances not retired.
    pub fn live(&self) -> usize {
        self.retired.iter().filter(|r| !**r).count()
    }

    /// Which instances have no pending frame (the ones the round waits for).
    pub fn waiting_for(&self) -> impl Iterator<Item = usize> + '_ {
        self.pending
            .iter()
            .enumerate()
            .filter(|(i, p)| p.is_none() && !self.retired[*i])
            .map(|(i, _)| i)
    }

    /// The round's frames, when every instance has one; they are no longer pending and count
    /// as answered.
    pub fn take_round(&mut self) -> Option<[ServoPacket; N]> {
        if !self.all_pending() {
            return None;
        }
        let mut out = [ServoPacket::motors_off(); N];
        for ((o, p), r) in out
            .iter_mut()
            .zip(self.pending.iter_mut())
            .zip(self.retired)
        {
            if !r {
                *o = p.take()?;
            }
        }
        self.replied = [true; N];
        self.stats.rounds += 1;
        Some(out)
    }

    /// Counters.
    pub fn counters(&self) -> LockstepCounters {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(count: u32, pwm0: u16) -> ServoPacket {
        let mut pwm = [0u16; 32];
        pwm[0] = pwm0;
        ServoPacket {
            frame_rate: 400,
            frame_count: count,
            pwm,
            channels: 16,
        }
    }

    /// The rule of the module doc, case by case, on three instances.
    #[test]
    fn rounds_wait_for_all_resends_and_restarts() {
        let mut l = Lockstep::<3>::default();
        assert_eq!(l.accept(0, p(1, 1100)), Arrival::Wait);
        assert_eq!(l.accept(1, p(1, 1100)), Arrival::Wait);
        assert_eq!(l.waiting_for().collect::<Vec<_>>(), vec![2]);
        // a resend of a pending frame: nothing to send, no step
        assert_eq!(l.accept(0, p(1, 1100)), Arrival::Wait);
        assert!(l.take_round().is_none());
        assert_eq!(l.accept(2, p(7, 1100)), Arrival::Ready);
        let r = l.take_round().unwrap();
        assert_eq!(
            [r[0].frame_count, r[1].frame_count, r[2].frame_count],
            [1, 1, 7]
        );
        assert!(l.take_round().is_none());
        // answered frames resent: the same reply again, no step
        assert_eq!(l.accept(1, p(1, 1100)), Arrival::Resend);
        // a newer frame replaces a pending one: still one round, with the newest PWM
        assert_eq!(l.accept(0, p(2, 1200)), Arrival::Wait);
        assert_eq!(l.accept(0, p(3, 1300)), Arrival::Wait);
        assert_eq!(l.accept(1, p(2, 1200)), Arrival::Wait);
        // instance 2 restarts (count back to 0)
        assert_eq!(l.accept(2, p(0, 1000)), Arrival::Restart { ready: true });
        let r = l.take_round().unwrap();
        assert_eq!(r[0].pwm[0], 1300);
        let c = l.counters();
        assert_eq!(
            (
                c.rounds,
                c.resends,
                c.pending_resends,
                c.replaced,
                c.restarts
            ),
            (2, 1, 1, 1, 1)
        );
        assert_eq!(l.accept(5, p(0, 1000)), Arrival::Wait);
    }

    /// An exited instance: the round no longer waits for it, its frame is motors-off, its
    /// packets are ignored; none is due once all exited.
    #[test]
    fn a_retired_instance_is_not_waited_for_and_has_its_motors_off() {
        let mut l = Lockstep::<3>::default();
        assert_eq!(l.accept(0, p(1, 1500)), Arrival::Wait);
        assert_eq!(l.accept(2, p(1, 1600)), Arrival::Wait);
        assert_eq!(l.waiting_for().collect::<Vec<_>>(), vec![1]);
        // instance 1 dies while the others wait for it: the round is due at once
        assert!(l.retire(1));
        assert_eq!(l.live(), 2);
        assert_eq!(l.waiting_for().count(), 0);
        let r = l.take_round().unwrap();
        assert_eq!([r[0].pwm[0], r[1].pwm[0], r[2].pwm[0]], [1500, 0, 1600]);
        assert_eq!(r[1], ServoPacket::motors_off());
        // a late packet of the dead instance changes nothing
        assert_eq!(l.accept(1, p(2, 1700)), Arrival::Wait);
        assert_eq!(l.accept(0, p(2, 1500)), Arrival::Wait);
        assert_eq!(l.accept(2, p(2, 1600)), Arrival::Ready);
        assert_eq!(l.take_round().unwrap()[1].pwm[0], 0);
        // the others die too: no round is ever due again
        assert!(!l.retire(0));
        assert!(!l.retire(2));
        assert_eq!(l.live(), 0);
        assert!(l.take_round().is_none());
        assert_eq!(l.accept(0, p(3, 1500)), Arrival::Wait);
        assert!(!l.retire(7));
    }
}
