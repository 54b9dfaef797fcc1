//! One environment of a gravity-compensation task: the mutable per-instance state over the compiled task,
//! reset per episode and stepped a control period at a time.

mod outputs;

use super::compiled::CompiledTask;
use super::options::ResetOptions;

use super::config::PeriodStart;
use super::dynamics::{Actuation, EvaluationState, TaskDynamics, TaskRods};
use super::metrics::{Markers, MAX_MARKERS};
use super::randomization::RandomizationSample;
use super::reference::ReferenceProfile;
use crate::integrate::FixedStepper;
use crate::math::Vec3;
use crate::rod::{ModelError, Rod, MAX_TENDONS};
use crate::system::SecondOrderSystem;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::sync::Arc;

/// |q| or |q̇| above which a rod counts as numerically exploded (the episode is truncated).
pub const EXPLODED_STATE: f64 = 1e4;

/// What one step produced for the batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    /// Reward.
    pub reward: f64,
    /// Terminated by the task's own condition (never, for this task).
    pub terminated: bool,
    /// Truncated by the time limit or by a numerical failure.
    pub truncated: bool,
}

/// The mutable state of one environment.
#[derive(Debug, Clone)]
pub struct TaskInstance {
    task: Arc<CompiledTask>,
    rods: TaskRods,
    plant_markers: Arc<Markers>,
    /// Whether the reference's and the plant's markers are computed in one pass ([`Markers::pairs_with`]),
    /// decided whenever `plant_markers` changes.
    markers_paired: bool,
    baseline_markers: Option<Arc<Markers>>,
    profile: ReferenceProfile,
    stepper: FixedStepper,
    rng: ChaCha8Rng,
    q: Vec<f64>,
    qd: Vec<f64>,
    t: f64,
    steps: u64,
    residual_n: [f64; MAX_TENDONS],
    queue: VecDeque<[f64; MAX_TENDONS]>,
    delay_steps: u32,
    actuation: Actuation,
    /// The last evaluation's terms, carried from one control period to the next (`PeriodStart::Carry`).
    evaluation: Option<Box<EvaluationState>>,
    evaluations: u64,
    sample: Option<RandomizationSample>,
    failed: bool,
    failure: Option<String>,
}

impl TaskInstance {
    /// A new instance (call [`reset`](Self::reset) before stepping).
    pub fn new(task: Arc<CompiledTask>, seed: u64) -> Result<Self, ModelError> {
        let rods = task.nominal.clone();
        let dof = rods.reference.dof() * rods.count();
        let stepper = FixedStepper::new(dof, task.config.integrator)
            .map_err(|e| ModelError::invalid("integrator", e.to_string()))?;
        let (plant_markers, baseline_markers) = task.nominal_markers.clone();
        let markers_paired = task
            .reference_markers
            .pairs_with(&rods.reference, &plant_markers, &rods.plant);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let profile =
            task.config
                .reference
                .sample(rods.reference.n_tendons(), task.config.tension_max_n, &mut rng);
        Ok(Self {
            task,
            rods,
            plant_markers,
            markers_paired,
            baseline_markers,
            profile,
            stepper,
            rng,
            q: vec![0.0; dof],
            qd: vec![0.0; dof],
            t: 0.0,
            steps: 0,
            residual_n: [0.0; MAX_TENDONS],
            queue: VecDeque::new(),
            delay_steps: 0,
            actuation: Actuation::default(),
            evaluation: None,
            evaluations: 0,
            sample: None,
            failed: false,
            failure: None,
        })
    }

    /// The compiled task.
    pub fn task(&self) -> &Arc<CompiledTask> {
        &self.task
    }

    /// Simulated time (s).
    pub fn time_s(&self) -> f64 {
        self.t
    }

