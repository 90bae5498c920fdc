"""Rotation algebra on SO(3): unit quaternions, exponential and logarithm, tangent operators.

Conventions
-----------
* Quaternions are stored scalar first, ``q = (w, x, y, z)``, unit length.  ``q`` and ``-q`` are the
  same rotation; :func:`rotvec_from_quat` always returns the rotation vector of angle in ``[0, pi]``.
* ``skew(a) @ b == cross(a, b)`` (the seed's ``~`` operator).
* ``exp`` of a rotation vector ``theta`` is the Rodrigues rotation of angle ``|theta|`` about
  ``theta/|theta|``.  Rotations are updated multiplicatively from the left with spatial increments,
  ``Lambda <- exp(dtheta) Lambda`` (seed, "configuración ajustada"), so no state ever holds a total
  rotation vector and a body may turn any number of times.
* ``tangent_T(theta)`` is the seed's eq. (19), the inverse of the left-trivialised differential of
  ``exp``: if ``exp(eps dth) exp(theta) = exp(theta + eps dtheta + O(eps^2))`` then
  ``dtheta = T(theta) dth``.  ``dexp(theta)`` is its inverse.

The scalar kernels are compiled with numba (``cache=True``) and shared by the element kernels; the
vectorised helpers are the same formulas in NumPy (set-up, recording and post-processing need no
compilation; the tests check both against each other).

>>> import numpy as np
>>> q = quat_from_rotvec(np.array([0.0, 0.0, np.pi / 2]))
>>> np.round(quat_to_matrix(q) @ np.array([1.0, 0.0, 0.0]), 12) + 0.0
array([0., 1., 0.])
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "skew",
    "quat_mul",
    "quat_conj",
    "quat_from_rotvec",
    "quat_to_matrix",
    "quat_from_matrix",
    "rotvec_from_quat",
    "rotate",
    "tangent_T",
    "dexp",
]

# Below this angle the series expansions are used; the truncation error of each series is
# O(angle^4) relative, i.e. below 1e-16 at 1e-4 rad.
_SMALL = 1e-4


# ----------------------------------------------------------------------------------------------
# scalar kernels (one rotation at a time); used inside the element kernels
# ----------------------------------------------------------------------------------------------
@njit(cache=True, fastmath=False)
def qmul(a, b):
    """Quaternion product ``a * b`` (rotation ``b`` first, then ``a``)."""
    out = np.empty(4)
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    return out


@njit(cache=True)
def qexp(th):
    """Unit quaternion of the rotation vector ``th``."""
    ang = math.sqrt(th[0] * th[0] + th[1] * th[1] + th[2] * th[2])
    q = np.empty(4)
    if ang < _SMALL:
        s = 0.5 - ang * ang / 48.0  # sin(a/2)/a
        q[0] = 1.0 - ang * ang / 8.0
    else:
        s = math.sin(0.5 * ang) / ang
        q[0] = math.cos(0.5 * ang)
    q[1] = s * th[0]
    q[2] = s * th[1]
    q[3] = s * th[2]
    return q


@njit(cache=True)
def qnormalize(q):
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return q / n


@njit(cache=True)
def qlog(q):
    """Rotation vector (angle in [0, pi]) of the unit quaternion ``q``."""
    w = q[0]
    v = q[1:4].copy()
    if w < 0.0:
        w = -w
        v = -v
    s = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if s < _SMALL:
        # angle = 2 atan2(s, w) ~ 2 s / w (1 - s^2 / (3 w^2)); factor = angle / s
        fac = 2.0 / w * (1.0 - s * s / (3.0 * w * w))
    else:
        fac = 2.0 * math.atan2(s, w) / s
    return fac * v


@njit(cache=True)
def qmat(q):
    """Rotation matrix of the unit quaternion ``q``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


@njit(cache=True)
def hat(a):
    S = np.zeros((3, 3))
    S[0, 1] = -a[2]
    S[0, 2] = a[1]
    S[1, 0] = a[2]
    S[1, 2] = -a[0]
    S[2, 0] = -a[1]
    S[2, 1] = a[0]
    return S


@njit(cache=True)
def tmat(th):
    """Seed eq. (19): T(theta) = e(x)e + (a/2)/tan(a/2) (1 - e(x)e) - skew(theta)/2."""
    ang2 = th[0] * th[0] + th[1] * th[1] + th[2] * th[2]
    ang = math.sqrt(ang2)
    T = -0.5 * hat(th)
    if ang < _SMALL:
        # (a/2)cot(a/2) = 1 - a^2/12 - a^4/720 ; (1 - c)/a^2 = 1/12 + a^2/720
        c = 1.0 - ang2 / 12.0
        d = 1.0 / 12.0 + ang2 / 720.0
    else:
        c = 0.5 * ang / math.tan(0.5 * ang)
        d = (1.0 - c) / ang2
    for i in range(3):
        T[i, i] += c
        for j in range(3):
            T[i, j] += d * th[i] * th[j]
    return T


