//! The static optimum: the plant tensions that minimise the mean linkage (marker) error between the
//! gravity-loaded plant and the gravity-free reference **at static equilibrium**, and a table of them over
//! the reference tension u_r that a controller can interpolate.
//!
//! The feedforward controllers match the plant's bending coordinates to the reference's and ignore the
//! elongation that the pull causes (≈ 8.5 % on the thesis rod at the holding tensions), so their static
//! linkage error is not the smallest the three tendons can achieve. This module finds that smallest error:
//!
//!   min_T  E(T) = mean_i ‖P (p_i(q(T)) − p_i,ref)‖,   0 ≤ T ≤ T_max,
//!
//! where q(T) is the plant's static equilibrium −B(q)T − Kq + F_g(q) = 0 ([`rod_equilibrium`]), p_i the
//! marker positions, and P the projection on the X–Z plane (the thesis' error) or the identity (3D). The
//! solver is iteratively reweighted Gauss–Newton (weights 1/‖e_i‖ turn the mean of norms into a weighted
//! least-squares problem whose stationary points are E's), with the tension box enforced exactly by
//! [`bounded_least_squares`] on each linearised step, a backtracking line search on E itself, and the
//! sensitivity dq/dT from central differences of warm-started equilibria.

use crate::control::{
    bounded_least_squares, gravity_compensation_tensions, offset_tensions, tendon_pull, Feedforward,
};
use crate::equilibrium::{homotopy_residual, rod_equilibrium};
use crate::math::Vec3;
use crate::rod::{DofVec, ModelError, Rod, RodTerms, MAX_DOF, MAX_TENDONS};
use crate::statics::{solve_static, StaticsConfig};
use crate::system::{StaticSystem, SystemError};
use crate::task::metrics::{mean_marker_error, Markers, MAX_MARKERS};

/// What the optimum is measured against: marker positions of the reference and how to compare them.
#[derive(Debug, Clone, Copy)]
pub struct LinkageTarget<'a> {
    /// Markers of the plant rod.
    pub markers: &'a Markers,
    /// Target positions (m), one per marker (the reference rod's).
    pub target: &'a [Vec3],
    /// First marker compared (the base marker at s = 0 is skipped).
    pub from: usize,
    /// Compare in the X–Z plane (true, the thesis' measure) or in 3D.
    pub plane_xz: bool,
}

/// A solved static optimum.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticOptimum {
    /// Plant tensions (N), each in [0, T_max].
    pub tensions_n: Vec<f64>,
    /// Plant equilibrium under them.
    pub q_plant: Vec<f64>,
    /// Mean linkage error there (m).
    pub error_m: f64,
    /// Gauss–Newton iterations taken.
    pub iterations: u32,
}

/// Gauss–Newton iterations allowed.
const MAX_ITERATIONS: u32 = 60;
/// Line-search halvings before the step counts as converged (α ≥ 2⁻¹²).
const LINE_SEARCH_HALVINGS: u32 = 12;
/// Converged when an accepted step moves no tension by more than this (N).
const STEP_TOL_N: f64 = 1e-7;
/// Central-difference step of the sensitivity dp/dT (N): the truncation error is O(h²) ≈ 1e-6 relative.
const FD_STEP_N: f64 = 1e-3;
/// Floor of a marker error in the IRLS weights 1/‖e_i‖ (m): keeps a marker that is hit exactly finite.
const WEIGHT_FLOOR_M: f64 = 1e-7;

