//! The reference SOCP allocator on [clarabel](https://docs.rs/clarabel) (feature `clarabel`, needs std).
//!
//! ## The problem, in clarabel's standard form
//! Clarabel solves $\min \tfrac12 x^\top P x + q^\top x$ s.t. $Ax + s = b$, $s\in\mathcal K$. With
//! $x = \Gamma = [\Gamma_1; \dots; \Gamma_N]$ (tool frame, N), the hard problem (6)-(7) is
//! - $P = \mathrm{diag}(w_1 I_3, \dots, w_N I_3)$, $q = 0$;
//! - 6 equality rows (zero cone): $B\Gamma = [F_d; M_d]$;
//! - per quadrotor, the joint cone (1) as $(p_i^\top\Gamma_i,\ \cos\phi_i\,\Gamma_i)\in\mathrm{SOC}_4$
//!   (the same set as $(p_i^\top\Gamma_i/\cos\phi_i, \Gamma_i)$ but without dividing by $\cos\phi_i$); for
//!   $\phi_i = \pi/2$ ($\cos\phi_i < 10^{-12}$) one non-negative row $p_i^\top\Gamma_i\ge0$;
//! - with thrust limits, per quadrotor the ball $(\lambda_{\max,i}, \Gamma_i)\in\mathrm{SOC}_4$.
//!
//! The **soft problem** of [`AllocatorConfig`] adds residual variables $e\in\mathbb R^6$:
//! $x = [\Gamma; e]$, $P = \mathrm{diag}(w_i I_3, \rho I_6)$, equality rows $W_rB\Gamma - e = W_r[F_d; M_d]$,
//! the same cones and balls. It is always feasible ($\Gamma = 0$).
//!
//! ## Set up once, updated every tick
//! Both solvers are built in [`ClarabelAllocator::new`] with presolve off (data updates are refused
//! after presolve) and structural zeros kept; each [`Allocate::allocate`] call only overwrites the six
//! wrench entries of $b$ through `DefaultSolver::update_b` and re-solves. Clarabel is an interior-point
//! method, so there is no warm start: reuse saves the set-up (symbolic factorisation, allocation).
//!
//! ## Statuses
//! - `Solved`/`AlmostSolved` → [`AllocationStatus::Optimal`];
//! - `PrimalInfeasible`/`AlmostPrimalInfeasible` (or any other failure of the hard solve) → the soft
//!   solve → [`AllocationStatus::BestEffort`];
//! - both failing, or a non-finite wrench → [`AllocationStatus::Error`] with the safe command (the last
//!   good allocation, or the level-hover allocation before there was one).
//!
//! Interior-point iterates satisfy the cones only to the solver's feasibility tolerance, so the returned
//! Γᵢ is cleaned up: projected onto its cone if it is outside by rounding, then scaled into its ball.
//! The change is of the order of the tolerances below (10⁻¹⁰), far below the tests' 10⁻⁸.
//!
//! `dual_bound` is clarabel's dual objective: a lower bound on $\tfrac12\sum w_i|\Gamma_i|^2$ for an
//! optimal solve, on the soft objective for a best-effort one.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::closed_form::{hover_wrench, project_onto_cone};
use super::{evaluate, Allocate, Allocation, AllocationStatus, AllocatorConfig};
use crate::{Real, SmqtModel, Vec3, Wrench};

/// Why a [`ClarabelAllocator`] could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClarabelSetupError {
    /// `weights[i]` must be positive and finite.
    Weight(usize),
    /// `rho` must be positive and finite.
    Rho,
    /// `residual_weights` must be finite and non-negative.
    ResidualWeights,
    /// Clarabel rejected the settings.
    Settings,
    /// Clarabel rejected the problem data.
    Solver,
}

impl core::fmt::Display for ClarabelSetupError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ClarabelSetupError::Weight(i) => write!(f, "weights[{i}]: must be positive and finite"),
            ClarabelSetupError::Rho => write!(f, "rho: must be positive and finite"),
            ClarabelSetupError::ResidualWeights => {
                write!(f, "residual_weights: must be finite and non-negative")
            }
            ClarabelSetupError::Settings => write!(f, "clarabel rejected the settings"),
            ClarabelSetupError::Solver => write!(f, "clarabel rejected the problem data"),
        }
    }
}

impl std::error::Error for ClarabelSetupError {}

/// The settings every solver of this crate uses: quiet, presolve off, structural zeros kept
/// (so that `update_b` is allowed), tolerances 10⁻¹⁰ (gap absolute/relative, feasibility).
pub(crate) fn settings() -> Result<DefaultSettings<Real>, ClarabelSetupError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .tol_ktratio(1e-8)
        .max_iter(100)
        .build()
        .map_err(|_| ClarabelSetupError::Settings)
}

