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
//! ## Polishing (active-set KKT refinement)
//! An interior-point method stops at a small but finite barrier parameter: with a cone active, and
//! above all with a quadrotor at its cone's apex (Γᵢ = 0, a degenerate point), clarabel stalls near
//! 10⁻¹⁰ in its scaled residuals and Γ is only accurate to ~10⁻⁵ N. Its answer is therefore
//! *polished*, as OSQP polishes QP solutions: from clarabel's Γ, each quadrotor is classified as
//! interior, on its cone surface ($g_i = \cos\phi_i|\Gamma_i| - p_i^\top\Gamma_i = 0$), at the apex
//! (Γᵢ = 0) and/or on its thrust ball ($h_i = \tfrac12(|\Gamma_i|^2-\lambda_{\max,i}^2) = 0$); the
//! KKT system of that equality-constrained problem,
//! $$H\Gamma - c - E^\top y + \textstyle\sum\mu_i\nabla g_i + \sum\nu_i\nabla h_i + m = 0,\quad
//! E\Gamma = w\ (\text{hard only}),\quad g_i = 0,\quad h_i = 0,\quad \Gamma_{\text{apex}} = 0,$$
//! ($H = W$, $c = 0$, $E = B$ for the hard problem; $H = W + \rho B^\top W_r^2B$,
//! $c = \rho B^\top W_r^2 w$, no $E$ for the soft one) is solved by Newton's method (dense SVD
//! solves, so the rank-5 $B$ of two quadrotors is handled), starting from clarabel's Γ and
//! least-squares multipliers. The polished point is accepted only if it *certifies* optimality:
//! KKT residual at its rounding floor (10⁻¹² relative), μ, ν ≥ 0, at an apex the gradient in the polar cone, every
//! inactive cone and bound satisfied (for a convex problem these KKT conditions prove optimality).
//! Otherwise clarabel's raw answer is kept. Either way Γᵢ is finally cleaned up: projected onto its cone if outside by
//! rounding, then scaled into its ball.
//!
//! `dual_bound` is clarabel's dual objective: a lower bound on $\tfrac12\sum w_i|\Gamma_i|^2$ for an
//! optimal solve, on the soft objective for a best-effort one.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

mod polish;

use super::cone::project_cone;
use super::{
    residual_and_objective, Allocate, Allocation, AllocationStatus, AllocatorConfig,
    AllocatorConfigError,
};
use crate::{Real, SmqtModel, Vec3, Wrench};
use nalgebra::{DMatrix, DVector};
use polish::{b_matrix, PolishProblem};

/// Why a [`ClarabelAllocator`] could not be built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClarabelSetupError {
    /// The [`AllocatorConfig`] failed [`AllocatorConfig::validate`] (the error names the setting).
    Config(AllocatorConfigError),
    /// Clarabel rejected the settings.
    Settings,
    /// Clarabel rejected the problem data.
    Solver,
}

impl core::fmt::Display for ClarabelSetupError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ClarabelSetupError::Config(e) => write!(f, "{e}"),
            ClarabelSetupError::Settings => write!(f, "clarabel rejected the settings"),
            ClarabelSetupError::Solver => write!(f, "clarabel rejected the problem data"),
        }
    }
}

impl std::error::Error for ClarabelSetupError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ClarabelSetupError::Config(e) => Some(e),
            _ => None,
        }
    }
}

impl From<AllocatorConfigError> for ClarabelSetupError {
    fn from(e: AllocatorConfigError) -> Self {
        ClarabelSetupError::Config(e)
    }
}

/// The settings every solver of this crate uses: quiet, presolve off, structural zeros kept
/// (so that `update_b` is allowed), tolerances 10⁻¹² (gap absolute/relative, feasibility).
fn settings() -> Result<DefaultSettings<Real>, ClarabelSetupError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .tol_ktratio(1e-8)
        .max_iter(100)
        .build()
        .map_err(|_| ClarabelSetupError::Settings)
}

