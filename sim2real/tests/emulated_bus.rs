//! The motor bus, safety layer and emulator end to end: the real dynamixel2 client opens the emulator's
//! pseudo-terminal by path and speaks protocol 2.0 to it. Each test states the behaviour it guards.
#![cfg(feature = "emulate")]

use softrod_sim2real::bus::{BusError, BusErrorKind, MotorBus};
use softrod_sim2real::emulated::MotorModel;
use softrod_sim2real::emulated::{EmulatedBus, EmulatorConfig};
use softrod_sim2real::safety::{PositionMode, SafeBus, SafetyError, SafetyLimits, TorquePermission, Trip};
use softrod_sim2real::xm430::{
    hardware_error, registers as reg, status_error, OperatingMode, MODEL_NUMBER_XM430_W210,
};
use std::time::{Duration, Instant};

const BAUD: u32 = 1_000_000;

fn emulator(ids: &[u8]) -> EmulatedBus {
    EmulatedBus::spawn(EmulatorConfig::new(ids, BAUD)).expect("emulator")
}

/// Generous reply timeout: a loaded CI machine may deschedule the emulator thread for tens of ms, which
/// the default 34 ms would report as a timeout. Tests of timeouts use dropped replies, not slowness.
const REPLY_TIMEOUT: Duration = Duration::from_millis(500);

fn open(emu: &EmulatedBus) -> MotorBus {
    let mut bus = MotorBus::open(emu.path(), BAUD).expect("open the emulated port");
    bus.set_reply_timeout(REPLY_TIMEOUT);
    bus
}

#[test] // A whole-bus broadcast scan and a small per-id scan both find exactly the emulated ids, with model and firmware.
fn scan_finds_exactly_the_emulated_motors() {
    let emu = emulator(&[1, 2, 3, 17]);
    let mut bus = open(&emu);
    let all = bus.scan(0..=252).unwrap();
    assert_eq!(all.iter().map(|m| m.id).collect::<Vec<_>>(), vec![1, 2, 3, 17]);
    assert!(all
        .iter()
        .all(|m| m.model_number == MODEL_NUMBER_XM430_W210 && m.firmware == 46));
    let few = bus.scan(2..=5).unwrap();
    assert_eq!(few.iter().map(|m| m.id).collect::<Vec<_>>(), vec![2, 3]);
    let info = bus.read_model_and_firmware(17).unwrap();
    assert_eq!((info.model_number, info.firmware), (1030, 46));
}

#[test] // The operating mode (EEPROM) changes only with torque off: the client refuses first, the motor refuses too.
fn mode_change_is_refused_with_torque_on() {
    let emu = emulator(&[1]);
    let mut bus = open(&emu);
    bus.set_operating_mode(1, OperatingMode::ExtendedPosition)
        .unwrap();
    assert_eq!(bus.operating_mode(1).unwrap(), OperatingMode::ExtendedPosition);
    bus.set_torque(&[1], true).unwrap();
    let e = bus.set_operating_mode(1, OperatingMode::Position).unwrap_err();
    assert_eq!(e.kind(), BusErrorKind::Sequence, "{e}");
    assert!(e.to_string().contains("torque is on"), "{e}");
    // Bypassing the client check, the motor answers with an access error (7).
    match bus.write_register(1, reg::OPERATING_MODE, 3).unwrap_err() {
        BusError::Motor {
            motor: 1,
            error_number: status_error::ACCESS,
            alert: false,
            ..
        } => {}
        other => panic!("expected an access error, got {other}"),
    }
    assert_eq!(
        emu.motor(1).unwrap().operating_mode,
        OperatingMode::ExtendedPosition.code()
    );
    bus.set_torque(&[1], false).unwrap();
    bus.set_operating_mode(1, OperatingMode::CurrentBasedPosition)
        .unwrap();
    bus.set_current_limit(1, 400).unwrap();
    assert_eq!(bus.read_register(1, reg::CURRENT_LIMIT).unwrap(), 400);
    bus.set_return_delay_time(1, 0).unwrap();
    assert_eq!(emu.motor(1).unwrap().return_delay, 0);
}

#[test] // Sync write of goals and sync read of positions (no profile, no load): the motors converge to within 2
        // ticks, no faster than the motor's 12 V no-load speed allows (20 000 ticks at 5257 ticks/s take
        // ≥ 3.80 s), well inside an 8 s deadline.
