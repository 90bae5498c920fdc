"""Linearised buckling: critical load factors and modes from the stiffness and its change with load.

About a base state ``x0`` in equilibrium under a preload (the reference state if there is none),
the tangent along the prebuckling path is expanded to first order in the extra load factor:

    K(lambda) ~ K_0 + lambda K_1,      (K_0 + lambda K_1) phi = 0                        (1)

``K_0`` is the tangent at the base state (material, geometric and the preload's load stiffness,
:meth:`System.stiffness`), ``K_1 = dK/dlambda`` its derivative along the prebuckling path: the
path's tangent ``u = K_0^-1 q`` (the linear prebuckling solution under the buckling load ``q``)
and the load factor move together, so ``K_1`` is the central difference

    K_1 = [K(x0 + eps u, lambda0 + eps) - K(x0 - eps u, lambda0 - eps)] / (2 eps)         (2)

with ``eps`` such that ``eps u`` is 1e-4 of the model's size (rotations 1e-4 rad).  It holds the
geometric stiffness of the stresses the load adds, the change of the material tangent with the
prebuckling deformation and the load stiffness of follower loads -- the consistent linearisation
of the path's tangent, which gives the bifurcation exactly where the prebuckling path is linear
(a straight column: axial strain and force grow in proportion to the load), and the error of (2),
O(eps^2) of the stiffness's curvature, is far below the discretisation's.  The classical
alternative, the geometric stiffness of the prebuckling stresses alone (Abaqus' ``*BUCKLE``),
leaves out the prebuckling deformation's change of the tangent; the two agree where that is small.

Eq. (2) as it stands fails where the prebuckling path turns the sections (a beam bent in its
plane before it buckles sideways, an arch): the material tangent turns with the nodes' rotations
``theta`` (``K(x0 + eps u)`` holds ``R C R^T``), so ``K_1`` holds the commutator of the stiff axial
and shear terms with the rotation, of the order of ``EA theta`` per unit load; the eigenproblem
(1) is linear in lambda, and the rotation's second order, ``(lambda theta)^2 EA``, which the true
path's turning keeps in step, is lost -- of the order of the geometric stiffness for a deep beam
(a cantilever with EI_max / EI_min = 1e4 and EA = 1e6 EI_min / L^2 buckles 0.5% low; one of
realistic proportions, h / b = 10 and L / h = 20, at 0.22 of its critical load).  So the two
tangents are first turned back by the nodes' rotations of the prebuckling increment::

    K_1 = [T_+^T K(x0 + eps u) T_+ - T_-^T K(x0 - eps u) T_-] / (2 eps),                   (3)

``T_+- = diag(exp(+-eps theta_i))`` on both the translation and the rotation block of each node
(identity on nodes with a fixed DOF or a tie, where it would mix fixed and free directions).  An orthogonal
``T(lambda)`` leaves the singular points of ``K(lambda)`` exactly where they were, ``det(T^T K T) =
det K``; what it changes is what is left for the linear expansion to capture: the stresses' growth,
not the sections' turning.  Where the prebuckling path turns no section (a straight column) (3)
is (2); ``corotated=False`` gives (2) as it is.

(1) is solved as ``K_0 phi = mu (-K_1) phi`` for the ``n`` eigenvalues ``mu`` nearest a shift
(default 0) through the band factorisation (at a zero shift the factorisation of ``K_0`` that
gave ``u`` serves again); dead loads give a symmetric problem, follower loads a non-symmetric one
(complex eigenvalues there mean flutter, which a static analysis cannot see).  Dead loads about a
stable state at a zero shift (``K_0`` positive definite) are solved in the symmetric standard form
(eq. 4, :func:`_standard_pairs`: the Lanczos of :func:`gebeam.eigen._lanczos`), everything else by
shift-invert Arnoldi (:func:`gebeam.eigen.eigen_pairs`).

>>> import numpy as np, gebeam as gb
>>> sec = gb.Section(EA=1e7, GA1=1e7, GA2=1e7, EI1=1.0, EI2=1.0, GJ=1.0)
>>> col = gb.Line("c", (0, 0, 0), (1, 0, 0), n_elements=8, order=2, section=sec)
>>> model = gb.Model(beams=[col], supports=[gb.Clamped("c.start"), gb.Support("all", ("uz", "rx", "ry"))],
...                  loads=[gb.PointLoad("c.end", force=(-1.0, 0, 0))])
>>> res = gb.solve_buckling(model, n_modes=2)
>>> np.round(res.buckling_factors / (np.pi**2 / 4 * np.array([1, 9])), 3)  # (2n - 1)^2 pi^2 EI / (4 L^2)
array([1., 1.])
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass

import numpy as np

from .eigen import EIGENSOLVERS, TOL, eigen_pairs
from .linalg import CholeskyFactor
from .model import Model
from .newton import TIMED
from .solver import Recorder, _settings, solve_static
from .stability import CriticalPoint
from .system import System

__all__ = ["BucklingSettings", "solve_buckling"]

STEP = 1e-4  # eps u of eq. (2), relative to the model size (rotations: radians)
# dead loads about a positive definite K_0 at shift zero: the symmetric standard form (eq. 4,
# _standard_pairs); False: shift-invert Arnoldi there too (the path before it, kept for tests)
STANDARD_FORM = True


@dataclass
class BucklingSettings:
    """Controls of :func:`solve_buckling`: ``n_modes`` eigenpairs nearest ``shift`` (a load
    factor); ``preload_factor``: the base state is the static solution under that factor times
    the model's own loads (0: the reference state), solved in ``preload_steps`` load steps;
    ``time``: where the loads' amplitudes are evaluated; ``corotated``: the derivative of the
    tangent with the nodes' prebuckling rotations taken out (eq. 3; False: eq. 2 as it is)."""

    n_modes: int = 3
    shift: float = 0.0
    preload_factor: float = 0.0
    preload_steps: int = 1
    time: float = 0.0
    corotated: bool = True
    eigensolver: str = "arpack"

    def __post_init__(self):
        if self.eigensolver not in EIGENSOLVERS:
            raise ValueError(f"buckling eigensolver must be one of {', '.join(EIGENSOLVERS)}, not {self.eigensolver!r}")
        if int(self.n_modes) != self.n_modes or self.n_modes < 1:
            raise ValueError(f"buckling n_modes must be an integer >= 1, got {self.n_modes}")
        if int(self.preload_steps) != self.preload_steps or self.preload_steps < 1:
            raise ValueError(f"buckling preload_steps must be an integer >= 1, got {self.preload_steps}")
        for k in ("shift", "preload_factor", "time"):
            if not np.isfinite(getattr(self, k)):
                raise ValueError(f"buckling {k} must be finite, got {getattr(self, k)}")


