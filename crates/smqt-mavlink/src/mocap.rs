//! The tool's pose and twist from motion capture: [`MocapSource`], and its MAVLink
//! implementation [`MavlinkMocap`] (a mocap bridge publishing `ODOMETRY` or `ATT_POS_MOCAP`).
//!
//! **What is measured.** The pose of the tool frame {T} (tool → world NED, origin at the tool's
//! centre of mass, as the controller's [`ToolState`] wants it): a lab's mocap rigid body must be
//! defined with that origin and axes, or the bridge publishing it must transform to it.
//!
//! **`ODOMETRY`** (preferred): `q` is body → `frame_id`; `frame_id` must be `MAV_FRAME_LOCAL_NED`
//! (or `LOCAL_FRD`, taken as NED: a mocap's own frame); the linear velocity `vx, vy, vz` is in
//! `child_frame_id`'s frame: world when that is a local frame, body (rotated by $R_0$) when it is
//! `BODY_FRD`; `rollspeed, pitchspeed, yawspeed` are body rates. Any other frame id is counted as
//! `bad_frame` and dropped.
//!
//! **`ATT_POS_MOCAP`** has no twist: the velocity and body rate are finite differences of
//! successive samples over the sender's `time_usec`, $\dot x_0 \approx \Delta x/\Delta t$,
//! $\omega_0 \approx \log(R_{k-1}^\top R_k)/\Delta t$ (first order, lag $\Delta t / 2$); the first
//! sample has zero twist.
//!
//! **Staleness.** Each sample carries its receive time on the caller's clock (s); the flight
//! aborts when [`MocapSource::age_s`] exceeds its mocap timeout. A sample with a non-finite
//! number is dropped and counted (`non_finite`). Only the configured system id and address are
//! read ([`crate::link`]; on a `udpin://` link, the address of the first sender of an accepted
//! frame from the mocap's system id): a spoofed `ODOMETRY` is dropped and counted there.

use mavlink::dialects::common::{MavFrame, MavMessage, ATT_POS_MOCAP_DATA, ODOMETRY_DATA};
use nalgebra::{Quaternion, UnitQuaternion};
use smqt_core::{so3, Rot3, ToolState, Vec3};

use crate::link::{Link, LinkCounters};

/// One motion-capture sample of the tool.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MocapSample {
    /// The tool's state (world NED, tool frame rates).
    pub tool: ToolState,
    /// When it was received (s, the caller's clock).
    pub received_s: f64,
    /// The sender's timestamp (µs).
    pub sender_time_us: u64,
}

/// Counts of a mocap source's own drops (on top of its link's).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct MocapCounters {
    /// Samples used.
    pub samples: u64,
    /// Samples with a frame id the source does not take.
    pub bad_frame: u64,
    /// Samples with a non-finite number (or a zero quaternion).
    pub non_finite: u64,
    /// Samples older than the last one (sender time).
    pub out_of_order: u64,
    /// Samples with the last one's sender time (the same pose again, e.g. a source that sends
    /// both ODOMETRY and ATT_POS_MOCAP per frame): not used, not an error.
    pub duplicates: u64,
}

/// Where the tool's state comes from.
pub trait MocapSource {
    /// Reads what arrived, at `now_s` (the caller's clock).
    fn poll(&mut self, now_s: f64);
    /// The newest sample, if any.
    fn latest(&self) -> Option<&MocapSample>;
    /// Seconds since the newest sample was received (`None`: never).
    fn age_s(&self, now_s: f64) -> Option<f64> {
        self.latest().map(|s| now_s - s.received_s)
    }
    /// This source's counters.
    fn counters(&self) -> MocapCounters;
    /// Its link's counters, if it has a link.
    fn link_counters(&self) -> Option<LinkCounters> {
        None
    }
}

/// A unit quaternion from MAVLink's `[w, x, y, z]`, `None` if not finite or (near) zero.
pub fn unit_quaternion(q: [f32; 4]) -> Option<UnitQuaternion<f64>> {
    let q = Quaternion::new(
        f64::from(q[0]),
        f64::from(q[1]),
        f64::from(q[2]),
        f64::from(q[3]),
    );
    let n = q.norm();
    if !n.is_finite() || n < 0.5 {
        return None;
    }
    Some(UnitQuaternion::new_normalize(q))
}

