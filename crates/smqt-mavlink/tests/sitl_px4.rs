//! The SITL vehicle against a ground client written here with the `mavlink` crate (its own
//! encoder and decoder, not the SITL's): PX4's offboard rules, the failsafe land, hostile input,
//! signing, and hover held over MAVLink against the same plant stepped in-process.
//!
//! Everything is lock-step and single-threaded: the test sends, then polls the SITL until the
//! datagrams are in ([`drive`], bounded), then advances it — fast and repeatable.

use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use mavlink::dialects::common::{
    AttitudeTargetTypemask, MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavResult, MavState,
    MavType, COMMAND_LONG_DATA, HEARTBEAT_DATA, SET_ATTITUDE_TARGET_DATA,
};
use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkReader, SigningConfig, SigningData};
use smqt_core::{Rot3, Vec3};
use smqt_mavlink::sitl::frames::q_ned_frd;
use smqt_mavlink::sitl::plant::{sitl_scenario, Phase};
use smqt_mavlink::sitl::px4_rules::{custom, Mode};
use smqt_mavlink::sitl::{PollResult, Sitl, SitlOptions};
use smqt_sim::closed_loop::{ClosedLoop, ToolCommand};
use smqt_sim::record::NullRecorder;
use smqt_sim::scenario::builtin;

const GCS_SYSID: u32 = 255;

/// A ground station: one UDP socket, its own MAVLink 2 encoder (optionally signing).
struct Gcs {
    sock: UdpSocket,
    seq: u8,
    signing: Option<SigningData>,
    buf: Vec<u8>,
}

impl Gcs {
    fn new(signing_key: Option<[u8; 32]>) -> Self {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.set_nonblocking(true).unwrap();
        Self {
            sock,
            seq: 0,
            signing: signing_key
                .map(|k| SigningData::from_config(SigningConfig::new(k, 7, true, false))),
            buf: vec![0; 65536],
        }
    }
    fn encode(&mut self, sysid: u32, msg: &MavMessage) -> Vec<u8> {
        let header = MavHeader {
            system_id: sysid,
            component_id: 190,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        let mut raw = MAVLinkV2MessageRaw::new();
        match &self.signing {
            Some(s) => {
                raw.serialize_message_for_signing(header, msg);
                s.sign_message(&mut raw);
            }
            None => raw.serialize_message(header, msg),
        }
        raw.raw_bytes().to_vec()
    }
    fn send(&mut self, to: SocketAddr, msg: &MavMessage) -> Vec<u8> {
        let bytes = self.encode(GCS_SYSID, msg);
        self.sock.send_to(&bytes, to).unwrap();
        bytes
    }
    fn send_raw(&self, to: SocketAddr, bytes: &[u8]) {
        self.sock.send_to(bytes, to).unwrap();
    }
    /// Everything received so far: (sender system id, message).
    fn receive(&mut self) -> Vec<(u32, MavMessage)> {
        let mut out = Vec::new();
        while let Ok((n, _)) = self.sock.recv_from(&mut self.buf) {
            let mut r = MavlinkReader::new(&self.buf[..n]);
            while let Ok((h, m)) = r.read_any_message::<MavMessage>() {
                out.push((h.system_id, m));
            }
        }
        out
    }
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn command(target: u8, cmd: MavCmd, p1: f32, p2: f32, p3: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        target_system: target,
        target_component: 1,
        command: cmd,
        param1: p1,
        param2: p2,
        param3: p3,
        ..Default::default()
    })
}

fn arm(target: u8) -> MavMessage {
    command(target, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0)
}

fn set_mode(target: u8, main: u8, sub: u8) -> MavMessage {
    command(
        target,
        MavCmd::MAV_CMD_DO_SET_MODE,
        MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32,
        main as f32,
        sub as f32,
    )
}

fn setpoint(target: u8, q: [f32; 4], thrust: f32) -> MavMessage {
    MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
        target_system: target,
        target_component: 1,
        q,
        thrust,
        type_mask: AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
        ..Default::default()
    })
}

/// A two-quadrotor SITL (s2qt-rectangle) on free ports, lock-step.
fn sitl(signing_key: Option<[u8; 32]>) -> Sitl<2> {
    let s = sitl_scenario(builtin("s2qt-rectangle").unwrap());
    let config = s.compile().unwrap().get::<2>().unwrap().clone();
    let opts = SitlOptions {
        base_port: 0,
        signing_key,
        ..SitlOptions::default()
    };
    Sitl::new(config, &opts, true).unwrap()
}

