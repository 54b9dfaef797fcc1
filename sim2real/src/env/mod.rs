//! `softrod/RealArm-v0`: the real arm behind the same [`VecEnv`] API as the simulated task, with the same
//! observation and action spaces (a policy trained in simulation is deployed unchanged).
//!
//! Position control as in the thesis (§IV-A: "the required tendon lengths are computed at each timestep using
//! the GVS model"): the env keeps a [`TaskInstance`] of the simulated task as its model. Each step steps the
//! model one control period (feedforward + the policy's residual), takes the model plant's tendon
//! **quadrature** lengths (`metrics::tendon_lengths`, the lengths whose gradient is the model's B), converts
//! the change from the straight rod into goal ticks through the zero calibration, checks the safety limits,
//! sync-writes the goals, waits out the control period, sync-reads positions and currents, and tracks a camera
//! frame. The observation is the model's, as in simulation; the info array is the simulated task's followed
//! by the real-only fields of [`info::RealInfoOffsets`] (encoder lengths, tracked markers and their `seen`
//! mask, tracking status).
//!
//! Torque (only if permitted) goes on at reset and off at the end of an episode, on a fault, on close and on
//! drop. A motor that stops answering, a hardware error, a limit or a watchdog trip ends the batch with an
//! error (make a new one).

pub mod arm;
pub mod camera_rig;
pub mod ceiling;
pub mod config;
pub mod factory;
pub mod info;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use softrod_core::env::{AutoresetMode, BoxSpace, EnvError, EnvSpec, Seeds, StepBuffers, VecEnv};
use softrod_core::task::metrics::tendon_lengths;
use softrod_core::task::{CompiledTask, TaskInstance};

use crate::markers::TRACKED_MARKERS;
use arm::Arm;
use camera_rig::{CameraRig, Tracking};
use config::{RealArmConfig, REAL_ARM_V0};
use info::{RealInfoOffsets, TrackingStatus};

/// A motor has reached its reset pose within this many ticks (≈ 0.15 mm of tendon at r = 10 mm).
pub const RESET_TOLERANCE_TICKS: i32 = 10;
/// Longest wait for the reset pose (s): a full 8192-tick travel at the XM430's 77 rev/min takes 1.6 s.
pub const RESET_TIMEOUT: Duration = Duration::from_secs(5);

/// The real arm (or its emulation) as a batch of one environment.
pub struct RealArmEnv {
    spec: EnvSpec,
    task: Arc<CompiledTask>,
    model: TaskInstance,
    arm: Arm,
    camera: Option<CameraRig>,
    config: RealArmConfig,
    real: RealInfoOffsets,
    sim_info_size: usize,
    rest_lengths_m: Vec<f64>,
    tracking: Tracking,
    tracking_age_steps: u32,
    last_goals: Vec<i32>,
    last_command: Option<Instant>,
    needs_reset: bool,
    closed: bool,
    interrupted: Arc<AtomicBool>,
    in_use: Option<Arc<AtomicBool>>,
}

fn backend(e: impl std::fmt::Display) -> EnvError {
    EnvError::Backend(e.to_string())
}