/// Solves the static optimum of `plant` under `gravity`, starting from the tensions `guess_t` (clipped to
/// the box) and the equilibrium guess `guess_q`.
pub fn static_optimum(
    plant: &Rod,
    gravity: Vec3,
    target: &LinkageTarget<'_>,
    tension_max_n: f64,
    guess_t: &[f64],
    guess_q: &[f64],
    statics: &StaticsConfig,
) -> Result<StaticOptimum, ModelError> {
    let k = plant.n_tendons();
    let count = target.markers.len();
    let dims = if target.plane_xz { 2 } else { 3 };
    let rows = (count - target.from) * dims;
    if rows > MAX_DOF || k > MAX_TENDONS || guess_t.len() != k {
        return Err(ModelError::invalid(
            "static_optimal",
            format!("{rows} error rows and {k} tendons exceed the solver's {MAX_DOF} × {MAX_TENDONS}"),
        ));
    }
    let eval = Evaluator {
        plant,
        gravity,
        target,
        statics,
    };
    let mut t: Vec<f64> = guess_t.iter().map(|v| v.clamp(0.0, tension_max_n)).collect();
    let (mut q, mut err) = eval.at(&t, guess_q)?;
    let mut iterations = 0;
    while iterations < MAX_ITERATIONS {
        iterations += 1;
        let e = eval.residuals(&q);
        let jac = eval.jacobian(&t, &q, tension_max_n)?;
        // Weighted rows: minimise Σ_i w_i ‖e_i + J_i δ‖² with w_i = 1/(n ‖e_i‖), in the unknown T' = T + δ.
        let mut a = [[0.0; MAX_TENDONS]; MAX_DOF];
        let mut b = [0.0; MAX_DOF];
        for m in 0..count - target.from {
            let norm = (0..dims).map(|d| e[m * dims + d].powi(2)).sum::<f64>().sqrt();
            let w = (1.0 / norm.max(WEIGHT_FLOOR_M)).sqrt();
            for d in 0..dims {
                let r = m * dims + d;
                let mut jt = 0.0;
                for c in 0..k {
                    a[r][c] = w * jac[r][c];
                    jt += jac[r][c] * t[c];
                }
                b[r] = w * (jt - e[r]);
            }
        }
        let step = bounded_least_squares(&a, &b, rows, k, tension_max_n);
        let delta: Vec<f64> = (0..k).map(|c| step.tensions[c] - t[c]).collect();
        let mut alpha = 1.0;
        let mut accepted = None;
        for _ in 0..=LINE_SEARCH_HALVINGS {
            let trial: Vec<f64> = (0..k).map(|c| t[c] + alpha * delta[c]).collect();
            if let Ok((qt, et)) = eval.at(&trial, &q) {
                if et < err {
                    accepted = Some((trial, qt, et));
                    break;
                }
            }
            alpha *= 0.5;
        }
        let Some((trial, qt, et)) = accepted else { break };
        let moved = (0..k).map(|c| (trial[c] - t[c]).abs()).fold(0.0, f64::max);
        t = trial;
        q = qt;
        err = et;
        if moved < STEP_TOL_N {
            break;
        }
    }
    Ok(StaticOptimum {
        tensions_n: t,
        q_plant: q,
        error_m: err,
        iterations,
    })
}

/// The plant's equilibrium, marker error and its sensitivity for one optimisation.
struct Evaluator<'a> {
    plant: &'a Rod,
    gravity: Vec3,
    target: &'a LinkageTarget<'a>,
    statics: &'a StaticsConfig,
}

