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
use crate::math::{Mat3, PlanarStepCoefficients, Pose, Vec3};
use multiversion::multiversion;
use nalgebra::{Matrix2, Matrix3, SMatrix, Vector2, Vector3};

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

#[inline(always)]
fn ad(a: &P3, b: &P3) -> P3 {
    P3::new(0.0, a[0] * b[2] - a[2] * b[0], a[1] * b[0] - a[0] * b[1])
}

#[inline(always)]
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
    #[inline(always)]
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
    #[inline(always)]
    fn from_pose(p: &Pose) -> Self {
        PlanarPose {
            rot: Matrix2::new(p.rot[(0, 0)], p.rot[(0, 2)], p.rot[(2, 0)], p.rot[(2, 2)]),
            pos: Vector2::new(p.pos.x, p.pos.z),
        }
    }

    /// The 3-D pose, at height `y` (carried unchanged by a planar rod).
    #[inline(always)]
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

    #[inline(always)]
    fn compose(&self, other: &PlanarPose) -> PlanarPose {
        PlanarPose {
            rot: self.rot * other.rot,
            pos: self.rot * other.pos + self.pos,
        }
    }

    /// Ad_{g⁻¹} x = [ω; Rᵀ (v − r × ω)], with r × ω = (−r_z ω, r_x ω) in x–z.
    #[inline(always)]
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
/// Ṫ Ω̇ = κκ̇ (a₂′/κ · ad_Ω Ω̇ + a₃′/κ · ad_Ω² Ω̇) + a₃ ad_Ω̇ ad_Ω Ω̇ (ad_Ω̇ Ω̇ = 0), with the five
/// coefficients of [`PlanarStepCoefficients`] (a₂′/κ = g₁ − 2 f₃ − κ² g₃ and a₃′/κ = g₂ − 2 f₄ − κ² g₄ of
/// the 6-D series).
struct PlanarStep {
    pose: PlanarPose,
    tangent: Matrix3<f64>,
    t_omega_dot: P3,
    tdot_omega_dot: P3,
}

