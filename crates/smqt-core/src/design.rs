//! Design analysis (feature `clarabel`): force closure under the joint cones (Prop. 2) and a
//! capability report (the largest external load the system holds while hovering). Every number is
//! the optimum of an SOCP solved with clarabel; results are plain structs (no serde) for the CLI
//! and Python to format.
//!
//! Frames and conventions as in the crate doc: tool frame {T} (N-E-D axes at the tool's centre of
//! mass), world NED, $\Gamma_i$ in the tool frame, body→world rotations.
//!
//! ## Force closure (Prop. 2)
//! The wrenches the thrusts can make under the cones (thrust magnitude unbounded) form the convex
//! cone $\mathcal W = \{B\Gamma : \Gamma_i\in\mathcal K_i\}$. *Force closure* means
//! $\mathcal W = \mathbb R^6$: every wrench direction can be produced. The criterion used here is the
//! one of grasping (Murray, Li, Sastry, *A Mathematical Introduction to Robotic Manipulation*, 1994,
//! Prop. 5.4): **force closure holds iff rank B = 6 and there is an internal force strictly inside
//! the cones**, i.e. $\Gamma^0$ with $B\Gamma^0 = 0$ and $\Gamma^0_i\in\operatorname{int}\mathcal K_i$.
//! (If: any $w$ is $B(t\Gamma^0 + B^+w)$, in the cones for $t$ large. Only if: with $\Gamma^*$ strictly
//! inside, produce $-B\Gamma^*$ by some $\Gamma''\in\mathcal K$; then $\Gamma^*+\Gamma''$ is strictly
//! inside and internal.) Its strictness is measured by the SOCP
//! $$s^\star = \max\ s\quad\text{s.t.}\quad B\Gamma = 0,\quad |\Gamma_i|\le 1,\quad
//! p_i^\top\Gamma_i - s \ge |\Gamma_i|\cos\phi_i,$$
//! ($s^\star\ge 0$ always, via Γ = 0; $s^\star > 0$ iff a strictly internal force exists) — reported as
//! [`ForceClosure::internal_force_margin`] (dimensionless: the cone residual of eq. (1) per newton of
//! thrust). [`ForceClosure::angle_margin`] is the more readable figure: by bisection, how much every
//! cone half-angle could shrink (positive) or would have to widen (negative) for closure to hold.
//!
//! ## Capability report
//! The tool is held at rest at attitude $R_0$ (yaw 0, so the tool's N axis points north when level)
//! against gravity and an external load of magnitude α. At rest eq. (4) reads $U + F_e = G$, i.e.
//! $$B\Gamma = \underbrace{\big[m g R_0^\top e_3;\ g\,s\times R_0^\top e_3\big]}_{\text{gravity}} +
//! \alpha\,w_{\text{dir}},\qquad s = \textstyle\sum_i m_i r_i,$$
//! with, for a **force** along the world direction $e$ acting **at the tool tip** $d$ (the load on the
//! tool; the tool pushes back on the environment with $-\alpha e$),
//! $w_{\text{dir}} = [R_0^\top e;\ d\times R_0^\top e]$, and for a **pure moment** about the world axis
//! $e$, $w_{\text{dir}} = [0;\ R_0^\top e]$. The SOCP is $\max\alpha$ s.t. that equality, $\alpha\ge0$,
//! the cones (1) and the thrust balls $|\Gamma_i|\le\lambda_{\max,i}$. It is solved
//! - **level** ($R_0 = I$), and
//! - **tilted**: on a grid of roll × pitch in $[-\theta_{\max}, \theta_{\max}]^2$ (`tilt_steps` points a
//!   side, $R_0 = R_y(\text{pitch})R_x(\text{roll})$), keeping the points whose tilt
//!   $\angle(R_0e_3, e_3)\le\theta_{\max}$, and reporting the best grid point (so the tilted figure is a
//!   lower bound of the true optimum over the tilt disc, exact at the grid points).
//!
//! A point where the tool cannot even hover, or cannot hold the load direction at all, is infeasible
//! and skipped. For two quadrotors the moment about the joint line must vanish (Prop. 1): a load with
//! a moment about that line at the given attitude can only be held with α = 0 (the entry is then 0).
//!
//! ### Anchor: the S2QT prototype and the paper's "approximately 14 N"
//! With the tool level, a horizontal force along the joint line (N) is held by tilting both thrusts
//! inside their 32° cones; the vertical thrust must carry the weight $mg = 1.54\,\text{kg}\times9.81 =
//! 15.1$ N, so the limit is $\tan 32°\times 15.1 = 9.44$ N (the 20 N thrust bound is not active). A
//! force across the joint line (E) cannot be held level at all by the preset, because its tip and
//! centre of mass are 5 cm below the joint line, so the force has a moment about that line. The
//! paper's ≈ 14 N is reached only with the tool pitched by about 11° ($\tan(32° + 10.8°)\times15.1 =
//! 14$ N): the cone limits are relative to the tool, so pitching the tool tips the cones towards the
//! load. The paper gives no measurement protocol; the likely explanations are such a tilt (the tool
//! was not attitude-held in that test), or joint play beyond the nominal 32°. The tilted figures of
//! the report show the growth with the tilt bound.
//!
//! ## Guaranteed tip force over a direction set (the design objective)
//! For a set of world directions $e_k$ (unit, NED) with weights $w_k > 0$, the tool held level
//! ($R_0 = I$, the attitude a design is judged at) and $\alpha_k$ the optimum of the capability
//! SOCP above with $w_{\text{dir}} = [e_k;\ d\times e_k]$ (a force at the tip),
//! $$F_{\text{guar}} = \min_k \frac{\alpha_k}{w_k}
//! = \max\{s\ge 0:\ \text{a tip force } s\,w_k e_k \text{ is held, for every } k\},$$
//! the largest scale $s$ of the demanded forces $w_k e_k$ that the design holds in every
//! direction of the set (each one alone, hovering, every cone (1) and thrust ball respected).
//! With unit weights it is the guaranteed tip force: the force the tool holds whichever
//! direction of the set the load comes from (N). [`guaranteed_tip_force`] returns it, every
//! $\alpha_k$ and the binding direction $\arg\min_k \alpha_k/w_k$; a tool that cannot hover
//! gives `None`. Direction sets: [`directions::fibonacci_sphere`], [`directions::fibonacci_hemisphere`]
//! or any explicit list.

