//! Tests of the fixed-step schemes against exact solutions and their contracts (stability, FSAL,
//! determinism, failure reporting).

use super::*;
use crate::integrate::test_systems::{ClaimingLeading, FailMode, FailingAfter, LinearModes, Pendulum};
use crate::integrate::Predictor;
use crate::integrate::{integrate_adaptive, integrate_fixed, AdaptiveConfig};
use crate::system::SystemError;

/// 1 Hz oscillator with ζ = 0.1 (k = (2π)², c = 2ζω): the accuracy problem.
fn oscillator() -> LinearModes {
    let omega = 2.0 * std::f64::consts::PI;
    LinearModes::new(&[omega * omega], &[0.2 * omega], 0.0)
}

fn stepper(scheme: Scheme, newton_iterations: u32) -> FixedStepper {
    FixedStepper::new(
        1,
        StepperConfig {
            scheme,
            newton_iterations,
            ..StepperConfig::default()
        },
    )
    .unwrap()
}

/// Max error in q over [0, 1] s at the output interval 0.1 s against the exact solution.
fn oscillator_error(scheme: Scheme, h: f64) -> f64 {
    let mut sys = oscillator();
    let (q0, v0) = ([1.0], [0.0]);
    let (mut q, mut v) = (q0, v0);
    let substeps = (0.1 / h).round() as u32;
    let run = integrate_fixed(
        &mut sys,
        &mut stepper(scheme, 1),
        0.0,
        1.0,
        0.1,
        substeps,
        &mut q,
        &mut v,
    )
    .unwrap();
    (0..run.trajectory.len())
        .map(|i| {
            let (qe, _) = sys.exact(&q0, &v0, run.trajectory.t[i]);
            (run.trajectory.q_at(i).unwrap()[0] - qe[0]).abs()
        })
        .fold(0.0, f64::max)
}

// Guards: TR-BDF2 and SDIRK2 are second order, Rosenbrock Euler first order: the observed order
// log2(e(h)/e(h/2)) at h = 5 ms → 2.5 ms on the damped oscillator is within ±0.2 of the design order
// (the asymptotic regime: hω ≈ 0.03).
#[test]
fn observed_order_of_convergence() {
    for (scheme, order) in [
        (Scheme::TrBdf2, 2.0),
        (Scheme::Sdirk2, 2.0),
        (Scheme::RosenbrockEuler, 1.0),
    ] {
        let (e1, e2) = (oscillator_error(scheme, 0.005), oscillator_error(scheme, 0.0025));
        let p = (e1 / e2).log2();
        assert!(
            (p - order).abs() <= 0.2,
            "{scheme:?}: order {p} (errors {e1:e}, {e2:e})"
        );
    }
}

// Guards: absolute accuracy of the default scheme at the RL step: TR-BDF2 at h = 10 ms on the 1 Hz
// oscillator stays within 2e-3 of the exact q (amplitude 1) over 1 s; local error ≈ (hω)³/12 per step
// with a constant of order 1 gives ~1e-3.
#[test]
fn tr_bdf2_accuracy_at_10_ms() {
    let e = oscillator_error(Scheme::TrBdf2, 0.01);
    assert!(e <= 2e-3, "error {e:e}");
}