impl RealArmEnv {
    /// Opens the arm and the camera of `config` and builds the model. `in_use` (if given) is set while the
    /// env lives, so a factory can refuse a second batch on the same arm.
    pub fn open(
        config: RealArmConfig,
        autoreset: AutoresetMode,
        in_use: Option<Arc<AtomicBool>>,
    ) -> Result<Self, EnvError> {
        let task = Arc::new(
            CompiledTask::new(config.task.clone()).map_err(|e| EnvError::InvalidConfig(e.to_string()))?,
        );
        let np = task.layout.n_plant_tendons;
        if config.hardware.ids.len() != np {
            return Err(EnvError::InvalidConfig(format!(
                "hardware.ids: {} motors for the task's {np} plant tendons",
                config.hardware.ids.len()
            )));
        }
        if task.layout.n_markers != TRACKED_MARKERS {
            return Err(EnvError::InvalidConfig(format!(
                "the task compares {} markers; the camera tracks {TRACKED_MARKERS}",
                task.layout.n_markers
            )));
        }
        let interrupted = crate::safety::interrupt_flag().map_err(backend)?;
        let model = TaskInstance::new(task.clone(), 0).map_err(|e| EnvError::InvalidConfig(e.to_string()))?;
        let arm = Arm::open(&config.hardware).map_err(backend)?;
        let camera = CameraRig::open(
            &config.hardware.camera,
            &task,
            arm.emulator.as_ref(),
            &arm.calibration,
        )
        .map_err(backend)?;
        let lay = &task.layout;
        let mut info_slices = lay.info_slices.clone();
        let real = RealInfoOffsets::append(&mut info_slices, lay.info_size, np, TRACKED_MARKERS);
        let plant = &task.nominal.plant;
        let rest_lengths_m = tendon_lengths(plant, &vec![0.0; plant.dof()]).0;
        let spec = EnvSpec {
            task_id: REAL_ARM_V0.into(),
            num_envs: 1,
            observation_space: lay.observation.clone(),
            observation_slices: lay.observation_slices.clone(),
            action_space: BoxSpace::new_f32(vec![-1.0; np], vec![1.0; np]),
            action_names: task
                .plant_tendons
                .iter()
                .map(|t| format!("residual_{}", t.name))
                .collect(),
            info_slices,
            info_size: real.size,
            max_episode_steps: task.config.episode_steps(),
            control_period_s: task.config.control_period_s,
            autoreset_mode: autoreset,
            // The real arm is stepped by hardware, not by a rod pass.
            planar: false,
            config: config.to_json(),
        };
        let status = if camera.is_some() {
            TrackingStatus::Empty
        } else {
            TrackingStatus::NoCamera
        };
        Ok(Self {
            spec,
            sim_info_size: lay.info_size,
            task,
            model,
            arm,
            camera,
            config,
            real,
            rest_lengths_m,
            tracking: Tracking::unseen(status),
            tracking_age_steps: 0,
            last_goals: vec![0; np],
            last_command: None,
            needs_reset: true,
            closed: false,
            interrupted,
            in_use,
        })
    }

    /// The model instance (reference, plant model, feedforward).
    pub fn model(&self) -> &TaskInstance {
        &self.model
    }

    /// The camera, if any.
    pub fn camera_mut(&mut self) -> Option<&mut CameraRig> {
        self.camera.as_mut()
    }

    /// The emulator, when emulating (fault injection in tests).
    pub fn emulator(&self) -> Option<&Arc<arm::Emulator>> {
        self.arm.emulator.as_ref()
    }

    /// The latest tracking result (model frame).
    pub fn tracking(&self) -> &Tracking {
        &self.tracking
    }

    fn check(&self, out: &StepBuffers) -> Result<(), EnvError> {
        if self.closed {
            return Err(EnvError::Closed);
        }
        let want = StepBuffers::for_spec(&self.spec);
        if out.obs.len() != want.obs.len() || out.info.len() != want.info.len() || out.rewards.len() != 1 {
            return Err(EnvError::InvalidRequest(
                "output buffers do not match the spec".into(),
            ));
        }
        Ok(())
    }

    /// The goal ticks of the model plant's current configuration.
    fn model_goals(&self) -> Result<(Vec<f64>, Vec<i32>), EnvError> {
        let n = self.task.layout.n;
        let q_plant = &self.model.q()[n..2 * n];
        let dl: Vec<f64> = tendon_lengths(&self.model.rods().plant, q_plant)
            .0
            .iter()
            .zip(&self.rest_lengths_m)
            .map(|(l, l0)| l - l0)
            .collect();
        let goals = self.arm.calibration.goal_ticks(&dl).map_err(backend)?;
        Ok((dl, goals))
    }

    /// Turns torque off after a failure and returns the error; a torque-off that failed too is part of it.
    fn fail(&mut self, e: impl std::fmt::Display) -> EnvError {
        match self.torque_off() {
            Ok(()) => backend(e),
            Err(off) => backend(format!("{e}; {off}")),
        }
    }

    /// Turns torque off (between episodes, after a failure, on close).
    fn torque_off(&mut self) -> Result<(), EnvError> {
        self.arm.torque_on = false;
        self.arm.bus.disable_torque().map_err(backend)
    }

