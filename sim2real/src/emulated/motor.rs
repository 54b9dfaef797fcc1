//! One emulated XM430-W210: a control table with the motor's access rules, and a simple motion model.

use crate::xm430::{registers as reg, status_error, Access, Register, MODEL_NUMBER_XM430_W210};

/// Firmware Version the emulated motors report.
pub const EMULATED_FIRMWARE: u8 = 46;

/// XM430-W210 no-load speed at 12 V: 77 rev/min (e-manual, "Specifications") = 5257 ticks/s.
pub const NO_LOAD_SPEED_TICKS_PER_S: f64 = 77.0 / 60.0 * 4096.0;

/// Bus Watchdog value after it fired (the e-manual's −1).
pub const BUS_WATCHDOG_TRIPPED: u8 = 0xFF;

/// The motion model: first-order tracking of Goal Position with a speed cap, and a spring load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorModel {
    /// Time constant of the position response, s (a stiff position loop: 30 ms).
    pub time_constant_s: f64,
    /// Speed cap, ticks/s (default: the no-load speed).
    pub max_speed_ticks_per_s: f64,
    /// Present Current per tick of displacement from the power-on position (a tendon spring), counts/tick.
    pub load_current_per_tick: f64,
}

impl Default for MotorModel {
    fn default() -> Self {
        Self {
            time_constant_s: 0.030,
            max_speed_ticks_per_s: NO_LOAD_SPEED_TICKS_PER_S,
            load_current_per_tick: 0.05,
        }
    }
}

/// An emulated motor.
#[derive(Debug, Clone)]
pub struct EmulatedMotor {
    table: [u8; reg::CONTROL_TABLE_LEN],
    /// Continuous position, ticks (the register holds its rounding).
    position_ticks: f64,
    /// Position at power-on: the spring's rest position.
    rest_ticks: f64,
    model: MotorModel,
    /// Seconds since the last instruction packet, for the Bus Watchdog.
    silent_s: f64,
}

impl EmulatedMotor {
    /// A motor with factory defaults, id `id`, at `position_ticks`.
    pub fn new(id: u8, position_ticks: i32, model: MotorModel) -> Self {
        let mut m = Self {
            table: [0; reg::CONTROL_TABLE_LEN],
            position_ticks: f64::from(position_ticks),
            rest_ticks: f64::from(position_ticks),
            model,
            silent_s: 0.0,
        };
        m.factory_defaults(id);
        m
    }

    fn factory_defaults(&mut self, id: u8) {
        self.table = [0; reg::CONTROL_TABLE_LEN];
        // Defaults: e-manual, XM430-W210 control table, "Initial Value" column.
        self.put(reg::MODEL_NUMBER, u32::from(MODEL_NUMBER_XM430_W210));
        self.put(reg::FIRMWARE_VERSION, u32::from(EMULATED_FIRMWARE));
        self.put(reg::ID, u32::from(id));
        self.put(reg::BAUD_RATE, 1);
        self.put(reg::RETURN_DELAY_TIME, 250);
        self.put(reg::OPERATING_MODE, 3);
        self.put(reg::PROTOCOL_TYPE, 2);
        self.put(reg::TEMPERATURE_LIMIT, 80);
        self.put(reg::MAX_VOLTAGE_LIMIT, 160);
        self.put(reg::MIN_VOLTAGE_LIMIT, 95);
        self.put(reg::PWM_LIMIT, 885);
        self.put(reg::CURRENT_LIMIT, 1193);
        self.put(reg::VELOCITY_LIMIT, 200);
        self.put(reg::MAX_POSITION_LIMIT, 4095);
        self.put(reg::SHUTDOWN, 52);
        self.put(reg::STATUS_RETURN_LEVEL, 2);
        self.put(reg::POSITION_P_GAIN, 800);
        self.put(reg::PRESENT_INPUT_VOLTAGE, 120);
        self.put(reg::PRESENT_TEMPERATURE, 30);
        self.sync_position_registers();
        self.put(reg::GOAL_POSITION, self.get(reg::PRESENT_POSITION));
    }

    /// Overrides the reported Model Number (to emulate another model).
    pub fn set_model_number(&mut self, model_number: u16) {
        self.put(reg::MODEL_NUMBER, u32::from(model_number));
    }

