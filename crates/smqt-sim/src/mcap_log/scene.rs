//! The Foxglove 3D geometry of a run: the `/tf` frame tree, the `/scene` entities, the `/tool/*`
//! poses, and the reference path and tip trail drawn in the scene.
//!
//! Inputs follow the record module's conventions (NED world, body → world quaternions
//! `[w, x, y, z]`, tool-frame attachment geometry); outputs are Foxglove messages, whose
//! quaternions are `{x, y, z, w}`. Frames of the tree: `world` (right-handed Z-up root) → `ned`
//! → `tool`, `tool_reference`, `quad_1` … `quad_N` (see [`quad_frame_id`]).

use foxglove::messages::{
    self as fg, line_primitive, ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive,
    FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose, PoseInFrame, SceneEntity,
    SpherePrimitive, Timestamp,
};

use super::norm;
use crate::record::{AttachmentInfo, Frame, RunInfo};

/// Log time (ns) → Foxglove timestamp (seconds saturate at `u32::MAX`).
pub(super) fn stamp(t_ns: u64) -> Timestamp {
    let sec = (t_ns / 1_000_000_000).min(u32::MAX as u64) as u32;
    Timestamp::new(sec, (t_ns % 1_000_000_000) as u32)
}

/// A value of a Foxglove message at **f32 precision**: the nearest `f32`, as the `f64` that
/// Foxglove's schemas hold. Relative error ≤ 2⁻²⁴ (0.06 µm at 1 m, 1e-7 rad in a unit
/// quaternion), the precision of the `/telemetry/*` channels, which hold the same positions
/// and attitudes as `f32`. Such a double's 29 low mantissa bits are zero, which zstd compresses:
/// the 10-s `s3qt-pose` log is ≈ 9 % smaller (docs/BENCHMARKS.md, "MCAP logs: what they cost").
/// Non-finite values stay as they are, and a finite value beyond `f32`'s range keeps its `f64`
/// value (it is not turned into ±inf).
pub(super) fn f32_precision(x: f64) -> f64 {
    let r = x as f32;
    if r.is_finite() || !x.is_finite() {
        f64::from(r)
    } else {
        x
    }
}

fn v3(a: &[f64; 3]) -> fg::Vector3 {
    fg::Vector3 {
        x: f32_precision(a[0]),
        y: f32_precision(a[1]),
        z: f32_precision(a[2]),
    }
}

fn p3(a: &[f64; 3]) -> Point3 {
    Point3 {
        x: f32_precision(a[0]),
        y: f32_precision(a[1]),
        z: f32_precision(a[2]),
    }
}

/// A quaternion as written: its components at f32 precision ([`f32_precision`]). The rotation
/// functions below compute in `f64`; messages get their results through this.
fn q32(q: fg::Quaternion) -> fg::Quaternion {
    fg::Quaternion {
        x: f32_precision(q.x),
        y: f32_precision(q.y),
        z: f32_precision(q.z),
        w: f32_precision(q.w),
    }
}

/// `[w, x, y, z]` → Foxglove `{x, y, z, w}`, normalised (identity for a zero or non-finite input).
fn quat(q: &[f64; 4]) -> fg::Quaternion {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if !(n.is_finite() && n > 0.0) {
        return IDENTITY;
    }
    fg::Quaternion {
        x: q[1] / n,
        y: q[2] / n,
        z: q[3] / n,
        w: q[0] / n,
    }
}

const IDENTITY: fg::Quaternion = fg::Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

fn pose(p: &[f64; 3], q: fg::Quaternion) -> Option<Pose> {
    Some(Pose {
        position: Some(v3(p)),
        orientation: Some(q32(q)),
    })
}

/// A `/tool/*` message: position `p` (m) and attitude `q` (`[w, x, y, z]`, body → world) in the
/// `ned` frame, stamped at `t_ns`.
pub(super) fn pose_in_ned(t_ns: u64, p: &[f64; 3], q: &[f64; 4]) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(stamp(t_ns)),
        frame_id: "ned".into(),
        pose: pose(p, quat(q)),
    }
}