impl Evaluator<'_> {
    /// Equilibrium under `t` (warm-started at `q0`) and its mean linkage error.
    fn at(&self, t: &[f64], q0: &[f64]) -> Result<(Vec<f64>, f64), ModelError> {
        let (q, _) = rod_equilibrium(self.plant, t, self.gravity, q0, self.statics)
            .map_err(|e| ModelError::invalid("static_optimal", format!("plant equilibrium: {e}")))?;
        let p = self.target.markers.positions(self.plant, &q);
        let n = self.target.markers.len();
        let err = mean_marker_error(
            &p[..n],
            self.target.target,
            self.target.from,
            n,
            self.target.plane_xz,
        );
        Ok((q, err))
    }

    /// Marker error components (projected), stacked marker by marker.
    fn residuals(&self, q: &[f64]) -> [f64; MAX_DOF] {
        let p = self.target.markers.positions(self.plant, q);
        self.stack(&p)
    }

    fn stack(&self, p: &[Vec3; MAX_MARKERS]) -> [f64; MAX_DOF] {
        let mut e = [0.0; MAX_DOF];
        let mut r = 0;
        for i in self.target.from..self.target.markers.len() {
            let d = p[i] - self.target.target[i];
            let comps: &[f64] = if self.target.plane_xz {
                &[d.x, d.z]
            } else {
                &[d.x, d.y, d.z]
            };
            for c in comps {
                e[r] = *c;
                r += 1;
            }
        }
        e
    }

    /// ∂e/∂T by central differences of equilibria (one-sided at a bound of the box).
    fn jacobian(
        &self,
        t: &[f64],
        q: &[f64],
        tension_max_n: f64,
    ) -> Result<[[f64; MAX_TENDONS]; MAX_DOF], ModelError> {
        let mut jac = [[0.0; MAX_TENDONS]; MAX_DOF];
        for c in 0..t.len() {
            let lo = (t[c] - FD_STEP_N).max(0.0);
            let hi = (t[c] + FD_STEP_N).min(tension_max_n);
            let side = |v: f64| -> Result<[f64; MAX_DOF], ModelError> {
                let mut tt = t.to_vec();
                tt[c] = v;
                let (qq, _) = self.at(&tt, q)?;
                Ok(self.residuals(&qq))
            };
            let (el, eh) = (side(lo)?, side(hi)?);
            for r in 0..MAX_DOF {
                jac[r][c] = (eh[r] - el[r]) / (hi - lo);
            }
        }
        Ok(jac)
    }
}

/// The static optimum as a controller, tabulated over the reference tension u_r (one reference tendon).
///
/// Applying the optimal tensions T* open loop would leave the plant to reach them with its own dynamics,
/// which gravity softens (the plant balances near an unstable equilibrium, so it creeps for seconds). The
/// table therefore stores the **offset** Δ = T* − T_gc(q*) on top of the `gravity_compensation` law at the
/// optimum's configuration q*: the closed loop T(q) = clip(T_gc(q) + Δ, 0, T_max) has q* as its equilibrium
/// (the optimum, exactly) and the stable law's fast, damped response. Between nodes Δ is interpolated
/// linearly; nodes are refined by bisection until interpolating the optimal tensions at every interval's
/// midpoint costs less than [`TABLE_INTERPOLATION_TOL_M`] of linkage error over the optimum there.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticOptimumTable {
    /// Reference tensions of the nodes (N), increasing.
    pub levels_n: Vec<f64>,
    /// Optimal plant tensions T* at each node (N).
    pub tensions_n: Vec<Vec<f64>>,
    /// Offsets Δ on the gravity-compensation law at each node (N).
    pub offsets_n: Vec<Vec<f64>>,
    /// Optimal mean linkage error at each node (m).
    pub error_m: Vec<f64>,
}

/// Largest extra linkage error that interpolating the table may cost at an interval's midpoint (m).
pub const TABLE_INTERPOLATION_TOL_M: f64 = 0.05e-3;
/// Narrowest interval the refinement produces (N).
const TABLE_MIN_SPACING_N: f64 = 1.0 / 64.0;

/// One node of the table: the optimum at a reference tension and its offset on the stable law.
#[derive(Debug, Clone)]
struct Node {
    level: f64,
    opt: StaticOptimum,
    offset: Vec<f64>,
}

/// The reference rod at rest under one tension: its markers and the generalized force of its pull.
struct ReferenceState {
    markers: [Vec3; MAX_MARKERS],
    pull: DofVec,
}

