//! The 6-D evaluation of the terms with the Jacobian held by component: its N columns as six arrays
//! (angular x, y, z, linear x, y, z), so that every per-column operation of a Magnus step (Zⱼ, T Zⱼ, the
//! Ad⁻¹ update) and of a Gauss point's sums (M, F_g, F_c) is one loop over the columns that vectorizes
//! (N = 4: one AVX2 register per component). The recursion and the sums are those of [`Rod::pass`] and
//! `docs/model.md` §4, the same operations in the same order laid out by component (tested against the
//! oracle to 1e-12, and the task checksums did not move).

use super::kinematics::{columns, lanes, twist_step, MagnusInterval, OnRows};
use super::terms::RodTerms;
use super::{Rod, MAX_DOF, MAX_TENDONS};
use crate::math::{coad_apply, Mat3, Pose, Vec3, Vec6};
use crate::tendon::unit_wrench;

/// N 6-vectors by component: `self.0[r][j]` is component r of column j.
#[derive(Clone, Copy)]
struct Columns6<const N: usize>([[f64; N]; 6]);

impl<const N: usize> Columns6<N> {
    /// Component r of column j is `f(r, j)`, called for r, then j ascending (a plain loop: `std::array::from_fn`
    /// over the six components was left out of line).
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize, usize) -> f64) -> Self {
        let mut out = [[0.0; N]; 6];
        for (r, row) in out.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = f(r, j);
            }
        }
        Columns6(out)
    }

    /// J ← Ad_{g⁻¹}(J + T Z) for every column, with T = [[A, 0], [C, A]] and
    /// Ad_{g⁻¹} u = [Rᵀ u_ang; Rᵀ (u_lin − r × u_ang)].
    #[inline(always)]
    fn advance(&mut self, a: &Mat3, c: &Mat3, z: &Columns6<N>, g: &Pose) {
        let [z0, z1, z2, z3, z4, z5] = &z.0;
        let [j0, j1, j2, j3, j4, j5] = &mut self.0;
        for j in 0..N {
            let (za, zl) = ([z0[j], z1[j], z2[j]], [z3[j], z4[j], z5[j]]);
            let row =
                |m: &Mat3, i: usize, v: &[f64; 3]| m[(i, 0)] * v[0] + m[(i, 1)] * v[1] + m[(i, 2)] * v[2];
            let ua = [
                j0[j] + row(a, 0, &za),
                j1[j] + row(a, 1, &za),
                j2[j] + row(a, 2, &za),
            ];
            let ul = [
                j3[j] + (row(c, 0, &za) + row(a, 0, &zl)),
                j4[j] + (row(c, 1, &za) + row(a, 1, &zl)),
                j5[j] + (row(c, 2, &za) + row(a, 2, &zl)),
            ];
            let [a0, a1, a2, l0, l1, l2] = adjoint_inv(ua, ul, g);
            (j0[j], j1[j], j2[j], j3[j], j4[j], j5[j]) = (a0, a1, a2, l0, l1, l2);
        }
    }
}

/// Ad_{g⁻¹} [u_ang; u_lin] = [Rᵀ u_ang; Rᵀ (u_lin − r × u_ang)], in the order of `Pose::adjoint_inv_apply`.
#[inline(always)]
fn adjoint_inv(ua: [f64; 3], ul: [f64; 3], g: &Pose) -> [f64; 6] {
    let (rot, r) = (&g.rot, &g.pos);
    let v = [
        ul[0] - (r.y * ua[2] - r.z * ua[1]),
        ul[1] - (r.z * ua[0] - r.x * ua[2]),
        ul[2] - (r.x * ua[1] - r.y * ua[0]),
    ];
    // Rᵀ x: column i of R dotted with x.
    let back = |i: usize, x: &[f64; 3]| rot[(0, i)] * x[0] + rot[(1, i)] * x[1] + rot[(2, i)] * x[2];
    [
        back(0, &ua),
        back(1, &ua),
        back(2, &ua),
        back(0, &v),
        back(1, &v),
        back(2, &v),
    ]
}