/// A unit axis of a primitive's own frame (the axis Foxglove draws it along), and a unit axis
/// perpendicular to it, about which a half turn takes it onto its opposite.
struct Axis {
    unit: [f64; 3],
    half_turn_about: [f64; 3],
}

/// +x: arrows point along it (opposite: half turn about z).
const X_AXIS: Axis = Axis {
    unit: [1.0, 0.0, 0.0],
    half_turn_about: [0.0, 0.0, 1.0],
};

/// +z: cylinders and flat cubes (cones, the contact surface) are drawn along it (opposite: half
/// turn about x).
const Z_AXIS: Axis = Axis {
    unit: [0.0, 0.0, 1.0],
    half_turn_about: [1.0, 0.0, 0.0],
};

/// Quaternion (Foxglove order) of the shortest rotation taking `axis.unit` = a onto the direction
/// of `v`.
///
/// With u = v / |v| and θ the angle from a to u, q = [1 + a·u, a × u] / ‖[1 + a·u, a × u]‖ =
/// [cos(θ/2), sin(θ/2) (a × u)/|a × u|], since 1 + cos θ = 2 cos²(θ/2) and |a × u| = sin θ =
/// 2 sin(θ/2) cos(θ/2).
///
/// Near-singular cases: |v| ≤ 1e-12 or non-finite gives the identity; u ≈ −a (1 + a·u < 1e-9,
/// where both parts of q vanish and its axis is undefined) gives the half turn about
/// `axis.half_turn_about`.
fn quat_axis_to(axis: &Axis, v: &[f64; 3]) -> fg::Quaternion {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if !(n.is_finite() && n > 1e-12) {
        return IDENTITY;
    }
    let u = [v[0] / n, v[1] / n, v[2] / n];
    let a = axis.unit;
    let w = 1.0 + (a[0] * u[0] + a[1] * u[1] + a[2] * u[2]);
    if w < 1e-9 {
        let [x, y, z] = axis.half_turn_about;
        return fg::Quaternion { x, y, z, w: 0.0 };
    }
    let (x, y, z) = (
        a[1] * u[2] - a[2] * u[1],
        a[2] * u[0] - a[0] * u[2],
        a[0] * u[1] - a[1] * u[0],
    );
    let m = (w * w + x * x + y * y + z * z).sqrt();
    fg::Quaternion {
        x: x / m,
        y: y / m,
        z: z / m,
        w: w / m,
    }
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn entity(t_ns: u64, frame_id: &str, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: Some(stamp(t_ns)),
        frame_id: frame_id.to_owned(),
        id: id.to_owned(),
        frame_locked: true,
        ..Default::default()
    }
}

/// Frame id of quadrotor `i` (0-based index, 1-based name as in the paper: `quad_1`, `quad_2`, …).
pub fn quad_frame_id(i: usize) -> String {
    format!("quad_{}", i + 1)
}

/// The `/tf` message of frame `f`: `world` → `ned`, and `ned` → `tool`, `tool_reference`, each
/// quadrotor.
pub(super) fn transforms(t_ns: u64, f: &Frame) -> FrameTransforms {
    let ts = Some(stamp(t_ns));
    let mut transforms = Vec::with_capacity(f.quads.len() + 3);
    transforms.push(FrameTransform {
        timestamp: ts,
        parent_frame_id: "world".into(),
        child_frame_id: "ned".into(),
        translation: Some(v3(&[0.0; 3])),
        // NED → right-handed Z-up: half turn about X, (N, E, D) ↦ (N, −E, −D)
        rotation: Some(fg::Quaternion {
            x: 1.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        }),
    });
    transforms.push(FrameTransform {
        timestamp: ts,
        parent_frame_id: "ned".into(),
        child_frame_id: "tool".into(),
        translation: Some(v3(&f.tool.position_world)),
        rotation: Some(q32(quat(&f.tool.attitude))),
    });
    transforms.push(FrameTransform {
        timestamp: ts,
        parent_frame_id: "ned".into(),
        child_frame_id: "tool_reference".into(),
        translation: Some(v3(&f.tip_ref_position_world)),
        rotation: Some(q32(quat(&f.ref_attitude))),
    });
    for (i, q) in f.quads.iter().enumerate() {
        transforms.push(FrameTransform {
            timestamp: ts,
            parent_frame_id: "ned".into(),
            child_frame_id: quad_frame_id(i),
            translation: Some(v3(&q.position_world)),
            rotation: Some(q32(quat(&q.attitude))),
        });
    }
    FrameTransforms { transforms }
}

