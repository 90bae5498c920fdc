"""Drivers: static load stepping and dynamic time stepping, recording a :class:`Result`.

>>> import gebeam as gb
>>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)
>>> model = gb.Model(beams=[gb.Line("beam", (0, 0, 0), (1, 0, 0), n_elements=4, order=2, section=sec)],
...                  supports=[gb.Clamped("beam.start")],
...                  loads=[gb.PointLoad("beam.end", force=(0, -1e-3, 0))])
>>> res = gb.solve_static(model)
>>> exact = -1e-3 / (3 * 100) - 1e-3 / 1e4  # P L^3 / 3EI + P L / GA (Timoshenko)
>>> round(float(res.history("beam.end", "uy")[-1]) / exact, 6)
1.0
"""

from __future__ import annotations

import inspect
import math
import time as _time
import warnings

import numpy as np

from . import so3
from .compiled import kernels
from .fast_march import CHUNK, compiled_march
from .integrators import Newmark, Static
from .model import InitialVelocity, Model
from .newton import TIMED, NewtonSettings
from .results import Result
from .system import State, System

__all__ = ["ConvergenceError", "NoLoadWarning", "SingularModelError", "free_rigid_motions", "solve_static",
           "solve_dynamic", "continue_dynamic", "Recorder"]


class ConvergenceError(RuntimeError):
    """Newton failed; ``result`` holds every converged step up to the failure."""

    def __init__(self, message, result=None, time=None, step=None, iteration=None, residual=None):
        super().__init__(message)
        self.result, self.time, self.step = result, time, step
        self.iteration, self.residual = iteration, residual


STEP_FIELDS = ("newton_iterations", "newton_residual", "step_time", "step_cuts", "substeps", "min_step")


class Recorder:
    """Collects stored steps in preallocated arrays (no per-step copies of the history)."""

    def __init__(self, system: System, n_store: int, n_steps: int, sections=True, observer=None,
                 keep_history=True):
        d = system.disc
        n = d.n_nodes
        self.system = system
        self.k = 0
        self.sections = sections
        self.keep_history = bool(keep_history)
        if not self.keep_history:  # the observer keeps the history; memory holds one stored step
            n_store = 1
        ne = sum(g.n_elements for g in d.groups)
        nq = max(g.N.shape[0] for g in d.groups)
        z = np.zeros
        self.data = {
            "t": z(n_store), "x": z((n_store, n, 3)), "q": z((n_store, n, 4)),
            "v": z((n_store, n, 3)), "a": z((n_store, n, 3)),
            "omega": z((n_store, n, 3)), "alpha": z((n_store, n, 3)),
            "kinetic_energy": z(n_store), "strain_energy": z(n_store),
            "external_work": z(n_store), "damping_work": z(n_store),
            "linear_momentum": z((n_store, 3)), "angular_momentum": z((n_store, 3)),
            "newton_iterations": np.zeros(n_steps, dtype=np.int64), "newton_residual": z(n_steps),
            "step_time": z(n_steps), "step_cuts": np.zeros(n_steps, dtype=np.int64),
            "substeps": np.zeros(n_steps, dtype=np.int64), "min_step": z(n_steps),
        }
        if sections:
            for key in ("strain", "stress", "stress_spatial"):
                self.data[key] = np.full((n_store, ne, nq, 6), np.nan)
        # the element sweep's section outputs, when they are stored (else store takes the strain energy alone)
        self._sect = [np.zeros((g.n_elements, g.N.shape[0], 18)) for g in d.groups] if sections else []
        self.n_step = 0
        self.observer = observer
        self.march = None  # stepping record of a dynamic run (see solve_dynamic), for restarts
        self.run_info = {}  # settings of the run, for results files
        self.pending = None  # last user step not stored yet (state, w_ext, w_damp)
        self.last_state = None

    def step_stats(self, t, res, iterations=None, cuts=0, substeps=1, min_step=np.nan):
        """Record a computed step: Newton iterations (summed over its sub-steps), the final
        residual, the time reached, the number of step cuts, sub-steps and the smallest sub-step."""
        i = self.n_step
        D = self.data
        D["newton_iterations"][i] = res.iterations if iterations is None else iterations
        D["newton_residual"][i] = res.residuals[-1] if res.residuals else 0.0
        D["step_time"][i] = t
        D["step_cuts"][i] = cuts
        D["substeps"][i] = substeps
        D["min_step"][i] = min_step
        self.n_step += 1

    def slot(self, k):
        """Row of ``data`` that holds stored step ``k`` (always 0 without ``keep_history``)."""
        return k if self.keep_history else 0

    def store(self, state: State, w_ext, w_damp):
        sysm, d, k = self.system, self.system.disc, self.slot(self.k)
        D = self.data
        D["t"][k] = state.t
        D["x"][k] = state.x
        D["v"][k] = state.v
        D["a"][k] = state.a
        if self.sections:
            sysm.begin(want_K=False)
            energy, _, _ = sysm.internal(state, want_K=False, sections=self._sect)
        else:  # the last sweep's where that was of this state (the same sum), else a sweep
            energy = sysm.strain_energy(state)
        D["strain_energy"][k] = energy
        p = sysm._nodal_momenta(state)
        # q * Q0, omega, alpha, and the rotational parts of the kinetic energy and angular momentum
        # in one compiled sweep (tests/test_kernel_reference.py checks it against NumPy)
        e_rot, *h = kernels.nodal_outputs(state.q, d.Q0, state.W, state.A, d.J_node, state.x, p, D["q"][k],
                                         D["omega"][k], D["alpha"][k])
        D["kinetic_energy"][k] = 0.5 * (float(np.vdot(p, state.v)) + e_rot)
        D["external_work"][k] = w_ext
        D["damping_work"][k] = w_damp
        D["linear_momentum"][k] = p.sum(axis=0)
        D["angular_momentum"][k] = h
        if self.sections:
            for g, s in zip(d.groups, self._sect):
                nq = g.N.shape[0]
                D["strain"][k, g.elements, :nq] = s[..., 0:6]
                D["stress"][k, g.elements, :nq] = s[..., 6:12]
                D["stress_spatial"][k, g.elements, :nq] = s[..., 12:18]
        self.k += 1
        if self.observer is not None:
            self.observer.store(self, self.k - 1, state)

    def result(self, info, final_state):
        d = self.system.disc
        data = {}
        for key, arr in self.data.items():
            if key in STEP_FIELDS:
                data[key] = arr[: self.n_step]
            else:
                data[key] = arr[: self.k] if self.keep_history else arr[: min(self.k, 1)]
        info = dict(info)
        info.setdefault("group_elements", [g.elements for g in d.groups])
        if not self.keep_history:
            info["history"] = "the observer's (only the last stored step is in this result)"
        return Result(d.X, d.Q0, [g.conn for g in d.groups], d.node_sets, data, info, final_state)


