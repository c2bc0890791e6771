//! The design file (`DESIGN.toml`, docs/DESIGN_OPTIMISATION.md): serde structs, every table
//! `deny_unknown_fields`, every default beside its field with its unit. The value checks
//! ([`DesignFile::validate`], errors naming the key: `attachment.phi_deg[1]`) are in
//! `super::spec_check`.

use serde::{Deserialize, Serialize};

use crate::scenario::ModelSpec;

/// Default largest `optimizer.budget` (objective evaluations): 100 000 evaluations of 50
/// directions are ≈ 5·10⁶ SOCPs, about 20 minutes on one core; a longer search is an explicit
/// choice (`optimizer.max_budget`).
pub const DEFAULT_MAX_BUDGET: u64 = 100_000;
/// Default largest `objective.points`: a 2 000-point sphere has ≈ 4.5° between neighbours, far
/// finer than the joints' play; more is an explicit choice (`objective.max_points`).
pub const DEFAULT_MAX_POINTS: u64 = 2_000;

/// A design file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignFile {
    /// Name of the design problem (default `design`); names the scenario written.
    #[serde(default = "default_name")]
    pub name: String,
    /// Free text (default empty).
    #[serde(default)]
    pub description: String,
    /// The base model, as a scenario's `[model]` table: the tool, quadrotors (thrust limits),
    /// tip and gravity, and the attachments the search starts from. Required.
    pub model: ModelSpec,
    /// Number of quadrotors N (2..=8), or a range `[lo, hi]` of them (each N searched, the best
    /// design kept); default the base model's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quadrotors: Option<QuadrotorCount>,
    /// `none` (default), `rotational` (attachment i is attachment 1 turned by 360°·i/N about the
    /// tool's D axis), `mirror` (N even: attachment i + N/2 is attachment i mirrored in the
    /// tool's N–D plane) or `dihedral` (N = 2k ≥ 4: both, [`Symmetry::Dihedral`]).
    #[serde(default)]
    pub symmetry: Symmetry,
    /// The bounds of the decision variables of every attachment. Required.
    pub attachment: AttachmentBounds,
    /// Constraints (default: none beyond the bounds and the model's thrust limits).
    #[serde(default)]
    pub constraints: Constraints,
    /// The objective (default: the guaranteed tip force over a 50-point sphere).
    #[serde(default)]
    pub objective: ObjectiveSpec,
    /// The outer search (default: CMA-ES, seed 0, 2 000 evaluations).
    #[serde(default)]
    pub optimizer: OptimizerSpec,
    /// A Pareto front of the guaranteed force against a second objective (default: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pareto: Option<ParetoSpec>,
}

/// The second objective of a Pareto front: `objective = "closure-margin"`, or the table
/// `[pareto.objective.tip-force]` (the keys of `[objective]`: `directions`, `points`,
/// `max_points`, `axis`, `task`).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SecondObjective {
    /// The force-closure angular margin: how much every cone may narrow (the joints' play,
    /// a worn stop) with force closure kept (`smqt_core::design::force_closure`).
    #[default]
    ClosureMargin,
    /// The guaranteed tip force over a second direction set (N), e.g. the force along a few
    /// weighted task directions against the main objective's all-direction guarantee.
    TipForce(ObjectiveSpec),
}

