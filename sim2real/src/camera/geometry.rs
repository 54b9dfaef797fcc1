//! Rigid poses and their conversions to and from OpenCV's rotation-vector + translation form.
//!
//! A pose `a_from_b` maps coordinates in frame b to frame a (`p_a = a_from_b * p_b`); positions are metres.

use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};
use opencv::core::{Mat, CV_64F};
use opencv::prelude::*;

use super::error::{CameraError, CameraResult, OpenCvContext};

/// Builds a pose from a rotation vector (axis × angle, rad) and a translation (m), OpenCV's `rvec`/`tvec`.
pub fn pose_from_rvec_tvec(rvec_rad: [f64; 3], tvec_m: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(tvec_m[0], tvec_m[1], tvec_m[2]),
        UnitQuaternion::from_scaled_axis(Vector3::from(rvec_rad)),
    )
}

/// The rotation vector (rad) and translation (m) of a pose, OpenCV's `rvec`/`tvec`.
pub fn rvec_tvec_from_pose(pose: &Isometry3<f64>) -> ([f64; 3], [f64; 3]) {
    let r = pose.rotation.scaled_axis();
    let t = pose.translation.vector;
    ([r.x, r.y, r.z], [t.x, t.y, t.z])
}

/// Builds a pose from a homogeneous 4×4 matrix given row by row; the rotation block must be orthonormal
/// (‖RᵀR − I‖ ≤ 1e-6) with det = +1 and the last row [0, 0, 0, 1].
pub fn pose_from_matrix(rows: &[[f64; 4]; 4]) -> CameraResult<Isometry3<f64>> {
    const ORTHONORMAL_TOL: f64 = 1e-6;
    let m = Matrix4::from_fn(|i, j| rows[i][j]);
    if m.iter().any(|v| !v.is_finite()) {
        return Err(CameraError::InvalidInput(
            "4×4 transform has a non-finite entry".into(),
        ));
    }
    let last = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    if last != [0.0, 0.0, 0.0, 1.0] {
        return Err(CameraError::InvalidInput(format!(
            "4×4 transform's last row is {last:?}, expected [0, 0, 0, 1]"
        )));
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let err = (r.transpose() * r - Matrix3::identity()).norm();
    if err > ORTHONORMAL_TOL || r.determinant() < 0.0 {
        return Err(CameraError::InvalidInput(format!(
            "4×4 transform's rotation block is not a rotation (‖RᵀR − I‖ = {err:.2e}, det = {:.6})",
            r.determinant()
        )));
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry3::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        rot,
    ))
}

/// A 3×1 `CV_64F` column from three values (for `rvec`/`tvec` arguments).
pub(crate) fn mat_from_vec3(v: [f64; 3]) -> CameraResult<Mat> {
    Mat::from_slice(&v)
        .and_then(|m| m.reshape(1, 3).and_then(|m| m.try_clone()))
        .ctx("building a 3-vector")
}

/// Reads a 3-element `CV_64F` Mat (any shape) into an array.
pub(crate) fn vec3_from_mat(m: &Mat) -> CameraResult<[f64; 3]> {
    if m.total() != 3 || m.typ() != CV_64F {
        return Err(CameraError::InvalidInput(format!(
            "expected a 3-element f64 Mat, got {} elements of type {}",
            m.total(),
            m.typ()
        )));
    }
    let d = m.data_typed::<f64>().ctx("reading a 3-vector")?;
    Ok([d[0], d[1], d[2]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test] // A quarter turn about z maps x to y; the round trip through rvec/tvec is exact to 1e-12.
    fn rvec_round_trip_quarter_turn() {
        let pose = pose_from_rvec_tvec([0.0, 0.0, std::f64::consts::FRAC_PI_2], [0.1, -0.2, 0.5]);
        let p = pose * nalgebra::Point3::new(1.0, 0.0, 0.0);
        assert_relative_eq!(p.coords, Vector3::new(0.1, 0.8, 0.5), epsilon = 1e-12);
        let (r, t) = rvec_tvec_from_pose(&pose);
        assert_relative_eq!(r[2], std::f64::consts::FRAC_PI_2, epsilon = 1e-12);
        assert_eq!(t, [0.1, -0.2, 0.5]);
    }

    #[test] // A reflection (det = −1) and a bad last row are refused with the cause named.
    fn matrix_validation() {
        let mut rows = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, -1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let e = pose_from_matrix(&rows).unwrap_err().to_string();
        assert!(e.contains("not a rotation"), "{e}");
        rows[2][2] = 1.0;
        rows[3][0] = 1.0;
        let e = pose_from_matrix(&rows).unwrap_err().to_string();
        assert!(e.contains("last row"), "{e}");
        rows[3][0] = 0.0;
        rows[0][3] = 0.25;
        let p = pose_from_matrix(&rows).unwrap();
        assert_eq!(p.translation.vector, Vector3::new(0.25, 0.0, 0.0));
    }
}