// Guards: L-stability. A stiff undamped mode ω = 1e4 rad/s (hω = 100 at h = 10 ms) decays under TR-BDF2
// and SDIRK2 (|R(100i)| ≪ 1), and an overdamped 1e4 s⁻¹ mode leaves only the slow mode (exact to 1e-4
// after 0.5 s; |q|, |q̇| stay ≤ 1.1, the exact peak being 1.0001). The trapezoidal rule alone would keep the stiff oscillation at full amplitude.
#[test]
fn stiff_modes_are_damped() {
    for scheme in [Scheme::TrBdf2, Scheme::Sdirk2, Scheme::RosenbrockEuler] {
        let mut sys = LinearModes::new(&[1e8], &[0.0], 0.0);
        let mut st = stepper(scheme, 1);
        let (mut q, mut v) = ([1.0], [0.0]);
        let energy = |q: f64, v: f64| 0.5 * v * v + 0.5 * 1e8 * q * q;
        let e0 = energy(q[0], v[0]);
        let mut prev = e0;
        for i in 0..10 {
            st.step(&mut sys, i as f64 * 0.01, 0.01, &mut q, &mut v).unwrap();
            let e = energy(q[0], v[0]);
            assert!(e <= prev, "{scheme:?}: energy grew at step {i}");
            prev = e;
        }
        assert!(prev <= 1e-6 * e0, "{scheme:?}: energy ratio {}", prev / e0);

        let mut sys = LinearModes::new(&[1e4], &[1e4 + 1.0], 0.0); // roots −1 and −1e4
        let mut st = stepper(scheme, 1);
        let (mut q, mut v) = ([1.0], [0.0]);
        for i in 0..50 {
            st.step(&mut sys, i as f64 * 0.01, 0.01, &mut q, &mut v).unwrap();
            assert!(q[0].abs() <= 1.1 && v[0].abs() <= 1.1, "{scheme:?}: bounded");
        }
        let (qe, _) = sys.exact(&[1.0], &[0.0], 0.5);
        let tol = if scheme == Scheme::RosenbrockEuler {
            5e-3
        } else {
            1e-4
        };
        assert!((q[0] - qe[0]).abs() <= tol, "{scheme:?}: {} vs {}", q[0], qe[0]);
    }
}

// Guards: on a nonlinear system with a constant (approximate) Newton matrix, one iteration per stage keeps
// TR-BDF2 second order; checked against diffsol at rtol 1e-10 (reference error ≪ 1e-7). Pendulum from
// 1 rad (sin is far from linear there), 2 s, h = 10 ms → 5 ms: order within [1.7, 2.3]; more Newton
// iterations must not be worse.
#[test]
fn nonlinear_pendulum_matches_adaptive_reference() {
    let mut sys = Pendulum {
        g_over_l: 9.81 / 0.5,
        c: 0.3,
    };
    let reference = integrate_adaptive(
        &mut sys,
        &AdaptiveConfig {
            rtol: 1e-10,
            atol: 1e-12,
            ..AdaptiveConfig::default()
        },
        0.0,
        &[1.0],
        &[0.0],
        &[2.0],
    )
    .unwrap()
    .0;
    let q_ref = reference.q_at(0).unwrap()[0];
    let err = |h: f64, iters: u32| {
        let (mut q, mut v) = ([1.0], [0.0]);
        let n = (2.0 / h).round() as u32;
        integrate_fixed(
            &mut sys.clone(),
            &mut stepper(Scheme::TrBdf2, iters),
            0.0,
            2.0,
            2.0,
            n,
            &mut q,
            &mut v,
        )
        .unwrap();
        (q[0] - q_ref).abs()
    };
    let (e1, e2) = (err(0.01, 1), err(0.005, 1));
    let p = (e1 / e2).log2();
    assert!((1.7..=2.3).contains(&p), "order {p}: errors {e1:e}, {e2:e}");
    assert!(
        err(0.01, 3) <= e1 * 1.05,
        "3 iterations {:e} vs 1 iteration {e1:e}",
        err(0.01, 3)
    );
}

