//! An emulated XM430 bus on a pseudo-terminal pair: a thread speaks the servo side of protocol 2.0 on the
//! master end, for N emulated motors; clients open the slave end **by path**, exactly as they would open
//! `/dev/ttyUSB0`, so the real serial and protocol code runs. A pty ignores the baud rate: replies come
//! as fast as the kernel moves bytes, and only the Return Delay Time (2 µs counts) is waited out.
//!
//! Faults on demand: drop the next replies (the client sees a timeout), corrupt the next replies' CRC,
//! raise a motor's Hardware Error Status (alert bit, torque off), cut the line (nothing reaches the motors). The Bus Watchdog register (98) acts as on
//! the motor: after its time without any valid packet on the bus, motion stops and goal writes are refused.

mod motor;
pub mod packet;
pub mod twin;

pub use motor::{
    EmulatedMotor, MotorModel, BUS_WATCHDOG_TRIPPED, EMULATED_FIRMWARE, NO_LOAD_SPEED_TICKS_PER_S,
};

use crate::xm430::{registers as reg, status_error, RETURN_DELAY_UNIT_S};
use dynamixel2::instructions::instruction_id as ins;
use packet::{Instruction, Parsed};
use serialport::{SerialPort, TTYPort};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Poll period of the emulator thread when the line is idle; also the motion model's largest step.
const POLL_PERIOD: Duration = Duration::from_millis(1);

/// Broadcast packet id (protocol 2.0).
const BROADCAST_ID: u8 = 0xFE;

/// What to emulate.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    /// Motor ids, each 0..=252, distinct.
    pub ids: Vec<u8>,
    /// Nominal baud rate (recorded only: a pty ignores it).
    pub baud: u32,
    /// Power-on Present Position of each motor (ticks); empty = all 0.
    pub initial_ticks: Vec<i32>,
    /// The motion model shared by all motors.
    pub model: MotorModel,
    /// Model Number to report (default 1030, XM430-W210); set another to test model checks.
    pub model_number: u16,
}

impl EmulatorConfig {
    /// XM430-W210 motors with the given ids at position 0.
    pub fn new(ids: &[u8], baud: u32) -> Self {
        Self {
            ids: ids.to_vec(),
            baud,
            initial_ticks: Vec::new(),
            model: MotorModel::default(),
            model_number: crate::xm430::MODEL_NUMBER_XM430_W210,
        }
    }
}

/// A bad emulator setup.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// Ids empty, repeated or out of range, or initial positions of the wrong length.
    #[error("invalid emulator config: {0}")]
    Config(String),
    /// Creating the pseudo-terminal or its symlink failed.
    #[error("cannot create the emulated bus: {0}")]
    Io(String),
}

/// A snapshot of one emulated motor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MotorSnapshot {
    /// Motor id.
    pub id: u8,
    /// Torque Enable.
    pub torque_enabled: bool,
    /// Operating Mode code.
    pub operating_mode: u8,
    /// Goal Position, ticks.
    pub goal_ticks: i32,
    /// Present Position, ticks.
    pub present_ticks: i32,
    /// Hardware Error Status.
    pub hardware_error: u8,
    /// Return Delay Time, 2 µs counts.
    pub return_delay: u8,
    /// Present Current, 2.69 mA counts.
    pub present_current: i16,
    /// Bus Watchdog register (0xFF once fired).
    pub bus_watchdog: u8,
}

#[derive(Debug, Default)]
struct Faults {
    drop_replies: usize,
    corrupt_replies: usize,
    disconnected: bool,
}

#[derive(Debug)]
struct Shared {
    motors: Vec<EmulatedMotor>,
    faults: Faults,
    packets_seen: u64,
}