    /// The motor id.
    pub fn id(&self) -> u8 {
        self.table[usize::from(reg::ID.address)]
    }

    /// A register's value (unsigned; sign-extend for signed registers).
    pub fn get(&self, r: Register) -> u32 {
        let a = usize::from(r.address);
        let mut le = [0u8; 4];
        le[..usize::from(r.size)].copy_from_slice(&self.table[a..a + usize::from(r.size)]);
        u32::from_le_bytes(le)
    }

    fn put(&mut self, r: Register, value: u32) {
        let a = usize::from(r.address);
        self.table[a..a + usize::from(r.size)].copy_from_slice(&value.to_le_bytes()[..usize::from(r.size)]);
    }

    /// True while torque is on.
    pub fn torque_enabled(&self) -> bool {
        self.get(reg::TORQUE_ENABLE) != 0
    }

    /// Present Position in ticks.
    pub fn present_position(&self) -> i32 {
        self.get(reg::PRESENT_POSITION) as i32
    }

    /// Goal Position in ticks.
    pub fn goal_position(&self) -> i32 {
        self.get(reg::GOAL_POSITION) as i32
    }

    /// The status error field's alert bit: set while Hardware Error Status is non-zero.
    pub fn alert_bits(&self) -> u8 {
        if self.get(reg::HARDWARE_ERROR_STATUS) != 0 {
            status_error::ALERT
        } else {
            0
        }
    }

    /// Sets Hardware Error Status (as the firmware would on a fault): torque goes off, as with the
    /// factory Shutdown mask (52 = overheating, electrical shock, overload), and stays off until reboot.
    pub fn raise_hardware_error(&mut self, status: u8) {
        self.put(reg::HARDWARE_ERROR_STATUS, u32::from(status));
        if status != 0 {
            self.put(reg::TORQUE_ENABLE, 0);
        }
    }

    /// Reboot: RAM back to defaults, hardware error cleared, EEPROM kept, position kept.
    pub fn reboot(&mut self) {
        let eeprom: Vec<u8> = self.table[..usize::from(reg::EEPROM_END)].to_vec();
        let id = self.id();
        self.factory_defaults(id);
        self.table[..usize::from(reg::EEPROM_END)].copy_from_slice(&eeprom);
    }

    /// Reads `len` bytes at `address`; `Err(error number)` outside the table.
    pub fn read(&self, address: u16, len: u16) -> Result<Vec<u8>, u8> {
        let (a, n) = (usize::from(address), usize::from(len));
        if n == 0 || a + n > self.table.len() {
            return Err(status_error::DATA_LENGTH);
        }
        Ok(self.table[a..a + n].to_vec())
    }

    /// Writes `data` at `address` with the motor's rules: whole registers only, no read-only registers,
    /// EEPROM only with torque off, torque not while a hardware error is present, mode codes checked.
    pub fn write(&mut self, address: u16, data: &[u8]) -> Result<(), u8> {
        let end = address as usize + data.len();
        if data.is_empty() || end > self.table.len() {
            return Err(status_error::DATA_LENGTH);
        }
        let mut a = address;
        while usize::from(a) < end {
            let r = reg::at_address(a).ok_or(status_error::ACCESS)?;
            if usize::from(r.address + r.size) > end {
                return Err(status_error::DATA_LENGTH);
            }
            if r.access == Access::Read || (r.is_eeprom() && self.torque_enabled()) {
                return Err(status_error::ACCESS);
            }
            a += r.size;
        }
        // All checks before any change, as the firmware does.
        if let Some(mode) = value_in(address, data, reg::OPERATING_MODE) {
            if crate::xm430::OperatingMode::from_code(mode as u8).is_none() {
                return Err(status_error::DATA_RANGE);
            }
        }
        if let Some(on) = value_in(address, data, reg::TORQUE_ENABLE) {
            if on > 1 {
                return Err(status_error::DATA_RANGE);
            }
            if on == 1 && self.get(reg::HARDWARE_ERROR_STATUS) != 0 {
                return Err(status_error::RESULT_FAIL);
            }
        }
        if let Some(goal) = value_in(address, data, reg::GOAL_POSITION) {
            if self.bus_watchdog_tripped() {
                return Err(status_error::DATA_RANGE);
            }
            if !self.goal_in_range(goal as i32) {
                return Err(status_error::DATA_LIMIT);
            }
        }
        let a = usize::from(address);
        self.table[a..a + data.len()].copy_from_slice(data);
        Ok(())
    }

