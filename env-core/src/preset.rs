//! Rod presets, kept as data in `presets/*.toml` (every parameter in one place): the built-in ones by name,
//! and preset files a command line loads (`--preset path/to/rod.toml`), which then have a name too.

use crate::rod::{ModelError, Rod, RodParams};
use crate::tendon::Tendon;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::{OnceLock, RwLock};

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

/// Preset files loaded by [`Preset::resolve`], by the path they were loaded from. Only a process that
/// loads files (a command line) fills it; a server never reads a file a request names.
fn loaded() -> &'static RwLock<HashMap<String, Preset>> {
    static LOADED: OnceLock<RwLock<HashMap<String, Preset>>> = OnceLock::new();
    LOADED.get_or_init(|| RwLock::new(HashMap::new()))
}

/// Whether a `--preset` value names a file: exactly when it ends in `.toml` (nothing is guessed from what
/// exists on disk, so `thesis` is always the built-in and `thesis.toml` always a file).
pub fn is_preset_file(spec: &str) -> bool {
    spec.ends_with(".toml")
}

impl Preset {
    /// A preset by name: a built-in (`"thesis"`), or a file loaded earlier by [`Preset::resolve`] (its path).
    pub fn named(name: &str) -> Result<Self, ModelError> {
        if name == "thesis" {
            return Self::from_toml(include_str!("../../presets/thesis.toml"));
        }
        if let Some(p) = loaded().read().expect("preset table").get(name) {
            return Ok(p.clone());
        }
        Err(ModelError::invalid(
            "preset",
            format!(
                "unknown preset `{name}` (known: {}; or a path to a preset file ending in .toml)",
                PRESET_NAMES.join(", ")
            ),
        ))
    }

    /// A preset from a command-line value: a path ending in `.toml` is read, validated and registered under
    /// that path (so a `TaskConfig { preset: path }` finds it); anything else is a built-in name.
    pub fn resolve(spec: &str) -> Result<Self, ModelError> {
        if !is_preset_file(spec) {
            return Self::named(spec);
        }
        let text = std::fs::read_to_string(spec).map_err(|e| {
            ModelError::invalid("preset", format!("cannot read the preset file `{spec}`: {e}"))
        })?;
        let preset = Self::from_toml(&text)
            .map_err(|e| ModelError::invalid("preset", format!("preset file `{spec}`: {e}")))?;
        loaded()
            .write()
            .expect("preset table")
            .insert(spec.to_string(), preset.clone());
        Ok(preset)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_file(name: &str, text: &str) -> String {
        let path = std::env::temp_dir().join(format!("softrod-preset-{}-{name}", std::process::id()));
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    }

    #[test] // A name is a built-in; a `.toml` value is a file, read once and then known by its path.
    fn names_and_files_are_told_apart_by_the_suffix() {
        assert!(!is_preset_file("thesis") && is_preset_file("rods/thesis.toml"));
        let stiff = include_str!("../../presets/thesis.toml").replace("425000.0", "850000.0");
        let path = temp_file("stiff.toml", &stiff);
        assert!(Preset::named(&path).is_err(), "not loaded yet");
        let p = Preset::resolve(&path).unwrap();
        assert_eq!(p.rod.material.youngs_modulus_pa, 850000.0);
        assert_eq!(Preset::named(&path).unwrap(), p);
        assert_eq!(Preset::resolve("thesis").unwrap(), Preset::thesis());
        std::fs::remove_file(&path).ok();
    }

    #[test] // Unknown names, missing and invalid files are errors that name the value and the cause.
    fn bad_presets_are_named() {
        let e = Preset::resolve("thesis2").unwrap_err().to_string();
        assert!(
            e.contains("unknown preset `thesis2`") && e.contains(".toml"),
            "{e}"
        );
        let e = Preset::resolve("/nonexistent/rod.toml").unwrap_err().to_string();
        assert!(
            e.contains("cannot read the preset file `/nonexistent/rod.toml`"),
            "{e}"
        );
        let path = temp_file("bad.toml", "gravity_m_s2 = [0.0, 0.0]\n");
        let e = Preset::resolve(&path).unwrap_err().to_string();
        assert!(e.contains(&format!("preset file `{path}`")), "{e}");
        std::fs::remove_file(&path).ok();
    }
}
