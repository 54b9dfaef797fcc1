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

    /// Whether these markers of `rod` and `other`'s of `other_rod` can be computed in one pass
    /// ([`Markers::positions_pair`]): both rods planar with the same kinematics along the same grid. It compares
    /// the grids: decide once per pair, not per call.
    pub fn pairs_with(&self, rod: &Rod, other: &Markers, other_rod: &Rod) -> bool {
        self.grid.order == other.grid.order
            && rod.shares_pose_pass(&self.grid.grid, other_rod, &other.grid.grid)
    }

    /// [`Markers::positions`] of two marker sets that pair ([`Markers::pairs_with`]), `(markers, rod, q)` each,
    /// in one pass: the same bits as two calls.
    pub fn positions_pair(pair: [(&Markers, &Rod, &[f64]); 2]) -> [[Vec3; MAX_MARKERS]; 2] {
        let [(a, rod_a, qa), (_, rod_b, qb)] = pair;
        let mut out = [[Vec3::zeros(); MAX_MARKERS]; 2];
        let [out_a, out_b] = &mut out;
        Rod::planar_pair_positions(
            [rod_a, rod_b],
            &a.grid.grid,
            &a.grid.order,
            [qa, qb],
            [out_a, out_b],
        );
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

    // Guards: the reference's and the plant's markers in one pass are the two passes' positions, bit for bit,
    // from small to large bending (intervals past the 1 rad series bound take each lane's own branch), with
    // the lanes at different states; the pairing is refused for other kinematics and for rods out of the plane.
    #[test]
    fn paired_markers_are_the_two_passes() {
        use crate::task::{CompiledTask, TaskConfig};
        use rand::{Rng, SeedableRng};
        let task = CompiledTask::new(TaskConfig::default()).unwrap();
        let (reference, plant) = (&task.nominal.reference, &task.nominal.plant);
        let (rm, pm) = (&task.reference_markers, &*task.nominal_markers.0);
        assert!(rm.pairs_with(reference, pm, plant));
        let n = reference.dof();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for case in 0..300 {
            let scale = [0.01, 1.0, 30.0][case % 3];
            let mut draw = || -> Vec<f64> { (0..n).map(|_| scale * rng.random_range(-1.0..1.0)).collect() };
            let (qr, qp) = (draw(), draw());
            let [r, p] = Markers::positions_pair([(rm, &**reference, &qr), (pm, &**plant, &qp)]);
            let bits = |v: &[Vec3; MAX_MARKERS]| v.map(|x| x.map(f64::to_bits));
            assert_eq!(bits(&r), bits(&rm.positions(reference, &qr)), "case {case}");
            assert_eq!(bits(&p), bits(&pm.positions(plant, &qp)), "case {case}");
        }
        let mut params = plant.params().clone();
        params.quadrature_points += 1;
        let other = Rod::new(params, plant.tendons().to_vec()).unwrap();
        let other_markers = Markers::new(&other, &task.markers_s).unwrap();
        assert!(!rm.pairs_with(reference, &other_markers, &other));
        let lateral = crate::registry::default_config(crate::registry::GRAV_COMP_LATERAL_V2).unwrap();
        let lateral = CompiledTask::new(lateral).unwrap();
        let (lr, lp) = (&lateral.nominal.reference, &lateral.nominal.plant);
        assert!(!lateral
            .reference_markers
            .pairs_with(lr, &lateral.nominal_markers.0, lp));
    }

    #[test] // The X–Z error ignores y; the 3D error does not.
    fn plane_and_3d_errors() {
        let a = [Vec3::zeros(), Vec3::new(0.0, 0.0, 0.0)];
        let b = [Vec3::zeros(), Vec3::new(0.003, 0.004, 0.0)];
        assert!((mean_marker_error(&a, &b, 1, 2, true) - 0.003).abs() < 1e-15);
        assert!((mean_marker_error(&a, &b, 1, 2, false) - 0.005).abs() < 1e-15);
    }
}
