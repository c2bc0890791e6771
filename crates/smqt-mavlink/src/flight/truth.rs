//! The true tip error of a flight flown against `smqt sitl` (`smqt truth`; docs/ROBUST.md,
//! "Latency in flight").
//!
//! A flight has no truth: its log's tool state is the motion capture's, noise included (0.5 mm
//! and 0.1° give about 3 mm RMS at the tip of the Fig. 5 tool), and its tip error compares a
//! sample taken a latency earlier with the reference of now. A SITL has it: `smqt sitl -o` logs
//! the plant's true state on the plant's time, which starts when the plant is released from its
//! stand, at SITL clock $c_r$ (the SITL's `smqt.sitl` metadata, [`SitlTiming`]); the mocap's
//! `ODOMETRY.time_usec` is stamped on the SITL clock. The flight's log keeps, in its
//! `smqt.flight` metadata ([`FlightTiming`]), the offset of that clock to its own, $\hat o$ (fly
//! clock = SITL clock + $\hat o$,
//! [`LatencyEstimator::clock_offset`](smqt_core::robust::latency::LatencyEstimator::clock_offset)),
//! and the times of the mission's first and last frames. A mission frame at fly time $t_k$ with
//! reference $y_d(t_k)$ is paired with the plant's true tip at plant time
//! $\tau_k = t_k - \hat o - c_r$, linearly interpolated between the SITL frames around $\tau_k$:
//! $$e_k = \lvert y(t_k - \hat o - c_r) - y_d(t_k)\rvert, \qquad
//!   \mathrm{RMS} = \sqrt{\tfrac1K \textstyle\sum_k e_k^2}, \qquad \max_k e_k,$$
//! the definitions of a simulation's tip RMS and maximum over the mission's frames.
//!
//! **What bounds it.** $\hat o$ is exact when the least-delayed mocap sample took exactly the
//! configured floor (the scenario's `sensors.latency`); an error $\delta$ in it pairs each
//! reference with the tip $\delta$ earlier or later, which moves each $e_k$ by at most
//! $\lvert\dot y\rvert\,\delta$. [`Truth`] gives the RMS at $\hat o \pm 1$ ms beside it, so the
//! sensitivity is read off the report. The interpolation's error is at most
//! $h^2 \max\lvert\ddot y\rvert / 8$ for SITL frames $h$ apart. A real-time SITL that fell
//! behind the wall clock (its `overruns`) runs its clock slower than ours from then on: the
//! pairing is then late by the lag, which the report cannot see; check the SITL's overruns.

use std::collections::BTreeMap;

use serde::Serialize;
use smqt_sim::record::Frame;

/// The name of the flight log's metadata record ([`FlightTiming`]).
pub const FLIGHT_METADATA: &str = "smqt.flight";
/// The name of the SITL log's metadata record ([`SitlTiming`]).
pub const SITL_METADATA: &str = "smqt.sitl";

/// What a SITL's log keeps to be aligned with a flight (module doc): the `smqt.sitl` metadata
/// record, written by `smqt sitl -o` before it closes the log.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SitlTiming {
    /// $c_r$: the SITL clock at which the plant was released, its time 0 (s); `None` when it
    /// never flew.
    pub release_clock_s: Option<f64>,
}

impl SitlTiming {
    /// The metadata entries (Rust's shortest round-trip decimal).
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        self.release_clock_s
            .map(|c| ("release_clock_s".to_string(), format!("{c:?}")))
            .into_iter()
            .collect()
    }

    /// Reads [`Self::to_metadata`]'s entries; a value that is not a finite number is an error
    /// naming its key.
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Result<Self, TruthError> {
        Ok(Self {
            release_clock_s: number(m, "release_clock_s", SITL_METADATA)?,
        })
    }
}

