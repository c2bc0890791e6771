//! The S2QT closed-form allocation, eqs. (14)-(16), generalised to any two-quadrotor geometry.
//!
//! ## The problem
//! For two quadrotors, (6)-(7) reads
//! $$\min\ \tfrac12(w_1|\Gamma_1|^2 + w_2|\Gamma_2|^2)\quad\text{s.t.}\quad \Gamma_1+\Gamma_2 = F,\quad
//! r_1\times\Gamma_1 + r_2\times\Gamma_2 = M,\quad \Gamma_i\in\mathcal K_i\ (\text{eq. 1}),\quad
//! |\Gamma_i|\le\lambda_{\max,i}\ (\text{optional}).$$
//!
//! ## Reduction to one unknown (the paper's ζ)
//! Let $\ell = r_2 - r_1$ (the joint line), $u = \ell/|\ell|$, $c = (r_1+r_2)/2$ and
//! $M' = M - c\times F$ (the moment about $c$). Every solution of the equalities is
//! $$\Gamma_1 = \tfrac12F + \delta_\perp + \zeta u,\qquad \Gamma_2 = \tfrac12F - \delta_\perp - \zeta u,\qquad
//! \delta_\perp = \frac{\ell\times M'}{|\ell|^2},$$
//! because the moment about $c$ of this pair is $-\ell\times(\delta_\perp+\zeta u) = M'$ exactly when
//! $u^\top M' = 0$: **the moment about the joint line must vanish** (Prop. 1: it is the one wrench
//! direction two quadrotors cannot produce). With $x_i = u^\top\Gamma_i$ (the along-line components,
//! $x_1 + x_2 = f := u^\top F$) and $a_i = \Gamma_i - x_i u$ fixed, the objective is
//! $\tfrac12(w_1x_1^2 + w_2x_2^2) + \text{const}$ (for $w_1 = w_2$: const $+ \zeta^2$, $\zeta = x_1 - f/2$).
//!
//! ## The cone intervals
//! Each cone is convex, so the line $\{a_i + x u\}$ meets it in an interval $J_i$ of $x$, the roots of
//! $$q_i(x) = (p_i^\top a_i + \alpha_i x)^2 - \cos^2\phi_i(|a_i|^2 + x^2) \ge 0,\quad p_i^\top\Gamma_i\ge0,
//! \qquad\alpha_i = p_i^\top u.$$
//! For $p_i\perp u$ (the paper's geometry (9), $u = e_1$, $p_i = e_3$) this is exactly (15):
//! $x_i^2 \le \tan^2\phi_i\,\Gamma_{iz}^2 - \Gamma_{iy}^2 = c_i^2$, $J_i = [-c_i, c_i]$. In general
//! $c_i^2 := \max_x q_i(x)/\cos^2\phi_i$ for a direction $u$ outside the double cone; a direction inside it
//! gives a half-line. A thrust bound intersects $J_i$ with $|x|\le\sqrt{\lambda_{\max,i}^2 - |a_i|^2}$.
//! The optimum is then
//! $$x_1^\star = \mathrm{clamp}\Big(\tfrac{w_2 f}{w_1+w_2},\ \big[\max(\underline J_1, f - \overline J_2),\
//! \min(\overline J_1, f - \underline J_2)\big]\Big),\qquad x_2^\star = f - x_1^\star,$$
//! which for equal weights and $J_i = [-c_i, c_i]$ is (16): ζ = 0 while $|f|/2 \le \min(c_1,c_2)$, otherwise
//! ζ is pushed to the end of the narrower interval. The range is empty exactly when
//! $f\notin[\underline J_1+\underline J_2,\ \overline J_1+\overline J_2]$, for (15) $|F_{dx}| > c_1+c_2$.
//! Because the feasible set of the SOCP restricted to the line *is* this interval and the objective is a
//! convex quadratic in $x_1$, the result is the exact SOCP optimum, not an approximation.
//!
//! ## Near-singular cases
//! - $\phi_i = \pi/2$ ($\cos\phi_i < 10^{-12}$): the cone is the half-space $p_i^\top\Gamma_i\ge0$, a
//!   linear condition on $x$.
//! - $u$ on the cone surface ($|\alpha_i^2 - \cos^2\phi_i| \le 10^{-12}$): $q_i$ is treated as linear
//!   (its quadratic term is dropped; the error in the interval end is of that relative size).
//! - Rounding at a tangency: an interval whose ends cross by less than $10^{-12}$ (relative) is a point.
//!
//! No heap, no std, no panics; non-finite input is an error.

