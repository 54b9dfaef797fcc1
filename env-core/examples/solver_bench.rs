//! Solver benchmark: prints one JSON object with timings of the small dense kernels and of the fixed-step
//! schemes, and the accuracy of the fixed-step schemes on a rod-like linear system against diffsol.
//!
//! `cargo run --release -p softrod-core --example solver_bench`
//!
//! The rod-like system has the thesis rod's linearised modes (`docs/model.md` §5, stiffness of the thesis rod):
//! ω = 7.70, 27.96, 69.74, 131.1 rad/s, unit modal mass, Kelvin–Voigt damping D = β K with
//! β = 0.0706 s (so ζ = 0.27, 0.99, 2.46, 4.63 and the fastest eigenvalue is ≈ −1.2e3 s⁻¹), mixed by a
//! fixed orthogonal matrix so that no coordinate is a pure mode, and a constant generalized force that
//! steps on at t = 1 s (the thesis' tendon step). Only the solver is measured: the system costs ~20 ns.

use softrod_core::integrate::{
    integrate_adaptive, integrate_fixed, AdaptiveConfig, FixedStepper, Scheme, StepperConfig,
};
use softrod_core::linalg;
use softrod_core::system::{SecondOrderSystem, SystemError};
use std::hint::black_box;
use std::time::Instant;

const OMEGA_RAD_S: [f64; 4] = [7.70, 27.96, 69.74, 131.1];
const BETA_S: f64 = 0.0706;
const T_STEP_S: f64 = 1.0;
const T_END_S: f64 = 5.0;

struct RodLike {
    k: [f64; 16],
    d: [f64; 16],
    f: [f64; 4],
}

impl RodLike {
    fn new() -> Self {
        // Orthogonal mixing: a normalised 4×4 Hadamard matrix H/2 (H Hᵀ = 4 I).
        let h = [
            [1.0, 1.0, 1.0, 1.0],
            [1.0, -1.0, 1.0, -1.0],
            [1.0, 1.0, -1.0, -1.0],
            [1.0, -1.0, -1.0, 1.0],
        ];
        let mut k = [0.0; 16];
        let mut d = [0.0; 16];
        for i in 0..4 {
            for j in 0..4 {
                let s: f64 = (0..4)
                    .map(|m| 0.25 * h[i][m] * OMEGA_RAD_S[m].powi(2) * h[j][m])
                    .sum();
                k[i * 4 + j] = s;
                d[i * 4 + j] = BETA_S * s;
            }
        }
        // A generalized force that deflects the slowest mode by ~0.1 (rad-like units).
        let f = [0.1 * OMEGA_RAD_S[0].powi(2) * 0.5; 4];
        Self { k, d, f }
    }
}

impl SecondOrderSystem for RodLike {
    fn dof(&self) -> usize {
        4
    }
    fn acceleration(&mut self, t: f64, q: &[f64], qd: &[f64], qdd: &mut [f64]) -> Result<(), SystemError> {
        let on = if t >= T_STEP_S { 1.0 } else { 0.0 };
        for i in 0..4 {
            let mut a = on * self.f[i];
            for j in 0..4 {
                a -= self.k[i * 4 + j] * q[j] + self.d[i * 4 + j] * qd[j];
            }
            qdd[i] = a;
        }
        Ok(())
    }
    fn iteration_matrices(&self, m: &mut [f64], k: &mut [f64], d: &mut [f64]) {
        m.fill(0.0);
        for i in 0..4 {
            m[i * 5] = 1.0;
        }
        k.copy_from_slice(&self.k);
        d.copy_from_slice(&self.d);
    }
    fn breakpoints(&self) -> Vec<f64> {
        vec![T_STEP_S]
    }
}

/// Median of `reps` timings of `f` run `inner` times, in ns per call.
fn time_ns(reps: usize, inner: usize, mut f: impl FnMut()) -> f64 {
    let mut v: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..inner {
                f();
            }
            t.elapsed().as_nanos() as f64 / inner as f64
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v[reps / 2]
}

