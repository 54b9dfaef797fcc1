//! The exact planar (SE(2)) pass. When every basis row, tendon path, the base rotation and gravity lie in
//! the x–z plane ([`Rod::is_planar`]), rotations stay about y, positions and linear velocities in x–z,
//! and only three of the six components of every strain, twist and wrench are nonzero: angular y, linear
//! x and linear z. This pass runs the same recursion as the 6-D pass on those three components, so its
//! results are the 6-D ones up to rounding (tested to 1e-12); nothing is projected.
//!
//! The pass is written once over a [`Lane`] type: `f64` is [`Rod::evaluate`]'s scalar pass, and [`F64x2`]
//! evaluates two rods that share their kinematics ([`Rod::shares_planar_kinematics`], e.g. a task's
//! reference and plant) side by side in one recursion ([`Rod::evaluate_planar_pair`]). Every lane does the
//! scalar arithmetic in the scalar order, so a rod's terms are the same bits whichever way it is evaluated.
//! One rod alone fills the two lanes another way: what a Magnus interval gives the recursion from the
//! strains alone ([`IntervalTerms`]) is formed for two intervals at a time in [`F64x2`], and the recursion
//! ([`Recursion`]) takes them one by one.
//!
//! Planar 3-vectors are ordered (angular y, linear x, linear z). For a = (κ, x, z):
//! ad_a b = (0, κ b₂ − z b₀, x b₀ − κ b₁) and ad*_a w = (z w₁ − x w₂, κ w₂, −κ w₁).

use super::grid::Grid;
use super::kinematics::{columns, lanes, with_dof};
use super::terms::RodTerms;
use super::{Rod, MAX_DOF, MAX_TENDONS};
use crate::math::{F64x2, Lane, Mat3, PlanarStepLanes, Pose, Vec3};
use multiversion::multiversion;
use std::ops::{Add, AddAssign, Index, Mul, Neg, Sub};

/// √3/12 (as in the 6-D pass).
const MAGNUS4_COMMUTATOR: f64 = 0.144_337_567_297_406_43;

/// The 6-D strain rows the planar pass carries, in planar order.
pub(crate) const PLANAR_ROWS: [usize; 3] = [1, 3, 5];

/// The planar index of 6-D strain row `row`, if it is one of [`PLANAR_ROWS`].
pub(crate) fn planar_index(row: usize) -> Option<usize> {
    PLANAR_ROWS.iter().position(|&r| r == row)
}

/// A planar strain, twist or wrench in lanes ([`Lane`]): (angular y, linear x, linear z).
#[derive(Clone, Copy, Default)]
struct P3<T: Lane>([T; 3]);

impl<T: Lane> P3<T> {
    #[inline(always)]
    fn new(k: T, x: T, z: T) -> Self {
        Self([k, x, z])
    }

    /// The same constant vector in every lane.
    #[inline(always)]
    fn splat(v: [f64; 3]) -> Self {
        Self(v.map(T::splat))
    }

    /// The vector times a number shared by the lanes.
    #[inline(always)]
    fn scale(self, s: f64) -> Self {
        Self::new(self[0] * s, self[1] * s, self[2] * s)
    }

    /// `f` applied to every component.
    #[inline(always)]
    fn map<U: Lane>(self, f: impl Fn(T) -> U) -> P3<U> {
        P3(self.0.map(f))
    }

    /// The component-wise product with a vector shared by the lanes.
    #[inline(always)]
    fn scale_each(self, s: &[f64; 3]) -> Self {
        Self::new(self[0] * s[0], self[1] * s[1], self[2] * s[2])
    }
}

impl<T: Lane> Index<usize> for P3<T> {
    type Output = T;
    #[inline(always)]
    fn index(&self, i: usize) -> &T {
        &self.0[i]
    }
}

impl<T: Lane> Add for P3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self::new(self[0] + o[0], self[1] + o[1], self[2] + o[2])
    }
}

impl<T: Lane> AddAssign for P3<T> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<T: Lane> Sub for P3<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self::new(self[0] - o[0], self[1] - o[1], self[2] - o[2])
    }
}

impl<T: Lane> Neg for P3<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self::new(-self[0], -self[1], -self[2])
    }
}

impl<T: Lane> Mul<T> for P3<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: T) -> Self {
        Self::new(self[0] * s, self[1] * s, self[2] * s)
    }
}

/// A planar twist whose angular component is zero, by its linear (x, z) part: what ad_a b always is, and so
/// every term of the pass built from ad alone (Ṫ Ω̇, Ż q̇, ψ). Carrying only the two components skips the
/// arithmetic on the zero.
#[derive(Clone, Copy, Default)]
struct Linear<T: Lane>([T; 2]);

impl<T: Lane> Linear<T> {
    /// The vector times a number shared by the lanes.
    #[inline(always)]
    fn scale(self, s: f64) -> Self {
        Self([self.0[0] * s, self.0[1] * s])
    }

    /// `f` applied to both components.
    #[inline(always)]
    fn map<U: Lane>(self, f: impl Fn(T) -> U) -> Linear<U> {
        Linear(self.0.map(f))
    }
}

impl<T: Lane> Add for Linear<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self([self.0[0] + o.0[0], self.0[1] + o.0[1]])
    }
}

impl<T: Lane> Sub for Linear<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self([self.0[0] - o.0[0], self.0[1] - o.0[1]])
    }
}

impl<T: Lane> Mul<T> for Linear<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: T) -> Self {
        Self([self.0[0] * s, self.0[1] * s])
    }
}

impl<T: Lane> Add<Linear<T>> for P3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Linear<T>) -> Self {
        Self::new(self[0], self[1] + o.0[0], self[2] + o.0[1])
    }
}

/// ad_a b = (0, a₀b₂ − a₂b₀, a₁b₀ − a₀b₁), by its linear part.
#[inline(always)]
fn ad<T: Lane>(a: &P3<T>, b: &P3<T>) -> Linear<T> {
    Linear([a[0] * b[2] - a[2] * b[0], a[1] * b[0] - a[0] * b[1]])
}