def _settings(newton):
    if newton is None:
        return NewtonSettings()
    if isinstance(newton, dict):
        return NewtonSettings(**newton)
    return newton


GROW_AFTER = 3  # easy sub-steps in a row before a cut step is doubled again
# Error control (``tolerance``): a second-order scheme's local error grows as h^3, so a step
# whose estimate is eta times the tolerance is cut ceil(log2(eta) / 3) times, and a doubled step
# would err 8 eta: a step counts towards growing back only if 8 eta <= GROW_SAFETY.
GROW_SAFETY = 0.5
EASY_ITER = 6  # a sub-step is easy if Newton needs at most this many iterations


class _SubSteps:
    """Robust stepping, shared by time steps and static load steps: a user step from ``a`` to
    ``b`` is walked in sub-steps whose ends lie at ``k / 2**max_cuts`` of it (so they land exactly on
    ``b``); a failed sub-step is halved (one more ``level``), and after ``GROW_AFTER`` easy ones in
    a row (at most ``EASY_ITER`` Newton iterations) it is doubled again where the larger sub-step
    lines up.  ``level`` and ``easy`` carry over from one user step to the next (and through
    restarts: the dynamic march stores them)."""

    def __init__(self, max_cuts: int, level: int = 0, easy: int = 0):
        self.max_cuts, self.full, self.level, self.easy = int(max_cuts), 1 << int(max_cuts), level, easy

    def begin(self, a: float, b: float):
        self.a, self.b, self.pos, self.cuts, self.substeps = a, b, 0, 0, 0

    @property
    def done(self) -> bool:
        return self.pos >= self.full

    def end(self) -> float:
        """The end of the next sub-step (``b`` itself for the last one)."""
        self._target = min(self.pos + (self.full >> self.level), self.full)
        if self._target == self.full:
            return self.b
        return self.a + (self.b - self.a) * self._target / self.full

    def failed(self) -> bool:
        """Halve the sub-step; False if it is already the smallest."""
        if self.level >= self.max_cuts:
            return False
        self.level, self.easy, self.cuts = self.level + 1, 0, self.cuts + 1
        return True

    def converged(self, iterations: int, grow: bool = True):
        """A sub-step is taken; ``grow``: whether its error leaves room for a doubled one."""
        self.pos, self.substeps = self._target, self.substeps + 1
        if self.level > 0:
            self.easy = self.easy + 1 if iterations <= EASY_ITER and grow else 0
            if self.easy >= GROW_AFTER and self.pos % (self.full >> (self.level - 1)) == 0:
                self.level, self.easy = self.level - 1, 0


def _system_for(model: Model, system: System | None) -> System:
    """A new System for ``model``, or ``system`` (built for a variant of it with the same mesh and
    supports) re-used with the model's values (:meth:`System.update_model`): parameter studies
    skip the ordering and allocation of every case."""
    return System(model.discretize()) if system is None else system.update_model(model)


class NoLoadWarning(UserWarning):
    """A static analysis whose loads and prescribed motions are all zero at every step."""


def applied_load(system: System, times, factors) -> bool:
    """Whether any load or prescribed motion of ``system`` is nonzero at some step (the load
    factor times the amplitude at the step's time)."""
    for t, f in zip(times, factors):
        if f == 0.0:
            continue
        if any(amp(float(t)) != 0.0 for amp, _, _, F in system.loads if np.any(F)):
            return True
        if np.any(system.prescribed_rates(float(t))):
            return True
    return False