use super::cone::project_cone;
use super::{
    residual_and_objective, Allocate, Allocation, AllocationStatus, AllocatorConfig,
    AllocatorConfigError,
};
use crate::model::Cone;
use crate::{math, Real, SmqtModel, Vec3, Wrench};

/// Why the S2QT closed form has no solution for a wrench (tool frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClosedFormError {
    /// A component of the wrench is NaN or infinite.
    NonFinite,
    /// The moment about the joint line, $u^\top(M - c\times F)$ (N·m), is not zero (beyond `tolerance`):
    /// no thrusts of two quadrotors produce it (Prop. 1).
    MomentAboutJointLine {
        /// $u^\top(M - c\times F)$ (N·m)
        moment: Real,
        /// the tolerance it was compared with (N·m)
        tolerance: Real,
    },
    /// The line of solutions misses cone `i`: $c_i^2 < 0$ in (15) (e.g. a sideways component
    /// $|\Gamma_{iy}| > \tan\phi_i\,\Gamma_{iz}$).
    EmptyConeInterval {
        /// quadrotor index (0-based)
        i: usize,
        /// $c_i^2$ (N²), negative
        c_squared: Real,
    },
    /// The line of solutions meets only the opposite nappe of cone `i` ($p_i^\top\Gamma_i < 0$, e.g.
    /// an upward thrust demanded of a hovering quadrotor).
    OppositeNappe {
        /// quadrotor index (0-based)
        i: usize,
    },
    /// Quadrotor `i` would need more than its thrust bound even at the smallest in-cone thrust on the line.
    ThrustLimit {
        /// quadrotor index (0-based)
        i: usize,
        /// smallest $|\Gamma_i|$ inside the cone on the line of solutions (N)
        min_thrust: Real,
        /// $\lambda_{\max,i}$ (N)
        thrust_max: Real,
    },
    /// The along-line force $f = u^\top F$ is out of the reach of the two intervals:
    /// $f\notin[\underline J_1 + \underline J_2,\ \overline J_1 + \overline J_2]$; for the paper's
    /// geometry $|F_{dx}| > c_1 + c_2$ with `max` $= c_1 + c_2 = -$`min`.
    AlongLineOutOfReach {
        /// $f = u^\top F$ (N)
        f_along: Real,
        /// $\underline J_1 + \underline J_2$ (N)
        min: Real,
        /// $\overline J_1 + \overline J_2$ (N)
        max: Real,
    },
}

impl core::fmt::Display for ClosedFormError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ClosedFormError::NonFinite => write!(f, "wrench is not finite"),
            ClosedFormError::MomentAboutJointLine { moment, tolerance } => write!(
                f,
                "moment about the joint line is {moment} N·m (tolerance {tolerance}); two quadrotors cannot produce it"
            ),
            ClosedFormError::EmptyConeInterval { i, c_squared } => write!(
                f,
                "quadrotor {i}: c_i^2 = {c_squared} N^2 < 0, the solution line misses its cone"
            ),
            ClosedFormError::OppositeNappe { i } => write!(
                f,
                "quadrotor {i}: the solution line meets only the opposite nappe of its cone (p^T Gamma < 0)"
            ),
            ClosedFormError::ThrustLimit {
                i,
                min_thrust,
                thrust_max,
            } => write!(
                f,
                "quadrotor {i}: needs at least {min_thrust} N inside its cone, limit {thrust_max} N"
            ),
            ClosedFormError::AlongLineOutOfReach { f_along, min, max } => write!(
                f,
                "along-line force {f_along} N outside the reachable [{min}, {max}] N (|F_dx| > c_1 + c_2)"
            ),
        }
    }
}

impl core::error::Error for ClosedFormError {}

/// An interval of the along-line coordinate $x$ (N); ends may be infinite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineInterval {
    /// lower end (N), possibly −∞
    pub lo: Real,
    /// upper end (N), possibly +∞
    pub hi: Real,
}

