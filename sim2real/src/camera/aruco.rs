//! ArUco marker tracking: DICT_4X4_50 detection, pose per marker by solvePnP (IPPE_SQUARE), and the
//! linkage poses expressed in the base marker's frame.
//!
//! Marker id k sits on linkage k (0 = the base ring, 1–4 = the disks at s = 0.25 … 1). Frames follow
//! OpenCV's marker convention: origin at the marker centre, x to the right, y up, z out of the face.
//! A marker that is not seen is `None`, never invented; without the base marker a frame has no base and
//! no linkage pose is reported.

use nalgebra::{Isometry3, Vector3};
use opencv::aruco;
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Point3f, Ptr, Vector};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

use super::calibration::CameraIntrinsics;
use super::edge_refine::refine_corners_by_edges;
use super::error::{CameraError, CameraResult, OpenCvContext};
use super::geometry::{pose_from_matrix, pose_from_rvec_tvec, vec3_from_mat};
use super::source::to_gray;

pub use crate::markers::{BASE_MARKER_ID, DEFAULT_MARKER_SIDE_M, LINKAGE_COUNT};
/// Default `subpix` half-window (px): a 15 mm marker at 0.6 m with fx = 1400 px has 5.8 px cells.
pub const DEFAULT_SUBPIX_HALF_WINDOW_PX: u32 = 3;

/// How the detector refines the four corners of a marker (OpenCV's `CORNER_REFINE_*`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum CornerRefinement {
    /// Integer-pixel contour corners (fastest, least accurate).
    None,
    /// `cornerSubPix` on the image around each corner.
    Subpix,
    /// Line fits to the four edges of the contour, corners at their intersections.
    Contour,
    /// The AprilTag quad fit (edge-based, on a decimated image).
    Apriltag,
    /// Lines fitted to the four outer edges at sub-pixel precision, corners at their intersections
    /// ([`super::edge_refine`]); falls back to `subpix` corners for a marker whose edges cannot be fitted.
    #[default]
    EdgeLines,
}

impl CornerRefinement {
    fn opencv_flag(self) -> i32 {
        match self {
            Self::None => aruco::CORNER_REFINE_NONE,
            Self::Subpix | Self::EdgeLines => aruco::CORNER_REFINE_SUBPIX,
            Self::Contour => aruco::CORNER_REFINE_CONTOUR,
            Self::Apriltag => aruco::CORNER_REFINE_APRILTAG,
        }
    }
}

/// The fixed transform from the base marker's frame to the model's base frame, `model_from_base_marker`:
/// a 4×4 homogeneous matrix (rows) or a rotation vector (rad) plus translation (m).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged, deny_unknown_fields)]
pub enum FrameTransform {
    /// Homogeneous 4×4 matrix, row by row (translation in m).
    Matrix {
        /// The rows of the matrix.
        matrix: [[f64; 4]; 4],
    },
    /// Rotation vector (axis × angle, rad) and translation (m).
    RotationVector {
        /// Axis × angle (rad).
        rotation_vector_rad: [f64; 3],
        /// Translation (m).
        translation_m: [f64; 3],
    },
}

impl Default for FrameTransform {
    /// The identity: the model frame is the base marker's frame.
    fn default() -> Self {
        Self::RotationVector {
            rotation_vector_rad: [0.0; 3],
            translation_m: [0.0; 3],
        }
    }
}

impl FrameTransform {
    /// The transform as a pose; a matrix that is not a rigid transform is refused.
    pub fn to_pose(&self) -> CameraResult<Isometry3<f64>> {
        match self {
            Self::Matrix { matrix } => pose_from_matrix(matrix),
            Self::RotationVector {
                rotation_vector_rad,
                translation_m,
            } => {
                if rotation_vector_rad
                    .iter()
                    .chain(translation_m)
                    .any(|v| !v.is_finite())
                {
                    return Err(CameraError::InvalidInput(
                        "base-to-model transform has a non-finite entry".into(),
                    ));
                }
                Ok(pose_from_rvec_tvec(*rotation_vector_rad, *translation_m))
            }
        }
    }
}

