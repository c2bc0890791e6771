//! The force envelope of a design: the largest tip force held along each direction, with the
//! tool level — what `smqt design --plot-dir` draws (docs/DESIGN_OPTIMISATION.md, "Plots").
//!
//! For a world direction $e$ (unit, NED) and the tool level ($R_0 = I$),
//! $$\alpha(e) = \max\{\alpha \ge 0 : B\Gamma = [m g e_3;\ g\,s\times e_3] + \alpha\,[e;\ d\times e],\
//! \Gamma_i \in \mathcal K_i,\ |\Gamma_i| \le \lambda_{\max,i}\}\quad(\text{N}),$$
//! the SOCP of `smqt_core::design::max_load` (its module doc; the capability table's and the
//! design objective's inner problem, solved once per direction). The envelope is the surface
//! $r(e) = \alpha(e)\,e$ (N, world NED). A direction whose load cannot be held at all has
//! $\alpha = 0$ (the SOCP's optimum, e.g. a force across an S2QT's joint line); a tool that cannot
//! even hover level has no feasible point, and every direction is 0 there too
//! ([`Envelope::hovers`] says which).
//!
//! Direction sets for plotting:
//! - [`horizontal_circle`]: the N–E great circle, $e(\theta) = \cos\theta\,e_N + \sin\theta\,e_E$,
//!   θ from N towards E;
//! - [`vertical_circle`]: the N–D great circle, $e(\theta) = \cos\theta\,e_N + \sin\theta\,e_D$,
//!   θ from N towards D (down);
//! - the Fibonacci sphere of `smqt_core::design::directions` (the objective's own set, so the
//!   minimum over the same points is the report's guaranteed force).
//!
//! The minimum of $\alpha$ over a dense set is the force guaranteed in *those* directions; the
//! objective's guaranteed force is the minimum over its own (usually coarser) set, so a dense
//! envelope may dip below it between the objective's points.

use smqt_core::design::{self, DesignError};
use smqt_core::{Real, Rot3, SmqtModel, Vec3};

use crate::scenario::ModelSpec;
use crate::sizes::AnyModel;

/// Angular step of the plotted great circles (deg): 144 directions a circle.
pub const PLANE_STEP_DEG: Real = 2.5;
/// Points of the plotted Fibonacci sphere.
pub const SPHERE_POINTS: usize = 400;

/// The force envelope over one direction set.
#[derive(Clone, Debug, PartialEq)]
pub struct Envelope {
    /// The directions $e_k$ (world NED, unit).
    pub directions: Vec<Vec3>,
    /// $\alpha(e_k)$, the largest tip force held along $e_k$ with the tool level (N, ≥ 0; 0
    /// where it cannot be held).
    pub force: Vec<Real>,
    /// Whether the tool hovers level at all (if not, every force is 0).
    pub hovers: bool,
}

impl Envelope {
    /// The envelope's points $r_k = \alpha(e_k)\,e_k$ (N, world NED).
    pub fn points(&self) -> Vec<Vec3> {
        self.directions
            .iter()
            .zip(&self.force)
            .map(|(e, a)| e * *a)
            .collect()
    }

    /// The least force over the set (N) and its index; `None` for an empty set.
    pub fn min(&self) -> Option<(Real, usize)> {
        self.force
            .iter()
            .copied()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, a)| (a, k))
    }

    /// The largest force over the set (N); 0 for an empty set.
    pub fn max(&self) -> Real {
        self.force.iter().copied().fold(0.0, Real::max)
    }
}

/// The plotted envelopes of one design: the two planes and the sphere.
#[derive(Clone, Debug, PartialEq)]
pub struct Envelopes {
    /// Over [`horizontal_circle`]`(`[`PLANE_STEP_DEG`]`)`.
    pub horizontal: Envelope,
    /// Over [`vertical_circle`]`(`[`PLANE_STEP_DEG`]`)`.
    pub vertical: Envelope,
    /// Over the Fibonacci sphere of [`SPHERE_POINTS`] points.
    pub sphere: Envelope,
}

/// The directions $\cos\theta\,u + \sin\theta\,v$ for θ = 0, step, 2·step, … below 360°
/// (`u`, `v` orthonormal; `step_deg` > 0, at least 1e-3°, else empty).
pub fn great_circle(u: &Vec3, v: &Vec3, step_deg: Real) -> Vec<Vec3> {
    if !(step_deg.is_finite() && step_deg >= 1e-3) {
        return Vec::new();
    }
    // the count rounded, so that 360 / 2.5 is 144 whatever the rounding of the division
    let n = (360.0 / step_deg - 1e-9).ceil() as usize;
    (0..n)
        .map(|k| {
            let th = (k as Real * step_deg).to_radians();
            u * th.cos() + v * th.sin()
        })
        .collect()
}