    fn check_interrupt(&mut self) -> Result<(), EnvError> {
        if self.interrupted.load(Ordering::SeqCst) {
            let e = self.arm.bus.interrupt();
            self.arm.torque_on = false;
            return Err(backend(e));
        }
        Ok(())
    }

    /// Reads encoders and currents, tracks a frame if due, and writes the real info fields.
    fn sense(
        &mut self,
        dl_goal: &[f64],
        info: &mut [f32],
        overrun_s: f64,
        force_frame: bool,
    ) -> Result<(), EnvError> {
        let present = self.arm.bus.read_positions().map_err(|e| self.fail(e))?;
        let currents = self.arm.bus.read_currents().map_err(|e| self.fail(e))?;
        let every = self.config.hardware.camera.every_steps;
        if let Some(cam) = self.camera.as_mut() {
            if force_frame || self.tracking_age_steps + 1 >= every {
                let (t, _cause) = cam.track();
                self.tracking = t;
                self.tracking_age_steps = 0;
            } else {
                self.tracking_age_steps += 1;
            }
        }
        let r = self.real;
        let dl_enc = self.arm.calibration.length_changes_m(&present);
        for i in 0..dl_goal.len() {
            info[r.length_goal_m + i] = dl_goal[i] as f32;
            info[r.length_encoder_m + i] = dl_enc[i] as f32;
            info[r.goal_ticks + i] = self.last_goals[i] as f32;
            info[r.current_a + i] = crate::xm430::current_raw_to_a(currents[i]) as f32;
        }
        let (_, plant, _) = self.model.marker_positions();
        let first = self.task.first_marker();
        let (mut err_sum, mut seen) = (0.0, 0usize);
        for k in 0..TRACKED_MARKERS {
            let p = self.tracking.positions_m[k];
            let s = self.tracking.seen[k];
            for c in 0..3 {
                info[r.markers_tracked + 3 * k + c] = if s { p[c] as f32 } else { 0.0 };
            }
            info[r.markers_seen + k] = if s { 1.0 } else { 0.0 };
            if s {
                err_sum += (p - plant[first + k]).norm();
                seen += 1;
            }
        }
        info[r.tracking_status] = self.tracking.status as u8 as f32;
        info[r.tracking_age_steps] = self.tracking_age_steps as f32;
        info[r.tracking_error_mm] = if seen > 0 {
            (err_sum / seen as f64 * 1e3) as f32
        } else {
            0.0
        };
        info[r.overrun_s] = overrun_s as f32;
        Ok(())
    }

    fn reset_one(
        &mut self,
        seed: Option<u64>,
        options: Option<&serde_json::Value>,
        out: &mut StepBuffers,
    ) -> Result<(), EnvError> {
        self.check_interrupt()?;
        let sim = self.sim_info_size;
        self.model
            .reset(seed, options, &mut out.obs, &mut out.info[..sim])
            .map_err(|e| EnvError::InvalidRequest(e.to_string()))?;
        if self.config.hardware.enable_torque && !self.arm.torque_on {
            self.arm.bus.enable_torque().map_err(|e| self.fail(e))?;
            self.arm.torque_on = true;
        }
        let (dl, goals) = self.model_goals().map_err(|e| self.fail(e))?;
        self.last_goals = goals.clone();
        self.arm
            .move_and_wait(&goals, RESET_TOLERANCE_TICKS, RESET_TIMEOUT)
            .map_err(|e| self.fail(e))?;
        self.last_command = Some(Instant::now());
        let mut info = std::mem::take(&mut out.info);
        let r = self.sense(&dl, &mut info, 0.0, true);
        out.info = info;
        r?;
        out.rewards.fill(0.0);
        out.terminated.fill(0);
        out.truncated.fill(0);
        out.has_final.fill(0);
        self.needs_reset = false;
        Ok(())
    }
}

