//! The exact planar (SE(2)) pass. When every basis row, tendon path, the base rotation and gravity lie in
//! the x–z plane ([`Rod::is_planar`]), rotations stay about y, positions and linear velocities in x–z,
//! and only three of the six components of every strain, twist and wrench are nonzero: angular y, linear
//! x and linear z. This pass runs the same recursion as the 6-D pass on those three components, so its
//! results are the 6-D ones up to rounding (tested to 1e-12); nothing is projected.
//!
//! Planar 3-vectors are ordered (angular y, linear x, linear z). For a = (κ, x, z):
//! ad_a b = (0, κ b₂ − z b₀, x b₀ − κ b₁) and ad*_a w = (z w₁ − x w₂, κ w₂, −κ w₁).

use super::grid::Grid;
use super::kinematics::{columns, with_dof};
use super::terms::RodTerms;
use super::{Rod, MAX_DOF, MAX_TENDONS};
use crate::math::{exp_coefficients, Mat3, Pose, StepCoefficients, Vec3};
use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2, Vector3};

/// A planar strain, twist or wrench: (angular y, linear x, linear z).
type P3 = Vector3<f64>;

/// √3/12 (as in the 6-D pass).
const MAGNUS4_COMMUTATOR: f64 = 0.144_337_567_297_406_43;

/// The 6-D strain rows the planar pass carries, in planar order.
pub(crate) const PLANAR_ROWS: [usize; 3] = [1, 3, 5];

/// The planar index of 6-D strain row `row`, if it is one of [`PLANAR_ROWS`].
pub(crate) fn planar_index(row: usize) -> Option<usize> {
    PLANAR_ROWS.iter().position(|&r| r == row)
}

#[inline]
fn ad(a: &P3, b: &P3) -> P3 {
    P3::new(0.0, a[0] * b[2] - a[2] * b[0], a[1] * b[0] - a[0] * b[1])
}

#[inline]
fn coad(a: &P3, w: &P3) -> P3 {
    P3::new(a[2] * w[1] - a[1] * w[2], a[0] * w[2], -a[0] * w[1])
}

/// A planar pose: rotation about y as its x–z block, position in x–z.
#[derive(Clone, Copy)]
struct PlanarPose {
    rot: Matrix2<f64>,
    pos: Vector2<f64>,
}

impl PlanarPose {
    /// exp(Ω) from the exponential's coefficients a₁, a₂, a₃ at |κ|: R = I + a₁ k̃ + a₂ k̃² and r = V p with
    /// V = I + a₂ J + a₃ J² on x–z (J = [[0, κ], [−κ, 0]], J² = −κ² I).
    #[inline]
    fn exp(omega: &P3, (a1, a2, a3): (f64, f64, f64)) -> Self {
        let (kappa, px, pz) = (omega[0], omega[1], omega[2]);
        let k2 = kappa * kappa;
        let (vd, vo) = (1.0 - a3 * k2, a2 * kappa);
        PlanarPose {
            rot: Matrix2::new(1.0 - a2 * k2, a1 * kappa, -a1 * kappa, 1.0 - a2 * k2),
            pos: Vector2::new(vd * px + vo * pz, vd * pz - vo * px),
        }
    }

    /// The x–z image of a pose that rotates about y.
    #[inline]
    fn from_pose(p: &Pose) -> Self {
        PlanarPose {
            rot: Matrix2::new(p.rot[(0, 0)], p.rot[(0, 2)], p.rot[(2, 0)], p.rot[(2, 2)]),
            pos: Vector2::new(p.pos.x, p.pos.z),
        }
    }

    /// The 3-D pose, at height `y` (carried unchanged by a planar rod).
    #[inline]
    fn to_pose(self, y: f64) -> Pose {
        let r = &self.rot;
        Pose {
            rot: Mat3::new(
                r[(0, 0)],
                0.0,
                r[(0, 1)],
                0.0,
                1.0,
                0.0,
                r[(1, 0)],
                0.0,
                r[(1, 1)],
            ),
            pos: Vec3::new(self.pos[0], y, self.pos[1]),
        }
    }

    #[inline]
    fn compose(&self, other: &PlanarPose) -> PlanarPose {
        PlanarPose {
            rot: self.rot * other.rot,
            pos: self.rot * other.pos + self.pos,
        }
    }