/// Assembles clarabel's $A$, $b$ and cone list row by row.
#[derive(Default)]
pub(crate) struct Socp {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<Real>,
    pub(crate) b: Vec<Real>,
    pub(crate) cones: Vec<SupportedConeT<Real>>,
}

impl Socp {
    fn m(&self) -> usize {
        self.b.len()
    }
    /// One row $\sum a_j x_j + s = b_0$ (the cone of the row is pushed separately).
    pub(crate) fn row(&mut self, entries: &[(usize, Real)], b0: Real) {
        let r = self.m();
        for &(c, v) in entries {
            self.rows.push(r);
            self.cols.push(c);
            self.vals.push(v);
        }
        self.b.push(b0);
    }
    /// $p^\top\Gamma\ge|\Gamma|\cos\phi$ for the Γ block at column `col` (one SOC₄ or one ≥ row).
    pub(crate) fn joint_cone(&mut self, col: usize, axis: &Vec3, cos_phi: Real) {
        let p = [(col, -axis.x), (col + 1, -axis.y), (col + 2, -axis.z)];
        self.row(&p, 0.0);
        if cos_phi < 1e-12 {
            self.cones.push(SupportedConeT::NonnegativeConeT(1));
            return;
        }
        for k in 0..3 {
            self.row(&[(col + k, -cos_phi)], 0.0);
        }
        self.cones.push(SupportedConeT::SecondOrderConeT(4));
    }
    /// $|\Gamma|\le\lambda$ for the Γ block at column `col`.
    pub(crate) fn ball(&mut self, col: usize, lambda: Real) {
        self.row(&[], lambda);
        for k in 0..3 {
            self.row(&[(col + k, -1.0)], 0.0);
        }
        self.cones.push(SupportedConeT::SecondOrderConeT(4));
    }
    /// $B\Gamma$ (6 rows, Γ at columns 0..3N), each row scaled by `scale[k]`, with extra entries
    /// `extra(k)` appended to row k, into a zero cone with right side `rhs`.
    pub(crate) fn wrench_rows<const N: usize>(
        &mut self,
        model: &SmqtModel<N>,
        scale: &[Real; 6],
        rhs: &[Real; 6],
        extra: impl Fn(usize) -> Vec<(usize, Real)>,
    ) {
        for (k, (&sk, &rk)) in scale.iter().zip(rhs.iter()).enumerate() {
            let mut e = Vec::with_capacity(3 * N + 2);
            for i in 0..N {
                if k < 3 {
                    e.push((3 * i + k, sk));
                } else {
                    let s = model.skew_r()[i];
                    for c in 0..3 {
                        e.push((3 * i + c, sk * s[(k - 3, c)]));
                    }
                }
            }
            e.extend(extra(k));
            self.row(&e, rk);
        }
        self.cones.push(SupportedConeT::ZeroConeT(6));
    }
    /// Clarabel's $A$ ($m\times n$).
    pub(crate) fn a(&self, n: usize) -> CscMatrix<Real> {
        CscMatrix::new_from_triplets(
            self.m(),
            n,
            self.rows.clone(),
            self.cols.clone(),
            self.vals.clone(),
        )
    }
}

/// Diagonal $P$ ($n\times n$, upper triangle).
pub(crate) fn diagonal(d: &[Real]) -> CscMatrix<Real> {
    let n = d.len();
    CscMatrix::new_from_triplets(n, n, (0..n).collect(), (0..n).collect(), d.to_vec())
}

/// Γ from clarabel's x, cleaned up into the cones and balls (see the module doc).
fn gammas_from<const N: usize>(
    model: &SmqtModel<N>,
    thrust_max: &[Real; N],
    x: &[Real],
) -> Option<[Vec3; N]> {
    if x.len() < 3 * N {
        return None;
    }
    let mut g = [Vec3::zeros(); N];
    for i in 0..N {
        let v = Vec3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
        if !v.iter().all(|c| c.is_finite()) {
            return None;
        }
        let cone = &model.cones()[i];
        let mut v = if cone.residual(&v) < 0.0 {
            project_onto_cone(cone, &v)
        } else {
            v
        };
        let n = v.norm();
        if n > thrust_max[i] {
            v *= thrust_max[i] / n;
        }
        g[i] = v;
    }
    Some(g)
}

