//! The SPD solve on the top-left n × n block of a padded generalized matrix (the mass-matrix solve for q̈,
//! the controller's bending-row solve): nalgebra's fixed-size Cholesky when n ≤ 8 is known at compile time,
//! the [`crate::linalg`] slice kernel (row-major) for larger bases. No allocation either way.

use super::kinematics::with_dof;
use super::{DofMat, DofVec, MAX_DOF};
use crate::linalg;
use nalgebra::{SMatrix, SVector};

/// Solves A x = b for symmetric positive definite A (top-left n × n of `a`; the lower triangle is read) by
/// Cholesky; `b` becomes x. Returns false, leaving `b` unspecified, if A is not positive definite (a zero,
/// negative or NaN pivot) or the solution is not finite.
pub fn cholesky_solve_in_place(n: usize, a: &DofMat, b: &mut DofVec) -> bool {
    spd_solve(n, |i, j| a[(i, j)], &mut b.as_mut_slice()[..n])
}

/// [`cholesky_solve_in_place`] for an A given by its entries: `entry(i, j)` is read once for each i ≥ j (the
/// lower triangle), `b` (length n) becomes x.
pub fn spd_solve(n: usize, entry: impl Fn(usize, usize) -> f64, b: &mut [f64]) -> bool {
    #[inline(always)]
    fn sized<const N: usize>(n: usize, entry: impl Fn(usize, usize) -> f64, b: &mut [f64]) -> bool {
        if N == MAX_DOF {
            slice_solve(n, entry, b)
        } else {
            fixed_solve::<N>(entry, b)
        }
    }
    if n == 0 {
        return true;
    }
    with_dof!(n, sized(n, entry, b))
}

/// nalgebra's fixed-size Cholesky, its matrix filled from `entry` (the lower triangle; nothing is copied out of
/// a padded matrix).
#[inline(always)]
fn fixed_solve<const N: usize>(entry: impl Fn(usize, usize) -> f64, b: &mut [f64]) -> bool {
    let m = SMatrix::<f64, N, N>::from_fn(|i, j| if i >= j { entry(i, j) } else { 0.0 });
    let Some(chol) = m.cholesky() else {
        return false;
    };
    let x: SVector<f64, N> = chol.solve(&SVector::from_column_slice(&b[..N]));
    b[..N].copy_from_slice(x.as_slice());
    x.iter().all(|v| v.is_finite())
}

/// The general path: the n × n block copied row-major onto the stack and solved by the slice kernel.
fn slice_solve(n: usize, entry: impl Fn(usize, usize) -> f64, b: &mut [f64]) -> bool {
    let mut l = [0.0; MAX_DOF * MAX_DOF];
    let l = &mut l[..n * n];
    for i in 0..n {
        for j in 0..=i {
            l[i * n + j] = entry(i, j);
        }
    }
    if linalg::cholesky_factor(l, n).is_err() || linalg::cholesky_solve(l, n, &mut b[..n]).is_err() {
        return false;
    }
    b[..n].iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A random SPD matrix (A Aᵀ + n I) of size n, padded.
    fn spd(n: usize, seed: u64) -> DofMat {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let a = DofMat::from_fn(|i, j| {
            if i < n && j < n {
                rng.random_range(-1.0..1.0)
            } else {
                0.0
            }
        });
        let mut m = a * a.transpose();
        for i in 0..n {
            m[(i, i)] += n as f64;
        }
        m
    }

    #[test] // Both paths (fixed-size n ≤ 8, slice kernel n = 9..16) solve A x = b to 1e-13 relative residual.
    fn solves_every_size() {
        for n in 1..=MAX_DOF {
            let a = spd(n, n as u64);
            let b = DofVec::from_fn(|i, _| if i < n { (i as f64 + 1.0).sin() } else { 0.0 });
            let mut x = b;
            assert!(cholesky_solve_in_place(n, &a, &mut x), "n = {n}");
            let r = a * x - b;
            assert!(
                r.amax() <= 1e-13 * b.amax() * a.amax(),
                "n = {n}: residual {}",
                r.amax()
            );
        }
    }

    #[test] // Not SPD (a negative or zero pivot, a NaN) is refused on both paths.
    fn refuses_non_spd() {
        for n in [4, 12] {
            let mut a = spd(n, 3);
            let mut b = DofVec::from_element(1.0);
            a[(n - 1, n - 1)] = -1.0;
            assert!(!cholesky_solve_in_place(n, &a, &mut b), "negative pivot, n = {n}");
            let mut z = spd(n, 3);
            z.fill(0.0);
            assert!(!cholesky_solve_in_place(n, &z, &mut b), "zero matrix, n = {n}");
            let mut nan = spd(n, 3);
            nan[(0, 0)] = f64::NAN;
            assert!(!cholesky_solve_in_place(n, &nan, &mut b), "NaN, n = {n}");
        }
    }
}
