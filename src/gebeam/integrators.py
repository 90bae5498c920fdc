"""Integrators: load stepping for statics; Newmark on SO(3), Lie-group generalised-alpha and an
energy-momentum conserving scheme for dynamics.

An integrator owns the time discretisation: it predicts a state, turns the current iterate into
velocities and accelerations, tells the :class:`~gebeam.system.System` how they depend on the
iterative increments, and hands the generic :func:`~gebeam.newton.newton` its callables.
"""

from __future__ import annotations

from dataclasses import dataclass
from time import perf_counter

import numpy as np
from scipy.sparse import csc_matrix
from scipy.sparse.linalg import splu

from . import so3
from .compiled import kernels, kernels_em, kernels_step
from .newton import NewtonResult, NewtonSettings, newton
from .system import State, System

__all__ = ["Static", "Newmark", "GeneralizedAlpha", "EnergyMomentum", "INTEGRATORS"]


def _relative(system: System, ru2, rr2):
    """Residual norm relative to the force and moment scales of the current balance, and relative
    to the residual's round-off floor."""
    return kernels_step.relative_residual(system.r, float(ru2), float(rr2), system.disc.length, system.noise_u,
                                          system.noise_r)


def _increment_norm(system: System):
    L = float(system.disc.length)

    def norm(dx):  # displacements relative to the model size, rotations in rad; NaN if dx has one
        return kernels_step.increment_norm(np.ascontiguousarray(dx, dtype=np.float64), L)

    return norm


def initial_accelerations(system: System, state: State):
    """Set ``state.a``, ``state.A`` to the accelerations that balance the initial state: the
    translational mass M (one sparse LU per direction) and the spatial rotational mass R J R^T
    (3x3 per node) solved against the initial forces, zero on fixed DOFs; kept if a mass is
    singular."""
    R = so3.quat_to_matrix(state.q)
    a0, A0 = state.a.copy(), state.A.copy()
    state.a[:] = 0.0
    state.A[:] = 0.0
    system.begin(want_K=False)
    system.internal(state, want_K=False)
    system.external(state, state.t, want_K=False)
    mu_v, mu_w = system.damping_coefficients(state.t)
    system.rot_inertia(state, np.ascontiguousarray(np.transpose(R, (0, 2, 1))), 0.0, 0.0, mu_w, want_K=False)
    mu_k = system.stiffness_damping_coefficient(state.t)
    if mu_k:  # strain-rate damping of the initial velocities
        system.strain_rate_damping(state, mu_k, np.zeros((system.n_nodes, 3, 3)), 0.0, 0.0, want_K=False)
    if system.frame is not None:  # a rotating frame's inertial forces (gebeam.rotating)
        system.frame.add_to_assembly(state, want_K=False)
    M = system.mass_matrix
    f = -system.residual_by_node()  # unbalanced forces
    if mu_v:
        f[:, :3] -= mu_v * (M @ state.v)  # linear damping
    free = ~system.fixed_by_node
    f[~free] = 0.0
    if system.ties[0].size:  # tied nodes accelerate together: the reduced mass and forces
        _tied_initial_accelerations(system, state, f, R, a0, A0)
        return
    try:
        n = system.n_nodes
        state.a[:] = _mass_lu(system, M, free).solve(np.ascontiguousarray(f[:, :3]).reshape(-1)).reshape(n, 3)
        JR = np.einsum("nij,njk,nlk->nil", R, system.disc.J_node, R)  # R J R^T
        JR *= free[:, None, 3:] * free[:, 3:, None]
        JR.reshape(n, 9)[:, ::4] += ~free[:, 3:]  # the diagonal (a view: no fancy index)
        omega_dot = np.linalg.solve(JR, f[:, 3:, None])[:, :, 0]
    except (RuntimeError, np.linalg.LinAlgError):  # singular mass: SuperLU raises RuntimeError
        state.a[:], state.A[:] = a0, A0
        return
    state.A[:] = np.einsum("nji,nj->ni", R, omega_dot)


