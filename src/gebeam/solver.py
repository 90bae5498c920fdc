"""Drivers: static load stepping and dynamic time stepping, recording a :class:`Result`.

>>> import gebeam as gb
>>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=100, EI2=100, GJ=100, rhoA=1.0, rhoI=1.0)
>>> model = gb.Model(beams=[gb.Line("beam", (0, 0, 0), (1, 0, 0), n_elements=4, order=2, section=sec)],
...                  supports=[gb.Clamped("beam.start")],
...                  loads=[gb.PointLoad("beam.end", force=(0, -1e-3, 0))])
>>> res = gb.solve_static(model)
>>> round(float(res.history("beam.end", "uy")[-1]) / (-1e-3 / (3 * 100)), 3)  # P L^3 / 3EI
1.0
"""

from __future__ import annotations

import time as _time

import numpy as np

from . import so3
from .integrators import Newmark, Static
from .model import InitialVelocity, Model
from .newton import NewtonSettings
from .results import Result
from .system import State, System

__all__ = ["ConvergenceError", "solve_static", "solve_dynamic", "Recorder"]


class ConvergenceError(RuntimeError):
    """Newton failed; ``result`` holds every converged step up to the failure."""

    def __init__(self, message, result=None, time=None, step=None, iteration=None, residual=None):
        super().__init__(message)
        self.result, self.time, self.step = result, time, step
        self.iteration, self.residual = iteration, residual


class Recorder:
    """Collects stored steps in preallocated arrays (no per-step copies of the history)."""

    def __init__(self, system: System, n_store: int, n_steps: int, sections=True, observer=None):
        d = system.disc
        n = d.n_nodes
        self.system = system
        self.k = 0
        self.sections = sections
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
            "step_time": z(n_steps),
        }
        if sections:
            for key in ("strain", "stress", "stress_spatial"):
                self.data[key] = np.full((n_store, ne, nq, 6), np.nan)
        self._sect = [np.zeros((g.n_elements, g.N.shape[0], 18)) for g in d.groups]
        self.n_step = 0
        self.observer = observer

    def step_stats(self, t, res):
        i = self.n_step
        self.data["newton_iterations"][i] = res.iterations
        self.data["newton_residual"][i] = res.residuals[-1] if res.residuals else 0.0
        self.data["step_time"][i] = t
        self.n_step += 1

    def store(self, state: State, w_ext, w_damp):
        sysm, d, k = self.system, self.system.disc, self.k
        D = self.data
        D["t"][k] = state.t
        D["x"][k] = state.x
        D["q"][k] = so3.quat_mul(state.q, d.Q0)
        D["v"][k] = state.v
        D["a"][k] = state.a
        D["omega"][k] = so3.rotate(state.q, state.W)
        D["alpha"][k] = so3.rotate(state.q, state.A)
        sysm.begin(want_K=False)
        energy, _, _ = sysm.internal(state, want_K=False, sections=self._sect)
        D["strain_energy"][k] = energy
        D["kinetic_energy"][k] = sysm.kinetic_energy(state)
        D["external_work"][k] = w_ext
        D["damping_work"][k] = w_damp
        D["linear_momentum"][k], D["angular_momentum"][k] = sysm.momentum(state)
        if self.sections:
            for g, s in zip(d.groups, self._sect):
                nq = g.N.shape[0]
                D["strain"][k, g.elements, :nq] = s[..., 0:6]
                D["stress"][k, g.elements, :nq] = s[..., 6:12]
                D["stress_spatial"][k, g.elements, :nq] = s[..., 12:18]
        self.k += 1
        if self.observer is not None:
            self.observer.store(self, k, state)

    def result(self, info, final_state):
        d = self.system.disc
        data = {}
        for key, arr in self.data.items():
            if key in ("newton_iterations", "newton_residual", "step_time"):
                data[key] = arr[: self.n_step]
            else:
                data[key] = arr[: self.k]
        return Result(d.X, d.Q0, [g.conn for g in d.groups], d.node_sets, data, info, final_state)


def _settings(newton):
    if newton is None:
        return NewtonSettings()
    if isinstance(newton, dict):
        return NewtonSettings(**newton)
    return newton


def solve_static(model: Model, analysis: Static | None = None, newton=None, observer=None,
                 **kwargs) -> Result:
    """Static equilibrium under the load-factor schedule of ``analysis`` (or ``Static(**kwargs)``).

    Each load step is solved by Newton-Raphson with the consistent tangent; the Newton history of
    every step is kept in the result.  Raises :class:`ConvergenceError` (with the converged steps in
    ``.result``) if a step fails.
    """
    analysis = analysis or Static(**kwargs)
    settings = _settings(newton)
    system = System(model.discretize())
    factors = analysis.factors()
    rec = Recorder(system, factors.size + 1, factors.size, observer=observer)
    state = system.initial_state()
    rec.store(state, 0.0, 0.0)
    info = {"analysis": "static", "newton_history": [], "newton_increments": []}
    w_ext = 0.0
    f_prev = np.zeros((system.n_nodes, 6))
    for k, lam in enumerate(factors):
        new, res = analysis.solve_step(system, state, float(lam), settings)
        info["newton_history"].append(res.residuals)
        info["newton_increments"].append(res.increments)
        if not res.converged:
            raise ConvergenceError(
                f"static step {k + 1} (load factor {lam:g}) failed after {res.iterations} Newton "
                f"iterations, relative residual {res.residuals[-1]:.3e}: {res.message}",
                rec.result(info, state), time=float(lam), step=k + 1, iteration=res.iterations,
                residual=res.residuals[-1])
        f_new = system.external_forces(new, analysis.time, float(lam)).copy()
        w_ext += float(np.sum(0.5 * (f_prev[:, :3] + f_new[:, :3]) * (new.x - state.x)))
        f_prev = f_new
        rec.step_stats(float(lam), res)
        state = new
        rec.store(state, w_ext, 0.0)
    final = state.copy()
    final.t = 0.0  # as an initial state for dynamics, a static solution is at rest at t = 0
    return rec.result(info, final)


