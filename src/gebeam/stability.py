"""Path-following: arc-length continuation through limit points, critical points, branch switching.

The load factor ``lambda`` becomes an unknown of the static equilibrium ``r(x, lambda) = f_int(x)
- lambda q(x) = 0`` (``q``: the model's loads at a unit factor, :meth:`System.load_vector`; for
follower loads it turns with the sections, and the tangent holds their load stiffness), closed by
a constraint on the step's length ``ds`` (Crisfield 1981, cylindrical; ``psi > 0`` adds the load
term, spherical):

    ||Dx||_W^2 + psi^2 Dlambda^2 (b0 . b0)_W = ds^2                                      (1)

``Dx`` is the step's increment from its converged start (translations divided by the model size
L, rotations in radians: ``W`` makes the norm dimensionless and units-free), ``b0`` the tangent
``K^-1 q`` at the start of the step.  Each Newton iteration solves the tangent, factorised once,
for two right-hand sides, ``a = -K^-1 r`` and ``b = K^-1 q``; the iterate ``dx = a + dlambda b``
must satisfy (1), a quadratic in ``dlambda`` whose root is the one that keeps ``Dx`` closest in
direction to the step's increment so far (Crisfield's angle criterion); where the quadratic has
no real root the closest point of the cylinder is taken (the constraint is then met at the next
iterations, or the step is cut).  The predictor goes along the tangent, ``Dx = dlambda b``,
``dlambda = +- ds / ||b||``, with the sign of the previous increment's projection on the new
tangent (Feng et al. 1996: the path does not double back, neither at limit points in load, where
``b`` turns through infinity and ``lambda`` starts to decrease, nor at snap-backs, where the
displacement turns), and, where that projection cannot decide (the two nearly orthogonal), the
sign of the previous load increment times the change of sign of ``det K`` (Bergan).  The arc
length grows or shrinks with the Newton iterations the last step took, ``ds *= sqrt(target /
iterations)`` within [1/2, 2] (Ramm 1981), and a failed step is retried with half of it.

Stability along the path: at every converged point the tangent is factorised; for conservative
loads (dead forces, no applied moments, no follower loads) the tangent at equilibrium is
symmetric and the number of its negative eigenvalues (negative pivots, Sylvester) counts the
unstable directions; otherwise the sign of ``det K`` is the indicator.  Where it changes between
two points, the critical point between them is located by bisection on the arc length from the
first, reported with its load factor, state and critical mode (the eigenvector of ``K`` nearest
zero, :func:`gebeam.eigen.eigen_pairs`), and classified: a limit point where the mode does work
on the loads (``phi . q != 0``), a bifurcation where it does none.  With ``branch_switch`` the
path leaves the first simple bifurcation along its mode: the predictor ``Dx = ds phi / ||phi||``
with ``Dlambda = 0``, corrected on the cylinder (1) around the bifurcation point, converges on
the secondary branch (the primary one crosses the cylinder in the direction of ``b``, orthogonal
to the mode's).

Instead of (1), ``constraint="riks"`` keeps every correction ``(dx, dlambda)`` of a step orthogonal
to its predictor ``(dx0, dlambda0)``, so the iterates stay in the plane normal to it through its
tip (Riks 1979), and ``constraint="ramm"`` orthogonal to the step's increment so far, the plane
turning with it (Ramm 1981, the updated normal plane):

    (Dx - dx0) . dx0 + psi^2 (b0 . b0)_W (Dlambda - dlambda0) dlambda0 = 0                  (1a)
    dx . Dx + psi^2 (b0 . b0)_W dlambda Dlambda = 0                                          (1b)

both linear in ``dlambda``: no root to choose, and no miss of the cylinder, but the step's end lies
further than ``ds`` from its start where the path curves.

Displacement control (``control="displacement"``) replaces (1) by ``Du_j = ds`` on one named DOF.

>>> import gebeam as gb
>>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1.0, EI2=1.0, GJ=1.0)
>>> model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=4, order=2, section=sec)],
...                  supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -1.0, 0))])
>>> res = gb.solve_path(model, max_load_factor=1.0, initial_increment=0.25)
>>> round(float(res.load_factor[-1]), 12), res.info["stop"]
(1.0, 'maximum load factor 1')
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import numpy as np

from .integrators import _increment_norm, _relative
from .linalg import Factorization, SystemMatrix
from .model import DOF_NAMES, Model
from .newton import TIMED, NewtonSettings, newton
from .results import Result
from .solver import ConvergenceError, Recorder, _add_timings, _finite, _settings
from .system import State, System

__all__ = ["PathSettings", "solve_path", "CriticalPoint", "PATH_FIELDS", "POINT_KINDS", "CONSTRAINTS"]

# per stored step of a path, besides the fields every result has (t is the load factor too)
PATH_FIELDS = ("load_factor", "arc_length", "n_negative", "det_sign", "point_kind")
POINT_KINDS = {0: "regular", 1: "limit", 2: "bifurcation", 3: "buckling"}
_KIND_CODE = {v: k for k, v in POINT_KINDS.items()}

#: the arc-length constraints: Crisfield's cylinder (psi = 0) or sphere (psi > 0), eq. (1); Riks'
#: plane normal to the predictor, eq. (1a); Ramm's plane normal to the step's increment so far, eq. (1b)
CONSTRAINTS = ("crisfield", "riks", "ramm")
BIFURCATION_TOL = 1e-4  # |phi . q| / (|phi| |q|) below this: the mode does no work on the loads
BISECTION_TOL = 1e-7  # bisection ends when the bracket is this fraction of the step's arc length
MAX_BISECTIONS = 40


@dataclass
class PathSettings:
    """Controls of :func:`solve_path`.

    ``initial_increment``: the load-factor increment of the first step, which sets the arc
    length ``ds0 = initial_increment * ||b||`` (or give ``arc_length`` directly, in the scaled
    norm of eq. 1); the arc length then adapts to ``target_iterations`` Newton iterations a step,
    between ``min_arc_length`` and ``max_arc_length`` (defaults ``ds0 / 2**max_cuts`` and ``10
    ds0``).  The path stops at ``max_steps`` steps, at ``|lambda| >= max_load_factor`` (the last
    step lands on it), at a path length ``max_path_length`` or when the DOF ``stop_dof =
    (node set, dof)`` reaches ``stop_value``, whichever comes first.  ``control``: "arc-length"
    or "displacement" (``control_dof = (node set, dof)`` moves by ``ds`` a step, in the model's
    units, sign included).  ``constraint``: "crisfield" (eq. 1: ``psi`` 0 cylindrical, > 0
    spherical), "riks" (the plane normal to the predictor through its tip, eq. 1a) or "ramm" (the
    plane normal to the step's increment so far, eq. 1b; ``psi`` weights the load's component of
    the planes' normal).  ``critical_points``: detect and locate them (off: no inertia is
    counted, ``n_negative`` is -1, and the next predictor comes from the last Newton iteration's
    factorisation, no new one); ``branch_switch``: leave the first simple bifurcation along its
    mode (``branch_direction`` +1 or -1), its first step ``branch_step`` long (the scaled norm of
    eq. 1: a rotation of 0.05 rad or a displacement of 5% of the model's size; the primary path's
    arc length, set by its own stiffness, may be far shorter), the arc length then adapting up to
    ``max(max_arc_length, 10 branch_step)``.  ``time``: where the loads' amplitudes are evaluated.
    """

    initial_increment: float = 0.1
    arc_length: float | None = None
    min_arc_length: float | None = None
    max_arc_length: float | None = None
    target_iterations: int = 5
    max_steps: int = 100
    max_load_factor: float = math.inf
    max_path_length: float = math.inf
    stop_dof: tuple | None = None
    stop_value: float | None = None
    control: str = "arc-length"
    control_dof: tuple | None = None
    constraint: str = "crisfield"
    psi: float = 0.0
    max_cuts: int = 10
    critical_points: bool = True
    branch_switch: bool = False
    branch_direction: int = 1
    branch_step: float = 0.05
    time: float = 0.0

    def __post_init__(self):
        if self.control not in ("arc-length", "displacement"):
            raise ValueError(f"path control must be 'arc-length' or 'displacement', not {self.control!r}")
        if self.constraint not in CONSTRAINTS:
            raise ValueError(f"path constraint must be one of {', '.join(map(repr, CONSTRAINTS))}, "
                             f"not {self.constraint!r}")
        if self.control == "displacement" and self.control_dof is None:
            raise ValueError("displacement control needs control_dof = (node set, dof)")
        for k in ("initial_increment",):
            v = getattr(self, k)
            if not (np.isfinite(v) and v != 0):
                raise ValueError(f"path {k} must be finite and nonzero, got {v}")
        for k in ("arc_length", "min_arc_length", "max_arc_length", "branch_step"):
            v = getattr(self, k)
            if v is not None and not (np.isfinite(v) and v > 0):
                raise ValueError(f"path {k} must be finite and > 0, got {v}")
        if not (self.max_load_factor > 0):
            raise ValueError(f"path max_load_factor must be > 0, got {self.max_load_factor}")
        if not (self.max_path_length > 0):
            raise ValueError(f"path max_path_length must be > 0, got {self.max_path_length}")
        for k in ("target_iterations", "max_steps"):
            v = getattr(self, k)
            if int(v) != v or v < 1:
                raise ValueError(f"path {k} must be an integer >= 1, got {v}")
        if int(self.max_cuts) != self.max_cuts or not 0 <= self.max_cuts <= 50:
            raise ValueError(f"path max_cuts must be an integer from 0 to 50, got {self.max_cuts}")
        if not (np.isfinite(self.psi) and self.psi >= 0):
            raise ValueError(f"path psi must be >= 0, got {self.psi}")
        if self.branch_direction not in (1, -1):
            raise ValueError(f"path branch_direction must be 1 or -1, got {self.branch_direction}")
        if (self.stop_dof is None) != (self.stop_value is None):
            raise ValueError("path stop_dof and stop_value go together")
        for k in ("stop_dof", "control_dof"):
            v = getattr(self, k)
            if v is not None:
                if len(v) != 2 or v[1] not in DOF_NAMES[:3]:
                    raise ValueError(f"path {k} must be (node set, dof) with dof ux, uy or uz, got {v!r}")
                setattr(self, k, (str(v[0]), str(v[1])))


@dataclass
class CriticalPoint:
    """A critical point of the path: ``kind`` "limit" or "bifurcation" ("buckling" for a mode of
    linearised buckling), its load factor, arc length and stored step, the state there, the
    critical ``mode`` (n, 6) in node order (scaled to a unit largest entry), the eigenvalue of the
    tangent nearest zero found there (``eigenvalue``), ``work`` = ``|phi . q| / (|phi| |q|)`` and the
    change of the number of negative eigenvalues across it (``multiplicity``; 1 where only the
    determinant's sign is known)."""

    kind: str
    load_factor: float
    arc_length: float
    step: int
    state: State
    mode: np.ndarray
    eigenvalue: float = 0.0
    work: float = 0.0
    multiplicity: int = 1

    def as_dict(self) -> dict:
        return {"kind": self.kind, "load_factor": self.load_factor, "arc_length": self.arc_length,
                "step": self.step, "x": self.state.x.copy(), "q": self.state.q.copy(), "mode": self.mode,
                "eigenvalue": self.eigenvalue, "work": self.work, "multiplicity": self.multiplicity}


# ----------------------------------------------------------------------------------- helpers
def symmetric_part(A: SystemMatrix) -> SystemMatrix:
    """``(A + A^T) / 2`` in the same block band storage: block (I, J) of the band is averaged
    with the transpose of block (J, I), the condensed couplings ``Kbi`` with ``Kib^T``."""
    s = A.system
    bw = s.block_bandwidth
    B = A.blocks
    n = B.shape[0]
    S = np.zeros_like(B)
    for d in range(-bw, bw + 1):  # 2 bw + 1 vectorised passes over the diagonals of blocks
        lo, hi = max(0, -d), min(n, n - d)
        if hi <= lo:
            continue
        rows = np.arange(lo, hi)
        S[rows, bw + d] = 0.5 * (B[rows, bw + d] + np.swapaxes(B[rows + d, bw - d], -1, -2))
    couplings = []
    for Kbi, Kib in A.couplings:
        if Kbi.size:
            sym = 0.5 * (Kbi + np.swapaxes(Kib, -1, -2))
            couplings.append((sym, np.ascontiguousarray(np.swapaxes(sym, -1, -2))))
        else:
            couplings.append((Kbi, Kib))
    return SystemMatrix(s, S, couplings)


def metric(system: System) -> SystemMatrix:
    """The path's metric ``W^2`` as a matrix: ``1/L^2`` on free translations, 1 on free
    rotations (the norm of eq. 1), zero on fixed DOFs."""
    n, bw = system.n_nodes, system.block_bandwidth
    blocks = np.zeros((n, 2 * bw + 1, 6, 6))
    w2 = np.array([1.0 / system.disc.length**2] * 3 + [1.0] * 3)
    diag = (w2[None, :] * ~system.fixed_by_node)[system.perm.argsort()]  # rows in the system's order
    blocks[:, bw, np.arange(6), np.arange(6)] = diag
    couplings = [(np.zeros_like(Kbi), np.zeros_like(Kib)) for Kbi, Kib in system.couplings]
    return SystemMatrix(system, blocks, couplings)


def _conservative(system: System) -> bool:
    """Dead forces only (no follower loads, no applied moments): the tangent at equilibrium is
    symmetric and its negative eigenvalues count the unstable directions."""
    return all(not follower and not np.any(F[:, 3:]) for _, follower, _, F in system.loads)


class _Path:
    """The path-following machinery over one :class:`System`."""

    def __init__(self, system: System, settings: PathSettings, newton_settings: NewtonSettings, info):
        self.system, self.s, self.ns, self.info = system, settings, newton_settings, info
        self.t = float(settings.time)
        n = system.n_nodes
        L = system.disc.length
        self.w2 = np.broadcast_to(np.array([1.0 / L**2] * 3 + [1.0] * 3), (n, 6))
        self.conservative = _conservative(system)
        self.psi2 = 0.0  # psi^2 (b0 . b0)_W of eq. (1), set once the first tangent is known
        self.norm = _increment_norm(system)
        self.control = None
        self._last = None  # (factorisation, b) of the last Newton iteration of correct()
        if settings.control == "displacement":
            node, dof = settings.control_dof
            nodes = system.disc.nodes(node)
            if nodes.size != 1:
                raise ValueError(f"control_dof {node!r} must be a single node, it holds {nodes.size}")
            self.control = (int(nodes[0]), DOF_NAMES.index(dof))

    def dot(self, a, b):
        return float(np.sum(self.w2 * a * b))

    def drive(self, state: State, lam: float):
        """``-dr/dlambda`` on the free DOFs and the prescribed DOFs' rates: the loads at a unit
        factor (follower ones as they point at ``state``) plus, where prescribed motions scale
        with the factor, the load their rates put on the free DOFs (:meth:`System.prescribed_load`).
        Returns (q (n, 6), rates (n, 6))."""
        system = self.system
        q = system.load_vector(state, self.t)
        if not system.prescribed:
            return q, None
        rates = system.prescribed_rates(self.t)
        return q + system.prescribed_load(state, self.t, lam), rates

    def tangent_of(self, lu, q, rates):
        """``b = dx/dlambda``: ``K^-1 q`` on the free DOFs, the rates on the prescribed ones."""
        b = lu.solve(q.reshape(-1)).reshape(q.shape)
        if rates is not None:
            b = b + rates
        return b

    # ---------------------------------------------------------------- the tangent at a point
    def tangent(self, state: State, lam: float):
        """Factorise the tangent at a converged point: (b = K^-1 q, det sign, negative count)."""
        system = self.system
        K = system.stiffness(state, self.t, lam)
        lu = K.factor()
        b = self.tangent_of(lu, *self.drive(state, lam))
        n_neg = -1
        if self.conservative and self.s.critical_points:
            ls = lu if lu.n_negative is not None else symmetric_part(K).factor()
            n_neg = ls.n_negative if ls.n_negative is not None else -1
        return b, lu.det_sign, n_neg, K

    def tangent_after(self, state: State, lam: float, res):
        """The same at a point :meth:`correct` has just converged to, from its last Newton
        iteration's factorisation and tangent ``b`` instead of a new assembly and factorisation:
        those of the iterate before the last update, within Newton's tolerance of the point -- for
        the next predictor and the determinant's sign alike.  Where the inertia is wanted
        (conservative loads, critical points on) it needs the symmetric tangent at the point
        itself (Sylvester), and a solve that took no iteration has no factorisation: then
        :meth:`tangent`.  Returns (b, det sign, negative count)."""
        if self._last is None or res.iterations == 0 or (self.conservative and self.s.critical_points):
            return self.tangent(state, lam)[:3]
        lu, b = self._last
        return b, lu.det_sign, -1

    # ---------------------------------------------------------------- one constrained solve
    def correct(self, st0: State, lam0: float, dx0, dlam0, ds, psi2, fixed_lam=False):
        """Newton on ``r(x, lambda) = 0`` with the constraint, from the predictor (dx0, dlam0)
        about the converged point (st0, lam0); returns (state, lambda, Dx, res)."""
        system = self.system
        st = st0.copy()
        system.update(st, dx0)
        box = {"lam": lam0 + dlam0, "D": dx0.copy(), "dlam": 0.0}
        self._last = None

        def evaluate(want_K=True):
            system.begin(want_K)
            _, ru, rr = system.internal(st, want_K)
            fu, fr = system.external(st, self.t, box["lam"], want_K)
            system.finish()
            return (system.r, None, *_relative(system, ru + fu, rr + fr))

        def solve(K, r):
            # the factorisation unchecked: the solve of its two columns is (a backward error, two
            # band products, per check)
            lu = Factorization(SystemMatrix(system, system.K, system.couplings), check=False)
            r_node = system.residual_by_node().copy()  # before drive() reassembles
            q, rates = self.drive(st, box["lam"])
            X = lu.solve(np.column_stack([-r_node.reshape(-1), q.reshape(-1)]))
            a, b = X[:, 0].reshape(q.shape), X[:, 1].reshape(q.shape)
            if rates is not None:
                b = b + rates
            D, Dl = box["D"], box["lam"] - lam0
            if fixed_lam:
                dlam = 0.0
            elif self.control is not None:  # Du_j + a_j + dlam b_j = ds
                node, k = self.control
                if b[node, k] == 0.0:
                    raise np.linalg.LinAlgError("the controlled DOF does not respond to the load")
                dlam = (ds - D[node, k] - a[node, k]) / b[node, k]
            elif self.s.constraint != "crisfield":
                # a plane: Riks' normal to the predictor t = (dx0, dlam0) through its tip, (D + a +
                # dlam b - dx0) . dx0 + psi2 (Dl + dlam - dlam0) dlam0 = 0 (1a); Ramm's normal to
                # the increment so far, the correction orthogonal to it, (a + dlam b) . D + psi2
                # dlam Dl = 0 (1b) -- both linear in dlam
                if self.s.constraint == "riks":
                    n, nl = dx0, dlam0
                    g = self.dot(D + a - dx0, n) + psi2 * (Dl - dlam0) * nl
                else:
                    n, nl = D, Dl
                    g = self.dot(a, n)
                den = self.dot(b, n) + psi2 * nl
                if den == 0.0 or not math.isfinite(g / den):
                    raise np.linalg.LinAlgError("the load's tangent lies in the constraint's plane")
                dlam = -g / den
            else:
                c = D + a
                a1 = self.dot(b, b) + psi2
                a2 = 2.0 * (self.dot(c, b) + psi2 * Dl)
                a3 = self.dot(c, c) + psi2 * Dl * Dl - ds * ds
                disc = a2 * a2 - 4.0 * a1 * a3
                if disc < 0.0:  # the cylinder is missed: its closest point
                    dlam = -a2 / (2.0 * a1)
                else:
                    sq = math.sqrt(disc)
                    roots = ((-a2 + sq) / (2.0 * a1), (-a2 - sq) / (2.0 * a1))
                    # Crisfield: the root whose increment makes the smaller angle with the step's
                    # increment so far (the predictor at the first iteration)
                    cos = [self.dot(c + r_ * b, D) + psi2 * Dl * (Dl + r_) for r_ in roots]
                    dlam = roots[int(np.argmax(cos))]
            box["dlam"] = dlam
            box["last"] = (lu, b)
            return a + dlam * b

        def update(dx):
            system.update(st, dx)
            box["D"] += dx
            box["lam"] += box["dlam"]

        res = newton(evaluate, solve, update, self.norm, self.ns)
        self._last = box.get("last")
        st.t = box["lam"]
        return st, box["lam"], box["D"], res

    def predictor(self, b, ds, sign):
        """Tangent predictor of arc length ``ds`` along ``sign * b``: (dx0, dlam0)."""
        if self.control is not None:
            node, k = self.control
            if b[node, k] == 0.0:
                raise np.linalg.LinAlgError("the controlled DOF does not respond to the load")
            dlam = ds / b[node, k]
        else:
            dlam = sign * ds / math.sqrt(self.dot(b, b) + self.psi2)
        return dlam * b, dlam


def _sign(path: _Path, b, D_prev, dl_prev, det_prev, det_now, psi2):
    """The predictor's direction: the sign of the previous increment's projection on the new
    tangent (Feng et al. 1996); where the two are nearly orthogonal, the previous load increment's
    sign, reversed if det K changed sign (Bergan)."""
    if D_prev is None:
        return 1.0
    proj = path.dot(D_prev, b) + psi2 * dl_prev
    scale = math.sqrt(path.dot(D_prev, D_prev) * path.dot(b, b)) or 1.0
    if abs(proj) > 1e-6 * scale:
        return 1.0 if proj > 0 else -1.0
    return (1.0 if dl_prev >= 0 else -1.0) * (1.0 if det_now == det_prev else -1.0)


def _critical_mode(path: _Path, K: SystemMatrix, q):
    """The tangent's eigenpair nearest zero in the path's metric: (eigenvalue, mode (n, 6))."""
    from .eigen import eigen_pairs

    lam, vec = eigen_pairs(K, metric(path.system), 1, sigma=0.0)
    mode = np.real(vec[:, 0]).reshape(-1, 6)
    mode[path.system.fixed_by_node] = 0.0
    return float(np.real(lam[0])), mode


def solve_path(model: Model, settings: PathSettings | None = None, newton=None, observer=None,
               sections: bool = True, keep_history: bool = True, **kwargs) -> Result:
    """Follow the equilibrium path of ``model`` under its loads times a load factor that the
    arc-length constraint controls (see the module's docstring and :class:`PathSettings`, whose
    fields may also be given as keywords).

    Returns a :class:`~gebeam.results.Result` with the path's points as stored steps (``t`` is
    the load factor) and, per point, ``load_factor``, ``arc_length`` (path length so far),
    ``n_negative`` (negative eigenvalues of the tangent, -1 where the loads are not
    conservative or ``critical_points`` is off), ``det_sign`` and ``point_kind`` (0 regular, 1
    limit, 2 bifurcation: located critical points are stored on the path); ``info["critical_points"]`` lists them as
    :class:`CriticalPoint`.  Raises :class:`~gebeam.solver.ConvergenceError` (with the path so
    far) if a step fails even at the smallest arc length."""
    s = settings or PathSettings(**kwargs)
    if settings is not None and kwargs:
        raise TypeError("give either settings or keywords, not both")
    ns = _settings(newton)
    system = System(model.discretize())
    info = {"analysis": "path", "control": s.control, "step_cuts": 0, "timings": dict.fromkeys(TIMED, 0.0),
            "critical_points": [], "newton_history": []}
    path = _Path(system, s, ns, info)
    if s.stop_dof is not None:
        stop_nodes = system.disc.nodes(s.stop_dof[0])
        if stop_nodes.size != 1:
            raise ValueError(f"stop_dof {s.stop_dof[0]!r} must be a single node, it holds {stop_nodes.size}")
        stop_k = DOF_NAMES.index(s.stop_dof[1])
    n_store = s.max_steps + 1 + (s.max_steps if s.critical_points else 0)
    rec = Recorder(system, n_store, s.max_steps + 1, sections, observer=observer, keep_history=keep_history)
    for name, dtype in zip(PATH_FIELDS, (float, float, np.int64, np.int64, np.int64)):
        rec.data[name] = np.zeros(rec.data["t"].shape[0], dtype=dtype)
    rec.run_info = {"analysis": "path", "control": s.control,
                    "path_settings": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(s).items()},
                    "newton": {"rtol": ns.rtol, "xtol": ns.xtol, "max_iter": ns.max_iter}}
    rec.critical = []  # the results writer stores these (gebeam.io.hdf5)
    wall = _time.perf_counter()
    w_ext = 0.0
    state = system.initial_state()
    state.t = 0.0
    lam, arc = 0.0, 0.0
    b, det, n_neg, K = path.tangent(state, lam)
    q, rates = path.drive(state, lam)
    if not np.any(q) and (rates is None or not np.any(rates)):
        raise ValueError("path-following needs loads or prescribed motions: every one is zero at time "
                         f"{path.t:g} (analysis.path.time sets where the amplitudes are evaluated)")

    def store(st, lam_, arc_, det_, neg_, kind=0):
        k = rec.slot(rec.k)
        for name, v in zip(PATH_FIELDS, (lam_, arc_, neg_, det_, kind)):
            rec.data[name][k] = v
        st = st.copy()
        st.t = lam_
        rec.store(st, w_ext, 0.0)

    store(state, lam, arc, det, n_neg)
    bb = path.dot(b, b)
    if s.arc_length is not None:
        ds = float(s.arc_length)
    elif s.control == "displacement":
        ds = float(s.initial_increment)
    else:
        ds = abs(float(s.initial_increment)) * math.sqrt(bb) * math.sqrt(1.0 + s.psi**2)
    if not (np.isfinite(ds) and ds > 0):
        if s.control == "displacement" and ds < 0:
            pass  # a negative control increment moves the DOF the other way
        else:
            raise ValueError("the initial arc length is not positive and finite: the loads do not move the model")
    ds0 = ds
    ds_min = s.min_arc_length or abs(ds) / 2.0**s.max_cuts
    ds_max = s.max_arc_length or 10.0 * abs(ds)
    first_sign = 1.0 if s.initial_increment > 0 else -1.0
    D_prev, dl_prev, det_prev = None, 0.0, det
    switched, land, u_prev = False, False, 0.0
    psi2 = path.psi2 = s.psi**2 * bb
    stop = f"maximum number of steps {s.max_steps}"
    w_ext = 0.0
    for step in range(1, s.max_steps + 1):
        sign = first_sign if D_prev is None else _sign(path, b, D_prev, dl_prev, det_prev, det, psi2)
        cuts = 0
        while True:
            dx0, dl0 = path.predictor(b, ds, sign)
            if land:  # the last step: Newton at the maximum load factor itself
                dl0 = math.copysign(s.max_load_factor, lam) - lam if lam else s.max_load_factor * sign
                dx0 = dl0 * b
            new, lam_new, D, res = path.correct(state, lam, dx0, dl0, ds, psi2, fixed_lam=land)
            _add_timings(info, res)
            ok = res.converged and _finite(new)
            # a step that lands on the load factor's other side of the cylinder is no failure;
            # one that runs away (the increment far from ds) is
            if ok and s.control != "displacement" and not land:
                length = math.sqrt(path.dot(D, D) + psi2 * (lam_new - lam) ** 2)
                ok = length <= 1.5 * ds
            if ok and not land and abs(lam_new) > s.max_load_factor and abs(lam) < s.max_load_factor:
                land = True  # the step went past the maximum load factor: solve it at that factor
                continue
            if ok:
                break
            if cuts >= s.max_cuts or abs(ds) / 2 < ds_min:
                info["wall_time"] = _time.perf_counter() - wall
                info["stop"] = "failed"
                rr = res.residuals[-1] if res.residuals else float("nan")
                raise ConvergenceError(
                    f"path step {step} from load factor {lam:g} failed even with the arc length {ds:.3g} "
                    f"({cuts} cuts): {res.message or 'the step ran away from the arc'}, Newton iterations "
                    f"{res.iterations}, relative residual {rr:.3e}",
                    _finish(rec, info, state, path), time=lam, step=step, iteration=res.iterations,
                    residual=res.residuals[-1] if res.residuals else None)
            ds, cuts, land = ds / 2.0, cuts + 1, False
        info["step_cuts"] += cuts
        info["newton_history"].append(res.residuals)
        b_new, det_new, neg_new = path.tangent_after(new, lam_new, res)
        step_len = math.sqrt(path.dot(D, D) + psi2 * (lam_new - lam) ** 2)
        f0 = system.external_forces(state, path.t, lam).copy()
        f1 = system.external_forces(new, path.t, lam_new).copy()
        f1_x = new.x
        w_ext += float(np.sum(0.5 * (f0[:, :3] + f1[:, :3]) * (new.x - state.x)))
        # critical points between the two points
        changed = (neg_new != n_neg) if (neg_new >= 0 and n_neg >= 0) else (det_new != det)
        if s.critical_points and changed:
            cp = _locate(path, state, lam, b, ds, sign, psi2, arc, n_neg, det, neg_new, det_new, rec, land)
            info["critical_points"].append(cp)
            if s.branch_switch and not switched and cp.kind == "bifurcation" and cp.multiplicity == 1:
                switched = True
                ds = s.branch_step
                ds_max = max(ds_max, 10.0 * ds)
                new, lam_new, D, b_new, det_new, neg_new = _switch(path, cp, ds, s)
                fc = system.external_forces(cp.state, path.t, cp.load_factor).copy()
                fn = system.external_forces(new, path.t, lam_new).copy()
                w_ext += (-float(np.sum(0.5 * (f0[:, :3] + f1[:, :3]) * (f1_x - state.x)))  # not to new
                          + float(np.sum(0.5 * (f0[:, :3] + fc[:, :3]) * (cp.state.x - state.x)))  # to cp
                          + float(np.sum(0.5 * (fc[:, :3] + fn[:, :3]) * (new.x - cp.state.x))))  # on
                step_len = ds
                arc_new = cp.arc_length + step_len
                info["branch_switch"] = {"at_load_factor": cp.load_factor, "step": step}
                rec.step_stats(lam_new, res, cuts=cuts)
                store(new, lam_new, arc_new, det_new, neg_new)
                state, lam, arc, b, det, n_neg = new, lam_new, arc_new, b_new, det_new, neg_new
                D_prev, dl_prev, det_prev, land = D, lam_new - cp.load_factor, det_new, False
                continue
        arc += step_len
        rec.step_stats(lam_new, res, cuts=cuts)
        store(new, lam_new, arc, det_new, neg_new)
        D_prev, dl_prev, det_prev = D, lam_new - lam, det
        state, lam, b, det, n_neg = new, lam_new, b_new, det_new, neg_new
        # adapt the arc length (Ramm): fewer iterations than the target lengthen it
        its = max(res.iterations, 1)
        if s.control == "displacement":  # the user's increment, back to it after cuts
            ds = math.copysign(min(abs(ds) * 2.0, abs(ds0)), ds0)
        else:
            ds = min(max(ds * min(max(math.sqrt(s.target_iterations / its), 0.5), 2.0), ds_min), ds_max)
        if abs(lam) >= s.max_load_factor * (1 - 1e-12):
            stop = f"maximum load factor {s.max_load_factor:g}"
            break
        if arc >= s.max_path_length:
            stop = f"path length {s.max_path_length:g}"
            break
        if s.stop_dof is not None:
            u = state.x[stop_nodes[0], stop_k] - system.disc.X[stop_nodes[0], stop_k]
            if (u - s.stop_value) * (u_prev - s.stop_value) <= 0 and u != u_prev:
                stop = f"{s.stop_dof[1]} of {s.stop_dof[0]} reached {s.stop_value:g}"
                break
            u_prev = u
        # land on the maximum load factor: where the next predictor would pass it, the next step
        # is solved at that load factor (Newton in the displacements alone)
        land = False
        if np.isfinite(s.max_load_factor):
            dl_next = path.predictor(b, ds, _sign(path, b, D_prev, dl_prev, det_prev, det, psi2))[1]
            land = abs(lam + dl_next) > s.max_load_factor and abs(lam) < s.max_load_factor
    info["stop"] = stop
    info["wall_time"] = _time.perf_counter() - wall
    return _finish(rec, info, state, path)


