//! The motor bus: XM430 motors on one RS-485 line, over dynamixel2's protocol 2.0 client.
//!
//! Everything here speaks registers and ticks; limits and torque policy live in [`crate::safety`].
//! Every method waits for the motors' status packets (Status Return Level 2, the factory default) except
//! sync write, which protocol 2.0 never answers.

mod error;

pub use error::{BusError, BusErrorKind};

use crate::xm430::{registers as reg, OperatingMode, Register, MAX_MOTOR_ID};
use dynamixel2::instructions::instruction_id as ins;
use dynamixel2::instructions::SyncWriteData;
use std::fs::File;
use std::ops::RangeInclusive;
use std::os::fd::AsFd;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Broadcast packet id (protocol 2.0).
const BROADCAST_ID: u8 = 0xFE;

/// Read and write buffer size in bytes: a sync write of 3 goal positions is 14 + 3·5 = 29 bytes, a sync
/// read reply 15 bytes; 1024 leaves room for byte stuffing and up to ~200 motors per sync write.
const BUFFER_LEN: usize = 1024;

/// What a motor answers to a ping.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct MotorInfo {
    /// Motor id (0..=252).
    pub id: u8,
    /// Model Number (address 0).
    pub model_number: u16,
    /// Firmware Version (address 6).
    pub firmware: u8,
}

/// Values of one register from several motors, in the order of the ids asked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SyncReading<T> {
    /// One value per motor.
    pub values: Vec<T>,
    /// Motors whose status packet had the alert bit (hardware error present).
    pub alerting: Vec<u8>,
}

/// An open Dynamixel bus.
#[derive(Debug)]
pub struct MotorBus {
    bus: dynamixel2::Bus<Vec<u8>, Vec<u8>>,
    path: PathBuf,
    /// Holds an exclusive `flock` on the port for as long as the bus is open.
    _lock: File,
    /// How long a motor may take to start its reply, on top of the reply's transfer time.
    reply_timeout: Duration,
}

/// Default wait for a reply on top of its transfer time: 34 ms, as ROBOTIS' SDK and dynamixel2 use.
pub const DEFAULT_REPLY_TIMEOUT: Duration = Duration::from_millis(34);

/// Bytes of a status packet around its parameters: header 4, id 1, length 2, instruction 1, error 1, CRC 2.
const STATUS_OVERHEAD_BYTES: usize = 11;