pub mod directions;

use crate::alloc::clarabel::{SocpOutcome, ThrustSocp};
use crate::{math, ModelError, Real, Rot3, SmqtModel, Vec3, Vec6};

/// Why a design analysis failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DesignError {
    /// Clarabel could not set up or solve an SOCP.
    Solver,
    /// A model derived for the analysis (cones narrowed or widened) was invalid.
    Model(ModelError),
    /// An option is out of range (named).
    Option(&'static str),
}

impl core::fmt::Display for DesignError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DesignError::Solver => write!(f, "the SOCP solver failed"),
            DesignError::Model(e) => write!(f, "derived model invalid: {e}"),
            DesignError::Option(name) => write!(f, "{name}: out of range"),
        }
    }
}

impl std::error::Error for DesignError {}

/// The force-closure analysis of a model (see the module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct ForceClosure {
    /// Every wrench direction can be produced under the cones (thrust unbounded).
    pub holds: bool,
    /// rank of B (Prop. 1).
    pub rank: usize,
    /// $s^\star$: the largest cone residual per newton of an internal force with $|\Gamma_i|\le1$
    /// (dimensionless, ≥ 0; > 0 iff a strictly internal force exists).
    pub internal_force_margin: Real,
    /// The internal force attaining it (tool frame, N, each $|\Gamma_i|\le 1$).
    pub internal_force: Vec<Vec3>,
    /// Signed angular margin (rad): closure holds with every $\phi_i$ reduced by `angle_margin` (if
    /// positive), or needs every $\phi_i$ widened by `-angle_margin` (capped at π/2) (if negative);
    /// `None` when rank B < 6 or even half-space cones (φ = π/2) give no closure. Bisection to 1e-7 rad.
    pub angle_margin: Option<Real>,
}

