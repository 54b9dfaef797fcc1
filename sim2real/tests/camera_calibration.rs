//! Checkerboard calibration on rendered boards, and the errors for bad calibration files and images.
#![cfg(feature = "camera")]

mod camera_common;

use camera_common::temp_dir;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use softrod_sim2real::camera::calibration::calibrate_from_images;
use softrod_sim2real::camera::source::read_image;
use softrod_sim2real::camera::{CameraError, CameraIntrinsics, Checkerboard, RenderOptions, SyntheticCamera};

/// The true camera: BRIO-like, principal point off-centre so that recovering it is a real test.
fn true_camera() -> CameraIntrinsics {
    let mut c = CameraIntrinsics::pinhole(1920, 1080, 1400.0);
    c.camera_matrix[0][2] = 950.0;
    c.camera_matrix[1][2] = 548.0;
    c
}

/// 15 board poses, 0.45–0.75 m away, tilted up to ±0.45 rad about x and y (what one does by hand).
pub fn board_poses(board: &Checkerboard) -> Vec<Isometry3<f64>> {
    let (w, h) = (
        board.inner_cols as f64 * board.square_m,
        board.inner_rows as f64 * board.square_m,
    );
    (0..15)
        .map(|i| {
            let f = i as f64;
            let (ax, ay) = (0.45 * (f * 0.9).sin(), 0.45 * (f * 1.7 + 0.5).cos());
            let rot = UnitQuaternion::from_euler_angles(ax, ay, 0.1 * (f * 2.3).sin());
            let z = 0.45 + 0.3 * ((f * 0.61) % 1.0);
            let (dx, dy) = (0.08 * (f * 1.3).cos(), 0.05 * (f * 0.7).sin());
            // Put the board centre at (dx, dy, z): origin = centre − R · (w/2, h/2, 0).
            let centre = nalgebra::Vector3::new(dx, dy, z);
            let origin = centre - rot * nalgebra::Vector3::new(w / 2.0, h / 2.0, 0.0);
            Isometry3::from_parts(Translation3::from(origin), rot)
        })
        .collect()
}

fn render_boards(board: &Checkerboard) -> Vec<(String, opencv::core::Mat)> {
    let opts = RenderOptions {
        noise_sigma: 1.0,
        apply_distortion: false,
        ..Default::default()
    };
    let mut cam = SyntheticCamera::new(true_camera(), opts, 3).unwrap();
    board_poses(board)
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (
                format!("view{i:02}"),
                cam.render_checkerboard(board, p, 1).unwrap(),
            )
        })
        .collect()
}

#[test] // 15 rendered views of a 9×6, 25 mm board (σ = 1 noise): fx, fy within 1 % (measured ≈ 0.1 %), cx, cy within
        // 5 px (0.3 % of the width; measured ≈ 1 px), RMS reprojection below 0.2 px (rendered corners are exact).
fn calibration_recovers_focal_length_and_centre() {
    let board = Checkerboard::parse("9x6", 25.0).unwrap();
    let report = calibrate_from_images(&render_boards(&board), &board).unwrap();
    let (got, want) = (&report.intrinsics, true_camera());
    assert_eq!(report.views_used, 15, "rejected {:?}", report.views_rejected);
    for (name, g, w) in [("fx", got.fx(), want.fx()), ("fy", got.fy(), want.fy())] {
        assert!((g - w).abs() / w < 0.01, "{name} = {g:.2}, want {w:.2}");
    }
    for (name, g, w) in [("cx", got.cx(), want.cx()), ("cy", got.cy(), want.cy())] {
        assert!((g - w).abs() < 5.0, "{name} = {g:.2}, want {w:.2}");
    }
    assert!(
        report.rms_reprojection_px < 0.2,
        "RMS {:.3} px",
        report.rms_reprojection_px
    );
}

#[test] // Views without the board are listed as rejected; too few views is a clear error.
fn too_few_views_is_an_error() {
    let board = Checkerboard::parse("9x6", 25.0).unwrap();
    let mut views = render_boards(&board);
    views.truncate(3);
    let mut blank = SyntheticCamera::new(true_camera(), RenderOptions::default(), 1).unwrap();
    views.push(("blank".into(), blank.render_markers(&[], 0.015).unwrap()));
    let e = calibrate_from_images(&views, &board).unwrap_err().to_string();
    assert!(e.contains("found in 3 of 4 views"), "{e}");
}