fn main() {
    let mut out = serde_json::Map::new();
    // Kernels at n = 4 (the thesis rod) and n = 12.
    for n in [4usize, 12] {
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = 1.0 / (1.0 + (i as f64 - j as f64).abs());
            }
            a[i * n + i] += n as f64;
        }
        let b: Vec<f64> = (0..n).map(|i| i as f64 + 1.0).collect();
        let (mut lu, mut piv, mut x) = (a.clone(), vec![0; n], b.clone());
        let lu_ns = time_ns(21, 20_000, || {
            lu.copy_from_slice(&a);
            x.copy_from_slice(&b);
            linalg::lu_factor(black_box(&mut lu), n, &mut piv).unwrap();
            linalg::lu_solve(&lu, n, &piv, black_box(&mut x)).unwrap();
        });
        let chol_ns = time_ns(21, 20_000, || {
            lu.copy_from_slice(&a);
            x.copy_from_slice(&b);
            linalg::cholesky_factor(black_box(&mut lu), n).unwrap();
            linalg::cholesky_solve(&lu, n, black_box(&mut x)).unwrap();
        });
        let am = nalgebra::DMatrix::from_row_slice(n, n, &a);
        let bm = nalgebra::DVector::from_column_slice(&b);
        let nalgebra_lu_ns = time_ns(21, 20_000, || {
            black_box(black_box(am.clone()).lu().solve(&bm));
        });
        out.insert(
            format!("nalgebra_dmatrix_lu_solve_n{n}_ns"),
            nalgebra_lu_ns.into(),
        );
        out.insert(format!("lu_factor_solve_n{n}_ns"), lu_ns.into());
        out.insert(format!("cholesky_factor_solve_n{n}_ns"), chol_ns.into());
    }

    // nalgebra's static 4×4 Cholesky, the fixed-size alternative for the rod kernel.
    let m4 = nalgebra::Matrix4::from_fn(|i, j| {
        1.0 / (1.0 + (i as f64 - j as f64).abs()) + if i == j { 4.0 } else { 0.0 }
    });
    let b4 = nalgebra::Vector4::new(1.0, 2.0, 3.0, 4.0);
    let static_ns = time_ns(21, 20_000, || {
        black_box(black_box(m4).cholesky().map(|c| c.solve(&b4)));
    });
    out.insert("nalgebra_matrix4_cholesky_solve_ns".into(), static_ns.into());

    // Accuracy on the rod-like system over the thesis experiment (0–5 s, step at 1 s).
    let grid: Vec<f64> = (0..=500).map(|i| i as f64 * 0.01).collect();
    let reference = integrate_adaptive(
        &mut RodLike::new(),
        &AdaptiveConfig {
            rtol: 1e-10,
            atol: 1e-12,
            ..AdaptiveConfig::default()
        },
        0.0,
        &[0.0; 4],
        &[0.0; 4],
        &grid,
    )
    .expect("reference run");
    out.insert("reference_bdf_steps".into(), reference.1.steps.into());
    let cases = [
        ("tr_bdf2_1it", Scheme::TrBdf2, 1),
        ("tr_bdf2_2it", Scheme::TrBdf2, 2),
        ("sdirk2_1it", Scheme::Sdirk2, 1),
        ("sdirk2_2it", Scheme::Sdirk2, 2),
        ("rosenbrock_euler", Scheme::RosenbrockEuler, 1),
    ];
    for (name, scheme, newton_iterations) in cases {
        for substeps in [1u32, 2] {
            let cfg = StepperConfig {
                scheme,
                newton_iterations,
                ..StepperConfig::default()
            };
            let mut stepper = FixedStepper::new(4, cfg).unwrap();
            let (mut q, mut v) = ([0.0; 4], [0.0; 4]);
            let run = integrate_fixed(
                &mut RodLike::new(),
                &mut stepper,
                0.0,
                T_END_S,
                0.01,
                substeps,
                &mut q,
                &mut v,
            )
            .expect("fixed run");
            let max_err = run
                .trajectory
                .q
                .iter()
                .zip(&reference.0.q)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let h_ms = 10 / substeps;
            out.insert(format!("{name}_h{h_ms}ms_max_q_error"), max_err.into());
            out.insert(
                format!("{name}_h{h_ms}ms_evals_per_10ms"),
                (f64::from(run.stats.rhs_evaluations) / 500.0).into(),
            );
        }
        // Time per step at h = 5 ms, FSAL chain unbroken.
        let mut stepper = FixedStepper::new(
            4,
            StepperConfig {
                scheme,
                newton_iterations,
                ..StepperConfig::default()
            },
        )
        .unwrap();
        let mut sys = RodLike::new();
        let (mut q, mut v) = ([0.01; 4], [0.0; 4]);
        let mut t = 0.0;
        let ns = time_ns(21, 20_000, || {
            stepper
                .step(&mut sys, t, 0.005, black_box(&mut q), black_box(&mut v))
                .unwrap();
            t += 0.005;
        });
        out.insert(format!("{name}_step_ns"), ns.into());
    }
    println!(
        "{}",
        serde_json::to_string_pretty(&serde_json::Value::Object(out)).unwrap()
    );
}
