//! The configuration of `softrod/RealArm-v0`: the simulated task's `TaskConfig` (same keys, same overrides)
//! plus a `hardware` object (bus, zero calibration, camera, limits, torque permission).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use softrod_core::env::EnvError;
use softrod_core::registry;
use softrod_core::task::TaskConfig;

use crate::safety::PositionMode;
use crate::xm430::{SpoolDirection, TendonSpool};

/// The registered id of the real arm.
pub const REAL_ARM_V0: &str = "softrod/RealArm-v0";
/// The simulated task whose defaults, spaces and model the real arm reuses.
pub const MODEL_TASK: &str = registry::GRAV_COMP_V0;
/// Default effective spool radius (m): the 10 mm pulley of docs/hardware.md.
pub const DEFAULT_SPOOL_RADIUS_M: f64 = 0.010;

/// Where the camera frames come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CameraSource {
    /// No camera: tracking fields stay masked (status `no_camera`).
    #[default]
    None,
    /// A V4L2 device `/dev/video<index>` (needs `intrinsics`).
    Device(i32),
    /// The digital twin of the emulated bus rendered by the synthetic camera (only with `emulate`).
    Synthetic,
}

/// Camera settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// The source.
    pub source: CameraSource,
    /// Camera calibration JSON (`softrod-real calibrate-camera --out`); the synthetic source uses its own
    /// ideal 1080p intrinsics when absent.
    pub intrinsics: Option<PathBuf>,
    /// Tracker config JSON (`model_from_base_marker`, corner refinement); the synthetic source sets
    /// `model_from_base_marker` from its scene.
    pub tracker: Option<PathBuf>,
    /// Marker side (m). Default 0.015 (thesis).
    pub marker_side_m: f64,
    /// Track a frame every this many steps (the tracker costs tens of ms per 1080p frame); between frames
    /// the last tracked positions are reported with their age.
    pub every_steps: u32,
    /// Largest age of a device frame (s) before it counts as stale and the markers are masked.
    pub max_frame_age_s: f64,
    /// Synthetic source only: pixel noise σ (grey levels) of the rendered frames.
    pub noise_sigma: f64,
    /// Synthetic source only: marker ids left out of the images (an occluded or lost marker).
    pub hidden_markers: Vec<u32>,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            source: CameraSource::None,
            intrinsics: None,
            tracker: None,
            marker_side_m: crate::markers::DEFAULT_MARKER_SIDE_M,
            every_steps: 1,
            max_frame_age_s: 0.2,
            noise_sigma: 2.0,
            hidden_markers: Vec::new(),
        }
    }
}

/// Bus, calibration, limits and safety of the arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HardwareConfig {
    /// Serial port of the U2D2 (e.g. /dev/ttyUSB0); ignored with `emulate`.
    pub port: Option<PathBuf>,
    /// Run an emulated XM430 bus on a pty (with the digital twin) instead of opening `port`.
    pub emulate: bool,
    /// Baud rate. Default 57600 (XM430 factory default).
    pub baud: u32,
    /// Reply timeout beyond the transfer time (ms).
    pub reply_timeout_ms: u64,
    /// Motor ids in tendon order. Default 1, 2, 3.
    pub ids: Vec<u8>,
    /// Zero calibration file (`softrod-real calibrate`); without it (emulation only) the zeros are the
    /// motors' positions at make time and the spools are `spools`.
    pub calibration: Option<PathBuf>,
    /// Spools used without a calibration file, one per id.
    pub spools: Vec<TendonSpool>,
    /// How the motors hold a goal: `current_based` (mode 5: the motor caps its own current at
    /// `max_current_a`) or `extended_position` (mode 4: only the host checks the current).
    pub position_mode: PositionMode,
    /// Goals may be at most this far from the zero (ticks).
    pub max_travel_ticks: i32,
    /// Current limit (A): the motors' Current Limit and Goal Current in mode 5; above it the host turns torque off.
    pub max_current_a: f64,
    /// Profile Velocity: the fastest a motor approaches a goal (rev/min at the horn).
    pub max_speed_rpm: f64,
    /// Profile Acceleration: the largest acceleration towards a goal (rev/min²).
    pub max_acceleration_rpm2: f64,
    /// Host watchdog: torque off if no command for this long (ms). Default 500.
    pub watchdog_ms: u64,
    /// The motors' own Bus Watchdog (ms, 20..=2540, 0 = off). Default 1000.
    pub motor_watchdog_ms: u64,
    /// Allow torque. Only honoured if the server was started with `--enable-torque`.
    pub enable_torque: bool,
    /// Pace steps to the wall clock (one control period each). Default true.
    pub realtime: bool,
    /// The camera.
    pub camera: CameraConfig,
}