def _mass_lu(system: System, M, free):
    """The SuperLU of the translational mass ``M`` of the three directions in one matrix (DOF
    3 node + k, the fixed ones given unit rows); kept by the System with its mass matrix, whose
    object it is made from (:meth:`System.update_model` keeps both where the masses do not change),
    so that the cases of a parameter study over stiffnesses or loads factorise it once: the same
    factors, the same solution to the bit."""
    kept = getattr(system, "_mass_lu", None)
    if kept is not None and kept[0] is M and np.array_equal(kept[1], free):
        return kept[2]
    n = system.n_nodes
    Mc = M.tocoo()
    rows, cols, vals = [], [], []
    for k in range(3):
        keep = free[Mc.row, k] & free[Mc.col, k]
        fixed_k = np.flatnonzero(~free[:, k])
        rows += [3 * Mc.row[keep] + k, 3 * fixed_k + k]
        cols += [3 * Mc.col[keep] + k, 3 * fixed_k + k]
        vals += [Mc.data[keep], np.ones(fixed_k.size)]
    M3 = csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * n, 3 * n))
    lu = splu(M3)  # raises RuntimeError for a singular mass (nothing is kept then)
    system._mass_lu = (M, free.copy(), lu)
    return lu


def _tied_initial_accelerations(system: System, state: State, f, R, a0, A0):
    """:func:`initial_accelerations` with ties: ``T^T M T a = T^T f`` (:meth:`System.mass` is
    reduced already), fixed and slave DOFs given unit rows, slaves then their masters' values."""
    from scipy.sparse import identity
    from scipy.sparse.linalg import spsolve

    s, m, c = system._tie_slave_nodes, system._tie_master_nodes, system._tie_c
    b = f.reshape(-1).copy()
    np.add.at(b, m, c * b[s])
    b[s] = 0.0
    inert = system.fixed_by_node.reshape(-1).copy()
    inert[s] = True
    M = system.mass(state).tocsr() + identity(system.ndof, format="csr").multiply(inert[:, None])
    with np.errstate(all="ignore"):
        acc = spsolve(M.tocsc(), b)
    if not np.all(np.isfinite(acc)):  # singular mass: keep the accelerations given
        state.a[:], state.A[:] = a0, A0
        return
    acc = system.expand_ties(acc.reshape(-1, 6))
    state.a[:] = acc[:, :3]
    state.A[:] = np.einsum("nji,nj->ni", R, acc[:, 3:])


def predict(system: System, s0: State, h, accelerations: bool = True):
    """Increment that assumes constant accelerations over the step (or constant velocities if not
    ``accelerations``), zero on fixed DOFs."""
    c = 0.5 * h * h if accelerations else 0.0
    dx = np.empty((system.n_nodes, 6))
    kernels_step.predict_into(s0.q, s0.v, s0.a, s0.W, s0.A, float(h), c, system.fixed_by_node, dx)
    return dx


def taylor_error(system: System, s0: State, s1: State, h: float) -> float:
    """Local error estimate of a step from ``s0`` to ``s1`` of a scheme whose states carry the
    accelerations in balance with them (Newmark, generalised-alpha): the step's displacement less
    its third-order Taylor expansion with the jerk from the two end accelerations,
    ``e = x1 - x0 - h v0 - h^2 (2 a0 + a1) / 6`` (and the same for the spatial rotation increment
    with omega and alpha).  For Newmark this is Zienkiewicz & Xie's a posteriori estimate
    ``e = h^2 (beta - 1/6) (a1 - a0)`` (1991) exactly; for any scheme of order 2 it is its local
    error plus O(h^4).  Returns the largest nodal error, displacements relative to the model size
    and rotations in radians (the measure of the Newton increments)."""
    ex = s1.x - s0.x - h * s0.v - (h * h / 6.0) * (2.0 * s0.a + s1.a)
    th = so3.rotvec_from_quat(so3.quat_mul(s1.q, so3.quat_conj(s0.q)))
    w0, al0, al1 = so3.rotate(s0.q, s0.W), so3.rotate(s0.q, s0.A), so3.rotate(s1.q, s1.A)
    er = th - h * w0 - (h * h / 6.0) * (2.0 * al0 + al1)
    return _error_norm(system, ex, er)


