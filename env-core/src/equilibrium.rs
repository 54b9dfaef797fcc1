//! Static equilibria of rods: −B(q) T − K q + F_g(q) = 0 for given tensions (reference, baseline), and the
//! static variant of the feedforward: the plant equilibrium whose controlled (bending) coordinates equal the
//! reference's, solving for the tensions and the free (elongation) coordinates together.

use crate::control::{bounded_least_squares, Feedforward};
use crate::math::Vec3;
use crate::rod::{DofVec, ModelError, Rod, RodTerms, MAX_DOF, MAX_TENDONS};
use crate::statics::{solve_static, StaticSolution, StaticsConfig, StaticsError};
use crate::system::{StaticSystem, SystemError};

/// R(q; λ) = λ (−B(q) T + F_g(q)) − K q + (1 − λ) K q₀: the rod's static residual, homotopy from the
/// initial guess q₀ (the solution at λ = 0) to the loaded rod at λ = 1.
pub struct RodEquilibrium<'a> {
    rod: &'a Rod,
    tensions_n: &'a [f64],
    gravity: Vec3,
    q0: DofVec,
    terms: RodTerms,
}

impl<'a> RodEquilibrium<'a> {
    /// The problem for `rod` under `tensions_n` (N, pull) and `gravity` (m/s²), homotopy from `q0`.
    pub fn new(rod: &'a Rod, tensions_n: &'a [f64], gravity: Vec3, q0: &[f64]) -> Self {
        let mut q = DofVec::zeros();
        q.as_mut_slice()[..q0.len()].copy_from_slice(q0);
        Self {
            rod,
            tensions_n,
            gravity,
            q0: q,
            terms: RodTerms::default(),
        }
    }
}

fn finite(r: &[f64]) -> Result<(), SystemError> {
    if r.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(SystemError::NonFinite {
            what: "static residual",
        })
    }
}

impl StaticSystem for RodEquilibrium<'_> {
    fn dof(&self) -> usize {
        self.rod.dof()
    }

    fn residual(&mut self, q: &[f64], load: f64, r: &mut [f64]) -> Result<(), SystemError> {
        let n = self.rod.dof();
        let zeros = [0.0; MAX_DOF];
        self.rod.evaluate(q, &zeros[..n], &self.gravity, &mut self.terms);
        let u: Vec<f64> = self.tensions_n.iter().map(|t| -t).collect();
        let load_force = self.rod.tendon_force(&self.terms, &u) + self.terms.gravity;
        homotopy_residual(self.rod, q, &self.q0, load, &load_force, r)
    }
}

/// R(q; λ) = λ f − K q + (1 − λ) K q₀ on the rod's n rows: the load homotopy of a static residual whose
/// applied generalized force at q is `load_force`; an error if any entry is not finite.
pub(crate) fn homotopy_residual(
    rod: &Rod,
    q: &[f64],
    q0: &DofVec,
    load: f64,
    load_force: &DofVec,
    r: &mut [f64],
) -> Result<(), SystemError> {
    let n = rod.dof();
    let k = rod.stiffness();
    for a in 0..n {
        let mut kq = 0.0;
        let mut kq0 = 0.0;
        for c in 0..n {
            kq += k[(a, c)] * q[c];
            kq0 += k[(a, c)] * q0[c];
        }
        r[a] = load * load_force[a] - kq + (1.0 - load) * kq0;
    }
    finite(&r[..n])
}

/// Solves the static equilibrium of `rod` under `tensions_n` and `gravity`, starting from `q0`.
pub fn rod_equilibrium(
    rod: &Rod,
    tensions_n: &[f64],
    gravity: Vec3,
    q0: &[f64],
    config: &StaticsConfig,
) -> Result<(Vec<f64>, StaticSolution), StaticsError> {
    let mut sys = RodEquilibrium::new(rod, tensions_n, gravity, q0);
    let mut q = q0.to_vec();
    let sol = solve_static(&mut sys, &mut q, config)?;
    Ok((q, sol))
}

/// The static feedforward's unknowns x = [T (one per plant tendon); q_free (the uncontrolled coordinates)]
/// with q = q_ref on the controlled rows, and the residual −B(q) T − K q + F_g(q) (all n rows).
pub struct StaticFeedforward<'a> {
    plant: &'a Rod,
    free: Vec<usize>,
    q_ref: Vec<f64>,
    gravity: Vec3,
    terms: RodTerms,
}

impl<'a> StaticFeedforward<'a> {
    /// The problem; needs as many tendons as controlled coordinates (a square system).
    pub fn new(
        plant: &'a Rod,
        controlled: &[usize],
        q_ref: &[f64],
        gravity: Vec3,
    ) -> Result<Self, ModelError> {
        if plant.n_tendons() != controlled.len() {
            return Err(ModelError::invalid(
                "plant_tendons",
                format!(
                    "the static feedforward needs one tendon per controlled coordinate ({} tendons, {} coordinates)",
                    plant.n_tendons(),
                    controlled.len()
                ),
            ));
        }
        let free = (0..plant.dof()).filter(|i| !controlled.contains(i)).collect();
        Ok(Self {
            plant,
            free,
            q_ref: q_ref.to_vec(),
            gravity,
            terms: RodTerms::default(),
        })
    }

