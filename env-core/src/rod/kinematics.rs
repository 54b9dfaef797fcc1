//! The base→tip kinematic recursion of GVS with 4th-order (Zanna) or 2nd-order Magnus steps
//! (`docs/model.md` §3): poses g, body Jacobians J, twists η = J q̇ and ψ = J̇ q̇ at every grid point.

use super::grid::Grid;
use super::{ModelError, Rod, MAX_DOF, REFERENCE_STRAIN};
use crate::math::{ad_apply, exp_se3, MagnusStep, Pose, Vec6};
use nalgebra::DMatrix;

/// √3/12, the coefficient of the commutator term of the 4th-order Magnus step.
const MAGNUS4_COMMUTATOR: f64 = 0.144_337_567_297_406_43;

/// What the pass knows at one grid point (body frame).
pub(crate) struct PointView<'a> {
    /// Index of the grid point.
    pub index: usize,
    /// Pose g(X).
    pub pose: &'a Pose,
    /// The n columns of the body Jacobian J(X).
    pub jac: &'a [Vec6],
    /// Body twist η = J q̇.
    pub twist: &'a Vec6,
    /// ψ = J̇ q̇.
    pub jdot_qd: &'a Vec6,
    /// Strain ξ = Φ q + ξ* at the point.
    pub strain: &'a Vec6,
}

/// The state of one point for callers outside the hot path (tests, plots, forward kinematics).
#[derive(Debug, Clone)]
pub struct NodeState {
    /// Normalized arc length.
    pub s: f64,
    /// Pose g(s) in the global frame.
    pub pose: Pose,
    /// Body Jacobian J(s), 6 × n.
    pub jacobian: DMatrix<f64>,
    /// Body twist η = J q̇.
    pub twist: Vec6,
    /// ψ = J̇ q̇.
    pub jdot_qd: Vec6,
}

/// A grid through chosen arc lengths (merged with the quadrature nodes, so the kinematics match the
/// dynamics') for forward kinematics at arbitrary s, built once and reused.
#[derive(Debug, Clone)]
pub struct KinematicGrid {
    pub(crate) grid: Grid,
    /// (grid index, position in `s`) for every requested s, ascending in grid index.
    pub(crate) order: Vec<(usize, usize)>,
    /// The requested arc lengths.
    pub s: Vec<f64>,
}

/// Calls `$f::<N>` with the compile-time DOF count N = `$n` for n ≤ 8, or N = [`MAX_DOF`] (with the count
/// taken at run time) for larger bases.
macro_rules! with_dof {
    ($n:expr, $f:ident $(::<$($g:ty),*>)? ($($arg:expr),*)) => {
        match $n {
            1 => $f::<1 $($(, $g)*)?>($($arg),*),
            2 => $f::<2 $($(, $g)*)?>($($arg),*),
            3 => $f::<3 $($(, $g)*)?>($($arg),*),
            4 => $f::<4 $($(, $g)*)?>($($arg),*),
            5 => $f::<5 $($(, $g)*)?>($($arg),*),
            6 => $f::<6 $($(, $g)*)?>($($arg),*),
            7 => $f::<7 $($(, $g)*)?>($($arg),*),
            8 => $f::<8 $($(, $g)*)?>($($arg),*),
            _ => $f::<{ $crate::rod::MAX_DOF } $($(, $g)*)?>($($arg),*),
        }
    };
}
pub(crate) use with_dof;

/// The DOF count a pass sized for N columns runs over: N itself (a compile-time constant) up to 8, the
/// rod's own count in the general path.
#[inline(always)]
pub(crate) fn columns<const N: usize>(dof: usize) -> usize {
    if N == MAX_DOF {
        dof
    } else {
        debug_assert_eq!(N, dof);
        N
    }
}

/// `[f(0), …, f(N − 1)]`, written as a plain loop so that it inlines (and vectorizes) in a pass.
#[inline(always)]
pub(super) fn lanes<T: Copy + Default, const N: usize>(mut f: impl FnMut(usize) -> T) -> [T; N] {
    let mut out = [T::default(); N];
    for (j, o) in out.iter_mut().enumerate() {
        *o = f(j);
    }
    out
}

/// Generalized coordinates (or their rates) placed on their strain rows once per pass, xⱼ e_{row j} (zero for
/// the padding columns of the general path), so that a strain ξ₀ + Φ x is a sum of scaled 6-vectors: no
/// indexed stores, whose partial writes stall the vector loads that follow them.
pub(super) struct OnRows<const N: usize>([Vec6; N]);