/// Tracker settings. Defaults are the thesis setup.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// Side of the black square of each marker (m). Default 0.015 (thesis).
    pub marker_side_m: f64,
    /// Transform from the base marker's frame to the model's base frame. Default identity.
    pub model_from_base_marker: FrameTransform,
    /// Corner refinement of the detector. Default `edge_lines`.
    pub corner_refinement: CornerRefinement,
    /// Half-width of the `subpix` search window (px); keep it under one marker cell so the interior
    /// bits do not pull the corner. Default 3 (OpenCV's 5 is for larger markers than 15 mm at 0.5 m).
    pub subpix_half_window_px: u32,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            marker_side_m: DEFAULT_MARKER_SIDE_M,
            model_from_base_marker: FrameTransform::default(),
            corner_refinement: CornerRefinement::default(),
            subpix_half_window_px: DEFAULT_SUBPIX_HALF_WINDOW_PX,
        }
    }
}

/// One detected marker with its pose in the camera frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerDetection {
    /// The dictionary id.
    pub id: u32,
    /// The four image corners (px), clockwise from the marker's top-left.
    pub corners_px: [[f32; 2]; 4],
    /// Pose of the marker in the camera frame (OpenCV camera: x right, y down, z forward).
    pub camera_from_marker: Isometry3<f64>,
    /// RMS distance between the detected corners and the reprojected model corners (px).
    pub reprojection_rms_px: f64,
}

/// What a frame tells about the base marker.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameStatus {
    /// No marker of the dictionary was detected at all.
    Empty,
    /// Markers were seen but not the base marker: the frame has no base, no linkage pose is given.
    NoBase,
    /// The base marker was seen: linkage poses are in its frame.
    Ok,
}

/// The result of tracking one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackedFrame {
    /// Every marker detected with a linkage id (0..5) seen exactly once, in id order.
    pub detections: Vec<MarkerDetection>,
    /// Pose of linkage k's marker in the base marker's frame (`base_from_marker`); `None` if it was not seen
    /// or the base was not seen. Entry 0 is the identity whenever the base is seen.
    pub linkages: [Option<Isometry3<f64>>; LINKAGE_COUNT],
    /// Whether the base was seen.
    pub status: FrameStatus,
    /// Detected ids outside 0..5 (other markers in view), ignored.
    pub foreign_ids: Vec<u32>,
    /// Linkage ids detected more than once in the frame: ambiguous, so reported missing.
    pub duplicate_ids: Vec<u32>,
}

impl TrackedFrame {
    /// Linkage ids (0..5) with no pose in this frame.
    pub fn missing_ids(&self) -> Vec<usize> {
        (0..LINKAGE_COUNT)
            .filter(|&k| self.linkages[k].is_none())
            .collect()
    }
}

/// Expresses base-marker-frame poses in the model frame: `model_from_marker = model_from_base · base_from_marker`.
pub fn to_model_frame(model_from_base: &Isometry3<f64>, base_from_marker: &Isometry3<f64>) -> Isometry3<f64> {
    model_from_base * base_from_marker
}

/// Detects DICT_4X4_50 markers and estimates their poses with one camera calibration.
pub struct MarkerTracker {
    intrinsics: CameraIntrinsics,
    camera_matrix: Mat,
    dist_coeffs: Mat,
    dictionary: Ptr<aruco::Dictionary>,
    parameters: Ptr<aruco::DetectorParameters>,
    object_points: Vector<Point3f>,
    config: TrackerConfig,
    model_from_base: Isometry3<f64>,
}

/// The ArUco dictionary of the project, DICT_4X4_50 (thesis §V).
pub fn dictionary() -> CameraResult<Ptr<aruco::Dictionary>> {
    aruco::get_predefined_dictionary(aruco::PREDEFINED_DICTIONARY_NAME::DICT_4X4_50)
        .ctx("loading DICT_4X4_50")
}

/// The marker's corners in its own frame (m), in the order IPPE_SQUARE requires: top-left, top-right,
/// bottom-right, bottom-left = (−h, h), (h, h), (h, −h), (−h, −h) with h = side / 2, z = 0.
pub fn marker_object_points(side_m: f64) -> [Vector3<f64>; 4] {
    let h = side_m / 2.0;
    [
        Vector3::new(-h, h, 0.0),
        Vector3::new(h, h, 0.0),
        Vector3::new(h, -h, 0.0),
        Vector3::new(-h, -h, 0.0),
    ]
}

