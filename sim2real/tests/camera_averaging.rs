//! Temporal averaging over a window reduces the measurement noise of the linkage positions.
#![cfg(feature = "camera")]

mod camera_common;

use camera_common::*;
use softrod_sim2real::camera::averaging::{THESIS_RATE_HZ, THESIS_WINDOW_S};
use softrod_sim2real::camera::{
    MarkerTracker, RenderOptions, SyntheticCamera, TrackerConfig, WindowAverager,
};

/// Standard deviation of a sample of 3-vectors: sqrt(mean squared distance from their mean) (m).
fn spread(v: &[nalgebra::Vector3<f64>]) -> f64 {
    let mean = v.iter().sum::<nalgebra::Vector3<f64>>() / v.len() as f64;
    (v.iter().map(|x| (x - mean).norm_squared()).sum::<f64>() / v.len() as f64).sqrt()
}

#[test] // Strong noise (σ = 3 grey levels) at 0.6 m. Over 6 windows of the thesis' 1 s at 10 Hz (10 frames), the
        // spread of the window means of the tip (linkage 4) is below 0.6 × the spread of single frames (independent
        // noise gives 1/√10 ≈ 0.32; 0.6 leaves room for a sample of only 6 windows). Every window counts 10 frames.
fn window_average_reduces_noise() {
    let opts = RenderOptions {
        noise_sigma: 3.0,
        ..Default::default()
    };
    let mut cam = SyntheticCamera::brio_like(opts, 21).unwrap();
    let tracker = MarkerTracker::new(cam.intrinsics().clone(), TrackerConfig::default()).unwrap();
    let markers = oblique_rod_scene(3.0, 0.6);
    let frames_per_window = (THESIS_WINDOW_S * THESIS_RATE_HZ).round() as usize;
    let (mut singles, mut means) = (Vec::new(), Vec::new());
    for _ in 0..6 {
        let mut avg = WindowAverager::new(THESIS_WINDOW_S).unwrap();
        for i in 0..frames_per_window {
            let frame = tracker
                .track(&cam.render_markers(&markers, MARKER_SIDE_M).unwrap())
                .unwrap();
            singles.push(frame.linkages[4].unwrap().translation.vector);
            avg.push(i as f64 / THESIS_RATE_HZ, &frame).unwrap();
        }
        let a = avg.average();
        assert_eq!(a.frames, frames_per_window);
        let tip = a.linkages[4].as_ref().unwrap();
        assert_eq!(tip.seen, frames_per_window);
        means.push(tip.position_m);
    }
    let (s1, sw) = (spread(&singles), spread(&means));
    assert!(
        s1 > 1e-6,
        "single-frame spread {s1:e} m: the noise must be visible for the test to mean anything"
    );
    assert!(
        sw < 0.6 * s1,
        "window spread {:.4} mm vs single-frame {:.4} mm",
        sw * 1e3,
        s1 * 1e3
    );
}