/// ad_a b for a b with zero angular component: (0, a₀b_z, −a₀b_x).
#[inline(always)]
fn ad_linear<T: Lane>(a: &P3<T>, b: &Linear<T>) -> Linear<T> {
    Linear([a[0] * b.0[1], -(a[0] * b.0[0])])
}

#[inline(always)]
fn coad<T: Lane>(a: &P3<T>, w: &P3<T>) -> P3<T> {
    P3::new(a[2] * w[1] - a[1] * w[2], a[0] * w[2], -a[0] * w[1])
}

/// The x–z block of a rotation about y, row-major.
type Rot2<T> = [[T; 2]; 2];

/// A planar pose in lanes: rotation about y as its x–z block, position in x–z.
#[derive(Clone, Copy)]
struct PlanarPose<T: Lane> {
    rot: Rot2<T>,
    pos: [T; 2],
}

impl<T: Lane> PlanarPose<T> {
    /// exp(Ω) from the exponential's coefficients a₁, a₂, a₃ at |κ|: R = I + a₁ k̃ + a₂ k̃² and r = V p with
    /// V = I + a₂ J + a₃ J² on x–z (J = [[0, κ], [−κ, 0]], J² = −κ² I).
    #[inline(always)]
    fn exp(omega: &P3<T>, a1: T, a2: T, a3: T) -> Self {
        let (kappa, px, pz) = (omega[0], omega[1], omega[2]);
        let k2 = kappa * kappa;
        let (vd, vo) = (T::splat(1.0) - a3 * k2, a2 * kappa);
        let c = T::splat(1.0) - a2 * k2;
        PlanarPose {
            rot: [[c, a1 * kappa], [-a1 * kappa, c]],
            pos: [vd * px + vo * pz, vd * pz - vo * px],
        }
    }

    /// The x–z image of a pose that rotates about y, in every lane.
    #[inline(always)]
    fn from_pose(p: &Pose) -> Self {
        let s = T::splat;
        PlanarPose {
            rot: [
                [s(p.rot[(0, 0)]), s(p.rot[(0, 2)])],
                [s(p.rot[(2, 0)]), s(p.rot[(2, 2)])],
            ],
            pos: [s(p.pos.x), s(p.pos.z)],
        }
    }

    /// Lane l's 3-D pose, at height `y` (carried unchanged by a planar rod).
    #[inline(always)]
    fn to_pose(self, l: usize, y: f64) -> Pose {
        let r = self.rot.map(|row| row.map(|x| x.lane(l)));
        Pose {
            rot: Mat3::new(r[0][0], 0.0, r[0][1], 0.0, 1.0, 0.0, r[1][0], 0.0, r[1][1]),
            pos: Vec3::new(self.pos[0].lane(l), y, self.pos[1].lane(l)),
        }
    }

    #[inline(always)]
    fn compose(&self, other: &PlanarPose<T>) -> PlanarPose<T> {
        let (a, b) = (&self.rot, &other.rot);
        let entry = |i: usize, j: usize| a[i][0] * b[0][j] + a[i][1] * b[1][j];
        let p = &other.pos;
        PlanarPose {
            rot: [[entry(0, 0), entry(0, 1)], [entry(1, 0), entry(1, 1)]],
            pos: [
                (a[0][0] * p[0] + a[0][1] * p[1]) + self.pos[0],
                (a[1][0] * p[0] + a[1][1] * p[1]) + self.pos[1],
            ],
        }
    }

    /// Rᵀ v.
    #[inline(always)]
    fn rotate_back(&self, v: [T; 2]) -> [T; 2] {
        let r = &self.rot;
        [r[0][0] * v[0] + r[1][0] * v[1], r[0][1] * v[0] + r[1][1] * v[1]]
    }

    /// Ad_{g⁻¹} x = [ω; Rᵀ (v − r × ω)], with r × ω = (−r_z ω, r_x ω) in x–z.
    #[inline(always)]
    fn adjoint_inv_apply(&self, x: &P3<T>) -> P3<T> {
        let v = [x[1] + self.pos[1] * x[0], x[2] - self.pos[0] * x[0]];
        let [l0, l1] = self.rotate_back(v);
        P3::new(x[0], l0, l1)
    }

    /// Ad_{g⁻¹} x for an x with zero angular component: Rᵀ v.
    #[inline(always)]
    fn adjoint_inv_apply_linear(&self, x: &Linear<T>) -> Linear<T> {
        Linear(self.rotate_back(x.0))
    }
}

/// The tangent operator T(Ω) of a planar step: its first row is e₀, so only rows 1 and 2 are kept.
#[derive(Clone, Copy)]
struct Tangent<T: Lane>([[T; 3]; 2]);

impl<T: Lane> Tangent<T> {
    /// T x.
    #[inline(always)]
    fn apply(&self, x: &P3<T>) -> P3<T> {
        let row = |r: &[T; 3]| r[0] * x[0] + r[1] * x[1] + r[2] * x[2];
        P3::new(x[0], row(&self.0[0]), row(&self.0[1]))
    }

    /// T x for an x with zero angular component.
    #[inline(always)]
    fn apply_linear(&self, x: &Linear<T>) -> Linear<T> {
        let row = |r: &[T; 3]| r[1] * x.0[0] + r[2] * x.0[1];
        Linear([row(&self.0[0]), row(&self.0[1])])
    }
}

