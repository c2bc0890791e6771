//! # smqt-core
//!
//! The flight-computer half of **smqt**: the model, the reduced dynamics, the actuation analysis,
//! the tool controllers, the thrust allocation and the per-quadrotor thrust-direction control of a
//! *Spherically-connected multiple-Quadrotor Tool* (SmQT), after
//!
//! > H. Nguyen, S. Park, D. Lee, "Aerial Tool Operation System using Quadrotors as Rotating Thrust
//! > Generators", IROS 2015 (called *the paper* below; equation numbers are the paper's).
//!
//! `n` quadrotors hold one rigid tool through spherical joints placed at the quadrotors' centres of
//! mass. The quadrotors' attitude dynamics decouple from the tool (eq. 5), so each quadrotor acts as
//! a *rotating thrust generator*: the tool is driven by the thrust vectors
//! $\Gamma_i = \lambda_i R_0^\top R_i e_3$ (tool frame), each confined to its joint cone (eq. 1)
//! $p_i^\top\Gamma_i \ge |\Gamma_i|\cos\phi_i$.
//!
//! ## Conventions (for every module of this crate)
//! - SI units: m, kg, s, N, N·m, rad.
//! - World frame {O}: North-East-Down; gravity is $+g e_3$.
//! - Tool frame {T}: N-E-D axes at the tool's centre of mass. Quadrotor body frames: forward-right-down.
//! - Rotations are body→world ($R_0$, $R_i$); angular velocities are in the body's own frame
//!   ($\omega_0$, $\omega_i$).
//! - The rotors' force on quadrotor $i$ is $-\lambda_i R_i e_3$ (upwards when level), so a hovering
//!   quadrotor has $\Gamma_i = \lambda_i e_3$ pointing *down* in the tool frame.
//!
//! ## Example: hover wrench of the S3QT, allocated under the joint cones
//! ```
//! use approx::assert_relative_eq;
//! use smqt_core::alloc::{Allocate, AllocationStatus, AllocatorConfig, RealtimeAllocator};
//! use smqt_core::control::{S3qtController, ToolController, ToolReference};
//! use smqt_core::{ModelParams, Rot3, SmqtModel, ToolState, Vec3};
//!
//! let model = SmqtModel::new(ModelParams::<3>::s3qt())?;
//! assert!(model.actuation().fully_actuated()); // Prop. 1: three non-collinear joints
//! let controller = S3qtController::new(model, S3qtController::<3>::default_gains())?;
//! // tool at rest exactly on its reference: the law asks for gravity support only
//! let reference = ToolReference::hold(Vec3::new(0.0, 0.0, -2.0), Rot3::identity());
//! let state = ToolState::at_rest(reference.tip_position - model.tip(), Rot3::identity());
//! let (wrench, diagnostics) = controller.update(&state, &reference, None)?;
//! let weight = model.mass_total() * model.gravity();
//! assert_relative_eq!(wrench.force.z, weight, epsilon = 1e-12); // Γ points down (NED)
//! assert_relative_eq!(diagnostics.lyapunov, 0.0, epsilon = 1e-12);
//!
//! let mut allocator = RealtimeAllocator::new(&model, AllocatorConfig::default())?;
//! let allocation = allocator.allocate(&wrench);
//! assert_eq!(allocation.status, AllocationStatus::Optimal);
//! let produced = model.wrench_of(&allocation.gammas);
//! assert_relative_eq!(produced.force, wrench.force, epsilon = 1e-8);
//! for (gamma, cone) in allocation.gammas.iter().zip(model.cones()) {
//!     assert!(cone.contains(gamma, 1e-9)); // eq. (1)
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Properties
//! `#![no_std]` unless the `std` feature is on, no `alloc`, `#![forbid(unsafe_code)]`; all sizes are
//! const generics (`N` quadrotors) and nothing on the control path allocates or panics.
#![cfg_attr(not(any(feature = "std", test)), no_std)]
#![forbid(unsafe_code)]
// No unwrap, expect or panic outside tests (issue #21): an error is a value the caller handles.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]
#![warn(missing_docs)]

pub mod alloc;
pub mod attitude;
mod check;
pub mod control;
#[cfg(feature = "clarabel")]
pub mod design;
pub mod dynamics;
pub mod effectiveness;
pub mod math;
pub mod mixer;
pub mod model;
pub mod motor;
pub mod robust;
pub mod shown;
pub mod so3;
pub mod stack;
pub mod tip_force_filter;
pub mod trajectory;
pub mod wrench;

pub use dynamics::{ExternalWrench, ToolState};
pub use effectiveness::Effectiveness;
pub use model::{Attachment, ModelError, ModelParams, QuadrotorParams, RigidBody, SmqtModel};
pub use wrench::Wrench;

/// Scalar type of the whole crate (seconds, metres, newtons, … all in `f64`).
pub type Real = f64;
/// A 3-vector of [`Real`].
pub type Vec3 = nalgebra::Vector3<Real>;
/// A 6-vector of [`Real`] (twists, wrenches, ξ).
pub type Vec6 = nalgebra::Vector6<Real>;
/// A 3×3 matrix of [`Real`].
pub type Mat3 = nalgebra::Matrix3<Real>;
/// A 6×6 matrix of [`Real`].
pub type Mat6 = nalgebra::Matrix6<Real>;
/// A rotation matrix (body → world unless said otherwise).
pub type Rot3 = nalgebra::Rotation3<Real>;
