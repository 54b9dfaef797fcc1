//! Safety: every command to the arm goes through [`SafeBus`], which
//! - refuses goals outside the travel limits and trips on currents above the tension limit;
//! - sets the motors' position mode itself (current-based by default: the motor caps its own current) and
//!   writes the trapezoidal motion profile and the current cap before torque goes on;
//! - never enables torque without [`TorquePermission::Granted`] (the CLI's `--enable-torque`);
//! - runs a watchdog thread: if no command arrives within the timeout while torque is on, torque goes off;
//! - turns torque off on a bus fault, on a motor's hardware-error (alert) bit, on Ctrl-C (see
//!   [`interrupt_flag`]), on [`SafeBus::shutdown`] and on drop;
//! - reports a torque-off that failed as [`SafetyError::TorqueOffFailed`], never as a success.
//!
//! The raw bus is not reachable through a `SafeBus`: only the registers above are written, each checked.
//! Once tripped, a `SafeBus` refuses every command; make a new one after fixing the cause.

mod limits;

pub use limits::{
    LimitViolation, MotionProfile, PositionMode, SafetyLimits, TravelLimit, DEFAULT_MAX_ACCELERATION_RPM2,
    DEFAULT_MAX_CURRENT_A, DEFAULT_MAX_SPEED_RPM,
};

use crate::bus::{BusError, MotorBus};
use crate::xm430::registers as reg;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Whether torque may be enabled at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TorquePermission {
    /// Torque stays off (the default: dry runs, reading positions).
    Denied,
    /// The operator asked for torque (`--enable-torque`).
    Granted,
}

/// Why a [`SafeBus`] stopped the arm.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Trip {
    /// No command within the watchdog timeout.
    #[error("watchdog: no command for {timeout_ms} ms while torque was on")]
    Watchdog {
        /// The timeout, ms.
        timeout_ms: u64,
    },
    /// A motor reported a hardware error.
    #[error("motor {motor} hardware error {status:#04x} ({})", crate::xm430::hardware_error::describe(*status).join(", "))]
    HardwareError {
        /// The motor.
        motor: u8,
        /// Hardware Error Status.
        status: u8,
    },
    /// A reading broke a limit.
    #[error("{0}")]
    Limit(LimitViolation),
    /// The bus failed mid-operation.
    #[error("bus fault ({0})")]
    BusFault(String),
    /// The operator pressed Ctrl-C.
    #[error("interrupted (Ctrl-C)")]
    Interrupted,
}

