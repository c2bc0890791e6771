//! Cross-checks of the allocators against independent references:
//! - real-time (semi-smooth Newton on the dual) vs clarabel (interior point) on ≥ 10,000 random
//!   feasible problems, N = 2, 3, 4, 6, random geometry, cones 10°–45°, with/without thrust bounds;
//! - N = 2: the closed form vs the SOCP;
//! - infeasible wrenches: the soft problem, real-time vs clarabel;
//! - the closed form vs a dense 1-D search over the null-space coordinate of B (independent of the
//!   closed form's algebra: least squares + SVD null vector + direct cone tests) on ≥ 10,000 wrenches;
//! - force closure (Prop. 2) and the capability report against witnesses solved by an allocator.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use smqt::core::alloc::closed_form::{ClosedFormError, S2qtClosedForm};
use smqt::core::alloc::{
    Allocate, Allocation, AllocationStatus, AllocatorConfig, ClarabelAllocator, RealtimeAllocator,
};
use smqt::core::design::{self, CapabilityOptions, LoadAxis};
use smqt::core::model::{hummingbird, Attachment};
use smqt::core::{Mat6, ModelParams, Real, SmqtModel, Vec3, Vec6, Wrench};

// ---------------------------------------------------------------- random problems

fn unit_perp(a: &Vec3) -> (Vec3, Vec3) {
    let t = if a.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let u = a.cross(&t).normalize();
    (u, a.cross(&u))
}

/// A unit vector at angle `theta` from `axis`, azimuth `az`.
fn at_angle(axis: &Vec3, theta: Real, az: Real) -> Vec3 {
    let (u, v) = unit_perp(axis);
    axis * theta.cos() + (u * az.cos() + v * az.sin()) * theta.sin()
}

/// A random model: joints in a ±0.6 m box, cone axes within 30° of e₃, φ ∈ [10°, 45°],
/// λ_max ∈ [6, 16] N.
fn random_model<const N: usize>(rng: &mut ChaCha8Rng) -> SmqtModel<N> {
    loop {
        let mut p = ModelParams::<3>::s3qt();
        let tool = p.tool;
        let atts: [Attachment; N] = core::array::from_fn(|_| {
            let r = Vec3::new(
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.2..0.2),
            );
            let axis = at_angle(
                &Vec3::z(),
                rng.random_range(0.0..30f64.to_radians()),
                rng.random_range(0.0..6.3),
            );
            Attachment {
                r,
                p: axis,
                phi: rng.random_range(10f64.to_radians()..45f64.to_radians()),
            }
        });
        let quads = core::array::from_fn(|_| {
            let mut q = hummingbird();
            q.rotor_thrust_max = rng.random_range(1.5..4.0);
            q
        });
        p.tool = tool;
        let params = ModelParams::<N> {
            tool,
            quadrotors: quads,
            attachments: atts,
            gravity: 9.81,
            tip: Vec3::new(0.8, 0.0, 0.0),
        };
        if let Ok(m) = SmqtModel::new(params) {
            // keep joints well apart (conditioning of B)
            let mut ok = true;
            for i in 0..N {
                for j in 0..i {
                    ok &= (m.r(i) - m.r(j)).norm() > 0.15;
                }
            }
            if ok {
                return m;
            }
        }
    }
}

/// A random Γᵢ inside cone i: angle fraction near the rim half of the time, magnitude ≤ 0.95 λ.
fn random_gamma_in_cone<const N: usize>(rng: &mut ChaCha8Rng, m: &SmqtModel<N>, i: usize) -> Vec3 {
    let c = &m.cones()[i];
    let frac: Real = if rng.random_bool(0.5) {
        rng.random_range(0.9..0.999)
    } else {
        rng.random_range(0.0..0.9)
    };
    let dir = at_angle(&c.axis, frac * c.half_angle, rng.random_range(0.0..6.3));
    dir * rng.random_range(0.5..0.95 * m.thrust_max()[i])
}

fn random_config<const N: usize>(rng: &mut ChaCha8Rng, limits: bool) -> AllocatorConfig<N> {
    let mut c = AllocatorConfig::<N> {
        thrust_limits: limits,
        ..Default::default()
    };
    if rng.random_bool(0.3) {
        for w in c.weights.iter_mut() {
            *w = rng.random_range(0.5..2.0);
        }
    }
    c
}

