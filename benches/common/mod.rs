//! What the benchmarks share: the evenly spaced model.

use smqt::core::model::{hummingbird, Attachment};
use smqt::core::{ModelParams, Real, SmqtModel, Vec3};

/// The S3QT preset's tool with N Hummingbirds evenly spaced on a `radius` circle at the preset's
/// height (−0.05 m), cone axes tilted `tilt_deg` outward, half-angles `phi_deg`.
pub fn ring<const N: usize>(radius: Real, tilt_deg: Real, phi_deg: Real) -> SmqtModel<N> {
    let s3 = ModelParams::<3>::s3qt();
    let tilt = tilt_deg.to_radians();
    let params = ModelParams::<N> {
        tool: s3.tool,
        quadrotors: [hummingbird(); N],
        attachments: core::array::from_fn(|k| {
            let th = k as Real * 2.0 * std::f64::consts::PI / N as Real;
            Attachment {
                r: Vec3::new(radius * th.cos(), radius * th.sin(), -0.05),
                p: Vec3::new(tilt.sin() * th.cos(), tilt.sin() * th.sin(), tilt.cos()),
                phi: phi_deg.to_radians(),
            }
        }),
        gravity: s3.gravity,
        tip: s3.tip,
    };
    SmqtModel::new(params).expect("valid")
}