/// Entities that only depend on the run (tool body, quadrotors, cones, surface), appended to
/// `out`.
pub(super) fn static_entities(info: &RunInfo, t_ns: u64, out: &mut Vec<SceneEntity>) {
    // tool: a rod from the centre of mass to the tip and to each joint, spheres at both ends
    let mut tool = entity(t_ns, "tool", "tool");
    let mut points = Vec::new();
    for a in &info.attachments {
        points.push(p3(&[0.0; 3]));
        points.push(p3(&a.r_tool));
    }
    points.push(p3(&[0.0; 3]));
    points.push(p3(&info.tip_tool));
    tool.lines.push(LinePrimitive {
        r#type: line_primitive::Type::LineList as i32,
        pose: pose(&[0.0; 3], IDENTITY),
        thickness: 0.02,
        scale_invariant: false,
        points,
        color: color(0.75, 0.75, 0.78, 1.0),
        ..Default::default()
    });
    tool.spheres.push(SpherePrimitive {
        pose: pose(&[0.0; 3], IDENTITY),
        size: Some(v3(&[0.06; 3])),
        color: color(0.6, 0.6, 0.65, 1.0),
    });
    tool.spheres.push(SpherePrimitive {
        pose: pose(&info.tip_tool, IDENTITY),
        size: Some(v3(&[0.05; 3])),
        color: color(0.9, 0.15, 0.15, 1.0),
    });
    out.push(tool);
    for (i, a) in info.attachments.iter().enumerate() {
        out.push(joint_cone(t_ns, i, a));
        out.push(quadrotor(t_ns, i, a));
    }
    if let Some(s) = &info.contact_surface {
        let mut e = entity(t_ns, "ned", "surface");
        e.frame_locked = false;
        let n = s.normal_world;
        let nn = norm(&n).max(1e-12);
        let centre = [
            s.point_world[0] - n[0] / nn * 0.005,
            s.point_world[1] - n[1] / nn * 0.005,
            s.point_world[2] - n[2] / nn * 0.005,
        ];
        e.cubes.push(CubePrimitive {
            pose: pose(&centre, quat_axis_to(&Z_AXIS, &n)),
            size: Some(v3(&[3.0, 3.0, 0.01])),
            color: color(0.55, 0.45, 0.35, 0.5),
        });
        out.push(e);
    }
}

/// Joint cone `i` (tool frame): apex at r_i, 0.25 m long, opening along −p_i (where the rotors'
/// thrust points) with the cone's half-angle (clamped to 0.01 rad … 80°).
fn joint_cone(t_ns: u64, i: usize, a: &AttachmentInfo) -> SceneEntity {
    let h = 0.25;
    let phi = a.cone_half_angle.clamp(0.01, 80f64.to_radians());
    let radius = h * phi.tan();
    let up = [
        -a.cone_axis_tool[0],
        -a.cone_axis_tool[1],
        -a.cone_axis_tool[2],
    ];
    let un = norm(&up).max(1e-12);
    let centre = [
        a.r_tool[0] + up[0] / un * h / 2.0,
        a.r_tool[1] + up[1] / un * h / 2.0,
        a.r_tool[2] + up[2] / un * h / 2.0,
    ];
    let mut cone = entity(t_ns, "tool", &format!("cone_{}", i + 1));
    cone.cylinders.push(CylinderPrimitive {
        pose: pose(&centre, quat_axis_to(&Z_AXIS, &up)),
        size: Some(v3(&[2.0 * radius, 2.0 * radius, h])),
        bottom_scale: 0.0,
        top_scale: 1.0,
        color: color(0.2, 0.6, 1.0, 0.18),
    });
    cone
}