// ---------------------------------------------------------------- checks

fn cone_res<const N: usize>(m: &SmqtModel<N>, i: usize, g: &Vec3) -> Real {
    // eq. (1) written out, independent of the model's helper
    let c = &m.cones()[i];
    c.axis.dot(g) - g.norm() * c.half_angle.cos()
}

fn wrench_of<const N: usize>(m: &SmqtModel<N>, g: &[Vec3; N]) -> Wrench {
    let mut w = Wrench::zero();
    for (i, gi) in g.iter().enumerate() {
        w.force += gi;
        w.moment += m.r(i).cross(gi);
    }
    w
}

fn max_abs(w: &Wrench) -> Real {
    w.to_vector().amax()
}

fn assert_feasible<const N: usize>(m: &SmqtModel<N>, limits: bool, a: &Allocation<N>, what: &str) {
    for i in 0..N {
        let g = &a.gammas[i];
        assert!(g.iter().all(|x| x.is_finite()), "{what}: non-finite Γ");
        assert!(
            cone_res(m, i, g) >= -1e-9,
            "{what}: cone {i} violated by {}",
            cone_res(m, i, g)
        );
        if limits {
            assert!(
                g.norm() <= m.thrust_max()[i] + 1e-9,
                "{what}: thrust {i} {} > {}",
                g.norm(),
                m.thrust_max()[i]
            );
        }
    }
}

/// Both allocators' answers to the feasible wrench `w`: both `Optimal`, the real-time one inside
/// every cone and bound and meeting `w` to 1e-8.
fn both_optimal<const N: usize>(
    m: &SmqtModel<N>,
    limits: bool,
    w: &Wrench,
    rt: &mut RealtimeAllocator<N>,
    cl: &mut ClarabelAllocator<N>,
    tag: &str,
) -> (Allocation<N>, Allocation<N>) {
    let a = rt.allocate(w);
    let b = cl.allocate(w);
    assert_eq!(
        a.status,
        AllocationStatus::Optimal,
        "{tag}: real-time {a:?}"
    );
    assert_eq!(b.status, AllocationStatus::Optimal, "{tag}: clarabel {b:?}");
    assert_feasible(m, limits, &a, &format!("{tag} real-time"));
    let ra = max_abs(&(wrench_of(m, &a.gammas) - *w));
    assert!(ra <= 1e-8, "{tag}: real-time wrench residual {ra}");
    (a, b)
}

#[derive(Default, Debug)]
struct Counts {
    problems: usize,
    cone_active: usize,
    cone_inactive: usize,
    bound_active: usize,
    closed_form: usize,
}

