//! The generalized terms of `M(q) q̈ = B(q) u − K q − D q̇ + F_g(q) + F_c(q, q̇)` in one base→tip pass
//! (`docs/model.md` §4): M = Σ w Jᵀ Ms J, F_g = Σ w Jᵀ Ms Ad_{g⁻¹} 𝒢,
//! F_c = −Σ w Jᵀ (Ms ψ + ad*_η Ms η) (= −C q̇), B = Σ w Φᵀ [d × t; t], tendon lengths l = Σ w |τ|.

use super::kinematics::with_dof;
use super::solve::{cholesky_solve_in_place, cholesky_solve_pair};
use super::{DofMat, DofVec, Rod, TendonMat, MAX_DOF, MAX_TENDONS};
use crate::math::Vec3;
use crate::system::SystemError;
use crate::tendon::unit_wrench_jacobian;
use multiversion::multiversion;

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
    /// (n, n_tendons) of the blocks the last evaluation wrote; outside them everything is zero.
    pub(super) written: (usize, usize),
}

impl Default for RodTerms {
    fn default() -> Self {
        Self {
            mass: DofMat::zeros(),
            gravity: DofVec::zeros(),
            coriolis: DofVec::zeros(),
            tendon_matrix: TendonMat::zeros(),
            tendon_lengths: [0.0; MAX_TENDONS],
            written: (0, 0),
        }
    }
}

impl RodTerms {
    /// Writes the n × n (`mass`), n (gravity and Coriolis, `forces(a)` = (F_g, F_c)) and n × n_tendons
    /// (`tendon_matrix`) blocks of a pass, given as functions of the indices (`mass(a, c)` is read for c ≥ a:
    /// the upper triangle is mirrored). The padding is zeroed only when the block shape changes (it stays zero
    /// between evaluations of one rod).
    #[inline(always)]
    pub(crate) fn store(
        &mut self,
        (n, nt): (usize, usize),
        mass: impl Fn(usize, usize) -> f64,
        forces: impl Fn(usize) -> (f64, f64),
        tendon_matrix: impl Fn(usize, usize) -> f64,
        tendon_lengths: &[f64; MAX_TENDONS],
    ) {
        if self.written != (n, nt) {
            *self = Self::default();
            self.written = (n, nt);
        }
        for a in 0..n {
            for c in a..n {
                let m = mass(a, c);
                self.mass[(a, c)] = m;
                self.mass[(c, a)] = m;
            }
            (self.gravity[a], self.coriolis[a]) = forces(a);
            for i in 0..nt {
                self.tendon_matrix[(a, i)] = tendon_matrix(a, i);
            }
        }
        self.tendon_lengths = *tendon_lengths;
    }
}

/// Writes a solved q̈ (`solved`: what the SPD solve returned) into `qdd`, or the error
/// [`Rod::acceleration_from`] reports: a mass matrix that is not SPD, or a non-finite acceleration.
fn store_acceleration(solved: bool, f: &DofVec, qdd: &mut [f64]) -> Result<(), SystemError> {
    if !solved {
        return Err(SystemError::Singular { what: "mass matrix" });
    }
    for (a, q) in qdd.iter_mut().enumerate() {
        if !f[a].is_finite() {
            return Err(SystemError::NonFinite { what: "acceleration" });
        }
        *q = f[a];
    }
    Ok(())
}

/// The 6-D pass for the rod's DOF count, compiled a second time for AVX2 and chosen at run time where the CPU
/// has it; both builds give the same results bit for bit (as [`super::planar::planar_terms`]).
#[multiversion(targets("x86_64+avx2"))]
pub(crate) fn six_d_terms(rod: &Rod, q: &[f64], qd: &[f64], gravity: &Vec3, out: &mut RodTerms) {
    #[inline(always)]
    fn sized<const N: usize>(rod: &Rod, q: &[f64], qd: &[f64], g: &Vec3, out: &mut RodTerms) {
        super::six_d::evaluate_by_columns::<N, 1>([rod], q, qd, [g], [out])
    }
    with_dof!(rod.dof(), sized(rod, q, qd, gravity, out))
}

