//! A synthetic camera: renders ArUco markers and checkerboards at known 6-D poses through the pinhole model
//! of a [`CameraIntrinsics`], for tests of the tracker and of calibration. The renderer is given poses;
//! the tracker only ever sees the image.
//!
//! Each planar target (a marker with its white quiet zone, or a board) is a texture mapped onto the image
//! by the homography of four projected corners (a marker's black square; a board's outer corners), so
//! perspective is exact. The texture is warped at
//! `supersampling`× resolution and area-averaged down, so edges are anti-aliased as a camera integrates
//! light over a pixel. With lens distortion on, the four corners are projected through the distortion
//! model (`projectPoints`); the rest of the target follows the homography of those corners, an
//! approximation (exact at the four corners, off by the distortion's curvature elsewhere, which bends a
//! marker's straight edges by well under 0.1 px for a 15 mm marker at 0.5 m with |k1| ≤ 0.1). A board's
//! inner corners are not exact under this approximation: render checkerboards with `exact_distortion`, which
//! resamples the whole ideal image through the distortion model instead.
//!
//! Then, in order: occluding rectangles, Gaussian blur, Gaussian pixel noise (seeded, deterministic),
//! rounding to 8-bit grey.

use nalgebra::{Isometry3, Point3, Unit, Vector3};
use opencv::aruco;
use opencv::calib3d;
use opencv::core::{self, Mat, Point2d, Point2f, Point3d, Rect, Scalar, Size, Vector, CV_32F, CV_8U};
use opencv::imgproc;
use opencv::prelude::*;

use super::aruco::dictionary;
use super::calibration::{CameraIntrinsics, Checkerboard};
use super::error::{CameraError, CameraResult, OpenCvContext};
use super::geometry::{mat_from_vec3, rvec_tvec_from_pose};

/// Logitech BRIO at 1920×1080 (the thesis camera): focal length ≈ 1400 px. Approximate, from the BRIO's
/// 90° diagonal field of view at 16:9 (fx ≈ 960 / tan(~34.5°)); calibrate a real one.
pub const BRIO_1080P_FOCAL_PX: f64 = 1400.0;
/// Default synthetic image width (px).
pub const DEFAULT_WIDTH_PX: u32 = 1920;
/// Default synthetic image height (px).
pub const DEFAULT_HEIGHT_PX: u32 = 1080;
/// Cells across a DICT_4X4_50 marker including its one-cell black border.
const MARKER_CELLS: u32 = 6;
/// Nearest a target corner may be to the camera plane (m); closer or behind is refused.
const MIN_DEPTH_M: f64 = 1e-3;
/// Texture cells never get more texels than this (keeps close-ups cheap).
const MAX_TEXELS_PER_CELL: u32 = 64;

/// A rectangle painted over the image (px), e.g. a hand in front of a marker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Occluder {
    /// Left edge (px).
    pub x: i32,
    /// Top edge (px).
    pub y: i32,
    /// Width (px).
    pub width: i32,
    /// Height (px).
    pub height: i32,
    /// Grey level painted (0–255).
    pub level: f64,
}

/// How the synthetic camera renders. `Default` is a clean image.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Grey level of the background (0–255). Default 110.
    pub background_level: f64,
    /// Grey level of the markers' white (0–255). Default 235.
    pub white_level: f64,
    /// Grey level of the markers' black (0–255). Default 20.
    pub black_level: f64,
    /// Standard deviation of additive Gaussian pixel noise (grey levels). Default 0.
    pub noise_sigma: f64,
    /// Standard deviation of a Gaussian blur (px); 0 = none. Default 0.
    pub blur_sigma_px: f64,
    /// Rectangles painted over the targets.
    pub occluders: Vec<Occluder>,
    /// Project corners through the calibration's distortion coefficients. Default true.
    pub apply_distortion: bool,
    /// Distort every pixel, not only the target corners: render the ideal pinhole image, then resample it
    /// through the distortion model (a per-pixel map from `undistortPoints`, iterated to 1e-6 px, built once
    /// per camera; bilinear `remap`). Slower (≈ 1 s for the map); use it for checkerboards. Default false.
    pub exact_distortion: bool,
    /// White quiet zone around each marker, in marker cells (side / 6). Default 1.
    pub quiet_zone_cells: u32,
    /// Linear supersampling factor of the texture warp (1 = none). Default 4.
    pub supersampling: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            background_level: 110.0,
            white_level: 235.0,
            black_level: 20.0,
            noise_sigma: 0.0,
            blur_sigma_px: 0.0,
            occluders: Vec::new(),
            apply_distortion: true,
            exact_distortion: false,
            quiet_zone_cells: 1,
            supersampling: 4,
        }
    }
}

