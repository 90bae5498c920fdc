"""Modes along a parameter: load sweeps with flutter and divergence detection, mode tracking by MAC.

A :class:`ModalSweep` holds the modes at each point of a sweep -- of the load factor
(:func:`load_sweep`) or of the rotation speed (:func:`gebeam.rotating.campbell`) -- with the
columns ordered so that column j is the same mode from point to point: each point's modes are
matched to the previous point's by the modal assurance criterion (:func:`gebeam.modal.mac`),
the assignment that maximises the summed MAC (Hungarian method, ``linear_sum_assignment``), so
crossing and veering frequencies keep their shapes' identity.

Flutter: follower loads make the stiffness non-symmetric; as the load grows, two frequencies
approach, coalesce and leave the imaginary axis as a complex pair ``s = +-a + i omega``, one
growing.  :func:`load_sweep` finds the first load factor of the sweep where a mode grows and
narrows it by bisection, re-solving the static state each time: ``instability`` says where
(``parameter``), which kind (``"flutter"`` if the growing mode oscillates, ``"divergence"`` if
``s`` is real, i.e. static buckling) and at what frequency.

>>> import numpy as np, gebeam as gb
>>> EI, L = 1.0, 1.0
>>> sec = gb.Section(EA=1e5, GA1=1e5, GA2=1e5, EI1=EI, EI2=EI, GJ=1.0, rhoA=1.0, rhoI=1e-6)
>>> beck = gb.Model(beams=[gb.Line("b", (0, 0, 0), (L, 0, 0), n_elements=8, order=2, section=sec)],
...                 supports=[gb.Clamped("b.start"), gb.Support("b", ("uz", "rx", "ry"))],  # in plane
...                 loads=[gb.PointLoad("b.end", force=(-EI / L**2, 0, 0), follower=True)])
>>> sw = gb.load_sweep(beck, np.arange(0.0, 25.0, 4.0), n_modes=3, rtol=1e-4)
>>> sw.instability["kind"], round(sw.instability["parameter"], 1)  # Beck's column: 20.05 EI / L^2
('flutter', 20.1)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from .modal import ModalResult, mac, modes
from .newton import NewtonSettings
from .system import System

__all__ = ["ModalSweep", "track", "load_sweep"]


@dataclass
class ModalSweep:
    """Modes at each point of a sweep, tracked (``p`` points, ``m`` modes, ``n`` nodes).

    ===================  ============  ========================================================
    field                shape         meaning
    ===================  ============  ========================================================
    ``parameter``        (p,)          the swept value (``parameter_name``: "load_factor" or
                                       "rotation_speed", rad/s)
    ``eigenvalues``      (p, m)        s per point and tracked mode (see :mod:`gebeam.modal`)
    ``shapes``           (p, m, n, 6)  the tracked modes' shapes (complex)
    ``mac``              (p, m)        MAC of each tracked mode with itself at the previous
                                       point (1 at the first point)
    ``instability``                    None, or {"kind", "parameter", "parameter_stable",
                                       "mode", "omega", "growth_rate"}
    ``points``                         the ModalResult of each point (in their own order)
    ===================  ============  ========================================================
    """

    parameter_name: str
    parameter: np.ndarray
    eigenvalues: np.ndarray
    shapes: np.ndarray
    mac: np.ndarray
    points: list = field(default_factory=list, repr=False)
    instability: dict | None = None
    info: dict = field(default_factory=dict)

    @property
    def omega(self):
        return np.abs(self.eigenvalues)

    @property
    def frequency_hz(self):
        return self.omega / (2 * np.pi)

    @property
    def damping_ratio(self):
        s = self.eigenvalues
        with np.errstate(invalid="ignore", divide="ignore"):
            return -s.real / np.abs(s) + 0.0

    def to_csv(self, path) -> None:
        """The sweep as CSV: the parameter, then per tracked mode its frequency in Hz, its damping
        ratio and its MAC with the previous point."""
        m = self.eigenvalues.shape[1]
        head = [self.parameter_name] + [f"{k}_{j + 1}" for j in range(m) for k in ("f_hz", "zeta", "mac")]
        cols = [self.parameter[:, None]]
        for j in range(m):
            cols += [self.frequency_hz[:, j:j + 1], self.damping_ratio[:, j:j + 1], self.mac[:, j:j + 1]]
        np.savetxt(path, np.hstack(cols), delimiter=",", header=",".join(head), comments="", fmt="%.10g")


def track(results: list[ModalResult], parameter, name: str) -> ModalSweep:
    """Order the modes of consecutive points so that each keeps its shape (MAC, see the module)."""
    m = min(r.n_modes for r in results)
    first = results[0]
    S = [first.eigenvalues[:m]]
    P = [first.shapes[:m].astype(complex)]
    MAC = [np.ones(m)]
    for r in results[1:]:
        prev = P[-1].reshape(m, -1).T
        cur = r.shapes[:r.n_modes].astype(complex).reshape(r.n_modes, -1).T
        A = mac(prev, cur)  # (m, n_modes)
        # the MAC weighted by the frequencies' closeness: inside a multiple eigenvalue (a beam's two
        # bending planes) the shapes are any basis of its space, and near a coalescence the two
        # shapes grow alike; there the frequencies tell the modes apart
        wa, wb = np.abs(S[-1])[:, None], np.abs(r.eigenvalues)[None, :]
        with np.errstate(invalid="ignore", divide="ignore"):
            close = np.where(wa + wb > 0, 1.0 - np.abs(wa - wb) / (wa + wb), 1.0)
        rows, cols = linear_sum_assignment(-A * close)
        order = cols[np.argsort(rows)]
        S.append(r.eigenvalues[order])
        P.append(r.shapes[order].astype(complex))
        MAC.append(A[np.arange(m), order])
    return ModalSweep(name, np.asarray(parameter, float), np.array(S), np.array(P), np.array(MAC), list(results))


def _growing(res: ModalResult, rtol: float):
    """The first growing mode of a point (Re s > rtol |s|), or None."""
    s = res.eigenvalues
    grow = (~res.rigid) & (s.real > rtol * np.abs(s))
    idx = np.nonzero(grow)[0]
    return int(idx[np.argmax(s.real[idx])]) if idx.size else None


def load_sweep(model, load_factors, n_modes: int = 6, *, time: float = 0.0, refine: bool = True,
               rtol: float = 1e-6, growth_rtol: float = 1e-6, newton=None, rayleigh=(0.0, 0.0)) -> ModalSweep:
    """Modes at each load factor of ``load_factors`` (increasing), about the static state there
    (each solved from the previous one by Newton), tracked by MAC; the first growing mode is
    reported in ``instability`` with its load factor, narrowed by bisection to ``rtol`` relative
    (``refine``).  A mode grows where ``Re s > growth_rtol |s|``: at a coalescence the pair leaves
    the imaginary axis as the square root of the load's excess, so the bisection's tolerance on
    the load is about the square of this one."""
    from .integrators import Static
    from .solver import ConvergenceError

    factors = np.asarray(load_factors, float)
    if factors.ndim != 1 or factors.size < 1 or not np.all(np.isfinite(factors)):
        raise ValueError("load_factors must be a non-empty list of finite numbers")
    if np.any(np.diff(factors) <= 0):
        raise ValueError("load_factors must increase")
    settings = newton if isinstance(newton, NewtonSettings) else NewtonSettings(**(newton or {}))
    system = System(model.discretize())
    static = Static(time=float(time))
    state = system.initial_state()

    def at(st, f):
        new, res = static.solve_step(system, st, f, settings)
        if not res.converged:
            raise ConvergenceError(f"load sweep: the static state at load factor {f:g} did not converge: "
                                   f"{res.message}")
        return new, modes(system, new, n_modes, t=float(time), factor=f, rayleigh=rayleigh, about="static")

    results, states = [], []
    for f in factors:
        state, r = at(state, float(f))
        results.append(r)
        states.append(state)
    sweep = track(results, factors, "load_factor")
    bad = [k for k, r in enumerate(results) if _growing(r, growth_rtol) is not None]
    if bad:
        k = bad[0]
        lo_f = float(factors[k - 1]) if k > 0 else None
        hi_f, hi = float(factors[k]), results[k]
        if refine and lo_f is not None:
            lo_state = states[k - 1]
            while hi_f - lo_f > rtol * max(abs(hi_f), abs(lo_f)):
                mid = 0.5 * (lo_f + hi_f)
                st, r = at(lo_state, mid)
                if _growing(r, growth_rtol) is None:
                    lo_f, lo_state = mid, st
                else:
                    hi_f, hi = mid, r
        j = _growing(hi, growth_rtol)
        s = hi.eigenvalues[j]
        kind = "flutter" if abs(s.imag) > 1e-6 * abs(s) else "divergence"
        sweep.instability = {"kind": kind, "parameter": hi_f, "parameter_stable": lo_f, "mode": j,
                             "omega": float(abs(s.imag)), "growth_rate": float(s.real)}
    sweep.info = {"n_modes": int(n_modes), "time": float(time)}
    return sweep