/// Quadrotor `i` in its own frame: two crossed arms, four rotor discs (X configuration, the front
/// two orange), a hub.
fn quadrotor(t_ns: u64, i: usize, a: &AttachmentInfo) -> SceneEntity {
    let l = a.arm_length;
    let mut quad = entity(t_ns, &quad_frame_id(i), &quad_frame_id(i));
    let s = std::f64::consts::FRAC_1_SQRT_2;
    for angle in [std::f64::consts::FRAC_PI_4, -std::f64::consts::FRAC_PI_4] {
        let (sz, cz) = ((angle / 2.0).sin(), (angle / 2.0).cos());
        quad.cubes.push(CubePrimitive {
            pose: pose(
                &[0.0; 3],
                fg::Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: sz,
                    w: cz,
                },
            ),
            size: Some(v3(&[2.0 * l, 0.02, 0.015])),
            color: color(0.15, 0.15, 0.18, 1.0),
        });
    }
    for (x, y) in [(1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0)] {
        let front = x > 0.0;
        quad.cylinders.push(CylinderPrimitive {
            pose: pose(&[x * l * s, y * l * s, -0.02], IDENTITY),
            size: Some(v3(&[0.75 * l, 0.75 * l, 0.005])),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: if front {
                color(0.95, 0.55, 0.1, 0.55)
            } else {
                color(0.3, 0.3, 0.35, 0.55)
            },
        });
    }
    quad.cubes.push(CubePrimitive {
        pose: pose(&[0.0; 3], IDENTITY),
        size: Some(v3(&[0.08, 0.08, 0.04])),
        color: color(0.1, 0.1, 0.12, 1.0),
    });
    quad
}

/// Entities that change every frame (thrust arrows, commanded Γᵢ, reference tip marker),
/// appended to `out`. `thrust_arrow_scale` is the arrows' length per force (m/N); `attachments`
/// places the Γᵢ arrows (none are drawn for a quadrotor without one).
pub(super) fn dynamic_entities(
    attachments: &[AttachmentInfo],
    thrust_arrow_scale: f64,
    t_ns: u64,
    f: &Frame,
    out: &mut Vec<SceneEntity>,
) {
    let scale = thrust_arrow_scale;
    // rotors' force on quadrotor i is −λ R_i e₃: an arrow along −z of the body (FRD)
    let up_body = quat_axis_to(&X_AXIS, &[0.0, 0.0, -1.0]);
    for (i, q) in f.quads.iter().enumerate() {
        let mut e = entity(t_ns, &quad_frame_id(i), &format!("thrust_{}", i + 1));
        let len = (q.lambda * scale).max(0.0);
        e.arrows.push(ArrowPrimitive {
            pose: pose(&[0.0; 3], up_body),
            shaft_length: f32_precision(len * 0.8),
            shaft_diameter: 0.015,
            head_length: f32_precision(len * 0.2),
            head_diameter: 0.04,
            color: color(1.0, 0.45, 0.0, 0.95),
        });
        out.push(e);
        // commanded Γ_i drawn at the joint in the tool frame, as a force (−Γ_i)
        if let Some(a) = attachments.get(i) {
            let g = [-q.gamma_tool[0], -q.gamma_tool[1], -q.gamma_tool[2]];
            let len = norm(&g) * scale;
            let mut e = entity(t_ns, "tool", &format!("gamma_cmd_{}", i + 1));
            e.arrows.push(ArrowPrimitive {
                pose: pose(&a.r_tool, quat_axis_to(&X_AXIS, &g)),
                shaft_length: f32_precision(len * 0.8),
                shaft_diameter: 0.008,
                head_length: f32_precision(len * 0.2),
                head_diameter: 0.025,
                color: color(0.1, 0.8, 0.3, 0.7),
            });
            out.push(e);
        }
    }
    let mut r = entity(t_ns, "ned", "tip_reference");
    r.frame_locked = false;
    r.spheres.push(SpherePrimitive {
        pose: pose(&f.tip_ref_position_world, IDENTITY),
        size: Some(v3(&[0.04; 3])),
        color: color(0.1, 0.85, 0.2, 0.9),
    });
    out.push(r);
}

