//! Camera intrinsics (pinhole + Brown–Conrady distortion), their JSON file, and checkerboard calibration.
//!
//! File format (pixels; distortion coefficients are OpenCV's, dimensionless):
//! `{"image_width": W, "image_height": H, "camera_matrix": [[fx,0,cx],[0,fy,cy],[0,0,1]],
//!   "dist_coeffs": [k1,k2,p1,p2,k3]}`.

use std::path::{Path, PathBuf};

use opencv::core::{Mat, Point2f, Point3f, Size, TermCriteria, TermCriteria_Type, Vector, CV_64F};
use opencv::prelude::*;
use opencv::{calib3d, imgproc};
use serde::{Deserialize, Serialize};

use super::error::{CameraError, CameraResult, OpenCvContext};
use super::source::{to_gray, FrameSource, ImageFiles};

/// Pinhole intrinsics and distortion of one camera at one resolution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraIntrinsics {
    /// Image width (px) the calibration holds for.
    pub image_width: u32,
    /// Image height (px).
    pub image_height: u32,
    /// K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] in pixels (zero skew).
    pub camera_matrix: [[f64; 3]; 3],
    /// [k1, k2, p1, p2, k3], OpenCV's radial/tangential model (dimensionless).
    pub dist_coeffs: [f64; 5],
}

impl CameraIntrinsics {
    /// An ideal pinhole camera with no distortion (`fx = fy = focal_px`) and the principal point at the centre.
    pub fn pinhole(image_width: u32, image_height: u32, focal_px: f64) -> Self {
        let (cx, cy) = (image_width as f64 / 2.0, image_height as f64 / 2.0);
        Self {
            image_width,
            image_height,
            camera_matrix: [[focal_px, 0.0, cx], [0.0, focal_px, cy], [0.0, 0.0, 1.0]],
            dist_coeffs: [0.0; 5],
        }
    }

    /// Focal length along x (px).
    pub fn fx(&self) -> f64 {
        self.camera_matrix[0][0]
    }
    /// Focal length along y (px).
    pub fn fy(&self) -> f64 {
        self.camera_matrix[1][1]
    }
    /// Principal point x (px).
    pub fn cx(&self) -> f64 {
        self.camera_matrix[0][2]
    }
    /// Principal point y (px).
    pub fn cy(&self) -> f64 {
        self.camera_matrix[1][2]
    }

    /// Checks that the values describe a usable camera: positive size and focal lengths, the principal
    /// point inside the image, the fixed entries of K in place, every number finite.
    pub fn validate(&self) -> Result<(), String> {
        const FIXED_ENTRY_TOL: f64 = 1e-9;
        if self.image_width == 0 || self.image_height == 0 {
            return Err(format!(
                "image size {}×{} must be positive",
                self.image_width, self.image_height
            ));
        }
        let k = &self.camera_matrix;
        if k.iter()
            .flatten()
            .chain(self.dist_coeffs.iter())
            .any(|v| !v.is_finite())
        {
            return Err("a camera_matrix or dist_coeffs entry is not finite".into());
        }
        if !(self.fx() > 0.0 && self.fy() > 0.0) {
            return Err(format!(
                "focal lengths fx = {}, fy = {} must be positive",
                self.fx(),
                self.fy()
            ));
        }
        let fixed = [(0, 1, 0.0), (1, 0, 0.0), (2, 0, 0.0), (2, 1, 0.0), (2, 2, 1.0)];
        for (i, j, want) in fixed {
            if (k[i][j] - want).abs() > FIXED_ENTRY_TOL {
                return Err(format!(
                    "camera_matrix[{i}][{j}] = {} must be {want} (form [[fx,0,cx],[0,fy,cy],[0,0,1]])",
                    k[i][j]
                ));
            }
        }
        let (w, h) = (self.image_width as f64, self.image_height as f64);
        if !(0.0..w).contains(&self.cx()) || !(0.0..h).contains(&self.cy()) {
            return Err(format!(
                "principal point ({}, {}) lies outside the {w}×{h} image",
                self.cx(),
                self.cy()
            ));
        }
        Ok(())
    }