fn finite(v: &Vec3) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Accumulates samples from decoded messages (no I/O: [`MavlinkMocap`] feeds it from a link,
/// tests feed it directly).
#[derive(Clone, Debug, Default)]
pub struct MocapDecoder {
    latest: Option<MocapSample>,
    counters: MocapCounters,
}

impl MocapDecoder {
    /// Feeds one accepted message received at `now_s`; other messages are ignored.
    pub fn on_message(&mut self, m: &MavMessage, now_s: f64) {
        match m {
            MavMessage::ODOMETRY(o) => self.on_odometry(o, now_s),
            MavMessage::ATT_POS_MOCAP(a) => self.on_att_pos(a, now_s),
            _ => {}
        }
    }

    fn push(&mut self, tool: ToolState, sender_time_us: u64, now_s: f64) {
        let ok = finite(&tool.position)
            && finite(&tool.velocity)
            && finite(&tool.omega)
            && tool.attitude.matrix().iter().all(|x| x.is_finite());
        if !ok {
            self.counters.non_finite += 1;
            return;
        }
        if let Some(l) = &self.latest {
            if sender_time_us != 0 && sender_time_us == l.sender_time_us {
                self.counters.duplicates += 1;
                return;
            }
            if sender_time_us != 0 && sender_time_us < l.sender_time_us {
                self.counters.out_of_order += 1;
                return;
            }
        }
        self.counters.samples += 1;
        self.latest = Some(MocapSample {
            tool,
            received_s: now_s,
            sender_time_us,
        });
    }

    fn on_odometry(&mut self, o: &ODOMETRY_DATA, now_s: f64) {
        let local = |f: MavFrame| {
            matches!(
                f,
                MavFrame::MAV_FRAME_LOCAL_NED | MavFrame::MAV_FRAME_LOCAL_FRD
            )
        };
        if !local(o.frame_id) {
            self.counters.bad_frame += 1;
            return;
        }
        let Some(q) = unit_quaternion(o.q) else {
            self.counters.non_finite += 1;
            return;
        };
        let r0 = q.to_rotation_matrix();
        let v = Vec3::new(f64::from(o.vx), f64::from(o.vy), f64::from(o.vz));
        let velocity = match o.child_frame_id {
            MavFrame::MAV_FRAME_BODY_FRD => r0 * v,
            f if local(f) => v,
            _ => {
                self.counters.bad_frame += 1;
                return;
            }
        };
        let tool = ToolState {
            position: Vec3::new(f64::from(o.x), f64::from(o.y), f64::from(o.z)),
            velocity,
            attitude: r0,
            omega: Vec3::new(
                f64::from(o.rollspeed),
                f64::from(o.pitchspeed),
                f64::from(o.yawspeed),
            ),
        };
        self.push(tool, o.time_usec, now_s);
    }

    fn on_att_pos(&mut self, a: &ATT_POS_MOCAP_DATA, now_s: f64) {
        let Some(q) = unit_quaternion(a.q) else {
            self.counters.non_finite += 1;
            return;
        };
        let attitude: Rot3 = q.to_rotation_matrix();
        let position = Vec3::new(f64::from(a.x), f64::from(a.y), f64::from(a.z));
        let (velocity, omega) = match &self.latest {
            Some(l) if a.time_usec > l.sender_time_us => {
                let dt = (a.time_usec - l.sender_time_us) as f64 * 1e-6;
                (
                    (position - l.tool.position) / dt,
                    so3::log(&(l.tool.attitude.inverse() * attitude)) / dt,
                )
            }
            _ => (Vec3::zeros(), Vec3::zeros()),
        };
        let tool = ToolState {
            position,
            velocity,
            attitude,
            omega,
        };
        self.push(tool, a.time_usec, now_s);
    }

    /// The newest sample.
    pub fn latest(&self) -> Option<&MocapSample> {
        self.latest.as_ref()
    }

    /// The counters.
    pub fn counters(&self) -> MocapCounters {
        self.counters
    }
}

/// Motion capture from a MAVLink mocap bridge on its own link (its system id and address only).
#[derive(Debug)]
pub struct MavlinkMocap {
    link: Link,
    decoder: MocapDecoder,
}

impl MavlinkMocap {
    /// Reads `link` (whose filter holds the bridge's system id and address).
    pub fn new(link: Link) -> Self {
        Self {
            link,
            decoder: MocapDecoder::default(),
        }
    }

    /// The link (to send heartbeats, if the bridge wants them).
    pub fn link_mut(&mut self) -> &mut Link {
        &mut self.link
    }
}

impl MocapSource for MavlinkMocap {
    fn poll(&mut self, now_s: f64) {
        let decoder = &mut self.decoder;
        self.link
            .poll(64, |a| decoder.on_message(&a.message, now_s));
    }
    fn latest(&self) -> Option<&MocapSample> {
        self.decoder.latest()
    }
    fn counters(&self) -> MocapCounters {
        self.decoder.counters()
    }
    fn link_counters(&self) -> Option<LinkCounters> {
        Some(self.link.counters())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use smqt_core::so3::exp;

    fn odo(r: &Rot3, v_body: Vec3, t: u64) -> ODOMETRY_DATA {
        let q = UnitQuaternion::from_rotation_matrix(r);
        let q = q.quaternion();
        ODOMETRY_DATA {
            time_usec: t,
            x: 1.0,
            y: -2.0,
            z: -1.5,
            q: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
            vx: v_body.x as f32,
            vy: v_body.y as f32,
            vz: v_body.z as f32,
            rollspeed: 0.1,
            pitchspeed: 0.0,
            yawspeed: -0.2,
            frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
            child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
            ..Default::default()
        }
    }

    #[test]
    fn odometry_body_velocity_is_rotated_to_world() {
        let r = exp(&Vec3::new(0.0, 0.0, core::f64::consts::FRAC_PI_2));
        let mut d = MocapDecoder::default();
        d.on_message(
            &MavMessage::ODOMETRY(odo(&r, Vec3::new(1.0, 0.0, 0.0), 10)),
            0.5,
        );
        let s = d.latest().unwrap();
        // body forward = world east after a 90° yaw
        assert!((s.tool.velocity - Vec3::new(0.0, 1.0, 0.0)).norm() < 1e-6);
        assert_eq!(s.received_s, 0.5);
        // out of order, wrong frame, NaN: dropped and counted
        d.on_message(&MavMessage::ODOMETRY(odo(&r, Vec3::zeros(), 5)), 0.6);
        let mut o = odo(&r, Vec3::zeros(), 20);
        o.frame_id = MavFrame::MAV_FRAME_GLOBAL;
        d.on_message(&MavMessage::ODOMETRY(o), 0.6);
        let mut o = odo(&r, Vec3::zeros(), 30);
        o.x = f32::NAN;
        d.on_message(&MavMessage::ODOMETRY(o), 0.6);
        // the same sender time again (a source sending ODOMETRY and ATT_POS_MOCAP per frame):
        // a duplicate, not an error
        d.on_message(&MavMessage::ODOMETRY(odo(&r, Vec3::zeros(), 10)), 0.7);
        let c = d.counters();
        assert_eq!(
            (
                c.samples,
                c.out_of_order,
                c.bad_frame,
                c.non_finite,
                c.duplicates
            ),
            (1, 1, 1, 1, 1)
        );
        assert_eq!(d.latest().unwrap().received_s, 0.5);
    }

    #[test]
    fn att_pos_mocap_differences_give_the_twist() {
        let mut d = MocapDecoder::default();
        let omega = Vec3::new(0.2, -0.1, 0.3);
        for k in 0..3u64 {
            let t = k as f64 * 0.01;
            let r = exp(&(omega * t));
            let q = UnitQuaternion::from_rotation_matrix(&r);
            let q = q.quaternion();
            let a = ATT_POS_MOCAP_DATA {
                time_usec: 1000 + k * 10_000,
                q: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
                x: (0.5 * t) as f32,
                y: 0.0,
                z: -1.0,
                ..Default::default()
            };
            d.on_message(&MavMessage::ATT_POS_MOCAP(a), t);
        }
        let s = d.latest().unwrap();
        // f32 quaternions: 6e-8 rad error over 0.01 s → ~1e-5 rad/s
        assert!((s.tool.omega - omega).norm() < 1e-4, "{}", s.tool.omega);
        assert!((s.tool.velocity - Vec3::new(0.5, 0.0, 0.0)).norm() < 1e-4);
        assert!((d.latest().unwrap().received_s - 0.02).abs() < 1e-12);
    }
}