/// Feasible problems for one N: real-time vs clarabel (and the closed form for N = 2).
fn feasible_batch<const N: usize>(seed: u64, problems: usize) -> Counts {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut counts = Counts::default();
    let mut k = 0;
    while counts.problems < problems {
        k += 1;
        let m = random_model::<N>(&mut rng);
        let limits = rng.random_bool(0.5);
        let cfg = random_config::<N>(&mut rng, limits);
        let mut rt = RealtimeAllocator::new(&m, cfg).unwrap();
        let mut cl = ClarabelAllocator::new(m, cfg).expect("clarabel setup");
        let cf = (N == 2).then(|| {
            let p = m.params();
            let p2 = ModelParams::<2> {
                tool: p.tool,
                quadrotors: [p.quadrotors[0], p.quadrotors[1]],
                attachments: [p.attachments[0], p.attachments[1]],
                gravity: p.gravity,
                tip: p.tip,
            };
            let m2 = SmqtModel::new(p2).expect("same model");
            S2qtClosedForm::new(
                &m2,
                &AllocatorConfig {
                    weights: [cfg.weights[0], cfg.weights[1]],
                    thrust_limits: limits,
                    ..AllocatorConfig::default()
                },
            )
            .unwrap()
        });
        // several wrenches per model, each made feasible by construction
        for _ in 0..5 {
            let g0: [Vec3; N] = core::array::from_fn(|i| random_gamma_in_cone(&mut rng, &m, i));
            let w = wrench_of(&m, &g0);
            let tag = format!("N={N} problem {k} w={w:?}");
            let (a, b) = both_optimal(&m, limits, &w, &mut rt, &mut cl, &tag);
            assert_feasible(&m, limits, &b, &format!("{tag} clarabel"));
            let rb = max_abs(&(wrench_of(&m, &b.gammas) - w));
            assert!(rb <= 1e-8, "{tag}: clarabel wrench residual {rb}");
            let rel = (a.objective - b.objective).abs() / b.objective.abs().max(1e-12);
            assert!(
                rel <= 1e-7,
                "{tag}: objective {} vs {} (rel {rel})",
                a.objective,
                b.objective
            );
            for i in 0..N {
                let d = (a.gammas[i] - b.gammas[i]).norm();
                assert!(d <= 1e-5, "{tag}: Γ{i} differs by {d} N");
            }
            if let Some(db) = b.dual_bound {
                assert!(
                    db <= b.objective * (1.0 + 1e-7) + 1e-9,
                    "{tag}: dual bound {db}"
                );
            }
            if let Some(cf) = &cf {
                // the SOCP agrees with the closed form wherever it applies (always, here: w = BΓ⁰)
                let w2 = w;
                let s = cf
                    .solve(&w2)
                    .unwrap_or_else(|e| panic!("{tag}: closed form failed: {e}"));
                for i in 0..2 {
                    let d = (s.gammas[i] - b.gammas[i]).norm();
                    assert!(
                        d <= 1e-5,
                        "{tag}: closed form Γ{i} differs from clarabel by {d}"
                    );
                    let d = (s.gammas[i] - a.gammas[i]).norm();
                    assert!(
                        d <= 1e-6,
                        "{tag}: closed form Γ{i} differs from real-time by {d}"
                    );
                }
                counts.closed_form += 1;
            }
            let active = (0..N).any(|i| cone_res(&m, i, &b.gammas[i]) < 1e-6 * b.gammas[i].norm());
            if active {
                counts.cone_active += 1;
            } else {
                counts.cone_inactive += 1;
            }
            if limits && (0..N).any(|i| b.gammas[i].norm() > m.thrust_max()[i] * (1.0 - 1e-6)) {
                counts.bound_active += 1;
            }
            counts.problems += 1;
        }
    }
    counts
}

#[test]
fn feasible_realtime_vs_clarabel_n2() {
    let c = feasible_batch::<2>(2, 2600);
    eprintln!("N=2 {c:?}");
    assert!(c.cone_active > 200 && c.cone_inactive > 200 && c.closed_form == c.problems);
}

#[test]
fn feasible_realtime_vs_clarabel_n3() {
    let c = feasible_batch::<3>(3, 2600);
    eprintln!("N=3 {c:?}");
    assert!(
        c.cone_active > 200 && c.cone_inactive > 200 && c.bound_active > 10,
        "{c:?}"
    );
}

#[test]
fn feasible_realtime_vs_clarabel_n4() {
    let c = feasible_batch::<4>(4, 2600);
    eprintln!("N=4 {c:?}");
    assert!(
        c.cone_active > 200 && c.cone_inactive > 200 && c.bound_active > 10,
        "{c:?}"
    );
}

#[test]
fn feasible_realtime_vs_clarabel_n6() {
    let c = feasible_batch::<6>(6, 2600);
    eprintln!("N=6 {c:?}");
    assert!(c.cone_active > 200 && c.cone_inactive > 200, "{c:?}");
}

// ---------------------------------------------------------------- infeasible wrenches

#[derive(Default, Debug)]
struct InfeasibleCounts {
    infeasible: usize,
    max_iterations: usize,
}

