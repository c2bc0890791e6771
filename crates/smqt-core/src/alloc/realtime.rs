//! The real-time SOCP allocator: semi-smooth Newton on the 6-variable dual of (6)-(7), with the
//! closed-form projections of [`super::cone`]. No heap, no `std`, a bounded amount of work per
//! call, a defined answer for every input.
//!
//! ## Problem
//! With $B_i = [I;\ S(r_i)]$ (so $B\Gamma = \sum_i B_i\Gamma_i$), $w = [F_d; M_d]$ and
//! $\mathcal K_i$ the joint cone of quadrotor $i$ (eq. 1), intersected with the thrust ball
//! $|\Gamma_i|\le\lambda_{\max,i}$ when `thrust_limits` is on:
//! $$\min_{\Gamma_i\in\mathcal K_i}\ \tfrac12\sum_i w_i|\Gamma_i|^2\quad\text{s.t.}\quad B\Gamma = w.$$
//!
//! ## Method: the dual has six variables whatever N is
//! With a multiplier $y\in\mathbb R^6$ for $B\Gamma = w$, the Lagrangian separates per quadrotor and
//! $\tfrac{w_i}2|\Gamma_i|^2 - y^\top B_i\Gamma_i = \tfrac{w_i}2|\Gamma_i - z_i|^2 - \tfrac{w_i}2|z_i|^2$
//! with $z_i = B_i^\top y / w_i = (y_F + y_M\times r_i)/w_i$, so the minimiser is a projection and
//! $$\Gamma_i(y) = \Pi_{\mathcal K_i}(z_i),\qquad
//! g(y) = y^\top w + \sum_i w_i\big(\tfrac12|\Gamma_i|^2 - z_i^\top\Gamma_i\big),$$
//! $$\nabla g(y) = w - B\Gamma(y),\qquad \partial^2(-g)(y) \ni H(y) = \sum_i B_i J_i B_i^\top / w_i,$$
//! $J_i$ the generalised Jacobian of the projection. $g$ is concave and $C^1$ with a strongly
//! semi-smooth gradient; maximising it is a 6-D problem: $\nabla g = 0$ *is* the wrench equality,
//! and $\Gamma(y)$ satisfies every cone and thrust bound for every $y$ (it is a projection), so any
//! iterate is a feasible command. Each iteration:
//! 1. $H$ from the cached $B_iB_i^\top/w_i$ (inside the cone) or $B_iJ_iB_i^\top/w_i$ (two 3×3
//!    products), skipped for a quadrotor in its polar cone ($J_i = 0$);
//! 2. a Levenberg-regularised Newton step $(H + \mu I)\,d = \nabla g$ with a fixed-size 6×6 Cholesky,
//!    $\mu = h\,(10^{-10} + 10^{-4}\min(1, |\nabla g|_\infty/s))$ where $h = \mathrm{tr}(BW^{-1}B^\top)/6$
//!    and $s$ the wrench scale, so $\mu\to 0$ near the solution (superlinear, in practice quadratic,
//!    local convergence) and the system stays positive definite where $H$ is singular (a quadrotor in
//!    its polar cone, or on its rim); the step length is capped at $10\max(|y|, |y_0|)$;
//! 3. an Armijo backtracking line search on $g$ (ascent: $\nabla g^\top d > 0$), with a rounding
//!    slack so that a full step is not refused because $g$ has no digits left.
//!
//! It stops when $|\nabla g|_\infty = |B\Gamma - w|_\infty \le \max(\text{tol}, 64\varepsilon s)$,
//! $s = |w|_\infty + \sum_i|\Gamma_i|(1+|r_i|)$ (the second term is the rounding floor of
//! $B\Gamma$). Why this method: the problem is tiny (3N primal, 6 dual variables), the projections
//! are closed form, and Newton needs 0–8 iterations, each a few hundred flops: an interior-point
//! method would factor a larger KKT system 10–20 times, and first-order methods (ADMM,
//! projected gradient) need hundreds of iterations for 1e-10 accuracy.
//!
//! **Least axial thrust.** A quadrotor with `min_axial_thrust` $c_i > 0$ adds the half-space
//! $p_i^\top\Gamma_i \ge c_i$ to $\mathcal K_i$; the method is unchanged, with
//! [`super::cone::project_with_jacobian_floor`] as $\Pi_{\mathcal K_i}$ (two more pieces: the floor's
//! disk and its circle). Such a quadrotor never reaches its polar cone, so rule 3 below does not
//! fire for it; rules 2 and 4 still bound an infeasible wrench.
//!
//! **Start point (warm start).** The cold start is the unconstrained optimum
//! $y_0 = (BW^{-1}B^\top)^{-1}w$ (the inverse is computed once per model): when no cone and no
//! bound is active it is the answer, with zero iterations. The last converged dual of the previous
//! tick is the warm start; the one with the smaller gradient of the two is used.
//!
//! **Rank 5** (N = 2, collinear joints; $n$ = [`crate::model::Actuation::missing_direction`]):
//! $n^\top B = 0$, so $H n = 0$ and $n^\top\nabla g = n^\top w$. If $|n^\top w|$ is within the
//! tolerance the hard problem is solved on $n^\perp$: $w$ loses its $n$-component and
//! $h\,nn^\top$ is added to $H$ (which keeps every step in $n^\perp$); otherwise the wrench is
//! infeasible (exact certificate) and the soft problem is solved directly.
//!
//! ## Infeasible wrenches: the soft problem
//! The soft problem of [`AllocatorConfig`],
//! $\min_{\Gamma_i\in\mathcal K_i}\tfrac12\sum_i w_i|\Gamma_i|^2 + \tfrac\rho2|W_r(B\Gamma-w)|^2$, is
//! written with $e = B\Gamma - w$ as a constraint; minimising $\tfrac\rho2|W_re|^2 + y^\top e$ over $e$
//! gives $e = -Dy$, $D = W_r^{-2}/\rho$, and the dual
//! $$g_\rho(y) = g(y) - \tfrac12 y^\top D y,\qquad \nabla g_\rho = w - B\Gamma(y) - Dy,\qquad
//! H_\rho = H + D \succ 0,$$
//! strongly concave, so the same Newton iteration converges from anywhere; at its optimum the
//! residual is $B\Gamma - w = -Dy$. Start point: the best (largest $g_\rho$) of the previous soft dual,
//! the last hard iterate and $y_0$.
//!
//! **Infeasibility rule** (hard → soft), checked at every hard iterate:
//! 1. rank 5 and $|n^\top w| > $ tolerance (exact);
//! 2. weak duality with thrust limits: $g(y) > \tfrac12\sum_i w_i\lambda_{\max,i}^2$, an upper bound of
//!    every feasible objective, so no feasible Γ exists (exact up to rounding; a relative margin
//!    1e-9 is added);
//! 3. Farkas: every $\Gamma_i(y) = 0$ (all $z_i$ in their polar cones) and $y^\top w > 0$: then
//!    $g(ty) = t\,y^\top w\to\infty$ (exact);
//! 4. the hard phase used its share of the budget (half of `max_iterations`, at most 15, at
//!    least 1; feasible problems need 0–8), or its line search found no ascent, or $|y|$ exceeded
//!    $10^{6}$ times its start: the dual is taken as unbounded (a wrench on the very edge of the
//!    feasible set lands here too, and its soft solution then has a residual near zero).
//!
//! Rules 1–3 fire within 0–2 iterations with thrust limits on (rule 2); without thrust limits
//! an infeasible wrench usually costs the rule-4 budget. Known limit: without thrust limits a
//! soft optimum with a quadrotor exactly at its cone apex (Γᵢ = 0, its $z_i$ on the polar
//! boundary) can make Newton zig-zag between the polar and surface pieces; about 1 % of random
//! such problems then end at the bound with status `MaxIterations` (Γ still feasible). With
//! thrust limits (the default) the random test set always converges.
//!
//! The soft phase gets the remaining iterations. Status: `Optimal` (hard converged), `BestEffort`
//! (soft converged), `MaxIterations` (soft did not converge in the budget: Γ is the last soft
//! iterate, still inside every cone and ball).
//!
//! ## Safe command and bad inputs
//! A wrench with a NaN/inf component or one beyond [`MAX_WRENCH`] (N or N·m; beyond any physical
//! command, and where $|z|^2$ could overflow) gives status `Error` and the safe command: the last
//! `Optimal`/`BestEffort` Γ, or before any, the level-hover allocation computed at construction
//! ($F = m g e_3$, $M = g\,s\times e_3$, $s=\sum_i m_i r_i$: the wrench that holds the system at
//! rest with the tool level). Its `residual` is taken against the wrench with its non-finite
//! components set to zero, so the report stays finite. A result that is not finite for any other
//! reason (not expected) is turned into the same `Error` answer. A configuration that fails
//! [`AllocatorConfig::validate`] is refused by [`RealtimeAllocator::new`] (nothing is replaced).
//!
//! `dual_bound`: $g(y)$ for `Optimal` (a lower bound on the optimal objective by weak duality),
//! $g_\rho(y)$ for `BestEffort`/`MaxIterations` (a lower bound on the *soft* objective), `None`
//! for `Error`.

