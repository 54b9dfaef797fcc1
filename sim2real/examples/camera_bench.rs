//! Tracker time per 1920×1080 frame: detection of the five DICT_4X4_50 markers, edge-line corner refinement
//! and solvePnP (IPPE_SQUARE) for each, on rendered frames of the thesis rod at 0.5 m with pixel noise (default σ = 2 grey levels).
//! Prints one JSON object: median and p90 over the frames (rendering is not timed).
//!
//! `cargo run --release -p softrod-sim2real --example camera_bench [-- FRAMES [NOISE_SIGMA]]` (defaults 25, 2).

use std::time::Instant;

use nalgebra::{UnitQuaternion, Vector3};
use softrod_sim2real::camera::aruco::CornerRefinement;
use softrod_sim2real::camera::synthetic::{camera_viewing, markers_facing_camera};
use softrod_sim2real::camera::{
    CameraResult, MarkerPlacement, MarkerTracker, RenderOptions, SyntheticCamera, TrackerConfig,
};

/// Thesis rod length (m) and linkage spacing; bent at 3 /m, base at +45° (as in the tests).
const ROD_LENGTH_M: f64 = 0.356;
const KAPPA_PER_M: f64 = 3.0;
const BASE_ELEVATION_RAD: f64 = 0.785;
const DISTANCE_M: f64 = 0.5;
const OBLIQUE_RAD: f64 = 0.4;

fn scene() -> CameraResult<Vec<MarkerPlacement>> {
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
    let camera = camera_viewing(&points, DISTANCE_M, &Vector3::y(), &Vector3::z())?;
    let tilt = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::identity(),
        UnitQuaternion::from_euler_angles(OBLIQUE_RAD, OBLIQUE_RAD, 0.0),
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

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() -> CameraResult<()> {
    let frames: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(25)
        .max(1);
    let noise_sigma: f64 = std::env::args()
        .nth(2)
        .and_then(|a| a.parse().ok())
        .unwrap_or(2.0);
    let mut cam = SyntheticCamera::brio_like(
        RenderOptions {
            noise_sigma,
            ..Default::default()
        },
        1,
    )?;
    let markers = scene()?;
    let images = (0..frames)
        .map(|_| cam.render_markers(&markers, 0.015))
        .collect::<CameraResult<Vec<_>>>()?;
    let mut results = Vec::new();
    for refinement in [CornerRefinement::EdgeLines, CornerRefinement::Subpix] {
        let config = TrackerConfig {
            corner_refinement: refinement,
            ..Default::default()
        };
        let tracker = MarkerTracker::new(cam.intrinsics().clone(), config)?;
        tracker.track(&images[0])?; // warm-up
        let mut ms = Vec::with_capacity(frames);
        let mut seen = 0;
        for img in &images {
            let t0 = Instant::now();
            let f = tracker.track(img)?;
            ms.push(t0.elapsed().as_secs_f64() * 1e3);
            seen += 5 - f.missing_ids().len();
        }
        ms.sort_by(f64::total_cmp);
        results.push(serde_json::json!({
            "corner_refinement": format!("{refinement:?}"),
            "median_ms": percentile(&ms, 0.5),
            "p90_ms": percentile(&ms, 0.9),
            "min_ms": ms[0],
            "markers_seen_per_frame": seen as f64 / frames as f64,
        }));
    }
    let out = serde_json::json!({
        "bench": "camera_track_1080p",
        "frames": frames,
        "width_px": 1920, "height_px": 1080, "markers": 5, "marker_mm": 15, "distance_m": DISTANCE_M, "noise_sigma": noise_sigma,
        "threads": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "results": results,
    });
    println!("{out}");
    Ok(())
}