impl Default for HardwareConfig {
    fn default() -> Self {
        let spool = TendonSpool {
            radius_m: DEFAULT_SPOOL_RADIUS_M,
            direction: SpoolDirection::WindOnPositive,
        };
        Self {
            port: None,
            emulate: false,
            baud: crate::xm430::FACTORY_BAUD,
            reply_timeout_ms: crate::bus::DEFAULT_REPLY_TIMEOUT.as_millis() as u64,
            ids: vec![1, 2, 3],
            calibration: None,
            spools: vec![spool; 3],
            position_mode: PositionMode::default(),
            max_travel_ticks: 8192,
            max_current_a: crate::safety::DEFAULT_MAX_CURRENT_A,
            max_speed_rpm: crate::safety::DEFAULT_MAX_SPEED_RPM,
            max_acceleration_rpm2: crate::safety::DEFAULT_MAX_ACCELERATION_RPM2,
            watchdog_ms: 500,
            motor_watchdog_ms: 1000,
            enable_torque: false,
            realtime: true,
            camera: CameraConfig::default(),
        }
    }
}

impl HardwareConfig {
    /// Checks the fields against each other; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if !self.emulate && self.port.is_none() {
            return Err("hardware.port: a serial port is needed unless hardware.emulate is true".into());
        }
        if self.ids.is_empty() {
            return Err("hardware.ids: at least one motor id".into());
        }
        if self.calibration.is_none() {
            if !self.emulate {
                return Err("hardware.calibration: the real arm needs a zero calibration file (softrod-real calibrate)".into());
            }
            if self.spools.len() != self.ids.len() {
                return Err(format!(
                    "hardware.spools: {} spools for {} motor ids",
                    self.spools.len(),
                    self.ids.len()
                ));
            }
        }
        if self.max_travel_ticks <= 0 {
            return Err("hardware.max_travel_ticks must be > 0".into());
        }
        if !(self.max_current_a.is_finite() && self.max_current_a > 0.0) {
            return Err("hardware.max_current_a must be a positive number of amperes".into());
        }
        if self.watchdog_ms == 0 {
            return Err("hardware.watchdog_ms must be > 0".into());
        }
        crate::safety::MotionProfile::from_limits(self.max_speed_rpm, self.max_acceleration_rpm2)
            .map_err(|e| format!("hardware.{e}"))?;
        if self.motor_watchdog_ms != 0 && !(20..=2540).contains(&self.motor_watchdog_ms) {
            return Err("hardware.motor_watchdog_ms must be 0 (off) or 20..=2540".into());
        }
        let c = &self.camera;
        if c.every_steps == 0 {
            return Err("hardware.camera.every_steps must be >= 1".into());
        }
        if !(c.marker_side_m.is_finite() && c.marker_side_m > 0.0) {
            return Err("hardware.camera.marker_side_m must be positive".into());
        }
        if !(c.max_frame_age_s.is_finite() && c.max_frame_age_s > 0.0) {
            return Err("hardware.camera.max_frame_age_s must be positive".into());
        }
        if c.source == CameraSource::Synthetic && !self.emulate {
            return Err(
                "hardware.camera.source = synthetic films the digital twin: it needs hardware.emulate".into(),
            );
        }
        if matches!(c.source, CameraSource::Device(_)) && c.intrinsics.is_none() {
            return Err("hardware.camera.intrinsics: a camera device needs its calibration (softrod-real calibrate-camera)".into());
        }
        Ok(())
    }
}

impl HardwareConfig {
    /// The safety limits of these settings around the motors' zeros `centers` (ticks, one per id).
    pub fn safety_limits(&self, centers: &[i32]) -> Result<crate::safety::SafetyLimits, String> {
        let mut limits = crate::safety::SafetyLimits::symmetric(&self.ids, centers, self.max_travel_ticks);
        limits.max_current_a = self.max_current_a;
        limits.profile =
            crate::safety::MotionProfile::from_limits(self.max_speed_rpm, self.max_acceleration_rpm2)
                .map_err(|e| format!("hardware.{e}"))?;
        Ok(limits)
    }
}