/// Everything a table needs to evaluate the optimum at one reference tension.
pub struct TableProblem<'a> {
    /// The gravity-free reference rod (one tendon).
    pub reference: &'a Rod,
    /// Markers of the reference rod.
    pub reference_markers: &'a Markers,
    /// The controller's model of the plant.
    pub plant: &'a Rod,
    /// Markers of the plant.
    pub plant_markers: Markers,
    /// The controlled (bending) rows of the gravity-compensation law.
    pub controlled_rows: &'a [usize],
    /// The gravity the model assumes (m/s²).
    pub gravity: Vec3,
    /// First marker compared.
    pub from: usize,
    /// Compare in the X–Z plane.
    pub plane_xz: bool,
    /// Tension ceiling (N).
    pub tension_max_n: f64,
    /// The stable law's allocation damping (`TaskConfig::allocation_damping`).
    pub allocation_damping: f64,
    /// Initial guess of the tensions at u_r = 0 (N): e.g. the feedforward's holding tensions.
    pub holding_tensions_n: Vec<f64>,
}

impl TableProblem<'_> {
    fn reference_state(&self, level: f64) -> Result<ReferenceState, ModelError> {
        let cfg = StaticsConfig::default();
        let n = self.reference.dof();
        let zeros = vec![0.0; n];
        let (qr, _) =
            rod_equilibrium(self.reference, &[level], Vec3::zeros(), &zeros, &cfg).map_err(|e| {
                ModelError::invalid(
                    "static_optimal",
                    format!("reference equilibrium at {level} N: {e}"),
                )
            })?;
        let mut terms = RodTerms::default();
        self.reference.evaluate(&qr, &zeros, &Vec3::zeros(), &mut terms);
        Ok(ReferenceState {
            markers: self.reference_markers.positions(self.reference, &qr),
            pull: tendon_pull(&terms, n, &[level]),
        })
    }

    fn target<'m>(&'m self, r: &'m ReferenceState) -> LinkageTarget<'m> {
        LinkageTarget {
            markers: &self.plant_markers,
            target: &r.markers[..self.reference_markers.len()],
            from: self.from,
            plane_xz: self.plane_xz,
        }
    }

    /// The stable law's tensions at the plant configuration `q` (at rest) against the reference `r`.
    fn stable_law(&self, q: &[f64], r: &ReferenceState) -> Feedforward {
        let zeros = [0.0; MAX_DOF];
        let mut terms = RodTerms::default();
        self.plant
            .evaluate(q, &zeros[..q.len()], &self.gravity, &mut terms);
        gravity_compensation_tensions(
            self.plant,
            &terms,
            self.controlled_rows,
            &r.pull,
            self.tension_max_n,
            self.allocation_damping,
        )
    }

    /// The optimum at `level` and its offset on the stable law.
    fn node(&self, level: f64, guess_t: &[f64], guess_q: &[f64]) -> Result<Node, ModelError> {
        let r = self.reference_state(level)?;
        let cfg = StaticsConfig::default();
        let opt = static_optimum(
            self.plant,
            self.gravity,
            &self.target(&r),
            self.tension_max_n,
            guess_t,
            guess_q,
            &cfg,
        )?;
        let gc = self.stable_law(&opt.q_plant, &r);
        let offset = opt
            .tensions_n
            .iter()
            .zip(&gc.tensions)
            .map(|(t, g)| t - g)
            .collect();
        Ok(Node { level, opt, offset })
    }

    /// The mean linkage error of the plant under the fixed `tensions` against the reference at `level`.
    pub fn error_under(&self, level: f64, tensions: &[f64], guess_q: &[f64]) -> Result<f64, ModelError> {
        let r = self.reference_state(level)?;
        let cfg = StaticsConfig::default();
        let target = self.target(&r);
        let eval = Evaluator {
            plant: self.plant,
            gravity: self.gravity,
            target: &target,
            statics: &cfg,
        };
        Ok(eval.at(tensions, guess_q)?.1)
    }

    /// The equilibrium of the closed loop clip(T_gc(q) + `offset`) at `level`, from `guess_q`, and its mean
    /// linkage error (m).
    pub fn closed_loop(
        &self,
        level: f64,
        offset: &[f64],
        guess_q: &[f64],
    ) -> Result<(Vec<f64>, f64), ModelError> {
        let r = self.reference_state(level)?;
        let mut sys = ClosedLoop {
            problem: self,
            reference: &r,
            offset,
            q0: DofVec::from_iterator(
                guess_q
                    .iter()
                    .copied()
                    .chain(std::iter::repeat(0.0))
                    .take(MAX_DOF),
            ),
        };
        let mut q = guess_q.to_vec();
        solve_static(&mut sys, &mut q, &StaticsConfig::default()).map_err(|e| {
            ModelError::invalid(
                "static_optimal",
                format!("closed-loop equilibrium at {level} N: {e}"),
            )
        })?;
        let p = self.plant_markers.positions(self.plant, &q);
        let n = self.plant_markers.len();
        let err = mean_marker_error(&p[..n], &r.markers[..n], self.from, n, self.plane_xz);
        Ok((q, err))
    }

    /// The optimum at one reference tension, its offset on the stable law (for tests and reports).
    pub fn optimum_at(&self, level: f64) -> Result<(StaticOptimum, Vec<f64>), ModelError> {
        let zeros = vec![0.0; self.plant.dof()];
        let node = self.node(level, &self.holding_tensions_n, &zeros)?;
        Ok((node.opt, node.offset))
    }
}