    /// Combined configuration [q_ref, q_plant, (q_base)].
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Combined velocities.
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }

    /// The rods of the current episode.
    pub fn rods(&self) -> &TaskRods {
        &self.rods
    }

    /// Why the episode was truncated for a numerical failure, if it was.
    pub fn failure(&self) -> Option<&str> {
        self.failure.as_deref()
    }

    /// This episode's reference tension profile.
    pub fn profile(&self) -> &ReferenceProfile {
        &self.profile
    }

    /// Task-ODE evaluations (each evaluates every rod once) of the steps since the last reset.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// The actuation at the last evaluation.
    pub fn actuation(&self) -> &Actuation {
        &self.actuation
    }

    /// Resets to the start of an episode: rods straight and at rest, t = 0. `seed` reseeds the instance's
    /// random stream; `options` may set this episode's reference (parsed by [`parse_reset_options`](super::parse_reset_options)).
    pub fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&ResetOptions>,
        obs: &mut [f32],
        info: &mut [f32],
    ) -> Result<(), ModelError> {
        let task = self.task.clone();
        let cfg = &task.config;
        let reference = options
            .and_then(|o| o.reference.as_ref())
            .unwrap_or(&cfg.reference);
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        // One sub-stream per episode so that the draws below never depend on how many the previous used.
        let mut episode_rng = ChaCha8Rng::seed_from_u64(self.rng.random::<u64>());
        self.sample = None;
        self.rods = task.nominal.clone();
        if cfg.randomization.is_active() {
            let s =
                cfg.randomization
                    .sample(&task.plant_tendons, task.nominal.gravity.into(), &mut episode_rng);
            let mut body = task.body.clone();
            body.material.youngs_modulus_pa *= s.youngs_modulus_factor;
            body.material.density_kg_m3 *= s.density_factor;
            body.material.viscosity_pa_s *= s.viscosity_factor;
            self.rods.plant = Arc::new(Rod::new(body.clone(), s.tendons.clone())?);
            if self.rods.baseline.is_some() {
                self.rods.baseline = Some(Arc::new(Rod::new(body, task.reference_tendons.clone())?));
            }
            self.rods.model = Some(task.nominal.plant.clone());
            self.rods.gravity = Vec3::from(s.gravity_m_s2);
            self.rods.pretension_n = s.pretension_n;
            self.plant_markers = Arc::new(Markers::new(&self.rods.plant, &task.markers_s)?);
            self.markers_paired = task.reference_markers.pairs_with(
                &self.rods.reference,
                &self.plant_markers,
                &self.rods.plant,
            );
            if let Some(b) = &self.rods.baseline {
                self.baseline_markers = Some(Arc::new(Markers::new(b, &task.markers_s)?));
            }
            self.delay_steps = s.delay_steps;
            self.sample = Some(s);
        } else {
            self.delay_steps = 0;
        }
        self.profile = reference.sample(task.reference_tendons.len(), cfg.tension_max_n, &mut episode_rng);
        self.stepper.set_breakpoints(&self.profile.breakpoints());
        self.q.fill(0.0);
        self.qd.fill(0.0);
        self.t = 0.0;
        self.steps = 0;
        self.residual_n = [0.0; MAX_TENDONS];
        self.evaluations = 0;
        self.queue.clear();
        self.stepper.invalidate();
        self.failed = false;
        self.failure = None;
        // Evaluate once so the observation carries the feedforward at t = 0.
        let state = self.evaluation.take().unwrap_or_default();
        let mut dynamics =
            TaskDynamics::with_state(&task, &self.rods, &self.profile, &self.residual_n, state);
        let mut qdd = vec![0.0; self.q.len()];
        dynamics
            .acceleration(0.0, &self.q, &self.qd, &mut qdd)
            .map_err(|e| ModelError::invalid("initial state", e.to_string()))?;
        self.actuation = *dynamics.last();
        self.evaluation = Some(dynamics.into_state());
        self.write_outputs(obs, info, 0.0);
        Ok(())
    }

    /// Steps one control period with `action` (normalized residual, one entry per plant tendon, finite;
    /// values outside [−1, 1] are clipped). Fills `obs` and `info`.
    pub fn step(&mut self, action: &[f32], obs: &mut [f32], info: &mut [f32]) -> StepResult {
        let task = self.task.clone();
        let cfg = &task.config;
        let np = self.rods.plant.n_tendons();
        let mut residual = [0.0; MAX_TENDONS];
        for i in 0..np {
            residual[i] = f64::from(action[i].clamp(-1.0, 1.0)) * cfg.residual_scale_n;
        }
        let applied = if self.delay_steps > 0 {
            self.queue.push_back(residual);
            if self.queue.len() > self.delay_steps as usize {
                self.queue.pop_front().expect("non-empty")
            } else {
                [0.0; MAX_TENDONS]
            }
        } else {
            residual
        };
        let previous = std::mem::replace(&mut self.residual_n, applied);
        let t0 = self.t;
        let failure = {
            let state = self.evaluation.take().unwrap_or_default();
            let mut dynamics =
                TaskDynamics::with_state(&task, &self.rods, &self.profile, &self.residual_n, state);
            // The new residual changes the system: either the start acceleration is evaluated afresh, or the
            // previous period's end acceleration is carried, corrected for the residual's change.
            let carried = cfg.period_start == PeriodStart::Carry
                && self
                    .stepper
                    .carried_acceleration_mut()
                    .is_some_and(|a| dynamics.add_residual_change(&previous, a).is_ok());
            let r = self.stepper.step_period(
                &mut dynamics,
                t0,
                cfg.control_period_s,
                cfg.substeps,
                !carried,
                &mut self.q,
                &mut self.qd,
            );
            self.actuation = *dynamics.last();
            self.evaluation = Some(dynamics.into_state());
            r.map(|stats| self.evaluations += u64::from(stats.rhs_evaluations))
                .err()
        };
        self.steps += 1;
        self.t = t0 + cfg.control_period_s;
        let exploded = self
            .q
            .iter()
            .chain(&self.qd)
            .any(|v| !v.is_finite() || v.abs() >= EXPLODED_STATE);
        if let Some(e) = &failure {
            self.failure = Some(format!("at t = {} s: {}", e.t, e.cause));
        } else if exploded {
            self.failure = Some(format!(
                "at t = {} s: the state exceeded {EXPLODED_STATE}",
                self.t
            ));
        }
        if failure.is_some() || exploded {
            self.failed = true;
            self.stepper.invalidate();
        }
        let mean_sq: f64 = action[..np]
            .iter()
            .map(|a| f64::from(a.clamp(-1.0, 1.0)).powi(2))
            .sum::<f64>()
            / np.max(1) as f64;
        let reward = self.write_outputs(obs, info, mean_sq);
        let truncated = self.failed || self.steps >= cfg.episode_steps();
        StepResult {
            reward: if self.failed { 0.0 } else { reward },
            terminated: false,
            truncated,
        }
    }

    /// Marker positions of (reference, plant, baseline) at the current state.
    pub fn marker_positions(
        &self,
    ) -> (
        [Vec3; MAX_MARKERS],
        [Vec3; MAX_MARKERS],
        Option<[Vec3; MAX_MARKERS]>,
    ) {
        let n = self.rods.reference.dof();
        let (qr, qp) = (&self.q[..n], &self.q[n..2 * n]);
        let reference = &self.task.reference_markers;
        let [r, p] = if self.markers_paired {
            Markers::positions_pair([
                (reference, &self.rods.reference, qr),
                (&self.plant_markers, &self.rods.plant, qp),
            ])
        } else {
            [
                reference.positions(&self.rods.reference, qr),
                self.plant_markers.positions(&self.rods.plant, qp),
            ]
        };
        let b = match (&self.rods.baseline, &self.baseline_markers) {
            (Some(rod), Some(m)) => Some(m.positions(rod, &self.q[2 * n..3 * n])),
            _ => None,
        };
        (r, p, b)
    }
}
