//! The fast stepping of `GravComp-v2` (2 substeps, linearized Newton guess, carried period start) against the
//! converged dynamics, under a rough policy: a new residual on every tendon every period.

use softrod_core::integrate::{integrate_adaptive, AdaptiveConfig};
use softrod_core::registry::{default_config, GRAV_COMP_V1, GRAV_COMP_V2};
use softrod_core::rod::MAX_TENDONS;
use softrod_core::task::metrics::Markers;
use softrod_core::task::{CompiledTask, TaskConfig, TaskDynamics, TaskInstance};
use std::sync::Arc;

/// Control periods run (1 s).
const PERIODS: usize = 100;
/// The episode's seed (its random-step reference).
const SEED: u64 = 3;

/// The rough policy: normalized actions in [−1, 1], a different one on every tendon every period.
fn action(k: usize, tendons: usize) -> Vec<f32> {
    (0..tendons)
        .map(|i| (((k * 7 + i * 3) % 11) as f32 / 5.0) - 1.0)
        .collect()
}

fn instance(config: TaskConfig) -> TaskInstance {
    let task = Arc::new(CompiledTask::new(config).unwrap());
    let mut env = TaskInstance::new(task.clone(), SEED).unwrap();
    let mut obs = vec![0.0; task.layout.observation.size()];
    let mut info = vec![0.0; task.layout.info_size];
    env.reset(Some(SEED), None, &mut obs, &mut info).unwrap();
    env
}

/// The converged task state at the end of each period (adaptive BDF at rtol 1e-10, one run per period with
/// that period's residual held), for the episode of `config`.
fn converged(config: TaskConfig) -> Vec<Vec<f64>> {
    let env = instance(config);
    let task = env.task().clone();
    let (rods, profile) = (env.rods(), env.profile());
    let tight = AdaptiveConfig {
        rtol: 1e-10,
        atol: 1e-12,
        ..AdaptiveConfig::high_accuracy()
    };
    let dt = task.config.control_period_s;
    let np = rods.plant.n_tendons();
    let (mut q, mut qd) = (env.q().to_vec(), env.qd().to_vec());
    (0..PERIODS)
        .map(|k| {
            let mut residual = [0.0; MAX_TENDONS];
            for (r, a) in residual.iter_mut().zip(action(k, np)) {
                *r = f64::from(a) * task.config.residual_scale_n;
            }
            let mut dynamics = TaskDynamics::new(&task, rods, profile, &residual);
            let t = [k as f64 * dt, (k + 1) as f64 * dt];
            let (run, _) = integrate_adaptive(&mut dynamics, &tight, t[0], &q, &qd, &t).unwrap();
            q.copy_from_slice(run.q_at(1).unwrap());
            qd.copy_from_slice(run.qd_at(1).unwrap());
            q.clone()
        })
        .collect()
}

/// (largest marker deviation (m) of reference and plant from `want` over the run, evaluations paid).
fn deviation(config: TaskConfig, want: &[Vec<f64>]) -> (f64, u64) {
    let mut env = instance(config);
    let task = env.task().clone();
    let mut obs = vec![0.0; task.layout.observation.size()];
    let mut info = vec![0.0; task.layout.info_size];
    let rods = env.rods().clone();
    let n = rods.reference.dof();
    let markers = [
        Markers::new(&rods.reference, &task.markers_s).unwrap(),
        Markers::new(&rods.plant, &task.markers_s).unwrap(),
    ];
    let mut worst: f64 = 0.0;
    for (k, want) in want.iter().enumerate() {
        env.step(&action(k, rods.plant.n_tendons()), &mut obs, &mut info);
        assert!(env.failure().is_none(), "period {k}: {:?}", env.failure());
        for (r, (rod, m)) in [&rods.reference, &rods.plant]
            .into_iter()
            .zip(&markers)
            .enumerate()
        {
            let got = m.positions(rod, &env.q()[r * n..(r + 1) * n]);
            let exact = m.positions(rod, &want[r * n..(r + 1) * n]);
            for (a, b) in got.iter().zip(&exact).take(m.len()) {
                worst = worst.max((a - b).norm());
            }
        }
    }
    (worst, env.evaluations())
}

// Guards: the fast stepping's promise. Over 1 s of a policy that jumps every residual (±5 N scale) every
// 10 ms, GravComp-v2 pays 4 evaluations per env-step (+ fresh starts at the first period and the reference
// jump: 404) against -v1's 7 (703 with the jump's split step), and is closer to the converged dynamics than
// -v1's 3 substeps (measured 0.327 against 0.421 mm); and its one Newton iteration is converged: a second
// iteration per stage moves the deviation by less than 5 % (measured 0.339 mm), where with the explicit guess
// one iteration is 3× off (1.000 mm).
#[test]
fn fast_stepping_is_cheaper_and_closer_to_the_converged_dynamics() {
    let (v1, v2) = (
        default_config(GRAV_COMP_V1).unwrap(),
        default_config(GRAV_COMP_V2).unwrap(),
    );
    assert_eq!((v1.residual_scale_n, v2.residual_scale_n), (5.0, 5.0));
    let want = converged(v2.clone());
    let (fast, fast_evaluations) = deviation(v2.clone(), &want);
    let (released, released_evaluations) = deviation(v1, &want);
    let mut two_iterations = v2.clone();
    two_iterations.integrator.newton_iterations = 2;
    let (converged_stages, _) = deviation(two_iterations, &want);
    let mut explicit = v2;
    explicit.integrator.predictor = softrod_core::integrate::Predictor::Explicit;
    let (explicit_guess, _) = deviation(explicit, &want);
    let report = format!(
        "fast {:.4} mm ({fast_evaluations} evaluations), released {:.4} mm ({released_evaluations}), \
         2 iterations {:.4} mm, explicit guess {:.4} mm",
        fast * 1e3,
        released * 1e3,
        converged_stages * 1e3,
        explicit_guess * 1e3
    );
    let periods = PERIODS as u64;
    assert!(
        (7 * periods..=7 * periods + 4).contains(&released_evaluations),
        "{report}"
    );
    assert!(
        (4 * periods..=4 * periods + 4).contains(&fast_evaluations),
        "{report}"
    );
    assert!(fast < released, "{report}");
    assert!(
        (fast - converged_stages).abs() <= 0.05 * converged_stages,
        "{report}"
    );
    assert!(explicit_guess >= 1.5 * fast, "{report}");
}
