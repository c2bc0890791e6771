//! Random models and states for the integration tests.
#![allow(dead_code)]
#![allow(clippy::needless_range_loop)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use smqt_core::model::hummingbird;
use smqt_core::{Attachment, Mat3, ModelParams, RigidBody, Rot3, SmqtModel, ToolState, Vec3};

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn vec3(r: &mut impl Rng, scale: f64) -> Vec3 {
    Vec3::new(
        r.random_range(-scale..scale),
        r.random_range(-scale..scale),
        r.random_range(-scale..scale),
    )
}

pub fn rotation(r: &mut impl Rng) -> Rot3 {
    // uniform enough for tests: random axis-angle up to π
    let axis = loop {
        let v = vec3(r, 1.0);
        if v.norm() > 0.1 {
            break v.normalize();
        }
    };
    Rot3::from_scaled_axis(axis * r.random_range(0.0..std::f64::consts::PI))
}

pub fn spd(r: &mut impl Rng, scale: f64) -> Mat3 {
    let a = Mat3::from_fn(|_, _| r.random_range(-1.0..1.0));
    (a * a.transpose() + Mat3::identity() * 0.2) * scale
}

/// A random inertia of a body: R diag(s₂+s₃, s₁+s₃, s₁+s₂) Rᵀ from random second moments
/// sₖ ∈ (0.1, 1)·scale and a random rotation R, so it is SPD and meets the triangle inequality
/// (each principal moment ≤ the sum of the other two), as `SmqtModel::new` requires.
pub fn body_inertia(r: &mut impl Rng, scale: f64) -> Mat3 {
    let s: [f64; 3] = core::array::from_fn(|_| r.random_range(0.1..1.0) * scale);
    let d = Mat3::from_diagonal(&Vec3::new(s[1] + s[2], s[0] + s[2], s[0] + s[1]));
    let rot = rotation(r).into_inner();
    rot * d * rot.transpose()
}

/// A random valid model: masses 0.2–2 kg, random body inertias, attachments within 0.8 m.
pub fn random_model<const N: usize>(r: &mut impl Rng) -> SmqtModel<N> {
    let mut quads = [hummingbird(); N];
    let mut att = [Attachment {
        r: Vec3::zeros(),
        p: Vec3::z(),
        phi: 0.5,
    }; N];
    for i in 0..N {
        quads[i].mass = r.random_range(0.2..2.0);
        quads[i].inertia = body_inertia(r, 0.01);
        att[i] = Attachment {
            r: vec3(r, 0.8),
            p: Vec3::new(r.random_range(-0.3..0.3), r.random_range(-0.3..0.3), 1.0),
            phi: r.random_range(0.2..1.2),
        };
    }
    let params = ModelParams {
        tool: RigidBody {
            mass: r.random_range(0.2..2.0),
            inertia: body_inertia(r, 0.05),
        },
        quadrotors: quads,
        attachments: att,
        gravity: 9.81,
        tip: vec3(r, 1.0),
    };
    SmqtModel::new(params).expect("random model is valid")
}

pub fn random_state(r: &mut impl Rng, v: f64, w: f64) -> ToolState {
    ToolState {
        position: vec3(r, 2.0),
        velocity: vec3(r, v),
        attitude: rotation(r),
        omega: vec3(r, w),
    }
}