impl PlanarStep {
    #[inline(always)]
    fn new(omega: &P3, omega_dot: &P3) -> Self {
        let kappa = omega[0];
        let co = PlanarStepCoefficients::new(kappa.abs());
        let (a2, a3) = (co.a2, co.a3);
        let (px, pz) = (omega[1], omega[2]);
        let k2 = kappa * kappa;
        // V = I + a₂ J + a₃ J² (PlanarPose::exp) is also the linear block of T.
        let (vd, vo) = (1.0 - a3 * k2, a2 * kappa);
        let pose = PlanarPose::exp(omega, co.exp());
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
        let (da2, da3) = (co.da2, co.da3);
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
#[inline(always)]
fn unit_wrench_planar(xi: &P3, dz: f64, ddz: f64) -> (P3, f64) {
    let (tx, tz) = (xi[1] + xi[0] * dz, xi[2] + ddz);
    let n = (tx * tx + tz * tz).sqrt();
    let (tx, tz) = (tx / n, tz / n);
    (P3::new(dz * tx, tx, tz), n)
}

/// `start + Σⱼ φⱼ cⱼ` over the basis functions `phi` at a point, with `coords[j] = xⱼ e_{row j}` (a coordinate
/// or its rate placed on its strain row once per evaluation): ξ = Φ q + ξ* (or ξ̇ = Φ q̇) without indexed
/// stores, summed in the order of the indexed form.
#[inline(always)]
fn basis_sum<const N: usize>(start: P3, phi: &[f64; MAX_DOF], coords: &[P3; N], n: usize) -> P3 {
    let mut xi = start;
    for j in 0..n {
        xi += coords[j] * phi[j];
    }
    xi
}

/// ξ* of the planar rod: unit stretch along x.
const REFERENCE_STRAIN: P3 = P3::new(0.0, 1.0, 0.0);

/// The planar pass for the rod's DOF count, compiled a second time for AVX2 and chosen at run time where the
/// CPU has it. Both builds give the same results bit for bit: Rust neither contracts a·b + c into an FMA nor
/// reassociates sums, so the wider instructions only carry the same operations.
#[multiversion(targets("x86_64+avx2"))]
pub(crate) fn planar_terms(rod: &Rod, q: &[f64], qd: &[f64], gravity: &Vec3, out: &mut RodTerms) {
    #[inline(always)]
    fn sized<const N: usize>(rod: &Rod, q: &[f64], qd: &[f64], g: &Vec3, out: &mut RodTerms) {
        rod.evaluate_planar_sized::<N>(q, qd, g, out)
    }
    with_dof!(rod.dof(), sized(rod, q, qd, gravity, out))
}

/// [`planar_terms`] compiled for the baseline target only (what a CPU without AVX2 runs), for the test that
/// both builds agree bit for bit.
#[cfg(test)]
pub(crate) fn planar_terms_baseline(rod: &Rod, q: &[f64], qd: &[f64], gravity: &Vec3, out: &mut RodTerms) {
    fn sized<const N: usize>(rod: &Rod, q: &[f64], qd: &[f64], g: &Vec3, out: &mut RodTerms) {
        rod.evaluate_planar_sized::<N>(q, qd, g, out)
    }
    with_dof!(rod.dof(), sized(rod, q, qd, gravity, out))
}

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
            pose = pose.compose(&PlanarPose::exp(
                &omega,
                PlanarStepCoefficients::new(omega[0].abs()).exp(),
            ));
            visit(k, &pose.to_pose(y));
        }
    }

    /// [`Rod::evaluate`] through the exact planar pass. Only valid when [`Rod::is_planar`] holds for
    /// `gravity` (checked in debug builds); [`Rod::evaluate`] chooses it automatically.
    pub(crate) fn evaluate_planar(&self, q: &[f64], qd: &[f64], gravity: &Vec3, out: &mut RodTerms) {
        debug_assert!(self.is_planar(gravity));
        planar_terms(self, q, qd, gravity, out)
    }

    #[inline(always)]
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
        let rows = RowMasks::<N>::new(self, n);
        // qⱼ eⱼ and q̇ⱼ eⱼ (eⱼ: the unit vector of coordinate j's strain row).
        let q_on_rows: [P3; N] = lanes(|j| rows.unit_vector(j) * q.get(j).copied().unwrap_or(0.0));
        let qd_on_rows: [P3; N] = lanes(|j| rows.unit_vector(j) * qd.get(j).copied().unwrap_or(0.0));
        let strain_at = |phi: &[f64; MAX_DOF]| basis_sum(REFERENCE_STRAIN, phi, &q_on_rows, n);
        let strain_rate_at = |phi: &[f64; MAX_DOF]| basis_sum(P3::zeros(), phi, &qd_on_rows, n);
        let fourth = self.params.magnus_order == 4;
        let gxz = Vector2::new(gravity.x, gravity.z);
        let mut pose = PlanarPose::from_pose(&self.base);
        let mut jac = Columns::<N>::default();
        let mut eta = P3::zeros();
        let mut psi = P3::zeros();
        let mut mass = [[0.0; N]; N];
        let mut fg = [0.0; N];
        let mut fc = [0.0; N];
        let mut b = [[0.0; N]; MAX_TENDONS];
        let mut lengths = [0.0; MAX_TENDONS];
        // The base (k = 0) has zero weight: nothing to sum there.
        for k in 1..grid.len() {
            let h = grid.h[k];
            let (phi_a, phi_b) = (&grid.phi_a[k], &grid.phi_b[k]);
            let (omega, omega_dot, zdot_qd, z) = if fourth {
                let c2 = MAGNUS4_COMMUTATOR * h * h;
                let (xa, xb) = (strain_at(phi_a), strain_at(phi_b));
                let (xda, xdb) = (strain_rate_at(phi_a), strain_rate_at(phi_b));
                // Zⱼ = c₂ ad_y eⱼ + (h/2)(φ_a + φ_b) eⱼ with y = φ_b ξa − φ_a ξb.
                let y = Columns::<N>::from_fn(|r, j| xa[r] * (c2 * phi_b[j]) - xb[r] * (c2 * phi_a[j]));
                let s = lanes(|j| 0.5 * h * (phi_a[j] + phi_b[j]));
                (
                    (xa + xb) * (0.5 * h) + ad(&xa, &xb) * c2,
                    (xda + xdb) * (0.5 * h) + (ad(&xa, &xdb) - ad(&xb, &xda)) * c2,
                    ad(&xda, &xdb) * (2.0 * c2),
                    rows.ad_unit(&y, &s),
                )
            } else {
                // Zⱼ = h φ_a eⱼ.
                let xm = strain_at(phi_a);
                let s = lanes(|j| h * phi_a[j]);
                (xm * h, strain_rate_at(phi_a) * h, P3::zeros(), rows.unit(&s))
            };
            let step = PlanarStep::new(&omega, &omega_dot);
            let s_qd = step.t_omega_dot;
            let sdot_qd = step.tdot_omega_dot + step.tangent * zdot_qd;
            let g = &step.pose;
            psi = g.adjoint_inv_apply(&(psi + sdot_qd + ad(&eta, &s_qd)));
            eta = g.adjoint_inv_apply(&(eta + s_qd));
            jac.advance(&step.tangent, &z, g);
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
            let msj = Columns::<N>::from_fn(|r, j| ms[r] * jac.0[r][j]);
            for (a, row) in mass.iter_mut().enumerate() {
                // The full square (the columns vectorize); `store` keeps the upper triangle and mirrors it.
                for (c, m) in row.iter_mut().enumerate() {
                    *m += jac.0[0][c] * msj.0[0][a] + jac.0[1][c] * msj.0[1][a] + jac.0[2][c] * msj.0[2][a];
                }
            }
            for a in 0..N {
                fg[a] += jac.0[1][a] * gbody[0] + jac.0[2][a] * gbody[1];
                fc[a] += jac.0[0][a] * wc[0] + jac.0[1][a] * wc[1] + jac.0[2][a] * wc[2];
            }
            let xi = strain_at(&grid.phi[k]);
            let wphi = &grid.weighted_phi[k];
            let (td, tdd) = (grid.tendons_at(k), grid.tendon_slopes_at(k));
            for (i, (d, dd)) in td.iter().zip(tdd).enumerate() {
                let (wa, len) = unit_wrench_planar(&xi, d.z, dd.z);
                lengths[i] += w * len;
                let on_rows = rows.select(&wa);
                for a in 0..N {
                    b[i][a] += wphi[a] * on_rows[a];
                }
            }
        }
        let mass = SMatrix::<f64, N, N>::from_fn(|a, c| mass[a][c]);
        let b = SMatrix::<f64, N, MAX_TENDONS>::from_fn(|a, i| b[i][a]);
        out.store::<N>(n, nt, &mass, &fg.into(), &fc.into(), &b, &lengths);
    }
}