use nalgebra::Cholesky;

use super::cone::{project_with_jacobian_floor, ConeRegion};
use super::{Allocate, Allocation, AllocationStatus, AllocatorConfig, AllocatorConfigError};
use crate::check;
use crate::model::Cone;
use crate::{math, Effectiveness, Mat3, Mat6, Real, SmqtModel, Vec3, Vec6, Wrench};

/// Largest accepted wrench component (N, N·m); beyond it the input is treated like a non-finite one.
pub const MAX_WRENCH: Real = 1e9;

/// Backtracking steps of one line search.
const MAX_LINE_SEARCH: u32 = 30;
/// Relative growth of |y| (over its start) taken as dual divergence.
const DIVERGENCE: Real = 1e6;
/// Largest share of the iteration budget for the hard phase (feasible problems need 0–8).
const HARD_BUDGET: u32 = 15;

/// The real-time SOCP allocator (see the module doc). Build it once per model with
/// [`RealtimeAllocator::new`]; every [`Allocate::allocate`] call warm-starts from the previous one.
#[derive(Clone, Copy, Debug)]
pub struct RealtimeAllocator<const N: usize> {
    config: AllocatorConfig<N>,
    cones: [Cone; N],
    /// attachment points $r_i$ (tool frame, m), from the model's [`Effectiveness`]
    r: [Vec3; N],
    /// $B(r)$ of the model (for the blocks $B_iJB_i^\top$)
    effectiveness: Effectiveness<N>,
    /// $1/w_i$
    inv_w: [Real; N],
    /// $\lambda_{\max,i}$ (N), or infinity without thrust limits
    radius: [Real; N],
    /// the least axial thrust $c_i$ (N; 0 = none: `SmqtModel::min_axial_thrust`)
    floor: [Real; N],
    /// $1 + |r_i|$ (rounding scale of the moment rows)
    lever: [Real; N],
    /// $B_iB_i^\top / w_i$
    bbt: [Mat6; N],
    /// rank-5 missing wrench direction
    missing: Option<Vec6>,
    /// $(BW^{-1}B^\top\ [+\,h\,nn^\top])^{-1}$
    h0_inv: Mat6,
    /// $h = \mathrm{tr}(BW^{-1}B^\top)/6$
    h_scale: Real,
    /// $D = W_r^{-2}/\rho$
    d_soft: Vec6,
    /// $\tfrac12\sum_i w_i\lambda_{\max,i}^2$ (or infinity)
    p_ub: Real,
    warm_hard: Option<Vec6>,
    warm_soft: Option<Vec6>,
    last_dual: Option<Vec6>,
    safe: [Vec3; N],
    hover: [Vec3; N],
}

/// One evaluation of the dual at y.
#[derive(Clone, Copy)]
struct Eval<const N: usize> {
    y: Vec6,
    gammas: [Vec3; N],
    jac: [Mat3; N],
    region: [ConeRegion; N],
    /// $B\Gamma$
    bg: Vec6,
    /// gradient of the (hard or soft) dual
    grad: Vec6,
    /// dual value
    g: Real,
    /// magnitude of the terms summed into g (rounding scale)
    g_mag: Real,
    /// $|\nabla|_\infty$
    gnorm: Real,
    /// $|w|_\infty + \sum_i |\Gamma_i|(1+|r_i|)$
    scale: Real,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Outcome {
    Converged,
    Budget,
    Infeasible,
}

#[inline]
fn inf_norm(v: &Vec6) -> Real {
    v.iter().fold(0.0, |m: Real, x| m.max(math::abs(*x)))
}

impl<const N: usize> RealtimeAllocator<N> {
    /// Builds the allocator for `model`: caches $B_iB_i^\top/w_i$ (from the model's
    /// [`Effectiveness`]), the cones, the thrust limits, $(BW^{-1}B^\top)^{-1}$ for the cold start,
    /// and the level-hover safe command.
    ///
    /// Errors: `config` fails [`AllocatorConfig::validate`] (the error names the setting).
    pub fn new(
        model: &SmqtModel<N>,
        config: AllocatorConfig<N>,
    ) -> Result<Self, AllocatorConfigError> {
        config.validate()?;
        let cones = *model.cones();
        let effectiveness = *model.effectiveness();
        let r = *effectiveness.points();
        let mut inv_w = [1.0; N];
        let mut radius = [Real::INFINITY; N];
        let mut lever = [1.0; N];
        let mut bbt = [Mat6::zeros(); N];
        let mut h0 = Mat6::zeros();
        let mut p_ub = 0.0;
        for i in 0..N {
            inv_w[i] = 1.0 / config.weights[i];
            lever[i] = 1.0 + r[i].norm();
            let lam = model.thrust_max()[i];
            if config.thrust_limits && check::positive(lam).is_ok() {
                radius[i] = lam;
                p_ub += 0.5 * config.weights[i] * lam * lam;
            } else {
                p_ub = Real::INFINITY;
            }
            bbt[i] = effectiveness.congruence(i, &Mat3::identity()) * inv_w[i];
            h0 += bbt[i];
        }
        let h_scale = (h0.trace() / 6.0).max(Real::MIN_POSITIVE);
        let missing = model.actuation().missing_direction;
        if let Some(n) = missing {
            h0 += n * n.transpose() * h_scale;
        }
        let h0_inv = match Cholesky::new(h0) {
            Some(c) => c.inverse(),
            None => Mat6::identity() / h_scale,
        };
        let mut d_soft = Vec6::zeros();
        for k in 0..6 {
            let wr = config.residual_weights[k];
            d_soft[k] = 1.0 / (config.rho * wr * wr);
        }
        let mut me = Self {
            config,
            cones,
            r,
            effectiveness,
            inv_w,
            radius,
            floor: model.min_axial_thrust(),
            lever,
            bbt,
            missing,
            h0_inv,
            h_scale,
            d_soft,
            p_ub,
            warm_hard: None,
            warm_soft: None,
            last_dual: None,
            safe: [Vec3::zeros(); N],
            hover: [Vec3::zeros(); N],
        };
        let a = me.allocate(&model.hover_wrench());
        if a.status != AllocationStatus::Error {
            me.hover = a.gammas;
        }
        me.safe = me.hover;
        me.reset();
        Ok(me)
    }