def _finish(rec, info, state, path):
    res = rec.result(info, state)
    res.info["critical_points"] = list(info["critical_points"])
    final = state.copy()
    final.t = 0.0
    res.final_state = final
    return res


def _locate(path: _Path, st0, lam0, b0, ds, sign, psi2, arc0, neg0, det0, neg1, det1, rec, land):
    """Bisection on the arc length between a point and the next one where the stability
    indicator changed: the critical point, its mode, its kind; stored on the path."""
    def indicator(st, lam):
        _, det, neg, K = path.tangent(st, lam)
        return (neg, det, K)

    lo, hi = 0.0, ds
    best = None
    for _ in range(MAX_BISECTIONS):
        if hi - lo <= BISECTION_TOL * ds:
            break
        mid = 0.5 * (lo + hi)
        dx0, dl0 = path.predictor(b0, mid, sign)
        st, lam, D, res = path.correct(st0, lam0, dx0, dl0, mid, psi2)
        if not res.converged:
            break
        neg, det, K = indicator(st, lam)
        same = (neg == neg0) if (neg >= 0 and neg0 >= 0) else (det == det0)
        if same:
            lo = mid
            best = (st, lam, mid, K, neg, det)
        else:
            hi = mid
    if best is None:  # the indicator changed right at the start: the start is the critical point
        _, det, neg, K = path.tangent(st0, lam0)
        best = (st0, lam0, 0.0, K, neg, det)
    st, lam, s_c, K, neg, det = best
    mu, mode = _critical_mode(path, K, None)
    q = path.system.load_vector(st, path.t)
    work = abs(float(np.sum(mode * q))) / max(float(np.linalg.norm(mode) * np.linalg.norm(q)), 1e-300)
    kind = "bifurcation" if work < BIFURCATION_TOL else "limit"
    mult = abs(neg1 - neg0) if (neg1 >= 0 and neg0 >= 0) else 1
    cp = CriticalPoint(kind, float(lam), float(arc0 + s_c), rec.k, st.copy(), mode, mu, work, int(max(mult, 1)))
    k = rec.slot(rec.k)
    for name, v in zip(PATH_FIELDS, (lam, arc0 + s_c, neg, det, _KIND_CODE[kind])):
        rec.data[name][k] = v
    stc = st.copy()
    stc.t = lam
    rec.store(stc, 0.0, 0.0)
    rec.critical.append(cp)
    return cp


def _switch(path: _Path, cp: CriticalPoint, ds, s: PathSettings):
    """Leave the bifurcation ``cp`` along its mode onto the secondary branch: the predictor
    ``Dx = ds phi / ||phi||``, ``Dlambda = 0``, corrected on the cylinder around ``cp``."""
    phi = cp.mode * s.branch_direction
    n = math.sqrt(path.dot(phi, phi))
    dx0 = ds * phi / n
    new, lam, D, res = path.correct(cp.state, cp.load_factor, dx0, 0.0, ds, 0.0)
    if not res.converged:
        raise ConvergenceError(f"branch switching at load factor {cp.load_factor:g} failed: {res.message}")
    b, det, neg, _ = path.tangent(new, lam)
    return new, lam, D, b, det, neg
