//! The model-based feedforward controller of the thesis (eq. 32): the plant's tendon tensions that make
//! its generalized forces match the reference's on the actuated (bending) subspace,
//!
//!   B_p u_p = τ_p − τ_r + B_r u_r − F_g,p,   τ = C q̇ + K q + D q̇,
//!
//! in tensions (u = −T): P B_p T_p = −P (τ_p − τ_r − B_r T_r − F_g,p), with P the projection on the
//! bending rows. Tendons only pull: T is found by bounded least squares on 0 ≤ T ≤ T_max, and a
//! solution that needed a negative (or too large) tension is reported as saturated.

use crate::rod::{DofVec, Rod, RodTerms, MAX_DOF, MAX_TENDONS};
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// Which feedforward law drives the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Thesis eq. (32) as written: B_p u_p = τ_p − τ_r + B_r u_r − F_g. The τ_p term cancels the plant's own
    /// stiffness and damping on the bending rows, so a tracking error (or a residual action) meets no restoring
    /// force: exact on the ideal trajectory, neutrally stable off it, and divergent in the thesis' dynamic
    /// experiment (docs/model.md). Kept selectable, and by the `-v0` tasks.
    ThesisEq32,
    /// Eq. (32) without its τ_p − τ_r term: B_p u_p = B_r u_r − F_g(q_p). Identical to eq. (32) whenever the
    /// plant tracks (q_p = q_r gives τ_p = τ_r for the same rod), but the plant's own K and D act on errors, so
    /// tracking is asymptotically stable. The default of [`TaskConfig`](crate::task::TaskConfig), of the thesis
    /// sweeps and of the `-v1` tasks.
    #[default]
    GravityCompensation,
    /// Eq. (17) without the M_p = M_r assumption, at force level: P B_p u_p = P(τ_p − F_g + M_p q̈_r), i.e.
    /// eq. (32) with B_r u_r − τ_r (= M_r q̈_r) replaced by M_p q̈_r (the tendon pull shortens the thesis plant
    /// by ≈ 8.5 %, changing M by ~25 %). Neutrally stable like eq. (32).
    InertiaCorrected,
    /// The tensions that minimise the plant's mean linkage error at static equilibrium for the current
    /// reference tension, interpolated from a table built once per task
    /// ([`StaticOptimumTable`](crate::static_optimum::StaticOptimumTable)). It also corrects the elongation
    /// the pull causes, which the bending-matching laws above ignore: the analytic ceiling of a residual
    /// learner. Needs a step reference (`step` or `random_step`) with one reference tendon.
    StaticOptimal,
}

/// Result of one feedforward evaluation (default: no tension, unsaturated).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Feedforward {
    /// Plant tensions (N), each in [0, T_max].
    pub tensions: [f64; MAX_TENDONS],
    /// Whether a bound was active (the unconstrained solution needed T < 0 or T > T_max).
    pub saturated: bool,
    /// Norm of the remaining bending-force mismatch ‖P(B_p T + f*)‖ (N·m per unit q).
    pub residual: f64,
}

/// The rows of q the controller acts on: the bending coordinates (strain rows bending y and z).
pub fn bending_rows(rod: &Rod) -> Vec<usize> {
    rod.params()
        .basis
        .dofs()
        .iter()
        .enumerate()
        .filter(|(_, d)| d.row == 1 || d.row == 2)
        .map(|(i, _)| i)
        .collect()
}

/// τ = C q̇ + K q + D q̇ = K q + D q̇ − F_c of a rod from its evaluated terms.
pub fn internal_force(rod: &Rod, terms: &RodTerms, q: &[f64], qd: &[f64]) -> DofVec {
    let n = rod.dof();
    let mut tau = -terms.coriolis;
    for a in 0..n {
        for c in 0..n {
            tau[a] += rod.stiffness()[(a, c)] * q[c] + rod.damping()[(a, c)] * qd[c];
        }
    }
    tau
}

