//! The coupled ODE of one task instance: reference, plant and (optionally) baseline rods stepped together,
//! with the feedforward controller evaluated inside the right-hand side as a pure function of (t, q, q̇)
//! (SoRoSim's CustomActuatorInput, `docs/model.md` §8). State layout: [q_ref, q_plant, q_base].

use super::compiled::CompiledTask;
use super::reference::ReferenceProfile;
use crate::control::{
    feedforward_tensions, gravity_compensation_tensions, internal_force, offset_tensions, tendon_pull,
    ControllerKind, Feedforward,
};
use crate::math::Vec3;
use crate::rod::{cholesky_solve_in_place, Rod, RodTerms, MAX_TENDONS};
use crate::static_optimum::StaticOptimumTable;
use crate::system::{SecondOrderSystem, SystemError};
use std::sync::Arc;

/// The rods of one episode (the plant may differ from the controller's nominal model when randomized). The
/// rods are immutable and shared: every instance of a task without randomization steps the task's own copy,
/// so a batch keeps one rod's data in cache, not one per environment.
#[derive(Debug, Clone)]
pub struct TaskRods {
    /// Gravity-free reference rod with the reference tendons.
    pub reference: Arc<Rod>,
    /// Gravity-loaded plant with the plant tendons (the simulated "real" rod).
    pub plant: Arc<Rod>,
    /// The controller's nominal model of the plant (`None`: the plant itself).
    pub model: Option<Arc<Rod>>,
    /// Gravity-loaded rod driven by the reference tensions only (uncompensated baseline).
    pub baseline: Option<Arc<Rod>>,
    /// Actual gravity of the loaded rods (m/s²).
    pub gravity: Vec3,
    /// Gravity the controller assumes (m/s²).
    pub model_gravity: Vec3,
    /// Pretension (+) or slack (−) added to each commanded plant tension (N).
    pub pretension_n: [f64; MAX_TENDONS],
}

impl TaskRods {
    /// Whether every rod takes the exact planar pass under the gravity it is evaluated with
    /// ([`Rod::is_planar`]): the reference without gravity, plant and baseline under `gravity`, the
    /// controller's model under `model_gravity`.
    pub fn planar(&self) -> bool {
        self.reference.is_planar(&Vec3::zeros())
            && self.plant.is_planar(&self.gravity)
            && self
                .model
                .as_ref()
                .is_none_or(|m| m.is_planar(&self.model_gravity))
            && self.baseline.as_ref().is_none_or(|b| b.is_planar(&self.gravity))
    }

    /// Number of rods stepped (2 or 3).
    pub fn count(&self) -> usize {
        2 + self.baseline.is_some() as usize
    }
}

/// What the controller and the inputs were at the last evaluation.
#[derive(Debug, Clone, Copy, Default)]
pub struct Actuation {
    /// Feedforward tensions and saturation.
    pub feedforward: Feedforward,
    /// Tensions commanded to the plant (feedforward + residual, clipped to [0, T_max]) (N).
    pub plant_tensions_n: [f64; MAX_TENDONS],
    /// Reference tensions (N).
    pub reference_tensions_n: [f64; MAX_TENDONS],
}

/// The task ODE for one control period: the residual is held (zero-order hold), the feedforward and
/// reference are evaluated at every stage. Everything the controller needs (law, ceiling, controlled rows,
/// the static-optimum table) comes from the compiled task: its config is the only source.
pub struct TaskDynamics<'a> {
    /// The rods.
    pub rods: &'a TaskRods,
    /// Reference trajectory of this episode.
    pub profile: &'a ReferenceProfile,
    /// Residual tensions added to the feedforward (N), held over the period.
    pub residual_n: &'a [f64; MAX_TENDONS],
    /// Apply the feedforward.
    pub feedforward: bool,
    /// Tension ceiling (N).
    pub tension_max_n: f64,
    /// Damping of the tension allocation (`TaskConfig::allocation_damping`).
    pub allocation_damping: f64,
    /// Rows of q the controller acts on.
    pub controlled_rows: &'a [usize],
    /// The feedforward law.
    pub controller: ControllerKind,
    /// The static-optimum table (present when the controller is `static_optimal`).
    pub static_optimum: Option<&'a StaticOptimumTable>,
    state: Box<EvaluationState>,
}

