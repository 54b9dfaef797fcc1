//! The SPD solve on the top-left n × n block of a padded generalized matrix (the mass-matrix solve for q̈,
//! the controller's bending-row solve): nalgebra's fixed-size Cholesky when n ≤ 8 is known at compile time,
//! the [`crate::linalg`] slice kernel (row-major) for larger bases. No allocation either way.

use super::kinematics::with_dof;
use super::{DofMat, DofVec, MAX_DOF};
use crate::linalg;
use crate::math::{F64x2, Lane};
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

/// [`cholesky_solve_in_place`] of two systems at once (`a[i] x = b[i]`, each n × n): the same results bit for
/// bit, with the two factorizations and solves in the lanes of one SIMD register, so that their chains of
/// square roots and divisions overlap. Returns, per system, what [`cholesky_solve_in_place`] would.
pub fn cholesky_solve_pair(n: usize, a: [&DofMat; 2], b: [&mut DofVec; 2]) -> [bool; 2] {
    #[inline(always)]
    fn sized<const N: usize>(n: usize, a: [&DofMat; 2], b: [&mut DofVec; 2]) -> [bool; 2] {
        let [b0, b1] = b;
        if N == MAX_DOF {
            return [
                cholesky_solve_in_place(n, a[0], b0),
                cholesky_solve_in_place(n, a[1], b1),
            ];
        }
        let entry = |i: usize, j: usize| F64x2::new([a[0][(i, j)], a[1][(i, j)]]);
        let mut x: [F64x2; N] = std::array::from_fn(|i| F64x2::new([b0[i], b1[i]]));
        let factored = nalgebra_cholesky_solve::<N>(entry, &mut x);
        let mut ok = [true; 2];
        for (l, (b, ok)) in [b0, b1].into_iter().zip(&mut ok).enumerate() {
            for i in 0..N {
                b[i] = x[i].lane(l);
            }
            *ok = factored[l] && b.as_slice()[..N].iter().all(|v| v.is_finite());
        }
        ok
    }
    if n == 0 {
        return [true; 2];
    }
    with_dof!(n, sized(n, a, b))
}

/// nalgebra's `SMatrix::cholesky()` and `Cholesky::solve` of A x = b (A from `entry`, its lower triangle),
/// written over the two lanes with nalgebra's operations in nalgebra's order, so that each lane has the bits
/// of [`fixed_solve`]. `b` becomes x; returns, per lane, whether the factorization succeeded (every pivot
/// positive; otherwise that lane's x is meaningless).
#[inline(always)]
fn nalgebra_cholesky_solve<const N: usize>(
    entry: impl Fn(usize, usize) -> F64x2,
    b: &mut [F64x2; N],
) -> [bool; 2] {
    // Column-major, as nalgebra stores it: l[j][i] is entry (i, j).
    let mut l = [[F64x2::default(); N]; N];
    for (j, col) in l.iter_mut().enumerate() {
        for (i, v) in col.iter_mut().enumerate().skip(j) {
            *v = entry(i, j);
        }
    }
    let mut ok = [true; 2];
    // `Cholesky::new`: column j gets the axpy of every earlier column k with factor −L_jk, then its diagonal
    // is replaced by its square root (refused if zero, negative or NaN) and the rest divided by it.
    for j in 0..N {
        for k in 0..j {
            let factor = -l[k][j];
            let (done, rest) = l.split_at_mut(j);
            for (y, &x) in rest[0][j..].iter_mut().zip(&done[k][j..]) {
                *y = factor * x + *y;
            }
        }
        let diag = l[j][j];
        for (lane, ok) in ok.iter_mut().enumerate() {
            *ok &= diag.lane(lane) > 0.0;
        }
        let denom = diag.sqrt();
        l[j][j] = denom;
        for v in &mut l[j][j + 1..] {
            *v = *v / denom;
        }
    }
    // `solve_lower_triangular`: column-oriented forward substitution.
    for i in 0..N {
        let coeff = b[i] / l[i][i];
        b[i] = coeff;
        for (y, &x) in b[i + 1..].iter_mut().zip(&l[i][i + 1..]) {
            *y = -coeff * x + *y;
        }
    }
    // `ad_solve_lower_triangular`: back substitution with Lᵀ, each dot product summed from +0 in order (the
    // views are shorter than nalgebra's eight-way unrolling).
    for i in (0..N).rev() {
        let mut dot = F64x2::splat(0.0);
        for (&x, &y) in l[i][i + 1..].iter().zip(&b[i + 1..]) {
            dot += x * y;
        }
        b[i] = (b[i] - dot) / l[i][i];
    }
    ok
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

    #[test] // The paired solve is two `cholesky_solve_in_place` calls, bit for bit, on both paths and in either lane
            // (random SPD matrices of every size, with right-hand sides of mixed scales).
    fn paired_solve_is_two_solves() {
        let bits = |x: &DofVec| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        for n in 1..=MAX_DOF {
            for seed in 0..40u64 {
                let a = [spd(n, 100 * seed + n as u64), spd(n, 100 * seed + 50 + n as u64)];
                let b = [0, 1].map(|l| {
                    DofVec::from_fn(|i, _| {
                        if i < n {
                            ((i + 3 * l) as f64 + 0.5).sin() * 10f64.powi(i as i32 - 2)
                        } else {
                            0.0
                        }
                    })
                });
                let mut want = b;
                let solved = [0, 1].map(|l| cholesky_solve_in_place(n, &a[l], &mut want[l]));
                let [mut x0, mut x1] = b;
                let got = cholesky_solve_pair(n, [&a[0], &a[1]], [&mut x0, &mut x1]);
                assert_eq!(got, solved, "n = {n}");
                assert_eq!(
                    (bits(&x0), bits(&x1)),
                    (bits(&want[0]), bits(&want[1])),
                    "n = {n}, seed {seed}"
                );
            }
        }
    }

    #[test] // A system that is not SPD (negative pivot, zero matrix, NaN) fails its own lane only.
    fn paired_solve_refuses_per_system() {
        for n in [4, 12] {
            let good = spd(n, 9);
            let b = DofVec::from_element(1.0);
            let mut want = b;
            assert!(cholesky_solve_in_place(n, &good, &mut want));
            let mut negative = spd(n, 3);
            negative[(n - 1, n - 1)] = -1.0;
            let mut nan = spd(n, 3);
            nan[(0, 0)] = f64::NAN;
            for bad in [negative, DofMat::zeros(), nan] {
                let (mut x0, mut x1) = (b, b);
                assert_eq!(
                    cholesky_solve_pair(n, [&bad, &good], [&mut x0, &mut x1]),
                    [false, true]
                );
                assert_eq!(x1, want, "n = {n}");
                let (mut x0, mut x1) = (b, b);
                assert_eq!(
                    cholesky_solve_pair(n, [&good, &bad], [&mut x0, &mut x1]),
                    [true, false]
                );
                assert_eq!(x0, want, "n = {n}");
            }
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