def no_load_message(model: Model, analysis: Static) -> str | None:
    """Why ``analysis`` applies no load to ``model`` (None if it applies some): a run on nothing
    must say so instead of completing."""
    system = System(model.discretize())
    times, factors = analysis.schedule()
    if applied_load(system, times, factors):
        return None
    if not system.loads and not system.prescribed:
        return "the model has no loads and no prescribed motions: the static solution is the reference state"
    if analysis.follows_history:
        return (f"every load and prescribed motion is zero at each of the {times.size} step times from "
                f"{times[0]:g} to {times[-1]:g}")
    at = f"{float(analysis.time):g}"
    if not np.any(factors):
        return "every load factor is zero"
    return (f"every load and prescribed motion is zero at time {at}, where load stepping evaluates the "
            f"amplitudes (a ramp starting at 0 applies nothing there): give analysis.static.t_end (or "
            f"times) to follow the amplitudes in pseudo-time, or set analysis.static.time")


class SingularModelError(ValueError):
    """A static model whose stiffness is singular whatever the load: it can move as a rigid body
    (no supports, or too few), so no static equilibrium is defined."""


_AXES = "xyz"


def free_rigid_motions(system: System) -> list[str]:
    """The rigid-body motions the supports leave free, one description per independent motion,
    for each connected part of the mesh: the infinitesimal rigid motions ``u = a + w x (x - c)``,
    ``theta = w`` that vanish on every fixed or prescribed DOF (the null space of those DOFs'
    rows, by SVD of a (n_fixed, 6) matrix).  Models with ties are not judged (an empty list)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if system.ties[0].size:  # a tie (offset, scaled, or of some DOFs) may or may not hold a part:
        return []  # not judged here (Newton then reports what it finds)
    d = system.disc
    rows = np.concatenate([np.repeat(g.conn, g.conn.shape[1], axis=1).ravel() for g in d.groups])
    cols = np.concatenate([np.tile(g.conn, (1, g.conn.shape[1])).ravel() for g in d.groups])
    graph = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(d.n_nodes, d.n_nodes))
    n_parts, part = connected_components(graph, directed=False)
    fixed = system.fixed_by_node
    out = []
    for p in range(n_parts):
        nodes = np.flatnonzero(part == p)
        X = d.X[nodes]
        c = X.mean(axis=0)
        modes = np.zeros((nodes.size, 6, 6))  # node, dof, motion (a_x, a_y, a_z, w_x, w_y, w_z)
        for k in range(3):
            modes[:, k, k] = 1.0
            w = np.zeros(3)
            w[k] = 1.0
            modes[:, :3, 3 + k] = np.cross(w, X - c)
            modes[:, 3 + k, 3 + k] = 1.0
        B = modes[fixed[nodes]]  # the fixed DOFs' rows
        L = float(np.ptp(X, axis=0).max()) or float(d.length) or 1.0  # a single node: the model's size
        B = B * np.array([1.0] * 3 + [L] * 3)  # rotations in units of the part's size
        sv = np.linalg.svd(B, compute_uv=True)[1:] if B.shape[0] else (np.zeros(0), np.eye(6))
        s_vals, Vt = sv
        rank = int(np.sum(s_vals > 1e-9 * max(float(s_vals.max()) if s_vals.size else 0.0, 1e-300)))
        where = f" of the part with node {int(nodes[0])}" if n_parts > 1 else ""
        for v in Vt[rank:]:
            v = v * np.array([1.0] * 3 + [L] * 3)
            a, w = v[:3], v[3:]
            if np.linalg.norm(w) < 1e-9 * max(np.linalg.norm(v), 1e-300):
                out.append(f"translation{where} along {_direction(a)}")
            else:
                # the axis through the point closest to the centroid: u = a + w x (x - c)
                point = c + np.cross(w, a) / float(w @ w)
                out.append(f"rotation{where} about {_direction(w)} through ({', '.join(f'{x:.4g}' for x in point)})")
    return out


def _direction(v):
    v = np.asarray(v, float) / np.linalg.norm(v)
    k = int(np.argmax(np.abs(v)))
    if abs(abs(v[k]) - 1.0) < 1e-9:
        return _AXES[k]
    return "(" + ", ".join(f"{x:.3g}" for x in v) + ")"


def solve_static(model: Model, analysis: Static | None = None, newton=None, observer=None,
                 max_cuts: int = 8, system: System | None = None, **kwargs) -> Result:
    """Static equilibrium under the schedule of ``analysis`` (or ``Static(**kwargs)``): load
    factors at a fixed time, or a load history in pseudo-time (``t_end`` or ``times``; see
    :class:`~gebeam.integrators.Static`).

    Each load step is solved by Newton-Raphson with the consistent tangent; the Newton history of
    every step is kept in the result (``info["newton_history"]``: of the last sub-step of a cut
    step).  A load step whose Newton iteration fails is cut like a dynamic time step: its load
    increment (or pseudo-time step) is halved and retried, at most ``max_cuts`` times, and grows
    back after easy sub-steps; results are stored at the schedule's steps only (``step_cuts``,
    ``substeps`` and ``min_step``, the smallest increment used, per load step).  Raises
    :class:`ConvergenceError` (with the converged steps in ``.result``) if even the smallest
    increment fails.  A schedule that applies no load at all warns (:class:`NoLoadWarning`) and
    says so in ``info["no_load"]``.
    """
    analysis = analysis or Static(**kwargs)
    settings = _settings(newton)
    if int(max_cuts) != max_cuts or not 0 <= max_cuts <= MAX_CUTS:
        raise ValueError(f"max_cuts must be an integer from 0 to {MAX_CUTS}, got {max_cuts}")
    if system is None:
        from .resources import check

        check(model, stored_steps=len(analysis.schedule()[0]) + 1, what="this static analysis")
    system = _system_for(model, system)
    free = free_rigid_motions(system)
    if free:
        raise SingularModelError(
            f"the static system is singular: the supports leave {len(free)} rigid-body motion"
            f"{'s' if len(free) > 1 else ''} free ({'; '.join(free)}); add supports (or run a dynamic analysis)")
    times, factors = analysis.schedule()
    history = analysis.follows_history
    steps = times if history else factors  # what the results' t records
    rec = Recorder(system, steps.size + 1, steps.size, observer=observer)
    rec.run_info = {"analysis": "static", "max_cuts": int(max_cuts), "load_factors": factors.tolist(),
                    "newton": {"rtol": settings.rtol, "xtol": settings.xtol, "max_iter": settings.max_iter}}
    state = system.initial_state()
    rec.store(state, 0.0, 0.0)
    info = {"analysis": "static", "newton_history": [], "newton_increments": [], "max_cuts": int(max_cuts),
            "step_cuts": 0, "timings": dict.fromkeys(TIMED, 0.0),
            "static_mode": "load history" if history else "load factors"}
    if not applied_load(system, times, factors):
        info["no_load"] = no_load_message(model, analysis)
        warnings.warn(f"static analysis applies no load: {info['no_load']}", NoLoadWarning, stacklevel=2)
    w_ext = 0.0
    f_prev = np.zeros((system.n_nodes, 6))
    sub = _SubSteps(max_cuts)
    t_prev, lam_prev = (0.0, 1.0) if history else (float(analysis.time), 0.0)
    wall = _time.perf_counter()
    for k, (tk, lam) in enumerate(zip(times, factors)):
        tk, lam = float(tk), float(lam)
        sub.begin(0.0, 1.0)
        iters, d_min = 0, np.inf
        while not sub.done:
            s = sub.end()
            ts, lt = t_prev + s * (tk - t_prev), lam_prev + s * (lam - lam_prev)
            new, res = analysis.solve_step(system, state, lt, settings, time=ts)
            _add_timings(info, res)
            if not res.converged or not _finite(new):
                if not sub.failed():
                    info["newton_history"].append(res.residuals)
                    info["newton_increments"].append(res.increments)
                    rr = res.residuals[-1] if res.residuals else float("nan")
                    why = res.message or "the new state is not finite"
                    at = f"time {float(state.t):g}" if history else f"load factor {float(state.t):g}"
                    inc = (ts - float(state.t)) if history else (lt - float(state.t))
                    smallest = f" even with the smallest increment {inc:.3g}" if max_cuts else ""
                    goal = f"time {tk:g}" if history else f"load factor {lam:g}"
                    info["wall_time"] = _time.perf_counter() - wall
                    raise ConvergenceError(
                        f"static step {k + 1} ({goal}) failed at {at}"
                        f"{smallest} after {res.iterations} Newton iterations, relative residual {rr:.3e}: {why}",
                        rec.result(info, state), time=tk if history else lam, step=k + 1, iteration=res.iterations,
                        residual=res.residuals[-1] if res.residuals else None)
                continue
            f_new = system.external_forces(new, ts, lt).copy()
            w_ext += float(np.sum(0.5 * (f_prev[:, :3] + f_new[:, :3]) * (new.x - state.x)))
            f_prev = f_new
            d_min = min(d_min, abs((ts if history else lt) - float(state.t)))
            state, iters = new, iters + res.iterations
            sub.converged(res.iterations)
        info["newton_history"].append(res.residuals)
        info["newton_increments"].append(res.increments)
        info["step_cuts"] += sub.cuts
        rec.step_stats(tk if history else lam, res, iterations=iters, cuts=sub.cuts, substeps=sub.substeps,
                       min_step=d_min)
        t_prev, lam_prev = tk, lam
        rec.store(state, w_ext, 0.0)
    info["wall_time"] = _time.perf_counter() - wall
    final = state.copy()
    final.t = 0.0  # as an initial state for dynamics, a static solution is at rest at t = 0
    return rec.result(info, final)


def _add_timings(info, res):
    """Sum a Newton solve's times into ``info["timings"]``: seconds spent assembling the residual
    and tangent (``assembly``), the residual alone (``residual``), solving and updating; what
    the run's ``wall_time`` has beyond them is the time stepping's own work (predictors, the
    work of the loads, storing results)."""
    for k, v in res.timings.items():
        info["timings"][k] += v


def _apply_initial(system: System, state: State, model: Model):
    for ic in model.initial:
        if not isinstance(ic, InitialVelocity):
            raise TypeError(f"unknown initial condition {type(ic).__name__}")
        nodes = system.disc.nodes(ic.nodes)
        om = np.asarray(ic.omega)
        state.v[nodes] = np.asarray(ic.v) + np.cross(om, state.x[nodes] - np.asarray(ic.about))
        R = so3.quat_to_matrix(state.q[nodes])
        state.W[nodes] = np.einsum("nji,j->ni", R, om)


MAX_STEPS = 10**7  # more user steps than this is taken for a mistake in t_end or dt
MAX_CUTS = 50  # dt / 2**50 is below the resolution of the time itself


def _grid(t0: float, dt: float, t_from: float, t_end: float) -> np.ndarray:
    """User step times ``t0 + dt * j`` after ``t_from`` up to ``t_end`` (the last one clamped to
    ``t_end``).  Computed the same way for a fresh run and a resumed one, so that a resumed run
    lands on bit-identical times."""
    n = np.ceil((t_end - t0) / dt - 1e-9)
    if not n <= MAX_STEPS:
        raise ValueError(f"t_end = {t_end:g} with dt = {dt:g} would take {n:.3g} time steps; at most "
                         f"{MAX_STEPS:.0e} (choose a larger dt or an earlier t_end)")
    n_total = int(n)
    times = t0 + dt * np.arange(1, n_total + 1)
    times[-1] = t_end
    return times[times > t_from + 1e-9 * dt]


def _accepts(fn, name):
    """Whether ``fn`` takes the keyword ``name`` (or ``**kwargs``)."""
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(p.kind is p.VAR_KEYWORD or (p.name == name and p.kind is not p.POSITIONAL_ONLY)
               for p in params)


def solve_dynamic(model: Model, t_end: float, dt: float, integrator=None, newton=None,
                  output_every: int = 1, initial_state: State | Result | None = None,
                  sections: bool = True, progress=None, observer=None, max_cuts: int = 8,
                  keep_history: bool = True, system: System | None = None,
                  tolerance: float | None = None) -> Result:
    """Integrate the motion from ``t0`` (0, or the time of ``initial_state``) to ``t_end`` with
    steps ``dt`` (the last one shortened if needed), storing every ``output_every``-th step.

    ``integrator`` defaults to :class:`~gebeam.integrators.Newmark` (beta 1/4, gamma 1/2).
    ``initial_state`` may be a State or a Result (its final state, e.g. a static solution).

    Robust stepping: when Newton fails or the new state is not finite, the step is halved and
    retried, at most ``max_cuts`` times (down to ``dt / 2**max_cuts``); after
    ``GROW_AFTER`` converged sub-steps in a row it is doubled again, back towards ``dt``.
    Sub-steps always land exactly on the user's step times ``t0 + k dt``, so stored outputs stay
    on the user's grid.  Per user step the results hold ``step_cuts`` (failed attempts),
    ``substeps`` and ``min_step`` (the smallest sub-step used); ``info["step_cuts"]`` is the total.

    ``progress(t, step, iterations)`` is called after each user step if given; if it accepts the
    keywords ``dt`` and ``cuts`` (or ``**kwargs``) it also gets the smallest sub-step of that step
    and the number of cuts in it.  ``observer.store(recorder, k, state)`` is called after each
    stored step ``k`` (``recorder.data[name][k]`` holds its fields), e.g. to write results to a
    file while the run goes.  With ``keep_history=False`` (only with an observer) the stored steps
    go to the observer alone and memory holds one of them: a long run's memory does not grow with
    its length (the result then holds the last stored step; the history is in the file).
    Raises :class:`ConvergenceError` with the converged part of the run in ``.result`` (its last
    stored step is the last converged user step) if even the smallest step fails.

    Error control: with ``tolerance`` (None: fixed steps), every sub-step's local error estimate
    (the integrator's ``local_error``: Zienkiewicz-Xie's for Newmark and generalised-alpha, the
    jerk of the mean accelerations for energy-momentum; displacements relative to the model size,
    rotations in rad) must stay below it: a larger one is cut ``ceil(log2(eta)/3)`` times (eta:
    estimate / tolerance, the error going as h^3), and the step grows back, never beyond ``dt``,
    after ``GROW_AFTER`` sub-steps whose doubling would still err less than ``GROW_SAFETY``
    times the tolerance.  ``dt`` is then the largest step and the output interval; at the smallest
    step (``dt / 2**max_cuts``) a larger error is accepted and counted
    (``info["tolerance_misses"]``).  ``info["error_rejections"]`` counts the sub-steps redone.

    >>> import gebeam as gb
    >>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)
    >>> m = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=2, order=2, section=sec)],
    ...              supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -1, 0))])
    >>> res = gb.solve_dynamic(m, t_end=0.3, dt=0.1, max_cuts=4)
    >>> [round(float(t), 12) for t in res.t], int(res.info["step_cuts"])
    ([0.0, 0.1, 0.2, 0.3], 0)
    """
    integrator = integrator or Newmark()
    settings = _settings(newton)
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"time step dt must be > 0, got {dt}")
    if int(output_every) != output_every or output_every < 1:
        raise ValueError("output_every must be an integer >= 1")
    if int(max_cuts) != max_cuts or not 0 <= max_cuts <= MAX_CUTS:
        raise ValueError(f"max_cuts must be an integer from 0 to {MAX_CUTS}, got {max_cuts}")
    if system is None:  # the memory the run needs, before any of it is spent
        from .resources import check

        t_start = float(getattr(getattr(initial_state, "final_state", initial_state), "t", 0.0) or 0.0)
        n_steps = max(math.ceil((float(t_end) - t_start) / float(dt) - 1e-9), 1) if np.isfinite(t_end) else 1
        stored = (n_steps // max(int(output_every), 1) + 2) if keep_history else 1
        check(model, stored_steps=min(stored, MAX_STEPS + 2), what="this dynamic analysis")
    system = _system_for(model, system)
    if isinstance(initial_state, Result):
        initial_state = initial_state.final_state
    if initial_state is not None:
        state = initial_state.copy()  # a static solution starts at t = 0, a dynamic one goes on
    else:
        state = system.initial_state()
        _apply_initial(system, state, model)
    t0 = float(state.t)
    if not (np.isfinite(t_end) and t_end > t0):
        raise ValueError(f"t_end ({t_end}) must be finite and after the start time ({t0})")
    if not state.dynamic:
        integrator.initial_accelerations(system, state)
        state.dynamic = True
    if not keep_history and observer is None:
        raise ValueError("keep_history=False needs an observer that keeps the stored steps")
    if tolerance is not None and not (np.isfinite(tolerance) and 0.0 < tolerance < 1.0):
        raise ValueError(f"tolerance must lie in (0, 1) (a local error relative to the model size), got {tolerance}")
    march = dict(t0=t0, dt=float(dt), output_every=int(output_every), max_cuts=int(max_cuts),
                 step0=0, level=0, easy=0, w_ext=0.0, w_damp=0.0, energy_scale=0.0,
                 tolerance=float(tolerance or 0.0))
    return _march(system, state, float(t_end), integrator, settings, march, sections, progress, observer,
                  store_initial=True, keep_history=keep_history)


def continue_dynamic(model: Model, state: State, march: dict, t_end: float, integrator, newton=None,
                     sections: bool = True, progress=None, observer=None, keep_history: bool = True,
                     system: System | None = None) -> Result:
    """Go on with a run from its stored ``state`` and stepping record ``march`` (the dict kept in
    ``Recorder.march``: t0, dt, output_every, max_cuts, step0, level, easy, w_ext, w_damp), as if
    it had never stopped: the same step times, the same step-size control.  Used by
    :func:`gebeam.io.hdf5.resume`; the initial state is not stored again."""
    system = _system_for(model, system)
    if not (np.isfinite(t_end) and t_end > state.t):
        raise ValueError(f"t_end ({t_end}) must be finite and after the stored time ({state.t})")
    if not keep_history and observer is None:
        raise ValueError("keep_history=False needs an observer that keeps the stored steps")
    return _march(system, state.copy(), float(t_end), integrator, _settings(newton), dict(march), sections,
                  progress, observer, store_initial=False, keep_history=keep_history)




def _march(system, state, t_end, integrator, settings, march, sections, progress, observer, store_initial,
           keep_history=True):
    t0, dt, oe, max_cuts = march["t0"], march["dt"], march["output_every"], march["max_cuts"]
    step0 = march["step0"]
    tol = float(march.get("tolerance", 0.0)) or None  # error control (see solve_dynamic)
    times = _grid(t0, dt, float(state.t), t_end)
    n_steps = times.size
    stored = (step0 + np.arange(1, n_steps + 1)) % oe == 0  # the user steps stored: every oe-th and the last
    stored[-1:] = True
    n_stored = int(np.count_nonzero(stored))
    rec = Recorder(system, n_stored + 2, n_steps, sections, observer=observer, keep_history=keep_history)
    rec.march = march
    rec.run_info = {"analysis": "dynamic", "integrator": integrator.name,
                    "integrator_settings": {k: v for k, v in vars(integrator).items()
                                            if not k.startswith("_")},
                    "newton": {"rtol": settings.rtol, "xtol": settings.xtol, "max_iter": settings.max_iter},
                    "t0": t0, "dt": dt, "t_end": t_end, "output_every": oe, "max_cuts": max_cuts,
                    "sections": bool(sections), "tolerance": tol}
    rec.last_state = state
    if store_initial:
        rec.store(state, march["w_ext"], march["w_damp"])
    info = {"analysis": "dynamic", "integrator": integrator.name, "dt": dt, "t_end": t_end,
            "max_cuts": max_cuts, "step_cuts": 0, "timings": dict.fromkeys(TIMED, 0.0)}
    w_ext, w_damp = march["w_ext"], march["w_damp"]
    f0 = system.external_forces(state, state.t).copy()
    fd0 = _damping_force(system, state)
    tell = progress is not None and _accepts(progress, "cuts") and _accepts(progress, "dt")
    wall = _time.perf_counter()
    sub = _SubSteps(max_cuts, march["level"], march["easy"])
    check = StepCheck(system, state, march.get("energy_scale", 0.0))
    info["rejected_steps"] = 0
    info.update(tolerance=tol, error_rejections=0, tolerance_misses=0, largest_error=0.0)
    # the compiled loop takes the full-size steps of the models it covers (gebeam.fast_march)
    fast = compiled_march(system, integrator, settings, tol, rec, sections)
    k = 0
    while k < n_steps:
        if fast is not None and sub.level == 0:
            stop = observer is not None
            end = n_steps if progress is None else min(n_steps, k + CHUNK)
            done, state, f0, fd0, w_ext, w_damp, back = fast.run(state, times[k:end], stored[k:end], f0, fd0, check,
                                                               w_ext, w_damp, stop)
            if done:
                march.update(step0=step0 + k + done, level=0, easy=sub.easy, w_ext=w_ext, w_damp=w_damp,
                             energy_scale=check.scale)
                rec.pending = None if stored[k + done - 1] else (state, w_ext, w_damp)
                rec.last_state = state
                if stored[k + done - 1] and observer is not None:
                    observer.store(rec, rec.k - 1, state)
                if progress is not None:
                    its = rec.data["newton_iterations"]
                    for j in range(k, k + done):
                        h = float(rec.data["min_step"][rec.n_step - (k + done) + j])
                        if tell:
                            progress(float(times[j]), step0 + j + 1, int(its[rec.n_step - (k + done) + j]),
                                     dt=h, cuts=0)
                        else:
                            progress(float(times[j]), step0 + j + 1, int(its[rec.n_step - (k + done) + j]))
                k += done
            if k >= n_steps or not back:
                continue
        t1 = times[k]
        sub.begin(float(state.t), float(t1))
        iters, h_min, res = 0, np.inf, None
        while not sub.done:
            ts = sub.end()
            new, res, th = integrator.step(system, state, ts, settings)
            _add_timings(info, res)
            rejected = None
            if res.converged and _finite(new):
                f1 = system.external_forces(new, new.t).copy()
                fd1 = _damping_force(system, new)
                inc = np.concatenate([new.x - state.x, th], axis=1)  # the step's displacements, rotations
                dw_ext = 0.5 * float(np.vdot(f0 + f1, inc))  # trapezoidal work of the loads
                dw_damp = 0.0
                if fd0 is not None or fd1 is not None:
                    dw_damp = 0.5 * float(np.vdot(sum(f for f in (fd0, fd1) if f is not None), inc))
                rejected = check(state, new, dw_ext, dw_damp)
                grow = True
                if rejected is None and tol is not None:
                    eta = integrator.local_error(system, state, new, ts - float(state.t)) / tol
                    if eta > 1.0 and sub.level < max_cuts:  # redo it shorter: the error goes as h^3
                        info["error_rejections"] += 1
                        for _ in range(min(max(math.ceil(math.log2(eta) / 3.0), 1), max_cuts - sub.level)):
                            sub.failed()
                        continue
                    info["tolerance_misses"] += int(eta > 1.0)
                    info["largest_error"] = max(info["largest_error"], eta * tol)
                    grow = 8.0 * eta <= GROW_SAFETY
                if rejected is None:
                    w_ext += dw_ext
                    w_damp += dw_damp
                    check.accept(w_ext, w_damp)
                    f0, fd0 = f1, fd1
                    h_min = min(h_min, ts - float(state.t))
                    state = new
                    iters += res.iterations
                    sub.converged(res.iterations, grow)
                    continue
                info["rejected_steps"] += 1
                info.setdefault("first_rejection", f"t = {ts:.6g}: {rejected}")
            if not sub.failed():
                rr = res.residuals[-1] if res.residuals else float("nan")
                if rejected is not None:
                    why = f"the converged step was rejected: {rejected}"
                elif res.converged:
                    why = "the new state is not finite"
                elif res.message.startswith("no convergence"):
                    why = "no convergence"
                else:
                    why = res.message
                if rec.pending is not None:  # keep the last converged user step
                    rec.store(*rec.pending)
                    rec.pending = None
                t_at = float(state.t)
                msg = (f"time step {step0 + k + 1} to t = {float(t1):.6g} failed at t = {t_at:.6g} even "
                       f"with the smallest step {ts - t_at:.3g} (dt = {dt:g} halved {max_cuts} times): "
                       f"{why}, Newton iterations {res.iterations}, relative residual {rr:.3e}")
                if getattr(integrator, "name", "") == "newmark" and getattr(integrator, "gamma", 0) == 0.5:
                    msg += ("; the trapezoidal rule does not damp the modes a step cannot resolve: "
                            "integrator generalized_alpha keeps such runs stable (docs/integrators.md)")
                info["wall_time"] = _time.perf_counter() - wall
                info["step_check"] = dict(check.largest)
                raise ConvergenceError(msg, rec.result(info, rec.last_state), time=ts,
                                       step=step0 + k + 1, iteration=res.iterations,
                                       residual=res.residuals[-1] if res.residuals else None)
        info["step_cuts"] += sub.cuts
        rec.step_stats(float(t1), res, iterations=iters, cuts=sub.cuts, substeps=sub.substeps, min_step=h_min)
        march.update(step0=step0 + k + 1, level=sub.level, easy=sub.easy, w_ext=w_ext, w_damp=w_damp,
                     energy_scale=check.scale)
        if (step0 + k + 1) % oe == 0 or k == n_steps - 1:
            rec.pending = None
            rec.store(state, w_ext, w_damp)
        else:
            rec.pending = (state, w_ext, w_damp)
        rec.last_state = state
        if progress is not None:
            if tell:
                progress(float(t1), step0 + k + 1, iters, dt=h_min, cuts=sub.cuts)
            else:
                progress(float(t1), step0 + k + 1, iters)
        k += 1
    info["compiled_steps"] = fast.steps if fast is not None else 0
    # the compiled loop's whole time (its assembly, solves and bookkeeping are not timed apart)
    info["timings"]["compiled_loop"] = fast.seconds if fast is not None else 0.0
    info["wall_time"] = _time.perf_counter() - wall
    info["step_check"] = dict(check.largest)
    return rec.result(info, state)


# Acceptance of a converged step (docs/integrators.md, "Spurious roots").  Newton can converge to
# a root of the step's equations that is no approximation of the motion: in seed P3 run to t = 300
# a step at t = 38.00 turns a tip node by 2.87 rad in 0.01 s and creates 8.8e7 of energy in a
# system that never held more than 5e4.  Measured on every step of the built-in examples (their
# shipped steps, including the deliberately coarse h = 0.25 and 0.5 cases): the largest nodal
# rotation per step is 1.09 rad (P4 flexible, h = 0.5; all others below 0.26), the largest energy
# jump 0.24 of the scale below (the same run; all others below 0.035).  The spurious step: 2.87 rad
# and 1650.
MAX_STEP_ROTATION = 0.5 * np.pi  # rad per step: below pi, where a rotation increment aliases
ENERGY_JUMP = 1.0  # a step's energy error may not exceed all the energy the run has held


def _energy(system: System, state: State) -> float:
    """Kinetic + strain energy of ``state`` (as :class:`Recorder` stores it)."""
    strain = system.strain_energy(state)
    p = system._nodal_momenta(state)
    e_rot = float(np.einsum("ni,nij,nj->", state.W, system.disc.J_node, state.W))
    return float(strain) + 0.5 * (float(np.vdot(p, state.v)) + e_rot)


class StepCheck:
    """Whether a converged step is an approximation of the motion, or a spurious root of the step's
    equations, to be rejected and cut like a failed step.  Rejected: a step that turns a node by
    more than ``MAX_STEP_ROTATION`` (no second-order scheme resolves a rotation of a quarter turn
    per step, and past pi the increment aliases), or whose energy balance (kinetic + strain energy
    minus the work of loads and damping) changes by more than ``ENERGY_JUMP`` times the scale of
    the run's energies (the largest kinetic + strain energy and work so far, and the step's work).
    A consistent scheme changes the balance by O(h^3) of it per step (energy-momentum: by the
    Newton tolerance; generalised-alpha: its numerical dissipation, a fraction of the energy of
    the damped modes).  Models with prescribed motions skip the energy test: the work of their
    reactions is not in the balance.  ``scale`` carries over through restarts (``march``)."""

    def __init__(self, system: System, state: State, scale: float = 0.0):
        self.system = system
        self.energy = not system.prescribed
        self.E0 = _energy(system, state) if self.energy else 0.0
        self.scale = max(float(scale), abs(self.E0))
        self.E1 = self.E0
        self.rot = self.jump = 0.0  # of the step checked last
        self.largest = {"rotation": 0.0, "energy_jump": 0.0}  # over the accepted steps

    def __call__(self, s0: State, s1: State, dw_ext: float, dw_damp: float):
        """None if the step from ``s0`` to ``s1`` (work increments ``dw_ext``, ``dw_damp``) is
        accepted, else the reason."""
        # the angle of q1 q0^* is 2 acos(|q1 . q0|) (its scalar part is the 4-vector dot product)
        dots = np.abs(np.einsum("ni,ni->n", s1.q, s0.q))
        node = int(np.argmin(dots))
        rot = self.rot = 2.0 * math.acos(min(float(dots[node]), 1.0))
        if not rot <= MAX_STEP_ROTATION:
            return (f"node {node} turns by {rot:.3g} rad in one step of {s1.t - s0.t:.3g} (more than "
                    f"{MAX_STEP_ROTATION:.3g} rad: a spurious root)")
        if self.energy:
            self.E1 = _energy(self.system, s1)
            jump = abs(self.E1 - self.E0 - dw_ext + dw_damp)
            scale = max(self.scale, abs(dw_ext) + abs(dw_damp))
            self.jump = jump / scale if scale > 0 else (0.0 if jump == 0 else np.inf)
            if not jump <= ENERGY_JUMP * scale:
                return (f"its energy balance changes by {jump:.3g} in one step of {s1.t - s0.t:.3g}, "
                        f"more than the largest energy of the run so far ({scale:.3g}): a spurious root")
        return None

    def accept(self, w_ext: float, w_damp: float):
        """The step just checked is taken; ``w_ext``, ``w_damp``: the work totals after it."""
        self.E0 = self.E1
        self.scale = max(self.scale, abs(self.E1), abs(w_ext), abs(w_damp))
        self.largest["rotation"] = max(self.largest["rotation"], self.rot)
        self.largest["energy_jump"] = max(self.largest["energy_jump"], self.jump)


def _finite(state: State) -> bool:
    return state.is_finite() and bool(np.isfinite(sum(Q.sum() + K.sum() for Q, K in state.gauss)))


def _damping_force(system: System, state: State):
    """Nodal damping forces and moments (n, 6) at ``state`` (spatial): ``mu_v M v`` (seed eq. 25)
    and ``mu_w R J W``, the moment of angular damping, and the strain-rate damping's nodal forces;
    their work on the step's displacements and
    rotation increments is the dissipated work the results report.  None where no damping acts."""
    mu_v, mu_w = system.damping_coefficients(state.t)
    fk = system.stiffness_damping_forces(state)  # strain-rate damping (None if not active)
    if not (mu_v or mu_w):
        return fk
    f = np.zeros((system.n_nodes, 6)) if fk is None else fk
    if mu_v:
        f[:, :3] += mu_v * system._nodal_momenta(state)
    if mu_w:
        R = so3.quat_to_matrix(state.q)
        f[:, 3:] += mu_w * np.einsum("nij,njk,nk->ni", R, system.disc.J_node, state.W)
    return f
