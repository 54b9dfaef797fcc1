//! Tendon routings: a body-frame offset d(s) = (0, y(s), z(s)) from the centre line with its explicit
//! derivative, and the tendon's wrench per unit tension (`docs/model.md` §4.1).
//!
//! Offsets are functions of the normalized arc length s ∈ [0, 1]; [`TendonPath::offset`] returns d (m)
//! and d′ = ∂d/∂x per metre of rod (x = sL), so slopes carry the 1/L.

use crate::math::{skew, Mat3, Vec3, Vec6};
use crate::rod::params::check;
use crate::rod::ModelError;
use serde::{Deserialize, Serialize};

/// Shape of a tendon's path in the rod's body frame (offsets along local y and z, m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum TendonPath {
    /// A constant offset.
    Constant {
        /// Offset along local y (m).
        #[serde(default)]
        y_m: f64,
        /// Offset along local z (m).
        #[serde(default)]
        z_m: f64,
    },
    /// Linear from the base value to the tip value (SoRoSim's "oblique"). Thesis tendon 1: z 15 mm → 0.
    Linear {
        /// y at s = 0 (m).
        #[serde(default)]
        y_base_m: f64,
        /// z at s = 0 (m).
        #[serde(default)]
        z_base_m: f64,
        /// y at s = 1 (m).
        #[serde(default)]
        y_tip_m: f64,
        /// z at s = 1 (m).
        #[serde(default)]
        z_tip_m: f64,
    },
    /// offset + amplitude · sin(π·half_waves·s + phase), per axis.
    Sinusoid {
        /// Amplitude along y (m).
        #[serde(default)]
        amplitude_y_m: f64,
        /// Amplitude along z (m).
        #[serde(default)]
        amplitude_z_m: f64,
        /// Number of half waves over the rod (n in sin(nπs)).
        half_waves: f64,
        /// Phase (rad).
        #[serde(default)]
        phase_rad: f64,
        /// Constant offset along y (m).
        #[serde(default)]
        offset_y_m: f64,
        /// Constant offset along z (m).
        #[serde(default)]
        offset_z_m: f64,
    },
    /// Straight segments through knots (s strictly increasing from 0 to 1); the slope at a knot is the
    /// slope of the segment that starts there (the last segment's at s = 1). Thesis tendons 2 and 3.
    PiecewiseLinear {
        /// Knot positions s (strictly increasing, first 0, last 1).
        s: Vec<f64>,
        /// y at the knots (m); empty means all zero.
        #[serde(default)]
        y_m: Vec<f64>,
        /// z at the knots (m); empty means all zero.
        #[serde(default)]
        z_m: Vec<f64>,
    },
}

/// A tendon: a name and a path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tendon {
    /// Name used in reports (e.g. "linear", "sine1").
    pub name: String,
    /// Routing.
    pub path: TendonPath,
}

impl TendonPath {
    /// Body-frame offset d(s) (m) and its derivative d′ = ∂d/∂x (m/m) for a rod of length `length_m`.
    pub fn offset(&self, s: f64, length_m: f64) -> (Vec3, Vec3) {
        let (y, z, dy, dz) = match self {
            TendonPath::Constant { y_m, z_m } => (*y_m, *z_m, 0.0, 0.0),
            TendonPath::Linear {
                y_base_m,
                z_base_m,
                y_tip_m,
                z_tip_m,
            } => (
                y_base_m + s * (y_tip_m - y_base_m),
                z_base_m + s * (z_tip_m - z_base_m),
                y_tip_m - y_base_m,
                z_tip_m - z_base_m,
            ),
            TendonPath::Sinusoid {
                amplitude_y_m,
                amplitude_z_m,
                half_waves,
                phase_rad,
                offset_y_m,
                offset_z_m,
            } => {
                let w = std::f64::consts::PI * half_waves;
                let (sn, cs) = (w * s + phase_rad).sin_cos();
                (
                    offset_y_m + amplitude_y_m * sn,
                    offset_z_m + amplitude_z_m * sn,
                    amplitude_y_m * w * cs,
                    amplitude_z_m * w * cs,
                )
            }
            TendonPath::PiecewiseLinear { s: knots, y_m, z_m } => {
                let last = knots.len() - 2;
                let i = knots.partition_point(|k| *k <= s).saturating_sub(1).min(last);
                let ds = knots[i + 1] - knots[i];
                let t = (s - knots[i]) / ds;
                let at = |v: &Vec<f64>| -> (f64, f64) {
                    if v.is_empty() {
                        (0.0, 0.0)
                    } else {
                        (v[i] + t * (v[i + 1] - v[i]), (v[i + 1] - v[i]) / ds)
                    }
                };
                let (y, dy) = at(y_m);
                let (z, dz) = at(z_m);
                (y, z, dy, dz)
            }
        };
        (Vec3::new(0.0, y, z), Vec3::new(0.0, dy / length_m, dz / length_m))
    }