    /// Reads and validates a calibration file; a corrupt or invalid file gives an error naming the file and cause.
    pub fn load(path: &Path) -> CameraResult<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| CameraError::Io {
            path: path.into(),
            source,
        })?;
        let invalid = |reason: String| CameraError::InvalidCalibration {
            path: Some(path.into()),
            reason,
        };
        let me: Self = serde_json::from_str(&text).map_err(|e| invalid(e.to_string()))?;
        me.validate().map_err(invalid)?;
        Ok(me)
    }

    /// Writes the calibration as pretty JSON (after validating it; atomically: temporary file + rename).
    pub fn save(&self, path: &Path) -> CameraResult<()> {
        self.validate()
            .map_err(|reason| CameraError::InvalidCalibration {
                path: Some(path.into()),
                reason,
            })?;
        let text = serde_json::to_string_pretty(self).expect("plain numbers always serialise");
        crate::output::write_atomically(path, (text + "\n").as_bytes()).map_err(|source| CameraError::Io {
            path: path.into(),
            source,
        })
    }

    /// K as a 3×3 `CV_64F` Mat.
    pub fn camera_matrix_mat(&self) -> CameraResult<Mat> {
        Mat::from_slice_2d(&self.camera_matrix).ctx("building the camera matrix")
    }

    /// The distortion coefficients as a 1×5 `CV_64F` Mat.
    pub fn dist_coeffs_mat(&self) -> CameraResult<Mat> {
        Mat::from_slice(&self.dist_coeffs)
            .and_then(|m| m.try_clone())
            .ctx("building the distortion vector")
    }

    /// Checks that an image has the size this calibration holds for.
    pub fn check_image_size(&self, image: &Mat) -> CameraResult<()> {
        let (w, h) = (image.cols() as u32, image.rows() as u32);
        if (w, h) != (self.image_width, self.image_height) {
            return Err(CameraError::InvalidInput(format!(
                "image is {w}×{h} px but the calibration is for {}×{} px",
                self.image_width, self.image_height
            )));
        }
        Ok(())
    }
}

/// A planar checkerboard: counts of *inner* corners (OpenCV's pattern size) and the square side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checkerboard {
    /// Inner corners per row (squares per row − 1).
    pub inner_cols: u32,
    /// Inner corners per column (squares per column − 1).
    pub inner_rows: u32,
    /// Side of one square (m).
    pub square_m: f64,
}

impl Checkerboard {
    /// Parses `COLSxROWS` (inner corners, e.g. `9x6`) and a square side in millimetres.
    pub fn parse(spec: &str, square_mm: f64) -> CameraResult<Self> {
        let bad = || {
            CameraError::InvalidInput(format!(
                "board '{spec}' is not COLSxROWS of inner corners, e.g. 9x6"
            ))
        };
        let (c, r) = spec
            .to_ascii_lowercase()
            .split_once('x')
            .map(|(c, r)| (c.trim().to_string(), r.trim().to_string()))
            .ok_or_else(bad)?;
        let (inner_cols, inner_rows) = (c.parse().map_err(|_| bad())?, r.parse().map_err(|_| bad())?);
        let board = Self {
            inner_cols,
            inner_rows,
            square_m: square_mm / 1000.0,
        };
        board.validate()?;
        Ok(board)
    }

    /// Needs at least 2×2 inner corners and a positive finite square side.
    pub fn validate(&self) -> CameraResult<()> {
        if self.inner_cols < 2 || self.inner_rows < 2 {
            return Err(CameraError::InvalidInput(format!(
                "board {}x{} needs at least 2x2 inner corners",
                self.inner_cols, self.inner_rows
            )));
        }
        if !(self.square_m.is_finite() && self.square_m > 0.0) {
            return Err(CameraError::InvalidInput(format!(
                "square side {} m must be positive",
                self.square_m
            )));
        }
        Ok(())
    }

    /// The inner corners in the board frame (z = 0), row by row as OpenCV orders them (m).
    pub fn object_points(&self) -> Vector<Point3f> {
        let s = self.square_m as f32;
        (0..self.inner_rows)
            .flat_map(|r| (0..self.inner_cols).map(move |c| Point3f::new(c as f32 * s, r as f32 * s, 0.0)))
            .collect()
    }

