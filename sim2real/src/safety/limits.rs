//! Travel and current (tension) limits, checked before every write and after every read.

use crate::xm430::{
    current_raw_to_a, OperatingMode, ACCELERATION_UNIT_RPM2, CURRENT_LIMIT_MAX_RAW, CURRENT_UNIT_A,
    PROFILE_MAX_RAW, VELOCITY_UNIT_RPM,
};

/// Travel window of one motor, ticks (inclusive).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TravelLimit {
    /// Motor id.
    pub id: u8,
    /// Smallest allowed Goal Position, ticks.
    pub min_ticks: i32,
    /// Largest allowed Goal Position, ticks.
    pub max_ticks: i32,
}

/// A limit that a command or a reading broke.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LimitViolation {
    /// A goal outside the travel window.
    #[error("goal {value} ticks for motor {id} is outside its travel limit [{min}, {max}] ticks")]
    Travel {
        /// Motor id.
        id: u8,
        /// The refused goal, ticks.
        value: i32,
        /// Lower limit, ticks.
        min: i32,
        /// Upper limit, ticks.
        max: i32,
    },
    /// A motor with no travel limit configured.
    #[error("motor {id} has no travel limit configured; refusing to command it")]
    Unlimited {
        /// Motor id.
        id: u8,
    },
    /// A current above the tension limit.
    #[error("motor {id} draws {value_a:.3} A, above the current (tension) limit {limit_a:.3} A")]
    Current {
        /// Motor id.
        id: u8,
        /// Measured |current|, A.
        value_a: f64,
        /// Limit, A.
        limit_a: f64,
    },
}

/// How a motor holds its goal (docs/hardware.md, "Safety": why current-based is the default).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum PositionMode {
    /// Operating Mode 5: multi-turn position control whose current the motor itself caps at Goal Current
    /// (≤ Current Limit), also when the host is gone.
    #[default]
    CurrentBased,
    /// Operating Mode 4: multi-turn position control; only the host's reads check the current.
    ExtendedPosition,
}

impl PositionMode {
    /// The Operating Mode register value.
    pub const fn operating_mode(self) -> OperatingMode {
        match self {
            Self::CurrentBased => OperatingMode::CurrentBasedPosition,
            Self::ExtendedPosition => OperatingMode::ExtendedPosition,
        }
    }
}

/// The trapezoidal profile every goal is approached with (velocity-based profile, Drive Mode bit 2 = 0):
/// Profile Velocity (112) and Profile Acceleration (108) counts, both ≥ 1 (0 would mean no limit).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionProfile {
    /// Profile Velocity, 0.229 rev/min counts.
    pub velocity_raw: u32,
    /// Profile Acceleration, 214.577 rev/min² counts.
    pub acceleration_raw: u32,
}

impl MotionProfile {
    /// The largest profile within `max_speed_rpm` and `max_acceleration_rpm2` (counts rounded down, so the
    /// motor never exceeds the limits). Refuses limits below one count or above the register's range.
    pub fn from_limits(max_speed_rpm: f64, max_acceleration_rpm2: f64) -> Result<Self, String> {
        let count = |name: &str, value: f64, unit: f64, unit_name: &str| {
            let raw = (value / unit).floor();
            if !(value.is_finite() && (1.0..=f64::from(PROFILE_MAX_RAW)).contains(&raw)) {
                return Err(format!(
                    "{name} = {value} must be between one count ({unit} {unit_name}; 0 would mean no limit) and {} {unit_name}",
                    f64::from(PROFILE_MAX_RAW) * unit
                ));
            }
            Ok(raw as u32)
        };
        Ok(Self {
            velocity_raw: count("max_speed_rpm", max_speed_rpm, VELOCITY_UNIT_RPM, "rev/min")?,
            acceleration_raw: count(
                "max_acceleration_rpm2",
                max_acceleration_rpm2,
                ACCELERATION_UNIT_RPM2,
                "rev/min²",
            )?,
        })
    }
}

