//! The operator's limits are the ceiling: what `softrod-real serve` was started with bounds every batch.
//!
//! A client's `hardware` object may only tighten a limit (less travel, current, speed, acceleration, shorter
//! watchdogs and reply timeouts, realtime pacing on, torque off) and may not choose the bus, the motors, the
//! calibration, the emulation, the position mode or the camera's files. A request that tries is refused with
//! the field and the operator's value.

use super::config::{CameraSource, HardwareConfig};

/// Checks a resolved client config against the operator's; the message names the field and the operator's value.
pub fn check_within_operator(client: &HardwareConfig, operator: &HardwareConfig) -> Result<(), String> {
    fixed("port", &client.port, &operator.port)?;
    fixed("emulate", &client.emulate, &operator.emulate)?;
    fixed("baud", &client.baud, &operator.baud)?;
    fixed("ids", &client.ids, &operator.ids)?;
    fixed("calibration", &client.calibration, &operator.calibration)?;
    fixed("spools", &client.spools, &operator.spools)?;
    fixed("position_mode", &client.position_mode, &operator.position_mode)?;
    fixed(
        "camera.intrinsics",
        &client.camera.intrinsics,
        &operator.camera.intrinsics,
    )?;
    fixed("camera.tracker", &client.camera.tracker, &operator.camera.tracker)?;
    if client.camera.source != CameraSource::None {
        fixed("camera.source", &client.camera.source, &operator.camera.source)?;
    }
    at_most(
        "max_travel_ticks",
        client.max_travel_ticks,
        operator.max_travel_ticks,
    )?;
    at_most("max_current_a", client.max_current_a, operator.max_current_a)?;
    at_most("max_speed_rpm", client.max_speed_rpm, operator.max_speed_rpm)?;
    at_most(
        "max_acceleration_rpm2",
        client.max_acceleration_rpm2,
        operator.max_acceleration_rpm2,
    )?;
    at_most("watchdog_ms", client.watchdog_ms, operator.watchdog_ms)?;
    at_most(
        "reply_timeout_ms",
        client.reply_timeout_ms,
        operator.reply_timeout_ms,
    )?;
    // 0 switches the motors' Bus Watchdog off: looser than any timeout, so only allowed if the operator's is off.
    if operator.motor_watchdog_ms > 0
        && (client.motor_watchdog_ms == 0 || client.motor_watchdog_ms > operator.motor_watchdog_ms)
    {
        return Err(refusal(
            "motor_watchdog_ms",
            client.motor_watchdog_ms,
            operator.motor_watchdog_ms,
            "a client may shorten the motors' Bus Watchdog, never lengthen or disable it (0)",
        ));
    }
    if operator.realtime && !client.realtime {
        return Err(refusal(
            "realtime",
            false,
            true,
            "a client may not turn wall-clock pacing off",
        ));
    }
    Ok(())
}

fn fixed<T: PartialEq + serde::Serialize>(field: &str, client: &T, operator: &T) -> Result<(), String> {
    if client == operator {
        return Ok(());
    }
    Err(refusal(
        field,
        json(client),
        json(operator),
        "only the operator chooses it (softrod-real serve flags)",
    ))
}

fn at_most<T: PartialOrd + std::fmt::Display>(field: &str, client: T, operator: T) -> Result<(), String> {
    // Anything but "less or equal" is refused, NaN (incomparable) included.
    if !matches!(
        client.partial_cmp(&operator),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    ) {
        return Err(refusal(
            field,
            &client,
            &operator,
            "a client may only tighten the operator's limit",
        ));
    }
    Ok(())
}

fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_else(|e| format!("<{e}>"))
}

fn refusal(
    field: &str,
    client: impl std::fmt::Display,
    operator: impl std::fmt::Display,
    why: &str,
) -> String {
    format!("hardware.{field} = {client} refused: the operator's value is {operator}; {why}")
}