/// The entry `key` of record `record` as a finite number (`None` when absent).
fn number(
    m: &BTreeMap<String, String>,
    key: &'static str,
    record: &'static str,
) -> Result<Option<f64>, TruthError> {
    match m.get(key) {
        None => Ok(None),
        Some(v) => match v.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(Some(x)),
            _ => Err(TruthError::BadValue {
                record,
                key,
                value: v.chars().take(40).collect(),
            }),
        },
    }
}

/// What a flight's log keeps to be aligned with a SITL's truth (module doc): the `smqt.flight`
/// metadata record, written by `smqt fly` before it closes the log.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct FlightTiming {
    /// $\hat o$: fly clock minus the mocap sender's clock (s); `None` when no stamped mocap
    /// sample arrived.
    pub clock_offset_s: Option<f64>,
    /// The fly-clock time of the mission's first frame (s); `None` without a mission frame.
    pub mission_start_s: Option<f64>,
    /// The fly-clock time of the mission's last frame (s).
    pub mission_end_s: Option<f64>,
}

const KEYS: [&str; 3] = ["clock_offset_s", "mission_start_s", "mission_end_s"];

impl FlightTiming {
    /// The metadata entries: each known value by its key (Rust's shortest round-trip decimal).
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        KEYS.iter()
            .zip(self.values())
            .filter_map(|(k, v)| v.map(|v| (k.to_string(), format!("{v:?}"))))
            .collect()
    }

    /// Reads the entries of [`Self::to_metadata`]; a key that is there but not a finite number
    /// is an error naming it (an absent key is `None`).
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Result<Self, TruthError> {
        let get = |key| number(m, key, FLIGHT_METADATA);
        Ok(Self {
            clock_offset_s: get(KEYS[0])?,
            mission_start_s: get(KEYS[1])?,
            mission_end_s: get(KEYS[2])?,
        })
    }

    fn values(&self) -> [Option<f64>; 3] {
        [
            self.clock_offset_s,
            self.mission_start_s,
            self.mission_end_s,
        ]
    }
}

/// The true tip error of a flight's mission (module doc).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Truth {
    /// Mission frames paired.
    pub frames: usize,
    /// True tip error RMS over the mission (m).
    pub tip_rms: f64,
    /// Largest true tip error over the mission (m).
    pub tip_max: f64,
    /// The mean true tip error $\frac1K\sum_k (y - y_d)$, world (m): its steady part.
    pub tip_error_mean_world: [f64; 3],
    /// The flight's own (motion-capture) tip error RMS over the same frames (m).
    pub measured_tip_rms: f64,
    /// $\hat o$ used (s).
    pub clock_offset_s: f64,
    /// $c_r$ used (s).
    pub release_clock_s: f64,
    /// The true RMS with the pairing 1 ms earlier and 1 ms later (m): the sensitivity to an
    /// error in $\hat o$ (`None` where the SITL log does not cover the shifted window).
    pub tip_rms_shifted: [Option<f64>; 2],
    /// Largest spacing of the SITL frames around a pairing (s; the interpolation's $h$).
    pub sitl_spacing_max_s: f64,
}

/// Why a flight's truth cannot be computed. Each names what is missing.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum TruthError {
    /// A metadata value that is not a finite number.
    #[error("`{record}` metadata, key `{key}`: {value:?} is not a finite number")]
    BadValue {
        /// the record
        record: &'static str,
        /// the key
        key: &'static str,
        /// its value (first 40 characters)
        value: String,
    },
    /// A value the pairing needs is not in its record.
    #[error("`{record}` metadata has no `{key}`: {why}")]
    Missing {
        /// the record
        record: &'static str,
        /// the key
        key: &'static str,
        /// what that means
        why: &'static str,
    },
    /// The SITL log has no frame.
    #[error("the SITL log has no frames (was it written with `smqt sitl -o`?)")]
    NoSitlFrames,
    /// No flight frame lies in the mission's window.
    #[error("the flight log has no frame in its mission, t = {from} .. {to} s")]
    NoMissionFrames {
        /// start (fly clock, s)
        from: f64,
        /// end (fly clock, s)
        to: f64,
    },
    /// The SITL log does not cover the mission on the plant's time.
    #[error(
        "the SITL log covers plant time {sitl_from:.3} .. {sitl_to:.3} s, the mission needs {from:.3} .. {to:.3} s (fly clock − {shift} s): is it the log of the SITL this flight flew against?"
    )]
    NotCovered {
        /// first SITL frame (s)
        sitl_from: f64,
        /// last SITL frame (s)
        sitl_to: f64,
        /// the mission's start on the plant's time (s)
        from: f64,
        /// its end (s)
        to: f64,
        /// $\hat o + c_r$ (s)
        shift: f64,
    },
}

fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The true tip at SITL time `tau`, linearly interpolated, and the spacing of the two frames
/// around it; `None` outside the log. `sitl` is in time order.
fn true_tip(sitl: &[Frame], tau: f64) -> Option<([f64; 3], f64)> {
    let (first, last) = (sitl.first()?, sitl.last()?);
    if !(first.t..=last.t).contains(&tau) {
        return None;
    }
    let j = sitl.partition_point(|f| f.t <= tau);
    let (a, b) = if j >= sitl.len() {
        (last, last)
    } else {
        (&sitl[j.saturating_sub(1)], &sitl[j])
    };
    let h = b.t - a.t;
    let s = if h > 0.0 { (tau - a.t) / h } else { 0.0 };
    let (ya, yb) = (&a.tip_position_world, &b.tip_position_world);
    Some((core::array::from_fn(|i| ya[i] + s * (yb[i] - ya[i])), h))
}

/// The true tip error of `mission` paired at `offset`; `None` when a pairing falls outside the
/// SITL log.
struct Paired {
    rms: f64,
    max: f64,
    mean: [f64; 3],
    spacing: f64,
}

fn paired(mission: &[&Frame], sitl: &[Frame], offset: f64) -> Option<Paired> {
    let (mut sum, mut max, mut spacing) = (0.0, 0.0f64, 0.0f64);
    let mut mean = [0.0; 3];
    for f in mission {
        let (y, h) = true_tip(sitl, f.t - offset)?;
        let r = &f.tip_ref_position_world;
        let e = [y[0] - r[0], y[1] - r[1], y[2] - r[2]];
        for (m, e) in mean.iter_mut().zip(e) {
            *m += e;
        }
        let e = norm(&e);
        sum += e * e;
        max = max.max(e);
        spacing = spacing.max(h);
    }
    let k = mission.len() as f64;
    Some(Paired {
        rms: (sum / k).sqrt(),
        max,
        mean: mean.map(|m| m / k),
        spacing,
    })
}

