//! Bus errors, each naming the layer that failed (port, I/O, timeout, packet, motor, model, sequence).

use crate::xm430::{hardware_error, status_error};
use dynamixel2::{InvalidMessage, ReadError, WriteError};
use std::path::PathBuf;

/// Coarse class of a [`BusError`], for callers (and tests) that branch on the layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusErrorKind {
    /// The port could not be opened (missing, permission, not a tty).
    Open,
    /// Another process holds the port.
    Busy,
    /// A read or write on the open port failed.
    Io,
    /// No (complete) reply arrived in time.
    Timeout,
    /// A reply arrived with a wrong checksum.
    Checksum,
    /// A reply arrived but is malformed (wrong id, instruction, length).
    Malformed,
    /// The motor answered with an error code in its status packet.
    Motor,
    /// A motor reports a hardware error (alert bit / Hardware Error Status).
    HardwareError,
    /// The motor is not the model we drive.
    WrongModel,
    /// The request is not allowed in the motor's current state (e.g. mode change with torque on).
    Sequence,
    /// The caller passed an invalid argument.
    InvalidArgument,
}

/// An error of the motor bus.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// Opening the serial port failed.
    #[error("cannot open serial port {}: {source}{hint}", path.display())]
    Open {
        /// The port path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
        /// A hint for the usual causes (missing device, permissions).
        hint: &'static str,
    },
    /// Another process holds an exclusive lock on the port.
    #[error("serial port {} is busy: another process holds it (close the other program, e.g. another softrod-real)", path.display())]
    Busy {
        /// The port path.
        path: PathBuf,
    },
    /// Reading or writing the port failed.
    #[error("serial I/O failed during {op}{}: {source}", motor_suffix(*motor))]
    Io {
        /// The operation (e.g. "sync read Present Position").
        op: String,
        /// The motor, when the failure belongs to one.
        motor: Option<u8>,
        /// The OS error.
        source: std::io::Error,
    },
    /// No reply in time.
    #[error("timeout: no reply during {op}{} (motor absent or unpowered, wrong baud rate, or wiring)", motor_suffix(*motor))]
    Timeout {
        /// The operation.
        op: String,
        /// The motor whose reply was expected.
        motor: Option<u8>,
    },
    /// Checksum mismatch in a reply.
    #[error("corrupt reply during {op}{}: CRC in packet {message:#06x}, computed {computed:#06x} (noise on the bus?)", motor_suffix(*motor))]
    Checksum {
        /// The operation.
        op: String,
        /// The motor whose reply was expected.
        motor: Option<u8>,
        /// CRC carried by the packet.
        message: u16,
        /// CRC computed over the packet.
        computed: u16,
    },
    /// A malformed reply.
    #[error("malformed reply during {op}{}: {detail}", motor_suffix(*motor))]
    Malformed {
        /// The operation.
        op: String,
        /// The motor whose reply was expected.
        motor: Option<u8>,
        /// What was wrong.
        detail: String,
    },
    /// The motor answered with an error code.
    #[error("motor {motor} refused {op}: error {error_number} ({}){}", status_error::describe(*error_number),
            if *alert { ", and its alert bit is set (hardware error)" } else { "" })]
    Motor {
        /// The operation.
        op: String,
        /// The motor.
        motor: u8,
        /// Error number, low 7 bits of the status packet's error field.
        error_number: u8,
        /// Alert bit (bit 7): a hardware error is present.
        alert: bool,
    },
    /// A motor reports a hardware error.
    #[error("motor {motor} reports a hardware error: status {status:#04x} ({}); torque goes off, power-cycle or reboot the motor after fixing the cause",
            hardware_error::describe(*status).join(", "))]
    HardwareError {
        /// The motor.
        motor: u8,
        /// Hardware Error Status register (70).
        status: u8,
    },
    /// The motor is a different model.
    #[error("motor {motor} is model {found} ({}), expected {expected} ({})",
            crate::xm430::model_name(*found), crate::xm430::model_name(*expected))]
    WrongModel {
        /// The motor.
        motor: u8,
        /// Expected Model Number.
        expected: u16,
        /// Reported Model Number.
        found: u16,
    },
    /// Not allowed in the motor's state.
    #[error("refusing {op} on motor {motor}: {reason}")]
    Sequence {
        /// The operation.
        op: String,
        /// The motor.
        motor: u8,
        /// Why.
        reason: String,
    },
    /// Bad argument.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
}