/// Polls the SITL until `done` (loopback delivery is immediate on Linux, but not promised):
/// at most 2000 polls 50 µs apart.
fn drive<const N: usize>(s: &mut Sitl<N>, mut done: impl FnMut(&mut Sitl<N>, PollResult) -> bool) {
    for _ in 0..2000 {
        let r = s.poll();
        if done(s, r) {
            return;
        }
        std::thread::sleep(Duration::from_micros(50));
    }
    panic!("the SITL never saw what was sent");
}

/// The hover setpoint of every vehicle: the initial attitude (the plant starts at hover with
/// every quadrotor at the tool's attitude) and the throttle of its hover share on its curve.
fn hover_setpoints<const N: usize>(s: &Sitl<N>) -> [([f32; 4], f32); N] {
    let p = s.plant();
    let state = p.closed_loop().plant().state();
    let mut out = [([1.0, 0.0, 0.0, 0.0], 0.0); N];
    for (i, o) in out.iter_mut().enumerate() {
        let u = p.curve(i).unwrap().throttle(p.hover_share()[i]);
        *o = (q_ned_frd(&state.quadrotors[i].attitude), u as f32);
    }
    out
}

fn acks(rx: &[(u32, MavMessage)]) -> Vec<(u32, MavCmd, MavResult)> {
    rx.iter()
        .filter_map(|(s, m)| match m {
            MavMessage::COMMAND_ACK(a) => Some((*s, a.command, a.result)),
            _ => None,
        })
        .collect()
}

/// One setpoint round (every vehicle its hover setpoint), then one period.
fn hover_round(s: &mut Sitl<2>, gcs: &mut Gcs, addrs: &[SocketAddr], sp: &[([f32; 4], f32); 2]) {
    for (i, a) in addrs.iter().enumerate().take(2) {
        gcs.send(*a, &setpoint(1 + i as u8, sp[i].0, sp[i].1));
    }
    drive(s, |_, r| r.round_complete);
    s.advance(&mut NullRecorder);
}