    /// Ad_{g⁻¹} x = [ω; Rᵀ (v − r × ω)], with r × ω = (−r_z ω, r_x ω) in x–z.
    #[inline]
    fn adjoint_inv_apply(&self, x: &P3) -> P3 {
        let v = Vector2::new(x[1] + self.pos[1] * x[0], x[2] - self.pos[0] * x[0]);
        let l = self.rot.transpose() * v;
        P3::new(x[0], l[0], l[1])
    }
}

/// exp(Ω), T(Ω), T Ω̇ and Ṫ Ω̇ of one planar Magnus step (the planar image of `MagnusStep`).
///
/// In the plane ad_Ω³ = −κ² ad_Ω, so T(Ω) = Σ ad_Ωⁿ/(n+1)! = I + a₂ ad_Ω + a₃ ad_Ω² with the exponential's
/// a₂ = (1 − cos κ)/κ², a₃ = (κ − sin κ)/κ³ (= f₁ − κ² f₃ and f₂ − κ² f₄ of the 6-D series), and
/// Ṫ Ω̇ = κκ̇ (a₂′/κ · ad_Ω Ω̇ + a₃′/κ · ad_Ω² Ω̇) + a₃ ad_Ω̇ ad_Ω Ω̇ (ad_Ω̇ Ω̇ = 0), where
/// a₂′/κ = g₁ − 2 f₃ − κ² g₃ and a₃′/κ = g₂ − 2 f₄ − κ² g₄.
struct PlanarStep {
    pose: PlanarPose,
    tangent: Matrix3<f64>,
    t_omega_dot: P3,
    tdot_omega_dot: P3,
}

impl PlanarStep {
    #[inline]
    fn new(omega: &P3, omega_dot: &P3) -> Self {
        let kappa = omega[0];
        let co = StepCoefficients::new(kappa.abs());
        let (_, a2, a3) = co.exp;
        let (f, g) = (co.f, co.g);
        let (px, pz) = (omega[1], omega[2]);
        let k2 = kappa * kappa;
        // V = I + a₂ J + a₃ J² (PlanarPose::exp) is also the linear block of T.
        let (vd, vo) = (1.0 - a3 * k2, a2 * kappa);
        let pose = PlanarPose::exp(omega, co.exp);
        // T e₀ = e₀ + a₂ ad_Ω e₀ + a₃ ad_Ω² e₀ with ad_Ω e₀ = (0, −p_z, p_x), ad_Ω² e₀ = (0, κ p_x, κ p_z).
        let tangent = Matrix3::new(
            1.0,
            0.0,
            0.0,
            -a2 * pz + a3 * kappa * px,
            vd,
            vo,
            a2 * px + a3 * kappa * pz,
            -vo,
            vd,
        );
        let kk = kappa * omega_dot[0];
        let da2 = g[0] - 2.0 * f[2] - k2 * g[2];
        let da3 = g[1] - 2.0 * f[3] - k2 * g[3];
        let u1 = ad(omega, omega_dot);
        let u2 = ad(omega, &u1);
        let w1 = ad(omega_dot, &u1);
        Self {
            pose,
            tangent,
            t_omega_dot: tangent * omega_dot,
            tdot_omega_dot: u1 * (da2 * kk) + u2 * (da3 * kk) + w1 * a3,
        }
    }
}

/// The planar image of [`crate::tendon::unit_wrench`] for an offset d = (0, 0, d_z) and slope
/// d′ = (0, 0, d′_z): τ = (p_x + κ d_z, p_z + d′_z) and [d × t; t] = (d_z t_x, t_x, t_z), with |τ|.
#[inline]
fn unit_wrench_planar(xi: &P3, dz: f64, ddz: f64) -> (P3, f64) {
    let (tx, tz) = (xi[1] + xi[0] * dz, xi[2] + ddz);
    let n = (tx * tx + tz * tz).sqrt();
    let (tx, tz) = (tx / n, tz / n);
    (P3::new(dz * tx, tx, tz), n)
}