def _apply_initial(system: System, state: State, model: Model):
    for ic in model.initial:
        if not isinstance(ic, InitialVelocity):
            raise TypeError(f"unknown initial condition {type(ic).__name__}")
        nodes = system.disc.nodes(ic.nodes)
        om = np.asarray(ic.omega)
        state.v[nodes] = np.asarray(ic.v) + np.cross(om, state.x[nodes] - np.asarray(ic.about))
        R = so3.quat_to_matrix(state.q[nodes])
        state.W[nodes] = np.einsum("nji,j->ni", R, om)


def solve_dynamic(model: Model, t_end: float, dt: float, integrator=None, newton=None,
                  output_every: int = 1, initial_state: State | Result | None = None,
                  sections: bool = True, progress=None, observer=None) -> Result:
    """Integrate the motion from ``t0`` (0, or the time of ``initial_state``) to ``t_end`` with
    steps ``dt`` (the last one shortened if needed), storing every ``output_every``-th step.

    ``integrator`` defaults to :class:`~gebeam.integrators.Newmark` (beta 1/4, gamma 1/2).
    ``initial_state`` may be a State or a Result (its final state, e.g. a static solution).
    ``progress(t, step, iterations)`` is called after each step if given.  ``observer.store(recorder,
    k, state)`` is called after each stored step ``k`` (``recorder.data[name][k]`` holds its fields),
    e.g. to write results to a file while the run goes.
    Raises :class:`ConvergenceError` with the converged part of the run in ``.result``.
    """
    integrator = integrator or Newmark()
    settings = _settings(newton)
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"time step dt must be > 0, got {dt}")
    if int(output_every) != output_every or output_every < 1:
        raise ValueError("output_every must be an integer >= 1")
    system = System(model.discretize())
    if isinstance(initial_state, Result):
        initial_state = initial_state.final_state
    if initial_state is not None:
        state = initial_state.copy()  # a static solution starts at t = 0, a dynamic one goes on
    else:
        state = system.initial_state()
        _apply_initial(system, state, model)
    t0 = float(state.t)
    if not (t_end > t0):
        raise ValueError(f"t_end ({t_end}) must be after the start time ({t0})")
    n_steps = int(np.ceil((t_end - t0) / dt - 1e-9))
    times = t0 + dt * np.arange(1, n_steps + 1)
    times[-1] = t_end
    if not state.dynamic:
        integrator.initial_accelerations(system, state)
        state.dynamic = True
    stored = [k for k in range(n_steps) if (k + 1) % output_every == 0 or k == n_steps - 1]
    rec = Recorder(system, len(stored) + 1, n_steps, sections, observer=observer)
    rec.store(state, 0.0, 0.0)
    info = {"analysis": "dynamic", "integrator": integrator.name, "dt": dt, "t_end": t_end}
    w_ext = w_damp = 0.0
    f0 = system.external_forces(state, state.t).copy()
    fd0 = _damping_force(system, state)
    wall = _time.perf_counter()
    for k, t1 in enumerate(times):
        new, res, th = integrator.step(system, state, float(t1), settings)
        if not res.converged or not new.is_finite():
            why = res.message or "non-finite state"
            raise ConvergenceError(
                f"time step {k + 1} to t = {t1:.6g} (dt = {t1 - state.t:.3g}) failed after "
                f"{res.iterations} Newton iterations, relative residual "
                f"{res.residuals[-1] if res.residuals else float('nan'):.3e}: {why}",
                rec.result(info, state), time=float(t1), step=k + 1, iteration=res.iterations,
                residual=res.residuals[-1] if res.residuals else None)
        f1 = system.external_forces(new, new.t).copy()
        fd1 = _damping_force(system, new)
        dx = new.x - state.x
        w_ext += float(np.sum(0.5 * (f0[:, :3] + f1[:, :3]) * dx) + np.sum(0.5 * (f0[:, 3:] + f1[:, 3:]) * th))
        w_damp += float(np.sum(0.5 * (fd0 + fd1) * dx))
        f0, fd0 = f1, fd1
        rec.step_stats(float(t1), res)
        state = new
        if (k + 1) % output_every == 0 or k == n_steps - 1:
            rec.store(state, w_ext, w_damp)
        if progress is not None:
            progress(float(t1), k + 1, res.iterations)
    info["wall_time"] = _time.perf_counter() - wall
    return rec.result(info, state)


def _damping_force(system: System, state: State):
    mu = sum(d.mu for d in system.damping if d.kind == "linear" and d.active(state.t))
    p = np.zeros((system.n_nodes, 3))
    if mu:
        from . import kernels

        for g in system.disc.groups:
            kernels.mass_times(g.conn, g.Me, state.v, p)
    return mu * p
