//! One environment of a gravity-compensation task: the compiled (shared, immutable) task and the mutable
//! per-instance state stepped by a control period at a time.

use super::config::TaskConfig;
use super::dynamics::{Actuation, TaskDynamics, TaskRods};
use super::layout::{Layout, MARKER_BOUND_M, QD_BOUND, Q_BOUND};
use super::metrics::{mean_marker_error, Markers, MAX_MARKERS};
use super::randomization::RandomizationSample;
use super::reference::{ReferenceProfile, ReferenceSpec};
use crate::control::{bending_rows, ControllerKind, Feedforward};
use crate::integrate::{FixedStepper, StepError};
use crate::math::Vec3;
use crate::preset::Preset;
use crate::rod::{ModelError, Rod, RodParams, MAX_TENDONS};
use crate::static_optimum::StaticOptimumTable;
use crate::system::SecondOrderSystem;
use crate::tendon::Tendon;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::sync::Arc;

/// A task compiled from its config: validated, with the nominal rods and the layouts. Shared by all
/// instances of a batch.
#[derive(Debug)]
pub struct CompiledTask {
    /// The resolved config.
    pub config: TaskConfig,
    /// The preset it builds on.
    pub preset: Preset,
    /// Nominal rod body (preset rod with the config's basis).
    pub body: RodParams,
    /// Nominal plant tendons.
    pub plant_tendons: Vec<Tendon>,
    /// Reference tendons.
    pub reference_tendons: Vec<Tendon>,
    /// The nominal rods (the reference is never randomized).
    pub nominal: TaskRods,
    /// Controlled rows of q (bending).
    pub controlled_rows: Vec<usize>,
    /// Observation/info layout.
    pub layout: Layout,
    /// Marker arc lengths (all, s = 0 first).
    pub markers_s: Vec<f64>,
    /// Reference-rod markers (the reference is the same every episode).
    pub reference_markers: Markers,
    /// The static-optimum table over the reference tension (built when the controller is `static_optimal`).
    pub static_optimum: Option<Arc<StaticOptimumTable>>,
}

impl CompiledTask {
    /// Validates `config` and builds the nominal rods.
    pub fn new(config: TaskConfig) -> Result<Self, ModelError> {
        let preset = config.validate()?;
        let mut body = preset.rod.clone();
        if let Some(b) = &config.basis {
            body.basis = b.clone();
        }
        let plant_tendons = config.resolved_plant_tendons(&preset);
        let reference_tendons: Vec<Tendon> = config
            .reference_tendons
            .iter()
            .map(|&i| preset.tendons[i].clone())
            .collect();
        let gravity = Vec3::from(config.gravity_m_s2.unwrap_or(preset.gravity_m_s2));
        let reference = Rod::new(body.clone(), reference_tendons.clone())?;
        let plant = Rod::new(body.clone(), plant_tendons.clone())?;
        let baseline = if config.baseline {
            Some(Rod::new(body.clone(), reference_tendons.clone())?)
        } else {
            None
        };
        let controlled_rows = bending_rows(&plant);
        if controlled_rows.is_empty() {
            return Err(ModelError::invalid(
                "basis",
                "has no bending coordinate for the controller to act on",
            ));
        }
        let markers_s = preset.linkages_s.clone();
        let reference_markers = Markers::new(&reference, &markers_s)?;
        let nm = markers_s.iter().filter(|s| **s > 0.0).count();
        let layout = Layout::new(&config, plant.dof(), plant.n_tendons(), reference.n_tendons(), nm);
        let mut task = Self {
            nominal: TaskRods {
                reference,
                plant,
                model: None,
                baseline,
                gravity,
                model_gravity: gravity,
                pretension_n: [0.0; MAX_TENDONS],
            },
            config,
            preset,
            body,
            plant_tendons,
            reference_tendons,
            controlled_rows,
            layout,
            markers_s,
            reference_markers,
            static_optimum: None,
        };
        if task.config.controller == ControllerKind::StaticOptimal {
            task.static_optimum = Some(Arc::new(super::static_optimal::table_for(&task)?));
        }
        Ok(task)
    }

    /// Index of the first marker compared (the first at s > 0).
    pub fn first_marker(&self) -> usize {
        self.markers_s.iter().position(|s| *s > 0.0).unwrap_or(0)
    }
}

