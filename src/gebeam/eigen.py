"""Eigenpairs of ``A phi = lambda B phi`` nearest a shift, through the band factorisation.

Shift-invert (Ericsson & Ruhe 1980): the eigenvalues ``lambda`` of the pencil nearest ``sigma``
are the largest ``mu = 1 / (lambda - sigma)`` of ``OP = (A - sigma B)^-1 B``, which ARPACK's
implicitly restarted Arnoldi method (SciPy's ``eigs``) finds from products with OP alone: one
:class:`~gebeam.linalg.Factorization` of ``A - sigma B``, kept, and a solve per product.  The
operator is not symmetric in the Euclidean inner product even for symmetric A and B, so Arnoldi
serves every case alike: symmetric (vibration, buckling under dead loads), non-symmetric
(follower loads).  Fixed DOFs, with ones on A's diagonal and zero rows in B, give ``mu = 0``
and never come out among the largest; the start vector ``B r`` has no component on them.

Used by linearised buckling (``A = K``, ``B = -K_G``) and modal analysis (``A = K``, ``B = M``,
``lambda = omega^2``).

>>> import numpy as np, gebeam as gb
>>> sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=1e-8)
>>> model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=16, order=2, section=sec)],
...                  supports=[gb.Clamped("b.start")])
>>> system = gb.System(model.discretize())
>>> state = system.initial_state()
>>> lam, phi = eigen_pairs(system.stiffness(state), system.mass(state), 2)
>>> np.round(np.sqrt(lam.real[:2]) / 1.8751**2, 4)  # Euler-Bernoulli cantilever: (1.8751)^2
array([1., 1.])
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.linalg import LinearOperator, eigs, eigsh

from .linalg import SystemMatrix

__all__ = ["eigen_pairs", "quadratic_pairs"]

# ARPACK's convergence test for eigen_pairs: a Ritz pair's residual estimate below TOL times its
# Ritz value.  The eigenvalue's error is of the residual's square over the gap for a symmetric
# problem (Rayleigh quotient), and measured at 10,000 elements (120,006 DOFs) 1e-10 moved the
# lowest 20 vibration frequencies by 1e-12 and the lowest 10 buckling factors by 2e-14 against
# machine precision (tol 0), with a fifth fewer shift-invert solves (benchmarks/eigen.py)
TOL = 1e-10


def eigen_pairs(A: SystemMatrix, B: SystemMatrix, n: int, sigma: float | complex = 0.0, tol: float = TOL,
                seed: int = 0, ncv: int | None = None, symmetric: bool = False, factorization=None,
                semidefinite: bool | None = None):
    """The ``n`` eigenpairs of ``A phi = lambda B phi`` nearest ``sigma``, sorted by distance
    from it: (values (n,), vectors (ndof, n) in node order, each scaled to unit largest entry).

    Values and vectors are real where the problem is real-symmetric (imaginary parts below
    round-off are dropped), complex otherwise.  ``symmetric=True`` (A and B symmetric up to
    round-off: vibration about an equilibrium, buckling under dead loads; B is used through its
    symmetric part) runs ARPACK's Lanczos (``eigsh``) instead of Arnoldi, on the same
    factorisation, in an inner product in which ``OP`` is self-adjoint:

    * B positive semi-definite (a mass: vibration): Lanczos in the B inner product (ARPACK's
      mode 3, shift-invert);
    * else Arnoldi, as for a non-symmetric problem.  (Buckling's indefinite B would need Lanczos
      in the ``A - sigma B`` inner product, ARPACK's mode 2 or 4; measured on a stiff column,
      EA / EI = 1e7, its Ritz values settled 4e-7 from Arnoldi's and it needs two more products
      per step: Arnoldi serves there.)

    Lanczos' vectors are orthogonal in that inner product also inside a multiple eigenvalue (a
    free beam's six rigid-body modes), where Arnoldi may return one vector twice, and each of its
    steps costs less.  Everything runs in the system's ordering (no permutation per product), the
    products with B by the band kernels (:meth:`SystemMatrix.product`), the first solve checked by
    its backward error (the others trust it).  ``factorization``: a kept factorisation of ``A -
    sigma B`` to use (a driver that has one already); ``semidefinite``: whether B is positive
    semi-definite, where the caller knows it (a mass: True; a geometric stiffness: False; None:
    tested).  ``tol`` is ARPACK's relative accuracy of
    the Ritz values (0: machine precision; default :data:`TOL`).  Raises ``ValueError`` if ``n`` is not below the number
    of DOFs, ``numpy.linalg.LinAlgError`` if ``sigma`` is itself an eigenvalue (choose another)."""
    ndof = A.shape[0]
    n = int(n)
    if not 1 <= n < ndof - 1:
        raise ValueError(f"the number of eigenpairs must be between 1 and {ndof - 2}, got {n}")
    complex_shift = isinstance(sigma, complex) and sigma.imag != 0.0
    if complex_shift:
        raise ValueError("a complex shift is not supported; give a real sigma")
    sigma = float(np.real(sigma))
    system = A.system
    Bc = B.ordered_csr()

    def Bproduct(x):
        return Bc @ x

    lu = factorization or (A.combined(B, 1.0, -sigma).factor() if sigma else A.factor())
    checked = []

    def solve(x):  # the first solve checked (backward error), the others trust it
        out = lu.solve_ordered(np.array(x, dtype=float).reshape(ndof, -1), check=not checked)
        checked.append(True)
        return out.reshape(np.shape(x))

    v0 = Bproduct(np.random.default_rng(seed).uniform(0.5, 1.5, ndof))  # nothing on fixed DOFs
    if not np.any(v0):
        raise ValueError("B is zero: there is no eigenproblem")
    k = min(n, ndof - 2)
    ncv = ncv or min(ndof - 1, max(2 * k + 1, 20))

    def operator(matvec):
        return LinearOperator((ndof, ndof), matvec=matvec, dtype=float)

    if symmetric and (semidefinite if semidefinite is not None else _semidefinite(B, v0)):
        # mode 3, in the B inner product
        Bop = operator(Bproduct)
        lam, vec = eigsh(Bop, k=k, M=Bop, sigma=sigma, which="LM", v0=v0, tol=tol, ncv=ncv, OPinv=operator(solve),
                         mode="normal")
        # eigsh's A enters only through OPinv = (A - sigma B)^-1 in mode 3; the values it returns
        # are sigma + 1 / nu of the Lanczos Ritz values nu, whatever the first operand
    else:
        mu, vec = eigs(operator(lambda x: solve(Bproduct(x))), k=k, which="LM", v0=v0, tol=tol, ncv=ncv)
        keep = mu != 0
        mu, vec = mu[keep], vec[:, keep]
        lam = sigma + 1.0 / mu
        if np.all(np.abs(lam.imag) <= 1e-10 * np.maximum(np.abs(lam.real), 1e-300)):
            lam = lam.real
            # a real eigenvector comes out of ARPACK times an arbitrary complex phase: rotate it back
            phase = np.exp(-1j * np.angle(vec[np.argmax(np.abs(vec), axis=0), np.arange(vec.shape[1])]))
            vec = (vec * phase).real
    order = np.argsort(np.abs(lam - sigma), kind="stable")
    lam, vec = lam[order], vec[:, order]
    vec = system.expand_ties(np.take(vec, system.node_order, axis=0))  # node order; ties: masters' values
    big = vec[np.argmax(np.abs(vec), axis=0), np.arange(vec.shape[1])]
    return lam, vec / big


def _semidefinite(B: SystemMatrix, x) -> bool:
    """Whether the symmetric B is positive semi-definite, as a mass matrix is: its diagonal blocks
    (the nodes' own) have no negative eigenvalue and ``x^T B x >= 0`` for a positive vector --
    necessary conditions, enough to tell a mass (a sum of element masses, each semi-definite)
    from a geometric stiffness, whose diagonal blocks are indefinite."""
    bw = B.system.block_bandwidth
    D = B.blocks[:, bw]
    if D.size and np.linalg.eigvalsh(0.5 * (D + np.swapaxes(D, -1, -2))).min() < -1e-12 * max(np.abs(D).max(), 1e-300):
        return False
    return float(np.dot(x, B.ordered_csr() @ x)) >= 0.0


def quadratic_pairs(K: SystemMatrix, C: SystemMatrix | None, M: SystemMatrix, n: int, sigma: float | complex = 0.0,
                    tol: float = 0.0, seed: int = 0, ncv: int | None = None, start=None):
    """The ``n`` eigenpairs of the quadratic problem ``(K + s C + s^2 M) phi = 0`` nearest the real
    shift ``sigma``, sorted by distance from it: (values s (n,) complex, vectors (ndof, n) complex
    in node order, each scaled to unit largest entry).

    The first-order (state-space) form ``A z = s B z``, ``z = [phi; s phi]``, ``A = [[0, I],
    [-K, -C]]``, ``B = [[I, 0], [0, M]]`` (Tisseur & Meerbergen 2001, sec. 3.4), by shift-invert
    as in :func:`eigen_pairs`: ``OP = (A - sigma B)^-1 B`` applied to ``[b1; b2]`` is ``x = -(K +
    sigma C + sigma^2 M)^-1 (M b2 + (C + sigma M) b1)``, ``y = b1 + sigma x`` -- one kept
    :class:`~gebeam.linalg.Factorization` of ``K + sigma C + sigma^2 M``, a combination of
    system matrices, so the band factorisation serves as it does for the linear problem.  The
    rows of C and M on fixed DOFs are zero, so OP is nilpotent there (``mu = 0``: never among the
    largest).  ``C = None``: no velocity operator.  A real problem's complex eigenvalues come in
    conjugate pairs; both are returned.  A complex ``sigma`` (the modes near a frequency omega:
    ``sigma = i omega``) is factorised by SuperLU instead (the band factorisation is real).
    ``start``: displacement shapes (ndof, k) to start the
    Arnoldi iteration from (their sum), e.g. the modes of a nearby problem in a sweep."""
    ndof = K.shape[0]
    n = int(n)
    if not 1 <= n < 2 * ndof - 1:
        raise ValueError(f"the number of eigenpairs must be between 1 and {2 * ndof - 2}, got {n}")
    complex_shift = np.iscomplexobj(sigma) and np.imag(sigma) != 0.0
    sigma = complex(sigma) if complex_shift else float(np.real(sigma))
    Mcsr = M.tocsr()
    free = np.ones(ndof)
    free[np.asarray(K.system.fixed_by_node).reshape(-1)] = 0.0
    Ccsr = C.tocsr() if C is not None else None
    CsM = (Ccsr + sigma * Mcsr) if Ccsr is not None else sigma * Mcsr
    if complex_shift:
        # a complex shift (modes near a frequency, s = i omega): K + sigma C + sigma^2 M is complex,
        # which the band factorisation does not hold; SuperLU factorises it (node order)
        from scipy.sparse.linalg import splu

        Kc = K.tocsr()
        A = (Kc + (sigma * Ccsr if Ccsr is not None else 0 * Kc) + (sigma * sigma) * Mcsr).tocsc()
        slu = splu(A)

        def solve(b, check):
            return slu.solve(b.astype(complex))
    else:
        A = K
        if C is not None and sigma:
            A = A + sigma * C
        if sigma:
            A = A + (sigma * sigma) * M
        lu = A.factor()

        def solve(b, check):
            return lu.solve(b, check=check)

    checked = []

    def op(z):
        b1, b2 = z[:ndof] * free, z[ndof:]
        x = -solve(Mcsr @ b2 + CsM @ b1, not checked)  # the first solve checked
        checked.append(True)
        return np.concatenate([x, b1 + sigma * x])

    OP = LinearOperator((2 * ndof, 2 * ndof), matvec=op, dtype=complex if complex_shift else float)
    rng = np.random.default_rng(seed)
    v0 = np.concatenate([free * rng.uniform(0.5, 1.5, ndof), Mcsr @ rng.uniform(0.5, 1.5, ndof)])
    if start is not None:  # the nearby modes' displacements, the velocities of a random start
        x0 = np.real(np.asarray(start).reshape(ndof, -1)).sum(axis=1) * free
        if np.any(x0):
            v0[:ndof] = x0 / np.abs(x0).max()
    k = min(n, 2 * ndof - 2)
    ncv = ncv or min(2 * ndof - 1, max(2 * k + 1, 20))
    mu, vec = eigs(OP, k=k, which="LM", v0=v0, tol=tol, ncv=ncv)
    keep = mu != 0
    mu, vec = mu[keep], vec[:ndof, keep]
    s = sigma + 1.0 / mu
    order = np.argsort(np.abs(s - sigma), kind="stable")
    s, vec = s[order], vec[:, order]
    big = vec[np.argmax(np.abs(vec), axis=0), np.arange(vec.shape[1])]
    return s, vec / big
