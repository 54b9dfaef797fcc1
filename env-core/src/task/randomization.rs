//! Per-episode domain randomization of the plant (seeded), with the sampled values reported in info.

use crate::rod::params::check;
use crate::rod::{ModelError, MAX_TENDONS};
use crate::tendon::{Tendon, TendonPath};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Ranges of the randomized plant parameters. Relative ranges draw uniformly in [1 − r, 1 + r]; offsets are
/// Gaussian with the given standard deviation. All zero (the default) means no randomization.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Randomization {
    /// Relative range of Young's modulus E (–).
    pub youngs_modulus_rel: f64,
    /// Relative range of the density ρ (–).
    pub density_rel: f64,
    /// Relative range of the viscosity η (–).
    pub viscosity_rel: f64,
    /// Standard deviation of each tendon's in-plane (local z) offset error at every knot (m).
    pub tendon_offset_in_plane_m: f64,
    /// Standard deviation of each tendon's out-of-plane (local y) offset error at every knot (m); a cast rod
    /// has ~1 mm (the thesis' lateral bending).
    pub tendon_offset_out_of_plane_m: f64,
    /// Range of the tendon pretension (> 0) or slack (< 0), uniform in [−r, r] per tendon (N): the applied
    /// tension is max(0, T + pretension).
    pub tendon_pretension_n: f64,
    /// Relative range of the gravity magnitude (–).
    pub gravity_magnitude_rel: f64,
    /// Largest tilt of the gravity direction (rad), uniform in angle about a random horizontal axis.
    pub gravity_tilt_rad: f64,
    /// Largest actuation delay of the residual (control steps), uniform in 0..=max.
    pub actuation_delay_steps_max: u32,
}

/// Values drawn for one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomizationSample {
    /// Factor on E.
    pub youngs_modulus_factor: f64,
    /// Factor on ρ.
    pub density_factor: f64,
    /// Factor on η.
    pub viscosity_factor: f64,
    /// Pretension per plant tendon (N).
    pub pretension_n: [f64; MAX_TENDONS],
    /// Gravity vector (m/s²).
    pub gravity_m_s2: [f64; 3],
    /// Actuation delay (control steps).
    pub delay_steps: u32,
    /// Plant tendons with their offset errors.
    pub tendons: Vec<Tendon>,
    /// RMS out-of-plane offset error over knots and tendons (m).
    pub out_of_plane_rms_m: f64,
}

impl Randomization {
    /// Validates the ranges.
    pub fn validate(&self) -> Result<(), ModelError> {
        for (name, v, max) in [
            ("randomization.youngs_modulus_rel", self.youngs_modulus_rel, 0.9),
            ("randomization.density_rel", self.density_rel, 0.9),
            ("randomization.viscosity_rel", self.viscosity_rel, 0.9),
            (
                "randomization.gravity_magnitude_rel",
                self.gravity_magnitude_rel,
                0.9,
            ),
            ("randomization.gravity_tilt_rad", self.gravity_tilt_rad, 1.5),
            (
                "randomization.tendon_offset_in_plane_m",
                self.tendon_offset_in_plane_m,
                0.01,
            ),
            (
                "randomization.tendon_offset_out_of_plane_m",
                self.tendon_offset_out_of_plane_m,
                0.01,
            ),
            (
                "randomization.tendon_pretension_n",
                self.tendon_pretension_n,
                100.0,
            ),
        ] {
            check(name, v, (0.0..=max).contains(&v), &format!("in [0, {max}]"))?;
        }
        if self.actuation_delay_steps_max > 100 {
            return Err(ModelError::invalid(
                "randomization.actuation_delay_steps_max",
                "must be <= 100",
            ));
        }
        Ok(())
    }

    /// Whether anything is randomized.
    pub fn is_active(&self) -> bool {
        *self != Randomization::default()
    }

    /// Whether every sample keeps an in-plane model in the x–z plane: no out-of-plane tendon offset error
    /// and no gravity tilt (whose random horizontal axis would give gravity a y component).
    pub fn keeps_plane(&self) -> bool {
        self.tendon_offset_out_of_plane_m == 0.0 && self.gravity_tilt_rad == 0.0
    }