impl<const N: usize> OnRows<N> {
    pub(super) fn new(rows: &[usize; MAX_DOF], n: usize, x: &[f64]) -> Self {
        let mut v = [Vec6::zeros(); N];
        for j in 0..n {
            v[j][rows[j]] = x[j];
        }
        Self(v)
    }

    /// `start` + Σⱼ φⱼ xⱼ e_{row j}, summed in the order of j (the values of the indexed sum).
    #[inline(always)]
    pub(super) fn sum(&self, start: Vec6, phi: &[f64; MAX_DOF]) -> Vec6 {
        let mut xi = start;
        for j in 0..N {
            xi += self.0[j] * phi[j];
        }
        xi
    }

    /// ξ = Φ q + ξ* (for coordinates q).
    #[inline(always)]
    pub(super) fn strain(&self, phi: &[f64; MAX_DOF]) -> Vec6 {
        self.sum(Vec6::from_row_slice(&REFERENCE_STRAIN), phi)
    }

    /// ξ̇ = Φ q̇ (for rates q̇).
    #[inline(always)]
    pub(super) fn rate(&self, phi: &[f64; MAX_DOF]) -> Vec6 {
        self.sum(Vec6::zeros(), phi)
    }
}

/// Column `row` of ad_x = [[k̃, 0], [p̃, k̃]] (= ad_x e_row), read off without multiplying.
#[inline]
fn ad_column(x: &Vec6, row: usize) -> Vec6 {
    // Column j of the skew matrix of (a₀, a₁, a₂): a × e_j.
    let skew_col = |a0: f64, a1: f64, a2: f64, j: usize| match j {
        0 => [0.0, a2, -a1],
        1 => [-a2, 0.0, a0],
        _ => [a1, -a0, 0.0],
    };
    if row < 3 {
        let k = skew_col(x[0], x[1], x[2], row);
        let p = skew_col(x[3], x[4], x[5], row);
        Vec6::new(k[0], k[1], k[2], p[0], p[1], p[2])
    } else {
        let k = skew_col(x[0], x[1], x[2], row - 3);
        Vec6::new(0.0, 0.0, 0.0, k[0], k[1], k[2])
    }
}

/// The 4th-order (Zanna) or 2nd-order Magnus step of one interval: Ω, Ω̇ = Z q̇ and Ż q̇, with what is
/// needed to form the columns Zⱼ = ∂Ω/∂qⱼ.
pub(super) struct MagnusInterval {
    pub(super) omega: Vec6,
    pub(super) omega_dot: Vec6,
    pub(super) zdot_qd: Vec6,
    /// Strains at the two Zanna points (order 4 only).
    pub(super) xa: Vec6,
    pub(super) xb: Vec6,
    pub(super) h: f64,
    /// √3/12 h², the commutator's coefficient (order 4 only).
    pub(super) c2: f64,
    pub(super) fourth: bool,
}

impl MagnusInterval {
    #[inline(always)]
    pub(super) fn new<const N: usize>(
        grid: &Grid,
        k: usize,
        q: &OnRows<N>,
        qd: &OnRows<N>,
        fourth: bool,
    ) -> Self {
        let h = grid.h[k];
        let (phi_a, phi_b) = (&grid.phi_a[k], &grid.phi_b[k]);
        if fourth {
            let c2 = MAGNUS4_COMMUTATOR * h * h;
            let (xa, xb) = (q.strain(phi_a), q.strain(phi_b));
            let (xda, xdb) = (qd.rate(phi_a), qd.rate(phi_b));
            Self {
                omega: (xa + xb) * (0.5 * h) + ad_apply(&xa, &xb) * c2,
                omega_dot: (xda + xdb) * (0.5 * h) + (ad_apply(&xa, &xdb) - ad_apply(&xb, &xda)) * c2,
                zdot_qd: ad_apply(&xda, &xdb) * (2.0 * c2),
                xa,
                xb,
                h,
                c2,
                fourth,
            }
        } else {
            let xm = q.strain(phi_a);
            Self {
                omega: xm * h,
                omega_dot: qd.rate(phi_a) * h,
                zdot_qd: Vec6::zeros(),
                xa: xm,
                xb: xm,
                h,
                c2: 0.0,
                fourth,
            }
        }
    }

