//! The XM430-W210 control table as named registers.
//!
//! Source: ROBOTIS e-manual, XM430-W210, "Control Table"
//! (<https://emanual.robotis.com/docs/en/dxl/x/xm430-w210/#control-table>); the same addresses and sizes
//! are in huggingface/lerobot `src/lerobot/motors/dynamixel/tables.py` (`X_SERIES_CONTROL_TABLE`).
//! Addresses below 64 are the EEPROM area, which the motor lets you write only while torque is off.

/// Whether the host may write a register.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Read only.
    Read,
    /// Read and write.
    ReadWrite,
}

/// One entry of the control table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Register {
    /// The e-manual's name.
    pub name: &'static str,
    /// Byte address in the control table.
    pub address: u16,
    /// Size in bytes (1, 2 or 4, little-endian).
    pub size: u16,
    /// Host access.
    pub access: Access,
    /// Unit of one count, as the e-manual gives it ("-" for plain numbers and codes).
    pub unit: &'static str,
}

impl Register {
    /// True for the EEPROM area (address < 64): writable only while torque is off.
    pub const fn is_eeprom(&self) -> bool {
        self.address < EEPROM_END
    }
}

/// First address of the RAM area; everything below is EEPROM (e-manual, "Control Table of EEPROM Area").
pub const EEPROM_END: u16 = 64;

/// Size of the control table the emulator models (up to and including Present Temperature, 146).
pub const CONTROL_TABLE_LEN: usize = 147;

macro_rules! registers {
    ($($konst:ident = $name:literal, $addr:literal, $size:literal, $access:ident, $unit:literal;)*) => {
        $(
            #[doc = concat!("`", $name, "`: address ", stringify!($addr), ", ", stringify!($size), " byte(s), unit ", $unit, ".")]
            pub const $konst: Register = Register {
                name: $name, address: $addr, size: $size, access: Access::$access, unit: $unit,
            };
        )*
        /// Every register above, in address order.
        pub const ALL: &[Register] = &[$($konst),*];
    };
}