/// A running emulated bus; stops (and removes its symlink) on drop.
#[derive(Debug)]
pub struct EmulatedBus {
    path: PathBuf,
    link: Option<PathBuf>,
    baud: u32,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl EmulatedBus {
    /// Starts the emulator; clients open [`EmulatedBus::path`].
    pub fn spawn(config: EmulatorConfig) -> Result<Self, EmulatorError> {
        let mut seen = [false; 256];
        if config.ids.is_empty() {
            return Err(EmulatorError::Config("at least one motor id is needed".into()));
        }
        for &id in &config.ids {
            if id > crate::xm430::MAX_MOTOR_ID || std::mem::replace(&mut seen[usize::from(id)], true) {
                return Err(EmulatorError::Config(format!(
                    "motor id {id} is repeated or outside 0..=252"
                )));
            }
        }
        if !config.initial_ticks.is_empty() && config.initial_ticks.len() != config.ids.len() {
            return Err(EmulatorError::Config(format!(
                "{} initial positions for {} motors",
                config.initial_ticks.len(),
                config.ids.len()
            )));
        }
        let motors = config
            .ids
            .iter()
            .enumerate()
            .map(|(i, &id)| {
                let mut m = EmulatedMotor::new(
                    id,
                    config.initial_ticks.get(i).copied().unwrap_or(0),
                    config.model,
                );
                m.set_model_number(config.model_number);
                m
            })
            .collect();
        let (mut master, slave) = TTYPort::pair().map_err(|e| EmulatorError::Io(format!("openpty: {e}")))?;
        let path = PathBuf::from(
            slave
                .name()
                .ok_or_else(|| EmulatorError::Io("the pty slave has no name".into()))?,
        );
        master
            .set_timeout(POLL_PERIOD)
            .map_err(|e| EmulatorError::Io(format!("pty timeout: {e}")))?;
        let shared = Arc::new(Mutex::new(Shared {
            motors,
            faults: Faults::default(),
            packets_seen: 0,
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (shared, stop) = (Arc::clone(&shared), Arc::clone(&stop));
            std::thread::Builder::new()
                .name("xm430-emulator".into())
                // The slave fd stays open in the thread: without it the pty hangs up between clients.
                .spawn(move || serve(master, slave, &shared, &stop))
                .map_err(|e| EmulatorError::Io(format!("thread: {e}")))?
        };
        Ok(Self {
            path,
            link: None,
            baud: config.baud,
            shared,
            stop,
            thread: Some(thread),
        })
    }

    /// Also makes `link` a symlink to the pty (replacing an old symlink there); removed on drop.
    pub fn with_link(mut self, link: impl AsRef<Path>) -> Result<Self, EmulatorError> {
        let link = link.as_ref().to_path_buf();
        if let Ok(meta) = std::fs::symlink_metadata(&link) {
            if !meta.file_type().is_symlink() {
                return Err(EmulatorError::Io(format!(
                    "{} exists and is not a symlink; not replacing it",
                    link.display()
                )));
            }
            std::fs::remove_file(&link)
                .map_err(|e| EmulatorError::Io(format!("removing old {}: {e}", link.display())))?;
        }
        std::os::unix::fs::symlink(&self.path, &link)
            .map_err(|e| EmulatorError::Io(format!("symlink {}: {e}", link.display())))?;
        self.link = Some(link);
        Ok(self)
    }

    /// The pty slave path (e.g. `/dev/pts/7`) to open as a serial port.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The nominal baud rate (a pty ignores it).
    pub fn baud(&self) -> u32 {
        self.baud
    }

    /// A snapshot of motor `id`, `None` if not emulated.
    pub fn motor(&self, id: u8) -> Option<MotorSnapshot> {
        let s = self.lock();
        s.motors.iter().find(|m| m.id() == id).map(|m| MotorSnapshot {
            id,
            torque_enabled: m.torque_enabled(),
            operating_mode: m.get(reg::OPERATING_MODE) as u8,
            goal_ticks: m.goal_position(),
            present_ticks: m.present_position(),
            hardware_error: m.get(reg::HARDWARE_ERROR_STATUS) as u8,
            return_delay: m.get(reg::RETURN_DELAY_TIME) as u8,
            present_current: m.present_current(),
            bus_watchdog: m.get(reg::BUS_WATCHDOG) as u8,
        })
    }

    /// Register `r` of motor `id` (unsigned; sign-extend signed registers), `None` if not emulated.
    pub fn register(&self, id: u8, r: crate::xm430::Register) -> Option<u32> {
        self.lock().motors.iter().find(|m| m.id() == id).map(|m| m.get(r))
    }

    /// Sets motor `id`'s Hardware Error Status (torque goes off, the alert bit is set); false if not emulated.
    pub fn raise_hardware_error(&self, id: u8, status: u8) -> bool {
        let mut s = self.lock();
        match s.motors.iter_mut().find(|m| m.id() == id) {
            Some(m) => {
                m.raise_hardware_error(status);
                true
            }
            None => false,
        }
    }

    /// Swallows the next `n` status packets (the client times out).
    pub fn drop_next_replies(&self, n: usize) {
        self.lock().faults.drop_replies = n;
    }

    /// Flips a CRC byte in the next `n` status packets (the client sees a checksum error).
    pub fn corrupt_next_replies(&self, n: usize) {
        self.lock().faults.corrupt_replies = n;
    }

    /// Cuts (`true`) or restores the line between the host and the motors, as an unplugged U2D2 would: while
    /// cut, no instruction reaches a motor (nothing is executed or answered; the Bus Watchdog sees silence).
    pub fn set_disconnected(&self, cut: bool) {
        self.lock().faults.disconnected = cut;
    }

    /// Instruction packets received so far (valid or not).
    pub fn packets_seen(&self) -> u64 {
        self.lock().packets_seen
    }

    fn lock(&self) -> MutexGuard<'_, Shared> {
        // A panic in the emulator thread would poison the lock; the state is still usable for a test fixture.
        self.shared.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl Drop for EmulatedBus {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if let Some(link) = &self.link {
            let _ = std::fs::remove_file(link);
        }
    }
}

fn serve(mut master: TTYPort, _slave: TTYPort, shared: &Mutex<Shared>, stop: &AtomicBool) {
    let mut rx: Vec<u8> = Vec::with_capacity(1024);
    let mut buf = [0u8; 512];
    let mut last = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        match master.read(&mut buf) {
            Ok(n) => rx.extend_from_slice(&buf[..n]),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::Interrupted
                ) => {}
            // EIO while no client has the slave open cannot happen (we hold it), but never spin on errors.
            Err(_) => std::thread::sleep(POLL_PERIOD),
        }
        let now = Instant::now();
        let dt = now.duration_since(last).as_secs_f64();
        last = now;
        let mut replies = Vec::new();
        let mut delay_s = 0.0;
        {
            let mut s = shared.lock().unwrap_or_else(|p| p.into_inner());
            for m in &mut s.motors {
                m.advance(dt);
            }
            loop {
                match packet::parse(&rx) {
                    Parsed::Incomplete => break,
                    Parsed::Garbage(n) => {
                        rx.drain(..n);
                    }
                    Parsed::BadChecksum { consumed, .. } | Parsed::Packet { consumed, .. }
                        if s.faults.disconnected =>
                    {
                        rx.drain(..consumed);
                    }
                    Parsed::BadChecksum { consumed, id } => {
                        rx.drain(..consumed);
                        s.packets_seen += 1;
                        if let Some(m) = s.motors.iter().find(|m| m.id() == id) {
                            replies.push(packet::status_packet(id, status_error::CRC | m.alert_bits(), &[]));
                        }
                    }
                    Parsed::Packet { packet, consumed } => {
                        rx.drain(..consumed);
                        s.packets_seen += 1;
                        // Any valid packet on the bus counts as communication for the Bus Watchdog.
                        s.motors.iter_mut().for_each(EmulatedMotor::heard_packet);
                        delay_s = handle(&mut s.motors, &packet, &mut replies);
                    }
                }
            }
            for r in &mut replies {
                if s.faults.drop_replies > 0 {
                    s.faults.drop_replies -= 1;
                    r.clear();
                } else if s.faults.corrupt_replies > 0 {
                    s.faults.corrupt_replies -= 1;
                    let last = r.len() - 1;
                    r[last] ^= 0x5A;
                }
            }
        }
        if replies.iter().any(|r| !r.is_empty()) {
            if delay_s > 0.0 {
                std::thread::sleep(Duration::from_secs_f64(delay_s));
            }
            for r in replies.iter().filter(|r| !r.is_empty()) {
                let _ = master.write_all(r);
            }
            let _ = master.flush();
        }
    }
}

/// Executes one instruction on the motors; pushes the status packets to send and returns the Return Delay
/// Time (s) to wait before sending them.
fn handle(motors: &mut [EmulatedMotor], p: &Instruction, replies: &mut Vec<Vec<u8>>) -> f64 {
    let rdt = |m: &EmulatedMotor| f64::from(m.get(reg::RETURN_DELAY_TIME)) * RETURN_DELAY_UNIT_S;
    let u16_at = |i: usize| p.params.get(i..i + 2).map(|b| u16::from_le_bytes([b[0], b[1]]));
    let mut delay = 0.0;
    match p.instruction {
        ins::PING => {
            for m in motors.iter().filter(|m| p.id == BROADCAST_ID || m.id() == p.id) {
                let model = (m.get(reg::MODEL_NUMBER) as u16).to_le_bytes();
                replies.push(packet::status_packet(
                    m.id(),
                    m.alert_bits(),
                    &[model[0], model[1], m.get(reg::FIRMWARE_VERSION) as u8],
                ));
                delay = rdt(m);
            }
        }
        ins::READ => {
            if let Some(m) = motors.iter().find(|m| m.id() == p.id) {
                let reply = match (u16_at(0), u16_at(2)) {
                    (Some(addr), Some(len)) if p.params.len() == 4 => m.read(addr, len),
                    _ => Err(status_error::DATA_LENGTH),
                };
                replies.push(match reply {
                    Ok(data) => packet::status_packet(m.id(), m.alert_bits(), &data),
                    Err(e) => packet::status_packet(m.id(), e | m.alert_bits(), &[]),
                });
                delay = rdt(m);
            }
        }
        ins::WRITE => {
            for m in motors
                .iter_mut()
                .filter(|m| p.id == BROADCAST_ID || m.id() == p.id)
            {
                let result = match u16_at(0) {
                    Some(addr) if p.params.len() > 2 => m.write(addr, &p.params[2..]),
                    _ => Err(status_error::DATA_LENGTH),
                };
                if p.id != BROADCAST_ID {
                    replies.push(packet::status_packet(
                        m.id(),
                        result.err().unwrap_or(0) | m.alert_bits(),
                        &[],
                    ));
                    delay = rdt(m);
                }
            }
        }
        ins::REBOOT => {
            for m in motors
                .iter_mut()
                .filter(|m| p.id == BROADCAST_ID || m.id() == p.id)
            {
                if p.id != BROADCAST_ID {
                    replies.push(packet::status_packet(m.id(), 0, &[]));
                    delay = rdt(m);
                }
                m.reboot();
            }
        }
        ins::SYNC_READ if p.id == BROADCAST_ID => {
            if let (Some(addr), Some(len)) = (u16_at(0), u16_at(2)) {
                for &id in p.params.get(4..).unwrap_or(&[]) {
                    if let Some(m) = motors.iter().find(|m| m.id() == id) {
                        replies.push(match m.read(addr, len) {
                            Ok(data) => packet::status_packet(id, m.alert_bits(), &data),
                            Err(e) => packet::status_packet(id, e | m.alert_bits(), &[]),
                        });
                        delay = rdt(m);
                    }
                }
            }
        }
        ins::SYNC_WRITE if p.id == BROADCAST_ID => {
            if let (Some(addr), Some(len)) = (u16_at(0), u16_at(2)) {
                let stride = 1 + usize::from(len);
                for chunk in p
                    .params
                    .get(4..)
                    .unwrap_or(&[])
                    .chunks(stride)
                    .filter(|c| c.len() == stride)
                {
                    if let Some(m) = motors.iter_mut().find(|m| m.id() == chunk[0]) {
                        // Sync write has no reply; a refused write is silently ignored, as on the motor.
                        let _ = m.write(addr, &chunk[1..]);
                    }
                }
            }
        }
        _ => {
            if let Some(m) = motors.iter().find(|m| m.id() == p.id) {
                replies.push(packet::status_packet(
                    m.id(),
                    status_error::INSTRUCTION | m.alert_bits(),
                    &[],
                ));
            }
        }
    }
    delay
}
