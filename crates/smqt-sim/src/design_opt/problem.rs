//! The design problem the outer search sees: a point $x\in[0,1]^d$ of the normalised decision
//! space, decoded into N attachments, and its cost (lower is better).
//!
//! ## Decision variables
//! Each *free* attachment (all N without symmetry, the first with `rotational`, the first N/2
//! with `mirror`) has six variables in this order: $r_x, r_y, r_z$ (m), the cone axis' tilt $t$
//! from the tool's D axis and azimuth $a$ from N towards E (rad), with
//! $p = (\sin t\cos a,\ \sin t\sin a,\ \cos t)$, and the half-angle $\phi$ (rad). A variable
//! whose range is a single value is fixed and not searched. Variable $j$ with range
//! $[\ell_j, h_j]$ is $\ell_j + x_j (h_j - \ell_j)$. The others follow by symmetry:
//! `rotational`: $r_i = R_z(2\pi i/N)\,r_1$, $p_i = R_z(2\pi i/N)\,p_1$, $\phi_i = \phi_1$;
//! `mirror`: $r_{i+N/2} = S r_i$, $p_{i+N/2} = S p_i$, $S = \operatorname{diag}(1,-1,1)$.
//!
//! ## Cost and constraints
//! Box bounds are kept by **repair** (the point is mapped into $[0,1]^d$ before decoding: PSO
//! clamps, CMA-ES reflects, [`reflect`]), because a box is cheap to repair exactly and a repaired
//! point is a real design. The other constraints are not boxes and have no cheap repair, so they
//! are **penalties** in tiers, each graded inside its tier, so that every violating design ranks
//! below every feasible one and a worse kind of violation below a lesser one (a search drifting
//! out of a geometric constraint to ease a closure deficit would otherwise gain):
//! $$c(x) = \begin{cases} -F_{\text{guar}}(x) \le 0 & \text{feasible, hovers (N)}\\
//! 0 & \text{feasible, cannot hover level}\\
//! 1 + (\varepsilon - m)/(\pi/2) & \text{only a front's margin floor } \varepsilon \text{ missed}\\
//! 2 + \delta_{\text{closure}}/(\pi/2) & \text{geometry kept, no force closure (required)}\\
//! 3 + v(x) & \text{a geometric constraint violated}\\
//! 6 & \text{model invalid or solver failure,}\end{cases}$$
//! $$v = \frac{\max(0,\ s_{\min} - \min_{i<j}|r_i - r_j|)}{s_{\min}} +
//!   \frac{(\rho_i + \rho_j - |r_i - r_j|)^+}{\rho_i + \rho_j}\Big|_{\text{disks }i,j\text{ can touch}}:$$
//! the separation deficit and, for the first pair whose rotor disks can touch inside their cones
//! ([`super::clearance`], with `constraints.rotor_radius`), the overlap of their enclosing balls
//! (≥ 10⁻³); $\delta_{\text{closure}}$ is the widening of every cone that would give closure
//! (π/2 when none does); $m$ the closure margin ([`Goal`]). A design violating a geometric
//! constraint is not solved at all (its SOCPs are skipped).

use smqt_core::design::{self, WeightedDirection};
use smqt_core::model::{Attachment, ModelParams};
use smqt_core::{Real, Rot3, SmqtModel, Vec3};

use super::clearance::{footprints_touch, Footprint};
use super::outline::Outline;
use super::spec::{DesignFile, DirectionKind, Symmetry};

/// The penalty tiers of the module doc: each graded term is in [0, 1] (the geometric sum up to
/// 2 for two terms), so a tier's worst stays below the next tier's best.
const BELOW_FLOOR: Real = 1.0;
const NO_CLOSURE: Real = 2.0;
const GEOMETRY: Real = 3.0;
const INVALID: Real = 6.0;

/// Variables per free attachment: r_x, r_y, r_z, tilt, azimuth, φ.
pub const SLOTS: usize = 6;
/// Names of the slots (for reports: which bound binds).
pub const SLOT_NAMES: [&str; SLOTS] = ["r_x", "r_y", "r_z", "tilt", "azimuth", "phi"];

