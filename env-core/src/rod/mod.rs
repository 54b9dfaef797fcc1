//! The GVS Cosserat rod: parameters, strain basis, quadrature, the base→tip kinematic pass and the
//! generalized dynamics terms (`docs/model.md`).
//!
//! The results are padded to [`MAX_DOF`] coordinates and [`MAX_TENDONS`] tendons (only the first `n`
//! entries are used). The passes themselves hold exactly n Jacobian columns for n ≤ 8 (a compile-time size
//! per DOF count), the padded size only for larger bases. Planar models ([`Rod::is_planar`]) are
//! evaluated by the exact SE(2) pass of [`planar`], all others by the 6-D pass.

pub mod basis;
pub mod grid;
pub mod params;
pub mod quadrature;

mod kinematics;
#[cfg(test)]
mod oracle;
mod planar;
mod six_d;
mod solve;
mod terms;

pub use basis::{BasisFamily, StrainBasis};
pub use kinematics::{KinematicGrid, NodeState};
pub use params::{BasePose, Material, RodParams, Section};
pub use solve::{cholesky_solve_in_place, cholesky_solve_pair, spd_solve};
pub use terms::RodTerms;

use crate::math::{exp_so3, Mat6, Pose, Vec3};
use crate::tendon::Tendon;
use basis::Dof;
use grid::Grid;
use nalgebra::{SMatrix, SVector};
use thiserror::Error;

/// Largest number of generalized coordinates a rod may have.
pub const MAX_DOF: usize = 16;
/// Largest number of tendons a rod may carry.
pub const MAX_TENDONS: usize = 8;

/// A padded vector of generalized quantities (first `n` entries used).
pub type DofVec = SVector<f64, MAX_DOF>;
/// A padded matrix of generalized quantities (top-left `n × n` block used).
pub type DofMat = SMatrix<f64, MAX_DOF, MAX_DOF>;
/// The padded actuation matrix B (top-left `n × n_tendons` block used).
pub type TendonMat = SMatrix<f64, MAX_DOF, MAX_TENDONS>;

