//! The base→tip kinematic recursion of GVS with 4th-order (Zanna) or 2nd-order Magnus steps
//! (`docs/model.md` §3): poses g, body Jacobians J, twists η = J q̇ and ψ = J̇ q̇ at every grid point.

use super::grid::Grid;
use super::{ModelError, Rod, MAX_DOF, REFERENCE_STRAIN};
use crate::math::{ad_apply, exp_se3, Pose, TangentOps, Vec6};
use nalgebra::DMatrix;

/// √3/12, the coefficient of the commutator term of the 4th-order Magnus step.
const MAGNUS4_COMMUTATOR: f64 = 0.144_337_567_297_406_43;

/// What the pass knows at one grid point (body frame).
pub(crate) struct PointView<'a> {
    /// Index of the grid point.
    pub index: usize,
    /// Pose g(X).
    pub pose: &'a Pose,
    /// Columns of the body Jacobian J(X) (first n used).
    pub jac: &'a [Vec6; MAX_DOF],
    /// Body twist η = J q̇.
    pub twist: &'a Vec6,
    /// ψ = J̇ q̇.
    pub jdot_qd: &'a Vec6,
    /// Strain ξ = Φ q + ξ* at the point.
    pub strain: &'a Vec6,
}

/// The state of one point for callers outside the hot path (tests, plots, forward kinematics).
#[derive(Debug, Clone)]
pub struct NodeState {
    /// Normalized arc length.
    pub s: f64,
    /// Pose g(s) in the global frame.
    pub pose: Pose,
    /// Body Jacobian J(s), 6 × n.
    pub jacobian: DMatrix<f64>,
    /// Body twist η = J q̇.
    pub twist: Vec6,
    /// ψ = J̇ q̇.
    pub jdot_qd: Vec6,
}

/// A grid through chosen arc lengths (merged with the quadrature nodes, so the kinematics match the
/// dynamics') for forward kinematics at arbitrary s, built once and reused.
#[derive(Debug, Clone)]
pub struct KinematicGrid {
    pub(crate) grid: Grid,
    /// For each requested s, its index in the grid.
    pub(crate) index: Vec<usize>,
    /// The requested arc lengths.
    pub s: Vec<f64>,
}

#[inline]
fn strain_at(phi: &[f64; MAX_DOF], rows: &[usize; MAX_DOF], n: usize, q: &[f64]) -> Vec6 {
    let mut xi = Vec6::from_row_slice(&REFERENCE_STRAIN);
    for j in 0..n {
        xi[rows[j]] += phi[j] * q[j];
    }
    xi
}

#[inline]
fn strain_rate_at(phi: &[f64; MAX_DOF], rows: &[usize; MAX_DOF], n: usize, qd: &[f64]) -> Vec6 {
    let mut xi = Vec6::zeros();
    for j in 0..n {
        xi[rows[j]] += phi[j] * qd[j];
    }
    xi
}

#[inline]
fn unit(row: usize) -> Vec6 {
    let mut e = Vec6::zeros();
    e[row] = 1.0;
    e
}

impl Rod {
    fn rows(&self) -> [usize; MAX_DOF] {
        let mut r = [0usize; MAX_DOF];
        for (j, d) in self.dofs.iter().enumerate() {
            r[j] = d.row;
        }
        r
    }