/// exp(Ω), T(Ω), T Ω̇ and Ṫ Ω̇ of one planar Magnus step (the planar image of `MagnusStep`).
///
/// In the plane ad_Ω³ = −κ² ad_Ω, so T(Ω) = Σ ad_Ωⁿ/(n+1)! = I + a₂ ad_Ω + a₃ ad_Ω² with the exponential's
/// a₂ = (1 − cos κ)/κ², a₃ = (κ − sin κ)/κ³ (= f₁ − κ² f₃ and f₂ − κ² f₄ of the 6-D series), and
/// Ṫ Ω̇ = κκ̇ (a₂′/κ · ad_Ω Ω̇ + a₃′/κ · ad_Ω² Ω̇) + a₃ ad_Ω̇ ad_Ω Ω̇ (ad_Ω̇ Ω̇ = 0), with the five
/// coefficients of [`crate::math::PlanarStepCoefficients`] (a₂′/κ = g₁ − 2 f₃ − κ² g₃ and
/// a₃′/κ = g₂ − 2 f₄ − κ² g₄ of the 6-D series).
struct PlanarStep<T: Lane> {
    pose: PlanarPose<T>,
    tangent: Tangent<T>,
    t_omega_dot: P3<T>,
    tdot_omega_dot: Linear<T>,
}

impl<T: Lane> PlanarStep<T> {
    #[inline(always)]
    fn new(omega: &P3<T>, omega_dot: &P3<T>) -> Self {
        let kappa = omega[0];
        let co = PlanarStepLanes::new(kappa.abs());
        let (a2, a3) = (co.a2, co.a3);
        let (px, pz) = (omega[1], omega[2]);
        let k2 = kappa * kappa;
        // V = I + a₂ J + a₃ J² (PlanarPose::exp) is also the linear block of T.
        let (vd, vo) = (T::splat(1.0) - a3 * k2, a2 * kappa);
        let pose = PlanarPose::exp(omega, co.a1, a2, a3);
        // T e₀ = e₀ + a₂ ad_Ω e₀ + a₃ ad_Ω² e₀ with ad_Ω e₀ = (0, −p_z, p_x), ad_Ω² e₀ = (0, κ p_x, κ p_z).
        let tangent = Tangent([
            [-a2 * pz + a3 * kappa * px, vd, vo],
            [a2 * px + a3 * kappa * pz, -vo, vd],
        ]);
        let kk = kappa * omega_dot[0];
        let u1 = ad(omega, omega_dot);
        let u2 = ad_linear(omega, &u1);
        let w1 = ad_linear(omega_dot, &u1);
        Self {
            pose,
            tangent,
            t_omega_dot: tangent.apply(omega_dot),
            tdot_omega_dot: u1 * (co.da2 * kk) + u2 * (co.da3 * kk) + w1 * a3,
        }
    }
}

/// The planar image of [`crate::tendon::unit_wrench`] for an offset d = (0, 0, d_z) and slope
/// d′ = (0, 0, d′_z): τ = (p_x + κ d_z, p_z + d′_z) and [d × t; t] = (d_z t_x, t_x, t_z), with |τ|.
#[inline(always)]
fn unit_wrench_planar<T: Lane>(xi: &P3<T>, dz: T, ddz: T) -> (P3<T>, T) {
    let (tx, tz) = (xi[1] + xi[0] * dz, xi[2] + ddz);
    let n = (tx * tx + tz * tz).sqrt();
    let (tx, tz) = (tx / n, tz / n);
    (P3::new(dz * tx, tx, tz), n)
}

/// [`unit_wrench_planar`]'s |τ| and t = τ/|τ| for a group of tendons at one point, as (|τ|, t_x, t_z), each
/// operation across the group (so that the square roots and divisions vectorize): every lane does the
/// operations of [`unit_wrench_planar`] in its order, the same bits.
#[inline(always)]
fn unit_tangents_planar<T: Lane>(
    xi: &P3<T>,
    dz: &[T; TENDON_GROUP],
    ddz: &[T; TENDON_GROUP],
) -> [[T; TENDON_GROUP]; 3] {
    let tx: [T; TENDON_GROUP] = lanes(|g| xi[1] + xi[0] * dz[g]);
    let tz: [T; TENDON_GROUP] = lanes(|g| xi[2] + ddz[g]);
    let n: [T; TENDON_GROUP] = lanes(|g| (tx[g] * tx[g] + tz[g] * tz[g]).sqrt());
    [n, lanes(|g| tx[g] / n[g]), lanes(|g| tz[g] / n[g])]
}

/// `start + Σⱼ φⱼ cⱼ` over the basis functions `phi` at a point, with `coords[j] = xⱼ e_{row j}` (a coordinate
/// or its rate placed on its strain row once per evaluation): ξ = Φ q + ξ* (or ξ̇ = Φ q̇) without indexed
/// stores, summed in the order of the indexed form.
#[inline(always)]
fn basis_sum<const N: usize, T: Lane>(
    start: P3<T>,
    phi: &[f64; MAX_DOF],
    coords: &[P3<T>; N],
    n: usize,
) -> P3<T> {
    let mut xi = start;
    for j in 0..n {
        xi += coords[j].scale(phi[j]);
    }
    xi
}

/// [`basis_sum`] with basis values in lanes (each lane may hold another point's).
#[inline(always)]
fn basis_sum_lanes<const N: usize, T: Lane>(
    start: P3<T>,
    phi: &[T; N],
    coords: &[P3<T>; N],
    n: usize,
) -> P3<T> {
    let mut xi = start;
    for j in 0..n {
        xi += coords[j] * phi[j];
    }
    xi
}

/// How many tendons the planar tendon loop takes at once (four f64 lanes of AVX2).
const TENDON_GROUP: usize = 4;
const _: () = assert!(
    MAX_TENDONS.is_multiple_of(TENDON_GROUP),
    "the padded tendon table holds whole groups"
);

/// ξ* of the planar rod: unit stretch along x.
const REFERENCE_STRAIN: [f64; 3] = [0.0, 1.0, 0.0];

/// The planar pass for the rod's DOF count, compiled a second time for AVX2 and chosen at run time where the
/// CPU has it. Both builds give the same results bit for bit: Rust neither contracts a·b + c into an FMA nor
/// reassociates sums, so the wider instructions only carry the same operations.
#[multiversion(targets("x86_64+avx2"))]
pub(crate) fn planar_terms(rod: &Rod, q: &[f64], qd: &[f64], gravity: &Vec3, out: &mut RodTerms) {
    #[inline(always)]
    fn sized<const N: usize>(rod: &Rod, q: &[f64], qd: &[f64], g: &Vec3, out: &mut RodTerms) {
        evaluate_lanes::<N, 1, f64>([rod], [q], [qd], [g], [out])
    }
    with_dof!(rod.dof(), sized(rod, q, qd, gravity, out))
}