fn infeasible_batch<const N: usize>(
    seed: u64,
    problems: usize,
    max_iterations: u32,
) -> InfeasibleCounts {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut stats = InfeasibleCounts::default();
    for k in 0..problems {
        let m = random_model::<N>(&mut rng);
        let limits = rng.random_bool(0.5);
        let mut cfg = random_config::<N>(&mut rng, limits);
        cfg.max_iterations = max_iterations;
        let mut rt = RealtimeAllocator::new(&m, cfg).unwrap();
        let mut cl = ClarabelAllocator::new(m, cfg).expect("clarabel setup");
        let g0: [Vec3; N] = core::array::from_fn(|i| random_gamma_in_cone(&mut rng, &m, i));
        let mut w = wrench_of(&m, &g0);
        // push it out: a large sideways/upward force, a moment, or too much thrust
        match k % 3 {
            0 => {
                w.force += Vec3::new(
                    rng.random_range(-30.0..30.0),
                    rng.random_range(-30.0..30.0),
                    0.0,
                )
            }
            1 => {
                w.moment += Vec3::new(
                    rng.random_range(-8.0..8.0),
                    rng.random_range(-8.0..8.0),
                    rng.random_range(-8.0..8.0),
                )
            }
            _ => w.force.z = -w.force.z.abs() - 5.0,
        }
        let tag = format!("N={N} infeasible {k} w={w:?}");
        let a = rt.allocate(&w);
        let b = cl.allocate(&w);
        assert_feasible(&m, limits, &a, &format!("{tag} real-time"));
        assert_feasible(&m, limits, &b, &format!("{tag} clarabel"));
        if a.status == AllocationStatus::MaxIterations {
            // the real-time solver's iteration bound: counted (and bounded) by the caller
            stats.max_iterations += 1;
            continue;
        }
        assert_eq!(
            a.status == AllocationStatus::Optimal,
            b.status == AllocationStatus::Optimal,
            "{tag}: {:?} vs {:?}",
            a.status,
            b.status
        );
        if b.status == AllocationStatus::BestEffort {
            stats.infeasible += 1;
            assert_eq!(a.status, AllocationStatus::BestEffort, "{tag}");
            let d = max_abs(&(a.residual - b.residual));
            assert!(
                d <= 1e-6,
                "{tag}: residuals differ by {d}: {:?} vs {:?}",
                a.residual,
                b.residual
            );
        }
    }
    stats
}

#[test]
fn infeasible_soft_problem_realtime_vs_clarabel() {
    // with a generous iteration bound every real-time answer must converge and match clarabel
    let it = 500;
    let n2 = infeasible_batch::<2>(12, 400, it);
    let n3 = infeasible_batch::<3>(13, 400, it);
    let n4 = infeasible_batch::<4>(14, 300, it);
    let n6 = infeasible_batch::<6>(16, 300, it);
    eprintln!("infeasible (bound {it}): N=2 {n2:?}, N=3 {n3:?}, N=4 {n4:?}, N=6 {n6:?}");
    assert!(
        n2.infeasible > 300 && n3.infeasible > 200 && n4.infeasible > 150 && n6.infeasible > 100
    );
    let mi = n2.max_iterations + n3.max_iterations + n4.max_iterations + n6.max_iterations;
    assert_eq!(mi, 0, "MaxIterations with a bound of {it}");
    // with the default bound (200) a MaxIterations answer is allowed (defined and feasible, checked
    // above): report how often it happens
    let d = AllocatorConfig::<2>::default().max_iterations;
    let m2 = infeasible_batch::<2>(12, 400, d);
    let m3 = infeasible_batch::<3>(13, 400, d);
    let m4 = infeasible_batch::<4>(14, 300, d);
    let m6 = infeasible_batch::<6>(16, 300, d);
    eprintln!("infeasible (default bound {d}): N=2 {m2:?}, N=3 {m3:?}, N=4 {m4:?}, N=6 {m6:?}");
}

#[test]
fn non_finite_wrench_gives_error_and_a_safe_command() {
    let m = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let mut cl = ClarabelAllocator::new(m, AllocatorConfig::default()).unwrap();
    for bad in [Real::NAN, Real::INFINITY, Real::NEG_INFINITY] {
        let w = Wrench::new(Vec3::new(0.0, bad, 10.0), Vec3::zeros());
        let a = cl.allocate(&w);
        assert_eq!(a.status, AllocationStatus::Error);
        assert_feasible(&m, true, &a, "safe command");
    }
}

// ---------------------------------------------------------------- closed form vs dense search

/// The independent reference: the solution line of BΓ = w from least squares and the SVD null
/// vector of B (6×6, rank 5), searched densely in its coordinate t with eq. (1) tested directly.
struct LineRef {
    base: [Vec3; 2],
    dir: [Vec3; 2],
    /// |B Γ_ls − w| (the part of w that no Γ produces)
    ls_residual: Real,
}