def _error_norm(system: System, ex, er) -> float:
    """The largest nodal error over the free DOFs: displacements / L, rotations in rad."""
    free = ~system.fixed_by_node
    ex, er = ex * free[:, :3], er * free[:, 3:]
    eu = float(np.sqrt(np.max(np.sum(ex * ex, axis=1)))) / system.disc.length
    return max(eu, float(np.sqrt(np.max(np.sum(er * er, axis=1)))))


def _remember_iterations(integrator, iterations: int):
    """After a converged step: the evaluation at which the next step's Newton is predicted to
    converge (gebeam.newton's ``converges_at``), where the last two steps converged at the same
    one, else none -- a count that alternates would make the prediction miss every other step,
    and a miss costs a residual evaluation.  Kept on the integrator, outside its settings (it
    decides only whether tangents are assembled, never a result); the compiled step loop keeps
    the same two numbers (gebeam.kernels_step.newmark_march, ``ip[10]``, ``ip[11]``)."""
    last = getattr(integrator, "_last_iterations", -1)
    integrator._converges_at = iterations if iterations == last else 0
    integrator._last_iterations = iterations


@dataclass
class Static:
    """Static analysis under a schedule of load factors, or through a load history in pseudo-time.

    Loads are ``factor * F * amplitude(time)`` and prescribed motions ``factor * value(time)``.
    Load stepping (the default): amplitudes are evaluated at the fixed ``time`` and the factor
    steps through ``load_factors`` (default ``n_steps`` equal increments up to 1).  Load history:
    with ``t_end`` (``n_steps`` equal steps from 0) or an explicit list ``times``, the factor is 1
    and the steps follow pseudo-time, each evaluating every amplitude at its own time -- so a load
    ramped up, a second one applied, the first removed, is followed step by step (the results'
    ``t`` is then that pseudo-time).
    """

    n_steps: int = 1
    load_factors: tuple | None = None
    time: float = 0.0
    t_end: float | None = None
    times: tuple | None = None
    name = "static"

    def __post_init__(self):
        if self.load_factors is not None and (self.t_end is not None or self.times is not None):
            raise ValueError("static: give load_factors (load stepping at a fixed time) or t_end / times "
                             "(a load history in pseudo-time), not both")
        if self.t_end is not None and self.times is not None:
            raise ValueError("static: give t_end (with n_steps) or times, not both")
        if self.t_end is not None and not (np.isfinite(self.t_end) and self.t_end > 0):
            raise ValueError(f"static t_end must be finite and > 0, got {self.t_end}")

    @property
    def follows_history(self) -> bool:
        """Whether the steps follow the amplitudes in pseudo-time (``t_end`` or ``times`` given)."""
        return self.t_end is not None or self.times is not None

    def factors(self):
        if self.load_factors is not None:
            lf = np.asarray(self.load_factors, float)
            if lf.ndim != 1 or lf.size == 0 or not np.all(np.isfinite(lf)):
                raise ValueError("load_factors must be a non-empty list of finite numbers")
            return lf
        if int(self.n_steps) != self.n_steps or self.n_steps < 1:
            raise ValueError("static n_steps must be an integer >= 1")
        return np.linspace(0.0, 1.0, int(self.n_steps) + 1)[1:]

    def schedule(self):
        """The steps as (times, factors), two arrays of equal length: the time at which each step
        evaluates the amplitudes and its load factor."""
        if self.times is not None:
            ts = np.asarray(self.times, float)
            if ts.ndim != 1 or ts.size == 0 or not np.all(np.isfinite(ts)) or np.any(np.diff(ts) <= 0) \
                    or ts[0] < 0:
                raise ValueError("static times must be a non-empty increasing list of finite times >= 0")
            return ts, np.ones_like(ts)
        if self.t_end is not None:
            if int(self.n_steps) != self.n_steps or self.n_steps < 1:
                raise ValueError("static n_steps must be an integer >= 1")
            ts = np.linspace(0.0, float(self.t_end), int(self.n_steps) + 1)[1:]
            return ts, np.ones_like(ts)
        lf = self.factors()
        return np.full_like(lf, float(self.time)), lf

    def solve_step(self, system: System, state: State, factor: float, settings: NewtonSettings,
                   time: float | None = None):
        """Equilibrium at ``factor`` times the loads at ``time`` (default: ``self.time``), from
        ``state``; the new state's ``t`` is the factor (load stepping) or the time (a history)."""
        time = self.time if time is None else float(time)
        st = state.copy()
        if system.prescribed:  # prescribed values scale with the load factor
            system.update(st, system.prescribed_increment(st, time, factor))

        def evaluate(want_K=True):
            system.begin(want_K)
            _, ru, rr = system.internal(st, want_K)
            fu, fr = system.external(st, time, factor, want_K)
            system.finish()
            return (system.r, None, *_relative(system, ru + fu, rr + fr))

        res = newton(evaluate, lambda K, r: system.solve(), lambda dx: system.update(st, dx),
                     _increment_norm(system), settings)
        st.t = time if self.follows_history else factor
        return st, res


