//! Shared scene for the camera tests: the thesis rod (0.356 m, base tilted 45° up, in the world x–z plane)
//! bent at a constant curvature, five 15 mm markers at s = 0, .25, .5, .75, 1 facing a camera that looks
//! along world +y from `distance_m`, image-up = world +z.
#![allow(dead_code)]

use nalgebra::{Isometry3, Vector3};
use softrod_sim2real::camera::synthetic::{camera_viewing, markers_facing_camera};
use softrod_sim2real::camera::{MarkerPlacement, LINKAGE_COUNT};

/// Rod length of the thesis preset (m), docs/model.md §12.
pub const ROD_LENGTH_M: f64 = 0.356;
/// Base elevation of the thesis preset: the base is rotated −0.785 rad about +y, so the rod leaves at +45°.
pub const BASE_ELEVATION_RAD: f64 = 0.785;
/// Marker side of the thesis (m).
pub const MARKER_SIDE_M: f64 = 0.015;

/// Linkage centres (world, m) of a rod bent downwards at curvature `kappa_per_m` (1/m) in the x–z plane.
pub fn rod_points(kappa_per_m: f64) -> Vec<Vector3<f64>> {
    (0..LINKAGE_COUNT)
        .map(|k| {
            let sigma = ROD_LENGTH_M * k as f64 / (LINKAGE_COUNT - 1) as f64;
            let phi0 = BASE_ELEVATION_RAD;
            if kappa_per_m.abs() < 1e-9 {
                Vector3::new(sigma * phi0.cos(), 0.0, sigma * phi0.sin())
            } else {
                let phi = phi0 - kappa_per_m * sigma;
                Vector3::new(
                    (phi0.sin() - phi.sin()) / kappa_per_m,
                    0.0,
                    (phi.cos() - phi0.cos()) / kappa_per_m,
                )
            }
        })
        .collect()
}

/// The camera (`camera_from_world`) and the five markers facing it, for a rod at curvature `kappa_per_m`.
pub fn rod_scene(kappa_per_m: f64, distance_m: f64) -> (Isometry3<f64>, Vec<MarkerPlacement>) {
    let points = rod_points(kappa_per_m);
    let camera = camera_viewing(&points, distance_m, &Vector3::y(), &Vector3::z()).unwrap();
    let poses = markers_facing_camera(&camera, &points).unwrap();
    let markers = poses
        .into_iter()
        .enumerate()
        .map(|(k, p)| MarkerPlacement {
            id: k as u32,
            camera_from_marker: p,
        })
        .collect();
    (camera, markers)
}

/// True pose of each marker in the base marker's frame, `base_from_marker`.
pub fn truth_in_base(markers: &[MarkerPlacement]) -> Vec<Isometry3<f64>> {
    let base_from_camera = markers[0].camera_from_marker.inverse();
    markers
        .iter()
        .map(|m| base_from_camera * m.camera_from_marker)
        .collect()
}

/// Rotates a marker about its own x and y axes (rad): markers on a real rod are rarely exactly facing.
pub fn tilted(m: MarkerPlacement, about_x_rad: f64, about_y_rad: f64) -> MarkerPlacement {
    let tilt = nalgebra::UnitQuaternion::from_euler_angles(about_x_rad, about_y_rad, 0.0);
    MarkerPlacement {
        id: m.id,
        camera_from_marker: m.camera_from_marker
            * Isometry3::from_parts(nalgebra::Translation3::identity(), tilt),
    }
}

/// The obliquity of the test view (rad, about each marker's x then y axis). A 15 mm marker seen square-on
/// has an ill-conditioned tilt (IPPE's two-fold ambiguity: ~3° errors measured at 0.5 m with σ = 2), which a
/// 0.36 m lever arm turns into ~15 mm in the base frame; seen 0.4 rad oblique, it is good to ~0.2°.
pub const OBLIQUE_RAD: f64 = 0.4;

/// The rod scene with every marker seen [`OBLIQUE_RAD`] oblique.
pub fn oblique_rod_scene(kappa_per_m: f64, distance_m: f64) -> Vec<MarkerPlacement> {
    rod_scene(kappa_per_m, distance_m)
        .1
        .into_iter()
        .map(|m| tilted(m, OBLIQUE_RAD, OBLIQUE_RAD))
        .collect()
}

/// Largest distance (m) between tracked and true linkage positions in the base frame, over linkages 1–4.
pub fn worst_position_error_m(
    frame: &softrod_sim2real::camera::TrackedFrame,
    truth: &[Isometry3<f64>],
) -> f64 {
    (1..LINKAGE_COUNT)
        .map(|k| {
            (frame.linkages[k].expect("linkage seen").translation.vector - truth[k].translation.vector).norm()
        })
        .fold(0.0, f64::max)
}

/// A fresh temporary directory for one test.
pub fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("softrod-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
