//! The `calibrate-camera` and `track` commands end to end on rendered image files.
#![cfg(feature = "camera")]

mod camera_common;

use camera_common::*;
use softrod_sim2real::camera::cli::{run_calibrate_camera, run_track, CalibrateCameraArgs, TrackArgs};
use softrod_sim2real::camera::{
    CameraIntrinsics, Checkerboard, FrameStatus, MarkerPlacement, RenderOptions, SyntheticCamera,
};

fn write_png(path: &std::path::Path, image: &opencv::core::Mat) {
    opencv::imgcodecs::imwrite(path.to_str().unwrap(), image, &opencv::core::Vector::new()).unwrap();
}

fn track_args(image: std::path::PathBuf, calibration: std::path::PathBuf) -> TrackArgs {
    TrackArgs {
        image: Some(image),
        video: None,
        device: None,
        calibration,
        marker_mm: 15.0,
        window_s: 1.0,
        rate_hz: 10.0,
        json: true,
        config: None,
        windows: 1,
    }
}

#[test] // `track --image DIR --json` over 10 rendered frames (σ = 2) prints one window whose linkage positions are
        // within 1 mm of the truth (in mm, base-marker frame), with marker 3 not rendered → `missing_ids: [3]`.
fn track_prints_positions_and_missing_ids() {
    let dir = temp_dir("cli-track");
    let mut cam = SyntheticCamera::brio_like(
        RenderOptions {
            noise_sigma: 2.0,
            ..Default::default()
        },
        31,
    )
    .unwrap();
    cam.intrinsics().save(&dir.join("calib.json")).unwrap();
    let all = oblique_rod_scene(3.0, 0.5);
    let truth = truth_in_base(&all);
    let shown: Vec<MarkerPlacement> = all.iter().copied().filter(|m| m.id != 3).collect();
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    for i in 0..10 {
        write_png(
            &frames.join(format!("f{i:02}.png")),
            &cam.render_markers(&shown, MARKER_SIDE_M).unwrap(),
        );
    }
    let mut out = Vec::new();
    let reports = run_track(&track_args(frames, dir.join("calib.json")), &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    assert_eq!(reports.len(), 1, "{text}");
    let line: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert_eq!(line["missing_ids"], serde_json::json!([3]));
    assert_eq!(line["frames"], 10);
    assert_eq!(line["status"], "ok");
    for l in line["linkages"].as_array().unwrap() {
        let k = l["id"].as_u64().unwrap() as usize;
        assert_eq!(l["seen"], 10);
        for a in 0..3 {
            let got = l["position_mm"][a].as_f64().unwrap();
            let want = truth[k].translation.vector[a] * 1e3;
            assert!(
                (got - want).abs() < 1.0,
                "linkage {k} axis {a}: {got:.3} mm vs {want:.3} mm"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test] // An image with no markers reports the window `empty` with every id missing.
fn track_flags_an_empty_image() {
    let dir = temp_dir("cli-empty");
    let mut cam = SyntheticCamera::brio_like(RenderOptions::default(), 32).unwrap();
    cam.intrinsics().save(&dir.join("calib.json")).unwrap();
    write_png(
        &dir.join("blank.png"),
        &cam.render_markers(&[], MARKER_SIDE_M).unwrap(),
    );
    let mut out = Vec::new();
    let mut args = track_args(dir.join("blank.png"), dir.join("calib.json"));
    args.json = false;
    let reports = run_track(&args, &mut out).unwrap();
    assert_eq!(reports[0].status, FrameStatus::Empty);
    assert_eq!(reports[0].missing_ids, vec![0, 1, 2, 3, 4]);
    let text = String::from_utf8(out).unwrap();
    assert!(
        text.contains("EMPTY") && text.contains("missing ids: 0, 1, 2, 3, 4"),
        "{text}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test] // `calibrate-camera` on 12 rendered board images writes a calibration whose fx is within 1 % of 1400 px.
fn calibrate_camera_writes_the_file() {
    let dir = temp_dir("cli-calib");
    let board = Checkerboard::parse("9x6", 25.0).unwrap();
    let truth = CameraIntrinsics::pinhole(1920, 1080, 1400.0);
    let opts = RenderOptions {
        noise_sigma: 1.0,
        apply_distortion: false,
        ..Default::default()
    };
    let mut cam = SyntheticCamera::new(truth.clone(), opts, 33).unwrap();
    let images = dir.join("boards");
    std::fs::create_dir_all(&images).unwrap();
    for i in 0..12 {
        let f = i as f64;
        let rot = nalgebra::UnitQuaternion::from_euler_angles(
            0.4 * (f * 0.9).sin(),
            0.4 * (f * 1.7 + 0.5).cos(),
            0.0,
        );
        let centre = nalgebra::Vector3::new(0.05 * (f * 1.3).cos(), 0.03 * (f * 0.7).sin(), 0.5 + 0.02 * f);
        let origin = centre - rot * nalgebra::Vector3::new(0.1, 0.0625, 0.0);
        let pose = nalgebra::Isometry3::from_parts(origin.into(), rot);
        write_png(
            &images.join(format!("b{i:02}.png")),
            &cam.render_checkerboard(&board, &pose, 1).unwrap(),
        );
    }
    let args = CalibrateCameraArgs {
        images,
        board: "9x6".into(),
        square_mm: 25.0,
        out: dir.join("calib.json"),
    };
    let mut out = Vec::new();
    run_calibrate_camera(&args, &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    assert!(
        text.contains("RMS reprojection error") && text.contains("fx = "),
        "{text}"
    );
    let saved = CameraIntrinsics::load(&dir.join("calib.json")).unwrap();
    assert!((saved.fx() - 1400.0).abs() / 1400.0 < 0.01, "fx = {}", saved.fx());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test] // `track --video` on a 12-frame MJPG AVI written by OpenCV at 20 fps, sampled at 10 Hz: 6 frames, one window,
        // every marker seen in all 6 (JPEG quality 95 keeps the edges; positions within 1 mm).
fn track_reads_a_video_file() {
    use opencv::videoio::{VideoWriter, VideoWriterTrait};
    let dir = temp_dir("cli-video");
    let mut cam = SyntheticCamera::brio_like(
        RenderOptions {
            noise_sigma: 2.0,
            ..Default::default()
        },
        34,
    )
    .unwrap();
    cam.intrinsics().save(&dir.join("calib.json")).unwrap();
    let markers = oblique_rod_scene(3.0, 0.5);
    let truth = truth_in_base(&markers);
    let path = dir.join("run.avi");
    let fourcc = VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let size = opencv::core::Size::new(1920, 1080);
    let mut writer = VideoWriter::new(path.to_str().unwrap(), fourcc, 20.0, size, false).unwrap();
    assert!(
        opencv::prelude::VideoWriterTraitConst::is_opened(&writer).unwrap(),
        "OpenCV cannot write MJPG AVI here"
    );
    for _ in 0..12 {
        writer
            .write(&cam.render_markers(&markers, MARKER_SIDE_M).unwrap())
            .unwrap();
    }
    writer.release().unwrap();
    let mut args = track_args(dir.join("unused"), dir.join("calib.json"));
    args.image = None;
    args.video = Some(path);
    let reports = run_track(&args, &mut Vec::new()).unwrap();
    assert_eq!(reports.len(), 1);
    assert_eq!(reports[0].frames, 6);
    assert!(reports[0].missing_ids.is_empty());
    for l in &reports[0].linkages {
        assert_eq!(l.seen, 6);
        for a in 0..3 {
            let want = truth[l.id].translation.vector[a] * 1e3;
            assert!(
                (l.position_mm[a] - want).abs() < 1.0,
                "linkage {} axis {a}: {:.3} vs {want:.3} mm",
                l.id,
                l.position_mm[a]
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test] // `--config` with `model_from_base_marker` = a quarter turn about z plus 10 mm along z: each linkage's
        // `model_position_mm` is (−y, x, z + 10) of its base-frame `position_mm` (to 1e-9 mm: one rigid transform in f64).
fn track_applies_the_model_transform() {
    let dir = temp_dir("cli-model");
    let mut cam = SyntheticCamera::brio_like(RenderOptions::default(), 35).unwrap();
    cam.intrinsics().save(&dir.join("calib.json")).unwrap();
    write_png(
        &dir.join("f.png"),
        &cam.render_markers(&oblique_rod_scene(3.0, 0.5), MARKER_SIDE_M)
            .unwrap(),
    );
    let config = r#"{"model_from_base_marker": {"rotation_vector_rad": [0, 0, 1.5707963267948966], "translation_m": [0, 0, 0.01]}}"#;
    std::fs::write(dir.join("tracker.json"), config).unwrap();
    let mut args = track_args(dir.join("f.png"), dir.join("calib.json"));
    args.config = Some(dir.join("tracker.json"));
    let reports = run_track(&args, &mut Vec::new()).unwrap();
    assert_eq!(reports[0].linkages.len(), 5);
    for l in &reports[0].linkages {
        let (p, m) = (l.position_mm, l.model_position_mm);
        let want = [-p[1], p[0], p[2] + 10.0];
        for a in 0..3 {
            assert!(
                (m[a] - want[a]).abs() < 1e-9,
                "linkage {}: {m:?} vs {want:?}",
                l.id
            );
        }
    }
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"marker_side": 0.015}"#).unwrap();
    args.config = Some(bad);
    let e = run_track(&args, &mut Vec::new()).unwrap_err().to_string();
    assert!(e.contains("bad.json") && e.contains("unknown field"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
