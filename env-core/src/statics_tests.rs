//! Tests of the static solver on problems with known roots, a problem with none, and FD vs analytic.

use super::*;

/// Two nonlinear springs in series with a hardening term, loaded by `λ F` at the tip:
/// `R₁ = −k q₁ − β q₁³ + k (q₂ − q₁) + β (q₂ − q₁)³`, `R₂ = λF − k (q₂ − q₁) − β (q₂ − q₁)³`.
/// Known root: each spring carries `F`, so its stretch `s` solves `k s + β s³ = F`, and `q = (s, 2s)`.
struct Springs {
    k: f64,
    beta: f64,
    f: f64,
    analytic: bool,
}

impl Springs {
    fn stretch(&self) -> f64 {
        // Newton on k s + β s³ = F, to machine precision (a reference, not the solver under test).
        let mut s = self.f / self.k;
        for _ in 0..100 {
            s -= (self.k * s + self.beta * s.powi(3) - self.f) / (self.k + 3.0 * self.beta * s * s);
        }
        s
    }
}

impl StaticSystem for Springs {
    fn dof(&self) -> usize {
        2
    }
    fn residual(&mut self, q: &[f64], load: f64, r: &mut [f64]) -> Result<(), SystemError> {
        let spring = |s: f64| self.k * s + self.beta * s.powi(3);
        r[0] = -spring(q[0]) + spring(q[1] - q[0]);
        r[1] = load * self.f - spring(q[1] - q[0]);
        Ok(())
    }
    fn jacobian(&mut self, q: &[f64], _load: f64, jac: &mut [f64]) -> Result<bool, SystemError> {
        if !self.analytic {
            return Ok(false);
        }
        let ds = |s: f64| self.k + 3.0 * self.beta * s * s;
        let (a, b) = (ds(q[0]), ds(q[1] - q[0]));
        jac.copy_from_slice(&[-a - b, b, b, -b]);
        Ok(true)
    }
}

// Guards: the spring chain converges to its known root q = (s, 2s) (‖R‖ ≤ 1e-10 N ⇒ |Δq| ≲ 1e-10/k;
// compared at 1e-9 m), with an analytic Jacobian, in a handful of iterations.
#[test]
fn nonlinear_springs_known_root() {
    let mut sys = Springs {
        k: 100.0,
        beta: 5e4,
        f: 30.0,
        analytic: true,
    };
    let s = sys.stretch();
    let mut q = [0.0, 0.0];
    let sol = solve_static(&mut sys, &mut q, &StaticsConfig::default()).unwrap();
    assert!(
        (q[0] - s).abs() <= 1e-9 && (q[1] - 2.0 * s).abs() <= 1e-9,
        "q = {q:?}, s = {s}"
    );
    assert!(sol.residual_norm <= 1e-10);
    assert!(sol.analytic_jacobian);
    assert!(sol.iterations <= 30, "{} iterations", sol.iterations);
}

// Guards: the finite-difference Jacobian reaches the same root as the analytic one (both stop at
// ‖R‖ ≤ 1e-10 N, so the roots agree to ~1e-12 m; checked at 1e-10 m).
#[test]
fn fd_and_analytic_jacobians_agree() {
    let solve = |analytic| {
        let mut sys = Springs {
            k: 100.0,
            beta: 5e4,
            f: 30.0,
            analytic,
        };
        let mut q = [0.0, 0.0];
        let sol = solve_static(&mut sys, &mut q, &StaticsConfig::default()).unwrap();
        assert_eq!(sol.analytic_jacobian, analytic);
        q
    };
    let (qa, qf) = (solve(true), solve(false));
    assert!(
        (qa[0] - qf[0]).abs() <= 1e-10 && (qa[1] - qf[1]).abs() <= 1e-10,
        "{qa:?} vs {qf:?}"
    );
}

/// A pendulum of weight torque `λ w` hanging from horizontal, held by a torsion spring `k`:
/// `R(q; λ) = −k q + λ w cos q`. For `w/k = 20` the equilibrium connected to `q = 0` is the root of
/// `q = 20 cos q` in (0, π/2) (unique there: `R` decreases on it); `q = 20 cos q` has 13 roots in all.
struct Pendulum {
    k: f64,
    w: f64,
}

impl StaticSystem for Pendulum {
    fn dof(&self) -> usize {
        1
    }
    fn residual(&mut self, q: &[f64], load: f64, r: &mut [f64]) -> Result<(), SystemError> {
        r[0] = -self.k * q[0] + load * self.w * q[0].cos();
        Ok(())
    }
}