/// A closed-form solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosedFormSolution {
    /// $\Gamma_1, \Gamma_2$ (tool frame, N).
    pub gammas: [Vec3; 2],
    /// The paper's ζ: $x_1 - f/2$ (N), i.e. $\Gamma_{1x} - F_{dx}/2$ for geometry (9).
    pub zeta: Real,
    /// $J_i$: the along-line interval of $x_i = u^\top\Gamma_i$ allowed by cone $i$ (and its thrust bound).
    pub intervals: [LineInterval; 2],
}

/// What the solution line looks like for one wrench (shared by the solver and the fallback).
#[derive(Clone, Copy, Debug)]
struct LineSetup {
    /// $a_i$ = the part of $\Gamma_i$ normal to the joint line
    a: [Vec3; 2],
    /// $f = u^\top F$
    f: Real,
    /// moment about the joint line and its tolerance
    line_moment: Real,
    moment_tol: Real,
}

/// Whether the closed form can serve `model` (any N, so that a scenario is refused before it is
/// built): it cannot keep a least axial thrust (`QuadrotorParams::min_axial_thrust`).
pub fn serves<const N: usize>(model: &SmqtModel<N>) -> Result<(), AllocatorConfigError> {
    match model.min_axial_thrust().iter().position(|c| *c > 0.0) {
        Some(index) => Err(AllocatorConfigError::AxialFloorUnsupported { index }),
        None => Ok(()),
    }
}

/// The S2QT closed form with its geometry precomputed once per model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct S2qtClosedForm {
    /// midpoint $c$ of the joints (tool frame, m)
    c: Vec3,
    /// $\ell = r_2 - r_1$ (m)
    ell: Vec3,
    /// $|\ell|^2$ (m²)
    ell_sq: Real,
    /// $u = \ell/|\ell|$
    u: Vec3,
    cones: [Cone; 2],
    weights: [Real; 2],
    /// $\lambda_{\max,i}$ (N), or +∞ when thrust bounds are off
    thrust_max: [Real; 2],
}

/// Relative tolerance of the near-singular switches (see the module doc).
const EPS: Real = 1e-12;

impl S2qtClosedForm {
    /// Precomputes the joint line of `model` with `config`'s weights $w_i$ and thrust-limit switch
    /// (`thrust_limits` enforces $|\Gamma_i|\le\lambda_{\max,i}$; the soft-problem settings and the
    /// iteration bound are not used by a closed form).
    ///
    /// Errors: `config` fails [`AllocatorConfig::validate`] (the error names the setting).
    pub fn new(
        model: &SmqtModel<2>,
        config: &AllocatorConfig<2>,
    ) -> Result<Self, AllocatorConfigError> {
        config.validate()?;
        serves(model)?;
        Ok(Self::with_weights(
            model,
            config.weights,
            config.thrust_limits,
        ))
    }

    /// [`Self::new`] for weights already known to be finite and > 0.
    fn with_weights(model: &SmqtModel<2>, weights: [Real; 2], thrust_limits: bool) -> Self {
        let r1 = model.r(0);
        let r2 = model.r(1);
        let ell = r2 - r1;
        let ell_sq = ell.norm_squared();
        // validated models have |ℓ| ≥ 1e-6 m (coincident attachments are rejected)
        let u = ell / math::sqrt(ell_sq);
        let tm = model.thrust_max();
        Self {
            c: (r1 + r2) * 0.5,
            ell,
            ell_sq,
            u,
            cones: *model.cones(),
            weights,
            thrust_max: if thrust_limits {
                [tm[0], tm[1]]
            } else {
                [Real::INFINITY; 2]
            },
        }
    }

    /// The paper's closed form: unit weights, no thrust bounds.
    pub fn paper(model: &SmqtModel<2>) -> Self {
        Self::with_weights(model, [1.0, 1.0], false)
    }

    /// Unit direction $u$ of the joint line (tool frame).
    pub fn joint_line_direction(&self) -> Vec3 {
        self.u
    }

    fn setup(&self, wrench: &Wrench) -> LineSetup {
        let force = wrench.force;
        let m_c = wrench.moment - self.c.cross(&force);
        let delta = self.ell.cross(&m_c) / self.ell_sq;
        let f = self.u.dot(&force);
        let f_perp = force - self.u * f;
        let line_moment = self.u.dot(&m_c);
        let moment_tol = 1e-9 * (1.0 + m_c.norm() + math::sqrt(self.ell_sq) * force.norm());
        LineSetup {
            a: [f_perp * 0.5 + delta, f_perp * 0.5 - delta],
            f,
            line_moment,
            moment_tol,
        }
    }

