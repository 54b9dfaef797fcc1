//! Reference tension trajectories u_r(t) for the gravity-free reference rod: the thesis step (eq. 33),
//! ramps, sums of sinusoids, and seeded random smooth profiles within tension limits. A spec (config
//! data) is sampled once per episode into a [`ReferenceProfile`], a pure function of t.

use crate::rod::{ModelError, MAX_TENDONS};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// One sinusoidal component: amplitude (N, per reference tendon), frequency, phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SineComponent {
    /// Amplitude per reference tendon (N).
    pub amplitude_n: Vec<f64>,
    /// Frequency (Hz).
    pub frequency_hz: f64,
    /// Phase (rad).
    #[serde(default)]
    pub phase_rad: f64,
}

/// How the reference tensions evolve (config data). Tensions are per reference tendon, in N, pull > 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ReferenceSpec {
    /// Thesis eq. (33): 0 until `time_s`, then `tensions_n`.
    Step {
        /// Step time (s). Thesis: 1 s.
        #[serde(default = "one")]
        time_s: f64,
        /// Tensions after the step (N).
        tensions_n: Vec<f64>,
    },
    /// A step whose level (uniform in [min_n, max_n] per tendon) and time (uniform in the range) are drawn
    /// per episode.
    RandomStep {
        /// Lowest level (N).
        #[serde(default)]
        min_n: f64,
        /// Highest level (N).
        max_n: f64,
        /// Earliest step time (s).
        #[serde(default)]
        time_min_s: f64,
        /// Latest step time (s).
        #[serde(default = "one")]
        time_max_s: f64,
    },
    /// Linear from `from_n` at `start_s` to `to_n` at `end_s`, constant outside.
    Ramp {
        /// Start time (s).
        start_s: f64,
        /// End time (s).
        end_s: f64,
        /// Tensions before the ramp (N).
        from_n: Vec<f64>,
        /// Tensions after the ramp (N).
        to_n: Vec<f64>,
    },
    /// offset + Σ amplitude·sin(2πft + φ), clipped at 0.
    Sines {
        /// Constant part (N).
        offset_n: Vec<f64>,
        /// Components.
        components: Vec<SineComponent>,
    },
    /// A seeded random smooth profile within [min_n, max_n]: per tendon, min + (max − min)(1 + x(t))/2 with
    /// x a sum of `components` sinusoids of random frequency (≤ `max_frequency_hz`), phase and weights
    /// summing to 1 in absolute value, so that x ∈ [−1, 1].
    RandomSmooth {
        /// Lower limit (N).
        #[serde(default)]
        min_n: f64,
        /// Upper limit (N).
        max_n: f64,
        /// Number of sinusoids.
        #[serde(default = "three")]
        components: usize,
        /// Highest frequency (Hz).
        #[serde(default = "half")]
        max_frequency_hz: f64,
    },
}

fn one() -> f64 {
    1.0
}
fn three() -> usize {
    3
}
fn half() -> f64 {
    0.5
}

/// A sampled reference trajectory, a pure function of time.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceProfile {
    kind: ProfileKind,
    n: usize,
}

#[derive(Debug, Clone, PartialEq)]
enum ProfileKind {
    Step {
        time_s: f64,
        level: [f64; MAX_TENDONS],
    },
    Ramp {
        start_s: f64,
        end_s: f64,
        from: [f64; MAX_TENDONS],
        to: [f64; MAX_TENDONS],
    },
    Sines {
        offset: [f64; MAX_TENDONS],
        comps: Vec<([f64; MAX_TENDONS], f64, f64)>,
        lo: f64,
        hi: f64,
    },
}

fn array(v: &[f64]) -> [f64; MAX_TENDONS] {
    let mut a = [0.0; MAX_TENDONS];
    a[..v.len()].copy_from_slice(v);
    a
}

fn check_len(field: &str, v: &[f64], n: usize) -> Result<(), ModelError> {
    if v.len() != n {
        return Err(ModelError::invalid(
            field,
            format!("has {} values for {n} reference tendons", v.len()),
        ));
    }
    for (i, x) in v.iter().enumerate() {
        crate::rod::params::check(&format!("{field}[{i}]"), *x, true, "finite")?;
    }
    Ok(())
}

impl ReferenceSpec {
    /// The thesis step of eq. (33) with level `u_ref_n` on the first of `n` tendons.
    pub fn thesis_step(u_ref_n: f64, n: usize) -> Self {
        let mut t = vec![0.0; n];
        if n > 0 {
            t[0] = u_ref_n;
        }
        ReferenceSpec::Step {
            time_s: 1.0,
            tensions_n: t,
        }
    }

