//! Recorded trajectories, and the fixed-step driver that records one at an output interval.

use super::error::{StepError, StepFailure};
use super::fixed::{FixedStepper, StepStats};
use crate::system::SecondOrderSystem;

/// Samples `(t_i, q_i, q̇_i)` of a run, stored flat: sample `i` is `q[i * dof..(i + 1) * dof]`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    /// Number of coordinates per sample.
    pub dof: usize,
    /// Sample times (s).
    pub t: Vec<f64>,
    /// Coordinates, `t.len() × dof`, row-major.
    pub q: Vec<f64>,
    /// Velocities, `t.len() × dof`, row-major.
    pub qd: Vec<f64>,
}

impl Trajectory {
    /// An empty trajectory for `dof` coordinates with room for `samples` samples.
    pub fn with_capacity(dof: usize, samples: usize) -> Self {
        Self {
            dof,
            t: Vec::with_capacity(samples),
            q: Vec::with_capacity(samples * dof),
            qd: Vec::with_capacity(samples * dof),
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Appends one sample.
    pub fn push(&mut self, t: f64, q: &[f64], qd: &[f64]) {
        self.t.push(t);
        self.q.extend_from_slice(q);
        self.qd.extend_from_slice(qd);
    }

    /// Coordinates of sample `i` (`None` past the end).
    pub fn q_at(&self, i: usize) -> Option<&[f64]> {
        self.q.get(i * self.dof..(i + 1) * self.dof)
    }

    /// Velocities of sample `i` (`None` past the end).
    pub fn qd_at(&self, i: usize) -> Option<&[f64]> {
        self.qd.get(i * self.dof..(i + 1) * self.dof)
    }
}

/// A fixed-step run: the recorded trajectory and the summed work.
#[derive(Debug, Clone, PartialEq)]
pub struct FixedRun {
    /// Samples at `t0, t0 + dt_out, …, t1` (the initial state included).
    pub trajectory: Trajectory,
    /// Work summed over all steps.
    pub stats: StepStats,
}

/// Relative tolerance on `(t1 − t0)/dt_out` being a whole number of output intervals.
const WHOLE_INTERVALS_RTOL: f64 = 1e-9;

/// Integrates from `t0` to `t1` (s) with `substeps` equal steps per output interval `dt_out` (s), recording
/// the state at every output time. `(t1 − t0)/dt_out` must be a whole number (to 1e-9 relative). Times are
/// computed as `t0 + (i·substeps + j)·h` (no accumulated rounding). The system's breakpoints are handed to
/// the stepper ([`FixedStepper::set_breakpoints`]), replacing any set before, and its FSAL value is
/// forgotten first. `q`, `q̇` end at `t1`, or at the last good state on error.
pub fn integrate_fixed<S: SecondOrderSystem + ?Sized>(
    sys: &mut S,
    stepper: &mut FixedStepper,
    t0: f64,
    t1: f64,
    dt_out: f64,
    substeps: u32,
    q: &mut [f64],
    qd: &mut [f64],
) -> Result<FixedRun, StepError> {
    let invalid = |msg: String| StepError::new(t0, q, qd, StepFailure::InvalidArgument(msg));
    if !(t0.is_finite() && t1.is_finite() && t1 >= t0) {
        return Err(invalid(format!("need finite t0 ≤ t1, got t0 = {t0}, t1 = {t1}")));
    }
    if !(dt_out > 0.0 && dt_out.is_finite()) || substeps == 0 {
        return Err(invalid(format!(
            "need dt_out > 0 and substeps ≥ 1, got dt_out = {dt_out}, substeps = {substeps}"
        )));
    }
    let intervals_f = (t1 - t0) / dt_out;
    let intervals = intervals_f.round();
    if (intervals_f - intervals).abs() > WHOLE_INTERVALS_RTOL * intervals.max(1.0) {
        return Err(invalid(format!(
            "(t1 − t0)/dt_out = {intervals_f} is not a whole number of output intervals"
        )));
    }
    let intervals = intervals as usize;
    let h = dt_out / f64::from(substeps);
    stepper.set_breakpoints(&sys.breakpoints());
    stepper.invalidate(); // a run never depends on what the stepper did before

    let mut traj = Trajectory::with_capacity(stepper.dof(), intervals + 1);
    traj.push(t0, q, qd);
    let mut stats = StepStats::default();
    let substeps = substeps as usize;
    for i in 0..intervals {
        for j in 0..substeps {
            let t = t0 + (i * substeps + j) as f64 * h;
            stats += stepper.step(sys, t, h, q, qd)?;
        }
        traj.push(t0 + (i + 1) as f64 * dt_out, q, qd);
    }
    Ok(FixedRun {
        trajectory: traj,
        stats,
    })
}
