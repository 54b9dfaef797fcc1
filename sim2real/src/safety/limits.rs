//! Travel and current (tension) limits, checked before every write and after every read.

use crate::xm430::{current_raw_to_a, CURRENT_UNIT_A};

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

/// The limits of one arm.
///
/// Tendon tension is watched through motor current: at the spool, T ≈ k_t·I / r (k_t the torque constant),
/// so a current cap is a tension cap; `max_current_a` is compared with |Present Current|.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyLimits {
    /// Travel window per motor.
    pub travel: Vec<TravelLimit>,
    /// Largest allowed |Present Current|, A.
    pub max_current_a: f64,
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
        }
    }

    /// Checks the limits themselves: windows ordered, current cap positive and finite.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.max_current_a.is_finite() && self.max_current_a > 0.0) {
            return Err(format!(
                "current limit must be a positive number of amperes, got {}",
                self.max_current_a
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