/// Default Profile Velocity limit, rev/min at the horn: 60 rev/min is 63 mm/s of tendon on a 10 mm spool,
/// under the XM430-W210's 77 rev/min no-load speed at 12 V, so the profile (not the supply) sets the speed.
pub const DEFAULT_MAX_SPEED_RPM: f64 = 60.0;

/// Default Profile Acceleration limit, rev/min²: 36 000 rev/min² = 10 rev/s², full speed in 0.1 s.
pub const DEFAULT_MAX_ACCELERATION_RPM2: f64 = 36_000.0;

/// The limits of one arm.
///
/// Tendon tension is watched through motor current: at the spool, T ≈ k_t·I / r (k_t the torque constant),
/// so a current cap is a tension cap; `max_current_a` is compared with |Present Current| and, in
/// current-based position mode, is also the motors' own Current Limit and Goal Current.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyLimits {
    /// Travel window per motor.
    pub travel: Vec<TravelLimit>,
    /// Largest allowed |Present Current|, A.
    pub max_current_a: f64,
    /// The profile written before torque goes on.
    pub profile: MotionProfile,
}

/// Default current cap, A. The thesis (Table IV) gives the XM430-W210 stall torque as 3.0 N·m at 2.3 A, i.e.
/// k_t ≈ 1.3 N·m/A, so 0.5 A is ≈ 0.65 N·m at the horn, ≈ 65 N of tendon tension on a 10 mm spool (less the
/// no-load current): far above the few newtons the thesis task needs, well below what tears a silicone
/// rod's tendon anchors. Set it per arm (`--max-current-a`).
pub const DEFAULT_MAX_CURRENT_A: f64 = 0.5;

impl SafetyLimits {
    /// The same travel window `center ± half_range_ticks` for every motor, and the default current cap.
    pub fn symmetric(ids: &[u8], center_ticks: &[i32], half_range_ticks: i32) -> Self {
        let travel = ids
            .iter()
            .zip(center_ticks)
            .map(|(&id, &c)| TravelLimit {
                id,
                min_ticks: c.saturating_sub(half_range_ticks),
                max_ticks: c.saturating_add(half_range_ticks),
            })
            .collect();
        Self {
            travel,
            max_current_a: DEFAULT_MAX_CURRENT_A,
            profile: MotionProfile::from_limits(DEFAULT_MAX_SPEED_RPM, DEFAULT_MAX_ACCELERATION_RPM2)
                .expect("the default profile is within the registers"),
        }
    }

    /// The current cap as Current Limit / Goal Current counts (rounded down, at most the XM430-W210's 1193).
    pub fn current_limit_raw(&self) -> u16 {
        // The 1e-9 keeps an exact multiple of the unit (e.g. 372 × 2.69 mA) from rounding down one count.
        let counts = (self.max_current_a / CURRENT_UNIT_A + 1e-9).floor();
        counts.clamp(0.0, f64::from(CURRENT_LIMIT_MAX_RAW)) as u16
    }