/// What the last evaluation of the task ODE leaves behind: every rod's evaluated terms (the Newton matrices'
/// M, and what [`TaskDynamics::add_residual_change`] needs) and the actuation. An instance keeps it across
/// control periods ([`TaskDynamics::with_state`], [`TaskDynamics::into_state`]).
#[derive(Debug, Clone, Default)]
pub struct EvaluationState {
    terms: [RodTerms; 3],
    model_terms: RodTerms,
    last: Actuation,
    evaluated: bool,
    pairing: Option<Pairing>,
    model_sharing: Option<ModelSharing>,
    /// Whether this evaluation already evaluated the controller's model (with the plant, in one recursion).
    model_evaluated: bool,
}

/// Whether a reference and a plant rod are evaluated as a pair ([`Rod::evaluate_planar_pair`]): both are
/// planar and they share their kinematics. Decided once per pair of rods (the comparison reads both grids);
/// holding the `Arc`s keeps the rods, and so the answer, from changing under it.
#[derive(Debug, Clone)]
struct Pairing {
    reference: Arc<Rod>,
    plant: Arc<Rod>,
    paired: bool,
}

/// Whether the plant and the controller's model of it are evaluated in one 6-D recursion
/// ([`Rod::evaluate_6d_sharing`]): they share their kinematics (a randomized plant and its nominal model differ
/// in density and tendons only). Decided once per pair of rods, as [`Pairing`].
#[derive(Debug, Clone)]
struct ModelSharing {
    plant: Arc<Rod>,
    model: Arc<Rod>,
    shares: bool,
}

impl EvaluationState {
    /// Whether `rods`' plant and controller model are evaluated in one 6-D recursion: there is a model, it
    /// shares the plant's kinematics (the answer cached for these rods), and both take the 6-D pass under
    /// their gravity (where [`Rod::evaluate`] would take it too).
    fn model_shares_plant(&mut self, rods: &TaskRods) -> bool {
        let Some(model) = &rods.model else {
            return false;
        };
        let known = self
            .model_sharing
            .as_ref()
            .is_some_and(|s| Arc::ptr_eq(&s.plant, &rods.plant) && Arc::ptr_eq(&s.model, model));
        if !known {
            self.model_sharing = Some(ModelSharing {
                plant: rods.plant.clone(),
                model: model.clone(),
                shares: rods.plant.shares_kinematics(model),
            });
        }
        self.model_sharing.as_ref().is_some_and(|s| s.shares)
            && !rods.plant.is_planar(&rods.gravity)
            && !model.is_planar(&rods.model_gravity)
    }

    /// Whether `rods`' reference and plant are evaluated in one pass (the answer cached for these rods).
    fn paired(&mut self, rods: &TaskRods) -> bool {
        let known = self.pairing.as_ref().is_some_and(|p| {
            Arc::ptr_eq(&p.reference, &rods.reference) && Arc::ptr_eq(&p.plant, &rods.plant)
        });
        if !known {
            self.pairing = Some(Pairing {
                reference: rods.reference.clone(),
                plant: rods.plant.clone(),
                paired: rods.reference.shares_planar_kinematics(&rods.plant),
            });
        }
        let paired = self.pairing.as_ref().is_some_and(|p| p.paired);
        paired && rods.reference.is_planar(&Vec3::zeros()) && rods.plant.is_planar(&rods.gravity)
    }
}

