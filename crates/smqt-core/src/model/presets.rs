//! Presets: the AscTec Hummingbird and the paper's S2QT (prototype and Theorem 1's ideal) and S3QT.

use super::{Attachment, ModelParams, QuadrotorParams, RigidBody, STANDARD_GRAVITY};
use crate::math;
use crate::{Mat3, Real, Vec3};

/// The AscTec Hummingbird of the paper's prototype (Sec. IV-A): 0.6 kg, 20 N total thrust.
///
/// Inertia and rotor coefficients are literature estimates for the Hummingbird (arm 0.17 m,
/// Ixx = Iyy ≈ 3.6e-3, Izz ≈ 7.2e-3 kg·m²; k_f = 6.1e-6 N·s²/rad² gives 5 N per rotor near
/// 900 rad/s; k_m/k_f = 0.016 m; 20 ms motors).
pub fn hummingbird() -> QuadrotorParams {
    QuadrotorParams {
        mass: 0.6,
        inertia: Mat3::from_diagonal(&Vec3::new(3.6e-3, 3.6e-3, 7.2e-3)),
        arm_length: 0.17,
        rotor_thrust_coefficient: 6.1e-6,
        rotor_drag_coefficient: 6.1e-6 * 0.016,
        rotor_thrust_max: 5.0,
        min_axial_thrust: 0.0,
        motor_time_constant: 0.02,
    }
}

impl ModelParams<2> {
    /// The paper's S2QT prototype (Sec. IV-A, Fig. 3): two Hummingbirds (0.6 kg, 20 N), tool and
    /// joints 0.34 kg, cones $p_i = e_3$, $\phi_i = 32°$.
    ///
    /// Chosen geometry (the paper gives no numbers): joints 0.70 m apart on the tool's N axis
    /// ($\bar r = 0.35$ m, enough for two 0.54 m rotor spans); the tool's centre of mass 5 cm *below*
    /// the joint line, so $r_{1,2} = (\mp 0.35, 0, -0.05)$ m, which makes the unactuated roll about the
    /// joint line gravity-stable as in the paper; the tip 0.75 m forward at the height of the centre
    /// of mass, $d = (0.75, 0, 0)$ m, i.e. 5 cm below the joint line (the prototype's tip is off the
    /// line too). Tool inertia of a 1 m rod: diag(0.002, 0.030, 0.030) kg·m².
    pub fn s2qt_prototype() -> Self {
        let phi = 32.0f64.to_radians();
        Self {
            tool: RigidBody {
                mass: 0.34,
                inertia: Mat3::from_diagonal(&Vec3::new(0.002, 0.030, 0.030)),
            },
            quadrotors: [hummingbird(); 2],
            attachments: [
                Attachment {
                    r: Vec3::new(-0.35, 0.0, -0.05),
                    p: Vec3::z(),
                    phi,
                },
                Attachment {
                    r: Vec3::new(0.35, 0.0, -0.05),
                    p: Vec3::z(),
                    phi,
                },
            ],
            gravity: STANDARD_GRAVITY,
            tip: Vec3::new(0.75, 0.0, 0.0),
        }
    }

    /// The S2QT of Theorem 1's assumptions, eq. (9): as [`Self::s2qt_prototype`] but with the joint
    /// line through the tool's centre of mass, $r_1 = -r_2 = -\bar r e_1$ ($\bar r = 0.35$ m), and the
    /// tip on that line, $d = \bar d e_1$ ($\bar d = 0.75$ m). Used where Theorem 1 must hold exactly.
    pub fn s2qt_ideal() -> Self {
        let mut p = Self::s2qt_prototype();
        p.attachments[0].r = Vec3::new(-0.35, 0.0, 0.0);
        p.attachments[1].r = Vec3::new(0.35, 0.0, 0.0);
        p.tip = Vec3::new(0.75, 0.0, 0.0);
        p
    }
}

impl ModelParams<3> {
    /// An S3QT like the paper's Fig. 1 / Fig. 7: three Hummingbirds at 120° on a circle of radius
    /// 0.45 m around the tool's centre of mass (quadrotor 1 forward, on the N axis), joints 5 cm
    /// above the centre of mass; tool 0.5 kg, diag(0.02, 0.02, 0.035) kg·m²; tip $d = (0.9, 0, 0)$ m.
    ///
    /// Each cone axis is tilted 30° outward from $e_3$ and has $\phi_i = 65°$, so a hovering
    /// quadrotor ($\Gamma_i \parallel e_3$) sits 35° from its cone boundary and the three cones
    /// together reach slightly past the horizontal: force closure (Prop. 2) holds, i.e. every wrench
    /// direction can be produced.
    pub fn s3qt() -> Self {
        let radius = 0.45;
        let tilt = 30.0f64.to_radians();
        let phi = 65.0f64.to_radians();
        let mk = |k: usize| {
            let th = (k as Real) * 2.0 * core::f64::consts::PI / 3.0;
            let (s, c) = (math::sin(th), math::cos(th));
            Attachment {
                r: Vec3::new(radius * c, radius * s, -0.05),
                p: Vec3::new(math::sin(tilt) * c, math::sin(tilt) * s, math::cos(tilt)),
                phi,
            }
        };
        Self {
            tool: RigidBody {
                mass: 0.5,
                inertia: Mat3::from_diagonal(&Vec3::new(0.02, 0.02, 0.035)),
            },
            quadrotors: [hummingbird(); 3],
            attachments: [mk(0), mk(1), mk(2)],
            gravity: STANDARD_GRAVITY,
            tip: Vec3::new(0.9, 0.0, 0.0),
        }
    }
}
