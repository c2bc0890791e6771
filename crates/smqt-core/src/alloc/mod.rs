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

/// Settings shared by the allocators; every allocator constructor checks them with
/// [`AllocatorConfig::validate`] and refuses a bad value (none is replaced).
///
/// **Soft problem** (used when the hard problem is infeasible):
/// $$\min_{\Gamma\in\mathcal C}\ \tfrac12\sum_i w_i|\Gamma_i|^2 + \tfrac{\rho}{2}\,|W_r(B\Gamma - [F_d;M_d])|^2$$
/// with $\mathcal C$ the cones (and thrust balls), $W_r = \mathrm{diag}$(`residual_weights`). The
/// default weights put the vertical force (gravity support) first.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AllocatorConfig<const N: usize> {
    /// Objective weights $w_i$, finite and > 0 (default 1).
    #[cfg_attr(feature = "serde", serde(with = "crate::model::serde_arrays"))]
    pub weights: [Real; N],
    /// Enforce $|\Gamma_i| \le \lambda_{\max,i}$ (from the model's rotor limits).
    pub thrust_limits: bool,
    /// $\rho$ of the soft problem, finite and > 0 (1/N², with the weights below).
    pub rho: Real,
    /// $W_r$ diagonal for $[F_N, F_E, F_D, M_N, M_E, M_D]$, each finite and > 0 (1/N and 1/(N·m)).
    pub residual_weights: Vec6,
    /// Convergence tolerance on the wrench residual, finite and ≥ 0 (N, N·m).
    pub tolerance: Real,
    /// Iteration bound of the iterative solvers, ≥ 1 (default 200: on random infeasible wrenches the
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

/// Which setting of [`AllocatorConfig`] an [`AllocatorConfigError`] is about (indices 0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConfigField {
    /// `weights[i]`
    Weight(usize),
    /// `residual_weights[k]`, k = 0..6 for $[F_N, F_E, F_D, M_N, M_E, M_D]$
    ResidualWeight(usize),
    /// `rho`
    Rho,
    /// `tolerance`
    Tolerance,
    /// `max_iterations`
    MaxIterations,
    /// the allocator chosen (`kind`), when it cannot serve the model
    Kind,
}

impl core::fmt::Display for ConfigField {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ConfigField::Weight(i) => write!(f, "weights[{i}]"),
            ConfigField::ResidualWeight(k) => write!(f, "residual_weights[{k}]"),
            ConfigField::Rho => write!(f, "rho"),
            ConfigField::Tolerance => write!(f, "tolerance"),
            ConfigField::MaxIterations => write!(f, "max_iterations"),
            ConfigField::Kind => write!(f, "kind"),
        }
    }
}

/// Why an [`AllocatorConfig`] is refused. Small, `Copy`, allocation-free; `Display` starts with
/// the field (`weights[1]: must be positive and finite (got 0)`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AllocatorConfigError {
    /// The value must be finite and > 0 (a weight, a residual weight, ρ).
    NotPositive {
        /// the setting
        field: ConfigField,
        /// the offending value
        value: Real,
    },
    /// The value must be finite and ≥ 0 (the tolerance).
    Negative {
        /// the setting
        field: ConfigField,
        /// the offending value
        value: Real,
    },
    /// `max_iterations` is 0: an iterative solver could not take a step.
    NoIterations,
    /// The closed form (eqs. 14-16) cannot keep a least axial thrust, and quadrotor `index` has
    /// one (`QuadrotorParams::min_axial_thrust` > 0).
    AxialFloorUnsupported {
        /// the quadrotor
        index: usize,
    },
}

impl AllocatorConfigError {
    /// The setting this error is about.
    pub fn field(&self) -> ConfigField {
        match *self {
            AllocatorConfigError::NotPositive { field, .. }
            | AllocatorConfigError::Negative { field, .. } => field,
            AllocatorConfigError::NoIterations => ConfigField::MaxIterations,
            AllocatorConfigError::AxialFloorUnsupported { .. } => ConfigField::Kind,
        }
    }
}

impl core::fmt::Display for AllocatorConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            AllocatorConfigError::NotPositive { field, value } => {
                write!(f, "{field}: must be positive and finite (got {value})")
            }
            AllocatorConfigError::Negative { field, value } => {
                write!(f, "{field}: must be finite and non-negative (got {value})")
            }
            AllocatorConfigError::NoIterations => write!(f, "max_iterations: must be at least 1"),
            AllocatorConfigError::AxialFloorUnsupported { index } => write!(
                f,
                "kind: closed-form (eqs. 14-16) does not keep a least axial thrust \
                 (quadrotors[{index}].min_axial_thrust > 0): use realtime or clarabel"
            ),
        }
    }
}

impl core::error::Error for AllocatorConfigError {}

impl<const N: usize> AllocatorConfig<N> {
    /// Checks every setting, in field order: `weights[i]`, `rho` and `residual_weights[k]`
    /// finite and > 0, `tolerance` finite and ≥ 0, `max_iterations` ≥ 1. The first bad one is
    /// named. Called by every allocator constructor (settings an allocator does not use are
    /// checked too, so one configuration is valid for every allocator or for none).
    pub fn validate(&self) -> Result<(), AllocatorConfigError> {
        let positive = |field: ConfigField, value: Real| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(AllocatorConfigError::NotPositive { field, value })
            }
        };
        for (i, &w) in self.weights.iter().enumerate() {
            positive(ConfigField::Weight(i), w)?;
        }
        positive(ConfigField::Rho, self.rho)?;
        for (k, &w) in self.residual_weights.iter().enumerate() {
            positive(ConfigField::ResidualWeight(k), w)?;
        }
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(AllocatorConfigError::Negative {
                field: ConfigField::Tolerance,
                value: self.tolerance,
            });
        }
        if self.max_iterations == 0 {
            return Err(AllocatorConfigError::NoIterations);
        }
        Ok(())
    }
}

