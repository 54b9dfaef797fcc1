//! Test oracle: the straightforward kinematic pass and term sums the lean passes replaced (padded to
//! [`MAX_DOF`], T and Ṫ applied column by column through [`TangentOps`]). Kept verbatim so the lean 6-D pass
//! and the planar pass can be compared with it to 1e-12 on random rods.

use super::{DofMat, DofVec, Rod, RodTerms, TendonMat, MAX_DOF, MAX_TENDONS, REFERENCE_STRAIN};
use crate::math::{ad_apply, coad_apply, exp_se3, linear, Pose, TangentOps, Vec3, Vec6};
use crate::tendon::unit_wrench;

const MAGNUS4_COMMUTATOR: f64 = 0.144_337_567_297_406_43;

fn strain_at(phi: &[f64; MAX_DOF], rows: &[usize; MAX_DOF], n: usize, q: &[f64]) -> Vec6 {
    let mut xi = Vec6::from_row_slice(&REFERENCE_STRAIN);
    for j in 0..n {
        xi[rows[j]] += phi[j] * q[j];
    }
    xi
}

fn strain_rate_at(phi: &[f64; MAX_DOF], rows: &[usize; MAX_DOF], n: usize, qd: &[f64]) -> Vec6 {
    let mut xi = Vec6::zeros();
    for j in 0..n {
        xi[rows[j]] += phi[j] * qd[j];
    }
    xi
}

fn unit(row: usize) -> Vec6 {
    let mut e = Vec6::zeros();
    e[row] = 1.0;
    e
}

/// Pose, Jacobian columns, twist, ψ and strain at every quadrature node, as the old pass produced them.
pub(super) struct OracleNode {
    pub pose: Pose,
    pub jac: [Vec6; MAX_DOF],
    pub twist: Vec6,
    pub jdot_qd: Vec6,
    pub strain: Vec6,
}

pub(super) fn nodes(rod: &Rod, q: &[f64], qd: &[f64]) -> Vec<OracleNode> {
    let grid = &rod.quad;
    let n = rod.dof();
    let mut rows = [0usize; MAX_DOF];
    for (j, d) in rod.dofs.iter().enumerate() {
        rows[j] = d.row;
    }
    let fourth = rod.params.magnus_order == 4;
    let mut pose = rod.base;
    let mut jac = [Vec6::zeros(); MAX_DOF];
    let mut eta = Vec6::zeros();
    let mut psi = Vec6::zeros();
    let mut out = vec![OracleNode {
        pose,
        jac,
        twist: eta,
        jdot_qd: psi,
        strain: strain_at(&grid.phi[0], &rows, n, q),
    }];
    for k in 1..grid.len() {
        let h = grid.h[k];
        let (phi_a, phi_b) = (&grid.phi_a[k], &grid.phi_b[k]);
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
        out.push(OracleNode {
            pose,
            jac,
            twist: eta,
            jdot_qd: psi,
            strain: strain_at(&grid.phi[k], &rows, n, q),
        });
    }
    out
}

/// The terms as the old `Rod::evaluate` summed them.
pub(super) fn evaluate(rod: &Rod, q: &[f64], qd: &[f64], gravity: &Vec3) -> RodTerms {
    let n = rod.dof();
    let nt = rod.n_tendons();
    let grid = &rod.quad;
    let mut mass = DofMat::zeros();
    let mut fg = DofVec::zeros();
    let mut fc = DofVec::zeros();
    let mut b = TendonMat::zeros();
    let mut lengths = [0.0; MAX_TENDONS];
    for (k, p) in nodes(rod, q, qd).iter().enumerate() {
        let w = grid.weight[k];
        if w == 0.0 {
            continue;
        }
        let ms = &grid.inertia[k];
        let gbody = p.pose.rot.transpose() * gravity * (w * ms[3]);
        let ms_eta = ms.component_mul(&p.twist);
        let wc = -(ms.component_mul(&p.jdot_qd) + coad_apply(&p.twist, &ms_eta)) * w;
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
            let (wa, len) = unit_wrench(&p.strain, &grid.tendon_d[k * nt + i], &grid.tendon_dd[k * nt + i]);
            lengths[i] += w * len;
            for a in 0..n {
                b[(a, i)] += w * phi[a] * wa[rod.dofs[a].row];
            }
        }
    }
    for a in 0..n {
        for c in 0..a {
            mass[(a, c)] = mass[(c, a)];
        }
    }
    RodTerms {
        mass,
        gravity: fg,
        coriolis: fc,
        tendon_matrix: b,
        tendon_lengths: lengths,
        ..RodTerms::default()
    }
}
