"""Modal analysis: natural frequencies, damping ratios and mode shapes about any state.

The equations of motion linearised about a state (the reference, a static -- preloaded, deformed
-- solution, or the state of a dynamic run at some time) are ``M x'' + C x' + K x = 0`` with the
operators of :class:`~gebeam.system.System`: the tangent stiffness K (material, geometric,
follower-load and, in a moving state, the turning of the inertial moments), the mass M
(consistent translational mass and nodal ``R J R^T``), and the velocity operator C (velocity
damping of the seed's eq. (25), gyroscopic terms of a spinning state) plus, optionally, Rayleigh
damping ``alpha M + beta K``.  Supports, hinges and prescribed DOFs are removed (their rows hold
ones in K and zeros in M, so their eigenvalues are infinite and never come out).

* Without a velocity operator the problem is ``K phi = omega^2 M phi``, solved by shift-invert
  through the band factorisation (:func:`gebeam.eigen.eigen_pairs`; Lanczos where K is
  symmetric, so that a free beam's six rigid-body modes, which share the eigenvalue 0, come out
  M-orthonormal); a multiple frequency's shapes in a basis that does not depend on the solver
  (:func:`_canonical_basis`: echelon form by their participation in the rigid-body fields).
* With one, the quadratic problem ``(K + s C + s^2 M) phi = 0`` in first-order form
  (:func:`gebeam.eigen.quadratic_pairs`): complex eigenvalues ``s = -zeta omega +- i omega
  sqrt(1 - zeta^2)``, complex shapes.

Every mode is reported by its eigenvalue s of the first-order system (undamped: ``s = i omega``;
a divergence, ``omega^2 < 0``: ``s = +sqrt(-omega^2)``), so damped, gyroscopic and unstable modes
read alike: ``omega = |s|`` (natural frequency, rad/s), ``omega_damped = |Im s|``, ``zeta = -Re s /
|s|`` (negative: the mode grows -- flutter if ``Im s != 0``, divergence if not).

>>> import numpy as np, gebeam as gb
>>> sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=1e-8)
>>> model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=16, order=2, section=sec)],
...                  supports=[gb.Clamped("b.start")])
>>> modes = gb.solve_modal(model, n_modes=4)
>>> np.round(modes.omega[:2] / 1.8751**2, 4)  # two bending planes of the Euler-Bernoulli cantilever
array([1., 1.])
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import so3
from .eigen import CLUSTER, EIGENSOLVERS, eigen_pairs, largest_entries, node_order_vectors, quadratic_pairs
from .linalg import SystemMatrix
from .system import State, System

__all__ = ["ModalResult", "modes", "modes_of_operators", "solve_modal", "rigid_body_vectors", "mac",
           "frequency_scale"]

# |s| below ZERO * omega_scale is a rigid-body (zero-frequency) mode (see frequency_scale).  A free
# beam's rigid-body eigenvalues come out at round-off, eps |K| / m: for a rotation about the axis
# with a small polar inertia (rhoI = 1e-8 against EI = 1, 20 quadratic elements) |s| = 4e-3
# omega_scale, 5,000 times below its lowest elastic mode; 1e-2 leaves room above that and is far
# below any elastic mode of a beam (the lowest, a cantilever's, is 3.5 omega_scale)
ZERO = 1e-2


@dataclass
class ModalResult:
    """Modes about one state (``m`` modes, ``n`` nodes).

    ============================  ==========  ==========================================================
    field                         shape       meaning
    ============================  ==========  ==========================================================
    ``eigenvalues``               (m,)        s of the first-order system, complex (undamped: i omega)
    ``omega``                     (m,)        natural frequency ``abs(s)``, rad/s (0: rigid-body modes)
    ``omega_damped``              (m,)        damped frequency ``abs(Im s)``, rad/s
    ``damping_ratio``             (m,)        ``-Re s / abs(s)`` (0 undamped; < 0 unstable; NaN rigid)
    ``shapes``                    (m, n, 6)   ux uy uz rx ry rz per node (spatial rotation increments):
                                              real for undamped symmetric problems, else complex;
                                              mass-normalised, ``phi^H M phi = 1``
    ``effective_mass``            (m, 6)      ``abs(phi^H M r_d)^2`` for the rigid-body fields r_d:
                                              translations x y z, rotations about x y z through
                                              ``reference_point``
    ``total_mass``                (6,)        ``r_d^T M r_d`` over the free DOFs (mass, inertias)
    ``rigid``                     (m,)        zero-frequency modes
    ``X, Q0, conn, node_sets``                the mesh (as in :class:`~gebeam.results.Result`)
    ``x, q``                                  the state the modes are about
    ``info``                                  what was solved: about, shift, symmetric, damped, ...
    ============================  ==========  ==========================================================
    """

    eigenvalues: np.ndarray
    shapes: np.ndarray
    effective_mass: np.ndarray
    total_mass: np.ndarray
    reference_point: np.ndarray
    rigid: np.ndarray
    X: np.ndarray
    Q0: np.ndarray
    conn: list
    node_sets: dict
    x: np.ndarray
    q: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def n_modes(self) -> int:
        return int(self.eigenvalues.size)

    @property
    def omega(self) -> np.ndarray:
        return np.where(self.rigid, 0.0, np.abs(self.eigenvalues))

    @property
    def omega_damped(self) -> np.ndarray:
        return np.where(self.rigid, 0.0, np.abs(self.eigenvalues.imag))

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        s = self.eigenvalues
        with np.errstate(invalid="ignore", divide="ignore"):
            z = -s.real / np.abs(s) + 0.0  # + 0.0: no -0 for undamped modes
        return np.where(self.rigid, np.nan, z)

    @property
    def stable(self) -> np.ndarray:
        """Per mode: no growth (Re s <= 0 up to round-off)."""
        return self.rigid | (self.eigenvalues.real <= 1e-9 * np.abs(self.eigenvalues))

    @property
    def effective_mass_fraction(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.effective_mass / self.total_mass

    def shape(self, k: int, part: str = "real") -> np.ndarray:
        """Mode k's shape (n, 6), its real part (or ``"imag"``, ``"abs"``) scaled so that its largest
        translation (or rotation, for a mode without translations) is 1."""
        phi = self.shapes[k]
        if np.iscomplexobj(phi):
            j = np.unravel_index(np.argmax(np.abs(phi)), phi.shape)
            phi = phi * np.exp(-1j * np.angle(phi[j]))  # the largest entry real
            phi = {"real": phi.real, "imag": phi.imag, "abs": np.abs(phi)}[part]
        big = _largest(phi[:, :3])
        if big <= 1e-12 * max(_largest(phi[:, 3:]), 1e-300):
            big = _largest(phi[:, 3:])
        return phi / big if big > 0 else phi

    def animation(self, k: int, amplitude: float | None = None, n_frames: int = 24):
        """Mode k as a :class:`~gebeam.results.Result` of one period (``t`` the phase in periods,
        0 to 1): ``x = x0 + a Re(phi e^{i 2 pi t})``, ``q = exp(a Re(theta e^{i 2 pi t})) q0``, for
        the plots, animations and exports that take results.  ``amplitude`` a: the largest
        displacement, default a tenth of the model size."""
        from .results import Result

        L = float(np.ptp(self.X, axis=0).max()) or 1.0
        a = 0.1 * L if amplitude is None else float(amplitude)
        phi = self.shapes[k]
        j = np.unravel_index(np.argmax(np.abs(phi)), phi.shape)
        phi = phi * np.exp(-1j * np.angle(phi[j])) if np.iscomplexobj(phi) else phi.astype(complex)
        big = _largest(phi[:, :3])
        if big <= 1e-12 * max(_largest(phi[:, 3:]), 1e-300):
            big = _largest(phi[:, 3:]) * L  # a pure rotation mode: turn by a / L at most
        phi = phi / big
        t = np.linspace(0.0, 1.0, int(n_frames) + 1)
        w = np.exp(2j * np.pi * t)
        d = a * (phi[None] * w[:, None, None]).real  # (nt, n, 6)
        x = self.x[None] + d[..., :3]
        q = so3.quat_mul(so3.quat_from_rotvec(d[..., 3:]), np.broadcast_to(self.q, d[..., 3:].shape[:-1] + (4,)))
        nt, n = t.size, self.X.shape[0]
        z = np.zeros((nt, n, 3))
        data = {"t": t, "x": x, "q": q, "v": z, "a": z, "omega": z, "alpha": z}
        info = {"analysis": "mode", "mode": int(k), "frequency_hz": float(self.frequency_hz[k]),
                "amplitude": a}
        return Result(self.X, self.Q0, self.conn, self.node_sets, data, info)

    def to_csv(self, path) -> None:
        """The modes as CSV: mode, frequency (Hz, rad/s), damping ratio, effective mass fractions
        (x y z rx ry rz)."""
        head = "mode,f_hz,omega,omega_damped,zeta," + ",".join(f"meff_{d}" for d in ("x", "y", "z", "rx", "ry", "rz"))
        rows = np.column_stack([np.arange(1, self.n_modes + 1), self.frequency_hz, self.omega, self.omega_damped,
                                np.nan_to_num(self.damping_ratio), np.nan_to_num(self.effective_mass_fraction)])
        np.savetxt(path, rows, delimiter=",", header=head, comments="", fmt="%.10g")

    def table(self) -> str:
        """A text table of the modes: frequency in Hz and rad/s, damping ratio, effective masses."""
        lines = [f"{'mode':>4} {'f [Hz]':>12} {'omega [rad/s]':>14} {'zeta':>9}  effective mass x y z (fractions)"]
        frac = self.effective_mass_fraction
        for k in range(self.n_modes):
            z = self.damping_ratio[k]
            z = 0.0 if abs(z) < 1e-12 else z  # round-off of an undamped (gyroscopic) mode
            zs = "rigid" if self.rigid[k] else f"{z:9.4f}"
            fr = " ".join("    -" if not np.isfinite(f) else f"{f:5.3f}" for f in frac[k, :3])
            lines.append(f"{k + 1:>4} {self.frequency_hz[k]:12.6g} {self.omega[k]:14.6g} {zs:>9}  {fr}")
        return "\n".join(lines)


def _largest(v) -> float:
    """The largest length of the nodes' 3-vectors (n, 3), real or complex."""
    return float(np.sqrt(np.max(np.sum(np.abs(v) ** 2, axis=-1)))) if v.size else 0.0


