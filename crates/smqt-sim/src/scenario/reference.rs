//! `[reference]` and `[initial]`: the tool-tip reference (angles in degrees in the file) and the
//! initial offset from it.

use serde::{Deserialize, Serialize};
use smqt_core::trajectory::{self, MinJerk, TrajectoryError};

use super::error::finite3;
use super::{attitude_from_deg, v3, Reference, ScenarioError};

/// A plane of a rectangle or circle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlaneSpec {
    /// North–Down (vertical).
    #[default]
    NorthDown,
    /// East–Down (vertical).
    EastDown,
    /// North–East (horizontal).
    NorthEast,
}

impl PlaneSpec {
    pub(super) fn to_core(self) -> trajectory::Plane {
        match self {
            PlaneSpec::NorthDown => trajectory::Plane::NorthDown,
            PlaneSpec::EastDown => trajectory::Plane::EastDown,
            PlaneSpec::NorthEast => trajectory::Plane::NorthEast,
        }
    }
}

/// One minimum-jerk move of a [`ReferenceSpec::Waypoints`] sequence.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointSpec {
    /// Start time of the move (s).
    pub t0: f64,
    /// Duration of the move (s), > 0.
    pub duration: f64,
    /// Target tip position, world (m).
    pub tip: [f64; 3],
    /// Target attitude `[roll, pitch, yaw]` (degrees); default level.
    #[serde(default)]
    pub attitude_deg: [f64; 3],
}

/// The tool-tip reference (`kind = "hold" | "min-jerk" | "rectangle" | "circle" | "waypoints"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ReferenceSpec {
    /// A constant pose.
    Hold {
        /// Tip position, world (m).
        tip: [f64; 3],
        /// Attitude `[roll, pitch, yaw]` (degrees); default level.
        #[serde(default)]
        attitude_deg: [f64; 3],
    },
    /// One minimum-jerk move.
    MinJerk {
        /// Start tip position, world (m).
        start: [f64; 3],
        /// End tip position, world (m).
        end: [f64; 3],
        /// Start attitude (degrees); default level.
        #[serde(default)]
        start_attitude_deg: [f64; 3],
        /// End attitude (degrees); default level.
        #[serde(default)]
        end_attitude_deg: [f64; 3],
        /// Start time (s).
        t0: f64,
        /// Duration (s), > 0.
        duration: f64,
    },
    /// The vertical rectangle of Fig. 5 (`smqt_core::trajectory::Rectangle`).
    Rectangle {
        /// Centre, world (m).
        centre: [f64; 3],
        /// Extent along the plane's first axis (m).
        width: f64,
        /// Extent along the plane's second axis (m).
        height: f64,
        /// Time of one lap (s).
        period: f64,
        /// Start time (s); the tip waits at the first corner before.
        t0: f64,
        /// Plane (default `north-down`).
        #[serde(default)]
        plane: PlaneSpec,
        /// Constant attitude (degrees); default level (pitch and yaw zero, as in Fig. 5).
        #[serde(default)]
        attitude_deg: [f64; 3],
    },
    /// Constant speed on a circle (`smqt_core::trajectory::Circle`).
    Circle {
        /// Centre, world (m).
        centre: [f64; 3],
        /// Radius (m).
        radius: f64,
        /// Lap time (s).
        period: f64,
        /// Phase reference time (s).
        #[serde(default)]
        t0: f64,
        /// Phase at t0 (degrees).
        #[serde(default)]
        phase_deg: f64,
        /// Plane (default `north-down`).
        #[serde(default)]
        plane: PlaneSpec,
        /// Constant attitude (degrees).
        #[serde(default)]
        attitude_deg: [f64; 3],
    },
    /// A start pose followed by minimum-jerk moves (non-overlapping, in time order).
    Waypoints {
        /// Start tip position, world (m).
        start: [f64; 3],
        /// Start attitude (degrees); default level.
        #[serde(default)]
        start_attitude_deg: [f64; 3],
        /// The moves.
        moves: Vec<WaypointSpec>,
    },
}