/// Threshold on $s^\star$ above which an internal force counts as strictly inside.
pub const CLOSURE_THRESHOLD: Real = 1e-8;

/// $\min q^\top x$ over `socp` ([`ThrustSocp::minimise`]); a refused set-up is a solver error.
fn minimise<const N: usize>(socp: &ThrustSocp<N>, q: &[Real]) -> Result<SocpOutcome, DesignError> {
    socp.minimise(q).map_err(|_| DesignError::Solver)
}

/// $s^\star$ and the internal force of the module doc.
fn internal_force_margin<const N: usize>(
    model: &SmqtModel<N>,
) -> Result<(Real, Vec<Vec3>), DesignError> {
    // x = [Γ; s]: max s s.t. BΓ = 0, pᵢᵀΓᵢ − s ≥ |Γᵢ| cos φᵢ, |Γᵢ| ≤ 1
    const S: usize = 0;
    let mut socp = ThrustSocp::<N>::new(1);
    socp.wrench_equality(model, &[1.0; 6], &[0.0; 6], |_| Vec::new());
    for i in 0..N {
        socp.joint_cone(model, i, Some(S));
        socp.thrust_ball(i, 1.0);
    }
    let col_s = ThrustSocp::<N>::extra_column(S);
    let mut q = vec![0.0; socp.variables()];
    q[col_s] = -1.0;
    let SocpOutcome::Solved(x) = minimise(&socp, &q)? else {
        return Err(DesignError::Solver);
    };
    let g = (0..N)
        .map(|i| Vec3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]))
        .collect();
    Ok((x[col_s].max(0.0), g))
}

fn with_half_angles<const N: usize>(
    model: &SmqtModel<N>,
    delta: Real,
) -> Result<SmqtModel<N>, DesignError> {
    let mut p = *model.params();
    for a in p.attachments.iter_mut() {
        a.phi = (a.phi - delta).clamp(1e-6, core::f64::consts::FRAC_PI_2);
    }
    SmqtModel::new(p).map_err(DesignError::Model)
}

fn closes<const N: usize>(model: &SmqtModel<N>, delta: Real) -> Result<bool, DesignError> {
    let m = with_half_angles(model, delta)?;
    Ok(internal_force_margin(&m)?.0 > CLOSURE_THRESHOLD)
}

