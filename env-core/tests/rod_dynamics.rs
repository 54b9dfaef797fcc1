//! Rod-level dynamics: the thesis rod as a `RodSystem` under the adaptive (diffsol BDF) and fixed-step
//! (TR-BDF2) integrators. Each test states the physics it guards and why its tolerance is what it is.
//! Reference numbers: `notes/gvs-sorosim.md` §9 (an independent numpy replica of SoRoSim, scipy BDF).

use softrod_core::equilibrium::rod_equilibrium;
use softrod_core::integrate::{
    integrate_adaptive, integrate_fixed, AdaptiveConfig, FixedStepper, StepperConfig,
};
use softrod_core::math::{Pose, Vec3};
use softrod_core::preset::Preset;
use softrod_core::rod::Rod;
use softrod_core::rod_system::{RodSystem, SlackTendons};
use softrod_core::statics::StaticsConfig;
use softrod_core::task::{ReferenceProfile, ReferenceSpec};

use rand::SeedableRng;

const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];
/// The thesis' step level u_r of eq. (33) on the linear tendon (N).
const STEP_N: f64 = 2.0;
/// Marker disks ("linkages") of the thesis, normalized arc length (`presets/thesis.toml`, s = 0 excluded:
/// the base ring does not move).
const LINKAGES_S: [f64; 4] = [0.25, 0.5, 0.75, 1.0];

fn thesis() -> Rod {
    Preset::thesis().build_rod().unwrap()
}

fn thesis_with(f: impl FnOnce(&mut Preset)) -> Rod {
    let mut p = Preset::thesis();
    f(&mut p);
    p.build_rod().unwrap()
}

/// The thesis step (eq. 33): 0 N until t = 1 s, then `STEP_N` on the linear tendon, 0 on the others.
fn thesis_step() -> ReferenceProfile {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    ReferenceSpec::thesis_step(STEP_N, 3).sample(3, 10.0, &mut rng)
}

fn converged() -> AdaptiveConfig {
    AdaptiveConfig {
        rtol: 1e-10,
        atol: 1e-12,
        ..AdaptiveConfig::high_accuracy()
    }
}

fn times(t_end: f64, dt: f64) -> Vec<f64> {
    let n = (t_end / dt).round() as usize;
    (0..=n).map(|i| i as f64 * dt).collect()
}

