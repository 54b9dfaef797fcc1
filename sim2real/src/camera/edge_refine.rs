//! Sub-pixel marker corners from the four outer edges: each edge of the marker's black border is located
//! to sub-pixel precision along many normals (the equal-area step between the white quiet zone and the
//! black border, see `step_edge_offset`), a straight line is fitted to each edge (total least squares),
//! and the corners are the intersections of adjacent lines.
//!
//! Why: `cornerSubPix` on the outer corner of a small marker (an "L" corner, 35–45 px markers) is biased by
//! 0.1–0.3 px towards the inside (measured on rendered markers), which at 0.5 m is millimetres of depth.
//! An edge fit uses every pixel of the border; the area method is unbiased for pixel-integrated edges. Lines are fitted in
//! the (distorted) image: with lens distortion the edges bow slightly, which this ignores.

use nalgebra::{Matrix2, Vector2};
use opencv::core::Mat;
use opencv::prelude::*;

use super::error::{CameraError, CameraResult};

/// Cells across a DICT_4X4_50 marker including its black border (4 bits + 2 border cells).
const MARKER_CELLS: f64 = 6.0;
/// Half-length of the search along each normal, as a fraction of one cell: stays inside the black border
/// on one side and the one-cell quiet zone on the other.
const SEARCH_HALF_CELLS: f64 = 0.45;
/// Step between profile samples along a normal (px).
const PROFILE_STEP_PX: f64 = 0.25;
/// Step between normals along an edge (px).
const EDGE_STEP_PX: f64 = 0.5;
/// Fewest edge points a side needs for its line fit.
const MIN_EDGE_POINTS: usize = 6;
/// Least contrast (grey levels) between the two sides of an edge for a usable profile.
const MIN_CONTRAST: f64 = 20.0;

/// A grey 8-bit image borrowed for bilinear sampling.
struct Sampler<'a> {
    data: &'a [u8],
    cols: usize,
    rows: usize,
    step: usize,
}

impl<'a> Sampler<'a> {
    fn new(gray: &'a Mat) -> CameraResult<Self> {
        if gray.typ() != opencv::core::CV_8UC1 {
            return Err(CameraError::InvalidInput(
                "edge refinement needs an 8-bit grey image".into(),
            ));
        }
        let step = gray.step1(0).map_err(|source| CameraError::OpenCv {
            context: "reading image step".into(),
            source,
        })?;
        let data = gray.data_bytes().map_err(|source| CameraError::OpenCv {
            context: "reading image data".into(),
            source,
        })?;
        Ok(Self {
            data,
            cols: gray.cols() as usize,
            rows: gray.rows() as usize,
            step,
        })
    }

    /// Bilinear value at continuous pixel coordinates (pixel centres at integers); `None` outside.
    fn at(&self, x: f64, y: f64) -> Option<f64> {
        if !(x >= 0.0 && y >= 0.0 && x <= (self.cols - 1) as f64 && y <= (self.rows - 1) as f64) {
            return None;
        }
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.cols - 1), (y0 + 1).min(self.rows - 1));
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let p = |c: usize, r: usize| self.data[r * self.step + c] as f64;
        Some(
            (1.0 - fy) * ((1.0 - fx) * p(x0, y0) + fx * p(x1, y0))
                + fy * ((1.0 - fx) * p(x0, y1) + fx * p(x1, y1)),
        )
    }
}

/// Refines four marker corners (clockwise, any start) in place; returns false, leaving them untouched, when an
/// edge cannot be fitted (too short, too little contrast, off the image) or the result moves a corner by more
/// than half a cell.
pub fn refine_corners_by_edges(gray: &Mat, corners: &mut [[f32; 2]; 4]) -> CameraResult<bool> {
    let sampler = Sampler::new(gray)?;
    let c: Vec<Vector2<f64>> = corners
        .iter()
        .map(|p| Vector2::new(p[0] as f64, p[1] as f64))
        .collect();
    let side = |i: usize| (c[(i + 1) % 4] - c[i]).norm();
    let cell = (0..4).map(side).sum::<f64>() / 4.0 / MARKER_CELLS;
    let mut lines = Vec::with_capacity(4);
    for i in 0..4 {
        // Across edge i the marker spans its two neighbouring sides: one cell of those, not of the mean,
        // keeps the search inside the border of a foreshortened marker.
        let cell_across = 0.5 * (side((i + 1) % 4) + side((i + 3) % 4)) / MARKER_CELLS;
        let reach = SEARCH_HALF_CELLS * cell_across;
        if reach < 1.0 {
            return Ok(false);
        }
        match fit_edge(&sampler, c[i], c[(i + 1) % 4], reach) {
            Some(line) => lines.push(line),
            None => return Ok(false),
        }
    }
    let mut refined = [[0.0f32; 2]; 4];
    for i in 0..4 {
        // Corner i is where the edge ending at it (i − 1 → i) meets the edge starting at it (i → i + 1).
        let Some(p) = intersect(&lines[(i + 3) % 4], &lines[i]) else {
            return Ok(false);
        };
        if (p - c[i]).norm() > 0.5 * cell {
            return Ok(false);
        }
        refined[i] = [p.x as f32, p.y as f32];
    }
    *corners = refined;
    Ok(true)
}

/// A line through `point` along unit `dir`.
struct Line {
    point: Vector2<f64>,
    dir: Vector2<f64>,
}

