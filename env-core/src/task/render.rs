//! The opt-in render outputs of a task (`render_points > 0`): the backbone and markers of every rod, from
//! the rods' own forward kinematics at the current state, so that a client draws what the server simulates.
//! Appended after the rest of the info; off (the default) nothing is computed or sent.

use super::instance::TaskInstance;
use super::layout::RenderOffsets;
use crate::math::{Pose, Vec3};
use crate::rod::Rod;

/// Arc lengths of `points` (≥ 2) evenly spaced backbone points, s = 0 to 1.
pub fn backbone_s(points: usize) -> Vec<f64> {
    let last = (points.max(2) - 1) as f64;
    (0..points).map(|k| k as f64 / last).collect()
}

/// Positions (m, global frame) of `rod` at configuration `q` at the arc lengths `s` (each in [0, 1]).
pub fn backbone(rod: &Rod, q: &[f64], s: &[f64]) -> Vec<Vec3> {
    let grid = rod.kinematic_grid(s).expect("backbone arc lengths lie in [0, 1]");
    let mut poses = vec![Pose::identity(); s.len()];
    rod.poses(&grid, q, &mut poses);
    poses.iter().map(|p| p.pos).collect()
}

fn put(info: &mut [f32], start: usize, points: &[Vec3]) {
    for (k, p) in points.iter().enumerate() {
        for c in 0..3 {
            info[start + 3 * k + c] = p[c] as f32;
        }
    }
}

