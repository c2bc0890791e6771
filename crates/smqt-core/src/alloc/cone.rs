//! Closed-form Euclidean projections onto a joint cone (eq. 1) and onto a joint cone intersected
//! with a thrust ball, with the generalised Jacobians a semi-smooth Newton method needs.
//!
//! ## The sets
//! For a unit axis $p$ and a half-angle $\phi\in(0,\pi/2]$ ($c = \cos\phi$, $s = \sin\phi$):
//! $$K = \{x : p^\top x \ge |x|\cos\phi\},\qquad K_\lambda = K\cap\{x : |x|\le\lambda\}.$$
//! $\phi = \pi/2$ makes $K$ the half-space $p^\top x \ge 0$; $\lambda = \infty$ makes $K_\lambda = K$.
//!
//! ## Projection onto K
//! Write $x = a\,p + x_\perp$ with $a = p^\top x$, $b = |x_\perp|$ and, for $b>0$, $u = x_\perp/b$.
//! $K$ is rotationally symmetric about $p$, so the projection stays in the half-plane spanned by $p$ and
//! $u$, where $K$ is the wedge $\{a s \ge b c\}$ and its polar cone is
//! $K^\circ = \{a c + b s \le 0\}$ (the cone of half-angle $\pi/2-\phi$ about $-p$). With the boundary
//! generator $e = c\,p + s\,u$ (unit) and its outward normal $n = -s\,p + c\,u$ there are three regions:
//! - **inside** ($a s \ge b c$): $\Pi_K(x) = x$, $J = I$;
//! - **polar** ($a c + b s \le 0$): $\Pi_K(x) = 0$, $J = 0$;
//! - **surface** (otherwise, which forces $b>0$): $\Pi_K(x) = q\,e$ with $q = e^\top x = a c + b s > 0$,
//!   and, differentiating $a$, $b$ and $u$ ($\mathrm d u = (I - pp^\top - uu^\top)\,\mathrm dx / b$),
//!   $$J = e e^\top + \kappa\, t t^\top,\qquad t = p\times u,\qquad \kappa = \frac{s\,q}{b} = s\Big(s + c\,\frac ab\Big).$$
//!   In this region $-s/c < a/b < c/s$, so $\kappa\in(0, 1]$: the Jacobian stays bounded as $b\to 0$
//!   (then $x\to 0$ too, since $|a| < b\max(\tan\phi,\cot\phi)$). For $\phi=\pi/2$ this is
//!   $J = I - pp^\top$, the half-space projector.
//!
//! ## Projection onto $K_\lambda$ (derivation)
//! In the $(p, u)$ half-plane $K_\lambda$ is the circular sector of radius $\lambda$ between the
//! angles $0$ and $\phi$ from $p$. Its normal cones are: the ray $\mathbb R_+ x/|x|$ on the arc;
//! $\mathbb R_+ n$ on the straight edge; $\mathrm{cone}\{e, n\}$ at the corner $\lambda e$; $K^\circ$ at
//! the apex. Hence, with $v = \Pi_K(x)$:
//! - $x$ inside $K$: the answer is $x$ if $|x|\le\lambda$, else the radial scaling $\lambda x/|x|$ (arc);
//! - $x$ in the surface region: $v = q e$ is the answer if $q\le\lambda$ (edge), else $x - \lambda e$
//!   has $e^\top(x-\lambda e) = q - \lambda \ge 0$ and $n^\top(x - \lambda e) = n^\top x \ge 0$, i.e. it
//!   lies in the corner's normal cone, so the answer is $\lambda e$ (the circle $K\cap\{|x|=\lambda\}$);
//! - $x$ polar: $0$.
//!
//! In every case $\Pi_{K_\lambda}(x) = \min(1, \lambda/|v|)\,v$: project onto the cone, then onto the ball
//! (this composition rule holds for any closed convex cone and a ball centred at its apex). Where
//! $|v|>\lambda$ the chain rule gives $J_\lambda = \frac{\lambda}{|v|}(I - \hat v\hat v^\top)J_K$, i.e.
//! $\frac{\lambda}{|x|}(I - \hat x\hat x^\top)$ on the arc region and $\frac{\lambda\kappa}{q}\,tt^\top$ on
//! the corner region (because $(I - ee^\top)(ee^\top + \kappa tt^\top) = \kappa tt^\top$).
//!
//! ## Non-smooth points (explicit choices)
//! Each Jacobian returned is one element of the B-subdifferential (a limit of Jacobians from one
//! adjacent region), which is all semi-smooth Newton needs:
//! - the **apex** $x = 0$ counts as *inside*, $J = I$ (the limit from the interior: Newton then
//!   takes the unconstrained step);
//! - the cone boundary $a s = b c$ counts as *inside* ($J = I$), the polar boundary
//!   $a c + b s = 0$ as *polar* ($J = 0$), the sphere $|v| = \lambda$ as *not scaled*;
//! - non-finite input gives non-finite output: callers check their inputs (the allocator does).
//!
//! Accuracy: every result is within a few ulp of $|x|$ of the exact projection; the returned point
//! satisfies the cone to $O(\varepsilon|x|)$ and the ball to $O(\varepsilon\lambda)$.