/// A marker to render: its id and its pose in the camera frame (`camera_from_marker`, OpenCV marker axes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerPlacement {
    /// DICT_4X4_50 id (0–49).
    pub id: u32,
    /// Pose of the marker in the camera frame.
    pub camera_from_marker: Isometry3<f64>,
}

/// Renders targets at known poses into 8-bit grey images; the noise generator is seeded once, so the same
/// seed and the same calls give the same images.
pub struct SyntheticCamera {
    intrinsics: CameraIntrinsics,
    options: RenderOptions,
    rng: core::RNG,
    /// For each output pixel, where it comes from in the ideal image (x map, y map); built on first use.
    distortion_maps: Option<(Mat, Mat)>,
}

impl SyntheticCamera {
    /// A camera with the given calibration, options and noise seed.
    pub fn new(intrinsics: CameraIntrinsics, options: RenderOptions, seed: u64) -> CameraResult<Self> {
        intrinsics
            .validate()
            .map_err(|reason| CameraError::InvalidCalibration { path: None, reason })?;
        let levels = [options.background_level, options.white_level, options.black_level];
        if levels.iter().any(|l| !(0.0..=255.0).contains(l)) {
            return Err(CameraError::InvalidInput(format!(
                "grey levels {levels:?} must lie in 0–255"
            )));
        }
        if !(options.noise_sigma.is_finite() && options.noise_sigma >= 0.0) {
            return Err(CameraError::InvalidInput(format!(
                "noise σ {} must be ≥ 0",
                options.noise_sigma
            )));
        }
        if !(options.blur_sigma_px.is_finite() && options.blur_sigma_px >= 0.0) {
            return Err(CameraError::InvalidInput(format!(
                "blur σ {} px must be ≥ 0",
                options.blur_sigma_px
            )));
        }
        if !(1..=8).contains(&options.supersampling) {
            return Err(CameraError::InvalidInput(format!(
                "supersampling {} must be 1–8",
                options.supersampling
            )));
        }
        // OpenCV's RNG treats state 0 as "use the default state"; keep distinct seeds distinct.
        let rng = core::RNG::new(seed.wrapping_add(1)).ctx("seeding the noise generator")?;
        Ok(Self {
            intrinsics,
            options,
            rng,
            distortion_maps: None,
        })
    }

    /// An ideal 1920×1080 camera with fx = fy = [`BRIO_1080P_FOCAL_PX`] and no distortion.
    pub fn brio_like(options: RenderOptions, seed: u64) -> CameraResult<Self> {
        Self::new(
            CameraIntrinsics::pinhole(DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX, BRIO_1080P_FOCAL_PX),
            options,
            seed,
        )
    }

    /// The calibration images are rendered with.
    pub fn intrinsics(&self) -> &CameraIntrinsics {
        &self.intrinsics
    }

    /// The render options.
    pub fn options_mut(&mut self) -> &mut RenderOptions {
        &mut self.options
    }

