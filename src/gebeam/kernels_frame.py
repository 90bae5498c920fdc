"""Compiled kernels of a rotating frame's inertial terms (:mod:`gebeam.rotating`): the sections'
frame moments with their tangent blocks, and the translational ``M (x) S`` added to the tangent.

A frame turning at the constant ``Omega``: a section of relative rotation R and relative material
angular velocity W turns absolutely with ``W + Omega_m``, ``Omega_m = R^T Omega``; its inertial
moment less the frame-free ``R (J A + W x J W)`` is ``m = R g`` with

    g = J (Omega_m x W) + W x J Omega_m + Omega_m x J W + Omega_m x J Omega_m,

and in spatial rotation increments theta (``dW = cv D theta``, ``dOmega_m = R^T skew(Omega)
theta``, ``dR = skew(theta) R``) its derivative is

    ck (-skew(m) + R G_O R^T skew(Omega)) + cv R G_W D,
    G_W = J skew(Omega_m) - skew(J Omega_m) + skew(Omega_m) J,
    G_O = skew(W) J - J skew(W) - skew(J W) - skew(J Omega_m) + skew(Omega_m) J.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import _qmat_into, _skew


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _mm3(A, B, C):
    """C <- A B (3x3)."""
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _cross(a, b, c):
    c[0] = a[1] * b[2] - a[2] * b[1]
    c[1] = a[2] * b[0] - a[0] * b[2]
    c[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True, nogil=True)
def frame_nodal(q, W, J, Om, D, cv, ck, want_K, m, B):
    """Per node: the frame moment ``m = R g`` (n, 3) and, if ``want_K``, its derivative ``B``
    (n, 3, 3) (see the module)."""
    R = np.zeros((3, 3))
    Om_m = np.zeros(3)
    JW = np.zeros(3)
    JO = np.zeros(3)
    t = np.zeros(3)
    u = np.zeros(3)
    g = np.zeros(3)
    SW = np.zeros((3, 3))
    SO = np.zeros((3, 3))
    SOm = np.zeros((3, 3))
    G = np.zeros((3, 3))
    T1 = np.zeros((3, 3))
    T2 = np.zeros((3, 3))
    _skew(Om[0], Om[1], Om[2], SOm)
    for n in range(q.shape[0]):
        _qmat_into(q[n], R)
        Jn = J[n]
        for k in range(3):
            Om_m[k] = R[0, k] * Om[0] + R[1, k] * Om[1] + R[2, k] * Om[2]
        for k in range(3):
            JW[k] = Jn[k, 0] * W[n, 0] + Jn[k, 1] * W[n, 1] + Jn[k, 2] * W[n, 2]
            JO[k] = Jn[k, 0] * Om_m[0] + Jn[k, 1] * Om_m[1] + Jn[k, 2] * Om_m[2]
        _cross(Om_m, W[n], t)
        for k in range(3):
            g[k] = Jn[k, 0] * t[0] + Jn[k, 1] * t[1] + Jn[k, 2] * t[2]
        _cross(W[n], JO, t)
        _cross(Om_m, JW, u)
        for k in range(3):
            g[k] += t[k] + u[k]
        _cross(Om_m, JO, t)
        for k in range(3):
            g[k] += t[k]
        for k in range(3):
            m[n, k] = R[k, 0] * g[0] + R[k, 1] * g[1] + R[k, 2] * g[2]
        if not want_K:
            continue
        _skew(W[n, 0], W[n, 1], W[n, 2], SW)
        _skew(Om_m[0], Om_m[1], Om_m[2], SO)
        for i in range(3):
            for j in range(3):
                B[n, i, j] = 0.0
        if ck != 0.0:
            # G_O = skew(W) J - J skew(W) - skew(J W) - skew(J Omega_m) + skew(Omega_m) J
            _mm3(SW, Jn, G)
            _mm3(Jn, SW, T1)
            _mm3(SO, Jn, T2)
            for i in range(3):
                for j in range(3):
                    G[i, j] += T2[i, j] - T1[i, j]
            _skew(JW[0] + JO[0], JW[1] + JO[1], JW[2] + JO[2], T1)
            for i in range(3):
                for j in range(3):
                    G[i, j] -= T1[i, j]
            # R G_O R^T skew(Omega) - skew(m)
            _mm3(R, G, T1)
            for i in range(3):
                for j in range(3):
                    T2[i, j] = T1[i, 0] * R[j, 0] + T1[i, 1] * R[j, 1] + T1[i, 2] * R[j, 2]
            _mm3(T2, SOm, T1)
            _skew(m[n, 0], m[n, 1], m[n, 2], T2)
            for i in range(3):
                for j in range(3):
                    B[n, i, j] += ck * (T1[i, j] - T2[i, j])
        if cv != 0.0:
            # G_W = J skew(Omega_m) - skew(J Omega_m) + skew(Omega_m) J;  R G_W D
            _mm3(Jn, SO, G)
            _mm3(SO, Jn, T1)
            _skew(JO[0], JO[1], JO[2], T2)
            for i in range(3):
                for j in range(3):
                    G[i, j] += T1[i, j] - T2[i, j]
            _mm3(R, G, T1)
            _mm3(T1, D[n], T2)
            for i in range(3):
                for j in range(3):
                    B[n, i, j] += cv * T2[i, j]


@njit(cache=True, nogil=True)
def add_translational(m_band, S, fixed, K, bw):
    """``K += M (x) S`` over the band: ``m_band[I, d]`` the translational mass between the node
    positions I and I + d - bw; rows and columns of fixed DOFs left out."""
    nb, nd = m_band.shape
    for I in range(nb):
        for d in range(nd):
            mu = m_band[I, d]
            if mu == 0.0:
                continue
            Jn = I + d - bw
            blk = K[I, d]
            for i in range(3):
                if fixed[6 * I + i]:
                    continue
                for j in range(3):
                    if not fixed[6 * Jn + j]:
                        blk[i, j] += mu * S[i, j]


@njit(cache=True, nogil=True)
def add_translational_couplings(conn, dof0, mbi, mib, S, fixed, Kbi, Kib):
    """The condensed couplings' share of ``M (x) S``: ``mbi[e, a, k]`` the mass between end node a
    (0, 1) and interior node k of element e, ``mib[e, k, a]`` the reverse."""
    ne, _, m = mbi.shape
    nen = conn.shape[1]
    for e in range(ne):
        for a in range(2):
            da = dof0[conn[e, a * (nen - 1)]]
            for k in range(m):
                dk = dof0[conn[e, 1 + k]]
                mab = mbi[e, a, k]
                mba = mib[e, k, a]
                for i in range(3):
                    for j in range(3):
                        s = S[i, j]
                        if not (fixed[da + i] or fixed[dk + j]):
                            Kbi[e, 6 * a + i, 6 * k + j] += mab * s
                        if not (fixed[dk + i] or fixed[da + j]):
                            Kib[e, 6 * k + i, 6 * a + j] += mba * s