impl ReferenceSpec {
    /// Checks the reference: the trajectories' own `validate` (`smqt_core::trajectory`, the one
    /// check of their values, field mapped to the scenario key), and the order of waypoints.
    pub(super) fn check(&self) -> Result<(), ScenarioError> {
        // the file's key for a core trajectory field (angles are in degrees in the file)
        fn key(field: &str) -> String {
            match field {
                "position" => "tip".into(),
                "phase" => "phase_deg".into(),
                f if f.ends_with("attitude") => format!("{f}_deg"),
                f => f.into(),
            }
        }
        let at = |e: TrajectoryError| {
            ScenarioError::from_core(format!("reference.{}", key(e.field())), &e)
        };
        match (self, self.build()) {
            (_, Reference::Hold(x)) => x.validate().map_err(at),
            (_, Reference::MinJerk(x)) => x.validate().map_err(at),
            (_, Reference::Rectangle(x)) => x.validate().map_err(at),
            (_, Reference::Circle(x)) => x.validate().map_err(at),
            (ReferenceSpec::Waypoints { moves, .. }, Reference::Sequence(built)) => {
                // move i starts where move i − 1 ends (or at `start`)
                let key_of = |i: usize, field: &str| match (field, i) {
                    ("start", 0) | ("start_attitude", 0) => key(field),
                    ("start", _) => format!("moves[{}].tip", i - 1),
                    ("start_attitude", _) => format!("moves[{}].attitude_deg", i - 1),
                    ("end", _) => format!("moves[{i}].tip"),
                    ("end_attitude", _) => format!("moves[{i}].attitude_deg"),
                    (f, _) => format!("moves[{i}].{f}"),
                };
                let mut end = f64::NEG_INFINITY;
                for (i, (m, b)) in moves.iter().zip(built.iter()).enumerate() {
                    b.validate().map_err(|e| {
                        ScenarioError::from_core(format!("reference.{}", key_of(i, e.field())), &e)
                    })?;
                    if m.t0 < end {
                        return Err(ScenarioError::new(
                            format!("reference.moves[{i}].t0"),
                            format!(
                                "starts at {} s, before the previous move ends ({end} s)",
                                m.t0
                            ),
                        ));
                    }
                    end = m.t0 + m.duration;
                }
                // no moves: the start pose held
                match built.first() {
                    Some(b) if moves.is_empty() => b.validate().map_err(at),
                    _ => Ok(()),
                }
            }
            (_, Reference::Sequence(_)) => Ok(()),
        }
    }

    /// The reference as a sampled trajectory.
    pub fn build(&self) -> Reference {
        match self {
            ReferenceSpec::Hold { tip, attitude_deg } => Reference::Hold(trajectory::Hold {
                position: v3(tip),
                attitude: attitude_from_deg(attitude_deg),
            }),
            ReferenceSpec::MinJerk {
                start,
                end,
                start_attitude_deg,
                end_attitude_deg,
                t0,
                duration,
            } => Reference::MinJerk(MinJerk {
                start: v3(start),
                end: v3(end),
                start_attitude: attitude_from_deg(start_attitude_deg),
                end_attitude: attitude_from_deg(end_attitude_deg),
                t0: *t0,
                duration: *duration,
            }),
            ReferenceSpec::Rectangle {
                centre,
                width,
                height,
                period,
                t0,
                plane,
                attitude_deg,
            } => Reference::Rectangle(trajectory::Rectangle {
                centre: v3(centre),
                width: *width,
                height: *height,
                period: *period,
                t0: *t0,
                plane: plane.to_core(),
                attitude: attitude_from_deg(attitude_deg),
            }),
            ReferenceSpec::Circle {
                centre,
                radius,
                period,
                t0,
                phase_deg,
                plane,
                attitude_deg,
            } => Reference::Circle(trajectory::Circle {
                centre: v3(centre),
                radius: *radius,
                period: *period,
                t0: *t0,
                phase: phase_deg.to_radians(),
                plane: plane.to_core(),
                attitude: attitude_from_deg(attitude_deg),
            }),
            ReferenceSpec::Waypoints {
                start,
                start_attitude_deg,
                moves,
            } => {
                let mut out = Vec::with_capacity(moves.len().max(1));
                let mut from = (v3(start), attitude_from_deg(start_attitude_deg));
                for m in moves {
                    let to = (v3(&m.tip), attitude_from_deg(&m.attitude_deg));
                    out.push(MinJerk {
                        start: from.0,
                        end: to.0,
                        start_attitude: from.1,
                        end_attitude: to.1,
                        t0: m.t0,
                        duration: m.duration,
                    });
                    from = to;
                }
                if out.is_empty() {
                    out.push(MinJerk::translation(from.0, from.0, from.1, 0.0, 1.0));
                }
                Reference::Sequence(out)
            }
        }
    }
}

/// Initial condition: the tool at rest, offset from the reference at t = 0, quadrotors aligned
/// with the tool and hovering (`PlantInit::hover`).
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Tip position offset from $y_d(0)$, world (m); default zero.
    #[serde(default)]
    pub tip_offset: [f64; 3],
    /// Attitude offset `[roll, pitch, yaw]` (degrees) applied in the tool frame:
    /// $R_0(0) = R_d(0)\,R(\text{offset})$; default zero.
    #[serde(default)]
    pub attitude_offset_deg: [f64; 3],
}

impl InitialSpec {
    pub(super) fn check(&self) -> Result<(), ScenarioError> {
        finite3("initial.tip_offset", &self.tip_offset)?;
        finite3("initial.attitude_offset_deg", &self.attitude_offset_deg)
    }
}