    /// Checks the limits themselves: windows ordered, current cap of at least one count, profile within range.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.max_current_a.is_finite() && self.max_current_a >= CURRENT_UNIT_A) {
            return Err(format!(
                "current limit must be a positive number of amperes (at least one {CURRENT_UNIT_A} A count), got {}",
                self.max_current_a
            ));
        }
        let p = self.profile;
        if !((1..=PROFILE_MAX_RAW).contains(&p.velocity_raw)
            && (1..=PROFILE_MAX_RAW).contains(&p.acceleration_raw))
        {
            return Err(format!(
                "profile counts {p:?} must be within 1..={PROFILE_MAX_RAW} (0 means no limit)"
            ));
        }
        for t in &self.travel {
            if t.min_ticks > t.max_ticks {
                return Err(format!(
                    "travel limit of motor {} has min {} > max {}",
                    t.id, t.min_ticks, t.max_ticks
                ));
            }
        }
        Ok(())
    }

    /// Refuses any goal outside its motor's window (or for a motor without one).
    pub fn check_goals(&self, goals: &[(u8, i32)]) -> Result<(), LimitViolation> {
        for &(id, value) in goals {
            let t = self
                .travel
                .iter()
                .find(|t| t.id == id)
                .ok_or(LimitViolation::Unlimited { id })?;
            if !(t.min_ticks..=t.max_ticks).contains(&value) {
                return Err(LimitViolation::Travel {
                    id,
                    value,
                    min: t.min_ticks,
                    max: t.max_ticks,
                });
            }
        }
        Ok(())
    }

    /// Refuses any |current| above the cap; `currents` are raw 2.69 mA counts.
    pub fn check_currents(&self, currents: &[(u8, i16)]) -> Result<(), LimitViolation> {
        for &(id, raw) in currents {
            let value_a = current_raw_to_a(raw).abs();
            // Compare in counts-resolution: a reading exactly at the cap is allowed.
            if value_a > self.max_current_a + CURRENT_UNIT_A / 2.0 {
                return Err(LimitViolation::Current {
                    id,
                    value_a,
                    limit_a: self.max_current_a,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn travel_limits_refuse_with_limit_and_value() {
        let limits = SafetyLimits::symmetric(&[1, 2], &[1000, -500], 2048);
        assert_eq!(limits.check_goals(&[(1, 3048), (2, -2548)]), Ok(()));
        assert_eq!(
            limits.check_goals(&[(1, 3049)]),
            Err(LimitViolation::Travel {
                id: 1,
                value: 3049,
                min: -1048,
                max: 3048
            })
        );
        assert_eq!(
            limits.check_goals(&[(3, 0)]),
            Err(LimitViolation::Unlimited { id: 3 })
        );
        let msg = limits.check_goals(&[(2, -2549)]).unwrap_err().to_string();
        assert!(msg.contains("-2549") && msg.contains("[-2548, 1548]"), "{msg}");
    }

    #[test] // 60 rev/min / 0.229 = 262.0 → 262 counts; 36 000 rev/min² / 214.577 = 167.8 → 167 (rounded down).
    fn profile_counts_never_exceed_the_limits() {
        let p = MotionProfile::from_limits(60.0, 36_000.0).unwrap();
        assert_eq!((p.velocity_raw, p.acceleration_raw), (262, 167));
        assert!(MotionProfile::from_limits(0.2, 36_000.0)
            .unwrap_err()
            .contains("max_speed_rpm"));
        assert!(MotionProfile::from_limits(60.0, f64::NAN).is_err());
        assert!(
            MotionProfile::from_limits(1e4, 1e3).is_err(),
            "above 32 767 counts"
        );
        let mut l = SafetyLimits::symmetric(&[1], &[0], 10);
        l.max_current_a = 0.5; // 185.9 counts: 185 (0.4977 A), not 186 (0.5003 A)
        assert_eq!(l.current_limit_raw(), 185);
        l.max_current_a = 10.0;
        assert_eq!(l.current_limit_raw(), CURRENT_LIMIT_MAX_RAW);
    }

    #[test] // 1.0 A cap = 371.7 counts: 372 counts (1.0007 A) is within half a count, 373 (1.0034 A) is over.
    fn current_limit_in_amperes() {
        let mut limits = SafetyLimits::symmetric(&[1], &[0], 100);
        limits.max_current_a = 1.0;
        assert_eq!(limits.check_currents(&[(1, 372), (1, -372)]), Ok(()));
        match limits.check_currents(&[(1, -373)]) {
            Err(LimitViolation::Current {
                id: 1,
                value_a,
                limit_a,
            }) => {
                assert!((value_a - 1.003_37).abs() < 1e-9 && limit_a == 1.0);
            }
            other => panic!("{other:?}"),
        }
        let mut bad = limits.clone();
        bad.max_current_a = f64::NAN;
        assert!(bad.validate().is_err());
    }
}