/// The plant's commanded tensions (feedforward + residual, clipped to [0, T_max]) and the generalized
/// inputs they make (−(T + pretension), slack tendons carrying nothing).
fn plant_inputs(
    feedforward: &[f64; MAX_TENDONS],
    residual: &[f64; MAX_TENDONS],
    pretension: &[f64; MAX_TENDONS],
    tension_max_n: f64,
    count: usize,
) -> ([f64; MAX_TENDONS], [f64; MAX_TENDONS]) {
    let mut tensions = [0.0; MAX_TENDONS];
    let mut inputs = [0.0; MAX_TENDONS];
    for i in 0..count {
        tensions[i] = (feedforward[i] + residual[i]).clamp(0.0, tension_max_n);
        inputs[i] = -(tensions[i] + pretension[i]).max(0.0);
    }
    (tensions, inputs)
}

impl<'a> TaskDynamics<'a> {
    /// Prepares the dynamics of one control period of `task` on `rods` (the task's nominal rods or an
    /// episode's randomized ones), with the controller and its settings from the task's config.
    pub fn new(
        task: &'a CompiledTask,
        rods: &'a TaskRods,
        profile: &'a ReferenceProfile,
        residual_n: &'a [f64; MAX_TENDONS],
    ) -> Self {
        Self::with_state(task, rods, profile, residual_n, Box::default())
    }

    /// As [`new`](Self::new), continuing from the state a previous period's dynamics left
    /// ([`into_state`](Self::into_state)) on the same rods.
    pub fn with_state(
        task: &'a CompiledTask,
        rods: &'a TaskRods,
        profile: &'a ReferenceProfile,
        residual_n: &'a [f64; MAX_TENDONS],
        state: Box<EvaluationState>,
    ) -> Self {
        let cfg = &task.config;
        Self {
            rods,
            profile,
            residual_n,
            feedforward: cfg.feedforward,
            tension_max_n: cfg.tension_max_n,
            allocation_damping: cfg.allocation_damping,
            controlled_rows: &task.controlled_rows,
            controller: cfg.controller,
            static_optimum: task.static_optimum.as_deref(),
            state,
        }
    }

    /// The evaluation state, for the next period's [`with_state`](Self::with_state).
    pub fn into_state(self) -> Box<EvaluationState> {
        self.state
    }

    /// The actuation at the last evaluation.
    pub fn last(&self) -> &Actuation {
        &self.state.last
    }

    /// Adds to `qdd` (the task state's acceleration, consistent with the residual `previous`) the change of
    /// the plant's acceleration when the held residual becomes this period's, `M_p⁻¹ B_p Δu`, with `M_p`,
    /// `B_p` and the feedforward tensions of the last evaluation. Exact in the residual: the plant's
    /// acceleration is affine in its tendon inputs and the feedforward does not depend on the residual.
    /// Reference and baseline rows are unchanged. Errors (leaving `qdd` unchanged) if nothing was evaluated
    /// yet or the mass matrix is not SPD.
    pub fn add_residual_change(
        &self,
        previous: &[f64; MAX_TENDONS],
        qdd: &mut [f64],
    ) -> Result<(), SystemError> {
        let st = &self.state;
        if !st.evaluated {
            return Err(SystemError::NonFinite {
                what: "carried acceleration (nothing evaluated yet)",
            });
        }
        let rods = self.rods;
        let (n, np) = (rods.reference.dof(), rods.plant.n_tendons());
        let ff = &st.last.feedforward.tensions;
        let (_, u_old) = plant_inputs(ff, previous, &rods.pretension_n, self.tension_max_n, np);
        let (_, u_new) = plant_inputs(ff, self.residual_n, &rods.pretension_n, self.tension_max_n, np);
        let mut du = [0.0; MAX_TENDONS];
        for i in 0..np {
            du[i] = u_new[i] - u_old[i];
        }
        let mut change = rods.plant.tendon_force(&st.terms[1], &du[..np]);
        if !cholesky_solve_in_place(n, &st.terms[1].mass, &mut change) {
            return Err(SystemError::Singular { what: "mass matrix" });
        }
        for a in 0..n {
            qdd[n + a] += change[a];
        }
        Ok(())
    }