/// The thesis' eq. (32) in tensions. `rows` are the actuated rows (see [`bending_rows`]); `target` is
/// f* = τ_p − τ_r − B_r T_r − F_g,p (so that the plant needs −B_p T_p = f* on those rows).
pub fn feedforward_tensions(
    plant: &Rod,
    plant_terms: &RodTerms,
    rows: &[usize],
    target: &DofVec,
    tension_max_n: f64,
    allocation_damping: f64,
) -> Feedforward {
    let nt = plant.n_tendons();
    // A T ≈ b with A = P B_p, b = −P f*.
    let m = rows.len();
    let mut a = [[0.0; MAX_TENDONS]; MAX_DOF];
    let mut b = [0.0; MAX_DOF];
    for (r, &row) in rows.iter().enumerate() {
        for i in 0..nt {
            a[r][i] = plant_terms.tendon_matrix[(row, i)];
        }
        b[r] = -target[row];
    }
    bounded_damped_least_squares(&a, &b, m, nt, tension_max_n, allocation_damping)
}

/// The `gravity_compensation` law in tensions: −P B_p T = P f* with f* = −B_r T_r − F_g(q_p), i.e. balance the
/// model's gravity at the plant state and reproduce the reference's tendon force `reference_tendon_force`
/// (= B_r(q_r) T_r, generalized force of the reference's pull).
pub fn gravity_compensation_tensions(
    model: &Rod,
    model_terms: &RodTerms,
    rows: &[usize],
    reference_tendon_force: &DofVec,
    tension_max_n: f64,
    allocation_damping: f64,
) -> Feedforward {
    let target = -model_terms.gravity - reference_tendon_force;
    feedforward_tensions(
        model,
        model_terms,
        rows,
        &target,
        tension_max_n,
        allocation_damping,
    )
}

/// The tensions B_r T_r of a rod's tendons as a generalized force (N·m per unit q).
pub fn tendon_pull(terms: &RodTerms, n: usize, tensions: &[f64]) -> DofVec {
    let mut f = DofVec::zeros();
    for (i, t) in tensions.iter().enumerate() {
        for a in 0..n {
            f[a] += terms.tendon_matrix[(a, i)] * t;
        }
    }
    f
}

/// `base` tensions plus `offset`, clipped to [0, T_max] (saturated if `base` was or a clip binds).
pub fn offset_tensions(base: &Feedforward, offset: &[f64], tension_max_n: f64) -> Feedforward {
    let mut out = *base;
    for (i, o) in offset.iter().enumerate() {
        let t = base.tensions[i] + o;
        out.tensions[i] = t.clamp(0.0, tension_max_n);
        out.saturated |= t < 0.0 || t > tension_max_n;
    }
    out
}

/// Minimizes ‖A x − b‖ over 0 ≤ x ≤ hi (A is m × k, k ≤ MAX_TENDONS). Tries the unconstrained solution
/// first; if it leaves the box, enumerates the faces of the box (each variable free, at 0 or at hi), solves
/// the free variables by least squares on each face and keeps the feasible candidate with the smallest
/// residual: exact for this convex problem, and cheap for the few tendons of a rod.
pub fn bounded_least_squares(
    a: &[[f64; MAX_TENDONS]; MAX_DOF],
    b: &[f64; MAX_DOF],
    m: usize,
    k: usize,
    hi: f64,
) -> Feedforward {
    bounded_damped_least_squares(a, b, m, k, hi, 0.0)
}