fn intersect(a: &Line, b: &Line) -> Option<Vector2<f64>> {
    let m = Matrix2::new(a.dir.x, -b.dir.x, a.dir.y, -b.dir.y);
    let t = m.try_inverse()? * (b.point - a.point);
    Some(a.point + a.dir * t.x)
}

/// Fits the edge between rough corners `a` and `b` from mid-level crossings along its normals.
fn fit_edge(s: &Sampler, a: Vector2<f64>, b: Vector2<f64>, reach: f64) -> Option<Line> {
    let len = (b - a).norm();
    let dir = (b - a) / len;
    let normal = Vector2::new(-dir.y, dir.x);
    let margin = reach + 1.0;
    if len <= 2.0 * margin {
        return None;
    }
    let n_prof = (2.0 * reach / PROFILE_STEP_PX).floor() as usize + 1;
    let mut points = Vec::new();
    let mut t = margin;
    let mut profile = vec![0.0; n_prof];
    while t <= len - margin {
        let base = a + dir * t;
        let mut ok = true;
        for (k, v) in profile.iter_mut().enumerate() {
            let off = -reach + k as f64 * PROFILE_STEP_PX;
            let p = base + normal * off;
            match s.at(p.x, p.y) {
                Some(val) => *v = val,
                None => {
                    ok = false;
                    break;
                }
            }
        }
        if ok {
            if let Some(off) = step_edge_offset(&profile, reach) {
                points.push(base + normal * off);
            }
        }
        t += EDGE_STEP_PX;
    }
    if points.len() < MIN_EDGE_POINTS {
        return None;
    }
    let centroid = points.iter().sum::<Vector2<f64>>() / points.len() as f64;
    let cov: Matrix2<f64> = points
        .iter()
        .map(|p| (p - centroid) * (p - centroid).transpose())
        .sum();
    let eig = cov.symmetric_eigen();
    let major = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
        0
    } else {
        1
    };
    let mut line_dir: Vector2<f64> = eig.eigenvectors.column(major).into_owned();
    if line_dir.dot(&dir) < 0.0 {
        line_dir = -line_dir;
    }
    Some(Line {
        point: centroid,
        dir: line_dir,
    })
}

/// Offset (px, from the profile's centre) of the step edge in a profile sampled every [`PROFILE_STEP_PX`]
/// over [−reach, reach], by the area method: the ideal step between the two end levels with the same integral.
/// Unlike the mid-level crossing of the interpolated profile, this is unbiased for a pixel-integrated
/// (box-filtered) edge at any sub-pixel phase (the crossing is off by up to ≈ 0.09 px, measured and derived:
/// e / (0.5 + e) − e for an edge at e px from a pixel centre).
fn step_edge_offset(profile: &[f64], reach: f64) -> Option<f64> {
    /// Samples averaged at each end for the plateau levels.
    const END_SAMPLES: usize = 2;
    let n = profile.len();
    let lo_end = profile[..END_SAMPLES].iter().sum::<f64>() / END_SAMPLES as f64;
    let hi_end = profile[n - END_SAMPLES..].iter().sum::<f64>() / END_SAMPLES as f64;
    if (hi_end - lo_end).abs() < MIN_CONTRAST {
        return None;
    }
    let f = |v: f64| (v - lo_end) / (hi_end - lo_end);
    // Trapezoid integral of the normalised profile (0 at the start, 1 at the end) over [−reach, reach].
    let inner: f64 = profile[1..n - 1].iter().map(|&v| f(v)).sum();
    let integral = PROFILE_STEP_PX * (inner + 0.5 * (f(profile[0]) + f(profile[n - 1])));
    let x_end = -reach + (n - 1) as f64 * PROFILE_STEP_PX;
    let edge = x_end - integral;
    (edge > -reach && edge < x_end).then_some(edge)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // A ramp from 0 to 100 between the samples at 0 and 0.5 px (its centre at 0.25 px), flat outside, has
            // its equal-area step at 0.25 px; the trapezoid rule is exact for a profile linear between samples (1e-12).
    fn step_edge_of_a_ramp() {
        let reach = 1.0;
        let prof: Vec<f64> = (0..9)
            .map(|k| -reach + k as f64 * PROFILE_STEP_PX)
            .map(|x| (50.0 + 50.0 * (x - 0.25) / 0.25).clamp(0.0, 100.0))
            .collect();
        let off = step_edge_offset(&prof, reach).unwrap();
        assert!((off - 0.25).abs() < 1e-12, "{off}");
        assert!(step_edge_offset(&[10.0; 9], reach).is_none());
    }

    #[test] // A pixel-integrated step at 0.25 px past a pixel centre (pixels at 0, ±1, ±2; the pixel at 0 is
            // 25 % white), sampled by linear interpolation as the refinement does: the area method finds 0.25 px within
            // 1e-9, where the mid-level crossing would give 0.25 / 0.75 = 0.333 px.
    fn step_edge_of_a_pixel_integrated_step() {
        let pixel = |c: f64| {
            if c <= -1.0 {
                0.0
            } else if c >= 1.0 {
                200.0
            } else {
                200.0 * 0.25
            }
        };
        let lerp = |x: f64| {
            let c0 = x.floor();
            let t = x - c0;
            (1.0 - t) * pixel(c0) + t * pixel(c0 + 1.0)
        };
        let reach = 2.0;
        let prof: Vec<f64> = (0..17)
            .map(|k| lerp(-reach + k as f64 * PROFILE_STEP_PX))
            .collect();
        let off = step_edge_offset(&prof, reach).unwrap();
        assert!((off - 0.25).abs() < 1e-9, "{off}");
    }
}