impl<'de> Deserialize<'de> for SecondObjective {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        const VARIANTS: &[&str] = &["closure-margin", "tip-force"];
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = SecondObjective;
            fn expecting(&self, f: &mut core::fmt::Formatter) -> core::fmt::Result {
                f.write_str(
                    "\"closure-margin\" or a table `tip-force = { directions = …, … }` with the keys of [objective]",
                )
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Self::Value, E> {
                match v {
                    "closure-margin" => Ok(SecondObjective::ClosureMargin),
                    "tip-force" => Err(E::custom(
                        "the tip force needs its direction set: write the table \
                         [pareto.objective.tip-force] with the keys of [objective] \
                         (directions, points, axis, task) instead of the string",
                    )),
                    _ => Err(E::unknown_variant(v, VARIANTS)),
                }
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut a: A,
            ) -> Result<Self::Value, A::Error> {
                use serde::de::Error;
                let Some(key) = a.next_key::<String>()? else {
                    return Err(A::Error::custom(
                        "an empty table: give `tip-force = { … }` or \"closure-margin\"",
                    ));
                };
                let value =
                    match key.as_str() {
                        "tip-force" => SecondObjective::TipForce(a.next_value()?),
                        "closure-margin" => return Err(A::Error::custom(
                            "`closure-margin` takes no table: write objective = \"closure-margin\"",
                        )),
                        _ => return Err(A::Error::unknown_variant(&key, VARIANTS)),
                    };
                if let Some(k) = a.next_key::<String>()? {
                    return Err(A::Error::custom(format!(
                        "one second objective at a time (got `{k}` beside `tip-force`)"
                    )));
                }
                Ok(value)
            }
        }
        d.deserialize_any(V)
    }
}

/// `[pareto]`: the front of the guaranteed force against a second objective, by ε-constraint
/// searches ([`super::front`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParetoSpec {
    /// The second objective; default `closure-margin`; or `[pareto.objective.tip-force]`.
    #[serde(default)]
    pub objective: SecondObjective,
    /// Designs on the front, both ends included (2..=20; fewer when a search finds no design
    /// on or above its floor); each is one search of
    /// `optimizer.budget` evaluations. Default 6.
    #[serde(default = "default_front_points")]
    pub points: u64,
}

fn default_front_points() -> u64 {
    6
}

fn default_name() -> String {
    "design".into()
}

/// `quadrotors = N` or `quadrotors = [lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(untagged)]
pub enum QuadrotorCount {
    /// One count.
    One(u64),
    /// Every count from `[0]` to `[1]` (inclusive).
    Range([u64; 2]),
}

impl QuadrotorCount {
    /// The counts, lowest first (empty if the range is reversed).
    pub fn counts(&self) -> core::ops::RangeInclusive<u64> {
        match *self {
            Self::One(n) => n..=n,
            Self::Range([lo, hi]) => lo..=hi,
        }
    }
}

impl<'de> Deserialize<'de> for QuadrotorCount {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = QuadrotorCount;
            fn expecting(&self, f: &mut core::fmt::Formatter) -> core::fmt::Result {
                f.write_str("a number of quadrotors (e.g. 4) or a range [lo, hi] (e.g. [3, 6])")
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Self::Value, E> {
                u64::try_from(v)
                    .map(QuadrotorCount::One)
                    .map_err(|_| E::custom(format!("a number of quadrotors cannot be {v}")))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Self::Value, E> {
                Ok(QuadrotorCount::One(v))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut a: A,
            ) -> Result<Self::Value, A::Error> {
                use serde::de::Error;
                let mut next = |k: usize| -> Result<u64, A::Error> {
                    a.next_element::<u64>()?
                        .ok_or_else(|| A::Error::invalid_length(k, &"a range [lo, hi]"))
                };
                let (lo, hi) = (next(0)?, next(1)?);
                if a.next_element::<u64>()?.is_some() {
                    return Err(A::Error::invalid_length(3, &"a range [lo, hi]"));
                }
                Ok(QuadrotorCount::Range([lo, hi]))
            }
        }
        d.deserialize_any(V)
    }
}

/// Symmetry imposed on the attachments.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Symmetry {
    /// Every attachment free.
    #[default]
    None,
    /// Rotational about the tool's D axis (through the centre of mass): one attachment free.
    Rotational,
    /// Mirror in the tool's N–D plane (y → −y), N even: N/2 attachments free.
    Mirror,
    /// Rotation and mirror (the dihedral group of order N = 2k, k ≥ 2): one attachment free;
    /// attachment j + 1 (j < k) is it turned by 360°·j/k about the tool's D axis, attachment
    /// k + j + 1 that one mirrored in the tool's N–D plane (y → −y) ([`super::problem`]).
    Dihedral,
}