/// Minimizes ‖A x − b‖² + λ² ‖x‖² over 0 ≤ x ≤ hi, with λ² = `damping` × the largest squared column norm
/// of A (0: plain least squares, [`bounded_least_squares`]). The damping picks the least-tension solution where
/// tendons are redundant on the rows (an antagonistic pair's co-contraction moves no controlled row, or
/// barely): without it the solve exploits any weak leverage with large, opposing tensions. Strictly convex
/// for damping > 0, so the face enumeration's best feasible candidate is the exact optimum. `residual` of
/// the result is ‖A x − b‖ (without the penalty).
pub fn bounded_damped_least_squares(
    a: &[[f64; MAX_TENDONS]; MAX_DOF],
    b: &[f64; MAX_DOF],
    m: usize,
    k: usize,
    hi: f64,
    damping: f64,
) -> Feedforward {
    let residual = |x: &[f64; MAX_TENDONS]| -> f64 {
        let mut s = 0.0;
        for r in 0..m {
            let mut v = -b[r];
            for i in 0..k {
                v += a[r][i] * x[i];
            }
            s += v * v;
        }
        s.sqrt()
    };
    let lambda2 = damping
        * (0..k)
            .map(|i| (0..m).map(|r| a[r][i] * a[r][i]).sum::<f64>())
            .fold(0.0, f64::max);
    let objective = |x: &[f64; MAX_TENDONS]| -> f64 {
        let r = residual(x);
        if lambda2 == 0.0 {
            r
        } else {
            (r * r + lambda2 * x[..k].iter().map(|v| v * v).sum::<f64>()).sqrt()
        }
    };
    let gram = gram_matrix(a, m, k);
    let state_free = [0u8; MAX_TENDONS];
    let free_sums = FaceRhs::sum(a, b, m, k, hi, |_| false, &state_free);
    if let Some(x) = solve_face(k, hi, lambda2, &gram, &state_free, || free_sums) {
        if x[..k].iter().all(|v| *v >= 0.0 && *v <= hi) {
            return Feedforward {
                tensions: x,
                saturated: false,
                residual: residual(&x),
            };
        }
    }
    let mut rhs = FaceRhs::new(a, m, k, free_sums);
    if lambda2 > 0.0 {
        return first_kkt_face(a, b, m, k, hi, lambda2, &gram, &mut rhs).unwrap_or_else(|| {
            // Unreachable for a strictly convex problem (some face satisfies KKT); keep the safe answer.
            let x = [0.0; MAX_TENDONS];
            Feedforward {
                tensions: x,
                saturated: true,
                residual: residual(&x),
            }
        });
    }
    let mut best: Option<([f64; MAX_TENDONS], f64)> = None;
    let combos = 3usize.pow(k as u32);
    for code in 0..combos {
        let state = face_state(code, k);
        if state[..k].iter().all(|s| *s == 0) {
            continue;
        }
        let Some(x) = solve_face(k, hi, lambda2, &gram, &state, || rhs.get(a, b, m, k, hi, &state)) else {
            continue;
        };
        if x[..k].iter().any(|v| *v < 0.0 || *v > hi) {
            continue;
        }
        let r = objective(&x);
        if best.is_none_or(|(_, br)| r < br - 1e-15) {
            best = Some((x, r));
        }
    }
    let x = best.map_or([0.0; MAX_TENDONS], |(x, _)| x);
    Feedforward {
        tensions: x,
        saturated: true,
        residual: residual(&x),
    }
}

/// The face number `code` of the box of `k` tendons: tendon i's base-3 digit is 0 (free), 1 (at 0) or 2 (at the
/// ceiling).
fn face_state(code: usize, k: usize) -> [u8; MAX_TENDONS] {
    let mut state = [0u8; MAX_TENDONS];
    let mut c = code;
    for s in state.iter_mut().take(k) {
        *s = (c % 3) as u8;
        c /= 3;
    }
    state
}

/// Every face of the box of `k` tendons with at least one bound fixed ([`face_state`]), ordered by the number
/// of fixed bounds, then by face number: the order [`first_kkt_face`] tries them in. Built once per `k`.
fn faces_by_fixed_count(k: usize) -> &'static [[u8; MAX_TENDONS]] {
    static FACES: [OnceLock<Vec<[u8; MAX_TENDONS]>>; MAX_TENDONS + 1] =
        [const { OnceLock::new() }; MAX_TENDONS + 1];
    FACES[k].get_or_init(|| {
        let mut faces: Vec<(usize, [u8; MAX_TENDONS])> = (0..3usize.pow(k as u32))
            .map(|code| face_state(code, k))
            .map(|state| (state.iter().filter(|s| **s != 0).count(), state))
            .filter(|(fixed, _)| *fixed > 0)
            .collect();
        // Stable: within one count the faces stay in ascending face number.
        faces.sort_by_key(|(fixed, _)| *fixed);
        faces.into_iter().map(|(_, state)| state).collect()
    })
}

