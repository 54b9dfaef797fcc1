//! Plain-data parameters of a rod (serde), with validation that names the offending field.

use super::basis::StrainBasis;
use super::ModelError;
use serde::{Deserialize, Serialize};

/// Material of the rod (isotropic, Kelvin–Voigt viscoelastic).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Young's modulus E (Pa). Thesis: 425 kPa (Dragon Skin 20).
    pub youngs_modulus_pa: f64,
    /// Poisson's ratio ν (–), in (−1, 0.5]; G = E / (2(1+ν)). Default 0.5 (SoRoSim's, incompressible).
    #[serde(default = "default_poisson")]
    pub poisson_ratio: f64,
    /// Density ρ (kg/m³). Thesis: 1080 kg/m³ (its Table III's "g/cm³" is a unit slip).
    pub density_kg_m3: f64,
    /// Kelvin–Voigt shear viscosity η (Pa·s); bending and axial rows get 3η (Trouton). Default 1e4 (SoRoSim's).
    #[serde(default = "default_viscosity")]
    pub viscosity_pa_s: f64,
}

fn default_poisson() -> f64 {
    0.5
}
fn default_viscosity() -> f64 {
    1e4
}
fn default_quadrature_points() -> usize {
    11
}
fn default_magnus_order() -> u8 {
    4
}

/// Solid circular cross-section whose radius varies linearly in normalized arc length s ∈ [0, 1].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Section {
    /// Radius at the base, s = 0 (m). Thesis: 18.2 mm.
    pub radius_base_m: f64,
    /// Radius at the tip, s = 1 (m). Thesis: 5.8 mm. Equal to `radius_base_m` for a uniform rod.
    pub radius_tip_m: f64,
}

impl Section {
    /// Radius at normalized arc length `s` (m).
    #[inline]
    pub fn radius_m(&self, s: f64) -> f64 {
        self.radius_base_m + s * (self.radius_tip_m - self.radius_base_m)
    }
}

/// Placement of the rod's base frame in the global frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct BasePose {
    /// Base orientation as a rotation vector (rad), SoRoSim's convention. Thesis: (0, −0.785, 0).
    #[serde(default)]
    pub rotation_vector_rad: [f64; 3],
    /// Base position (m).
    #[serde(default)]
    pub position_m: [f64; 3],
}

/// Everything that defines a rod body (not its tendons, not gravity).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RodParams {
    /// Rest length L (m). Thesis: 0.356 m.
    pub length_m: f64,
    /// Cross-section.
    pub section: Section,
    /// Material.
    pub material: Material,
    /// Strain basis (which strain components are free, at which polynomial order).
    pub basis: StrainBasis,
    /// Number of Gauss–Legendre points N (two zero-weight end nodes are added). Default 11 (the thesis').
    #[serde(default = "default_quadrature_points")]
    pub quadrature_points: usize,
    /// Order of the Magnus (Zanna) expansion between nodes: 4 (default, SoRoSim's) or 2.
    #[serde(default = "default_magnus_order")]
    pub magnus_order: u8,
    /// Base placement.
    #[serde(default)]
    pub base: BasePose,
}

/// Checks that `value` is finite and passes `ok`, else names `field`.
pub(crate) fn check(field: &str, value: f64, ok: bool, rule: &str) -> Result<(), ModelError> {
    if !value.is_finite() {
        return Err(ModelError::invalid(field, format!("must be finite, got {value}")));
    }
    if !ok {
        return Err(ModelError::invalid(field, format!("must be {rule}, got {value}")));
    }
    Ok(())
}

impl RodParams {
    /// Validates every field; the error names the first offending one.
    pub fn validate(&self) -> Result<(), ModelError> {
        check("rod.length_m", self.length_m, self.length_m > 0.0, "> 0")?;
        let s = &self.section;
        check(
            "rod.section.radius_base_m",
            s.radius_base_m,
            s.radius_base_m > 0.0,
            "> 0",
        )?;
        check(
            "rod.section.radius_tip_m",
            s.radius_tip_m,
            s.radius_tip_m > 0.0,
            "> 0",
        )?;
        let m = &self.material;
        check(
            "rod.material.youngs_modulus_pa",
            m.youngs_modulus_pa,
            m.youngs_modulus_pa > 0.0,
            "> 0",
        )?;
        check(
            "rod.material.poisson_ratio",
            m.poisson_ratio,
            m.poisson_ratio > -1.0 && m.poisson_ratio <= 0.5,
            "in (-1, 0.5]",
        )?;
        check(
            "rod.material.density_kg_m3",
            m.density_kg_m3,
            m.density_kg_m3 > 0.0,
            "> 0",
        )?;
        check(
            "rod.material.viscosity_pa_s",
            m.viscosity_pa_s,
            m.viscosity_pa_s >= 0.0,
            ">= 0",
        )?;
        if self.quadrature_points == 0 || self.quadrature_points > 200 {
            return Err(ModelError::invalid(
                "rod.quadrature_points",
                format!("must be in 1..=200, got {}", self.quadrature_points),
            ));
        }
        if self.magnus_order != 2 && self.magnus_order != 4 {
            return Err(ModelError::invalid(
                "rod.magnus_order",
                format!("must be 2 or 4, got {}", self.magnus_order),
            ));
        }
        for (i, v) in self.base.rotation_vector_rad.iter().enumerate() {
            check(&format!("rod.base.rotation_vector_rad[{i}]"), *v, true, "finite")?;
        }
        for (i, v) in self.base.position_m.iter().enumerate() {
            check(&format!("rod.base.position_m[{i}]"), *v, true, "finite")?;
        }
        self.basis.validate()
    }
}
