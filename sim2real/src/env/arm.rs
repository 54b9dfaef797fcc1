//! Opening the arm for an environment: the bus (a real port or an emulated pty), model checks, the zero
//! calibration, the safety wrapper, the position mode, the motors' Bus Watchdog and (if permitted) torque.

use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::calib::Calibration;
use crate::safety::{SafeBus, TorquePermission};
use crate::xm430::MODEL_NUMBER_XM430_W210;

use super::config::HardwareConfig;

/// Reply timeout used on an emulated bus (ms): the emulator thread shares two loaded cores with compilers;
/// 200 ms timed out under load (a `make` over the pty during a clippy run).
pub const EMULATED_REPLY_TIMEOUT_MS: u64 = 1000;
/// Poll period while waiting for the motors to reach a pose (well inside the 500 ms host watchdog).
const SETTLE_POLL: Duration = Duration::from_millis(10);

/// The emulated bus behind an arm opened with `hardware.emulate`.
#[cfg(feature = "emulate")]
pub type Emulator = crate::emulated::EmulatedBus;
/// Without the `emulate` feature there is no emulated bus: this type has no values.
#[cfg(not(feature = "emulate"))]
#[derive(Debug)]
pub enum Emulator {}

/// An opened arm.
pub struct Arm {
    /// The motors behind the safety layer (torque off on drop).
    pub bus: SafeBus,
    /// Zeros and spools, in tendon order.
    pub calibration: Calibration,
    /// The emulator, when emulating (kept alive as long as the arm).
    pub emulator: Option<Arc<Emulator>>,
    /// Whether torque is on.
    pub torque_on: bool,
}

/// A failure while opening or driving the arm, with the cause.
pub type ArmResult<T> = Result<T, String>;

impl Arm {
    /// Opens the arm of `hw`: an emulated bus if `hw.emulate`, else `hw.port`.
    pub fn open(hw: &HardwareConfig) -> ArmResult<Self> {
        let (emulator, path, timeout_ms) = if hw.emulate {
            let emu = spawn_emulator(hw)?;
            let path = emu.path().to_path_buf();
            (
                Some(Arc::new(emu)),
                path,
                hw.reply_timeout_ms.max(EMULATED_REPLY_TIMEOUT_MS),
            )
        } else {
            let path = hw.port.clone().ok_or("hardware.port is not set")?;
            (None, path, hw.reply_timeout_ms)
        };
        let mut bus = crate::bus::MotorBus::open(&path, hw.baud).map_err(|e| e.to_string())?;
        bus.set_reply_timeout(Duration::from_millis(timeout_ms));
        for &id in &hw.ids {
            bus.expect_model(id, MODEL_NUMBER_XM430_W210)
                .map_err(|e| e.to_string())?;
        }
        bus.set_torque(&hw.ids, false).map_err(|e| e.to_string())?;
        let calibration = match &hw.calibration {
            Some(path) => {
                let c = Calibration::load(path).map_err(|e| e.to_string())?;
                if c.ids() != hw.ids {
                    return Err(format!(
                        "calibration {} is for motors {:?}, not hardware.ids {:?}",
                        path.display(),
                        c.ids(),
                        hw.ids
                    ));
                }
                c
            }
            None => {
                let zeros = bus
                    .sync_read_present_positions(&hw.ids)
                    .map_err(|e| e.to_string())?
                    .values;
                Calibration::new(&hw.ids, &zeros, &hw.spools).map_err(|e| e.to_string())?
            }
        };
        let centers: Vec<i32> = calibration.motors.iter().map(|m| m.zero_ticks).collect();
        let limits = hw.safety_limits(&centers)?;
        let permission = if hw.enable_torque {
            TorquePermission::Granted
        } else {
            TorquePermission::Denied
        };
        let mut safe = SafeBus::new(
            bus,
            &hw.ids,
            limits,
            permission,
            Some(Duration::from_millis(hw.watchdog_ms)),
        )
        .map_err(|e| e.to_string())?;
        safe.set_position_mode(hw.position_mode)
            .map_err(|e| e.to_string())?;
        if hw.motor_watchdog_ms > 0 {
            safe.arm_motor_watchdog(Duration::from_millis(hw.motor_watchdog_ms))
                .map_err(|e| e.to_string())?;
        }
        if hw.enable_torque {
            safe.enable_torque().map_err(|e| e.to_string())?;
        }
        Ok(Self {
            bus: safe,
            calibration,
            emulator,
            torque_on: hw.enable_torque,
        })
    }

    /// Turns torque off and disarms the motors' watchdog; a failed torque-off is the error.
    pub fn shutdown(self) -> Result<(), crate::safety::SafetyError> {
        self.bus.shutdown()
    }

    /// Writes `goals` and waits until every motor is within `tolerance_ticks` or `timeout` passed (then
    /// returns the last positions anyway: a slow arm is reported, not an error). Without torque it only reads.
    pub fn move_and_wait(
        &mut self,
        goals: &[i32],
        tolerance_ticks: i32,
        timeout: Duration,
    ) -> ArmResult<Vec<i32>> {
        self.bus.write_goals(goals).map_err(|e| e.to_string())?;
        let start = Instant::now();
        loop {
            let present = self.bus.read_positions().map_err(|e| e.to_string())?;
            let reached = present
                .iter()
                .zip(goals)
                .all(|(p, g)| (p - g).abs() <= tolerance_ticks);
            if reached || !self.torque_on || start.elapsed() >= timeout {
                return Ok(present);
            }
            std::thread::sleep(SETTLE_POLL);
        }
    }
}

#[cfg(feature = "emulate")]
fn spawn_emulator(hw: &HardwareConfig) -> ArmResult<Emulator> {
    Emulator::spawn(crate::emulated::EmulatorConfig::new(&hw.ids, hw.baud)).map_err(|e| e.to_string())
}

#[cfg(not(feature = "emulate"))]
fn spawn_emulator(_hw: &HardwareConfig) -> ArmResult<Emulator> {
    Err("hardware.emulate: this softrod-real was built without the `emulate` feature".into())
}

#[cfg(not(feature = "emulate"))]
impl Emulator {
    fn path(&self) -> &std::path::Path {
        match *self {}
    }
}