def _corotate(K, du):
    """``T^T K T`` with ``T`` the block diagonal of the nodes' rotations ``exp(du_rot)`` (both the
    translation and the rotation block of a node turn: they are spatial vectors), identity on every
    node with a fixed DOF or a tie (there ``T`` would mix fixed and free directions) -- eq. (3).
    Vectorised over the band's diagonals of blocks and the condensed couplings."""
    from .so3 import quat_from_rotvec, quat_to_matrix

    if not np.max(np.abs(du[:, 3:]), initial=0.0) > np.finfo(float).eps:
        # no node turns by more than round-off (a straight column under an axial load: exactly
        # none): T is the identity to round-off, and so is T^T K T - K (relative eps)
        return K
    system = K.system
    n, bw = system.n_nodes, system.block_bandwidth
    Q = quat_to_matrix(quat_from_rotvec(du[:, 3:]))  # (n, 3, 3), node order
    Q[system.fixed_by_node.any(axis=1)] = np.eye(3)
    Q[system.ties[0]] = Q[system.ties[2]] = np.eye(3)  # tied nodes: their DOFs' relations stay as they are
    T = np.zeros((n, 6, 6))
    T[:, :3, :3] = T[:, 3:, 3:] = Q
    Tp = T[np.argsort(system.perm)]  # by position in the system's order
    B = K.blocks
    n = B.shape[0]
    out = np.zeros_like(B)
    for d in range(-bw, bw + 1):  # block (I, I + d) -> T_I^T K_(I, I+d) T_(I+d)
        lo, hi = max(0, -d), min(n, n - d)
        if hi > lo:
            rows = np.arange(lo, hi)
            out[rows, bw + d] = np.swapaxes(Tp[rows], -1, -2) @ B[rows, bw + d] @ Tp[rows + d]  # batched 6x6
    couplings = []
    for g, (Kbi, Kib), c in zip(system.disc.groups, K.couplings, system.condensed):
        if not c or not Kbi.size:
            couplings.append((Kbi, Kib))
            continue
        ne = len(g.conn)
        Te = T[g.conn[:, [0, -1]]]  # (ne, 2, 6, 6)
        Ti = T[g.conn[:, 1:-1]]  # (ne, m, 6, 6)
        m = Ti.shape[1]
        Kbi4 = Kbi.reshape(ne, 2, 6, m, 6)
        Kib4 = Kib.reshape(ne, m, 6, 2, 6)
        couplings.append((np.einsum("najI,najbk,nbkl->naIbl", Te, Kbi4, Ti, optimize=True).reshape(Kbi.shape),
                          np.einsum("najI,najbk,nbkl->naIbl", Ti, Kib4, Te, optimize=True).reshape(Kib.shape)))
    return type(K)(system, out, couplings)