/// An invalid model parameter; `field` names it as it appears in the config.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    /// A parameter failed validation.
    #[error("invalid parameter `{field}`: {reason}")]
    Invalid {
        /// Dotted path of the field, e.g. `rod.section.radius_base_m`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

impl ModelError {
    /// An invalid-field error.
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        ModelError::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Reference strain ξ* = (0, 0, 0, 1, 0, 0): straight and unstretched along local x.
pub const REFERENCE_STRAIN: [f64; 6] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0];

/// A validated rod with its tendons, ready to evaluate. Immutable; cheap to share between threads.
#[derive(Debug, Clone)]
pub struct Rod {
    params: RodParams,
    tendons: Vec<Tendon>,
    dofs: Vec<Dof>,
    base: Pose,
    quad: Grid,
    stiffness: DofMat,
    damping: DofMat,
    /// Whether basis, tendons and base rotation lie in the x–z plane ([`model_in_xz_plane`]).
    planar_model: bool,
    /// Which planar row each coordinate acts on, as 0/1 masks (`planar_masks[r][j]`, r in the planar order
    /// of [`planar`]; no row for a coordinate off the plane): what the planar pass reads of the basis.
    planar_masks: [[f64; MAX_DOF]; 3],
}

impl Rod {
    /// Builds a rod from validated parameters and tendons.
    pub fn new(params: RodParams, tendons: Vec<Tendon>) -> Result<Self, ModelError> {
        params.validate()?;
        if tendons.len() > MAX_TENDONS {
            return Err(ModelError::invalid(
                "tendons",
                format!("{} tendons, more than the supported {MAX_TENDONS}", tendons.len()),
            ));
        }
        for (i, t) in tendons.iter().enumerate() {
            t.path.validate(&format!("tendons[{i}].path"))?;
        }
        let dofs = params.basis.dofs();
        let l = params.length_m;
        let (gx, gw) = quadrature::gauss_legendre(params.quadrature_points);
        let mut points = vec![0.0];
        let mut weights = vec![0.0];
        points.extend_from_slice(&gx);
        weights.extend(gw.iter().map(|w| w * l));
        points.push(1.0);
        weights.push(0.0);
        let quad = Grid::new(&params, &dofs, &tendons, &points, &weights);
        let (stiffness, damping) = elastic_matrices(&params, &dofs, &quad);
        let rv = params.base.rotation_vector_rad;
        let pos = params.base.position_m;
        let base = Pose {
            rot: exp_so3(&Vec3::new(rv[0], rv[1], rv[2])),
            pos: Vec3::new(pos[0], pos[1], pos[2]),
        };
        let planar_model = model_in_xz_plane(&dofs, &tendons, &base);
        let planar_masks = planar::row_masks(&dofs);
        Ok(Self {
            params,
            tendons,
            dofs,
            base,
            quad,
            stiffness,
            damping,
            planar_model,
            planar_masks,
        })
    }

    /// Whether [`Rod::evaluate`] takes the exact planar (SE(2)) pass under `gravity`: the model lies in the
    /// x–z plane ([`model_in_xz_plane`]) and so does the gravity vector (its y component exactly 0).
    /// Anything else, however small its out-of-plane part, takes the general 6-D pass.
    pub fn is_planar(&self, gravity: &Vec3) -> bool {
        self.planar_model && gravity.y == 0.0
    }

    /// Number of generalized coordinates n.
    pub fn dof(&self) -> usize {
        self.dofs.len()
    }

    /// Number of tendons.
    pub fn n_tendons(&self) -> usize {
        self.tendons.len()
    }

    /// The parameters the rod was built from.
    pub fn params(&self) -> &RodParams {
        &self.params
    }

    /// The tendons.
    pub fn tendons(&self) -> &[Tendon] {
        &self.tendons
    }

    /// The base pose g(0).
    pub fn base(&self) -> &Pose {
        &self.base
    }

    /// The constant stiffness K = Σ w Φᵀ Es Φ (padded; top-left n × n).
    pub fn stiffness(&self) -> &DofMat {
        &self.stiffness
    }

    /// The constant damping D = Σ w Φᵀ Gs Φ (padded).
    pub fn damping(&self) -> &DofMat {
        &self.damping
    }

    /// Names of the generalized coordinates.
    pub fn dof_names(&self) -> Vec<String> {
        self.params.basis.dof_names()
    }

    /// The quadrature grid (N Gauss points plus the two zero-weight ends).
    pub fn quadrature_grid(&self) -> &Grid {
        &self.quad
    }

    /// Total mass Σ w ρ A (kg).
    pub fn mass_kg(&self) -> f64 {
        self.quad
            .weight
            .iter()
            .zip(&self.quad.inertia)
            .map(|(w, i)| w * i[3])
            .sum()
    }
}

/// The planarity rule: the rod stays in the x–z plane for every q, q̇ and tension when every basis row is
/// bending about y, elongation or shear along z (strain rows 1, 3, 5), every tendon path has zero y offset
/// and slope ([`crate::tendon::TendonPath::in_xz_plane`]), and the base rotation maps the x–z plane onto
/// itself (rotation about y only: its y row and column are exactly (0, 1, 0)). The base position may have
/// any y; it is carried unchanged. Exact comparisons: a 1e-9 m out-of-plane offset is out of the plane.
pub fn model_in_xz_plane(dofs: &[Dof], tendons: &[Tendon], base: &Pose) -> bool {
    let r = &base.rot;
    let rotation_about_y =
        r[(0, 1)] == 0.0 && r[(1, 0)] == 0.0 && r[(1, 2)] == 0.0 && r[(2, 1)] == 0.0 && r[(1, 1)] == 1.0;
    rotation_about_y
        && dofs.iter().all(|d| planar::planar_index(d.row).is_some())
        && tendons.iter().all(|t| t.path.in_xz_plane())
}

/// K = Σ w Φᵀ Es Φ and D = Σ w Φᵀ Gs Φ with Es = (GJ, EI, EI, EA, GA, GA), Gs = η(J, 3I, 3I, 3A, A, A).
fn elastic_matrices(params: &RodParams, dofs: &[Dof], quad: &Grid) -> (DofMat, DofMat) {
    let m = &params.material;
    let e = m.youngs_modulus_pa;
    let g = e / (2.0 * (1.0 + m.poisson_ratio));
    let eta = m.viscosity_pa_s;
    let mut k = DofMat::zeros();
    let mut d = DofMat::zeros();
    for p in 0..quad.len() {
        let w = quad.weight[p];
        if w == 0.0 {
            continue;
        }
        let (area, second) = grid::section_properties(params, quad.x[p]);
        let polar = 2.0 * second;
        let es = [g * polar, e * second, e * second, e * area, g * area, g * area];
        let gs = [
            eta * polar,
            3.0 * eta * second,
            3.0 * eta * second,
            3.0 * eta * area,
            eta * area,
            eta * area,
        ];
        for (a, da) in dofs.iter().enumerate() {
            for (b, db) in dofs.iter().enumerate() {
                if da.row == db.row {
                    let pp = quad.phi[p][a] * quad.phi[p][b] * w;
                    k[(a, b)] += pp * es[da.row];
                    d[(a, b)] += pp * gs[da.row];
                }
            }
        }
    }
    (k, d)
}

/// The 6×6 matrix type of the adjoint maps (re-exported for the kinematics tests).
pub type Adjoint = Mat6;

#[cfg(test)]
mod pass_tests;
#[cfg(test)]
mod tests;
