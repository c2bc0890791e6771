//! Thrust allocation under the joint cones: the SOCP (6)-(7).
//!
//! $$\min_{\Gamma_1..\Gamma_n}\ \tfrac12\sum_i w_i|\Gamma_i|^2\quad\text{s.t.}\quad B(r)\Gamma = [F_d; M_d],
//! \quad p_i^\top\Gamma_i \ge |\Gamma_i|\cos\phi_i,\quad |\Gamma_i|\le\lambda_{\max,i}\ (\text{optional}).$$
//!
//! All allocators share one interface, [`Allocate`], and one result type, [`Allocation`].
//! When the wrench cannot be produced, an allocator returns thrusts that satisfy every cone and
//! thrust bound exactly and solve the documented *soft* problem (see [`AllocatorConfig`]), with
//! status [`AllocationStatus::BestEffort`] and the residual reported.

use crate::{Real, SmqtModel, Vec3, Vec6, Wrench};

#[cfg(feature = "clarabel")]
pub mod clarabel;
pub mod closed_form;
pub mod cone;
pub mod realtime;

#[cfg(feature = "clarabel")]
pub use clarabel::ClarabelAllocator;
pub use closed_form::{ClosedFormAllocator, ClosedFormError, S2qtClosedForm};
pub use realtime::RealtimeAllocator;

/// What happened in one allocation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum AllocationStatus {
    /// The wrench is produced exactly (to tolerance) at minimum weighted thrust.
    Optimal,
    /// The wrench cannot be produced under the cones/limits: Γ solves the soft problem
    /// (every constraint holds; the residual is minimised as documented in [`AllocatorConfig`]).
    BestEffort,
    /// The iteration bound was hit: Γ is the last iterate made feasible for every cone and bound.
    MaxIterations,
    /// The input was not finite (NaN/inf) or the solver failed: Γ is the safe command
    /// (the last good allocation, or the level-hover allocation before there was one).
    Error,
}

/// The result of one allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Allocation<const N: usize> {
    /// Thrusts $\Gamma_i$, tool frame (N).
    pub gammas: [Vec3; N],
    /// What happened.
    pub status: AllocationStatus,
    /// Wrench residual $B\Gamma - [F_d; M_d]$ (tool frame, N and N·m).
    pub residual: Wrench,
    /// Iterations used (interior-point or Newton iterations; 0 for closed forms).
    pub iterations: u32,
    /// Objective $\tfrac12\sum_i w_i|\Gamma_i|^2$ at the returned Γ (N²).
    pub objective: Real,
    /// A lower bound on the optimal objective from the dual, where the method has one.
    pub dual_bound: Option<Real>,
}

/// Settings shared by the allocators.
///
/// **Soft problem** (used when the hard problem is infeasible):
/// $$\min_{\Gamma\in\mathcal C}\ \tfrac12\sum_i w_i|\Gamma_i|^2 + \tfrac{\rho}{2}\,|W_r(B\Gamma - [F_d;M_d])|^2$$
/// with $\mathcal C$ the cones (and thrust balls), $W_r = \mathrm{diag}$(`residual_weights`). The
/// default weights put the vertical force (gravity support) first.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AllocatorConfig<const N: usize> {
    /// Objective weights $w_i > 0$ (default 1).
    #[cfg_attr(feature = "serde", serde(with = "crate::model::serde_arrays"))]
    pub weights: [Real; N],
    /// Enforce $|\Gamma_i| \le \lambda_{\max,i}$ (from the model's rotor limits).
    pub thrust_limits: bool,
    /// $\rho$ of the soft problem (1/N², with the weights below).
    pub rho: Real,
    /// $W_r$ diagonal for $[F_N, F_E, F_D, M_N, M_E, M_D]$ (1/N and 1/(N·m)).
    pub residual_weights: Vec6,
    /// Convergence tolerance on the wrench residual (N, N·m).
    pub tolerance: Real,
    /// Iteration bound of the iterative solvers (default 200: on random infeasible wrenches the
    /// real-time solver needs more than 50 in about 11 % of cold solves; each iteration costs
    /// well under 1 µs, so the bound caps a tick at tens of µs).
    pub max_iterations: u32,
}

impl<const N: usize> Default for AllocatorConfig<N> {
    fn default() -> Self {
        Self {
            weights: [1.0; N],
            thrust_limits: true,
            rho: 1e4,
            residual_weights: Vec6::new(1.0, 1.0, 10.0, 1.0, 1.0, 1.0),
            tolerance: 1e-10,
            max_iterations: 200,
        }
    }
}

/// One interface for every allocator (closed form, real-time, clarabel).
pub trait Allocate<const N: usize> {
    /// Allocates the tool-frame wrench $[F_d; M_d]$ to the thrusts $\Gamma_i$. Never panics; a
    /// non-finite wrench gives status [`AllocationStatus::Error`] and the safe command.
    fn allocate(&mut self, wrench: &Wrench) -> Allocation<N>;
}

/// Residual and objective of a candidate Γ (helper for every allocator).
pub fn evaluate<const N: usize>(
    model: &SmqtModel<N>,
    weights: &[Real; N],
    gammas: &[Vec3; N],
    wrench: &Wrench,
) -> (Wrench, Real) {
    let residual = model.wrench_of(gammas) - *wrench;
    let mut obj = 0.0;
    for i in 0..N {
        obj += 0.5 * weights[i] * gammas[i].norm_squared();
    }
    (residual, obj)
}