/// The drawn reference path and tip trail (world positions, m), sampled every `period` of
/// simulation time and kept to a bounded number of points.
#[derive(Debug)]
pub(super) struct Trails {
    reference: Vec<[f64; 3]>,
    tip: Vec<[f64; 3]>,
    /// Current sampling period (s); doubles at every thinning.
    period: f64,
    next_t: f64,
    /// Most points per path (at least 4).
    max_points: usize,
}

impl Trails {
    /// Empty paths sampled every `period` (s, at least 1 µs), at most `max_points` points each
    /// (at least 4).
    pub(super) fn new(period: f64, max_points: usize) -> Self {
        Self {
            reference: Vec::new(),
            tip: Vec::new(),
            period: period.max(1e-6),
            next_t: f64::NEG_INFINITY,
            max_points: max_points.max(4),
        }
    }

    /// Adds frame `f`'s reference and tip positions when a sampling period has passed (1 µs of
    /// slack). Past `max_points`, every other point is dropped and the period doubles.
    pub(super) fn push(&mut self, f: &Frame) {
        if f.t < self.next_t - 1e-6 {
            return;
        }
        self.next_t = f.t + self.period;
        self.reference.push(f.tip_ref_position_world);
        self.tip.push(f.tip_position_world);
        if self.reference.len() > self.max_points {
            // thin out: keep every other point, and sample half as often from now on
            for p in [&mut self.reference, &mut self.tip] {
                let kept: Vec<[f64; 3]> = p.iter().step_by(2).copied().collect();
                *p = kept;
            }
            self.period *= 2.0;
        }
    }