    fn pattern_size(&self) -> Size {
        Size::new(self.inner_cols as i32, self.inner_rows as i32)
    }
}

/// Outcome of a checkerboard calibration.
#[derive(Clone, Debug)]
pub struct CalibrationReport {
    /// The estimated intrinsics.
    pub intrinsics: CameraIntrinsics,
    /// RMS reprojection error over all corners of all used views (px), as `calibrateCamera` returns it.
    pub rms_reprojection_px: f64,
    /// Number of views whose corners were found and used.
    pub views_used: usize,
    /// Labels of the views in which the board was not found.
    pub views_rejected: Vec<String>,
}

/// Fewest views a calibration accepts: fx, fy, cx, cy, 5 distortion terms and 6 per view need well over 3.
pub const MIN_CALIBRATION_VIEWS: usize = 5;

/// Finds the board's inner corners in one grey or colour image, refined to sub-pixel; `None` if not found.
pub fn find_board_corners(image: &Mat, board: &Checkerboard) -> CameraResult<Option<Vector<Point2f>>> {
    /// cornerSubPix search half-window (px) and stop criteria (OpenCV's calibration sample uses 11 px, 30 it, 1e-3 px... we use 0.001 px).
    const SUBPIX_HALF_WINDOW_PX: i32 = 5;
    const SUBPIX_MAX_ITER: i32 = 50;
    const SUBPIX_EPS_PX: f64 = 1e-3;
    let gray = to_gray(image)?;
    let mut corners = Vector::<Point2f>::new();
    let flags = calib3d::CALIB_CB_ADAPTIVE_THRESH | calib3d::CALIB_CB_NORMALIZE_IMAGE;
    let found = calib3d::find_chessboard_corners(&gray, board.pattern_size(), &mut corners, flags)
        .ctx("finding checkerboard corners")?;
    if !found {
        return Ok(None);
    }
    let criteria = TermCriteria::new(
        TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
        SUBPIX_MAX_ITER,
        SUBPIX_EPS_PX,
    )
    .ctx("building corner criteria")?;
    let win = Size::new(SUBPIX_HALF_WINDOW_PX, SUBPIX_HALF_WINDOW_PX);
    imgproc::corner_sub_pix(&gray, &mut corners, win, Size::new(-1, -1), criteria)
        .ctx("refining checkerboard corners")?;
    Ok(Some(corners))
}

/// Calibrates from labelled images of a checkerboard (labels name rejected views in the report).
/// All images must have the same size. Needs at least [`MIN_CALIBRATION_VIEWS`] views with the board found.
pub fn calibrate_from_images(
    images: &[(String, Mat)],
    board: &Checkerboard,
) -> CameraResult<CalibrationReport> {
    board.validate()?;
    let mut object_points = Vector::<Vector<Point3f>>::new();
    let mut image_points = Vector::<Vector<Point2f>>::new();
    let mut rejected = Vec::new();
    let mut size: Option<Size> = None;
    for (label, image) in images {
        let this = image.size().ctx("reading image size")?;
        match size {
            Some(s) if s != this => {
                return Err(CameraError::CalibrationFailed {
                    reason: format!(
                        "{label} is {}×{} px, the first view is {}×{} px",
                        this.width, this.height, s.width, s.height
                    ),
                })
            }
            _ => size = Some(this),
        }
        match find_board_corners(image, board)? {
            Some(corners) => {
                object_points.push(board.object_points());
                image_points.push(corners);
            }
            None => rejected.push(label.clone()),
        }
    }
    let used = image_points.len();
    if used < MIN_CALIBRATION_VIEWS {
        return Err(CameraError::CalibrationFailed {
            reason: format!(
                "the {}x{} board was found in {used} of {} views; at least {MIN_CALIBRATION_VIEWS} are needed",
                board.inner_cols,
                board.inner_rows,
                images.len()
            ),
        });
    }
    let size = size.expect("at least one view was used");
    let mut k = Mat::default();
    let mut d = Mat::default();
    let (mut rvecs, mut tvecs) = (Vector::<Mat>::new(), Vector::<Mat>::new());
    let criteria = TermCriteria::new(
        TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
        100,
        f64::EPSILON,
    )
    .ctx("building calibration criteria")?;
    let rms = calib3d::calibrate_camera(
        &object_points,
        &image_points,
        size,
        &mut k,
        &mut d,
        &mut rvecs,
        &mut tvecs,
        0,
        criteria,
    )
    .ctx("calibrating the camera")?;
    let intrinsics = intrinsics_from_mats(size, &k, &d)?;
    intrinsics
        .validate()
        .map_err(|reason| CameraError::CalibrationFailed {
            reason: format!("the solution is not a valid camera: {reason}"),
        })?;
    Ok(CalibrationReport {
        intrinsics,
        rms_reprojection_px: rms,
        views_used: used,
        views_rejected: rejected,
    })
}