def _standard_pairs(chol, Bc, n: int, tol: float = TOL, seed: int = 0, ncv: int | None = None, info=None):
    """The ``n`` eigenpairs of ``K_0 phi = mu B phi`` (K_0 symmetric positive definite, B
    symmetric: buckling under dead loads about a stable state) of smallest ``|mu|``, as
    :func:`gebeam.eigen.eigen_pairs` returns them (sorted by ``|mu|``, vectors (ndof, n) in node
    order scaled to unit largest entry), by Lanczos (:func:`gebeam.eigen._lanczos`, B = I) on the
    symmetric standard form

        C y = theta y,   C = F^-1 B F^-T,   theta = 1 / mu,   phi = F^-T y                    (4)

    with ``K_0 = F F^T`` (:class:`gebeam.linalg.CholeskyFactor`).  C is symmetric in the
    Euclidean inner product: Lanczos needs no product with K_0 (whose axial stiffness spoils a
    K_0 inner product, EA / EI = 1e7: measured 1e-4 off with ARPACK's mode 2); each step applies
    F^-T, B and F^-1 once -- the data of one shift-invert solve, in passes that keep a node's
    unknowns in registers.  The eigenvalues are those of shift-invert Arnoldi on ``K_0^-1 B`` to
    round-off; the vectors of a multiple eigenvalue come out K_0-orthogonal (then made an
    orthonormal basis of their span, as eigen_pairs does).  ``info`` receives the Lanczos counts
    and ``"method"``.  ``Bc``: B in the system's ordering as compressed sparse rows
    (:meth:`gebeam.linalg.SystemMatrix.ordered_csr`)."""
    from .eigen import CLUSTER, _cluster_bases, _lanczos, largest_entries, node_order_vectors

    system = chol.system
    ndof = system.ndof
    if Bc.nnz == 0 or not np.any(Bc.data):
        raise ValueError("B is zero: there is no eigenproblem")

    op = chol.standard_operator(Bc)  # C x, eq. (4), consuming x (a copy the Lanczos gives away)

    k = min(int(n), ndof - 2)
    ncv = ncv or min(ndof - 1, max(2 * k + 1, 20))
    # the vibration problem's Lanczos (gebeam.eigen._lanczos) with B = I: its first vector C r (r
    # random) in C's range; the test waits for ARPACK's first Krylov space of ncv vectors, as there
    first = op(np.random.default_rng(seed).uniform(0.5, 1.5, ndof))
    # every Krylov vector lies in C's range, and that is zero on the rows of the DOFs that the
    # buckling load does not couple to its modes (F keeps K_0's decoupling exactly: a straight
    # column's axial and torsional DOFs, 42% of its rows): the basis holds the rows of C r's
    # nonzero entries alone (its Gram-Schmidt and vector work in proportion), and every product is
    # checked to vanish outside them (else the Lanczos runs again on all rows)
    support = np.flatnonzero(first)
    out = None
    if support.size < 0.9 * ndof:
        out = _lanczos_on_rows(op, support, ndof, k, first, tol, ncv)
    if out is None:
        support = None
        out = _lanczos(op, None, ndof, k, None, tol=tol, least=ncv, first=first)
    if out is None:
        raise RuntimeError("the standard form's Lanczos did not converge within its basis")
    theta, rows, solves = out  # y as orthonormal rows (on the support alone, where it is used)
    if info is not None:
        info["solves"] = solves
    # directions in C's null space (fixed DOFs; where fewer than n eigenvalues are not zero)
    # come out at round-off: they are no buckling modes (as eigen_pairs drops mu = 0)
    keep = np.abs(theta) > 1e-12 * np.abs(theta).max(initial=0.0)
    order = np.argsort(np.abs(1.0 / theta[keep]), kind="stable")  # by |mu|, as eigen_pairs sorts
    lam = 1.0 / theta[keep][order]
    rows = rows[np.flatnonzero(keep)[order]]
    if support is not None:
        full = np.zeros((rows.shape[0], ndof))
        full[:, support] = rows
        rows = full
    for r in rows:  # phi = F^-T y, eq. (4): each row in place
        chol.back(r)
    srt = np.sort(lam)  # _cluster_bases' test of a cluster, to skip its copy where there is none
    if np.any(np.diff(srt) <= CLUSTER * np.maximum(np.abs(srt[1:]), 1e-12 * max(np.abs(srt).max(), 1e-300))):
        rows = np.ascontiguousarray(_cluster_bases(lam, rows.T)[0].T)  # K_0-orthogonal: an orthonormal basis
    # the shapes in node order (ties' slaves their masters' values), each scaled to unit largest
    # entry: (ndof, n), whose transpose the caller's (mode, node, 6) reshape reads as it is
    vec = node_order_vectors(system, rows)
    vec /= vec[largest_entries(vec.T), np.arange(vec.shape[1])]
    if info is not None:
        info["method"] = "Lanczos (standard form)"
    return lam, vec