/// The damped problem's optimum on the box, by the first face (fewest bounds fixed first) whose free
/// solution is feasible and whose fixed variables satisfy the KKT signs (gradient ≥ 0 at 0, ≤ 0 at `hi`).
/// The problem is strictly convex, so that face holds the unique optimum: the same answer as comparing
/// every face, found after a few faces instead of all 3^k.
#[allow(clippy::too_many_arguments)]
fn first_kkt_face(
    a: &[[f64; MAX_TENDONS]; MAX_DOF],
    b: &[f64; MAX_DOF],
    m: usize,
    k: usize,
    hi: f64,
    lambda2: f64,
    gram: &Gram,
    rhs: &mut FaceRhs,
) -> Option<Feedforward> {
    let scale = (0..m)
        .map(|r| b[r].abs())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    for state in faces_by_fixed_count(k) {
        let Some(x) = solve_face(k, hi, lambda2, gram, state, || rhs.get(a, b, m, k, hi, state)) else {
            continue;
        };
        if x[..k].iter().any(|v| *v < 0.0 || *v > hi) {
            continue;
        }
        // Half the gradient of ‖A x − b‖² + λ²‖x‖²: Aᵀ(A x − b) + λ² x.
        let mut r = [0.0; MAX_DOF];
        for row in 0..m {
            r[row] = (0..k).map(|i| a[row][i] * x[i]).sum::<f64>() - b[row];
        }
        let kkt = (0..k).all(|i| {
            let g = (0..m).map(|row| a[row][i] * r[row]).sum::<f64>() + lambda2 * x[i];
            let tol = 1e-12 * scale * (0..m).map(|row| a[row][i].abs()).fold(1.0, f64::max);
            match state[i] {
                1 => g >= -tol,
                2 => g <= tol,
                _ => true,
            }
        });
        if kkt {
            let res = r[..m].iter().map(|v| v * v).sum::<f64>().sqrt();
            return Some(Feedforward {
                tensions: x,
                saturated: true,
                residual: res,
            });
        }
    }
    None
}

/// The lower triangle (i ≥ j) of AᵀA of a tendon problem (k × k of the padded array): what the normal
/// equations of every face read, formed once for all the faces a solve tries.
type Gram = [[f64; MAX_TENDONS]; MAX_TENDONS];

/// The lower triangle of AᵀA of the m × k matrix `a`: entry (i, j), i ≥ j, is Σ_row a[row][i] a[row][j],
/// summed over the rows in order.
fn gram_matrix(a: &[[f64; MAX_TENDONS]; MAX_DOF], m: usize, k: usize) -> Gram {
    let mut g = [[0.0; MAX_TENDONS]; MAX_TENDONS];
    for i in 0..k {
        for j in 0..=i {
            let mut s = 0.0;
            for row in a.iter().take(m) {
                s += row[i] * row[j];
            }
            g[i][j] = s;
        }
    }
    g
}

/// Aᵀ r with r = b − A x_fixed, for the faces of one problem: it depends only on which tendons a face holds
/// at the ceiling (its hi-set), so it is summed once per hi-set the search meets and reused by every face
/// that shares it, in the same order as a face alone would sum it (so the same bits).
///
/// A face's tendons at 0 subtract a[row][i]·0 = ±0 from r, which changes at most the sign of a zero entry of
/// r, and Σ a·r (from +0) does not see that sign: leaving them out changes no bit. That holds only where A is
/// finite (∞·0 is NaN); otherwise every face sums its own, as written.
struct FaceRhs {
    /// Whether every entry of A is finite.
    finite: bool,
    /// Per hi-set (bit i: tendon i at the ceiling), 1 + the slot of its sums in `sums`, or 0 if not summed.
    slot_of: [u8; 1 << MAX_TENDONS],
    /// Aᵀ r of the hi-sets summed so far, in the order the search met them.
    sums: [[f64; MAX_TENDONS]; FACE_RHS_SLOTS],
    len: usize,
}

/// Hi-sets kept per problem: more than a search of six tendons meets before its answer with two bounds
/// fixed (1 + 6 + 15 = 22); a further one is summed for its face alone.
const FACE_RHS_SLOTS: usize = 32;