    /// The two paths as line strips in `ned` (each once it has two points), appended to `out`.
    pub(super) fn entities(&self, t_ns: u64, out: &mut Vec<SceneEntity>) {
        for (id, pts, c) in [
            (
                "reference_path",
                &self.reference,
                color(0.1, 0.85, 0.2, 0.9),
            ),
            ("tip_trail", &self.tip, color(0.9, 0.15, 0.15, 0.9)),
        ] {
            if pts.len() < 2 {
                continue;
            }
            let mut e = entity(t_ns, "ned", id);
            e.frame_locked = false;
            e.lines.push(LinePrimitive {
                r#type: line_primitive::Type::LineStrip as i32,
                pose: pose(&[0.0; 3], IDENTITY),
                thickness: 2.0,
                scale_invariant: true,
                points: pts.iter().map(p3).collect(),
                color: c,
                ..Default::default()
            });
            out.push(e);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Round to nearest: within half an f32 ulp, |r − x| ≤ 2⁻²⁴ |x| for normal f32 values (IEEE
    /// 754), and 2⁻¹⁵⁰ absolute below f32's smallest normal; exactly representable as f32 (the
    /// low 29 mantissa bits are zero); beyond f32's range the f64 is kept; NaN and ±inf stay.
    #[test]
    fn f32_precision_is_round_to_nearest_and_keeps_what_f32_cannot_hold() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..100_000 {
            let x: f64 = rng.random_range(-1.0..1.0) * 10f64.powi(rng.random_range(-50..39));
            let r = f32_precision(x);
            let bound = (x.abs() * 2f64.powi(-24)).max(2f64.powi(-150));
            assert!((r - x).abs() <= bound, "{x} -> {r}");
            assert_eq!(r.to_bits() & ((1 << 29) - 1), 0, "{x} -> {r}");
            assert_eq!(f64::from(r as f32), r);
        }
        for x in [1e39, -3.5e300, f64::MAX, f64::MIN] {
            assert_eq!(f32_precision(x), x);
        }
        assert!(f32_precision(f64::NAN).is_nan());
        assert_eq!(f32_precision(f64::INFINITY), f64::INFINITY);
        assert_eq!(f32_precision(f64::NEG_INFINITY), f64::NEG_INFINITY);
        assert_eq!(f32_precision(0.1), f64::from(0.1f32));
    }

    #[test]
    fn rotations() {
        let q = quat_axis_to(&X_AXIS, &[0.0, 0.0, -1.0]);
        // rotate x by q: should give -z
        let v = rotate(&q, [1.0, 0.0, 0.0]);
        assert!((v[2] + 1.0).abs() < 1e-12 && v[0].abs() < 1e-12);
        let q = quat_axis_to(&Z_AXIS, &[0.0, 1.0, 0.0]);
        let v = rotate(&q, [0.0, 0.0, 1.0]);
        assert!((v[1] - 1.0).abs() < 1e-12);
        let q = quat_axis_to(&Z_AXIS, &[0.0, 0.0, -1.0]);
        let v = rotate(&q, [0.0, 0.0, 1.0]);
        assert!((v[2] + 1.0).abs() < 1e-12);
    }

    /// Against nalgebra's `rotation_between` (an independent construction): both axes, many
    /// directions, the exact opposites and the degenerate inputs.
    #[test]
    fn axis_to_direction_matches_nalgebra() {
        let dirs = (0..200).map(|k| {
            let k = k as f64;
            [
                (0.7 * k).sin() * 2.0,
                (1.3 * k + 0.2).cos(),
                (0.37 * k).sin() - 0.1,
            ]
        });
        for axis in [&X_AXIS, &Z_AXIS] {
            let a = nalgebra::Vector3::from(axis.unit);
            for v in dirs.clone() {
                let q = quat_axis_to(axis, &v);
                let expected =
                    nalgebra::UnitQuaternion::rotation_between(&a, &nalgebra::Vector3::from(v))
                        .unwrap();
                let got = unit(&q);
                // shortest rotation is unique away from u = −a: same quaternion up to sign
                let d = (got.coords - expected.coords)
                    .norm()
                    .min((got.coords + expected.coords).norm());
                assert!(d < 1e-12, "{v:?}: {d:e}");
            }
            // the opposite direction: the half turn, which maps a onto −a
            let opposite = [
                -3.0 * axis.unit[0],
                -3.0 * axis.unit[1],
                -3.0 * axis.unit[2],
            ];
            let o = rotate(&quat_axis_to(axis, &opposite), axis.unit);
            assert!((nalgebra::Vector3::from(o) + a).norm() < 1e-12);
            // degenerate inputs: the identity
            for v in [[0.0; 3], [f64::NAN, 0.0, 1.0], [1e-13, 0.0, 0.0]] {
                assert_eq!(quat_axis_to(axis, &v), IDENTITY);
            }
        }
    }

    #[test]
    fn trails_thin_out_and_slow_down() {
        let frame = |k: u32| Frame {
            t: f64::from(k) * 0.01,
            tip_position_world: [f64::from(k), 0.0, 0.0],
            ..Default::default()
        };
        let mut trails = Trails::new(0.05, 4);
        for k in 0..=20 {
            trails.push(&frame(k));
        }
        // samples at t = 0, .05, .10, .15, .20: five > 4 points, so every other one is kept
        assert_eq!(
            trails.tip,
            [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [20.0, 0.0, 0.0]]
        );
        assert_eq!(trails.reference.len(), 3);
        assert_eq!(trails.period, 0.1);
        let mut out = Vec::new();
        trails.entities(0, &mut out);
        assert_eq!(out.len(), 2);
        for k in 21..1000 {
            trails.push(&frame(k));
            assert!(trails.tip.len() <= 4);
        }
        // a path of one point is not drawn
        let mut one = Trails::new(0.05, 4);
        one.push(&frame(0));
        out.clear();
        one.entities(0, &mut out);
        assert!(out.is_empty());
    }

    fn unit(q: &fg::Quaternion) -> nalgebra::UnitQuaternion<f64> {
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z))
    }

    fn rotate(q: &fg::Quaternion, v: [f64; 3]) -> [f64; 3] {
        let o = unit(q) * nalgebra::Vector3::new(v[0], v[1], v[2]);
        [o.x, o.y, o.z]
    }
}