def _capped(system: System, apply, max_rotation: float):
    """An update that scales a Newton correction down so that no nodal rotation exceeds
    ``max_rotation`` (rad) and no displacement ``max_rotation * L / 10`` (L the model size): a
    correction that large comes from a linearisation far from the root and would overshoot it.
    Near the root corrections are small and Newton is unchanged (quadratic)."""
    lim_u = max_rotation * system.disc.length / 10.0

    def update(dx):
        big = max(float(np.max(np.abs(dx[:, 3:]))) / max_rotation, float(np.max(np.abs(dx[:, :3]))) / lim_u)
        apply(dx / big if big > 1.0 else dx)

    return update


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
        initial_accelerations(system, state)
        state.aux["newmark_start"] = np.zeros(1)  # which start Newton tries first (see predictors)

    def _kinematics(self, st: State, s0: State, h, R0T=None):
        """Velocities and accelerations of the iterate ``st`` (compiled, see
        :func:`gebeam.kernels.newmark_kinematics`); returns (D, th)."""
        n = st.q.shape[0]
        th, D = np.empty((n, 3)), np.empty((n, 3, 3))
        kernels.newmark_kinematics(st.x, st.q, s0.x, s0.q, s0.v, s0.a, s0.W, s0.A, h, self.beta,
                                   self.gamma, st.v, st.a, st.W, st.A, th, D)
        return D, th

    SLOW = 8  # Newton iterations above which the other start is tried first at the next step

    def local_error(self, system: System, s0: State, s1: State, h: float) -> float:
        """Zienkiewicz-Xie's local error estimate of the step (:func:`taylor_error`)."""
        return taylor_error(system, s0, s1, h)

    def predictors(self, system: System, s0: State, h):
        """Newton's two starts, (index, increment), tried in turn until one converges: constant
        accelerations over the step (the better start for resolved motion: fewer iterations) and
        constant velocities.  The trapezoidal rule does not damp the modes a step cannot resolve,
        and their accelerations ring with alternating sign (on a finely meshed stiff bar they grow
        to a thousand times the resolved ones), so ``h^2 a / 2`` can put Newton's start far from
        the root.  The start that converged last is tried first, unless it needed more than
        ``SLOW`` iterations (``aux["newmark_start"]``, part of the state, so restarts are exact);
        docs/integrators.md has the measurements."""
        first = int(s0.aux["newmark_start"][0]) if "newmark_start" in s0.aux else 0
        for k in (first, 1 - first):
            yield k, predict(system, s0, h, accelerations=(k == 0))

    def step(self, system: System, s0: State, t1: float, settings: NewtonSettings):
        """Advance from ``s0`` to time ``t1``; returns (state, NewtonResult, work increments)."""
        h = t1 - s0.t
        ca = 1.0 / (self.beta * h * h)
        cv = self.gamma / (self.beta * h)
        cache = {}
        total = NewtonResult(False, 0)
        for k, dx0 in self.predictors(system, s0, h):
            st = s0.copy()
            st.t = t1
            system.update(st, dx0)
            if system.prescribed:
                system.update(st, system.prescribed_increment(st, t1))

            def evaluate(want_K=True, st=st):
                D, th = self._kinematics(st, s0, h)
                cache["th"] = th
                system.begin(want_K)
                ru, rr = system.internal_inertia(st, D, ca, cv, want_K)
                fu, fr = system.external(st, t1, want_K=want_K)
                system.finish()
                return (system.r, None, *_relative(system, ru + fu, rr + fr))

            res = newton(evaluate, lambda K, r: system.solve(), lambda dx, st=st: system.update(st, dx),
                         _increment_norm(system), settings, converges_at=getattr(self, "_converges_at", 0))
            total.absorb(res)
            if res.converged:
                st.aux["newmark_start"] = np.array([float(k if res.iterations <= self.SLOW else 1 - k)])
                _remember_iterations(self, res.iterations)
                break
        return st, total, cache.get("th")