impl Symmetry {
    /// The name in the design file.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Rotational => "rotational",
            Self::Mirror => "mirror",
            Self::Dihedral => "dihedral",
        }
    }

    /// The free attachments (the search's generators) of N quadrotors.
    pub fn free(self, n: usize) -> usize {
        match self {
            Self::None => n,
            Self::Rotational | Self::Dihedral => 1,
            Self::Mirror => n / 2,
        }
    }

    /// Why the symmetry cannot lay out N quadrotors, if it cannot: `mirror` needs N even,
    /// `dihedral` N = 2k ≥ 4 (for N = 2 its group is the mirror alone).
    pub fn refusal(self, n: usize) -> Option<String> {
        match self {
            Self::Mirror if n % 2 == 1 => Some(format!(
                "`mirror` pairs the attachments: it needs an even number of quadrotors, not {n}"
            )),
            Self::Dihedral if n % 2 == 1 || n < 4 => Some(format!(
                "`dihedral` pairs k rotations with their mirror images: it needs N = 2k ≥ 4 \
                 quadrotors, not {n}{}",
                if n == 2 {
                    " (for 2, `mirror` is the same layout)"
                } else {
                    ""
                }
            )),
            _ => None,
        }
    }
}

/// Bounds of one attachment's decision variables (shared by every free attachment, unless
/// [`AttachmentBounds::each`] overrides them for one). A range `[lo, hi]` with `lo = hi` fixes
/// the variable. The joint point lies in a box (`r_min`, `r_max`) or on a tool outline
/// (`outline`): one of the two.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttachmentBounds {
    /// Lower corner of the box holding the joint point $r_i$ (tool frame, m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r_min: Option<[f64; 3]>,
    /// Upper corner of that box (tool frame, m), ≥ `r_min`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r_max: Option<[f64; 3]>,
    /// A closed polygon of the tool (tool frame, m; at least 3 vertices, the last joined to the
    /// first) on which every joint point lies ([`super::outline`]: one variable, the arc-length
    /// fraction, per attachment).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outline: Vec<[f64; 3]>,
    /// Range of the cone axis' angle from the tool's D axis (deg, within [0, 180]); default
    /// `[0, 45]`. $p_i = (\sin t\cos a,\ \sin t\sin a,\ \cos t)$.
    #[serde(default = "default_tilt")]
    pub tilt_deg: [f64; 2],
    /// Range of the cone axis' azimuth $a$ from N towards E (deg, within [−360, 360], width at
    /// most 360); default `[0, 360]`.
    #[serde(default = "default_azimuth")]
    pub azimuth_deg: [f64; 2],
    /// Range of the cone half-angle $\phi_i$ (deg, within (0, 90]); the upper end is the joint's
    /// mechanical bound. Required.
    pub phi_deg: [f64; 2],
    /// `[[attachment.each]]`: per free attachment, in order, its own bounds; a key it leaves
    /// out is the shared one above. Exactly one table per free attachment (N without
    /// symmetry, N/2 with `mirror`, 1 with `rotational` or `dihedral`), or none (default).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub each: Vec<AttachmentOverride>,
}

/// One free attachment's own bounds (`[[attachment.each]]`): the keys of `[attachment]` but the
/// outline (one tool, one outline: with an outline, the box keys are refused here), each
/// optional, units and rules as there.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttachmentOverride {
    /// Lower corner of this attachment's box (tool frame, m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r_min: Option<[f64; 3]>,
    /// Upper corner of this attachment's box (tool frame, m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r_max: Option<[f64; 3]>,
    /// Range of this cone axis' tilt from the tool's D axis (deg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_deg: Option<[f64; 2]>,
    /// Range of this cone axis' azimuth from N towards E (deg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub azimuth_deg: Option<[f64; 2]>,
    /// Range of this cone's half-angle (deg); the upper end is this joint's mechanical bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phi_deg: Option<[f64; 2]>,
}