impl FaceRhs {
    /// The sums of one problem, starting from those of its unconstrained face (`free_sums`: Aᵀ b), which
    /// every face without a tendon at the ceiling shares.
    fn new(a: &[[f64; MAX_TENDONS]; MAX_DOF], m: usize, k: usize, free_sums: [f64; MAX_TENDONS]) -> Self {
        let mut sums = [[0.0; MAX_TENDONS]; FACE_RHS_SLOTS];
        sums[0] = free_sums;
        let mut slot_of = [0; 1 << MAX_TENDONS];
        slot_of[0] = 1;
        Self {
            finite: a[..m].iter().all(|row| row[..k].iter().all(|v| v.is_finite())),
            slot_of,
            sums,
            len: 1,
        }
    }

    /// (Aᵀ r)ᵢ for every tendon i < k, for the face `state` (0 free, 1 at 0, 2 at `hi`).
    fn get(
        &mut self,
        a: &[[f64; MAX_TENDONS]; MAX_DOF],
        b: &[f64; MAX_DOF],
        m: usize,
        k: usize,
        hi: f64,
        state: &[u8; MAX_TENDONS],
    ) -> [f64; MAX_TENDONS] {
        if !self.finite {
            return Self::sum(a, b, m, k, hi, |i| state[i] != 0, state);
        }
        let key = (0..k)
            .filter(|&i| state[i] == 2)
            .fold(0usize, |key, i| key | 1 << i);
        if let Some(slot) = self.slot_of[key].checked_sub(1) {
            return self.sums[slot as usize];
        }
        let sums = Self::sum(a, b, m, k, hi, |i| state[i] == 2, state);
        if self.len < FACE_RHS_SLOTS {
            self.sums[self.len] = sums;
            self.len += 1;
            self.slot_of[key] = self.len as u8;
        }
        sums
    }

    /// Aᵀ (b − Σ a_i x_i) over the tendons i that `subtracted` names, x_i = `hi` at state 2 and 0 otherwise,
    /// rows and tendons ascending (as a face alone sums it).
    fn sum(
        a: &[[f64; MAX_TENDONS]; MAX_DOF],
        b: &[f64; MAX_DOF],
        m: usize,
        k: usize,
        hi: f64,
        subtracted: impl Fn(usize) -> bool,
        state: &[u8; MAX_TENDONS],
    ) -> [f64; MAX_TENDONS] {
        let mut r = [0.0; MAX_DOF];
        for row in 0..m {
            r[row] = b[row];
            for i in 0..k {
                if subtracted(i) {
                    let x = if state[i] == 2 { hi } else { 0.0 };
                    r[row] -= a[row][i] * x;
                }
            }
        }
        let mut out = [0.0; MAX_TENDONS];
        for (i, out) in out.iter_mut().enumerate().take(k) {
            let mut s = 0.0;
            for row in 0..m {
                s += a[row][i] * r[row];
            }
            *out = s;
        }
        out
    }
}