/// The 6-D terms of two rods that share their kinematics ([`Rod::evaluate_6d_sharing`]) from one recursion,
/// dispatched as [`six_d_terms`].
#[multiversion(targets("x86_64+avx2"))]
pub(crate) fn six_d_shared_terms(
    rods: [&Rod; 2],
    q: &[f64],
    qd: &[f64],
    gravity: [&Vec3; 2],
    out: [&mut RodTerms; 2],
) {
    #[inline(always)]
    fn sized<const N: usize>(rods: [&Rod; 2], q: &[f64], qd: &[f64], g: [&Vec3; 2], out: [&mut RodTerms; 2]) {
        super::six_d::evaluate_by_columns::<N, 2>(rods, q, qd, g, out)
    }
    with_dof!(rods[0].dof(), sized(rods, q, qd, gravity, out))
}

/// [`six_d_terms`] compiled for the baseline target only, for the test that both builds agree bit for bit.
#[cfg(test)]
pub(crate) fn six_d_terms_baseline(rod: &Rod, q: &[f64], qd: &[f64], gravity: &Vec3, out: &mut RodTerms) {
    fn sized<const N: usize>(rod: &Rod, q: &[f64], qd: &[f64], g: &Vec3, out: &mut RodTerms) {
        super::six_d::evaluate_by_columns::<N, 1>([rod], q, qd, [g], [out])
    }
    with_dof!(rod.dof(), sized(rod, q, qd, gravity, out))
}

impl Rod {
    /// Evaluates all terms at (q, q̇) under the global gravitational acceleration `gravity` (m/s²), with the
    /// exact planar pass when [`Rod::is_planar`] holds and the general 6-D pass otherwise.
    pub fn evaluate(&self, q: &[f64], qd: &[f64], gravity: &Vec3, out: &mut RodTerms) {
        if self.is_planar(gravity) {
            self.evaluate_planar(q, qd, gravity, out);
        } else {
            self.evaluate_6d(q, qd, gravity, out);
        }
    }

    /// [`Rod::evaluate`] through the general 6-D (SE(3)) pass, whatever the model's symmetry.
    pub fn evaluate_6d(&self, q: &[f64], qd: &[f64], gravity: &Vec3, out: &mut RodTerms) {
        six_d_terms(self, q, qd, gravity, out)
    }

    /// [`Rod::evaluate_6d`] of two rods that share their kinematics ([`Rod::shares_kinematics`], e.g. a plant
    /// and the controller's nominal model of it, whose densities and tendons differ) at one state (q, q̇),
    /// rod i under `gravity[i]` into `out[i]`: the same bits as two [`Rod::evaluate_6d`] calls, from one
    /// kinematic recursion. The caller checks [`Rod::shares_kinematics`] once (checked in debug builds).
    pub fn evaluate_6d_sharing(
        rods: [&Rod; 2],
        q: &[f64],
        qd: &[f64],
        gravity: [&Vec3; 2],
        out: [&mut RodTerms; 2],
    ) {
        debug_assert!(rods[0].shares_kinematics(rods[1]));
        six_d_shared_terms(rods, q, qd, gravity, out)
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
        let u = &u[..u.len().min(self.n_tendons())];
        let mut f = DofVec::zeros();
        // Row by row, each sum in the order of `tendon_force` and of the elastic term (the same bits).
        for a in 0..n {
            let mut bu = 0.0;
            for (i, ui) in u.iter().enumerate() {
                bu += terms.tendon_matrix[(a, i)] * ui;
            }
            let mut s = 0.0;
            for c in 0..n {
                s += self.stiffness[(a, c)] * q[c] + self.damping[(a, c)] * qd[c];
            }
            f[a] = bu + terms.gravity[a] + terms.coriolis[a] - s;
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
        let solved = cholesky_solve_in_place(n, &terms.mass, &mut f);
        store_acceleration(solved, &f, &mut qdd[..n])
    }

    /// [`Rod::acceleration_from`] of two rods with the same DOF count, given their generalized forces
    /// ([`Rod::generalized_force`]): q̈ᵢ = Mᵢ⁻¹ fᵢ into `qdd[i]`, the same results bit for bit with the two
    /// solves in one pair ([`cholesky_solve_pair`]). Rod 0's errors come first, as in two calls.
    pub fn accelerations_pair(
        terms: [&RodTerms; 2],
        f: [DofVec; 2],
        qdd: [&mut [f64]; 2],
    ) -> Result<(), SystemError> {
        let n = qdd[0].len();
        debug_assert_eq!(n, qdd[1].len());
        let [mut f0, mut f1] = f;
        let solved = cholesky_solve_pair(n, [&terms[0].mass, &terms[1].mass], [&mut f0, &mut f1]);
        let [q0, q1] = qdd;
        store_acceleration(solved[0], &f0, q0)?;
        store_acceleration(solved[1], &f1, q1)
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