/// An error of a safety-checked operation.
#[derive(Debug, thiserror::Error)]
pub enum SafetyError {
    /// Torque was requested without permission.
    #[error("refusing to enable torque: torque is never enabled without --enable-torque")]
    TorqueNotPermitted,
    /// A command broke a limit and was not sent.
    #[error("refused: {0}")]
    Refused(LimitViolation),
    /// The arm was stopped and torque is off; nothing more is sent.
    #[error("stopped: {0}; torque turned off")]
    Tripped(Trip),
    /// Torque could not be turned off (e.g. the port is unplugged): the motors may still hold torque.
    #[error("{}turning torque off FAILED ({error}); the motors may still hold torque (a lost bus leaves them holding their position once their Bus Watchdog fires): cut motor power", .after.as_ref().map(|t| format!("stopped: {t}; ")).unwrap_or_default())]
    TorqueOffFailed {
        /// What the torque-off was answering, if it was a trip.
        after: Option<Trip>,
        /// Why it failed.
        error: String,
    },
    /// The configuration is unusable.
    #[error("invalid safety configuration: {0}")]
    Config(String),
    /// The bus failed (torque was turned off where the bus still allowed it).
    #[error(transparent)]
    Bus(#[from] BusError),
}

/// Watchdog poll period: the watchdog fires at most this late after its timeout.
const WATCHDOG_POLL: Duration = Duration::from_millis(5);

#[derive(Debug)]
struct State {
    last_command: Instant,
    torque_on: bool,
    trip: Option<Trip>,
    /// Set when a torque-off (of a trip or the watchdog) failed.
    torque_off_error: Option<String>,
}

/// A motor bus behind limits, a watchdog and torque-off-on-everything.
#[derive(Debug)]
pub struct SafeBus {
    bus: Arc<Mutex<MotorBus>>,
    ids: Vec<u8>,
    limits: SafetyLimits,
    permission: TorquePermission,
    mode: Option<PositionMode>,
    state: Arc<Mutex<State>>,
    stop: Arc<AtomicBool>,
    watchdog: Option<JoinHandle<()>>,
    motor_watchdog_armed: bool,
    shut_down: bool,
}

impl SafeBus {
    /// Wraps `bus` for the motors `ids`: turns their torque off and clears their Bus Watchdog (a fired one
    /// left by a host that died would refuse every goal). `watchdog_timeout`: the longest gap allowed between
    /// commands while torque is on (`None` disables the host watchdog).
    pub fn new(
        mut bus: MotorBus,
        ids: &[u8],
        limits: SafetyLimits,
        permission: TorquePermission,
        watchdog_timeout: Option<Duration>,
    ) -> Result<Self, SafetyError> {
        limits.validate().map_err(SafetyError::Config)?;
        if ids.is_empty() {
            return Err(SafetyError::Config("no motor ids".into()));
        }
        for &id in ids {
            if !limits.travel.iter().any(|t| t.id == id) {
                return Err(SafetyError::Config(format!("motor {id} has no travel limit")));
            }
        }
        if watchdog_timeout.is_some_and(|t| t.is_zero()) {
            return Err(SafetyError::Config("watchdog timeout must be positive".into()));
        }
        bus.set_torque(ids, false)
            .map_err(|e| SafetyError::TorqueOffFailed {
                after: None,
                error: e.to_string(),
            })?;
        for &id in ids {
            bus.set_bus_watchdog(id, 0)?;
        }
        let bus = Arc::new(Mutex::new(bus));
        let state = Arc::new(Mutex::new(State {
            last_command: Instant::now(),
            torque_on: false,
            trip: None,
            torque_off_error: None,
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let watchdog = match watchdog_timeout {
            Some(timeout) => {
                let (bus, state, stop, ids) = (
                    Arc::clone(&bus),
                    Arc::clone(&state),
                    Arc::clone(&stop),
                    ids.to_vec(),
                );
                Some(
                    std::thread::Builder::new()
                        .name("softrod-watchdog".into())
                        .spawn(move || watchdog_loop(&bus, &state, &stop, &ids, timeout))
                        .map_err(|e| SafetyError::Config(format!("cannot start the watchdog thread: {e}")))?,
                )
            }
            None => None,
        };
        Ok(Self {
            bus,
            ids: ids.to_vec(),
            limits,
            permission,
            mode: None,
            state,
            stop,
            watchdog,
            motor_watchdog_armed: false,
            shut_down: false,
        })
    }

    /// The motor ids, in command order.
    pub fn ids(&self) -> &[u8] {
        &self.ids
    }

    /// The limits.
    pub fn limits(&self) -> &SafetyLimits {
        &self.limits
    }

    /// Why the arm was stopped, if it was.
    pub fn trip(&self) -> Option<Trip> {
        lock(&self.state).trip.clone()
    }

    /// Sets every motor's Operating Mode to `mode` and its Current Limit (EEPROM) to the current cap.
    /// Torque must be off (the motors refuse EEPROM writes otherwise). Only position modes exist here.
    pub fn set_position_mode(&mut self, mode: PositionMode) -> Result<(), SafetyError> {
        if lock(&self.state).torque_on {
            return Err(SafetyError::Config(
                "turn torque off before changing the position mode".into(),
            ));
        }
        let cap = self.limits.current_limit_raw();
        self.command(|bus, ids| {
            ids.iter().try_for_each(|&id| {
                bus.set_operating_mode(id, mode.operating_mode())?;
                bus.set_current_limit(id, cap)
            })
        })?;
        self.mode = Some(mode);
        Ok(())
    }

    /// Enables torque on all motors (only with [`TorquePermission::Granted`], after
    /// [`SafeBus::set_position_mode`]). First, with torque still off, every motor gets the motion profile
    /// (Profile Acceleration 108, Profile Velocity 112), in current-based mode the current cap as Goal
    /// Current (102), and its present position as Goal Position, so torque holds the arm where it is.
    pub fn enable_torque(&mut self) -> Result<(), SafetyError> {
        if self.permission != TorquePermission::Granted {
            return Err(SafetyError::TorqueNotPermitted);
        }
        let Some(mode) = self.mode else {
            return Err(SafetyError::Config(
                "set a position mode before enabling torque".into(),
            ));
        };
        let profile = self.limits.profile;
        let cap = self.limits.current_limit_raw();
        let present = self.command(|bus, ids| {
            for &id in ids {
                bus.write_register(id, reg::PROFILE_ACCELERATION, profile.acceleration_raw)?;
                bus.write_register(id, reg::PROFILE_VELOCITY, profile.velocity_raw)?;
                if mode == PositionMode::CurrentBased {
                    bus.write_register(id, reg::GOAL_CURRENT, u32::from(cap))?;
                }
            }
            bus.sync_read_present_positions(ids)
        })?;
        self.check_alerts(&present.alerting)?;
        let hold: Vec<(u8, i32)> = self.ids.iter().copied().zip(present.values).collect();
        self.limits.check_goals(&hold).map_err(SafetyError::Refused)?;
        self.command(|bus, _| {
            hold.iter()
                .try_for_each(|&(id, ticks)| bus.write_register(id, reg::GOAL_POSITION, ticks as u32))
        })?;
        self.command(|bus, ids| bus.set_torque(ids, true))?;
        lock(&self.state).torque_on = true;
        Ok(())
    }

    /// Disables torque on all motors (always allowed, also after a trip); a failure is
    /// [`SafetyError::TorqueOffFailed`].
    pub fn disable_torque(&mut self) -> Result<(), SafetyError> {
        lock(&self.state).torque_on = false;
        lock(&self.bus)
            .set_torque(&self.ids, false)
            .map_err(|e| SafetyError::TorqueOffFailed {
                after: None,
                error: e.to_string(),
            })
    }

    /// Arms the motors' own Bus Watchdog (register 98): if the bus stays silent for `timeout` (rounded up to
    /// 20 ms, 20..=2540 ms) while torque is on, each motor stops where it is and keeps holding that position
    /// (torque stays on, current capped by Goal Current in current-based mode) and refuses new goals, even if
    /// this host died. Cleared again by [`SafeBus::shutdown`], by drop and by the next [`SafeBus::new`].
    pub fn arm_motor_watchdog(&mut self, timeout: Duration) -> Result<(), SafetyError> {
        let unit_ms = (crate::xm430::BUS_WATCHDOG_UNIT_S * 1000.0) as u128;
        let raw = timeout.as_millis().div_ceil(unit_ms);
        if !(1..=127).contains(&raw) {
            return Err(SafetyError::Config(format!(
                "motor watchdog {} ms is outside 20..=2540 ms",
                timeout.as_millis()
            )));
        }
        self.motor_watchdog_armed = true;
        self.command(|bus, ids| ids.iter().try_for_each(|&id| bus.set_bus_watchdog(id, raw as u8)))
    }

    /// Checks the goals (one per id, in [`SafeBus::ids`] order) against the travel limits and sync-writes them.
    pub fn write_goals(&mut self, goal_ticks: &[i32]) -> Result<(), SafetyError> {
        if goal_ticks.len() != self.ids.len() {
            return Err(SafetyError::Config(format!(
                "{} goals for {} motors",
                goal_ticks.len(),
                self.ids.len()
            )));
        }
        let goals: Vec<(u8, i32)> = self.ids.iter().copied().zip(goal_ticks.iter().copied()).collect();
        self.limits.check_goals(&goals).map_err(SafetyError::Refused)?;
        self.command(|bus, _| bus.sync_write_goal_positions(&goals))
    }

    /// Present positions (ticks, in id order); trips on a hardware-error bit.
    pub fn read_positions(&mut self) -> Result<Vec<i32>, SafetyError> {
        let reading = self.command(|bus, ids| bus.sync_read_present_positions(ids))?;
        self.check_alerts(&reading.alerting)?;
        Ok(reading.values)
    }

    /// Present currents (raw 2.69 mA counts, in id order); trips on a hardware-error bit or the current limit.
    pub fn read_currents(&mut self) -> Result<Vec<i16>, SafetyError> {
        let reading = self.command(|bus, ids| bus.sync_read_present_currents(ids))?;
        self.check_alerts(&reading.alerting)?;
        let pairs: Vec<(u8, i16)> = self
            .ids
            .iter()
            .copied()
            .zip(reading.values.iter().copied())
            .collect();
        if let Err(v) = self.limits.check_currents(&pairs) {
            return Err(self.trip_now(Trip::Limit(v)));
        }
        Ok(reading.values)
    }

    /// Stops the arm because the operator interrupted (call when [`interrupt_flag`] is set).
    pub fn interrupt(&mut self) -> SafetyError {
        self.trip_now(Trip::Interrupted)
    }

    /// Stops the watchdog, turns torque off and disarms the motors' Bus Watchdog. Unlike drop, it reports a
    /// failed torque-off as an error, so a command can exit non-zero.
    pub fn shutdown(mut self) -> Result<(), SafetyError> {
        self.release()
    }

    fn release(&mut self) -> Result<(), SafetyError> {
        self.shut_down = true;
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.watchdog.take() {
            let _ = t.join();
        }
        lock(&self.state).torque_on = false;
        let mut bus = lock(&self.bus);
        let off = bus.set_torque(&self.ids, false);
        if self.motor_watchdog_armed && off.is_ok() {
            // Disarm (also clears a fired watchdog) so the next program's goal writes are accepted.
            for &id in &self.ids {
                let _ = bus.set_bus_watchdog(id, 0);
            }
        }
        off.map_err(|e| SafetyError::TorqueOffFailed {
            after: lock(&self.state).trip.clone(),
            error: e.to_string(),
        })
    }

    /// One command: refused after a trip; a bus failure trips (torque off); a success feeds the watchdog.
    fn command<T>(
        &mut self,
        f: impl FnOnce(&mut MotorBus, &[u8]) -> Result<T, BusError>,
    ) -> Result<T, SafetyError> {
        {
            let st = lock(&self.state);
            if let Some(trip) = &st.trip {
                return Err(match &st.torque_off_error {
                    Some(error) => SafetyError::TorqueOffFailed {
                        after: Some(trip.clone()),
                        error: error.clone(),
                    },
                    None => SafetyError::Tripped(trip.clone()),
                });
            }
        }
        let result = f(&mut lock(&self.bus), &self.ids);
        match result {
            Ok(v) => {
                lock(&self.state).last_command = Instant::now();
                Ok(v)
            }
            Err(BusError::HardwareError { motor, status }) => {
                Err(self.trip_now(Trip::HardwareError { motor, status }))
            }
            // Refused by the client's own checks: nothing was sent.
            Err(e @ (BusError::InvalidArgument(_) | BusError::Sequence { .. })) => Err(SafetyError::Bus(e)),
            Err(e) => match self.trip_now(Trip::BusFault(e.to_string())) {
                SafetyError::Tripped(_) => Err(SafetyError::Bus(e)),
                failed => Err(failed),
            },
        }
    }

    fn check_alerts(&mut self, alerting: &[u8]) -> Result<(), SafetyError> {
        let Some(&motor) = alerting.first() else {
            return Ok(());
        };
        let status = lock(&self.bus)
            .read_register(motor, reg::HARDWARE_ERROR_STATUS)
            .unwrap_or(0xFF) as u8;
        Err(self.trip_now(Trip::HardwareError { motor, status }))
    }

    /// Records the trip (the first one wins), turns torque off, returns the error to report:
    /// [`SafetyError::Tripped`], or [`SafetyError::TorqueOffFailed`] if torque could not be turned off.
    fn trip_now(&mut self, trip: Trip) -> SafetyError {
        let trip = {
            let mut st = lock(&self.state);
            st.torque_on = false;
            st.trip.get_or_insert(trip).clone()
        };
        match lock(&self.bus).set_torque(&self.ids, false) {
            Ok(()) => SafetyError::Tripped(trip),
            Err(e) => {
                lock(&self.state).torque_off_error = Some(e.to_string());
                SafetyError::TorqueOffFailed {
                    after: Some(trip),
                    error: e.to_string(),
                }
            }
        }
    }
}

impl Drop for SafeBus {
    fn drop(&mut self) {
        if !self.shut_down {
            if let Err(e) = self.release() {
                // Drop cannot return the error; commands call `shutdown` to exit non-zero instead.
                eprintln!("softrod-real: error: on exit, {e}");
            }
        }
    }
}

fn watchdog_loop(
    bus: &Mutex<MotorBus>,
    state: &Mutex<State>,
    stop: &AtomicBool,
    ids: &[u8],
    timeout: Duration,
) {
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(WATCHDOG_POLL.min(timeout / 4).max(Duration::from_millis(1)));
        let expired = {
            let st = lock(state);
            st.torque_on && st.trip.is_none() && st.last_command.elapsed() > timeout
        };
        if expired {
            let timeout_ms = timeout.as_millis() as u64;
            {
                let mut st = lock(state);
                st.torque_on = false;
                st.trip.get_or_insert(Trip::Watchdog { timeout_ms });
            }
            if let Err(e) = lock(bus).set_torque(ids, false) {
                // Reported by the next command (and by shutdown) as TorqueOffFailed.
                lock(state).torque_off_error = Some(e.to_string());
            }
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A poisoned lock means a panic elsewhere; the data is still the best we have for turning torque off.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// A flag that turns true on Ctrl-C, SIGTERM or SIGHUP, installed once per process; loops check it and call
/// [`SafeBus::interrupt`]. Returns an error if another handler was installed already.
pub fn interrupt_flag() -> Result<Arc<AtomicBool>, String> {
    static FLAG: OnceLock<Result<Arc<AtomicBool>, String>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = Arc::clone(&flag);
        ctrlc::set_handler(move || f.store(true, Ordering::SeqCst))
            .map_err(|e| format!("cannot install the Ctrl-C handler: {e}"))?;
        Ok(flag)
    })
    .clone()
}