    fn configuration(&self, x: &[f64]) -> Vec<f64> {
        let mut q = self.q_ref.clone();
        let nt = self.plant.n_tendons();
        for (k, &i) in self.free.iter().enumerate() {
            q[i] = x[nt + k];
        }
        q
    }
}

impl StaticSystem for StaticFeedforward<'_> {
    fn dof(&self) -> usize {
        self.plant.n_tendons() + self.free.len()
    }

    fn residual(&mut self, x: &[f64], _load: f64, r: &mut [f64]) -> Result<(), SystemError> {
        let n = self.plant.dof();
        let nt = self.plant.n_tendons();
        let q = self.configuration(x);
        let zeros = [0.0; MAX_DOF];
        self.plant
            .evaluate(&q, &zeros[..n], &self.gravity, &mut self.terms);
        let u: Vec<f64> = x[..nt].iter().map(|t| -t).collect();
        let f = self.plant.tendon_force(&self.terms, &u) + self.terms.gravity;
        let k = self.plant.stiffness();
        for a in 0..n {
            let mut kq = 0.0;
            for c in 0..n {
                kq += k[(a, c)] * q[c];
            }
            r[a] = f[a] - kq;
        }
        finite(&r[..n])
    }
}

/// Result of the static feedforward.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticFeedforwardSolution {
    /// Plant tensions (N), in [0, T_max].
    pub tensions_n: Vec<f64>,
    /// Plant equilibrium under those tensions.
    pub q_plant: Vec<f64>,
    /// Whether the exact solution needed a tension outside [0, T_max] (then the tensions are the bounded
    /// least-squares ones and the plant's bending only approximately matches the reference's).
    pub saturated: bool,
}

/// The plant equilibrium whose controlled coordinates equal `q_ref`'s, with the free coordinates and the
/// tensions solved together. If a tension leaves [0, T_max], the tensions are re-solved by bounded least
/// squares at the unconstrained configuration, reported as saturated, and the plant's true equilibrium
/// under them is returned.
pub fn static_feedforward(
    plant: &Rod,
    controlled: &[usize],
    q_ref: &[f64],
    gravity: Vec3,
    tension_max_n: f64,
    config: &StaticsConfig,
) -> Result<StaticFeedforwardSolution, StaticsError> {
    let n = plant.dof();
    let nt = plant.n_tendons();
    let mut sys = StaticFeedforward::new(plant, controlled, q_ref, gravity).map_err(|e| StaticsError {
        cause: crate::statics::StaticsFailure::InvalidArgument(e.to_string()),
        iterations: 0,
        residual_norm: f64::NAN,
        load: 0.0,
        q: q_ref.to_vec(),
    })?;
    // Initial guess: the tensions that balance −K q + F_g on the controlled rows at q_ref (least squares).
    let mut terms = RodTerms::default();
    let zeros = [0.0; MAX_DOF];
    plant.evaluate(q_ref, &zeros[..n], &gravity, &mut terms);
    let guess = balance_tensions(plant, &terms, controlled, q_ref, f64::INFINITY);
    let mut x: Vec<f64> = guess.tensions[..nt].to_vec();
    x.extend(sys.free.iter().map(|&i| q_ref[i]));
    solve_static(&mut sys, &mut x, config)?;
    let q = sys.configuration(&x);
    let tensions = &x[..nt];
    if tensions.iter().all(|t| *t >= 0.0 && *t <= tension_max_n) {
        return Ok(StaticFeedforwardSolution {
            tensions_n: tensions.to_vec(),
            q_plant: q,
            saturated: false,
        });
    }
    plant.evaluate(&q, &zeros[..n], &gravity, &mut terms);
    let clipped = balance_tensions(plant, &terms, controlled, &q, tension_max_n);
    let t = clipped.tensions[..nt].to_vec();
    let (qp, _) = rod_equilibrium(plant, &t, gravity, &q, config)?;
    Ok(StaticFeedforwardSolution {
        tensions_n: t,
        q_plant: qp,
        saturated: true,
    })
}

/// Tensions in [0, hi] minimizing ‖P(−B T − K q + F_g)‖ on the controlled rows at a configuration.
fn balance_tensions(plant: &Rod, terms: &RodTerms, rows: &[usize], q: &[f64], hi: f64) -> Feedforward {
    let n = plant.dof();
    let mut a = [[0.0; MAX_TENDONS]; MAX_DOF];
    let mut b = [0.0; MAX_DOF];
    for (r, &row) in rows.iter().enumerate() {
        for i in 0..plant.n_tendons() {
            a[r][i] = terms.tendon_matrix[(row, i)];
        }
        let mut kq = 0.0;
        for c in 0..n {
            kq += plant.stiffness()[(row, c)] * q[c];
        }
        // B T = F_g − K q on the controlled rows.
        b[r] = terms.gravity[row] - kq;
    }
    bounded_least_squares(&a, &b, rows.len(), plant.n_tendons(), hi)
}