    /// Renders DICT_4X4_50 markers of side `marker_side_m` (black square, m) at the given poses.
    /// A marker entirely outside the view is simply not visible; one behind the camera is an error.
    pub fn render_markers(&mut self, markers: &[MarkerPlacement], marker_side_m: f64) -> CameraResult<Mat> {
        if !(marker_side_m.is_finite() && marker_side_m > 0.0) {
            return Err(CameraError::InvalidInput(format!(
                "marker side {marker_side_m} m must be positive"
            )));
        }
        let dict = dictionary()?;
        let mut canvas = self.blank()?;
        let q = self.options.quiet_zone_cells;
        let cells = MARKER_CELLS + 2 * q;
        let square = |half_m: f64| {
            [
                Vector3::new(-half_m, half_m, 0.0),
                Vector3::new(half_m, half_m, 0.0),
                Vector3::new(half_m, -half_m, 0.0),
                Vector3::new(-half_m, -half_m, 0.0),
            ]
        };
        let outer_m = square(marker_side_m / 2.0 * cells as f64 / MARKER_CELLS as f64);
        let black_m = square(marker_side_m / 2.0);
        for m in markers {
            if m.id >= dict.bytes_list().rows() as u32 {
                return Err(CameraError::InvalidInput(format!(
                    "marker id {} is not in DICT_4X4_50 (0–49)",
                    m.id
                )));
            }
            let what = format!("marker {}", m.id);
            let Some(outer_px) = self.project_target(&m.camera_from_marker, &outer_m, &what)? else {
                continue;
            };
            // The homography maps the black square's corners onto their (distorted) projections: the
            // corners the tracker measures are exact; only the quiet zone follows the approximation.
            let black_px = self.project_points(&m.camera_from_marker, &black_m)?;
            let texel = self.texels_per_cell(&outer_px, cells);
            let mut bits = Mat::default();
            aruco::draw_marker(&dict, m.id as i32, (texel * MARKER_CELLS) as i32, &mut bits, 1)
                .ctx("drawing a marker")?;
            let b = (texel * q) as i32;
            let mut padded = Mat::default();
            core::copy_make_border(
                &bits,
                &mut padded,
                b,
                b,
                b,
                b,
                core::BORDER_CONSTANT,
                Scalar::all(255.0),
            )
            .ctx("adding the quiet zone")?;
            let texture = self.to_levels(&padded)?;
            let (lo, hi) = (b as f32 - 0.5, (b + (texel * MARKER_CELLS) as i32) as f32 - 0.5);
            let src = [(lo, lo), (hi, lo), (hi, hi), (lo, hi)];
            self.composite(&mut canvas, &texture, &src, &black_px, &outer_px)?;
        }
        self.finish(canvas)
    }

    /// Renders a checkerboard with a white margin of `margin_squares` squares, at `camera_from_board`
    /// (board frame: origin at the first inner corner, x along a row, y down the columns, z into the board).
    pub fn render_checkerboard(
        &mut self,
        board: &Checkerboard,
        camera_from_board: &Isometry3<f64>,
        margin_squares: u32,
    ) -> CameraResult<Mat> {
        board.validate()?;
        let mut canvas = self.blank()?;
        let s = board.square_m;
        let (nx, ny) = (
            board.inner_cols + 1 + 2 * margin_squares,
            board.inner_rows + 1 + 2 * margin_squares,
        );
        let (x0, y0) = (
            -(1.0 + margin_squares as f64) * s,
            -(1.0 + margin_squares as f64) * s,
        );
        let (x1, y1) = (x0 + nx as f64 * s, y0 + ny as f64 * s);
        let corners_m = [
            Vector3::new(x0, y0, 0.0),
            Vector3::new(x1, y0, 0.0),
            Vector3::new(x1, y1, 0.0),
            Vector3::new(x0, y1, 0.0),
        ];
        if let Some(image_corners) = self.project_target(camera_from_board, &corners_m, "checkerboard")? {
            let texel = self.texels_per_cell(&image_corners, nx.max(ny));
            let mut tex = Mat::new_rows_cols_with_default(
                (ny * texel) as i32,
                (nx * texel) as i32,
                CV_8U,
                Scalar::all(255.0),
            )
            .ctx("allocating the board texture")?;
            let m = margin_squares;
            for j in m..m + board.inner_rows + 1 {
                for i in m..m + board.inner_cols + 1 {
                    if (i - m + j - m).is_multiple_of(2) {
                        let r = Rect::new((i * texel) as i32, (j * texel) as i32, texel as i32, texel as i32);
                        imgproc::rectangle(
                            &mut tex,
                            r,
                            Scalar::all(0.0),
                            imgproc::FILLED,
                            imgproc::LINE_8,
                            0,
                        )
                        .ctx("drawing a square")?;
                    }
                }
            }
            let texture = self.to_levels(&tex)?;
            let (tw, th) = (texture.cols() as f32, texture.rows() as f32);
            let src = [
                (-0.5, -0.5),
                (tw - 0.5, -0.5),
                (tw - 0.5, th - 0.5),
                (-0.5, th - 0.5),
            ];
            self.composite(&mut canvas, &texture, &src, &image_corners, &image_corners)?;
        }
        self.finish(canvas)
    }

