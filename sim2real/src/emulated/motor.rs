//! One emulated XM430-W210: a control table with the motor's access rules, and a motion model of the motor
//! behind it: the firmware's velocity-based profile (trapezoidal, rectangular or step, as selected by Profile
//! Velocity 112 and Profile Acceleration 108; e-manual, "What is the Profile"), its P position loop driving
//! the PWM (Position P Gain 84, KPP = P/128 PWM counts per tick), in current-based position mode the current
//! clamp at Goal Current (102, ≤ Current Limit 38), and a DC motor with its gearbox referred to the horn
//! (J·ω̇ = k_t·I − τ_load, I = (V − k_e·ω)/R) driving a tendon spring.

use crate::xm430::{
    registers as reg, status_error, Access, OperatingMode, Register, ACCELERATION_UNIT_RPM2, CURRENT_UNIT_A,
    MODEL_NUMBER_XM430_W210, PROFILE_MAX_RAW, TICKS_PER_REV, VELOCITY_UNIT_RPM,
};

/// Firmware Version the emulated motors report.
pub const EMULATED_FIRMWARE: u8 = 46;

/// XM430-W210 no-load speed at 12 V: 77 rev/min (e-manual, "Specifications") = 5257 ticks/s.
pub const NO_LOAD_SPEED_TICKS_PER_S: f64 = 77.0 / 60.0 * 4096.0;

/// Bus Watchdog value after it fired (the e-manual's −1).
pub const BUS_WATCHDOG_TRIPPED: u8 = 0xFF;

/// Largest integration step of the motion model, s (the closed loop's fastest time scale is ~10 ms).
const MAX_SUBSTEP_S: f64 = 2.5e-4;

/// Radians per tick.
const RAD_PER_TICK: f64 = std::f64::consts::TAU / TICKS_PER_REV as f64;

/// Full-scale PWM (Goal/Present PWM counts = 100 %; e-manual, "PWM Limit(36)": 885 × 0.113 %).
const PWM_FULL_SCALE: f64 = 885.0;

/// The motor and its load, referred to the horn (the XM430-W210 at 12 V, e-manual "Specifications").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorModel {
    /// Torque constant, N·m/A: stall torque 3.0 N·m at the 2.3 A stall current.
    pub torque_constant_nm_per_a: f64,
    /// Winding resistance, Ω: 12 V drives the 2.3 A stall current.
    pub resistance_ohm: f64,
    /// Back-EMF constant, V·s/rad: what leaves the 77 rev/min no-load speed at 12 V with the friction below.
    pub back_emf_v_s_per_rad: f64,
    /// Viscous friction of motor and gear, N·m·s/rad. Not published: taken as a no-load current of 0.13 A
    /// at the no-load speed (b = k_t·0.13 A / ω₀). It damps the motor when current-limited (mode 5).
    pub friction_nm_s_per_rad: f64,
    /// Inertia (the rotor through the 212.6:1 gear), kg·m². Not published; 4e-3 gives a mechanical time
    /// constant J·R/(k_t·k_e) of 11 ms, typical of such geared servos.
    pub inertia_kg_m2: f64,
    /// The load: a tendon spring drawing this much Present Current per tick of displacement from the
    /// power-on position, counts/tick (0.05: 4000 ticks hold 200 counts = 0.54 A).
    pub load_current_per_tick: f64,
}

impl Default for MotorModel {
    fn default() -> Self {
        let (stall_a, no_load_a, supply_v) = (2.3, 0.13, 12.0);
        let no_load_rad_s = NO_LOAD_SPEED_TICKS_PER_S * RAD_PER_TICK;
        let (k_t, r) = (3.0 / stall_a, supply_v / stall_a);
        Self {
            torque_constant_nm_per_a: k_t,
            resistance_ohm: r,
            back_emf_v_s_per_rad: (supply_v - no_load_a * r) / no_load_rad_s,
            friction_nm_s_per_rad: k_t * no_load_a / no_load_rad_s,
            inertia_kg_m2: 4e-3,
            load_current_per_tick: 0.05,
        }
    }
}

/// The profile generator's state: the desired trajectory the position loop follows (ticks, ticks/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Trajectory {
    position: f64,
    velocity: f64,
}