/// Prop. 2: can every wrench direction be produced under the cones? (criterion and margins in the
/// module doc).
pub fn force_closure<const N: usize>(model: &SmqtModel<N>) -> Result<ForceClosure, DesignError> {
    let rank = model.actuation().rank;
    let (margin, internal_force) = internal_force_margin(model)?;
    // the rule of `force_closure_holds`
    let holds = rank == 6 && margin > CLOSURE_THRESHOLD;
    let angle_margin = if rank < 6 {
        None
    } else {
        let min_phi = model
            .cones()
            .iter()
            .map(|c| c.half_angle)
            .fold(Real::INFINITY, Real::min);
        let max_phi = model
            .cones()
            .iter()
            .map(|c| c.half_angle)
            .fold(0.0, Real::max);
        // closes(δ) is monotone: true for small δ, false for large δ.
        let (mut lo, mut hi) = if holds {
            (0.0, min_phi)
        } else {
            let widest = -(core::f64::consts::FRAC_PI_2 - min_phi);
            if !closes(model, widest - max_phi)? {
                return Ok(ForceClosure {
                    holds,
                    rank,
                    internal_force_margin: margin,
                    internal_force,
                    angle_margin: None,
                });
            }
            (widest - max_phi, 0.0)
        };
        while hi - lo > 1e-7 {
            let mid = 0.5 * (lo + hi);
            if closes(model, mid)? {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(0.5 * (lo + hi))
    };
    Ok(ForceClosure {
        holds,
        rank,
        internal_force_margin: margin,
        internal_force,
        angle_margin,
    })
}

/// A direction of the capability report: ±N, ±E, ±D force at the tip, or ±moment about N, E, D.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoadAxis {
    /// Force along the world N axis, at the tool tip.
    ForceN,
    /// Force along the world E axis, at the tool tip.
    ForceE,
    /// Force along the world D axis (down), at the tool tip.
    ForceD,
    /// Pure moment about the world N axis.
    MomentN,
    /// Pure moment about the world E axis.
    MomentE,
    /// Pure moment about the world D axis.
    MomentD,
}

impl LoadAxis {
    /// All six axes.
    pub const ALL: [LoadAxis; 6] = [
        LoadAxis::ForceN,
        LoadAxis::ForceE,
        LoadAxis::ForceD,
        LoadAxis::MomentN,
        LoadAxis::MomentE,
        LoadAxis::MomentD,
    ];
    fn unit(&self) -> Vec3 {
        match self {
            LoadAxis::ForceN | LoadAxis::MomentN => Vec3::x(),
            LoadAxis::ForceE | LoadAxis::MomentE => Vec3::y(),
            LoadAxis::ForceD | LoadAxis::MomentD => Vec3::z(),
        }
    }
    /// True for the force axes (N), false for the moment axes (N·m).
    pub fn is_force(&self) -> bool {
        matches!(self, LoadAxis::ForceN | LoadAxis::ForceE | LoadAxis::ForceD)
    }
    /// A short name ("force N", "moment D", …).
    pub fn name(&self) -> &'static str {
        match self {
            LoadAxis::ForceN => "force N",
            LoadAxis::ForceE => "force E",
            LoadAxis::ForceD => "force D",
            LoadAxis::MomentN => "moment N",
            LoadAxis::MomentE => "moment E",
            LoadAxis::MomentD => "moment D",
        }
    }
}

/// Options of [`capability`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CapabilityOptions {
    /// Tilt bound $\theta_{\max}$ of the tilted search (rad, in [0, π/2)).
    pub max_tilt: Real,
    /// Grid points per side of the roll × pitch grid (≥ 2; odd includes level).
    pub tilt_steps: usize,
}

impl Default for CapabilityOptions {
    fn default() -> Self {
        Self {
            max_tilt: 15f64.to_radians(),
            tilt_steps: 31,
        }
    }
}

/// The best tilted attitude for one load direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TiltedCapability {
    /// Largest load (N for forces, N·m for moments).
    pub value: Real,
    /// Roll of the tool attaining it (rad).
    pub roll: Real,
    /// Pitch of the tool attaining it (rad).
    pub pitch: Real,
}

/// One line of the capability report.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CapabilityEntry {
    /// The axis.
    pub axis: LoadAxis,
    /// +1 or −1: the load is `sign · α · axis` (on the tool).
    pub sign: i8,
    /// Largest α with the tool level (N or N·m); `None` if the tool cannot even hover level.
    pub level: Option<Real>,
    /// Largest α over the tilt grid; `None` if no grid point allows hovering.
    pub tilted: Option<TiltedCapability>,
}

/// The capability report (see the module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct CapabilityReport {
    /// Total weight $m g$ (N).
    pub weight: Real,
    /// The options used.
    pub options: CapabilityOptions,
    /// ±N, ±E, ±D force, ±N, ±E, ±D moment, in that order.
    pub entries: Vec<CapabilityEntry>,
}

impl CapabilityReport {
    /// The entry for `axis` and `sign` (±1).
    pub fn get(&self, axis: LoadAxis, sign: i8) -> Option<&CapabilityEntry> {
        self.entries
            .iter()
            .find(|e| e.axis == axis && e.sign == sign)
    }
}

/// Roll/pitch attitude $R_y(\text{pitch})R_x(\text{roll})$ (body→world).
pub fn roll_pitch(roll: Real, pitch: Real) -> Rot3 {
    Rot3::from_axis_angle(&Vec3::y_axis(), pitch) * Rot3::from_axis_angle(&Vec3::x_axis(), roll)
}

