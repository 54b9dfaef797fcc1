//! Raw register units ↔ SI (e-manual, XM430-W210 "Specifications" and the register descriptions).

use std::f64::consts::TAU;

/// Encoder ticks per output revolution (e-manual: resolution 4096 pulse/rev, 0.088 deg per tick).
pub const TICKS_PER_REV: i32 = 4096;

/// Smallest Goal Position in extended position mode (e-manual, "Goal Position(116)": −1,048,575).
pub const EXTENDED_POSITION_MIN_TICKS: i32 = -1_048_575;

/// Largest Goal Position in extended position mode (e-manual, "Goal Position(116)": 1,048,575, i.e. ±256 rev).
pub const EXTENDED_POSITION_MAX_TICKS: i32 = 1_048_575;

/// Amperes per Present Current / Goal Current / Current Limit count (e-manual: 2.69 mA).
pub const CURRENT_UNIT_A: f64 = 2.69e-3;

/// Rev/min per Profile Velocity / Velocity Limit / Present Velocity count (e-manual: 0.229 rev/min).
pub const VELOCITY_UNIT_RPM: f64 = 0.229;

/// Rev/min² per Profile Acceleration count, velocity-based profile (e-manual, "Profile Acceleration(108)": 214.577).
pub const ACCELERATION_UNIT_RPM2: f64 = 214.577;

/// Largest Profile Velocity and Profile Acceleration value (e-manual: 0 ~ 32,767; 0 means no limit).
pub const PROFILE_MAX_RAW: u32 = 32_767;

/// The XM430's factory baud rate (Baud Rate(8) = 1): what every `--baud` defaults to.
pub const FACTORY_BAUD: u32 = 57_600;

/// Factory Current Limit (address 38) of an XM430-W210: 1193 counts ≈ 3.21 A (e-manual, "Current Limit(38)").
pub const CURRENT_LIMIT_MAX_RAW: u16 = 1193;

/// Seconds per Return Delay Time count (e-manual, "Return Delay Time(9)": 2 µs; default 250 = 500 µs).
pub const RETURN_DELAY_UNIT_S: f64 = 2e-6;

/// Seconds per Bus Watchdog count (e-manual, "Bus Watchdog(98)": 20 ms, values 1..=127).
pub const BUS_WATCHDOG_UNIT_S: f64 = 0.020;

/// Output shaft angle of a tick count, in radians.
pub fn ticks_to_rad(ticks: i32) -> f64 {
    f64::from(ticks) * TAU / f64::from(TICKS_PER_REV)
}

/// Nearest tick count of an angle in radians (saturates at the i32 range; callers check limits).
pub fn rad_to_ticks(angle_rad: f64) -> i32 {
    (angle_rad * f64::from(TICKS_PER_REV) / TAU).round() as i32
}

/// Present Current (signed 16-bit register) in amperes.
pub fn current_raw_to_a(raw: i16) -> f64 {
    f64::from(raw) * CURRENT_UNIT_A
}

/// Current in amperes as the nearest register count, `None` if it is negative, not finite or above `u16::MAX`.
pub fn current_a_to_raw(current_a: f64) -> Option<u16> {
    let raw = (current_a / CURRENT_UNIT_A).round();
    (current_a.is_finite() && (0.0..=f64::from(u16::MAX)).contains(&raw)).then_some(raw as u16)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // A quarter turn is 1024 ticks; 0.088 deg per tick (e-manual) → 1 tick = 1.534e-3 rad.
    fn ticks_and_radians() {
        assert_eq!(rad_to_ticks(TAU / 4.0), 1024);
        assert_eq!(rad_to_ticks(-TAU), -4096);
        assert!((ticks_to_rad(1) - 1.533_980_8e-3).abs() < 1e-9);
        assert_eq!(rad_to_ticks(ticks_to_rad(-12_345)), -12_345);
    }

    #[test] // 1193 counts × 2.69 mA = 3.209 A, the e-manual's Current Limit default.
    fn current_units() {
        assert!((current_raw_to_a(1193) - 3.209_17).abs() < 1e-9);
        assert!((current_raw_to_a(-100) + 0.269).abs() < 1e-12);
        assert_eq!(current_a_to_raw(3.20917), Some(1193));
        assert_eq!(current_a_to_raw(-0.1), None);
        assert_eq!(current_a_to_raw(f64::NAN), None);
    }
}
