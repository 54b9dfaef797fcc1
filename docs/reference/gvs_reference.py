#!/usr/bin/env python3
"""Reference numbers of the thesis rod from an independent numpy implementation of the GVS equations.

This regenerates every number the Rust physics tests assert for the thesis rod (`env-core/src/rod/tests.rs`,
`env-core/src/rod/quadrature.rs`, `env-core/tests/rod_statics.rs`, `env-core/tests/rod_dynamics.rs`):
K, D, M(0), F_g(0), B(0), tendon lengths, tip poses, the nonzero-state snapshot, the static solves and the
step response. It shares no code with the Rust engine and computes the kinematic derivatives differently:

- Gauss–Legendre nodes from numpy (`leggauss`), not a Newton iteration on P_N;
- each Magnus step's exponential, and its first and second derivatives along a direction in q, from one
  matrix exponential of a block upper-triangular (Taylor-jet) matrix, by scaling and squaring: no closed-form
  exp, no tangent operator T(Ω) or Ṫ. The body Jacobian J and ψ = J̇q̇ then follow from the product rule on
  4×4 poses, g⁻¹ġ and its time derivative;
- B(q) as the gradient of the tendon length l(q) = Σ w |τ|;
- statics by Newton with a central-difference Jacobian under load stepping, dynamics by classical RK4.

The equations and conventions are those of `docs/model.md` (6-vectors angular first; monomial basis with
1/L on the angular rows; ξ* = (0, 0, 0, 1, 0, 0); u = −T). The thesis parameters are written out below from
the thesis' Table III (not read from `presets/thesis.toml`, so that a change of the preset shows up).

Run:  .venv/bin/python docs/reference/gvs_reference.py          (all numbers, ~1–2 min with the dynamics)
      .venv/bin/python docs/reference/gvs_reference.py --quick  (without the 5 s step responses)
      .venv/bin/python docs/reference/gvs_reference.py --json   (machine-readable)
`tests/python/test_reference_numbers.py` runs it and compares with the literals in the Rust tests.
Needs only numpy (the venv of scripts/setup.sh has it).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass

import numpy as np

# ---------------------------------------------------------------------------------------------------------
# The thesis rod (thesis Table III, eqs. 7, 30–31; ν and η are SoRoSim's defaults, docs/model.md §10).
# ---------------------------------------------------------------------------------------------------------
LENGTH = 0.356  # m
R_BASE, R_TIP = 0.0182, 0.0058  # m, linear in X
E_MOD = 425e3  # Pa
POISSON = 0.5
RHO = 1080.0  # kg/m³
ETA = 1e4  # Pa·s, Kelvin–Voigt shear viscosity
ALPHA = -0.785  # base rotation vector (0, α, 0), rad
GRAVITY = np.array([0.0, 0.0, -9.81])
N_GAUSS = 11
KNOTS = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
# Tendon offsets along local z (m) as functions of X: (z(X), dz/dx in 1/m·m = per metre of arc length).
TENDON_KNOTS_Z = [
    None,  # tendon 1 is linear: z = 15 (1 − X) mm
    np.array([0.0, -5.3, -7.5, -5.3, 0.0]) * 1e-3,
    np.array([0.0, -3.5, 0.0, 3.5, 0.0]) * 1e-3,
]
N_DOF = 4  # q = (q_y0, q_y1, q_y2, q_e)


def skew(a: np.ndarray) -> np.ndarray:
    """ã with ã b = a × b, for a stack of 3-vectors (..., 3) → (..., 3, 3)."""
    m = np.zeros(a.shape[:-1] + (3, 3))
    m[..., 0, 1], m[..., 0, 2], m[..., 1, 2] = -a[..., 2], a[..., 1], -a[..., 0]
    m[..., 1, 0], m[..., 2, 0], m[..., 2, 1] = a[..., 2], -a[..., 1], a[..., 0]
    return m


def hat(x: np.ndarray) -> np.ndarray:
    """se(3) 4×4 matrices of 6-vectors [angular; linear], (..., 6) → (..., 4, 4)."""
    m = np.zeros(x.shape[:-1] + (4, 4))
    m[..., :3, :3] = skew(x[..., :3])
    m[..., :3, 3] = x[..., 3:]
    return m


def vee(m: np.ndarray) -> np.ndarray:
    return np.stack([m[..., 2, 1], m[..., 0, 2], m[..., 1, 0], m[..., 0, 3], m[..., 1, 3], m[..., 2, 3]], axis=-1)


def ad(x: np.ndarray) -> np.ndarray:
    """ad_x = [[k̃, 0], [p̃, k̃]] for x = [k; p], (..., 6) → (..., 6, 6)."""
    a = np.zeros(x.shape[:-1] + (6, 6))
    a[..., :3, :3] = skew(x[..., :3])
    a[..., 3:, 3:] = a[..., :3, :3]
    a[..., 3:, :3] = skew(x[..., 3:])
    return a


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for broadcastable stacks of 3-vectors."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def ad_apply(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """ad_x y = [k × k_y; p × k_y + k × p_y] for stacks of 6-vectors."""
    k, p, ky, py = x[..., :3], x[..., 3:], y[..., :3], y[..., 3:]
    return np.concatenate([cross(k, ky), cross(p, ky) + cross(k, py)], axis=-1)


def rk4(f, t: float, y: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge–Kutta step of y′ = f(t, y)."""
    k1 = f(t, y)
    k2 = f(t + h / 2, y + h / 2 * k1)
    k3 = f(t + h / 2, y + h / 2 * k2)
    k4 = f(t + h, y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential of a stack of square matrices: scaling and squaring with a degree-16 Taylor
    polynomial on 1-norm ≤ 1/2 (truncation error below 1e-19 relative)."""
    norm = np.abs(a).sum(axis=-2).max()
    s = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    x = a / 2.0**s
    eye = np.broadcast_to(np.eye(a.shape[-1]), a.shape)
    result = eye.copy()
    term = eye.copy()
    for k in range(1, 17):
        term = term @ x / k
        result = result + term
    for _ in range(s):
        result = result @ result
    return result


def jet_exp(x0: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Taylor coefficients (E0, E1, E2) of exp(X(t)), X(t) = x0 + t x1 + t² x2 (stacks of 4×4): the function
    of a block upper-triangular Toeplitz matrix is the Toeplitz matrix of the function's Taylor jet."""
    n = x0.shape[-1]
    big = np.zeros(x0.shape[:-2] + (3 * n, 3 * n))
    for i in range(3):
        big[..., i * n : (i + 1) * n, i * n : (i + 1) * n] = x0
    for i in range(2):
        big[..., i * n : (i + 1) * n, (i + 1) * n : (i + 2) * n] = x1
    big[..., 0:n, 2 * n : 3 * n] = x2
    e = expm(big)
    return e[..., 0:n, 0:n], e[..., 0:n, n : 2 * n], e[..., 0:n, 2 * n : 3 * n]


# ---------------------------------------------------------------------------------------------------------
# Discretization: basis, quadrature, sections, tendons.
# ---------------------------------------------------------------------------------------------------------
def basis(x: float) -> np.ndarray:
    """Φ(X), 6×4: bending about y with 1, X, X² (angular row scaled by 1/L), elongation of order 0."""
    phi = np.zeros((6, N_DOF))
    phi[1, :3] = np.array([1.0, x, x * x]) / LENGTH
    phi[3, 3] = 1.0
    return phi


XI_STAR = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0])


