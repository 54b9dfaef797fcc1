//! Profiling driver: steps one instance of a registered task under a seeded random policy (for
//! `valgrind --tool=callgrind` or `perf record`). `task_step_profile [task id] [env-steps]`; prints the
//! time and the task-ODE evaluations per env-step.

use rand::{Rng, SeedableRng};
use softrod_core::registry::{default_config, GRAV_COMP_V2};
use softrod_core::task::{CompiledTask, TaskInstance};
use std::sync::Arc;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let id = args.get(1).map(String::as_str).unwrap_or(GRAV_COMP_V2);
    let steps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3000);
    let task = Arc::new(CompiledTask::new(default_config(id).expect("registered id")).expect("compiles"));
    let mut env = TaskInstance::new(task.clone(), 0).expect("instance");
    let mut obs = vec![0.0f32; task.layout.observation.size()];
    let mut info = vec![0.0f32; task.layout.info_size];
    let tendons = task.layout.n_plant_tendons;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut action = vec![0.0f32; tendons];
    env.reset(Some(0), None, &mut obs, &mut info).expect("reset");
    let start = std::time::Instant::now();
    for _ in 0..steps {
        for a in action.iter_mut() {
            *a = rng.random_range(-0.2..=0.2);
        }
        let r = env.step(&action, &mut obs, &mut info);
        if r.terminated || r.truncated {
            env.reset(None, None, &mut obs, &mut info).expect("reset");
        }
    }
    let us = start.elapsed().as_secs_f64() * 1e6 / steps as f64;
    println!("{id}: {us:.1} µs per env-step");
}