#[test]
fn arm_stream_engage_then_losing_the_stream_lands() {
    let mut s = sitl(None);
    let eps = s.endpoints();
    let addrs: Vec<SocketAddr> = eps.iter().map(|e| e.addr).collect();
    assert_eq!(eps[0].sysid, 1);
    assert_eq!(eps[1].sysid, 2);
    assert_eq!(eps[2].sysid, 200);
    let mut gcs = Gcs::new(None);
    for a in &addrs {
        gcs.send(*a, &heartbeat());
    }
    drive(&mut s, |s, _| {
        s.stats().vehicles.iter().all(|v| v.0.accepted >= 1)
    });
    let sp = hover_setpoints(&s);

    // arm both; offboard before any setpoint: temporarily rejected
    for (i, &addr) in addrs[..2].iter().enumerate() {
        gcs.send(addr, &arm(1 + i as u8));
        gcs.send(addr, &set_mode(1 + i as u8, custom::MAIN_OFFBOARD, 0));
    }
    drive(&mut s, |s, _| {
        s.stats().vehicles.iter().all(|v| v.1.commands >= 2)
    });
    s.advance(&mut NullRecorder);
    let a = acks(&gcs.receive());
    assert!(a.contains(&(
        1,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        MavResult::MAV_RESULT_ACCEPTED
    )));
    assert!(a.contains(&(
        2,
        MavCmd::MAV_CMD_DO_SET_MODE,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
    )));

    // 0.9 s of setpoints: still rejected (PX4: more than a second of proof of life)
    let start = s.clock();
    while s.clock() < start + 0.9 - 1e-9 {
        hover_round(&mut s, &mut gcs, &addrs, &sp);
    }
    gcs.receive();
    gcs.send(addrs[0], &set_mode(1, custom::MAIN_OFFBOARD, 0));
    drive(&mut s, |s, _| s.stats().vehicles[0].1.commands >= 3);
    hover_round(&mut s, &mut gcs, &addrs, &sp);
    let a = acks(&gcs.receive());
    assert_eq!(
        a,
        vec![(
            1,
            MavCmd::MAV_CMD_DO_SET_MODE,
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED
        )]
    );
    assert_eq!(s.plant().phase(), &Phase::Held);

    // past 1 s: accepted by both, the plant is released
    while s.clock() < start + 1.05 {
        hover_round(&mut s, &mut gcs, &addrs, &sp);
    }
    let engaged_at = s.clock();
    for (i, &addr) in addrs[..2].iter().enumerate() {
        gcs.send(addr, &set_mode(1 + i as u8, custom::MAIN_OFFBOARD, 0));
    }
    drive(&mut s, |s, _| {
        s.vehicle(1).unwrap().rules().px4().unwrap().mode() == Mode::Offboard
            && s.vehicle(0).unwrap().rules().px4().unwrap().mode() == Mode::Offboard
    });
    hover_round(&mut s, &mut gcs, &addrs, &sp);
    let a = acks(&gcs.receive());
    assert_eq!(a.len(), 2, "{a:?}");
    assert!(
        a.iter().all(|x| x.2 == MavResult::MAV_RESULT_ACCEPTED),
        "{a:?}"
    );
    assert_eq!(s.plant().phase(), &Phase::Flying);
    eprintln!(
        "offboard accepted {:.3} s after the first setpoint",
        engaged_at - start
    );

    // one second of hover in offboard
    while s.clock() < engaged_at + 1.0 {
        hover_round(&mut s, &mut gcs, &addrs, &sp);
    }
    // the last setpoints arrived at the poll before the last period
    let last_setpoint = s.clock() - s.period();
    gcs.receive();

    // stop streaming; let time pass with MAV_CMD_USER_1 step requests to the mocap port
    gcs.send(
        addrs[2],
        &command(200, MavCmd::MAV_CMD_USER_1, 400.0, 0.0, 0.0),
    );
    let mut requested = 0;
    drive(&mut s, |_, r| {
        requested += r.step_requests;
        requested > 0
    });
    assert_eq!(requested, 400);
    let mut lost_at = None;
    let mut land_heartbeat_at = None;
    for _ in 0..requested {
        s.advance(&mut NullRecorder);
        if lost_at.is_none() && s.vehicle(0).unwrap().rules().px4().unwrap().mode() == Mode::Land {
            lost_at = Some(s.clock());
        }
        for (sys, m) in gcs.receive() {
            if let MavMessage::HEARTBEAT(h) = m {
                if sys == 1
                    && h.custom_mode == Mode::Land.custom_mode()
                    && land_heartbeat_at.is_none()
                {
                    assert_eq!(h.system_status, MavState::MAV_STATE_CRITICAL);
                    assert!(h
                        .base_mode
                        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
                    land_heartbeat_at = Some(s.clock());
                }
            }
        }
    }
    let lost_at = lost_at.expect("no failsafe");
    let delay = lost_at - last_setpoint;
    eprintln!(
        "failsafe {delay:.3} s after the last setpoint; heartbeat shows AUTO.LAND at +{:.3} s",
        land_heartbeat_at.map_or(f64::NAN, |t| t - last_setpoint)
    );
    // COM_OF_LOSS_T = 1 s, checked once per 5-ms period
    assert!((delay - 1.0).abs() <= s.period() + 1e-9, "{delay}");
    // heartbeats are 1 Hz: the land mode shows within a second of the switch
    let hb = land_heartbeat_at.expect("no AUTO.LAND heartbeat");
    assert!(hb >= lost_at && hb <= lost_at + 1.0 + 1e-9);

    // the descent: level, at about MPC_LAND_SPEED; touchdown disarms (10 s at most)
    let mut speeds = Vec::new();
    let mut touchdown_at = None;
    for _ in 0..2000 {
        s.advance(&mut NullRecorder);
        // read the socket as a ground station does: unread, 10 s of 200-Hz telemetry fill its
        // buffer and the kernel drops what comes after (the heartbeats checked below)
        gcs.receive();
        let v = s.plant().closed_loop().plant().state().tool.velocity.z;
        speeds.push(v);
        if s.plant().phase() == &Phase::Landed {
            touchdown_at = Some(s.clock());
            break;
        }
    }
    let touchdown_at = touchdown_at.expect("no touchdown in 10 s");
    assert!(!s.vehicle(0).unwrap().rules().armed());
    assert!(!s.vehicle(1).unwrap().rules().armed());
    let tail = &speeds[speeds.len().saturating_sub(50)..];
    let v_end = tail.iter().sum::<f64>() / tail.len() as f64;
    eprintln!(
        "land: touchdown {:.2} s after the failsafe, descending at {v_end:.3} m/s at the end",
        touchdown_at - lost_at
    );
    // the vertical-speed loop settles on the land speed (0.7 m/s) within 10 %
    assert!((v_end - 0.7).abs() < 0.07, "{v_end}");
    // heartbeat (1 Hz): disarmed after touchdown, within 1.25 s
    let mut disarmed = false;
    for _ in 0..250 {
        s.advance(&mut NullRecorder);
        disarmed |= gcs.receive().iter().any(|(sys, m)| {
            matches!(m, MavMessage::HEARTBEAT(h) if *sys == 2
                && !h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED))
        });
    }
    assert!(disarmed);
}