/// `start + Σⱼ φⱼ cⱼ` over the basis functions `phi` at a point, with `coords[j] = xⱼ e_{row j}` (a coordinate
/// or its rate placed on its strain row once per evaluation): ξ = Φ q + ξ* (or ξ̇ = Φ q̇) without indexed
/// stores, summed in the order of the indexed form.
#[inline]
fn basis_sum<const N: usize>(start: P3, phi: &[f64; MAX_DOF], coords: &[P3; N], n: usize) -> P3 {
    let mut xi = start;
    for j in 0..n {
        xi += coords[j] * phi[j];
    }
    xi
}

/// ξ* of the planar rod: unit stretch along x.
const REFERENCE_STRAIN: P3 = P3::new(0.0, 1.0, 0.0);

impl Rod {
    /// The poses-only pass ([`Rod::pose_pass`]) in SE(2): only valid when the model is planar (the caller
    /// checks). Equal to the 6-D pose pass up to rounding (tested).
    pub(crate) fn pose_pass_planar<V: FnMut(usize, &Pose)>(&self, grid: &Grid, q: &[f64], mut visit: V) {
        let n = self.dof();
        let mut q_on_rows = [P3::zeros(); MAX_DOF];
        for j in 0..n {
            q_on_rows[j][planar_index(self.dofs[j].row).expect("planar basis row")] = q[j];
        }
        let strain_at = |phi: &[f64; MAX_DOF]| basis_sum(REFERENCE_STRAIN, phi, &q_on_rows, n);
        let fourth = self.params.magnus_order == 4;
        let y = self.base.pos.y;
        let mut pose = PlanarPose::from_pose(&self.base);
        visit(0, &self.base);
        for k in 1..grid.len() {
            let h = grid.h[k];
            let omega = if fourth {
                let (xa, xb) = (strain_at(&grid.phi_a[k]), strain_at(&grid.phi_b[k]));
                (xa + xb) * (0.5 * h) + ad(&xa, &xb) * (MAGNUS4_COMMUTATOR * h * h)
            } else {
                strain_at(&grid.phi_a[k]) * h
            };
            pose = pose.compose(&PlanarPose::exp(&omega, exp_coefficients(omega[0].abs())));
            visit(k, &pose.to_pose(y));
        }
    }

    /// [`Rod::evaluate`] through the exact planar pass. Only valid when [`Rod::is_planar`] holds for
    /// `gravity` (checked in debug builds); [`Rod::evaluate`] chooses it automatically.
    pub(crate) fn evaluate_planar(&self, q: &[f64], qd: &[f64], gravity: &Vec3, out: &mut RodTerms) {
        debug_assert!(self.is_planar(gravity));
        fn sized<const N: usize>(rod: &Rod, q: &[f64], qd: &[f64], g: &Vec3, out: &mut RodTerms) {
            rod.evaluate_planar_sized::<N>(q, qd, g, out)
        }
        with_dof!(self.dof(), sized(self, q, qd, gravity, out))
    }