/// One interface for every allocator (closed form, real-time, clarabel).
pub trait Allocate<const N: usize> {
    /// Allocates the tool-frame wrench $[F_d; M_d]$ to the thrusts $\Gamma_i$. Never panics; a
    /// non-finite wrench gives status [`AllocationStatus::Error`] and the safe command.
    fn allocate(&mut self, wrench: &Wrench) -> Allocation<N>;
}

/// The wrench residual $B\Gamma - [F_d; M_d]$ (tool frame, N and N·m) and the objective
/// $\tfrac12\sum_i w_i|\Gamma_i|^2$ (N²) of a candidate Γ (shared by the allocators).
pub fn residual_and_objective<const N: usize>(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ModelParams;

    type Mutation = (fn(&mut AllocatorConfig<2>), &'static str);

    /// Every bad value of every setting, with the name the error must start with.
    const BAD: [Mutation; 16] = [
        (|c| c.weights[0] = 0.0, "weights[0]"),
        (|c| c.weights[1] = -1.0, "weights[1]"),
        (|c| c.weights[1] = Real::NAN, "weights[1]"),
        (|c| c.weights[0] = Real::INFINITY, "weights[0]"),
        (|c| c.rho = 0.0, "rho"),
        (|c| c.rho = Real::NAN, "rho"),
        (|c| c.rho = Real::INFINITY, "rho"),
        (|c| c.residual_weights[0] = 0.0, "residual_weights[0]"),
        (|c| c.residual_weights[3] = -2.0, "residual_weights[3]"),
        (|c| c.residual_weights[5] = Real::NAN, "residual_weights[5]"),
        (
            |c| c.residual_weights[2] = Real::NEG_INFINITY,
            "residual_weights[2]",
        ),
        (|c| c.tolerance = -1e-12, "tolerance"),
        (|c| c.tolerance = Real::NAN, "tolerance"),
        (|c| c.tolerance = Real::INFINITY, "tolerance"),
        (|c| c.max_iterations = 0, "max_iterations"),
        // the first bad field in field order is named
        (
            |c| {
                c.rho = -1.0;
                c.weights[1] = 0.0
            },
            "weights[1]",
        ),
    ];

    fn names(text: &str, field: &str) {
        assert!(
            text.starts_with(field) && text[field.len()..].starts_with(':'),
            "{text:?} should name {field}"
        );
    }

    /// `validate` and every allocator constructor refuse each bad setting, naming it; the
    /// default and the edge values (tolerance 0, one iteration) are accepted by all.
    #[test]
    fn every_allocator_rejects_each_bad_setting_by_name() {
        let m2 = SmqtModel::new(ModelParams::<2>::s2qt_prototype()).unwrap();
        let m3 = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
        for (mutate, field) in BAD {
            let mut c2 = AllocatorConfig::<2>::default();
            mutate(&mut c2);
            let e = c2.validate().unwrap_err();
            names(&e.to_string(), field);
            assert_eq!(e.field().to_string(), field);
            let e = RealtimeAllocator::new(&m2, c2).unwrap_err();
            names(&e.to_string(), field);
            let e = ClosedFormAllocator::new(m2, &c2).unwrap_err();
            names(&e.to_string(), field);
            let e = S2qtClosedForm::new(&m2, &c2).unwrap_err();
            names(&e.to_string(), field);
            #[cfg(feature = "clarabel")]
            {
                let e = ClarabelAllocator::new(m2, c2).unwrap_err();
                assert!(matches!(e, clarabel::ClarabelSetupError::Config(_)));
                names(&e.to_string(), field);
            }
            // the same setting on a three-quadrotor config
            let mut c3 = AllocatorConfig::<3>::default();
            c3.weights[..2].copy_from_slice(&c2.weights);
            c3.rho = c2.rho;
            c3.residual_weights = c2.residual_weights;
            c3.tolerance = c2.tolerance;
            c3.max_iterations = c2.max_iterations;
            names(&c3.validate().unwrap_err().to_string(), field);
            names(
                &RealtimeAllocator::new(&m3, c3).unwrap_err().to_string(),
                field,
            );
            #[cfg(feature = "clarabel")]
            names(
                &ClarabelAllocator::new(m3, c3).unwrap_err().to_string(),
                field,
            );
        }
        let edge = AllocatorConfig::<2> {
            tolerance: 0.0,
            max_iterations: 1,
            ..AllocatorConfig::default()
        };
        for c in [AllocatorConfig::default(), edge] {
            assert_eq!(c.validate(), Ok(()));
            assert!(RealtimeAllocator::new(&m2, c).is_ok());
            assert!(ClosedFormAllocator::new(m2, &c).is_ok());
            #[cfg(feature = "clarabel")]
            assert!(ClarabelAllocator::new(m2, c).is_ok());
        }
    }
}
