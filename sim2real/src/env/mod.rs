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

use softrod_core::batch::{Outcome, SingleEnv, VecBatch};
use softrod_core::env::{AutoresetMode, EnvError, EnvNote, EnvSpec, Seeds, StepBuffers, VecEnv};
use softrod_core::task::batch::task_spec;
use softrod_core::task::metrics::tendon_lengths;
use softrod_core::task::{CompiledTask, ResetOptions, TaskInstance};

use crate::markers::TRACKED_MARKERS;
use arm::Arm;
use camera_rig::{CameraRig, Tracking};
use config::{RealArmConfig, REAL_ARM_V0};
use info::{RealInfoOffsets, TrackingStatus};

/// A motor has reached its reset pose within this many ticks (≈ 0.15 mm of tendon at r = 10 mm).
pub const RESET_TOLERANCE_TICKS: i32 = 10;
/// Longest wait for the reset pose (s): a full 8192-tick travel at the XM430's 77 rev/min takes 1.6 s.
pub const RESET_TIMEOUT: Duration = Duration::from_secs(5);

/// The real arm (or its emulation) as one environment of the batch driver.
pub struct RealArm {
    task: Arc<CompiledTask>,
    model: TaskInstance,
    arm: Arm,
    camera: Option<CameraRig>,
    config: RealArmConfig,
    real: RealInfoOffsets,
    info_slices: Vec<softrod_core::env::NamedSlice>,
    sim_info_size: usize,
    rest_lengths_m: Vec<f64>,
    tracking: Tracking,
    tracking_age_steps: u32,
    last_goals: Vec<i32>,
    last_command: Option<Instant>,
    closed: bool,
    interrupted: Arc<AtomicBool>,
    in_use: Option<Arc<AtomicBool>>,
}

/// The real arm as a batch of one environment (`softrod/RealArm-v0`).
pub struct RealArmEnv {
    batch: VecBatch<RealArm>,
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
        let arm = RealArm::open(config, in_use)?;
        let mut spec = task_spec(REAL_ARM_V0, &arm.task, 1, autoreset);
        spec.info_slices = arm.info_slices.clone();
        spec.info_size = arm.real.size;
        // The real arm is stepped by hardware, not by a rod pass.
        spec.planar = false;
        spec.config = arm.config.to_json();
        let pool = softrod_core::batch::thread_pool(1)?;
        Ok(Self {
            batch: VecBatch::from_envs(spec, vec![arm], pool)?,
        })
    }

    /// The arm (panics once the batch is closed: closing releases it).
    fn arm(&self) -> &RealArm {
        self.batch.envs().next().expect("the real-arm batch is closed")
    }

    /// The model instance (reference, plant model, feedforward).
    pub fn model(&self) -> &TaskInstance {
        &self.arm().model
    }

    /// The emulator, when emulating (fault injection in tests).
    pub fn emulator(&self) -> Option<&Arc<arm::Emulator>> {
        self.arm().arm.emulator.as_ref()
    }

    /// The latest tracking result (model frame).
    pub fn tracking(&self) -> &Tracking {
        &self.arm().tracking
    }

    /// The camera, if any (panics once the batch is closed).
    pub fn camera_mut(&mut self) -> Option<&mut CameraRig> {
        let arm = self
            .batch
            .envs_mut()
            .next()
            .expect("the real-arm batch is closed");
        arm.camera.as_mut()
    }
}

impl VecEnv for RealArmEnv {
    fn spec(&self) -> &EnvSpec {
        self.batch.spec()
    }

    fn reset(
        &mut self,
        seeds: &Seeds,
        options: Option<&serde_json::Value>,
        out: &mut StepBuffers,
    ) -> Result<(), EnvError> {
        self.batch.reset(seeds, options, out)
    }

    fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError> {
        self.batch.step(actions, out)
    }

    fn close(&mut self) {
        self.batch.close();
    }

    fn notes(&self) -> &[EnvNote] {
        self.batch.notes()
    }
}

impl RealArm {
    /// Opens the arm and the camera of `config` and builds the model.
    fn open(config: RealArmConfig, in_use: Option<Arc<AtomicBool>>) -> Result<Self, EnvError> {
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
        let status = if camera.is_some() {
            TrackingStatus::Empty
        } else {
            TrackingStatus::NoCamera
        };
        Ok(Self {
            sim_info_size: lay.info_size,
            info_slices,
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
            closed: false,
            interrupted,
            in_use,
        })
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

    /// Waits out the control period since the last command (real time only); returns the overrun (s).
    fn wait_period(&self) -> f64 {
        if !self.config.hardware.realtime {
            return 0.0;
        }
        let period = Duration::from_secs_f64(self.task.config.control_period_s);
        let now = Instant::now();
        let due = self.last_command.map_or(now, |t| t + period);
        if due > now {
            std::thread::sleep(due - now);
            0.0
        } else {
            (now - due).as_secs_f64()
        }
    }

    /// Turns torque off and releases the arm (once).
    fn release(&mut self) {
        if !self.closed {
            if let Err(e) = self.torque_off() {
                // Dropping cannot return it; the server's log is where the operator looks.
                eprintln!("softrod-real: error: closing {REAL_ARM_V0}: {e}");
            }
            self.closed = true;
            if let Some(f) = self.in_use.take() {
                f.store(false, Ordering::SeqCst);
            }
        }
    }
}

impl SingleEnv for RealArm {
    type Options = ResetOptions;

    /// Every failure of the arm (a motor, a limit, the watchdog) ends the batch: no retry drives hardware.
    const AUTORESET_FAILURE_IS_FATAL: bool = true;

    fn parse_options(&self, options: &serde_json::Value) -> Result<ResetOptions, EnvError> {
        self.model.parse_options(options)
    }

    /// Resets the model, turns torque on (if permitted) and moves the arm to the model's start pose.
    fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&ResetOptions>,
        obs: &mut [f32],
        info: &mut [f32],
    ) -> Result<(), EnvError> {
        self.check_interrupt()?;
        let sim = self.sim_info_size;
        self.model
            .reset(seed, options, obs, &mut info[..sim])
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
        self.sense(&dl, info, 0.0, true)
    }

    /// Steps the model, writes its goals (unless it exploded), waits out the period and senses.
    fn step(&mut self, action: &[f32], obs: &mut [f32], info: &mut [f32]) -> Result<Outcome, EnvError> {
        self.check_interrupt()?;
        let sim = self.sim_info_size;
        let result = self.model.step(action, obs, &mut info[..sim]);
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
        let overrun_s = self.wait_period();
        self.last_command = Some(Instant::now());
        self.sense(&dl, info, overrun_s, false)?;
        if result.terminated || result.truncated {
            // Between episodes nothing commands the arm: torque off, so the watchdog has nothing to catch.
            self.torque_off()?;
        }
        Ok(Outcome {
            reward: result.reward,
            terminated: result.terminated,
            truncated: result.truncated,
            failure: self.model.failure().map(str::to_string),
        })
    }
}

impl Drop for RealArm {
    fn drop(&mut self) {
        self.release();
    }
}