// Guards: FSAL and the work snapshot. TR-BDF2 with 1 iteration: 3 evaluations on the first step, 2 on
// each following one (the end acceleration is reused), 1 factorization per step; a changed state or
// `invalidate` costs exactly one more evaluation. SDIRK2: 2 per step after the first; Rosenbrock: 1.
#[test]
fn work_per_step_snapshot() {
    let mut sys = oscillator();
    let mut st = stepper(Scheme::TrBdf2, 1);
    let (mut q, mut v) = ([1.0], [0.0]);
    let run = integrate_fixed(&mut sys, &mut st, 0.0, 1.0, 0.1, 10, &mut q, &mut v).unwrap();
    assert_eq!(
        run.stats,
        StepStats {
            rhs_evaluations: 2 * 100 + 1,
            factorizations: 100,
            newton_iterations: 200,
            steps: 100
        }
    );
    let s = st.step(&mut sys, 1.0, 0.01, &mut q, &mut v).unwrap();
    assert_eq!(s.rhs_evaluations, 2, "same state: reused");
    st.invalidate();
    let s = st.step(&mut sys, 1.01, 0.01, &mut q, &mut v).unwrap();
    assert_eq!(s.rhs_evaluations, 3, "invalidated");
    q[0] += 1e-3;
    let s = st.step(&mut sys, 1.02, 0.01, &mut q, &mut v).unwrap();
    assert_eq!(s.rhs_evaluations, 3, "state changed by the caller");

    for (scheme, iters, per_step) in [
        (Scheme::TrBdf2, 2, 4),
        (Scheme::Sdirk2, 1, 2),
        (Scheme::RosenbrockEuler, 1, 1),
    ] {
        let mut st = stepper(scheme, iters);
        let (mut q, mut v) = ([1.0], [0.0]);
        let run = integrate_fixed(&mut sys, &mut st, 0.0, 0.1, 0.1, 10, &mut q, &mut v).unwrap();
        let first_extra = u32::from(scheme != Scheme::RosenbrockEuler);
        assert_eq!(
            run.stats.rhs_evaluations,
            per_step * 10 + first_extra,
            "{scheme:?}"
        );
        assert_eq!(run.stats.factorizations, 10, "{scheme:?}");
    }
}

// Guards: FSAL does not change the result. Stepping with `invalidate` before every step (no reuse) gives
// the same trajectory to 1e-14 (the reused and re-evaluated start accelerations differ only by the Newton
// residual of the previous stage, which is zero here up to rounding since the system is linear).
#[test]
fn fsal_reuse_is_consistent_on_linear_systems() {
    let mut sys = oscillator();
    let (mut a, mut b) = (stepper(Scheme::TrBdf2, 1), stepper(Scheme::TrBdf2, 1));
    let (mut qa, mut va, mut qb, mut vb) = ([1.0], [0.0], [1.0], [0.0]);
    for i in 0..100 {
        let t = i as f64 * 0.01;
        a.step(&mut sys, t, 0.01, &mut qa, &mut va).unwrap();
        b.invalidate();
        b.step(&mut sys, t, 0.01, &mut qb, &mut vb).unwrap();
    }
    assert!(
        (qa[0] - qb[0]).abs() <= 1e-14 && (va[0] - vb[0]).abs() <= 1e-13,
        "{qa:?} {qb:?}"
    );
}

// Guards: determinism: two runs from fresh steppers are bit-identical, for every scheme.
#[test]
fn runs_are_bit_identical() {
    for scheme in [Scheme::TrBdf2, Scheme::Sdirk2, Scheme::RosenbrockEuler] {
        let run = || {
            let mut sys = LinearModes::new(&[30.0, 1e5], &[0.5, 300.0], 0.4);
            let (mut q, mut v) = ([0.3, -0.2], [1.0, 0.0]);
            let mut st = FixedStepper::new(
                2,
                StepperConfig {
                    scheme,
                    newton_iterations: 2,
                    ..StepperConfig::default()
                },
            )
            .unwrap();
            integrate_fixed(&mut sys, &mut st, 0.0, 1.0, 0.01, 2, &mut q, &mut v)
                .unwrap()
                .trajectory
        };
        let (a, b) = (run(), run());
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.q), bits(&b.q), "{scheme:?}");
        assert_eq!(bits(&a.qd), bits(&b.qd), "{scheme:?}");
    }
}