/// Least squares in the free variables (state 0) with the others fixed at 0 (state 1) or `hi` (state 2),
/// by the normal equations (the few columns of a tendon matrix are well enough conditioned for it), with
/// `lambda2` added to their diagonal (the damping of [`bounded_damped_least_squares`]). `at_r` gives Aᵀ r
/// with r = b − A_fixed x_fixed (from [`FaceRhs`], shared by the faces of one problem); it is not called for
/// a face without free tendons.
fn solve_face(
    k: usize,
    hi: f64,
    lambda2: f64,
    gram: &Gram,
    state: &[u8; MAX_TENDONS],
    at_r: impl FnOnce() -> [f64; MAX_TENDONS],
) -> Option<[f64; MAX_TENDONS]> {
    let mut x = [0.0; MAX_TENDONS];
    let mut free = [0usize; MAX_TENDONS];
    let mut nf = 0;
    for i in 0..k {
        match state[i] {
            0 => {
                free[nf] = i;
                nf += 1;
            }
            2 => x[i] = hi,
            _ => {}
        }
    }
    if nf == 0 {
        return Some(x);
    }
    // The normal equations of the free tendons, (A_fᵀ A_f + λ² I) x_f = A_fᵀ r with r = b − A_fixed x_fixed,
    // read off AᵀA: the solve reads entries (p, q) with p ≥ q, and `free` ascends, so only AᵀA's lower triangle.
    let normal = |p: usize, q: usize| {
        let s = gram[free[p]][free[q]];
        if p == q {
            s + lambda2
        } else {
            s
        }
    };
    let at_r = at_r();
    let mut rhs = [0.0; MAX_TENDONS];
    for p in 0..nf {
        rhs[p] = at_r[free[p]];
    }
    if !crate::rod::spd_solve(nf, normal, &mut rhs[..nf]) {
        return None;
    }
    for p in 0..nf {
        x[free[p]] = rhs[p];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mat(rows: &[&[f64]]) -> [[f64; MAX_TENDONS]; MAX_DOF] {
        let mut a = [[0.0; MAX_TENDONS]; MAX_DOF];
        for (r, row) in rows.iter().enumerate() {
            a[r][..row.len()].copy_from_slice(row);
        }
        a
    }

    #[test] // An interior solution of a square system is returned exactly, unsaturated.
    fn interior_solution_exact() {
        let a = mat(&[&[2.0, 0.0], &[1.0, 1.0]]);
        let mut b = [0.0; MAX_DOF];
        b[0] = 2.0;
        b[1] = 3.0; // x = (1, 2)
        let f = bounded_least_squares(&a, &b, 2, 2, 10.0);
        assert!(!f.saturated);
        assert!((f.tensions[0] - 1.0).abs() < 1e-14 && (f.tensions[1] - 2.0).abs() < 1e-14);
        assert!(f.residual < 1e-14);
    }

    #[test] // A solution that needs a push is clipped to 0 (tendons cannot push) and reported saturated;
            // the result is the exact constrained optimum (checked against a fine grid search).
    fn negative_tension_saturates() {
        let a = mat(&[&[1.0, 0.5], &[0.2, 1.0]]);
        let mut b = [0.0; MAX_DOF];
        b[0] = -1.0;
        b[1] = 2.0;
        let f = bounded_least_squares(&a, &b, 2, 2, 5.0);
        assert!(f.saturated);
        assert!(f.tensions[..2].iter().all(|t| *t >= 0.0));
        let mut best = f64::INFINITY;
        for i in 0..=500 {
            for j in 0..=500 {
                let x = [i as f64 * 0.01, j as f64 * 0.01];
                let r0 = a[0][0] * x[0] + a[0][1] * x[1] - b[0];
                let r1 = a[1][0] * x[0] + a[1][1] * x[1] - b[1];
                best = best.min((r0 * r0 + r1 * r1).sqrt());
            }
        }
        assert!(f.residual <= best + 1e-12, "{} vs grid {}", f.residual, best);
    }

    #[test] // The ceiling binds: a demand above T_max is clipped to it.
    fn ceiling_saturates() {
        let a = mat(&[&[1.0]]);
        let mut b = [0.0; MAX_DOF];
        b[0] = 7.0;
        let f = bounded_least_squares(&a, &b, 1, 1, 5.0);
        assert!(f.saturated);
        assert_eq!(f.tensions[0], 5.0);
    }

    #[test] // A square, well-posed system: the damped solution is the Tikhonov one, x = (AᵀA + λ²I)⁻¹ Aᵀb; for
            // A = diag(2, 1), λ² = ε · 4 and x_i = a_i b_i / (a_i² + λ²), exactly.
    fn damping_of_a_square_system_is_tikhonov() {
        let a = mat(&[&[2.0, 0.0], &[0.0, 1.0]]);
        let mut b = [0.0; MAX_DOF];
        b[0] = 2.0;
        b[1] = 3.0;
        let eps = 1e-3;
        let f = bounded_damped_least_squares(&a, &b, 2, 2, 10.0, eps);
        let l2 = eps * 4.0;
        assert!(!f.saturated);
        assert!(
            (f.tensions[0] - 4.0 / (4.0 + l2)).abs() < 1e-14,
            "{:?}",
            f.tensions
        );
        assert!(
            (f.tensions[1] - 3.0 / (1.0 + l2)).abs() < 1e-14,
            "{:?}",
            f.tensions
        );
    }

    #[test] // An antagonistic pair on one row (columns +1 and −1): every x with x₀ − x₁ = 1 is exact, so the plain
            // solve has no unique answer. Damped, the least-tension one is chosen: x₁ = 0, x₀ = 1 / (1 + λ²), and
            // the pair is never loaded together, whatever the ceiling.
    fn damping_removes_co_contraction() {
        let a = mat(&[&[1.0, -1.0]]);
        let mut b = [0.0; MAX_DOF];
        b[0] = 1.0;
        for hi in [2.0, 20.0, 200.0] {
            let eps = 1e-3;
            let f = bounded_damped_least_squares(&a, &b, 1, 2, hi, eps);
            assert_eq!(f.tensions[1], 0.0, "hi {hi}: {:?}", f.tensions);
            assert!(
                (f.tensions[0] - 1.0 / (1.0 + eps)).abs() < 1e-14,
                "hi {hi}: {:?}",
                f.tensions
            );
            assert!((f.residual - eps / (1.0 + eps)).abs() < 1e-14);
            // The same optimum by brute force over the face x₁ = 0 and the interior line x₀ − x₁ = 1.
            let cost = |x0: f64, x1: f64| (x0 - x1 - 1.0).powi(2) + eps * (x0 * x0 + x1 * x1);
            let mut best = f64::INFINITY;
            for i in 0..=2000 {
                for j in 0..=200 {
                    best = best.min(cost(i as f64 * 1e-3, j as f64 * 1e-3));
                }
            }
            assert!(cost(f.tensions[0], f.tensions[1]) <= best + 1e-12);
        }
    }

    #[test] // The face order of the damped search: every face with a bound fixed once, fewest bounds first, then
            // by face number (the order of scanning all 3^k faces once per count).
    fn faces_come_by_fixed_count_then_number() {
        for k in 0..=MAX_TENDONS {
            let faces = faces_by_fixed_count(k);
            let mut want = Vec::new();
            for fixed in 1..=k {
                for code in 0..3usize.pow(k as u32) {
                    let state = face_state(code, k);
                    if state.iter().filter(|s| **s != 0).count() == fixed {
                        want.push(state);
                    }
                }
            }
            assert_eq!(faces, &want[..], "k = {k}");
            assert_eq!(faces.len(), 3usize.pow(k as u32) - 1);
        }
    }

    #[test] // The damped solve's early-exit face search finds the optimum that comparing all 3^k faces finds, on
            // random problems with 1–5 tendons and 1–6 rows (many with bounds active), to 1e-12.
    fn damped_face_search_equals_full_enumeration() {
        let mut seed = 0x9e3779b97f4a7c15u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut active = 0;
        for _ in 0..400 {
            let k = 1 + ((next() + 1.0) * 2.5) as usize % 5;
            let m = 1 + ((next() + 1.0) * 3.0) as usize % 6;
            let mut a = [[0.0; MAX_TENDONS]; MAX_DOF];
            let mut b = [0.0; MAX_DOF];
            for r in 0..m {
                for i in 0..k {
                    a[r][i] = next();
                }
                b[r] = 3.0 * next();
            }
            let hi = 1.0 + (next() + 1.0);
            let eps = 1e-3;
            let f = bounded_damped_least_squares(&a, &b, m, k, hi, eps);
            let lambda2 = eps
                * (0..k)
                    .map(|i| (0..m).map(|r| a[r][i] * a[r][i]).sum::<f64>())
                    .fold(0.0, f64::max);
            let cost = |x: &[f64; MAX_TENDONS]| {
                let mut c = lambda2 * x[..k].iter().map(|v| v * v).sum::<f64>();
                for r in 0..m {
                    c += ((0..k).map(|i| a[r][i] * x[i]).sum::<f64>() - b[r]).powi(2);
                }
                c
            };
            let mut best = f64::INFINITY;
            for code in 0..3usize.pow(k as u32) {
                let state = face_state(code, k);
                let gram = gram_matrix(&a, m, k);
                let at_r = || FaceRhs::sum(&a, &b, m, k, hi, |i| state[i] != 0, &state);
                if let Some(x) = solve_face(k, hi, lambda2, &gram, &state, at_r) {
                    if x[..k].iter().all(|v| *v >= 0.0 && *v <= hi) {
                        best = best.min(cost(&x));
                    }
                }
            }
            assert!(f.tensions[..k].iter().all(|v| *v >= 0.0 && *v <= hi));
            assert!(
                (cost(&f.tensions) - best).abs() <= 1e-12 * best.max(1.0),
                "k {k} m {m}: {} vs {best}",
                cost(&f.tensions)
            );
            active += f.saturated as usize;
        }
        assert!(active > 100, "only {active} of 400 problems had an active bound");
    }

    /// A face solved as written before [`FaceRhs`]: r = b − A_fixed x_fixed with every fixed tendon subtracted,
    /// then A_fᵀ r, for each face on its own.
    fn solve_face_alone(
        a: &[[f64; MAX_TENDONS]; MAX_DOF],
        b: &[f64; MAX_DOF],
        m: usize,
        k: usize,
        hi: f64,
        lambda2: f64,
        state: &[u8; MAX_TENDONS],
    ) -> Option<[f64; MAX_TENDONS]> {
        let gram = gram_matrix(a, m, k);
        let mut x = [0.0; MAX_TENDONS];
        let free: Vec<usize> = (0..k).filter(|&i| state[i] == 0).collect();
        (0..k).filter(|&i| state[i] == 2).for_each(|i| x[i] = hi);
        if free.is_empty() {
            return Some(x);
        }
        let mut r = [0.0; MAX_DOF];
        for row in 0..m {
            r[row] = b[row];
            for i in 0..k {
                if state[i] != 0 {
                    r[row] -= a[row][i] * x[i];
                }
            }
        }
        let mut rhs: Vec<f64> = free
            .iter()
            .map(|&f| (0..m).fold(0.0, |s, row| s + a[row][f] * r[row]))
            .collect();
        let normal = |p: usize, q: usize| gram[free[p]][free[q]] + if p == q { lambda2 } else { 0.0 };
        if !crate::rod::spd_solve(free.len(), normal, &mut rhs) {
            return None;
        }
        free.iter().zip(&rhs).for_each(|(&f, &v)| x[f] = v);
        Some(x)
    }

    #[test] // Faces sharing one FaceRhs give the bits of each face solved alone, over every face of random
            // problems (zeros in A and b included, so that signed zeros arise), and for an A with ∞ or NaN.
    fn shared_face_sums_are_each_face_alone() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
            if u < 0.15 {
                0.0
            } else if u < 0.2 {
                -0.0
            } else {
                u * 4.0 - 2.0
            }
        };
        let bits = |x: Option<[f64; MAX_TENDONS]>| x.map(|x| x.map(f64::to_bits));
        for trial in 0..300 {
            let k = 1 + trial % 5;
            let m = 1 + (trial / 5) % 6;
            let mut a = [[0.0; MAX_TENDONS]; MAX_DOF];
            let mut b = [0.0; MAX_DOF];
            for r in 0..m {
                for i in 0..k {
                    a[r][i] = next();
                }
                b[r] = next();
            }
            if trial % 50 == 7 {
                a[0][0] = f64::INFINITY;
            }
            if trial % 50 == 8 {
                a[m - 1][k - 1] = f64::NAN;
            }
            let (hi, lambda2) = (1.5, if trial % 3 == 0 { 0.0 } else { 1e-3 });
            let gram = gram_matrix(&a, m, k);
            let free_sums = FaceRhs::sum(&a, &b, m, k, hi, |_| false, &[0; MAX_TENDONS]);
            let mut shared = FaceRhs::new(&a, m, k, free_sums);
            for code in 0..3usize.pow(k as u32) {
                let state = face_state(code, k);
                let got = solve_face(k, hi, lambda2, &gram, &state, || {
                    shared.get(&a, &b, m, k, hi, &state)
                });
                let want = solve_face_alone(&a, &b, m, k, hi, lambda2, &state);
                assert_eq!(bits(got), bits(want), "trial {trial}, face {code}");
            }
        }
    }
}