use crate::model::Cone;
use crate::{math, Mat3, Real, Vec3};

/// Which piece of the (cone ∩ ball) projection applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConeRegion {
    /// $x\in K$, $|x|\le\lambda$: $\Pi(x) = x$ (includes the apex and the cone boundary).
    Inside,
    /// $x\in K^\circ$: $\Pi(x) = 0$.
    Polar,
    /// Onto the lateral surface of the cone: $\Pi(x) = q e$, $q\le\lambda$.
    Surface,
    /// $x\in K$, $|x|>\lambda$: radial scaling onto the sphere, $\Pi(x) = \lambda x/|x|$.
    Sphere,
    /// Onto the circle where the cone meets the sphere: $\Pi(x) = \lambda e$.
    Rim,
    /// Onto the floor $p^\top x = c$ (a least axial thrust, [`project_with_jacobian_floor`]),
    /// inside its disk: $\Pi(x) = c\,p + x_\perp$.
    Floor,
    /// Onto the floor's circle $p^\top x = c$, $|x_\perp| = c\tan\phi$: $\Pi(x) = c\,p + c\tan\phi\,u$.
    FloorRim,
}

/// A projection with its generalised Jacobian.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// $\Pi(x)$ (same frame and unit as x).
    pub point: Vec3,
    /// An element of the B-subdifferential of $\Pi$ at x (symmetric, $0\preceq J\preceq I$).
    pub jacobian: Mat3,
    /// The region of x.
    pub region: ConeRegion,
}

/// The decomposition $x = a p + b u$ of a point relative to a cone axis: axial part $a$, radial
/// length $b$ and radial vector $x_\perp = b u$.
#[derive(Clone, Copy)]
struct AxialParts {
    a: Real,
    b: Real,
    perp: Vec3,
}

#[inline]
fn axial_parts(cone: &Cone, x: &Vec3) -> AxialParts {
    let a = cone.axis.dot(x);
    let perp = x - cone.axis * a;
    AxialParts {
        a,
        b: perp.norm(),
        perp,
    }
}

/// $\Pi_K(x)$: projection onto the cone `cone` (no thrust ball).
#[inline]
pub fn project_cone(cone: &Cone, x: &Vec3) -> Vec3 {
    project_cone_ball(cone, Real::INFINITY, x)
}