    /// Draws one episode's values. Tendon offset errors perturb every knot (piecewise-linear paths) or
    /// add a constant (other paths).
    pub fn sample<R: Rng>(&self, tendons: &[Tendon], gravity: [f64; 3], rng: &mut R) -> RandomizationSample {
        let mut uni = |r: f64| {
            if r > 0.0 {
                1.0 + r * (2.0 * rng.random::<f64>() - 1.0)
            } else {
                1.0
            }
        };
        let e = uni(self.youngs_modulus_rel);
        let rho = uni(self.density_rel);
        let eta = uni(self.viscosity_rel);
        let gmag = uni(self.gravity_magnitude_rel);
        let mut pretension = [0.0; MAX_TENDONS];
        for p in pretension.iter_mut().take(tendons.len()) {
            if self.tendon_pretension_n > 0.0 {
                *p = self.tendon_pretension_n * (2.0 * rng.random::<f64>() - 1.0);
            }
        }
        let mut g = nalgebra::Vector3::from(gravity) * gmag;
        if self.gravity_tilt_rad > 0.0 {
            let tilt = self.gravity_tilt_rad * rng.random::<f64>();
            let az = std::f64::consts::TAU * rng.random::<f64>();
            let axis = nalgebra::Vector3::new(az.cos(), az.sin(), 0.0) * tilt;
            g = crate::math::exp_so3(&axis) * g;
        }
        let delay = if self.actuation_delay_steps_max > 0 {
            rng.random_range(0..=self.actuation_delay_steps_max)
        } else {
            0
        };
        let normal = |s: f64| Normal::new(0.0, s.max(0.0)).expect("sigma >= 0");
        let (nz, ny) = (
            normal(self.tendon_offset_in_plane_m),
            normal(self.tendon_offset_out_of_plane_m),
        );
        let mut sum_sq = 0.0;
        let mut count = 0usize;
        let mut out = Vec::with_capacity(tendons.len());
        for t in tendons {
            let path = match &t.path {
                TendonPath::PiecewiseLinear { s, y_m, z_m } => {
                    let mut y = if y_m.is_empty() {
                        vec![0.0; s.len()]
                    } else {
                        y_m.clone()
                    };
                    let mut z = if z_m.is_empty() {
                        vec![0.0; s.len()]
                    } else {
                        z_m.clone()
                    };
                    for (yy, zz) in y.iter_mut().zip(z.iter_mut()) {
                        let dy = ny.sample(rng);
                        *yy += dy;
                        *zz += nz.sample(rng);
                        sum_sq += dy * dy;
                        count += 1;
                    }
                    TendonPath::PiecewiseLinear {
                        s: s.clone(),
                        y_m: y,
                        z_m: z,
                    }
                }
                TendonPath::Sinusoid {
                    amplitude_y_m,
                    amplitude_z_m,
                    half_waves,
                    phase_rad,
                    offset_y_m,
                    offset_z_m,
                } => {
                    // Not piecewise linear: keep the shape, shift it by one sampled error per axis.
                    let (dy, dz) = (ny.sample(rng), nz.sample(rng));
                    sum_sq += dy * dy;
                    count += 1;
                    TendonPath::Sinusoid {
                        amplitude_y_m: *amplitude_y_m,
                        amplitude_z_m: *amplitude_z_m,
                        half_waves: *half_waves,
                        phase_rad: *phase_rad,
                        offset_y_m: offset_y_m + dy,
                        offset_z_m: offset_z_m + dz,
                    }
                }
                straight => {
                    // Constant and linear paths stay linear with an error sampled at each end.
                    let (dy0, dz0, dy1, dz1) =
                        (ny.sample(rng), nz.sample(rng), ny.sample(rng), nz.sample(rng));
                    sum_sq += dy0 * dy0 + dy1 * dy1;
                    count += 2;
                    let (d0, _) = straight.offset(0.0, 1.0);
                    let (d1, _) = straight.offset(1.0, 1.0);
                    TendonPath::Linear {
                        y_base_m: d0.y + dy0,
                        z_base_m: d0.z + dz0,
                        y_tip_m: d1.y + dy1,
                        z_tip_m: d1.z + dz1,
                    }
                }
            };
            out.push(Tendon {
                name: t.name.clone(),
                path,
            });
        }
        RandomizationSample {
            youngs_modulus_factor: e,
            density_factor: rho,
            viscosity_factor: eta,
            pretension_n: pretension,
            gravity_m_s2: [g.x, g.y, g.z],
            delay_steps: delay,
            tendons: out,
            out_of_plane_rms_m: if count > 0 {
                (sum_sq / count as f64).sqrt()
            } else {
                0.0
            },
        }
    }
}