    fn goal_in_range(&self, goal: i32) -> bool {
        use crate::xm430::{EXTENDED_POSITION_MAX_TICKS, EXTENDED_POSITION_MIN_TICKS};
        match crate::xm430::OperatingMode::from_code(self.get(reg::OPERATING_MODE) as u8) {
            Some(crate::xm430::OperatingMode::Position) => (self.get(reg::MIN_POSITION_LIMIT) as i32
                ..=self.get(reg::MAX_POSITION_LIMIT) as i32)
                .contains(&goal),
            _ => (EXTENDED_POSITION_MIN_TICKS..=EXTENDED_POSITION_MAX_TICKS).contains(&goal),
        }
    }

    /// Records that an instruction packet arrived (feeds the Bus Watchdog).
    pub fn heard_packet(&mut self) {
        self.silent_s = 0.0;
    }

    /// True once the Bus Watchdog fired (register = 0xFF, the e-manual's −1): motion stopped, goal writes
    /// refused with a data range error until the host writes 0 to Bus Watchdog.
    pub fn bus_watchdog_tripped(&self) -> bool {
        self.get(reg::BUS_WATCHDOG) == u32::from(BUS_WATCHDOG_TRIPPED)
    }

    /// Advances the motion model by `dt_s` seconds.
    pub fn advance(&mut self, dt_s: f64) {
        // Bus Watchdog (e-manual, "Bus Watchdog(98)"): 1..=127 × 20 ms without a packet stops the motor.
        self.silent_s += dt_s.max(0.0);
        let watchdog = self.get(reg::BUS_WATCHDOG);
        if (1..=127).contains(&watchdog)
            && self.silent_s > f64::from(watchdog) * crate::xm430::BUS_WATCHDOG_UNIT_S
        {
            self.put(reg::BUS_WATCHDOG, u32::from(BUS_WATCHDOG_TRIPPED));
            self.put(reg::GOAL_POSITION, (self.position_ticks.round() as i32) as u32);
        }
        let mode = crate::xm430::OperatingMode::from_code(self.get(reg::OPERATING_MODE) as u8);
        let position_mode = matches!(
            mode,
            Some(
                crate::xm430::OperatingMode::Position
                    | crate::xm430::OperatingMode::ExtendedPosition
                    | crate::xm430::OperatingMode::CurrentBasedPosition
            )
        );
        let before = self.position_ticks;
        if self.torque_enabled() && position_mode && dt_s > 0.0 {
            let goal = f64::from(self.goal_position());
            let step = (goal - self.position_ticks) * (1.0 - (-dt_s / self.model.time_constant_s).exp());
            let cap = self.model.max_speed_ticks_per_s * dt_s;
            self.position_ticks += step.clamp(-cap, cap);
        }
        let velocity_ticks_per_s = if dt_s > 0.0 {
            (self.position_ticks - before) / dt_s
        } else {
            0.0
        };
        // Present Velocity in 0.229 rev/min counts: ticks/s · 60 / 4096 / 0.229.
        self.put(
            reg::PRESENT_VELOCITY,
            ((velocity_ticks_per_s * 60.0 / 4096.0 / 0.229).round() as i32) as u32,
        );
        self.put(reg::MOVING, u32::from(velocity_ticks_per_s.abs() > 1.0));
        self.sync_position_registers();
    }

    fn sync_position_registers(&mut self) {
        self.put(reg::PRESENT_POSITION, (self.position_ticks.round() as i32) as u32);
        let current = if self.torque_enabled() {
            (self.position_ticks - self.rest_ticks) * self.model.load_current_per_tick
        } else {
            0.0
        };
        let limit = f64::from(self.get(reg::CURRENT_LIMIT));
        self.put(
            reg::PRESENT_CURRENT,
            u32::from(current.clamp(-limit, limit).round() as i16 as u16),
        );
    }
}