    fn blank(&self) -> CameraResult<Mat> {
        Mat::new_rows_cols_with_default(
            self.intrinsics.image_height as i32,
            self.intrinsics.image_width as i32,
            CV_32F,
            Scalar::all(self.options.background_level),
        )
        .ctx("allocating the canvas")
    }

    /// Maps an 8-bit 0/255 texture to the black and white levels, as f32.
    fn to_levels(&self, texture_u8: &Mat) -> CameraResult<Mat> {
        let (b, w) = (self.options.black_level, self.options.white_level);
        let mut out = Mat::default();
        texture_u8
            .convert_to(&mut out, CV_32F, (w - b) / 255.0, b)
            .ctx("scaling a texture")?;
        Ok(out)
    }

    /// Texels per target cell so that one texel is about one supersampled image pixel.
    fn texels_per_cell(&self, image_corners: &[Point2d; 4], cells: u32) -> u32 {
        let edge_px = (0..4)
            .map(|i| {
                let (a, b) = (image_corners[i], image_corners[(i + 1) % 4]);
                ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt()
            })
            .fold(0.0, f64::max);
        let per_cell = (edge_px * self.options.supersampling as f64 / cells as f64).ceil() as u32;
        per_cell.clamp(2, MAX_TEXELS_PER_CELL)
    }

    /// Projects a target's corners (target frame, m) to the image (px); `None` if it lies wholly outside the view.
    fn project_target(
        &self,
        camera_from_target: &Isometry3<f64>,
        corners_m: &[Vector3<f64>; 4],
        what: &str,
    ) -> CameraResult<Option<[Point2d; 4]>> {
        for c in corners_m {
            let p = camera_from_target * Point3::from(*c);
            if !(p.coords.iter().all(|v| v.is_finite()) && p.z > MIN_DEPTH_M) {
                return Err(CameraError::InvalidInput(format!(
                    "{what} is behind or too close to the camera (a corner at z = {:.4} m)",
                    p.z
                )));
            }
        }
        let pts = self.project_points(camera_from_target, corners_m)?;
        let (w, h) = (
            self.intrinsics.image_width as f64,
            self.intrinsics.image_height as f64,
        );
        let outside = pts.iter().all(|p| p.x < -0.5)
            || pts.iter().all(|p| p.x > w - 0.5)
            || pts.iter().all(|p| p.y < -0.5)
            || pts.iter().all(|p| p.y > h - 0.5);
        Ok(if outside { None } else { Some(pts) })
    }