impl MarkerTracker {
    /// A tracker for one calibrated camera; the configuration is validated here.
    pub fn new(intrinsics: CameraIntrinsics, config: TrackerConfig) -> CameraResult<Self> {
        intrinsics
            .validate()
            .map_err(|reason| CameraError::InvalidCalibration { path: None, reason })?;
        if !(config.marker_side_m.is_finite() && config.marker_side_m > 0.0) {
            return Err(CameraError::InvalidInput(format!(
                "marker side {} m must be positive",
                config.marker_side_m
            )));
        }
        let model_from_base = config.model_from_base_marker.to_pose()?;
        let mut parameters = aruco::DetectorParameters::create().ctx("creating detector parameters")?;
        if config.subpix_half_window_px == 0 {
            return Err(CameraError::InvalidInput(
                "subpix_half_window_px must be ≥ 1".into(),
            ));
        }
        parameters.set_corner_refinement_method(config.corner_refinement.opencv_flag());
        parameters.set_corner_refinement_win_size(config.subpix_half_window_px as i32);
        let object_points = marker_object_points(config.marker_side_m)
            .iter()
            .map(|p| Point3f::new(p.x as f32, p.y as f32, p.z as f32))
            .collect();
        Ok(Self {
            camera_matrix: intrinsics.camera_matrix_mat()?,
            dist_coeffs: intrinsics.dist_coeffs_mat()?,
            intrinsics,
            dictionary: dictionary()?,
            parameters,
            object_points,
            config,
            model_from_base,
        })
    }

    /// The settings in use.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// `model_from_base_marker` as a pose.
    pub fn model_from_base(&self) -> &Isometry3<f64> {
        &self.model_from_base
    }

    /// Detects markers in an image (grey or BGR, the calibrated size) and estimates each pose in the camera frame.
    /// Returns every dictionary marker found (any id) with a usable pose, in detection order.
    pub fn detect(&self, image: &Mat) -> CameraResult<Vec<MarkerDetection>> {
        self.intrinsics.check_image_size(image)?;
        let gray = to_gray(image)?;
        let mut corners = Vector::<Vector<Point2f>>::new();
        let mut ids = Vector::<i32>::new();
        let mut rejected = Vector::<Vector<Point2f>>::new();
        aruco::detect_markers(
            &gray,
            &self.dictionary,
            &mut corners,
            &mut ids,
            &self.parameters,
            &mut rejected,
        )
        .ctx("detecting markers")?;
        let mut out = Vec::with_capacity(ids.len());
        for (id, c) in ids.iter().zip(corners.iter()) {
            out.extend(self.estimate_pose(&gray, id as u32, &c)?);
        }
        Ok(out)
    }

    /// The marker's pose from its corners; `None` when solvePnP finds no usable pose (the marker is then missing).
    fn estimate_pose(
        &self,
        gray: &Mat,
        id: u32,
        corners: &Vector<Point2f>,
    ) -> CameraResult<Option<MarkerDetection>> {
        let mut refined = [[0.0f32; 2]; 4];
        for (r, c) in refined.iter_mut().zip(corners.iter()) {
            *r = [c.x, c.y];
        }
        if self.config.corner_refinement == CornerRefinement::EdgeLines {
            refine_corners_by_edges(gray, &mut refined)?;
        }
        let corners: Vector<Point2f> = refined.iter().map(|c| Point2f::new(c[0], c[1])).collect();
        let corners = &corners;
        let (mut rvec, mut tvec) = (Mat::default(), Mat::default());
        let ok = calib3d::solve_pnp(
            &self.object_points,
            corners,
            &self.camera_matrix,
            &self.dist_coeffs,
            &mut rvec,
            &mut tvec,
            false,
            calib3d::SOLVEPNP_IPPE_SQUARE,
        )
        .ctx("estimating a marker pose (solvePnP IPPE_SQUARE)")?;
        if !ok {
            return Ok(None);
        }
        let (r, t) = (vec3_from_mat(&rvec)?, vec3_from_mat(&tvec)?);
        // A pose that is not finite, or puts the marker behind the camera, is no measurement.
        if r.iter().chain(&t).any(|v| !v.is_finite()) || t[2] <= 0.0 {
            return Ok(None);
        }
        let mut projected = Vector::<Point2f>::new();
        calib3d::project_points_def(
            &self.object_points,
            &rvec,
            &tvec,
            &self.camera_matrix,
            &self.dist_coeffs,
            &mut projected,
        )
        .ctx("reprojecting marker corners")?;
        let mut corners_px = [[0.0f32; 2]; 4];
        let mut sq = 0.0;
        for (i, (c, p)) in corners.iter().zip(projected.iter()).enumerate() {
            corners_px[i] = [c.x, c.y];
            sq += ((c.x - p.x) as f64).powi(2) + ((c.y - p.y) as f64).powi(2);
        }
        Ok(Some(MarkerDetection {
            id,
            corners_px,
            camera_from_marker: pose_from_rvec_tvec(r, t),
            reprojection_rms_px: (sq / 4.0).sqrt(),
        }))
    }