@dataclass
class GeneralizedAlpha:
    """Lie-group generalised-alpha (Brüls, Cardona & Arnold 2012) on SO(3) x R^3, with the
    Chung-Hulbert parameters of the spectral radius at infinity ``rho_inf`` in [0, 1].

    Configuration and velocities as in :class:`Newmark`, but driven by algorithmic accelerations
    ``a`` (kept in ``State.aux``, translational ``a_alg`` and material rotational ``A_alg``):
    ``x1 = x0 + h v0 + h^2 ((1/2 - beta) a0 + beta a1)``, ``R1 = R0 exp(Theta)`` with
    ``Theta = h W0 + h^2 ((1/2 - beta) A0 + beta A1)``, ``v1 = v0 + h ((1 - gamma) a0 + gamma a1)``,
    and ``(1 - alpha_m) a1 + alpha_m a0 = (1 - alpha_f) vdot1 + alpha_f vdot0`` relating them to
    the true accelerations ``vdot`` that enter the balance, which is enforced at ``t1`` (forces,
    damping and loads all at the end of the step).  ``alpha_m = (2 rho - 1)/(rho + 1)``,
    ``alpha_f = rho/(rho + 1)``, ``gamma = 1/2 + alpha_f - alpha_m``, ``beta = (gamma + 1/2)^2 / 4``:
    second order, unconditionally stable for linear problems, high frequencies damped to
    ``rho_inf`` per step.  ``rho_inf = 1`` is the trapezoidal rule (no numerical dissipation).

    >>> GeneralizedAlpha(rho_inf=1.0).parameters()
    (0.5, 0.5, 0.5, 0.25)
    """

    rho_inf: float = 0.8
    name = "generalized_alpha"
    order = 2

    def __post_init__(self):
        if not (np.isfinite(self.rho_inf) and 0.0 <= self.rho_inf <= 1.0):
            raise ValueError(f"generalized_alpha needs 0 <= rho_inf <= 1, got {self.rho_inf}")

    def parameters(self):
        """(alpha_m, alpha_f, gamma, beta) of ``rho_inf`` (Chung & Hulbert 1993)."""
        r = float(self.rho_inf)
        am = (2.0 * r - 1.0) / (r + 1.0)
        af = r / (r + 1.0)
        g = 0.5 + af - am
        return am, af, g, 0.25 * (g + 0.5) ** 2

    def initial_accelerations(self, system: System, state: State):
        initial_accelerations(system, state)
        state.aux["a_alg"] = state.a.copy()
        state.aux["A_alg"] = state.A.copy()

    def local_error(self, system: System, s0: State, s1: State, h: float) -> float:
        """Local error estimate of the step from the true accelerations at its ends (the balance
        holds at both; :func:`taylor_error`)."""
        return taylor_error(system, s0, s1, h)

    def _kinematics(self, st: State, s0: State, h, R0T):
        am, af, g, b = self.parameters()
        a0 = s0.aux.get("a_alg", s0.a)
        A0 = s0.aux.get("A_alg", s0.A)
        n = st.x.shape[0]
        a1, A1, th, D = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
        # compiled (shared with the compiled step loop, gebeam.kernels_step): the docstring's
        # relations, with th and D = R0^T T(th) of the spatial step rotation
        kernels_step.alpha_kinematics(st.x, st.q, s0.x, s0.q, s0.v, s0.a, s0.W, s0.A, a0, A0, float(h), am, af, g,
                                      b, st.v, st.a, st.W, st.A, a1, A1, th, D)
        return D, th, a1, A1

    def step(self, system: System, s0: State, t1: float, settings: NewtonSettings):
        """Advance from ``s0`` to time ``t1``; returns (state, NewtonResult, spatial rotation
        increments of the nodes)."""
        h = t1 - s0.t
        st = s0.copy()
        st.t = t1
        system.update(st, predict(system, s0, h))
        if system.prescribed:
            system.update(st, system.prescribed_increment(st, t1))
        R0T = np.ascontiguousarray(np.transpose(so3.quat_to_matrix(s0.q), (0, 2, 1)))
        am, af, g, b = self.parameters()
        ca = (1.0 - am) / ((1.0 - af) * b * h * h)  # d vdot1 / d x1
        cv = g / (b * h)  # d v1 / d x1
        cache = {}

        def evaluate(want_K=True):
            D, th, a1, A1 = self._kinematics(st, s0, h, R0T)
            cache.update(th=th, a1=a1, A1=A1)
            system.begin(want_K)
            ru, rr = system.internal_inertia(st, D, ca, cv, want_K)
            fu, fr = system.external(st, t1, want_K=want_K)
            system.finish()
            return (system.r, None, *_relative(system, ru + fu, rr + fr))

        res = newton(evaluate, lambda K, r: system.solve(), lambda dx: system.update(st, dx),
                     _increment_norm(system), settings, converges_at=getattr(self, "_converges_at", 0))
        if res.converged:
            _remember_iterations(self, res.iterations)
        if "a1" in cache:
            st.aux["a_alg"] = cache["a1"]
            st.aux["A_alg"] = cache["A1"]
        return st, res, cache.get("th")


