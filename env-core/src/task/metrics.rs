//! Task-space metrics: marker (linkage) positions, their errors, and the tendon lengths a motor would
//! need (thesis App. A: straight segments between points of the tendon, and the exact integral).

use crate::math::{Pose, Vec3};
use crate::rod::{KinematicGrid, ModelError, Rod, RodTerms};

/// Largest number of markers a task tracks.
pub const MAX_MARKERS: usize = 8;

/// Forward kinematics of a rod's markers, precomputed once per rod.
#[derive(Debug, Clone)]
pub struct Markers {
    grid: KinematicGrid,
}

impl Markers {
    /// Markers of `rod` at the normalized arc lengths `s` (at most [`MAX_MARKERS`]).
    pub fn new(rod: &Rod, s: &[f64]) -> Result<Self, ModelError> {
        if s.len() > MAX_MARKERS {
            return Err(ModelError::invalid(
                "linkages_s",
                format!("{} markers, more than {MAX_MARKERS}", s.len()),
            ));
        }
        Ok(Self {
            grid: rod.kinematic_grid(s)?,
        })
    }

    /// Number of markers.
    pub fn len(&self) -> usize {
        self.grid.s.len()
    }

    /// Whether there are no markers.
    pub fn is_empty(&self) -> bool {
        self.grid.s.is_empty()
    }

    /// Marker positions (m, global frame) at configuration `q`.
    pub fn positions(&self, rod: &Rod, q: &[f64]) -> [Vec3; MAX_MARKERS] {
        let mut poses = [Pose::identity(); MAX_MARKERS];
        rod.poses(&self.grid, q, &mut poses[..self.len()]);
        let mut out = [Vec3::zeros(); MAX_MARKERS];
        for (o, p) in out.iter_mut().zip(&poses[..self.len()]) {
            *o = p.pos;
        }
        out
    }
}

/// Mean Euclidean distance (m) between two sets of marker positions over markers `from..count`, in the X–Z
/// plane (`plane_xz`, the thesis' measure) or in 3D.
pub fn mean_marker_error(a: &[Vec3], b: &[Vec3], from: usize, count: usize, plane_xz: bool) -> f64 {
    let mut sum = 0.0;
    for i in from..count {
        let d = a[i] - b[i];
        sum += if plane_xz {
            (d.x * d.x + d.z * d.z).sqrt()
        } else {
            d.norm()
        };
    }
    sum / (count - from).max(1) as f64
}

/// Tendon lengths (m) two ways: the same-quadrature integral Σ w|τ| (whose gradient is B), and the
/// thesis' `tendonlengths.m`: a polyline through the tendon points r + R d at the rod's nodes.
pub fn tendon_lengths(rod: &Rod, q: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = rod.dof();
    let mut terms = RodTerms::default();
    rod.evaluate(q, &vec![0.0; n], &Vec3::zeros(), &mut terms);
    let integral = terms.tendon_lengths[..rod.n_tendons()].to_vec();
    let nodes = rod.node_states(q, &vec![0.0; n]);
    let l = rod.params().length_m;
    let chords = rod
        .tendons()
        .iter()
        .map(|t| {
            let pts: Vec<Vec3> = nodes
                .iter()
                .map(|s| s.pose.pos + s.pose.rot * t.path.offset(s.s, l).0)
                .collect();
            pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
        })
        .collect();
    (integral, chords)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preset::Preset;

    #[test] // docs/model.md §4.1: at q = (0.3, −0.2, 0.1, −0.02) quadrature and chord lengths (6 digits).
    fn thesis_tendon_lengths_two_ways() {
        let rod = Preset::thesis().build_rod().unwrap();
        let (quad, chord) = tendon_lengths(&rod, &[0.3, -0.2, 0.1, -0.02]);
        for (got, want) in quad.iter().zip([0.351076, 0.348263, 0.349116]) {
            assert!((got - want).abs() < 6e-7, "quadrature {got} vs {want}");
        }
        for (got, want) in chord.iter().zip([0.351066, 0.348208, 0.349088]) {
            assert!((got - want).abs() < 6e-7, "chord {got} vs {want}");
        }
    }

    #[test] // The X–Z error ignores y; the 3D error does not.
    fn plane_and_3d_errors() {
        let a = [Vec3::zeros(), Vec3::new(0.0, 0.0, 0.0)];
        let b = [Vec3::zeros(), Vec3::new(0.003, 0.004, 0.0)];
        assert!((mean_marker_error(&a, &b, 1, 2, true) - 0.003).abs() < 1e-15);
        assert!((mean_marker_error(&a, &b, 1, 2, false) - 0.005).abs() < 1e-15);
    }
}
