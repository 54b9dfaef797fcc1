//! Precomputed evaluation grids: the points along the rod where the kinematic recursion stops, with the
//! basis, section and tendon data it needs there. Built once per rod; the hot loop only reads them.

use super::basis::{Dof, StrainBasis};
use super::params::RodParams;
use super::{MAX_DOF, MAX_TENDONS};
use crate::math::{Vec3, Vec6};
use crate::tendon::Tendon;

/// Zanna collocation offsets c = ½ ∓ √3/6 of the 4th-order Magnus step.
const ZANNA_4: [f64; 2] = [0.5 - 0.288_675_134_594_812_9, 0.5 + 0.288_675_134_594_812_9];

/// Points X₀ = 0 < X₁ < … ≤ 1 with everything the kinematic pass and the force sums need.
#[derive(Debug, Clone)]
pub struct Grid {
    /// Normalized arc length of each point.
    pub x: Vec<f64>,
    /// Physical length (m) of the interval that ends at point k (0 for k = 0).
    pub h: Vec<f64>,
    /// Physical quadrature weight (m) at point k; 0 where the point is kinematic only.
    pub weight: Vec<f64>,
    /// Basis values φⱼ(X_k) (angular rows already scaled by 1/L).
    pub phi: Vec<[f64; MAX_DOF]>,
    /// Basis values at the first Zanna point of the interval ending at k (the midpoint for order 2).
    pub phi_a: Vec<[f64; MAX_DOF]>,
    /// Basis values at the second Zanna point of the interval ending at k (unused for order 2).
    pub phi_b: Vec<[f64; MAX_DOF]>,
    /// Diagonal of the inertia per unit length ρ·(J, I, I, A, A, A) at point k.
    pub inertia: Vec<Vec6>,
    /// `inertia` times `weight` at point k (what the force sums use).
    pub weighted_inertia: Vec<Vec6>,
    /// `phi` times `weight` at point k.
    pub weighted_phi: Vec<[f64; MAX_DOF]>,
    /// Tendon offsets d at point k, tendon i: index `k * n_tendons + i`.
    pub tendon_d: Vec<Vec3>,
    /// Tendon offset derivatives d′ (per metre) at point k, tendon i.
    pub tendon_dd: Vec<Vec3>,
    /// Number of tendons.
    pub n_tendons: usize,
    /// The z components of `tendon_d` and `tendon_dd` at point k, padded with zeros to [`MAX_TENDONS`]
    /// tendons (all a planar model's tendons need: their offsets lie on local z).
    pub tendon_z: Vec<[[f64; MAX_TENDONS]; 2]>,
    /// One past the last point with a nonzero weight: the sums need the recursion no further (a
    /// quadrature grid's tip node carries kinematics only).
    pub weighted_end: usize,
}

/// Values of every basis column at X (angular rows × 1/L).
pub fn basis_values(basis: &StrainBasis, dofs: &[Dof], length_m: f64, x: f64) -> [f64; MAX_DOF] {
    let mut v = [0.0; MAX_DOF];
    for (j, d) in dofs.iter().enumerate() {
        let scale = if d.row < 3 { 1.0 / length_m } else { 1.0 };
        v[j] = scale * basis.polynomial(d.order, x);
    }
    v
}

impl Grid {
    /// A grid through `points` (ascending, first 0) with physical `weights` (same length).
    pub fn new(
        params: &RodParams,
        dofs: &[Dof],
        tendons: &[Tendon],
        points: &[f64],
        weights: &[f64],
    ) -> Self {
        let l = params.length_m;
        let basis = &params.basis;
        let np = points.len();
        let nt = tendons.len();
        let mut g = Grid {
            x: points.to_vec(),
            h: vec![0.0; np],
            weight: weights.to_vec(),
            phi: Vec::with_capacity(np),
            phi_a: Vec::with_capacity(np),
            phi_b: Vec::with_capacity(np),
            inertia: Vec::with_capacity(np),
            weighted_inertia: Vec::with_capacity(np),
            weighted_phi: Vec::with_capacity(np),
            tendon_d: Vec::with_capacity(np * nt),
            tendon_dd: Vec::with_capacity(np * nt),
            n_tendons: nt,
            tendon_z: Vec::with_capacity(np),
            weighted_end: weights.iter().rposition(|&w| w != 0.0).map_or(0, |k| k + 1),
        };
        let rho = params.material.density_kg_m3;
        for k in 0..np {
            let x = points[k];
            let phi = basis_values(basis, dofs, l, x);
            g.phi.push(phi);
            g.weighted_phi.push(phi.map(|v| v * weights[k]));
            if k == 0 {
                g.phi_a.push([0.0; MAX_DOF]);
                g.phi_b.push([0.0; MAX_DOF]);
            } else {
                let x0 = points[k - 1];
                g.h[k] = l * (x - x0);
                if params.magnus_order == 4 {
                    g.phi_a
                        .push(basis_values(basis, dofs, l, x0 + ZANNA_4[0] * (x - x0)));
                    g.phi_b
                        .push(basis_values(basis, dofs, l, x0 + ZANNA_4[1] * (x - x0)));
                } else {
                    g.phi_a.push(basis_values(basis, dofs, l, 0.5 * (x0 + x)));
                    g.phi_b.push([0.0; MAX_DOF]);
                }
            }
            let r = params.section.radius_m(x);
            let area = std::f64::consts::PI * r * r;
            let second = 0.25 * std::f64::consts::PI * r.powi(4);
            let inertia = Vec6::new(2.0 * second, second, second, area, area, area) * rho;
            g.inertia.push(inertia);
            g.weighted_inertia.push(inertia * weights[k]);
            let mut z = [[0.0; MAX_TENDONS]; 2];
            for (i, t) in tendons.iter().enumerate() {
                let (d, dd) = t.path.offset(x, l);
                g.tendon_d.push(d);
                g.tendon_dd.push(dd);
                (z[0][i], z[1][i]) = (d.z, dd.z);
            }
            g.tendon_z.push(z);
        }
        g
    }

    /// Offsets d of every tendon at point k.
    #[inline]
    pub fn tendons_at(&self, k: usize) -> &[Vec3] {
        &self.tendon_d[k * self.n_tendons..(k + 1) * self.n_tendons]
    }

    /// Offset derivatives d′ of every tendon at point k.
    #[inline]
    pub fn tendon_slopes_at(&self, k: usize) -> &[Vec3] {
        &self.tendon_dd[k * self.n_tendons..(k + 1) * self.n_tendons]
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether the grid has no points.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// Section properties at X: (area m², second moment m⁴) of a solid circle.
pub fn section_properties(params: &RodParams, x: f64) -> (f64, f64) {
    let r = params.section.radius_m(x);
    (
        std::f64::consts::PI * r * r,
        0.25 * std::f64::consts::PI * r.powi(4),
    )
}