// Guards: a decoupled leading block changes no bit of a run, whether the claim is true (uncoupled modes: the
// Newton matrix is diagonal) or false (rotated modes couple the coordinates: the factors refuse it).
#[test]
fn a_decoupled_leading_block_changes_no_bit() {
    for (theta, what) in [(0.0, "true claim"), (0.4, "false claim")] {
        for scheme in [Scheme::TrBdf2, Scheme::Sdirk2, Scheme::RosenbrockEuler] {
            let run = |leading: usize| {
                let inner = LinearModes::new(&[30.0, 1e5], &[0.5, 300.0], theta).with_step(0.3, &[0.1, -0.2]);
                let mut sys = ClaimingLeading { inner, leading };
                let (mut q, mut v) = ([0.3, -0.2], [1.0, 0.0]);
                let config = StepperConfig {
                    scheme,
                    predictor: Predictor::Linearized,
                    ..StepperConfig::default()
                };
                let mut st = FixedStepper::new(2, config).unwrap();
                integrate_fixed(&mut sys, &mut st, 0.0, 1.0, 0.01, 2, &mut q, &mut v)
                    .unwrap()
                    .trajectory
            };
            let (dense, block) = (run(0), run(1));
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&dense.q), bits(&block.q), "{scheme:?}, {what}");
            assert_eq!(bits(&dense.qd), bits(&block.qd), "{scheme:?}, {what}");
        }
    }
}

// Guards: a system that goes NaN (or reports an error) gives an error naming the cause, holding the state
// at the start of the failing step, and the caller's q, q̇ are restored to it (never a silent NaN).
#[test]
fn failing_system_reports_last_good_state() {
    for mode in [FailMode::NanValues, FailMode::Error] {
        let mut sys = FailingAfter {
            inner: oscillator(),
            t_fail: 0.0551,
            mode,
        };
        let mut st = stepper(Scheme::TrBdf2, 1);
        let (mut q, mut v) = ([1.0], [0.0]);
        let err = integrate_fixed(&mut sys, &mut st, 0.0, 1.0, 0.01, 1, &mut q, &mut v).unwrap_err();
        // The step from 0.05 evaluates at 0.05 + γh ≈ 0.0559 ≥ t_fail: last good t = 0.05.
        assert!((err.t - 0.05).abs() < 1e-12, "t = {}", err.t);
        assert_eq!(err.q, q.to_vec());
        assert_eq!(err.qd, v.to_vec());
        assert!(q[0].is_finite() && v[0].is_finite());
        // The last good state is the one a clean run reaches at 0.05 s.
        let (mut q2, mut v2) = ([1.0], [0.0]);
        integrate_fixed(
            &mut oscillator(),
            &mut stepper(Scheme::TrBdf2, 1),
            0.0,
            0.05,
            0.01,
            1,
            &mut q2,
            &mut v2,
        )
        .unwrap();
        assert_eq!((q2, v2), (q, v));
        match (mode, &err.cause) {
            (FailMode::NanValues, StepFailure::NonFinite { what }) => assert_eq!(*what, "acceleration"),
            (FailMode::Error, StepFailure::System(_)) => {}
            (_, other) => panic!("unexpected cause {other:?}"),
        }
    }
}

// Guards: bad arguments are errors, not panics: wrong dof, h ≤ 0, NaN state, non-whole output grid,
// zero Newton iterations.
#[test]
fn bad_arguments_are_errors() {
    let mut sys = oscillator();
    let mut st = stepper(Scheme::TrBdf2, 1);
    let (mut q, mut v) = ([1.0], [0.0]);
    assert!(matches!(
        st.step(&mut sys, 0.0, 0.0, &mut q, &mut v).unwrap_err().cause,
        StepFailure::InvalidArgument(_)
    ));
    assert!(st.step(&mut sys, 0.0, f64::NAN, &mut q, &mut v).is_err());
    assert!(st.step(&mut sys, 0.0, 0.01, &mut [f64::NAN], &mut v).is_err());
    assert!(st
        .step(&mut sys, 0.0, 0.01, &mut [1.0, 2.0], &mut [0.0, 0.0])
        .is_err());
    assert!(integrate_fixed(&mut sys, &mut st, 0.0, 1.0, 0.3, 1, &mut q, &mut v).is_err());
    assert!(FixedStepper::new(
        1,
        StepperConfig {
            newton_iterations: 0,
            ..Default::default()
        }
    )
    .is_err());
}