/// Which strain row each of the N coordinates acts on, as 0/1 masks per row (zero for the padding columns
/// of the general path), for straight-line column code.
struct RowMasks6<const N: usize>([[f64; N]; 6]);

impl<const N: usize> RowMasks6<N> {
    fn new(rows: &[usize; MAX_DOF], n: usize) -> Self {
        let mut mask = [[0.0; N]; 6];
        for j in 0..n {
            mask[rows[j]][j] = 1.0;
        }
        Self(mask)
    }

    /// Zⱼ = ∂Ω/∂qⱼ for every column: c₂ ad_{yⱼ} eⱼ + (h/2)(φ_a + φ_b)ⱼ eⱼ with yⱼ = φ_b,ⱼ ξa − φ_a,ⱼ ξb (order 4;
    /// the c₂ folded into yⱼ), or h φ_a,ⱼ eⱼ (order 2); eⱼ is the unit vector of column j's strain row, and
    /// ad_y e = [k_y × e_ang; p_y × e_ang + k_y × e_lin].
    #[inline(always)]
    fn z_columns(&self, iv: &MagnusInterval, phi_a: &[f64; MAX_DOF], phi_b: &[f64; MAX_DOF]) -> Columns6<N> {
        let [e0, e1, e2, e3, e4, e5] = &self.0;
        let h = iv.h;
        if !iv.fourth {
            return Columns6::from_fn(|r, j| h * phi_a[j] * self.0[r][j]);
        }
        let c2 = iv.c2;
        let y = Columns6::<N>::from_fn(|r, j| iv.xa[r] * (c2 * phi_b[j]) - iv.xb[r] * (c2 * phi_a[j]));
        let [y0, y1, y2, y3, y4, y5] = &y.0;
        let s: [f64; N] = lanes(|j| 0.5 * h * (phi_a[j] + phi_b[j]));
        Columns6([
            lanes(|j| (y1[j] * e2[j] - y2[j] * e1[j]) + s[j] * e0[j]),
            lanes(|j| (y2[j] * e0[j] - y0[j] * e2[j]) + s[j] * e1[j]),
            lanes(|j| (y0[j] * e1[j] - y1[j] * e0[j]) + s[j] * e2[j]),
            lanes(|j| ((y4[j] * e2[j] - y5[j] * e1[j]) + (y1[j] * e5[j] - y2[j] * e4[j])) + s[j] * e3[j]),
            lanes(|j| ((y5[j] * e0[j] - y3[j] * e2[j]) + (y2[j] * e3[j] - y0[j] * e5[j])) + s[j] * e4[j]),
            lanes(|j| ((y3[j] * e1[j] - y4[j] * e0[j]) + (y0[j] * e4[j] - y1[j] * e3[j])) + s[j] * e5[j]),
        ])
    }
}