/// The bounds of one free attachment, its overrides applied: what the problem decodes with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeneratorBounds {
    /// The box of the joint point (m): `r_min`, `r_max` (an outline's bounding box with one).
    pub r_box: ([f64; 3], [f64; 3]),
    /// Tilt range (deg).
    pub tilt_deg: [f64; 2],
    /// Azimuth range (deg).
    pub azimuth_deg: [f64; 2],
    /// Half-angle range (deg).
    pub phi_deg: [f64; 2],
}

fn default_tilt() -> [f64; 2] {
    [0.0, 45.0]
}

fn default_azimuth() -> [f64; 2] {
    [0.0, 360.0]
}

/// Constraints beyond the bounds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Constraints {
    /// Least distance between two joint points (m, ≥ 0); default 0 (only coincident points,
    /// which no model accepts, are refused).
    #[serde(default)]
    pub min_separation: f64,
    /// Require force closure under the cones (Prop. 2); default false.
    #[serde(default)]
    pub force_closure: bool,
    /// Propeller radius (m, > 0): with it, the rotor disks of two quadrotors (the arm length
    /// plus this, about the joint point) must not touch at any tilt inside the cones
    /// ([`super::clearance`]); default none (not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor_radius: Option<f64>,
    /// The largest total mass, tool and quadrotors (kg, > 0); a count N above it is not
    /// searched; default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_total_mass: Option<f64>,
}

/// The direction set of the guaranteed tip force.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DirectionKind {
    /// `points` directions of the Fibonacci sphere (default).
    #[default]
    Sphere,
    /// `points` directions of the Fibonacci hemisphere about `axis`.
    Hemisphere,
    /// The `[[objective.task]]` directions and weights.
    Tasks,
}

/// One task direction.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskDirection {
    /// Direction of the tip force on the tool (world NED, any non-zero length). Required.
    pub direction: [f64; 3],
    /// Force demanded along it relative to the other tasks (> 0); default 1.
    #[serde(default = "one")]
    pub weight: f64,
}

fn one() -> f64 {
    1.0
}

/// The objective: maximise the guaranteed tip force $\min_k \alpha_k / w_k$, tool level.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectiveSpec {
    /// `sphere` (default), `hemisphere` or `tasks`.
    #[serde(default)]
    pub directions: DirectionKind,
    /// Number of directions of the sphere or hemisphere (1..=`max_points`); default 50.
    #[serde(default = "default_points")]
    pub points: u64,
    /// Largest `points` accepted; default [`DEFAULT_MAX_POINTS`].
    #[serde(default = "default_max_points")]
    pub max_points: u64,
    /// Axis of the hemisphere (world NED, any non-zero length); default `[0, 0, 1]` (loads with
    /// a downward component).
    #[serde(default = "down")]
    pub axis: [f64; 3],
    /// The task directions (`directions = "tasks"`: at least one; otherwise none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub task: Vec<TaskDirection>,
}

fn default_points() -> u64 {
    50
}

fn default_max_points() -> u64 {
    DEFAULT_MAX_POINTS
}

fn down() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

impl Default for ObjectiveSpec {
    fn default() -> Self {
        Self {
            directions: DirectionKind::Sphere,
            points: default_points(),
            max_points: DEFAULT_MAX_POINTS,
            axis: down(),
            task: Vec::new(),
        }
    }
}

/// The outer search algorithm.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// CMA-ES (the `cmaes` crate), from the start design (default: the one of the two that
    /// passes the dense-grid check on the two-parameter slice, docs/DESIGN_OPTIMISATION.md).
    #[default]
    Cmaes,
    /// Particle swarm (the `argmin` crate's SPSO-2011 variant), uniform start in the bounds.
    Pso,
}

