//! Polishing clarabel's answer by an active-set KKT refinement (see the parent module's doc,
//! "Polishing"): from clarabel's Γ, each quadrotor is classified as interior, on its cone surface,
//! at the apex and/or on its thrust ball, and the KKT system of that equality-constrained problem
//! is solved by Newton's method with dense SVD solves. The polished point is returned only when it
//! certifies optimality.

use nalgebra::{DMatrix, DVector};

use crate::{Mat3, Real, SmqtModel, Vec3};

/// What the polish works on: $\min \tfrac12\Gamma^\top H\Gamma - c^\top\Gamma$ (s.t. $B\Gamma = w$ if `hard`).
pub(super) struct PolishProblem<'a, const N: usize> {
    pub(super) model: &'a SmqtModel<N>,
    pub(super) thrust_max: &'a [Real; N],
    pub(super) h: DMatrix<Real>,
    pub(super) c: DVector<Real>,
    /// `Some(w)` for the hard problem
    pub(super) w: Option<[Real; 6]>,
}

#[derive(Clone, Copy, PartialEq)]
enum Active {
    Free,
    Surface,
    Apex,
}

/// The dense $B$ (6 × 3N) of the model's [`crate::Effectiveness`] (for the polish's dense solves).
pub(super) fn b_matrix<const N: usize>(model: &SmqtModel<N>) -> DMatrix<Real> {
    let b = model.effectiveness();
    DMatrix::from_fn(6, 3 * N, |row, col| b.entry(row, col))
}

