mod camera_common;

use camera_common::*;
use softrod_sim2real::camera::aruco::CornerRefinement;
use softrod_sim2real::camera::{FrameStatus, MarkerTracker, RenderOptions, SyntheticCamera, TrackerConfig};

#[test]
fn explore_errors() {
    for (refine, win) in [(CornerRefinement::Subpix, 3), (CornerRefinement::EdgeLines, 3)] {
    for distance in [0.5, 0.6] {
        for sigma in [0.0, 2.0] {
            let mut cam = SyntheticCamera::brio_like(RenderOptions { noise_sigma: sigma, ..Default::default() }, 1).unwrap();
            let t = MarkerTracker::new(cam.intrinsics().clone(), TrackerConfig { corner_refinement: refine, subpix_half_window_px: win, ..Default::default() }).unwrap();
            let (_, markers) = rod_scene(3.0, distance); let markers: Vec<_> = markers.into_iter().map(|m| tilted(m, 0.4, 0.4)).collect();
            let truth = truth_in_base(&markers);
            let mut worst = [0.0f64; 3];
            let mut worst_corner = 0.0f64;
            let mut worst_abs = 0.0f64;
            let mut worst_ang = 0.0f64;
            for _ in 0..10 {
                let img = cam.render_markers(&markers, MARKER_SIDE_M).unwrap();
                let f = t.track(&img).unwrap();
                assert_eq!(f.status, FrameStatus::Ok);
                for d in &f.detections {
                    let m = markers[d.id as usize].camera_from_marker;
                    for (i, c) in softrod_sim2real::camera::aruco::marker_object_points(MARKER_SIDE_M).iter().enumerate() {
                        let p = m * nalgebra::Point3::from(*c);
                        let (u, v) = (1400.0 * p.x / p.z + 960.0, 1400.0 * p.y / p.z + 540.0);
                        let e = ((d.corners_px[i][0] as f64 - u).powi(2) + (d.corners_px[i][1] as f64 - v).powi(2)).sqrt();
                        worst_corner = worst_corner.max(e);
                    }
                    worst_abs = worst_abs.max((d.camera_from_marker.translation.vector - m.translation.vector).norm() * 1e3);
                    worst_ang = worst_ang.max((d.camera_from_marker.rotation.inverse() * m.rotation).angle().to_degrees());
                }
                for k in 1..5 {
                    let got = f.linkages[k].unwrap().translation.vector;
                    let want = truth[k].translation.vector;
                    for a in 0..3 {
                        worst[a] = worst[a].max((got[a] - want[a]).abs() * 1e3);
                    }
                }
            }
            println!("{refine:?} w{win} d={distance} sigma={sigma} corner {worst_corner:.3}px abs {worst_abs:.2}mm ang {worst_ang:.2}deg  rel-in-base mm {worst:.2?}");
        }
    }
    }
}