    /// Whether the path lies in the rod's x–z plane: every y offset (and so every y slope) exactly zero.
    pub fn in_xz_plane(&self) -> bool {
        match self {
            TendonPath::Constant { y_m, .. } => *y_m == 0.0,
            TendonPath::Linear {
                y_base_m, y_tip_m, ..
            } => *y_base_m == 0.0 && *y_tip_m == 0.0,
            TendonPath::Sinusoid {
                amplitude_y_m,
                offset_y_m,
                ..
            } => *amplitude_y_m == 0.0 && *offset_y_m == 0.0,
            TendonPath::PiecewiseLinear { y_m, .. } => y_m.iter().all(|y| *y == 0.0),
        }
    }

    /// Validates the path; `field` prefixes the error (e.g. `tendons[1].path`).
    pub fn validate(&self, field: &str) -> Result<(), ModelError> {
        match self {
            TendonPath::Constant { y_m, z_m } => {
                check(&format!("{field}.y_m"), *y_m, true, "finite")?;
                check(&format!("{field}.z_m"), *z_m, true, "finite")
            }
            TendonPath::Linear {
                y_base_m,
                z_base_m,
                y_tip_m,
                z_tip_m,
            } => {
                for (name, v) in [
                    ("y_base_m", y_base_m),
                    ("z_base_m", z_base_m),
                    ("y_tip_m", y_tip_m),
                    ("z_tip_m", z_tip_m),
                ] {
                    check(&format!("{field}.{name}"), *v, true, "finite")?;
                }
                Ok(())
            }
            TendonPath::Sinusoid {
                amplitude_y_m,
                amplitude_z_m,
                half_waves,
                phase_rad,
                offset_y_m,
                offset_z_m,
            } => {
                for (name, v) in [
                    ("amplitude_y_m", amplitude_y_m),
                    ("amplitude_z_m", amplitude_z_m),
                    ("half_waves", half_waves),
                    ("phase_rad", phase_rad),
                    ("offset_y_m", offset_y_m),
                    ("offset_z_m", offset_z_m),
                ] {
                    check(&format!("{field}.{name}"), *v, true, "finite")?;
                }
                Ok(())
            }
            TendonPath::PiecewiseLinear { s, y_m, z_m } => {
                if s.len() < 2 {
                    return Err(ModelError::invalid(
                        format!("{field}.s"),
                        format!("needs at least 2 knots, got {}", s.len()),
                    ));
                }
                for (i, v) in s.iter().enumerate() {
                    check(&format!("{field}.s[{i}]"), *v, true, "finite")?;
                }
                if s.windows(2).any(|p| p[1] <= p[0]) {
                    return Err(ModelError::invalid(
                        format!("{field}.s"),
                        "knots must be strictly increasing",
                    ));
                }
                if s[0] != 0.0 || s[s.len() - 1] != 1.0 {
                    return Err(ModelError::invalid(
                        format!("{field}.s"),
                        format!("knots must run from 0 to 1, got {} .. {}", s[0], s[s.len() - 1]),
                    ));
                }
                for (name, v) in [("y_m", y_m), ("z_m", z_m)] {
                    if !v.is_empty() && v.len() != s.len() {
                        return Err(ModelError::invalid(
                            format!("{field}.{name}"),
                            format!("has {} values for {} knots", v.len(), s.len()),
                        ));
                    }
                    for (i, x) in v.iter().enumerate() {
                        check(&format!("{field}.{name}[{i}]"), *x, true, "finite")?;
                    }
                }
                Ok(())
            }
        }
    }
}

/// The tendon path's body-frame tangent τ = k × d + p + d′ (its norm is the local stretch of the tendon,
/// m per m of rod) for the strain `xi` = [k; p].
#[inline]
pub fn path_tangent(xi: &Vec6, d: &Vec3, dd: &Vec3) -> Vec3 {
    let k = Vec3::new(xi[0], xi[1], xi[2]);
    let p = Vec3::new(xi[3], xi[4], xi[5]);
    k.cross(d) + p + dd
}

/// The wrench per unit actuator strength Φ_a = [d × t; t] with t = τ/|τ|, and |τ|.
#[inline]
pub fn unit_wrench(xi: &Vec6, d: &Vec3, dd: &Vec3) -> (Vec6, f64) {
    let tau = path_tangent(xi, d, dd);
    let n = tau.norm();
    let t = tau / n;
    let m = d.cross(&t);
    (Vec6::new(m.x, m.y, m.z, t.x, t.y, t.z), n)
}