/// The outer search.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizerSpec {
    /// `cmaes` (default) or `pso`.
    #[serde(default)]
    pub algorithm: Algorithm,
    /// Seed of every random draw; default 0. The same file and seed give the same design, on
    /// any number of cores.
    #[serde(default)]
    pub seed: u64,
    /// Objective evaluations (1..=`max_budget`); CMA-ES checks it after each generation, so it
    /// may spend up to one generation more. Default 2 000.
    #[serde(default = "default_budget")]
    pub budget: u64,
    /// Largest `budget` accepted; default [`DEFAULT_MAX_BUDGET`].
    #[serde(default = "default_max_budget")]
    pub max_budget: u64,
    /// Candidates per generation (CMA-ES λ, PSO particles), 2..=`budget`; default CMA-ES's
    /// 4 + ⌊3 ln d⌋ for d variables, 20 particles for PSO.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population: Option<u64>,
    /// CMA-ES initial step size, as a fraction of each variable's range (in (0, 1]); default 0.3.
    #[serde(default = "default_sigma")]
    pub initial_step: f64,
}

fn default_budget() -> u64 {
    2_000
}

fn default_max_budget() -> u64 {
    DEFAULT_MAX_BUDGET
}

fn default_sigma() -> f64 {
    0.3
}

impl Default for OptimizerSpec {
    fn default() -> Self {
        Self {
            algorithm: Algorithm::Cmaes,
            seed: 0,
            budget: default_budget(),
            max_budget: DEFAULT_MAX_BUDGET,
            population: None,
            initial_step: default_sigma(),
        }
    }
}

/// The farthest an attachment box reaches from the tool's centre of mass (m): a tool carried by
/// quadrotors is metres across, and beyond this the model's moments lose their meaning (a box
/// corner of 1e308 m overflowed only after the search).
pub const MAX_EXTENT_M: f64 = 100.0;

impl AttachmentBounds {
    /// The box of the joint points: `r_min`, `r_max`, or the outline's bounding box.
    pub fn r_box(&self) -> ([f64; 3], [f64; 3]) {
        match (self.r_min, self.r_max) {
            (Some(lo), Some(hi)) => (lo, hi),
            _ => {
                let mut lo = [f64::INFINITY; 3];
                let mut hi = [f64::NEG_INFINITY; 3];
                for v in &self.outline {
                    for k in 0..3 {
                        lo[k] = lo[k].min(v[k]);
                        hi[k] = hi[k].max(v[k]);
                    }
                }
                (lo, hi)
            }
        }
    }
}

impl AttachmentBounds {
    /// The bounds of free attachment `g` (0-based): its `[[attachment.each]]` table's keys,
    /// the shared ones for the keys it leaves out (all of them without tables).
    pub fn of_generator(&self, g: usize) -> GeneratorBounds {
        let shared = self.shared();
        let Some(o) = self.each.get(g) else {
            return shared;
        };
        GeneratorBounds {
            r_box: (
                o.r_min.unwrap_or(shared.r_box.0),
                o.r_max.unwrap_or(shared.r_box.1),
            ),
            tilt_deg: o.tilt_deg.unwrap_or(shared.tilt_deg),
            azimuth_deg: o.azimuth_deg.unwrap_or(shared.azimuth_deg),
            phi_deg: o.phi_deg.unwrap_or(shared.phi_deg),
        }
    }

    /// The shared bounds (`[attachment]` without its tables).
    pub fn shared(&self) -> GeneratorBounds {
        GeneratorBounds {
            r_box: self.r_box(),
            tilt_deg: self.tilt_deg,
            azimuth_deg: self.azimuth_deg,
            phi_deg: self.phi_deg,
        }
    }
}

/// Vertices of an outline at most (a tool's polygon, not a mesh).
pub const MAX_OUTLINE_VERTICES: usize = 1000;