    /// Projects four target points (target frame, m) through the camera model (with distortion if enabled).
    fn project_points(
        &self,
        camera_from_target: &Isometry3<f64>,
        corners_m: &[Vector3<f64>; 4],
    ) -> CameraResult<[Point2d; 4]> {
        let object: Vector<Point3d> = corners_m.iter().map(|c| Point3d::new(c.x, c.y, c.z)).collect();
        let (r, t) = rvec_tvec_from_pose(camera_from_target);
        let dist = if self.options.apply_distortion && !self.options.exact_distortion {
            self.intrinsics.dist_coeffs_mat()?
        } else {
            Mat::default()
        };
        let mut projected = Vector::<Point2d>::new();
        calib3d::project_points_def(
            &object,
            &mat_from_vec3(r)?,
            &mat_from_vec3(t)?,
            &self.intrinsics.camera_matrix_mat()?,
            &dist,
            &mut projected,
        )
        .ctx("projecting target corners")?;
        let pts = [
            projected.get(0),
            projected.get(1),
            projected.get(2),
            projected.get(3),
        ];
        Ok(pts.map(|p| p.expect("four corners were projected")))
    }

    /// Warps `texture` (f32) onto `canvas` (f32) so that the texture points `src` (continuous texel
    /// coordinates) land on `image_corners` (top-left, top-right, bottom-right, bottom-left), anti-aliased by
    /// supersampling and alpha coverage; `extent_px` bounds the whole texture's image.
    fn composite(
        &self,
        canvas: &mut Mat,
        texture: &Mat,
        src: &[(f32, f32); 4],
        image_corners: &[Point2d; 4],
        extent_px: &[Point2d; 4],
    ) -> CameraResult<()> {
        /// Extra pixels around the target's bounding box, for the blurred edge of the warp.
        const PAD_PX: f64 = 2.0;
        let (w, h) = (canvas.cols(), canvas.rows());
        let min_x = extent_px.iter().map(|p| p.x).fold(f64::MAX, f64::min);
        let max_x = extent_px.iter().map(|p| p.x).fold(f64::MIN, f64::max);
        let min_y = extent_px.iter().map(|p| p.y).fold(f64::MAX, f64::min);
        let max_y = extent_px.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        let x0 = ((min_x - PAD_PX).floor() as i32).clamp(0, w);
        let x1 = ((max_x + PAD_PX).ceil() as i32 + 1).clamp(0, w);
        let y0 = ((min_y - PAD_PX).floor() as i32).clamp(0, h);
        let y1 = ((max_y + PAD_PX).ceil() as i32 + 1).clamp(0, h);
        if x1 <= x0 || y1 <= y0 {
            return Ok(());
        }
        let (bw, bh) = (x1 - x0, y1 - y0);
        let ss = self.options.supersampling as f64;
        // Continuous image coordinates (pixel centres at integers) → supersampled ROI coordinates.
        let to_ss = |p: &Point2d| {
            Point2f::new(
                ((p.x - x0 as f64 + 0.5) * ss - 0.5) as f32,
                ((p.y - y0 as f64 + 0.5) * ss - 0.5) as f32,
            )
        };
        let dst: Vector<Point2f> = image_corners.iter().map(to_ss).collect();
        let src: Vector<Point2f> = src.iter().map(|&(x, y)| Point2f::new(x, y)).collect();
        let homography = imgproc::get_perspective_transform(&src, &dst, core::DECOMP_LU)
            .ctx("computing the target homography")?;
        let ss_size = Size::new(
            bw * self.options.supersampling as i32,
            bh * self.options.supersampling as i32,
        );
        let ones = Mat::new_rows_cols_with_default(texture.rows(), texture.cols(), CV_32F, Scalar::all(1.0))
            .ctx("allocating a mask")?;
        let (mut color_ss, mut alpha_ss) = (Mat::default(), Mat::default());
        for (src_img, out) in [(texture, &mut color_ss), (&ones, &mut alpha_ss)] {
            imgproc::warp_perspective(
                src_img,
                out,
                &homography,
                ss_size,
                imgproc::INTER_LINEAR,
                core::BORDER_CONSTANT,
                Scalar::all(0.0),
            )
            .ctx("warping a target")?;
        }
        let roi_size = Size::new(bw, bh);
        let (mut color, mut alpha) = (Mat::default(), Mat::default());
        imgproc::resize(&color_ss, &mut color, roi_size, 0.0, 0.0, imgproc::INTER_AREA)
            .ctx("downsampling a target")?;
        imgproc::resize(&alpha_ss, &mut alpha, roi_size, 0.0, 0.0, imgproc::INTER_AREA)
            .ctx("downsampling a mask")?;
        let mut one_minus_alpha = Mat::default();
        alpha
            .convert_to(&mut one_minus_alpha, CV_32F, -1.0, 1.0)
            .ctx("inverting a mask")?;
        let rect = Rect::new(x0, y0, bw, bh);
        let mut roi = canvas.roi_mut(rect).ctx("selecting the target region")?;
        let mut kept = Mat::default();
        core::multiply(&roi, &one_minus_alpha, &mut kept, 1.0, -1).ctx("blending a target")?;
        let mut blended = Mat::default();
        core::add(&kept, &color, &mut blended, &core::no_array(), -1).ctx("blending a target")?;
        blended.copy_to(&mut roi).ctx("writing a target")?;
        Ok(())
    }