/// One searched variable: free attachment `generator`, slot (index in [`SLOT_NAMES`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variable {
    /// Which free attachment (0-based).
    pub generator: usize,
    /// Which slot of [`SLOT_NAMES`].
    pub slot: usize,
}

/// What a search maximises (the Pareto front's ε-constraint searches, [`super::front`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Goal {
    /// The guaranteed tip force (the design file's objective).
    Force,
    /// The guaranteed tip force with the force-closure margin at least `floor` (rad): a design
    /// below it costs $1 + (\text{floor} - m)/(\pi/2)$ (graded, ranked below every feasible one).
    ForceWithMargin {
        /// The least closure margin (rad).
        floor: Real,
    },
    /// The force-closure margin $m$ alone (cost $-m$ in radians; a design without closure is
    /// penalised by the widening it needs, as with `force_closure = true`).
    Margin,
}

/// The decoded and scored design problem for N quadrotors.
#[derive(Clone, Debug)]
pub struct Problem<const N: usize> {
    base: ModelParams<N>,
    symmetry: Symmetry,
    lo: [Real; SLOTS],
    hi: [Real; SLOTS],
    generators: usize,
    /// The searched variables, in the order of $x$.
    pub variables: Vec<Variable>,
    /// The objective's directions (world NED, unit) and weights.
    pub directions: Vec<WeightedDirection>,
    min_separation: Real,
    force_closure: bool,
    rotor_radius: Option<Real>,
    /// What the search maximises (default [`Goal::Force`]).
    pub goal: Goal,
    /// The tool outline the joint points lie on, if the file gives one.
    outline: Option<Outline>,
}

/// One scored design.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// The cost of the module doc.
    pub cost: Real,
    /// The guaranteed tip force (N) when the design is feasible and hovers.
    pub guaranteed: Option<design::GuaranteedForce>,
    /// Smallest distance between two joint points (m).
    pub separation: Real,
    /// Force closure (verdict, $s^\star$) when it was checked (required by the file).
    pub closure: Option<(bool, Real)>,
    /// The force-closure angular margin (rad: every cone may narrow by it and closure holds),
    /// when the goal needs it and closure holds.
    pub margin: Option<Real>,
    /// Why the design is infeasible, if it is.
    pub infeasible: Option<String>,
}

/// Maps any real to [0, 1] by reflection at the bounds (a triangle wave of period 2): the
/// repair of CMA-ES samples (module doc). Continuous, the identity on [0, 1].
pub fn reflect(x: Real) -> Real {
    if !x.is_finite() {
        return 0.5;
    }
    let t = x.rem_euclid(2.0);
    if t <= 1.0 {
        t
    } else {
        2.0 - t
    }
}

/// Maps any real to [0, 1) by wrapping (period 1): the repair of a periodic variable (an
/// outline's arc-length fraction), whose ends are the same design — reflecting it would put an artificial wall where there is none.
pub fn wrap(x: Real) -> Real {
    if !x.is_finite() {
        return 0.5;
    }
    x.rem_euclid(1.0)
}

fn axis_of(tilt: Real, azimuth: Real) -> Vec3 {
    Vec3::new(
        tilt.sin() * azimuth.cos(),
        tilt.sin() * azimuth.sin(),
        tilt.cos(),
    )
}