/// The N–E great circle, θ from N towards E (module doc).
pub fn horizontal_circle(step_deg: Real) -> Vec<Vec3> {
    great_circle(&Vec3::x(), &Vec3::y(), step_deg)
}

/// The N–D great circle, θ from N towards D (down; module doc).
pub fn vertical_circle(step_deg: Real) -> Vec<Vec3> {
    great_circle(&Vec3::x(), &Vec3::z(), step_deg)
}

/// $\alpha(e_k)$ for every direction of `directions` (world NED, unit), the tool level: one
/// `max_load` SOCP each (module doc). A solver failure is an error.
pub fn envelope<const N: usize>(
    model: &SmqtModel<N>,
    directions: &[Vec3],
) -> Result<Envelope, DesignError> {
    let level = Rot3::identity();
    let mut force = Vec::with_capacity(directions.len());
    let mut hovers = true;
    for e in directions {
        let w = design::tip_force_direction(model, &level, e);
        match design::max_load(model, &level, &w)? {
            Some(a) => force.push(a),
            None => {
                // α = 0 is feasible whenever the tool hovers: no solution means no hover
                hovers = false;
                force.push(0.0);
            }
        }
    }
    Ok(Envelope {
        directions: directions.to_vec(),
        force,
        hovers,
    })
}

/// The plotted envelopes ([`Envelopes`]) of a model of any supported size.
pub fn envelopes(model: &AnyModel) -> Result<Envelopes, String> {
    crate::with_model!(model, m => envelopes_n(m)).map_err(|e| format!("force envelope: {e}"))
}

fn envelopes_n<const N: usize>(m: &SmqtModel<N>) -> Result<Envelopes, DesignError> {
    Ok(Envelopes {
        horizontal: envelope(m, &horizontal_circle(PLANE_STEP_DEG))?,
        vertical: envelope(m, &vertical_circle(PLANE_STEP_DEG))?,
        sphere: envelope(m, &design::directions::fibonacci_sphere(SPHERE_POINTS))?,
    })
}

/// The plotted envelopes of a scenario `[model]` table (the start design, `start_spec`, or the
/// best, [`super::Outcome::model`]).
pub fn envelopes_of_spec(spec: &ModelSpec) -> Result<Envelopes, String> {
    let model = AnyModel::from_spec(spec)
        .map_err(|e| format!("force envelope: {}: {}", e.path, e.message))?;
    envelopes(&model)
}

#[cfg(test)]
mod tests {
    use super::*;
    use smqt_core::model::ModelParams;

    fn model<const N: usize>(p: ModelParams<N>) -> SmqtModel<N> {
        SmqtModel::new(p).unwrap()
    }

    #[test]
    fn great_circles_are_unit_in_their_plane_and_evenly_spaced() {
        let h = horizontal_circle(PLANE_STEP_DEG);
        let v = vertical_circle(PLANE_STEP_DEG);
        assert_eq!(h.len(), 144);
        assert_eq!(v.len(), 144);
        for (k, (a, b)) in h.iter().zip(&v).enumerate() {
            assert!((a.norm() - 1.0).abs() < 1e-15 && a.z == 0.0);
            assert!((b.norm() - 1.0).abs() < 1e-15 && b.y == 0.0);
            let next = &h[(k + 1) % h.len()];
            assert!((a.dot(next) - PLANE_STEP_DEG.to_radians().cos()).abs() < 1e-14);
        }
        // θ = 90°: east on the horizontal circle, down on the vertical one
        assert!((h[36] - Vec3::y()).norm() < 1e-15);
        assert!((v[36] - Vec3::z()).norm() < 1e-15);
        assert_eq!(great_circle(&Vec3::x(), &Vec3::y(), 7.0).len(), 52);
        assert!(great_circle(&Vec3::x(), &Vec3::y(), 0.0).is_empty());
        assert!(great_circle(&Vec3::x(), &Vec3::y(), Real::NAN).is_empty());
    }