fn marker_positions(rod: &Rod, q: &[f64]) -> Vec<Vec3> {
    let grid = rod.kinematic_grid(&LINKAGES_S).unwrap();
    let mut poses = vec![Pose::identity(); LINKAGES_S.len()];
    rod.poses(&grid, q, &mut poses);
    poses.iter().map(|p| p.pos).collect()
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// q(5 s) of the §9 step run at SoRoSim's tolerances.
fn step_run_q5(gravity: Vec3, config: &AdaptiveConfig) -> Vec<f64> {
    let rod = thesis();
    let mut sys = RodSystem::new(&rod, gravity, thesis_step());
    let zero = [0.0; 4];
    let (traj, _) = integrate_adaptive(&mut sys, config, 0.0, &zero, &zero, &[5.0]).unwrap();
    traj.q_at(traj.len() - 1).unwrap().to_vec()
}

// Guards: the full dynamics (M, F_c, D, B, F_g, the step input and its breakpoint) against SoRoSim's
// reference run: BDF at rtol 1e-3, atol 1e-6 from rest, 2 N on the linear tendon for t > 1 s.
// Tolerance: two different BDF codes at rtol 1e-3 may differ by the local error they both accept, which
// accumulates over the ~4 s of settling; we allow 2·rtol of the largest |q| per component (≈ 1.3e-3 without
// gravity, 7e-3 with), i.e. what the tolerance guarantees and no more. The replica's q(5 s) itself is
// static to 2e-5, so this also guards the equilibrium reached.
#[test]
fn sorosim_parity_step_response() {
    let parity = AdaptiveConfig::sorosim_parity();
    for (gravity, want) in [
        (Vec3::zeros(), [-0.272492, -0.665467, -0.650205, -0.009543]),
        (Vec3::from(GRAVITY), [1.645612, 0.380033, -3.61824, -0.010694]),
    ] {
        let got = step_run_q5(gravity, &parity);
        let scale = want.iter().fold(0.0f64, |m: f64, v: &f64| m.max(v.abs()));
        let tol = 2.0 * parity.rtol * scale;
        let dev = max_abs_diff(&got, &want);
        println!(
            "gravity {:?}: q(5 s) = {got:?}, max |Δq| = {dev:.2e} (tol {tol:.2e})",
            gravity.as_slice()
        );
        assert!(
            dev <= tol,
            "q(5 s) = {got:?}, want {want:?}: |Δq| = {dev:e} > {tol:e}"
        );
    }
}

// Guards: at converged tolerances the no-gravity step response at 5 s has settled onto the static solution
// under the same 2 N (the dynamics and statics share B, K and are consistent). The slowest mode decays as
// exp(−ζω t) with ζω ≈ βω²/2 ≈ 2 /s (β = 3η/E = 0.0706 s, ω ≈ 7.8 rad/s), so 4 s after the step the
// transient is ~e⁻⁸ ≈ 3e-4 of the 0.67 step, at most ~2e-4: we allow 5e-4 in q.
#[test]
fn converged_step_response_reaches_the_statics() {
    let got = step_run_q5(Vec3::zeros(), &converged());
    let (q_static, _) = rod_equilibrium(
        &thesis(),
        &[STEP_N, 0.0, 0.0],
        Vec3::zeros(),
        &[0.0; 4],
        &StaticsConfig::default(),
    )
    .unwrap();
    let dev = max_abs_diff(&got, &q_static);
    println!("q(5 s) = {got:?}, static {q_static:?}, |Δq| = {dev:.2e}");
    assert!(dev <= 5e-4, "|q(5 s) − q_static| = {dev:e}");
}

// Guards: with D = 0 (η = 0) and slack tendons the rod is a conservative Lagrangian system, so
// E = ½q̇ᵀMq̇ + ½qᵀKq + V_g is constant; this checks that F_c is exactly the Coriolis force of this M
// (a wrong F_c or an F_g that is not −∂V_g/∂q shows up as an energy drift of the order of the energy
// exchanged, ~0.1 J). Released from rest, straight, under gravity, 2 s. At rtol 1e-8 the accepted local errors
// add up to a drift of order rtol·(steps)·E; we assert 1e-6 of the energy exchanged (max − min of V_g).
#[test]
fn undamped_free_motion_conserves_energy() {
    let rod = thesis_with(|p| p.rod.material.viscosity_pa_s = 0.0);
    let mut sys = RodSystem::new(&rod, Vec3::from(GRAVITY), SlackTendons);
    let zero = [0.0; 4];
    let t_out = times(2.0, 0.01);
    let (traj, _) = integrate_adaptive(
        &mut sys,
        &AdaptiveConfig::high_accuracy(),
        0.0,
        &zero,
        &zero,
        &t_out,
    )
    .unwrap();
    let energy: Vec<f64> = (0..traj.len())
        .map(|i| sys.energy(traj.q_at(i).unwrap(), traj.qd_at(i).unwrap()))
        .collect();
    let vg: Vec<f64> = (0..traj.len())
        .map(|i| rod.gravity_potential(traj.q_at(i).unwrap(), &Vec3::from(GRAVITY)))
        .collect();
    let exchanged = vg.iter().cloned().fold(f64::MIN, f64::max) - vg.iter().cloned().fold(f64::MAX, f64::min);
    let drift = energy.iter().map(|e| (e - energy[0]).abs()).fold(0.0, f64::max);
    println!(
        "energy exchanged {exchanged:.4e} J, max drift {drift:.3e} J ({:.2e} relative)",
        drift / exchanged
    );
    assert!(
        exchanged > 1e-2,
        "the rod must actually swing (exchanged {exchanged} J)"
    );
    assert!(
        drift <= 1e-6 * exchanged,
        "energy drift {drift:e} J of {exchanged:e} J exchanged"
    );
}

// Guards: with Kelvin–Voigt damping dE/dt = −q̇ᵀDq̇ ≤ 0 (D positive semi-definite), so the sampled energy never
// increases. Tolerance per 10 ms sample: 1e-9 J, far above the integration error at rtol 1e-8 (the drift of
// the undamped test is ~1e-8 of the 0.1 J exchanged over 2 s) and far below the dissipation of a sample.
#[test]
fn damped_free_motion_loses_energy_monotonically() {
    let rod = thesis();
    let mut sys = RodSystem::new(&rod, Vec3::from(GRAVITY), SlackTendons);
    let zero = [0.0; 4];
    let t_out = times(2.0, 0.01);
    let (traj, _) = integrate_adaptive(
        &mut sys,
        &AdaptiveConfig::high_accuracy(),
        0.0,
        &zero,
        &zero,
        &t_out,
    )
    .unwrap();
    let energy: Vec<f64> = (0..traj.len())
        .map(|i| sys.energy(traj.q_at(i).unwrap(), traj.qd_at(i).unwrap()))
        .collect();
    for (i, w) in energy.windows(2).enumerate() {
        assert!(
            w[1] <= w[0] + 1e-9,
            "E rose from {} to {} J at t = {} s",
            w[0],
            w[1],
            t_out[i + 1]
        );
    }
    assert!(
        energy[0] - energy[energy.len() - 1] > 1e-2,
        "the rod must dissipate: {energy:?}"
    );
}

// Guards: the long-time limit of the dynamics is the static equilibrium of `rod_equilibrium` (thesis rod under
// gravity, slack tendons, released straight from rest), i.e. the dynamic and static residuals agree. After
// 15 s the slowest mode (decay ≈ 2 /s) is down by e⁻³⁰: the remaining difference is integration error at
// rtol 1e-10 (≲ 1e-9) plus the statics' residual tolerance; we allow 1e-7 in q (q ~ 3).
#[test]
fn long_time_dynamics_converge_to_the_statics() {
    let rod = thesis();
    let mut sys = RodSystem::new(&rod, Vec3::from(GRAVITY), SlackTendons);
    let zero = [0.0; 4];
    let (traj, _) = integrate_adaptive(&mut sys, &converged(), 0.0, &zero, &zero, &[15.0]).unwrap();
    let q_dyn = traj.q_at(traj.len() - 1).unwrap();
    let (q_static, _) = rod_equilibrium(
        &rod,
        &[0.0; 3],
        Vec3::from(GRAVITY),
        &zero,
        &StaticsConfig::default(),
    )
    .unwrap();
    let dev = max_abs_diff(q_dyn, &q_static);
    println!("q(15 s) = {q_dyn:?}, static {q_static:?}, |Δq| = {dev:.2e}");
    assert!(dev <= 1e-7, "|q(15 s) − q_static| = {dev:e}");
}

/// Largest marker deviation (m) of a fixed-step run at step `h_s` from the converged adaptive run, both
/// sampled every 10 ms over the thesis step experiment.
fn fixed_step_marker_error(rod: &Rod, reference: &[Vec<Vec3>], h_s: f64) -> f64 {
    const DT_OUT_S: f64 = 0.01;
    let substeps = (DT_OUT_S / h_s).round() as u32;
    let mut sys = RodSystem::new(rod, Vec3::from(GRAVITY), thesis_step());
    let mut stepper = FixedStepper::new(4, StepperConfig::default()).unwrap();
    let (mut q, mut qd) = ([0.0; 4], [0.0; 4]);
    let run = integrate_fixed(
        &mut sys,
        &mut stepper,
        0.0,
        5.0,
        DT_OUT_S,
        substeps,
        &mut q,
        &mut qd,
    )
    .unwrap();
    let mut worst: f64 = 0.0;
    for (i, want) in reference.iter().enumerate() {
        let got = marker_positions(rod, run.trajectory.q_at(i).unwrap());
        for (g, w) in got.iter().zip(want) {
            worst = worst.max((g - w).norm());
        }
    }
    worst
}

// Guards: the RL integrator's accuracy (TR-BDF2, 1 Newton iteration per stage, the default) on the thesis step
// experiment (eq. 33, 5 s, u_r = 2 N on the linear tendon, gravity on) against a converged adaptive BDF run
// (rtol 1e-10): the largest linkage (s = .25…1) deviation over the run. The product's accuracy target is
// 0.1 mm at the control period's substep (5 ms); `notes/performance-floor.md` measured 0.031 mm there. The
// table goes to `docs/model.md`. Also guards second order: halving h from 10 to 5 ms must cut the error by ≥ 3×.
#[test]
fn fixed_step_accuracy_on_the_thesis_step_experiment() {
    let rod = thesis();
    let t_out = times(5.0, 0.01);
    let mut sys = RodSystem::new(&rod, Vec3::from(GRAVITY), thesis_step());
    let zero = [0.0; 4];
    let (traj, _) = integrate_adaptive(&mut sys, &converged(), 0.0, &zero, &zero, &t_out).unwrap();
    let reference: Vec<Vec<Vec3>> = (0..traj.len())
        .map(|i| marker_positions(&rod, traj.q_at(i).unwrap()))
        .collect();
    println!("| h (ms) | max linkage deviation (mm) |");
    println!("|---|---|");
    let mut errors = Vec::new();
    for h_ms in [1.0, 2.0, 2.5, 5.0, 10.0] {
        let e_mm = fixed_step_marker_error(&rod, &reference, h_ms * 1e-3) * 1e3;
        println!("| {h_ms} | {e_mm:.4} |");
        errors.push(e_mm);
    }
    assert!(errors[3] <= 0.1, "h = 5 ms: {} mm > 0.1 mm", errors[3]);
    assert!(
        errors[4] >= 3.0 * errors[3],
        "not second order: 10 ms {} mm, 5 ms {} mm",
        errors[4],
        errors[3]
    );
    assert!(
        errors.windows(2).all(|w| w[0] <= w[1]),
        "error must grow with h: {errors:?}"
    );
}

// Guards: the Gauss–Legendre quadrature of the GVS pass converges: the dynamic tip position at 2 s of the
// thesis step experiment (gravity on, rtol 1e-10) for N = 5, 7, 11, 15 points approaches the N = 15 value
// monotonically, and N = 11 (the thesis' choice) is within 0.05 mm of it (Gauss quadrature of smooth
// integrands converges geometrically; the taper r(s) is linear and the basis polynomial, so 11 points are
// far past the knee).
#[test]
fn tip_converges_with_quadrature_points() {
    let mut tips = Vec::new();
    for n in [5usize, 7, 11, 15] {
        let rod = thesis_with(|p| p.rod.quadrature_points = n);
        let mut sys = RodSystem::new(&rod, Vec3::from(GRAVITY), thesis_step());
        let zero = [0.0; 4];
        let (traj, _) = integrate_adaptive(&mut sys, &converged(), 0.0, &zero, &zero, &[2.0]).unwrap();
        tips.push(rod.tip_pose(traj.q_at(traj.len() - 1).unwrap()).pos);
    }
    let last = tips[tips.len() - 1];
    let diffs_mm: Vec<f64> = tips.iter().map(|t| (t - last).norm() * 1e3).collect();
    println!("|tip(N) − tip(15)| (mm) for N = 5, 7, 11: {:?}", &diffs_mm[..3]);
    assert!(
        diffs_mm[0] >= diffs_mm[1] && diffs_mm[1] >= diffs_mm[2],
        "not monotone: {diffs_mm:?}"
    );
    assert!(diffs_mm[2] <= 0.05, "N = 11 is {} mm from N = 15", diffs_mm[2]);
}
