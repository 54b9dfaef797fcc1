//! The tracker on synthetic images rendered from known poses (real OpenCV detection and solvePnP, no mocks).
//!
//! Camera: 1920×1080, fx = fy = 1400 px (a Logitech BRIO at 1080p, the thesis camera). Markers: DICT_4X4_50,
//! 15 mm (thesis). Scene: the thesis rod bent at κ = 3 /m, markers at s = 0, .25, …, 1 (`camera_common`).
//! Pixel noise σ = 2 grey levels on a 20/235 black/white contrast (a well-lit BRIO frame).
#![cfg(feature = "camera")]

mod camera_common;

use camera_common::*;
use softrod_sim2real::camera::synthetic::Occluder;
use softrod_sim2real::camera::{
    FrameStatus, MarkerPlacement, MarkerTracker, RenderOptions, SyntheticCamera, TrackerConfig,
};

const NOISE_SIGMA: f64 = 2.0;
/// Requirement: linkage positions relative to the base marker within 1 mm.
const POSITION_TOL_M: f64 = 1e-3;

fn setup(options: RenderOptions, seed: u64) -> (SyntheticCamera, MarkerTracker) {
    let cam = SyntheticCamera::brio_like(options, seed).unwrap();
    let tracker = MarkerTracker::new(cam.intrinsics().clone(), TrackerConfig::default()).unwrap();
    (cam, tracker)
}

#[test] // At 0.5 m (markers ≈ 42 px) with σ = 2 noise, every single frame puts linkages 1–4 within 1 mm of the
        // truth in the base marker's frame (measured worst ≈ 0.4 mm), and their orientations within 1° (measured ≈ 0.2°).
fn linkage_positions_within_1mm_at_half_metre() {
    let (mut cam, tracker) = setup(
        RenderOptions {
            noise_sigma: NOISE_SIGMA,
            ..Default::default()
        },
        11,
    );
    let markers = oblique_rod_scene(3.0, 0.5);
    let truth = truth_in_base(&markers);
    for _ in 0..10 {
        let frame = tracker
            .track(&cam.render_markers(&markers, MARKER_SIDE_M).unwrap())
            .unwrap();
        assert_eq!(frame.status, FrameStatus::Ok);
        assert!(
            frame.missing_ids().is_empty(),
            "missing {:?}",
            frame.missing_ids()
        );
        let err = worst_position_error_m(&frame, &truth);
        assert!(err < POSITION_TOL_M, "worst linkage error {:.3} mm", err * 1e3);
        for k in 1..5 {
            let rot_err = (frame.linkages[k].unwrap().rotation.inverse() * truth[k].rotation)
                .angle()
                .to_degrees();
            assert!(rot_err < 1.0, "linkage {k} orientation off by {rot_err:.2}°");
        }
    }
}

#[test] // At 0.6 m (markers ≈ 35 px, 5.8 px cells), the same 1 mm bound holds (measured worst ≈ 0.6 mm).
fn linkage_positions_within_1mm_at_0_6_m() {
    let (mut cam, tracker) = setup(
        RenderOptions {
            noise_sigma: NOISE_SIGMA,
            ..Default::default()
        },
        18,
    );
    let markers = oblique_rod_scene(3.0, 0.6);
    let truth = truth_in_base(&markers);
    for _ in 0..10 {
        let frame = tracker
            .track(&cam.render_markers(&markers, MARKER_SIDE_M).unwrap())
            .unwrap();
        assert!(
            frame.missing_ids().is_empty(),
            "missing {:?}",
            frame.missing_ids()
        );
        let err = worst_position_error_m(&frame, &truth);
        assert!(err < POSITION_TOL_M, "worst linkage error {:.3} mm", err * 1e3);
    }
}

#[test] // A mild Gaussian blur (σ = 0.7 px, a slightly soft focus) keeps the 1 mm bound at 0.5 m (measured 0.3 mm).
fn blur_keeps_1mm() {
    let (mut cam, tracker) = setup(
        RenderOptions {
            noise_sigma: NOISE_SIGMA,
            blur_sigma_px: 0.7,
            ..Default::default()
        },
        12,
    );
    let markers = oblique_rod_scene(3.0, 0.5);
    let frame = tracker
        .track(&cam.render_markers(&markers, MARKER_SIDE_M).unwrap())
        .unwrap();
    let err = worst_position_error_m(&frame, &truth_in_base(&markers));
    assert!(err < POSITION_TOL_M, "worst linkage error {:.3} mm", err * 1e3);
}

#[test] // Lens distortion (k1 = −0.08, k2 = 0.05, BRIO-like barrel) rendered at the corners and undistorted by the
        // tracker with the same calibration: still within 1 mm at 0.5 m (measured 0.4 mm).
