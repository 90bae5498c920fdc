"""A small, generic Newton-Raphson solver with the configuration update injected.

Newton never sees rotations: ``update(dx)`` applies an increment (multiplicatively on SO(3) for the
rotational part) and the caller's ``evaluate()`` reassembles.  It never prints and never raises for
non-convergence: the :class:`NewtonResult` says what happened, and the caller decides.

>>> import numpy as np
>>> x = np.array([2.0])
>>> def evaluate(want_K=True):
...     r = x**2 - 2.0
...     return r, np.array([[2.0 * x[0]]]), float(abs(r[0])) / 2.0
>>> def solve(K, r):
...     return -r / K[0, 0]
>>> def update(dx):
...     x[:] += dx
>>> res = newton(evaluate, solve, update, lambda dx: float(abs(dx[0])), NewtonSettings())
>>> res.converged, round(float(x[0]), 9)
(True, 1.414213562)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from time import perf_counter

import numpy as np

from .compiled import kernels_step

__all__ = ["NewtonSettings", "NewtonResult", "newton", "TIMED"]


@dataclass
class NewtonSettings:
    """Convergence controls.

    Converged when ``|r| <= rtol * scale`` (scale: the magnitude of the forces in balance, so the
    test is independent of units and of how stiff the beam is), or when the last increment is below
    ``xtol`` (relative to the model size for displacements, in radians for rotations) while the
    residual has dropped below ``sqrt(rtol)`` of its scale or to its round-off floor (which, when
    EA is huge compared with the loads, lies above ``rtol * scale``: there the increment, which
    measures the error of the solution, decides).  ``max_iter`` iterations at most.
    """

    rtol: float = 1e-9
    xtol: float = 1e-11
    max_iter: int = 25

    def __post_init__(self):
        for k in ("rtol", "xtol"):
            v = getattr(self, k)
            if not (np.isfinite(v) and 0.0 < v < 1.0):
                raise ValueError(f"newton {k} must lie in (0, 1), got {v}")
        if int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise ValueError("newton max_iter must be an integer >= 1")


TIMED = ("assembly", "residual", "solve", "update")


@dataclass
class NewtonResult:
    converged: bool
    iterations: int
    residuals: list = field(default_factory=list)  # relative residual norm per evaluation
    increments: list = field(default_factory=list)  # relative increment norm per iteration
    message: str = ""
    # seconds spent in evaluate() with the tangent ("assembly") and without it ("residual"), in
    # solve() and in update(): where the time of a solve goes (summed over steps in the results'
    # info["timings"])
    timings: dict = field(default_factory=lambda: dict.fromkeys(TIMED, 0.0))

    def absorb(self, other: NewtonResult):
        """Add the counts and times of another solve of the same problem (a retry from another
        start) to these; its outcome becomes this one's."""
        self.iterations += other.iterations
        self.residuals += other.residuals
        self.increments += other.increments
        self.converged, self.message = other.converged, other.message
        for k, v in other.timings.items():
            self.timings[k] += v


def newton(evaluate, solve, update, increment_norm, settings: NewtonSettings, converges_at: int = 0) -> NewtonResult:
    """Solve ``r(x) = 0``.

    evaluate(want_K) -> (r, K, rel) or (r, K, rel, rel_noise) at the current state: rel is the
    residual norm relative to the scale of the forces in balance, rel_noise relative to its
    round-off floor; the tangent K is needed only if ``want_K``;
    solve(K, r) -> dx with K dx = -r;
    update(dx) applies dx to the state; increment_norm(dx) -> relative size of dx.

    The tangent is not asked for where the next evaluation is predicted to converge (see
    :func:`_converges_next`): that residual is evaluated alone, and the tangent is assembled
    only if the prediction fails.  This saves the assembly of a tangent that is never used at the
    end of every converged solve.  ``converges_at`` (> 0): the evaluation at which like solves
    converged (the integrators pass it where the last two steps converged at the same one): it is
    predicted to converge there too.  A prediction decides only whether a tangent is
    assembled, never the iterates: the residual is the same with or without it.
    """
    res = NewtonResult(False, 0)
    times = res.timings
    rel = np.inf
    want_K = True
    for it in range(settings.max_iter + 1):
        t0 = perf_counter()
        r, K, rel, *noise = evaluate(want_K)
        times["assembly" if want_K else "residual"] += perf_counter() - t0
        rel_noise = noise[0] if noise else np.inf
        if not math.isfinite(rel):
            res.message = "residual is not finite"
            return res
        res.residuals.append(rel)
        if kernels_step.newton_converged(float(rel), float(rel_noise), len(res.increments),
                                         res.increments[-1] if res.increments else 0.0, settings.rtol,
                                         settings.xtol):
            res.converged = True
            res.iterations = it
            return res
        if it == settings.max_iter:
            break
        if not want_K:  # convergence was predicted and missed: the same state, with its tangent
            t0 = perf_counter()
            r, K, *_ = evaluate(True)
            times["assembly"] += perf_counter() - t0
        t0 = perf_counter()
        try:
            dx = solve(K, r)
        except np.linalg.LinAlgError as exc:
            res.message = str(exc)
            res.iterations = it
            return res
        times["solve"] += perf_counter() - t0
        inc = float(increment_norm(dx))
        if not math.isfinite(inc):
            res.message = "increment is not finite"
            res.iterations = it
            return res
        res.increments.append(inc)
        t0 = perf_counter()
        update(dx)
        times["update"] += perf_counter() - t0
        want_K = not (it + 1 == converges_at or _converges_next(res.residuals, rel_noise, inc, settings))
    res.iterations = settings.max_iter
    res.message = f"no convergence in {settings.max_iter} iterations (relative residual {rel:.3e})"
    return res


def _converges_next(residuals, rel_noise, increment, settings: NewtonSettings) -> bool:
    """Whether the next evaluation will pass the convergence test: either the increment test (the
    correction just applied is below ``xtol`` and the residual already below ``sqrt(rtol)`` or its
    round-off floor), or a residual below a hundredth of ``rtol`` on the bound ``r_k (r_k /
    r_k-1)`` -- quadratic convergence reduces it by more than the last factor; the quadratic
    estimate itself, ``r_k (r_k / r_k-1)^2``, is too hopeful from a start far from the root (P3,
    measured: 0.75, 1.3e-4, then 1.3e-9 where it predicts 4e-12).  The decisions are compiled
    (:func:`gebeam.kernels_step.newton_converges_next`, with :func:`~gebeam.kernels_step.newton_converged`
    the test itself), so that the compiled step loop makes the same ones."""
    return kernels_step.newton_converges_next(float(residuals[-1]), float(residuals[-2]) if len(residuals) > 1 else 0.0,
                                              len(residuals), float(rel_noise), float(increment), settings.rtol,
                                              settings.xtol)