/// Max |q error| of a fixed-step run of the 1 Hz oscillator with a forcing step at t = 1 s (equilibrium
/// 0 → 0.5), against the exact piecewise solution.
fn forced_step_error(scheme: Scheme, dt_out: f64, t1: f64, substeps: u32, honour_breakpoints: bool) -> f64 {
    let omega = 2.0 * std::f64::consts::PI;
    let mut sys = LinearModes::new(&[omega * omega], &[0.2 * omega], 0.0).with_step(1.0, &[0.5]);
    sys.declare_breakpoint = honour_breakpoints;
    let (mut q, mut v) = ([0.0], [0.0]);
    let run = integrate_fixed(
        &mut sys,
        &mut stepper(scheme, 1),
        0.0,
        t1,
        dt_out,
        substeps,
        &mut q,
        &mut v,
    )
    .unwrap();
    (0..run.trajectory.len())
        .map(|i| {
            (run.trajectory.q_at(i).unwrap()[0] - sys.exact(&[0.0], &[0.0], run.trajectory.t[i]).0[0]).abs()
        })
        .fold(0.0, f64::max)
}

// Guards: breakpoints keep second order across a forcing jump, both when a step ends on the jump
// (h = 10 → 5 ms, the jump at a grid point: left-limit evaluation, no FSAL across) and when steps
// straddle it (h = 7.5 → 3.75 ms: the step is split): observed order within ±0.25 of 2. Without the
// breakpoint the grid-aligned run is first order (order ≤ 1.3): the O(h) error the handling removes.
#[test]
fn breakpoints_keep_second_order() {
    for scheme in [Scheme::TrBdf2, Scheme::Sdirk2] {
        let aligned = (
            forced_step_error(scheme, 0.01, 2.0, 1, true),
            forced_step_error(scheme, 0.01, 2.0, 2, true),
        );
        let straddle = (
            forced_step_error(scheme, 0.03, 2.1, 4, true),
            forced_step_error(scheme, 0.03, 2.1, 8, true),
        );
        for (name, (e1, e2)) in [("aligned", aligned), ("straddling", straddle)] {
            let p = (e1 / e2).log2();
            assert!(
                (p - 2.0).abs() <= 0.25,
                "{scheme:?} {name}: order {p} ({e1:e}, {e2:e})"
            );
        }
        let ignored = (
            forced_step_error(scheme, 0.01, 2.0, 1, false),
            forced_step_error(scheme, 0.01, 2.0, 2, false),
        );
        let p = (ignored.0 / ignored.1).log2();
        assert!(p <= 1.3, "{scheme:?} without breakpoint: order {p}");
    }
}

// Guards: a configuration-dependent mass M(q) = 1 + q² with time-dependent forcing (the rod's structure:
// M(q), constant K and D, forcing in t): every second-order scheme with one Newton iteration stays second
// order against diffsol at rtol 1e-10 (order within [1.7, 2.3], h = 10 → 5 ms over 3 s), and TR-BDF2
// at 5 ms is within 5e-4 of the reference (amplitude ~1; the global-error estimate T ω³ h²/12 ≈ 1.6e-3 is
// an upper bound, 1.8e-4 was measured).
#[test]
fn variable_mass_second_order() {
    use crate::integrate::test_systems::VariableMass;
    let sys = VariableMass::new(40.0, 0.8);
    let q_ref = integrate_adaptive(
        &mut sys.clone(),
        &AdaptiveConfig {
            rtol: 1e-10,
            atol: 1e-12,
            ..AdaptiveConfig::default()
        },
        0.0,
        &[1.0],
        &[0.0],
        &[3.0],
    )
    .unwrap()
    .0
    .q[0];
    for scheme in [Scheme::TrBdf2, Scheme::Sdirk2] {
        let err = |h: f64| {
            let (mut q, mut v) = ([1.0], [0.0]);
            let n = (3.0 / h).round() as u32;
            integrate_fixed(
                &mut sys.clone(),
                &mut stepper(scheme, 1),
                0.0,
                3.0,
                3.0,
                n,
                &mut q,
                &mut v,
            )
            .unwrap();
            (q[0] - q_ref).abs()
        };
        let (e1, e2) = (err(0.01), err(0.005));
        let p = (e1 / e2).log2();
        assert!((1.7..=2.3).contains(&p), "{scheme:?}: order {p} ({e1:e}, {e2:e})");
        if scheme == Scheme::TrBdf2 {
            assert!(e2 <= 5e-4, "TR-BDF2 at 5 ms: {e2:e}");
        }
    }
}