impl VecEnv for RealArmEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(
        &mut self,
        seeds: &Seeds,
        options: Option<&serde_json::Value>,
        out: &mut StepBuffers,
    ) -> Result<(), EnvError> {
        self.check(out)?;
        let seed = match seeds {
            Seeds::None => None,
            Seeds::Base(b) => Some(*b),
            Seeds::PerEnv(v) if v.len() == 1 => Some(v[0]),
            Seeds::PerEnv(v) => {
                return Err(EnvError::InvalidRequest(format!(
                    "{} seeds for 1 environment",
                    v.len()
                )))
            }
        };
        let opts = match options {
            Some(serde_json::Value::Array(a)) if a.len() == 1 => Some(&a[0]),
            Some(serde_json::Value::Array(a)) => {
                return Err(EnvError::InvalidRequest(format!(
                    "{} option objects for 1 environment",
                    a.len()
                )))
            }
            other => other,
        };
        self.reset_one(seed, opts, out)
    }

    fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError> {
        self.check(out)?;
        let np = self.spec.action_space.size();
        if actions.len() != np {
            return Err(EnvError::InvalidRequest(format!(
                "{} action values for 1 environment × {np} actions",
                actions.len()
            )));
        }
        if let Some(k) = actions.iter().position(|v| !v.is_finite()) {
            return Err(EnvError::InvalidRequest(format!(
                "non-finite action {} (entry {k})",
                actions[k]
            )));
        }
        if self.needs_reset {
            // Next-step autoreset: this step resets, ignores the action, reward 0, no flags.
            return self.reset_one(None, None, out);
        }
        self.check_interrupt()?;
        let sim = self.sim_info_size;
        let result = self.model.step(actions, &mut out.obs, &mut out.info[..sim]);
        let (dl, goals) = if self.model.failure().is_some() {
            // The model exploded: its goals mean nothing. Nothing is written, torque goes off, the episode
            // ends truncated (as in simulation) and the arm stays where it was.
            self.torque_off()?;
            let dl = self.arm.calibration.length_changes_m(&self.last_goals);
            (dl, self.last_goals.clone())
        } else {
            let (dl, goals) = self.model_goals().map_err(|e| self.fail(e))?;
            self.arm.bus.write_goals(&goals).map_err(|e| self.fail(e))?;
            (dl, goals)
        };
        self.last_goals = goals;
        let period = Duration::from_secs_f64(self.task.config.control_period_s);
        let now = Instant::now();
        let due = self.last_command.map_or(now, |t| t + period);
        let overrun_s = if self.config.hardware.realtime {
            if due > now {
                std::thread::sleep(due - now);
                0.0
            } else {
                (now - due).as_secs_f64()
            }
        } else {
            0.0
        };
        self.last_command = Some(Instant::now());
        let mut info = std::mem::take(&mut out.info);
        let sensed = self.sense(&dl, &mut info, overrun_s, false);
        out.info = info;
        sensed?;
        out.rewards[0] = result.reward;
        out.terminated[0] = u8::from(result.terminated);
        out.truncated[0] = u8::from(result.truncated);
        out.has_final[0] = 0;
        if result.terminated || result.truncated {
            // Between episodes nothing commands the arm: torque off, so the watchdog has nothing to catch.
            self.torque_off()?;
            match self.spec.autoreset_mode {
                AutoresetMode::NextStep => self.needs_reset = true,
                AutoresetMode::SameStep => {
                    out.final_obs.copy_from_slice(&out.obs);
                    out.final_info.copy_from_slice(&out.info);
                    let (rw, te, tr) = (out.rewards[0], out.terminated[0], out.truncated[0]);
                    self.reset_one(None, None, out)?;
                    out.rewards[0] = rw;
                    out.terminated[0] = te;
                    out.truncated[0] = tr;
                    out.has_final[0] = 1;
                }
            }
        }
        Ok(())
    }

    fn close(&mut self) {
        if !self.closed {
            if let Err(e) = self.torque_off() {
                // close() cannot return it; the server's log is where the operator looks.
                eprintln!("softrod-real: error: closing {REAL_ARM_V0}: {e}");
            }
            self.closed = true;
            if let Some(f) = self.in_use.take() {
                f.store(false, Ordering::SeqCst);
            }
        }
    }
}

impl Drop for RealArmEnv {
    fn drop(&mut self) {
        self.close();
    }
}
