"""Block band LU of the tangent: 6x6 node blocks, pivoting inside the diagonal blocks only.

The tangent couples the 6 DOFs of a node with those of nodes at most ``m`` positions away in the
node ordering: as a matrix of 6x6 blocks it is block banded with ``m`` blocks either side of the
diagonal, stored by block rows, ``K[k, m + d]`` the block of node rows k and node columns k + d
(array (nodes, 2m + 1, 6, 6), every block contiguous).  A beam meshed in sequence (and quadratic
elements once their interior nodes are condensed) is block tridiagonal.  Block Gaussian
elimination on that structure (Golub & Van Loan, Matrix Computations, sec. 4.5: block tridiagonal
and block banded LU) costs per node one 6x6 LU, ``m`` solves with 6 right-hand sides and ``m^2``
6x6 products, about 430 (m^2 + m) flops, where LAPACK's ``gbtrf`` with partial pivoting over the
whole band (half-widths ``kl = ku = 6 m + 5``) does 2 kl (kl + ku) per column, about
860 m^2 + 1440 m per node, and fills rows it then has to read back.

Elimination without pivoting between blocks is backward stable when the pivot blocks stay well
conditioned (block diagonally dominant matrices, symmetric positive definite ones: the dynamic
tangent ``M / (beta h^2) + K`` near equilibrium); it can break down where partial pivoting would
not (an indefinite static tangent whose leading blocks are nearly singular).  So every solution is
checked a posteriori: the residual ``|b - A x|`` is computed from the untouched blocks, and its
normwise backward error ``max|b - A x| / max(|A| |x| + |b|)`` (Oettli & Prager 1964) must not
exceed ``BACKWARD_ERROR``, else the caller solves again with LAPACK's pivoted ``gbsv``
(:func:`to_lapack` gives its band storage).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Accepted normwise backward error of a block-LU solution.  A backward-stable solve in double
# precision gives about eps times the number of terms summed per row (6 (2 m + 1) = 12 m + 6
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
    """B[:, :nc] <- D^-1 B[:, :nc] with D, p from :func:`_lu6`.  Called with literal counts (1 and
    6): numba compiles one copy for each, with constant loop bounds -- less compile time in all
    than one copy with a run-time count, which LLVM versions for vectorisation."""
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


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _lu6_solve_block(D, p, B):
    """``B <- D^-1 B`` for one 6x6 block ``B`` (D, p from :func:`_lu6`): the operations of
    ``_lu6_solve(D, p, B, 6)`` in the same order on every entry (so the same result, bit for bit),
    but column by column with the column in registers and the factors loaded once, and columns
    that are zero skipped (they stay zero: a fixed DOF's column, or a block outside the sparsity
    of the mesh, such as an uncondensed interior node's coupling two nodes away).  Returns
    whether any column is nonzero."""
    for k in range(6):
        q = p[k]
        if q != k:
            for c in range(6):
                t = B[k, c]
                B[k, c] = B[q, c]
                B[q, c] = t
    l10, l20, l30, l40, l50 = D[1, 0], D[2, 0], D[3, 0], D[4, 0], D[5, 0]
    l21, l31, l41, l51 = D[2, 1], D[3, 1], D[4, 1], D[5, 1]
    l32, l42, l52 = D[3, 2], D[4, 2], D[5, 2]
    l43, l53, l54 = D[4, 3], D[5, 3], D[5, 4]
    u01, u02, u03, u04, u05 = D[0, 1], D[0, 2], D[0, 3], D[0, 4], D[0, 5]
    u12, u13, u14, u15 = D[1, 2], D[1, 3], D[1, 4], D[1, 5]
    u23, u24, u25 = D[2, 3], D[2, 4], D[2, 5]
    u34, u35, u45 = D[3, 4], D[3, 5], D[4, 5]
    i0, i1, i2 = 1.0 / D[0, 0], 1.0 / D[1, 1], 1.0 / D[2, 2]
    i3, i4, i5 = 1.0 / D[3, 3], 1.0 / D[4, 4], 1.0 / D[5, 5]
    nonzero = False
    for c in range(6):
        b0, b1, b2, b3, b4, b5 = B[0, c], B[1, c], B[2, c], B[3, c], B[4, c], B[5, c]
        if b0 == 0.0 and b1 == 0.0 and b2 == 0.0 and b3 == 0.0 and b4 == 0.0 and b5 == 0.0:
            continue
        nonzero = True
        b1 -= l10 * b0  # forward: the unit lower factor, column k = 0 .. 4 in turn
        b2 -= l20 * b0
        b3 -= l30 * b0
        b4 -= l40 * b0
        b5 -= l50 * b0
        b2 -= l21 * b1
        b3 -= l31 * b1
        b4 -= l41 * b1
        b5 -= l51 * b1
        b3 -= l32 * b2
        b4 -= l42 * b2
        b5 -= l52 * b2
        b4 -= l43 * b3
        b5 -= l53 * b3
        b5 -= l54 * b4
        b5 = b5 * i5  # back: row k = 5 .. 0, the row's sum left to right, times 1 / U_kk
        b4 = (b4 - u45 * b5) * i4
        b3 = ((b3 - u34 * b4) - u35 * b5) * i3
        b2 = (((b2 - u23 * b3) - u24 * b4) - u25 * b5) * i2
        b1 = ((((b1 - u12 * b2) - u13 * b3) - u14 * b4) - u15 * b5) * i1
        b0 = (((((b0 - u01 * b1) - u02 * b2) - u03 * b3) - u04 * b4) - u05 * b5) * i0
        B[0, c], B[1, c], B[2, c], B[3, c], B[4, c], B[5, c] = b0, b1, b2, b3, b4, b5
    return nonzero


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _sub_product(T, L, G):
    """``T -= L G`` for 6x6 blocks, a row of T in registers (T, L and G are blocks of one array:
    a loop over T's entries in memory would store and reload them for every term), each entry's
    terms subtracted in the order of s as the plain triple loop does; zero entries of L (rows and
    columns of fixed DOFs) skipped: subtracting their zero products changes nothing."""
    for r in range(6):
        t0, t1, t2, t3, t4, t5 = T[r, 0], T[r, 1], T[r, 2], T[r, 3], T[r, 4], T[r, 5]
        for s in range(6):
            f = L[r, s]
            if f != 0.0:
                t0 -= f * G[s, 0]
                t1 -= f * G[s, 1]
                t2 -= f * G[s, 2]
                t3 -= f * G[s, 3]
                t4 -= f * G[s, 4]
                t5 -= f * G[s, 5]
        T[r, 0], T[r, 1], T[r, 2], T[r, 3], T[r, 4], T[r, 5] = t0, t1, t2, t3, t4, t5


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _copy_row(K, W, k):
    """W[k] <- K[k]: one block row (2m + 1 blocks of 6x6, contiguous)."""
    src = K[k]
    dst = W[k]
    for d in range(src.shape[0]):
        for i in range(6):
            for j in range(6):
                dst[d, i, j] = src[d, i, j]


@njit(cache=True, nogil=True)
def solve(K, m, b, W, piv, x):
    """Solve ``A x = b`` by block LU, ``A`` the first ``nn = x.size // 6`` block rows of the block
    band ``K`` (``K[k, m + d]`` the 6x6 block of node rows k, node columns k + d).  ``W`` (nn,
    2m + 1, 6, 6) and ``piv`` (nn, 6) are work arrays, ``K`` and ``b`` are left as they are.
    Returns the normwise backward error of ``x`` (infinite after a breakdown): the caller accepts
    ``x`` only if it is at most :data:`BACKWARD_ERROR`.

    One forward sweep copies a block row into ``W`` just before the elimination first touches it,
    factors it and does its forward substitution while the rows are in cache; the back substitution
    and the check are one sweep each."""
    nn = x.size // 6
    for k in range(min(m, nn)):
        _copy_row(K, W, k)
    # right-looking block elimination: D_k = P L U; G_kj = D_k^-1 A_kj; A_ij -= A_ik G_kj; with
    # the forward substitution y_k = D_k^-1 (b_k - sum_i A_k,k-i y_k-i), y kept in x (the blocks
    # A_k,k-i of row k are final once the steps before k are done)
    # (G_kj and the products with it are skipped where G_kj is zero: the blocks two nodes away of an
    # uncondensed quadratic element's interior node; see _lu6_solve_block and _sub_product, which
    # give the plain loops' results bit for bit)
    y = np.empty((6, 1))
    nonzero = np.zeros(m + 1, dtype=np.bool_)
    for k in range(nn):
        if k + m < nn:
            _copy_row(K, W, k + m)
        Dk = W[k, m]
        if not _lu6(Dk, piv[k]):
            return np.inf
        for r in range(6):
            acc = b[6 * k + r]
            for i in range(1, min(m, k) + 1):
                L = W[k, m - i]
                for s in range(6):
                    acc -= L[r, s] * x[6 * (k - i) + s]
            y[r, 0] = acc
        _lu6_solve(Dk, piv[k], y, 1)
        for r in range(6):
            x[6 * k + r] = y[r, 0]
        for j in range(1, m + 1):
            nonzero[j] = k + j < nn and _lu6_solve_block(Dk, piv[k], W[k, m + j])
        for i in range(1, m + 1):
            if k + i >= nn:
                break
            L = W[k + i, m - i]
            for j in range(1, m + 1):
                if nonzero[j]:
                    _sub_product(W[k + i, m + j - i], L, W[k, m + j])
    # back: x_k = y_k - sum_j G_k,k+j x_k+j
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
    # a-posteriori check on the untouched blocks, row by row (a row's two sums in registers, its
    # entries read in order): max|b - A x| / max(|A| |x| + |b|)
    num = 0.0
    den = 0.0
    for k in range(nn):
        d0, d1 = max(-m, -k), min(m, nn - 1 - k)
        for r in range(6):
            res = b[6 * k + r]
            mag = abs(res)
            for d in range(d0, d1 + 1):
                row = K[k, m + d, r]
                o = 6 * (k + d)
                for j in range(6):
                    t = row[j] * x[o + j]
                    res -= t
                    mag += abs(t)
            a = abs(res)
            if not a <= num:
                if a != a:  # NaN
                    return np.inf
                num = a
            if mag > den:
                den = mag
    return num / den if den > 0.0 else 0.0


# ---------------------------------------------------------------------------------------------
# The solve over the DOFs that are free at some node, where the others are fixed at every node of
# the band (a plane model: uz rx ry, k = 3 of 6 left).  The assembly leaves the rows and columns
# of fixed DOFs empty with a one on the diagonal (``System.finish``; the kernels skip them), so the
# matrix is, in a permuted order, the k x k block band of the free DOFs beside an identity: its
# solution is the compact system's on the free DOFs and ``x = b`` on the fixed ones.  The compact
# system's block LU with k x k pivot blocks costs (k / 6)^3 of the 6x6 one's flops, an eighth for
# k = 3.


# Every entry is read and written by its four indices (no block views): in a kernel this small
# the reference counting of a view, or of a call's array arguments, costs more than the
# arithmetic.  The helpers are inlined into the solve (numba's IR inlining), which passes the
# block size k as a constant for k = 3 (the plane models): its loops are then unrolled.


@njit(inline="always")
def _compact_lu3(W, i, m, piv):
    """:func:`_compact_lu` for k = 3, the block in registers: the same operations."""
    a00, a01, a02 = W[i, m, 0, 0], W[i, m, 0, 1], W[i, m, 0, 2]
    a10, a11, a12 = W[i, m, 1, 0], W[i, m, 1, 1], W[i, m, 1, 2]
    a20, a21, a22 = W[i, m, 2, 0], W[i, m, 2, 1], W[i, m, 2, 2]
    q = 0
    big = abs(a00)
    if abs(a10) > big:
        big = abs(a10)
        q = 1
    if abs(a20) > big:
        big = abs(a20)
        q = 2
    piv[i, 0] = q
    if big == 0.0:
        return False
    if q == 1:
        a00, a01, a02, a10, a11, a12 = a10, a11, a12, a00, a01, a02
    elif q == 2:
        a00, a01, a02, a20, a21, a22 = a20, a21, a22, a00, a01, a02
    inv = 1.0 / a00
    a10 *= inv
    a11 -= a10 * a01
    a12 -= a10 * a02
    a20 *= inv
    a21 -= a20 * a01
    a22 -= a20 * a02
    q = 1
    big = abs(a11)
    if abs(a21) > big:
        big = abs(a21)
        q = 2
    piv[i, 1] = q
    if big == 0.0:
        return False
    if q == 2:
        a10, a11, a12, a20, a21, a22 = a20, a21, a22, a10, a11, a12
    inv = 1.0 / a11
    a21 *= inv
    a22 -= a21 * a12
    piv[i, 2] = 2
    W[i, m, 0, 0], W[i, m, 0, 1], W[i, m, 0, 2] = a00, a01, a02
    W[i, m, 1, 0], W[i, m, 1, 1], W[i, m, 1, 2] = a10, a11, a12
    W[i, m, 2, 0], W[i, m, 2, 1], W[i, m, 2, 2] = a20, a21, a22
    return a22 != 0.0


@njit(inline="always")
def _compact_lu(W, i, m, piv, k):
    """LU with partial pivoting of the k x k pivot block ``W[i, m]`` in place (``piv[i, c]`` the
    row exchanged with c), as :func:`_lu6`; returns False if a pivot is exactly zero."""
    if k == 3:
        return _compact_lu3(W, i, m, piv)
    for c in range(k):
        q = c
        big = abs(W[i, m, c, c])
        for r in range(c + 1, k):
            if abs(W[i, m, r, c]) > big:
                big = abs(W[i, m, r, c])
                q = r
        piv[i, c] = q
        if big == 0.0:
            return False
        if q != c:
            for j in range(k):
                t = W[i, m, c, j]
                W[i, m, c, j] = W[i, m, q, j]
                W[i, m, q, j] = t
        inv = 1.0 / W[i, m, c, c]
        for r in range(c + 1, k):
            W[i, m, r, c] *= inv
            f = W[i, m, r, c]
            for j in range(c + 1, k):
                W[i, m, r, j] -= f * W[i, m, c, j]
    return True


@njit(inline="always")
def _compact_lu_solve(W, i, m, piv, y, o, k):
    """``y[o:o + k] <- D_i^-1 y[o:o + k]`` with the LU of :func:`_compact_lu`."""
    for r in range(k):
        q = piv[i, r]
        if q != r:
            t = y[o + r]
            y[o + r] = y[o + q]
            y[o + q] = t
    for r in range(k):
        for s in range(r + 1, k):
            y[o + s] -= W[i, m, s, r] * y[o + r]
    for r in range(k - 1, -1, -1):
        acc = y[o + r]
        for s in range(r + 1, k):
            acc -= W[i, m, r, s] * y[o + s]
        y[o + r] = acc / W[i, m, r, r]


@njit(inline="always")
def _compact_lu_solve_block3(W, i, m, piv, e):
    """:func:`_compact_lu_solve_block` for k = 3, a column and the factors in registers: the same
    operations."""
    p0, p1 = piv[i, 0], piv[i, 1]
    l10, l20, l21 = W[i, m, 1, 0], W[i, m, 2, 0], W[i, m, 2, 1]
    u00, u01, u02 = W[i, m, 0, 0], W[i, m, 0, 1], W[i, m, 0, 2]
    u11, u12, u22 = W[i, m, 1, 1], W[i, m, 1, 2], W[i, m, 2, 2]
    for c in range(3):
        b0, b1, b2 = W[i, e, 0, c], W[i, e, 1, c], W[i, e, 2, c]
        if p0 == 1:
            b0, b1 = b1, b0
        elif p0 == 2:
            b0, b2 = b2, b0
        if p1 == 2:
            b1, b2 = b2, b1
        b1 -= l10 * b0
        b2 -= l20 * b0
        b2 -= l21 * b1
        b2 = b2 / u22
        b1 = (b1 - u12 * b2) / u11
        b0 = ((b0 - u01 * b1) - u02 * b2) / u00
        W[i, e, 0, c], W[i, e, 1, c], W[i, e, 2, c] = b0, b1, b2


@njit(inline="always")
def _compact_lu_solve_block(W, i, m, piv, e, k):
    """``W[i, e] <- D_i^-1 W[i, e]`` (k x k) with the LU of :func:`_compact_lu`."""
    if k == 3:
        _compact_lu_solve_block3(W, i, m, piv, e)
        return
    for c in range(k):
        for r in range(k):
            q = piv[i, r]
            if q != r:
                t = W[i, e, r, c]
                W[i, e, r, c] = W[i, e, q, c]
                W[i, e, q, c] = t
        for r in range(k):
            for s in range(r + 1, k):
                W[i, e, s, c] -= W[i, m, s, r] * W[i, e, r, c]
        for r in range(k - 1, -1, -1):
            acc = W[i, e, r, c]
            for s in range(r + 1, k):
                acc -= W[i, m, r, s] * W[i, e, s, c]
            W[i, e, r, c] = acc / W[i, m, r, r]


@njit(inline="always")
def _solve_compact(K, m, b, free, A, W, piv, y, x, k):
    """:func:`solve_compact` with the block size ``k`` (= free.size) given apart."""
    nn = x.size // 6
    for i in range(nn):  # gather the compact blocks into A (kept for the check) and W
        for d in range(max(-m, -i), min(m, nn - 1 - i) + 1):
            e = m + d
            for r in range(k):
                fr = free[r]
                for c in range(k):
                    v = K[i, e, fr, free[c]]
                    A[i, e, r, c] = v
                    W[i, e, r, c] = v
        for c in range(6):  # the fixed DOFs' rows: 1 x = b (the free ones overwritten below)
            x[6 * i + c] = b[6 * i + c]
    # right-looking block elimination with the forward substitution, as solve's:
    # D_i = P L U; y_i = D_i^-1 (b_i - sum_j L_i,i-j y_i-j); G_i,i+j = D_i^-1 A_i,i+j (skipped where
    # A_i,i+j is zero: an uncondensed interior node's blocks two nodes away); A_i+j,. -= L G
    for i in range(nn):
        if not _compact_lu(W, i, m, piv, k):
            return np.inf
        o = k * i
        for r in range(k):
            acc = b[6 * i + free[r]]
            for j in range(1, min(m, i) + 1):
                for s in range(k):
                    acc -= W[i, m - j, r, s] * y[o - k * j + s]
            y[o + r] = acc
        _compact_lu_solve(W, i, m, piv, y, o, k)
        for jj in range(1, m + 1):
            if i + jj >= nn:
                break
            e = m + jj
            nonzero = False
            for r in range(k):
                for c in range(k):
                    if W[i, e, r, c] != 0.0:
                        nonzero = True
            if not nonzero:
                continue
            _compact_lu_solve_block(W, i, m, piv, e, k)
            for j in range(1, m + 1):
                if i + j >= nn:
                    break
                el, et = m - j, m + jj - j
                for r in range(k):
                    for s in range(k):
                        f = W[i + j, el, r, s]
                        if f != 0.0:
                            for c in range(k):
                                W[i + j, et, r, c] -= f * W[i, e, s, c]
    for i in range(nn - 1, -1, -1):  # back: x_i = y_i - sum_j G_i,i+j x_i+j
        for r in range(k):
            acc = y[k * i + r]
            for j in range(1, m + 1):
                if i + j >= nn:
                    break
                o = k * (i + j)
                for s in range(k):
                    acc -= W[i, m + j, r, s] * y[o + s]
            y[k * i + r] = acc
    # the check on the compact system's untouched blocks, and the solution scattered
    num = 0.0
    den = 0.0
    for i in range(nn):
        d0, d1 = max(-m, -i), min(m, nn - 1 - i)
        for r in range(k):
            res = b[6 * i + free[r]]
            mag = abs(res)
            for d in range(d0, d1 + 1):
                o = k * (i + d)
                for c in range(k):
                    t = A[i, m + d, r, c] * y[o + c]
                    res -= t
                    mag += abs(t)
            a = abs(res)
            if not a <= num:
                if a != a:  # NaN
                    return np.inf
                num = a
            if mag > den:
                den = mag
            x[6 * i + free[r]] = y[k * i + r]
    return num / den if den > 0.0 else 0.0


@njit(cache=True, nogil=True)
def solve_compact(K, m, b, free, A, W, piv, y, x):
    """:func:`solve` over the DOFs ``free`` (k,) of every node alone (sorted, 0 < k < 6), the
    others fixed at every node: ``A`` and ``W`` (nn, 2m + 1, k, k), ``piv`` (nn, k) and ``y``
    (nn k) are work arrays (``A`` receives the compact blocks ``K[i, m + d][free][:, free]``,
    ``W`` their LU, ``y`` the compact solution); ``x = b`` on the other DOFs.  Returns the normwise
    backward error of the compact solution (the other DOFs' rows are solved exactly), infinite
    after a breakdown.  The caller makes sure that the rows and columns of the DOFs outside
    ``free`` are those of the identity (:attr:`gebeam.system.System.compact_solve`)."""
    k = free.size
    if k == 3:  # a plane model: the loops unrolled
        return _solve_compact(K, m, b, free, A, W, piv, y, x, 3)
    return _solve_compact(K, m, b, free, A, W, piv, y, x, k)


def entries(K, m, nn):
    """The entries of the first ``nn`` block rows and columns of the block band ``K`` as flat
    arrays ``(rows, cols, values)`` of the matrix they form (blocks outside it left out)."""
    k = np.arange(nn)[:, None, None, None]  # (block row, block, i, j)
    d = np.arange(-m, m + 1)[None, :, None, None]
    rows = 6 * k + np.arange(6)[None, None, :, None]
    cols = 6 * (k + d) + np.arange(6)[None, None, None, :]
    rows, cols = np.broadcast_arrays(rows, cols)
    inside = (cols >= 0) & (cols < 6 * nn)
    return rows[inside], cols[inside], K[:nn][inside]


def to_lapack(K, m, nn):
    """The first ``nn`` block rows and columns of the block band ``K`` in LAPACK ``gbsv`` storage:
    ``(ab, kl, ku)`` with ``kl = ku = 6 m + 5`` and ``ab[kl + ku + i - j, j] = A[i, j]`` (kl rows
    of room for ``gbtrf``'s fill-in)."""
    kl = ku = 6 * m + 5
    ab = np.zeros((2 * kl + ku + 1, 6 * nn), order="F")
    rows, cols, values = entries(K, m, nn)
    ab[kl + ku + rows - cols, cols] = values
    return ab, kl, ku


# ---------------------------------------------------------------------------------------------
# A factorisation kept for many right-hand sides (gebeam.linalg.Factorization): the same block
# elimination as :func:`solve`, split into the factorisation and the substitutions.


@njit(cache=True, nogil=True)
def factor(K, m, W, piv, P):
    """Block LU of the block band ``K`` (its first ``nn = W.shape[0]`` block rows) into ``W``:
    ``W[k, m]`` the LU of the pivot block D_k (row exchanges in ``piv[k]``), ``W[k, m - i]`` the
    eliminated lower blocks L_k,k-i and ``W[k, m + j]`` the upper blocks D_k^-1 U_k,k+j.  ``P``
    (nn, 6, 6) receives the pivot blocks D_k before their LU (the Schur complements, whose inertia
    is the matrix's for a symmetric one: Sylvester's law for ``A = L diag(D_k) L^T``).  ``K`` is
    left as it is.  Returns 0, or ``k + 1`` if the pivot block k is singular (a breakdown: block
    elimination without pivoting between blocks)."""
    nn = W.shape[0]
    for k in range(min(m, nn)):
        _copy_row(K, W, k)
    for k in range(nn):
        if k + m < nn:
            _copy_row(K, W, k + m)
        Dk = W[k, m]
        for i in range(6):
            for j in range(6):
                P[k, i, j] = Dk[i, j]
        if not _lu6(Dk, piv[k]):
            return k + 1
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
    return 0


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _solve_factored_1(W, piv, m, B):
    """:func:`solve_factored` for one right-hand side ``B`` (nn, 6, 1): the operations of the
    plain loops (each row's sum from 0 in order, then subtracted; ``_lu6_solve``'s row exchanges,
    unit lower and upper substitutions), in the same order, so the same result bit for bit, with a
    node's six unknowns in registers (through memory, every step of the substitutions' chain
    waited for a store and a reload)."""
    nn = B.shape[0]
    t = np.empty(6)
    for k in range(nn):
        Bk = B[k]
        b0, b1, b2, b3, b4, b5 = Bk[0, 0], Bk[1, 0], Bk[2, 0], Bk[3, 0], Bk[4, 0], Bk[5, 0]
        for i in range(1, min(m, k) + 1):
            L = W[k, m - i]
            Y = B[k - i]
            y0, y1, y2, y3, y4, y5 = Y[0, 0], Y[1, 0], Y[2, 0], Y[3, 0], Y[4, 0], Y[5, 0]
            b0 -= _dot6(L[0], y0, y1, y2, y3, y4, y5)
            b1 -= _dot6(L[1], y0, y1, y2, y3, y4, y5)
            b2 -= _dot6(L[2], y0, y1, y2, y3, y4, y5)
            b3 -= _dot6(L[3], y0, y1, y2, y3, y4, y5)
            b4 -= _dot6(L[4], y0, y1, y2, y3, y4, y5)
            b5 -= _dot6(L[5], y0, y1, y2, y3, y4, y5)
        D = W[k, m]
        p = piv[k]
        if p[0] != 0 or p[1] != 1 or p[2] != 2 or p[3] != 3 or p[4] != 4 or p[5] != 5:
            t[0], t[1], t[2], t[3], t[4], t[5] = b0, b1, b2, b3, b4, b5
            for kk in range(6):
                q = p[kk]
                if q != kk:
                    tmp = t[kk]
                    t[kk] = t[q]
                    t[q] = tmp
            b0, b1, b2, b3, b4, b5 = t[0], t[1], t[2], t[3], t[4], t[5]
        # unit lower, column by column as _lu6_solve
        b1 -= D[1, 0] * b0
        b2 -= D[2, 0] * b0
        b3 -= D[3, 0] * b0
        b4 -= D[4, 0] * b0
        b5 -= D[5, 0] * b0
        b2 -= D[2, 1] * b1
        b3 -= D[3, 1] * b1
        b4 -= D[4, 1] * b1
        b5 -= D[5, 1] * b1
        b3 -= D[3, 2] * b2
        b4 -= D[4, 2] * b2
        b5 -= D[5, 2] * b2
        b4 -= D[4, 3] * b3
        b5 -= D[5, 3] * b3
        b5 -= D[5, 4] * b4
        # upper, row by row from the last, the row's sum left to right, times 1 / U_kk
        b5 = b5 * (1.0 / D[5, 5])
        b4 = (b4 - D[4, 5] * b5) * (1.0 / D[4, 4])
        b3 = ((b3 - D[3, 4] * b4) - D[3, 5] * b5) * (1.0 / D[3, 3])
        b2 = (((b2 - D[2, 3] * b3) - D[2, 4] * b4) - D[2, 5] * b5) * (1.0 / D[2, 2])
        b1 = ((((b1 - D[1, 2] * b2) - D[1, 3] * b3) - D[1, 4] * b4) - D[1, 5] * b5) * (1.0 / D[1, 1])
        b0 = (((((b0 - D[0, 1] * b1) - D[0, 2] * b2) - D[0, 3] * b3) - D[0, 4] * b4) - D[0, 5] * b5) * (1.0 / D[0, 0])
        Bk[0, 0], Bk[1, 0], Bk[2, 0], Bk[3, 0], Bk[4, 0], Bk[5, 0] = b0, b1, b2, b3, b4, b5
    for k in range(nn - 1, -1, -1):
        Bk = B[k]
        b0, b1, b2, b3, b4, b5 = Bk[0, 0], Bk[1, 0], Bk[2, 0], Bk[3, 0], Bk[4, 0], Bk[5, 0]
        for j in range(1, m + 1):
            if k + j >= nn:
                break
            G = W[k, m + j]
            X = B[k + j]
            x0, x1, x2, x3, x4, x5 = X[0, 0], X[1, 0], X[2, 0], X[3, 0], X[4, 0], X[5, 0]
            b0 -= _dot6(G[0], x0, x1, x2, x3, x4, x5)
            b1 -= _dot6(G[1], x0, x1, x2, x3, x4, x5)
            b2 -= _dot6(G[2], x0, x1, x2, x3, x4, x5)
            b3 -= _dot6(G[3], x0, x1, x2, x3, x4, x5)
            b4 -= _dot6(G[4], x0, x1, x2, x3, x4, x5)
            b5 -= _dot6(G[5], x0, x1, x2, x3, x4, x5)
        Bk[0, 0], Bk[1, 0], Bk[2, 0], Bk[3, 0], Bk[4, 0], Bk[5, 0] = b0, b1, b2, b3, b4, b5


@njit(cache=True, inline="always", no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _dot6(row, x0, x1, x2, x3, x4, x5):
    """``sum_s row[s] x_s`` from 0, in order (the plain loop's sum)."""
    acc = 0.0
    acc += row[0] * x0
    acc += row[1] * x1
    acc += row[2] * x2
    acc += row[3] * x3
    acc += row[4] * x4
    acc += row[5] * x5
    return acc


@njit(cache=True, nogil=True)
def solve_factored(W, piv, m, B):
    """``B <- A^-1 B`` in place for ``B`` (nn, 6, nc): nc right-hand sides, with ``W``, ``piv``
    from :func:`factor`."""
    nn, nc = B.shape[0], B.shape[2]
    if nc == 1:  # an iterative eigensolver's one vector: constant loop bounds (unrolled)
        _solve_factored_1(W, piv, m, B)
        return
    for k in range(nn):  # forward: y_k = D_k^-1 (b_k - sum_i L_k,k-i y_k-i)
        Bk = B[k]
        for i in range(1, min(m, k) + 1):
            L = W[k, m - i]
            Y = B[k - i]
            for r in range(6):
                for s in range(6):
                    f = L[r, s]
                    for c in range(nc):
                        Bk[r, c] -= f * Y[s, c]
        _lu6_solve(W[k, m], piv[k], Bk, nc)
    for k in range(nn - 1, -1, -1):  # back: x_k = y_k - sum_j G_k,k+j x_k+j
        Bk = B[k]
        for j in range(1, m + 1):
            if k + j >= nn:
                break
            G = W[k, m + j]
            X = B[k + j]
            for r in range(6):
                for s in range(6):
                    f = G[r, s]
                    for c in range(nc):
                        Bk[r, c] -= f * X[s, c]


@njit(cache=True, nogil=True)
def backward_error(K, m, B, X):
    """The normwise backward error ``max|b - A x| / max(|A| |x| + |b|)`` (Oettli & Prager) of each
    column x of a solution ``X`` (nn, 6, nc) of ``A X = B``, ``A`` the first nn block rows of the
    block band ``K``, in one sweep; returns the largest (infinite if a residual is NaN)."""
    nn, nc = X.shape[0], X.shape[2]
    num = np.zeros(nc)
    den = np.zeros(nc)
    res = np.empty((6, nc))
    mag = np.empty((6, nc))
    for k in range(nn):
        Bk = B[k]
        for r in range(6):
            for c in range(nc):
                res[r, c] = Bk[r, c]
                mag[r, c] = abs(Bk[r, c])
        for d in range(max(-m, -k), min(m, nn - 1 - k) + 1):
            blk = K[k, m + d]
            Xd = X[k + d]
            for r in range(6):
                for s in range(6):
                    a = blk[r, s]
                    for c in range(nc):
                        t = a * Xd[s, c]
                        res[r, c] -= t
                        mag[r, c] += abs(t)
        for r in range(6):
            for c in range(nc):
                v = abs(res[r, c])
                if not v <= num[c]:
                    if v != v:
                        return np.inf
                    num[c] = v
                if mag[r, c] > den[c]:
                    den[c] = mag[r, c]
    worst = 0.0
    for c in range(nc):
        if den[c] > 0.0 and num[c] / den[c] > worst:
            worst = num[c] / den[c]
    return worst


# ---------------------------------------------------------------------------------------------
# A matrix in this storage (gebeam.linalg.SystemMatrix: the band with all node rows, the condensed
# interior nodes' included, and the condensed elements' couplings) as compressed sparse rows in
# the system's ordering, for the products of the eigensolvers' iterations.


@njit(cache=True, nogil=True)
def csr_arrays(K, m, conn, dof0, Kbi, Kib, indptr, indices, data):
    """The matrix of the block band ``K`` (all its block rows) and, where ``conn`` has elements,
    the condensed couplings ``Kbi``, ``Kib`` of one element group, in the system's ordering as
    compressed sparse rows: called with ``indptr`` (ndof + 1) zero and ``indices``, ``data``
    empty it counts each row's nonzero entries into ``indptr[1:]`` (run it per group, then
    ``cumsum``); called again with ``indptr`` the row starts and room in ``indices``, ``data``
    it fills them (``indptr[:-1]`` advanced to the rows' ends, the caller keeps a copy).  Only
    nonzero entries are kept: most of a mass matrix's and many of a stiffness' block entries are
    structural zeros, so the products run over less than half of the band."""
    nn = K.shape[0]
    count = indices.size == 0
    ne, nen = conn.shape
    m6 = 6 * (nen - 2) if ne else 0
    if m >= 0:  # the band (m < 0: the couplings alone)
        for k in range(nn):
            for r in range(6):
                row = 6 * k + r
                for d in range(max(-m, -k), min(m, nn - 1 - k) + 1):
                    for s in range(6):
                        a = K[k, m + d, r, s]
                        if a != 0.0:
                            if count:
                                indptr[row + 1] += 1
                            else:
                                p = indptr[row]
                                indices[p] = 6 * (k + d) + s
                                data[p] = a
                                indptr[row] = p + 1
    for e in range(ne):
        d0 = dof0[conn[e, 1]]
        for aa in range(2):
            da = dof0[conn[e, aa * (nen - 1)]]
            for i in range(6):
                for j in range(m6):
                    a = Kbi[e, 6 * aa + i, j]
                    b = Kib[e, j, 6 * aa + i]
                    if a != 0.0:
                        if count:
                            indptr[da + i + 1] += 1
                        else:
                            p = indptr[da + i]
                            indices[p] = d0 + j
                            data[p] = a
                            indptr[da + i] = p + 1
                    if b != 0.0:
                        if count:
                            indptr[d0 + j + 1] += 1
                        else:
                            p = indptr[d0 + j]
                            indices[p] = da + i
                            data[p] = b
                            indptr[d0 + j] = p + 1


@njit(cache=True, nogil=True)
def inverse_logdet(A, Ainv):
    """``Ainv[e] = A[e]^-1`` for a stack of small square matrices (a condensed group's interior
    blocks ``Kii``) by Gauss-Jordan elimination with partial pivoting, and the sign and the
    logarithm of the absolute value of the product of their determinants: ``(sign, logdet)``,
    sign 0.0 if one is singular (an exactly zero pivot; ``Ainv`` then incomplete).  One pass for
    what ``np.linalg.inv`` and ``np.linalg.slogdet`` did in two (40% of a factorisation)."""
    ne, n = A.shape[0], A.shape[1]
    W = np.empty((n, 2 * n))
    sign, logdet = 1.0, 0.0
    for e in range(ne):
        for i in range(n):
            for j in range(n):
                W[i, j] = A[e, i, j]
                W[i, n + j] = 1.0 if i == j else 0.0
        for k in range(n):
            q = k
            big = abs(W[k, k])
            for i in range(k + 1, n):
                if abs(W[i, k]) > big:
                    big = abs(W[i, k])
                    q = i
            if big == 0.0:
                return 0.0, -np.inf
            if q != k:
                sign = -sign
                for j in range(2 * n):
                    t = W[k, j]
                    W[k, j] = W[q, j]
                    W[q, j] = t
            d = W[k, k]
            if d < 0.0:
                sign = -sign
            logdet += np.log(abs(d))
            inv = 1.0 / d
            for j in range(2 * n):
                W[k, j] *= inv
            for i in range(n):
                if i != k:
                    f = W[i, k]
                    if f != 0.0:
                        for j in range(2 * n):
                            W[i, j] -= f * W[k, j]
        for i in range(n):
            for j in range(n):
                Ainv[e, i, j] = W[i, n + j]
    return sign, logdet


@njit(cache=True, nogil=True)
def band_asymmetry(K, m):
    """``(max |A - A^T|, max |A|)`` over the whole block band ``K`` in one pass, block (I, J)
    against the transpose of block (J, I) (no temporaries: the blocks of a large model are 30 MB)."""
    nn = K.shape[0]
    diff, big = 0.0, 0.0
    for k in range(nn):
        for d in range(max(-m, -k), min(m, nn - 1 - k) + 1):
            blk = K[k, m + d]
            tr = K[k + d, m - d]
            for r in range(6):
                for s in range(6):
                    a = abs(blk[r, s])
                    if a > big:
                        big = a
                    if d >= 0:
                        t = abs(blk[r, s] - tr[s, r])
                        if t > diff:
                            diff = t
    return diff, big


# ---------------------------------------------------------------------------------------------
# The symmetric positive definite case (gebeam.linalg.CholeskyFactor): the block LU above of a
# symmetric matrix is A = U^T D U (U unit upper with the blocks G_k,k+j = W[k, m + j], D the pivot
# blocks P_k), so with D_k = C_k C_k^T (Cholesky) A = F F^T, F = U^T C block lower: F_kk = C_k,
# F_k+j,k = H_k,j^T with H_k,j = C_k^T G_k,k+j.  F^-1 and F^-T are the two halves of a solve; the
# symmetric standard form F^-1 B F^-T of a pencil is what symmetric Lanczos needs.  C is stored
# with the reciprocals of its diagonal (the substitutions multiply).


@njit(cache=True, nogil=True)
def cholesky_blocks(A, L):
    """``L[e]`` the Cholesky factor (lower) of the symmetric part of each square block ``A[e]``,
    with the reciprocals of its diagonal on the diagonal.  Returns 0, or ``e + 1`` if block e is
    not positive definite (a pivot not above zero)."""
    ne, n = A.shape[0], A.shape[1]
    for e in range(ne):
        Ae, Le = A[e], L[e]
        for j in range(n):
            d = Ae[j, j]
            for s in range(j):
                d -= Le[j, s] * Le[j, s]
            if not d > 0.0:
                return e + 1
            cjj = np.sqrt(d)
            inv = 1.0 / cjj
            Le[j, j] = inv
            for i in range(j + 1, n):
                a = 0.5 * (Ae[i, j] + Ae[j, i])
                for s in range(j):
                    a -= Le[i, s] * Le[j, s]
                Le[i, j] = a * inv
            for i in range(j):
                Le[i, j] = 0.0
    return 0


@njit(cache=True, nogil=True)
def band_cholesky(P, W, m, C, H):
    """From the block LU of a symmetric band (``W``, ``P`` of :func:`factor`): ``C[k]`` the Cholesky
    factor of the pivot block P_k (:func:`cholesky_blocks`' storage) and ``H[k, j - 1] = C_k^T
    G_k,k+j`` (zero past the last row).  Returns 0, or ``k + 1`` if P_k is not positive definite
    (the matrix is not: Sylvester's law of inertia)."""
    nn = P.shape[0]
    bad = cholesky_blocks(P, C)
    if bad:
        return bad
    for k in range(nn):
        Ck = C[k]
        for j in range(1, m + 1):
            Hk = H[k, j - 1]
            if k + j >= nn:
                for r in range(6):
                    for c in range(6):
                        Hk[r, c] = 0.0
                continue
            G = W[k, m + j]
            for r in range(6):  # (C^T G)[r, c] = sum_s C[s, r] G[s, c], s >= r; C[r, r] = 1 / stored
                for c in range(6):
                    acc = G[r, c] / Ck[r, r]
                    for s in range(r + 1, 6):
                        acc += Ck[s, r] * G[s, c]
                    Hk[r, c] = acc
    return 0


@njit(cache=True, nogil=True)
def cholesky_condense(conn, dof0, K, bw, Kbi, Kib, L, X):
    """The condensation of one element group's interior nodes for a symmetric positive definite
    matrix, straight into the Cholesky form (:meth:`gebeam.linalg.CholeskyFactor.factor`; no LU):
    per element, with ``Kii = L L^T`` given (:func:`cholesky_blocks`: reciprocals on L's diagonal)
    and the coupling's symmetric part ``Kib_s = (Kib + Kbi^T) / 2``, ``Y = L^-1 Kib_s``, ``X =
    L^-T Y = Kii^-1 Kib_s`` and the Schur complement ``Kbb -= Y^T Y`` (symmetric: ``Kbi Kii^-1
    Kib``) in K's band rows."""
    ne, nen = conn.shape
    m6 = 6 * (nen - 2)
    Y = np.empty((m6, 12))
    S = np.empty((12, 12))
    for e in range(ne):
        Le, Xe, Be, Ce = L[e], X[e], Kib[e], Kbi[e]
        for r in range(m6):  # Y = L^-1 Kib_s by rows (the 12 columns of a row at once)
            for c in range(12):
                Y[r, c] = 0.5 * (Be[r, c] + Ce[c, r])
            for s in range(r):
                f = Le[r, s]
                for c in range(12):
                    Y[r, c] -= f * Y[s, c]
            f = Le[r, r]
            for c in range(12):
                Y[r, c] *= f
        for r in range(m6 - 1, -1, -1):  # X = L^-T Y
            for c in range(12):
                Xe[r, c] = Y[r, c]
            for s in range(r + 1, m6):
                f = Le[s, r]
                for c in range(12):
                    Xe[r, c] -= f * Xe[s, c]
            f = Le[r, r]
            for c in range(12):
                Xe[r, c] *= f
        for a in range(12):  # S = Y^T Y
            for b in range(12):
                S[a, b] = 0.0
        for r in range(m6):
            for a in range(12):
                f = Y[r, a]
                for b in range(12):
                    S[a, b] += f * Y[r, b]
        for aa in range(2):
            Ia = dof0[conn[e, aa * (nen - 1)]] // 6
            for bb in range(2):
                blk = K[Ia, bw + dof0[conn[e, bb * (nen - 1)]] // 6 - Ia]
                for i in range(6):
                    for j in range(6):
                        blk[i, j] -= S[6 * aa + i, 6 * bb + j]


@njit(cache=True, nogil=True)
def band_cholesky_factor(K, m, nn, C, H):
    """The block Cholesky factor of the symmetric part of the band ``K[:nn]`` (block bandwidth m),
    straight (no LU first; :func:`band_cholesky`'s C and H, the same factor ``F`` to round-off):
    ``C_k`` the Cholesky factor of the pivot block, ``H[k, j - 1] = C_k^-1 S_k,k+j`` (zero past
    the last row), and the Schur complement ``S_k+i,k+j -= H_k,i^T H_k,j`` of the rows below,
    written in K (both halves of the band, so that their mean stays the symmetric part).
    Returns 0, or ``k + 1`` if the pivot block of row k is not positive definite (the matrix
    is not: Sylvester's law of inertia)."""
    for k in range(nn):
        P = K[k, m]
        Ck = C[k]
        for j in range(6):  # C_k: Cholesky of P's symmetric part (cholesky_blocks' storage)
            d = P[j, j]
            for s in range(j):
                d -= Ck[j, s] * Ck[j, s]
            if not d > 0.0:
                return k + 1
            inv = 1.0 / np.sqrt(d)
            Ck[j, j] = inv
            for i in range(j + 1, 6):
                a = 0.5 * (P[i, j] + P[j, i])
                for s in range(j):
                    a -= Ck[i, s] * Ck[j, s]
                Ck[i, j] = a * inv
            for i in range(j):
                Ck[i, j] = 0.0
        for j in range(1, m + 1):  # H_k,j = C_k^-1 S_k,k+j
            Hk = H[k, j - 1]
            if k + j >= nn:
                for r in range(6):
                    for c in range(6):
                        Hk[r, c] = 0.0
                continue
            U = K[k, m + j]
            Lo = K[k + j, m - j]
            for c in range(6):
                for r in range(6):
                    acc = 0.5 * (U[r, c] + Lo[c, r])
                    for s in range(r):
                        acc -= Ck[r, s] * Hk[s, c]
                    Hk[r, c] = acc * Ck[r, r]
        for i in range(1, m + 1):  # S_k+i,k+j -= H_k,i^T H_k,j
            if k + i >= nn:
                break
            Hi = H[k, i - 1]
            for j in range(i, m + 1):
                if k + j >= nn:
                    break
                Hj = H[k, j - 1]
                T = K[k + i, m + j - i]
                Tm = K[k + j, m - j + i]
                for r in range(6):
                    for c in range(6):
                        acc = 0.0
                        for s in range(6):
                            acc += Hi[s, r] * Hj[s, c]
                        T[r, c] -= acc
                        if j > i:
                            Tm[c, r] -= acc
    return 0


@njit(cache=True, nogil=True)
def symmetric_difference_entries(Km, Kp, m, conn, dof0, Kbim, Kibm, Kbip, Kibp, c, counts, rows, cols, vals, t):
    """The nonzero entries of the symmetric part of ``B = c (A_m - A_p)`` of two assemblies (block
    bands ``Km``, ``Kp`` with block bandwidth m and, where ``conn`` has elements, one condensed
    group's couplings; m < 0: the couplings alone), in the system's ordering: ``(row, col, value)``
    appended to ``rows, cols, vals`` from position t on, each row's in :func:`csr_arrays`' order,
    and counted per row into ``counts[row + 1]`` -- the values of ``B`` made by ``A_m - A_p``, times
    c and :func:`band_symmetrize` (and the couplings' mean), bit for bit, in one pass over the two
    without a copy (:func:`csr_fill` then places them as CSR).  The band's upper triangle is read,
    each entry with its mirror: a row's entries left of the diagonal are mirrors of earlier rows'
    (appended in column order before its own).  Returns ``(max |B - B^T|, max |B|, t)`` over what
    it read (:meth:`gebeam.linalg.SystemMatrix.asymmetry`'s terms) and the next position."""
    nn = Km.shape[0]
    ne, nen = conn.shape
    m6 = 6 * (nen - 2) if ne else 0
    diff, big = 0.0, 0.0
    if m >= 0:
        for k in range(nn):
            for r in range(6):
                row = 6 * k + r
                for d in range(0, min(m, nn - 1 - k) + 1):
                    for s in range(r if d == 0 else 0, 6):
                        b = (Km[k, m + d, r, s] - Kp[k, m + d, r, s]) * c
                        bt = (Km[k + d, m - d, s, r] - Kp[k + d, m - d, s, r]) * c
                        a = 0.5 * (b + bt)
                        e = abs(b - bt)
                        if e > diff:
                            diff = e
                        if abs(b) > big:
                            big = abs(b)
                        if abs(bt) > big:
                            big = abs(bt)
                        if a != 0.0:
                            col = 6 * (k + d) + s
                            rows[t], cols[t], vals[t] = row, col, a
                            counts[row + 1] += 1
                            t += 1
                            if col != row:
                                rows[t], cols[t], vals[t] = col, row, a
                                counts[col + 1] += 1
                                t += 1
    for el in range(ne):
        d0 = dof0[conn[el, 1]]
        for aa in range(2):
            da = dof0[conn[el, aa * (nen - 1)]]
            for i in range(6):
                for j in range(m6):
                    b = (Kbim[el, 6 * aa + i, j] - Kbip[el, 6 * aa + i, j]) * c
                    bt = (Kibm[el, j, 6 * aa + i] - Kibp[el, j, 6 * aa + i]) * c
                    a = (b + bt) * 0.5
                    e = abs(b - bt)
                    if e > diff:
                        diff = e
                    if abs(b) > big:
                        big = abs(b)
                    if abs(bt) > big:
                        big = abs(bt)
                    if a != 0.0:
                        rows[t], cols[t], vals[t] = da + i, d0 + j, a
                        rows[t + 1], cols[t + 1], vals[t + 1] = d0 + j, da + i, a
                        counts[da + i + 1] += 1
                        counts[d0 + j + 1] += 1
                        t += 2
    return diff, big, t


@njit(cache=True, nogil=True)
def csr_fill(rows, cols, vals, nt, fill, indices, data):
    """The entries ``(rows, cols, vals)[:nt]`` placed as CSR: ``fill`` the rows' starts (advanced
    to their ends), each row's entries in the order given."""
    for t in range(nt):
        r = rows[t]
        p = fill[r]
        indices[p] = cols[t]
        data[p] = vals[t]
        fill[r] = p + 1


@njit(cache=True, nogil=True)
def cholesky_forward(C, H, m, B):
    """``B <- F^-1 B`` in place for ``B`` (nn, 6, nc) (C, H of :func:`band_cholesky`):
    ``z_k = C_k^-1 (b_k - sum_i H_k-i,i^T z_k-i)``."""
    nn, nc = B.shape[0], B.shape[2]
    for k in range(nn):
        Bk = B[k]
        Ck = C[k]
        for c in range(nc):
            b0, b1, b2, b3, b4, b5 = Bk[0, c], Bk[1, c], Bk[2, c], Bk[3, c], Bk[4, c], Bk[5, c]
            for i in range(1, min(m, k) + 1):
                Hb = H[k - i, i - 1]
                Y = B[k - i]
                for s in range(6):
                    y = Y[s, c]
                    b0 -= Hb[s, 0] * y
                    b1 -= Hb[s, 1] * y
                    b2 -= Hb[s, 2] * y
                    b3 -= Hb[s, 3] * y
                    b4 -= Hb[s, 4] * y
                    b5 -= Hb[s, 5] * y
            b0 = b0 * Ck[0, 0]
            b1 = (b1 - Ck[1, 0] * b0) * Ck[1, 1]
            b2 = (b2 - Ck[2, 0] * b0 - Ck[2, 1] * b1) * Ck[2, 2]
            b3 = (b3 - Ck[3, 0] * b0 - Ck[3, 1] * b1 - Ck[3, 2] * b2) * Ck[3, 3]
            b4 = (b4 - Ck[4, 0] * b0 - Ck[4, 1] * b1 - Ck[4, 2] * b2 - Ck[4, 3] * b3) * Ck[4, 4]
            b5 = (b5 - Ck[5, 0] * b0 - Ck[5, 1] * b1 - Ck[5, 2] * b2 - Ck[5, 3] * b3 - Ck[5, 4] * b4) * Ck[5, 5]
            Bk[0, c], Bk[1, c], Bk[2, c], Bk[3, c], Bk[4, c], Bk[5, c] = b0, b1, b2, b3, b4, b5


@njit(cache=True, nogil=True)
def cholesky_back(C, H, m, B):
    """``B <- F^-T B`` in place for ``B`` (nn, 6, nc): ``x_k = C_k^-T (y_k - sum_j H_k,j x_k+j)``,
    the exact transpose of :func:`cholesky_forward`'s operations."""
    nn, nc = B.shape[0], B.shape[2]
    for k in range(nn - 1, -1, -1):
        Bk = B[k]
        Ck = C[k]
        for c in range(nc):
            b0, b1, b2, b3, b4, b5 = Bk[0, c], Bk[1, c], Bk[2, c], Bk[3, c], Bk[4, c], Bk[5, c]
            for j in range(1, m + 1):
                if k + j >= nn:
                    break
                Hb = H[k, j - 1]
                X = B[k + j]
                for s in range(6):
                    x = X[s, c]
                    b0 -= Hb[0, s] * x
                    b1 -= Hb[1, s] * x
                    b2 -= Hb[2, s] * x
                    b3 -= Hb[3, s] * x
                    b4 -= Hb[4, s] * x
                    b5 -= Hb[5, s] * x
            b5 = b5 * Ck[5, 5]
            b4 = (b4 - Ck[5, 4] * b5) * Ck[4, 4]
            b3 = (b3 - Ck[4, 3] * b4 - Ck[5, 3] * b5) * Ck[3, 3]
            b2 = (b2 - Ck[3, 2] * b3 - Ck[4, 2] * b4 - Ck[5, 2] * b5) * Ck[2, 2]
            b1 = (b1 - Ck[2, 1] * b2 - Ck[3, 1] * b3 - Ck[4, 1] * b4 - Ck[5, 1] * b5) * Ck[1, 1]
            b0 = (b0 - Ck[1, 0] * b1 - Ck[2, 0] * b2 - Ck[3, 0] * b3 - Ck[4, 0] * b4 - Ck[5, 0] * b5) * Ck[0, 0]
            Bk[0, c], Bk[1, c], Bk[2, c], Bk[3, c], Bk[4, c], Bk[5, c] = b0, b1, b2, b3, b4, b5


@njit(cache=True, nogil=True)
def band_symmetrize(K, m):
    """``K <- (K + K^T) / 2`` in place for the whole block band ``K``: block (I, I + d) and the
    transpose of block (I + d, I) replaced by their mean."""
    nn = K.shape[0]
    for k in range(nn):
        D = K[k, m]
        for r in range(6):
            for s in range(r + 1, 6):
                a = 0.5 * (D[r, s] + D[s, r])
                D[r, s] = a
                D[s, r] = a
        for d in range(1, m + 1):
            if k + d >= nn:
                break
            U = K[k, m + d]
            L = K[k + d, m - d]
            for r in range(6):
                for s in range(6):
                    a = 0.5 * (U[r, s] + L[s, r])
                    U[r, s] = a
                    L[s, r] = a


@njit(cache=True, nogil=True)
def coupling_asymmetry(Kbi, Kib):
    """``(max |Kbi - Kib^T|, max(|Kbi|, |Kib|))`` of one condensed group's couplings in one pass
    (:meth:`gebeam.linalg.SystemMatrix.asymmetry`; no temporaries)."""
    diff, big = 0.0, 0.0
    ne, nb, ni = Kbi.shape[0], Kbi.shape[1], Kbi.shape[2]
    for e in range(ne):
        for r in range(nb):
            for s in range(ni):
                a = Kbi[e, r, s]
                b = Kib[e, s, r]
                t = abs(a - b)
                if t > diff:
                    diff = t
                if abs(a) > big:
                    big = abs(a)
                if abs(b) > big:
                    big = abs(b)
    return diff, big


@njit(cache=True, nogil=True)
def standard_form_interior(conn, dof0, X, L, indptr, indices, data, x, y):
    """The condensed elements' share of one product of the standard form ``y = F^-1 B F^-T x``
    (:func:`gebeam.buckling._standard_pairs`), element by element in one sweep that reads each
    element's ``X`` and ``L`` once (the separate halves read them twice): after the band's part of
    ``F^-T`` (:func:`cholesky_back` on x's band rows), per element of one condensed group

    1. ``x_i <- L^-T x_i - X x_b`` (the interior part of ``F^-T``, in x);
    2. ``w = B_i x`` (the interior rows of B, CSR ``indptr, indices, data`` in the system's
       ordering: they couple the element's own nodes alone, all known now);
    3. ``y_b -= X^T w`` (into y's band rows, zero before the first group) and ``y_i = L^-1 w``
       (the interior part of ``F^-1``).

    The band rows of ``B x`` are added afterwards, then the band's part of
    ``F^-1`` (:func:`cholesky_forward`).  The operations of :func:`gebeam.kernels.expand_cholesky`
    and :func:`gebeam.kernels.condense_cholesky` in their order, but for the band rows' sums (the
    couplings' share first, the band product's after)."""
    ne, nen = conn.shape
    m6 = 6 * (nen - 2)
    if m6 == 6:
        _standard_form_interior_6(conn, dof0, X, L, indptr, indices, data, x, y)
        return
    z = np.empty(m6)
    w = np.empty(m6)
    xb = np.empty(12)
    for e in range(ne):
        d0 = dof0[conn[e, 1]]
        da = dof0[conn[e, 0]]
        db = dof0[conn[e, nen - 1]]
        Xe = X[e]
        Le = L[e]
        for j in range(6):
            xb[j] = x[da + j]
            xb[6 + j] = x[db + j]
        for r in range(m6 - 1, -1, -1):  # z = L^-T x_i
            acc = x[d0 + r]
            for s in range(r + 1, m6):
                acc -= Le[s, r] * z[s]
            z[r] = acc * Le[r, r]
        for i in range(m6):  # x_i = z - X x_b
            acc = Xe[i, 0] * xb[0]
            for j in range(1, 12):
                acc += Xe[i, j] * xb[j]
            x[d0 + i] = z[i] - acc
        for i in range(m6):  # w = B_i x
            acc = 0.0
            for p in range(indptr[d0 + i], indptr[d0 + i + 1]):
                acc += data[p] * x[indices[p]]
            w[i] = acc
        for i in range(12):  # y_b -= X^T w
            acc = Xe[0, i] * w[0]
            for j in range(1, m6):
                acc += Xe[j, i] * w[j]
            if i < 6:
                y[da + i] -= acc
            else:
                y[db + i - 6] -= acc
        for r in range(m6):  # y_i = L^-1 w
            acc = w[r]
            for s in range(r):
                acc -= Le[r, s] * y[d0 + s]
            y[d0 + r] = acc * Le[r, r]


@njit(cache=True, inline="always", no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _row_product(indptr, indices, data, x, r):
    acc = 0.0
    for p in range(indptr[r], indptr[r + 1]):
        acc += data[p] * x[indices[p]]
    return acc


@njit(cache=True, inline="always", no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _dot12(Xi, a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5):
    """``sum_j Xi[j] v_j`` over the 12 values ``v = (a, b)``, in order (also gebeam.kernels')."""
    acc = Xi[0] * a0
    acc += Xi[1] * a1
    acc += Xi[2] * a2
    acc += Xi[3] * a3
    acc += Xi[4] * a4
    acc += Xi[5] * a5
    acc += Xi[6] * b0
    acc += Xi[7] * b1
    acc += Xi[8] * b2
    acc += Xi[9] * b3
    acc += Xi[10] * b4
    acc += Xi[11] * b5
    return acc


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _standard_form_interior_6(conn, dof0, X, L, indptr, indices, data, x, y):
    """:func:`standard_form_interior` for one interior node (quadratic elements), its unknowns in
    registers (the operations of kernels._expand_cholesky_6 and kernels._condense_cholesky_6)."""
    ne, nen = conn.shape
    for e in range(ne):
        d0 = dof0[conn[e, 1]]
        da = dof0[conn[e, 0]]
        db = dof0[conn[e, nen - 1]]
        Xe = X[e]
        Le = L[e]
        y0, y1, y2, y3, y4, y5 = x[d0], x[d0 + 1], x[d0 + 2], x[d0 + 3], x[d0 + 4], x[d0 + 5]
        z5 = y5 * Le[5, 5]
        z4 = (y4 - Le[5, 4] * z5) * Le[4, 4]
        z3 = ((y3 - Le[4, 3] * z4) - Le[5, 3] * z5) * Le[3, 3]
        z2 = (((y2 - Le[3, 2] * z3) - Le[4, 2] * z4) - Le[5, 2] * z5) * Le[2, 2]
        z1 = ((((y1 - Le[2, 1] * z2) - Le[3, 1] * z3) - Le[4, 1] * z4) - Le[5, 1] * z5) * Le[1, 1]
        z0 = (((((y0 - Le[1, 0] * z1) - Le[2, 0] * z2) - Le[3, 0] * z3) - Le[4, 0] * z4) - Le[5, 0] * z5) * Le[0, 0]
        a0, a1, a2, a3, a4, a5 = x[da], x[da + 1], x[da + 2], x[da + 3], x[da + 4], x[da + 5]
        b0, b1, b2, b3, b4, b5 = x[db], x[db + 1], x[db + 2], x[db + 3], x[db + 4], x[db + 5]
        x[d0] = z0 - _dot12(Xe[0], a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5)
        x[d0 + 1] = z1 - _dot12(Xe[1], a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5)
        x[d0 + 2] = z2 - _dot12(Xe[2], a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5)
        x[d0 + 3] = z3 - _dot12(Xe[3], a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5)
        x[d0 + 4] = z4 - _dot12(Xe[4], a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5)
        x[d0 + 5] = z5 - _dot12(Xe[5], a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5)
        w0 = _row_product(indptr, indices, data, x, d0)
        w1 = _row_product(indptr, indices, data, x, d0 + 1)
        w2 = _row_product(indptr, indices, data, x, d0 + 2)
        w3 = _row_product(indptr, indices, data, x, d0 + 3)
        w4 = _row_product(indptr, indices, data, x, d0 + 4)
        w5 = _row_product(indptr, indices, data, x, d0 + 5)
        for i in range(12):  # y_b -= X^T w
            acc = Xe[0, i] * w0
            acc += Xe[1, i] * w1
            acc += Xe[2, i] * w2
            acc += Xe[3, i] * w3
            acc += Xe[4, i] * w4
            acc += Xe[5, i] * w5
            if i < 6:
                y[da + i] -= acc
            else:
                y[db + i - 6] -= acc
        z0 = w0 * Le[0, 0]
        z1 = (w1 - Le[1, 0] * z0) * Le[1, 1]
        z2 = ((w2 - Le[2, 0] * z0) - Le[2, 1] * z1) * Le[2, 2]
        z3 = (((w3 - Le[3, 0] * z0) - Le[3, 1] * z1) - Le[3, 2] * z2) * Le[3, 3]
        z4 = ((((w4 - Le[4, 0] * z0) - Le[4, 1] * z1) - Le[4, 2] * z2) - Le[4, 3] * z3) * Le[4, 4]
        z5 = (((((w5 - Le[5, 0] * z0) - Le[5, 1] * z1) - Le[5, 2] * z2) - Le[5, 3] * z3) - Le[5, 4] * z4) * Le[5, 5]
        y[d0], y[d0 + 1], y[d0 + 2], y[d0 + 3], y[d0 + 4], y[d0 + 5] = z0, z1, z2, z3, z4, z5