    /// Tracks one frame: detections, and linkage poses in the base marker's frame (see [`TrackedFrame`]).
    pub fn track(&self, image: &Mat) -> CameraResult<TrackedFrame> {
        Ok(assemble_frame(self.detect(image)?))
    }
}

/// Groups detections by linkage id and expresses them in the base marker's frame.
pub fn assemble_frame(all: Vec<MarkerDetection>) -> TrackedFrame {
    let status_empty = all.is_empty();
    let mut counts = [0usize; LINKAGE_COUNT];
    let mut foreign_ids = Vec::new();
    for d in &all {
        match counts.get_mut(d.id as usize) {
            Some(n) => *n += 1,
            None => foreign_ids.push(d.id),
        }
    }
    let duplicate_ids: Vec<u32> = (0..LINKAGE_COUNT)
        .filter(|&k| counts[k] > 1)
        .map(|k| k as u32)
        .collect();
    let mut detections: Vec<MarkerDetection> = all
        .into_iter()
        .filter(|d| (d.id as usize) < LINKAGE_COUNT && counts[d.id as usize] == 1)
        .collect();
    detections.sort_by_key(|d| d.id);
    let mut linkages = [None; LINKAGE_COUNT];
    let base = detections
        .iter()
        .find(|d| d.id as usize == BASE_MARKER_ID)
        .map(|d| d.camera_from_marker);
    let status = match base {
        _ if status_empty => FrameStatus::Empty,
        None => FrameStatus::NoBase,
        Some(camera_from_base) => {
            let base_from_camera: Isometry3<f64> = camera_from_base.inverse();
            for d in &detections {
                linkages[d.id as usize] = Some(base_from_camera * d.camera_from_marker);
            }
            FrameStatus::Ok
        }
    };
    TrackedFrame {
        detections,
        linkages,
        status,
        foreign_ids,
        duplicate_ids,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn detection(id: u32, x: f64) -> MarkerDetection {
        MarkerDetection {
            id,
            corners_px: [[0.0; 2]; 4],
            camera_from_marker: pose_from_rvec_tvec([0.0, 0.0, 0.0], [x, 0.0, 0.5]),
            reprojection_rms_px: 0.0,
        }
    }

    #[test] // Base at x = 0.1 m, marker 2 at x = 0.3 m (same orientation) → marker 2 at +0.2 m in the base frame.
    fn linkages_are_relative_to_the_base() {
        let f = assemble_frame(vec![detection(2, 0.3), detection(0, 0.1), detection(17, 0.0)]);
        assert_eq!(f.status, FrameStatus::Ok);
        assert_relative_eq!(
            f.linkages[2].unwrap().translation.vector,
            Vector3::new(0.2, 0.0, 0.0),
            epsilon = 1e-12
        );
        assert_eq!(f.missing_ids(), vec![1, 3, 4]);
        assert_eq!(f.foreign_ids, vec![17]);
    }

    #[test] // Without the base nothing is reported; a duplicated id is reported missing, not picked.
    fn no_base_and_duplicates() {
        let f = assemble_frame(vec![detection(2, 0.3), detection(3, 0.1)]);
        assert_eq!(f.status, FrameStatus::NoBase);
        assert_eq!(f.missing_ids(), vec![0, 1, 2, 3, 4]);
        let f = assemble_frame(vec![detection(0, 0.0), detection(3, 0.1), detection(3, 0.2)]);
        assert_eq!(f.duplicate_ids, vec![3]);
        assert!(f.linkages[3].is_none());
        assert_eq!(assemble_frame(vec![]).status, FrameStatus::Empty);
    }

    #[test] // Both transform forms parse from JSON; a quarter turn about z maps base x to model y.
    fn frame_transform_forms() {
        let t: FrameTransform = serde_json::from_str(
            r#"{"rotation_vector_rad": [0, 0, 1.5707963267948966], "translation_m": [0, 0, 0.01]}"#,
        )
        .unwrap();
        let p = t.to_pose().unwrap() * nalgebra::Point3::new(1.0, 0.0, 0.0);
        assert_relative_eq!(p.coords, Vector3::new(0.0, 1.0, 0.01), epsilon = 1e-12);
        let m: FrameTransform =
            serde_json::from_str(r#"{"matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0.02],[0,0,0,1]]}"#).unwrap();
        assert_relative_eq!(m.to_pose().unwrap().translation.vector.z, 0.02);
    }
}