registers! {
    MODEL_NUMBER = "Model Number", 0, 2, Read, "-";
    MODEL_INFORMATION = "Model Information", 2, 4, Read, "-";
    FIRMWARE_VERSION = "Firmware Version", 6, 1, Read, "-";
    ID = "ID", 7, 1, ReadWrite, "-";
    BAUD_RATE = "Baud Rate", 8, 1, ReadWrite, "code (1 = 57600, 3 = 1 Mbps)";
    RETURN_DELAY_TIME = "Return Delay Time", 9, 1, ReadWrite, "2 us";
    DRIVE_MODE = "Drive Mode", 10, 1, ReadWrite, "-";
    OPERATING_MODE = "Operating Mode", 11, 1, ReadWrite, "code";
    SECONDARY_ID = "Secondary ID", 12, 1, ReadWrite, "-";
    PROTOCOL_TYPE = "Protocol Type", 13, 1, ReadWrite, "-";
    HOMING_OFFSET = "Homing Offset", 20, 4, ReadWrite, "tick (0.088 deg)";
    MOVING_THRESHOLD = "Moving Threshold", 24, 4, ReadWrite, "0.229 rev/min";
    TEMPERATURE_LIMIT = "Temperature Limit", 31, 1, ReadWrite, "degC";
    MAX_VOLTAGE_LIMIT = "Max Voltage Limit", 32, 2, ReadWrite, "0.1 V";
    MIN_VOLTAGE_LIMIT = "Min Voltage Limit", 34, 2, ReadWrite, "0.1 V";
    PWM_LIMIT = "PWM Limit", 36, 2, ReadWrite, "0.113 %";
    CURRENT_LIMIT = "Current Limit", 38, 2, ReadWrite, "2.69 mA";
    VELOCITY_LIMIT = "Velocity Limit", 44, 4, ReadWrite, "0.229 rev/min";
    MAX_POSITION_LIMIT = "Max Position Limit", 48, 4, ReadWrite, "tick";
    MIN_POSITION_LIMIT = "Min Position Limit", 52, 4, ReadWrite, "tick";
    SHUTDOWN = "Shutdown", 63, 1, ReadWrite, "bit mask";
    TORQUE_ENABLE = "Torque Enable", 64, 1, ReadWrite, "0/1";
    LED = "LED", 65, 1, ReadWrite, "0/1";
    STATUS_RETURN_LEVEL = "Status Return Level", 68, 1, ReadWrite, "code";
    REGISTERED_INSTRUCTION = "Registered Instruction", 69, 1, Read, "0/1";
    HARDWARE_ERROR_STATUS = "Hardware Error Status", 70, 1, Read, "bit mask";
    POSITION_P_GAIN = "Position P Gain", 84, 2, ReadWrite, "-";
    BUS_WATCHDOG = "Bus Watchdog", 98, 1, ReadWrite, "20 ms";
    GOAL_CURRENT = "Goal Current", 102, 2, ReadWrite, "2.69 mA";
    GOAL_VELOCITY = "Goal Velocity", 104, 4, ReadWrite, "0.229 rev/min";
    PROFILE_ACCELERATION = "Profile Acceleration", 108, 4, ReadWrite, "214.577 rev/min^2";
    PROFILE_VELOCITY = "Profile Velocity", 112, 4, ReadWrite, "0.229 rev/min";
    GOAL_POSITION = "Goal Position", 116, 4, ReadWrite, "tick";
    REALTIME_TICK = "Realtime Tick", 120, 2, Read, "ms";
    MOVING = "Moving", 122, 1, Read, "0/1";
    MOVING_STATUS = "Moving Status", 123, 1, Read, "bit mask";
    PRESENT_PWM = "Present PWM", 124, 2, Read, "0.113 %";
    PRESENT_CURRENT = "Present Current", 126, 2, Read, "2.69 mA";
    PRESENT_VELOCITY = "Present Velocity", 128, 4, Read, "0.229 rev/min";
    PRESENT_POSITION = "Present Position", 132, 4, Read, "tick";
    VELOCITY_TRAJECTORY = "Velocity Trajectory", 136, 4, Read, "0.229 rev/min";
    POSITION_TRAJECTORY = "Position Trajectory", 140, 4, Read, "tick";
    PRESENT_INPUT_VOLTAGE = "Present Input Voltage", 144, 2, Read, "0.1 V";
    PRESENT_TEMPERATURE = "Present Temperature", 146, 1, Read, "degC";
}

/// The register that starts at `address`, if any.
pub fn at_address(address: u16) -> Option<Register> {
    ALL.iter().copied().find(|r| r.address == address)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // The addresses the brief and the e-manual name, pinned literally.
    fn addresses_match_the_e_manual() {
        let pinned = [
            (MODEL_NUMBER, 0, 2),
            (FIRMWARE_VERSION, 6, 1),
            (RETURN_DELAY_TIME, 9, 1),
            (OPERATING_MODE, 11, 1),
            (CURRENT_LIMIT, 38, 2),
            (TORQUE_ENABLE, 64, 1),
            (HARDWARE_ERROR_STATUS, 70, 1),
            (BUS_WATCHDOG, 98, 1),
            (GOAL_POSITION, 116, 4),
            (PRESENT_CURRENT, 126, 2),
            (PRESENT_POSITION, 132, 4),
        ];
        for (reg, addr, size) in pinned {
            assert_eq!((reg.address, reg.size), (addr, size), "{}", reg.name);
        }
    }

    #[test] // Registers must not overlap and must fit the modelled table.
    fn registers_are_sorted_and_disjoint() {
        for pair in ALL.windows(2) {
            assert!(
                pair[0].address + pair[0].size <= pair[1].address,
                "{} overlaps {}",
                pair[0].name,
                pair[1].name
            );
        }
        let last = ALL[ALL.len() - 1];
        assert_eq!(usize::from(last.address + last.size), CONTROL_TABLE_LEN);
        assert!(OPERATING_MODE.is_eeprom() && !TORQUE_ENABLE.is_eeprom());
        assert_eq!(at_address(116), Some(GOAL_POSITION));
        assert_eq!(at_address(117), None);
    }
}