    /// Whether the law cancels the plant's own stiffness and damping on the controlled rows (through τ_p).
    fn cancels_plant_stiffness(&self) -> bool {
        matches!(
            self.controller,
            ControllerKind::ThesisEq32 | ControllerKind::InertiaCorrected
        )
    }

    /// The feedforward at (t, reference state, plant state), given the reference's evaluated terms and
    /// tensions (and its q̈ `a_ref`, which only the inertia-corrected law reads); evaluates the controller
    /// model at the plant state if it differs from the plant.
    fn controller(
        &mut self,
        q: &[f64],
        qd: &[f64],
        t_ref: &[f64; MAX_TENDONS],
        a_ref: Option<&[f64]>,
    ) -> Feedforward {
        let rods = self.rods;
        let n = rods.reference.dof();
        let (qr, qp) = (&q[..n], &q[n..2 * n]);
        let (qdr, qdp) = (&qd[..n], &qd[n..2 * n]);
        let (model, mterms) = match &rods.model {
            Some(m) => {
                if !self.state.model_evaluated {
                    m.evaluate(qp, qdp, &rods.model_gravity, &mut self.state.model_terms);
                }
                (m, &self.state.model_terms)
            }
            None => (&rods.plant, &self.state.terms[1]),
        };
        if matches!(
            self.controller,
            ControllerKind::GravityCompensation | ControllerKind::StaticOptimal
        ) {
            // Balance gravity and reproduce the reference's tendon force; the static optimum adds its tabulated
            // offset (the residual whose closed-loop equilibrium minimises the linkage error).
            let pull = tendon_pull(&self.state.terms[0], n, &t_ref[..rods.reference.n_tendons()]);
            let gc = gravity_compensation_tensions(
                model,
                mterms,
                self.controlled_rows,
                &pull,
                self.tension_max_n,
                self.allocation_damping,
            );
            return match self.static_optimum {
                Some(table) if self.controller == ControllerKind::StaticOptimal => {
                    let offset = table.offset(t_ref[0]);
                    offset_tensions(&gc, &offset[..model.n_tendons()], self.tension_max_n)
                }
                _ => gc,
            };
        }
        let tau_p = internal_force(model, mterms, qp, qdp);
        let target = if self.controller == ControllerKind::InertiaCorrected {
            // f* = τ_p − F_g + M_p q̈_r: eq. (32) with B_r u_r − τ_r (= M_r q̈_r) replaced by M_p q̈_r.
            let a_ref = a_ref.expect("the inertia-corrected law is given the reference's q̈");
            let mut target = tau_p - mterms.gravity;
            for a in 0..n {
                for c in 0..n {
                    target[a] += mterms.mass[(a, c)] * a_ref[c];
                }
            }
            target
        } else {
            let tau_r = internal_force(&rods.reference, &self.state.terms[0], qr, qdr);
            let mut target = tau_p - tau_r - mterms.gravity;
            for i in 0..rods.reference.n_tendons() {
                for a in 0..n {
                    target[a] -= self.state.terms[0].tendon_matrix[(a, i)] * t_ref[i];
                }
            }
            target
        };
        feedforward_tensions(
            model,
            mterms,
            self.controlled_rows,
            &target,
            self.tension_max_n,
            self.allocation_damping,
        )
    }
}