/// R(q; λ) = λ(−B(q) T(q) + F_g(q)) − K q + (1 − λ) K q₀ with the closed-loop tensions T(q) = clip(T_gc(q) + Δ).
struct ClosedLoop<'a> {
    problem: &'a TableProblem<'a>,
    reference: &'a ReferenceState,
    offset: &'a [f64],
    q0: DofVec,
}

impl StaticSystem for ClosedLoop<'_> {
    fn dof(&self) -> usize {
        self.problem.plant.dof()
    }

    fn residual(&mut self, q: &[f64], load: f64, r: &mut [f64]) -> Result<(), SystemError> {
        let p = self.problem;
        let plant = p.plant;
        let n = plant.dof();
        let zeros = [0.0; MAX_DOF];
        let mut terms = RodTerms::default();
        plant.evaluate(q, &zeros[..n], &p.gravity, &mut terms);
        let gc = gravity_compensation_tensions(
            plant,
            &terms,
            p.controlled_rows,
            &self.reference.pull,
            p.tension_max_n,
            p.allocation_damping,
        );
        let t = offset_tensions(&gc, self.offset, p.tension_max_n);
        let u: Vec<f64> = t.tensions[..plant.n_tendons()].iter().map(|x| -x).collect();
        let f = plant.tendon_force(&terms, &u) + terms.gravity;
        homotopy_residual(plant, q, &self.q0, load, &f, r)
    }
}