@njit(cache=True)
def dexpmat(th):
    """Left-trivialised differential of exp: I + (1-cos a)/a^2 S + (a - sin a)/a^3 S^2, S = skew(th)."""
    ang2 = th[0] * th[0] + th[1] * th[1] + th[2] * th[2]
    ang = math.sqrt(ang2)
    if ang < _SMALL:
        b = 0.5 - ang2 / 24.0
        c = 1.0 / 6.0 - ang2 / 120.0
    else:
        sh = math.sin(0.5 * ang)
        b = 2.0 * sh * sh / ang2  # (1 - cos a)/a^2 without cancellation
        c = (ang - math.sin(ang)) / (ang2 * ang)
    S = hat(th)
    D = b * S + c * (S @ S)
    for i in range(3):
        D[i, i] += 1.0
    return D


# ----------------------------------------------------------------------------------------------
# vectorised public helpers (leading axes broadcast)
# ----------------------------------------------------------------------------------------------
@njit(cache=True)
def _map_tmat(th, inverse):
    out = np.empty((th.shape[0], 3, 3))
    for i in range(th.shape[0]):
        out[i] = dexpmat(th[i]) if inverse else tmat(th[i])
    return out


def _flat(a, n):
    a = np.ascontiguousarray(a, dtype=float)
    return a.reshape(-1, n), a.shape[:-1]