def frequency_scale(system: System) -> float:
    """A frequency of the order of the structure's lowest bending frequency, sqrt(EI / (rhoA L^4))
    with the smallest bending stiffness, the largest mass per length and the model size L: the
    scale of shifts and of the zero test."""
    d = system.disc
    EI = min(float(np.min(np.minimum(g.C[:, 3, 3], g.C[:, 4, 4]))) for g in d.groups)
    rhoA = float(np.max(d.rhoA_elem)) if np.max(d.rhoA_elem) > 0 else 1.0
    EI = EI if EI > 0 else max(float(np.max(g.C)) for g in d.groups)
    return float(np.sqrt(EI / (rhoA * d.length**4)))


def rigid_body_vectors(system: System, state: State, point=None) -> np.ndarray:
    """The six rigid-body fields (ndof, 6) in node order at ``state``: unit translations along x,
    y, z and unit rotations about x, y, z through ``point`` (default: the centre of mass), with the
    fixed DOFs zeroed."""
    n = system.n_nodes
    p = np.asarray(point, float) if point is not None else center_of_mass(system, state)
    r = np.zeros((n, 6, 6))
    d = state.x - p
    k = np.arange(6)
    r[:, k, k] = 1.0  # the translations, and the rotations' own DOFs
    # the rotations' displacements e_k x d: about x (0, -dz, dy), about y (dz, 0, -dx), about z (-dy, dx, 0)
    r[:, 1, 3], r[:, 2, 3] = -d[:, 2], d[:, 1]
    r[:, 0, 4], r[:, 2, 4] = d[:, 2], -d[:, 0]
    r[:, 0, 5], r[:, 1, 5] = -d[:, 1], d[:, 0]
    r[system.fixed_by_node] = 0.0
    return r.reshape(6 * n, 6)


