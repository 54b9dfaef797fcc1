//! A [`FrameSource`] that films the digital twin of the emulated arm: it reads where the emulated motors
//! actually are, turns their ticks into tendon free-length changes (the zero calibration), solves the twin
//! rod's static configuration under gravity ([`crate::emulated::twin`]) and renders its ArUco markers with
//! the [`SyntheticCamera`]. The tracker then runs on images of wherever the motors moved the rod; nothing
//! tells it the answer.
//!
//! Scene (docs/hardware.md, "Camera"): the camera looks along world +y at the straight rod's markers from
//! [`TWIN_CAMERA_DISTANCE_M`], image-up = world +z. Marker k is mounted on linkage k facing the camera (its
//! z axis along the rod's −y), its x axis along the rod, then tilted [`MARKER_MOUNT_OBLIQUE_RAD`] about its x
//! and y axes: docs/hardware.md recommends oblique markers (a square-on 15 mm marker has an ill-conditioned tilt).

use std::sync::Arc;
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::aruco::{FrameTransform, LINKAGE_COUNT};
use super::error::{CameraError, CameraResult};
use super::geometry::rvec_tvec_from_pose;
use super::source::{Frame, FrameSource};
use super::synthetic::{camera_viewing, MarkerPlacement, SyntheticCamera};
use crate::calib::Calibration;
use crate::emulated::twin::RodTwin;
use crate::emulated::EmulatedBus;

/// Camera distance from the straight rod's marker centroid (m): 0.5 m, as the thesis setup (markers ≈ 42 px).
pub const TWIN_CAMERA_DISTANCE_M: f64 = 0.5;
/// Obliquity of each mounted marker about its x and y axes (rad); as in the camera tests (0.4 rad ≈ 23°).
pub const MARKER_MOUNT_OBLIQUE_RAD: f64 = 0.4;

/// The emulated arm filmed: emulated motors → twin rod → rendered markers.
pub struct TwinCamera {
    bus: Arc<EmulatedBus>,
    calibration: Calibration,
    twin: RodTwin,
    camera: SyntheticCamera,
    camera_from_world: Isometry3<f64>,
    mount: Isometry3<f64>,
    marker_side_m: f64,
    hidden: Vec<u32>,
    index: u64,
}

impl TwinCamera {
    /// Films `twin` (markers at linkages 0..5) driven by the motors of `bus` through `calibration`.
    pub fn new(
        bus: Arc<EmulatedBus>,
        calibration: Calibration,
        twin: RodTwin,
        camera: SyntheticCamera,
        marker_side_m: f64,
    ) -> CameraResult<Self> {
        let straight = twin.marker_poses();
        if straight.len() != LINKAGE_COUNT {
            return Err(CameraError::InvalidInput(format!(
                "the twin has {} markers; the tracker expects {LINKAGE_COUNT} (base ring + 4 disks)",
                straight.len()
            )));
        }
        let points: Vec<Vector3<f64>> = straight.iter().map(|p| p.pos).collect();
        let camera_from_world =
            camera_viewing(&points, TWIN_CAMERA_DISTANCE_M, &Vector3::y(), &Vector3::z())?;
        // Marker axes in the rod's frame: x along the rod, z along −y (towards the camera), y = z × x = +z.
        let facing = Rotation3::from_basis_unchecked(&[Vector3::x(), Vector3::z(), -Vector3::y()]);
        let tilt = UnitQuaternion::from_euler_angles(MARKER_MOUNT_OBLIQUE_RAD, MARKER_MOUNT_OBLIQUE_RAD, 0.0);
        let mount = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_rotation_matrix(&facing) * tilt,
        );
        Ok(Self {
            bus,
            calibration,
            twin,
            camera,
            camera_from_world,
            mount,
            marker_side_m,
            hidden: Vec::new(),
            index: 0,
        })
    }

    /// The transform from the base marker's frame to the model (world) frame, for the tracker's config:
    /// the base ring does not move, so this is the base marker's mounted pose.
    pub fn model_from_base_marker(&self) -> FrameTransform {
        let base = Isometry3::from(self.straight_base()) * self.mount;
        let (r, t) = rvec_tvec_from_pose(&base);
        FrameTransform::RotationVector {
            rotation_vector_rad: r,
            translation_m: t,
        }
    }

    fn straight_base(&self) -> softrod_core::math::Pose {
        self.twin.marker_poses()[0]
    }

    /// Leaves marker `id` out of the images (fallen off, or hidden behind something).
    pub fn hide_marker(&mut self, id: u32) {
        if !self.hidden.contains(&id) {
            self.hidden.push(id);
        }
    }

    /// Shows marker `id` again.
    pub fn show_marker(&mut self, id: u32) {
        self.hidden.retain(|h| *h != id);
    }

    /// The twin (its latest configuration and tensions).
    pub fn twin(&self) -> &RodTwin {
        &self.twin
    }

    /// True marker centres (world, m) at the twin's latest configuration.
    pub fn true_marker_positions_m(&self) -> Vec<Vector3<f64>> {
        self.twin
            .marker_poses()
            .iter()
            .map(|p| Vector3::new(p.pos.x, p.pos.y, p.pos.z))
            .collect()
    }

    /// Moves the twin to the motors' present positions and renders the markers.
    pub fn render(&mut self) -> CameraResult<opencv::core::Mat> {
        let ids = self.calibration.ids();
        let ticks = ids
            .iter()
            .map(|&id| {
                self.bus
                    .motor(id)
                    .map(|m| m.present_ticks)
                    .ok_or_else(|| CameraError::InvalidInput(format!("motor {id} is not emulated")))
            })
            .collect::<CameraResult<Vec<i32>>>()?;
        let dl = self.calibration.length_changes_m(&ticks);
        self.twin
            .solve(&dl)
            .map_err(|e| CameraError::InvalidInput(e.to_string()))?;
        let placements: Vec<MarkerPlacement> = self
            .twin
            .marker_poses()
            .iter()
            .enumerate()
            .filter(|(k, _)| !self.hidden.contains(&(*k as u32)))
            .map(|(k, p)| MarkerPlacement {
                id: k as u32,
                camera_from_marker: self.camera_from_world * Isometry3::from(*p) * self.mount,
            })
            .collect();
        self.camera.render_markers(&placements, self.marker_side_m)
    }
}

impl FrameSource for TwinCamera {
    fn next_frame(&mut self) -> CameraResult<Frame> {
        let image = self.render()?;
        self.index += 1;
        Ok(Frame {
            image,
            captured_at: Instant::now(),
            index: self.index,
        })
    }

    fn latest_frame(&mut self, _max_age: Duration) -> CameraResult<Frame> {
        // Rendered on request: always fresh.
        self.next_frame()
    }

    fn name(&self) -> String {
        format!("digital twin of the emulated bus {}", self.bus.path().display())
    }
}
