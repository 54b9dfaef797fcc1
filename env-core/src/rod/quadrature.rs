//! Gauss–Legendre quadrature on [0, 1] for any number of points.

/// Nodes (ascending) and weights (summing to 1) of the N-point Gauss–Legendre rule on [0, 1], by Newton's
/// method on P_N from Chebyshev-like initial guesses; nodes are symmetrized so that for odd N the middle one
/// is exactly 0.5.
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    assert!(n >= 1, "a quadrature needs at least one point");
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    let m = n.div_ceil(2);
    for i in 0..m {
        // Root i of P_n on [-1, 1], descending from near 1.
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (p, d) = legendre_and_derivative(n, z);
            dp = d;
            let dz = p / d;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        let (_, d) = legendre_and_derivative(n, z);
        dp = if d.is_finite() { d } else { dp };
        let weight = 2.0 / ((1.0 - z * z) * dp * dp);
        if n % 2 == 1 && i == m - 1 {
            z = 0.0;
        }
        // Map to [0, 1]: X = (1 + z)/2, weight/2.
        x[n - 1 - i] = 0.5 * (1.0 + z);
        x[i] = 0.5 * (1.0 - z);
        w[i] = 0.5 * weight;
        w[n - 1 - i] = 0.5 * weight;
    }
    (x, w)
}

/// P_n(z) and P_n′(z).
fn legendre_and_derivative(n: usize, z: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, z);
    for k in 1..n {
        let k = k as f64;
        let p2 = ((2.0 * k + 1.0) * z * p1 - k * p0) / (k + 1.0);
        p0 = p1;
        p1 = p2;
    }
    let p = if n == 0 { 1.0 } else { p1 };
    let d = n as f64 * (z * p - p0) / (z * z - 1.0);
    (p, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // SoRoSim's 11-point table (docs/model.md §2, 10 digits) and the exact middle node.
    fn eleven_points_match_table() {
        let (x, w) = gauss_legendre(11);
        let xs = [
            0.0108856709,
            0.0564687001,
            0.1349239972,
            0.2404519354,
            0.3652284220,
            0.5,
        ];
        let ws = [
            0.0278342836,
            0.0627901847,
            0.0931451055,
            0.1165968823,
            0.1314022723,
            0.1364625434,
        ];
        for i in 0..6 {
            assert!((x[i] - xs[i]).abs() < 1e-10, "x[{i}] = {}", x[i]);
            assert!((w[i] - ws[i]).abs() < 1e-10, "w[{i}] = {}", w[i]);
            assert!((x[10 - i] - (1.0 - xs[i])).abs() < 1e-10);
        }
        assert_eq!(x[5], 0.5);
    }

    #[test] // Weights sum to 1 and polynomials of degree ≤ 2N − 1 integrate exactly (1e-14), N = 1..=20.
    fn exact_for_polynomials() {
        for n in 1..=20 {
            let (x, w) = gauss_legendre(n);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-14, "n = {n}");
            for deg in 0..(2 * n) {
                let got: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(deg as i32)).sum();
                let want = 1.0 / (deg as f64 + 1.0);
                assert!(
                    (got - want).abs() < 1e-14,
                    "n = {n}, degree {deg}: {got} vs {want}"
                );
            }
            assert!(x.windows(2).all(|p| p[0] < p[1]), "nodes ascending, n = {n}");
        }
    }
}
