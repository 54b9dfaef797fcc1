//! One rod as a [`SecondOrderSystem`]: `M(q) q̈ = B(q) u − K q − D q̇ + F_g(q) + F_c(q, q̇)`, with the tendon
//! tensions a function of `(t, q, q̇)` evaluated inside the right-hand side (SoRoSim's CustomActuatorInput,
//! `docs/model.md` §5) and the core input `u = −T` (`docs/model.md`).
//!
//! Tensions are pulls, `T ≥ 0`. A negative or non-finite tension from the input is an **error** naming the
//! tendon and the value (not clipped): a tendon that pushes is a bug in the input, and clipping it would
//! hide the bug and make the dynamics depend on it silently.

use crate::math::Vec3;
use crate::rod::{Rod, RodTerms, MAX_DOF, MAX_TENDONS};
use crate::system::{SecondOrderSystem, SystemError};
use crate::task::ReferenceProfile;

/// Tendon tensions as a function of time and state, evaluated at every right-hand-side call.
pub trait TendonInput {
    /// Writes the tensions `T ≥ 0` (N, pull) at `(t, q, q̇)` into `out` (one entry per tendon of the rod).
    fn tensions(&mut self, t: f64, q: &[f64], qd: &[f64], out: &mut [f64]);

    /// Times at which the tensions jump (sorted); adaptive integrators restart there. Default: none.
    ///
    /// At a breakpoint `b` the input must already give the new value (right-continuous): the integrators
    /// evaluate the end of the segment before `b` at its left limit `b⁻` and start the next one at `b`.
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
}

impl<F> TendonInput for F
where
    F: FnMut(f64, &[f64], &[f64], &mut [f64]),
{
    fn tensions(&mut self, t: f64, q: &[f64], qd: &[f64], out: &mut [f64]) {
        self(t, q, qd, out)
    }
}

/// A reference profile drives the tendons open-loop: `T(t)`, with its jump times as breakpoints.
impl TendonInput for ReferenceProfile {
    fn tensions(&mut self, t: f64, _q: &[f64], _qd: &[f64], out: &mut [f64]) {
        let all = ReferenceProfile::tensions(self, t);
        let n = out.len().min(MAX_TENDONS);
        out[..n].copy_from_slice(&all[..n]);
    }

    fn breakpoints(&self) -> Vec<f64> {
        ReferenceProfile::breakpoints(self)
    }
}

/// Slack tendons: `T = 0` at all times.
#[derive(Debug, Clone, Copy, Default)]
pub struct SlackTendons;

impl TendonInput for SlackTendons {
    fn tensions(&mut self, _t: f64, _q: &[f64], _qd: &[f64], out: &mut [f64]) {
        out.fill(0.0);
    }
}

/// One rod under gravity, driven by a [`TendonInput`], as a [`SecondOrderSystem`].
pub struct RodSystem<'a, I> {
    rod: &'a Rod,
    gravity: Vec3,
    input: I,
    terms: RodTerms,
    tensions_n: [f64; MAX_TENDONS],
}

impl<'a, I: TendonInput> RodSystem<'a, I> {
    /// The rod `rod` under the global gravitational acceleration `gravity` (m/s²), driven by `input`.
    pub fn new(rod: &'a Rod, gravity: Vec3, input: I) -> Self {
        Self {
            rod,
            gravity,
            input,
            terms: RodTerms::default(),
            tensions_n: [0.0; MAX_TENDONS],
        }
    }

    /// The rod.
    pub fn rod(&self) -> &Rod {
        self.rod
    }

    /// The gravity (m/s²).
    pub fn gravity(&self) -> &Vec3 {
        &self.gravity
    }

    /// The input.
    pub fn input(&self) -> &I {
        &self.input
    }

    /// The terms of the most recent evaluation (M, F_g, F_c, B, tendon lengths).
    pub fn last_terms(&self) -> &RodTerms {
        &self.terms
    }

    /// The tensions of the most recent evaluation (N), one per tendon.
    pub fn last_tensions_n(&self) -> &[f64] {
        &self.tensions_n[..self.rod.n_tendons()]
    }

    /// Total mechanical energy `E = ½ q̇ᵀ M(q) q̇ + ½ qᵀ K q + V_g(q)` (J), the quantity a conservative
    /// (D = 0, T = 0) motion keeps constant. Evaluates the rod once (does not touch the last terms).
    pub fn energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        let mut terms = RodTerms::default();
        self.rod.evaluate(q, qd, &self.gravity, &mut terms);
        self.rod.kinetic_energy(&terms, qd)
            + self.rod.elastic_energy(q)
            + self.rod.gravity_potential(q, &self.gravity)
    }
}