// Guards: `step_period` is the same as its substeps taken by hand (bit-identical), and with
// `system_changed` it re-evaluates the start acceleration (exactly one more evaluation).
#[test]
fn step_period_equals_substeps() {
    let mut sys = LinearModes::new(&[30.0, 1e5], &[0.5, 300.0], 0.4);
    let cfg = StepperConfig::default();
    let (mut a, mut b) = (
        FixedStepper::new(2, cfg).unwrap(),
        FixedStepper::new(2, cfg).unwrap(),
    );
    let (mut qa, mut va, mut qb, mut vb) = ([0.3, -0.2], [1.0, 0.0], [0.3, -0.2], [1.0, 0.0]);
    let mut evals = [0, 0];
    for k in 0..10 {
        let t = k as f64 * 0.01;
        evals[usize::from(k % 2 == 1)] += a
            .step_period(&mut sys, t, 0.01, 2, k % 2 == 1, &mut qa, &mut va)
            .unwrap()
            .rhs_evaluations;
        if k % 2 == 1 {
            b.invalidate();
        }
        for j in 0..2 {
            b.step(&mut sys, t + j as f64 * 0.005, 0.005, &mut qb, &mut vb)
                .unwrap();
        }
    }
    assert_eq!((qa, va), (qb, vb));
    // Periods 2, 4, … reuse FSAL (4 evaluations each, the very first period 5); odd ones re-evaluate (5).
    assert_eq!(evals, [4 * 5 + 1, 5 * 5]);
    assert!(a
        .step_period(&mut sys, 0.1, 0.01, 0, false, &mut qa, &mut va)
        .is_err());
}

/// q̈ = −k q − c q̇ + u with an input `u` held over a control period (unit mass).
struct ForcedOscillator {
    k: f64,
    c: f64,
    u: f64,
}

impl SecondOrderSystem for ForcedOscillator {
    fn dof(&self) -> usize {
        1
    }

    fn acceleration(&mut self, _t: f64, q: &[f64], qd: &[f64], qdd: &mut [f64]) -> Result<(), SystemError> {
        qdd[0] = -self.k * q[0] - self.c * qd[0] + self.u;
        Ok(())
    }

    fn iteration_matrices(&self, m: &mut [f64], k: &mut [f64], d: &mut [f64]) {
        m[0] = 1.0;
        k[0] = self.k;
        d[0] = self.c;
    }
}