/// Two planar passes in the lanes of one ([`Rod::evaluate_planar_pair`]), dispatched as [`planar_terms`].
#[multiversion(targets("x86_64+avx2"))]
pub(crate) fn planar_pair_terms(
    rods: [&Rod; 2],
    q: [&[f64]; 2],
    qd: [&[f64]; 2],
    g: [&Vec3; 2],
    out: [&mut RodTerms; 2],
) {
    #[inline(always)]
    fn sized<const N: usize>(
        rods: [&Rod; 2],
        q: [&[f64]; 2],
        qd: [&[f64]; 2],
        g: [&Vec3; 2],
        out: [&mut RodTerms; 2],
    ) {
        evaluate_lanes::<N, 2, F64x2>(rods, q, qd, g, out)
    }
    with_dof!(rods[0].dof(), sized(rods, q, qd, g, out))
}

/// [`Rod::planar_pair_positions`]'s pass, dispatched as [`planar_terms`].
#[multiversion(targets("x86_64+avx2"))]
fn pair_positions(
    rods: [&Rod; 2],
    grid: &Grid,
    slots: &[(usize, usize)],
    q: [&[f64]; 2],
    out: [&mut [Vec3]; 2],
) {
    let y = rods[0].base.pos.y;
    let mut next = 0;
    #[inline(always)]
    fn sized<const N: usize, V: FnMut(usize, &PlanarPose<F64x2>)>(
        rods: [&Rod; 2],
        grid: &Grid,
        q: [&[f64]; 2],
        visit: V,
    ) {
        pose_pass_lanes::<N, 2, F64x2>(rods, grid, q, visit)
    }
    let [out0, out1] = out;
    let visit = |k, pose: &PlanarPose<F64x2>| {
        while let Some(&(point, slot)) = slots.get(next) {
            if point != k {
                break;
            }
            let [x, z] = pose.pos;
            out0[slot] = Vec3::new(x.lane(0), y, z.lane(0));
            out1[slot] = Vec3::new(x.lane(1), y, z.lane(1));
            next += 1;
        }
    };
    with_dof!(rods[0].dof(), sized::<_>(rods, grid, q, visit));
}

/// [`planar_terms`] compiled for the baseline target only (what a CPU without AVX2 runs), for the test that
/// both builds agree bit for bit.
#[cfg(test)]
pub(crate) fn planar_terms_baseline(rod: &Rod, q: &[f64], qd: &[f64], gravity: &Vec3, out: &mut RodTerms) {
    fn sized<const N: usize>(rod: &Rod, q: &[f64], qd: &[f64], g: &Vec3, out: &mut RodTerms) {
        evaluate_lanes::<N, 1, f64>([rod], [q], [qd], [g], [out])
    }
    with_dof!(rod.dof(), sized(rod, q, qd, gravity, out))
}

impl Rod {
    /// The poses-only pass ([`Rod::pose_pass`]) in SE(2): only valid when the model is planar (the caller
    /// checks). Equal to the 6-D pose pass up to rounding (tested).
    pub(crate) fn pose_pass_planar<V: FnMut(usize, &Pose)>(&self, grid: &Grid, q: &[f64], mut visit: V) {
        #[inline(always)]
        fn sized<const N: usize, V: FnMut(usize, &PlanarPose<f64>)>(
            rod: &Rod,
            grid: &Grid,
            q: &[f64],
            visit: V,
        ) {
            pose_pass_lanes::<N, 1, f64>([rod], grid, [q], visit)
        }
        let y = self.base.pos.y;
        let visit = |k, pose: &PlanarPose<f64>| {
            if k == 0 {
                visit(0, &self.base)
            } else {
                visit(k, &pose.to_pose(0, y))
            }
        };
        with_dof!(self.dof(), sized::<_>(self, grid, q, visit));
    }

    /// Whether the planar pose passes of (`self` on `grid`) and (`other` on `other_grid`) can run as a pair
    /// ([`Rod::planar_pair_positions`]): both models planar, with the same basis rows, Magnus order and base,
    /// and grids with the same intervals and basis values, bit for bit.
    pub(crate) fn shares_pose_pass(&self, grid: &Grid, other: &Rod, other_grid: &Grid) -> bool {
        self.planar_model && other.planar_model && self.same_pose_inputs(grid, other, other_grid)
    }

    /// What a pose pass reads, compared bit for bit: the basis rows, Magnus order and base pose, and the grids'
    /// intervals and basis values at the Magnus points.
    fn same_pose_inputs(&self, grid: &Grid, other: &Rod, other_grid: &Grid) -> bool {
        let rows = |r: &Rod| r.dofs.iter().map(|d| d.row).collect::<Vec<_>>();
        let base = |r: &Rod| r.base.rot.iter().chain(&r.base.pos).copied().collect::<Vec<_>>();
        rows(self) == rows(other)
            && self.params.magnus_order == other.params.magnus_order
            && same_bits(&base(self), &base(other))
            && same_bits(&grid.h, &other_grid.h)
            && same_bits(grid.phi_a.as_flattened(), other_grid.phi_a.as_flattened())
            && same_bits(grid.phi_b.as_flattened(), other_grid.phi_b.as_flattened())
    }

    /// The positions g(s)·0 of two rods whose pose passes pair ([`Rod::shares_pose_pass`]) at the points
    /// `slots` of `grid` (each `(grid index, output slot)`, ascending in grid index), in one pass: rod i at
    /// `q[i]`, its positions into `out[i]`. The same bits as two [`Rod::pose_pass`] calls.
    pub(crate) fn planar_pair_positions(
        rods: [&Rod; 2],
        grid: &Grid,
        slots: &[(usize, usize)],
        q: [&[f64]; 2],
        out: [&mut [Vec3]; 2],
    ) {
        pair_positions(rods, grid, slots, q, out)
    }