/// Parses reset options: `null`, or an object whose only known key is `"reference"` (a
/// [`ReferenceSpec`] for this episode). Returns the episode's reference override.
pub fn parse_reset_options(
    task: &CompiledTask,
    options: Option<&serde_json::Value>,
) -> Result<Option<ReferenceSpec>, ModelError> {
    let Some(opts) = options else { return Ok(None) };
    if opts.is_null() {
        return Ok(None);
    }
    let Some(map) = opts.as_object() else {
        return Err(ModelError::invalid("options", "must be a JSON object"));
    };
    let mut reference = None;
    for (k, v) in map {
        match k.as_str() {
            "reference" => {
                let r = serde_json::from_value::<ReferenceSpec>(v.clone())
                    .map_err(|e| ModelError::invalid("options.reference", e.to_string()))?;
                r.validate(task.reference_tendons.len(), task.config.tension_max_n)?;
                if let Some(table) = &task.static_optimum {
                    super::static_optimal::check_covered(table, &r)?;
                }
                reference = Some(r);
            }
            other => {
                return Err(ModelError::invalid(
                    format!("options.{other}"),
                    "unknown reset option (known: reference)",
                ))
            }
        }
    }
    Ok(reference)
}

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
    plant_markers: Markers,
    baseline_markers: Option<Markers>,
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
        let plant_markers = Markers::new(&rods.plant, &task.markers_s)?;
        let baseline_markers = match &rods.baseline {
            Some(b) => Some(Markers::new(b, &task.markers_s)?),
            None => None,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let profile =
            task.config
                .reference
                .sample(rods.reference.n_tendons(), task.config.tension_max_n, &mut rng);
        Ok(Self {
            task,
            rods,
            plant_markers,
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
            actuation: Actuation {
                feedforward: Feedforward {
                    tensions: [0.0; MAX_TENDONS],
                    saturated: false,
                    residual: 0.0,
                },
                plant_tensions_n: [0.0; MAX_TENDONS],
                reference_tensions_n: [0.0; MAX_TENDONS],
            },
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

    /// The actuation at the last evaluation.
    pub fn actuation(&self) -> &Actuation {
        &self.actuation
    }

    /// Resets to the start of an episode: rods straight and at rest, t = 0. `seed` reseeds the instance's
    /// random stream; `options` may hold `{"reference": <ReferenceSpec>}` for this episode.
    pub fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&serde_json::Value>,
        obs: &mut [f32],
        info: &mut [f32],
    ) -> Result<(), ModelError> {
        let task = self.task.clone();
        let cfg = &task.config;
        let reference = parse_reset_options(&task, options)?.unwrap_or_else(|| cfg.reference.clone());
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
            self.rods.plant = Rod::new(body.clone(), s.tendons.clone())?;
            if self.rods.baseline.is_some() {
                self.rods.baseline = Some(Rod::new(body, task.reference_tendons.clone())?);
            }
            self.rods.model = Some(task.nominal.plant.clone());
            self.rods.gravity = Vec3::from(s.gravity_m_s2);
            self.rods.pretension_n = s.pretension_n;
            self.plant_markers = Markers::new(&self.rods.plant, &task.markers_s)?;
            if let Some(b) = &self.rods.baseline {
                self.baseline_markers = Some(Markers::new(b, &task.markers_s)?);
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
        self.queue.clear();
        self.stepper.invalidate();
        self.failed = false;
        self.failure = None;
        // Evaluate once so the observation carries the feedforward at t = 0.
        let mut dynamics = TaskDynamics::new(&task, &self.rods, &self.profile, &self.residual_n);
        let mut qdd = vec![0.0; self.q.len()];
        dynamics
            .acceleration(0.0, &self.q, &self.qd, &mut qdd)
            .map_err(|e| ModelError::invalid("initial state", e.to_string()))?;
        self.actuation = dynamics.last;
        let (_, _) = self.write_outputs(obs, info, 0.0, &[]);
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
        self.residual_n = applied;
        // Each control period builds a fresh `TaskDynamics` whose evaluated terms (the Newton matrices' M) start
        // empty, so the first stage must evaluate rather than reuse the previous period's end acceleration.
        self.stepper.invalidate();
        let h = cfg.control_period_s / f64::from(cfg.substeps);
        let t0 = self.t;
        let mut failure: Option<StepError> = None;
        {
            let mut dynamics = TaskDynamics::new(&task, &self.rods, &self.profile, &self.residual_n);
            for s in 0..cfg.substeps {
                let t = t0 + f64::from(s) * h;
                if let Err(e) = self.stepper.step(&mut dynamics, t, h, &mut self.q, &mut self.qd) {
                    failure = Some(e);
                    break;
                }
            }
            self.actuation = dynamics.last;
        }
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
        let (reward, _) = self.write_outputs(obs, info, mean_sq, action);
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
        let r = self
            .task
            .reference_markers
            .positions(&self.rods.reference, &self.q[..n]);
        let p = self.plant_markers.positions(&self.rods.plant, &self.q[n..2 * n]);
        let b = match (&self.rods.baseline, &self.baseline_markers) {
            (Some(rod), Some(m)) => Some(m.positions(rod, &self.q[2 * n..3 * n])),
            _ => None,
        };
        (r, p, b)
    }

    /// Writes observation and info; returns (reward, error in m).
    fn write_outputs(
        &self,
        obs: &mut [f32],
        info: &mut [f32],
        action_mean_sq: f64,
        _action: &[f32],
    ) -> (f64, f64) {
        let task = &self.task;
        let cfg = &task.config;
        let lay = &task.layout;
        let n = lay.n;
        let np = lay.n_plant_tendons;
        let nr = lay.n_reference_tendons;
        let mut clipped = false;
        let mut put = |dst: &mut [f32], i: usize, v: f64, bound: f32| {
            let x = v as f32;
            let c = if x.is_finite() {
                x.clamp(-bound, bound)
            } else {
                0.0
            };
            if c != x {
                clipped = true;
            }
            dst[i] = c;
        };
        let o = &lay.obs;
        for a in 0..n {
            put(obs, o.q_plant + a, self.q[n + a], Q_BOUND);
            put(obs, o.qd_plant + a, self.qd[n + a], QD_BOUND);
            put(obs, o.q_reference + a, self.q[a], Q_BOUND);
            put(obs, o.qd_reference + a, self.qd[a], QD_BOUND);
        }
        let tmax = cfg.tension_max_n as f32;
        for i in 0..np {
            obs[o.tension_feedforward + i] = (self.actuation.feedforward.tensions[i] as f32).clamp(0.0, tmax);
        }
        for i in 0..nr {
            obs[o.tension_reference + i] = (self.actuation.reference_tensions_n[i] as f32).clamp(0.0, tmax);
        }
        obs[o.time_fraction] = ((self.t / cfg.episode_s) as f32).clamp(0.0, 1.0);
        let (r, p, b) = self.marker_positions();
        let first = task.first_marker();
        let count = task.markers_s.len();
        if let Some((mp, mr)) = o.markers {
            for (k, m) in (first..count).enumerate() {
                for c in 0..3 {
                    put(obs, mp + 3 * k + c, p[m][c], MARKER_BOUND_M);
                    put(obs, mr + 3 * k + c, r[m][c], MARKER_BOUND_M);
                }
            }
        }
        let err_xz = mean_marker_error(&p, &r, first, count, true);
        let err_3d = mean_marker_error(&p, &r, first, count, false);
        let err = if cfg.reward.error_3d { err_3d } else { err_xz };
        let reward_error = -cfg.reward.error * err;
        let reward_action = -cfg.reward.action * action_mean_sq;
        let inf = &lay.info;
        info.fill(0.0);
        info[inf.reward_error] = reward_error as f32;
        info[inf.reward_action] = reward_action as f32;
        info[inf.error_xz_mm] = (err_xz * 1e3) as f32;
        info[inf.error_3d_mm] = (err_3d * 1e3) as f32;
        if let (Some((bx, b3)), Some(b)) = (inf.baseline, b) {
            info[bx] = (mean_marker_error(&b, &r, first, count, true) * 1e3) as f32;
            info[b3] = (mean_marker_error(&b, &r, first, count, false) * 1e3) as f32;
        }
        for i in 0..np {
            info[inf.tension_plant + i] = self.actuation.plant_tensions_n[i] as f32;
        }
        info[inf.saturated] = self.actuation.feedforward.saturated as u8 as f32;
        info[inf.nonfinite] = self.failed as u8 as f32;
        info[inf.obs_clipped] = clipped as u8 as f32;
        info[inf.time_s] = self.t as f32;
        info[inf.episode_step] = self.steps as f32;
        let (e, rho, eta, g, d, oop, pre) = match &self.sample {
            Some(s) => (
                s.youngs_modulus_factor,
                s.density_factor,
                s.viscosity_factor,
                s.gravity_m_s2,
                s.delay_steps,
                s.out_of_plane_rms_m,
                s.pretension_n,
            ),
            None => (
                1.0,
                1.0,
                1.0,
                self.rods.gravity.into(),
                0,
                0.0,
                [0.0; MAX_TENDONS],
            ),
        };
        info[inf.dr_youngs_modulus_factor] = e as f32;
        info[inf.dr_density_factor] = rho as f32;
        info[inf.dr_viscosity_factor] = eta as f32;
        for c in 0..3 {
            info[inf.dr_gravity + c] = g[c] as f32;
        }
        info[inf.dr_delay_steps] = d as f32;
        info[inf.dr_out_of_plane_rms_mm] = (oop * 1e3) as f32;
        for i in 0..np {
            info[inf.dr_pretension + i] = pre[i] as f32;
        }
        if let Some(r) = &inf.render {
            super::render::write(self, r, info);
        }
        // The reward is the exact sum of its f32-reported terms' f64 values.
        (reward_error + reward_action, err)
    }
}