// Guards: carrying the end acceleration across a change of the input, corrected by the input's exact effect
// (Δu through unit mass), equals re-evaluating it: on a linear system one simplified-Newton iteration with
// the exact matrix solves the stage, so the stored stage derivative is the acceleration at the end state,
// and the two runs agree to rounding (1e-13) over 50 periods of a changing input, while the carrying run
// pays 2 evaluations per TR-BDF2 period instead of 3 (4 on the first, which has nothing to carry).
#[test]
fn carried_acceleration_corrected_for_the_input_equals_a_fresh_evaluation() {
    let omega = 2.0 * std::f64::consts::PI;
    let input = |i: usize| ((i * 7) % 5) as f64 - 2.0;
    let (mut fresh, mut carry) = (stepper(Scheme::TrBdf2, 1), stepper(Scheme::TrBdf2, 1));
    assert!(
        carry.carried_acceleration_mut().is_none(),
        "a new stepper has nothing to carry"
    );
    let mut sys = ForcedOscillator {
        k: omega * omega,
        c: 0.2 * omega,
        u: 0.0,
    };
    let (mut qa, mut va, mut qb, mut vb) = ([0.1], [0.0], [0.1], [0.0]);
    let (mut evals_fresh, mut evals_carry) = (0, 0);
    for i in 0..50 {
        let t = i as f64 * 0.01;
        let (previous, next) = (sys.u, input(i));
        sys.u = next;
        evals_fresh += fresh
            .step_period(&mut sys, t, 0.01, 1, true, &mut qa, &mut va)
            .unwrap()
            .rhs_evaluations;
        let carried = match carry.carried_acceleration_mut() {
            Some(a) => {
                a[0] += next - previous;
                true
            }
            None => false,
        };
        assert_eq!(carried, i > 0, "period {i}");
        evals_carry += carry
            .step_period(&mut sys, t, 0.01, 1, !carried, &mut qb, &mut vb)
            .unwrap()
            .rhs_evaluations;
    }
    assert!(
        (qa[0] - qb[0]).abs() <= 1e-13 && (va[0] - vb[0]).abs() <= 1e-12,
        "{qa:?} {qb:?} {va:?} {vb:?}"
    );
    assert_eq!((evals_fresh, evals_carry), (150, 101));
    carry.invalidate();
    assert!(
        carry.carried_acceleration_mut().is_none(),
        "invalidate forgets it"
    );
}

/// A soft mode driven through a velocity-quadratic (Coriolis-like) term by a stiff mode that a held input
/// `u` acts on: `q̈₁ = −k₁ q₁ − c₁ q̇₁ − β q̇₂²`, `q̈₂ = −k₂ q₂ − c₂ q̇₂ + u`, unit masses; the iteration
/// matrices are the linear part. This is the rod's pattern after a new tension: the stiff (axial) mode
/// takes the jump, and the explicit guess of its stage velocity, `c Δu` off, enters the soft mode squared.
#[derive(Debug, Clone)]
struct StiffCoupled {
    u: f64,
}

impl StiffCoupled {
    const K: [f64; 2] = [40.0, 1e6];
    const C: [f64; 2] = [1.0, 400.0];
    const BETA: f64 = 0.01;
}

impl SecondOrderSystem for StiffCoupled {
    fn dof(&self) -> usize {
        2
    }

    fn acceleration(&mut self, _t: f64, q: &[f64], qd: &[f64], qdd: &mut [f64]) -> Result<(), SystemError> {
        let (k, c) = (Self::K, Self::C);
        qdd[0] = -k[0] * q[0] - c[0] * qd[0] - Self::BETA * qd[1] * qd[1];
        qdd[1] = -k[1] * q[1] - c[1] * qd[1] + self.u;
        Ok(())
    }

    fn iteration_matrices(&self, m: &mut [f64], k: &mut [f64], d: &mut [f64]) {
        m.copy_from_slice(&[1.0, 0.0, 0.0, 1.0]);
        k.copy_from_slice(&[Self::K[0], 0.0, 0.0, Self::K[1]]);
        d.copy_from_slice(&[Self::C[0], 0.0, 0.0, Self::C[1]]);
    }
}

/// The soft mode's largest error over 30 periods of 10 ms with a new input in ±1000 each period (2 substeps
/// per period, the input's change invalidating the stored acceleration), against the adaptive BDF at rtol
/// 1e-10 run period by period; and its amplitude.
fn stiff_coupled_error(scheme: Scheme, newton_iterations: u32, predictor: Predictor) -> (f64, f64) {
    let input = |i: usize| 1000.0 * (((i * 7 + 3) % 11) as f64 / 5.0 - 1.0);
    let tight = AdaptiveConfig {
        rtol: 1e-10,
        atol: 1e-14,
        ..AdaptiveConfig::default()
    };
    let mut stepper = FixedStepper::new(
        2,
        StepperConfig {
            scheme,
            newton_iterations,
            predictor,
        },
    )
    .unwrap();
    let mut sys = StiffCoupled { u: 0.0 };
    let (mut q, mut v) = ([0.0; 2], [0.0; 2]);
    let (mut q_ref, mut v_ref) = (vec![0.0; 2], vec![0.0; 2]);
    let (mut worst, mut amplitude) = (0.0f64, 0.0f64);
    for i in 0..30 {
        let t = i as f64 * 0.01;
        sys.u = input(i);
        stepper
            .step_period(&mut sys, t, 0.01, 2, true, &mut q, &mut v)
            .unwrap();
        let (run, _) = integrate_adaptive(&mut sys, &tight, t, &q_ref, &v_ref, &[t + 0.01]).unwrap();
        q_ref = run.q_at(0).unwrap().to_vec();
        v_ref = run.qd_at(0).unwrap().to_vec();
        worst = worst.max((q[0] - q_ref[0]).abs());
        amplitude = amplitude.max(q_ref[0].abs());
    }
    (worst, amplitude)
}