def skew(a):
    """Skew matrix of vectors ``a`` (..., 3) -> (..., 3, 3) with ``skew(a) @ b = a x b``."""
    a = np.asarray(a, dtype=float)
    S = np.zeros(a.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -a[..., 2], a[..., 1]
    S[..., 1, 0], S[..., 1, 2] = a[..., 2], -a[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -a[..., 1], a[..., 0]
    return S


# The quaternion product and the rotation matrix are bilinear (quadratic) in the components: one
# matrix product with these constant tables evaluates them for any number of quaternions at once.
_MUL = np.zeros((4, 4, 4))  # (a * b)_i = sum_jk _MUL[j, k, i] a_j b_k
for _i, _j, _k, _s in [(0, 0, 0, 1), (0, 1, 1, -1), (0, 2, 2, -1), (0, 3, 3, -1),
                       (1, 0, 1, 1), (1, 1, 0, 1), (1, 2, 3, 1), (1, 3, 2, -1),
                       (2, 0, 2, 1), (2, 1, 3, -1), (2, 2, 0, 1), (2, 3, 1, 1),
                       (3, 0, 3, 1), (3, 1, 2, 1), (3, 2, 1, -1), (3, 3, 0, 1)]:
    _MUL[_j, _k, _i] = _s
_MUL = _MUL.reshape(16, 4)
_MAT = np.zeros((4, 4, 3, 3))  # R_ij = delta_ij + sum_kl _MAT[k, l, i, j] q_k q_l (as qmat)
for (_k, _l), _ij in {(2, 2): [(0, 0, -2), (2, 2, -2)], (3, 3): [(0, 0, -2), (1, 1, -2)],
                      (1, 1): [(1, 1, -2), (2, 2, -2)],
                      (1, 2): [(0, 1, 2), (1, 0, 2)], (0, 3): [(0, 1, -2), (1, 0, 2)],
                      (1, 3): [(0, 2, 2), (2, 0, 2)], (0, 2): [(0, 2, 2), (2, 0, -2)],
                      (2, 3): [(1, 2, 2), (2, 1, 2)], (0, 1): [(1, 2, -2), (2, 1, 2)]}.items():
    for _i, _j, _s in _ij:
        _MAT[_k, _l, _i, _j] = _s
_MAT = _MAT.reshape(16, 9)


def quat_mul(a, b):
    """Quaternion product ``a * b`` of arrays (..., 4)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        a, b = np.broadcast_arrays(a, b)
    shape = a.shape[:-1]
    outer = a.reshape(-1, 4, 1) * b.reshape(-1, 1, 4)
    return (outer.reshape(-1, 16) @ _MUL).reshape(shape + (4,))


def quat_conj(q):
    """Conjugate (inverse) of unit quaternions (..., 4)."""
    q = np.array(q, dtype=float)
    q[..., 1:] *= -1.0
    return q


def quat_from_rotvec(theta):
    """Unit quaternions (..., 4) of rotation vectors (..., 3) (as :func:`qexp`)."""
    th = np.asarray(theta, dtype=float)
    ang = np.sqrt(np.einsum("...i,...i->...", th, th))
    small = ang < _SMALL
    safe = np.where(small, 1.0, ang)
    s = np.where(small, 0.5 - ang * ang / 48.0, np.sin(0.5 * safe) / safe)  # sin(a/2)/a
    w = np.where(small, 1.0 - ang * ang / 8.0, np.cos(0.5 * ang))
    return np.concatenate([w[..., None], s[..., None] * th], axis=-1)


def rotvec_from_quat(q):
    """Rotation vectors (..., 3), angle in [0, pi], of unit quaternions (..., 4) (as :func:`qlog`)."""
    q = np.asarray(q, dtype=float)
    sign = np.where(q[..., 0] < 0.0, -1.0, 1.0)
    w = sign * q[..., 0]
    v = sign[..., None] * q[..., 1:]
    sn = np.sqrt(np.einsum("...i,...i->...", v, v))
    small = sn < _SMALL
    safe_w = np.where(w == 0.0, 1.0, w)
    fac = np.where(small, 2.0 / safe_w * (1.0 - sn * sn / (3.0 * safe_w * safe_w)),
                   2.0 * np.arctan2(sn, w) / np.where(small, 1.0, sn))
    return fac[..., None] * v


def quat_to_matrix(q):
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) (as :func:`qmat`)."""
    q = np.asarray(q, dtype=float)
    f = q.reshape(-1, 4)
    R = (f.reshape(-1, 4, 1) * f.reshape(-1, 1, 4)).reshape(-1, 16) @ _MAT
    R[:, ::4] += 1.0
    return R.reshape(q.shape[:-1] + (3, 3))


def quat_from_matrix(R):
    """Unit quaternions (..., 4), scalar part >= 0, of rotation matrices (..., 3, 3) (Shepperd)."""
    R = np.asarray(R, dtype=float)
    shape = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    q = np.empty((R.shape[0], 4))
    tr = np.trace(R, axis1=1, axis2=2)
    cand = np.stack([tr, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    k = np.argmax(cand, axis=1)
    for case in range(4):
        i = np.nonzero(k == case)[0]
        if i.size == 0:
            continue
        r = R[i]
        if case == 0:
            s = 2.0 * np.sqrt(1.0 + tr[i])
            q[i] = np.stack([0.25 * s, (r[:, 2, 1] - r[:, 1, 2]) / s,
                             (r[:, 0, 2] - r[:, 2, 0]) / s, (r[:, 1, 0] - r[:, 0, 1]) / s], 1)
        elif case == 1:
            s = 2.0 * np.sqrt(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2])
            q[i] = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / s, 0.25 * s,
                             (r[:, 0, 1] + r[:, 1, 0]) / s, (r[:, 0, 2] + r[:, 2, 0]) / s], 1)
        elif case == 2:
            s = 2.0 * np.sqrt(1.0 + r[:, 1, 1] - r[:, 0, 0] - r[:, 2, 2])
            q[i] = np.stack([(r[:, 0, 2] - r[:, 2, 0]) / s, (r[:, 0, 1] + r[:, 1, 0]) / s,
                             0.25 * s, (r[:, 1, 2] + r[:, 2, 1]) / s], 1)
        else:
            s = 2.0 * np.sqrt(1.0 + r[:, 2, 2] - r[:, 0, 0] - r[:, 1, 1])
            q[i] = np.stack([(r[:, 1, 0] - r[:, 0, 1]) / s, (r[:, 0, 2] + r[:, 2, 0]) / s,
                             (r[:, 1, 2] + r[:, 2, 1]) / s, 0.25 * s], 1)
    q *= np.where(q[:, :1] < 0.0, -1.0, 1.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(shape + (4,))


def rotate(q, v):
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4)."""
    R = quat_to_matrix(q)
    v = np.asarray(v, float)
    return (R @ v[..., None])[..., 0]


def tangent_T(theta):
    """Seed eq. (19), the operator T(theta) (..., 3, 3); see the module docstring."""
    f, shape = _flat(theta, 3)
    return _map_tmat(f, False).reshape(shape + (3, 3))


def dexp(theta):
    """Left-trivialised differential of exp (..., 3, 3); the inverse of :func:`tangent_T`."""
    f, shape = _flat(theta, 3)
    return _map_tmat(f, True).reshape(shape + (3, 3))