    fn evaluate_planar_sized<const N: usize>(
        &self,
        q: &[f64],
        qd: &[f64],
        gravity: &Vec3,
        out: &mut RodTerms,
    ) {
        let n = columns::<N>(self.dof());
        let nt = self.n_tendons();
        let grid = &self.quad;
        let mut rows = [0usize; MAX_DOF];
        // eⱼ (the unit vector of coordinate j's strain row), qⱼ eⱼ and q̇ⱼ eⱼ.
        let (mut unit, mut q_on_rows, mut qd_on_rows) =
            ([P3::zeros(); N], [P3::zeros(); N], [P3::zeros(); N]);
        for j in 0..n {
            rows[j] = planar_index(self.dofs[j].row).expect("planar basis row");
            unit[j][rows[j]] = 1.0;
            q_on_rows[j] = unit[j] * q[j];
            qd_on_rows[j] = unit[j] * qd[j];
        }
        let strain_at = |phi: &[f64; MAX_DOF]| basis_sum(REFERENCE_STRAIN, phi, &q_on_rows, n);
        let strain_rate_at = |phi: &[f64; MAX_DOF]| basis_sum(P3::zeros(), phi, &qd_on_rows, n);
        let fourth = self.params.magnus_order == 4;
        let gxz = Vector2::new(gravity.x, gravity.z);
        let mut pose = PlanarPose::from_pose(&self.base);
        let mut jac = [P3::zeros(); N];
        let mut eta = P3::zeros();
        let mut psi = P3::zeros();
        let mut mass = SMatrix::<f64, N, N>::zeros();
        let mut fg = SVector::<f64, N>::zeros();
        let mut fc = SVector::<f64, N>::zeros();
        let mut b = SMatrix::<f64, N, MAX_TENDONS>::zeros();
        let mut lengths = [0.0; MAX_TENDONS];
        // The base (k = 0) has zero weight: nothing to sum there.
        for k in 1..grid.len() {
            let h = grid.h[k];
            let (phi_a, phi_b) = (&grid.phi_a[k], &grid.phi_b[k]);
            let (omega, omega_dot, zdot_qd, xa, xb, c2) = if fourth {
                let c2 = MAGNUS4_COMMUTATOR * h * h;
                let (xa, xb) = (strain_at(phi_a), strain_at(phi_b));
                let (xda, xdb) = (strain_rate_at(phi_a), strain_rate_at(phi_b));
                (
                    (xa + xb) * (0.5 * h) + ad(&xa, &xb) * c2,
                    (xda + xdb) * (0.5 * h) + (ad(&xa, &xdb) - ad(&xb, &xda)) * c2,
                    ad(&xda, &xdb) * (2.0 * c2),
                    xa,
                    xb,
                    c2,
                )
            } else {
                let xm = strain_at(phi_a);
                (xm * h, strain_rate_at(phi_a) * h, P3::zeros(), xm, xm, 0.0)
            };
            let step = PlanarStep::new(&omega, &omega_dot);
            let s_qd = step.t_omega_dot;
            let sdot_qd = step.tdot_omega_dot + step.tangent * zdot_qd;
            let g = &step.pose;
            psi = g.adjoint_inv_apply(&(psi + sdot_qd + ad(&eta, &s_qd)));
            eta = g.adjoint_inv_apply(&(eta + s_qd));
            for j in 0..n {
                // Zⱼ = c₂ ad_y eⱼ + (h/2)(φ_a + φ_b) eⱼ with y = φ_b ξa − φ_a ξb (order 4), h φ_a eⱼ (order 2).
                let z = if fourth {
                    let y = xa * (c2 * phi_b[j]) - xb * (c2 * phi_a[j]);
                    ad(&y, &unit[j]) + unit[j] * (0.5 * h * (phi_a[j] + phi_b[j]))
                } else {
                    unit[j] * (h * phi_a[j])
                };
                jac[j] = g.adjoint_inv_apply(&(jac[j] + step.tangent * z));
            }
            pose = pose.compose(g);

            let w = grid.weight[k];
            if w == 0.0 {
                continue;
            }
            let m6 = &grid.weighted_inertia[k];
            let ms = P3::new(m6[1], m6[3], m6[5]);
            let gbody = pose.rot.transpose() * gxz * m6[3];
            let ms_eta = ms.component_mul(&eta);
            let wc = -(ms.component_mul(&psi) + coad(&eta, &ms_eta));
            let mut msj = [P3::zeros(); N];
            for a in 0..n {
                msj[a] = ms.component_mul(&jac[a]);
            }
            for a in 0..n {
                let ja = &jac[a];
                // Upper triangle only (`store` mirrors it); N is a compile-time size, so this unrolls.
                for c in 0..n {
                    if c >= a {
                        mass[(a, c)] += jac[c].dot(&msj[a]);
                    }
                }
                fg[a] += ja[1] * gbody[0] + ja[2] * gbody[1];
                fc[a] += ja.dot(&wc);
            }
            let xi = strain_at(&grid.phi[k]);
            let wphi = &grid.weighted_phi[k];
            let (td, tdd) = (grid.tendons_at(k), grid.tendon_slopes_at(k));
            for (i, (d, dd)) in td.iter().zip(tdd).enumerate() {
                let (wa, len) = unit_wrench_planar(&xi, d.z, dd.z);
                lengths[i] += w * len;
                for a in 0..n {
                    b[(a, i)] += wphi[a] * wa[rows[a]];
                }
            }
        }
        out.store::<N>(n, nt, &mass, &fg, &fc, &b, &lengths);
    }
}