/// $\Pi_{K_\lambda}(x)$: projection onto the cone intersected with the ball $|x|\le\lambda$
/// (`radius` = λ > 0; `Real::INFINITY` for no ball).
#[inline]
pub fn project_cone_ball(cone: &Cone, radius: Real, x: &Vec3) -> Vec3 {
    let (c, s) = (cone.cos, cone.sin);
    let sp = axial_parts(cone, x);
    if sp.a * s >= sp.b * c {
        let n = x.norm();
        return if n > radius { x * (radius / n) } else { *x };
    }
    let q = sp.a * c + sp.b * s;
    if q <= 0.0 {
        return Vec3::zeros();
    }
    // surface region: b > 0 here (b = 0 falls in one of the two cases above)
    let u = sp.perp / sp.b;
    let e = cone.axis * c + u * s;
    e * q.min(radius)
}

/// $\Pi_{K_\lambda}(x)$ with its generalised Jacobian and region (see the module doc for the
/// formulas and the choices at non-smooth points). `radius` = λ > 0, `Real::INFINITY` for none.
#[inline]
pub fn project_with_jacobian(cone: &Cone, radius: Real, x: &Vec3) -> Projection {
    let (c, s) = (cone.cos, cone.sin);
    let sp = axial_parts(cone, x);
    if sp.a * s >= sp.b * c {
        let n2 = x.norm_squared();
        let n = math::sqrt(n2);
        if n > radius {
            let k = radius / n;
            let xh = x / n;
            return Projection {
                point: x * k,
                jacobian: (Mat3::identity() - xh * xh.transpose()) * k,
                region: ConeRegion::Sphere,
            };
        }
        return Projection {
            point: *x,
            jacobian: Mat3::identity(),
            region: ConeRegion::Inside,
        };
    }
    let q = sp.a * c + sp.b * s;
    if q <= 0.0 {
        return Projection {
            point: Vec3::zeros(),
            jacobian: Mat3::zeros(),
            region: ConeRegion::Polar,
        };
    }
    let u = sp.perp / sp.b;
    let e = cone.axis * c + u * s;
    let t = cone.axis.cross(&u);
    // κ = s q / b ∈ (0, 1] (clamped against rounding)
    let kappa = (s * q / sp.b).clamp(0.0, 1.0);
    if q > radius {
        let k = radius * kappa / q;
        Projection {
            point: e * radius,
            jacobian: t * t.transpose() * k,
            region: ConeRegion::Rim,
        }
    } else {
        Projection {
            point: e * q,
            jacobian: e * e.transpose() + t * t.transpose() * kappa,
            region: ConeRegion::Surface,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    pub(super) fn mk_cone(axis: Vec3, phi: Real) -> Cone {
        let axis = axis.normalize();
        Cone {
            axis,
            half_angle: phi,
            cos: phi.cos(),
            sin: phi.sin(),
        }
    }

    /// An orthonormal basis (p, u1, u2) built independently of the code under test.
    fn basis(p: &Vec3) -> (Vec3, Vec3) {
        let helper = if p.x.abs() < 0.6 {
            Vec3::x()
        } else {
            Vec3::y()
        };
        let u1 = p.cross(&helper).normalize();
        let u2 = p.cross(&u1);
        (u1, u2)
    }

    /// The unit direction at angle α from the axis and azimuth β (independent basis).
    fn direction(cone: &Cone, alpha: Real, beta: Real) -> Vec3 {
        let (u1, u2) = basis(&cone.axis);
        cone.axis * alpha.cos() + (u1 * beta.cos() + u2 * beta.sin()) * alpha.sin()
    }

    /// A point of K_λ: length t along the direction (α, β), α ∈ [0, φ].
    fn point(cone: &Cone, t: Real, alpha: Real, beta: Real) -> Vec3 {
        direction(cone, alpha, beta) * t
    }

    /// Brute-force nearest point of K_λ to x (no use of the closed form). For a fixed direction
    /// $d$ the best length is $t = \mathrm{clamp}(x^\top d, 0, \lambda)$ (a 1-D quadratic), so the
    /// search is over directions (α, β) ∈ [0, φ] × [0, 2π): a 48 × 96 grid, then ten zooms of a
    /// 17 × 17 grid around the best point (each zoom shrinks the window four-fold).
    ///
    /// A point of K_λ is its own nearest point: that case is answered first, because the
    /// (α, β) search is singular at the axis (every β is the same direction at α = 0), so its
    /// zoom can lock onto a wrong β when x lies near the axis inside the cone.
    fn brute_force(cone: &Cone, radius: Real, x: &Vec3) -> Vec3 {
        if inside(cone, radius, x, 0.0) {
            return *x;
        }
        let phi = cone.half_angle;
        let eval = |a: Real, b: Real| {
            let d = direction(cone, a.clamp(0.0, phi), b);
            let t = x.dot(&d).clamp(0.0, radius);
            ((x - d * t).norm_squared(), d * t)
        };
        let (na, nb) = (48usize, 96usize);
        let (mut ba, mut bb, mut best) = (0.0, 0.0, eval(0.0, 0.0));
        for i in 0..=na {
            for k in 0..nb {
                let a = phi * i as Real / na as Real;
                let b = 2.0 * core::f64::consts::PI * k as Real / nb as Real;
                let v = eval(a, b);
                if v.0 < best.0 {
                    (ba, bb, best) = (a, b, v);
                }
            }
        }
        let (mut ha, mut hb) = (
            2.0 * phi / na as Real,
            2.0 * 2.0 * core::f64::consts::PI / nb as Real,
        );
        for _ in 0..10 {
            let (ca, cb) = (ba, bb);
            for i in 0..=16 {
                for k in 0..=16 {
                    let a = (ca - ha + 2.0 * ha * i as Real / 16.0).clamp(0.0, phi);
                    let b = cb - hb + 2.0 * hb * k as Real / 16.0;
                    let v = eval(a, b);
                    if v.0 < best.0 {
                        (ba, bb, best) = (a, b, v);
                    }
                }
            }
            ha *= 0.25;
            hb *= 0.25;
        }
        best.1
    }

    pub(super) fn unit(theta: Real, psi: Real) -> Vec3 {
        Vec3::new(
            theta.sin() * psi.cos(),
            theta.sin() * psi.sin(),
            theta.cos(),
        )
    }

    fn inside(cone: &Cone, radius: Real, y: &Vec3, tol: Real) -> bool {
        cone.axis.dot(y) >= y.norm() * cone.cos - tol && y.norm() <= radius + tol
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        /// The closed form against the brute-force nearest point, and the variational inequality
        /// $(x-\Pi)^\top(y-\Pi)\le 0$ for sampled $y\in K_\lambda$.
        #[test]
        fn projection_matches_brute_force(
            th in 0.0..core::f64::consts::PI, ps in 0.0..core::f64::consts::TAU,
            phi in 0.05..core::f64::consts::FRAC_PI_2,
            xth in 0.0..core::f64::consts::PI, xps in 0.0..core::f64::consts::TAU, xn in 0.0..30.0f64,
            ball in proptest::bool::ANY, radius in 0.5..20.0f64,
        ) {
            let cone = mk_cone(unit(th, ps), phi);
            let radius = if ball { radius } else { Real::INFINITY };
            let x = unit(xth, xps) * xn;
            let pr = project_cone_ball(&cone, radius, &x);
            let pj = project_with_jacobian(&cone, radius, &x);
            prop_assert!((pr - pj.point).norm() <= 1e-12 * (1.0 + xn));
            prop_assert!(inside(&cone, radius, &pr, 1e-12 * (1.0 + xn)));
            let bf = brute_force(&cone, radius, &x);
            // the closed form is at least as close as the brute force (up to its resolution) …
            prop_assert!((x - pr).norm() <= (x - bf).norm() + 1e-9);
            // … and they are the same point, to what the brute force's distance allows: for the
            // projection Π of x onto the convex K and any q ∈ K, |x − q|² ≥ |x − Π|² + |q − Π|²
            // (the obtuse angle at Π), so |q − Π|² ≤ |x − q|² − |x − Π|². A point tolerance of
            // 1e-6 (1 + |x|) failed where the distance is flat (x near the polar cone's edge: the
            // brute force stopped at the apex, 4.3e-4 from Π, with a distance 1e-7 longer).
            let gap = (x - bf).norm_squared() - (x - pr).norm_squared();
            prop_assert!(
                (pr - bf).norm_squared() <= gap + 1e-12 * (1.0 + xn) * (1.0 + xn),
                "closed {pr:?} brute {bf:?}"
            );
            for k in 0..64 {
                let t = if radius.is_finite() { radius } else { 2.0 * xn + 1.0 } * ((k % 8) as Real / 7.0);
                let a = phi * ((k / 8) as Real / 7.0);
                let y = point(&cone, t, a, 0.37 * k as Real);
                prop_assert!((x - pr).dot(&(y - pr)) <= 1e-9 * (1.0 + xn * xn));
            }
        }

        /// φ = π/2 (half-space): $x - \min(p^\top x, 0)\,p$, then the ball's radial scaling.
        #[test]
        fn half_space_matches_formula(
            th in 0.0..core::f64::consts::PI, ps in 0.0..core::f64::consts::TAU,
            xth in 0.0..core::f64::consts::PI, xps in 0.0..core::f64::consts::TAU, xn in 0.0..30.0f64,
            radius in 0.5..20.0f64,
        ) {
            let cone = mk_cone(unit(th, ps), core::f64::consts::FRAC_PI_2);
            let x = unit(xth, xps) * xn;
            let h = x - cone.axis * cone.axis.dot(&x).min(0.0);
            let expect = if h.norm() > radius { h * (radius / h.norm()) } else { h };
            prop_assert!((project_cone(&cone, &x) - h).norm() <= 1e-12 * (1.0 + xn));
            prop_assert!((project_cone_ball(&cone, radius, &x) - expect).norm() <= 1e-12 * (1.0 + xn));
        }

        /// The Jacobian against central differences, away from region boundaries.
        #[test]
        fn jacobian_matches_finite_differences(
            th in 0.0..core::f64::consts::PI, ps in 0.0..core::f64::consts::TAU,
            phi in 0.05..core::f64::consts::FRAC_PI_2,
            xth in 0.0..core::f64::consts::PI, xps in 0.0..core::f64::consts::TAU, xn in 0.1..30.0f64,
            ball in proptest::bool::ANY, radius in 0.5..20.0f64,
        ) {
            let cone = mk_cone(unit(th, ps), phi);
            let radius = if ball { radius } else { Real::INFINITY };
            let x = unit(xth, xps) * xn;
            let pj = project_with_jacobian(&cone, radius, &x);
            let h = 1e-6 * xn;
            let mut same = true;
            let mut fd = Mat3::zeros();
            for k in 0..3 {
                let mut d = Vec3::zeros();
                d[k] = h;
                let p = project_with_jacobian(&cone, radius, &(x + d));
                let m = project_with_jacobian(&cone, radius, &(x - d));
                same &= p.region == pj.region && m.region == pj.region;
                fd.set_column(k, &((p.point - m.point) / (2.0 * h)));
            }
            prop_assume!(same);
            prop_assert!((fd - pj.jacobian).abs().max() <= 1e-5, "{:?}\n{fd}\n{}", pj.region, pj.jacobian);
            prop_assert!((pj.jacobian - pj.jacobian.transpose()).abs().max() <= 1e-12);
        }
    }

    /// Points on the negative axis up to rounding (their part normal to the axis is pure rounding
    /// noise, |x_⊥| ~ ε|x|), for cones from 45° to the half-space: the projection is (to rounding)
    /// the apex and stays in the cone. A projection computed as $(x^\top e)\,e$ instead of
    /// $(a c + b s)\,e$ fails this (the deleted `closed_form::project_onto_cone` returned points up to
    /// |x| outside the cone here): $x^\top e$ picks up $a\,(p^\top u)$ with $p^\top u$ at rounding
    /// level divided by a rounding-level b.
    #[test]
    fn negative_axis_up_to_rounding_stays_in_the_cone() {
        let mut worst: Real = 0.0;
        for k in 0..20_000 {
            let t = k as Real;
            let axis = unit(
                (t * 0.618).rem_euclid(core::f64::consts::PI),
                (t * 1.303).rem_euclid(core::f64::consts::TAU),
            );
            let phi = core::f64::consts::FRAC_PI_4
                + (core::f64::consts::FRAC_PI_2 - core::f64::consts::FRAC_PI_4)
                    * ((k % 11) as Real / 10.0);
            let cone = mk_cone(axis, phi);
            let scale = 10f64.powi((k % 25) - 12);
            let x = -cone.axis * scale;
            for radius in [Real::INFINITY, 0.5 * scale] {
                let p = project_cone_ball(&cone, radius, &x);
                let pj = project_with_jacobian(&cone, radius, &x);
                assert!(p.norm() <= 1e-14 * scale, "{x:?} → {p:?} (φ = {phi})");
                assert!(pj.point.norm() <= 1e-14 * scale);
                worst = worst.max(-cone.residual(&p) / scale);
            }
        }
        assert!(worst <= 1e-15, "worst cone violation {worst:e} of |x|");
    }

    /// The explicit cases: apex, the axis, the boundary, the polar cone, the half-space φ = π/2,
    /// a point at the rim, and b → 0 in the surface region.
    #[test]
    fn explicit_cases() {
        let phi = 30f64.to_radians();
        let cone = mk_cone(Vec3::z(), phi);
        // apex: inside, J = I
        let a = project_with_jacobian(&cone, 5.0, &Vec3::zeros());
        assert_eq!(a.region, ConeRegion::Inside);
        assert_eq!(a.point, Vec3::zeros());
        assert_eq!(a.jacobian, Mat3::identity());
        // on the axis, inside and outside the ball
        assert_eq!(
            project_cone_ball(&cone, 5.0, &Vec3::new(0.0, 0.0, 3.0)),
            Vec3::new(0.0, 0.0, 3.0)
        );
        assert!(
            (project_cone_ball(&cone, 5.0, &Vec3::new(0.0, 0.0, 8.0)) - Vec3::new(0.0, 0.0, 5.0))
                .norm()
                < 1e-15
        );
        // negative axis: polar
        let n = project_with_jacobian(&cone, 5.0, &Vec3::new(0.0, 0.0, -1.0));
        assert_eq!(n.region, ConeRegion::Polar);
        assert_eq!(n.point, Vec3::zeros());
        // horizontal point (1, 0, 0): projection onto the generator e = (sin φ, 0, cos φ) is
        // (e·x) e = sin φ e
        let h = project_cone(&cone, &Vec3::x());
        let e = Vec3::new(phi.sin(), 0.0, phi.cos());
        assert!((h - e * phi.sin()).norm() < 1e-15);
        // far along the horizontal with a ball of radius 2: the rim point 2e
        let r = project_with_jacobian(&cone, 2.0, &(Vec3::x() * 10.0));
        assert_eq!(r.region, ConeRegion::Rim);
        assert!((r.point - e * 2.0).norm() < 1e-14);
        // half-space φ = π/2: x − min(p·x, 0) p
        let hs = mk_cone(Vec3::z(), core::f64::consts::FRAC_PI_2);
        let x = Vec3::new(1.0, -2.0, -3.0);
        assert!((project_cone(&hs, &x) - Vec3::new(1.0, -2.0, 0.0)).norm() < 1e-15);
        assert!(
            (project_with_jacobian(&hs, Real::INFINITY, &x).jacobian
                - Mat3::from_diagonal(&Vec3::new(1.0, 1.0, 0.0)))
            .abs()
            .max()
                < 1e-15
        );
        // b → 0 in the surface region: a tiny point just outside the cone, J stays bounded
        let tiny = Vec3::new(1e-100, 0.0, 0.0);
        let t = project_with_jacobian(&cone, 1.0, &tiny);
        assert_eq!(t.region, ConeRegion::Surface);
        assert!(t.point.norm() <= 1e-100);
        assert!(t
            .jacobian
            .iter()
            .all(|v| v.is_finite() && v.abs() <= 1.0 + 1e-15));
        // the boundary itself counts as inside
        let on = e * 3.0;
        let pb = project_with_jacobian(&cone, 5.0, &on);
        assert!((pb.point - on).norm() < 1e-14);
    }
}

/// $\Pi_{K_\lambda\cap F}(x)$ with its generalised Jacobian, $F = \{p^\top x\ge c\}$ the floor of a
/// least axial thrust $c$ (`floor`, N; ≤ 0: none, exactly [`project_with_jacobian`]). With
/// $c \le \lambda\cos\phi$ (checked by the model) the set's section at $p^\top x = c$ is the disk of
/// radius $\rho = c\tan\phi$ about $c\,p$, inside the ball.
///
/// **Why two steps suffice.** If $\Pi_{K_\lambda}(x)$ meets the floor it is the answer (the nearest
/// point of a superset that lies in the subset). Otherwise the answer lies on the plane
/// $p^\top x = c$: were it inside the half-space it would be a local, hence (convexity) the
/// global, minimiser of the distance over $K_\lambda$, i.e. $\Pi_{K_\lambda}(x)$, which is not in
/// $F$. On the plane it is the projection onto the disk: $c\,p + x_\perp\min(1, \rho/|x_\perp|)$,
/// with Jacobian $I - pp^\top$ inside the disk and $(\rho/|x_\perp|)(I - pp^\top - uu^\top)$ on its
/// circle ($u = x_\perp/|x_\perp|$): the derivative of each smooth piece, an element of the
/// B-subdifferential, as the other regions' are.
#[inline]
pub fn project_with_jacobian_floor(cone: &Cone, radius: Real, floor: Real, x: &Vec3) -> Projection {
    let p = project_with_jacobian(cone, radius, x);
    if floor <= 0.0 || cone.axis.dot(&p.point) >= floor {
        return p;
    }
    let sp = axial_parts(cone, x);
    let rho = floor * cone.sin / cone.cos;
    let plane = Mat3::identity() - cone.axis * cone.axis.transpose();
    if sp.b <= rho {
        Projection {
            point: cone.axis * floor + sp.perp,
            jacobian: plane,
            region: ConeRegion::Floor,
        }
    } else {
        let u = sp.perp / sp.b;
        Projection {
            point: cone.axis * floor + u * rho,
            jacobian: (plane - u * u.transpose()) * (rho / sp.b),
            region: ConeRegion::FloorRim,
        }
    }
}

#[cfg(test)]
mod floor_tests {
    use super::tests::{mk_cone, unit};
    use super::*;
    use proptest::prelude::*;

    /// Dykstra's alternating projections between $K_\lambda$ ([`project_cone_ball`], tested
    /// against a brute-force search above) and the half-space $p^\top x \ge c$: it converges to
    /// the projection onto their intersection (Boyle & Dykstra 1986), independently of the
    /// two-step argument of [`project_with_jacobian_floor`]. 20 000 sweeps.
    fn dykstra(cone: &Cone, radius: Real, floor: Real, x: &Vec3) -> Vec3 {
        let (mut y, mut p, mut q) = (*x, Vec3::zeros(), Vec3::zeros());
        for _ in 0..20_000 {
            let a = project_cone_ball(cone, radius, &(y + p));
            p += y - a;
            let b = a + q;
            let t = cone.axis.dot(&b);
            let h = if t >= floor {
                b
            } else {
                b + cone.axis * (floor - t)
            };
            q = b - h;
            y = h;
        }
        y
    }

    /// A random cone (axis anywhere, φ in [0.1, 1.4] rad), ball radius λ ∈ [2, 20] N, floor
    /// c = (0.05..1) λ cos φ, and a point x of norm in [`min_norm`, 30): (cone, λ, c, x, |x|).
    fn floor_case(min_norm: Real) -> impl Strategy<Value = (Cone, Real, Real, Vec3, Real)> {
        use core::f64::consts::{PI, TAU};
        (
            (0.0..PI, 0.0..TAU, 0.1..1.4f64),
            (0.0..PI, 0.0..TAU, min_norm..30.0f64),
            (2.0..20.0f64, 0.05..1.0f64),
        )
            .prop_map(|((th, ps, phi), (xth, xps, xn), (radius, frac))| {
                let cone = mk_cone(unit(th, ps), phi);
                let floor = frac * radius * cone.cos;
                (cone, radius, floor, unit(xth, xps) * xn, xn)
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// The floor's projection against Dykstra's (to 1e-7 of |x| + λ: what 20 000 sweeps give
        /// on these sets), and it meets the cone, the ball and the floor.
        #[test]
        fn the_floor_projection_matches_dykstra((cone, radius, floor, x, xn) in floor_case(0.0)) {
            let got = project_with_jacobian_floor(&cone, radius, floor, &x);
            let reference = dykstra(&cone, radius, floor, &x);
            let tol = 1e-7 * (xn + radius);
            prop_assert!((got.point - reference).norm() <= tol,
                "{:?} vs {:?} ({:?})", got.point, reference, got.region);
            prop_assert!(cone.axis.dot(&got.point) >= floor - 1e-12 * radius);
            prop_assert!(got.point.norm() <= radius * (1.0 + 1e-12));
            prop_assert!(cone.axis.dot(&got.point) >= got.point.norm() * cone.cos - 1e-12 * radius);
        }

        /// Its Jacobian against central differences (h = 1e-6 |x|, to 1e-5), where the region
        /// does not change across the stencil (the derivative of the piece it is on).
        #[test]
        fn the_floor_jacobian_matches_finite_differences((cone, radius, floor, x, xn) in floor_case(0.5)) {
            let at = project_with_jacobian_floor(&cone, radius, floor, &x);
            let h = 1e-6 * xn;
            for k in 0..3 {
                let mut e = Vec3::zeros();
                e[k] = h;
                let plus = project_with_jacobian_floor(&cone, radius, floor, &(x + e));
                let minus = project_with_jacobian_floor(&cone, radius, floor, &(x - e));
                if plus.region != at.region || minus.region != at.region {
                    continue;
                }
                let fd = (plus.point - minus.point) / (2.0 * h);
                let col = at.jacobian.column(k).into_owned();
                prop_assert!((fd - col).norm() <= 1e-5, "{:?}: {fd:?} vs {col:?}", at.region);
            }
        }
    }

    #[test]
    fn no_floor_is_the_plain_projection_and_each_new_piece_is_reached() {
        let cone = mk_cone(Vec3::new(0.2, -0.1, 1.0), 0.6);
        let (radius, floor) = (10.0, 3.0);
        let x = Vec3::new(4.0, -2.0, -7.0);
        assert_eq!(
            project_with_jacobian_floor(&cone, radius, 0.0, &x),
            project_with_jacobian(&cone, radius, &x)
        );
        // below the floor, near the axis: onto the disk; far out sideways: onto its circle
        let below = cone.axis * 1.0;
        assert_eq!(
            project_with_jacobian_floor(&cone, radius, floor, &below).region,
            ConeRegion::Floor
        );
        let (u, _) = {
            let t = if cone.axis.x.abs() < 0.9 {
                Vec3::x()
            } else {
                Vec3::y()
            };
            let u = cone.axis.cross(&t).normalize();
            (u, ())
        };
        let side = cone.axis * 0.5 + u * 3.0;
        let p = project_with_jacobian_floor(&cone, radius, floor, &side);
        assert_eq!(p.region, ConeRegion::FloorRim);
        assert!((p.point - (cone.axis * floor + u * (floor * 0.6f64.tan()))).norm() < 1e-12);
    }
}
