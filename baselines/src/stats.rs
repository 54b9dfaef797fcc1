//! Mean and standard deviation of samples (the thesis' Figs. 9–10 error bars).

use serde::Serialize;

/// Per-coordinate statistics of an error signal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorStats {
    /// Mean (signed).
    pub mean: Vec<f64>,
    /// Population standard deviation.
    pub std: Vec<f64>,
    /// Largest absolute value.
    pub max_abs: Vec<f64>,
}

/// Statistics of `samples` (each a vector of `dims` values); zeros for no samples.
pub fn error_stats(samples: &[Vec<f64>], dims: usize) -> ErrorStats {
    let n = samples.len().max(1) as f64;
    let mut mean = vec![0.0; dims];
    let mut max_abs = vec![0.0f64; dims];
    for s in samples {
        for d in 0..dims {
            mean[d] += s[d] / n;
            max_abs[d] = max_abs[d].max(s[d].abs());
        }
    }
    let mut std = vec![0.0; dims];
    for s in samples {
        for d in 0..dims {
            std[d] += (s[d] - mean[d]).powi(2) / n;
        }
    }
    for v in &mut std {
        *v = v.sqrt();
    }
    ErrorStats { mean, std, max_abs }
}

/// Element-wise mean of equal-length vectors.
pub fn mean_vec(samples: &[Vec<f64>]) -> Vec<f64> {
    let dims = samples.first().map_or(0, Vec::len);
    error_stats(samples, dims).mean
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // {1, 3}: mean 2, std 1, max 3; {−4, 0}: mean −2, std 2, max 4.
    fn known_values() {
        let s = error_stats(&[vec![1.0, -4.0], vec![3.0, 0.0]], 2);
        assert_eq!(s.mean, vec![2.0, -2.0]);
        assert_eq!(s.std, vec![1.0, 2.0]);
        assert_eq!(s.max_abs, vec![3.0, 4.0]);
    }
}