/// The true tip error of the flight's mission (module doc): `flight` the flight log's frames,
/// `timing` its `smqt.flight` record, `sitl` the SITL log's frames (time order) and `sitl_timing`
/// its `smqt.sitl` record.
pub fn mission_truth(
    flight: &[Frame],
    timing: &FlightTiming,
    sitl: &[Frame],
    sitl_timing: &SitlTiming,
) -> Result<Truth, TruthError> {
    let missing = |record, key, why| TruthError::Missing { record, key, why };
    let clock = timing.clock_offset_s.ok_or(missing(
        FLIGHT_METADATA,
        "clock_offset_s",
        "no time-stamped mocap sample arrived in the flight",
    ))?;
    let no_mission = "the flight never reached its mission";
    let from =
        timing
            .mission_start_s
            .ok_or(missing(FLIGHT_METADATA, "mission_start_s", no_mission))?;
    let to = timing
        .mission_end_s
        .ok_or(missing(FLIGHT_METADATA, "mission_end_s", no_mission))?;
    let release = sitl_timing.release_clock_s.ok_or(missing(
        SITL_METADATA,
        "release_clock_s",
        "the SITL's plant never left its stand",
    ))?;
    // fly clock − plant time
    let offset = clock + release;
    let (Some(first), Some(last)) = (sitl.first(), sitl.last()) else {
        return Err(TruthError::NoSitlFrames);
    };
    let mission: Vec<&Frame> = flight
        .iter()
        .filter(|f| (from..=to).contains(&f.t))
        .collect();
    if mission.is_empty() {
        return Err(TruthError::NoMissionFrames { from, to });
    }
    let p = paired(&mission, sitl, offset).ok_or(TruthError::NotCovered {
        sitl_from: first.t,
        sitl_to: last.t,
        from: from - offset,
        to: to - offset,
        shift: offset,
    })?;
    let measured = mission
        .iter()
        .map(|f| norm(&f.tip_error_world).powi(2))
        .sum::<f64>()
        / mission.len() as f64;
    let shifted = |dt: f64| paired(&mission, sitl, offset + dt).map(|p| p.rms);
    Ok(Truth {
        frames: mission.len(),
        tip_rms: p.rms,
        tip_max: p.max,
        tip_error_mean_world: p.mean,
        measured_tip_rms: measured.sqrt(),
        clock_offset_s: clock,
        release_clock_s: release,
        tip_rms_shifted: [shifted(1e-3), shifted(-1e-3)],
        sitl_spacing_max_s: p.spacing,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plant's true tip on the SITL clock: a smooth path with $|\ddot y| \le 4$ m/s².
    fn path(tau: f64) -> [f64; 3] {
        [tau.sin(), (2.0 * tau).cos(), 0.1 * tau]
    }

    fn frame(t: f64, tip: [f64; 3], reference: [f64; 3]) -> Frame {
        Frame {
            t,
            tip_position_world: tip,
            tip_ref_position_world: reference,
            tip_error_world: core::array::from_fn(|i| tip[i] - reference[i]),
            ..Frame::default()
        }
    }

    /// A SITL log at 400 Hz over plant time 0 .. 20 s, released at SITL clock 3.25 s; a flight
    /// whose clock is the SITL's + 1231.25 s (so plant time + 1234.5 s), at 200 Hz between SITL
    /// frames (phase 1.1 ms), mission 2 .. 18 s on the plant's time, whose reference is the true tip minus a known error $e_k$ of 0.5–2.5 mm. The
    /// truth is $e_k$'s RMS and maximum to the interpolation's bound $h^2 \max|\ddot y| / 8$
    /// = 2.5e-3² · 4 / 8 = 3.1e-6 m (the reference; the flight's frames outside the mission and
    /// its measured error, 10 cm, are not counted). Pairing with the offset's sign flipped
    /// misses the SITL log (an error), and 1 ms off moves it by up to |ẏ| · 1 ms ≈ 2.2 mm.
    #[test]
    fn the_truth_is_the_known_error_through_the_clock_offset() {
        let offset = 1234.5;
        let sitl: Vec<Frame> = (0..=8000)
            .map(|k| {
                let tau = k as f64 / 400.0;
                frame(tau, path(tau), [0.0; 3])
            })
            .collect();
        let mut flight = Vec::new();
        let (mut sum, mut max, mut n) = (0.0, 0.0f64, 0usize);
        for k in 0..4000 {
            let tau = 0.0011 + k as f64 / 200.0;
            let y = path(tau);
            let e = [
                0.002 * (0.3 * k as f64).sin(),
                0.0005 + 0.001 * (0.7 * k as f64).cos().abs(),
                0.0,
            ];
            let reference = core::array::from_fn(|i| y[i] - e[i]);
            let mut f = frame(tau + offset, y, reference);
            f.tip_error_world = [0.1, 0.0, 0.0];
            if (2.0..=18.0).contains(&tau) {
                let m = norm(&e);
                sum += m * m;
                max = max.max(m);
                n += 1;
            }
            flight.push(f);
        }
        let rms = (sum / n as f64).sqrt();
        let first = flight.iter().find(|f| f.t - offset >= 2.0).unwrap().t;
        let last = flight
            .iter()
            .rev()
            .find(|f| f.t - offset <= 18.0)
            .unwrap()
            .t;
        let timing = FlightTiming {
            clock_offset_s: Some(offset - 3.25),
            mission_start_s: Some(first),
            mission_end_s: Some(last),
        };
        let released = SitlTiming {
            release_clock_s: Some(3.25),
        };
        let t = mission_truth(&flight, &timing, &sitl, &released).unwrap();
        let bound = 2.5e-3f64.powi(2) * 4.0 / 8.0;
        assert_eq!(t.frames, n);
        assert!((t.tip_rms - rms).abs() <= bound, "{} vs {rms}", t.tip_rms);
        assert!((t.tip_max - max).abs() <= bound, "{} vs {max}", t.tip_max);
        assert!((t.measured_tip_rms - 0.1).abs() < 1e-12);
        assert!((t.sitl_spacing_max_s - 1.0 / 400.0).abs() < 1e-12);
        for s in t.tip_rms_shifted {
            let s = s.unwrap();
            assert!(s > rms + 1e-4 && s < rms + 2.3e-3, "{s} vs {rms}");
        }
        let flipped = FlightTiming {
            clock_offset_s: Some(-offset),
            ..timing
        };
        assert!(matches!(
            mission_truth(&flight, &flipped, &sitl, &released),
            Err(TruthError::NotCovered { .. })
        ));
        // without the release clock the pairing is refused
        assert!(matches!(
            mission_truth(&flight, &timing, &sitl, &SitlTiming::default()),
            Err(TruthError::Missing {
                key: "release_clock_s",
                ..
            })
        ));
        // the SITL clock taken for the plant's time (release 0): 3.25 s late, past the log's end
        assert!(matches!(
            mission_truth(
                &flight,
                &timing,
                &sitl,
                &SitlTiming {
                    release_clock_s: Some(0.0)
                }
            ),
            Err(TruthError::NotCovered { .. })
        ));
    }

    /// The record round-trips bit for bit; a value that is not a number is refused by its key,
    /// an absent one is `None`, and each missing piece is named.
    #[test]
    fn the_metadata_round_trips_and_bad_values_name_their_key() {
        let t = FlightTiming {
            clock_offset_s: Some(-0.1 - 1e-17),
            mission_start_s: Some(12.345678901234567),
            mission_end_s: None,
        };
        let m = t.to_metadata();
        assert_eq!(m.len(), 2);
        assert_eq!(FlightTiming::from_metadata(&m).unwrap(), t);
        let mut bad = m.clone();
        bad.insert("mission_end_s".into(), "NaN".into());
        assert_eq!(
            FlightTiming::from_metadata(&bad),
            Err(TruthError::BadValue {
                record: FLIGHT_METADATA,
                key: "mission_end_s",
                value: "NaN".into()
            })
        );
        let s = SitlTiming {
            release_clock_s: Some(3.0000000000000004),
        };
        assert_eq!(SitlTiming::from_metadata(&s.to_metadata()).unwrap(), s);
        let bad = BTreeMap::from([("release_clock_s".to_string(), "1e999".to_string())]);
        let e = SitlTiming::from_metadata(&bad).unwrap_err();
        assert_eq!(
            e.to_string(),
            "`smqt.sitl` metadata, key `release_clock_s`: \"1e999\" is not a finite number"
        );
        let one = [frame(0.0, [0.0; 3], [0.0; 3])];
        let e = mission_truth(&[], &t, &one, &s).unwrap_err();
        assert!(
            e.to_string()
                .contains("`smqt.flight` metadata has no `mission_end_s`"),
            "{e}"
        );
        let e = mission_truth(&[], &FlightTiming::default(), &[], &s).unwrap_err();
        assert!(e.to_string().contains("`clock_offset_s`"), "{e}");
        let full = FlightTiming {
            mission_end_s: Some(13.0),
            ..t
        };
        assert_eq!(
            mission_truth(&[], &full, &[], &s),
            Err(TruthError::NoSitlFrames)
        );
        assert!(matches!(
            mission_truth(&[], &full, &one, &s),
            Err(TruthError::NoMissionFrames { .. })
        ));
    }
}