    /// [`Rod::evaluate`] through the exact planar pass. Only valid when [`Rod::is_planar`] holds for
    /// `gravity` (checked in debug builds); [`Rod::evaluate`] chooses it automatically.
    pub(crate) fn evaluate_planar(&self, q: &[f64], qd: &[f64], gravity: &Vec3, out: &mut RodTerms) {
        debug_assert!(self.is_planar(gravity));
        planar_terms(self, q, qd, gravity, out)
    }

    /// Whether `other` has this rod's kinematics: the same basis rows, Magnus order, base pose and grid
    /// (points, intervals, weights and basis values, compared bit for bit), so that one kinematic recursion
    /// serves both at one state ([`Rod::evaluate_6d_sharing`]). Their inertia and tendons may differ.
    pub fn shares_kinematics(&self, other: &Rod) -> bool {
        let (a, b) = (&self.quad, &other.quad);
        self.same_pose_inputs(a, other, b)
            && same_bits(&a.x, &b.x)
            && same_bits(&a.weight, &b.weight)
            && same_bits(a.phi.as_flattened(), b.phi.as_flattened())
            && same_bits(a.weighted_phi.as_flattened(), b.weighted_phi.as_flattened())
    }

    /// Whether `other` shares this rod's kinematics ([`Rod::shares_kinematics`]) and its inertia (bit for
    /// bit); their tendons may differ. Two planar rods that share their kinematics and inertia can be
    /// evaluated as a pair ([`Rod::evaluate_planar_pair`]).
    pub fn shares_planar_kinematics(&self, other: &Rod) -> bool {
        let inertia = |g: &Grid| {
            g.weighted_inertia
                .iter()
                .flat_map(|v| v.iter().copied())
                .collect::<Vec<_>>()
        };
        self.shares_kinematics(other) && same_bits(&inertia(&self.quad), &inertia(&other.quad))
    }

    /// Evaluates two planar rods that share their kinematics ([`Rod::shares_planar_kinematics`]) in one
    /// pass, rod i at (qᵢ, q̇ᵢ) under `gravity[i]`: the same bits as two [`Rod::evaluate`] calls, in less
    /// time (the two recursions share the loop and the SIMD registers).
    ///
    /// # Panics
    /// If the rods do not share their kinematics or either is not planar under its gravity.
    pub fn evaluate_planar_pair(
        rods: [&Rod; 2],
        q: [&[f64]; 2],
        qd: [&[f64]; 2],
        gravity: [&Vec3; 2],
        out: [&mut RodTerms; 2],
    ) {
        assert!(
            rods[0].is_planar(gravity[0]) && rods[1].is_planar(gravity[1]),
            "evaluate_planar_pair: both rods must be planar under their gravity"
        );
        debug_assert!(rods[0].shares_planar_kinematics(rods[1]));
        planar_pair_terms(rods, q, qd, gravity, out)
    }
}

/// Whether two slices hold the same bit patterns (so that +0 and −0 differ, as they may in a result).
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// The planar pose pass of L rods that share their kinematics (lane l: `rods[l]` at `q[l]`): `visit(k, g)`
/// at every point of `grid`, base first, with one exponential per interval.
#[inline(always)]
fn pose_pass_lanes<const N: usize, const L: usize, T: Lane>(
    rods: [&Rod; L],
    grid: &Grid,
    q: [&[f64]; L],
    mut visit: impl FnMut(usize, &PlanarPose<T>),
) {
    assert_eq!(T::WIDTH, L, "one lane per rod");
    let rod = rods[0];
    let n = columns::<N>(rod.dof());
    let mut q_on_rows = [P3::<T>::default(); N];
    for j in 0..n {
        q_on_rows[j].0[planar_index(rod.dofs[j].row).expect("planar basis row")] = T::from_fn(|l| q[l][j]);
    }
    let strain_at = |phi: &[f64; MAX_DOF]| basis_sum(P3::splat(REFERENCE_STRAIN), phi, &q_on_rows, n);
    let fourth = rod.params.magnus_order == 4;
    let mut pose = PlanarPose::from_pose(&rod.base);
    visit(0, &pose);
    for k in 1..grid.len() {
        let h = grid.h[k];
        let omega = if fourth {
            let (xa, xb) = (strain_at(&grid.phi_a[k]), strain_at(&grid.phi_b[k]));
            (xa + xb).scale(0.5 * h) + ad(&xa, &xb).scale(MAGNUS4_COMMUTATOR * h * h)
        } else {
            strain_at(&grid.phi_a[k]).scale(h)
        };
        let co = PlanarStepLanes::new(omega[0].abs());
        pose = pose.compose(&PlanarPose::exp(&omega, co.a1, co.a2, co.a3));
        visit(k, &pose);
    }
}