@dataclass
class EnergyMomentum:
    """Energy-momentum conserving midpoint scheme for the rod (Simo, Tarnow & Doblaré 1995 with the
    rotation increments parametrised by their Cayley vectors; Simo & Wong 1991 for the nodal
    rotational inertia); see :mod:`gebeam.kernels_em` for the discrete equations.

    ``x1 - x0 = h (v0 + v1)/2``, ``R0^T R1 = cay(h (W0 + W1)/2)``; balance
    ``M (v1 - v0)/h + f_int = (f_ext0 + f_ext1)/2`` and ``(pi1 - pi0)/h + m_int = (m_ext0 + m_ext1)/2``
    with ``pi = R J W`` and midpoint internal forces.  For free motion under conservative loads the
    total energy and the linear and angular momentum are conserved to the Newton tolerance for any
    step; damping ``(mu0 M v0 + mu1 M v1)/2`` dissipates exactly the work the results report.
    Second order, no numerical dissipation; the tangent is exact.  The accelerations it reports are
    the step averages ``(v1 - v0)/h`` and ``(W1 - W0)/h``.  The step's rotation increments returned
    for the work of the moments are the spatial Cayley vectors, the variables moments work on.

    >>> EnergyMomentum().order
    2
    """

    max_rotation: float = 1.0
    name = "energy_momentum"
    order = 2

    def __post_init__(self):
        if not (np.isfinite(self.max_rotation) and self.max_rotation > 0.0):
            raise ValueError(f"energy_momentum max_rotation must be > 0, got {self.max_rotation}")

    def initial_accelerations(self, system: System, state: State):
        initial_accelerations(system, state)
        # the last step's increment rate, zero before the first step (no increment to repeat); it
        # exists from the start so that a results file's checkpoint has it from its first row
        state.aux["em_last_increment"] = np.zeros((system.n_nodes, 6))
        state.aux["em_last_step"] = np.zeros(1)  # the last step's size (0: a holds point values)

    def local_error(self, system: System, s0: State, s1: State, h: float) -> float:
        """Local error estimate of the step: the trapezoidal rule ``x1 - x0 = h (v0 + v1)/2`` that
        the scheme applies errs by ``-h^3 j / 12`` (j the jerk), and j is the difference of the
        mean accelerations ``(v1 - v0)/h`` of this step and the last over the distance of their
        midpoints (at the first step, the initial accelerations at the start: half a step away).
        Rotations the same with the spatial angular accelerations; units as :func:`taylor_error`."""
        h0 = float(s0.aux.get("em_last_step", np.zeros(1))[0])
        gap = 0.5 * (h + h0)
        ex = (h ** 3 / 12.0) * (s1.a - s0.a) / gap
        er = (h ** 3 / 12.0) * (so3.rotate(s1.q, s1.A) - so3.rotate(s0.q, s0.A)) / gap
        return _error_norm(system, ex, er)

    def predictors(self, system: System, s0: State, h):
        """Starting increments for Newton, tried in turn until one converges (each root is a
        solution of the scheme, so conservation does not depend on the choice): the last step's
        increment again, scaled to the step (its mean velocities filter the step-to-step
        oscillation of the end-point velocities of a non-dissipative midpoint rule); no increment
        (the start of the step: the robust choice at very coarse steps); constant velocities.  At
        the first step the initial accelerations are not used (those of lumped rotational inertia
        under point moments can be far too large to extrapolate with)."""
        if "em_last_increment" in s0.aux and np.any(s0.aux["em_last_increment"]):
            dx = h * s0.aux["em_last_increment"]
            dx[system.fixed_by_node] = 0.0
            yield dx
        yield np.zeros((system.n_nodes, 6))
        yield predict(system, s0, h, accelerations=False)

    def step(self, system: System, s0: State, t1: float, settings: NewtonSettings):
        """Advance from ``s0`` to time ``t1``; returns (state, NewtonResult, spatial Cayley vectors
        of the nodal rotation increments)."""
        if system.frame is not None:
            raise ValueError("energy_momentum does not run in a rotating frame: use newmark or generalized_alpha")
        if any(d.kind == "stiffness" for d in system.damping):
            raise ValueError("energy_momentum does not take stiffness-proportional (strain-rate) damping "
                             "(damping kind = \"stiffness\"): use newmark or generalized_alpha")
        h = t1 - s0.t
        st = s0.copy()
        st.t = t1
        n = system.n_nodes
        tau = np.zeros((n, 3))
        G = np.zeros((n, 3, 3))
        (mu_v0, mu_w0), (mu_v1, mu_w1) = system.damping_coefficients(s0.t), system.damping_coefficients(t1)
        f0 = system.external_forces(s0, s0.t).copy()
        f0_dofs = np.where(system.fixed, 0.0, system._to_dofs(f0))
        f0u, f0r = float(np.sum(f0[:, :3] ** 2)), float(np.sum(f0[:, 3:] ** 2))
        disc = system.disc
        mn = disc.m_node

        def assemble(want_K=True):  # the tangent always: the last correction below needs it
            kernels_em.cayley_increments(s0.q, st.q, tau, G)
            st.v[:] = 2.0 * (st.x - s0.x) / h - s0.v
            system.begin()
            couplings = system.tangent_for_adding()  # em_internal sets the couplings, adds the rest
            ru = rr = 0.0
            for k, g in enumerate(disc.groups):
                Qg0, Kg0 = s0.gauss[k]
                Qg1, Kg1 = st.gauss[k]
                _, du, dr = kernels_em.em_internal(
                    s0.x, st.x, g.conn, Qg0, Kg0, Qg1, Kg1, tau, G, g.K0, g.Gamma0, g.N, g.dNds, g.wJ,
                    g.C, system.dof0, system.fixed, system.r, system.K, system.block_bandwidth, True,
                    *couplings[k])
                ru += du
                rr += dr
            vec = (st.v - s0.v) / h + 0.5 * (mu_v0 * s0.v + mu_v1 * st.v)
            # em_internal has set the condensed couplings (kernels.scatter_tangent); the mass adds
            for g, (Kbi, Kib) in zip(disc.groups, couplings):
                kernels.mass_apply(g.conn, g.Me, vec, 2.0 / (h * h) + mu_v1 / h, system.dof0, system.fixed,
                                   system.r, system.K, system.block_bandwidth, True, Kbi, Kib)
            system.point_mass_apply(vec, 2.0 / (h * h) + mu_v1 / h)
            ir = kernels_em.em_rot_inertia(s0.q, st.q, s0.W, disc.J_node, tau, G, h, mu_w0, mu_w1,
                                           system.dof0, system.fixed, system.r, system.K,
                                           system.block_bandwidth, True, st.W)
            fu, fr = system.external(st, t1, 0.5)
            system.r -= 0.5 * f0_dofs
            system.finish()
            iu = float(np.sum((mn[:, None] * vec) ** 2))
            return (system.r, None, *_relative(system, ru + fu + 0.25 * f0u + iu, rr + fr + 0.25 * f0r + ir))

        update = _capped(system, lambda dx: kernels.update_nodes(st.x, st.q, dx), self.max_rotation)
        total = NewtonResult(False, 0)
        for dx0 in self.predictors(system, s0, h):
            st.x[:], st.q[:] = s0.x, s0.q
            kernels.update_nodes(st.x, st.q, np.ascontiguousarray(dx0))
            if system.prescribed:
                kernels.update_nodes(st.x, st.q, system.prescribed_increment(st, t1))
            res = newton(assemble, lambda K, r: system.solve(), update, _increment_norm(system), settings,
                         converges_at=getattr(self, "_converges_at", 0))
            total.absorb(res)
            if res.converged:
                _remember_iterations(self, res.iterations)
                break
        res = total
        if res.converged and res.residuals and res.residuals[-1] > 1e-3 * settings.rtol:
            # one more correction: conservation holds to the residual, and at quadratic
            # convergence this costs one solve for a residual far below the tolerance, so the
            # drift over thousands of steps stays at the tolerance instead of adding up to it
            x, q = st.x.copy(), st.q.copy()
            t0 = perf_counter()
            dx = system.solve()
            t1 = perf_counter()
            update(dx)
            t2 = perf_counter()
            out = assemble()
            res.iterations += 1
            if out[2] < res.residuals[-1]:
                res.residuals.append(out[2])
            else:  # round-off floor reached: keep the converged state
                st.x[:], st.q[:] = x, q
                assemble()
            res.timings["solve"] += t1 - t0
            res.timings["update"] += t2 - t1
            res.timings["assembly"] += perf_counter() - t2
        st.a[:] = (st.v - s0.v) / h
        st.A[:] = (st.W - s0.W) / h
        dx = np.empty((n, 6))
        dx[:, :3] = st.x - s0.x
        dx[:, 3:] = so3.rotvec_from_quat(so3.quat_mul(st.q, so3.quat_conj(s0.q)))
        st.aux["em_last_increment"] = dx / h
        st.aux["em_last_step"] = np.array([h])
        return st, res, tau.copy()


INTEGRATORS = {"newmark": Newmark, "generalized_alpha": GeneralizedAlpha, "energy_momentum": EnergyMomentum}

