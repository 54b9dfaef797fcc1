//! The GVS rod as a digital twin of the emulated arm: from the motors' tendon length changes, the static
//! configuration the real rod would take (gravity on), and the poses of its linkage markers.
//!
//! A tendon in position control is inextensible: where its motor has wound it in, its tension rises until
//! the rod's tendon path is exactly as long as the free length; where the motor has let out more than the
//! path needs, the tendon is slack (zero tension). So the twin solves for the tensions `T ≥ 0` whose static
//! equilibrium `q(T)` (−B(q)T − Kq + F_g(q) = 0, `softrod_core::equilibrium`) has path length changes
//! `Δl(q) = l(q) − l(0)` equal to the commanded ones on every taut tendon: Gauss–Newton on `T` with a
//! forward-difference Jacobian and the bounds `0 ≤ T ≤ T_max` (`control::bounded_least_squares`); a tendon
//! at zero tension whose path is shorter than its free length (slack) drops out of the fit.
//! Path lengths are the quadrature lengths of `task::metrics::tendon_lengths` (the ones whose gradient is B).

use softrod_core::control::bounded_least_squares;
use softrod_core::equilibrium::rod_equilibrium;
use softrod_core::math::{Pose, Vec3};
use softrod_core::rod::{KinematicGrid, ModelError, Rod, MAX_DOF, MAX_TENDONS};
use softrod_core::statics::StaticsConfig;
use softrod_core::task::metrics::tendon_lengths;

/// Gauss–Newton iterations on the tensions per solve (each costs n_tendons + 1 static solves).
pub const TWIN_MAX_ITERATIONS: usize = 12;
/// The fit is converged when every taut tendon's path is within this of its free length (m): 1 µm, well
/// under one motor tick (r · 2π/4096 ≈ 15 µm at r = 10 mm).
pub const TWIN_LENGTH_TOL_M: f64 = 1e-6;
/// Forward-difference step on a tension (N): small against the 0–10 N range, large against the static
/// solver's 1e-10 N·m residual tolerance.
pub const TWIN_FD_STEP_N: f64 = 1e-3;

/// Why the twin could not find a configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TwinError {
    /// The rod or the request is malformed (wrong number of lengths, non-finite value, bad marker s).
    #[error("digital twin: {0}")]
    Invalid(String),
    /// A static equilibrium failed to converge.
    #[error("digital twin: static equilibrium failed: {0}")]
    Statics(String),
}

impl From<ModelError> for TwinError {
    fn from(e: ModelError) -> Self {
        Self::Invalid(e.to_string())
    }
}

/// The twin's latest solution.
#[derive(Debug, Clone, PartialEq)]
pub struct TwinState {
    /// Configuration q of the rod.
    pub q: Vec<f64>,
    /// Tendon tensions (N) that hold it there.
    pub tensions_n: Vec<f64>,
    /// Largest |path − free length| over the taut tendons (m).
    pub length_error_m: f64,
}

/// A rod under gravity whose tendons are given free lengths.
#[derive(Debug, Clone)]
pub struct RodTwin {
    rod: Rod,
    gravity: Vec3,
    tension_max_n: f64,
    rest_lengths_m: Vec<f64>,
    grid: KinematicGrid,
    statics: StaticsConfig,
    state: TwinState,
}

impl RodTwin {
    /// A twin of `rod` under `gravity` (m/s²) with markers at normalized arc lengths `markers_s`, tensions
    /// bounded by `tension_max_n`; starts straight and slack.
    pub fn new(rod: Rod, gravity: Vec3, markers_s: &[f64], tension_max_n: f64) -> Result<Self, TwinError> {
        if !(tension_max_n.is_finite() && tension_max_n > 0.0) {
            return Err(TwinError::Invalid(format!(
                "tension bound {tension_max_n} N must be positive"
            )));
        }
        let n = rod.dof();
        let rest_lengths_m = tendon_lengths(&rod, &vec![0.0; n]).0;
        let grid = rod.kinematic_grid(markers_s)?;
        let np = rod.n_tendons();
        Ok(Self {
            rod,
            gravity,
            tension_max_n,
            rest_lengths_m,
            grid,
            statics: StaticsConfig::default(),
            state: TwinState {
                q: vec![0.0; n],
                tensions_n: vec![0.0; np],
                length_error_m: 0.0,
            },
        })
    }

    /// The latest solution.
    pub fn state(&self) -> &TwinState {
        &self.state
    }

    /// Path length changes Δl(q) = l(q) − l(0) (m) of the tendons at `q`.
    pub fn length_changes_m(&self, q: &[f64]) -> Vec<f64> {
        tendon_lengths(&self.rod, q)
            .0
            .iter()
            .zip(&self.rest_lengths_m)
            .map(|(l, l0)| l - l0)
            .collect()
    }

    /// Residuals path − free (m) and the largest one over the taut tendons.
    fn mismatch(&self, q: &[f64], t: &[f64], free_changes_m: &[f64]) -> (Vec<f64>, f64) {
        let r: Vec<f64> = self
            .length_changes_m(q)
            .iter()
            .zip(free_changes_m)
            .map(|(path, free)| path - free)
            .collect();
        // A slack tendon (no tension, path shorter than the free length) is satisfied.
        let e = (0..r.len())
            .filter(|&i| t[i] > 0.0 || r[i] > 0.0)
            .map(|i| r[i].abs())
            .fold(0.0, f64::max);
        (r, e)
    }