    /// The configuration in use.
    pub fn config(&self) -> &AllocatorConfig<N> {
        &self.config
    }

    /// The level-hover allocation (tool frame, N): the safe command before any good allocation.
    pub fn hover(&self) -> &[Vec3; N] {
        &self.hover
    }

    /// The dual $y$ of the last allocation (hard or soft, as its status says); `None` after
    /// [`Self::reset`] or an `Error`. $\Gamma_i = \Pi_{\mathcal K_i}(B_i^\top y/w_i)$.
    pub fn last_dual(&self) -> Option<Vec6> {
        self.last_dual
    }

    /// Forgets the warm start and the last good command (the safe command becomes hover again).
    pub fn reset(&mut self) {
        self.warm_hard = None;
        self.warm_soft = None;
        self.last_dual = None;
        self.safe = self.hover;
    }

    /// Evaluates the (hard, or soft with `soft`) dual at `y` for the wrench `w`.
    #[inline]
    fn eval(&self, y: &Vec6, w: &Vec6, soft: bool) -> Eval<N> {
        let yf = Vec3::new(y[0], y[1], y[2]);
        let ym = Vec3::new(y[3], y[4], y[5]);
        let mut gammas = [Vec3::zeros(); N];
        let mut jac = [Mat3::zeros(); N];
        let mut region = [ConeRegion::Inside; N];
        let mut force = Vec3::zeros();
        let mut moment = Vec3::zeros();
        let mut g = 0.0;
        let mut g_mag = 0.0;
        let mut scale = inf_norm(w);
        for i in 0..N {
            let z = (yf + ym.cross(&self.r[i])) * self.inv_w[i];
            let p = project_with_jacobian_floor(&self.cones[i], self.radius[i], self.floor[i], &z);
            let gam = p.point;
            force += gam;
            moment += self.r[i].cross(&gam);
            let wi = self.config.weights[i];
            let half = 0.5 * gam.norm_squared();
            let zg = z.dot(&gam);
            g += wi * (half - zg);
            g_mag += wi * (half + math::abs(zg));
            scale += math::sqrt(2.0 * half) * self.lever[i];
            gammas[i] = gam;
            jac[i] = p.jacobian;
            region[i] = p.region;
        }
        let bg = Vec6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z);
        let mut grad = w - bg;
        for k in 0..6 {
            g += y[k] * w[k];
            g_mag += math::abs(y[k] * w[k]);
        }
        if soft {
            let dy = self.d_soft.component_mul(y);
            grad -= dy;
            let q = 0.5 * y.dot(&dy);
            g -= q;
            g_mag += q;
            scale += inf_norm(&dy);
        }
        Eval {
            y: *y,
            gammas,
            jac,
            region,
            bg,
            grad,
            g,
            g_mag,
            gnorm: inf_norm(&grad),
            scale,
        }
    }

    #[inline]
    fn tol(&self, e: &Eval<N>) -> Real {
        self.config.tolerance.max(64.0 * Real::EPSILON * e.scale)
    }

    /// $H = \sum_i B_iJ_iB_i^\top/w_i$ (+ D when soft, + $h\,nn^\top$ at rank 5 when hard).
    #[inline]
    fn hessian(&self, e: &Eval<N>, soft: bool) -> Mat6 {
        let mut h = Mat6::zeros();
        for i in 0..N {
            match e.region[i] {
                ConeRegion::Inside => h += self.bbt[i],
                ConeRegion::Polar => {}
                _ => h += self.effectiveness.congruence(i, &e.jac[i]) * self.inv_w[i],
            }
        }
        if soft {
            for k in 0..6 {
                h[(k, k)] += self.d_soft[k];
            }
        } else if let Some(n) = self.missing {
            h += n * n.transpose() * self.h_scale;
        }
        h
    }

    /// Semi-smooth Newton from `cur`, at most `budget` iterations. Returns the last iterate, the
    /// iterations used and why it stopped.
    fn newton(
        &self,
        w: &Vec6,
        soft: bool,
        cur: &mut Eval<N>,
        budget: u32,
        y_ref: Real,
    ) -> (u32, Outcome) {
        let mut it = 0u32;
        let y_start = inf_norm(&cur.y).max(y_ref);
        loop {
            if cur.gnorm <= self.tol(cur) {
                return (it, Outcome::Converged);
            }
            if !soft && self.infeasible(cur, w, y_start) {
                return (it, Outcome::Infeasible);
            }
            if it >= budget {
                return (it, Outcome::Budget);
            }
            it += 1;
            let mut h = self.hessian(cur, soft);
            // soft: H + D is positive definite already, regularise only against rounding
            let mu = if soft {
                self.h_scale * 1e-13
            } else {
                let rel = (cur.gnorm / cur.scale.max(Real::MIN_POSITIVE)).min(1.0);
                self.h_scale * (1e-10 + 1e-4 * rel)
            };
            for k in 0..6 {
                h[(k, k)] += mu;
            }
            let mut d = match Cholesky::new(h) {
                Some(c) => c.solve(&cur.grad),
                None => cur.grad / self.h_scale,
            };
            if !math::all_finite(&d) {
                d = cur.grad / self.h_scale;
            }
            let cap = 10.0 * cur.y.norm().max(y_ref).max(Real::MIN_POSITIVE);
            let dn = d.norm();
            if dn > cap {
                d *= cap / dn;
            }
            let accepted = self.line_search(w, soft, cur, &d);
            if !accepted {
                // no ascent left at this precision
                return (
                    it,
                    if cur.gnorm <= self.tol(cur) {
                        Outcome::Converged
                    } else if soft {
                        Outcome::Budget
                    } else {
                        Outcome::Infeasible
                    },
                );
            }
        }
    }