/// An SOCP over the thrusts of a model, in clarabel's form $\min \tfrac12x^\top Px + q^\top x$
/// s.t. $Ax + s = b$, $s\in\mathcal K$: the allocation problem (6)-(7) and its relatives (the
/// design analyses of [`crate::design`]).
///
/// **Variables** $x = [\Gamma_1; \dots; \Gamma_N; t_0; \dots; t_{k-1}]$: the thrusts (tool frame, N) at
/// columns $3i..3i+3$ ([`Self::gamma_column`]) and `k` extra scalars $t_j$ (any unit the caller
/// gives them) at column $3N + j$ ([`Self::extra_column`]).
///
/// **Constraints**, added in the order of the calls (the order is clarabel's row order):
/// - [`Self::wrench_equality`] gives $s_k\,(B\Gamma)_k + \sum_j a_{kj}t_j = c_k$ for the six wrench rows
///   $k$ (B from the model's [`crate::Effectiveness`]);
/// - [`Self::joint_cone`] gives eq. (1) with an optional margin, $p_i^\top\Gamma_i - t_j \ge |\Gamma_i|\cos\phi_i$
///   (a second-order cone; for $\phi_i = \pi/2$ the half-space row $p_i^\top\Gamma_i - t_j \ge 0$);
/// - [`Self::thrust_ball`] gives $|\Gamma_i|\le\lambda$;
/// - [`Self::nonnegative`] gives $t_j\ge 0$.
///
/// The hard problem (6)-(7) is `wrench_equality` with $s = 1$, $c = [F_d; M_d]$, no extras, every
/// `joint_cone` without margin and (with thrust limits) every `thrust_ball`, under
/// $P = \mathrm{diag}(w_iI_3)$: that is what [`ClarabelAllocator`] builds (and re-solves with a new
/// $c$ every tick). [`Self::minimise`] solves a linear objective ($P = 0$) once, as the design
/// analyses need.
#[derive(Clone, Debug)]
pub struct ThrustSocp<const N: usize> {
    extra: usize,
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<Real>,
    b: Vec<Real>,
    cones: Vec<SupportedConeT<Real>>,
}

/// What [`ThrustSocp::minimise`] found.
#[derive(Clone, Debug, PartialEq)]
pub enum SocpOutcome {
    /// Solved (clarabel's `Solved` or `AlmostSolved`): the minimiser $x$ (3N + k entries).
    Solved(Vec<Real>),
    /// The constraints cannot all hold (clarabel's `PrimalInfeasible` or `AlmostPrimalInfeasible`).
    Infeasible,
    /// Any other end of the solve (unbounded, iteration or time limit, numerical failure).
    Failed,
}

impl<const N: usize> ThrustSocp<N> {
    /// No constraints yet; $3N$ thrust components and `extra` scalars.
    pub fn new(extra: usize) -> Self {
        Self {
            extra,
            rows: Vec::new(),
            cols: Vec::new(),
            vals: Vec::new(),
            b: Vec::new(),
            cones: Vec::new(),
        }
    }

    /// The number of variables, $3N + k$.
    pub fn variables(&self) -> usize {
        3 * N + self.extra
    }

    /// Column of $\Gamma_i$'s first component (N, tool frame): $3i$.
    pub fn gamma_column(i: usize) -> usize {
        3 * i
    }

    /// Column of the extra scalar $t_j$: $3N + j$.
    pub fn extra_column(j: usize) -> usize {
        3 * N + j
    }

    fn m(&self) -> usize {
        self.b.len()
    }

    /// One row $\sum a_j x_j + s = b_0$ (the cone of the row is pushed separately).
    fn row(&mut self, entries: &[(usize, Real)], b0: Real) {
        let r = self.m();
        for &(c, v) in entries {
            self.rows.push(r);
            self.cols.push(c);
            self.vals.push(v);
        }
        self.b.push(b0);
    }

    /// The six wrench rows $s_k(B\Gamma)_k + \sum_j a_{kj}t_j = c_k$ (one zero cone):
    /// `row_scale` = $s$, `rhs` = $c$ (N, N·m times the scale), and `extra(k)` the pairs
    /// $(j, a_{kj})$ of row $k$ (extra-variable index, coefficient).
    pub fn wrench_equality(
        &mut self,
        model: &SmqtModel<N>,
        row_scale: &[Real; 6],
        rhs: &[Real; 6],
        extra: impl Fn(usize) -> Vec<(usize, Real)>,
    ) {
        let skews = model.effectiveness().skews();
        for (k, (&sk, &rk)) in row_scale.iter().zip(rhs.iter()).enumerate() {
            let mut e = Vec::with_capacity(3 * N + 2);
            for (i, s) in skews.iter().enumerate() {
                if k < 3 {
                    e.push((3 * i + k, sk));
                } else {
                    for c in 0..3 {
                        e.push((3 * i + c, sk * s[(k - 3, c)]));
                    }
                }
            }
            e.extend(
                extra(k)
                    .into_iter()
                    .map(|(j, a)| (Self::extra_column(j), a)),
            );
            self.row(&e, rk);
        }
        self.cones.push(SupportedConeT::ZeroConeT(6));
    }