/// The value `data` (written at `address`) carries for `r`, if the write covers it.
fn value_in(address: u16, data: &[u8], r: Register) -> Option<u32> {
    let off = r.address.checked_sub(address)? as usize;
    let bytes = data.get(off..off + usize::from(r.size))?;
    let mut le = [0u8; 4];
    le[..bytes.len()].copy_from_slice(bytes);
    Some(u32::from_le_bytes(le))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eeprom_is_locked_while_torque_is_on() {
        let mut m = EmulatedMotor::new(1, 0, MotorModel::default());
        assert_eq!(m.write(reg::OPERATING_MODE.address, &[4]), Ok(()));
        assert_eq!(m.write(reg::TORQUE_ENABLE.address, &[1]), Ok(()));
        assert_eq!(
            m.write(reg::OPERATING_MODE.address, &[3]),
            Err(status_error::ACCESS)
        );
        assert_eq!(
            m.write(reg::PRESENT_POSITION.address, &[0, 0, 0, 0]),
            Err(status_error::ACCESS)
        );
        assert_eq!(
            m.write(reg::GOAL_POSITION.address, &[0, 0]),
            Err(status_error::DATA_LENGTH)
        );
    }

    #[test] // τ = 30 ms, goal 100 ticks away, speed cap far above: after 30 ms, 1 − e⁻¹ = 63.2 % of the way (±1 tick rounding).
    fn tracks_the_goal_first_order() {
        let mut m = EmulatedMotor::new(1, 0, MotorModel::default());
        m.write(reg::OPERATING_MODE.address, &[4]).unwrap();
        m.write(reg::TORQUE_ENABLE.address, &[1]).unwrap();
        m.write(reg::GOAL_POSITION.address, &100i32.to_le_bytes())
            .unwrap();
        for _ in 0..30 {
            m.advance(0.001);
        }
        assert!((m.present_position() - 63).abs() <= 1, "{}", m.present_position());
        // Speed cap: 10 000 ticks away moves at most 5257 ticks/s × 0.1 s = 526 ticks in 0.1 s.
        m.write(reg::GOAL_POSITION.address, &10_000i32.to_le_bytes())
            .unwrap();
        let start = m.present_position();
        for _ in 0..100 {
            m.advance(0.001);
        }
        assert!(
            (m.present_position() - start - 526).abs() <= 1,
            "{}",
            m.present_position() - start
        );
    }

    #[test] // Bus Watchdog 5 × 20 ms = 100 ms: silent for 101 ms (not 99) stops the motor where it is and locks goals.
    fn bus_watchdog_stops_motion_after_silence() {
        let mut m = EmulatedMotor::new(1, 0, MotorModel::default());
        m.write(reg::OPERATING_MODE.address, &[4]).unwrap();
        m.write(reg::TORQUE_ENABLE.address, &[1]).unwrap();
        m.write(reg::BUS_WATCHDOG.address, &[5]).unwrap();
        m.write(reg::GOAL_POSITION.address, &100_000i32.to_le_bytes())
            .unwrap();
        for _ in 0..99 {
            m.advance(0.001);
        }
        assert!(!m.bus_watchdog_tripped(), "silent for 99 ms");
        m.advance(0.002);
        assert!(m.bus_watchdog_tripped());
        assert_eq!(m.goal_position(), m.present_position());
        assert_eq!(
            m.write(reg::GOAL_POSITION.address, &0i32.to_le_bytes()),
            Err(status_error::DATA_RANGE)
        );
        m.heard_packet();
        m.write(reg::BUS_WATCHDOG.address, &[0]).unwrap();
        assert_eq!(m.write(reg::GOAL_POSITION.address, &0i32.to_le_bytes()), Ok(()));
    }

    #[test]
    fn hardware_error_forces_torque_off_until_reboot() {
        let mut m = EmulatedMotor::new(2, 0, MotorModel::default());
        m.write(reg::TORQUE_ENABLE.address, &[1]).unwrap();
        m.raise_hardware_error(crate::xm430::hardware_error::OVERLOAD);
        assert!(!m.torque_enabled());
        assert_eq!(m.alert_bits(), status_error::ALERT);
        assert_eq!(
            m.write(reg::TORQUE_ENABLE.address, &[1]),
            Err(status_error::RESULT_FAIL)
        );
        m.reboot();
        assert_eq!(m.alert_bits(), 0);
        assert_eq!(m.write(reg::TORQUE_ENABLE.address, &[1]), Ok(()));
    }
}