/// The full config of one real-arm batch.
#[derive(Debug, Clone, PartialEq)]
pub struct RealArmConfig {
    /// The model task's config (the spaces and the model are those of the simulated task with it).
    pub task: TaskConfig,
    /// The hardware.
    pub hardware: HardwareConfig,
}

impl RealArmConfig {
    /// Splits `overrides` (a JSON object or null) into task keys, merged over the model task's defaults,
    /// and `hardware`, merged over `hardware_defaults` (the server's command line), which are the ceiling
    /// ([`super::ceiling`]: a client may only tighten them). `torque_allowed`: the server's
    /// `--enable-torque`; a client can ask for torque only where the operator allowed it.
    pub fn resolve(
        overrides: &serde_json::Value,
        hardware_defaults: &HardwareConfig,
        torque_allowed: bool,
    ) -> Result<Self, EnvError> {
        let invalid = |m: String| EnvError::InvalidConfig(m);
        let mut task_overrides = match overrides {
            serde_json::Value::Null => serde_json::Map::new(),
            serde_json::Value::Object(m) => m.clone(),
            other => return Err(invalid(format!("config must be a JSON object, got {other}"))),
        };
        let hardware_json = task_overrides.remove("hardware");
        let task = registry::default_config(MODEL_TASK)?
            .with_overrides(&serde_json::Value::Object(task_overrides))
            .map_err(|e| invalid(e.to_string()))?;
        let mut hw = serde_json::to_value(hardware_defaults).map_err(|e| invalid(e.to_string()))?;
        if let Some(h) = hardware_json {
            if !h.is_object() {
                return Err(invalid("hardware must be a JSON object".into()));
            }
            merge(&mut hw, &h);
        }
        let hardware: HardwareConfig =
            serde_json::from_value(hw).map_err(|e| invalid(format!("hardware: {e}")))?;
        super::ceiling::check_within_operator(&hardware, hardware_defaults).map_err(invalid)?;
        if hardware.enable_torque && !torque_allowed {
            return Err(invalid(
                "hardware.enable_torque: the server was not started with --enable-torque".into(),
            ));
        }
        hardware.validate().map_err(invalid)?;
        Ok(Self { task, hardware })
    }

    /// The resolved config as one JSON object (task keys plus `hardware`), for the spec.
    pub fn to_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.task).expect("task config serializes");
        if let Some(m) = v.as_object_mut() {
            m.insert(
                "hardware".into(),
                serde_json::to_value(&self.hardware).expect("hardware config serializes"),
            );
        }
        v
    }
}