/// The 6-D terms of R rods that share their kinematics ([`Rod::shares_kinematics`]: the same body geometry,
/// basis, grid and base; inertia and tendons may differ) at one state (q, q̇), rod r under `gravity[r]` into
/// `out[r]`, from one recursion, with the Jacobian in N columns (N = n up to 8, the padded size above:
/// [`columns`]). Each rod's terms are the bits of its own evaluation (R = 1): the recursion reads only what
/// the rods share, and each rod's sums are its own, in the same order.
#[inline(always)]
pub(super) fn evaluate_by_columns<const N: usize, const R: usize>(
    rods: [&Rod; R],
    q: &[f64],
    qd: &[f64],
    gravity: [&Vec3; R],
    out: [&mut RodTerms; R],
) {
    let rod = rods[0];
    let n = columns::<N>(rod.dof());
    let grid = &rod.quad;
    let rows = rod.rows();
    let masks = RowMasks6::<N>::new(&rows, n);
    let (q_rows, qd_rows) = (OnRows::<N>::new(&rows, n, q), OnRows::<N>::new(&rows, n, qd));
    let fourth = rod.params.magnus_order == 4;
    let mut pose = rod.base;
    let mut jac = Columns6::<N>([[0.0; N]; 6]);
    let mut eta = Vec6::zeros();
    let mut psi = Vec6::zeros();
    let mut mass = [[[0.0; N]; N]; R];
    let mut fg = [[0.0; N]; R];
    let mut fc = [[0.0; N]; R];
    // The base (k = 0) has zero weight: nothing to sum there; nor past the last weighted point (the
    // recursion stops there).
    for k in 1..grid.weighted_end {
        let (iv, step) = twist_step(grid, k, &q_rows, &qd_rows, fourth, &mut eta, &mut psi);
        let g = &step.pose;
        let z = masks.z_columns(&iv, &grid.phi_a[k], &grid.phi_b[k]);
        jac.advance(&step.a, &step.c, &z, g);
        pose = pose.compose(g);

        if grid.weight[k] == 0.0 {
            continue;
        }
        for r in 0..R {
            let wms = &rods[r].quad.weighted_inertia[k];
            let gbody = pose.rot.transpose() * gravity[r] * wms[3];
            let ms_eta = wms.component_mul(&eta);
            let wc = -(wms.component_mul(&psi) + coad_apply(&eta, &ms_eta));
            let jc = &jac.0;
            let msj = Columns6::<N>::from_fn(|c, j| jc[c][j] * wms[c]);
            for (a, row) in mass[r].iter_mut().enumerate() {
                // The full square (the columns vectorize); `store` keeps the upper triangle and mirrors it.
                for (c, m) in row.iter_mut().enumerate() {
                    *m += ((jc[0][c] * msj.0[0][a] + jc[1][c] * msj.0[1][a]) + jc[2][c] * msj.0[2][a])
                        + ((jc[3][c] * msj.0[3][a] + jc[4][c] * msj.0[4][a]) + jc[5][c] * msj.0[5][a]);
                }
            }
            for a in 0..N {
                fg[r][a] += jc[3][a] * gbody.x + jc[4][a] * gbody.y + jc[5][a] * gbody.z;
                fc[r][a] += ((jc[0][a] * wc[0] + jc[1][a] * wc[1]) + jc[2][a] * wc[2])
                    + ((jc[3][a] * wc[3] + jc[4][a] * wc[4]) + jc[5][a] * wc[5]);
            }
        }
    }
    for (r, out) in out.into_iter().enumerate() {
        let (b, lengths) = tendon_sums::<N>(rods[r], &q_rows, n, &rows);
        let (mass, fg, fc) = (&mass[r], &fg[r], &fc[r]);
        out.store(
            (n, rods[r].n_tendons()),
            |a, c| mass[a][c],
            |a| (fg[a], fc[a]),
            |a, i| b[i][a],
            &lengths,
        );
    }
}

/// The tendon sums of `rod` (B by tendon, and the lengths) at the coordinates `q_rows`: they need only the
/// strain at each weighted point, not the recursion.
#[inline(always)]
fn tendon_sums<const N: usize>(
    rod: &Rod,
    q_rows: &OnRows<N>,
    n: usize,
    rows: &[usize; MAX_DOF],
) -> ([[f64; N]; MAX_TENDONS], [f64; MAX_TENDONS]) {
    let grid = &rod.quad;
    let mut b = [[0.0; N]; MAX_TENDONS];
    let mut lengths = [0.0; MAX_TENDONS];
    for k in 1..grid.weighted_end {
        let w = grid.weight[k];
        if w == 0.0 {
            continue;
        }
        let xi = q_rows.strain(&grid.phi[k]);
        let wphi = &grid.weighted_phi[k];
        let (offsets, slopes) = (grid.tendons_at(k), grid.tendon_slopes_at(k));
        for (i, (d, dd)) in offsets.iter().zip(slopes).enumerate() {
            let (wa, len) = unit_wrench(&xi, d, dd);
            lengths[i] += w * len;
            for a in 0..n {
                b[i][a] += wphi[a] * wa[rows[a]];
            }
        }
    }
    (b, lengths)
}