fn distortion_is_undistorted() {
    let mut intrinsics = softrod_sim2real::camera::CameraIntrinsics::pinhole(1920, 1080, 1400.0);
    intrinsics.dist_coeffs = [-0.08, 0.05, 0.0, 0.0, 0.0];
    let mut cam = SyntheticCamera::new(
        intrinsics.clone(),
        RenderOptions {
            noise_sigma: NOISE_SIGMA,
            ..Default::default()
        },
        13,
    )
    .unwrap();
    let tracker = MarkerTracker::new(intrinsics, TrackerConfig::default()).unwrap();
    let markers = oblique_rod_scene(3.0, 0.5);
    let frame = tracker
        .track(&cam.render_markers(&markers, MARKER_SIDE_M).unwrap())
        .unwrap();
    let err = worst_position_error_m(&frame, &truth_in_base(&markers));
    assert!(err < POSITION_TOL_M, "worst linkage error {:.3} mm", err * 1e3);
}

#[test] // A marker that is not rendered is reported missing; the others are still there.
fn unrendered_marker_is_missing() {
    let (mut cam, tracker) = setup(
        RenderOptions {
            noise_sigma: NOISE_SIGMA,
            ..Default::default()
        },
        14,
    );
    let markers: Vec<MarkerPlacement> = oblique_rod_scene(3.0, 0.5)
        .into_iter()
        .filter(|m| m.id != 3)
        .collect();
    let frame = tracker
        .track(&cam.render_markers(&markers, MARKER_SIDE_M).unwrap())
        .unwrap();
    assert_eq!(frame.status, FrameStatus::Ok);
    assert_eq!(frame.missing_ids(), vec![3]);
}

#[test] // A rectangle over half of marker 4 (a hand, a cable) makes it missing, not guessed.
fn occluded_marker_is_missing() {
    let markers = oblique_rod_scene(3.0, 0.5);
    // Find where marker 4 lands in a clean render, then cover its left half.
    let (mut cam, tracker) = setup(RenderOptions::default(), 15);
    let clean = tracker
        .detect(&cam.render_markers(&markers, MARKER_SIDE_M).unwrap())
        .unwrap();
    let c = clean.iter().find(|d| d.id == 4).unwrap().corners_px;
    let (xs, ys): (Vec<f32>, Vec<f32>) = c.iter().map(|p| (p[0], p[1])).unzip();
    let (x0, x1) = (
        xs.iter().cloned().fold(f32::MAX, f32::min),
        xs.iter().cloned().fold(f32::MIN, f32::max),
    );
    let (y0, y1) = (
        ys.iter().cloned().fold(f32::MAX, f32::min),
        ys.iter().cloned().fold(f32::MIN, f32::max),
    );
    let occluder = Occluder {
        x: x0 as i32 - 5,
        y: y0 as i32 - 5,
        width: ((x1 - x0) / 2.0) as i32 + 5,
        height: (y1 - y0) as i32 + 10,
        level: 90.0,
    };
    cam.options_mut().occluders.push(occluder);
    cam.options_mut().noise_sigma = NOISE_SIGMA;
    let frame = tracker
        .track(&cam.render_markers(&markers, MARKER_SIDE_M).unwrap())
        .unwrap();
    assert_eq!(frame.missing_ids(), vec![4]);
    assert_eq!(frame.status, FrameStatus::Ok);
}

#[test] // Without the base marker the frame is flagged `NoBase` and no linkage pose is given.
fn missing_base_is_flagged() {
    let (mut cam, tracker) = setup(
        RenderOptions {
            noise_sigma: NOISE_SIGMA,
            ..Default::default()
        },
        16,
    );
    let markers: Vec<MarkerPlacement> = oblique_rod_scene(3.0, 0.5)
        .into_iter()
        .filter(|m| m.id != 0)
        .collect();
    let frame = tracker
        .track(&cam.render_markers(&markers, MARKER_SIDE_M).unwrap())
        .unwrap();
    assert_eq!(frame.status, FrameStatus::NoBase);
    assert_eq!(frame.detections.len(), 4);
    assert_eq!(frame.missing_ids(), vec![0, 1, 2, 3, 4]);
}

#[test] // A frame with no marker at all is flagged `Empty`.
fn empty_frame_is_flagged() {
    let (mut cam, tracker) = setup(
        RenderOptions {
            noise_sigma: NOISE_SIGMA,
            ..Default::default()
        },
        17,
    );
    let frame = tracker
        .track(&cam.render_markers(&[], MARKER_SIDE_M).unwrap())
        .unwrap();
    assert_eq!(frame.status, FrameStatus::Empty);
    assert!(frame.detections.is_empty());
}

#[test] // An image of the wrong size for the calibration is refused with both sizes named.
fn wrong_image_size_is_refused() {
    let mut small = SyntheticCamera::new(
        softrod_sim2real::camera::CameraIntrinsics::pinhole(640, 480, 500.0),
        RenderOptions::default(),
        1,
    )
    .unwrap();
    let (_, tracker) = setup(RenderOptions::default(), 1);
    let e = tracker
        .track(&small.render_markers(&[], MARKER_SIDE_M).unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("640×480") && e.contains("1920×1080"), "{e}");
}