    /// Line search along the ascent direction d for $\varphi(t) = g(y + t d)$ (concave, so
    /// $\varphi'(t) = \nabla g(y+td)^\top d$ is non-increasing). The full step is taken when it passes
    /// Armijo (with a rounding slack) or still ascends ($\varphi'(1)\ge 0$); otherwise the maximiser on
    /// [0, 1] is bracketed and found by regula falsi (Illinois) on $\varphi'$ until
    /// $|\varphi'(t)|\le 0.1\,\varphi'(0)$: a Newton step computed where the dual is almost flat (a
    /// quadrotor in its polar cone or on its rim) can overshoot by orders of magnitude, and halving
    /// would need dozens of evaluations to come back. Returns false when no ascent was found.
    fn line_search(&self, w: &Vec6, soft: bool, cur: &mut Eval<N>, d: &Vec6) -> bool {
        let slope = cur.grad.dot(d);
        if slope.is_nan() || slope <= 0.0 {
            return false;
        }
        let full = self.eval(&(cur.y + d), w, soft);
        let slack = 64.0 * Real::EPSILON * (cur.g_mag + full.g_mag);
        if !full.g.is_finite() {
            return false;
        }
        let d1 = full.grad.dot(d);
        if full.g >= cur.g + 1e-4 * slope - slack || (d1 >= 0.0 && full.g >= cur.g - slack) {
            *cur = full;
            return true;
        }
        if d1.is_nan() || d1 >= 0.0 {
            return false;
        }
        // bracket [a, b] with φ'(a) > 0 > φ'(b)
        let (mut a, mut fa, mut b, mut fb) = (0.0, slope, 1.0, d1);
        let mut side = 0i8;
        let mut best: Option<Eval<N>> = None;
        for _ in 0..MAX_LINE_SEARCH {
            let t = (a * fb - b * fa) / (fb - fa);
            let t = if t > a && t < b { t } else { 0.5 * (a + b) };
            let trial = self.eval(&(cur.y + d * t), w, soft);
            let ft = trial.grad.dot(d);
            let slack = 64.0 * Real::EPSILON * (cur.g_mag + trial.g_mag);
            let ascends = trial.g.is_finite() && trial.g >= cur.g - slack;
            if ascends && best.as_ref().is_none_or(|e| trial.g > e.g) {
                best = Some(trial);
            }
            if ascends && math::abs(ft) <= 0.1 * slope {
                break;
            }
            if !ft.is_finite() {
                break;
            }
            if ft > 0.0 {
                a = t;
                fa = ft;
                if side == 1 {
                    fb *= 0.5;
                }
                side = 1;
            } else {
                b = t;
                fb = ft;
                if side == -1 {
                    fa *= 0.5;
                }
                side = -1;
            }
            if b - a <= 1e-15 * b {
                break;
            }
        }
        match best {
            Some(e) if e.g > cur.g || e.gnorm < cur.gnorm => {
                *cur = e;
                true
            }
            _ => false,
        }
    }

    /// Rules 2–4 of the module doc that can be checked at a hard iterate.
    #[inline]
    fn infeasible(&self, e: &Eval<N>, w: &Vec6, y_start: Real) -> bool {
        if e.g > self.p_ub * (1.0 + 1e-9) + 64.0 * Real::EPSILON * e.g_mag {
            return true;
        }
        if e.region.iter().all(|r| *r == ConeRegion::Polar) && e.y.dot(w) > 0.0 {
            return true;
        }
        inf_norm(&e.y) > DIVERGENCE * y_start.max(Real::MIN_POSITIVE)
    }

    /// The allocation for a finite, in-range wrench.
    fn solve(&mut self, wrench: &Wrench) -> Allocation<N> {
        let w = wrench.to_vector();
        let max_it = self.config.max_iterations;
        let mut used = 0u32;
        // rank 5: the n-component of w cannot be produced
        let mut w_hard = w;
        let mut hard_possible = true;
        if let Some(n) = self.missing {
            let c = n.dot(&w);
            let floor = self
                .config
                .tolerance
                .max(64.0 * Real::EPSILON * inf_norm(&w));
            if math::abs(c) > floor {
                hard_possible = false;
            } else {
                w_hard = w - n * c;
            }
        }
        let y0 = self.h0_inv * w_hard;
        let y_ref = y0.norm();
        let mut last_hard: Option<Vec6> = None;
        if hard_possible {
            let mut cur = self.eval(&y0, &w_hard, false);
            if cur.gnorm > self.tol(&cur) {
                if let Some(yw) = self.warm_hard {
                    let warm = self.eval(&yw, &w_hard, false);
                    if warm.gnorm < cur.gnorm {
                        cur = warm;
                    }
                }
            }
            let hard_budget = (max_it / 2).clamp(1, HARD_BUDGET).min(max_it);
            let (it, outcome) = self.newton(&w_hard, false, &mut cur, hard_budget, y_ref);
            used += it;
            if outcome == Outcome::Converged {
                self.warm_hard = Some(cur.y);
                return self.finish(&cur, &w, AllocationStatus::Optimal, used);
            }
            if math::all_finite(&cur.y) {
                last_hard = Some(cur.y);
            }
            if outcome == Outcome::Budget && used >= max_it {
                // no budget left for the soft phase: the hard iterate is feasible
                return self.finish(&cur, &w, AllocationStatus::MaxIterations, used);
            }
        }
        // soft problem
        let mut cur = self.eval(&y0, &w, true);
        for cand in [self.warm_soft, last_hard].into_iter().flatten() {
            let e = self.eval(&cand, &w, true);
            if e.g > cur.g {
                cur = e;
            }
        }
        let budget = max_it.saturating_sub(used);
        let (it, outcome) = self.newton(&w, true, &mut cur, budget, y_ref);
        // it <= budget = max_it - used, so this never saturates (no overflow check on the path)
        used = used.saturating_add(it);
        if math::all_finite(&cur.y) {
            self.warm_soft = Some(cur.y);
        }
        let status = if outcome == Outcome::Converged {
            AllocationStatus::BestEffort
        } else {
            AllocationStatus::MaxIterations
        };
        self.finish(&cur, &w, status, used)
    }