/// The largest load α along `w_dir` held at attitude `r0` (see the module doc), `None` if infeasible.
pub fn max_load<const N: usize>(
    model: &SmqtModel<N>,
    r0: &Rot3,
    w_dir: &Vec6,
) -> Result<Option<Real>, DesignError> {
    Ok(max_load_thrusts(model, r0, w_dir)?.map(|(a, _)| a))
}

/// [`max_load`] and the thrusts $\Gamma_i$ attaining it (tool frame, N): what binds at the
/// optimum (a thrust on its cone (1) or at $\lambda_{\max,i}$) is read from them.
pub fn max_load_thrusts<const N: usize>(
    model: &SmqtModel<N>,
    r0: &Rot3,
    w_dir: &Vec6,
) -> Result<Option<(Real, [Vec3; N])>, DesignError> {
    let g = model.gravity();
    let e3 = r0.inverse() * Vec3::z();
    let f = e3 * (model.mass_total() * g);
    let m = model.first_moment().cross(&e3) * g;
    let rhs = [f.x, f.y, f.z, m.x, m.y, m.z];
    // x = [Γ; α]: max α s.t. BΓ − α w_dir = gravity wrench, α ≥ 0, cones, thrust balls
    const ALPHA: usize = 0;
    let mut socp = ThrustSocp::<N>::new(1);
    socp.wrench_equality(model, &[1.0; 6], &rhs, |k| vec![(ALPHA, -w_dir[k])]);
    socp.nonnegative(ALPHA);
    for i in 0..N {
        socp.joint_cone(model, i, None);
        socp.thrust_ball(i, model.thrust_max()[i]);
    }
    let col_a = ThrustSocp::<N>::extra_column(ALPHA);
    let mut q = vec![0.0; socp.variables()];
    q[col_a] = -1.0;
    match minimise(&socp, &q)? {
        SocpOutcome::Solved(x) => {
            // values at the solver's noise level (1e-9 of the weight) are zero loads
            let a = x[col_a];
            let noise = 1e-9 * (1.0 + model.mass_total() * g);
            let gammas = core::array::from_fn(|i| {
                let c = ThrustSocp::<N>::gamma_column(i);
                Vec3::new(x[c], x[c + 1], x[c + 2])
            });
            Ok(Some((if a < noise { 0.0 } else { a }, gammas)))
        }
        SocpOutcome::Infeasible => Ok(None),
        SocpOutcome::Failed => Err(DesignError::Solver),
    }
}

/// Force closure without its angular margin (one SOCP instead of a bisection): rank B = 6 and
/// $s^\star >$ [`CLOSURE_THRESHOLD`] (module doc); returns that verdict and $s^\star$.
pub fn force_closure_holds<const N: usize>(
    model: &SmqtModel<N>,
) -> Result<(bool, Real), DesignError> {
    let (margin, _) = internal_force_margin(model)?;
    Ok((
        model.actuation().rank == 6 && margin > CLOSURE_THRESHOLD,
        margin,
    ))
}

/// $w_{\text{dir}}$ of the module doc for a load `sign · axis` at attitude `r0`.
pub fn load_direction<const N: usize>(
    model: &SmqtModel<N>,
    r0: &Rot3,
    axis: LoadAxis,
    sign: i8,
) -> Vec6 {
    let e_world = axis.unit() * Real::from(sign);
    if axis.is_force() {
        tip_force_direction(model, r0, &e_world)
    } else {
        let e = r0.inverse() * e_world;
        Vec6::new(0.0, 0.0, 0.0, e.x, e.y, e.z)
    }
}

/// $w_{\text{dir}} = [R_0^\top e;\ d\times R_0^\top e]$ (tool frame) of a force along the world
/// direction `e_world` (unit) acting at the tool tip $d$, the tool at attitude `r0`.
pub fn tip_force_direction<const N: usize>(
    model: &SmqtModel<N>,
    r0: &Rot3,
    e_world: &Vec3,
) -> Vec6 {
    let e = r0.inverse() * e_world;
    let m = model.tip().cross(&e);
    Vec6::new(e.x, e.y, e.z, m.x, m.y, m.z)
}

