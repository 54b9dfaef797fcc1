//! Linkage (marker disk) positions of the three rods and their task-space errors against the reference,
//! in the X–Z plane as the thesis measures them (§V, Fig. 11).

use softrod_core::math::{Pose, Vec3};
use softrod_core::rod::{ModelError, Rod};
use softrod_core::task::metrics::{Markers, MAX_MARKERS};
use softrod_core::task::CompiledTask;

/// Marker kinematics of the reference, baseline and plant rods of a task, for the markers at s > 0.
#[derive(Debug, Clone)]
pub struct Linkages {
    reference: Markers,
    baseline: Markers,
    plant: Markers,
    first: usize,
    count: usize,
}

/// Positions (m, global frame) of the compared linkages of the three rods.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkagePositions {
    /// Reference rod.
    pub reference: Vec<[f64; 3]>,
    /// Uncompensated baseline rod.
    pub baseline: Vec<[f64; 3]>,
    /// Compensated plant rod.
    pub plant: Vec<[f64; 3]>,
}

impl Linkages {
    /// The markers of `task`'s nominal rods (the task must simulate the baseline).
    pub fn new(task: &CompiledTask) -> Result<Self, ModelError> {
        let rods = &task.nominal;
        let Some(baseline) = &rods.baseline else {
            return Err(ModelError::invalid(
                "baseline",
                "the experiment needs the baseline rod",
            ));
        };
        Ok(Self {
            reference: Markers::new(&rods.reference, &task.markers_s)?,
            baseline: Markers::new(baseline, &task.markers_s)?,
            plant: Markers::new(&rods.plant, &task.markers_s)?,
            first: task.first_marker(),
            count: task.markers_s.len(),
        })
    }

    /// Positions at the rods' configurations.
    pub fn positions(
        &self,
        task: &CompiledTask,
        q_ref: &[f64],
        q_base: &[f64],
        q_plant: &[f64],
    ) -> LinkagePositions {
        let rods = &task.nominal;
        let baseline = rods.baseline.as_ref().expect("checked in Linkages::new");
        let pick = |p: [Vec3; MAX_MARKERS]| -> Vec<[f64; 3]> {
            p[self.first..self.count]
                .iter()
                .map(|v| [v.x, v.y, v.z])
                .collect()
        };
        LinkagePositions {
            reference: pick(self.reference.positions(&rods.reference, q_ref)),
            baseline: pick(self.baseline.positions(baseline, q_base)),
            plant: pick(self.plant.positions(&rods.plant, q_plant)),
        }
    }
}

/// Per-linkage X–Z distances (mm) between `a` and `b`.
pub fn xz_errors_mm(a: &[[f64; 3]], b: &[[f64; 3]]) -> Vec<f64> {
    a.iter()
        .zip(b)
        .map(|(p, r)| ((p[0] - r[0]).powi(2) + (p[2] - r[2]).powi(2)).sqrt() * 1e3)
        .collect()
}

/// Mean of per-linkage errors.
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Points along the centreline for the rod-shape plots (thesis Fig. 12).
pub const CENTERLINE_POINTS: usize = 41;

/// The centreline of `rod` at `q` in the X–Z plane (m), at [`CENTERLINE_POINTS`] evenly spaced s.
pub fn centerline_xz(rod: &Rod, q: &[f64]) -> Result<Vec<(f64, f64)>, ModelError> {
    let s: Vec<f64> = (0..CENTERLINE_POINTS)
        .map(|k| k as f64 / (CENTERLINE_POINTS - 1) as f64)
        .collect();
    let grid = rod.kinematic_grid(&s)?;
    let mut poses = vec![Pose::identity(); s.len()];
    rod.poses(&grid, q, &mut poses);
    Ok(poses.iter().map(|p| (p.pos.x, p.pos.z)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // The X–Z distance ignores y: (3, 7, 4) mm apart in (x, y, z) is 5 mm.
    fn xz_distance_ignores_y() {
        let e = xz_errors_mm(&[[0.003, 0.007, 0.004]], &[[0.0, 0.0, 0.0]]);
        assert!((e[0] - 5.0).abs() < 1e-12);
    }
}