fn merge(base: &mut serde_json::Value, over: &serde_json::Value) {
    match (base, over) {
        (serde_json::Value::Object(b), serde_json::Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn emulated() -> HardwareConfig {
        HardwareConfig {
            emulate: true,
            ..HardwareConfig::default()
        }
    }

    #[test]
    fn task_keys_and_hardware_split() {
        let c = RealArmConfig::resolve(
            &json!({"episode_s": 1.0, "hardware": {"max_travel_ticks": 100}}),
            &emulated(),
            false,
        )
        .unwrap();
        assert_eq!(c.task.episode_s, 1.0);
        assert_eq!(c.hardware.max_travel_ticks, 100);
        assert!(c.hardware.emulate);
    }

    #[test]
    fn unknown_keys_and_torque_without_permission_are_refused() {
        let e = RealArmConfig::resolve(&json!({"hardware": {"prot": "x"}}), &emulated(), false).unwrap_err();
        assert!(e.to_string().contains("prot"), "{e}");
        let e = RealArmConfig::resolve(&json!({"hardware": {"enable_torque": true}}), &emulated(), false)
            .unwrap_err();
        assert!(e.to_string().contains("--enable-torque"), "{e}");
        let e = RealArmConfig::resolve(&json!({}), &HardwareConfig::default(), false).unwrap_err();
        assert!(e.to_string().contains("hardware.port"), "{e}");
    }

    /// The operator's ceiling for the refusal tests: emulated, torque allowed, a real-looking port and files.
    fn operator() -> HardwareConfig {
        let mut hw = HardwareConfig {
            emulate: true,
            port: Some("/dev/ttyUSB0".into()),
            calibration: None,
            enable_torque: true,
            ..HardwareConfig::default()
        };
        hw.camera.source = CameraSource::Synthetic;
        hw
    }

    /// Resolves a client `hardware` object over [`operator`] and returns the refusal message.
    fn refused(hardware: serde_json::Value) -> String {
        match RealArmConfig::resolve(&json!({ "hardware": hardware }), &operator(), true) {
            Err(EnvError::InvalidConfig(m)) => m,
            other => panic!("{hardware} was not refused as invalid_config: {other:?}"),
        }
    }

    fn assert_names(msg: &str, field: &str, operator_value: &str) {
        assert!(
            msg.contains(&format!("hardware.{field}"))
                && msg.contains(&format!("operator's value is {operator_value}")),
            "{msg}"
        );
    }

    #[test] // Each limit may be tightened, never widened: travel, current, speed, acceleration, watchdogs, timeout.
    fn limits_can_only_be_tightened() {
        let cases: [(&str, serde_json::Value, &str); 7] = [
            ("max_travel_ticks", json!(2_000_000_000), "8192"),
            ("max_current_a", json!(100.0), "0.5"),
            ("max_speed_rpm", json!(1000.0), "60"),
            ("max_acceleration_rpm2", json!(1e6), "36000"),
            ("watchdog_ms", json!(600_000), "500"),
            ("reply_timeout_ms", json!(60_000), "34"),
            ("motor_watchdog_ms", json!(2540), "1000"),
        ];
        for (field, value, operator_value) in cases {
            assert_names(&refused(json!({ field: value })), field, operator_value);
        }
        let tighter = RealArmConfig::resolve(
            &json!({"hardware": {"max_travel_ticks": 100, "max_current_a": 0.2, "max_speed_rpm": 10.0,
                                 "max_acceleration_rpm2": 1000.0, "watchdog_ms": 100, "reply_timeout_ms": 20,
                                 "motor_watchdog_ms": 100}}),
            &operator(),
            true,
        )
        .unwrap()
        .hardware;
        assert_eq!(
            (
                tighter.max_travel_ticks,
                tighter.max_current_a,
                tighter.watchdog_ms,
                tighter.motor_watchdog_ms
            ),
            (100, 0.2, 100, 100)
        );
    }

    #[test] // Bus Watchdog 0 switches it off: a loosening, refused while the operator's is armed.
    fn motor_watchdog_cannot_be_disabled() {
        assert_names(
            &refused(json!({"motor_watchdog_ms": 0})),
            "motor_watchdog_ms",
            "1000",
        );
        let mut off = operator();
        off.motor_watchdog_ms = 0;
        let c = RealArmConfig::resolve(&json!({"hardware": {"motor_watchdog_ms": 200}}), &off, true).unwrap();
        assert_eq!(c.hardware.motor_watchdog_ms, 200);
    }

    #[test] // The bus, motors, calibration, emulation, mode and camera files are the operator's alone.
    fn operator_only_fields_are_refused() {
        let cases: [(&str, serde_json::Value, &str); 8] = [
            ("port", json!("/dev/ttyUSB1"), "\"/dev/ttyUSB0\""),
            ("emulate", json!(false), "true"),
            ("calibration", json!("/tmp/other-zero.json"), "null"),
            ("baud", json!(1_000_000), "57600"),
            ("ids", json!([4, 5, 6]), "[1,2,3]"),
            ("position_mode", json!("extended_position"), "\"current_based\""),
            (
                "spools",
                json!([{"radius_m": 0.001, "direction": "wind_on_negative"}, {"radius_m": 0.01, "direction": "wind_on_positive"}, {"radius_m": 0.01, "direction": "wind_on_positive"}]),
                "[{",
            ),
            ("realtime", json!(false), "true"),
        ];
        for (field, value, operator_value) in cases {
            assert_names(&refused(json!({ field: value })), field, operator_value);
        }
        assert_names(
            &refused(json!({"camera": {"intrinsics": "/etc/passwd"}})),
            "camera.intrinsics",
            "null",
        );
        assert_names(
            &refused(json!({"camera": {"source": {"device": 3}}})),
            "camera.source",
            "\"synthetic\"",
        );
        // Turning the camera off is allowed, and so is asking for what the operator set.
        let c = RealArmConfig::resolve(
            &json!({"hardware": {"camera": {"source": "none"}, "emulate": true, "ids": [1, 2, 3]}}),
            &operator(),
            true,
        )
        .unwrap();
        assert_eq!(c.hardware.camera.source, CameraSource::None);
    }
}