/// The planar pass of L rods that share their kinematics (lane l: `rods[l]` at `q[l]`, `qd[l]` under
/// `gravity[l]`), each lane's terms into `out[l]`. The kinematics come from lane 0's rod; each lane's tendons
/// from its own.
#[inline(always)]
fn evaluate_lanes<const N: usize, const L: usize, T: Lane>(
    rods: [&Rod; L],
    q: [&[f64]; L],
    qd: [&[f64]; L],
    gravity: [&Vec3; L],
    out: [&mut RodTerms; L],
) {
    assert_eq!(T::WIDTH, L, "one lane per rod");
    let rod = rods[0];
    let n = columns::<N>(rod.dof());
    let nt = rods.map(Rod::n_tendons);
    let nt_max = nt.iter().copied().max().unwrap_or(0);
    let grid = &rod.quad;
    let rows = RowMasks::<N>::new(rod);
    let coordinate = |x: &[&[f64]; L], j: usize| T::from_fn(|l| x[l].get(j).copied().unwrap_or(0.0));
    // qⱼ eⱼ and q̇ⱼ eⱼ (eⱼ: the unit vector of coordinate j's strain row).
    let q_on_rows: [P3<T>; N] = lanes(|j| rows.on_row(j, coordinate(&q, j)));
    let qd_on_rows: [P3<T>; N] = lanes(|j| rows.on_row(j, coordinate(&qd, j)));
    let strain_at = |phi: &[f64; MAX_DOF]| basis_sum(P3::splat(REFERENCE_STRAIN), phi, &q_on_rows, n);
    let fourth = rod.params.magnus_order == 4;
    let gxz = [T::from_fn(|l| gravity[l].x), T::from_fn(|l| gravity[l].z)];
    let mut sums = Recursion::<N, T>::new(&rod.base);
    let mut b = [[T::default(); N]; MAX_TENDONS];
    let mut lengths = [T::default(); MAX_TENDONS];
    // The base (k = 0) has zero weight: nothing to sum there; nor past the last weighted point (the
    // recursion stops there).
    let end = grid.weighted_end;
    if T::WIDTH == 1 {
        // One rod: what the intervals give from the strains alone, two intervals at a time in the lanes of
        // one pass (the recursion then takes them one by one). An odd last interval fills both lanes.
        let splat = |v: &[P3<T>; N]| v.map(|p| p.map(|x| F64x2::splat(x.lane(0))));
        let (q2, qd2) = (splat(&q_on_rows), splat(&qd_on_rows));
        for k0 in (1..end).step_by(2) {
            let ks = [k0, (k0 + 1).min(end - 1)];
            let inputs = IntervalInputs::of_lanes(grid, ks);
            let pair = IntervalTerms::new(&inputs, fourth, &rows, &q2, &qd2, n);
            // Each lane by a constant index (a variable one would go through memory).
            sums.advance(&pair, |x| T::splat(x.lane(0)), grid, ks[0], gxz);
            if ks[1] > k0 {
                sums.advance(&pair, |x| T::splat(x.lane(1)), grid, ks[1], gxz);
            }
        }
    } else {
        for k in 1..end {
            let inputs = IntervalInputs::shared(grid, k);
            let terms = IntervalTerms::new(&inputs, fourth, &rows, &q_on_rows, &qd_on_rows, n);
            sums.advance(&terms, |x| x, grid, k, gxz);
        }
    }
    // The tendon sums need only the strain at each weighted point, not the recursion: a loop of their own
    // (the same sums in the same order).
    for k in 1..grid.weighted_end {
        let w = grid.weight[k];
        if w == 0.0 {
            continue;
        }
        let xi = strain_at(&grid.phi[k]);
        let wphi = &grid.weighted_phi[k];
        let tendon_z = rods.map(|r| &r.quad.tendon_z[k]);
        let mut add = |i: usize, wa: &P3<T>, len: T| {
            lengths[i] += len * w;
            let on_rows = rows.select(wa);
            for a in 0..N {
                b[i][a] += on_rows[a] * wphi[a];
            }
        };
        // A lane with fewer tendons computes zero-offset tendons in their place and discards them.
        let z = |c: usize, i: usize| T::from_fn(|l| tendon_z[l][c][i]);
        if T::WIDTH > 1 {
            // Rods in lanes: tendon by tendon, each already a vector operation.
            for i in 0..nt_max {
                let (wa, len) = unit_wrench_planar(&xi, z(0, i), z(1, i));
                add(i, &wa, len);
            }
            continue;
        }
        // One rod: the tendons in groups whose square roots and divisions vectorize (the group's padding,
        // zero-offset tendons, is discarded).
        for first in (0..nt_max).step_by(TENDON_GROUP) {
            let dz: [T; TENDON_GROUP] = lanes(|g| z(0, first + g));
            let [len, tx, tz] = unit_tangents_planar(&xi, &dz, &lanes(|g| z(1, first + g)));
            for g in 0..TENDON_GROUP.min(nt_max - first) {
                add(first + g, &P3::new(dz[g] * tx[g], tx[g], tz[g]), len[g]);
            }
        }
    }
    for (l, out) in out.into_iter().enumerate() {
        let lengths: [f64; MAX_TENDONS] =
            std::array::from_fn(|i| if i < nt[l] { lengths[i].lane(l) } else { 0.0 });
        out.store(
            (n, nt[l]),
            |a, c| sums.mass[a][c].lane(l),
            |a| (sums.fg[a].lane(l), sums.fc[a].lane(l)),
            |a, i| b[i][a].lane(l),
            &lengths,
        );
    }
}

/// The recursion from the base (the pose, the Jacobian J, the twist η and ψ = J̇ q̇) and the sums over the
/// points it has passed: the mass matrix (upper triangle), F_g and F_c.
struct Recursion<const N: usize, T: Lane> {
    pose: PlanarPose<T>,
    jac: Columns<N, T>,
    eta: P3<T>,
    psi: Linear<T>,
    mass: [[T; N]; N],
    fg: [T; N],
    fc: [T; N],
}

impl<const N: usize, T: Lane> Recursion<N, T> {
    /// At the base, nothing summed yet.
    #[inline(always)]
    fn new(base: &Pose) -> Self {
        Self {
            pose: PlanarPose::from_pose(base),
            jac: Columns::default(),
            eta: P3::default(),
            psi: Linear::default(),
            mass: [[T::default(); N]; N],
            fg: [T::default(); N],
            fc: [T::default(); N],
        }
    }