    /// The per-pixel distortion maps (see [`RenderOptions::exact_distortion`]).
    fn distortion_maps(&mut self) -> CameraResult<&(Mat, Mat)> {
        /// Iterations and convergence (px) of the undistortion: OpenCV's default (5 iterations) leaves
        /// ~0.1 px at the corners of a 1080p image with k1 = −0.08.
        const UNDISTORT_MAX_ITER: i32 = 100;
        const UNDISTORT_EPS: f64 = 1e-6;
        if self.distortion_maps.is_none() {
            let (w, h) = (
                self.intrinsics.image_width as usize,
                self.intrinsics.image_height as usize,
            );
            let pixels: Vector<Point2f> = (0..h)
                .flat_map(|y| (0..w).map(move |x| Point2f::new(x as f32, y as f32)))
                .collect();
            let k = self.intrinsics.camera_matrix_mat()?;
            let mut ideal = Vector::<Point2f>::new();
            let criteria = core::TermCriteria::new(
                core::TermCriteria_Type::COUNT as i32 + core::TermCriteria_Type::EPS as i32,
                UNDISTORT_MAX_ITER,
                UNDISTORT_EPS,
            )
            .ctx("building undistortion criteria")?;
            calib3d::undistort_points_iter(
                &pixels,
                &mut ideal,
                &k,
                &self.intrinsics.dist_coeffs_mat()?,
                &core::no_array(),
                &k,
                criteria,
            )
            .ctx("building the distortion map")?;
            let xs: Vec<f32> = ideal.iter().map(|p| p.x).collect();
            let ys: Vec<f32> = ideal.iter().map(|p| p.y).collect();
            let to_map = |v: &[f32]| -> CameraResult<Mat> {
                Mat::from_slice(v)
                    .and_then(|m| m.reshape(1, h as i32).and_then(|m| m.try_clone()))
                    .ctx("shaping the distortion map")
            };
            self.distortion_maps = Some((to_map(&xs)?, to_map(&ys)?));
        }
        Ok(self.distortion_maps.as_ref().expect("built above"))
    }