class _OutsideRows(Exception):
    """A product of the standard form's operator was not zero outside the basis' rows."""


def _lanczos_on_rows(op, rows, ndof, k, first, tol, least):
    """:func:`gebeam.eigen._lanczos` of ``op`` (B = I) with its basis on ``rows`` alone (the
    nonzero rows of the first vector ``first``, in op's range; ``op(x, y)`` puts op x in y): each
    product scatters its vector to all rows, applies op and gathers ``rows`` back; None where a
    product is not zero outside ``rows`` (the caller runs it on all rows) or the Lanczos did not
    converge."""
    from .eigen import _lanczos

    nnz = rows.size
    x, y = np.zeros(ndof), np.zeros(ndof)  # the products' work arrays (op(x, y): y = op x, x consumed)

    def op_rows(xs):
        x[rows] = xs  # zero elsewhere (reset after each product)
        op(x, y)
        ys = y[rows]
        if np.count_nonzero(y) != np.count_nonzero(ys):
            raise _OutsideRows
        x.fill(0.0)
        return ys

    try:
        return _lanczos(op_rows, None, nnz, k, None, tol=tol, least=least, first=first[rows], copy=False)
    except _OutsideRows:
        return None


def _follower_or_moment(system: System, t: float) -> bool:
    """Whether a load active at ``t`` is a follower load or an applied moment (whose tangent is
    non-symmetric by its physics, eq. 24)."""
    return any(amp(t) != 0.0 and (follower or np.any(F[:, 3:])) for amp, follower, _, F in system.loads)