    fn equilibrium(&self, tensions_n: &[f64], q0: &[f64]) -> Result<Vec<f64>, TwinError> {
        rod_equilibrium(&self.rod, tensions_n, self.gravity, q0, &self.statics)
            .map(|(q, _)| q)
            .map_err(|e| TwinError::Statics(e.to_string()))
    }

    /// Solves for the configuration whose taut tendons have free-length changes `free_changes_m` (m, one per
    /// tendon, negative = wound in), warm-started from the last solution.
    pub fn solve(&mut self, free_changes_m: &[f64]) -> Result<&TwinState, TwinError> {
        let np = self.rod.n_tendons();
        if free_changes_m.len() != np {
            return Err(TwinError::Invalid(format!(
                "{} length changes for {np} tendons",
                free_changes_m.len()
            )));
        }
        if let Some(v) = free_changes_m.iter().find(|v| !v.is_finite()) {
            return Err(TwinError::Invalid(format!("non-finite length change {v} m")));
        }
        let mut t = self.state.tensions_n.clone();
        let mut q = self.equilibrium(&t, &self.state.q)?;
        let (mut r, mut error_m) = self.mismatch(&q, &t, free_changes_m);
        for _ in 0..TWIN_MAX_ITERATIONS {
            if error_m <= TWIN_LENGTH_TOL_M {
                break;
            }
            // Active set: the taut tendons (tension on, or path longer than the free length); slack ones stay at 0.
            let taut: Vec<usize> = (0..np).filter(|&i| t[i] > 0.0 || r[i] > 0.0).collect();
            let m = taut.len();
            let base = self.length_changes_m(&q);
            let mut a = [[0.0; MAX_TENDONS]; MAX_DOF];
            for (cj, &j) in taut.iter().enumerate() {
                let mut tj = t.clone();
                tj[j] += TWIN_FD_STEP_N;
                let dl = self.length_changes_m(&self.equilibrium(&tj, &q)?);
                for (ri, &i) in taut.iter().enumerate() {
                    a[ri][cj] = (dl[i] - base[i]) / TWIN_FD_STEP_N;
                }
            }
            // Linearized on the taut set: r + A (x − t) = 0, for x in the box.
            let mut b = [0.0; MAX_DOF];
            for (ri, &i) in taut.iter().enumerate() {
                b[ri] = (0..m).map(|cj| a[ri][cj] * t[taut[cj]]).sum::<f64>() - r[i];
            }
            let x = bounded_least_squares(&a, &b, m, m, self.tension_max_n).tensions;
            let mut goal = vec![0.0; np];
            for (cj, &j) in taut.iter().enumerate() {
                goal[j] = x[cj];
            }
            // Backtracking: halve the step until the mismatch decreases.
            let mut step = 1.0;
            loop {
                let trial: Vec<f64> = t.iter().zip(&goal).map(|(a, g)| a + step * (g - a)).collect();
                let q_trial = self.equilibrium(&trial, &q)?;
                let (r_trial, e_trial) = self.mismatch(&q_trial, &trial, free_changes_m);
                if e_trial < error_m || step < 1.0 / 32.0 {
                    (t, q, r, error_m) = (trial, q_trial, r_trial, e_trial);
                    break;
                }
                step *= 0.5;
            }
        }
        self.state = TwinState {
            q,
            tensions_n: t,
            length_error_m: error_m,
        };
        Ok(&self.state)
    }

    /// World poses of the markers at the current configuration (centre-line frames: x along the rod).
    pub fn marker_poses(&self) -> Vec<Pose> {
        let mut out = vec![Pose::identity(); self.grid.s.len()];
        self.rod.poses(&self.grid, &self.state.q, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use softrod_core::preset::Preset;

    fn twin() -> RodTwin {
        let p = Preset::thesis();
        RodTwin::new(p.build_rod().unwrap(), p.gravity(), &p.linkages_s, 20.0).unwrap()
    }

    #[test] // Round trip: the tendon lengths of the equilibrium under known tensions give back that configuration.
    fn recovers_the_configuration_of_known_tensions() {
        let mut tw = twin();
        let truth_t = [3.0, 0.5, 1.0];
        let q_truth = tw.equilibrium(&truth_t, &vec![0.0; tw.rod.dof()]).unwrap();
        let dl = tw.length_changes_m(&q_truth);
        let s = tw.solve(&dl).unwrap().clone();
        assert!(s.length_error_m <= TWIN_LENGTH_TOL_M, "{}", s.length_error_m);
        for (a, b) in s.q.iter().zip(&q_truth) {
            // 1 µm of tendon over a ~15 mm moment arm is ~1e-4 rad of bending; allow 1e-3.
            assert!((a - b).abs() < 1e-3, "q {:?} vs {:?}", s.q, q_truth);
        }
    }

    #[test] // All tendons let out: every tendon slack, the rod sags under gravity alone (T = 0).
    fn slack_tendons_carry_no_tension() {
        let mut tw = twin();
        let s = tw.solve(&[0.05, 0.05, 0.05]).unwrap().clone();
        assert!(s.tensions_n.iter().all(|t| *t == 0.0), "{:?}", s.tensions_n);
        let sag = tw.equilibrium(&[0.0; 3], &vec![0.0; tw.rod.dof()]).unwrap();
        for (a, b) in s.q.iter().zip(&sag) {
            assert!((a - b).abs() < 1e-9);
        }
    }

    #[test]
    fn wrong_length_count_is_an_error() {
        assert!(matches!(twin().solve(&[0.0]), Err(TwinError::Invalid(_))));
        assert!(matches!(
            twin().solve(&[f64::NAN, 0.0, 0.0]),
            Err(TwinError::Invalid(_))
        ));
    }
}
