//! Small dense `n × n` kernels on row-major slices: LU with partial pivoting, Cholesky, mat-vec.
//!
//! Made for the sizes of a rod (n ≤ 64, typically 4–12): no heap, no generic-matrix machinery, and
//! loops over row slices (`chunks_exact`, `split_at_mut`, zipped iterators) so that the compiler can
//! drop most bounds checks. Every function checks the slice lengths first and returns a
//! [`LinalgError`] instead of panicking.
//!
//! Layout: element `(i, j)` of an `n × n` matrix is `a[i * n + j]`.

use thiserror::Error;

/// A pivot is treated as zero when `|pivot| ≤ SINGULAR_RTOL · n · max|a_ij|` of the input matrix:
/// below that level the computed factor is dominated by rounding (LAPACK's `dgetrf` only flags exact
/// zeros; a relative threshold keeps near-singular Newton matrices from producing huge steps).
pub const SINGULAR_RTOL: f64 = f64::EPSILON;

/// Why a kernel refused its input or could not factorize it.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LinalgError {
    /// A slice does not have the length the dimension `n` asks for.
    #[error("dimension mismatch: {what} has length {got}, expected {expected}")]
    Dimension {
        /// Which argument is wrong.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length `n` (or `n²`) requires.
        expected: usize,
    },
    /// LU found no usable pivot in column `column` (the matrix is singular to working precision).
    #[error("matrix is singular: no usable pivot in column {column}")]
    Singular {
        /// Zero-based column where elimination broke down.
        column: usize,
    },
    /// Cholesky met a non-positive (or non-finite) diagonal at `index`: the matrix is not SPD.
    #[error("matrix is not symmetric positive definite: pivot {index} is {value}")]
    NotPositiveDefinite {
        /// Zero-based index of the failing pivot.
        index: usize,
        /// The value that should have been positive.
        value: f64,
    },
    /// The matrix contains NaN or ±inf.
    #[error("matrix contains a non-finite entry")]
    NonFinite,
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), LinalgError> {
    if got == expected {
        Ok(())
    } else {
        Err(LinalgError::Dimension { what, got, expected })
    }
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Calls `$core(args…, n)` with `n` as a literal for n ≤ 8, so that the `#[inline(always)]` core is
/// compiled once per small size with constant trip counts (unrolled loops, no bounds checks), and
/// with the runtime `n` otherwise.
macro_rules! small_n {
    ($n:expr, $core:ident($($arg:expr),*)) => {
        match $n {
            1 => $core($($arg,)* 1),
            2 => $core($($arg,)* 2),
            3 => $core($($arg,)* 3),
            4 => $core($($arg,)* 4),
            5 => $core($($arg,)* 5),
            6 => $core($($arg,)* 6),
            7 => $core($($arg,)* 7),
            8 => $core($($arg,)* 8),
            n => $core($($arg,)* n),
        }
    };
}

/// `y = A x` for an `n × n` row-major `A`.
pub fn mat_vec(a: &[f64], n: usize, x: &[f64], y: &mut [f64]) -> Result<(), LinalgError> {
    check_len("matrix", a.len(), n * n)?;
    check_len("x", x.len(), n)?;
    check_len("y", y.len(), n)?;
    small_n!(n, mat_vec_core(a, x, y));
    Ok(())
}

#[inline(always)]
fn mat_vec_core(a: &[f64], x: &[f64], y: &mut [f64], n: usize) {
    if n == 0 {
        return;
    }
    let (a, x, y) = (&a[..n * n], &x[..n], &mut y[..n]);
    for (yi, row) in y.iter_mut().zip(a.chunks_exact(n)) {
        *yi = dot(row, x);
    }
}

/// `y += alpha · A x` for an `n × n` row-major `A`.
pub fn mat_vec_add(alpha: f64, a: &[f64], n: usize, x: &[f64], y: &mut [f64]) -> Result<(), LinalgError> {
    check_len("matrix", a.len(), n * n)?;
    check_len("x", x.len(), n)?;
    check_len("y", y.len(), n)?;
    if n == 0 {
        return Ok(());
    }
    for (yi, row) in y.iter_mut().zip(a.chunks_exact(n)) {
        *yi += alpha * dot(row, x);
    }
    Ok(())
}

/// Factorizes `A = P L U` in place (Doolittle, partial pivoting by rows).
///
/// On success `a` holds `U` on and above the diagonal and the unit-lower `L` (without its ones) below;
/// `pivots[k]` is the row swapped with row `k` at step `k` (LAPACK's `ipiv`, zero-based). A pivot at or
/// below [`SINGULAR_RTOL`]` · n · max|a_ij|` gives [`LinalgError::Singular`]; `a` is then partly
/// overwritten.
pub fn lu_factor(a: &mut [f64], n: usize, pivots: &mut [usize]) -> Result<(), LinalgError> {
    let tiny = singular_threshold(a, n, pivots)?;
    small_n!(n, lu_factor_core(a, pivots, tiny))
}

/// [`lu_factor`], and the leading block of its factors that [`lu_solve_block`] can use: `leading` if rows
/// `0..leading` of `U` are zero in columns `leading..n` (as they are for a block lower triangular matrix
/// `[[A₁₁, 0], [A₂₁, A₂₂]]` whose pivots stay in their blocks), else 0. The claim is checked on the
/// factors, never trusted.
pub fn lu_factor_block(
    a: &mut [f64],
    n: usize,
    leading: usize,
    pivots: &mut [usize],
) -> Result<usize, LinalgError> {
    lu_factor(a, n, pivots)?;
    Ok(if leading < n && upper_block_is_zero(a, n, leading) {
        leading
    } else {
        0
    })
}

/// Checks the lengths and the finiteness of `a`; returns the singularity threshold
/// [`SINGULAR_RTOL`]` · n · max|a_ij|`.
fn singular_threshold(a: &[f64], n: usize, pivots: &[usize]) -> Result<f64, LinalgError> {
    check_len("matrix", a.len(), n * n)?;
    check_len("pivots", pivots.len(), n)?;
    // max|a_ij| is exact in any order: one straight loop (it vectorizes), the finiteness read off it after.
    let mut scale = 0.0_f64;
    let mut finite = true;
    for &x in a.iter() {
        finite &= x.is_finite();
        scale = scale.max(x.abs());
    }
    if !finite {
        return Err(LinalgError::NonFinite);
    }
    Ok(SINGULAR_RTOL * n as f64 * scale)
}

/// Whether rows `0..leading` of the `n × n` matrix `a` are zero in columns `leading..n`.
fn upper_block_is_zero(a: &[f64], n: usize, leading: usize) -> bool {
    a.chunks_exact(n)
        .take(leading)
        .all(|row| row[leading..].iter().all(|&x| x == 0.0))
}

#[inline(always)]
fn lu_factor_core(a: &mut [f64], pivots: &mut [usize], tiny: f64, n: usize) -> Result<(), LinalgError> {
    let (a, pivots) = (&mut a[..n * n], &mut pivots[..n]);
    for k in 0..n {
        // Pivot search down column k.
        let mut p = k;
        let mut best = a[k * n + k].abs();
        for i in k + 1..n {
            let v = a[i * n + k].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if best <= tiny || best == 0.0 {
            return Err(LinalgError::Singular { column: k });
        }
        pivots[k] = p;
        if p != k {
            let (upper, lower) = a.split_at_mut(p * n);
            upper[k * n..(k + 1) * n].swap_with_slice(&mut lower[..n]);
        }
        let (top, bottom) = a.split_at_mut((k + 1) * n);
        let row_k = &top[k * n..];
        let inv_pivot = 1.0 / row_k[k];
        let row_k_tail = &row_k[k + 1..];
        for row in bottom.chunks_exact_mut(n) {
            let l = row[k] * inv_pivot;
            row[k] = l;
            if l != 0.0 {
                for (x, &u) in row[k + 1..].iter_mut().zip(row_k_tail) {
                    *x -= l * u;
                }
            }
        }
    }
    Ok(())
}

/// Solves `A x = b` in place (`b` becomes `x`) with the factors from [`lu_factor`].
pub fn lu_solve(lu: &[f64], n: usize, pivots: &[usize], b: &mut [f64]) -> Result<(), LinalgError> {
    permute(lu, n, pivots, b)?;
    small_n!(n, lu_solve_core(lu, b, 0));
    Ok(())
}

/// [`lu_solve`] with the factors of [`lu_factor_block`] and the leading block it returned: the back
/// substitution of the leading rows skips the zero block, so they do not wait for the rows below (the same
/// results as [`lu_solve`], up to the sign of exact zeros).
pub fn lu_solve_block(
    lu: &[f64],
    n: usize,
    leading: usize,
    pivots: &[usize],
    b: &mut [f64],
) -> Result<(), LinalgError> {
    if leading != 0 && leading >= n {
        return Err(LinalgError::Dimension {
            what: "leading block",
            got: leading,
            expected: n,
        });
    }
    permute(lu, n, pivots, b)?;
    small_n!(n, lu_solve_core(lu, b, leading));
    Ok(())
}

/// Checks the lengths and applies the row swaps of `pivots` to `b`.
fn permute(lu: &[f64], n: usize, pivots: &[usize], b: &mut [f64]) -> Result<(), LinalgError> {
    check_len("matrix", lu.len(), n * n)?;
    check_len("pivots", pivots.len(), n)?;
    check_len("b", b.len(), n)?;
    for (k, &p) in pivots.iter().enumerate() {
        if p >= n {
            return Err(LinalgError::Dimension {
                what: "pivot index",
                got: p,
                expected: n,
            });
        }
        b.swap(k, p);
    }
    Ok(())
}

#[inline(always)]
fn lu_solve_core(lu: &[f64], b: &mut [f64], leading: usize, n: usize) {
    if n == 0 {
        return;
    }
    let (lu, b) = (&lu[..n * n], &mut b[..n]);
    // Forward substitution with the unit-lower L.
    for (i, row) in lu.chunks_exact(n).enumerate() {
        let (done, rest) = b.split_at_mut(i);
        rest[0] -= dot(&row[..i], done);
    }
    // Back substitution with U; a row of the leading block is zero beyond it.
    for (i, row) in lu.chunks_exact(n).enumerate().rev() {
        let end = if i < leading { leading } else { n };
        let (head, tail) = b.split_at_mut(i + 1);
        let s = head[i] - dot(&row[i + 1..end], &tail[..end - i - 1]);
        head[i] = s / row[i];
    }
}

/// Factorizes a symmetric positive definite `A = L Lᵀ` in place.
///
/// Reads only the lower triangle (diagonal included) and overwrites it with `L`; the strict upper
/// triangle is neither read nor written. A diagonal that comes out non-positive or non-finite gives
/// [`LinalgError::NotPositiveDefinite`].
pub fn cholesky_factor(a: &mut [f64], n: usize) -> Result<(), LinalgError> {
    check_len("matrix", a.len(), n * n)?;
    small_n!(n, cholesky_factor_core(a))
}

#[inline(always)]
fn cholesky_factor_core(a: &mut [f64], n: usize) -> Result<(), LinalgError> {
    let a = &mut a[..n * n];
    for j in 0..n {
        let (_, from_j) = a.split_at_mut(j * n);
        let (row_j, after) = from_j.split_at_mut(n);
        let diag = row_j[j] - dot(&row_j[..j], &row_j[..j]);
        if !(diag > 0.0 && diag.is_finite()) {
            return Err(LinalgError::NotPositiveDefinite {
                index: j,
                value: diag,
            });
        }
        let l_jj = diag.sqrt();
        row_j[j] = l_jj;
        let inv = 1.0 / l_jj;
        let row_j = &row_j[..j];
        // A non-finite entry here reaches the diagonal of its row later, which then fails the test above.
        for row_i in after.chunks_exact_mut(n) {
            row_i[j] = (row_i[j] - dot(&row_i[..j], row_j)) * inv;
        }
    }
    Ok(())
}

/// Solves `A x = b` in place (`b` becomes `x`) with the factor `L` from [`cholesky_factor`].
pub fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) -> Result<(), LinalgError> {
    check_len("matrix", l.len(), n * n)?;
    check_len("b", b.len(), n)?;
    small_n!(n, cholesky_solve_core(l, b));
    Ok(())
}

#[inline(always)]
fn cholesky_solve_core(l: &[f64], b: &mut [f64], n: usize) {
    if n == 0 {
        return;
    }
    let (l, b) = (&l[..n * n], &mut b[..n]);
    // L y = b.
    for (i, row) in l.chunks_exact(n).enumerate() {
        let (done, rest) = b.split_at_mut(i);
        rest[0] = (rest[0] - dot(&row[..i], done)) / row[i];
    }
    // Lᵀ x = y, column-oriented so that rows of L are read contiguously.
    for (i, row) in l.chunks_exact(n).enumerate().rev() {
        let xi = b[i] / row[i];
        b[i] = xi;
        for (bk, &lik) in b[..i].iter_mut().zip(&row[..i]) {
            *bk -= lik * xi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// Deterministic pseudo-random numbers in [-1, 1) (SplitMix64), so the tests need no RNG crate.
    struct SplitMix(u64);
    impl SplitMix {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    fn random_matrix(rng: &mut SplitMix, n: usize) -> Vec<f64> {
        (0..n * n).map(|_| rng.next()).collect()
    }

    /// A Aᵀ + n I: SPD with condition number of order 10.
    fn random_spd(rng: &mut SplitMix, n: usize) -> Vec<f64> {
        let a = DMatrix::from_row_slice(n, n, &random_matrix(rng, n));
        let s = &a * a.transpose() + DMatrix::identity(n, n) * n as f64;
        s.transpose().as_slice().to_vec() // column-major of Sᵀ = row-major of S
    }

    fn rel_err(got: &[f64], want: &[f64]) -> f64 {
        let num: f64 = got.iter().zip(want).map(|(g, w)| (g - w).powi(2)).sum();
        let den: f64 = want.iter().map(|w| w * w).sum();
        (num / den).sqrt()
    }

    // Guards: LU solve matches nalgebra's LU on random general matrices, n = 1..=64.
    // Tolerance 1e-12 relative: both are backward stable and these matrices have cond ≲ 1e3.
    #[test]
    fn lu_matches_nalgebra_on_random_matrices() {
        let mut rng = SplitMix(7);
        for n in [1, 2, 3, 4, 5, 8, 13, 32, 64] {
            let a = random_matrix(&mut rng, n);
            let b: Vec<f64> = (0..n).map(|_| rng.next()).collect();
            let am = DMatrix::from_row_slice(n, n, &a);
            let want = am
                .clone()
                .lu()
                .solve(&nalgebra::DVector::from_column_slice(&b))
                .unwrap();
            let cond = {
                let sv = am.singular_values();
                sv.max() / sv.min()
            };
            let mut lu = a.clone();
            let mut piv = vec![0; n];
            lu_factor(&mut lu, n, &mut piv).unwrap();
            let mut x = b.clone();
            lu_solve(&lu, n, &piv, &mut x).unwrap();
            let e = rel_err(&x, want.as_slice());
            assert!(
                e <= 1e-15 * cond.max(1e3),
                "n = {n}: relative error {e:e}, cond {cond:e}"
            );
            // And the residual of our solution is at rounding level.
            let mut ax = vec![0.0; n];
            mat_vec(&a, n, &x, &mut ax).unwrap();
            assert!(rel_err(&ax, &b) <= 1e-12, "n = {n}: residual");
        }
    }

    // Guards: Cholesky solve matches nalgebra's Cholesky on random SPD matrices (1e-12 relative).
    #[test]
    fn cholesky_matches_nalgebra_on_random_spd() {
        let mut rng = SplitMix(11);
        for n in [1, 2, 4, 6, 12, 33, 64] {
            let a = random_spd(&mut rng, n);
            let b: Vec<f64> = (0..n).map(|_| rng.next()).collect();
            let want = DMatrix::from_row_slice(n, n, &a)
                .cholesky()
                .unwrap()
                .solve(&nalgebra::DVector::from_column_slice(&b));
            let mut l = a.clone();
            cholesky_factor(&mut l, n).unwrap();
            let mut x = b.clone();
            cholesky_solve(&l, n, &mut x).unwrap();
            assert!(rel_err(&x, want.as_slice()) <= 1e-12, "n = {n}");
        }
    }

    // Guards: the 2×2 hand case [[4, 2], [2, 3]] = L Lᵀ with L = [[2, 0], [1, √2]] (exact to 1 ulp-ish).
    #[test]
    fn cholesky_hand_case() {
        let mut a = [4.0, 2.0, 2.0, 3.0];
        cholesky_factor(&mut a, 2).unwrap();
        assert_eq!(a[0], 2.0);
        assert_eq!(a[2], 1.0);
        assert!((a[3] - 2f64.sqrt()).abs() <= 1e-15);
        assert_eq!(a[1], 2.0, "strict upper triangle untouched");
    }

    // Guards: singular and rank-deficient matrices are reported, not solved into inf/NaN.
    #[test]
    fn lu_reports_singular() {
        let mut z = [0.0; 9];
        let mut piv = [0; 3];
        assert_eq!(
            lu_factor(&mut z, 3, &mut piv),
            Err(LinalgError::Singular { column: 0 })
        );
        // Row 3 = row 1 + row 2.
        let mut a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 5.0, 7.0, 9.0];
        assert!(matches!(
            lu_factor(&mut a, 3, &mut piv),
            Err(LinalgError::Singular { .. })
        ));
        let mut nan = [1.0, f64::NAN, 0.0, 1.0];
        assert_eq!(lu_factor(&mut nan, 2, &mut piv[..2]), Err(LinalgError::NonFinite));
    }

    // Guards: an indefinite, semidefinite or NaN-carrying matrix is rejected with the failing pivot.
    #[test]
    fn cholesky_reports_not_spd() {
        let mut a = [1.0, 2.0, 2.0, 1.0]; // eigenvalues 3, -1
        assert!(matches!(
            cholesky_factor(&mut a, 2),
            Err(LinalgError::NotPositiveDefinite { index: 1, .. })
        ));
        let mut z = [0.0; 4];
        assert!(matches!(
            cholesky_factor(&mut z, 2),
            Err(LinalgError::NotPositiveDefinite { index: 0, .. })
        ));
        // A NaN below the diagonal propagates to the next pivot, which is then rejected.
        let mut nan = [4.0, 0.0, f64::NAN, 3.0];
        assert!(matches!(
            cholesky_factor(&mut nan, 2),
            Err(LinalgError::NotPositiveDefinite { index: 1, value }) if value.is_nan()
        ));
    }

    // Guards: wrong slice lengths give a Dimension error naming the argument, not a panic.
    #[test]
    fn dimension_mismatch_is_an_error() {
        let a = [1.0; 4];
        let mut y = [0.0; 3];
        assert_eq!(
            mat_vec(&a, 2, &[1.0, 1.0], &mut y),
            Err(LinalgError::Dimension {
                what: "y",
                got: 3,
                expected: 2
            })
        );
        let mut b = [1.0; 2];
        assert!(lu_solve(&a, 2, &[5, 0], &mut b).is_err());
    }

    // Guards: mat_vec_add on a hand case: y = [1, 1] + 2·[[1, 2], [3, 4]]·[1, -1] = [-1, -1].
    #[test]
    fn mat_vec_add_hand_case() {
        let mut y = [1.0, 1.0];
        mat_vec_add(2.0, &[1.0, 2.0, 3.0, 4.0], 2, &[1.0, -1.0], &mut y).unwrap();
        assert_eq!(y, [-1.0, -1.0]);
    }

    /// A random `n × n` block lower triangular matrix with a `leading × leading` first block (zero above it
    /// to the right); `dominant` puts 4 on the diagonal, so that the pivots stay in their blocks.
    fn block_lower(rng: &mut SplitMix, n: usize, leading: usize, dominant: bool) -> Vec<f64> {
        let mut a = random_matrix(rng, n);
        for i in 0..leading {
            a[i * n + leading..(i + 1) * n].fill(0.0);
        }
        if dominant {
            for i in 0..n {
                a[i * n + i] += 4.0;
            }
        }
        a
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    // Guards: the block LU of a block lower triangular matrix keeps its leading block, and its factors,
    // pivots and solutions are the dense LU's bit for bit.
    #[test]
    fn block_lu_is_the_dense_lu() {
        let mut rng = SplitMix(11);
        for (n, leading) in [(2, 1), (5, 2), (8, 4), (8, 3), (12, 4), (12, 8)] {
            for _ in 0..50 {
                let a = block_lower(&mut rng, n, leading, true);
                let b: Vec<f64> = (0..n).map(|_| rng.next()).collect();
                let (mut dense, mut block) = (a.clone(), a.clone());
                let (mut pd, mut pb) = (vec![0; n], vec![0; n]);
                lu_factor(&mut dense, n, &mut pd).unwrap();
                let kept = lu_factor_block(&mut block, n, leading, &mut pb).unwrap();
                assert_eq!(kept, leading, "n = {n}, leading = {leading}");
                assert_eq!((bits(&dense), &pd), (bits(&block), &pb));
                let (mut xd, mut xb) = (b.clone(), b.clone());
                lu_solve(&dense, n, &pd, &mut xd).unwrap();
                lu_solve_block(&block, n, kept, &pb, &mut xb).unwrap();
                assert_eq!(bits(&xd), bits(&xb), "n = {n}, leading = {leading}");
            }
        }
    }

    // Guards: the leading block is a claim checked on the factors: a matrix with an entry above the block, or
    // whose first pivot comes from below it, factors as the dense one and keeps no block (0), and its solve
    // is still right.
    #[test]
    fn block_lu_refuses_a_false_claim() {
        let mut rng = SplitMix(5);
        let n = 6;
        let mut coupled = block_lower(&mut rng, n, 3, true);
        coupled[n - 1] = 0.5;
        // Row 5 (below the block) takes the first pivot: its row brings nonzeros above the block.
        let mut swapped = block_lower(&mut rng, n, 3, true);
        swapped[5 * n] = 40.0;
        for a in [coupled, swapped] {
            let b: Vec<f64> = (0..n).map(|_| rng.next()).collect();
            let mut lu = a.clone();
            let mut piv = vec![0; n];
            assert_eq!(lu_factor_block(&mut lu, n, 3, &mut piv).unwrap(), 0);
            let mut x = b.clone();
            lu_solve_block(&lu, n, 0, &piv, &mut x).unwrap();
            let mut ax = vec![0.0; n];
            mat_vec(&a, n, &x, &mut ax).unwrap();
            assert!(rel_err(&ax, &b) <= 1e-13, "residual");
        }
        // A leading block as large as the matrix is no block.
        let mut a = block_lower(&mut rng, 3, 1, true);
        let mut piv = vec![0; 3];
        assert_eq!(lu_factor_block(&mut a, 3, 3, &mut piv).unwrap(), 0);
        let mut b = [1.0; 3];
        assert!(matches!(
            lu_solve_block(&a, 3, 3, &piv, &mut b),
            Err(LinalgError::Dimension {
                what: "leading block",
                ..
            })
        ));
    }
}
