//! The generalized terms of `M(q) q̈ = B(q) u − K q − D q̇ + F_g(q) + F_c(q, q̇)` in one base→tip pass
//! (`docs/model.md` §4): M = Σ w Jᵀ Ms J, F_g = Σ w Jᵀ Ms Ad_{g⁻¹} 𝒢,
//! F_c = −Σ w Jᵀ (Ms ψ + ad*_η Ms η) (= −C q̇), B = Σ w Φᵀ [d × t; t], tendon lengths l = Σ w |τ|.

use super::dense::cholesky_solve_in_place;
use super::{DofMat, DofVec, Rod, TendonMat, MAX_DOF, MAX_TENDONS};
use crate::math::{coad_apply, linear, Vec3};
use crate::system::SystemError;
use crate::tendon::{unit_wrench, unit_wrench_jacobian};

/// Everything one evaluation of a rod produces (padded; the first n rows / n_tendons columns are used).
#[derive(Debug, Clone)]
pub struct RodTerms {
    /// Mass matrix M(q), symmetric positive definite.
    pub mass: DofMat,
    /// Generalized gravity F_g(q).
    pub gravity: DofVec,
    /// Coriolis/centrifugal generalized force F_c(q, q̇) = −C(q, q̇) q̇.
    pub coriolis: DofVec,
    /// Actuation matrix B(q) = ∂l/∂q, one column per tendon (core sign: generalized force is B u, u = −T).
    pub tendon_matrix: TendonMat,
    /// Tendon lengths l(q) = Σ w |τ| (m), the same-quadrature length whose gradient is B.
    pub tendon_lengths: [f64; MAX_TENDONS],
}

impl Default for RodTerms {
    fn default() -> Self {
        Self {
            mass: DofMat::zeros(),
            gravity: DofVec::zeros(),
            coriolis: DofVec::zeros(),
            tendon_matrix: TendonMat::zeros(),
            tendon_lengths: [0.0; MAX_TENDONS],
        }
    }
}

impl Rod {
    /// Evaluates all terms at (q, q̇) under the global gravitational acceleration `gravity` (m/s²).
    pub fn evaluate(&self, q: &[f64], qd: &[f64], gravity: &Vec3, out: &mut RodTerms) {
        let n = self.dof();
        let nt = self.n_tendons();
        let grid = &self.quad;
        let mut mass = DofMat::zeros();
        let mut fg = DofVec::zeros();
        let mut fc = DofVec::zeros();
        let mut b = TendonMat::zeros();
        let mut lengths = [0.0; MAX_TENDONS];
        let rows = {
            let mut r = [0usize; MAX_DOF];
            for (j, d) in self.dofs.iter().enumerate() {
                r[j] = d.row;
            }
            r
        };
        self.pass(grid, q, qd, |p| {
            let k = p.index;
            let w = grid.weight[k];
            if w == 0.0 {
                return;
            }
            let ms = &grid.inertia[k];
            let gbody = p.pose.rot.transpose() * gravity * (w * ms[3]);
            let ms_eta = ms.component_mul(p.twist);
            let wc = -(ms.component_mul(p.jdot_qd) + coad_apply(p.twist, &ms_eta)) * w;
            for a in 0..n {
                let ja = &p.jac[a];
                let msja = ms.component_mul(ja) * w;
                for c in a..n {
                    mass[(a, c)] += p.jac[c].dot(&msja);
                }
                fg[a] += linear(ja).dot(&gbody);
                fc[a] += ja.dot(&wc);
            }
            let phi = &grid.phi[k];
            for i in 0..nt {
                let d = &grid.tendon_d[k * nt + i];
                let dd = &grid.tendon_dd[k * nt + i];
                let (wa, len) = unit_wrench(p.strain, d, dd);
                lengths[i] += w * len;
                for a in 0..n {
                    b[(a, i)] += w * phi[a] * wa[rows[a]];
                }
            }
        });
        for a in 0..n {
            for c in 0..a {
                mass[(a, c)] = mass[(c, a)];
            }
        }
        out.mass = mass;
        out.gravity = fg;
        out.coriolis = fc;
        out.tendon_matrix = b;
        out.tendon_lengths = lengths;
    }