/// An emulated motor.
#[derive(Debug, Clone)]
pub struct EmulatedMotor {
    table: [u8; reg::CONTROL_TABLE_LEN],
    /// Continuous position, ticks (the register holds its rounding).
    position_ticks: f64,
    /// Velocity, ticks/s.
    velocity_ticks_per_s: f64,
    /// Motor current, A.
    current_a: f64,
    /// Position at power-on: the spring's rest position.
    rest_ticks: f64,
    trajectory: Trajectory,
    model: MotorModel,
    /// Seconds without an instruction packet while torque was on, for the Bus Watchdog.
    silent_s: f64,
}

impl EmulatedMotor {
    /// A motor with factory defaults, id `id`, at `position_ticks`.
    pub fn new(id: u8, position_ticks: i32, model: MotorModel) -> Self {
        let mut m = Self {
            table: [0; reg::CONTROL_TABLE_LEN],
            position_ticks: f64::from(position_ticks),
            velocity_ticks_per_s: 0.0,
            current_a: 0.0,
            rest_ticks: f64::from(position_ticks),
            trajectory: Trajectory {
                position: f64::from(position_ticks),
                velocity: 0.0,
            },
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
        self.put(reg::MOVING_THRESHOLD, 10);
        self.put(reg::CURRENT_LIMIT, 1193);
        self.put(reg::VELOCITY_LIMIT, 330);
        self.put(reg::MAX_POSITION_LIMIT, 4095);
        self.put(reg::SHUTDOWN, 52);
        self.put(reg::STATUS_RETURN_LEVEL, 2);
        self.put(reg::POSITION_P_GAIN, 800);
        self.put(reg::GOAL_CURRENT, 1193);
        self.put(reg::PRESENT_INPUT_VOLTAGE, 120);
        self.put(reg::PRESENT_TEMPERATURE, 30);
        self.velocity_ticks_per_s = 0.0;
        self.current_a = 0.0;
        self.sync_registers();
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
            if OperatingMode::from_code(mode as u8).is_none() {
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
        if let Some(goal) = value_in(address, data, reg::GOAL_CURRENT) {
            if self.bus_watchdog_tripped() {
                return Err(status_error::DATA_RANGE);
            }
            if i32::from(goal as u16 as i16).unsigned_abs() > self.get(reg::CURRENT_LIMIT) {
                return Err(status_error::DATA_LIMIT);
            }
        }
        if let Some(limit) = value_in(address, data, reg::CURRENT_LIMIT) {
            if limit > u32::from(crate::xm430::CURRENT_LIMIT_MAX_RAW) {
                return Err(status_error::DATA_LIMIT);
            }
        }
        for r in [reg::PROFILE_ACCELERATION, reg::PROFILE_VELOCITY] {
            if value_in(address, data, r).is_some_and(|v| v > PROFILE_MAX_RAW) {
                return Err(status_error::DATA_LIMIT);
            }
        }
        let torque_was_on = self.torque_enabled();
        let a = usize::from(address);
        self.table[a..a + data.len()].copy_from_slice(data);
        if !torque_was_on && self.torque_enabled() {
            // Torque on: the profile starts from rest at the present position.
            self.trajectory = Trajectory {
                position: self.position_ticks,
                velocity: 0.0,
            };
            self.silent_s = 0.0;
        }
        let (limit, goal_current) = (
            self.get(reg::CURRENT_LIMIT),
            i32::from(self.get(reg::GOAL_CURRENT) as u16 as i16),
        );
        if goal_current.unsigned_abs() > limit {
            // A lower Current Limit (EEPROM, torque off) bounds Goal Current too.
            self.put(reg::GOAL_CURRENT, (goal_current.signum() * limit as i32) as u32);
        }
        Ok(())
    }

    fn goal_in_range(&self, goal: i32) -> bool {
        use crate::xm430::{EXTENDED_POSITION_MAX_TICKS, EXTENDED_POSITION_MIN_TICKS};
        match OperatingMode::from_code(self.get(reg::OPERATING_MODE) as u8) {
            Some(OperatingMode::Position) => (self.get(reg::MIN_POSITION_LIMIT) as i32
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

    /// Advances the motion model by `dt_s` seconds (in sub-steps of at most 0.25 ms).
    pub fn advance(&mut self, dt_s: f64) {
        let dt_s = dt_s.clamp(0.0, 1.0);
        // Bus Watchdog (e-manual, "Bus Watchdog(98)"): while torque is on, 1..=127 × 20 ms without a packet
        // stops the motor (the profile's acceleration and velocity applied as 0) and locks the goal values.
        // Torque stays on: the motor holds where it stopped.
        if self.torque_enabled() {
            self.silent_s += dt_s;
        }
        let watchdog = self.get(reg::BUS_WATCHDOG);
        if (1..=127).contains(&watchdog)
            && self.silent_s > f64::from(watchdog) * crate::xm430::BUS_WATCHDOG_UNIT_S
        {
            self.put(reg::BUS_WATCHDOG, u32::from(BUS_WATCHDOG_TRIPPED));
            self.put(reg::GOAL_POSITION, (self.position_ticks.round() as i32) as u32);
            self.trajectory = Trajectory {
                position: self.position_ticks.round(),
                velocity: 0.0,
            };
        }
        let steps = (dt_s / MAX_SUBSTEP_S).ceil().max(1.0);
        let h = dt_s / steps;
        if h > 0.0 {
            for _ in 0..steps as usize {
                self.substep(h);
            }
        }
        self.sync_registers();
    }

    /// The mode, if it is one of the position modes this model drives.
    fn position_mode(&self) -> Option<OperatingMode> {
        OperatingMode::from_code(self.get(reg::OPERATING_MODE) as u8).filter(|m| {
            matches!(
                m,
                OperatingMode::Position
                    | OperatingMode::ExtendedPosition
                    | OperatingMode::CurrentBasedPosition
            )
        })
    }

    /// One integration step: profile, position loop, current (clamped in mode 5), motor dynamics.
    fn substep(&mut self, h: f64) {
        let Some(mode) = self.position_mode().filter(|_| self.torque_enabled()) else {
            // Torque off (or a mode not modelled): no drive; the 212.6:1 gear holds the horn against the spring.
            self.velocity_ticks_per_s = 0.0;
            self.current_a = 0.0;
            return;
        };
        self.advance_profile(h);
        let m = self.model;
        let supply_v = f64::from(self.get(reg::PRESENT_INPUT_VOLTAGE)) * 0.1;
        let max_v = supply_v * f64::from(self.get(reg::PWM_LIMIT)) / PWM_FULL_SCALE;
        let kpp = f64::from(self.get(reg::POSITION_P_GAIN)) / 128.0; // PWM counts per tick of error
        let error_ticks = self.trajectory.position - self.position_ticks;
        let omega = self.velocity_ticks_per_s * RAD_PER_TICK;
        let back_emf = m.back_emf_v_s_per_rad * omega;
        let command_v = (kpp * error_ticks / PWM_FULL_SCALE * supply_v).clamp(-max_v, max_v);
        let mut current = (command_v - back_emf) / m.resistance_ohm;
        if mode == OperatingMode::CurrentBasedPosition {
            let goal_a = f64::from(self.get(reg::GOAL_CURRENT) as u16 as i16).abs() * CURRENT_UNIT_A;
            // The current loop holds |I| ≤ Goal Current, within what the PWM limit can drive.
            let lo = ((-max_v - back_emf) / m.resistance_ohm).max(-goal_a);
            let hi = ((max_v - back_emf) / m.resistance_ohm).min(goal_a);
            current = current.clamp(lo.min(hi), hi.max(lo));
        }
        let load_a = (self.position_ticks - self.rest_ticks) * m.load_current_per_tick * CURRENT_UNIT_A;
        let torque = m.torque_constant_nm_per_a * (current - load_a) - m.friction_nm_s_per_rad * omega;
        // Semi-implicit Euler: velocity first, then position with the new velocity.
        self.velocity_ticks_per_s += torque / m.inertia_kg_m2 * h / RAD_PER_TICK;
        self.position_ticks += self.velocity_ticks_per_s * h;
        self.current_a = current;
    }

    /// The velocity-based profile (e-manual, "What is the Profile"): Profile Velocity 0 is a step; Profile
    /// Acceleration 0 a rectangular profile at Profile Velocity; both set a trapezoid (a triangle when the
    /// move is short). A new goal keeps the present desired velocity (velocity override).
    fn advance_profile(&mut self, h: f64) {
        let goal = f64::from(self.goal_position());
        let v_max =
            f64::from(self.get(reg::PROFILE_VELOCITY)) * VELOCITY_UNIT_RPM / 60.0 * TICKS_PER_REV as f64;
        let a_max = f64::from(self.get(reg::PROFILE_ACCELERATION)) * ACCELERATION_UNIT_RPM2 / 3600.0
            * TICKS_PER_REV as f64;
        let t = &mut self.trajectory;
        let d = goal - t.position;
        if v_max == 0.0 {
            *t = Trajectory {
                position: goal,
                velocity: 0.0,
            };
            return;
        }
        let wanted = if a_max == 0.0 {
            d.signum() * v_max.min(d.abs() / h)
        } else {
            // The fastest velocity from which a stop at the goal is still possible, capped at v_max.
            let v = d.signum() * v_max.min((2.0 * a_max * d.abs()).sqrt());
            t.velocity + (v - t.velocity).clamp(-a_max * h, a_max * h)
        };
        t.velocity = wanted;
        t.position += wanted * h;
        if (goal - t.position) * d <= 0.0 {
            // Reached (or stepped past) the goal: stop on it.
            *t = Trajectory {
                position: goal,
                velocity: 0.0,
            };
        }
    }

    fn sync_registers(&mut self) {
        self.put(reg::PRESENT_POSITION, (self.position_ticks.round() as i32) as u32);
        let ticks_to_counts = 60.0 / TICKS_PER_REV as f64 / VELOCITY_UNIT_RPM;
        self.put(
            reg::PRESENT_VELOCITY,
            ((self.velocity_ticks_per_s * ticks_to_counts).round() as i32) as u32,
        );
        self.put(
            reg::VELOCITY_TRAJECTORY,
            ((self.trajectory.velocity * ticks_to_counts).round() as i32) as u32,
        );
        self.put(
            reg::POSITION_TRAJECTORY,
            (self.trajectory.position.round() as i32) as u32,
        );
        let moving =
            (self.velocity_ticks_per_s * ticks_to_counts).abs() > f64::from(self.get(reg::MOVING_THRESHOLD));
        self.put(reg::MOVING, u32::from(moving));
        let counts = (self.current_a / CURRENT_UNIT_A)
            .round()
            .clamp(-32_768.0, 32_767.0);
        self.put(reg::PRESENT_CURRENT, u32::from(counts as i16 as u16));
    }

    /// Present Current in counts.
    pub fn present_current(&self) -> i16 {
        self.get(reg::PRESENT_CURRENT) as u16 as i16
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

    /// A motor in `mode` with torque on, no spring unless `spring`, profile `(velocity, acceleration)` counts.
    fn driven(mode: OperatingMode, profile: (u32, u32), spring: f64) -> EmulatedMotor {
        let model = MotorModel {
            load_current_per_tick: spring,
            ..MotorModel::default()
        };
        let mut m = EmulatedMotor::new(1, 0, model);
        m.write(reg::OPERATING_MODE.address, &[mode.code()]).unwrap();
        m.write(reg::PROFILE_VELOCITY.address, &profile.0.to_le_bytes())
            .unwrap();
        m.write(reg::PROFILE_ACCELERATION.address, &profile.1.to_le_bytes())
            .unwrap();
        m.write(reg::TORQUE_ENABLE.address, &[1]).unwrap();
        m
    }

    /// Runs `seconds` in 1 ms steps; returns the largest |Present Current| seen, A.
    fn run(m: &mut EmulatedMotor, seconds: f64) -> f64 {
        let mut peak: f64 = 0.0;
        for _ in 0..(seconds * 1000.0).round() as usize {
            m.advance(1e-3);
            m.heard_packet();
            peak = peak.max(f64::from(m.present_current()).abs() * CURRENT_UNIT_A);
        }
        peak
    }

    #[test] // Profile Velocity 262 (60.0 rev/min = 4096 ticks/s) and Profile Acceleration 167 (35 834 rev/min² =
            // 40 771 ticks/s²): t1 = 64·262/167 ms = 100.4 ms (e-manual). The trajectory of a 4096-tick move is
            // a t²/2 = 51 ticks at 50 ms, v·(t − t1/2) = 2252 ticks at 600 ms, and arrives at d/v + t1 = 1.100 s.
    fn trapezoidal_profile_matches_the_e_manual() {
        let mut m = driven(OperatingMode::ExtendedPosition, (262, 167), 0.0);
        m.write(reg::GOAL_POSITION.address, &4096i32.to_le_bytes())
            .unwrap();
        let trajectory = |m: &EmulatedMotor| m.get(reg::POSITION_TRAJECTORY) as i32;
        run(&mut m, 0.050);
        assert!((trajectory(&m) - 51).abs() <= 2, "{}", trajectory(&m));
        run(&mut m, 0.550);
        assert!((trajectory(&m) - 2252).abs() <= 5, "{}", trajectory(&m));
        assert_eq!(
            m.get(reg::VELOCITY_TRAJECTORY),
            262,
            "cruising at Profile Velocity"
        );
        // Arrival within 10 ms of 1.100 s (the braking curve v = √(2·a·d) is sampled every 0.25 ms).
        run(&mut m, 0.490);
        assert!(trajectory(&m) < 4096, "arrived early: {}", trajectory(&m));
        run(&mut m, 0.020);
        assert_eq!(trajectory(&m), 4096);
        // The horn follows within the P loop's lag and settles on the goal (no spring, no droop).
        run(&mut m, 0.5);
        assert!(
            (m.present_position() - 4096).abs() <= 1,
            "{}",
            m.present_position()
        );
    }

    #[test] // Without a profile (step instruction) the P loop saturates the PWM: the start draws nearly the 2.3 A
            // stall current. With the profile the current is the acceleration's, J·a/k_t = 4e-3 · 62.5 / 1.304
            // = 0.19 A, plus the loop's transient: well under the 0.5 A default limit.
    fn the_profile_bounds_the_current_of_a_large_goal() {
        let mut step = driven(OperatingMode::ExtendedPosition, (0, 0), 0.0);
        step.write(reg::GOAL_POSITION.address, &3000i32.to_le_bytes())
            .unwrap();
        let peak_step = run(&mut step, 1.5);
        assert!(peak_step > 2.0, "step: {peak_step} A");
        let mut profiled = driven(OperatingMode::ExtendedPosition, (262, 167), 0.0);
        profiled
            .write(reg::GOAL_POSITION.address, &3000i32.to_le_bytes())
            .unwrap();
        let peak = run(&mut profiled, 1.5);
        assert!((0.15..0.3).contains(&peak), "profiled: {peak} A");
        assert!((profiled.present_position() - 3000).abs() <= 1);
    }

    #[test] // Mode 5 with Goal Current 185 counts (0.498 A) against a spring of 0.05 counts/tick: the motor stops
            // where the spring needs 185 counts (3700 ticks), short of an 8000-tick goal, and never draws more.
    fn current_based_mode_caps_the_current_at_goal_current() {
        let mut m = driven(OperatingMode::CurrentBasedPosition, (262, 167), 0.05);
        m.write(reg::GOAL_CURRENT.address, &185u16.to_le_bytes()).unwrap();
        m.write(reg::GOAL_POSITION.address, &8000i32.to_le_bytes())
            .unwrap();
        let peak = run(&mut m, 3.0);
        assert!(peak <= 185.0 * CURRENT_UNIT_A + 1e-12, "{peak} A");
        assert!(
            (m.present_position() - 3700).abs() <= 5,
            "{}",
            m.present_position()
        );
        assert_eq!(m.present_current(), 185);
        // The same in mode 4 reaches the goal, drawing what the spring needs (400 counts = 1.08 A).
        let mut m4 = driven(OperatingMode::ExtendedPosition, (262, 167), 0.05);
        m4.write(reg::GOAL_POSITION.address, &8000i32.to_le_bytes())
            .unwrap();
        run(&mut m4, 3.0);
        assert!(
            (m4.present_position() - 8000).abs() < 100,
            "{}",
            m4.present_position()
        );
        assert!(m4.present_current() > 380, "{}", m4.present_current());
        // Goal Current above Current Limit is refused, as on the motor.
        assert_eq!(
            m.write(reg::GOAL_CURRENT.address, &1194u16.to_le_bytes()),
            Err(status_error::DATA_LIMIT)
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
        let stopped_at = m.goal_position();
        assert!(
            (m.present_position() - stopped_at).abs() < 20,
            "the goal is where it stopped"
        );
        // Torque stays on: the motor brakes (the profile is dropped) and holds near where it stopped.
        for _ in 0..300 {
            m.advance(0.001);
        }
        assert!(m.torque_enabled(), "the Bus Watchdog leaves torque on");
        assert!(
            (m.present_position() - stopped_at).abs() < 300,
            "{} vs {stopped_at}",
            m.present_position()
        );
        assert_eq!(m.get(reg::MOVING), 0);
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