impl StaticOptimumTable {
    /// The table over `levels` (N): exactly these nodes when `refine` is false (a step reference has only
    /// its two levels), else refined by bisection between them.
    pub fn build(problem: &TableProblem<'_>, levels: &[f64], refine: bool) -> Result<Self, ModelError> {
        if problem.reference.n_tendons() != 1 {
            return Err(ModelError::invalid(
                "controller",
                format!(
                    "static_optimal tabulates one reference tendon, the task has {}",
                    problem.reference.n_tendons()
                ),
            ));
        }
        let mut levels = levels.to_vec();
        levels.sort_by(f64::total_cmp);
        levels.dedup();
        let mut nodes: Vec<Node> = Vec::with_capacity(levels.len());
        let mut guess_t = problem.holding_tensions_n.clone();
        let mut guess_q = vec![0.0; problem.plant.dof()];
        for &level in &levels {
            let node = problem.node(level, &guess_t, &guess_q)?;
            guess_t.clone_from(&node.opt.tensions_n);
            guess_q.clone_from(&node.opt.q_plant);
            nodes.push(node);
        }
        if refine {
            let mut i = 0;
            while i + 1 < nodes.len() {
                let (a, b) = (&nodes[i], &nodes[i + 1]);
                if b.level - a.level <= TABLE_MIN_SPACING_N {
                    i += 1;
                    continue;
                }
                let mid = 0.5 * (a.level + b.level);
                let interp: Vec<f64> = lerp(&a.opt.tensions_n, &b.opt.tensions_n, 0.5);
                let node = problem.node(mid, &interp, &a.opt.q_plant)?;
                // The cost is measured on the interpolated optimal tensions (a smooth equilibrium problem that
                // always converges); the closed loop's equilibrium under the interpolated offset follows it
                // (tested on the thesis task).
                let cost = problem.error_under(mid, &interp, &node.opt.q_plant)? - node.opt.error_m;
                nodes.insert(i + 1, node);
                if cost <= TABLE_INTERPOLATION_TOL_M {
                    i += 2;
                }
            }
        }
        Ok(Self {
            levels_n: nodes.iter().map(|n| n.level).collect(),
            tensions_n: nodes.iter().map(|n| n.opt.tensions_n.clone()).collect(),
            error_m: nodes.iter().map(|n| n.opt.error_m).collect(),
            offsets_n: nodes.into_iter().map(|n| n.offset).collect(),
        })
    }

    /// The interpolated offset Δ at reference tension `u` (N), clamped to the table's range.
    pub fn offset(&self, u: f64) -> [f64; MAX_TENDONS] {
        let mut out = [0.0; MAX_TENDONS];
        let n = self.levels_n.len();
        let k = self.offsets_n[0].len();
        let j = self.levels_n.partition_point(|l| *l <= u);
        let v = if j == 0 || n == 1 {
            self.offsets_n[0].clone()
        } else if j == n {
            self.offsets_n[n - 1].clone()
        } else {
            let (l0, l1) = (self.levels_n[j - 1], self.levels_n[j]);
            lerp(&self.offsets_n[j - 1], &self.offsets_n[j], (u - l0) / (l1 - l0))
        };
        out[..k].copy_from_slice(&v);
        out
    }

    /// The range of reference tensions the table covers (N).
    pub fn range(&self) -> (f64, f64) {
        (self.levels_n[0], self.levels_n[self.levels_n.len() - 1])
    }
}

/// (1 − w) a + w b, entry by entry.
fn lerp(a: &[f64], b: &[f64], w: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| (1.0 - w) * x + w * y).collect()
}

#[cfg(test)]
mod tests {
    use crate::task::{static_optimal, CompiledTask, ReferenceSpec, TaskConfig};

    fn task(overrides: serde_json::Value) -> CompiledTask {
        let cfg = TaskConfig::default().with_overrides(&overrides).expect("config");
        CompiledTask::new(cfg).expect("task")
    }

    #[test] // Without gravity, a plant carrying the reference's own tendon can copy the reference exactly: the
            // optimum drives that tendon at u_r, leaves the others slack, and its error vanishes (to the
            // static solver's 1e-10 residual, ≪ 1 nm).
    fn gravity_free_plant_reproduces_the_reference() {
        let t = task(serde_json::json!({"gravity_m_s2": [0.0, 0.0, 0.0]}));
        let p = static_optimal::problem(&t).expect("problem");
        let (opt, _) = p.optimum_at(3.0).expect("optimum");
        assert!(opt.error_m < 1e-9, "error {} m", opt.error_m);
        assert!((opt.tensions_n[0] - 3.0).abs() < 1e-5, "{:?}", opt.tensions_n);
        assert!(
            opt.tensions_n[1..].iter().all(|x| x.abs() < 1e-5),
            "{:?}",
            opt.tensions_n
        );
    }