impl<I: TendonInput> SecondOrderSystem for RodSystem<'_, I> {
    fn dof(&self) -> usize {
        self.rod.dof()
    }

    fn acceleration(&mut self, t: f64, q: &[f64], qd: &[f64], qdd: &mut [f64]) -> Result<(), SystemError> {
        let n = self.rod.dof();
        if q.len() != n || qd.len() != n || qdd.len() != n {
            return Err(SystemError::Other(format!(
                "state lengths q = {}, q̇ = {}, q̈ = {} for a rod with {n} coordinates",
                q.len(),
                qd.len(),
                qdd.len()
            )));
        }
        if q.iter().chain(qd).any(|v| !v.is_finite()) {
            return Err(SystemError::NonFinite { what: "rod state" });
        }
        let nt = self.rod.n_tendons();
        let mut tensions = [0.0; MAX_TENDONS];
        self.input.tensions(t, q, qd, &mut tensions[..nt]);
        let mut u = [0.0; MAX_TENDONS];
        for (i, &tension) in tensions[..nt].iter().enumerate() {
            if !tension.is_finite() || tension < 0.0 {
                return Err(SystemError::Other(format!(
                    "tendon {i} ({}) got tension {tension} N at t = {t} s: tensions must be finite and ≥ 0 \
                     (tendons only pull)",
                    self.rod.tendons()[i].name
                )));
            }
            u[i] = -tension;
        }
        self.tensions_n = tensions;
        self.rod.evaluate(q, qd, &self.gravity, &mut self.terms);
        self.rod.acceleration_from(&self.terms, q, qd, &u[..nt], qdd)
    }

    fn iteration_matrices(&self, m: &mut [f64], k: &mut [f64], d: &mut [f64]) {
        let n = self.rod.dof().min(MAX_DOF);
        for a in 0..n {
            for c in 0..n {
                m[a * n + c] = self.terms.mass[(a, c)];
                k[a * n + c] = self.rod.stiffness()[(a, c)];
                d[a * n + c] = self.rod.damping()[(a, c)];
            }
        }
    }

    fn breakpoints(&self) -> Vec<f64> {
        let mut b = self.input.breakpoints();
        b.retain(|t| t.is_finite());
        b.sort_by(f64::total_cmp);
        b.dedup();
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preset::Preset;
    use crate::task::ReferenceSpec;
    use rand::SeedableRng;

    fn thesis() -> Rod {
        Preset::thesis().build_rod().unwrap()
    }

    const G: [f64; 3] = [0.0, 0.0, -9.81];
    const Q: [f64; 4] = [0.5, -0.3, 0.2, 0.01];
    const QD: [f64; 4] = [0.4, -0.2, 0.1, 0.05];

    // Guards: the acceleration is exactly M⁻¹(B u − K q − D q̇ + F_g + F_c) with u = −T, i.e. the system
    // adds nothing to the rod's own terms. Checked by multiplying back: ‖M q̈ − f‖ ≤ 1e-12 ‖f‖ (a 4×4
    // Cholesky solve with cond(M) ~ 1e3 loses at most ~1e-13).
    #[test]
    fn acceleration_satisfies_the_equation_of_motion() {
        let rod = thesis();
        let tensions = [1.5, 0.5, 0.25];
        let mut sys = RodSystem::new(
            &rod,
            Vec3::from(G),
            |_t: f64, _q: &[f64], _qd: &[f64], out: &mut [f64]| out.copy_from_slice(&tensions),
        );
        let mut qdd = [0.0; 4];
        sys.acceleration(0.3, &Q, &QD, &mut qdd).unwrap();
        let terms = sys.last_terms().clone();
        let u: Vec<f64> = tensions.iter().map(|t| -t).collect();
        let f = rod.generalized_force(&terms, &Q, &QD, &u);
        let mut worst: f64 = 0.0;
        for a in 0..4 {
            let mq: f64 = (0..4).map(|c| terms.mass[(a, c)] * qdd[c]).sum();
            worst = worst.max((mq - f[a]).abs());
        }
        let fnorm = (0..4).map(|a| f[a] * f[a]).sum::<f64>().sqrt();
        assert!(worst <= 1e-12 * fnorm, "residual {worst:e} vs ‖f‖ {fnorm:e}");
        assert_eq!(sys.last_tensions_n(), &tensions);
    }

    // Guards: a pushing (negative) or NaN tension is rejected with a message naming the tendon, never
    // clipped or propagated as NaN.
    #[test]
    fn negative_or_nan_tension_is_an_error_naming_the_tendon() {
        let rod = thesis();
        for bad in [-0.1, f64::NAN] {
            let mut sys = RodSystem::new(
                &rod,
                Vec3::zeros(),
                move |_t: f64, _q: &[f64], _qd: &[f64], o: &mut [f64]| {
                    o.fill(0.0);
                    o[1] = bad;
                },
            );
            let mut qdd = [0.0; 4];
            let err = sys.acceleration(0.0, &Q, &QD, &mut qdd).unwrap_err();
            let msg = err.to_string();
            assert!(msg.contains("tendon 1") && msg.contains("sine1"), "{msg}");
        }
    }

    // Guards: wrong state lengths and non-finite states are errors, not panics.
    #[test]
    fn bad_state_is_an_error() {
        let rod = thesis();
        let mut sys = RodSystem::new(&rod, Vec3::zeros(), SlackTendons);
        let mut qdd = [0.0; 4];
        assert!(matches!(
            sys.acceleration(0.0, &Q[..3], &QD, &mut qdd),
            Err(SystemError::Other(_))
        ));
        let q_nan = [f64::NAN, 0.0, 0.0, 0.0];
        assert!(matches!(
            sys.acceleration(0.0, &q_nan, &QD, &mut qdd),
            Err(SystemError::NonFinite { .. })
        ));
    }

    // Guards: the iteration matrices are the last evaluation's M and the rod's constant K, D (exactly),
    // row-major n × n.
    #[test]
    fn iteration_matrices_are_last_mass_and_constant_elastic_matrices() {
        let rod = thesis();
        let mut sys = RodSystem::new(&rod, Vec3::from(G), SlackTendons);
        let mut qdd = [0.0; 4];
        sys.acceleration(0.0, &Q, &QD, &mut qdd).unwrap();
        let (mut m, mut k, mut d) = ([0.0; 16], [0.0; 16], [0.0; 16]);
        sys.iteration_matrices(&mut m, &mut k, &mut d);
        for a in 0..4 {
            for c in 0..4 {
                assert_eq!(m[a * 4 + c], sys.last_terms().mass[(a, c)]);
                assert_eq!(k[a * 4 + c], rod.stiffness()[(a, c)]);
                assert_eq!(d[a * 4 + c], rod.damping()[(a, c)]);
            }
        }
    }

    // Guards: a reference profile drives the tendons open-loop with its own jump times: the thesis step is
    // 0 N just before t = 1 s and 2 N from t = 1 s (right-continuous), on the linear tendon only, with breakpoint [1 s].
    #[test]
    fn reference_profile_input_and_breakpoints() {
        let rod = thesis();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let profile = ReferenceSpec::thesis_step(2.0, 3).sample(3, 10.0, &mut rng);
        let mut sys = RodSystem::new(&rod, Vec3::zeros(), profile);
        assert_eq!(sys.breakpoints(), vec![1.0]);
        let mut qdd = [0.0; 4];
        sys.acceleration(1.0f64.next_down(), &Q, &QD, &mut qdd).unwrap();
        assert_eq!(sys.last_tensions_n(), &[0.0, 0.0, 0.0]);
        sys.acceleration(1.0, &Q, &QD, &mut qdd).unwrap();
        assert_eq!(sys.last_tensions_n(), &[2.0, 0.0, 0.0]);
    }

    // Guards: the energy is the sum of the rod's three energy terms (each checked in rod::tests); at rest
    // in the straight configuration it is the gravity potential alone, V_g = m g z_c with the centre of mass
    // above the base (the rod points up at 45°), so 0 < V_g < m g L sin(0.785).
    #[test]
    fn energy_at_rest_is_the_gravity_potential() {
        let rod = thesis();
        let sys = RodSystem::new(&rod, Vec3::from(G), SlackTendons);
        let zero = [0.0; 4];
        let e = sys.energy(&zero, &zero);
        let vg = rod.gravity_potential(&zero, &Vec3::from(G));
        assert!((e - vg).abs() <= 1e-15 * vg.abs().max(1.0), "E = {e}, V_g = {vg}");
        let bound = rod.mass_kg() * 9.81 * rod.params().length_m * 0.785f64.sin();
        assert!(vg > 0.0 && vg < bound, "V_g = {vg} J, bound {bound} J");
    }
}