impl<const N: usize> Problem<N> {
    /// The problem of `file` over the base parameters `base` (tool, quadrotors, tip, gravity;
    /// its attachments are the start design). `file` must have been validated for N.
    pub fn new(file: &DesignFile, base: ModelParams<N>) -> Self {
        let b = &file.attachment;
        let d2r = |x: f64| x.to_radians();
        let outline = (!b.outline.is_empty()).then(|| Outline::new(&b.outline));
        // on an outline, slot 0 is the arc-length fraction s ∈ [0, 1] and slots 1, 2 are fixed
        let (r_min, r_max) = if outline.is_some() {
            ([0.0; 3], [1.0, 0.0, 0.0])
        } else {
            b.r_box()
        };
        let lo = [
            r_min[0],
            r_min[1],
            r_min[2],
            d2r(b.tilt_deg[0]),
            d2r(b.azimuth_deg[0]),
            d2r(b.phi_deg[0]),
        ];
        let hi = [
            r_max[0],
            r_max[1],
            r_max[2],
            d2r(b.tilt_deg[1]),
            d2r(b.azimuth_deg[1]),
            d2r(b.phi_deg[1]),
        ];
        let generators = match file.symmetry {
            Symmetry::None => N,
            Symmetry::Rotational => 1,
            Symmetry::Mirror => N / 2,
        };
        let mut variables = Vec::new();
        for generator in 0..generators {
            for slot in 0..SLOTS {
                if hi[slot] > lo[slot] {
                    variables.push(Variable { generator, slot });
                }
            }
        }
        let o = &file.objective;
        let unit = |w: &[f64; 3]| Vec3::new(w[0], w[1], w[2]).normalize();
        let directions = match o.directions {
            DirectionKind::Sphere => design::directions::fibonacci_sphere(o.points as usize),
            DirectionKind::Hemisphere => {
                design::directions::fibonacci_hemisphere(o.points as usize, &unit(&o.axis))
                    .unwrap_or_default()
            }
            DirectionKind::Tasks => Vec::new(),
        }
        .into_iter()
        .map(|direction| WeightedDirection {
            direction,
            weight: 1.0,
        })
        .chain(o.task.iter().map(|t| WeightedDirection {
            direction: unit(&t.direction),
            weight: t.weight,
        }))
        .collect();
        Self {
            base,
            symmetry: file.symmetry,
            lo,
            hi,
            generators,
            variables,
            directions,
            min_separation: file.constraints.min_separation,
            force_closure: file.constraints.force_closure,
            rotor_radius: file.constraints.rotor_radius,
            goal: Goal::Force,
            outline,
        }
    }

    /// Number of searched variables d.
    pub fn dimension(&self) -> usize {
        self.variables.len()
    }

    /// Whether variable `j` (of [`Self::variables`]) is periodic: the arc-length fraction on an
    /// outline. (An azimuth range of a whole turn is periodic too but is reflected, as it was
    /// when the shipped figures were made: wrapping it would change them.)
    pub fn is_periodic(&self, j: usize) -> bool {
        self.variables[j].slot == 0 && self.outline.is_some()
    }

    /// The repair of CMA-ES's sample `x` into $[0,1]^d$: [`wrap`] for the periodic variables,
    /// [`reflect`] for the others.
    pub fn repair(&self, x: &[Real]) -> Vec<Real> {
        x.iter()
            .enumerate()
            .map(|(j, v)| {
                if self.is_periodic(j) {
                    wrap(*v)
                } else {
                    reflect(*v)
                }
            })
            .collect()
    }

    /// The range of a variable (SI: m, rad).
    pub fn range(&self, v: &Variable) -> (Real, Real) {
        (self.lo[v.slot], self.hi[v.slot])
    }

    /// The start point: the base attachments' variables, projected into the bounds (free
    /// attachment k is the base's attachment k).
    pub fn start(&self) -> Vec<Real> {
        self.variables
            .iter()
            .map(|v| {
                let a = &self.base.attachments[v.generator];
                let p = a.p.normalize();
                let value = match (v.slot, &self.outline) {
                    (0, Some(o)) => o.project(&a.r).0,
                    (0..=2, _) => a.r[v.slot],
                    (3, _) => p.z.clamp(-1.0, 1.0).acos(),
                    (4, _) => {
                        // the azimuth turned by whole turns into the range, if it fits
                        let az = p.y.atan2(p.x);
                        let turn = 2.0 * core::f64::consts::PI;
                        let k = ((self.lo[4] - az) / turn).ceil();
                        az + k * turn
                    }
                    _ => a.phi,
                };
                let (lo, hi) = self.range(v);
                ((value - lo) / (hi - lo)).clamp(0.0, 1.0)
            })
            .collect()
    }