/// `[f(0), …, f(N − 1)]`, written as a plain loop so that it inlines (and vectorizes) in the pass.
#[inline(always)]
fn lanes<T: Copy + Default, const N: usize>(mut f: impl FnMut(usize) -> T) -> [T; N] {
    let mut out = [T::default(); N];
    for (j, o) in out.iter_mut().enumerate() {
        *o = f(j);
    }
    out
}

/// N Jacobian columns by planar component (angular y, linear x, linear z), a structure of arrays: the
/// loops over columns are straight-line code on `[f64; N]` that vectorizes.
#[derive(Clone, Copy)]
struct Columns<const N: usize>([[f64; N]; 3]);

impl<const N: usize> Default for Columns<N> {
    fn default() -> Self {
        Columns([[0.0; N]; 3])
    }
}

impl<const N: usize> Columns<N> {
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize, usize) -> f64) -> Self {
        Columns([lanes(|j| f(0, j)), lanes(|j| f(1, j)), lanes(|j| f(2, j))])
    }

    /// J ← Ad_{g⁻¹}(J + T Z) for every column: the Jacobian one Magnus step further (T's first row is e₀).
    #[inline(always)]
    fn advance(&mut self, t: &Matrix3<f64>, z: &Columns<N>, g: &PlanarPose) {
        let [zk, zx, zz] = &z.0;
        let [jk, jx, jz] = &mut self.0;
        let (r, p) = (&g.rot, &g.pos);
        for j in 0..N {
            let u0 = jk[j] + zk[j];
            let u1 = jx[j] + (t[(1, 0)] * zk[j] + t[(1, 1)] * zx[j] + t[(1, 2)] * zz[j]);
            let u2 = jz[j] + (t[(2, 0)] * zk[j] + t[(2, 1)] * zx[j] + t[(2, 2)] * zz[j]);
            // Ad_{g⁻¹} u = [u₀; Rᵀ (u_xz − r × u₀)] (PlanarPose::adjoint_inv_apply).
            let (v1, v2) = (u1 + p[1] * u0, u2 - p[0] * u0);
            jk[j] = u0;
            jx[j] = r[(0, 0)] * v1 + r[(1, 0)] * v2;
            jz[j] = r[(0, 1)] * v1 + r[(1, 1)] * v2;
        }
    }
}

/// Which planar strain row each of the N coordinates acts on, as 0/1 masks per row (for straight-line
/// column code).
struct RowMasks<const N: usize> {
    mask: [[f64; N]; 3],
}

impl<const N: usize> RowMasks<N> {
    fn new(rod: &Rod, n: usize) -> Self {
        let mut mask = [[0.0; N]; 3];
        for j in 0..n {
            mask[planar_index(rod.dofs[j].row).expect("planar basis row")][j] = 1.0;
        }
        Self { mask }
    }

    /// eⱼ, the unit vector of column j's row (zero for the padding columns of the general path).
    #[inline(always)]
    fn unit_vector(&self, j: usize) -> P3 {
        P3::new(self.mask[0][j], self.mask[1][j], self.mask[2][j])
    }

    /// sⱼ eⱼ for every column j (eⱼ: the unit vector of its row).
    #[inline(always)]
    fn unit(&self, s: &[f64; N]) -> Columns<N> {
        Columns::from_fn(|r, j| s[j] * self.mask[r][j])
    }

    /// ad_{yⱼ} eⱼ + sⱼ eⱼ for every column j, with ad_a b = (0, a₀b₂ − a₂b₀, a₁b₀ − a₀b₁).
    #[inline(always)]
    fn ad_unit(&self, y: &Columns<N>, s: &[f64; N]) -> Columns<N> {
        let [m0, m1, m2] = &self.mask;
        let [y0, y1, y2] = &y.0;
        Columns([
            lanes(|j| s[j] * m0[j]),
            lanes(|j| (y0[j] * m2[j] - y2[j] * m0[j]) + s[j] * m1[j]),
            lanes(|j| (y1[j] * m0[j] - y0[j] * m1[j]) + s[j] * m2[j]),
        ])
    }

    /// The components of `w` on each column's row: (w_{row j})ⱼ.
    #[inline(always)]
    fn select(&self, w: &P3) -> [f64; N] {
        let [m0, m1, m2] = &self.mask;
        lanes(|j| w[0] * m0[j] + w[1] * m1[j] + w[2] * m2[j])
    }
}