    /// Exact distortion (if asked), occluders, blur, noise, then 8-bit grey.
    fn finish(&mut self, mut canvas: Mat) -> CameraResult<Mat> {
        if self.options.exact_distortion {
            let background = Scalar::all(self.options.background_level);
            let (mx, my) = self.distortion_maps()?;
            let mut distorted = Mat::default();
            imgproc::remap(
                &canvas,
                &mut distorted,
                mx,
                my,
                imgproc::INTER_LINEAR,
                core::BORDER_CONSTANT,
                background,
            )
            .ctx("distorting the image")?;
            canvas = distorted;
        }
        for o in &self.options.occluders {
            imgproc::rectangle(
                &mut canvas,
                Rect::new(o.x, o.y, o.width, o.height),
                Scalar::all(o.level),
                imgproc::FILLED,
                imgproc::LINE_8,
                0,
            )
            .ctx("drawing an occluder")?;
        }
        if self.options.blur_sigma_px > 0.0 {
            let mut blurred = Mat::default();
            let s = self.options.blur_sigma_px;
            imgproc::gaussian_blur(
                &canvas,
                &mut blurred,
                Size::new(0, 0),
                s,
                s,
                core::BORDER_REPLICATE,
            )
            .ctx("blurring")?;
            canvas = blurred;
        }
        if self.options.noise_sigma > 0.0 {
            let mut noise =
                Mat::new_rows_cols_with_default(canvas.rows(), canvas.cols(), CV_32F, Scalar::all(0.0))
                    .ctx("allocating noise")?;
            self.rng
                .fill(
                    &mut noise,
                    core::RNG_NORMAL,
                    &Scalar::all(0.0),
                    &Scalar::all(self.options.noise_sigma),
                    false,
                )
                .ctx("drawing pixel noise")?;
            let mut noisy = Mat::default();
            core::add(&canvas, &noise, &mut noisy, &core::no_array(), -1).ctx("adding pixel noise")?;
            canvas = noisy;
        }
        let mut out = Mat::default();
        canvas
            .convert_to(&mut out, CV_8U, 1.0, 0.0)
            .ctx("converting to 8-bit")?; // rounds and saturates
        Ok(out)
    }
}

/// Places a camera at `distance_m` from the centroid of `points_world`, looking along `view_dir_world` at it,
/// with `up_world` pointing up in the image. Returns `camera_from_world` (OpenCV camera axes).
pub fn camera_viewing(
    points_world: &[Vector3<f64>],
    distance_m: f64,
    view_dir_world: &Vector3<f64>,
    up_world: &Vector3<f64>,
) -> CameraResult<Isometry3<f64>> {
    if points_world.is_empty() {
        return Err(CameraError::InvalidInput("no points to look at".into()));
    }
    if !(distance_m.is_finite() && distance_m > 0.0) {
        return Err(CameraError::InvalidInput(format!(
            "camera distance {distance_m} m must be positive"
        )));
    }
    let centroid = points_world.iter().sum::<Vector3<f64>>() / points_world.len() as f64;
    let dir = view_dir_world
        .try_normalize(1e-12)
        .ok_or_else(|| CameraError::InvalidInput("view direction is zero".into()))?;
    look_at(&(centroid - dir * distance_m), &centroid, up_world)
}

/// `camera_from_world` of a camera at `eye_m` looking at `target_m`, image-up along `up_world`
/// (OpenCV camera: x right, y down, z forward).
pub fn look_at(
    eye_m: &Vector3<f64>,
    target_m: &Vector3<f64>,
    up_world: &Vector3<f64>,
) -> CameraResult<Isometry3<f64>> {
    let z = (target_m - eye_m)
        .try_normalize(1e-12)
        .ok_or_else(|| CameraError::InvalidInput("eye and target coincide".into()))?;
    let x = z.cross(up_world).try_normalize(1e-9).ok_or_else(|| {
        CameraError::InvalidInput("up direction is parallel to the viewing direction".into())
    })?;
    let y = z.cross(&x);
    let world_from_camera_rot = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
    let world_from_camera = Isometry3::from_parts(
        nalgebra::Translation3::from(*eye_m),
        nalgebra::UnitQuaternion::from_rotation_matrix(&world_from_camera_rot),
    );
    Ok(world_from_camera.inverse())
}

/// Marker placements in the camera frame from marker poses in the world (e.g. from the rod's forward
/// kinematics): `camera_from_marker = camera_from_world · world_from_marker`.
pub fn placements_from_world(
    camera_from_world: &Isometry3<f64>,
    world_from_markers: &[(u32, Isometry3<f64>)],
) -> Vec<MarkerPlacement> {
    world_from_markers
        .iter()
        .map(|(id, w)| MarkerPlacement {
            id: *id,
            camera_from_marker: camera_from_world * w,
        })
        .collect()
}