/// Writes the render slices of `inst`'s current state into `info`.
pub fn write(inst: &TaskInstance, r: &RenderOffsets, info: &mut [f32]) {
    let rods = inst.rods();
    let q = inst.q();
    let n = rods.reference.dof();
    let s = backbone_s(r.points);
    put(
        info,
        r.backbone_reference,
        &backbone(&rods.reference, &q[..n], &s),
    );
    put(info, r.backbone_plant, &backbone(&rods.plant, &q[n..2 * n], &s));
    if let (Some(at), Some(rod)) = (r.backbone_baseline, &rods.baseline) {
        put(info, at, &backbone(rod, &q[2 * n..3 * n], &s));
    }
    let (mr, mp, mb) = inst.marker_positions();
    let task = inst.task();
    let compared = task.first_marker()..task.markers_s.len();
    put(info, r.markers_reference, &mr[compared.clone()]);
    put(info, r.markers_plant, &mp[compared.clone()]);
    if let (Some(at), Some(b)) = (r.markers_baseline, mb) {
        put(info, at, &b[compared]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::{CompiledTask, TaskConfig};
    use std::sync::Arc;

    /// An instance of the default task with `overrides`, reset with seed 3; returns it with its obs and info.
    fn reset(overrides: serde_json::Value) -> (TaskInstance, Vec<f32>, Vec<f32>) {
        let cfg = TaskConfig::default().with_overrides(&overrides).unwrap();
        let task = Arc::new(CompiledTask::new(cfg).unwrap());
        let mut inst = TaskInstance::new(task.clone(), 0).unwrap();
        let mut obs = vec![0.0; task.layout.observation.size()];
        let mut info = vec![0.0; task.layout.info_size];
        inst.reset(Some(3), None, &mut obs, &mut info).unwrap();
        (inst, obs, info)
    }

    fn slice<'a>(inst: &TaskInstance, info: &'a [f32], name: &str) -> &'a [f32] {
        let s = inst
            .task()
            .layout
            .info_slices
            .iter()
            .find(|s| s.name == name)
            .unwrap_or_else(|| panic!("no info slice {name}"));
        &info[s.start..s.start + s.len]
    }

    #[test] // Off is the default and adds no slice; on, the render slices come after all the others.
    fn render_slices_are_appended_only_when_on() {
        let (off, _, info_off) = reset(serde_json::json!({"baseline": true}));
        assert!(off.task().layout.info.render.is_none());
        assert!(!off
            .task()
            .layout
            .info_slices
            .iter()
            .any(|s| s.name.starts_with("render_")));
        let (on, _, info_on) = reset(serde_json::json!({"baseline": true, "render_points": 9}));
        let lay = &on.task().layout;
        assert_eq!(
            lay.info_slices[..off.task().layout.info_slices.len()],
            off.task().layout.info_slices[..]
        );
        let nm = lay.n_markers;
        assert_eq!(lay.info_size, info_off.len() + 3 * (3 * 9 + 3 * nm));
        assert_eq!(info_on.len(), lay.info_size);
    }

    #[test] // With render on, observation, reward and the released info stay bit for bit what they are off.
    fn render_outputs_change_nothing_else() {
        let (mut a, mut obs_a, mut info_a) = reset(serde_json::json!({"baseline": true}));
        let (mut b, mut obs_b, mut info_b) =
            reset(serde_json::json!({"baseline": true, "render_points": 33}));
        let k = info_a.len();
        for step in 0..40 {
            let act = [0.3 * (step as f32 * 0.2).sin(), -0.2, 0.1];
            let ra = a.step(&act, &mut obs_a, &mut info_a);
            let rb = b.step(&act, &mut obs_b, &mut info_b);
            assert_eq!(ra.reward.to_bits(), rb.reward.to_bits());
            assert_eq!(
                obs_a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                obs_b.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            );
            assert_eq!(
                info_a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                info_b[..k].iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            );
        }
    }

    #[test] // At reset every rod is straight: the points lie on the base axis, L / (P − 1) apart (f32: 1e-7 m).
    fn straight_rods_give_evenly_spaced_collinear_points() {
        let p = 9;
        let (inst, _, info) = reset(serde_json::json!({"baseline": true, "render_points": p}));
        let base = *inst.rods().plant.base();
        let axis = base.rot * Vec3::new(1.0, 0.0, 0.0);
        let l = inst.rods().plant.params().length_m;
        for name in [
            "render_backbone_reference",
            "render_backbone_plant",
            "render_backbone_baseline",
        ] {
            let pts = slice(&inst, &info, name);
            for k in 0..p as usize {
                let want = base.pos + axis * (l * k as f64 / (p - 1) as f64);
                for c in 0..3 {
                    let got = f64::from(pts[3 * k + c]);
                    assert!(
                        (got - want[c]).abs() < 1e-7,
                        "{name}[{k}][{c}]: {got} vs {}",
                        want[c]
                    );
                }
            }
        }
    }

    #[test] // Bent under gravity: the backbone at the marker arc lengths is the markers, its end is the tip pose.
    fn bent_backbone_passes_through_the_markers_and_the_tip() {
        // The thesis preset's markers sit at s = 0, 1/4, …, 1: five backbone points hit them exactly.
        let (mut inst, mut obs, mut info) = reset(serde_json::json!({"baseline": true, "render_points": 5}));
        for _ in 0..30 {
            inst.step(&[-1.0, 1.0, 0.5], &mut obs, &mut info);
        }
        let n = inst.rods().reference.dof();
        let q_plant = &inst.q()[n..2 * n];
        assert!(
            q_plant.iter().any(|v| v.abs() > 1e-2),
            "the plant bent: {q_plant:?}"
        );
        for rod in ["reference", "plant", "baseline"] {
            let bb = slice(&inst, &info, &format!("render_backbone_{rod}"));
            let mk = slice(&inst, &info, &format!("render_markers_{rod}"));
            assert_eq!(mk.len(), 12);
            assert_eq!(&bb[3..], mk, "{rod}: the backbone at s = 1/4 … 1 is the markers");
        }
        let tip = inst.rods().plant.tip_pose(q_plant).pos;
        let bb = slice(&inst, &info, "render_backbone_plant");
        for c in 0..3 {
            assert!(
                (f64::from(bb[12 + c]) - tip[c]).abs() < 1e-6,
                "tip {c}: {} vs {}",
                bb[12 + c],
                tip[c]
            );
        }
    }
}