impl SecondOrderSystem for TaskDynamics<'_> {
    fn dof(&self) -> usize {
        self.rods.reference.dof() * self.rods.count()
    }

    fn acceleration(&mut self, t: f64, q: &[f64], qd: &[f64], qdd: &mut [f64]) -> Result<(), SystemError> {
        let rods = self.rods;
        let n = rods.reference.dof();
        let t_ref = self.profile.tensions(t);
        self.state.evaluated = false;
        let (qr, qp) = (&q[..n], &q[n..2 * n]);
        let (qdr, qdp) = (&qd[..n], &qd[n..2 * n]);
        let paired = self.state.paired(rods);
        if paired {
            // One pass for both rods: the same terms, bit for bit, as the two evaluations below.
            let [tr, tp, _] = &mut self.state.terms;
            let (reference, plant) = (&*rods.reference, &*rods.plant);
            let gravity = [&Vec3::zeros(), &rods.gravity];
            Rod::evaluate_planar_pair([reference, plant], [qr, qp], [qdr, qdp], gravity, [tr, tp]);
        } else {
            rods.reference
                .evaluate(qr, qdr, &Vec3::zeros(), &mut self.state.terms[0]);
        }
        let nr = rods.reference.n_tendons();
        let mut u_ref = [0.0; MAX_TENDONS];
        for i in 0..nr {
            u_ref[i] = -t_ref[i];
        }
        // With both rods' terms from one pass and a feedforward that does not read the reference's q̈, the two
        // mass-matrix solves run as a pair after the feedforward (the same bits as one after the other).
        let solve_pair = paired && self.controller != ControllerKind::InertiaCorrected;
        let reference_force = if solve_pair {
            Some(
                rods.reference
                    .generalized_force(&self.state.terms[0], qr, qdr, &u_ref[..nr]),
            )
        } else {
            rods.reference
                .acceleration_from(&self.state.terms[0], qr, qdr, &u_ref[..nr], &mut qdd[..n])?;
            None
        };
        self.state.model_evaluated = false;
        if !paired {
            if self.feedforward && self.state.model_shares_plant(rods) {
                // The plant and the controller's model at the plant state from one recursion: the same bits as
                // the plant's evaluation here and the model's in the controller.
                let state = &mut *self.state;
                let model = rods.model.as_deref().expect("a model shares the plant");
                let gravity = [&rods.gravity, &rods.model_gravity];
                let out = [&mut state.terms[1], &mut state.model_terms];
                Rod::evaluate_6d_sharing([&*rods.plant, model], qp, qdp, gravity, out);
                state.model_evaluated = true;
            } else {
                rods.plant
                    .evaluate(qp, qdp, &rods.gravity, &mut self.state.terms[1]);
            }
        }
        let ff = if self.feedforward {
            let a_ref = reference_force.is_none().then_some(&qdd[..n]);
            self.controller(q, qd, &t_ref, a_ref)
        } else {
            Feedforward::default()
        };
        let np = rods.plant.n_tendons();
        let (t_plant, u_plant) = plant_inputs(
            &ff.tensions,
            self.residual_n,
            &rods.pretension_n,
            self.tension_max_n,
            np,
        );
        let (qdd_ref, qdd_rest) = qdd.split_at_mut(n);
        let qdd_plant = &mut qdd_rest[..n];
        match reference_force {
            Some(f_ref) => {
                let terms = [&self.state.terms[0], &self.state.terms[1]];
                let f_plant = rods.plant.generalized_force(terms[1], qp, qdp, &u_plant[..np]);
                Rod::accelerations_pair(terms, [f_ref, f_plant], [qdd_ref, qdd_plant])?;
            }
            None => rods
                .plant
                .acceleration_from(&self.state.terms[1], qp, qdp, &u_plant[..np], qdd_plant)?,
        }
        if let Some(b) = &rods.baseline {
            let (qb, qdb) = (&q[2 * n..3 * n], &qd[2 * n..3 * n]);
            b.evaluate(qb, qdb, &rods.gravity, &mut self.state.terms[2]);
            b.acceleration_from(
                &self.state.terms[2],
                qb,
                qdb,
                &u_ref[..nr],
                &mut qdd[2 * n..3 * n],
            )?;
        }
        self.state.last = Actuation {
            feedforward: ff,
            plant_tensions_n: t_plant,
            reference_tensions_n: t_ref,
        };
        self.state.evaluated = true;
        Ok(())
    }

    /// Block matrices of the coupled system. With the feedforward on, the plant's controlled (bending) rows no
    /// longer feel the plant's own K and D (eq. 32 and its inertia-corrected form cancel them through τ_p) but
    /// the reference's, through τ_r: those rows get K and D in the reference's columns instead, so that the
    /// simplified Newton iteration sees the closed loop it is solving. While the feedforward is saturated (a
    /// tension at a bound) it no longer cancels them, and the plain block-diagonal matrices are used.
    fn iteration_matrices(&self, m: &mut [f64], k: &mut [f64], d: &mut [f64]) {
        // Keep `decoupled_leading` true: the reference's rows (the first block) stay in its own columns.
        let rods = self.rods;
        let n = rods.reference.dof();
        let total = n * rods.count();
        m.fill(0.0);
        k.fill(0.0);
        d.fill(0.0);
        let list = [Some(&rods.reference), Some(&rods.plant), rods.baseline.as_ref()];
        for (r, rod) in list.iter().enumerate() {
            let Some(rod) = rod else { continue };
            let o = r * n;
            for a in 0..n {
                let controlled = r == 1
                    && self.feedforward
                    && self.cancels_plant_stiffness()
                    && !self.state.last.feedforward.saturated
                    && self.controlled_rows.contains(&a);
                for c in 0..n {
                    let idx = (o + a) * total + o + c;
                    m[idx] = self.state.terms[r].mass[(a, c)];
                    if controlled {
                        let to_ref = (o + a) * total + c;
                        k[to_ref] = rods.reference.stiffness()[(a, c)];
                        d[to_ref] = rods.reference.damping()[(a, c)];
                    } else {
                        k[idx] = rod.stiffness()[(a, c)];
                        d[idx] = rod.damping()[(a, c)];
                    }
                }
            }
        }
    }

    /// The reference rod does not feel the plant or the baseline: its rows stay in its own columns.
    fn decoupled_leading(&self) -> usize {
        self.rods.reference.dof()
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.profile.breakpoints()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::TaskConfig;
    use rand::SeedableRng;

    fn relative_gap(a: &[f64], b: &[f64]) -> f64 {
        let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs())) / scale
    }

    // Guards: the carried acceleration's correction is exact in the residual. At a bent, moving state of
    // the thesis task (and of its lateral variant, 5 plant tendons with pretension), the acceleration
    // evaluated with residual r₀ plus `add_residual_change` equals a fresh evaluation with r₁ to 1e-12
    // (relative to the largest entry), including a tendon the new residual drives into the clip at 0 N and
    // one it drives into the ceiling; the reference rows are left untouched, and the plant's rows do move (≥ 1e-3 relative).
    #[test]
    fn residual_change_matches_a_fresh_evaluation() {
        let lateral = crate::registry::default_config(crate::registry::GRAV_COMP_LATERAL_V2).unwrap();
        for config in [TaskConfig::default(), lateral] {
            let task = CompiledTask::new(config).unwrap();
            let mut rods = task.nominal.clone();
            rods.pretension_n[0] = 0.3;
            let n = rods.reference.dof();
            let np = rods.plant.n_tendons();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
            let profile = task
                .config
                .reference
                .sample(rods.reference.n_tendons(), 20.0, &mut rng);
            let dof = n * rods.count();
            let q: Vec<f64> = (0..dof).map(|i| 0.4 * ((i as f64) * 0.7).sin()).collect();
            let qd: Vec<f64> = (0..dof).map(|i| 0.3 * ((i as f64) * 1.3).cos()).collect();
            let t = 1.5;
            let r0 = [0.5, -0.2, 0.1, 0.3, -0.4, 0.0, 0.0, 0.0];
            let mut r1 = [0.0; MAX_TENDONS];
            for i in 0..np {
                r1[i] = -r0[i] + 0.25 * i as f64;
            }
            r1[0] = -40.0; // clipped at 0 N
            r1[1] = 40.0; // clipped at the ceiling
            let mut carried = vec![0.0; dof];
            let mut dynamics = TaskDynamics::new(&task, &rods, &profile, &r0);
            dynamics.acceleration(t, &q, &qd, &mut carried).unwrap();
            let before = carried.clone();
            let dynamics = TaskDynamics::with_state(&task, &rods, &profile, &r1, dynamics.into_state());
            dynamics.add_residual_change(&r0, &mut carried).unwrap();
            let mut fresh = vec![0.0; dof];
            TaskDynamics::new(&task, &rods, &profile, &r1)
                .acceleration(t, &q, &qd, &mut fresh)
                .unwrap();
            let gap = relative_gap(&carried, &fresh);
            assert!(gap <= 1e-12, "np = {np}: relative gap {gap:e}");
            assert_eq!(carried[..n], before[..n], "reference rows untouched");
            let moved = relative_gap(&before[n..2 * n], &fresh[n..2 * n]);
            assert!(
                moved > 1e-3,
                "the residual change must move the plant ({moved:e})"
            );
        }
    }

    // Guards: with nothing evaluated there is nothing to correct: an error, and the acceleration untouched.
    #[test]
    fn residual_change_needs_an_evaluation() {
        let task = CompiledTask::new(TaskConfig::default()).unwrap();
        let profile = task
            .config
            .reference
            .sample(1, 20.0, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0));
        let r = [1.0; MAX_TENDONS];
        let dynamics = TaskDynamics::new(&task, &task.nominal, &profile, &r);
        let mut a = vec![0.25; dynamics.dof()];
        assert!(dynamics.add_residual_change(&[0.0; MAX_TENDONS], &mut a).is_err());
        assert!(a.iter().all(|&x| x == 0.25));
    }

    /// The task ODE's acceleration at t = 1.5 s and (q, q̇) = `state_q`, from `state`: its bits, the plant's
    /// tensions and the evaluation state it leaves.
    fn accelerate(
        task: &CompiledTask,
        rods: &TaskRods,
        profile: &ReferenceProfile,
        residual: &[f64; MAX_TENDONS],
        (q, qd): (&[f64], &[f64]),
        state: Box<EvaluationState>,
    ) -> (Vec<u64>, [f64; MAX_TENDONS], Box<EvaluationState>) {
        let mut d = TaskDynamics::with_state(task, rods, profile, residual, state);
        let mut qdd = vec![0.0; q.len()];
        d.acceleration(1.5, q, qd, &mut qdd).unwrap();
        let bits: Vec<u64> = qdd.iter().map(|v| v.to_bits()).collect();
        (bits, d.last().plant_tensions_n, d.into_state())
    }

    // Guards: the thesis task's reference and plant are evaluated as a pair, and the pair changes nothing:
    // the acceleration (every rod's rows) and the actuation are the same bits as with two evaluations, for the
    // default task and for its baseline-carrying variant. The answer follows the rods: a plant with other
    // kinematics is not paired, and the nominal plant is paired again.
    #[test]
    fn paired_evaluation_is_the_two_evaluations() {
        let with_baseline = TaskConfig {
            baseline: true,
            ..TaskConfig::default()
        };
        // The inertia-corrected law reads the reference's q̈, so its two mass-matrix solves stay apart; the
        // others pair them too.
        let with = |controller| TaskConfig {
            controller,
            ..TaskConfig::default()
        };
        let configs = [
            TaskConfig::default(),
            with_baseline,
            with(ControllerKind::GravityCompensation),
            with(ControllerKind::InertiaCorrected),
        ];
        for config in configs {
            let task = CompiledTask::new(config).unwrap();
            let rods = task.nominal.clone();
            let profile = task.config.reference.sample(
                rods.reference.n_tendons(),
                20.0,
                &mut rand_chacha::ChaCha8Rng::seed_from_u64(5),
            );
            let dof = rods.reference.dof() * rods.count();
            let q: Vec<f64> = (0..dof).map(|i| 0.4 * ((i as f64) * 0.7).sin()).collect();
            let qd: Vec<f64> = (0..dof).map(|i| 0.3 * ((i as f64) * 1.3).cos()).collect();
            let r = [0.5, -0.2, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0];
            let evaluate = |state| accelerate(&task, &rods, &profile, &r, (&q, &qd), state);
            let (paired, tensions, mut state) = evaluate(Box::default());
            assert!(
                state.pairing.as_ref().is_some_and(|p| p.paired),
                "the thesis rods pair"
            );
            // The same rods, told not to pair.
            state.pairing.as_mut().unwrap().paired = false;
            let (single, single_tensions, _) = evaluate(state);
            assert_eq!(paired, single);
            assert_eq!(tensions, single_tensions);
        }
        let task = CompiledTask::new(TaskConfig::default()).unwrap();
        let mut rods = task.nominal.clone();
        let mut state = EvaluationState::default();
        assert!(state.paired(&rods));
        let mut params = rods.plant.params().clone();
        params.quadrature_points += 1;
        rods.plant = Arc::new(Rod::new(params, rods.plant.tendons().to_vec()).unwrap());
        assert!(!state.paired(&rods));
        rods.plant = task.nominal.plant.clone();
        assert!(state.paired(&rods));
        // A plant under gravity out of the plane takes its own (6-D) pass.
        rods.gravity = Vec3::new(0.0, 1e-9, -9.81);
        assert!(!state.paired(&rods));
    }

    // Guards: a randomized lateral plant and the controller's nominal model of it (other density, tendons and
    // gravity) are evaluated from one 6-D recursion, and that changes nothing: the acceleration and the
    // actuation are the same bits as with the model evaluated on its own in the controller.
    #[test]
    fn model_shared_evaluation_is_the_two_evaluations() {
        let config = crate::registry::default_config(crate::registry::GRAV_COMP_LATERAL_V3).unwrap();
        let task = CompiledTask::new(config).unwrap();
        let mut rods = task.nominal.clone();
        let mut params = rods.plant.params().clone();
        params.material.density_kg_m3 *= 1.07;
        let mut tendons = rods.plant.tendons().to_vec();
        tendons.reverse();
        rods.model = Some(task.nominal.plant.clone());
        rods.plant = Arc::new(Rod::new(params, tendons).unwrap());
        rods.gravity = Vec3::new(0.3, -0.2, -9.7);
        let profile = task.config.reference.sample(
            rods.reference.n_tendons(),
            20.0,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(9),
        );
        let dof = rods.reference.dof() * rods.count();
        let q: Vec<f64> = (0..dof).map(|i| 0.3 * ((i as f64) * 0.9).sin()).collect();
        let qd: Vec<f64> = (0..dof).map(|i| 0.2 * ((i as f64) * 1.1).cos()).collect();
        let r = [0.4, -0.1, 0.2, 0.3, -0.2, 0.0, 0.0, 0.0];
        let evaluate = |state| accelerate(&task, &rods, &profile, &r, (&q, &qd), state);
        let (shared, tensions, mut state) = evaluate(Box::default());
        assert!(
            state.model_evaluated,
            "the lateral plant and its model share one recursion"
        );
        state.model_sharing.as_mut().unwrap().shares = false;
        let (single, single_tensions, state) = evaluate(state);
        assert!(!state.model_evaluated);
        assert_eq!(shared, single);
        assert_eq!(tensions, single_tensions);
        assert!(tensions.iter().any(|t| *t > 0.0), "the feedforward pulls");
    }
}