impl MotorBus {
    /// Opens `path` (e.g. `/dev/ttyUSB0`, or an emulator's pty) at `baud` and takes an exclusive lock on it.
    pub fn open(path: impl AsRef<Path>, baud: u32) -> Result<Self, BusError> {
        let path = path.as_ref().to_path_buf();
        if baud == 0 {
            return Err(BusError::InvalidArgument("baud rate must be positive".into()));
        }
        let bus = dynamixel2::Bus::open_with_buffers(&path, baud, vec![0; BUFFER_LEN], vec![0; BUFFER_LEN])
            .map_err(|source| {
            let hint = match source.kind() {
                std::io::ErrorKind::NotFound => {
                    " (no such device: is the U2D2 plugged in? see `softrod-real ports`)"
                }
                std::io::ErrorKind::PermissionDenied => {
                    " (permission denied: add yourself to the `dialout` group)"
                }
                _ => "",
            };
            BusError::Open {
                path: path.clone(),
                source,
                hint,
            }
        })?;
        let lock = bus
            .serial_port()
            .as_fd()
            .try_clone_to_owned()
            .map(File::from)
            .map_err(|source| BusError::Open {
                path: path.clone(),
                source,
                hint: "",
            })?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => return Err(BusError::Busy { path }),
            Err(std::fs::TryLockError::Error(source)) => {
                return Err(BusError::Open {
                    path,
                    source,
                    hint: " (locking the port)",
                })
            }
        }
        Ok(Self {
            bus,
            path,
            _lock: lock,
            reply_timeout: DEFAULT_REPLY_TIMEOUT,
        })
    }

    /// Sets the wait for a reply beyond its transfer time (default [`DEFAULT_REPLY_TIMEOUT`]); raise it for
    /// an emulated bus on a heavily loaded machine, where the emulator thread may be descheduled for tens of ms.
    pub fn set_reply_timeout(&mut self, timeout: Duration) {
        self.reply_timeout = timeout;
    }

    /// The wait for a reply beyond its transfer time.
    pub fn reply_timeout(&self) -> Duration {
        self.reply_timeout
    }

    /// The port path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The baud rate the port was opened with.
    pub fn baud(&self) -> u32 {
        self.bus.baud_rate()
    }

    /// Pings one motor.
    pub fn ping(&mut self, id: u8) -> Result<MotorInfo, BusError> {
        check_id(id)?;
        let (_, p) = self.transfer("ping", id, ins::PING, &[], 3)?;
        Ok(MotorInfo {
            id,
            model_number: u16::from_le_bytes([p[0], p[1]]),
            firmware: p[2],
        })
    }

    /// Finds the motors with ids in `ids` (use `0..=252` for the whole bus), sorted by id.
    ///
    /// A whole-bus scan is one broadcast ping; a small range is pinged id by id, where silence means absent.
    pub fn scan(&mut self, ids: RangeInclusive<u8>) -> Result<Vec<MotorInfo>, BusError> {
        if *ids.end() > MAX_MOTOR_ID || ids.is_empty() {
            return Err(BusError::InvalidArgument(format!(
                "scan range {}..={} must be non-empty and within 0..={MAX_MOTOR_ID}",
                ids.start(),
                ids.end()
            )));
        }
        let mut found = Vec::new();
        if ids.clone().count() > 8 {
            let replies = self
                .bus
                .scan()
                .map_err(|e| BusError::from_write("broadcast ping", None, e))?;
            for reply in replies {
                let r = reply.map_err(|e| BusError::from_read("broadcast ping", None, e))?;
                if ids.contains(&r.motor_id) {
                    found.push(MotorInfo {
                        id: r.motor_id,
                        model_number: r.data.model,
                        firmware: r.data.firmware,
                    });
                }
            }
        } else {
            for id in ids {
                match self.ping(id) {
                    Ok(info) => found.push(info),
                    Err(BusError::Timeout { .. }) => {}
                    Err(e) => return Err(e),
                }
            }
        }
        found.sort_by_key(|m| m.id);
        found.dedup_by_key(|m| m.id);
        Ok(found)
    }

    /// Pings `id` and checks its Model Number.
    pub fn expect_model(&mut self, id: u8, expected: u16) -> Result<MotorInfo, BusError> {
        let info = self.ping(id)?;
        if info.model_number != expected {
            return Err(BusError::WrongModel {
                motor: id,
                expected,
                found: info.model_number,
            });
        }
        Ok(info)
    }

    /// Reads a register as an unsigned number (sign-extend yourself for signed registers).
    pub fn read_register(&mut self, id: u8, register: Register) -> Result<u32, BusError> {
        check_id(id)?;
        let op = format!("read {}", register.name);
        let mut params = [0u8; 4];
        params[..2].copy_from_slice(&register.address.to_le_bytes());
        params[2..].copy_from_slice(&register.size.to_le_bytes());
        let (_, data) = self.transfer(&op, id, ins::READ, &params, usize::from(register.size))?;
        let mut le = [0u8; 4];
        le[..data.len()].copy_from_slice(&data);
        Ok(u32::from_le_bytes(le))
    }

    /// Writes a register; refuses read-only registers and values that do not fit the register's size.
    pub fn write_register(&mut self, id: u8, register: Register, value: u32) -> Result<(), BusError> {
        check_id(id)?;
        if register.access == crate::xm430::Access::Read {
            return Err(BusError::InvalidArgument(format!(
                "{} (address {}) is read-only",
                register.name, register.address
            )));
        }
        if register.size < 4 && value >> (8 * register.size) != 0 {
            return Err(BusError::InvalidArgument(format!(
                "{} does not fit the {}-byte register {}",
                value, register.size, register.name
            )));
        }
        let op = format!("write {}", register.name);
        let mut params = register.address.to_le_bytes().to_vec();
        params.extend_from_slice(&value.to_le_bytes()[..usize::from(register.size)]);
        self.transfer(&op, id, ins::WRITE, &params, 0)?;
        Ok(())
    }

    /// Model Number and Firmware Version read from the control table (not from a ping).
    pub fn read_model_and_firmware(&mut self, id: u8) -> Result<MotorInfo, BusError> {
        let model_number = self.read_register(id, reg::MODEL_NUMBER)? as u16;
        let firmware = self.read_register(id, reg::FIRMWARE_VERSION)? as u8;
        Ok(MotorInfo {
            id,
            model_number,
            firmware,
        })
    }

    /// True if torque is enabled on `id`.
    pub fn torque_enabled(&mut self, id: u8) -> Result<bool, BusError> {
        Ok(self.read_register(id, reg::TORQUE_ENABLE)? != 0)
    }

    /// Enables or disables torque on every motor in `ids`, one acknowledged write each.
    /// When disabling, every motor is tried even if one fails; the first error is returned.
    pub fn set_torque(&mut self, ids: &[u8], enabled: bool) -> Result<(), BusError> {
        let mut first_error = None;
        for &id in ids {
            if let Err(e) = self.write_register(id, reg::TORQUE_ENABLE, u32::from(enabled)) {
                if enabled {
                    return Err(e);
                }
                first_error.get_or_insert(e);
            }
        }
        first_error.map_or(Ok(()), Err)
    }

    /// The operating mode of `id`.
    pub fn operating_mode(&mut self, id: u8) -> Result<OperatingMode, BusError> {
        let code = self.read_register(id, reg::OPERATING_MODE)? as u8;
        OperatingMode::from_code(code).ok_or_else(|| BusError::Malformed {
            op: "read Operating Mode".into(),
            motor: Some(id),
            detail: format!("undefined operating mode {code}"),
        })
    }

    /// Sets the operating mode (an EEPROM register): refused while torque is on.
    pub fn set_operating_mode(&mut self, id: u8, mode: OperatingMode) -> Result<(), BusError> {
        self.require_torque_off(id, "setting the operating mode")?;
        self.write_register(id, reg::OPERATING_MODE, u32::from(mode.code()))
    }

    /// Sets Current Limit (EEPROM, raw 2.69 mA counts, at most 1193): refused while torque is on.
    pub fn set_current_limit(&mut self, id: u8, raw: u16) -> Result<(), BusError> {
        if raw > crate::xm430::CURRENT_LIMIT_MAX_RAW {
            return Err(BusError::InvalidArgument(format!(
                "current limit {raw} counts exceeds the XM430-W210 maximum {}",
                crate::xm430::CURRENT_LIMIT_MAX_RAW
            )));
        }
        self.require_torque_off(id, "setting the current limit")?;
        self.write_register(id, reg::CURRENT_LIMIT, u32::from(raw))
    }

    /// Sets Return Delay Time (EEPROM, 2 µs counts; 0 for the fastest bus): refused while torque is on.
    pub fn set_return_delay_time(&mut self, id: u8, raw: u8) -> Result<(), BusError> {
        self.require_torque_off(id, "setting the return delay time")?;
        self.write_register(id, reg::RETURN_DELAY_TIME, u32::from(raw))
    }

    /// Sets Bus Watchdog (RAM, 20 ms counts, 0 = off, at most 127).
    pub fn set_bus_watchdog(&mut self, id: u8, raw: u8) -> Result<(), BusError> {
        if raw > 127 {
            return Err(BusError::InvalidArgument(format!(
                "bus watchdog {raw} exceeds 127 (× 20 ms)"
            )));
        }
        self.write_register(id, reg::BUS_WATCHDOG, u32::from(raw))
    }

    /// Writes Goal Position to several motors in one sync write (no reply by protocol).
    pub fn sync_write_goal_positions(&mut self, goals: &[(u8, i32)]) -> Result<(), BusError> {
        for &(id, _) in goals {
            check_id(id)?;
        }
        let data: Vec<SyncWriteData<[u8; 4]>> = goals
            .iter()
            .map(|&(motor_id, ticks)| SyncWriteData {
                motor_id,
                data: ticks.to_le_bytes(),
            })
            .collect();
        self.bus
            .sync_write(reg::GOAL_POSITION.address, reg::GOAL_POSITION.size, &data)
            .map_err(|e| BusError::from_write("sync write Goal Position", None, e))
    }

    /// Present Position (signed ticks) of several motors in one sync read.
    pub fn sync_read_present_positions(&mut self, ids: &[u8]) -> Result<SyncReading<i32>, BusError> {
        self.sync_read(ids, reg::PRESENT_POSITION, |raw| raw as i32)
    }

    /// Present Current (signed 2.69 mA counts) of several motors in one sync read.
    pub fn sync_read_present_currents(&mut self, ids: &[u8]) -> Result<SyncReading<i16>, BusError> {
        self.sync_read(ids, reg::PRESENT_CURRENT, |raw| raw as u16 as i16)
    }

    /// Hardware Error Status of several motors in one sync read.
    pub fn sync_read_hardware_errors(&mut self, ids: &[u8]) -> Result<SyncReading<u8>, BusError> {
        self.sync_read(ids, reg::HARDWARE_ERROR_STATUS, |raw| raw as u8)
    }

    /// Reboots one motor (clears a hardware error; torque comes back off, RAM to defaults).
    pub fn reboot(&mut self, id: u8) -> Result<(), BusError> {
        check_id(id)?;
        self.transfer("reboot", id, ins::REBOOT, &[], 0)?;
        Ok(())
    }

    /// Sends one instruction to `id` and reads its status packet, which must come from `id` with exactly
    /// `expected` parameters. Returns the alert bit and the parameters.
    fn transfer(
        &mut self,
        op: &str,
        id: u8,
        instruction: u8,
        params: &[u8],
        expected: usize,
    ) -> Result<(bool, Vec<u8>), BusError> {
        self.bus
            .write_instruction(id, instruction, params.len(), |buf| buf.copy_from_slice(params))
            .map_err(|e| BusError::from_write(op, Some(id), e))?;
        self.read_reply(op, id, expected)
    }

    /// Reads one status packet from `id` with `expected` parameters, within the reply deadline.
    ///
    /// Replies from another id or of the wrong length are stale (e.g. the tail of an interrupted sync read)
    /// and skipped; if the right one never comes, the error says what was seen. EINTR (a signal such as
    /// Ctrl-C arriving mid-read) resumes the wait instead of failing.
    fn read_reply(&mut self, op: &str, id: u8, expected: usize) -> Result<(bool, Vec<u8>), BusError> {
        let deadline = Instant::now() + self.reply_deadline(expected);
        let mut unexpected: Option<BusError> = None;
        loop {
            let (packet_id, alert, params) = match self.bus.read_status_response_deadline(deadline) {
                Ok(r) => (r.packet_id(), r.alert(), r.parameters().to_vec()),
                Err(dynamixel2::ReadError::Io(e)) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    let error = BusError::from_read(op, Some(id), e);
                    return Err(match (error.kind(), unexpected) {
                        (BusErrorKind::Timeout, Some(seen)) => seen,
                        (_, _) => error,
                    });
                }
            };
            if packet_id != id {
                // On a shared bus a missing reply shows up as the next motor's reply arriving in its place.
                unexpected.get_or_insert(BusError::Timeout {
                    op: format!("{op} (got motor {packet_id}'s reply instead)"),
                    motor: Some(id),
                });
            } else if params.len() != expected {
                unexpected = Some(BusError::Malformed {
                    op: op.to_string(),
                    motor: Some(id),
                    detail: format!("{} parameters, expected {expected}", params.len()),
                });
            } else {
                return Ok((alert, params));
            }
        }
    }

    /// Transfer time of a status packet with `params` parameters at the bus's baud (10 bits per byte),
    /// plus the reply timeout.
    fn reply_deadline(&self, params: usize) -> Duration {
        let bits = ((STATUS_OVERHEAD_BYTES + params) * 10) as f64;
        Duration::from_secs_f64(bits / f64::from(self.bus.baud_rate().max(1))) + self.reply_timeout
    }

    fn require_torque_off(&mut self, id: u8, op: &str) -> Result<(), BusError> {
        if self.torque_enabled(id)? {
            return Err(BusError::Sequence {
                op: op.to_string(),
                motor: id,
                reason:
                    "torque is on; EEPROM registers are writable only with torque off (disable torque first)"
                        .into(),
            });
        }
        Ok(())
    }

    /// One sync read of `register` from `ids`: every motor's reply is checked, the first error returned
    /// (dynamixel2's `sync_read_u32` drops per-motor errors and has a fixed timeout, hence this version).
    fn sync_read<T>(
        &mut self,
        ids: &[u8],
        register: Register,
        convert: impl Fn(u32) -> T,
    ) -> Result<SyncReading<T>, BusError> {
        if ids.is_empty() {
            return Err(BusError::InvalidArgument(
                "sync read needs at least one motor id".into(),
            ));
        }
        for &id in ids {
            check_id(id)?;
        }
        let op = format!("sync read {}", register.name);
        let (address, size) = (register.address.to_le_bytes(), register.size.to_le_bytes());
        self.bus
            .write_instruction(BROADCAST_ID, ins::SYNC_READ, 4 + ids.len(), |buf| {
                buf[..2].copy_from_slice(&address);
                buf[2..4].copy_from_slice(&size);
                buf[4..].copy_from_slice(ids);
            })
            .map_err(|e| BusError::from_write(&op, None, e))?;
        let mut values = Vec::with_capacity(ids.len());
        let mut alerting = Vec::new();
        for &id in ids {
            let (alert, data) = self.read_reply(&op, id, usize::from(register.size))?;
            if alert {
                alerting.push(id);
            }
            let mut le = [0u8; 4];
            le[..data.len()].copy_from_slice(&data);
            values.push(convert(u32::from_le_bytes(le)));
        }
        Ok(SyncReading { values, alerting })
    }
}

fn check_id(id: u8) -> Result<(), BusError> {
    if id > MAX_MOTOR_ID {
        return Err(BusError::InvalidArgument(format!(
            "motor id {id} is outside 0..={MAX_MOTOR_ID}"
        )));
    }
    Ok(())
}
