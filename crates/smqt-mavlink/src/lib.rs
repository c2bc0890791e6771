//! # smqt-mavlink — from simulation to flight
//!
//! The paper's S2QT flew with a ground computer running the tool controller on motion capture and
//! sending each quadrotor a thrust magnitude and direction, tracked by its onboard attitude loop.
//! PX4 (offboard) and ArduPilot (GUIDED_NOGPS) take exactly this command as MAVLink
//! `SET_ATTITUDE_TARGET`: an attitude quaternion and a normalised thrust. This crate is that
//! bridge, and a software-in-the-loop vehicle that behaves like PX4 in offboard for testing it.
//!
//! - [`thrust_curve`]: thrust (N) ⇄ the autopilot's normalised thrust, per vehicle.
//! - [`setpoint`]: allocated $\Gamma_i$ (tool frame) → desired attitude (thrust axis along
//!   $R_0\Gamma_i$, yaw held) and normalised thrust → `SET_ATTITUDE_TARGET`; allocation-free.
//! - [`link`]: one MAVLink 2 link per vehicle (udpin, udpout, tcp, serial), signing, who may
//!   talk to it.
//! - [`autopilot`]: PX4 and ArduPilot specifics (modes, arming, parameters).
//! - [`mocap`]: the tool's pose and twist from motion capture ([`mocap::MocapSource`]).
//! - [`flight`]: `smqt fly` — a flight as a state machine with safety limits and aborts.
//! - [`sitl`]: `smqt sitl` — the smqt-sim plant with each quadrotor a MAVLink vehicle.

// No unwrap, expect or panic outside tests (issue #21): an error is a value the caller handles.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]
pub mod autopilot;
pub mod flight;
pub mod link;
pub mod mocap;
pub mod setpoint;
pub mod sitl;
pub mod thrust_curve;
