//! Strain bases: per strain component an order or "off", monomial or Legendre polynomials in the
//! normalized arc length X ∈ [0, 1]; angular rows scaled by 1/L so bending coordinates are in radians.

use super::{ModelError, MAX_DOF};
use serde::{Deserialize, Serialize};

/// Polynomial family of the strain basis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BasisFamily {
    /// 1, X, X², … (the thesis' eq. 7).
    #[default]
    Monomial,
    /// P₀, P₁, P₂, … of y = 2X − 1 (SoRoSim's GUI default; better conditioned).
    Legendre,
}

/// Names of the six strain components, in ξ order.
pub const STRAIN_NAMES: [&str; 6] = [
    "torsion",
    "bending_y",
    "bending_z",
    "elongation",
    "shear_y",
    "shear_z",
];

/// Which strain components are free and at which order (`None` = off). Coordinates q run over the
/// components in ξ order (torsion, bending y, bending z, elongation, shear y, shear z), within a
/// component from order 0 upward. The thesis basis: bending_y = 2, elongation = 0 (4 DOF).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct StrainBasis {
    /// Polynomial family.
    #[serde(default)]
    pub family: BasisFamily,
    /// Order of the torsion (κ_x) basis, or off.
    #[serde(default)]
    pub torsion: Option<u32>,
    /// Order of the bending-about-y (κ_y) basis, or off.
    #[serde(default)]
    pub bending_y: Option<u32>,
    /// Order of the bending-about-z (κ_z) basis, or off.
    #[serde(default)]
    pub bending_z: Option<u32>,
    /// Order of the elongation (p_x − 1) basis, or off.
    #[serde(default)]
    pub elongation: Option<u32>,
    /// Order of the shear-y (p_y) basis, or off.
    #[serde(default)]
    pub shear_y: Option<u32>,
    /// Order of the shear-z (p_z) basis, or off.
    #[serde(default)]
    pub shear_z: Option<u32>,
}

/// One generalized coordinate: the strain row it acts on and its polynomial order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dof {
    /// Strain row 0..6 (ξ order).
    pub row: usize,
    /// Polynomial order.
    pub order: u32,
}

impl StrainBasis {
    /// The thesis basis: bending about y of order 2 plus elongation of order 0, monomial.
    pub fn thesis() -> Self {
        Self {
            bending_y: Some(2),
            elongation: Some(0),
            ..Self::default()
        }
    }

    /// Orders in ξ order.
    pub fn orders(&self) -> [Option<u32>; 6] {
        [
            self.torsion,
            self.bending_y,
            self.bending_z,
            self.elongation,
            self.shear_y,
            self.shear_z,
        ]
    }

    /// The generalized coordinates in order.
    pub fn dofs(&self) -> Vec<Dof> {
        let mut out = Vec::new();
        for (row, order) in self.orders().iter().enumerate() {
            if let Some(o) = order {
                for k in 0..=*o {
                    out.push(Dof { row, order: k });
                }
            }
        }
        out
    }

    /// Number of generalized coordinates.
    pub fn dof_count(&self) -> usize {
        self.orders().iter().flatten().map(|o| *o as usize + 1).sum()
    }

    /// Names of the coordinates, e.g. `bending_y_0`.
    pub fn dof_names(&self) -> Vec<String> {
        self.dofs()
            .iter()
            .map(|d| format!("{}_{}", STRAIN_NAMES[d.row], d.order))
            .collect()
    }

    /// Checks the basis has between 1 and [`MAX_DOF`] coordinates.
    pub fn validate(&self) -> Result<(), ModelError> {
        let n = self.dof_count();
        if n == 0 {
            return Err(ModelError::invalid(
                "rod.basis",
                "has no degree of freedom (every component is off)",
            ));
        }
        if n > MAX_DOF {
            return Err(ModelError::invalid(
                "rod.basis",
                format!("has {n} degrees of freedom, more than the supported {MAX_DOF}"),
            ));
        }
        Ok(())
    }

    /// Value of polynomial number `order` of the family at X ∈ [0, 1] (unscaled).
    pub fn polynomial(&self, order: u32, x: f64) -> f64 {
        match self.family {
            BasisFamily::Monomial => x.powi(order as i32),
            BasisFamily::Legendre => legendre(order, 2.0 * x - 1.0),
        }
    }
}

/// Legendre polynomial Pₙ(y) by Bonnet's recursion.
pub fn legendre(n: u32, y: f64) -> f64 {
    let (mut p0, mut p1) = (1.0, y);
    if n == 0 {
        return p0;
    }
    for k in 1..n {
        let k = k as f64;
        let p2 = ((2.0 * k + 1.0) * y * p1 - k * p0) / (k + 1.0);
        p0 = p1;
        p1 = p2;
    }
    p1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // The thesis basis has 4 DOF in the order of eq. (7): κ_y of orders 0, 1, 2, then elongation.
    fn thesis_basis_layout() {
        let b = StrainBasis::thesis();
        assert_eq!(b.dof_count(), 4);
        assert_eq!(
            b.dof_names(),
            ["bending_y_0", "bending_y_1", "bending_y_2", "elongation_0"]
        );
    }

    #[test] // P₂(y) = (3y² − 1)/2 and P₃(y) = (5y³ − 3y)/2 (exact in binary at these points).
    fn legendre_values() {
        for y in [-1.0, -0.5, 0.0, 0.25, 1.0] {
            assert!((legendre(2, y) - (3.0 * y * y - 1.0) / 2.0).abs() < 1e-15);
            assert!((legendre(3, y) - (5.0 * y * y * y - 3.0 * y) / 2.0).abs() < 1e-15);
        }
    }

    #[test] // A basis with every component off is rejected, naming the field.
    fn empty_basis_rejected() {
        let err = StrainBasis::default().validate().unwrap_err();
        assert!(err.to_string().contains("rod.basis"), "{err}");
    }
}