    /// $J_i$ from the cone alone: the interval of $x$ with $a + x u$ in cone `i`.
    fn cone_interval(&self, i: usize, a: &Vec3) -> Result<LineInterval, ClosedFormError> {
        let cone = &self.cones[i];
        let alpha = cone.axis.dot(&self.u);
        let beta = cone.axis.dot(a);
        let k = cone.cos * cone.cos;
        let a_sq = a.norm_squared();
        let scale = 1.0 + math::sqrt(a_sq);
        // the half-space case φ = π/2: β + α x ≥ 0
        if cone.cos < EPS {
            return half_line(i, alpha, beta, 0.0, scale);
        }
        let qa = alpha * alpha - k;
        let qb = alpha * beta;
        let qc = beta * beta - k * a_sq;
        if math::abs(qa) <= EPS {
            // u on the cone surface: with y = β + α x (the axial component), q = 2βy − β² − k|a|²
            // must be ≥ 0 and y ≥ 0 (see the module doc).
            let need = beta * beta + k * a_sq;
            if beta > 0.0 {
                return half_line(i, alpha, beta, need / (2.0 * beta), scale);
            }
            if need <= EPS * scale * scale {
                return half_line(i, alpha, beta, 0.0, scale);
            }
            return Err(ClosedFormError::OppositeNappe { i });
        }
        let disc = qb * qb - qa * qc;
        if qa < 0.0 {
            let c_squared = disc / (-qa * k);
            if disc < 0.0 {
                if c_squared >= -EPS * scale * scale {
                    // a tangency lost to rounding: the single point
                    let x = -qb / qa;
                    return check_nappe(i, alpha, beta, LineInterval { lo: x, hi: x }, scale);
                }
                return Err(ClosedFormError::EmptyConeInterval { i, c_squared });
            }
            let (lo, hi) = roots(qa, qb, qc, disc);
            check_nappe(i, alpha, beta, LineInterval { lo, hi }, scale)
        } else {
            // u inside the double cone: q ≥ 0 outside the roots; keep the ray in the positive nappe.
            let (lo, hi) = roots(qa, qb, qc, disc.max(0.0));
            if alpha > 0.0 {
                Ok(LineInterval {
                    lo: hi,
                    hi: Real::INFINITY,
                })
            } else {
                Ok(LineInterval {
                    lo: Real::NEG_INFINITY,
                    hi: lo,
                })
            }
        }
    }

    /// $J_i$ including the thrust bound.
    fn interval(&self, i: usize, a: &Vec3) -> Result<LineInterval, ClosedFormError> {
        let j = self.cone_interval(i, a)?;
        let lam = self.thrust_max[i];
        if lam.is_finite() {
            let a_sq = a.norm_squared();
            let x_min = clamp(0.0, j.lo, j.hi);
            let min_thrust = math::sqrt(a_sq + x_min * x_min);
            let room = lam * lam - a_sq;
            if room < 0.0 {
                return Err(ClosedFormError::ThrustLimit {
                    i,
                    min_thrust,
                    thrust_max: lam,
                });
            }
            let b = math::sqrt(room);
            let lo = j.lo.max(-b);
            let hi = j.hi.min(b);
            if lo > hi {
                return Err(ClosedFormError::ThrustLimit {
                    i,
                    min_thrust,
                    thrust_max: lam,
                });
            }
            return Ok(LineInterval { lo, hi });
        }
        Ok(j)
    }

    /// Solves (14)-(16) (generalised, see the module doc) for a tool-frame wrench $[F_d; M_d]$.
    pub fn solve(&self, wrench: &Wrench) -> Result<ClosedFormSolution, ClosedFormError> {
        if !wrench.is_finite() {
            return Err(ClosedFormError::NonFinite);
        }
        let s = self.setup(wrench);
        if math::abs(s.line_moment) > s.moment_tol {
            return Err(ClosedFormError::MomentAboutJointLine {
                moment: s.line_moment,
                tolerance: s.moment_tol,
            });
        }
        let j1 = self.interval(0, &s.a[0])?;
        let j2 = self.interval(1, &s.a[1])?;
        let f = s.f;
        let mut lo = j1.lo.max(f - j2.hi);
        let mut hi = j1.hi.min(f - j2.lo);
        if lo > hi {
            let tol = EPS * (1.0 + math::abs(f) + s.a[0].norm() + s.a[1].norm());
            if lo - hi > tol {
                return Err(ClosedFormError::AlongLineOutOfReach {
                    f_along: f,
                    min: j1.lo + j2.lo,
                    max: j1.hi + j2.hi,
                });
            }
            let mid = 0.5 * (lo + hi);
            lo = mid;
            hi = mid;
        }
        let [w1, w2] = self.weights;
        let x1 = clamp(w2 * f / (w1 + w2), lo, hi);
        let x2 = f - x1;
        Ok(ClosedFormSolution {
            gammas: [s.a[0] + self.u * x1, s.a[1] + self.u * x2],
            zeta: x1 - 0.5 * f,
            intervals: [j1, j2],
        })
    }

