//! Dynamixel XM430-W210 facts: the control table, operating modes, error codes, units, and the tendon spool.
//!
//! Source for every number: ROBOTIS e-manual, XM430-W210 (<https://emanual.robotis.com/docs/en/dxl/x/xm430-w210/>)
//! and Protocol 2.0 (<https://emanual.robotis.com/docs/en/dxl/protocol2/>).

pub mod registers;
mod spool;
mod units;

pub use registers::{Access, Register};
pub use spool::{SpoolDirection, SpoolError, TendonSpool};
pub use units::*;

/// Model Number (address 0) an XM430-W210 reports (e-manual, "Model Number"; XM430-W350 is 1020).
pub const MODEL_NUMBER_XM430_W210: u16 = 1030;

/// Largest motor id on a protocol 2.0 bus; 253 and 254 (broadcast) are reserved (protocol 2.0, "ID").
pub const MAX_MOTOR_ID: u8 = 252;

/// Human name of a model number, for scan output.
pub fn model_name(model_number: u16) -> &'static str {
    match model_number {
        1030 => "XM430-W210",
        1020 => "XM430-W350",
        1060 => "XL430-W250",
        1070 => "XC430-W150",
        1120 => "XM540-W270",
        1190 => "XL330-M077",
        1200 => "XL330-M288",
        _ => "unknown",
    }
}

/// Operating Mode (address 11) values (e-manual, "Operating Mode(11)").
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OperatingMode {
    /// 0: current (torque) control.
    Current,
    /// 1: velocity control.
    Velocity,
    /// 3: position control within one turn (0..4095), the factory default.
    Position,
    /// 4: extended (multi-turn) position control, ±256 rev; what a tendon spool needs.
    ExtendedPosition,
    /// 5: current-based position control: multi-turn position with the current capped by Goal Current.
    CurrentBasedPosition,
    /// 16: PWM (voltage) control.
    Pwm,
}

impl OperatingMode {
    /// The register value.
    pub const fn code(self) -> u8 {
        match self {
            Self::Current => 0,
            Self::Velocity => 1,
            Self::Position => 3,
            Self::ExtendedPosition => 4,
            Self::CurrentBasedPosition => 5,
            Self::Pwm => 16,
        }
    }

    /// The mode of a register value, `None` for values the XM430 does not define.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::Current),
            1 => Some(Self::Velocity),
            3 => Some(Self::Position),
            4 => Some(Self::ExtendedPosition),
            5 => Some(Self::CurrentBasedPosition),
            16 => Some(Self::Pwm),
            _ => None,
        }
    }
}

/// Hardware Error Status (address 70) bits (e-manual, "Hardware Error Status(70)").
pub mod hardware_error {
    /// Bit 0: input voltage out of the configured range.
    pub const INPUT_VOLTAGE: u8 = 1 << 0;
    /// Bit 2: internal temperature above Temperature Limit.
    pub const OVERHEATING: u8 = 1 << 2;
    /// Bit 3: motor encoder malfunction.
    pub const MOTOR_ENCODER: u8 = 1 << 3;
    /// Bit 4: electrical shock on the circuit, or insufficient power.
    pub const ELECTRICAL_SHOCK: u8 = 1 << 4;
    /// Bit 5: persistent load beyond the maximum output.
    pub const OVERLOAD: u8 = 1 << 5;

    /// The names of the bits set in `status`, e.g. `["overheating", "overload"]`.
    pub fn describe(status: u8) -> Vec<&'static str> {
        let names = [
            (INPUT_VOLTAGE, "input voltage"),
            (OVERHEATING, "overheating"),
            (MOTOR_ENCODER, "motor encoder"),
            (ELECTRICAL_SHOCK, "electrical shock"),
            (OVERLOAD, "overload"),
        ];
        let mut out: Vec<&'static str> = names
            .iter()
            .filter(|(bit, _)| status & bit != 0)
            .map(|(_, n)| *n)
            .collect();
        if status & !(INPUT_VOLTAGE | OVERHEATING | MOTOR_ENCODER | ELECTRICAL_SHOCK | OVERLOAD) != 0 {
            out.push("undocumented bit");
        }
        out
    }
}

/// The error field of a status packet (protocol 2.0, "Status Packet", "Error").
pub mod status_error {
    /// Bit 7: a hardware error is present; read Hardware Error Status (70).
    pub const ALERT: u8 = 0x80;
    /// 1: the instruction failed.
    pub const RESULT_FAIL: u8 = 0x01;
    /// 2: undefined instruction, or Action without Reg Write.
    pub const INSTRUCTION: u8 = 0x02;
    /// 3: the packet's CRC does not match.
    pub const CRC: u8 = 0x03;
    /// 4: the value is out of range for the register.
    pub const DATA_RANGE: u8 = 0x04;
    /// 5: the data is shorter than the register.
    pub const DATA_LENGTH: u8 = 0x05;
    /// 6: the value is outside the register's limit.
    pub const DATA_LIMIT: u8 = 0x06;
    /// 7: read-only register, or EEPROM written while torque is on.
    pub const ACCESS: u8 = 0x07;

    /// The e-manual's name of an error number (the low 7 bits).
    pub fn describe(error_number: u8) -> &'static str {
        match error_number {
            RESULT_FAIL => "result fail",
            INSTRUCTION => "instruction error",
            CRC => "CRC error",
            DATA_RANGE => "data range error",
            DATA_LENGTH => "data length error",
            DATA_LIMIT => "data limit error",
            ACCESS => "access error (read-only register, or EEPROM written with torque on)",
            _ => "undocumented error",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operating_mode_codes_round_trip() {
        for mode in [
            OperatingMode::Current,
            OperatingMode::Velocity,
            OperatingMode::Position,
            OperatingMode::ExtendedPosition,
            OperatingMode::CurrentBasedPosition,
            OperatingMode::Pwm,
        ] {
            assert_eq!(OperatingMode::from_code(mode.code()), Some(mode));
        }
        assert_eq!(OperatingMode::ExtendedPosition.code(), 4);
        assert_eq!(OperatingMode::from_code(2), None);
    }

    #[test]
    fn hardware_error_bits_are_named() {
        assert_eq!(hardware_error::describe(0), Vec::<&str>::new());
        assert_eq!(
            hardware_error::describe(0b0010_0100),
            vec!["overheating", "overload"]
        );
        assert_eq!(hardware_error::describe(0b0000_0010), vec!["undocumented bit"]);
        assert_eq!(model_name(MODEL_NUMBER_XM430_W210), "XM430-W210");
    }
}