#[test]
fn malformed_and_foreign_packets_are_counted_and_ignored() {
    let mut s = sitl(None);
    let addrs: Vec<SocketAddr> = s.endpoints().iter().map(|e| e.addr).collect();
    let mut gcs = Gcs::new(None);
    // garbage, an empty datagram, a truncated frame, a frame with a broken checksum
    gcs.send_raw(addrs[0], b"hello, not mavlink");
    gcs.send_raw(addrs[0], &[]);
    let good = gcs.encode(GCS_SYSID, &arm(1));
    gcs.send_raw(addrs[0], &good[..good.len() - 3]);
    let mut bad_crc = good.clone();
    let last = bad_crc.len() - 1;
    bad_crc[last] ^= 0xff;
    gcs.send_raw(addrs[0], &bad_crc);
    let mut stx_flood = vec![0xfdu8; 300];
    stx_flood[1] = 255;
    gcs.send_raw(addrs[0], &stx_flood);
    // foreign: an arm for system 77, and a frame that claims to come from the vehicle itself
    gcs.send(addrs[0], &arm(77));
    let spoof = gcs.encode(1, &arm(1));
    gcs.send_raw(addrs[0], &spoof);
    drive(&mut s, |s, _| s.stats().vehicles[0].0.datagrams >= 7);
    s.advance(&mut NullRecorder);
    let (link, v) = s.stats().vehicles[0];
    eprintln!("{link:?}");
    assert_eq!(link.malformed, 5);
    assert_eq!(link.foreign, 2);
    assert_eq!(v.commands, 0);
    assert!(!s.vehicle(0).unwrap().rules().armed());
    // still answers a valid command
    gcs.send_raw(addrs[0], &good);
    drive(&mut s, |s, _| s.stats().vehicles[0].1.commands == 1);
    s.advance(&mut NullRecorder);
    assert!(s.vehicle(0).unwrap().rules().armed());
    let a = acks(&gcs.receive());
    assert_eq!(
        a,
        vec![(
            1,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_ACCEPTED
        )]
    );
}

#[test]
fn with_signing_unsigned_wrong_key_and_replayed_frames_are_rejected() {
    let key = [0x5au8; 32];
    let mut s = sitl(Some(key));
    let addrs: Vec<SocketAddr> = s.endpoints().iter().map(|e| e.addr).collect();
    let mut unsigned = Gcs::new(None);
    let mut wrong = Gcs::new(Some([0x11; 32]));
    let mut right = Gcs::new(Some(key));
    unsigned.send(addrs[0], &arm(1));
    wrong.send(addrs[0], &arm(1));
    drive(&mut s, |s, _| s.stats().vehicles[0].0.datagrams >= 2);
    assert!(!s.vehicle(0).unwrap().rules().armed());
    let bytes = right.send(addrs[0], &arm(1));
    drive(&mut s, |s, _| s.vehicle(0).unwrap().rules().armed());
    // disarm, then replay the signed arm: refused
    right.send(
        addrs[0],
        &command(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 0.0, 0.0),
    );
    drive(&mut s, |s, _| !s.vehicle(0).unwrap().rules().armed());
    right.send_raw(addrs[0], &bytes);
    drive(&mut s, |s, _| s.stats().vehicles[0].0.datagrams >= 5);
    s.advance(&mut NullRecorder);
    let (link, v) = s.stats().vehicles[0];
    assert_eq!(
        (link.unsigned, link.bad_signature, link.replayed),
        (1, 1, 1),
        "{link:?}"
    );
    assert_eq!(v.commands, 2);
    assert!(!s.vehicle(0).unwrap().rules().armed());
    // the vehicle signs what it sends: the right key's reader accepts its ACKs and heartbeat
    let rx = right.receive();
    assert!(rx
        .iter()
        .any(|(_, m)| matches!(m, MavMessage::HEARTBEAT(_))));
    assert_eq!(acks(&rx).len(), 2);
    let mut r2 = Gcs::new(None);
    r2.send(addrs[0], &heartbeat()); // unsigned: refused, so never a peer of the vehicle
    drive(&mut s, |s, _| s.stats().vehicles[0].0.unsigned >= 2);
    s.advance(&mut NullRecorder);
    assert!(r2.receive().is_empty());
}