    fn finish(
        &mut self,
        e: &Eval<N>,
        w: &Vec6,
        status: AllocationStatus,
        iterations: u32,
    ) -> Allocation<N> {
        let res = e.bg - w;
        let mut objective = 0.0;
        for i in 0..N {
            objective += 0.5 * self.config.weights[i] * e.gammas[i].norm_squared();
        }
        let finite = math::all_finite(&res)
            && objective.is_finite()
            && e.g.is_finite()
            && e.gammas.iter().all(math::all_finite);
        if !finite {
            return self.error(&Wrench::from_vector(w));
        }
        self.last_dual = Some(e.y);
        if matches!(
            status,
            AllocationStatus::Optimal | AllocationStatus::BestEffort
        ) {
            self.safe = e.gammas;
        }
        Allocation {
            gammas: e.gammas,
            status,
            residual: Wrench::from_vector(&res),
            iterations,
            objective,
            dual_bound: Some(e.g),
        }
    }

    /// The `Error` answer: the safe command, its residual against the wrench with non-finite
    /// components zeroed.
    fn error(&mut self, wrench: &Wrench) -> Allocation<N> {
        let mut w = wrench.to_vector();
        for x in w.iter_mut() {
            if !x.is_finite() {
                *x = 0.0;
            }
        }
        let gammas = self.safe;
        let mut bg = Vec6::zeros();
        let mut objective = 0.0;
        for (i, g) in gammas.iter().enumerate() {
            let m = self.r[i].cross(g);
            bg += Vec6::new(g.x, g.y, g.z, m.x, m.y, m.z);
            objective += 0.5 * self.config.weights[i] * g.norm_squared();
        }
        self.last_dual = None;
        Allocation {
            gammas,
            status: AllocationStatus::Error,
            residual: Wrench::from_vector(&(bg - w)),
            iterations: 0,
            objective,
            dual_bound: None,
        }
    }
}

