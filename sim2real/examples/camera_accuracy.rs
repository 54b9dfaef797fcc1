//! Tracker accuracy on rendered frames of the thesis rod (κ = 3 /m, base at +45°, five 15 mm markers), for
//! camera distances 0.4–0.6 m, square-on vs 0.4 rad oblique markers, and noise σ = 0 and 2 grey levels.
//! Prints one JSON object per case: worst and RMS linkage position error in the base marker's frame (mm),
//! worst per-marker orientation error (deg), over FRAMES frames (default 10).
//!
//! `cargo run --release -p softrod-sim2real --example camera_accuracy [-- FRAMES]`

use nalgebra::{UnitQuaternion, Vector3};
use softrod_sim2real::camera::synthetic::{camera_viewing, markers_facing_camera};
use softrod_sim2real::camera::{
    CameraResult, FrameStatus, MarkerPlacement, MarkerTracker, RenderOptions, SyntheticCamera, TrackerConfig,
};

const ROD_LENGTH_M: f64 = 0.356;
const KAPPA_PER_M: f64 = 3.0;
const BASE_ELEVATION_RAD: f64 = 0.785;

fn scene(distance_m: f64, oblique_rad: f64) -> CameraResult<Vec<MarkerPlacement>> {
    let points: Vec<Vector3<f64>> = (0..5)
        .map(|k| {
            let sigma = ROD_LENGTH_M * k as f64 / 4.0;
            let phi = BASE_ELEVATION_RAD - KAPPA_PER_M * sigma;
            Vector3::new(
                (BASE_ELEVATION_RAD.sin() - phi.sin()) / KAPPA_PER_M,
                0.0,
                (phi.cos() - BASE_ELEVATION_RAD.cos()) / KAPPA_PER_M,
            )
        })
        .collect();
    let camera = camera_viewing(&points, distance_m, &Vector3::y(), &Vector3::z())?;
    let tilt = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::identity(),
        UnitQuaternion::from_euler_angles(oblique_rad, oblique_rad, 0.0),
    );
    Ok(markers_facing_camera(&camera, &points)?
        .into_iter()
        .enumerate()
        .map(|(k, p)| MarkerPlacement {
            id: k as u32,
            camera_from_marker: p * tilt,
        })
        .collect())
}

fn main() -> CameraResult<()> {
    let frames: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(10)
        .max(1);
    for distance_m in [0.4, 0.5, 0.6] {
        for oblique_rad in [0.0, 0.4] {
            for noise_sigma in [0.0, 2.0] {
                let mut cam = SyntheticCamera::brio_like(
                    RenderOptions {
                        noise_sigma,
                        ..Default::default()
                    },
                    5,
                )?;
                let tracker = MarkerTracker::new(cam.intrinsics().clone(), TrackerConfig::default())?;
                let markers = scene(distance_m, oblique_rad)?;
                let base_from_camera = markers[0].camera_from_marker.inverse();
                let (mut worst, mut sq, mut n, mut worst_deg, mut lost) =
                    (0.0f64, 0.0, 0usize, 0.0f64, 0usize);
                for _ in 0..frames {
                    let f = tracker.track(&cam.render_markers(&markers, 0.015)?)?;
                    if f.status != FrameStatus::Ok {
                        lost += 1;
                        continue;
                    }
                    for d in &f.detections {
                        let truth = markers[d.id as usize].camera_from_marker;
                        worst_deg = worst_deg.max(
                            (d.camera_from_marker.rotation.inverse() * truth.rotation)
                                .angle()
                                .to_degrees(),
                        );
                    }
                    for k in 1..5 {
                        let Some(p) = f.linkages[k] else {
                            lost += 1;
                            continue;
                        };
                        let want = (base_from_camera * markers[k].camera_from_marker)
                            .translation
                            .vector;
                        let e = (p.translation.vector - want).norm() * 1e3;
                        worst = worst.max(e);
                        sq += e * e;
                        n += 1;
                    }
                }
                let line = serde_json::json!({
                    "distance_m": distance_m, "oblique_rad": oblique_rad, "noise_sigma": noise_sigma, "frames": frames,
                    "worst_position_error_mm": worst, "rms_position_error_mm": (sq / n.max(1) as f64).sqrt(),
                    "worst_marker_orientation_error_deg": worst_deg, "lost": lost,
                });
                println!("{line}");
            }
        }
    }
    Ok(())
}
