//! Allocation-free solves on the top-left n × n block of the padded matrices.

use super::{DofMat, DofVec};

/// Solves A x = b for symmetric positive definite A (top-left n × n of `a`) by Cholesky; `b` becomes x.
/// Returns false (and leaves `b` unspecified) if A is not positive definite or not finite.
pub fn cholesky_solve_in_place(n: usize, a: &DofMat, b: &mut DofVec) -> bool {
    let mut l = [[0.0f64; super::MAX_DOF]; super::MAX_DOF];
    for j in 0..n {
        let mut s = a[(j, j)];
        for k in 0..j {
            s -= l[j][k] * l[j][k];
        }
        if !(s > 0.0 && s.is_finite()) {
            return false;
        }
        let ljj = s.sqrt();
        l[j][j] = ljj;
        for i in (j + 1)..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / ljj;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * b[k];
        }
        b[i] = s / l[i][i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= l[k][i] * b[k];
        }
        b[i] = s / l[i][i];
    }
    true
}

/// Solves A x = b (top-left n × n of `a`) by LU with partial pivoting; `b` becomes x.
/// Returns false if A is singular to working precision.
pub fn lu_solve_in_place(n: usize, a: &DofMat, b: &mut DofVec) -> bool {
    let mut m = *a;
    for c in 0..n {
        let mut p = c;
        for r in (c + 1)..n {
            if m[(r, c)].abs() > m[(p, c)].abs() {
                p = r;
            }
        }
        if m[(p, c)] == 0.0 || !m[(p, c)].is_finite() {
            return false;
        }
        if p != c {
            m.swap_rows(p, c);
            b.swap_rows(p, c);
        }
        for r in (c + 1)..n {
            let f = m[(r, c)] / m[(c, c)];
            if f != 0.0 {
                for k in c..n {
                    m[(r, k)] -= f * m[(c, k)];
                }
                b[r] -= f * b[c];
            }
        }
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= m[(i, k)] * b[k];
        }
        b[i] = s / m[(i, i)];
    }
    true
}