    /// Zⱼ = ∂Ω/∂qⱼ for the basis column with values `phi_a`, `phi_b` on strain row `row`:
    /// c₂ (φ_b ad_{ξa} − φ_a ad_{ξb}) e_row + (h/2)(φ_a + φ_b) e_row, the bracket read off as one column of
    /// ad_y with y = c₂ (φ_b ξa − φ_a ξb).
    #[inline(always)]
    fn z_column(&self, row: usize, phi_a: f64, phi_b: f64) -> Vec6 {
        if self.fourth {
            let y = self.xa * (self.c2 * phi_b) - self.xb * (self.c2 * phi_a);
            let mut z = ad_column(&y, row);
            z[row] += 0.5 * self.h * (phi_a + phi_b);
            z
        } else {
            let mut z = Vec6::zeros();
            z[row] = self.h * phi_a;
            z
        }
    }
}

/// One interval of the recursion: its Magnus interval and step (exp(Ω), T, T Ω̇, Ṫ Ω̇), with the twist
/// η ← Ad_{g⁻¹}(η + T Ω̇) and ψ ← Ad_{g⁻¹}(ψ + Ṫ Ω̇ + T Ż q̇ + ad_η T Ω̇) carried through it.
#[inline(always)]
pub(super) fn twist_step<const N: usize>(
    grid: &Grid,
    k: usize,
    q: &OnRows<N>,
    qd: &OnRows<N>,
    fourth: bool,
    eta: &mut Vec6,
    psi: &mut Vec6,
) -> (MagnusInterval, MagnusStep) {
    let iv = MagnusInterval::new(grid, k, q, qd, fourth);
    let step = MagnusStep::new(&iv.omega, &iv.omega_dot);
    let s_qd = step.t_omega_dot;
    let sdot_qd = step.tdot_omega_dot + step.tangent_apply(&iv.zdot_qd);
    let g = &step.pose;
    *psi = g.adjoint_inv_apply(&(*psi + sdot_qd + ad_apply(eta, &s_qd)));
    *eta = g.adjoint_inv_apply(&(*eta + s_qd));
    (iv, step)
}

impl Rod {
    pub(crate) fn rows(&self) -> [usize; MAX_DOF] {
        let mut r = [0usize; MAX_DOF];
        for (j, d) in self.dofs.iter().enumerate() {
            r[j] = d.row;
        }
        r
    }

    /// Runs the recursion over `grid` and calls `visit` at every point, base first.
    #[inline]
    pub(crate) fn pass<V: FnMut(&PointView)>(&self, grid: &Grid, q: &[f64], qd: &[f64], visit: V) {
        fn sized<const N: usize, V: FnMut(&PointView)>(
            rod: &Rod,
            grid: &Grid,
            q: &[f64],
            qd: &[f64],
            visit: V,
        ) {
            rod.pass_sized::<N, V>(grid, q, qd, visit)
        }
        with_dof!(self.dof(), sized::<V>(self, grid, q, qd, visit))
    }

    /// [`Rod::pass`] with the Jacobian held in N columns (N = n up to 8, see [`columns`]).
    #[inline(always)]
    pub(crate) fn pass_sized<const N: usize, V: FnMut(&PointView)>(
        &self,
        grid: &Grid,
        q: &[f64],
        qd: &[f64],
        mut visit: V,
    ) {
        let n = columns::<N>(self.dof());
        let rows = self.rows();
        let fourth = self.params.magnus_order == 4;
        let mut pose = self.base;
        let mut jac = [Vec6::zeros(); N];
        let mut eta = Vec6::zeros();
        let mut psi = Vec6::zeros();
        let (q_rows, qd_rows) = (OnRows::<N>::new(&rows, n, q), OnRows::<N>::new(&rows, n, qd));
        let strain0 = q_rows.strain(&grid.phi[0]);
        visit(&PointView {
            index: 0,
            pose: &pose,
            jac: &jac[..n],
            twist: &eta,
            jdot_qd: &psi,
            strain: &strain0,
        });
        for k in 1..grid.len() {
            let (iv, step) = twist_step(grid, k, &q_rows, &qd_rows, fourth, &mut eta, &mut psi);
            let g = &step.pose;
            let (phi_a, phi_b) = (&grid.phi_a[k], &grid.phi_b[k]);
            for j in 0..n {
                let z = iv.z_column(rows[j], phi_a[j], phi_b[j]);
                jac[j] = g.adjoint_inv_apply(&(jac[j] + step.tangent_apply(&z)));
            }
            pose = pose.compose(g);
            let strain = q_rows.strain(&grid.phi[k]);
            visit(&PointView {
                index: k,
                pose: &pose,
                jac: &jac[..n],
                twist: &eta,
                jdot_qd: &psi,
                strain: &strain,
            });
        }
    }

