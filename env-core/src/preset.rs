//! Named rod presets, kept as data in `presets/*.toml` (every parameter in one place).

use crate::rod::{ModelError, Rod, RodParams};
use crate::tendon::Tendon;
use serde::{Deserialize, Serialize};

/// A rod with its tendons, the gravity of the loaded rods and the marker positions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    /// One line on what the preset is.
    #[serde(default)]
    pub description: String,
    /// Global gravitational acceleration of the gravity-loaded rods (m/s²).
    pub gravity_m_s2: [f64; 3],
    /// Normalized arc lengths of the marker disks (linkages); s = 0 is the base ring.
    pub linkages_s: Vec<f64>,
    /// The rod body.
    pub rod: RodParams,
    /// The tendons.
    pub tendons: Vec<Tendon>,
}

/// Names of the built-in presets.
pub const PRESET_NAMES: [&str; 1] = ["thesis"];

impl Preset {
    /// A built-in preset by name (`"thesis"`).
    pub fn named(name: &str) -> Result<Self, ModelError> {
        let text = match name {
            "thesis" => include_str!("../../presets/thesis.toml"),
            _ => {
                return Err(ModelError::invalid(
                    "preset",
                    format!("unknown preset `{name}` (known: {})", PRESET_NAMES.join(", ")),
                ))
            }
        };
        Self::from_toml(text)
    }

    /// The thesis preset.
    pub fn thesis() -> Self {
        Self::named("thesis").expect("the built-in thesis preset parses")
    }

    /// Parses and validates a preset from TOML text.
    pub fn from_toml(text: &str) -> Result<Self, ModelError> {
        let p: Preset = toml::from_str(text).map_err(|e| ModelError::invalid("preset", e.to_string()))?;
        p.validate()?;
        Ok(p)
    }

    /// Validates every field.
    pub fn validate(&self) -> Result<(), ModelError> {
        for (i, g) in self.gravity_m_s2.iter().enumerate() {
            crate::rod::params::check(&format!("gravity_m_s2[{i}]"), *g, true, "finite")?;
        }
        for (i, s) in self.linkages_s.iter().enumerate() {
            crate::rod::params::check(
                &format!("linkages_s[{i}]"),
                *s,
                (0.0..=1.0).contains(s),
                "in [0, 1]",
            )?;
        }
        self.rod.validate()?;
        for (i, t) in self.tendons.iter().enumerate() {
            t.path.validate(&format!("tendons[{i}].path"))?;
        }
        Ok(())
    }

    /// The rod with all the preset's tendons.
    pub fn build_rod(&self) -> Result<Rod, ModelError> {
        Rod::new(self.rod.clone(), self.tendons.clone())
    }

    /// Gravity as a vector.
    pub fn gravity(&self) -> crate::math::Vec3 {
        crate::math::Vec3::from_row_slice(&self.gravity_m_s2)
    }
}