/// The SOCP (6)-(7) on clarabel, built once per model and reused (see the module doc).
pub struct ClarabelAllocator<const N: usize> {
    model: SmqtModel<N>,
    config: AllocatorConfig<N>,
    thrust_max: [Real; N],
    hard: DefaultSolver<Real>,
    soft: DefaultSolver<Real>,
    b_hard: Vec<Real>,
    b_soft: Vec<Real>,
    last_good: [Vec3; N],
}

impl<const N: usize> core::fmt::Debug for ClarabelAllocator<N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ClarabelAllocator")
            .field("config", &self.config)
            .field("last_good", &self.last_good)
            .finish_non_exhaustive()
    }
}

impl<const N: usize> ClarabelAllocator<N> {
    /// Builds the hard and the soft solver for `model` under `config` (weights, thrust limits, ρ,
    /// $W_r$; `tolerance` and `max_iterations` are the real-time solver's and not used here).
    pub fn new(
        model: SmqtModel<N>,
        config: AllocatorConfig<N>,
    ) -> Result<Self, ClarabelSetupError> {
        for (i, w) in config.weights.iter().enumerate() {
            if !(w.is_finite() && *w > 0.0) {
                return Err(ClarabelSetupError::Weight(i));
            }
        }
        if !(config.rho.is_finite() && config.rho > 0.0) {
            return Err(ClarabelSetupError::Rho);
        }
        if !config
            .residual_weights
            .iter()
            .all(|w| w.is_finite() && *w >= 0.0)
        {
            return Err(ClarabelSetupError::ResidualWeights);
        }
        let thrust_max = if config.thrust_limits {
            *model.thrust_max()
        } else {
            [Real::INFINITY; N]
        };
        let n = 3 * N;
        let mut pd: Vec<Real> = (0..n).map(|j| config.weights[j / 3]).collect();
        // hard problem
        let mut hard = Socp::default();
        hard.wrench_rows(&model, &[1.0; 6], &[0.0; 6], |_| Vec::new());
        add_constraints(&mut hard, &model, &thrust_max);
        let hard_solver = DefaultSolver::new(
            &diagonal(&pd),
            &vec![0.0; n],
            &hard.a(n),
            &hard.b,
            &hard.cones,
            settings()?,
        )
        .map_err(|_| ClarabelSetupError::Solver)?;
        // soft problem: x = [Γ; e]
        let wr: [Real; 6] = core::array::from_fn(|k| config.residual_weights[k]);
        let mut soft = Socp::default();
        soft.wrench_rows(&model, &wr, &[0.0; 6], |k| vec![(n + k, -1.0)]);
        add_constraints(&mut soft, &model, &thrust_max);
        pd.extend([config.rho; 6]);
        let soft_solver = DefaultSolver::new(
            &diagonal(&pd),
            &vec![0.0; n + 6],
            &soft.a(n + 6),
            &soft.b,
            &soft.cones,
            settings()?,
        )
        .map_err(|_| ClarabelSetupError::Solver)?;
        let mut me = Self {
            model,
            config,
            thrust_max,
            hard: hard_solver,
            soft: soft_solver,
            b_hard: hard.b,
            b_soft: soft.b,
            last_good: [Vec3::zeros(); N],
        };
        let hover = me.allocate(&hover_wrench(&model));
        if hover.status == AllocationStatus::Error {
            me.last_good = [Vec3::zeros(); N];
        }
        Ok(me)
    }

    /// The model.
    pub fn model(&self) -> &SmqtModel<N> {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &AllocatorConfig<N> {
        &self.config
    }

    fn finish(
        &mut self,
        gammas: [Vec3; N],
        status: AllocationStatus,
        iterations: u32,
        dual: Real,
        wrench: &Wrench,
    ) -> Allocation<N> {
        let (residual, objective) = evaluate(&self.model, &self.config.weights, &gammas, wrench);
        if status != AllocationStatus::Error {
            self.last_good = gammas;
        }
        Allocation {
            gammas,
            status,
            residual,
            iterations,
            objective,
            dual_bound: if dual.is_finite() { Some(dual) } else { None },
        }
    }

    fn safe(&mut self, wrench: &Wrench, iterations: u32) -> Allocation<N> {
        let g = self.last_good;
        let mut a = self.finish(g, AllocationStatus::Error, iterations, Real::NAN, wrench);
        if !a.residual.is_finite() {
            a.residual = Wrench::zero();
        }
        a
    }

    fn solve_soft(&mut self, wrench: &Wrench, w: &[Real; 6], iterations: u32) -> Allocation<N> {
        for (k, &wk) in w.iter().enumerate() {
            self.b_soft[k] = self.config.residual_weights[k] * wk;
        }
        if self.soft.update_b(&self.b_soft).is_err() {
            return self.safe(wrench, iterations);
        }
        self.soft.solve();
        let sol = &self.soft.solution;
        let its = iterations + sol.iterations;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let dual = sol.obj_val_dual;
                match gammas_from(&self.model, &self.thrust_max, &sol.x) {
                    Some(g) => self.finish(g, AllocationStatus::BestEffort, its, dual, wrench),
                    None => self.safe(wrench, its),
                }
            }
            _ => self.safe(wrench, its),
        }
    }
}