    /// The attachments of the point `x` (each coordinate clamped to [0, 1]).
    pub fn attachments(&self, x: &[Real]) -> [Attachment; N] {
        let mut vals = vec![self.lo; self.generators];
        for (v, xj) in self.variables.iter().zip(x) {
            let (lo, hi) = self.range(v);
            vals[v.generator][v.slot] = lo + xj.clamp(0.0, 1.0) * (hi - lo);
        }
        let gen = |k: usize| {
            let g = &vals[k.min(self.generators - 1)];
            Attachment {
                r: match &self.outline {
                    Some(o) => o.point(g[0]),
                    None => Vec3::new(g[0], g[1], g[2]),
                },
                p: axis_of(g[3], g[4]),
                phi: g[5],
            }
        };
        core::array::from_fn(|i| match self.symmetry {
            Symmetry::None => gen(i),
            Symmetry::Rotational => {
                let a = gen(0);
                let rz = Rot3::from_axis_angle(
                    &Vec3::z_axis(),
                    2.0 * core::f64::consts::PI * (i as Real) / (N as Real),
                );
                Attachment {
                    r: rz * a.r,
                    p: rz * a.p,
                    phi: a.phi,
                }
            }
            Symmetry::Mirror if i < N / 2 => gen(i),
            Symmetry::Mirror => {
                let a = gen(i - N / 2);
                let s = |v: Vec3| Vec3::new(v.x, -v.y, v.z);
                Attachment {
                    r: s(a.r),
                    p: s(a.p),
                    phi: a.phi,
                }
            }
        })
    }

    /// The model parameters of a set of attachments (the base's tool, quadrotors, tip, gravity).
    pub fn params(&self, attachments: [Attachment; N]) -> ModelParams<N> {
        let mut p = self.base;
        p.attachments = attachments;
        p
    }

    /// The base parameters (the start design).
    pub fn base(&self) -> &ModelParams<N> {
        &self.base
    }

    /// Scores the point `x` (module doc).
    pub fn evaluate(&self, x: &[Real]) -> Evaluation {
        self.evaluate_params(&self.params(self.attachments(x)))
    }

    /// Scores a full set of model parameters (the start design is scored this way too).
    pub fn evaluate_params(&self, params: &ModelParams<N>) -> Evaluation {
        let separation = min_separation(&params.attachments);
        let mut e = Evaluation {
            cost: INVALID,
            guaranteed: None,
            separation,
            closure: None,
            margin: None,
            infeasible: None,
        };
        // the geometric constraints first: graded, and a design violating one is not solved
        let mut v = 0.0;
        let mut why = Vec::new();
        let deficit = (self.min_separation - separation).max(0.0);
        if deficit > 0.0 {
            v += deficit / self.min_separation;
            why.push(format!(
                "joint points {separation:.4} m apart, less than constraints.min_separation = {} m",
                self.min_separation
            ));
        }
        if let Some(rotor) = self.rotor_radius {
            if let Some((i, j, overlap)) = disk_contact(params, rotor) {
                v += overlap;
                why.push(format!(
                    "the rotor disks of quadrotors {} and {} can touch inside their cones \
                     (constraints.rotor_radius = {rotor} m)",
                    i + 1,
                    j + 1
                ));
            }
        }
        if v > 0.0 {
            e.cost = GEOMETRY + v;
            e.infeasible = Some(why.join("; "));
            return e;
        }
        let model = match SmqtModel::new(*params) {
            Ok(m) => m,
            Err(err) => {
                e.infeasible = Some(format!("invalid model: {err}"));
                return e;
            }
        };
        if self.goal != Goal::Force {
            // the margin goals need closure and its margin
            match design::force_closure(&model) {
                Ok(c) if c.holds => {
                    let m = c.angle_margin.unwrap_or(0.0);
                    e.closure = Some((true, c.internal_force_margin));
                    e.margin = Some(m);
                    match self.goal {
                        Goal::Margin => {
                            e.cost = -m;
                            return e;
                        }
                        Goal::ForceWithMargin { floor } if m < floor => {
                            e.cost = BELOW_FLOOR + (floor - m) / core::f64::consts::FRAC_PI_2;
                            e.infeasible = Some(format!(
                                "force-closure margin {:.3} deg below the front's floor {:.3} deg",
                                m.to_degrees(),
                                floor.to_degrees()
                            ));
                            return e;
                        }
                        _ => {}
                    }
                }
                Ok(c) => {
                    e.closure = Some((false, c.internal_force_margin));
                    e.cost = NO_CLOSURE + deficit_of(Some(&c));
                    e.infeasible = Some("no force closure (the front's margin needs it)".into());
                    return e;
                }
                Err(err) => {
                    e.infeasible = Some(format!("force closure: {err}"));
                    return e;
                }
            }
        } else if self.force_closure {
            match design::force_closure_holds(&model) {
                Ok((holds, margin)) => {
                    e.closure = Some((holds, margin));
                    if !holds {
                        e.cost = NO_CLOSURE + closure_deficit(&model);
                        e.infeasible = Some("no force closure (constraints.force_closure)".into());
                        return e;
                    }
                }
                Err(err) => {
                    e.infeasible = Some(format!("force closure: {err}"));
                    return e;
                }
            }
        }
        match design::guaranteed_tip_force(&model, &Rot3::identity(), &self.directions) {
            Ok(Some(g)) => {
                e.cost = -g.value;
                e.guaranteed = Some(g);
            }
            Ok(None) => e.cost = 0.0,
            Err(err) => e.infeasible = Some(format!("objective: {err}")),
        }
        e
    }