/// ∂Φ_a/∂ξ (6×6, symmetric) = (1/|τ|) [[d̃ t̃² d̃, −d̃ t̃²], [t̃² d̃, −t̃²]]: the Hessian of |τ| in ξ.
pub fn unit_wrench_jacobian(xi: &Vec6, d: &Vec3, dd: &Vec3) -> nalgebra::Matrix6<f64> {
    let tau = path_tangent(xi, d, dd);
    let n = tau.norm();
    let t = tau / n;
    let dt: Mat3 = skew(d);
    let tt = skew(&t);
    let tt2 = tt * tt;
    let mut h = nalgebra::Matrix6::zeros();
    h.fixed_view_mut::<3, 3>(0, 0).copy_from(&(dt * tt2 * dt / n));
    h.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-(dt * tt2) / n));
    h.fixed_view_mut::<3, 3>(3, 0).copy_from(&(tt2 * dt / n));
    h.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-tt2 / n));
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // Bent about y at κ = 2 rad/m, a tendon 15 mm off-axis in −z... τ = p + k × d: (1 + κz·(-1)...) checked by hand.
    fn bending_stretches_offset_tendon() {
        // k = (0, 2, 0), d = (0, 0, 0.015): k × d = (2·0.015, 0, 0) = (0.03, 0, 0) → τ = (1.03, 0, 0).
        let xi = Vec6::new(0.0, 2.0, 0.0, 1.0, 0.0, 0.0);
        let tau = path_tangent(&xi, &Vec3::new(0.0, 0.0, 0.015), &Vec3::zeros());
        assert!((tau - Vec3::new(1.03, 0.0, 0.0)).norm() < 1e-15);
    }

    #[test] // Thesis tendon 2 at the knots and its segment slopes (Δz / (0.25 L)).
    fn piecewise_linear_knots_and_slopes() {
        let p = TendonPath::PiecewiseLinear {
            s: vec![0.0, 0.25, 0.5, 0.75, 1.0],
            y_m: vec![],
            z_m: vec![0.0, -0.0053, -0.0075, -0.0053, 0.0],
        };
        let l = 0.356;
        let (d, dd) = p.offset(0.25, l);
        assert!((d.z + 0.0053).abs() < 1e-15);
        assert!(
            (dd.z - (-0.0022 / (0.25 * l))).abs() < 1e-12,
            "slope of the segment starting at the knot"
        );
        let (d, dd) = p.offset(1.0, l);
        assert!(d.z.abs() < 1e-15);
        assert!((dd.z - 0.0053 / (0.25 * l)).abs() < 1e-12);
        let (d, _) = p.offset(0.125, l);
        assert!((d.z + 0.00265).abs() < 1e-15);
    }

    #[test] // Unsorted and empty knots are rejected with the field named.
    fn bad_knots_rejected() {
        let unsorted = TendonPath::PiecewiseLinear {
            s: vec![0.0, 0.5, 0.25, 1.0],
            y_m: vec![],
            z_m: vec![0.0; 4],
        };
        assert!(unsorted
            .validate("tendons[1].path")
            .unwrap_err()
            .to_string()
            .contains("tendons[1].path.s"));
        let empty = TendonPath::PiecewiseLinear {
            s: vec![],
            y_m: vec![],
            z_m: vec![],
        };
        assert!(empty.validate("t").is_err());
        let nan = TendonPath::Constant {
            y_m: f64::NAN,
            z_m: 0.0,
        };
        assert!(nan.validate("t").unwrap_err().to_string().contains("t.y_m"));
    }

    #[test] // The wrench Jacobian equals a central difference of Φ_a in ξ (1e-7) and is symmetric.
    fn unit_wrench_jacobian_vs_fd() {
        let xi = Vec6::new(0.3, 4.0, -1.5, 0.98, 0.01, -0.02);
        let d = Vec3::new(0.0, 0.004, -0.012);
        let dd = Vec3::new(0.0, 0.01, 0.03);
        let h = unit_wrench_jacobian(&xi, &d, &dd);
        let eps = 1e-6;
        for j in 0..6 {
            let mut e = Vec6::zeros();
            e[j] = eps;
            let fd = (unit_wrench(&(xi + e), &d, &dd).0 - unit_wrench(&(xi - e), &d, &dd).0) / (2.0 * eps);
            for i in 0..6 {
                assert!(
                    (h[(i, j)] - fd[i]).abs() < 1e-7,
                    "({i},{j}): {} vs {}",
                    h[(i, j)],
                    fd[i]
                );
            }
        }
        assert!((h - h.transpose()).abs().max() < 1e-14);
    }
}
