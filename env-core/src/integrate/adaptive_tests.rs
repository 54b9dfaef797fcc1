//! Tests of the diffsol-backed adaptive integrator against exact solutions.

use super::*;
use crate::integrate::test_systems::{FailMode, FailingAfter, LinearModes};

const METHODS: [AdaptiveMethod; 3] = [
    AdaptiveMethod::Bdf,
    AdaptiveMethod::TrBdf2,
    AdaptiveMethod::Esdirk34,
];

fn grid(t1: f64, n: usize) -> Vec<f64> {
    (0..=n).map(|i| t1 * i as f64 / n as f64).collect()
}

/// Max |error| over the samples in q and q̇ against `sys.exact`.
fn max_error(sys: &LinearModes, q0: &[f64], v0: &[f64], traj: &Trajectory) -> f64 {
    (0..traj.len())
        .map(|i| {
            let (qe, ve) = sys.exact(q0, v0, traj.t[i]);
            let q = traj.q_at(i).unwrap();
            let v = traj.qd_at(i).unwrap();
            q.iter()
                .zip(&qe)
                .chain(v.iter().zip(&ve))
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

/// rtol 1e-8 (atol 1e-10) for BDF; the one-step methods accumulate more global error per unit of local
/// tolerance (measured on the oscillator at rtol 1e-8: BDF 2.6e-7, ESDIRK34 2.6e-6, TR-BDF2 1.0e-5), so
/// they get the tighter rtol that brings them to the same 1e-6 global error: 1e-9 and 1e-11 (TR-BDF2 at 1e-10 still gave 1.3e-6).
fn config(method: AdaptiveMethod) -> AdaptiveConfig {
    let rtol = match method {
        AdaptiveMethod::Bdf => 1e-8,
        AdaptiveMethod::Esdirk34 => 1e-9,
        AdaptiveMethod::TrBdf2 => 1e-11,
    };
    AdaptiveConfig {
        method,
        rtol,
        ..AdaptiveConfig::high_accuracy()
    }
}

// Guards: exponential decay q̈ = −2 q̇ (q̇ = e^{−2t}, q = (1 − e^{−2t})/2) at the rtol of `config`:
// every method within 1e-6 of exact at 21 output times over 2 s, and the initial sample is exact.
#[test]
fn exponential_decay_matches_exact() {
    let sys = LinearModes::new(&[0.0], &[2.0], 0.0);
    for method in METHODS {
        let (traj, stats) = integrate_adaptive(
            &mut sys.clone(),
            &config(method),
            0.0,
            &[0.0],
            &[1.0],
            &grid(2.0, 20),
        )
        .unwrap();
        assert_eq!(traj.len(), 21);
        assert_eq!(traj.q_at(0).unwrap(), &[0.0]);
        let e = max_error(&sys, &[0.0], &[1.0], &traj);
        assert!(e <= 1e-6, "{method:?}: error {e:e}");
        assert!(stats.steps > 0 && stats.rhs_evaluations > stats.steps);
    }
}

// Guards: the 1 Hz, ζ = 0.1 oscillator over 3 s (BDF at rtol 1e-8): error ≤ 1e-6 in q and q̇, for both
// Jacobian sources.
#[test]
fn harmonic_oscillator_matches_exact() {
    let omega = 2.0 * std::f64::consts::PI;
    let sys = LinearModes::new(&[omega * omega], &[0.2 * omega], 0.0);
    for method in METHODS {
        for jacobian in [
            JacobianSource::FiniteDifference,
            JacobianSource::IterationMatrices,
        ] {
            let cfg = AdaptiveConfig {
                jacobian,
                ..config(method)
            };
            let (traj, _) =
                integrate_adaptive(&mut sys.clone(), &cfg, 0.0, &[1.0], &[0.0], &grid(3.0, 30)).unwrap();
            let e = max_error(&sys, &[1.0], &[0.0], &traj);
            assert!(e <= 1e-6, "{method:?}/{jacobian:?}: error {e:e}");
        }
    }
}

// Guards: a stiff, coupled linear system (modes k = 1 and 1e6 s⁻², damping 0.1 and 1e4 s⁻¹, rotated by
// 0.5 rad so that q₁, q₂ mix both; eigenvalues down to −1e4 s⁻¹): error ≤ 1e-6 over 2 s, and the
// step count stays bounded (< 2e4; BDF takes ~540 at rtol 1e-8).
#[test]
fn stiff_linear_system_matches_exact() {
    let sys = LinearModes::new(&[1.0, 1e6], &[0.1, 1e4], 0.5);
    let (q0, v0) = ([1.0, -0.5], [0.0, 2.0]);
    for method in METHODS {
        let (traj, stats) =
            integrate_adaptive(&mut sys.clone(), &config(method), 0.0, &q0, &v0, &grid(2.0, 40)).unwrap();
        let e = max_error(&sys, &q0, &v0, &traj);
        assert!(e <= 1e-6, "{method:?}: error {e:e}");
        assert!(stats.steps < 20_000, "{method:?}: {} steps", stats.steps);
    }
}

// Guards: breakpoints. A forcing step at t = 1 s (declared by the system): the run restarts there
// (2 segments) and matches the exact piecewise solution to 1e-6, and is identical (to 1e-12) to two
// separate runs [0, 1] and [1, 2] chained by hand.
#[test]
fn breakpoint_run_equals_two_runs() {
    let omega = 2.0 * std::f64::consts::PI;
    let sys = LinearModes::new(&[omega * omega], &[0.2 * omega], 0.0).with_step(1.0, &[0.5]);
    let times = grid(2.0, 40);
    for method in METHODS {
        let cfg = config(method);
        let (traj, stats) = integrate_adaptive(&mut sys.clone(), &cfg, 0.0, &[0.0], &[0.0], &times).unwrap();
        assert_eq!(stats.segments, 2);
        let e = max_error(&sys, &[0.0], &[0.0], &traj);
        assert!(e <= 1e-6, "{method:?}: error {e:e}");

        // By hand: no breakpoint declared, stop at 1 s, restart.
        let mut plain = sys.clone();
        plain.declare_breakpoint = false;
        let (first, _) = integrate_adaptive(&mut plain, &cfg, 0.0, &[0.0], &[0.0], &times[..=20]).unwrap();
        let (q1, v1) = (
            first.q_at(20).unwrap().to_vec(),
            first.qd_at(20).unwrap().to_vec(),
        );
        let (second, _) = integrate_adaptive(&mut plain, &cfg, 1.0, &q1, &v1, &times[20..]).unwrap();
        for i in 0..=40 {
            let (seg, j) = if i <= 20 { (&first, i) } else { (&second, i - 20) };
            let d = (traj.q_at(i).unwrap()[0] - seg.q_at(j).unwrap()[0]).abs();
            assert!(d <= 1e-12, "{method:?}: sample {i} differs by {d:e}");
        }
    }
}

// Guards: a failing system ends the run with an error that holds the last accepted state (before the
// failure time) and the cause; NaN values and reported errors alike.
#[test]
fn failing_system_reports_last_good_state() {
    let omega = 2.0 * std::f64::consts::PI;
    for mode in [FailMode::NanValues, FailMode::Error] {
        let mut sys = FailingAfter {
            inner: LinearModes::new(&[omega * omega], &[0.2 * omega], 0.0),
            t_fail: 0.5,
            mode,
        };
        let err = integrate_adaptive(&mut sys, &AdaptiveConfig::default(), 0.0, &[1.0], &[0.0], &[1.0])
            .unwrap_err();
        assert!(err.t < 0.5 && err.t > 0.0, "t = {}", err.t);
        match (mode, &err.cause) {
            (FailMode::NanValues, StepFailure::NonFinite { what }) => assert_eq!(*what, "acceleration"),
            (FailMode::Error, StepFailure::System(_)) => {}
            (_, other) => panic!("unexpected cause {other:?}"),
        }
        let (qe, _) = sys.inner.exact(&[1.0], &[0.0], err.t);
        assert!((err.q[0] - qe[0]).abs() <= 1e-6, "last good q is a real state");
    }
}

// Guards: bad input is an error: unsorted or early output times, wrong lengths, bad tolerances.
#[test]
fn bad_arguments_are_errors() {
    let mut sys = LinearModes::new(&[1.0], &[0.1], 0.0);
    let cfg = AdaptiveConfig::default();
    assert!(integrate_adaptive(&mut sys, &cfg, 0.0, &[1.0], &[0.0], &[1.0, 0.5]).is_err());
    assert!(integrate_adaptive(&mut sys, &cfg, 1.0, &[1.0], &[0.0], &[0.5]).is_err());
    assert!(integrate_adaptive(&mut sys, &cfg, 0.0, &[1.0, 2.0], &[0.0], &[1.0]).is_err());
    let bad = AdaptiveConfig { rtol: 0.0, ..cfg };
    assert!(matches!(
        integrate_adaptive(&mut sys, &bad, 0.0, &[1.0], &[0.0], &[1.0])
            .unwrap_err()
            .cause,
        StepFailure::InvalidArgument(_)
    ));
    let parity = AdaptiveConfig::sorosim_parity();
    assert_eq!((parity.rtol, parity.atol), (1e-3, 1e-6));
}