/// Calibrates from every image of a file or a directory (sorted by name).
pub fn calibrate_from_path(path: &Path, board: &Checkerboard) -> CameraResult<CalibrationReport> {
    let mut files = ImageFiles::open(path)?;
    let paths: Vec<PathBuf> = files.paths().to_vec();
    let mut images = Vec::with_capacity(paths.len());
    for p in &paths {
        let frame = files.next_frame()?;
        images.push((p.display().to_string(), frame.image));
    }
    calibrate_from_images(&images, board)
}

fn intrinsics_from_mats(size: Size, k: &Mat, d: &Mat) -> CameraResult<CameraIntrinsics> {
    if k.typ() != CV_64F || d.typ() != CV_64F || d.total() < 5 {
        return Err(CameraError::CalibrationFailed {
            reason: "calibrateCamera returned unexpected matrix types".into(),
        });
    }
    let mut camera_matrix = [[0.0; 3]; 3];
    for (i, row) in camera_matrix.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = *k
                .at_2d::<f64>(i as i32, j as i32)
                .ctx("reading the camera matrix")?;
        }
    }
    let dd = d.data_typed::<f64>().ctx("reading distortion")?;
    Ok(CameraIntrinsics {
        image_width: size.width as u32,
        image_height: size.height as u32,
        camera_matrix,
        dist_coeffs: [dd[0], dd[1], dd[2], dd[3], dd[4]],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // A saved calibration loads back identical (JSON round trip of plain f64 is exact).
    fn save_load_round_trip() {
        let dir = std::env::temp_dir().join(format!("softrod-calib-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.json");
        let mut c = CameraIntrinsics::pinhole(1920, 1080, 1400.0);
        c.dist_coeffs = [0.1, -0.2, 0.001, -0.002, 0.05];
        c.save(&path).unwrap();
        assert_eq!(CameraIntrinsics::load(&path).unwrap(), c);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test] // Each invalid value is refused with its cause named.
    fn validation_names_the_cause() {
        let mut c = CameraIntrinsics::pinhole(1920, 1080, 1400.0);
        c.camera_matrix[0][0] = -1.0;
        assert!(c.validate().unwrap_err().contains("focal"));
        let mut c = CameraIntrinsics::pinhole(1920, 1080, 1400.0);
        c.camera_matrix[0][2] = 5000.0;
        assert!(c.validate().unwrap_err().contains("principal point"));
        let mut c = CameraIntrinsics::pinhole(1920, 1080, 1400.0);
        c.camera_matrix[2][2] = 2.0;
        assert!(c.validate().unwrap_err().contains("camera_matrix[2][2]"));
        let mut c = CameraIntrinsics::pinhole(1920, 1080, 1400.0);
        c.dist_coeffs[1] = f64::NAN;
        assert!(c.validate().unwrap_err().contains("not finite"));
    }

    #[test] // `9x6` parses to 9 × 6 inner corners; junk is refused.
    fn board_parse() {
        let b = Checkerboard::parse("9x6", 25.0).unwrap();
        assert_eq!((b.inner_cols, b.inner_rows), (9, 6));
        assert!((b.square_m - 0.025).abs() < 1e-15);
        assert_eq!(b.object_points().len(), 54);
        assert!(Checkerboard::parse("9by6", 25.0).is_err());
        assert!(Checkerboard::parse("1x6", 25.0).is_err());
        assert!(Checkerboard::parse("9x6", 0.0).is_err());
    }
}