impl<const N: usize> Allocate<N> for RealtimeAllocator<N> {
    fn allocate(&mut self, wrench: &Wrench) -> Allocation<N> {
        let w = wrench.to_vector();
        if !w
            .iter()
            .all(|x| x.is_finite() && math::abs(*x) <= MAX_WRENCH)
        {
            return self.error(wrench);
        }
        self.solve(wrench)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::alloc::cone::project_cone_ball;
    use crate::model::{hummingbird, Attachment, ModelParams, RigidBody};
    use nalgebra::{DMatrix, DVector};
    use proptest::prelude::*;

    /// A small deterministic generator (xorshift64*), so the random problems are reproducible.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> Real {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as Real / (1u64 << 53) as Real
        }
        fn range(&mut self, a: Real, b: Real) -> Real {
            a + (b - a) * self.next()
        }
        fn unit(&mut self) -> Vec3 {
            loop {
                let v = Vec3::new(
                    self.range(-1.0, 1.0),
                    self.range(-1.0, 1.0),
                    self.range(-1.0, 1.0),
                );
                let n = v.norm();
                if n > 0.1 && n <= 1.0 {
                    return v / n;
                }
            }
        }
    }

    /// A unit vector at angle `angle` from `axis` (random azimuth).
    fn tilt(rng: &mut Rng, axis: &Vec3, angle: Real) -> Vec3 {
        let mut perp = rng.unit().cross(axis);
        while perp.norm() < 1e-3 {
            perp = rng.unit().cross(axis);
        }
        (axis * angle.cos() + perp.normalize() * angle.sin()).normalize()
    }

    /// A random feasible problem: geometry, cones 10°–45°, thrusts strictly inside their cones
    /// (and balls) whose wrench is the target. Returns the model, config and wrench.
    fn random_problem<const N: usize>(
        rng: &mut Rng,
        limits: bool,
    ) -> (SmqtModel<N>, AllocatorConfig<N>, Wrench) {
        let mut att = [Attachment {
            r: Vec3::zeros(),
            p: Vec3::z(),
            phi: 0.5,
        }; N];
        let mut quads = [hummingbird(); N];
        let mut gam = [Vec3::zeros(); N];
        let mut weights = [1.0; N];
        for i in 0..N {
            att[i].r = Vec3::new(
                rng.range(-0.6, 0.6),
                rng.range(-0.6, 0.6),
                rng.range(-0.1, 0.1),
            );
            let ang = rng.range(0.0, 0.5);
            att[i].p = tilt(rng, &Vec3::z(), ang);
            att[i].phi = rng.range(10.0, 45.0).to_radians();
            let ang = att[i].phi * rng.range(0.0, 0.9);
            let dir = tilt(rng, &att[i].p, ang);
            gam[i] = dir * rng.range(1.0, 15.0);
            quads[i].rotor_thrust_max = gam[i].norm() * rng.range(1.05, 1.6) / 4.0;
            weights[i] = if rng.next() < 0.3 {
                rng.range(0.5, 2.0)
            } else {
                1.0
            };
        }
        let params = ModelParams {
            tool: RigidBody {
                mass: 0.5,
                inertia: Mat3::from_diagonal(&Vec3::new(0.02, 0.03, 0.04)),
            },
            quadrotors: quads,
            attachments: att,
            gravity: 9.81,
            tip: Vec3::zeros(),
        };
        let model = SmqtModel::new(params).unwrap();
        let mut wrench = Wrench::zero();
        for i in 0..N {
            wrench.force += gam[i];
            wrench.moment += att[i].r.cross(&gam[i]);
        }
        let config = AllocatorConfig {
            weights,
            thrust_limits: limits,
            ..AllocatorConfig::default()
        };
        (model, config, wrench)
    }

    fn radius<const N: usize>(m: &SmqtModel<N>, c: &AllocatorConfig<N>, i: usize) -> Real {
        if c.thrust_limits {
            m.thrust_max()[i]
        } else {
            Real::INFINITY
        }
    }

    /// B as a dense matrix, built from r_i directly.
    fn b_dense<const N: usize>(m: &SmqtModel<N>) -> DMatrix<Real> {
        let mut b = DMatrix::zeros(6, 3 * N);
        for i in 0..N {
            let r = m.r(i);
            for k in 0..3 {
                let mut e = Vec3::zeros();
                e[k] = 1.0;
                let mo = r.cross(&e);
                for row in 0..3 {
                    b[(row, 3 * i + k)] = e[row];
                    b[(3 + row, 3 * i + k)] = mo[row];
                }
            }
        }
        b
    }

    fn stack<const N: usize>(g: &[Vec3; N]) -> DVector<Real> {
        DVector::from_iterator(3 * N, g.iter().flat_map(|v| v.iter().copied()))
    }

    fn objective<const N: usize>(c: &AllocatorConfig<N>, g: &[Vec3; N]) -> Real {
        (0..N)
            .map(|i| 0.5 * c.weights[i] * g[i].norm_squared())
            .sum()
    }

    /// Feasibility of every cone and bound to `tol`.
    fn feasible<const N: usize>(
        m: &SmqtModel<N>,
        c: &AllocatorConfig<N>,
        g: &[Vec3; N],
        tol: Real,
    ) -> bool {
        (0..N).all(|i| m.cones()[i].residual(&g[i]) >= -tol && g[i].norm() <= radius(m, c, i) + tol)
    }

    /// The dual function, evaluated by the test from y alone (weak duality: ≤ the optimum of the
    /// hard problem for every y; of the soft problem with `soft`).
    fn dual_value<const N: usize>(
        m: &SmqtModel<N>,
        c: &AllocatorConfig<N>,
        w: &Wrench,
        y: &Vec6,
        soft: bool,
    ) -> Real {
        let wv = w.to_vector();
        let bt_y = b_dense(m).transpose() * DVector::from_column_slice(y.as_slice());
        let mut g = y.dot(&wv);
        for i in 0..N {
            let z = Vec3::new(bt_y[3 * i], bt_y[3 * i + 1], bt_y[3 * i + 2]) / c.weights[i];
            let p = project_cone_ball(&m.cones()[i], radius(m, c, i), &z);
            g += c.weights[i] * (0.5 * p.norm_squared() - z.dot(&p));
        }
        if soft {
            for k in 0..6 {
                g -= 0.5 * y[k] * y[k] / (c.rho * c.residual_weights[k].powi(2));
            }
        }
        g
    }

    fn soft_objective<const N: usize>(
        m: &SmqtModel<N>,
        c: &AllocatorConfig<N>,
        w: &Wrench,
        g: &[Vec3; N],
    ) -> Real {
        let r = (b_dense(m) * stack(g)) - DVector::from_column_slice(w.to_vector().as_slice());
        objective(c, g)
            + 0.5
                * c.rho
                * (0..6)
                    .map(|k| (c.residual_weights[k] * r[k]).powi(2))
                    .sum::<Real>()
    }

    /// An independent reference: ADMM on $\min \tfrac12\Gamma^\top W\Gamma$ s.t. $B\Gamma = w$
    /// (x-step: a weighted projection onto the affine set through the pseudo-inverse) and
    /// $Z\in\mathcal C$ (z-step: the cone∩ball projections), $\sigma = 1$.
    fn admm<const N: usize>(
        m: &SmqtModel<N>,
        c: &AllocatorConfig<N>,
        w: &Wrench,
        iters: usize,
    ) -> [Vec3; N] {
        let sigma = 1.0;
        let b = b_dense(m);
        let minv =
            DVector::from_iterator(3 * N, (0..3 * N).map(|k| 1.0 / (c.weights[k / 3] + sigma)));
        let bm = &b * DMatrix::from_diagonal(&minv);
        let s = (&bm * b.transpose()).pseudo_inverse(1e-12).unwrap();
        let wv = DVector::from_column_slice(w.to_vector().as_slice());
        let mut z = DVector::zeros(3 * N);
        let mut u = DVector::zeros(3 * N);
        for _ in 0..iters {
            let v = (&z - &u) * sigma;
            let lam = &s * (&bm * &v - &wv);
            let x = minv.component_mul(&(v - b.transpose() * lam));
            let xu = &x + &u;
            for i in 0..N {
                let p = project_cone_ball(
                    &m.cones()[i],
                    radius(m, c, i),
                    &Vec3::new(xu[3 * i], xu[3 * i + 1], xu[3 * i + 2]),
                );
                for k in 0..3 {
                    z[3 * i + k] = p[k];
                }
            }
            u += &x - &z;
        }
        let mut out = [Vec3::zeros(); N];
        for i in 0..N {
            out[i] = Vec3::new(z[3 * i], z[3 * i + 1], z[3 * i + 2]);
        }
        out
    }

    /// Perturbation test: random directions in the null space of B (orthonormal basis from an
    /// SVD), scaled small; any perturbation that keeps every cone and bound must not lower the
    /// objective.
    fn no_better_neighbour<const N: usize>(
        m: &SmqtModel<N>,
        c: &AllocatorConfig<N>,
        g: &[Vec3; N],
        rng: &mut Rng,
    ) -> bool {
        let b = b_dense(m);
        let svd = b.clone().svd(false, true);
        let vt = svd.v_t.unwrap();
        let full = DMatrix::from_fn(3 * N, 3 * N, |i, j| if i == j { 1.0 } else { 0.0 });
        // null-space projector I − V_r V_rᵀ over the non-zero singular values
        let smax = svd.singular_values.max();
        let mut proj = full;
        for (k, s) in svd.singular_values.iter().enumerate() {
            if *s > 1e-9 * smax {
                let v = vt.row(k).transpose();
                proj -= &v * v.transpose();
            }
        }
        let f0 = objective(c, g);
        let x0 = stack(g);
        for _ in 0..200 {
            let d = DVector::from_iterator(3 * N, (0..3 * N).map(|_| rng.range(-1.0, 1.0)));
            let d = &proj * d;
            if d.norm() < 1e-9 {
                continue;
            }
            for eps in [1e-3, 1e-5] {
                let x = &x0 + &d * (eps / d.norm());
                let mut cand = [Vec3::zeros(); N];
                for i in 0..N {
                    cand[i] = Vec3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
                }
                if feasible(m, c, &cand, 0.0) && objective(c, &cand) < f0 - 1e-9 * (1.0 + f0) {
                    return false;
                }
            }
        }
        true
    }

    /// Random feasible problems: status Optimal, cones/bounds to 1e-9, wrench to 1e-8, a zero
    /// duality gap from the test's own evaluation of the dual at the returned y, no better feasible
    /// neighbour in null(B), and (a subset) agreement with the ADMM reference.
    fn random_feasible<const N: usize>(seed: u64, count: usize, admm_every: usize) {
        let mut rng = Rng(seed);
        let mut active = 0;
        let mut inactive = 0;
        let mut max_it = 0;
        for k in 0..count {
            let limits = k % 2 == 0;
            let (m, c, w) = random_problem::<N>(&mut rng, limits);
            let mut alloc = RealtimeAllocator::new(&m, c).unwrap();
            let a = alloc.allocate(&w);
            assert_eq!(
                a.status,
                AllocationStatus::Optimal,
                "N={N} problem {k}: {a:?}"
            );
            max_it = max_it.max(a.iterations);
            assert!(feasible(&m, &c, &a.gammas, 1e-9), "N={N} problem {k}");
            let wv = DVector::from_column_slice(w.to_vector().as_slice());
            let res = b_dense(&m) * stack(&a.gammas) - wv;
            assert!(
                res.amax() <= 1e-8,
                "N={N} problem {k}: residual {}",
                res.amax()
            );
            let obj = objective(&c, &a.gammas);
            assert!((obj - a.objective).abs() <= 1e-12 * (1.0 + obj));
            let y = alloc.last_dual().unwrap();
            let g = dual_value(&m, &c, &w, &y, false);
            assert!(
                obj - g <= 1e-9 * (1.0 + obj),
                "N={N} problem {k}: gap {}",
                obj - g
            );
            assert!(g - obj <= 1e-7 * (1.0 + obj), "weak duality");
            assert!(
                no_better_neighbour(&m, &c, &a.gammas, &mut rng),
                "N={N} problem {k}"
            );
            // is any cone or ball active at the solution?
            let on = (0..N).any(|i| {
                m.cones()[i].residual(&a.gammas[i]) < 1e-7 * (1.0 + a.gammas[i].norm())
                    || a.gammas[i].norm() > radius(&m, &c, i) * (1.0 - 1e-9)
            });
            if on {
                active += 1;
            } else {
                inactive += 1;
            }
            if admm_every > 0 && k % admm_every == 0 {
                let r = admm(&m, &c, &w, 20_000);
                let ro = objective(&c, &r);
                assert!(
                    (obj - ro).abs() <= 1e-5 * (1.0 + obj),
                    "N={N} problem {k}: {obj} vs ADMM {ro}"
                );
                for (i, (ga, gr)) in a.gammas.iter().zip(r.iter()).enumerate() {
                    assert!((ga - gr).norm() <= 1e-4, "N={N} problem {k}: Γ{i}");
                }
            }
        }
        assert!(
            active > count / 10 && inactive > 0,
            "active {active}, inactive {inactive}"
        );
        assert!(max_it <= 30, "max iterations {max_it}");
    }

    #[test]
    fn random_feasible_n2() {
        random_feasible::<2>(1, 300, 30);
    }
    #[test]
    fn random_feasible_n3() {
        random_feasible::<3>(2, 300, 30);
    }
    #[test]
    fn random_feasible_n4() {
        random_feasible::<4>(3, 300, 30);
    }
    #[test]
    fn random_feasible_n6() {
        random_feasible::<6>(4, 300, 30);
    }

    /// Soft-problem checks: every constraint holds exactly, and the soft duality gap computed by
    /// the test is zero (KKT of the soft problem), and no feasible neighbour has a lower soft
    /// objective.
    fn check_soft<const N: usize>(
        m: &SmqtModel<N>,
        c: &AllocatorConfig<N>,
        w: &Wrench,
        a: &Allocation<N>,
        y: &Vec6,
    ) {
        assert_eq!(a.status, AllocationStatus::BestEffort, "{a:?}");
        assert!(feasible(m, c, &a.gammas, 1e-9));
        let fs = soft_objective(m, c, w, &a.gammas);
        let gs = dual_value(m, c, w, y, true);
        assert!(
            fs - gs <= 1e-8 * (1.0 + fs),
            "soft gap {} (f {fs}, g {gs})",
            fs - gs
        );
        assert!(gs - fs <= 1e-6 * (1.0 + fs));
        let mut rng = Rng(99);
        let f0 = fs;
        for _ in 0..300 {
            let i = (rng.next() * N as Real) as usize % N;
            let mut cand = a.gammas;
            cand[i] += rng.unit() * 1e-4;
            if feasible(m, c, &cand, 0.0) {
                assert!(soft_objective(m, c, w, &cand) >= f0 - 1e-9 * (1.0 + f0));
            }
        }
    }

    /// Random wrenches (mostly infeasible: large, any direction) on random geometry: the answer is
    /// Optimal (then the wrench holds) or BestEffort (then the soft KKT checks hold). With thrust
    /// limits never MaxIterations with the default budget; without them (unbounded soft
    /// thrusts, degenerate soft optima at a cone apex) at most 2 % of the cases hit the bound, and
    /// then Γ is still feasible. Warm starts carry over from one wrench to the next.
    fn random_wrenches<const N: usize>(seed: u64, count: usize) {
        let mut rng = Rng(seed);
        let mut soft = 0;
        let mut bound_hit = 0;
        for k in 0..count {
            let (m, c, _) = random_problem::<N>(&mut rng, k % 2 == 0);
            let mut alloc = RealtimeAllocator::new(&m, c).unwrap();
            for _ in 0..3 {
                let f = rng.unit() * rng.range(0.0, 80.0) + Vec3::z() * rng.range(0.0, 40.0);
                let w = Wrench::new(f, rng.unit() * rng.range(0.0, 10.0));
                let a = alloc.allocate(&w);
                let y = alloc.last_dual().unwrap();
                match a.status {
                    AllocationStatus::Optimal => {
                        assert!(feasible(&m, &c, &a.gammas, 1e-9));
                        assert!(a.residual.to_vector().amax() <= 1e-8);
                        let g = dual_value(&m, &c, &w, &y, false);
                        assert!(a.objective - g <= 1e-9 * (1.0 + a.objective));
                    }
                    AllocationStatus::MaxIterations => {
                        assert!(!c.thrust_limits, "{a:?}");
                        let big = a.gammas.iter().map(|g| g.norm()).fold(0.0, Real::max);
                        assert!(feasible(&m, &c, &a.gammas, 1e-9 * (1.0 + big)));
                        bound_hit += 1;
                    }
                    _ => {
                        soft += 1;
                        check_soft(&m, &c, &w, &a, &y);
                    }
                }
            }
        }
        assert!(soft > count / 2, "{soft} soft of {}", 3 * count);
        assert!(
            bound_hit * 50 <= 3 * count,
            "{bound_hit} hit the bound of {}",
            3 * count
        );
    }

    #[test]
    fn random_wrenches_n2() {
        random_wrenches::<2>(11, 150);
    }
    #[test]
    fn random_wrenches_n3() {
        random_wrenches::<3>(12, 150);
    }
    #[test]
    fn random_wrenches_n6() {
        random_wrenches::<6>(13, 150);
    }

    #[test]
    fn infeasible_s2qt_moment_about_joint_line() {
        let m = SmqtModel::new(ModelParams::s2qt_prototype()).unwrap();
        let c = AllocatorConfig::default();
        let mut alloc = RealtimeAllocator::new(&m, c).unwrap();
        let w = Wrench::new(Vec3::new(0.0, 0.0, 20.0), Vec3::new(0.5, 0.0, 0.0));
        let a = alloc.allocate(&w);
        check_soft(&m, &c, &w, &a, &alloc.last_dual().unwrap());
        assert!(a.residual.norm() > 1e-3);
    }

    #[test]
    fn infeasible_narrow_cones_and_thrust_limits() {
        let mut p = ModelParams::s3qt();
        for a in p.attachments.iter_mut() {
            a.p = Vec3::z();
            a.phi = 10f64.to_radians();
        }
        let m = SmqtModel::new(p).unwrap();
        for limits in [false, true] {
            let c = AllocatorConfig {
                thrust_limits: limits,
                ..AllocatorConfig::default()
            };
            let mut alloc = RealtimeAllocator::new(&m, c).unwrap();
            // a lateral force far beyond tan(10°) of the vertical one
            for w in [
                Wrench::new(Vec3::new(20.0, 0.0, 30.0), Vec3::zeros()),
                Wrench::new(Vec3::new(0.0, -3.0, -10.0), Vec3::new(0.0, 0.0, 2.0)),
                Wrench::new(Vec3::new(0.0, 0.0, 200.0), Vec3::zeros()),
            ] {
                if !limits && w.force.z == 200.0 {
                    continue; // feasible without limits
                }
                let a = alloc.allocate(&w);
                check_soft(&m, &c, &w, &a, &alloc.last_dual().unwrap());
            }
        }
    }

    /// The same wrench twice: the second solve starts from the stored dual and needs no
    /// iteration; a slowly varying wrench needs fewer iterations warm than cold.
    #[test]
    fn warm_start_helps() {
        // the S3QT preset with 25° cones: the level thrusts (30° from each axis) are outside the
        // cones, so cones are active throughout
        let mut p = ModelParams::s3qt();
        for a in p.attachments.iter_mut() {
            a.phi = 25f64.to_radians();
        }
        let m = SmqtModel::new(p).unwrap();
        let c = AllocatorConfig::default();
        let mut warm = RealtimeAllocator::new(&m, c).unwrap();
        let (mut it_warm, mut it_cold) = (0, 0);
        for k in 0..200 {
            let t = k as Real * 0.01;
            let w = Wrench::new(
                Vec3::new(8.0 * t.sin(), 6.0 * t.cos(), 25.0),
                Vec3::new(0.5 * t.cos(), 0.3, 0.2 * t.sin()),
            );
            let a = warm.allocate(&w);
            assert_eq!(a.status, AllocationStatus::Optimal);
            let again = warm.allocate(&w);
            assert_eq!(again.iterations, 0);
            it_warm += a.iterations;
            let mut cold = RealtimeAllocator::new(&m, c).unwrap();
            it_cold += cold.allocate(&w).iterations;
        }
        assert!(it_warm < it_cold, "warm {it_warm} cold {it_cold}");
    }

    /// A hard problem with an iteration bound of 1: status MaxIterations (or Optimal), Γ feasible.
    #[test]
    fn iteration_bound_gives_feasible_answer() {
        let mut rng = Rng(7);
        let mut hit = 0;
        for k in 0..100 {
            let (m, mut c, w) = random_problem::<4>(&mut rng, k % 2 == 0);
            c.max_iterations = 1;
            let mut alloc = RealtimeAllocator::new(&m, c).unwrap();
            let a = alloc.allocate(&w);
            assert!(feasible(&m, &c, &a.gammas, 1e-9));
            if a.status == AllocationStatus::MaxIterations {
                hit += 1;
            } else {
                assert_eq!(a.status, AllocationStatus::Optimal);
            }
            assert!(a.iterations <= 1);
        }
        assert!(hit > 0);
    }

    #[test]
    fn error_gives_hover_then_last_good() {
        let m = SmqtModel::new(ModelParams::s3qt()).unwrap();
        let mut alloc = RealtimeAllocator::new(&m, AllocatorConfig::default()).unwrap();
        let bad = Wrench::new(Vec3::new(Real::NAN, 0.0, 1.0), Vec3::zeros());
        let a = alloc.allocate(&bad);
        assert_eq!(a.status, AllocationStatus::Error);
        assert_eq!(&a.gammas, alloc.hover());
        // the hover allocation holds the system at rest, tool level
        let hw = m.wrench_of(alloc.hover());
        assert!((hw.force - Vec3::z() * m.mass_total() * 9.81).norm() < 1e-8);
        let good = Wrench::new(Vec3::new(1.0, 2.0, 30.0), Vec3::new(0.1, 0.0, 0.0));
        let g = alloc.allocate(&good);
        assert_eq!(g.status, AllocationStatus::Optimal);
        let e = alloc.allocate(&Wrench::new(
            Vec3::zeros(),
            Vec3::new(0.0, Real::INFINITY, 0.0),
        ));
        assert_eq!(e.status, AllocationStatus::Error);
        assert_eq!(e.gammas, g.gammas);
        assert!(e.residual.is_finite());
    }

    fn wild() -> impl Strategy<Value = Real> {
        prop_oneof![
            Just(Real::NAN),
            Just(Real::INFINITY),
            Just(Real::NEG_INFINITY),
            Just(0.0),
            Just(-0.0),
            Just(1e300),
            Just(-1e300),
            Just(1e9),
            Just(-1e9),
            Just(Real::MIN_POSITIVE),
            -1e6..1e6f64,
            -50.0..50.0f64,
        ]
    }

    fn all_finite_alloc<const N: usize>(a: &Allocation<N>) -> bool {
        a.gammas.iter().all(|g| g.iter().all(|x| x.is_finite()))
            && a.residual.is_finite()
            && a.objective.is_finite()
            && a.dual_bound.is_none_or(|d| d.is_finite())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]

        /// No panic, no NaN, every cone and bound satisfied, for any input (NaN, inf, zero,
        /// huge), on N = 2 and N = 3, in sequence (warm starts from whatever came before).
        #[test]
        fn never_nan_never_panics(ws in proptest::collection::vec(proptest::array::uniform6(wild()), 1..5),
                                  limits in proptest::bool::ANY) {
            let c2 = AllocatorConfig { thrust_limits: limits, ..AllocatorConfig::default() };
            let c3 = AllocatorConfig { thrust_limits: limits, ..AllocatorConfig::default() };
            let m2 = SmqtModel::new(ModelParams::s2qt_prototype()).unwrap();
            let m3 = SmqtModel::new(ModelParams::s3qt()).unwrap();
            let mut a2 = RealtimeAllocator::new(&m2, c2).unwrap();
            let mut a3 = RealtimeAllocator::new(&m3, c3).unwrap();
            for v in ws {
                let w = Wrench::from_vector(&Vec6::from_column_slice(&v));
                let r2 = a2.allocate(&w);
                let r3 = a3.allocate(&w);
                prop_assert!(all_finite_alloc(&r2), "{r2:?}");
                prop_assert!(all_finite_alloc(&r3), "{r3:?}");
                // to 1e-9 relative to the thrust (inputs reach 1e9 N)
                let scale = |g: &[Vec3]| 1.0 + g.iter().map(|v| v.norm()).fold(0.0, Real::max);
                prop_assert!(feasible(&m2, &c2, &r2.gammas, 1e-9 * scale(&r2.gammas)));
                prop_assert!(feasible(&m3, &c3, &r3.gammas, 1e-9 * scale(&r3.gammas)));
                if !w.is_finite() {
                    prop_assert_eq!(r2.status, AllocationStatus::Error);
                    prop_assert_eq!(r3.status, AllocationStatus::Error);
                }
                prop_assert!(r2.iterations <= c2.max_iterations);
            }
        }
    }
}