/// One direction of the guaranteed-force objective: a world direction (unit, NED) and the
/// relative force demanded along it (dimensionless, > 0; 1 for the sphere and hemisphere).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WeightedDirection {
    /// World direction $e_k$ of the tip force on the tool (unit).
    pub direction: Vec3,
    /// Weight $w_k > 0$: the force demanded along $e_k$ relative to the others.
    pub weight: Real,
}

/// The guaranteed tip force of a design over a direction set (module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct GuaranteedForce {
    /// $F_{\text{guar}} = \min_k \alpha_k / w_k$ (N).
    pub value: Real,
    /// $\alpha_k$, the largest tip force held along each direction (N), in the set's order.
    pub per_direction: Vec<Real>,
    /// Index of the binding direction ($\arg\min_k \alpha_k/w_k$, the first on ties).
    pub binding: usize,
}

/// $F_{\text{guar}}$ of the module doc at attitude `r0` (level in the design objective): one
/// [`max_load`] SOCP per direction. `Ok(None)` when the tool cannot hover at `r0` (every SOCP is
/// then infeasible); an empty set or a weight that is not finite and positive is an option error.
pub fn guaranteed_tip_force<const N: usize>(
    model: &SmqtModel<N>,
    r0: &Rot3,
    directions: &[WeightedDirection],
) -> Result<Option<GuaranteedForce>, DesignError> {
    if directions.is_empty() {
        return Err(DesignError::Option("directions"));
    }
    if directions
        .iter()
        .any(|d| !(d.weight.is_finite() && d.weight > 0.0))
    {
        return Err(DesignError::Option("weight"));
    }
    let mut per_direction = Vec::with_capacity(directions.len());
    let (mut value, mut binding) = (Real::INFINITY, 0);
    for (k, d) in directions.iter().enumerate() {
        let Some(alpha) = max_load(model, r0, &tip_force_direction(model, r0, &d.direction))?
        else {
            return Ok(None);
        };
        if alpha / d.weight < value {
            value = alpha / d.weight;
            binding = k;
        }
        per_direction.push(alpha);
    }
    Ok(Some(GuaranteedForce {
        value,
        per_direction,
        binding,
    }))
}