// Guards: continuation. With the Newton step uncapped and the full load tried first, Newton from q = 0
// jumps to a root of another branch; with small load steps the same Newton tracks the equilibrium
// connected to q = 0. The continuation result is checked against the root by bisection (1e-9 rad).
#[test]
fn pendulum_needs_continuation() {
    let principal = {
        let (mut lo, mut hi) = (0.0, std::f64::consts::FRAC_PI_2);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if -mid + 20.0 * mid.cos() > 0.0 {
                lo = mid
            } else {
                hi = mid
            }
        }
        lo
    };
    let uncapped = StaticsConfig {
        max_newton_step: f64::INFINITY,
        ..StaticsConfig::default()
    };
    let mut q = [0.0];
    solve_static(&mut Pendulum { k: 1.0, w: 20.0 }, &mut q, &uncapped).unwrap();
    assert!(
        (q[0] - principal).abs() > 0.1,
        "direct Newton found the principal root {}",
        q[0]
    );

    let mut q = [0.0];
    let continued = StaticsConfig {
        initial_load_step: 1.0 / 32.0,
        ..uncapped
    };
    let sol = solve_static(&mut Pendulum { k: 1.0, w: 20.0 }, &mut q, &continued).unwrap();
    assert!((q[0] - principal).abs() <= 1e-9, "{} vs {principal}", q[0]);
    assert!(sol.load_steps > 1);
}

// Guards: the default (capped Newton step, full load first) also tracks the principal branch here.
#[test]
fn pendulum_default_config_finds_principal_root() {
    let mut q = [0.0];
    solve_static(
        &mut Pendulum { k: 1.0, w: 20.0 },
        &mut q,
        &StaticsConfig::default(),
    )
    .unwrap();
    assert!(
        (-q[0] + 20.0 * q[0].cos()).abs() <= 1e-10 && q[0] > 0.0 && q[0] < 1.6,
        "{}",
        q[0]
    );
}

/// A spring that cannot hold the load: `R(q; λ) = 2λ − sin q`. Roots exist only for `λ ≤ ½`.
struct WeakSpring;

impl StaticSystem for WeakSpring {
    fn dof(&self) -> usize {
        1
    }
    fn residual(&mut self, q: &[f64], load: f64, r: &mut [f64]) -> Result<(), SystemError> {
        r[0] = 2.0 * load - q[0].sin();
        Ok(())
    }
}

// Guards: no root → a clear NotConverged error after the refinements, reporting the last converged
// load (just below the fold at λ = ½: within [0.45, 0.5]) with its q (residual ≤ 1e-10 there), and the
// residual reached.
#[test]
fn no_root_is_a_clear_error() {
    let mut q = [0.0];
    let err = solve_static(&mut WeakSpring, &mut q, &StaticsConfig::default()).unwrap_err();
    assert!(matches!(err.cause, StaticsFailure::NotConverged { .. }), "{err}");
    assert!((0.45..=0.5).contains(&err.load), "last load {}", err.load);
    assert!(
        (2.0 * err.load - err.q[0].sin()).abs() <= 1e-10
            && err.q[0] > 0.0
            && err.q[0] <= std::f64::consts::FRAC_PI_2 + 1e-9
    );
    assert_eq!(q.to_vec(), err.q);
    assert!(err.residual_norm > 0.0 && err.iterations > 0);
    assert!(err.to_string().contains("last converged load"));
}

// Guards: a residual that goes NaN is reported as a system error, not iterated on.
#[test]
fn nan_residual_is_an_error() {
    struct Nan;
    impl StaticSystem for Nan {
        fn dof(&self) -> usize {
            1
        }
        fn residual(&mut self, q: &[f64], load: f64, r: &mut [f64]) -> Result<(), SystemError> {
            // Root q = λ, but NaN beyond q = 0.5, where the first full-load Newton step lands.
            r[0] = if q[0] > 0.5 { f64::NAN } else { load - q[0] };
            Ok(())
        }
    }
    let mut q = [0.0];
    let err = solve_static(&mut Nan, &mut q, &StaticsConfig::default()).unwrap_err();
    assert!(
        matches!(err.cause, StaticsFailure::System(SystemError::NonFinite { .. })),
        "{err}"
    );
    assert_eq!((err.load, err.q.clone()), (0.0, vec![0.0]));
    let bad = solve_static(&mut Nan, &mut [0.0, 1.0], &StaticsConfig::default()).unwrap_err();
    assert!(matches!(bad.cause, StaticsFailure::InvalidArgument(_)));
}