    /// At the S2QT prototype (both cone axes vertical, φ = 32°, 20 N per quadrotor) a level tool
    /// holds a force along the joint line (±N) up to tan 32° · m g (the weight on the vertical
    /// thrust components, the cones bounding the horizontal ones; smqt_core::design's module
    /// doc, "Anchor"), and none across it (±E: its moment about the joint line, Prop. 1).
    /// Tolerance 1e-6 relative: clarabel's default feasibility and gap tolerances are 1e-8.
    #[test]
    fn the_s2qt_prototype_holds_tan_phi_times_its_weight_along_the_joint_line() {
        let m = model(ModelParams::<2>::s2qt_prototype());
        let h = envelope(&m, &horizontal_circle(PLANE_STEP_DEG)).unwrap();
        assert!(h.hovers);
        let expected = 32f64.to_radians().tan() * m.mass_total() * m.gravity();
        assert!((expected - 9.44).abs() < 5e-3, "{expected}");
        for k in [0, 72] {
            assert!(
                (h.force[k] - expected).abs() < 1e-6 * expected,
                "θ = {}°: {} vs {expected}",
                k as Real * PLANE_STEP_DEG,
                h.force[k]
            );
        }
        assert_eq!(h.force[36], 0.0);
        assert_eq!(h.force[108], 0.0);
    }

    /// The S3QT preset is symmetric under the mirror y → −y (attachments at 0°, ±120°, tip on
    /// the N axis): α(θ) = α(−θ) on the horizontal circle. With its tip moved onto the D axis
    /// it is symmetric under the 120° turn about D too: α(θ + 120°) = α(θ). Tolerance: 1e-6 of
    /// the largest force (the SOCPs of the two directions are solved separately, each to
    /// clarabel's 1e-8 tolerances).
    #[test]
    fn the_s3qt_envelope_has_the_presets_symmetries() {
        let preset = ModelParams::<3>::s3qt();
        let h = envelope(&model(preset), &horizontal_circle(PLANE_STEP_DEG)).unwrap();
        let n = h.force.len();
        let tol = 1e-6 * h.max();
        assert!(h.max() > 1.0);
        for k in 0..n {
            let mirrored = h.force[(n - k) % n];
            assert!((h.force[k] - mirrored).abs() < tol, "θ index {k}");
        }
        let mut centred = preset;
        centred.tip = Vec3::new(0.0, 0.0, 0.2);
        let h = envelope(&model(centred), &horizontal_circle(PLANE_STEP_DEG)).unwrap();
        let turn = n / 3; // 120° / 2.5° = 48 steps
        let tol = 1e-6 * h.max();
        let mut worst: Real = 0.0;
        for k in 0..n {
            worst = worst.max((h.force[k] - h.force[(k + turn) % n]).abs());
        }
        assert!(worst < tol, "{worst}");
        // and not rotationally symmetric with the tip ahead (the test can tell)
        let ahead = envelope(&model(preset), &horizontal_circle(PLANE_STEP_DEG)).unwrap();
        let off = (0..n)
            .map(|k| (ahead.force[k] - ahead.force[(k + turn) % n]).abs())
            .fold(0.0, Real::max);
        assert!(off > 100.0 * tol, "{off}");
    }

    /// Over the objective's own direction set, the envelope's minimum is the report's guaranteed
    /// force (the same SOCPs: equal to the last bit), here for the shipped problem's start.
    #[test]
    fn its_minimum_over_the_objectives_set_is_the_guaranteed_force() {
        let text = include_str!("../../../../designs/s3qt-optimize.toml");
        let (f, plan) = super::super::parse("s3qt-optimize.toml", text).unwrap();
        assert_eq!(plan.counts, [3]);
        let n = plan.counts[0];
        let problem = super::super::problem::<3>(&f).unwrap();
        let g = problem.evaluate_params(problem.base()).guaranteed.unwrap();
        let dirs: Vec<Vec3> = problem.directions.iter().map(|d| d.direction).collect();
        let spec = super::super::start_spec(&f, n);
        let m = model(spec.params::<3>().unwrap());
        let e = envelope(&m, &dirs).unwrap();
        assert_eq!(e.min(), Some((g.value, g.binding)));
        assert_eq!(e.force, g.per_direction);
    }

    #[test]
    fn a_tool_that_cannot_hover_has_a_zero_envelope() {
        let mut p = ModelParams::<3>::s3qt();
        p.tool.mass = 100.0;
        let e = envelope(&model(p), &vertical_circle(30.0)).unwrap();
        assert!(!e.hovers);
        assert!(e.force.iter().all(|a| *a == 0.0));
        assert_eq!(e.points().len(), 12);
    }
}