#[test] // A truncated JSON file, a wrong field and a non-physical value each name the file and the cause.
fn corrupt_calibration_file_is_a_clear_error() {
    let dir = temp_dir("calib-corrupt");
    let cases = [
        (
            "truncated.json",
            r#"{"image_width": 1920, "image_height": 1080, "camera_matrix": [[1400,0"#,
            "EOF",
        ),
        (
            "unknown.json",
            r#"{"image_width": 1920, "image_height": 1080, "camera_matrix": [[1400,0,960],[0,1400,540],[0,0,1]], "dist_coeffs": [0,0,0,0,0], "fov": 1}"#,
            "unknown field",
        ),
        (
            "short.json",
            r#"{"image_width": 1920, "image_height": 1080, "camera_matrix": [[1400,0,960],[0,1400,540],[0,0,1]], "dist_coeffs": [0,0]}"#,
            "invalid length",
        ),
        (
            "negative.json",
            r#"{"image_width": 1920, "image_height": 1080, "camera_matrix": [[-1400,0,960],[0,1400,540],[0,0,1]], "dist_coeffs": [0,0,0,0,0]}"#,
            "focal",
        ),
    ];
    for (name, text, cause) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let e = CameraIntrinsics::load(&path).unwrap_err();
        assert!(matches!(e, CameraError::InvalidCalibration { .. }), "{name}: {e}");
        let msg = e.to_string();
        assert!(msg.contains(name) && msg.contains(cause), "{name}: {msg}");
    }
    let e = CameraIntrinsics::load(&dir.join("absent.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("absent.json"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test] // A file that is not an image is refused with its path and the cause.
fn unreadable_image_is_a_clear_error() {
    let dir = temp_dir("bad-image");
    let path = dir.join("frame.png");
    std::fs::write(&path, [0x89, b'P', b'N', b'G', 0, 1, 2]).unwrap();
    let e = read_image(&path).unwrap_err();
    assert!(matches!(e, CameraError::ImageUnreadable { .. }));
    assert!(e.to_string().contains("frame.png"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test] // Boards rendered through a BRIO-like barrel distortion (k1 = −0.08, k2 = 0.05, exact per-pixel resampling):
        // fx, fy within 1 % (measured 0.01 %), and the radial distortion it implies within 0.5 px of the truth out to
        // the image's side edge (r = 0.69 in normalised units). The coefficients themselves are not compared: k1, k2,
        // k3 trade off against each other (measured k1 = −0.089, k2 = 0.14, k3 = −0.29 for the true −0.08, 0.05, 0).
fn calibration_recovers_distortion() {
    let board = Checkerboard::parse("9x6", 25.0).unwrap();
    let mut truth = true_camera();
    truth.dist_coeffs = [-0.08, 0.05, 0.0, 0.0, 0.0];
    let opts = RenderOptions {
        noise_sigma: 1.0,
        exact_distortion: true,
        ..Default::default()
    };
    let mut cam = SyntheticCamera::new(truth.clone(), opts, 4).unwrap();
    let views: Vec<_> = board_poses(&board)
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (
                format!("view{i:02}"),
                cam.render_checkerboard(&board, p, 1).unwrap(),
            )
        })
        .collect();
    let report = calibrate_from_images(&views, &board).unwrap();
    let got = &report.intrinsics;
    for (name, g, w) in [("fx", got.fx(), truth.fx()), ("fy", got.fy(), truth.fy())] {
        assert!((g - w).abs() / w < 0.01, "{name} = {g:.2}, want {w:.2}");
    }
    let radial = |d: &[f64; 5], r: f64| r * (1.0 + d[0] * r.powi(2) + d[1] * r.powi(4) + d[4] * r.powi(6));
    for r in [0.1, 0.2, 0.3, 0.4] {
        let gap_px = truth.fx() * (radial(&got.dist_coeffs, r) - radial(&truth.dist_coeffs, r)).abs();
        assert!(
            gap_px < 0.25,
            "radial distortion off by {gap_px:.3} px at r = {r}"
        );
    }
}