    /// The documented fallback when [`Self::solve`] fails: thrusts that satisfy both cones (and thrust
    /// bounds) exactly, close to the wrench.
    ///
    /// 1. The moment about the joint line is dropped (no thrusts produce it).
    /// 2. Along the line, $x_i$ is chosen in $J_i$: the optimum when $f$ is reachable, otherwise both
    ///    $x_i$ at the end of $J_i$ towards $f$ (the largest along-line force the cones allow).
    /// 3. A quadrotor whose cone the line misses has its $\Gamma_i$ projected onto its cone (nearest point).
    /// 4. A thrust above its bound is scaled down to the bound (the cone is a cone, so this stays in it).
    ///
    /// This is a heuristic (the exact minimiser of the soft problem of
    /// [`AllocatorConfig`] is what the SOCP allocators return); its residual is reported by the allocator.
    pub fn fallback(&self, wrench: &Wrench) -> [Vec3; 2] {
        let s = self.setup(wrench);
        let full = LineInterval {
            lo: Real::NEG_INFINITY,
            hi: Real::INFINITY,
        };
        let mut ok = [true; 2];
        let mut j = [full; 2];
        for i in 0..2 {
            match self.cone_interval(i, &s.a[i]) {
                Ok(iv) => j[i] = iv,
                Err(_) => ok[i] = false,
            }
        }
        let f = s.f;
        let lo = j[0].lo.max(f - j[1].hi);
        let hi = j[0].hi.min(f - j[1].lo);
        let (x1, x2) = if lo <= hi {
            let [w1, w2] = self.weights;
            let x1 = clamp(w2 * f / (w1 + w2), lo, hi);
            (x1, f - x1)
        } else if f > j[0].hi + j[1].hi {
            (j[0].hi, j[1].hi)
        } else {
            (j[0].lo, j[1].lo)
        };
        let mut g = [s.a[0] + self.u * x1, s.a[1] + self.u * x2];
        for i in 0..2 {
            if !ok[i] {
                g[i] = project_cone(&self.cones[i], &g[i]);
            }
            let n = g[i].norm();
            if n > self.thrust_max[i] {
                g[i] *= self.thrust_max[i] / n;
            }
        }
        g
    }
}

/// `x` clamped to `[lo, hi]` without `f64::clamp`'s panics (on `lo > hi` or NaN; NaN passes through).
fn clamp(x: Real, lo: Real, hi: Real) -> Real {
    if x > hi {
        hi
    } else if x < lo {
        lo
    } else {
        x
    }
}

/// The ray $\{x : \beta + \alpha x \ge y_0\}$ ($y_0 \ge 0$); for α = 0 the whole line or nothing.
fn half_line(
    i: usize,
    alpha: Real,
    beta: Real,
    y0: Real,
    scale: Real,
) -> Result<LineInterval, ClosedFormError> {
    if math::abs(alpha) <= EPS {
        return if beta >= y0 - EPS * scale {
            Ok(LineInterval {
                lo: Real::NEG_INFINITY,
                hi: Real::INFINITY,
            })
        } else {
            Err(ClosedFormError::OppositeNappe { i })
        };
    }
    let x0 = (y0 - beta) / alpha;
    if alpha > 0.0 {
        Ok(LineInterval {
            lo: x0,
            hi: Real::INFINITY,
        })
    } else {
        Ok(LineInterval {
            lo: Real::NEG_INFINITY,
            hi: x0,
        })
    }
}