    /// Eq. (1) for quadrotor `i` with an optional margin variable $t_j$ (`margin = Some(j)`):
    /// $p_i^\top\Gamma_i - t_j \ge |\Gamma_i|\cos\phi_i$, written as
    /// $(p_i^\top\Gamma_i - t_j,\ \cos\phi_i\,\Gamma_i)\in\mathrm{SOC}_4$ (no division by $\cos\phi_i$);
    /// for $\cos\phi_i < 10^{-12}$ the half-space row $p_i^\top\Gamma_i - t_j\ge0$. Without a margin
    /// variable, the quadrotor's least axial thrust $c_i > 0$ adds the row $p_i^\top\Gamma_i \ge c_i$
    /// (`SmqtModel::min_axial_thrust`; the closure-margin problem, which narrows the cones, has none).
    pub fn joint_cone(&mut self, model: &SmqtModel<N>, i: usize, margin: Option<usize>) {
        let cone = &model.cones()[i];
        let (col, axis, cos_phi) = (Self::gamma_column(i), cone.axis, cone.cos);
        let p = [(col, -axis.x), (col + 1, -axis.y), (col + 2, -axis.z)];
        match margin {
            Some(j) => self.row(&[p[0], p[1], p[2], (Self::extra_column(j), 1.0)], 0.0),
            None => self.row(&p, 0.0),
        }
        if cos_phi < 1e-12 {
            self.cones.push(SupportedConeT::NonnegativeConeT(1));
            return;
        }
        for k in 0..3 {
            self.row(&[(col + k, -cos_phi)], 0.0);
        }
        self.cones.push(SupportedConeT::SecondOrderConeT(4));
        let floor = model.min_axial_thrust()[i];
        if margin.is_none() && floor > 0.0 {
            self.row(&p, -floor);
            self.cones.push(SupportedConeT::NonnegativeConeT(1));
        }
    }

    /// $|\Gamma_i|\le\lambda$ (N) for quadrotor `i`, as $(\lambda, \Gamma_i)\in\mathrm{SOC}_4$.
    pub fn thrust_ball(&mut self, i: usize, lambda: Real) {
        let col = Self::gamma_column(i);
        self.row(&[], lambda);
        for k in 0..3 {
            self.row(&[(col + k, -1.0)], 0.0);
        }
        self.cones.push(SupportedConeT::SecondOrderConeT(4));
    }

    /// $t_j\ge0$.
    pub fn nonnegative(&mut self, j: usize) {
        self.row(&[(Self::extra_column(j), -1.0)], 0.0);
        self.cones.push(SupportedConeT::NonnegativeConeT(1));
    }

    /// Clarabel's $A$ ($m\times n$).
    fn a(&self) -> CscMatrix<Real> {
        CscMatrix::new_from_triplets(
            self.m(),
            self.variables(),
            self.rows.clone(),
            self.cols.clone(),
            self.vals.clone(),
        )
    }

    /// A clarabel solver for $\min\tfrac12x^\top\mathrm{diag}(p)\,x$ under these constraints
    /// (`p_diag` has [`Self::variables`] entries); its $b$ is [`Self::rhs`].
    fn quadratic_solver(&self, p_diag: &[Real]) -> Result<DefaultSolver<Real>, ClarabelSetupError> {
        DefaultSolver::new(
            &diagonal(p_diag),
            &vec![0.0; self.variables()],
            &self.a(),
            &self.b,
            &self.cones,
            settings()?,
        )
        .map_err(|_| ClarabelSetupError::Solver)
    }

    /// The right side $b$ of the rows, in row order.
    fn rhs(&self) -> &[Real] {
        &self.b
    }

    /// Solves $\min q^\top x$ under these constraints once ($P = 0$; `q` has
    /// [`Self::variables`] entries). Errors: clarabel refused the settings or the data.
    pub fn minimise(&self, q: &[Real]) -> Result<SocpOutcome, ClarabelSetupError> {
        let n = self.variables();
        let mut s = DefaultSolver::new(
            &CscMatrix::zeros((n, n)),
            q,
            &self.a(),
            &self.b,
            &self.cones,
            settings()?,
        )
        .map_err(|_| ClarabelSetupError::Solver)?;
        s.solve();
        Ok(match s.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                SocpOutcome::Solved(s.solution.x.clone())
            }
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                SocpOutcome::Infeasible
            }
            _ => SocpOutcome::Failed,
        })
    }
}