fn line_reference(m: &SmqtModel<2>, w: &Wrench) -> LineRef {
    let mut b = Mat6::zeros();
    for i in 0..2 {
        let r = m.r(i);
        for k in 0..3 {
            b[(k, 3 * i + k)] = 1.0;
            let e = Vec3::ith(k, 1.0);
            let c = r.cross(&e);
            for j in 0..3 {
                b[(3 + j, 3 * i + k)] = c[j];
            }
        }
    }
    let wv: Vec6 = w.to_vector();
    // null vector: the eigenvector of BᵀB with the smallest eigenvalue; particular solution from
    // the positive definite (BᵀB + n nᵀ) x = Bᵀw (nalgebra's SVD solve was not accurate enough here)
    let btb = b.transpose() * b;
    let eig = btb.symmetric_eigen();
    let kmin = eig.eigenvalues.imin();
    let nvec: Vec6 = eig.eigenvectors.column(kmin).into_owned();
    let x = (btb + nvec * nvec.transpose())
        .lu()
        .solve(&(b.transpose() * wv))
        .expect("regular");
    let ls_residual = (b * x - wv).norm();
    LineRef {
        base: [Vec3::new(x[0], x[1], x[2]), Vec3::new(x[3], x[4], x[5])],
        dir: [
            Vec3::new(nvec[0], nvec[1], nvec[2]),
            Vec3::new(nvec[3], nvec[4], nvec[5]),
        ],
        ls_residual,
    }
}

impl LineRef {
    fn gammas(&self, t: Real) -> [Vec3; 2] {
        [
            self.base[0] + self.dir[0] * t,
            self.base[1] + self.dir[1] * t,
        ]
    }
    /// cone-i margin (concave in t)
    fn margin_i(&self, m: &SmqtModel<2>, i: usize, t: Real) -> Real {
        let g = self.gammas(t);
        cone_res(m, i, &g[i])
    }
    fn margin(&self, m: &SmqtModel<2>, t: Real) -> Real {
        self.margin_i(m, 0, t).min(self.margin_i(m, 1, t))
    }
}