    /// One interval further (the interval that ends at point k of `grid`, with the terms `pick` takes out of
    /// `terms`: all of them, or one lane), and point k's terms summed (gravity `gxz` in the x–z plane).
    #[inline(always)]
    fn advance<U: Lane>(
        &mut self,
        terms: &IntervalTerms<N, U>,
        pick: impl Fn(U) -> T,
        grid: &Grid,
        k: usize,
        gxz: [T; 2],
    ) {
        let Self {
            pose,
            jac,
            eta,
            psi,
            mass,
            fg,
            fc,
        } = self;
        let terms = terms.map(pick);
        let g = &terms.pose;
        *psi = g.adjoint_inv_apply_linear(&(*psi + terms.sdot_qd + ad(eta, &terms.s_qd)));
        *eta = g.adjoint_inv_apply(&(*eta + terms.s_qd));
        jac.advance(&terms.tz, g);
        *pose = pose.compose(g);

        let w = grid.weight[k];
        if w == 0.0 {
            return;
        }
        let m6 = &grid.weighted_inertia[k];
        let ms = [m6[1], m6[3], m6[5]];
        let [gb0, gb1] = pose.rotate_back(gxz);
        let gbody = [gb0 * m6[3], gb1 * m6[3]];
        let ms_eta = eta.scale_each(&ms);
        // ψ's angular component is zero: the first component gets the +0 its product with the inertia gave.
        let psi_ms = P3::new(T::splat(0.0), psi.0[0] * ms[1], psi.0[1] * ms[2]);
        let wc = -(psi_ms + coad(eta, &ms_eta));
        let msj = Columns::<N, T>::from_fn(|r, j| jac.0[r][j] * ms[r]);
        // `store` reads only the upper triangle (and mirrors it). One rod sums whole rows, whose columns
        // vectorize, and leaves the lower entries unread; rods in lanes sum the triangle alone.
        for (a, row) in mass.iter_mut().enumerate() {
            let (m0, m1, m2) = (msj.0[0][a], msj.0[1][a], msj.0[2][a]);
            let entry = |c: usize| jac.0[0][c] * m0 + jac.0[1][c] * m1 + jac.0[2][c] * m2;
            if T::WIDTH == 1 {
                *row = lanes(|c| row[c] + entry(c));
            } else {
                for (c, m) in row.iter_mut().enumerate().skip(a) {
                    *m += entry(c);
                }
            }
        }
        for a in 0..N {
            fg[a] += jac.0[1][a] * gbody[0] + jac.0[2][a] * gbody[1];
            fc[a] += jac.0[0][a] * wc[0] + jac.0[1][a] * wc[1] + jac.0[2][a] * wc[2];
        }
    }
}

/// What one Magnus interval needs from the strains: its length and the basis values at its Magnus points,
/// in lanes (each lane may hold another interval).
struct IntervalInputs<const N: usize, T: Lane> {
    h: T,
    phi_a: [T; N],
    phi_b: [T; N],
}

impl<const N: usize, T: Lane> IntervalInputs<N, T> {
    /// Interval k in every lane.
    #[inline(always)]
    fn shared(grid: &Grid, k: usize) -> Self {
        Self {
            h: T::splat(grid.h[k]),
            phi_a: lanes(|j| T::splat(grid.phi_a[k][j])),
            phi_b: lanes(|j| T::splat(grid.phi_b[k][j])),
        }
    }
}

impl<const N: usize> IntervalInputs<N, F64x2> {
    /// Interval `ks[l]` in lane l.
    #[inline(always)]
    fn of_lanes(grid: &Grid, ks: [usize; 2]) -> Self {
        let (a, b) = (ks.map(|k| &grid.phi_a[k]), ks.map(|k| &grid.phi_b[k]));
        Self {
            h: F64x2::new(ks.map(|k| grid.h[k])),
            phi_a: lanes(|j| F64x2::new([a[0][j], a[1][j]])),
            phi_b: lanes(|j| F64x2::new([b[0][j], b[1][j]])),
        }
    }
}

/// What one Magnus interval gives the recursion from the strains alone, not from the state carried up from
/// the base: g = exp(Ω), T Ω̇, Ṫ Ω̇ + T Ż q̇ and the columns T Zⱼ. Nothing in it depends on another
/// interval, so several intervals can be formed side by side in lanes.
#[derive(Clone, Copy)]
struct IntervalTerms<const N: usize, T: Lane> {
    pose: PlanarPose<T>,
    s_qd: P3<T>,
    sdot_qd: Linear<T>,
    tz: Columns<N, T>,
}

impl<const N: usize, T: Lane> IntervalTerms<N, T> {
    /// The terms of the interval(s) `inputs` at the coordinates and rates placed on their rows.
    #[inline(always)]
    fn new(
        inputs: &IntervalInputs<N, T>,
        fourth: bool,
        rows: &RowMasks<N>,
        q_on_rows: &[P3<T>; N],
        qd_on_rows: &[P3<T>; N],
        n: usize,
    ) -> Self {
        let (h, phi_a, phi_b) = (inputs.h, &inputs.phi_a, &inputs.phi_b);
        let strain_at = |phi: &[T; N]| basis_sum_lanes(P3::splat(REFERENCE_STRAIN), phi, q_on_rows, n);
        let strain_rate_at = |phi: &[T; N]| basis_sum_lanes(P3::default(), phi, qd_on_rows, n);
        let half_h = T::splat(0.5) * h;
        let (omega, omega_dot, zdot_qd, z) = if fourth {
            let c2 = T::splat(MAGNUS4_COMMUTATOR) * h * h;
            let (xa, xb) = (strain_at(phi_a), strain_at(phi_b));
            let (xda, xdb) = (strain_rate_at(phi_a), strain_rate_at(phi_b));
            // Zⱼ = c₂ ad_y eⱼ + (h/2)(φ_a + φ_b) eⱼ with y = φ_b ξa − φ_a ξb.
            let y = Columns::<N, T>::from_fn(|r, j| xa[r] * (c2 * phi_b[j]) - xb[r] * (c2 * phi_a[j]));
            let s = lanes(|j| half_h * (phi_a[j] + phi_b[j]));
            (
                (xa + xb) * half_h + ad(&xa, &xb) * c2,
                (xda + xdb) * half_h + (ad(&xa, &xdb) - ad(&xb, &xda)) * c2,
                ad(&xda, &xdb) * (T::splat(2.0) * c2),
                rows.ad_unit(&y, &s),
            )
        } else {
            // Zⱼ = h φ_a eⱼ.
            let s = lanes(|j| h * phi_a[j]);
            (
                strain_at(phi_a) * h,
                strain_rate_at(phi_a) * h,
                Linear::default(),
                rows.unit(&s),
            )
        };
        let step = PlanarStep::new(&omega, &omega_dot);
        let [t1, t2] = &step.tangent.0;
        let [zk, zx, zz] = &z.0;
        Self {
            pose: step.pose,
            s_qd: step.t_omega_dot,
            sdot_qd: step.tdot_omega_dot + step.tangent.apply_linear(&zdot_qd),
            tz: Columns([
                *zk,
                lanes(|j| t1[0] * zk[j] + t1[1] * zx[j] + t1[2] * zz[j]),
                lanes(|j| t2[0] * zk[j] + t2[1] * zx[j] + t2[2] * zz[j]),
            ]),
        }
    }