    /// Whether `x`'s variables sit on a bound (within 1e-3 of the range): `(name, "lower" |
    /// "upper")` for the report, with the attachment number (1-based).
    pub fn active_bounds(&self, x: &[Real]) -> Vec<String> {
        self.variables
            .iter()
            .zip(x)
            .filter_map(|(v, xj)| {
                let side = if *xj <= 1e-3 {
                    "lower"
                } else if *xj >= 1.0 - 1e-3 {
                    "upper"
                } else {
                    return None;
                };
                Some(format!(
                    "attachment {} {} at its {side} bound",
                    v.generator + 1,
                    SLOT_NAMES[v.slot]
                ))
            })
            .collect()
    }
}

/// How far a design without force closure is from it, in (0, 1]: the widening $\delta$ of
/// every cone that would give closure (`design::force_closure`'s angular margin, bisected to
/// 1e-7 rad) over π/2; 1 when no widening does (rank B < 6, or not even half-space cones) or the
/// analysis fails. It falls to 0 as the design approaches closure: the penalty's gradient.
fn closure_deficit<const N: usize>(model: &SmqtModel<N>) -> Real {
    deficit_of(design::force_closure(model).ok().as_ref())
}

/// [`closure_deficit`] of an analysis already made (`None`: it failed).
fn deficit_of(c: Option<&design::ForceClosure>) -> Real {
    match c.and_then(|c| c.angle_margin) {
        Some(m) if m < 0.0 => (-m / core::f64::consts::FRAC_PI_2).clamp(1e-9, 1.0),
        // closure at δ = 0 within the bisection's tolerance: the least deficit
        Some(_) => 1e-9,
        None => 1.0,
    }
}

/// The first pair of quadrotors whose rotor disks can touch at some tilt inside their cones
/// ([`super::clearance`]; disk radius = arm length + `rotor_radius`), with the overlap of their
/// disks' enclosing balls relative to the sum of radii (> 0 whenever they touch: it grades the
/// penalty towards spreading them).
pub fn disk_contact<const N: usize>(
    params: &ModelParams<N>,
    rotor_radius: Real,
) -> Option<(usize, usize, Real)> {
    let footprint = |i: usize| {
        let a = &params.attachments[i];
        Footprint {
            centre: a.r,
            axis: a.p.normalize(),
            half_angle: a.phi,
            radius: params.quadrotors[i].arm_length + rotor_radius,
        }
    };
    for i in 0..N {
        for j in i + 1..N {
            let (a, b) = (footprint(i), footprint(j));
            if footprints_touch(&a, &b) {
                let reach = a.radius + b.radius;
                let overlap = (reach - (a.centre - b.centre).norm()) / reach;
                return Some((i, j, overlap.max(1e-3)));
            }
        }
    }
    None
}

/// The smallest distance between two joint points (m); infinite for one attachment.
pub fn min_separation<const N: usize>(a: &[Attachment; N]) -> Real {
    let mut d = Real::INFINITY;
    for i in 0..N {
        for j in i + 1..N {
            d = d.min((a[i].r - a[j].r).norm());
        }
    }
    d
}