fn motor_suffix(motor: Option<u8>) -> String {
    motor.map(|m| format!(" (motor {m})")).unwrap_or_default()
}

impl BusError {
    /// The layer that failed.
    pub fn kind(&self) -> BusErrorKind {
        match self {
            Self::Open { .. } => BusErrorKind::Open,
            Self::Busy { .. } => BusErrorKind::Busy,
            Self::Io { .. } => BusErrorKind::Io,
            Self::Timeout { .. } => BusErrorKind::Timeout,
            Self::Checksum { .. } => BusErrorKind::Checksum,
            Self::Malformed { .. } => BusErrorKind::Malformed,
            Self::Motor { .. } => BusErrorKind::Motor,
            Self::HardwareError { .. } => BusErrorKind::HardwareError,
            Self::WrongModel { .. } => BusErrorKind::WrongModel,
            Self::Sequence { .. } => BusErrorKind::Sequence,
            Self::InvalidArgument(_) => BusErrorKind::InvalidArgument,
        }
    }

    /// Classifies a dynamixel2 write error.
    pub(crate) fn from_write(op: &str, motor: Option<u8>, e: WriteError) -> Self {
        let source = match e {
            WriteError::BufferTooSmall(b) => {
                return Self::InvalidArgument(format!(
                    "{op}: packet of {} bytes exceeds the {}-byte buffer",
                    b.required_size, b.total_size
                ))
            }
            WriteError::DiscardBuffer(e) | WriteError::Write(e) => e,
        };
        Self::Io {
            op: op.to_string(),
            motor,
            source,
        }
    }

    /// Classifies a dynamixel2 read error.
    pub(crate) fn from_read(op: &str, motor: Option<u8>, e: ReadError) -> Self {
        let op = op.to_string();
        match e {
            ReadError::Io(e)
                if e.kind() == std::io::ErrorKind::TimedOut || e.kind() == std::io::ErrorKind::WouldBlock =>
            {
                Self::Timeout { op, motor }
            }
            ReadError::Io(source) => Self::Io { op, motor, source },
            ReadError::BufferFull(b) => Self::Malformed {
                op,
                motor,
                detail: format!(
                    "reply of {} bytes exceeds the {}-byte read buffer",
                    b.required_size, b.total_size
                ),
            },
            ReadError::InvalidMessage(InvalidMessage::InvalidChecksum(c)) => Self::Checksum {
                op,
                motor,
                message: c.message,
                computed: c.computed,
            },
            ReadError::InvalidMessage(m) => Self::Malformed {
                op,
                motor,
                detail: m.to_string(),
            },
            ReadError::MotorError(m) => Self::Motor {
                op,
                motor: motor.unwrap_or(0),
                error_number: m.error_number(),
                alert: m.alert(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn read_errors_map_to_their_layer() {
        let timeout = BusError::from_read(
            "ping",
            Some(3),
            ReadError::Io(std::io::ErrorKind::TimedOut.into()),
        );
        assert_eq!(timeout.kind(), BusErrorKind::Timeout);
        assert!(timeout.to_string().contains("motor 3"), "{timeout}");
        let crc = BusError::from_read(
            "ping",
            Some(1),
            ReadError::InvalidMessage(InvalidMessage::InvalidChecksum(dynamixel2::InvalidChecksum {
                message: 1,
                computed: 2,
            })),
        );
        assert_eq!(crc.kind(), BusErrorKind::Checksum);
        let motor = BusError::from_read(
            "write",
            Some(2),
            ReadError::MotorError(dynamixel2::MotorError { raw: 0x87 }),
        );
        match &motor {
            BusError::Motor {
                error_number: 7,
                alert: true,
                motor: 2,
                ..
            } => {}
            other => panic!("unexpected {other:?}"),
        }
        assert!(motor.to_string().contains("access error"), "{motor}");
    }
}