/// Rejects an interval of the double cone that lies in the negative nappe ($p^\top\Gamma < 0$).
fn check_nappe(
    i: usize,
    alpha: Real,
    beta: Real,
    iv: LineInterval,
    scale: Real,
) -> Result<LineInterval, ClosedFormError> {
    let mid = 0.5 * (iv.lo + iv.hi);
    if beta + alpha * mid < -EPS * scale {
        Err(ClosedFormError::OppositeNappe { i })
    } else {
        Ok(iv)
    }
}

/// Ordered roots of $A x^2 + 2Bx + C$ with $D = B^2 - AC \ge 0$ (cancellation-free form).
fn roots(qa: Real, qb: Real, qc: Real, disc: Real) -> (Real, Real) {
    let sq = math::sqrt(disc);
    let t = -(qb + if qb >= 0.0 { sq } else { -sq });
    let (x1, x2) = if t != 0.0 {
        (t / qa, qc / t)
    } else {
        (-qb / qa, -qb / qa)
    };
    if x1 <= x2 {
        (x1, x2)
    } else {
        (x2, x1)
    }
}

/// The closed form as an [`Allocate<2>`] allocator.
///
/// - Solvable wrench: status [`AllocationStatus::Optimal`] (the exact SOCP optimum, see the module doc).
/// - No solution: status [`AllocationStatus::BestEffort`] with [`S2qtClosedForm::fallback`]
///   (cones and bounds hold; residual reported); [`Self::last_error`] says why.
/// - Non-finite wrench (or a non-finite result, e.g. from overflow with huge inputs): status
///   [`AllocationStatus::Error`] with the safe command — the last good allocation, or the level-hover
///   allocation before there was one.
#[derive(Clone, Copy, Debug)]
pub struct ClosedFormAllocator {
    model: SmqtModel<2>,
    solver: S2qtClosedForm,
    weights: [Real; 2],
    last_good: [Vec3; 2],
    last_error: Option<ClosedFormError>,
}

impl ClosedFormAllocator {
    /// An allocator for `model` with `config`'s weights and thrust-limit switch (the soft-problem
    /// settings and iteration bounds are not used by a closed form).
    ///
    /// Errors: `config` fails [`AllocatorConfig::validate`] (the error names the setting).
    pub fn new(
        model: SmqtModel<2>,
        config: &AllocatorConfig<2>,
    ) -> Result<Self, AllocatorConfigError> {
        let solver = S2qtClosedForm::new(&model, config)?;
        let hover = model.hover_wrench();
        let last_good = match solver.solve(&hover) {
            Ok(s) => s.gammas,
            Err(_) => solver.fallback(&hover),
        };
        Ok(Self {
            model,
            solver,
            weights: config.weights,
            last_good,
            last_error: None,
        })
    }

    /// The closed-form solver inside.
    pub fn solver(&self) -> &S2qtClosedForm {
        &self.solver
    }

    /// Why the last call did not give an exact solution (`None` after an exact one).
    pub fn last_error(&self) -> Option<ClosedFormError> {
        self.last_error
    }

    fn finish(
        &mut self,
        gammas: [Vec3; 2],
        status: AllocationStatus,
        wrench: &Wrench,
    ) -> Allocation<2> {
        let (residual, objective) =
            residual_and_objective(&self.model, &self.weights, &gammas, wrench);
        Allocation {
            gammas,
            status,
            residual,
            iterations: 0,
            objective,
            dual_bound: None,
        }
    }

    fn safe(&mut self, wrench: &Wrench) -> Allocation<2> {
        let g = self.last_good;
        let mut a = self.finish(g, AllocationStatus::Error, wrench);
        if !a.residual.is_finite() {
            a.residual = Wrench::zero();
        }
        a
    }
}