    #[test] // A local minimum inside the box: moving any tension by ±0.01 N (within [0, T_max]) never lowers the
            // error by more than the solver's tolerance (1 nm).
    fn optimum_is_a_local_minimum() {
        let t = task(serde_json::json!({}));
        let p = static_optimal::problem(&t).expect("problem");
        for u in [0.0, 4.0, 8.0] {
            let (opt, offset) = p.optimum_at(u).expect("optimum");
            // The closed loop on the stable law with the node's offset settles exactly on the optimum.
            let (_, e) = p.closed_loop(u, &offset, &opt.q_plant).expect("closed loop");
            assert!(
                (e - opt.error_m).abs() < 1e-9,
                "u_r {u}: closed loop {e} vs optimum {}",
                opt.error_m
            );
            for c in 0..opt.tensions_n.len() {
                for d in [-0.01, 0.01] {
                    let mut tt = opt.tensions_n.clone();
                    tt[c] = (tt[c] + d).clamp(0.0, t.config.tension_max_n);
                    let e = p.error_under(u, &tt, &opt.q_plant).expect("error");
                    assert!(
                        e >= opt.error_m - 1e-9,
                        "u_r {u}: tendon {c} {d:+} N gives {e} < {}",
                        opt.error_m
                    );
                }
            }
        }
    }

    #[test] // The table's promise: interpolating its offsets costs < 0.1 mm of linkage error at the closed
            // loop's equilibrium over the optimum, checked at the quarter points of every interval of the
            // GravComp range (0–8 N).
    fn table_interpolation_costs_less_than_a_tenth_of_a_millimetre() {
        let t = task(serde_json::json!({"reference": {"type": "random_step", "min_n": 0.0, "max_n": 8.0}}));
        let table = static_optimal::table_for(&t).expect("table");
        let p = static_optimal::problem(&t).expect("problem");
        assert!(table.levels_n.len() >= 9, "{:?}", table.levels_n);
        for w in table.levels_n.windows(2) {
            for f in [0.25, 0.5, 0.75] {
                let u = w[0] + f * (w[1] - w[0]);
                let (opt, _) = p.optimum_at(u).expect("optimum");
                let interp = table.offset(u);
                let (_, e) = p
                    .closed_loop(u, &interp[..opt.tensions_n.len()], &opt.q_plant)
                    .expect("closed loop");
                assert!(
                    e - opt.error_m < 0.1e-3,
                    "u_r {u}: {} mm over the optimum",
                    (e - opt.error_m) * 1e3
                );
            }
        }
    }

    #[test] // References the table cannot cover are refused, naming the reference type.
    fn non_step_references_are_refused_by_name() {
        let cfg = TaskConfig {
            controller: crate::control::ControllerKind::StaticOptimal,
            reference: ReferenceSpec::Ramp {
                start_s: 0.0,
                end_s: 1.0,
                from_n: vec![0.0],
                to_n: vec![2.0],
            },
            ..TaskConfig::default()
        };
        let err = CompiledTask::new(cfg).expect_err("refused").to_string();
        assert!(err.contains("`ramp`") && err.contains("static_optimal"), "{err}");
        let t = task(serde_json::json!({"controller": "static_optimal"}));
        let sines = serde_json::json!({"reference": {"type": "sines", "offset_n": [1.0], "components": []}});
        let err = crate::task::options::parse_reset_options(&t, Some(&sines))
            .expect_err("refused")
            .to_string();
        assert!(err.contains("`sines`"), "{err}");
        // The default thesis step (2 N) is tabulated at 0 and 2 N only: a step to 3 N is not covered.
        let off = serde_json::json!({"reference": {"type": "step", "tensions_n": [3.0]}});
        let err = crate::task::options::parse_reset_options(&t, Some(&off))
            .expect_err("refused")
            .to_string();
        assert!(err.contains("covers"), "{err}");
        let on = serde_json::json!({"reference": {"type": "step", "tensions_n": [2.0], "time_s": 0.5}});
        crate::task::options::parse_reset_options(&t, Some(&on)).expect("covered");
    }
}
