"""Block band LU of the tangent: 6x6 node blocks, pivoting inside the diagonal blocks only.

The tangent's band (LAPACK ``gbsv`` storage, ``ab[kl + ku + i - j, j] = K[i, j]``) couples the
6 DOFs of a node with those of nodes at most ``m`` positions away in the node ordering, and
``kl = ku = 6 m + 5``.  As a matrix of 6x6 blocks it is block banded with ``m`` blocks either side
of the diagonal: for a beam meshed in sequence (and quadratic elements once their interior nodes
are condensed) block tridiagonal.  Block Gaussian elimination on that structure (Golub & Van Loan,
Matrix Computations, sec. 4.5: block tridiagonal and block banded LU) costs per node one 6x6 LU,
``m`` solves with 6 right-hand sides and ``m^2`` 6x6 products, about 430 (m^2 + m) flops, where
LAPACK's ``gbtrf`` with partial pivoting over the whole band does 2 kl (kl + ku) per column,
about 860 m^2 + 1440 m per node, and fills rows it then has to read back.

Elimination without pivoting between blocks is backward stable when the pivot blocks stay well
conditioned (block diagonally dominant matrices, symmetric positive definite ones: the dynamic
tangent ``M / (beta h^2) + K`` near equilibrium); it can break down where partial pivoting would
not (an indefinite static tangent whose leading blocks are nearly singular).  So every solution is
checked a posteriori: the residual ``|b - A x|`` is computed from the untouched band, and its
normwise backward error ``max|b - A x| / max(|A| |x| + |b|)`` (Oettli & Prager 1964) must not
exceed ``BACKWARD_ERROR``, else the caller solves again with LAPACK's pivoted ``gbsv``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Accepted normwise backward error of a block-LU solution.  A backward-stable solve in double
# precision gives about eps times the number of terms summed per row (at most 2 kl + 1 = 12 m + 11
# here): ~1e-14 for the bandwidths met in practice.  1e-11 leaves three orders of magnitude for
# moderate growth in the pivot blocks and still catches a breakdown, whose error is O(1).
BACKWARD_ERROR = 1e-11


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _lu6(D, p):
    """LU with partial pivoting of a 6x6 block in place (rows swapped in D, ``p[k]`` the row
    exchanged with k); returns False if a pivot is exactly zero."""
    for k in range(6):
        q = k
        big = abs(D[k, k])
        for i in range(k + 1, 6):
            if abs(D[i, k]) > big:
                big = abs(D[i, k])
                q = i
        p[k] = q
        if big == 0.0:
            return False
        if q != k:
            for j in range(6):
                t = D[k, j]
                D[k, j] = D[q, j]
                D[q, j] = t
        inv = 1.0 / D[k, k]
        for i in range(k + 1, 6):
            D[i, k] *= inv
            f = D[i, k]
            for j in range(k + 1, 6):
                D[i, j] -= f * D[k, j]
    return True


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _lu6_solve(D, p, B, nc):
    """B[:, :nc] <- D^-1 B[:, :nc] with D, p from :func:`_lu6`."""
    for k in range(6):
        q = p[k]
        if q != k:
            for c in range(nc):
                t = B[k, c]
                B[k, c] = B[q, c]
                B[q, c] = t
    for k in range(6):
        for i in range(k + 1, 6):
            f = D[i, k]
            for c in range(nc):
                B[i, c] -= f * B[k, c]
    for k in range(5, -1, -1):
        inv = 1.0 / D[k, k]
        for c in range(nc):
            acc = B[k, c]
            for j in range(k + 1, 6):
                acc -= D[k, j] * B[j, c]
            B[k, c] = acc * inv


@njit(cache=True)
def solve(ab, kl, ku, m, b, W, piv, x):
    """Solve ``A x = b`` for the band matrix ``A`` of the first ``6 nn`` columns of ``ab``
    (``nn = x.size // 6`` nodes, node bandwidth ``m``, ``kl = ku = 6 m + 5``) by block LU.
    ``W`` (nn, 2m + 1, 6, 6) and ``piv`` (nn, 6) are work arrays, ``ab`` and ``b`` are left as
    they are.  Returns the normwise backward error of ``x`` (infinite after a breakdown): the
    caller accepts ``x`` only if it is at most :data:`BACKWARD_ERROR`."""
    nn = x.size // 6
    d0 = kl + ku
    # the blocks: W[k, m + d] = A[node k, node k + d] (those outside the matrix are never read)
    for k in range(nn):
        for d in range(max(-m, -k), min(m, nn - 1 - k) + 1):
            blk = W[k, m + d]
            for j in range(6):
                col = 6 * (k + d) + j
                off = d0 + 6 * k - col
                for i in range(6):
                    blk[i, j] = ab[off + i, col]
    # right-looking block elimination: D_k = P L U; G_kj = D_k^-1 A_kj; A_ij -= A_ik G_kj
    for k in range(nn):
        Dk = W[k, m]
        if not _lu6(Dk, piv[k]):
            return np.inf
        for j in range(1, m + 1):
            if k + j < nn:
                _lu6_solve(Dk, piv[k], W[k, m + j], 6)
        for i in range(1, m + 1):
            if k + i >= nn:
                break
            L = W[k + i, m - i]
            for j in range(1, m + 1):
                if k + j >= nn:
                    break
                G = W[k, m + j]
                T = W[k + i, m + j - i]
                for r in range(6):
                    for s in range(6):
                        f = L[r, s]
                        for c in range(6):
                            T[r, c] -= f * G[s, c]
    # forward: y_k = D_k^-1 (b_k - sum_i A_k,k-i y_k-i); back: x_k = y_k - sum_j G_k,k+j x_k+j
    y = np.empty((6, 1))
    for k in range(nn):
        for r in range(6):
            acc = b[6 * k + r]
            for i in range(1, m + 1):
                if k - i < 0:
                    break
                L = W[k, m - i]
                for s in range(6):
                    acc -= L[r, s] * x[6 * (k - i) + s]
            y[r, 0] = acc
        _lu6_solve(W[k, m], piv[k], y, 1)
        for r in range(6):
            x[6 * k + r] = y[r, 0]
    for k in range(nn - 1, -1, -1):
        for r in range(6):
            acc = x[6 * k + r]
            for j in range(1, m + 1):
                if k + j >= nn:
                    break
                G = W[k, m + j]
                for s in range(6):
                    acc -= G[r, s] * x[6 * (k + j) + s]
            x[6 * k + r] = acc
    # a-posteriori check on the untouched band, block row by block row (the 6 rows' sums in
    # registers): max|b - A x| / max(|A| |x| + |b|)
    num = 0.0
    den = 0.0
    res = np.empty(6)
    mag = np.empty(6)
    for k in range(nn):
        for r in range(6):
            res[r] = b[6 * k + r]
            mag[r] = abs(b[6 * k + r])
        for d in range(max(-m, -k), min(m, nn - 1 - k) + 1):
            for j in range(6):
                col = 6 * (k + d) + j
                off = d0 + 6 * k - col
                xj = x[col]
                for r in range(6):
                    t = ab[off + r, col] * xj
                    res[r] -= t
                    mag[r] += abs(t)
        for r in range(6):
            a = abs(res[r])
            if not a <= num:
                if a != a:  # NaN
                    return np.inf
                num = a
            if mag[r] > den:
                den = mag[r]
    return num / den if den > 0.0 else 0.0