def center_of_mass(system: System, state: State) -> np.ndarray:
    m = system.disc.m_node
    return (m @ state.x) / m.sum() if m.sum() > 0 else state.x.mean(axis=0)


def mac(phi_a: np.ndarray, phi_b: np.ndarray) -> np.ndarray:
    """Modal assurance criterion ``|a^H b|^2 / (a^H a)(b^H b)`` between the columns of a (ndof, p)
    and b (ndof, q): a (p, q) matrix, 1 for the same shape, 0 for orthogonal ones (Allemang &
    Brown 1982)."""
    a = phi_a.reshape(phi_a.shape[0], -1)
    b = phi_b.reshape(phi_b.shape[0], -1)
    num = np.abs(a.conj().T @ b) ** 2
    den = np.outer(np.sum(np.abs(a) ** 2, axis=0), np.sum(np.abs(b) ** 2, axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, 0.0)


def _size(A: SystemMatrix) -> float:
    return max([float(np.max(np.abs(A.blocks)))] + [float(np.max(np.abs(p))) for p, _ in A.couplings if p.size])


def _is_zero(C: SystemMatrix, KM: float) -> bool:
    """C negligible against sqrt(|K| |M|), the size of a velocity operator that would matter (a
    state's round-off angular velocities, 1e-17, give a gyroscopic C of that order)."""
    return _size(C) <= 1e-12 * np.sqrt(KM)


def _without_fixed_diagonal(system: System, K: SystemMatrix) -> SystemMatrix:
    """K with the ones that finish() put on the fixed DOFs' diagonal taken out (for beta K)."""
    out = K * 1.0
    out.blocks.reshape(-1)[system._fixed_diagonal] = 0.0
    return out


def modes(system: System, state: State, n_modes: int = 10, *, target: float | None = None, t: float | None = None,
          factor: float = 1.0, rayleigh=(0.0, 0.0), reference_point=None, about: str = "state",
          eigensolver: str = "arpack") -> ModalResult:
    """The modes of ``system`` linearised about ``state`` (see the module's docstring).

    ``target``: the modes with natural frequencies nearest ``target`` Hz instead of the lowest.
    ``t``, ``factor``: time and load factor of the loads at the state (their follower stiffness;
    default the state's time and factor 1).  ``rayleigh = (alpha, beta)``: damping ``alpha M +
    beta K`` beside the model's velocity damping.  ``eigensolver``: ``"arpack"`` (default) or
    ``"block"`` for the undamped symmetric problem (:func:`gebeam.eigen.eigen_pairs`)."""
    t = float(state.t) if t is None else float(t)
    alpha, beta = (float(v) for v in rayleigh)
    if not (np.isfinite(alpha) and np.isfinite(beta) and alpha >= 0 and beta >= 0):
        raise ValueError(f"Rayleigh damping coefficients must be >= 0 and finite, got {rayleigh!r}")
    M = system.mass(state)
    # the velocity operator is exactly zero for a state at rest (no angular velocity: no
    # gyroscopic block) without velocity, angular or strain-rate damping: not assembled there
    moving = bool(np.any(state.W))
    damping = any(system.damping_coefficients(state.t)) or system.stiffness_damping_coefficient(state.t)
    C = system.damping_gyroscopic(state) if moving or damping else None
    # the stiffness last: the system's own assembly (no copy), which nothing assembles over below
    K = system.stiffness(state, t=t, factor=factor, copy=False)
    if alpha:
        C = alpha * M if C is None else C + alpha * M
    if beta:
        Kb = beta * _without_fixed_diagonal(system, K)
        C = Kb if C is None else C + Kb
    info = {"about": about, "time": t, "load_factor": float(factor), "rayleigh": [alpha, beta]}
    return modes_of_operators(system, state, K, C, M, n_modes, target=target, reference_point=reference_point,
                              info=info, symmetric=False if _nonsymmetric_loading(system, state, t, factor) else None,
                              eigensolver=eigensolver)


def _nonsymmetric_loading(system: System, state: State, t: float, factor: float) -> bool:
    """Whether K is non-symmetric by its physics, however small the asymmetry: active follower
    loads (eq. 24), applied moments (their work depends on the rotation's path) or a moving state
    (the inertial moments' turning).  Otherwise K is symmetric up to the residual's size (at an
    equilibrium) and is tested numerically."""
    for amp, follower, _, F in system.loads:
        if factor * amp(t) != 0.0 and (follower or np.any(F[:, 3:])):
            return True
    return bool(np.any(state.W) or np.any(state.A))


def modes_of_operators(system: System, state: State, K: SystemMatrix, C: SystemMatrix | None, M: SystemMatrix,
                       n_modes: int, *, target: float | None = None, reference_point=None,
                       info: dict | None = None, symmetric: bool | None = None, start=None,
                       eigensolver: str = "arpack") -> ModalResult:
    """The modes of ``M x'' + C x' + K x = 0`` (C None or zero: undamped) for operators of
    ``system`` at ``state``; what :func:`modes` and the rotating-frame analysis share.  ``start``:
    shapes (n_modes, n, 6) of a nearby problem to start the damped eigensolver from."""
    n_modes = int(n_modes)
    if n_modes < 1:
        raise ValueError(f"the number of modes must be >= 1, got {n_modes}")
    n_free = int(np.count_nonzero(~system.fixed_by_node))
    if n_modes > n_free - 2:
        raise ValueError(f"{n_modes} modes asked for, but the model has only {n_free} free DOFs "
                         f"(at most {max(n_free - 2, 0)} modes)")
    if target is not None and not (np.isfinite(target) and target >= 0):
        raise ValueError(f"the target frequency must be >= 0 and finite (Hz), got {target!r}")
    w_ref = frequency_scale(system)
    damped = C is not None and not _is_zero(C, _size(K) * _size(M))
    # numerically: an equilibrium's K is symmetric up to the residual's size (relative 4e-9 at a
    # converged static state), 1e-6 leaves room; Lanczos then sees the symmetric part, whose
    # eigenvalues differ from the whole's by the square of the skew part
    sym = K.is_symmetric(1e-6) if symmetric is None else symmetric
    info = dict(info or {})
    rows = None  # the undamped real shapes as rows in the system's ordering
    if not damped:
        # lowest: a shift below zero, of the order of the lowest eigenvalue (a free beam's K is singular)
        sigma = (2 * np.pi * target) ** 2 if target is not None else -w_ref**2
        eig_info = {}
        # the vectors as rows in the system's ordering, mass-normalised (real ones): taken to node
        # order once, at the end
        lam, rows = eigen_pairs(K, M, n_modes, sigma=sigma, symmetric=sym, semidefinite=True,  # M: a mass
                                method=eigensolver, info=eig_info, ordered=True)
        info["eigensolver"] = eig_info["method"]
        s = _s_of_lambda(np.asarray(lam))
        if np.iscomplexobj(rows):  # a non-symmetric K's complex pairs (flutter): as the damped ones
            phi, rows = node_order_vectors(system, rows), None
            phi = phi / phi[largest_entries(phi.T), np.arange(phi.shape[1])]
    else:
        # lowest: a real shift below zero; near a target frequency: the complex shift i omega_t
        sigma = -w_ref if target is None else 2j * np.pi * target
        # twice the modes (conjugate pairs) and two more; where rigid-body modes show up (each a
        # double zero), again with 12 more
        for extra in (2, 14):
            s, phi = quadratic_pairs(K, C, M, min(2 * n_modes + extra, 2 * n_free - 2), sigma=sigma, start=start)
            if extra == 14 or not np.any(np.abs(s) <= ZERO * w_ref):
                break
        info["eigensolver"] = "ARPACK"  # the first-order (quadratic) problem: Arnoldi
        # one of each conjugate pair (Im s > 0), and the real eigenvalues (overdamped, rigid)
        keep = s.imag > -1e-9 * np.maximum(np.abs(s), w_ref)
        s, phi = s[keep], phi[:, keep]
        s, phi = _rigid_basis(s, phi, M, ZERO * w_ref)
    # order: lowest (natural frequency), or nearest the target
    w = np.abs(s)
    key = w if target is None else np.abs(w - 2 * np.pi * target)
    order = np.argsort(key, kind="stable")[:n_modes]
    if order.size != s.size or np.any(order != np.arange(order.size)):  # (a copy of the shapes otherwise)
        s = s[order]
        if rows is not None:
            rows = rows[order]
        else:
            phi = phi[:, order]
    rigid = np.abs(s) <= ZERO * w_ref
    s = np.where(rigid, 0.0, s)
    r = rigid_body_vectors(system, state, reference_point)
    n = system.n_nodes
    if rows is not None:
        shapes, participation, total = _normalised_rows(rows, M, r, np.abs(s))
        shapes = shapes.reshape(-1, n, 6)
    else:
        phi = _mass_normalise(phi, M)
        Mr = M @ r  # M symmetric: phi^H M r
        participation = phi.conj().T @ Mr  # (m, 6)
        total = np.einsum("ij,ij->j", r, Mr)
        shapes = phi.T.reshape(-1, n, 6)
    eff = np.abs(participation) ** 2
    p = np.asarray(reference_point, float) if reference_point is not None else center_of_mass(system, state)
    if not np.iscomplexobj(shapes) or (not damped and sym):
        shapes = np.real(shapes)
    d = system.disc
    shift = float(sigma) if not isinstance(sigma, complex) else [float(sigma.real), float(sigma.imag)]
    info.update(shift=shift, symmetric=bool(sym), damped=bool(damped), frequency_scale=w_ref,
                target_hz=None if target is None else float(target), n_free=n_free)
    return ModalResult(np.asarray(s, complex), shapes, eff, total, p, rigid, d.X.copy(), d.Q0.copy(),
                       [g.conn.copy() for g in d.groups], dict(d.node_sets), state.x.copy(), state.q.copy(), info)


def _s_of_lambda(lam):
    """``s = i sqrt(lambda)`` for ``lambda = omega^2``; a real negative lambda (divergence): the
    growing root ``+sqrt(-lambda)``."""
    lam = np.asarray(lam, complex)
    s = 1j * np.sqrt(lam)
    div = (lam.real < 0) & (np.abs(lam.imag) <= 1e-12 * np.abs(lam))
    return np.where(div, np.sqrt(np.abs(lam.real)) + 0j, s)


def _rigid_basis(s, phi, M: SystemMatrix, zero):
    """The zero eigenvalues of the quadratic problem, one M-orthonormal basis of their shapes: a
    rigid-body mode is a double zero of ``K + s C + s^2 M`` (a Jordan chain, ``s^2`` in the first-
    order form), whose two Ritz vectors have nearly the same displacement part."""
    z = np.abs(s) <= zero
    if not np.any(z):
        return s, phi
    P = phi[:, z]
    G = P.conj().T @ (M.tocsr() @ P)
    lam, V = np.linalg.eigh(0.5 * (G + G.conj().T))
    ok = lam > 1e-8 * lam.max()
    B = P @ (V[:, ok] / np.sqrt(lam[ok]))
    return np.concatenate([np.zeros(B.shape[1], complex), s[~z]]), np.hstack([B, phi[:, ~z]])


def _canonical_basis(P, tol):
    """An orthogonal U (k, k) for the k shapes of one multiple frequency with participations P (k,
    6): the shapes ``U @ X`` in echelon form by the rigid-body fields in order (x, y, z, rx, ry,
    rz) -- the first shape holds all of the span's participation in the first field it
    participates in, the others none, and so on (a Householder reflection per field); fields with
    participation below ``tol`` are passed over, shapes past the last such field keep their basis.
    Any basis of an eigenspace is one of eigenvectors; this one does not depend on the solver or
    its start vector (a round beam's two bending planes come out pure, the in-plane one first)."""
    k = P.shape[0]
    U = np.eye(k)
    A = np.array(P, dtype=float)
    row = 0
    for f in range(A.shape[1]):
        if row >= k - 1:
            break
        a = A[row:, f]
        size = float(np.linalg.norm(a))
        if size <= tol:
            continue
        v = a.copy()
        v[0] += np.copysign(size, a[0])  # H a = -sign(a_0) |a| e_1, no cancellation
        H = np.eye(a.size) - (2.0 / float(v @ v)) * np.outer(v, v)
        A[row:] = H @ A[row:]
        U[row:] = H @ U[row:]
        row += 1
    return U


def _normalised_rows(rows, M: SystemMatrix, r, omega=None):
    """Mass-normalised real shapes given as rows (m, ndof) in the system's ordering
    (:func:`gebeam.eigen.eigen_pairs` with ``ordered=True``): the shapes as rows in node order, each
    signed so that its entry of largest magnitude is positive (as the shapes scaled to a unit
    largest entry and then mass-normalised), with the participations ``phi^T M r`` (m, 6) and ``r^T M
    r`` (6,) of the rigid-body fields r (ndof, 6, node order): the products in the system's
    ordering (M symmetric, so ``phi^T M r = phi^T (M r)``: one product with the six fields, none with
    the shapes).  The same as :func:`_mass_normalise` and ``M @ r`` to round-off."""
    p = M.system.node_order
    dof_at = np.empty_like(p)
    dof_at[p] = np.arange(p.size)  # the node-order DOF at each position of the system's ordering
    R = np.take(r, dof_at, axis=0)
    MR = M.product(R)
    participation = rows @ MR
    if omega is not None:  # each multiple frequency's shapes in the basis of _canonical_basis
        tol = 1e-6 * max(float(np.abs(participation).max(initial=0.0)), 1e-300)
        order = np.argsort(omega, kind="stable")
        w = omega[order]
        scale = max(float(w.max(initial=0.0)), 1e-300)
        i = 0
        while i < w.size:
            j = i + 1
            while j < w.size and w[j] - w[j - 1] <= CLUSTER * max(w[j], 1e-12 * scale):
                j += 1
            if j - i > 1:
                idx = order[i:j]
                if np.all(np.diff(idx) == 1):  # consecutive rows (the usual case): a slice, no gather
                    idx = slice(idx[0], idx[-1] + 1)
                U = _canonical_basis(participation[idx], tol)
                rows[idx] = U @ rows[idx]
                participation[idx] = U @ participation[idx]
            i = j
    phi = node_order_vectors(M.system, rows).T  # (m, ndof) C-ordered, node order
    sign = np.sign(phi[np.arange(phi.shape[0]), largest_entries(phi)])
    sign[sign == 0] = 1.0
    phi *= sign[:, None]
    return phi, participation * sign[:, None], np.einsum("ij,ij->j", R, MR)


def _mass_normalise(phi, M: SystemMatrix):
    if np.iscomplexobj(phi):
        Mphi = M @ phi.real + 1j * (M @ phi.imag)
    else:
        Mphi = M @ phi  # by the system's ordered CSR (no node-order matrix built)
    m = np.real(np.einsum("ij,ij->j", phi.conj() if np.iscomplexobj(phi) else phi, Mphi))
    m = np.where(m > 0, m, np.einsum("ij,ij->j", np.abs(phi), np.abs(phi)))  # M-null shapes: unit length
    phi = phi / np.sqrt(m)
    if np.iscomplexobj(phi):  # the largest entry real
        j = np.argmax(np.abs(phi), axis=0)
        phi = phi * np.exp(-1j * np.angle(phi[j, np.arange(phi.shape[1])]))
    return phi


def solve_modal(model, n_modes: int = 10, *, about="reference", target: float | None = None, time: float | None = None,
                rayleigh=(0.0, 0.0), static=None, dynamic=None, newton=None, reference_point=None,
                eigensolver: str = "arpack") -> ModalResult:
    """Modes of ``model`` about a state:

    * ``about="reference"`` (default): the unloaded reference configuration;
    * ``about="static"``: the static solution under the model's loads (``static``: a
      :class:`~gebeam.integrators.Static` schedule, default one step to load factor 1);
    * ``about="dynamic"``: the state of a dynamic run at ``time`` (``dynamic``: an
      :class:`~gebeam.analysis.Analysis` or dict of its keys for the run's ``dt``, integrator ...);
    * ``about`` a :class:`~gebeam.system.State` or a :class:`~gebeam.results.Result` (its final
      state) of the same model.

    ``n_modes``, ``target`` (Hz), ``rayleigh``, ``eigensolver`` as in :func:`modes`."""
    from .analysis import Analysis
    from .integrators import Static
    from .results import Result
    from .solver import solve_dynamic, solve_static

    system = System(model.discretize())
    factor, t = 1.0, 0.0
    if isinstance(about, Result):
        state, label = about.final_state, "result"
        if state is None:
            raise ValueError("this result holds no final state to linearise about (load it from a run)")
    elif isinstance(about, State):
        state, label = about, "state"
        t = float(state.t)
    elif about == "reference":
        state, label = system.initial_state(), "reference"
        factor = 0.0  # unloaded: no follower-load stiffness
    elif about == "static":
        st = static if static is not None else Static()
        st = Static(**st) if isinstance(st, dict) else st
        res = solve_static(model, st, newton=newton)
        state, label = res.final_state, "static"
        factor, t = float(st.factors()[-1]), float(st.time)
    elif about == "dynamic":
        if time is None or not (np.isfinite(time) and time > 0):
            raise ValueError(f"modes about a dynamic run need the time of its state (> 0), got {time!r}")
        an = dynamic if dynamic is not None else Analysis(kind="dynamic", t_end=float(time), dt=float(time) / 100)
        an = Analysis(**{"kind": "dynamic", **an}) if isinstance(an, dict) else an
        res = solve_dynamic(model, float(time), an.dt, an.integrator, newton or an.newton, output_every=10**9,
                            sections=False, max_cuts=an.max_cuts)
        state, label = res.final_state, "dynamic"
        t = float(state.t)
    else:
        raise ValueError(f"modes about {about!r}: give 'reference', 'static', 'dynamic', a State or a Result")
    state = state.copy()
    out = modes(system, state, n_modes, target=target, t=t, factor=factor, rayleigh=rayleigh,
                reference_point=reference_point, about=label, eigensolver=eigensolver)
    return out


ABOUT = ("reference", "static", "dynamic")


@dataclass
class ModalSettings:
    """What a modal analysis (``Analysis(kind="modal", modal=ModalSettings(...))``) computes.

    n_modes: how many modes; about: "reference", "static" (the static solution under the
    analysis' ``static`` schedule) or "dynamic" (the dynamic run's state at ``time``, with the
    analysis' ``dt`` and integrator); target_hz: the modes nearest this frequency instead of the
    lowest; rayleigh_alpha, rayleigh_beta: damping ``alpha M + beta K``; rotation_speed (rad/s),
    rotation_axis, rotation_origin: the modes in a frame rotating about that axis
    (:mod:`gebeam.rotating`); campbell_speeds: a Campbell diagram over these speeds (rad/s);
    load_factors: a load sweep with flutter and divergence detection (:mod:`gebeam.modal_sweep`);
    eigensolver: "arpack" or "block" for the undamped modes (:func:`gebeam.eigen.eigen_pairs`)."""

    n_modes: int = 10
    about: str = "reference"
    time: float | None = None
    target_hz: float | None = None
    rayleigh_alpha: float = 0.0
    rayleigh_beta: float = 0.0
    rotation_speed: float | None = None
    rotation_axis: tuple = (0.0, 0.0, 1.0)
    rotation_origin: tuple = (0.0, 0.0, 0.0)
    campbell_speeds: tuple | None = None
    load_factors: tuple | None = None
    eigensolver: str = "arpack"

    def __post_init__(self):
        if self.eigensolver not in EIGENSOLVERS:
            raise ValueError(f"modal eigensolver must be one of {', '.join(EIGENSOLVERS)}, not {self.eigensolver!r}")
        if isinstance(self.n_modes, bool) or int(self.n_modes) != self.n_modes or self.n_modes < 1:
            raise ValueError(f"modal n_modes must be an integer >= 1, got {self.n_modes!r}")
        self.n_modes = int(self.n_modes)
        if self.about not in ABOUT:
            raise ValueError(f"modal about must be one of {', '.join(ABOUT)}, not {self.about!r}")
        if self.about == "dynamic" and (self.time is None or not (np.isfinite(self.time) and self.time > 0)):
            raise ValueError("modal about = \"dynamic\" needs time > 0: the time of the run's state")
        for k in ("rayleigh_alpha", "rayleigh_beta"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"modal {k} must be >= 0 and finite, got {v!r}")
        if self.target_hz is not None and not (np.isfinite(self.target_hz) and self.target_hz >= 0):
            raise ValueError(f"modal target_hz must be >= 0 and finite, got {self.target_hz!r}")
        sweeps = [k for k in ("rotation_speed", "campbell_speeds", "load_factors") if getattr(self, k) is not None]
        if len(sweeps) > 1:
            raise ValueError(f"modal: give only one of {', '.join(sweeps)}")
        if sweeps and self.about != "reference":
            raise ValueError(f"modal {sweeps[0]} solves its own states: leave about = \"reference\"")
        for k in ("campbell_speeds", "load_factors"):
            v = getattr(self, k)
            if v is not None:
                a = np.asarray(v, float)
                if a.ndim != 1 or a.size < 1 or not np.all(np.isfinite(a)) or np.any(np.diff(a) <= 0):
                    raise ValueError(f"modal {k} must be a non-empty increasing list of finite numbers")
                setattr(self, k, tuple(float(x) for x in a))
        if self.rotation_speed is not None and not np.isfinite(self.rotation_speed):
            raise ValueError("modal rotation_speed must be finite")

    @property
    def rayleigh(self):
        return (float(self.rayleigh_alpha), float(self.rayleigh_beta))


def run_modal(model, analysis):
    """The modal analysis of ``analysis.modal`` on ``model``: a :class:`ModalResult`, or a
    :class:`~gebeam.modal_sweep.ModalSweep` for a Campbell diagram or a load sweep."""
    from .modal_sweep import load_sweep
    from .rotating import Rotation, campbell, rotating_modes

    ms = analysis.modal
    if ms.campbell_speeds is not None or ms.rotation_speed is not None:
        rot = Rotation(ms.rotation_speed or 0.0, ms.rotation_axis, ms.rotation_origin)
        if ms.campbell_speeds is not None:
            return campbell(model, rot, ms.campbell_speeds, ms.n_modes, rayleigh=ms.rayleigh,
                            newton_settings=analysis.newton)
        return rotating_modes(model, rot, ms.n_modes, rayleigh=ms.rayleigh, newton_settings=analysis.newton)
    if ms.load_factors is not None:
        return load_sweep(model, ms.load_factors, ms.n_modes, time=analysis.static.time, newton=analysis.newton,
                          rayleigh=ms.rayleigh)
    return solve_modal(model, ms.n_modes, about=ms.about, target=ms.target_hz, time=ms.time, rayleigh=ms.rayleigh,
                       static=analysis.static, dynamic=analysis, newton=analysis.newton, eigensolver=ms.eigensolver)
