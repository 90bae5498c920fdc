"""Integrators: load stepping for statics and Newmark on SO(3) for dynamics.

An integrator owns the time discretisation: it predicts a state, turns the current iterate into
velocities and accelerations, tells the :class:`~gebeam.system.System` how they depend on the
iterative increments, and hands the generic :func:`~gebeam.newton.newton` its callables.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import so3
from .newton import NewtonSettings, newton
from .system import State, System

__all__ = ["Static", "Newmark", "INTEGRATORS"]


def _relative(system: System, ru2, rr2):
    """Residual norm relative to the force and moment scales of the current balance."""
    rn = system.residual_by_node()
    L = system.disc.length
    su = np.sqrt(ru2)
    sr = np.sqrt(rr2)
    su, sr = max(su, sr / L), max(sr, su * L)
    if su == 0.0:  # nothing loaded, nothing stressed, nothing moving
        return float(np.linalg.norm(rn))
    return float(np.sqrt(np.sum(rn[:, :3] ** 2) / su**2 + np.sum(rn[:, 3:] ** 2) / sr**2))


def _increment_norm(system: System):
    L = system.disc.length

    def norm(dx):
        return max(float(np.max(np.abs(dx[:, :3]))) / L, float(np.max(np.abs(dx[:, 3:]))))

    return norm


@dataclass
class Static:
    """Static analysis under a schedule of load factors.

    Loads are ``factor * F * amplitude(time)`` and prescribed motions ``factor * value(time)``;
    ``load_factors`` defaults to ``n_steps`` equal increments up to 1.
    """

    n_steps: int = 1
    load_factors: tuple | None = None
    time: float = 0.0
    name = "static"

    def factors(self):
        if self.load_factors is not None:
            lf = np.asarray(self.load_factors, float)
            if lf.ndim != 1 or lf.size == 0 or not np.all(np.isfinite(lf)):
                raise ValueError("load_factors must be a non-empty list of finite numbers")
            return lf
        if int(self.n_steps) != self.n_steps or self.n_steps < 1:
            raise ValueError("static n_steps must be an integer >= 1")
        return np.linspace(0.0, 1.0, int(self.n_steps) + 1)[1:]

    def solve_step(self, system: System, state: State, factor: float, settings: NewtonSettings):
        st = state.copy()
        if system.prescribed:  # prescribed values scale with the load factor
            system.update(st, system.prescribed_increment(st, self.time, factor))

        def evaluate():
            system.begin()
            _, ru, rr = system.internal(st)
            fu, fr = system.external(st, self.time, factor)
            system.finish()
            return system.r, None, _relative(system, ru + fu, rr + fr)

        res = newton(evaluate, lambda K, r: system.solve(), lambda dx: system.update(st, dx),
                     _increment_norm(system), settings)
        st.t = factor
        return st, res


@dataclass
class Newmark:
    """Newmark's method on SO(3) after Simo & Vu-Quoc (1988); beta = 1/4, gamma = 1/2 is the
    trapezoidal rule (second order, no numerical dissipation).

    Translations: ``x1 = x0 + h v0 + h^2 ((1/2 - beta) a0 + beta a1)``, ``v1 = v0 + h ((1 - gamma)
    a0 + gamma a1)``.  Rotations: ``R1 = exp(theta) R0`` with the material increment
    ``Theta = R0^T theta`` taking the place of the displacement increment, and the material angular
    velocity W and acceleration A in place of v and a (seed, 'configuración ajustada').
    """

    beta: float = 0.25
    gamma: float = 0.5
    name = "newmark"

    def __post_init__(self):
        if not (0.0 < self.beta <= 0.5 and 0.0 < self.gamma <= 1.0):
            raise ValueError("Newmark needs 0 < beta <= 1/2 and 0 < gamma <= 1")

    @property
    def order(self):
        return 2 if self.gamma == 0.5 else 1

    # ------------------------------------------------------------------------------------------
    def initial_accelerations(self, system: System, state: State):
        """Accelerations at t0 from the balance of the initial state."""
        R = so3.quat_to_matrix(state.q)
        a0, A0 = state.a.copy(), state.A.copy()
        state.a[:] = 0.0
        state.A[:] = 0.0
        system.begin()
        system.internal(state, want_K=False)
        system.external(state, state.t, want_K=False)
        system.inertia(state, np.ascontiguousarray(np.transpose(R, (0, 2, 1))), 0.0, 0.0, want_K=False)
        # mass matrix: translational M and spatial rotational R J R^T
        W = state.W.copy()
        state.W[:] = 0.0
        r_keep = system.r.copy()
        system.ab[:] = 0.0
        system.inertia(state, np.ascontiguousarray(np.transpose(R, (0, 2, 1))), 1.0, 0.0, want_K=True)
        system.r[:] = r_keep
        state.W[:] = W
        system.finish()
        try:
            d = system.solve()
        except np.linalg.LinAlgError:
            state.a[:], state.A[:] = a0, A0
            return
        state.a[:] = d[:, :3]
        state.A[:] = np.einsum("nji,nj->ni", R, d[:, 3:])

    def _kinematics(self, st: State, s0: State, h, R0T):
        b, g = self.beta, self.gamma
        st.a[:] = (st.x - s0.x - h * s0.v - h * h * (0.5 - b) * s0.a) / (b * h * h)
        st.v[:] = s0.v + h * ((1.0 - g) * s0.a + g * st.a)
        th = so3.rotvec_from_quat(so3.quat_mul(st.q, so3.quat_conj(s0.q)))  # spatial step rotation
        Th = np.einsum("nij,nj->ni", R0T, th)
        st.A[:] = (Th - h * s0.W - h * h * (0.5 - b) * s0.A) / (b * h * h)
        st.W[:] = s0.W + h * ((1.0 - g) * s0.A + g * st.A)
        return np.ascontiguousarray(R0T @ so3.tangent_T(th)), th

    def predict(self, system: System, s0: State, h):
        """Increment that assumes constant accelerations over the step (zero on fixed DOFs)."""
        dx = np.zeros((system.n_nodes, 6))
        dx[:, :3] = h * s0.v + 0.5 * h * h * s0.a
        dx[:, 3:] = so3.rotate(s0.q, h * s0.W + 0.5 * h * h * s0.A)
        dx.reshape(-1)[np.nonzero(system.fixed[system.dof0[:, None] + np.arange(6)].reshape(-1))[0]] = 0.0
        return dx

    def step(self, system: System, s0: State, t1: float, settings: NewtonSettings):
        """Advance from ``s0`` to time ``t1``; returns (state, NewtonResult, work increments)."""
        h = t1 - s0.t
        st = s0.copy()
        st.t = t1
        system.update(st, self.predict(system, s0, h))
        if system.prescribed:
            system.update(st, system.prescribed_increment(st, t1))
        R0T = np.ascontiguousarray(np.transpose(so3.quat_to_matrix(s0.q), (0, 2, 1)))
        ca = 1.0 / (self.beta * h * h)
        cv = self.gamma / (self.beta * h)
        Jn = system.disc.J_node
        mn = system.disc.m_node
        cache = {}

        def evaluate():
            D, th = self._kinematics(st, s0, h, R0T)
            cache["th"] = th
            system.begin()
            _, ru, rr = system.internal(st)
            system.inertia(st, D, ca, cv)
            fu, fr = system.external(st, t1)
            system.finish()
            iu = float(np.sum((mn[:, None] * st.a) ** 2))
            ir = float(np.sum((np.einsum("nij,nj->ni", Jn, st.A) + np.cross(st.W, np.einsum("nij,nj->ni", Jn, st.W))) ** 2))
            return system.r, None, _relative(system, ru + fu + iu, rr + fr + ir)

        res = newton(evaluate, lambda K, r: system.solve(), lambda dx: system.update(st, dx),
                     _increment_norm(system), settings)
        return st, res, cache.get("th")


INTEGRATORS = {"newmark": Newmark}