/// Marker poses in the camera frame for markers centred at `points_world`, each facing the camera
/// (its z axis towards the camera centre) with its y axis as close to image-up as possible.
pub fn markers_facing_camera(
    camera_from_world: &Isometry3<f64>,
    points_world: &[Vector3<f64>],
) -> CameraResult<Vec<Isometry3<f64>>> {
    points_world
        .iter()
        .map(|p| {
            let c = camera_from_world * Point3::from(*p);
            let z = Unit::try_new(-c.coords, 1e-9)
                .ok_or_else(|| CameraError::InvalidInput("a marker sits at the camera centre".into()))?;
            let up = -Vector3::y();
            let y = (up - z.into_inner() * up.dot(&z))
                .try_normalize(1e-9)
                .ok_or_else(|| {
                    CameraError::InvalidInput("a marker lies straight above or below the camera".into())
                })?;
            let x = y.cross(&z);
            let rot = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z.into_inner()]);
            Ok(Isometry3::from_parts(
                nalgebra::Translation3::from(c.coords),
                nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
            ))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test] // A camera 0.5 m in front (−y) of the origin looking along +y with z up: the origin is on the optical
            // axis at depth 0.5 m, world +x is image-right (+x_cam) and world +z is image-up (−y_cam).
    fn look_at_axes() {
        let cam = look_at(&Vector3::new(0.0, -0.5, 0.0), &Vector3::zeros(), &Vector3::z()).unwrap();
        assert_relative_eq!(
            (cam * Point3::origin()).coords,
            Vector3::new(0.0, 0.0, 0.5),
            epsilon = 1e-12
        );
        assert_relative_eq!(cam.rotation * Vector3::x(), Vector3::x(), epsilon = 1e-12);
        assert_relative_eq!(cam.rotation * Vector3::z(), -Vector3::y(), epsilon = 1e-12);
    }

    #[test] // A marker on the optical axis faces the camera: its z axis is −z_cam, its y axis image-up.
    fn facing_marker_axes() {
        let cam = look_at(&Vector3::new(0.0, -0.5, 0.0), &Vector3::zeros(), &Vector3::z()).unwrap();
        let m = markers_facing_camera(&cam, &[Vector3::zeros()]).unwrap()[0];
        assert_relative_eq!(m.rotation * Vector3::z(), -Vector3::z(), epsilon = 1e-12);
        assert_relative_eq!(m.rotation * Vector3::y(), -Vector3::y(), epsilon = 1e-12);
        assert_relative_eq!(m.rotation * Vector3::x(), Vector3::x(), epsilon = 1e-12);
    }

    #[test] // A marker 0.1 m along world x, seen by a camera 0.5 m in front: 0.1 m along x_cam at depth 0.5 m.
    fn placement_from_world_pose() {
        let cam = look_at(&Vector3::new(0.0, -0.5, 0.0), &Vector3::zeros(), &Vector3::z()).unwrap();
        let p = placements_from_world(&cam, &[(2, Isometry3::translation(0.1, 0.0, 0.0))]);
        assert_eq!(p[0].id, 2);
        assert_relative_eq!(
            p[0].camera_from_marker.translation.vector,
            Vector3::new(0.1, 0.0, 0.5),
            epsilon = 1e-12
        );
    }

    #[test] // The same seed gives the same noisy image, bit for bit; another seed gives another.
    fn noise_is_seeded() {
        let opts = RenderOptions {
            noise_sigma: 3.0,
            ..Default::default()
        };
        let small = CameraIntrinsics::pinhole(64, 48, 60.0);
        let a = SyntheticCamera::new(small.clone(), opts.clone(), 7)
            .unwrap()
            .render_markers(&[], 0.015)
            .unwrap();
        let b = SyntheticCamera::new(small.clone(), opts.clone(), 7)
            .unwrap()
            .render_markers(&[], 0.015)
            .unwrap();
        let c = SyntheticCamera::new(small, opts, 8)
            .unwrap()
            .render_markers(&[], 0.015)
            .unwrap();
        assert_eq!(a.data_bytes().unwrap(), b.data_bytes().unwrap());
        assert_ne!(a.data_bytes().unwrap(), c.data_bytes().unwrap());
    }
}