    /// Validates against `n` reference tendons and the tension ceiling.
    pub fn validate(&self, n: usize, tension_max_n: f64) -> Result<(), ModelError> {
        let f = "reference";
        let chk = crate::rod::params::check;
        match self {
            ReferenceSpec::Step { time_s, tensions_n } => {
                chk("reference.time_s", *time_s, *time_s >= 0.0, ">= 0")?;
                check_len("reference.tensions_n", tensions_n, n)?;
                if tensions_n.iter().any(|t| *t < 0.0 || *t > tension_max_n) {
                    return Err(ModelError::invalid(
                        "reference.tensions_n",
                        format!("tensions must lie in [0, tension_max_n = {tension_max_n}] N"),
                    ));
                }
            }
            ReferenceSpec::RandomStep {
                min_n,
                max_n,
                time_min_s,
                time_max_s,
            } => {
                chk("reference.min_n", *min_n, *min_n >= 0.0, ">= 0")?;
                chk(
                    "reference.max_n",
                    *max_n,
                    *max_n >= *min_n && *max_n <= tension_max_n,
                    "in [min_n, tension_max_n]",
                )?;
                chk("reference.time_min_s", *time_min_s, *time_min_s >= 0.0, ">= 0")?;
                chk(
                    "reference.time_max_s",
                    *time_max_s,
                    *time_max_s >= *time_min_s,
                    ">= time_min_s",
                )?;
            }
            ReferenceSpec::Ramp {
                start_s,
                end_s,
                from_n,
                to_n,
            } => {
                chk("reference.start_s", *start_s, *start_s >= 0.0, ">= 0")?;
                chk("reference.end_s", *end_s, *end_s > *start_s, "> start_s")?;
                check_len("reference.from_n", from_n, n)?;
                check_len("reference.to_n", to_n, n)?;
            }
            ReferenceSpec::Sines { offset_n, components } => {
                check_len("reference.offset_n", offset_n, n)?;
                for (i, c) in components.iter().enumerate() {
                    check_len(
                        &format!("reference.components[{i}].amplitude_n"),
                        &c.amplitude_n,
                        n,
                    )?;
                    chk(
                        &format!("reference.components[{i}].frequency_hz"),
                        c.frequency_hz,
                        c.frequency_hz >= 0.0,
                        ">= 0",
                    )?;
                    chk(
                        &format!("reference.components[{i}].phase_rad"),
                        c.phase_rad,
                        true,
                        "finite",
                    )?;
                }
            }
            ReferenceSpec::RandomSmooth {
                min_n,
                max_n,
                components,
                max_frequency_hz,
            } => {
                chk("reference.min_n", *min_n, *min_n >= 0.0, ">= 0")?;
                chk(
                    "reference.max_n",
                    *max_n,
                    *max_n >= *min_n && *max_n <= tension_max_n,
                    "in [min_n, tension_max_n]",
                )?;
                chk(
                    "reference.max_frequency_hz",
                    *max_frequency_hz,
                    *max_frequency_hz > 0.0,
                    "> 0",
                )?;
                if *components == 0 {
                    return Err(ModelError::invalid(format!("{f}.components"), "must be >= 1"));
                }
            }
        }
        Ok(())
    }

    /// Samples the profile for one episode for `n` reference tendons (clipped to [0, `tension_max_n`]).
    pub fn sample<R: Rng>(&self, n: usize, tension_max_n: f64, rng: &mut R) -> ReferenceProfile {
        let kind = match self {
            ReferenceSpec::Step { time_s, tensions_n } => ProfileKind::Step {
                time_s: *time_s,
                level: array(tensions_n),
            },
            ReferenceSpec::RandomStep {
                min_n,
                max_n,
                time_min_s,
                time_max_s,
            } => {
                let mut level = [0.0; MAX_TENDONS];
                // The thesis drives the reference by its first tendon; all tendons get a level here.
                for l in level.iter_mut().take(n) {
                    *l = min_n + (max_n - min_n) * rng.random::<f64>();
                }
                ProfileKind::Step {
                    time_s: time_min_s + (time_max_s - time_min_s) * rng.random::<f64>(),
                    level,
                }
            }
            ReferenceSpec::Ramp {
                start_s,
                end_s,
                from_n,
                to_n,
            } => ProfileKind::Ramp {
                start_s: *start_s,
                end_s: *end_s,
                from: array(from_n),
                to: array(to_n),
            },
            ReferenceSpec::Sines { offset_n, components } => ProfileKind::Sines {
                offset: array(offset_n),
                comps: components
                    .iter()
                    .map(|c| (array(&c.amplitude_n), c.frequency_hz, c.phase_rad))
                    .collect(),
                lo: 0.0,
                hi: tension_max_n,
            },
            ReferenceSpec::RandomSmooth {
                min_n,
                max_n,
                components,
                max_frequency_hz,
            } => {
                let mid = 0.5 * (min_n + max_n);
                let half = 0.5 * (max_n - min_n);
                let mut comps = Vec::with_capacity(*components);
                let mut weights = vec![[0.0; MAX_TENDONS]; *components];
                for w in weights.iter_mut() {
                    for x in w.iter_mut().take(n) {
                        *x = rng.random::<f64>() + 1e-3;
                    }
                }
                for i in 0..n {
                    let total: f64 = weights.iter().map(|w| w[i]).sum();
                    for w in weights.iter_mut() {
                        w[i] *= half / total;
                    }
                }
                for w in weights {
                    let f = max_frequency_hz * rng.random::<f64>();
                    let phase = std::f64::consts::TAU * rng.random::<f64>();
                    comps.push((w, f, phase));
                }
                let mut offset = [0.0; MAX_TENDONS];
                offset[..n].fill(mid);
                ProfileKind::Sines {
                    offset,
                    comps,
                    lo: *min_n,
                    hi: *max_n,
                }
            }
        };
        let _ = tension_max_n;
        ReferenceProfile { kind, n }
    }
}

