//! The `softrod-real` binary against an emulated bus: what an operator types, and what they see.

use softrod_sim2real::emulated::{EmulatedBus, EmulatorConfig};
use softrod_sim2real::xm430::OperatingMode;
use std::process::{Command, Output};
use std::time::Duration;

/// Reply timeout for the emulated bus: generous, so that a loaded CI machine descheduling the emulator
/// thread for tens of ms does not turn into a spurious timeout.
const REPLY_TIMEOUT_MS: &str = "500";

fn softrod_real(args: &[&str]) -> Output {
    let mut args: Vec<&str> = args.to_vec();
    if args.contains(&"--port") {
        args.extend(["--reply-timeout-ms", REPLY_TIMEOUT_MS]);
    }
    Command::new(env!("CARGO_BIN_EXE_softrod-real"))
        .args(args)
        .output()
        .expect("run softrod-real")
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

#[test] // `scan --json` lists exactly the emulated motors with model number, name and firmware.
fn scan_prints_the_motors() {
    let emu = EmulatedBus::spawn(EmulatorConfig::new(&[1, 2, 3], 57_600)).unwrap();
    let port = emu.path().to_str().unwrap().to_string();
    let doc = json(&softrod_real(&[
        "scan", "--port", &port, "--baud", "57600", "--json",
    ]));
    let motors = doc["motors"].as_array().unwrap();
    assert_eq!(motors.len(), 3);
    for (m, id) in motors.iter().zip([1, 2, 3]) {
        assert_eq!(m["id"], id);
        assert_eq!(m["model_number"], 1030);
        assert_eq!(m["model"], "XM430-W210");
        assert_eq!(m["firmware"], 46);
    }
}

#[test] // `hold` without --enable-torque refuses and writes nothing: torque stays off, the mode stays at the default.
fn hold_refuses_without_enable_torque() {
    let emu = EmulatedBus::spawn(EmulatorConfig::new(&[1, 2, 3], 57_600)).unwrap();
    let port = emu.path().to_str().unwrap().to_string();
    let out = softrod_real(&[
        "hold",
        "--port",
        &port,
        "--ids",
        "1,2,3",
        "--ticks",
        "100,200,300",
        "--seconds",
        "1",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--enable-torque"), "{err}");
    let m = emu.motor(1).unwrap();
    assert!(!m.torque_enabled);
    assert_eq!(m.operating_mode, OperatingMode::Position.code());
    assert_eq!(emu.packets_seen(), 0);
}

#[test] // `hold --enable-torque` sets extended position mode, reaches the goals within 10 ticks, then turns torque off.
fn hold_reaches_the_goals_and_turns_torque_off() {
    let emu = EmulatedBus::spawn(EmulatorConfig::new(&[1, 2, 3], 1_000_000)).unwrap();
    let port = emu.path().to_str().unwrap().to_string();
    let out = softrod_real(&[
        "hold",
        "--port",
        &port,
        "--baud",
        "1000000",
        "--ids",
        "1,2,3",
        "--ticks",
        "1500,-2500,-40",
        "--enable-torque",
        "--seconds",
        "5",
        "--json",
    ]);
    let doc = json(&out);
    assert_eq!(doc["reached"], true);
    for (p, g) in doc["present_ticks"]
        .as_array()
        .unwrap()
        .iter()
        .zip([1500, -2500, -40])
    {
        assert!((p.as_i64().unwrap() - g).abs() <= 10, "present {p}, goal {g}");
    }
    for id in [1, 2, 3] {
        let m = emu.motor(id).unwrap();
        assert!(!m.torque_enabled, "motor {id} left with torque on");
        assert_eq!(m.operating_mode, OperatingMode::ExtendedPosition.code());
    }
}

#[test] // A goal beyond the travel limit is refused with the limit and the value, before torque comes on.
fn hold_refuses_goals_beyond_travel() {
    let emu = EmulatedBus::spawn(EmulatorConfig::new(&[1], 57_600)).unwrap();
    let port = emu.path().to_str().unwrap().to_string();
    let out = softrod_real(&[
        "hold",
        "--port",
        &port,
        "--ids",
        "1",
        "--ticks",
        "9000",
        "--enable-torque",
        "--seconds",
        "1",
        "--max-travel-ticks",
        "4096",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("9000") && err.contains("[-4096, 4096]"), "{err}");
    assert_eq!(emu.motor(1).unwrap().goal_ticks, 0);
    assert!(!emu.motor(1).unwrap().torque_enabled);
}

#[test] // A wrong model number and a missing port are named in the error.
fn hold_names_wrong_models_and_missing_ports() {
    let mut cfg = EmulatorConfig::new(&[1], 57_600);
    cfg.model_number = 1060;
    let emu = EmulatedBus::spawn(cfg).unwrap();
    let port = emu.path().to_str().unwrap().to_string();
    let out = softrod_real(&[
        "hold",
        "--port",
        &port,
        "--ids",
        "1",
        "--ticks",
        "10",
        "--enable-torque",
        "--seconds",
        "1",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("model 1060 (XL430-W250), expected 1030 (XM430-W210)"),
        "{err}"
    );
    let out = softrod_real(&["scan", "--port", "/dev/softrod-missing"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("cannot open serial port /dev/softrod-missing"),
        "{err}"
    );
}

#[test] // Ctrl-C (SIGINT) during a hold: the process stops, says so, and leaves torque off.
fn ctrl_c_turns_torque_off() {
    let emu = EmulatedBus::spawn(EmulatorConfig::new(&[1], 57_600)).unwrap();
    let port = emu.path().to_str().unwrap().to_string();
    // 200 000 ticks at the 5257 ticks/s speed cap take 38 s: still moving when interrupted.
    let child = Command::new(env!("CARGO_BIN_EXE_softrod-real"))
        .args([
            "hold",
            "--port",
            &port,
            "--ids",
            "1",
            "--ticks",
            "200000",
            "--enable-torque",
            "--seconds",
            "30",
            "--max-travel-ticks",
            "300000",
            "--reply-timeout-ms",
            REPLY_TIMEOUT_MS,
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    while !emu.motor(1).unwrap().torque_enabled {
        assert!(std::time::Instant::now() < deadline, "torque never came on");
        std::thread::sleep(Duration::from_millis(10));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("interrupted (Ctrl-C); torque turned off"),
        "{err}"
    );
    assert!(!emu.motor(1).unwrap().torque_enabled);
}

#[test] // `bench` prints one JSON document with a positive cycle rate per baud rate.
fn bench_prints_json() {
    let doc = json(&softrod_real(&[
        "bench",
        "--cycles",
        "50",
        "--bauds",
        "57600,1000000",
    ]));
    let results = doc["results"].as_array().unwrap();
    assert_eq!(results.len(), 2);
    assert_eq!(results[1]["baud"], 1_000_000);
    assert!(results
        .iter()
        .all(|r| r["cycles_per_s"].as_f64().unwrap() > 0.0 && r["bytes_per_cycle"] == 91));
}

#[test] // `calibrate` records the present positions as zeros; `hold --calibration` centres the travel limits on them.
fn calibrate_writes_a_file_that_hold_uses() {
    let mut cfg = EmulatorConfig::new(&[1, 2], 1_000_000);
    cfg.initial_ticks = vec![5000, -7000];
    let emu = EmulatedBus::spawn(cfg).unwrap();
    let port = emu.path().to_str().unwrap().to_string();
    let file = std::env::temp_dir().join(format!("softrod-cli-calib-{}.json", std::process::id()));
    let file_s = file.to_str().unwrap();
    let out = softrod_real(&[
        "calibrate",
        "--port",
        &port,
        "--ids",
        "1,2",
        "--spool-radius-m",
        "0.01",
        "--directions",
        "+,-",
        "--out",
        file_s,
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let c = softrod_sim2real::calib::Calibration::load(&file).unwrap();
    assert_eq!(
        c.motors.iter().map(|m| m.zero_ticks).collect::<Vec<_>>(),
        vec![5000, -7000]
    );
    // 5000 + 4096 is within 4096 of the zero; 5000 − 4097 is not.
    let hold = |ticks: &str| {
        softrod_real(&[
            "hold",
            "--port",
            &port,
            "--ids",
            "1,2",
            "--ticks",
            ticks,
            "--enable-torque",
            "--seconds",
            "3",
            "--max-travel-ticks",
            "4096",
            "--calibration",
            file_s,
            "--max-current-a",
            "1.0",
            "--json",
        ])
    };
    assert_eq!(json(&hold("9096,-7000"))["reached"], true);
    let refused = hold("903,-7000");
    assert!(
        String::from_utf8_lossy(&refused.stderr).contains("[904, 9096]"),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    let _ = std::fs::remove_file(&file);
}

#[test] // The emulator's spring load draws 0.05 counts/tick: 4000 ticks out is 200 counts = 0.538 A, above the
        // default 0.5 A tension limit, so hold stops, names value and limit, and leaves torque off.
fn hold_trips_on_the_current_limit() {
    let emu = EmulatedBus::spawn(EmulatorConfig::new(&[1], 57_600)).unwrap();
    let port = emu.path().to_str().unwrap().to_string();
    let out = softrod_real(&[
        "hold",
        "--port",
        &port,
        "--ids",
        "1",
        "--ticks",
        "4000",
        "--enable-torque",
        "--seconds",
        "5",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("above the current (tension) limit 0.500 A; torque turned off"),
        "{err}"
    );
    assert!(!emu.motor(1).unwrap().torque_enabled);
}
