//! The measurement time of a time-stamped sample on the receiver's clock, estimated online
//! (docs/ROBUST.md, "Latency in flight").
//!
//! A sample stamped $s_k$ on the sender's clock arrives at $a_k$ on ours. With an unknown clock
//! offset $o$ and a transport latency $\ell_k \ge \ell_{\min}$, $a_k - s_k = o + \ell_k$. One-way
//! stamps cannot tell $o$ from $\ell_{\min}$, so the floor $\ell_{\min}$ (the mocap's processing and
//! the link's least delay) is configured, and the rest is measured: the running minimum
//! $\hat c = \min_k(a_k - s_k)$ estimates $o + \ell_{\min}$, and
//! $$\hat t_k = s_k + \hat c - \ell_{\min}$$
//! is the sample's measurement time on our clock. A sample that waited longer in a queue (a
//! Wi-Fi burst) gets its true, older time. The minimum leaks upwards by `drift` (s/s) so that a
//! clock drifting slower than the sender's is followed.

use crate::Real;

/// The online estimate of a sample's measurement time (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatencyEstimator {
    floor: Real,
    drift: Real,
    /// running minimum of arrival − stamp (s), and the arrival it was last updated at
    least: Option<(Real, Real)>,
}

impl LatencyEstimator {
    /// An estimator with the configured latency floor $\ell_{\min}$ (s, ≥ 0) and drift allowance
    /// (s/s, ≥ 0; 1e-4 follows crystal clocks).
    pub fn new(floor: Real, drift: Real) -> Self {
        Self {
            floor: if floor.is_finite() {
                floor.max(0.0)
            } else {
                0.0
            },
            drift: if drift.is_finite() {
                drift.max(0.0)
            } else {
                0.0
            },
            least: None,
        }
    }

    /// The measurement time (our clock, s) of a sample that arrived at `arrival` (our clock, s)
    /// stamped `stamp` (the sender's clock, s). Without a usable stamp (not finite), the
    /// arrival minus the floor.
    pub fn measured_at(&mut self, arrival: Real, stamp: Real) -> Real {
        if !(arrival.is_finite() && stamp.is_finite()) {
            return arrival - self.floor;
        }
        let gap = arrival - stamp;
        let least = match self.least {
            None => gap,
            Some((c, at)) => {
                let leaked = c + self.drift * (arrival - at).max(0.0);
                leaked.min(gap)
            }
        };
        self.least = Some((least, arrival));
        stamp + least - self.floor
    }

    /// The sender's clock to ours, $\hat o = \hat c - \ell_{\min}$ (s): a time $s$ on the sender's
    /// clock is $s + \hat o$ on ours. `None` before the first stamped sample. It is exact when
    /// the least-delayed sample seen took exactly the floor (a flight's log keeps it to align the
    /// SITL's truth, `smqt truth`).
    pub fn clock_offset(&self) -> Option<Real> {
        self.least.map(|(c, _)| c - self.floor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sender clock 1000 s ahead, a least latency of 4 ms (configured as the floor) plus
    /// jitter of 0–1 ms and one 30 ms burst: every sample's measurement time is its true one, to
    /// round-off (1e-9 s), the burst included, once the least-delayed sample has been seen (k = 0
    /// has no jitter).
    #[test]
    fn the_measurement_time_follows_the_stamps_and_the_floor() {
        let mut e = LatencyEstimator::new(0.004, 0.0);
        for k in 0..100 {
            let taken = k as Real * 0.01; // true measurement time, our clock
            let jitter = if k == 50 {
                0.030
            } else {
                0.0005 * ((k % 3) as Real)
            };
            let stamp = taken + 1000.0;
            let arrival = taken + 0.004 + jitter;
            let t = e.measured_at(arrival, stamp);
            assert!((t - taken).abs() < 1e-9, "k {k}: {t} vs {taken}");
        }
        // the sender's clock is ours + 1000 s
        let o = e.clock_offset().unwrap();
        assert!((o + 1000.0).abs() < 1e-9, "{o}");
    }

    #[test]
    fn without_a_stamp_the_floor_is_the_latency() {
        let mut e = LatencyEstimator::new(0.005, 0.0);
        assert_eq!(e.measured_at(2.0, Real::NAN), 1.995);
        assert_eq!(e.clock_offset(), None);
    }
}