// Guards: the linearized predictor. On the stiff-coupled system with a new input every period, one
// simplified-Newton iteration from the explicit guess leaves 37× (TR-BDF2) and 9.6× (SDIRK2) the error of
// the converged stages (three iterations; the test asks ≥ 5×), because the stiff mode's guessed stage velocity overshoots by c Δu and enters the soft mode
// squared; from the linearized guess, which is exact for the stiff (linear) mode, one iteration is within
// 1 % of the converged error. The converged stages do not depend on the guess (1e-12 of the amplitude).
// Both schemes with implicit stages; the errors are printed on failure (TR-BDF2: 4.4e-4 explicit, 1.2e-5
// linearized and converged; the converged error is the scheme's own at h = 5 ms on the spiky q̇₂² forcing).
#[test]
fn linearized_guess_converges_in_one_iteration_after_an_input_jump() {
    for scheme in [Scheme::TrBdf2, Scheme::Sdirk2] {
        let (explicit_1, amplitude) = stiff_coupled_error(scheme, 1, Predictor::Explicit);
        let (explicit_3, _) = stiff_coupled_error(scheme, 3, Predictor::Explicit);
        let (linearized_1, _) = stiff_coupled_error(scheme, 1, Predictor::Linearized);
        let (linearized_3, _) = stiff_coupled_error(scheme, 3, Predictor::Linearized);
        let report = format!(
            "{scheme:?}: explicit {explicit_1:e} / {explicit_3:e}, linearized {linearized_1:e} / \
             {linearized_3:e} (1 / 3 iterations), amplitude {amplitude:e}"
        );
        assert!(explicit_1 >= 5.0 * explicit_3, "{report}");
        assert!(linearized_1 <= 1.01 * explicit_3, "{report}");
        assert!((linearized_3 - explicit_3).abs() <= 1e-12 * amplitude, "{report}");
    }
}

// Guards: the linearized guess keeps what one iteration already had: on a linear system with exact
// iteration matrices both guesses give the exact stage solution, so the runs agree to rounding.
#[test]
fn linearized_guess_changes_nothing_on_a_linear_system() {
    for scheme in [Scheme::TrBdf2, Scheme::Sdirk2] {
        let run = |predictor| {
            let mut sys = LinearModes::new(&[39.5, 4e4], &[1.2, 80.0], 0.4);
            let mut stepper = FixedStepper::new(
                2,
                StepperConfig {
                    scheme,
                    newton_iterations: 1,
                    predictor,
                },
            )
            .unwrap();
            let (mut q, mut v) = ([0.3, -0.1], [0.0, 2.0]);
            for i in 0..100 {
                stepper
                    .step(&mut sys, i as f64 * 0.005, 0.005, &mut q, &mut v)
                    .unwrap();
            }
            (q, v)
        };
        let (a, b) = (run(Predictor::Explicit), run(Predictor::Linearized));
        for i in 0..2 {
            assert!((a.0[i] - b.0[i]).abs() <= 1e-12, "{scheme:?}: {a:?} {b:?}");
            assert!((a.1[i] - b.1[i]).abs() <= 1e-10, "{scheme:?}: {a:?} {b:?}");
        }
    }
}