impl Allocate<2> for ClosedFormAllocator {
    fn allocate(&mut self, wrench: &Wrench) -> Allocation<2> {
        if !wrench.is_finite() {
            self.last_error = Some(ClosedFormError::NonFinite);
            return self.safe(wrench);
        }
        let (gammas, status) = match self.solver.solve(wrench) {
            Ok(s) => {
                self.last_error = None;
                (s.gammas, AllocationStatus::Optimal)
            }
            Err(e) => {
                self.last_error = Some(e);
                (self.solver.fallback(wrench), AllocationStatus::BestEffort)
            }
        };
        if !(math::all_finite(&gammas[0]) && math::all_finite(&gammas[1])) {
            return self.safe(wrench);
        }
        let a = self.finish(gammas, status, wrench);
        if !(a.residual.is_finite() && a.objective.is_finite()) {
            return self.safe(wrench);
        }
        self.last_good = gammas;
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ModelParams;

    fn ideal() -> SmqtModel<2> {
        SmqtModel::new(ModelParams::<2>::s2qt_ideal()).unwrap()
    }

    /// A least axial thrust is refused by name (the closed form would silently drop it).
    #[test]
    fn a_least_axial_thrust_is_refused() {
        let mut p = ModelParams::<2>::s2qt_ideal();
        p.quadrotors[1].min_axial_thrust = 1.0;
        let m = SmqtModel::new(p).unwrap();
        let e = ClosedFormAllocator::new(m, &AllocatorConfig::default()).unwrap_err();
        assert_eq!(e, AllocatorConfigError::AxialFloorUnsupported { index: 1 });
        assert!(
            e.to_string().contains("quadrotors[1].min_axial_thrust"),
            "{e}"
        );
        assert!(ClosedFormAllocator::new(ideal(), &AllocatorConfig::default()).is_ok());
    }

    /// Eq. (16) written out literally for geometry (9), as the paper prints it.
    fn paper_16(f: &Wrench, rbar: Real, phi: Real) -> Option<[Vec3; 2]> {
        let (fx, fy, fz) = (f.force.x, f.force.y, f.force.z);
        let (my, mz) = (f.moment.y, f.moment.z);
        let g1y = 0.5 * (fy - mz / rbar);
        let g1z = 0.5 * (fz + my / rbar);
        let g2y = 0.5 * (fy + mz / rbar);
        let g2z = 0.5 * (fz - my / rbar);
        let t2 = phi.tan().powi(2);
        let c1s = t2 * g1z * g1z - g1y * g1y;
        let c2s = t2 * g2z * g2z - g2y * g2y;
        if c1s < 0.0 || c2s < 0.0 || g1z < 0.0 || g2z < 0.0 {
            return None;
        }
        let (c1, c2) = (c1s.sqrt(), c2s.sqrt());
        if fx.abs() > c1 + c2 {
            return None;
        }
        let zeta = if 0.5 * fx.abs() <= c1.min(c2) {
            0.0
        } else if c1 >= c2 {
            // the paper prints ½F − c₂ for F > 0; by symmetry −½F − c₂ ... sign(F)(½|F| − c₂)
            fx.signum() * (0.5 * fx.abs() - c2)
        } else {
            -fx.signum() * (0.5 * fx.abs() - c1)
        };
        Some([
            Vec3::new(0.5 * fx + zeta, g1y, g1z),
            Vec3::new(0.5 * fx - zeta, g2y, g2z),
        ])
    }

    #[test]
    fn matches_printed_eq16_on_geometry_9() {
        let m = ideal();
        let cf = S2qtClosedForm::paper(&m);
        let phi = 32f64.to_radians();
        let mut n_ok = 0;
        let mut n_active = 0;
        for k in 0..2000 {
            let t = k as Real * 0.37;
            let w = Wrench::new(
                Vec3::new(
                    12.0 * (t * 1.3).sin(),
                    3.0 * (t * 0.7).cos(),
                    15.0 + 5.0 * t.sin(),
                ),
                Vec3::new(0.0, 2.0 * (t * 2.1).sin(), 2.0 * (t * 1.7).cos()),
            );
            let a = paper_16(&w, 0.35, phi);
            let b = cf.solve(&w);
            match (a, b) {
                (Some(g), Ok(s)) => {
                    n_ok += 1;
                    if s.zeta.abs() > 1e-9 {
                        n_active += 1;
                    }
                    for i in 0..2 {
                        assert!(
                            (g[i] - s.gammas[i]).norm() < 1e-9,
                            "{g:?} vs {:?}",
                            s.gammas
                        );
                    }
                }
                (None, Err(_)) => {}
                (a, b) => panic!("disagree on {w:?}: {a:?} vs {b:?}"),
            }
        }
        assert!(n_ok > 200 && n_active > 50, "{n_ok} {n_active}");
    }

    #[test]
    fn errors_name_the_reason() {
        let m = ideal();
        let cf = S2qtClosedForm::paper(&m);
        let hover = m.hover_wrench();
        assert!(cf.solve(&hover).is_ok());
        // moment about the joint line (N axis through the centre of mass)
        let mut w = hover;
        w.moment.x = 0.5;
        match cf.solve(&w) {
            Err(ClosedFormError::MomentAboutJointLine { moment, .. }) => {
                assert!((moment - 0.5).abs() < 1e-12)
            }
            e => panic!("{e:?}"),
        }
        // sideways force beyond tan φ of the vertical: c_i² < 0 for both
        let mut w = hover;
        w.force.y = 20.0;
        match cf.solve(&w) {
            Err(ClosedFormError::EmptyConeInterval { i: 0, c_squared }) => {
                let gz: Real = 0.5 * w.force.z;
                let expect = 32f64.to_radians().tan().powi(2) * gz * gz - 100.0;
                assert!(
                    (c_squared - expect).abs() < 1e-9 * expect.abs(),
                    "{c_squared} {expect}"
                );
            }
            e => panic!("{e:?}"),
        }
        // along-line force beyond c₁ + c₂ = tan φ · F_z
        let mut w = hover;
        let reach = 32f64.to_radians().tan() * w.force.z;
        w.force.x = reach * 1.01;
        match cf.solve(&w) {
            Err(ClosedFormError::AlongLineOutOfReach { f_along, min, max }) => {
                assert!((max - reach).abs() < 1e-9 && (min + reach).abs() < 1e-9);
                assert!((f_along - w.force.x).abs() < 1e-12);
            }
            e => panic!("{e:?}"),
        }
        w.force.x = reach * 0.999;
        assert!(cf.solve(&w).is_ok());
        // upward thrust
        let w = Wrench::new(Vec3::new(0.0, 0.0, -5.0), Vec3::zeros());
        assert!(matches!(
            cf.solve(&w),
            Err(ClosedFormError::OppositeNappe { i: 0 })
        ));
        // thrust bound
        let limited = AllocatorConfig {
            thrust_limits: true,
            ..AllocatorConfig::default()
        };
        let cfl = S2qtClosedForm::new(&m, &limited).unwrap();
        let w = Wrench::new(Vec3::new(0.0, 0.0, 41.0), Vec3::zeros());
        assert!(matches!(
            cfl.solve(&w),
            Err(ClosedFormError::ThrustLimit { i: 0, .. })
        ));
        assert!(matches!(
            cf.solve(&Wrench::new(Vec3::new(Real::NAN, 0.0, 0.0), Vec3::zeros())),
            Err(ClosedFormError::NonFinite)
        ));
    }

    #[test]
    fn allocator_fallback_and_errors_never_leave_the_cones() {
        let m = SmqtModel::new(ModelParams::<2>::s2qt_prototype()).unwrap();
        let mut al = ClosedFormAllocator::new(m, &AllocatorConfig::default()).unwrap();
        let vals = [
            0.0,
            1.0,
            -3.0,
            30.0,
            -50.0,
            1e6,
            -1e300,
            Real::NAN,
            Real::INFINITY,
        ];
        // [Optimal, BestEffort, Error] over the 9³ wrenches
        let mut seen = [0usize; 3];
        for &a in &vals {
            for &b in &vals {
                for &c in &vals {
                    let w = Wrench::new(Vec3::new(a, b, c), Vec3::new(b * 0.1, c * 0.3, a * 0.2));
                    let r = al.allocate(&w);
                    seen[match r.status {
                        AllocationStatus::Optimal => 0,
                        AllocationStatus::BestEffort => 1,
                        _ => 2,
                    }] += 1;
                    for i in 0..2 {
                        assert!(r.gammas[i].iter().all(|x| x.is_finite()));
                        assert!(
                            m.cones()[i].residual(&r.gammas[i])
                                >= -1e-9 * (1.0 + r.gammas[i].norm())
                        );
                        assert!(r.gammas[i].norm() <= m.thrust_max()[i] * (1.0 + 1e-12));
                    }
                    if !w.is_finite() {
                        assert_eq!(r.status, AllocationStatus::Error);
                    } else if w.to_vector().amax() <= 1e6 {
                        // a finite wrench of sane size is solved or falls back, never an error
                        assert_ne!(r.status, AllocationStatus::Error, "{w:?}");
                    }
                }
            }
        }
        // every path ran: exact solutions, the fallback, and the safe command (the 9³ − 7³ = 386
        // non-finite wrenches, plus finite ones at 1e300 whose objective overflows)
        assert!(seen[0] > 0 && seen[1] > 0, "{seen:?}");
        assert!(seen[2] >= 386, "{seen:?}");
    }
}