impl ReferenceProfile {
    /// Reference tensions at time `t` (N), first `n` entries used.
    pub fn tensions(&self, t: f64) -> [f64; MAX_TENDONS] {
        let mut out = [0.0; MAX_TENDONS];
        match &self.kind {
            // Right-continuous at the jump (the level already at t = time_s): the integrators evaluate the
            // end of the segment before a breakpoint at its left limit and restart at the breakpoint itself,
            // so the value there must be the new segment's (else the first stage after the jump sees the old
            // level and the fixed-step error becomes O(h); `tests/rod_dynamics.rs`).
            ProfileKind::Step { time_s, level } => {
                if t >= *time_s {
                    out = *level;
                }
            }
            ProfileKind::Ramp {
                start_s,
                end_s,
                from,
                to,
            } => {
                let a = ((t - start_s) / (end_s - start_s)).clamp(0.0, 1.0);
                for i in 0..self.n {
                    out[i] = from[i] + a * (to[i] - from[i]);
                }
            }
            ProfileKind::Sines {
                offset,
                comps,
                lo,
                hi,
            } => {
                for i in 0..self.n {
                    let mut v = offset[i];
                    for (amp, f, ph) in comps {
                        v += amp[i] * (std::f64::consts::TAU * f * t + ph).sin();
                    }
                    out[i] = v.clamp(*lo, *hi);
                }
            }
        }
        out
    }

    /// Times at which the profile jumps (for adaptive integrators).
    pub fn breakpoints(&self) -> Vec<f64> {
        match &self.kind {
            ProfileKind::Step { time_s, .. } => vec![*time_s],
            ProfileKind::Ramp { start_s, end_s, .. } => vec![*start_s, *end_s],
            ProfileKind::Sines { .. } => vec![],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test] // Eq. (33): zero before t = 1 s, u_r from t = 1 s on (right-continuous, as the integrators assume).
    fn thesis_step() {
        let p = ReferenceSpec::thesis_step(2.0, 1).sample(
            1,
            20.0,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(0),
        );
        assert_eq!(p.tensions(1.0f64.next_down())[0], 0.0);
        assert_eq!(p.tensions(1.0)[0], 2.0);
    }

    #[test] // Random smooth profiles stay within their limits, repeat for the same seed and differ for another.
    fn random_smooth_bounded_and_seeded() {
        let spec = ReferenceSpec::RandomSmooth {
            min_n: 1.0,
            max_n: 6.0,
            components: 4,
            max_frequency_hz: 1.0,
        };
        let a = spec.sample(2, 20.0, &mut rand_chacha::ChaCha8Rng::seed_from_u64(7));
        let b = spec.sample(2, 20.0, &mut rand_chacha::ChaCha8Rng::seed_from_u64(7));
        let c = spec.sample(2, 20.0, &mut rand_chacha::ChaCha8Rng::seed_from_u64(8));
        let mut differs = false;
        for i in 0..500 {
            let t = i as f64 * 0.01;
            let (ta, tb, tc) = (a.tensions(t), b.tensions(t), c.tensions(t));
            assert_eq!(ta, tb);
            assert!(ta[..2].iter().all(|v| (1.0..=6.0).contains(v)), "{ta:?}");
            differs |= ta != tc;
        }
        assert!(differs);
    }

    #[test] // A reference with the wrong number of tensions is rejected, naming the field.
    fn wrong_length_rejected() {
        let e = ReferenceSpec::thesis_step(2.0, 2).validate(1, 20.0).unwrap_err();
        assert!(e.to_string().contains("reference.tensions_n"), "{e}");
    }
}