impl<const N: usize> PolishProblem<'_, N> {
    /// The polished Γ, or `None` when no KKT point can be certified (see the module doc). The
    /// active set is guessed from `start`, then corrected (a violated inactive constraint becomes
    /// active, a negative multiplier makes its constraint inactive) for at most 3N + 3 attempts.
    pub(super) fn polish(&self, start: &[Vec3; N]) -> Option<[Vec3; N]> {
        if !(self.h.iter().all(|v| v.is_finite()) && self.c.iter().all(|v| v.is_finite())) {
            return None;
        }
        let cones = self.model.cones();
        let scale = 1.0 + start.iter().map(|g| g.norm()).fold(0.0, Real::max);
        let mut act = [Active::Free; N];
        let mut ball = [false; N];
        for i in 0..N {
            let g = &start[i];
            let n = g.norm();
            if n < 1e-5 * scale {
                act[i] = Active::Apex;
            } else if cones[i].residual(g) < 1e-6 * n {
                act[i] = Active::Surface;
            }
            ball[i] = act[i] != Active::Apex
                && self.thrust_max[i].is_finite()
                && self.thrust_max[i] - n < 1e-6 * self.thrust_max[i];
        }
        for _ in 0..(3 * N + 3) {
            match self.attempt(start, &act, &ball, scale) {
                Ok(g) => return Some(g),
                Err(Some((a, b))) => {
                    act = a;
                    ball = b;
                }
                Err(None) => return None,
            }
        }
        None
    }

    /// One Newton solve of the KKT system for a fixed active set: the certified Γ, or the
    /// corrected active set to try next (`Err(Some)`), or failure (`Err(None)`).
    #[allow(clippy::type_complexity)]
    fn attempt(
        &self,
        start: &[Vec3; N],
        act_in: &[Active; N],
        ball_in: &[bool; N],
        scale: Real,
    ) -> Result<[Vec3; N], Option<([Active; N], [bool; N])>> {
        let cones = self.model.cones();
        let act = *act_in;
        let ball = *ball_in;
        // unknowns: Γ (3N), y (6, hard), m (3 per apex), μ (surface), ν (ball)
        let ny = if self.w.is_some() { 6 } else { 0 };
        let n_apex = act.iter().filter(|a| **a == Active::Apex).count();
        let n_surf = act.iter().filter(|a| **a == Active::Surface).count();
        let n_ball = ball.iter().filter(|b| **b).count();
        let ng = 3 * N;
        let nv = ng + ny + 3 * n_apex + n_surf + n_ball;
        let bm = b_matrix(self.model);
        let mut x = DVector::<Real>::zeros(nv);
        for i in 0..N {
            for k in 0..3 {
                x[3 * i + k] = if act[i] == Active::Apex {
                    0.0
                } else {
                    start[i][k]
                };
            }
        }
        // residual F(x) and Jacobian J(x)
        let eval = |x: &DVector<Real>, with_jac: bool| -> (DVector<Real>, DMatrix<Real>) {
            let gam = x.rows(0, ng).into_owned();
            let mut f = DVector::<Real>::zeros(nv);
            let mut jac = DMatrix::<Real>::zeros(
                if with_jac { nv } else { 0 },
                if with_jac { nv } else { 0 },
            );
            let grad = &self.h * &gam - &self.c;
            f.rows_mut(0, ng).copy_from(&grad);
            if with_jac {
                jac.view_mut((0, 0), (ng, ng)).copy_from(&self.h);
            }
            let mut row = ng;
            if let Some(w) = &self.w {
                let yv = x.rows(ng, 6).into_owned();
                let by = bm.transpose() * &yv;
                for k in 0..ng {
                    f[k] -= by[k];
                }
                let bg = &bm * &gam;
                for k in 0..6 {
                    f[row + k] = bg[k] - w[k];
                }
                if with_jac {
                    jac.view_mut((0, ng), (ng, 6)).copy_from(&(-bm.transpose()));
                    jac.view_mut((ng, 0), (6, ng)).copy_from(&bm);
                }
                row += 6;
            }
            let mut col = ng + ny;
            for i in 0..N {
                if act[i] == Active::Apex {
                    for k in 0..3 {
                        f[3 * i + k] += x[col + k];
                        f[row + k] = x[3 * i + k];
                        if with_jac {
                            jac[(3 * i + k, col + k)] = 1.0;
                            jac[(row + k, 3 * i + k)] = 1.0;
                        }
                    }
                    row += 3;
                    col += 3;
                }
            }
            for i in 0..N {
                let gi = Vec3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
                let n = gi.norm().max(1e-300);
                if act[i] == Active::Surface {
                    let cone = &cones[i];
                    let mu = x[col];
                    let dg = gi * (cone.cos / n) - cone.axis;
                    let hat = gi / n;
                    let d2 = (Mat3::identity() - hat * hat.transpose()) * (cone.cos / n);
                    for k in 0..3 {
                        f[3 * i + k] += mu * dg[k];
                    }
                    f[row] = cone.cos * n - cone.axis.dot(&gi);
                    if with_jac {
                        for a in 0..3 {
                            for b in 0..3 {
                                jac[(3 * i + a, 3 * i + b)] += mu * d2[(a, b)];
                            }
                            jac[(3 * i + a, col)] = dg[a];
                            jac[(row, 3 * i + a)] = dg[a];
                        }
                    }
                    row += 1;
                    col += 1;
                }
            }
            for i in 0..N {
                if ball[i] {
                    let gi = Vec3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
                    let nu = x[col];
                    for k in 0..3 {
                        f[3 * i + k] += nu * gi[k];
                    }
                    f[row] = 0.5 * (gi.norm_squared() - self.thrust_max[i] * self.thrust_max[i]);
                    if with_jac {
                        for a in 0..3 {
                            jac[(3 * i + a, 3 * i + a)] += nu;
                            jac[(3 * i + a, col)] = gi[a];
                            jac[(row, 3 * i + a)] = gi[a];
                        }
                    }
                    row += 1;
                    col += 1;
                }
            }
            (f, jac)
        };
        // least-squares multipliers at the start Γ: solve the stationarity rows for them
        if nv > ng {
            let (f0, j0) = eval(&x, true);
            let jm = j0.view((0, ng), (ng, nv - ng)).into_owned();
            let rhs = -f0.rows(0, ng).into_owned();
            let sol = jm.svd(true, true).solve(&rhs, 1e-12).map_err(|_| None)?;
            x.rows_mut(ng, nv - ng).copy_from(&sol);
        }
        // rounding floor of F: |H||Γ| + |c| + the multipliers' terms
        let hmax = self.h.amax();
        let cmax = self.c.amax();
        let tol =
            |x: &DVector<Real>| 1e-12 * ((1.0 + hmax) * scale + cmax + x.amax()) * (1.0 + scale);
        let mut ok = false;
        for _ in 0..20 {
            let (f, jac) = eval(&x, true);
            if f.amax() <= tol(&x) {
                ok = true;
                break;
            }
            let dx = jac.svd(true, true).solve(&(-f), 1e-13).map_err(|_| None)?;
            x += dx;
        }
        if !ok {
            let (f, _) = eval(&x, false);
            ok = f.amax() <= tol(&x);
        }
        if !ok || !x.iter().all(|v| v.is_finite()) {
            return Err(None);
        }
        // certify: multiplier signs, apex gradients in the polar cones, feasibility
        let gam = x.rows(0, ng).into_owned();
        let mut grad = &self.h * &gam - &self.c;
        if self.w.is_some() {
            grad -= bm.transpose() * x.rows(ng, 6).into_owned();
        }
        let mut out = [Vec3::zeros(); N];
        let mut col = ng + ny + 3 * n_apex;
        for i in 0..N {
            out[i] = Vec3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
            let cone = &cones[i];
            match act[i] {
                Active::Apex => {
                    let v = -Vec3::new(grad[3 * i], grad[3 * i + 1], grad[3 * i + 2]);
                    if -cone.axis.dot(&v) < cone.sin * v.norm() - 1e-9 * scale {
                        let mut a = act;
                        a[i] = Active::Free;
                        return Err(Some((a, ball)));
                    }
                }
                Active::Surface => {
                    if x[col] < -1e-9 * scale {
                        let mut a = act;
                        a[i] = Active::Free;
                        return Err(Some((a, ball)));
                    }
                    col += 1;
                }
                Active::Free => {
                    if cone.residual(&out[i]) < -1e-12 * scale {
                        let mut a = act;
                        a[i] = Active::Surface;
                        return Err(Some((a, ball)));
                    }
                }
            }
        }
        for i in 0..N {
            if ball[i] {
                if x[col] < -1e-9 * scale {
                    let mut b = ball;
                    b[i] = false;
                    return Err(Some((act, b)));
                }
                col += 1;
            } else if out[i].norm() > self.thrust_max[i] * (1.0 + 1e-12) {
                let mut b = ball;
                b[i] = true;
                return Err(Some((act, b)));
            }
        }
        Ok(out)
    }
}