/// Maximise a concave function on [lo, hi]: dense grid, then golden section around the best point.
fn maximise(f: impl Fn(Real) -> Real, lo: Real, hi: Real) -> (Real, Real) {
    let n = 2000;
    let mut best = (lo, f(lo));
    for k in 0..=n {
        let t = lo + (hi - lo) * k as Real / n as Real;
        let v = f(t);
        if v > best.1 {
            best = (t, v);
        }
    }
    let h = (hi - lo) / n as Real;
    let (mut a, mut b) = (best.0 - h, best.0 + h);
    let gr = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..200 {
        let c = b - gr * (b - a);
        let d = a + gr * (b - a);
        if f(c) > f(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let t = 0.5 * (a + b);
    (t, f(t))
}

/// The end of {f ≥ 0} between `inside` (f ≥ 0) and `outside` (f < 0), by bisection.
fn boundary(f: impl Fn(Real) -> Real, mut inside: Real, mut outside: Real) -> Real {
    for _ in 0..200 {
        let mid = 0.5 * (inside + outside);
        if f(mid) >= 0.0 {
            inside = mid;
        } else {
            outside = mid;
        }
    }
    inside
}

#[derive(Default, Debug)]
struct SearchCounts {
    wrenches: usize,
    feasible: usize,
    infeasible: usize,
    zeta_nonzero: usize,
    moment: usize,
    ambiguous: usize,
}

fn search_batch(
    m: &SmqtModel<2>,
    rng: &mut ChaCha8Rng,
    n: usize,
    paper: bool,
    c: &mut SearchCounts,
) {
    let cf = S2qtClosedForm::paper(m);
    let hover = m.hover_wrench();
    for _ in 0..n {
        // random wrench around hover; a joint-line moment in 10% of the cases
        let mut g0 = [Vec3::zeros(); 2];
        for g in g0.iter_mut() {
            *g = Vec3::new(
                rng.random_range(-8.0..8.0),
                rng.random_range(-6.0..6.0),
                rng.random_range(-2.0..14.0),
            );
        }
        let mut w = wrench_of(m, &g0);
        if rng.random_bool(0.3) {
            w = hover
                + Wrench::new(
                    Vec3::new(rng.random_range(-12.0..12.0), 0.0, 0.0),
                    Vec3::zeros(),
                );
        }
        let with_moment = rng.random_bool(0.1);
        if with_moment {
            let u = (m.r(1) - m.r(0)).normalize();
            w.moment += u * rng.random_range(-2.0..2.0);
        }
        c.wrenches += 1;
        let line = line_reference(m, &w);
        let got = cf.solve(&w);
        if line.ls_residual > 1e-6 {
            c.moment += 1;
            match got {
                Err(ClosedFormError::MomentAboutJointLine { moment, .. }) => {
                    if paper {
                        // geometry (9): the joint line is the N axis through the centre of mass
                        assert!(
                            (moment - w.moment.x).abs() < 1e-9,
                            "{moment} vs {}",
                            w.moment.x
                        );
                    }
                }
                other => panic!("w={w:?}: expected the joint-line moment, got {other:?}"),
            }
            continue;
        }
        // the feasible ray can start far out when the joint line is steep (direction inside a cone)
        let span = 1e4 * (1.0 + w.norm());
        let (tm, vm) = maximise(|t| line.margin(m, t), -span, span);
        let scale = 1.0 + w.norm();
        if vm.abs() < 1e-9 * scale {
            c.ambiguous += 1;
            continue;
        }
        if vm < 0.0 {
            c.infeasible += 1;
            let e = match got {
                Err(e) => e,
                Ok(s) => panic!("w={w:?}: search finds none (max margin {vm}), closed form {s:?}"),
            };
            let reach_i = |i: usize| maximise(|t| line.margin_i(m, i, t), -span, span).1 >= 0.0;
            match e {
                ClosedFormError::EmptyConeInterval { i, .. }
                | ClosedFormError::OppositeNappe { i } => {
                    assert!(!reach_i(i), "w={w:?}: {e:?} but the line meets cone {i}")
                }
                ClosedFormError::AlongLineOutOfReach { .. } => {
                    assert!(
                        reach_i(0) && reach_i(1),
                        "w={w:?}: {e:?} but a cone alone is missed"
                    )
                }
                other => panic!("w={w:?}: unexpected {other:?}"),
            }
            continue;
        }
        c.feasible += 1;
        let s = got.unwrap_or_else(|e| {
            panic!("w={w:?}: search finds t={tm} (margin {vm}), closed form says {e}")
        });
        // feasible interval ends, then the objective minimum in it (convex: unconstrained minimiser clamped)
        let lo = boundary(|t| line.margin(m, t), tm, -span);
        let hi = boundary(|t| line.margin(m, t), tm, span);
        let obj = |t: Real| {
            let g = line.gammas(t);
            0.5 * (g[0].norm_squared() + g[1].norm_squared())
        };
        let (t_free, _) = maximise(|t| -obj(t), -span, span);
        let t_ref = t_free.clamp(lo, hi);
        let g_ref = line.gammas(t_ref);
        for (i, gr) in g_ref.iter().enumerate() {
            let d = (gr - s.gammas[i]).norm();
            assert!(
                d < 1e-6 * scale,
                "w={w:?}: Γ{i} {:?} vs search {:?} ({d})",
                s.gammas[i],
                gr
            );
        }
        if s.zeta.abs() > 1e-6 {
            c.zeta_nonzero += 1;
        }
    }
}

#[test]
fn closed_form_vs_dense_search() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let mut c = SearchCounts::default();
    // the paper's geometry (9), the prototype (joint line 5 cm above the centre of mass), and
    // random geometries with cone axes not perpendicular to the joint line
    let ideal = SmqtModel::new(ModelParams::<2>::s2qt_ideal()).unwrap();
    search_batch(&ideal, &mut rng, 4000, true, &mut c);
    let proto = SmqtModel::new(ModelParams::<2>::s2qt_prototype()).unwrap();
    search_batch(&proto, &mut rng, 2000, false, &mut c);
    for _ in 0..40 {
        let m = random_model::<2>(&mut rng);
        search_batch(&m, &mut rng, 120, false, &mut c);
    }
    eprintln!("{c:?}");
    assert!(c.wrenches >= 10_000);
    assert!(c.feasible > 2000 && c.infeasible > 2000 && c.zeta_nonzero > 300 && c.moment > 500);
    assert!(c.ambiguous < c.wrenches / 1000, "{c:?}");
}

// ---------------------------------------------------------------- Prop. 2 and the capability report

/// Witness: with closure, every ±axis wrench (large) is produced by an allocator without thrust limits.
fn axis_wrenches_producible<const N: usize>(m: &SmqtModel<N>) -> Vec<bool> {
    let cfg = AllocatorConfig::<N> {
        thrust_limits: false,
        ..Default::default()
    };
    let mut cl = ClarabelAllocator::new(*m, cfg).unwrap();
    let mut out = Vec::new();
    for k in 0..6 {
        for s in [1.0, -1.0] {
            let mut v = Vec6::zeros();
            v[k] = 50.0 * s;
            out.push(cl.allocate(&Wrench::from_vector(&v)).status == AllocationStatus::Optimal);
        }
    }
    out
}

#[test]
fn force_closure_presets_and_a_too_narrow_case() {
    let s3 = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let fc = design::force_closure(&s3).unwrap();
    assert!(fc.holds && fc.rank == 6 && fc.internal_force_margin > 1e-3);
    assert!(axis_wrenches_producible(&s3).iter().all(|x| *x));
    // cone axes tilted 30° outward, φ = 65°: the outward-horizontal internal force needs φ ≥ 60°
    let am = fc.angle_margin.unwrap();
    assert!((am.to_degrees() - 5.0).abs() < 1e-4, "{}", am.to_degrees());

    let s2 = SmqtModel::new(ModelParams::<2>::s2qt_prototype()).unwrap();
    let fc = design::force_closure(&s2).unwrap();
    assert!(!fc.holds && fc.rank == 5 && fc.angle_margin.is_none());

    // Too narrow: S3QT with φ = 55°. Each cone then reaches at most 30° + 55° = 85° from the
    // vertical, so every thrust has a downward component (Γ_z ≥ cos 85° |Γ| > 0): ΣΓ_z = 0 forces
    // Γ = 0, no internal force exists, and no upward (−D) force can be produced at all.
    let mut p = ModelParams::<3>::s3qt();
    for a in p.attachments.iter_mut() {
        a.phi = 55f64.to_radians();
    }
    let narrow = SmqtModel::new(p).unwrap();
    let fc = design::force_closure(&narrow).unwrap();
    assert!(!fc.holds && fc.rank == 6 && fc.internal_force_margin < 1e-8);
    let ok = axis_wrenches_producible(&narrow);
    assert!(!ok[5], "an upward force must be impossible"); // index 5 = −F_D
                                                           // it would need 5° more
    let am = fc.angle_margin.unwrap();
    assert!((am.to_degrees() + 5.0).abs() < 1e-4, "{}", am.to_degrees());
}

#[test]
fn capability_s2qt_anchor() {
    let m = SmqtModel::new(ModelParams::<2>::s2qt_prototype()).unwrap();
    let weight = m.mass_total() * m.gravity();
    let opts = CapabilityOptions {
        max_tilt: 10f64.to_radians(),
        tilt_steps: 3,
    };
    let rep = design::capability(&m, &opts).unwrap();
    let n = rep.get(LoadAxis::ForceN, 1).unwrap();
    let level = n.level.unwrap();
    assert!(
        (level - 32f64.to_radians().tan() * weight).abs() < 1e-6,
        "{level}"
    );
    let tilted = n.tilted.unwrap();
    assert!(
        (tilted.value - 42f64.to_radians().tan() * weight).abs() < 1e-5,
        "{tilted:?}"
    );
    eprintln!(
        "S2QT prototype: N force level {level:.3} N, pitched 10° {:.3} N (paper ≈ 14 N)",
        tilted.value
    );
    // the prototype's tip and centre of mass are below the joint line: no E force level
    assert!(rep.get(LoadAxis::ForceE, 1).unwrap().level.unwrap() < 1e-9);

    // witness with an allocator: 0.999 × the level figure is produced, 1.001 × is not
    let mut cl = ClarabelAllocator::new(m, AllocatorConfig::default()).unwrap();
    let hold = |alpha: Real| {
        let f = Vec3::new(alpha, 0.0, weight);
        let mom = m.first_moment().cross(&Vec3::z()) * m.gravity()
            + m.tip().cross(&Vec3::new(alpha, 0.0, 0.0));
        Wrench::new(f, mom)
    };
    assert_eq!(
        cl.allocate(&hold(0.999 * level)).status,
        AllocationStatus::Optimal
    );
    assert_eq!(
        cl.allocate(&hold(1.001 * level)).status,
        AllocationStatus::BestEffort
    );
}

// ---------------------------------------------------------------- least axial thrust

/// `random_model` with a least axial thrust cᵢ on every quadrotor, from 0.1 to 0.8 of the largest
/// the model accepts (4 f_max cos φᵢ).
fn random_model_with_floor<const N: usize>(rng: &mut ChaCha8Rng) -> SmqtModel<N> {
    let m = random_model::<N>(rng);
    let mut p = *m.params();
    for i in 0..N {
        let max = m.thrust_max()[i] * m.cones()[i].cos;
        p.quadrotors[i].min_axial_thrust = rng.random_range(0.1..0.8) * max;
    }
    SmqtModel::new(p).expect("floors inside the accepted range")
}

/// Real-time (the floor's closed-form projection, `cone::project_with_jacobian_floor`) against
/// clarabel (the floor as one linear row `p_iᵀΓ_i ≥ c_i`, interior point, not polished) on random
/// feasible problems with a least axial thrust on every quadrotor. Tolerances from clarabel's
/// unpolished accuracy: its answer stops near a 1e-8 scaled residual, so the objective agrees
/// closely (measured ≤ 4.3e-8 relative; bound 1e-6, the sharp check) while Γ, whose error enters
/// the objective only to second order, is looser (measured up to 2.0e-3 N; bound 5e-3 N); the real-time answer
/// meets the wrench to 1e-8 and every floor to 1e-9 N. Counts how often a floor is active at the
/// optimum (the new pieces of the projection are exercised, not just present).
fn floor_batch<const N: usize>(seed: u64, problems: usize) -> (usize, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut done, mut floor_active) = (0, 0);
    let mut worst: (Real, Real) = (0.0, 0.0);
    while done < problems {
        let m = random_model_with_floor::<N>(&mut rng);
        let limits = rng.random_bool(0.5);
        let cfg = random_config::<N>(&mut rng, limits);
        let mut rt = RealtimeAllocator::new(&m, cfg).unwrap();
        let mut cl = ClarabelAllocator::new(m, cfg).expect("clarabel setup");
        let floors = m.min_axial_thrust();
        for _ in 0..5 {
            // a feasible wrench: every Γ⁰ᵢ in its cone, above its floor, inside its ball
            let g0: [Vec3; N] = core::array::from_fn(|i| loop {
                let g = random_gamma_in_cone(&mut rng, &m, i);
                if m.cones()[i].axis.dot(&g) >= floors[i] {
                    break g;
                }
            });
            let w = wrench_of(&m, &g0);
            let tag = format!("N={N} problem {done} w={w:?}");
            let (a, b) = both_optimal(&m, limits, &w, &mut rt, &mut cl, &tag);
            let mut active = false;
            #[allow(clippy::needless_range_loop)]
            // i indexes four arrays of the model and both answers
            for i in 0..N {
                let axial = m.cones()[i].axis.dot(&a.gammas[i]);
                assert!(
                    axial >= floors[i] - 1e-9,
                    "{tag}: Γ{i} axial {axial} < {}",
                    floors[i]
                );
                active |= axial <= floors[i] + 1e-6;
                let d = (a.gammas[i] - b.gammas[i]).norm();
                assert!(d <= 5e-3, "{tag}: Γ{i} differs by {d} N");
                worst.0 = worst.0.max(d);
            }
            let rel = (a.objective - b.objective).abs() / b.objective.abs().max(1e-12);
            assert!(
                rel <= 1e-6,
                "{tag}: objective {} vs {} (rel {rel})",
                a.objective,
                b.objective
            );
            worst.1 = worst.1.max(rel);
            floor_active += usize::from(active);
            done += 1;
        }
    }
    eprintln!(
        "N={N}: largest Γ difference {:.2e} N, objective {:.2e} relative",
        worst.0, worst.1
    );
    (done, floor_active)
}

#[test]
fn least_axial_thrust_realtime_vs_clarabel() {
    let (n3, a3) = floor_batch::<3>(31, 600);
    let (n4, a4) = floor_batch::<4>(41, 600);
    eprintln!("N=3: {a3} of {n3} with a floor active; N=4: {a4} of {n4}");
    assert!(a3 > 100 && a4 > 100, "floors active: {a3}, {a4}");
}
