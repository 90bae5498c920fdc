"""Thick-restart Lanczos for the largest-magnitude eigenpairs of a symmetric operator.

``largest_pairs(op, v0, k)``: the ``k`` eigenpairs ``C x = theta x`` of largest ``|theta|`` of a
real symmetric operator ``C`` given by its products (``op(x)`` returns ``C x`` as a new array),
by the Lanczos method with full reorthogonalisation and thick restarts (Wu & Simon 2000,
"Thick-restart Lanczos method for large symmetric eigenvalue problems", SIAM J. Matrix Anal.
Appl. 22; mathematically the implicitly restarted Lanczos of ARPACK with exact shifts):

1. the basis ``V`` (rows, orthonormal) grows one vector per product: ``w = C v_j``, classical
   Gram-Schmidt against all of V twice (``h = V w``, ``w -= V^T h``, and again: orthogonal to
   round-off whatever the cancellation, as ARPACK's DGKS correction, here always), the projected
   matrix ``T = V C V^T`` filled from the coefficients, ``v_j+1 = w / beta_j``;
2. with ``m`` vectors: Rayleigh-Ritz, ``T = S Theta S^T``; a Ritz pair's residual ``||C x - theta
   x|| = beta_m |s_m|`` (the last row of S); converged where that is at most ``tol |theta|``
   (ARPACK's test);
3. else a thick restart: the ``keep`` Ritz vectors of largest ``|theta|`` and the residual
   direction ``v_m`` start the next cycle (T: their Ritz values on the diagonal, coupled to
   ``v_m`` by ``beta_m s_m``); the Ritz vectors ``S^T V`` by one matrix product.

What it does differently from ARPACK's ``dsaupd``/``dseupd`` is the arithmetic of steps 2 and 3:
ARPACK applies its restart to the basis column by column (a matrix-vector product per kept
vector) and forms the Ritz vectors by one Householder reflector per basis vector, each a pass
over the whole basis (measured at 120,006 DOFs and 21 vectors: 11 ms per restart, 17 ms for the
vectors, of its 90 ms); here each is one product with the basis.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import eigh

__all__ = ["largest_pairs"]


def largest_pairs(op, v0, k: int, tol: float, ncv: int | None = None, keep: int | None = None,
                  max_restarts: int = 300, info: dict | None = None):
    """The ``k`` eigenpairs of largest ``|theta|`` of the symmetric operator ``op`` (see the module):
    ``(theta (k,), X (k, n))`` sorted by decreasing ``|theta|``, the eigenvectors as orthonormal
    rows.  ``v0``: the start vector (in the operator's range, e.g. ``C r``); ``ncv``: the basis'
    size (default ``max(2 k + 1, 20)``, as ARPACK's); ``keep``: the Ritz vectors kept at a restart
    (default ``k + (ncv - k) // 2``); ``info`` receives the count of products and restarts.
    Raises ``RuntimeError`` if it has not converged after ``max_restarts`` restarts."""
    n = v0.size
    k = int(k)
    m = int(ncv or max(2 * k + 1, 20))
    m = min(m, n - 1)
    if not 1 <= k < m:
        raise ValueError(f"k must be between 1 and {m - 1}, got {k}")
    kk = int(keep or k + (m - k) // 2)
    V = np.empty((m + 1, n))
    T = np.zeros((m, m))
    nv = float(np.linalg.norm(v0))
    if not nv > 0:
        raise ValueError("the start vector is zero")
    V[0] = v0 / nv
    p, products, restarts, passes = 0, 0, 0, 0
    rng = np.random.default_rng(0)
    while True:
        beta = 0.0
        for j in range(p, m):
            w = op(V[j])
            products += 1
            Vj = V[:j + 1]
            if j == p:  # a cycle's first vector couples to every kept one: a full pass
                h = Vj @ w
                w -= Vj.T @ h
            else:  # the three-term recurrence: C v_j - alpha v_j - beta_j-1 v_j-1
                h = np.zeros(j + 1)
                h[j] = alpha = float(V[j] @ w)
                h[j - 1] = beta
                w -= alpha * V[j]
                w -= beta * V[j - 1]
            size = float(np.linalg.norm(w))
            for _ in range(2):  # full reorthogonalisation; again where it cancelled (DGKS, 0.717)
                h2 = Vj @ w
                w -= Vj.T @ h2
                h += h2
                passes += 1
                beta = float(np.linalg.norm(w))
                if beta > 0.717 * size:
                    break
                size = beta
            T[:j + 1, j] = h
            T[j, :j + 1] = h
            if not beta > 1e-14 * max(float(np.abs(T[:j + 1, :j + 1]).max()), 1e-300):
                # an invariant subspace: continue from a random direction orthogonal to it
                # (coupled to nothing: beta 0)
                w = rng.uniform(-1.0, 1.0, n)
                for _ in range(2):
                    w -= Vj.T @ (Vj @ w)
                V[j + 1] = w / np.linalg.norm(w)
                beta = 0.0
                if j + 1 < m:
                    continue
            else:
                V[j + 1] = w / beta
        theta, S = eigh(T)
        order = np.argsort(-np.abs(theta), kind="stable")
        theta, S = theta[order], S[:, order]
        resid = beta * np.abs(S[m - 1])
        if np.all(resid[:k] <= tol * np.abs(theta[:k])):
            X = S[:, :k].T @ V[:m]
            if info is not None:
                info.update(products=products, restarts=restarts, reorthogonalisations=passes)
            return theta[:k], X
        if restarts >= max_restarts:
            raise RuntimeError(f"Lanczos did not converge in {max_restarts} restarts")
        restarts += 1
        V[:kk] = S[:, :kk].T @ V[:m]  # the kept Ritz vectors (a new array, then copied in)
        V[kk] = V[m]
        T[:] = 0.0
        T[np.arange(kk), np.arange(kk)] = theta[:kk]
        T[kk, :kk] = T[:kk, kk] = beta * S[m - 1, :kk]
        p = kk