fn sync_write_and_read_reach_the_goals() {
    let mut cfg = EmulatorConfig::new(&[1, 2, 3], BAUD);
    cfg.model = MotorModel {
        load_current_per_tick: 0.0,
        ..MotorModel::default()
    };
    let emu = EmulatedBus::spawn(cfg).unwrap();
    let mut bus = open(&emu);
    let ids = [1, 2, 3];
    for id in ids {
        bus.set_operating_mode(id, OperatingMode::ExtendedPosition)
            .unwrap();
    }
    bus.set_torque(&ids, true).unwrap();
    let goals = [(1, 4096), (2, -3000), (3, 20_000)];
    bus.sync_write_goal_positions(&goals).unwrap();
    let start = Instant::now();
    let mut present = vec![0; 3];
    while start.elapsed() < Duration::from_secs(8) {
        present = bus.sync_read_present_positions(&ids).unwrap().values;
        if present.iter().zip(&goals).all(|(p, (_, g))| (p - g).abs() <= 2) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(present.len(), 3);
    assert!(
        start.elapsed() >= Duration::from_secs_f64(3.75),
        "faster than the speed cap: {:?}",
        start.elapsed()
    );
    for (p, (id, g)) in present.iter().zip(&goals) {
        assert!((p - g).abs() <= 2, "motor {id}: present {p}, goal {g}");
        assert_eq!(emu.motor(*id).unwrap().goal_ticks, *g); // ordered by the reads above
    }
    let currents = bus.sync_read_present_currents(&ids).unwrap().values;
    assert_eq!(currents.len(), 3);
    assert!(bus
        .sync_read_hardware_errors(&ids)
        .unwrap()
        .values
        .iter()
        .all(|&e| e == 0));
}

#[test] // A corrupted reply surfaces as a checksum error, a dropped one as a timeout; the bus works afterwards.
fn crc_errors_and_timeouts_have_their_own_kind() {
    let emu = emulator(&[1, 2]);
    let mut bus = open(&emu);
    emu.corrupt_next_replies(1);
    assert_eq!(bus.ping(1).unwrap_err().kind(), BusErrorKind::Checksum);
    emu.drop_next_replies(1);
    let t = bus.ping(2).unwrap_err();
    assert_eq!(t.kind(), BusErrorKind::Timeout, "{t}");
    assert!(t.to_string().contains("motor 2"), "{t}");
    // In a sync read, the missing first reply is reported against motor 1.
    emu.drop_next_replies(1);
    match bus.sync_read_present_positions(&[1, 2]).unwrap_err() {
        BusError::Timeout { motor: Some(1), .. } => {}
        other => panic!("expected a timeout of motor 1, got {other}"),
    }
    emu.corrupt_next_replies(1);
    assert_eq!(
        bus.sync_read_present_positions(&[1, 2]).unwrap_err().kind(),
        BusErrorKind::Checksum
    );
    assert_eq!(bus.ping(1).unwrap().id, 1);
}

#[test] // A missing port and a port held by another bus are refused with errors that name the port.
fn missing_and_busy_ports_are_clear_errors() {
    let e = MotorBus::open("/dev/softrod-no-such-port", BAUD).unwrap_err();
    assert_eq!(e.kind(), BusErrorKind::Open);
    assert!(
        e.to_string().contains("/dev/softrod-no-such-port") && e.to_string().contains("no such device"),
        "{e}"
    );
    let emu = emulator(&[1]);
    let _first = open(&emu);
    let busy = MotorBus::open(emu.path(), BAUD).unwrap_err();
    assert_eq!(busy.kind(), BusErrorKind::Busy, "{busy}");
    assert!(busy.to_string().contains(&emu.path().display().to_string()));
}

#[test] // A motor of another model is refused by name and number.
fn wrong_model_number_is_refused() {
    let mut cfg = EmulatorConfig::new(&[4], BAUD);
    cfg.model_number = 1020;
    let emu = EmulatedBus::spawn(cfg).unwrap();
    let mut bus = open(&emu);
    let e = bus.expect_model(4, MODEL_NUMBER_XM430_W210).unwrap_err();
    assert!(
        matches!(
            e,
            BusError::WrongModel {
                motor: 4,
                expected: 1030,
                found: 1020
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string().contains("XM430-W350") && e.to_string().contains("XM430-W210"),
        "{e}"
    );
}

fn safe_bus(
    emu: &EmulatedBus,
    ids: &[u8],
    permission: TorquePermission,
    watchdog: Option<Duration>,
) -> SafeBus {
    let limits = SafetyLimits::symmetric(ids, &vec![0; ids.len()], 5000);
    let mut arm = SafeBus::new(open(emu), ids, limits, permission, watchdog).unwrap();
    arm.set_position_mode(PositionMode::ExtendedPosition).unwrap();
    arm
}

#[test] // Without permission, torque is never enabled; a goal beyond the travel limit is refused before it is sent.
fn torque_needs_permission_and_limits_refuse_writes() {
    let emu = emulator(&[1, 2]);
    let mut denied = safe_bus(&emu, &[1, 2], TorquePermission::Denied, None);
    assert!(matches!(
        denied.enable_torque(),
        Err(SafetyError::TorqueNotPermitted)
    ));
    assert!(!emu.motor(1).unwrap().torque_enabled);
    drop(denied);
    let mut arm = safe_bus(&emu, &[1, 2], TorquePermission::Granted, None);
    arm.enable_torque().unwrap();
    let e = arm.write_goals(&[100, 5001]).unwrap_err();
    assert!(
        e.to_string().contains("5001") && e.to_string().contains("[-5000, 5000]"),
        "{e}"
    );
    // Sync write has no reply: a read afterwards is the round trip that orders it before the check.
    arm.read_positions().unwrap();
    assert_eq!(
        emu.motor(2).unwrap().goal_ticks,
        0,
        "a refused goal must not reach the motor"
    );
    arm.write_goals(&[100, -200]).unwrap();
    arm.read_positions().unwrap();
    assert_eq!(emu.motor(2).unwrap().goal_ticks, -200);
    drop(arm);
    assert!(
        !emu.motor(1).unwrap().torque_enabled && !emu.motor(2).unwrap().torque_enabled,
        "torque off on drop"
    );
}

#[test] // No command for longer than the watchdog timeout (200 ms) while torque is on: torque off, further commands refused.
fn watchdog_turns_torque_off() {
    let emu = emulator(&[1, 2, 3]);
    let mut arm = safe_bus(
        &emu,
        &[1, 2, 3],
        TorquePermission::Granted,
        Some(Duration::from_millis(200)),
    );
    arm.enable_torque().unwrap();
    for _ in 0..10 {
        arm.write_goals(&[10, 20, 30]).unwrap();
        std::thread::sleep(Duration::from_millis(20)); // fed every ~20 ms: must not fire
    }
    assert!(arm.trip().is_none());
    assert!(emu.motor(2).unwrap().torque_enabled);
    std::thread::sleep(Duration::from_millis(600));
    assert_eq!(arm.trip(), Some(Trip::Watchdog { timeout_ms: 200 }));
    for id in [1, 2, 3] {
        assert!(
            !emu.motor(id).unwrap().torque_enabled,
            "motor {id} still has torque"
        );
    }
    assert!(matches!(
        arm.write_goals(&[0, 0, 0]),
        Err(SafetyError::Tripped(Trip::Watchdog { .. }))
    ));
}

#[test] // A hardware error on one motor (alert bit) turns torque off on every motor and names the error.
fn hardware_error_bit_turns_torque_off() {
    let emu = emulator(&[1, 2, 3]);
    let mut arm = safe_bus(&emu, &[1, 2, 3], TorquePermission::Granted, None);
    arm.enable_torque().unwrap();
    arm.write_goals(&[100, 100, 100]).unwrap();
    assert_eq!(arm.read_positions().unwrap().len(), 3);
    emu.raise_hardware_error(2, hardware_error::OVERLOAD);
    match arm.read_positions().unwrap_err() {
        SafetyError::Tripped(Trip::HardwareError {
            motor: 2,
            status: hardware_error::OVERLOAD,
        }) => {}
        other => panic!("expected a hardware-error trip, got {other}"),
    }
    for id in [1, 2, 3] {
        assert!(
            !emu.motor(id).unwrap().torque_enabled,
            "motor {id} still has torque"
        );
    }
    drop(arm);
    // Reboot clears the error; torque can be enabled again.
    let mut bus = open(&emu);
    assert_eq!(bus.sync_read_hardware_errors(&[2]).unwrap().alerting, vec![2]);
    bus.reboot(2).unwrap();
    std::thread::sleep(Duration::from_millis(20));
    assert_eq!(
        bus.sync_read_hardware_errors(&[2]).unwrap(),
        softrod_sim2real::bus::SyncReading {
            values: vec![0],
            alerting: vec![]
        }
    );
    bus.set_torque(&[2], true).unwrap();
}

#[test] // The motors' Bus Watchdog (100 ms) stops motion when the host goes silent, and is disarmed on drop.
fn motor_bus_watchdog_stops_a_silent_host() {
    let emu = emulator(&[1]);
    let mut arm = safe_bus(&emu, &[1], TorquePermission::Granted, None);
    arm.arm_motor_watchdog(Duration::from_millis(100)).unwrap();
    arm.enable_torque().unwrap();
    arm.write_goals(&[5000]).unwrap(); // ~1.3 s of travel at the 60 rev/min profile
    std::thread::sleep(Duration::from_millis(400));
    let stopped = emu.motor(1).unwrap();
    assert!(
        stopped.present_ticks < 4000,
        "still moved to {}",
        stopped.present_ticks
    );
    // It holds where it stopped (within the P loop's droop against the emulated spring, < 1 % of the displacement).
    std::thread::sleep(Duration::from_millis(100));
    let holding = emu.motor(1).unwrap();
    assert!(
        (holding.present_ticks - stopped.goal_ticks).abs() <= 2 && holding.goal_ticks == stopped.goal_ticks,
        "{stopped:?} then {holding:?}"
    );
    // Goals are locked (the motor refuses them with a data range error; sync write has no reply to show it).
    let held = emu.motor(1).unwrap().goal_ticks;
    arm.write_goals(&[10]).unwrap();
    arm.read_positions().unwrap();
    assert_eq!(emu.motor(1).unwrap().goal_ticks, held, "a locked goal changed");
    assert!(
        emu.motor(1).unwrap().torque_enabled,
        "the Bus Watchdog leaves torque on"
    );
    drop(arm);
    let mut bus = open(&emu);
    assert_eq!(
        bus.read_register(1, reg::BUS_WATCHDOG).unwrap(),
        0,
        "disarmed on drop"
    );
}

#[test] // The profile and, in current-based mode, the current cap reach the motors before torque comes on; the
        // goal is the present position, so torque holds the arm where it is.
fn profile_and_current_cap_are_written_before_torque() {
    let mut cfg = EmulatorConfig::new(&[1, 2], BAUD);
    cfg.initial_ticks = vec![300, -200];
    let emu = EmulatedBus::spawn(cfg).unwrap();
    let mut limits = SafetyLimits::symmetric(&[1, 2], &[0, 0], 5000);
    limits.max_current_a = 0.5;
    let (velocity, acceleration) = (limits.profile.velocity_raw, limits.profile.acceleration_raw);
    let mut arm = SafeBus::new(open(&emu), &[1, 2], limits, TorquePermission::Granted, None).unwrap();
    assert!(
        matches!(arm.enable_torque(), Err(SafetyError::Config(m)) if m.contains("position mode")),
        "torque without a position mode"
    );
    arm.set_position_mode(PositionMode::CurrentBased).unwrap();
    arm.enable_torque().unwrap();
    for (id, start) in [(1, 300), (2, -200)] {
        let r = |register| emu.register(id, register).unwrap();
        assert_eq!(
            r(reg::OPERATING_MODE),
            u32::from(OperatingMode::CurrentBasedPosition.code())
        );
        assert_eq!(
            (r(reg::PROFILE_VELOCITY), r(reg::PROFILE_ACCELERATION)),
            (velocity, acceleration)
        );
        // 0.5 A / 2.69 mA = 185.9 counts, rounded down so the motor never exceeds the limit.
        assert_eq!((r(reg::CURRENT_LIMIT), r(reg::GOAL_CURRENT)), (185, 185));
        assert_eq!(emu.motor(id).unwrap().goal_ticks, start);
    }
    assert!(matches!(
        arm.set_position_mode(PositionMode::ExtendedPosition),
        Err(SafetyError::Config(_))
    ));
}

#[test] // A torque-off that fails (the line was cut) is reported as such, never as "torque turned off"; once the
        // line is back, shutdown turns torque off and succeeds.
fn failed_torque_off_is_an_error() {
    let emu = emulator(&[1, 2]);
    let mut arm = safe_bus(&emu, &[1, 2], TorquePermission::Granted, None);
    arm.enable_torque().unwrap();
    emu.set_disconnected(true);
    let e = arm.read_positions().unwrap_err();
    match &e {
        SafetyError::TorqueOffFailed {
            after: Some(Trip::BusFault(_)),
            ..
        } => {}
        other => panic!("expected a failed torque-off, got {other}"),
    }
    let msg = e.to_string();
    assert!(
        msg.contains("turning torque off FAILED") && !msg.contains("torque turned off"),
        "{msg}"
    );
    assert!(
        emu.motor(1).unwrap().torque_enabled,
        "the truth: torque is still on"
    );
    // Later commands keep saying so.
    assert!(matches!(
        arm.write_goals(&[0, 0]),
        Err(SafetyError::TorqueOffFailed { .. })
    ));
    emu.set_disconnected(false);
    arm.shutdown().unwrap();
    assert!(!emu.motor(1).unwrap().torque_enabled && !emu.motor(2).unwrap().torque_enabled);
}