    /// Runs the recursion over `grid` and calls `visit` at every point, base first.
    #[inline]
    pub(crate) fn pass<V: FnMut(&PointView)>(&self, grid: &Grid, q: &[f64], qd: &[f64], mut visit: V) {
        let n = self.dof();
        let rows = self.rows();
        let fourth = self.params.magnus_order == 4;
        let mut pose = self.base;
        let mut jac = [Vec6::zeros(); MAX_DOF];
        let mut eta = Vec6::zeros();
        let mut psi = Vec6::zeros();
        let strain0 = strain_at(&grid.phi[0], &rows, n, q);
        visit(&PointView {
            index: 0,
            pose: &pose,
            jac: &jac,
            twist: &eta,
            jdot_qd: &psi,
            strain: &strain0,
        });
        for k in 1..grid.len() {
            let h = grid.h[k];
            let (phi_a, phi_b) = (&grid.phi_a[k], &grid.phi_b[k]);
            // Ω, Ω̇ = Z q̇, Ż q̇ and the columns of Z = ∂Ω/∂q.
            let mut z = [Vec6::zeros(); MAX_DOF];
            let (omega, omega_dot, zdot_qd);
            if fourth {
                let c2 = MAGNUS4_COMMUTATOR * h * h;
                let xa = strain_at(phi_a, &rows, n, q);
                let xb = strain_at(phi_b, &rows, n, q);
                let xda = strain_rate_at(phi_a, &rows, n, qd);
                let xdb = strain_rate_at(phi_b, &rows, n, qd);
                omega = (xa + xb) * (0.5 * h) + ad_apply(&xa, &xb) * c2;
                omega_dot = (xda + xdb) * (0.5 * h) + (ad_apply(&xa, &xdb) - ad_apply(&xb, &xda)) * c2;
                zdot_qd = ad_apply(&xda, &xdb) * (2.0 * c2);
                for j in 0..n {
                    let e = unit(rows[j]);
                    z[j] = e * (0.5 * h * (phi_a[j] + phi_b[j]))
                        + (ad_apply(&xa, &e) * phi_b[j] - ad_apply(&xb, &e) * phi_a[j]) * c2;
                }
            } else {
                let xm = strain_at(phi_a, &rows, n, q);
                omega = xm * h;
                omega_dot = strain_rate_at(phi_a, &rows, n, qd) * h;
                zdot_qd = Vec6::zeros();
                for j in 0..n {
                    z[j] = unit(rows[j]) * (h * phi_a[j]);
                }
            }
            let step = exp_se3(&omega);
            let ops = TangentOps::new(&omega, &omega_dot);
            let s_qd = ops.apply(&omega_dot);
            let sdot_qd = ops.apply_dot(&omega_dot) + ops.apply(&zdot_qd);
            psi = step.adjoint_inv_apply(&(psi + sdot_qd + ad_apply(&eta, &s_qd)));
            eta = step.adjoint_inv_apply(&(eta + s_qd));
            for j in 0..n {
                jac[j] = step.adjoint_inv_apply(&(jac[j] + ops.apply(&z[j])));
            }
            pose = pose.compose(&step);
            let strain = strain_at(&grid.phi[k], &rows, n, q);
            visit(&PointView {
                index: k,
                pose: &pose,
                jac: &jac,
                twist: &eta,
                jdot_qd: &psi,
                strain: &strain,
            });
        }
    }

    /// A grid for forward kinematics at the arc lengths `s` (each in [0, 1]).
    pub fn kinematic_grid(&self, s: &[f64]) -> Result<KinematicGrid, ModelError> {
        for (i, v) in s.iter().enumerate() {
            if !(v.is_finite() && (0.0..=1.0).contains(v)) {
                return Err(ModelError::invalid(
                    format!("s[{i}]"),
                    format!("must be in [0, 1], got {v}"),
                ));
            }
        }
        let mut points: Vec<f64> = self.quad.x.clone();
        points.extend_from_slice(s);
        points.sort_by(|a, b| a.total_cmp(b));
        points.dedup();
        let weights = vec![0.0; points.len()];
        let grid = Grid::new(&self.params, &self.dofs, &self.tendons, &points, &weights);
        let index = s
            .iter()
            .map(|v| points.iter().position(|p| p == v).expect("merged point"))
            .collect();
        Ok(KinematicGrid {
            grid,
            index,
            s: s.to_vec(),
        })
    }

    /// Poses g(s) at the grid's requested arc lengths, written to `out` (same length as `grid.s`).
    pub fn poses(&self, grid: &KinematicGrid, q: &[f64], out: &mut [Pose]) {
        let zeros = [0.0; MAX_DOF];
        let mut all = [Pose::identity(); 64];
        let np = grid.grid.len();
        if np <= all.len() {
            self.pass(&grid.grid, q, &zeros[..self.dof()], |p| all[p.index] = *p.pose);
            for (o, &i) in out.iter_mut().zip(&grid.index) {
                *o = all[i];
            }
        } else {
            let mut v = vec![Pose::identity(); np];
            self.pass(&grid.grid, q, &zeros[..self.dof()], |p| v[p.index] = *p.pose);
            for (o, &i) in out.iter_mut().zip(&grid.index) {
                *o = v[i];
            }
        }
    }

    /// Pose, Jacobian, twist and J̇q̇ at every quadrature node (base, Gauss points, tip).
    pub fn node_states(&self, q: &[f64], qd: &[f64]) -> Vec<NodeState> {
        let n = self.dof();
        let mut out = Vec::with_capacity(self.quad.len());
        self.pass(&self.quad, q, qd, |p| {
            let mut jm = DMatrix::zeros(6, n);
            for j in 0..n {
                jm.set_column(j, &p.jac[j]);
            }
            out.push(NodeState {
                s: self.quad.x[p.index],
                pose: *p.pose,
                jacobian: jm,
                twist: *p.twist,
                jdot_qd: *p.jdot_qd,
            });
        });
        out
    }

    /// Pose g(1) of the tip.
    pub fn tip_pose(&self, q: &[f64]) -> Pose {
        let zeros = [0.0; MAX_DOF];
        let mut tip = self.base;
        self.pass(&self.quad, q, &zeros[..self.dof()], |p| tip = *p.pose);
        tip
    }
}
