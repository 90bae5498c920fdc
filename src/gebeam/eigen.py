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
from scipy.sparse.linalg import LinearOperator, eigs

from .linalg import SystemMatrix

__all__ = ["eigen_pairs"]


def eigen_pairs(A: SystemMatrix, B: SystemMatrix, n: int, sigma: float | complex = 0.0, tol: float = 0.0,
                seed: int = 0, ncv: int | None = None):
    """The ``n`` eigenpairs of ``A phi = lambda B phi`` nearest ``sigma``, sorted by distance
    from it: (values (n,), vectors (ndof, n) in node order, each scaled to unit largest entry).

    Values and vectors are real where the problem is real-symmetric (imaginary parts below
    round-off are dropped), complex otherwise.  ``tol`` is ARPACK's relative accuracy of the
    Ritz values (0: machine precision).  Raises ``ValueError`` if ``n`` is not below the number
    of DOFs, ``numpy.linalg.LinAlgError`` if ``sigma`` is itself an eigenvalue (choose another)."""
    ndof = A.shape[0]
    n = int(n)
    if not 1 <= n < ndof - 1:
        raise ValueError(f"the number of eigenpairs must be between 1 and {ndof - 2}, got {n}")
    complex_shift = isinstance(sigma, complex) and sigma.imag != 0.0
    if complex_shift:
        raise ValueError("a complex shift is not supported; give a real sigma")
    sigma = float(np.real(sigma))
    lu = (A - sigma * B).factor() if sigma else A.factor()
    Bcsr = B.tocsr()

    def op(x):
        return lu.solve(Bcsr @ x)

    OP = LinearOperator((ndof, ndof), matvec=op, dtype=float)
    v0 = Bcsr @ np.random.default_rng(seed).uniform(0.5, 1.5, ndof)  # nothing on fixed DOFs
    if not np.any(v0):
        raise ValueError("B is zero: there is no eigenproblem")
    k = min(n, ndof - 2)
    ncv = ncv or min(ndof - 1, max(2 * k + 1, 20))
    mu, vec = eigs(OP, k=k, which="LM", v0=v0, tol=tol, ncv=ncv)
    keep = mu != 0
    mu, vec = mu[keep], vec[:, keep]
    lam = sigma + 1.0 / mu
    order = np.argsort(np.abs(lam - sigma), kind="stable")
    lam, vec = lam[order], vec[:, order]
    if np.all(np.abs(lam.imag) <= 1e-10 * np.maximum(np.abs(lam.real), 1e-300)):
        lam = lam.real
        # a real eigenvector comes out of ARPACK times an arbitrary complex phase: rotate it back
        phase = np.exp(-1j * np.angle(vec[np.argmax(np.abs(vec), axis=0), np.arange(vec.shape[1])]))
        vec = (vec * phase).real
    big = vec[np.argmax(np.abs(vec), axis=0), np.arange(vec.shape[1])]
    return lam, vec / big