    /// The terms with `f` applied to every number (e.g. one lane taken out).
    #[inline(always)]
    fn map<U: Lane>(&self, f: impl Fn(T) -> U) -> IntervalTerms<N, U> {
        let (r, p) = (&self.pose.rot, &self.pose.pos);
        IntervalTerms {
            pose: PlanarPose {
                rot: [[f(r[0][0]), f(r[0][1])], [f(r[1][0]), f(r[1][1])]],
                pos: [f(p[0]), f(p[1])],
            },
            s_qd: self.s_qd.map(&f),
            sdot_qd: self.sdot_qd.map(&f),
            tz: Columns(self.tz.0.map(|row| row.map(&f))),
        }
    }
}

/// N Jacobian columns in lanes by planar component (angular y, linear x, linear z), a structure of
/// arrays: the loops over columns are straight-line code that vectorizes.
#[derive(Clone, Copy)]
struct Columns<const N: usize, T: Lane>([[T; N]; 3]);

impl<const N: usize, T: Lane> Default for Columns<N, T> {
    fn default() -> Self {
        Columns([[T::default(); N]; 3])
    }
}

impl<const N: usize, T: Lane> Columns<N, T> {
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize, usize) -> T) -> Self {
        Columns([lanes(|j| f(0, j)), lanes(|j| f(1, j)), lanes(|j| f(2, j))])
    }

    /// J ← Ad_{g⁻¹}(J + T Z) for every column, from the columns T Z: the Jacobian one Magnus step further.
    #[inline(always)]
    fn advance(&mut self, tz: &Columns<N, T>, g: &PlanarPose<T>) {
        let [tzk, tzx, tzz] = &tz.0;
        let [jk, jx, jz] = &mut self.0;
        let (r, p) = (&g.rot, &g.pos);
        for j in 0..N {
            let u0 = jk[j] + tzk[j];
            let u1 = jx[j] + tzx[j];
            let u2 = jz[j] + tzz[j];
            // Ad_{g⁻¹} u = [u₀; Rᵀ (u_xz − r × u₀)] (PlanarPose::adjoint_inv_apply).
            let (v1, v2) = (u1 + p[1] * u0, u2 - p[0] * u0);
            jk[j] = u0;
            jx[j] = r[0][0] * v1 + r[1][0] * v2;
            jz[j] = r[0][1] * v1 + r[1][1] * v2;
        }
    }
}

/// Which planar row each coordinate of `dofs` acts on, as 0/1 masks per planar row (none for a coordinate
/// off the plane, whose model the planar pass never sees); built once per rod.
pub(crate) fn row_masks(dofs: &[super::basis::Dof]) -> [[f64; MAX_DOF]; 3] {
    let mut mask = [[0.0; MAX_DOF]; 3];
    for (j, d) in dofs.iter().enumerate() {
        if let Some(r) = planar_index(d.row) {
            mask[r][j] = 1.0;
        }
    }
    mask
}

/// Which planar strain row each of the N coordinates acts on, as 0/1 masks per row (for straight-line
/// column code).
struct RowMasks<const N: usize> {
    mask: [[f64; N]; 3],
}

impl<const N: usize> RowMasks<N> {
    /// The rod's masks ([`row_masks`]) for its first N columns (zero past its n coordinates). Out of line:
    /// inlined, it cost the planar pass 7 % more instructions (callgrind), in the registers of the loop.
    #[inline(never)]
    fn new(rod: &Rod) -> Self {
        Self {
            mask: rod.planar_masks.map(|row| lanes(|j| row[j])),
        }
    }

    /// xⱼ eⱼ, coordinate j's value on its row (zero for the padding columns of the general path).
    #[inline(always)]
    fn on_row<T: Lane>(&self, j: usize, x: T) -> P3<T> {
        P3::new(x * self.mask[0][j], x * self.mask[1][j], x * self.mask[2][j])
    }

    /// sⱼ eⱼ for every column j (eⱼ: the unit vector of its row).
    #[inline(always)]
    fn unit<T: Lane>(&self, s: &[T; N]) -> Columns<N, T> {
        Columns::from_fn(|r, j| s[j] * self.mask[r][j])
    }

    /// ad_{yⱼ} eⱼ + sⱼ eⱼ for every column j, with ad_a b = (0, a₀b₂ − a₂b₀, a₁b₀ − a₀b₁).
    #[inline(always)]
    fn ad_unit<T: Lane>(&self, y: &Columns<N, T>, s: &[T; N]) -> Columns<N, T> {
        let [m0, m1, m2] = &self.mask;
        let [y0, y1, y2] = &y.0;
        Columns([
            lanes(|j| s[j] * m0[j]),
            lanes(|j| (y0[j] * m2[j] - y2[j] * m0[j]) + s[j] * m1[j]),
            lanes(|j| (y1[j] * m0[j] - y0[j] * m1[j]) + s[j] * m2[j]),
        ])
    }

    /// The components of `w` on each column's row: (w_{row j})ⱼ.
    #[inline(always)]
    fn select<T: Lane>(&self, w: &P3<T>) -> [T; N] {
        let [m0, m1, m2] = &self.mask;
        lanes(|j| w[0] * m0[j] + w[1] * m1[j] + w[2] * m2[j])
    }
}