    /// Generalized tendon force B u for core inputs `u` (u = −tension).
    pub fn tendon_force(&self, terms: &RodTerms, u: &[f64]) -> DofVec {
        let mut f = DofVec::zeros();
        for (i, ui) in u.iter().enumerate().take(self.n_tendons()) {
            for a in 0..self.dof() {
                f[a] += terms.tendon_matrix[(a, i)] * ui;
            }
        }
        f
    }

    /// The generalized force f = B u − K q − D q̇ + F_g + F_c (so that M q̈ = f).
    pub fn generalized_force(&self, terms: &RodTerms, q: &[f64], qd: &[f64], u: &[f64]) -> DofVec {
        let n = self.dof();
        let mut f = self.tendon_force(terms, u) + terms.gravity + terms.coriolis;
        for a in 0..n {
            let mut s = 0.0;
            for c in 0..n {
                s += self.stiffness[(a, c)] * q[c] + self.damping[(a, c)] * qd[c];
            }
            f[a] -= s;
        }
        f
    }

    /// q̈ = M⁻¹ f from evaluated terms; errors on a non-finite result or a mass matrix that is not SPD.
    pub fn acceleration_from(
        &self,
        terms: &RodTerms,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        qdd: &mut [f64],
    ) -> Result<(), SystemError> {
        let n = self.dof();
        let mut f = self.generalized_force(terms, q, qd, u);
        if !cholesky_solve_in_place(n, &terms.mass, &mut f) {
            return Err(SystemError::Singular { what: "mass matrix" });
        }
        for a in 0..n {
            if !f[a].is_finite() {
                return Err(SystemError::NonFinite { what: "acceleration" });
            }
            qdd[a] = f[a];
        }
        Ok(())
    }

    /// ∂(B u)/∂q = Σ w Φᵀ (Σᵢ uᵢ ∂Φ_a,ᵢ/∂ξ) Φ, symmetric (u times the Hessian of the tendon lengths).
    pub fn tendon_force_jacobian(&self, q: &[f64], u: &[f64]) -> DofMat {
        let n = self.dof();
        let nt = self.n_tendons();
        let grid = &self.quad;
        let mut jac = DofMat::zeros();
        let zeros = [0.0; MAX_DOF];
        self.pass(grid, q, &zeros[..n], |p| {
            let k = p.index;
            let w = grid.weight[k];
            if w == 0.0 {
                return;
            }
            let mut h = nalgebra::Matrix6::<f64>::zeros();
            for i in 0..nt.min(u.len()) {
                h += unit_wrench_jacobian(p.strain, &grid.tendon_d[k * nt + i], &grid.tendon_dd[k * nt + i])
                    * u[i];
            }
            let phi = &grid.phi[k];
            for a in 0..n {
                for c in 0..n {
                    jac[(a, c)] += w * phi[a] * phi[c] * h[(self.dofs[a].row, self.dofs[c].row)];
                }
            }
        });
        jac
    }

    /// Gravitational potential V_g = −Σ w ρA 𝒢·r (J), so that F_g = −∂V_g/∂q.
    pub fn gravity_potential(&self, q: &[f64], gravity: &Vec3) -> f64 {
        let zeros = [0.0; MAX_DOF];
        let grid = &self.quad;
        let mut v = 0.0;
        self.pass(grid, q, &zeros[..self.dof()], |p| {
            v -= grid.weight[p.index] * grid.inertia[p.index][3] * gravity.dot(&p.pose.pos);
        });
        v
    }

    /// Elastic energy ½ qᵀ K q (J).
    pub fn elastic_energy(&self, q: &[f64]) -> f64 {
        let n = self.dof();
        let mut e = 0.0;
        for a in 0..n {
            for c in 0..n {
                e += 0.5 * q[a] * self.stiffness[(a, c)] * q[c];
            }
        }
        e
    }

    /// Kinetic energy ½ q̇ᵀ M q̇ (J) from evaluated terms.
    pub fn kinetic_energy(&self, terms: &RodTerms, qd: &[f64]) -> f64 {
        let n = self.dof();
        let mut e = 0.0;
        for a in 0..n {
            for c in 0..n {
                e += 0.5 * qd[a] * terms.mass[(a, c)] * qd[c];
            }
        }
        e
    }
}
