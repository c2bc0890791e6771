//! The model presets: the one list of name, description, number of quadrotors and constructor
//! that the CLI (`smqt design --preset`, `smqt scenarios`) and the Python `Model.preset` /
//! `Model.presets` read.
//!
//! The parameters themselves are `smqt_core::model::ModelParams`' constructors
//! (`s2qt_prototype`, `s2qt_ideal`, `s3qt`); the scenario file names a preset with
//! [`Preset`] (re-exported as `crate::scenario::Preset`), whose kebab-case name is
//! [`PresetInfo::name`].

use smqt_core::model::{ModelError, ModelParams};
use smqt_core::SmqtModel;

use crate::sizes::AnyModel;
use serde::{Deserialize, Serialize};

/// A model preset of `smqt_core::model`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// `ModelParams::s2qt_prototype()`: the paper's prototype (joint line 5 cm above the centre of
    /// mass, φ = 32°, tip 0.75 m ahead).
    S2qtPrototype,
    /// `ModelParams::s2qt_ideal()`: Theorem 1's assumptions (joint line and tip through the centre
    /// of mass).
    S2qtIdeal,
    /// `ModelParams::s3qt()`: three quadrotors at 120°, cones tilted 30° outwards, φ = 65°.
    S3qt,
}

impl Preset {
    /// Number of quadrotors of the preset (from the one preset list, `crate::presets`).
    pub fn quad_count(self) -> usize {
        info(self).quad_count
    }
}

/// One model preset.
#[derive(Clone, Copy, Debug)]
pub struct PresetInfo {
    /// The scenario file's value.
    pub preset: Preset,
    /// Its name (`model.preset = "…"`, `--preset …`).
    pub name: &'static str,
    /// One line for listings.
    pub description: &'static str,
    /// Number of quadrotors N.
    pub quad_count: usize,
    build: fn() -> Result<AnyModel, ModelError>,
}

impl PresetInfo {
    /// The validated model.
    pub fn model(&self) -> Result<AnyModel, ModelError> {
        (self.build)()
    }
}

fn boxed<const N: usize>(p: ModelParams<N>) -> Result<AnyModel, ModelError>
where
    AnyModel: From<Box<SmqtModel<N>>>,
{
    SmqtModel::new(p).map(|m| AnyModel::from(Box::new(m)))
}

const S2QT_PROTOTYPE: PresetInfo = PresetInfo {
    preset: Preset::S2qtPrototype,
    name: "s2qt-prototype",
    description: "the paper's S2QT prototype (Sec. IV-A): two Hummingbirds, phi = 32 deg, tool CoM 5 cm below the joint line",
    quad_count: 2,
    build: || boxed(ModelParams::<2>::s2qt_prototype()),
};

const S2QT_IDEAL: PresetInfo = PresetInfo {
    preset: Preset::S2qtIdeal,
    name: "s2qt-ideal",
    description: "S2QT of Theorem 1's assumptions (eq. 9): joint line and tip through the tool's centre of mass",
    quad_count: 2,
    build: || boxed(ModelParams::<2>::s2qt_ideal()),
};

const S3QT: PresetInfo = PresetInfo {
    preset: Preset::S3qt,
    name: "s3qt",
    description: "S3QT like Fig. 1/Fig. 7: three Hummingbirds at 120 deg, cones tilted 30 deg outward, phi = 65 deg",
    quad_count: 3,
    build: || boxed(ModelParams::<3>::s3qt()),
};

/// Every preset, in listing order.
pub const PRESETS: &[PresetInfo] = &[S2QT_PROTOTYPE, S2QT_IDEAL, S3QT];

/// The entry of `preset` (an exhaustive match: a new [`Preset`] variant must be listed here).
pub fn info(preset: Preset) -> &'static PresetInfo {
    match preset {
        Preset::S2qtPrototype => &PRESETS[0],
        Preset::S2qtIdeal => &PRESETS[1],
        Preset::S3qt => &PRESETS[2],
    }
}

/// The preset called `name`.
pub fn by_name(name: &str) -> Option<&'static PresetInfo> {
    PRESETS.iter().find(|p| p.name == name)
}

/// The preset names, in listing order.
pub fn names() -> impl Iterator<Item = &'static str> + Clone {
    PRESETS.iter().map(|p| p.name)
}

/// "unknown preset `x`; valid presets: a, b, c".
pub fn unknown_message(name: &str) -> String {
    format!(
        "unknown preset `{name}`; valid presets: {}",
        names().collect::<Vec<_>>().join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_matches_the_scenario_names_counts_and_models() {
        for (k, p) in PRESETS.iter().enumerate() {
            // the file format's spelling is the list's name, both ways
            let parsed: Preset = serde_json::from_value(serde_json::json!(p.name)).unwrap();
            assert_eq!(parsed, p.preset, "{}", p.name);
            assert_eq!(serde_json::to_value(p.preset).unwrap(), p.name);
            assert_eq!(info(p.preset).name, PRESETS[k].name);
            assert_eq!(by_name(p.name).map(|q| q.preset), Some(p.preset));
            assert_eq!(p.quad_count, p.preset.quad_count(), "{}", p.name);
            let m = p.model().unwrap();
            assert_eq!(m.quad_count(), p.quad_count, "{}", p.name);
            // the same model as the scenario's `preset = "…"` builds
            let via_spec =
                AnyModel::from_spec(&crate::scenario::ModelSpec::preset(p.preset)).unwrap();
            assert_eq!(via_spec, m, "{}", p.name);
        }
        assert!(by_name("s4qt").is_none());
        assert_eq!(
            unknown_message("x"),
            "unknown preset `x`; valid presets: s2qt-prototype, s2qt-ideal, s3qt"
        );
    }
}