/// Diagonal $P$ ($n\times n$, upper triangle).
fn diagonal(d: &[Real]) -> CscMatrix<Real> {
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
            project_cone(cone, &v)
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
    /// $W$ (hard polish Hessian)
    h_hard: DMatrix<Real>,
    /// $W + \rho B^\top W_r^2 B$ (soft polish Hessian)
    h_soft: DMatrix<Real>,
    /// $\rho B^\top W_r^2$ (soft polish: $c = \rho B^\top W_r^2 w$)
    c_soft: DMatrix<Real>,
    /// Polish the answers: the polish knows the cones and balls, not a least axial thrust, so a
    /// model with one keeps clarabel's own answer (its accuracy, ~1e-5 N).
    polish: bool,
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
    /// $W_r$; `tolerance` and `max_iterations` are the real-time solver's and not used here, but
    /// checked like every setting).
    ///
    /// Errors: [`ClarabelSetupError::Config`] when `config` fails [`AllocatorConfig::validate`];
    /// the other variants when clarabel refuses the settings or the problem.
    pub fn new(
        model: SmqtModel<N>,
        config: AllocatorConfig<N>,
    ) -> Result<Self, ClarabelSetupError> {
        config.validate()?;
        let thrust_max = if config.thrust_limits {
            *model.thrust_max()
        } else {
            [Real::INFINITY; N]
        };
        let n = 3 * N;
        let mut pd: Vec<Real> = (0..n).map(|j| config.weights[j / 3]).collect();
        // hard problem
        let mut hard = ThrustSocp::<N>::new(0);
        hard.wrench_equality(&model, &[1.0; 6], &[0.0; 6], |_| Vec::new());
        add_constraints(&mut hard, &model, &thrust_max);
        let hard_solver = hard.quadratic_solver(&pd)?;
        // soft problem: x = [Γ; e]
        let wr: [Real; 6] = core::array::from_fn(|k| config.residual_weights[k]);
        let mut soft = ThrustSocp::<N>::new(6);
        soft.wrench_equality(&model, &wr, &[0.0; 6], |k| vec![(k, -1.0)]);
        add_constraints(&mut soft, &model, &thrust_max);
        pd.extend([config.rho; 6]);
        let soft_solver = soft.quadratic_solver(&pd)?;
        let bm = b_matrix(&model);
        let wr2 = DMatrix::from_diagonal(&DVector::from_iterator(
            6,
            wr.iter().map(|x| x * x * config.rho),
        ));
        let c_soft = bm.transpose() * wr2;
        let h_hard = DMatrix::from_diagonal(&DVector::from_iterator(
            n,
            (0..n).map(|j| config.weights[j / 3]),
        ));
        let h_soft = &h_hard + &c_soft * &bm;
        let mut me = Self {
            model,
            config,
            thrust_max,
            hard: hard_solver,
            soft: soft_solver,
            b_hard: hard.rhs().to_vec(),
            b_soft: soft.rhs().to_vec(),
            h_hard,
            h_soft,
            c_soft,
            polish: !model.has_axial_floor(),
            last_good: [Vec3::zeros(); N],
        };
        let hover = me.allocate(&model.hover_wrench());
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
        let (residual, objective) =
            residual_and_objective(&self.model, &self.config.weights, &gammas, wrench);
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

    /// Clarabel's Γ (cleaned), polished when the polish certifies (module doc).
    fn refine(&self, x: &[Real], w: &[Real; 6], hard: bool) -> Option<[Vec3; N]> {
        let raw = gammas_from(&self.model, &self.thrust_max, x)?;
        if !self.polish {
            return Some(raw);
        }
        let prob = if hard {
            PolishProblem {
                model: &self.model,
                thrust_max: &self.thrust_max,
                h: self.h_hard.clone(),
                c: DVector::zeros(3 * N),
                w: Some(*w),
            }
        } else {
            PolishProblem {
                model: &self.model,
                thrust_max: &self.thrust_max,
                h: self.h_soft.clone(),
                c: &self.c_soft * DVector::from_column_slice(w),
                w: None,
            }
        };
        match prob.polish(&raw) {
            Some(g) => {
                let flat: Vec<Real> = g.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
                gammas_from(&self.model, &self.thrust_max, &flat).or(Some(raw))
            }
            None => Some(raw),
        }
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
                let x = sol.x.clone();
                match self.refine(&x, w, false) {
                    Some(g) => self.finish(g, AllocationStatus::BestEffort, its, dual, wrench),
                    None => self.safe(wrench, its),
                }
            }
            _ => self.safe(wrench, its),
        }
    }
}

/// The joint cones (1) of every quadrotor, then the thrust balls where `thrust_max` is finite.
fn add_constraints<const N: usize>(
    socp: &mut ThrustSocp<N>,
    model: &SmqtModel<N>,
    thrust_max: &[Real; N],
) {
    for i in 0..N {
        socp.joint_cone(model, i, None);
    }
    for (i, &lam) in thrust_max.iter().enumerate() {
        if lam.is_finite() {
            socp.thrust_ball(i, lam);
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
                let x = sol.x.clone();
                match self.refine(&x, &w, true) {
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
        let w = m.hover_wrench();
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
        let cf = S2qtClosedForm::new(&m, &cfg).unwrap();
        let hover = m.hover_wrench();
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