fn add_constraints<const N: usize>(socp: &mut Socp, model: &SmqtModel<N>, thrust_max: &[Real; N]) {
    for (i, cone) in model.cones().iter().enumerate() {
        socp.joint_cone(3 * i, &cone.axis, cone.cos);
    }
    for (i, &lam) in thrust_max.iter().enumerate() {
        if lam.is_finite() {
            socp.ball(3 * i, lam);
        }
    }
}

impl<const N: usize> Allocate<N> for ClarabelAllocator<N> {
    fn allocate(&mut self, wrench: &Wrench) -> Allocation<N> {
        if !wrench.is_finite() {
            return self.safe(wrench, 0);
        }
        let v = wrench.to_vector();
        let w: [Real; 6] = core::array::from_fn(|k| v[k]);
        self.b_hard[..6].copy_from_slice(&w);
        if self.hard.update_b(&self.b_hard).is_err() {
            return self.safe(wrench, 0);
        }
        self.hard.solve();
        let sol = &self.hard.solution;
        let its = sol.iterations;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let dual = sol.obj_val_dual;
                match gammas_from(&self.model, &self.thrust_max, &sol.x) {
                    Some(g) => self.finish(g, AllocationStatus::Optimal, its, dual, wrench),
                    None => self.solve_soft(wrench, &w, its),
                }
            }
            _ => self.solve_soft(wrench, &w, its),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::alloc::closed_form::S2qtClosedForm;
    use crate::ModelParams;

    #[test]
    fn hover_s3qt_is_optimal_and_exact() {
        let m = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
        let mut a = ClarabelAllocator::new(m, AllocatorConfig::default()).unwrap();
        let w = hover_wrench(&m);
        let r = a.allocate(&w);
        assert_eq!(r.status, AllocationStatus::Optimal);
        assert!(r.residual.norm() < 1e-8, "{:?}", r.residual);
        // symmetric: each carries a third of the weight, straight down (min-norm, cones inactive)
        for g in &r.gammas {
            assert!((g - Vec3::z() * (w.force.z / 3.0)).norm() < 1e-6, "{g:?}");
        }
        let d = r.dual_bound.unwrap();
        assert!(d <= r.objective + 1e-7 && d > r.objective - 1e-6);
    }

    #[test]
    fn agrees_with_closed_form_and_goes_soft_when_infeasible() {
        let m = SmqtModel::new(ModelParams::<2>::s2qt_ideal()).unwrap();
        let cfg = AllocatorConfig::default();
        let mut a = ClarabelAllocator::new(m, cfg).unwrap();
        let cf = S2qtClosedForm::new(&m, cfg.weights, cfg.thrust_limits);
        let hover = hover_wrench(&m);
        let mut n_cmp = 0;
        for k in 0..60 {
            let t = k as Real * 0.1;
            let mut w = hover;
            w.force.x = 12.0 * (t * 1.3).sin();
            w.force.y = 2.0 * t.cos();
            w.moment.z = 0.5 * (t * 2.0).sin();
            let r = a.allocate(&w);
            match cf.solve(&w) {
                Ok(s) => {
                    n_cmp += 1;
                    assert_eq!(r.status, AllocationStatus::Optimal);
                    for i in 0..2 {
                        assert!((s.gammas[i] - r.gammas[i]).norm() < 1e-6, "{k}");
                    }
                }
                Err(_) => {
                    assert_eq!(r.status, AllocationStatus::BestEffort);
                    for i in 0..2 {
                        assert!(m.cones()[i].residual(&r.gammas[i]) >= -1e-12);
                    }
                }
            }
        }
        assert!(n_cmp > 10);
        let nan = Wrench::new(Vec3::new(Real::NAN, 0.0, 0.0), Vec3::zeros());
        assert_eq!(a.allocate(&nan).status, AllocationStatus::Error);
        // a moment about the joint line is infeasible
        let mut w = hover;
        w.moment.x = 0.3;
        assert_eq!(a.allocate(&w).status, AllocationStatus::BestEffort);
    }
}