/// The capability report: for ±N, ±E, ±D force at the tip and ±N, ±E, ±D pure moment, the largest
/// load held while hovering within thrust limits, level and with tilt up to `options.max_tilt`.
pub fn capability<const N: usize>(
    model: &SmqtModel<N>,
    options: &CapabilityOptions,
) -> Result<CapabilityReport, DesignError> {
    if !(options.max_tilt.is_finite()
        && options.max_tilt >= 0.0
        && options.max_tilt < core::f64::consts::FRAC_PI_2)
    {
        return Err(DesignError::Option("max_tilt"));
    }
    if options.tilt_steps < 2 {
        return Err(DesignError::Option("tilt_steps"));
    }
    let steps = options.tilt_steps;
    let th = options.max_tilt;
    let mut grid = Vec::new();
    for a in 0..steps {
        for b in 0..steps {
            let roll = -th + 2.0 * th * (a as Real) / ((steps - 1) as Real);
            let pitch = -th + 2.0 * th * (b as Real) / ((steps - 1) as Real);
            let r0 = roll_pitch(roll, pitch);
            let tilt = math::acos((r0 * Vec3::z()).z);
            if tilt <= th + 1e-12 {
                grid.push((roll, pitch, r0));
            }
        }
    }
    let mut entries = Vec::with_capacity(12);
    for axis in LoadAxis::ALL {
        for sign in [1i8, -1] {
            let level = max_load(
                model,
                &Rot3::identity(),
                &load_direction(model, &Rot3::identity(), axis, sign),
            )?;
            let mut tilted: Option<TiltedCapability> = None;
            for (roll, pitch, r0) in &grid {
                if let Some(v) = max_load(model, r0, &load_direction(model, r0, axis, sign))? {
                    if tilted.is_none_or(|t| v > t.value) {
                        tilted = Some(TiltedCapability {
                            value: v,
                            roll: *roll,
                            pitch: *pitch,
                        });
                    }
                }
            }
            entries.push(CapabilityEntry {
                axis,
                sign,
                level,
                tilted,
            });
        }
    }
    Ok(CapabilityReport {
        weight: model.mass_total() * model.gravity(),
        options: *options,
        entries,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ModelParams;

    #[test]
    fn s2qt_level_force_along_the_joint_line_is_tan_phi_times_weight() {
        let m = SmqtModel::new(ModelParams::<2>::s2qt_prototype()).unwrap();
        let w = m.mass_total() * m.gravity();
        let v = max_load(
            &m,
            &Rot3::identity(),
            &load_direction(&m, &Rot3::identity(), LoadAxis::ForceN, 1),
        )
        .unwrap()
        .unwrap();
        let expect = 32f64.to_radians().tan() * w;
        assert!((v - expect).abs() < 1e-6 * expect, "{v} vs {expect}");
    }

    /// The objective's inner problem at the S2QT prototype against the capability table (the
    /// `smqt design` figures): the same SOCP, so the same bits, level, for ±N, ±E, ±D.
    #[test]
    fn guaranteed_force_reproduces_the_capability_table() {
        let m = SmqtModel::new(ModelParams::<2>::s2qt_prototype()).unwrap();
        let report = capability(
            &m,
            &CapabilityOptions {
                max_tilt: 0.0,
                tilt_steps: 2,
            },
        )
        .unwrap();
        let axes = [LoadAxis::ForceN, LoadAxis::ForceE, LoadAxis::ForceD];
        let mut dirs = Vec::new();
        let mut expect = Vec::new();
        for axis in axes {
            for sign in [1i8, -1] {
                dirs.push(WeightedDirection {
                    direction: axis.unit() * Real::from(sign),
                    weight: 1.0,
                });
                expect.push(report.get(axis, sign).unwrap().level.unwrap());
            }
        }
        let g = guaranteed_tip_force(&m, &Rot3::identity(), &dirs)
            .unwrap()
            .unwrap();
        assert_eq!(g.per_direction, expect);
        // +N: tan 32° · m g = 9.44 N (module doc); E cannot be held level (moment about the
        // joint line), so the guaranteed force over the six axes is 0, bound by ±E
        assert!(
            (g.per_direction[0] - 9.44).abs() < 5e-3,
            "{}",
            g.per_direction[0]
        );
        assert_eq!(g.value, 0.0);
        assert_eq!(g.binding, 2);
        // weights scale the demand: along +N alone with weight 2, half the force
        let half = guaranteed_tip_force(
            &m,
            &Rot3::identity(),
            &[WeightedDirection {
                direction: Vec3::x(),
                weight: 2.0,
            }],
        )
        .unwrap()
        .unwrap();
        assert_eq!(half.value, 0.5 * expect[0]);
        assert!(guaranteed_tip_force(&m, &Rot3::identity(), &[]).is_err());

        // the tip's moment, written out by hand: S3QT, tip d = (0.9, 0, 0) m, a force along +D
        // at the tip is w = [e₃; d × e₃] = [0, 0, 1; 0, −0.9, 0]
        let m = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
        let by_hand = max_load(
            &m,
            &Rot3::identity(),
            &Vec6::new(0.0, 0.0, 1.0, 0.0, -0.9, 0.0),
        )
        .unwrap()
        .unwrap();
        let down = [WeightedDirection {
            direction: Vec3::z(),
            weight: 1.0,
        }];
        let g = guaranteed_tip_force(&m, &Rot3::identity(), &down)
            .unwrap()
            .unwrap();
        assert_eq!(g.value, by_hand);
    }

    #[test]
    fn closure_s3qt_margin_is_five_degrees() {
        // tilt 30° + φ 65°: the outward-horizontal internal force needs φ ≥ 60° (module doc).
        let m = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
        let fc = force_closure(&m).unwrap();
        assert!(fc.holds);
        let am = fc.angle_margin.unwrap();
        assert!((am - 5f64.to_radians()).abs() < 1e-5, "{}", am.to_degrees());
    }
}