def solve_buckling(model: Model, settings: BucklingSettings | None = None, preload: Model | None = None,
                   newton=None, observer=None, **kwargs):
    """Critical load factors and buckling modes of ``model``'s loads (eq. 1).

    The base state: the reference state; or, with ``preload_factor``, the static solution under
    that factor times the model's loads (the critical factors reported are then the total ones,
    preload included); or the static solution of the model ``preload`` (the same beams and
    supports, its own loads), kept on while ``model``'s loads grow from zero.

    Returns a :class:`~gebeam.results.Result` whose one stored step is the base state;
    ``buckling_factors`` (n,) (``res.buckling_factors``, sorted by distance from the shift) and
    ``buckling_modes`` (n, nodes, 6) in its data, and ``info["critical_points"]``: a
    :class:`~gebeam.stability.CriticalPoint` of kind "buckling" per mode."""
    s = settings or BucklingSettings(**kwargs)
    if settings is not None and kwargs:
        raise TypeError("give either settings or keywords, not both")
    wall = _time.perf_counter()
    system = System(model.discretize())
    t = float(s.time)
    if preload is not None and s.preload_factor:
        raise ValueError("give a preload model or a preload_factor, not both")
    lam0 = float(s.preload_factor)
    base_system = system
    if preload is not None:
        base_system = System(preload.discretize())
        if (base_system.disc.X.shape != system.disc.X.shape or not np.array_equal(base_system.disc.X, system.disc.X)
                or not np.array_equal(base_system.fixed, system.fixed)):
            raise ValueError("the preload model must have the same beams, mesh and supports as the model")
        base = solve_static(preload, n_steps=s.preload_steps, newton=newton).final_state
        base_factor = 1.0
    elif lam0:
        base = solve_static(model, load_factors=np.linspace(0, lam0, s.preload_steps + 1)[1:],
                            newton=newton).final_state
        base_factor = lam0
    else:
        base, base_factor = system.initial_state(), 0.0
    base.t = t
    q = system.load_vector(base, t)
    if not np.any(q):
        raise ValueError(f"buckling needs loads: every load of the model is zero at time {t:g}")

    def tangent(state, factor, copy=True):
        """The tangent at ``state`` with the preload on and the buckling loads at ``factor``;
        ``copy=False``: the system's own assembly, valid until its next one (System.stiffness)."""
        if preload is None:
            return system.stiffness(state, t, factor, copy=copy)
        K = base_system.stiffness(state, t, 1.0, copy=copy)  # consumed by the sum below
        Kq = system.load_stiffness(state, t, factor)
        return K + type(K)(base_system, Kq.blocks, Kq.couplings)

    sigma = float(s.shift) - (lam0 if preload is None else 0.0)
    # dead loads (no follower load, no applied moment): a symmetric pencil, solved in its
    # symmetric standard form where K0 (shift zero) is positive definite (see _standard_pairs)
    dead = (not _follower_or_moment(system, t)
            and not (preload is not None and _follower_or_moment(base_system, t)))
    standard = STANDARD_FORM and s.eigensolver == "arpack" and sigma == 0.0 and dead
    # there K0 is not copied: its factor is all the eigensolve needs, made from the system's own
    # assembly in place (a copy is made, or K0 assembled again, where that path does not apply)
    K0 = tangent(base, base_factor if preload is None else 0.0, copy=not standard)
    own = standard and K0.blocks is system.K
    chol = lu0 = None
    if standard:
        # the Cholesky factor K0 = F F^T straight (CholeskyFactor.factor): it exists exactly where
        # K0 is positive definite, and needs no probe there (block elimination of a positive
        # definite matrix is backward stable); else the block LU, checked, as ever
        if K0.is_symmetric(1e-6):
            chol = CholeskyFactor.factor(K0, overwrite=own)
            if chol is None and own:  # consumed by the attempt: assembled again
                K0 = tangent(base, base_factor if preload is None else 0.0)
        elif own:
            K0 = system.matrix()  # still the assembly of K0: nothing assembled since
        if chol is None:
            standard = own = False
    if chol is None:
        lu0 = K0.factor()  # kept: the eigensolver's factorisation too where the shift is zero
    # the linear prebuckling solution; the factorisation was checked at construction (a probe's
    # backward error) or needs none (positive definite), so this solve is not checked again
    u = (chol.solve(q.reshape(-1)) if chol is not None else lu0.solve(q.reshape(-1), check=False)).reshape(q.shape)
    L = system.disc.length
    size = float(max(np.max(np.abs(u[:, :3])) / L, np.max(np.abs(u[:, 3:]))))
    if not (np.isfinite(size) and size > 0):
        raise ValueError("the buckling loads do not deform the model (the prebuckling solution is zero)")
    eps = STEP / size
    f0 = base_factor if preload is None else 0.0
    # one working state for the two perturbed ones, x0 - eps u and then x0 + eps u (set back to the
    # base state in place between them: no new 10,000-element state), and the critical points' state
    # after them
    work = base.copy()
    system.update(work, -eps * u)
    # B = -K_1 of eq. (3) (or (2)): the two tangents' difference times -1 / (2 eps): the first
    # tangent a copy of ours, the second the system's own assembly
    Km = tangent(work, f0 - eps)
    work.assign(base)
    system.update(work, eps * u)
    Kp = tangent(work, f0 + eps, copy=False)
    work.assign(base)
    if s.corotated:  # eq. (3): the nodes' prebuckling rotations taken out of the two tangents
        Km, Kp = _corotate(Km, -eps * u), _corotate(Kp, eps * u)
    c = 0.5 / eps
    # dead loads: K0 and K1 symmetric up to round-off (K1's of the difference (3): relative 2e-8 on
    # a stiff column, EA / EI = 1e7; 1e-6 leaves room, and the symmetric part's eigenvalues differ
    # from the whole's by the square of the skew part); follower loads and applied moments make
    # them non-symmetric by their physics.  The symmetric ones about a positive definite K0 at
    # shift zero go to the standard form (eq. 4: B's symmetric part as the sparse rows its
    # products use, straight from the two tangents); everything else to ARPACK's Arnoldi, or, with
    # eigensolver = "block", the symmetric ones where K0 - shift K1 is positive definite to the
    # block solver (gebeam.eigen.eigen_pairs)
    eig_info = {}
    mu = None
    symmetric_B = None
    if standard:
        Bc, asymmetry = Km.symmetric_difference_csr(Kp, c)
        if asymmetry <= 1e-6:
            symmetric_B = True
            try:
                mu, vec = _standard_pairs(chol, Bc, s.n_modes, info=eig_info)
            except RuntimeError:  # Lanczos did not converge (not met): Arnoldi on B's symmetric part
                eig_info.clear()
    if mu is None:
        B = Km
        B -= Kp  # before anything is assembled again: Kp may be the system's own assembly
        B *= c
        if symmetric_B:
            B.symmetrize()
        if own:  # K0's assembly was consumed by its factor (and the two tangents of eq. 3): assembled again
            K0 = tangent(base, base_factor if preload is None else 0.0)
        symmetric = (s.eigensolver == "block" and dead and K0.is_symmetric(1e-6) and B.is_symmetric(1e-6))
        if symmetric:
            B = B.symmetric_part()
        mu, vec = eigen_pairs(K0, B, s.n_modes, sigma=sigma, factorization=lu0 if sigma == 0.0 else None,
                              symmetric=symmetric, semidefinite=False, method=s.eigensolver, info=eig_info)
    factors = mu + (lam0 if preload is None else 0.0)
    n = system.n_nodes
    modes = np.real(vec).T.reshape(-1, n, 6)
    modes[:, system.fixed_by_node] = 0.0
    info = {"analysis": "buckling", "timings": dict.fromkeys(TIMED, 0.0), "preload_factor": lam0,
            "preloaded": preload is not None, "derivative_step": eps, "step_cuts": 0,
            "eigensolver": eig_info.get("method", "ARPACK")}
    rec = Recorder(system, 1, 0, observer=observer)
    rec.run_info = {"analysis": "buckling", "buckling_settings": vars(s).copy(),
                    "newton": vars(_settings(newton)).copy()}
    # every mode is about the same base state: one copy of it, shared (n copies of a 10,000-element
    # state's arrays took 10 ms): the working state, set back to it
    at = work
    rec.critical = [CriticalPoint("buckling", float(np.real(f)), 0.0, 0, at, m, float(np.real(f)), 0.0, 1)
                    for f, m in zip(factors, modes)]
    rec.store(base, 0.0, 0.0)
    info["critical_points"] = list(rec.critical)
    info["wall_time"] = _time.perf_counter() - wall
    res = rec.result(info, base)
    res.data["buckling_factors"] = factors
    res.data["buckling_modes"] = modes
    return res
