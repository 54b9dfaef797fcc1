//! The same bus checks on the real arm, behind the `real-arm` feature (off by default and in CI):
//! `SOFTROD_PORT=/dev/ttyUSB0 SOFTROD_BAUD=57600 SOFTROD_IDS=1,2,3 cargo test --release -p softrod-sim2real --features real-arm --test real_arm`
//! These tests never enable torque: they scan, read, and check the torque-off EEPROM sequence.
#![cfg(feature = "real-arm")]

use softrod_sim2real::bus::{BusErrorKind, MotorBus};
use softrod_sim2real::xm430::{OperatingMode, MODEL_NUMBER_XM430_W210};

fn setup() -> (MotorBus, Vec<u8>) {
    let port = std::env::var("SOFTROD_PORT").expect("set SOFTROD_PORT to the U2D2 port, e.g. /dev/ttyUSB0");
    let baud = std::env::var("SOFTROD_BAUD").map_or(softrod_sim2real::xm430::FACTORY_BAUD, |b| {
        b.parse().expect("SOFTROD_BAUD must be a number")
    });
    let ids = std::env::var("SOFTROD_IDS")
        .unwrap_or_else(|_| "1,2,3".into())
        .split(',')
        .map(|s| s.trim().parse().expect("SOFTROD_IDS must be comma-separated ids"))
        .collect();
    (MotorBus::open(port, baud).expect("open the U2D2"), ids)
}

#[test] // Every configured id answers as an XM430-W210, and nothing else is on the bus.
fn scan_finds_the_arm() {
    let (mut bus, ids) = setup();
    let found = bus.scan(0..=252).unwrap();
    assert_eq!(found.iter().map(|m| m.id).collect::<Vec<_>>(), ids);
    assert!(found.iter().all(|m| m.model_number == MODEL_NUMBER_XM430_W210));
}

#[test] // With torque off the mode can be set and read back; positions and currents read without errors.
fn torque_off_configuration_and_reads() {
    let (mut bus, ids) = setup();
    bus.set_torque(&ids, false).unwrap();
    for &id in &ids {
        bus.set_operating_mode(id, OperatingMode::ExtendedPosition)
            .unwrap();
        assert_eq!(bus.operating_mode(id).unwrap(), OperatingMode::ExtendedPosition);
    }
    assert_eq!(
        bus.sync_read_present_positions(&ids).unwrap().values.len(),
        ids.len()
    );
    assert_eq!(
        bus.sync_read_present_currents(&ids).unwrap().values.len(),
        ids.len()
    );
    assert!(bus
        .sync_read_hardware_errors(&ids)
        .unwrap()
        .values
        .iter()
        .all(|&e| e == 0));
    // A second opener is refused while this one holds the port.
    let port = std::env::var("SOFTROD_PORT").unwrap();
    assert_eq!(
        MotorBus::open(port, bus.baud()).unwrap_err().kind(),
        BusErrorKind::Busy
    );
}