def quadrature() -> tuple[np.ndarray, np.ndarray]:
    """Nodes X ∈ [0, 1] (Gauss–Legendre plus zero-weight ends) and physical weights (m)."""
    z, w = np.polynomial.legendre.leggauss(N_GAUSS)
    x = np.concatenate([[0.0], (z + 1.0) / 2.0, [1.0]])
    w = np.concatenate([[0.0], w / 2.0 * LENGTH, [0.0]])
    return x, w


def section(x: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-length inertia Ms, stiffness Es and damping Gs (diagonals) of the solid circle at X."""
    r = R_BASE + x * (R_TIP - R_BASE)
    area = math.pi * r * r
    i_b = math.pi * r**4 / 4.0
    j_p = 2.0 * i_b
    g_mod = E_MOD / (2.0 * (1.0 + POISSON))
    ms = RHO * np.array([j_p, i_b, i_b, area, area, area])
    es = np.array([g_mod * j_p, E_MOD * i_b, E_MOD * i_b, E_MOD * area, g_mod * area, g_mod * area])
    gs = ETA * np.array([j_p, 3 * i_b, 3 * i_b, 3 * area, area, area])
    return ms, es, gs


def tendon_offset(i: int, x: float) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame offset d(X) = (0, 0, z) and its arc-length derivative d′ = dd/dx (per metre)."""
    if i == 0:
        z, dz = 0.015 * (1.0 - x), -0.015 / LENGTH
    else:
        zs = TENDON_KNOTS_Z[i]
        seg = min(int(np.searchsorted(KNOTS, x, side="right")) - 1, len(KNOTS) - 2)
        slope = (zs[seg + 1] - zs[seg]) / (KNOTS[seg + 1] - KNOTS[seg])
        z, dz = zs[seg] + slope * (x - KNOTS[seg]), slope / LENGTH
    return np.array([0.0, 0.0, z]), np.array([0.0, 0.0, dz])


def base_pose() -> np.ndarray:
    return expm(hat(np.array([0.0, ALPHA, 0.0, 0.0, 0.0, 0.0])))


# ---------------------------------------------------------------------------------------------------------
# The rod: kinematics by jets of the Magnus product, generalized terms by quadrature.
# ---------------------------------------------------------------------------------------------------------
@dataclass
class Nodes:
    """Per node: pose g (4×4), body Jacobian J (6×n), twist η = J q̇ and ψ = J̇ q̇."""

    g: np.ndarray  # (nodes, 4, 4)
    jac: np.ndarray  # (nodes, 6, n)
    eta: np.ndarray  # (nodes, 6)
    psi: np.ndarray  # (nodes, 6)


class Rod:
    def __init__(self) -> None:
        self.x, self.w = quadrature()
        self.phi = np.array([basis(x) for x in self.x])  # (nodes, 6, n)
        ms, es, gs = (np.array(v) for v in zip(*(section(x) for x in self.x)))
        self.ms = ms  # (nodes, 6) diagonals
        self.k = np.einsum("k,kri,kr,krj->ij", self.w, self.phi, es, self.phi)
        self.d = np.einsum("k,kri,kr,krj->ij", self.w, self.phi, gs, self.phi)
        self.mass_kg = float(self.w @ ms[:, 3])
        c = math.sqrt(3.0) / 6.0
        x0, x1 = self.x[:-1], self.x[1:]
        self.h = LENGTH * (x1 - x0)  # physical interval lengths
        self.phi_a = np.array([basis(x) for x in x0 + (0.5 - c) * (x1 - x0)])  # Zanna points
        self.phi_b = np.array([basis(x) for x in x0 + (0.5 + c) * (x1 - x0)])
        self.g0 = base_pose()
        inner = self.w > 0.0
        self.inner = inner
        offs = [[tendon_offset(i, x) for i in range(3)] for x in self.x[inner]]
        self.d_t = np.array([[o[0] for o in row] for row in offs])  # (inner nodes, tendons, 3)
        self.dp_t = np.array([[o[1] for o in row] for row in offs])

    def omega_jets(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Ω_k(q + t v) = Ω0 + t Ω1 + t² Ω2 (exact: Ω is quadratic in q) for directions v (m, n) and every
        interval k: shape (m, k, 3, 6)."""
        c2 = (math.sqrt(3.0) * self.h**2 / 12.0)[None, :, None]
        h2 = (self.h / 2.0)[None, :, None]
        xa = (self.phi_a @ q + XI_STAR)[None]
        xb = (self.phi_b @ q + XI_STAR)[None]
        va = np.einsum("kri,mi->mkr", self.phi_a, v)
        vb = np.einsum("kri,mi->mkr", self.phi_b, v)
        o0 = np.broadcast_to(h2 * (xa + xb) + c2 * ad_apply(xa, xb), va.shape)
        o1 = h2 * (va + vb) + c2 * (ad_apply(va, xb) + ad_apply(xa, vb))
        o2 = c2 * ad_apply(va, vb)
        return np.stack([o0, o1, o2], axis=2)

    def pose_jets(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Taylor jets (g0, g1, g2) of the node poses along q + t v for each direction v (m, n):
        shape (m, nodes, 3, 4, 4)."""
        om = hat(self.omega_jets(q, v))
        e0, e1, e2 = jet_exp(om[:, :, 0], om[:, :, 1], om[:, :, 2])
        m = v.shape[0]
        out = np.zeros((m, len(self.x), 3, 4, 4))
        out[:, 0, 0] = self.g0
        for k in range(len(self.h)):
            a0, a1, a2 = out[:, k, 0], out[:, k, 1], out[:, k, 2]
            out[:, k + 1, 0] = a0 @ e0[:, k]
            out[:, k + 1, 1] = a0 @ e1[:, k] + a1 @ e0[:, k]
            out[:, k + 1, 2] = a0 @ e2[:, k] + a1 @ e1[:, k] + a2 @ e0[:, k]
        return out

    def nodes(self, q, qd) -> Nodes:
        """Poses, body Jacobians J (columns: g⁻¹ ∂g/∂qⱼ), η = g⁻¹ ġ and ψ = d/dt(g⁻¹ ġ) at q̈ = 0, i.e.
        J̇q̇ = g⁻¹ g̈ − (g⁻¹ ġ)² with g̈ = 2 g2, at every node."""
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        jets = self.pose_jets(q, np.vstack([qd, np.eye(N_DOF)]))
        g = jets[0, :, 0]
        gi = np.linalg.inv(g)
        eta_hat = gi @ jets[0, :, 1]
        jac = vee(gi[None] @ jets[1:, :, 1])  # (n, nodes, 6)
        psi = vee(gi @ (2.0 * jets[0, :, 2]) - eta_hat @ eta_hat)
        return Nodes(g=g, jac=np.transpose(jac, (1, 2, 0)), eta=vee(eta_hat), psi=psi)

    def tendons(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """B(q) = ∂l/∂q (n × 3) and the tendon lengths l = Σ w |τ|, τ = k × d + p + d′ (body frame)."""
        phi, w = self.phi[self.inner], self.w[self.inner]
        xi = phi @ q + XI_STAR  # (nodes, 6)
        tau = cross(xi[:, None, :3], self.d_t) + xi[:, None, 3:] + self.dp_t  # (nodes, tendons, 3)
        norm = np.linalg.norm(tau, axis=-1)
        # ∂τ/∂q = −d̃ Φ_ang + Φ_lin
        dtau = -skew(self.d_t) @ phi[:, None, :3] + phi[:, None, 3:]  # (nodes, tendons, 3, n)
        b = np.einsum("k,ktri,ktr->it", w, dtau, tau / norm[..., None])
        return b, w @ norm

    def terms(self, q, qd, gravity=GRAVITY):
        """M, F_g (gravity), F_c (Coriolis/centripetal), B and l at (q, q̇), summed over the interior nodes:
        M = Σ w Jᵀ Ms J, F_g = Σ w Jᵀ Ms Ad_{g⁻¹}𝒢, F_c = −Σ w Jᵀ (Ms ψ + ad*_η Ms η), ad*_η = −ad_ηᵀ."""
        nd = self.nodes(q, qd)
        i = self.inner
        w, ms, jac, eta, psi, rot = self.w[i], self.ms[i], nd.jac[i], nd.eta[i], nd.psi[i], nd.g[i, :3, :3]
        m = np.einsum("k,kri,kr,krj->ij", w, jac, ms, jac)
        grav = np.concatenate([np.zeros((len(w), 3)), np.einsum("kji,j->ki", rot, gravity)], axis=1)
        f_g = np.einsum("k,kri,kr->i", w, jac, ms * grav)
        p = ms * eta  # momentum density Ms η
        coadj = -np.transpose(ad(eta), (0, 2, 1))
        f_c = -np.einsum("k,kri,kr->i", w, jac, ms * psi + np.einsum("krs,ks->kr", coadj, p))
        b, lengths = self.tendons(np.asarray(q, float))
        return m, f_g, f_c, b, lengths, nd

    def tip(self, q) -> np.ndarray:
        return self.pose_jets(np.asarray(q, float), np.zeros((1, N_DOF)))[0, -1, 0]

    def static_residual(self, q, tensions, gravity):
        _, f_g, _, b, _, _ = self.terms(q, np.zeros(N_DOF), gravity)
        return -b @ np.asarray(tensions) + f_g - self.k @ q

    def equilibrium(self, tensions, gravity, steps: int = 10) -> np.ndarray:
        """R(q) = −B(q) T + F_g(q) − K q = 0 by Newton (central-difference Jacobian), loading in `steps`."""
        q = np.zeros(N_DOF)
        tensions, gravity = np.asarray(tensions, float), np.asarray(gravity, float)
        for lam in np.linspace(0.0, 1.0, steps + 1)[1:]:
            for _ in range(50):
                r = self.static_residual(q, lam * tensions, lam * gravity)
                jac = np.zeros((N_DOF, N_DOF))
                for j in range(N_DOF):
                    e = np.zeros(N_DOF)
                    e[j] = 1e-6
                    jac[:, j] = (
                        self.static_residual(q + e, lam * tensions, lam * gravity)
                        - self.static_residual(q - e, lam * tensions, lam * gravity)
                    ) / 2e-6
                dq = np.linalg.solve(jac, -r)
                q = q + dq
                if np.abs(dq).max() < 1e-13 * max(1.0, np.abs(q).max()):
                    break
            else:
                raise RuntimeError(f"Newton did not converge at load {lam}")
        return q

    def acceleration(self, q, qd, tensions, gravity):
        """q̈ = M⁻¹(B u − K q − D q̇ + F_g + F_c), u = −T."""
        m, f_g, f_c, b, _, _ = self.terms(q, qd, gravity)
        u = -np.asarray(tensions)
        return np.linalg.solve(m, b @ u - self.k @ q - self.d @ qd + f_g + f_c)

    def step_response(self, gravity, t_end=5.0, h=1e-3, step_n=2.0, t_step=1.0) -> np.ndarray:
        """q(t_end) from rest under the thesis step: 0 N until t_step, then `step_n` on the linear tendon.
        Classical RK4 at h, t_step a step boundary. Stable at 2 ms without gravity (the fastest mode is
        −1.2e3 s⁻¹) but not under gravity's large bending, hence 1 ms; 1 ms and 2 ms agree to 1e-9 where both
        are stable."""

        def tensions(t):
            return [step_n, 0.0, 0.0] if t >= t_step else [0.0, 0.0, 0.0]

        q, qd = np.zeros(N_DOF), np.zeros(N_DOF)
        n = int(round(t_end / h))
        for i in range(n):
            t = i * h
            # the input is right-continuous at t_step: a step starting there sees the new level throughout
            level = tensions(t + 0.5 * h)

            def f(_t, y):
                return np.concatenate([y[N_DOF:], self.acceleration(y[:N_DOF], y[N_DOF:], level, gravity)])

            y = rk4(f, t, np.concatenate([q, qd]), h)
            q, qd = y[:N_DOF], y[N_DOF:]
        return q


def continuum_tip(n_steps: int = 4000) -> np.ndarray:
    """Tip (x, z) of the exact inextensible, unshearable planar Kirchhoff cantilever under its own weight
    (no GVS basis: the continuum limit the GVS statics converge to), by shooting on the base moment.

    Tangent angle θ(s) in the x–z plane (from +x toward +z), base θ(0) = −α; internal force
    n(s) = ∫ₛᴸ ρA 𝒢 dσ = (0, −W(s)); moment balance m′ = −t × n = W(s) cos θ, m(L) = 0; θ′ = m / EI(s)."""
    rho_g = RHO * -GRAVITY[2]

    def area(s):
        r = R_BASE + s / LENGTH * (R_TIP - R_BASE)
        return math.pi * r * r

    def weight_beyond(s):  # W(s) = ρ g ∫ₛᴸ A dσ, exact for the linear taper (A is quadratic in s)
        a0, am, a1 = area(s), area((s + LENGTH) / 2), area(LENGTH)
        return rho_g * (LENGTH - s) * (a0 + 4 * am + a1) / 6.0

    def ei(s):
        r = R_BASE + s / LENGTH * (R_TIP - R_BASE)
        return E_MOD * math.pi * r**4 / 4.0

    def rhs(s, y):
        theta, m = y[0], y[1]
        return np.array([m / ei(s), weight_beyond(s) * math.cos(theta), math.cos(theta), math.sin(theta)])

    def shoot(m0):
        y, h = np.array([-ALPHA, m0, 0.0, 0.0]), LENGTH / n_steps
        for i in range(n_steps):
            y = rk4(rhs, i * h, y, h)
        return y

    # Secant iteration on m(0) for m(L) = 0, from the straight-rod moment and a 10 % perturbation of it.
    m_a = -rho_g * sum(area(s) * s for s in np.linspace(0, LENGTH, 201)) * LENGTH / 200 * math.cos(ALPHA)
    m_b = 0.9 * m_a
    r_a, r_b = shoot(m_a)[1], shoot(m_b)[1]
    for _ in range(30):
        m_a, m_b = m_b, m_b - r_b * (m_b - m_a) / (r_b - r_a)
        r_a, r_b = r_b, shoot(m_b)[1]
        if abs(r_b) < 1e-14:
            break
    y = shoot(m_b)
    return np.array([y[2], y[3]])


# ---------------------------------------------------------------------------------------------------------
# The numbers.
# ---------------------------------------------------------------------------------------------------------
def reference_numbers(dynamics: bool = True) -> dict:
    rod = Rod()
    z = np.zeros(N_DOF)
    out: dict = {}
    x, w = quadrature()
    out["gauss_nodes"] = x[1:-1].tolist()
    out["gauss_weights_per_length"] = (w[1:-1] / LENGTH).tolist()
    out["K"] = rod.k.tolist()
    out["D"] = rod.d.tolist()
    out["total_mass_kg"] = rod.mass_kg
    m, f_g, f_c, b, lengths, _ = rod.terms(z, z)
    out["rest"] = {
        "M": m.tolist(),
        "F_g": f_g.tolist(),
        "F_c": f_c.tolist(),
        "B": b.tolist(),
        "tendon_lengths": lengths.tolist(),
        "tip_position": rod.tip(z)[:3, 3].tolist(),
    }
    q_snap, qd_snap = np.array([0.5, -0.3, 0.2, 0.01]), np.array([0.4, -0.2, 0.1, 0.05])
    m, f_g, f_c, b, lengths, nd = rod.terms(q_snap, qd_snap)
    out["snapshot"] = {
        "q": q_snap.tolist(),
        "qd": qd_snap.tolist(),
        "tip_position": nd.g[-1, :3, 3].tolist(),
        "tip_rotation": nd.g[-1, :3, :3].tolist(),
        "tip_jacobian": nd.jac[-1].tolist(),
        "F_g": f_g.tolist(),
        "F_c": f_c.tolist(),
        "psi_tip": nd.psi[-1].tolist(),
        "tendon_lengths": lengths.tolist(),
    }
    q_grav = rod.equilibrium([0.0, 0.0, 0.0], GRAVITY)
    q_tendon = rod.equilibrium([2.0, 0.0, 0.0], np.zeros(3))
    _, f_g0, _, b0, _, _ = rod.terms(z, z)
    out["continuum_tip"] = continuum_tip().tolist()
    out["statics"] = {
        "gravity_only_q": q_grav.tolist(),
        "gravity_only_tip": rod.tip(q_grav)[:3, 3].tolist(),
        "tendon_2N_q": q_tendon.tolist(),
        "tendon_2N_tip": rod.tip(q_tendon)[:3, 3].tolist(),
        # bending rows of −B T + F_g = 0 at q = 0
        "compensating_tensions_at_rest": np.linalg.solve(b0[:3], f_g0[:3]).tolist(),
    }
    if dynamics:
        out["dynamics"] = {
            "step_q5_no_gravity": rod.step_response(np.zeros(3)).tolist(),
            "step_q5_gravity": rod.step_response(GRAVITY).tolist(),
        }
    return out


def _print(d: dict, indent: str = "") -> None:
    for k, v in d.items():
        if isinstance(v, dict):
            print(f"{indent}{k}:")
            _print(v, indent + "  ")
        else:
            a = np.array(v)
            text = np.array2string(a, precision=7, separator=", ", max_line_width=110) if a.ndim else f"{v:.7g}"
            print(f"{indent}{k}: " + text.replace("\n", "\n" + indent + "  "))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="skip the 5 s step responses (RK4, ~1–2 min)")
    ap.add_argument("--json", action="store_true", help="print JSON")
    args = ap.parse_args(argv)
    nums = reference_numbers(dynamics=not args.quick)
    if args.json:
        json.dump(nums, sys.stdout, indent=1)
        print()
    else:
        np.set_printoptions(suppress=False)
        _print(nums)
    return 0


if __name__ == "__main__":
    sys.exit(main())