/// Hover setpoints over MAVLink hold the tool as the same plant stepped in-process with the
/// hover thrusts does. Reference: [`ClosedLoop`] of the same compiled scenario (same seed, so
/// the same sensor noise) stepped with `ToolCommand::Gammas` of each quadrotor's hover thrust
/// $\Gamma_i = R_0(t)^\top f_i$, $f_i = \lambda_{h,i}R_i(0) e_3$: the world-fixed thrust that the
/// hover setpoints $(q, u)$ command. The two differ only by the setpoint's f32 narrowing (q and u,
/// ~1e-7 relative): the vehicle's thrust is the world-fixed $f_i$ that the in-process loop
/// re-expresses with the same measured $\hat R_0$ (same seed, same mocap noise). The bound is
/// derived below from what the narrowing alone can do.
#[test]
fn hover_setpoints_hold_the_tool_like_the_in_process_hover() {
    let mut s = sitl(None);
    let addrs: Vec<SocketAddr> = s.endpoints().iter().map(|e| e.addr).collect();
    let mut gcs = Gcs::new(None);
    let sp = hover_setpoints(&s);
    for (i, &addr) in addrs[..2].iter().enumerate() {
        gcs.send(addr, &arm(1 + i as u8));
    }
    for _ in 0..210 {
        hover_round(&mut s, &mut gcs, &addrs, &sp);
    }
    for (i, &addr) in addrs[..2].iter().enumerate() {
        gcs.send(addr, &set_mode(1 + i as u8, custom::MAIN_OFFBOARD, 0));
    }
    drive(&mut s, |s, _| {
        (0..2).all(|i| s.vehicle(i).unwrap().rules().px4().unwrap().mode() == Mode::Offboard)
    });

    // the reference: the same plant in-process with the hover thrusts
    let sc = sitl_scenario(builtin("s2qt-rectangle").unwrap());
    let config = sc.compile().unwrap().get::<2>().unwrap().clone();
    let model = config.model;
    let d = model.tip();
    let mut lp = ClosedLoop::new(config).unwrap().without_end();
    let st = lp.plant().state();
    let lambda = smqt_sim::plant::hover_thrusts(&model);
    // the setpoints fix each thrust in the world (NED): f_i = λ_h,i R_i(0) e₃; in-process that
    // is Γ_i = R₀(t)ᵀ f_i, re-expressed in the tool frame at every step
    let f_world = [
        (st.quadrotors[0].attitude * Vec3::z()) * lambda[0],
        (st.quadrotors[1].attitude * Vec3::z()) * lambda[1],
    ];
    let tip0 = st.tool.tip_position(&d);

    let mut max_diff: f64 = 0.0;
    let mut max_drift: f64 = 0.0;
    for _ in 0..400 {
        hover_round(&mut s, &mut gcs, &addrs, &sp);
        // the SITL re-expresses the world thrust with the *measured* tool attitude (mocap noise
        // and latency, as a real vehicle's thrust is fixed in the world, not in the tool); the
        // same seed gives this loop the same measurements
        let r0t = lp
            .measured()
            .map_or_else(Rot3::identity, |m| m.tool.attitude)
            .inverse();
        let gammas = [r0t * f_world[0], r0t * f_world[1]];
        lp.step(ToolCommand::Gammas(gammas), &mut NullRecorder)
            .unwrap();
        let a = s
            .plant()
            .closed_loop()
            .plant()
            .state()
            .tool
            .tip_position(&d);
        let b = lp.plant().state().tool.tip_position(&d);
        max_diff = max_diff.max((a - b).norm());
        max_drift = max_drift.max((a - tip0).norm());
    }
    assert_eq!(s.plant().phase(), &Phase::Flying);
    eprintln!("2 s of hover: tip drift {max_drift:.2e} m, SITL vs in-process {max_diff:.2e} m");
    // The bound from the f32 narrowing alone: q's entries and u carry a relative 2⁻²⁴ each, so
    // each thrust's direction is off by ≤ 2·2⁻²⁴ rad and its magnitude by ≤ 2·2⁻²⁴ (the expo
    // curve's u T'(u)/T ≤ 2): a force error ≤ 4·2⁻²⁴ of the hover thrusts, whose sum is the
    // weight, i.e. an acceleration ≤ 4·2⁻²⁴ g, ½ a T² after T = 2 s; doubled for the tool's
    // rotation moving the tip (lever ≤ the tool's length, the same order): 4·2⁻²⁴ g T² = 9.4e-6 m.
    // Measured 4.85e-7 m (2026-12-16).
    let t_s = 400.0 * s.period();
    let bound = 4.0 * 2f64.powi(-24) * 9.81 * t_s * t_s;
    assert!(max_diff < bound, "{max_diff:e} m ≥ {bound:e} m");
    assert!(max_drift < 0.05, "{max_drift}");
}
