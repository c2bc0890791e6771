//! The motion capture of the SITL: the tool's measured pose and twist, published as a mocap
//! bridge would, from its own system id on its own UDP port.
//!
//! Every new sample of [`smqt_sim::closed_loop::ClosedLoop::measured`] (the scenario's sensor
//! rate, noise and latency; at most one per control period) is sent as
//! - `ODOMETRY`: `frame_id = MAV_FRAME_LOCAL_NED`, `child_frame_id = MAV_FRAME_BODY_FRD`;
//!   `x, y, z` = the tool's centre of mass $x_0$ (NED, m); `q` = $R_0$ tool → NED (`[w, x, y, z]`);
//!   `vx, vy, vz` = the velocity **in the tool frame** $R_0^\top\dot x_0$ (MAVLink: the velocity is
//!   in `child_frame_id`); `rollspeed, pitchspeed, yawspeed` = $\omega_0$ (tool frame, rad/s);
//!   covariances unknown (`NaN` first element); `time_usec` = SITL clock (µs) at which the sample was *taken* (before its latency);
//! - `ATT_POS_MOCAP`: the same pose (`time_usec`, `q`, `x, y, z`).
//!
//! (The crate's `mavlink` is built without `emit-extensions`: MAVLink 2 extension fields such
//! as `ODOMETRY.estimator_type` and `ATT_POS_MOCAP.covariance` are not sent, and a receiver
//! reads them as zero.)
//!
//! Both from system id [`DEFAULT_MOCAP_SYSID`] (200), component 197
//! (`MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY`), to every address that sent this port a frame (a
//! ground subscribes by sending anything, e.g. its `HEARTBEAT`) and to the configured target.
//!
//! **Lock-step steps** also arrive here: `COMMAND_LONG` `MAV_CMD_USER_1` addressed to the mocap
//! system with `param1` = number of control periods (1 when 0) advances a lock-step SITL that
//! many periods (acknowledged `ACCEPTED`; ignored in real time: `DENIED`).

use mavlink::dialects::common::{
    MavCmd, MavFrame, MavMessage, MavResult, ATT_POS_MOCAP_DATA, COMMAND_ACK_DATA, ODOMETRY_DATA,
};

use super::endpoint::{Counters, Endpoint, Received};
use super::frames::q_ned_frd;
use smqt_sim::sensor::MocapSample;

/// Default system id of the mocap bridge.
pub const DEFAULT_MOCAP_SYSID: u8 = 200;
/// Its component id (`MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY`).
pub const MOCAP_COMPONENT: u8 = 197;
/// Largest step request accepted in one `MAV_CMD_USER_1` (control periods).
pub const MAX_STEP_REQUEST: u32 = 10_000;

/// The mocap endpoint.
pub struct MocapOut {
    endpoint: Endpoint,
    sent: u64,
    rx: Vec<Received>,
}

impl MocapOut {
    /// The mocap bridge on `endpoint`.
    pub fn new(endpoint: Endpoint) -> Self {
        Self {
            endpoint,
            sent: 0,
            rx: Vec::with_capacity(16),
        }
    }
    /// The endpoint (address, counters).
    pub fn endpoint(&self) -> &Endpoint {
        &self.endpoint
    }
    /// Link counters.
    pub fn counters(&self) -> Counters {
        self.endpoint.counters()
    }
    /// Samples published.
    pub fn samples_sent(&self) -> u64 {
        self.sent
    }

    /// Reads the port: returns the control periods requested by `MAV_CMD_USER_1` (answered
    /// `ACCEPTED` when `lockstep`, else `DENIED` and 0).
    pub fn poll(&mut self, lockstep: bool) -> u64 {
        let mut rx = std::mem::take(&mut self.rx);
        rx.clear();
        self.endpoint.receive(&mut rx);
        let mut steps = 0u64;
        let own = self.endpoint.sysid();
        for r in rx.drain(..) {
            let MavMessage::COMMAND_LONG(c) = &r.message else {
                continue;
            };
            if c.target_system != own && c.target_system != 0 {
                self.endpoint.count_foreign();
                continue;
            }
            let result = if c.command != MavCmd::MAV_CMD_USER_1 {
                MavResult::MAV_RESULT_UNSUPPORTED
            } else if lockstep {
                let n = if c.param1.is_finite() && c.param1 >= 1.0 {
                    (c.param1 as u32).min(MAX_STEP_REQUEST)
                } else {
                    1
                };
                steps += u64::from(n);
                MavResult::MAV_RESULT_ACCEPTED
            } else {
                MavResult::MAV_RESULT_DENIED
            };
            let ack = COMMAND_ACK_DATA {
                command: c.command,
                result,
                ..Default::default()
            };
            self.endpoint.send(&MavMessage::COMMAND_ACK(ack));
        }
        self.rx = rx;
        steps
    }

    /// Publishes `sample`, taken at SITL time `taken_at` (s).
    pub fn publish<const N: usize>(&mut self, sample: &MocapSample<N>, taken_at: f64) {
        let tool = &sample.tool;
        let time_usec = (taken_at.max(0.0) * 1e6) as u64;
        let q = q_ned_frd(&tool.attitude);
        let v_tool = tool.attitude.inverse() * tool.velocity;
        let mut cov = [0.0f32; 21];
        cov[0] = f32::NAN;
        let odom = ODOMETRY_DATA {
            time_usec,
            x: tool.position.x as f32,
            y: tool.position.y as f32,
            z: tool.position.z as f32,
            q,
            vx: v_tool.x as f32,
            vy: v_tool.y as f32,
            vz: v_tool.z as f32,
            rollspeed: tool.omega.x as f32,
            pitchspeed: tool.omega.y as f32,
            yawspeed: tool.omega.z as f32,
            pose_covariance: cov,
            velocity_covariance: cov,
            frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
            child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
            ..Default::default()
        };
        self.endpoint.send(&MavMessage::ODOMETRY(odom));
        let pose = ATT_POS_MOCAP_DATA {
            time_usec,
            q,
            x: tool.position.x as f32,
            y: tool.position.y as f32,
            z: tool.position.z as f32,
            // the pose block of ODOMETRY's covariance (upper triangle of the 6 x 6, row-major)
            covariance: cov,
        };
        self.endpoint.send(&MavMessage::ATT_POS_MOCAP(pose));
        self.sent += 1;
    }
}
