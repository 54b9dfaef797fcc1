//! Safety: every command to the arm goes through [`SafeBus`], which
//! - refuses goals outside the travel limits and trips on currents above the tension limit;
//! - never enables torque without [`TorquePermission::Granted`] (the CLI's `--enable-torque`);
//! - runs a watchdog thread: if no command arrives within the timeout while torque is on, torque goes off;
//! - turns torque off on a bus fault, on a motor's hardware-error (alert) bit, on Ctrl-C (see
//!   [`interrupt_flag`]) and on drop.
//!
//! Once tripped, a `SafeBus` refuses every command; make a new one after fixing the cause.

mod limits;

pub use limits::{LimitViolation, SafetyLimits, TravelLimit, DEFAULT_MAX_CURRENT_A};

use crate::bus::{BusError, MotorBus};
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
    #[error("watchdog: no command for {timeout_ms} ms while torque was on; torque turned off")]
    Watchdog {
        /// The timeout, ms.
        timeout_ms: u64,
    },
    /// A motor reported a hardware error.
    #[error("motor {motor} hardware error {status:#04x} ({}); torque turned off", crate::xm430::hardware_error::describe(*status).join(", "))]
    HardwareError {
        /// The motor.
        motor: u8,
        /// Hardware Error Status.
        status: u8,
    },
    /// A reading broke a limit.
    #[error("{0}; torque turned off")]
    Limit(LimitViolation),
    /// The bus failed mid-operation.
    #[error("bus fault ({0}); torque turned off")]
    BusFault(String),
    /// The operator pressed Ctrl-C.
    #[error("interrupted (Ctrl-C); torque turned off")]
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
    /// The arm was stopped; nothing more is sent.
    #[error("stopped: {0}")]
    Tripped(Trip),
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
}

/// A motor bus behind limits, a watchdog and torque-off-on-everything.
#[derive(Debug)]
pub struct SafeBus {
    bus: Arc<Mutex<MotorBus>>,
    ids: Vec<u8>,
    limits: SafetyLimits,
    permission: TorquePermission,
    state: Arc<Mutex<State>>,
    stop: Arc<AtomicBool>,
    watchdog: Option<JoinHandle<()>>,
    motor_watchdog_armed: bool,
}

impl SafeBus {
    /// Wraps `bus` for the motors `ids`, turning their torque off first. `watchdog_timeout`: the longest
    /// gap allowed between commands while torque is on (`None` disables the watchdog).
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
        bus.set_torque(ids, false)?;
        let bus = Arc::new(Mutex::new(bus));
        let state = Arc::new(Mutex::new(State {
            last_command: Instant::now(),
            torque_on: false,
            trip: None,
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let watchdog = match watchdog_timeout {
            Some(t) if t.is_zero() => {
                return Err(SafetyError::Config("watchdog timeout must be positive".into()))
            }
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
            state,
            stop,
            watchdog,
            motor_watchdog_armed: false,
        })
    }

    /// The motor ids, in command order.
    pub fn ids(&self) -> &[u8] {
        &self.ids
    }

    /// Why the arm was stopped, if it was.
    pub fn trip(&self) -> Option<Trip> {
        lock(&self.state).trip.clone()
    }

    /// Enables torque on all motors (only with [`TorquePermission::Granted`]).
    pub fn enable_torque(&mut self) -> Result<(), SafetyError> {
        if self.permission != TorquePermission::Granted {
            return Err(SafetyError::TorqueNotPermitted);
        }
        self.command(|bus, ids| bus.set_torque(ids, true))?;
        lock(&self.state).torque_on = true;
        Ok(())
    }

    /// Disables torque on all motors (always allowed, also after a trip).
    pub fn disable_torque(&mut self) -> Result<(), SafetyError> {
        lock(&self.state).torque_on = false;
        lock(&self.bus).set_torque(&self.ids, false)?;
        Ok(())
    }

    /// Arms the motors' own Bus Watchdog (register 98): if the bus stays silent for `timeout` (rounded up to
    /// 20 ms, 20..=2540 ms), the motors stop where they are, even if this host dies. Cleared again on drop.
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

    /// Runs `f` with the raw bus, e.g. to set the operating mode (torque must be off for EEPROM writes).
    pub fn configure<T>(
        &mut self,
        f: impl FnOnce(&mut MotorBus, &[u8]) -> Result<T, BusError>,
    ) -> Result<T, SafetyError> {
        self.command(f)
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

    /// One command: refused after a trip; a bus failure trips (torque off); a success feeds the watchdog.
    fn command<T>(
        &mut self,
        f: impl FnOnce(&mut MotorBus, &[u8]) -> Result<T, BusError>,
    ) -> Result<T, SafetyError> {
        if let Some(trip) = self.trip() {
            return Err(SafetyError::Tripped(trip));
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
            Err(e @ (BusError::InvalidArgument(_) | BusError::Sequence { .. })) => Err(SafetyError::Bus(e)),
            Err(e) => {
                let trip = Trip::BusFault(e.to_string());
                self.trip_now(trip);
                Err(SafetyError::Bus(e))
            }
        }
    }

    fn check_alerts(&mut self, alerting: &[u8]) -> Result<(), SafetyError> {
        let Some(&motor) = alerting.first() else {
            return Ok(());
        };
        let status = lock(&self.bus)
            .read_register(motor, crate::xm430::registers::HARDWARE_ERROR_STATUS)
            .unwrap_or(0xFF) as u8;
        Err(self.trip_now(Trip::HardwareError { motor, status }))
    }

    /// Records the trip (the first one wins), turns torque off, returns the error to report.
    fn trip_now(&mut self, trip: Trip) -> SafetyError {
        let trip = {
            let mut st = lock(&self.state);
            st.torque_on = false;
            st.trip.get_or_insert(trip).clone()
        };
        if let Err(e) = lock(&self.bus).set_torque(&self.ids, false) {
            eprintln!(
                "softrod-real: WARNING: could not turn torque off after '{trip}': {e}; cut motor power"
            );
        }
        SafetyError::Tripped(trip)
    }
}

impl Drop for SafeBus {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.watchdog.take() {
            let _ = t.join();
        }
        let mut bus = lock(&self.bus);
        if let Err(e) = bus.set_torque(&self.ids, false) {
            eprintln!("softrod-real: WARNING: could not turn torque off on exit: {e}; cut motor power");
        }
        if self.motor_watchdog_armed {
            // Disarm (also clears a fired watchdog) so the next program's goal writes are accepted.
            for &id in &self.ids {
                let _ = bus.set_bus_watchdog(id, 0);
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
                eprintln!("softrod-real: WARNING: watchdog could not turn torque off: {e}; cut motor power");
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