    /// Poses only (no Jacobian, twist or ψ) at every point of `grid`, base first: what forward kinematics
    /// needs, at the cost of one exponential per interval.
    /// Planar models take the SE(2) form ([`Rod::pose_pass_planar`]).
    pub(crate) fn pose_pass<V: FnMut(usize, &Pose)>(&self, grid: &Grid, q: &[f64], visit: V) {
        if self.planar_model {
            self.pose_pass_planar(grid, q, visit)
        } else {
            self.pose_pass_6d(grid, q, visit)
        }
    }

    /// [`Rod::pose_pass`] in SE(3), for any model.
    pub(crate) fn pose_pass_6d<V: FnMut(usize, &Pose)>(&self, grid: &Grid, q: &[f64], visit: V) {
        #[inline(always)]
        fn sized<const N: usize, V: FnMut(usize, &Pose)>(rod: &Rod, grid: &Grid, q: &[f64], mut visit: V) {
            let q_rows = OnRows::<N>::new(&rod.rows(), columns::<N>(rod.dof()), q);
            let fourth = rod.params.magnus_order == 4;
            let mut pose = rod.base;
            visit(0, &pose);
            for k in 1..grid.len() {
                let h = grid.h[k];
                let omega = if fourth {
                    let (xa, xb) = (q_rows.strain(&grid.phi_a[k]), q_rows.strain(&grid.phi_b[k]));
                    (xa + xb) * (0.5 * h) + ad_apply(&xa, &xb) * (MAGNUS4_COMMUTATOR * h * h)
                } else {
                    q_rows.strain(&grid.phi_a[k]) * h
                };
                pose = pose.compose(&exp_se3(&omega));
                visit(k, &pose);
            }
        }
        with_dof!(self.dof(), sized::<V>(self, grid, q, visit))
    }

    /// A grid for forward kinematics at the arc lengths `s` (each in [0, 1]).
    pub fn kinematic_grid(&self, s: &[f64]) -> Result<KinematicGrid, ModelError> {
        for (i, v) in s.iter().enumerate() {
            if !(v.is_finite() && (0.0..=1.0).contains(v)) {
                return Err(ModelError::invalid(
                    format!("s[{i}]"),
                    format!("must be in [0, 1], got {v}"),
                ));
            }
        }
        let mut points: Vec<f64> = self.quad.x.clone();
        points.extend_from_slice(s);
        points.sort_by(|a, b| a.total_cmp(b));
        points.dedup();
        let weights = vec![0.0; points.len()];
        let grid = Grid::new(&self.params, &self.dofs, &self.tendons, &points, &weights);
        let index: Vec<usize> = s
            .iter()
            .map(|v| points.iter().position(|p| p == v).expect("merged point"))
            .collect();
        let mut order: Vec<(usize, usize)> = index.iter().enumerate().map(|(slot, &i)| (i, slot)).collect();
        order.sort_unstable();
        Ok(KinematicGrid {
            grid,
            order,
            s: s.to_vec(),
        })
    }

    /// Poses g(s) at the grid's requested arc lengths, written to `out` (same length as `grid.s`).
    pub fn poses(&self, grid: &KinematicGrid, q: &[f64], out: &mut [Pose]) {
        let mut next = 0;
        self.pose_pass(&grid.grid, q, |k, pose| {
            // `grid.order` lists the outputs by grid point, ascending.
            while let Some(&(point, slot)) = grid.order.get(next) {
                if point != k {
                    break;
                }
                out[slot] = *pose;
                next += 1;
            }
        });
    }

    /// Pose, Jacobian, twist and J̇q̇ at every quadrature node (base, Gauss points, tip).
    pub fn node_states(&self, q: &[f64], qd: &[f64]) -> Vec<NodeState> {
        let n = self.dof();
        let mut out = Vec::with_capacity(self.quad.len());
        self.pass(&self.quad, q, qd, |p| {
            let mut jm = DMatrix::zeros(6, n);
            for j in 0..n {
                jm.set_column(j, &p.jac[j]);
            }
            out.push(NodeState {
                s: self.quad.x[p.index],
                pose: *p.pose,
                jacobian: jm,
                twist: *p.twist,
                jdot_qd: *p.jdot_qd,
            });
        });
        out
    }

    /// Pose g(1) of the tip.
    pub fn tip_pose(&self, q: &[f64]) -> Pose {
        let mut tip = self.base;
        self.pose_pass(&self.quad, q, |_, pose| tip = *pose);
        tip
    }
}
