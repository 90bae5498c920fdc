"""SO(3) algebra: round trips near 0, pi and 2 pi; T(theta) (seed eq. 19) against finite differences."""

import numpy as np
import pytest

from gebeam import so3

rng = np.random.default_rng(1)
AXES = rng.normal(size=(8, 3))
AXES /= np.linalg.norm(AXES, axis=1, keepdims=True)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-5, 1e-3, 0.7, np.pi - 1e-7, np.pi, np.pi + 1e-7,
                                   2 * np.pi - 1e-6, 2 * np.pi, 2 * np.pi + 0.3, 7.5 * np.pi])
def test_exp_log_roundtrip(angle):
    th = AXES * angle
    q = so3.quat_from_rotvec(th)
    # unit quaternions to round-off (exp is evaluated with sin/cos: error ~ 1e-16)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    R = so3.quat_to_matrix(q)
    assert np.allclose(np.einsum("nji,njk->nik", R, R), np.eye(3), atol=1e-14)
    # Rodrigues' formula, independent of the quaternion route
    S = so3.skew(AXES)
    Rr = np.eye(3) + np.sin(angle) * S + (1 - np.cos(angle)) * S @ S
    assert np.allclose(R, Rr, atol=1e-14)
    # log returns the equivalent rotation vector of angle in [0, pi]; exp(log) gives R back
    back = so3.rotvec_from_quat(q)
    assert np.all(np.linalg.norm(back, axis=1) <= np.pi + 1e-12)
    assert np.allclose(so3.quat_to_matrix(so3.quat_from_rotvec(back)), R, atol=1e-12)
    # matrix -> quaternion (Shepperd) gives the same rotation
    assert np.allclose(so3.quat_to_matrix(so3.quat_from_matrix(R)), R, atol=1e-14)
    # below pi the logarithm is the inverse of exp (near pi the axis is ill-conditioned:
    # |d theta| ~ eps / |pi - angle|, hence the looser bound there)
    if angle < np.pi - 1e-3:
        assert np.allclose(back, th, atol=1e-12)


def test_quaternion_product_is_composition():
    a, b = so3.quat_from_rotvec(rng.normal(size=(5, 3)) * 2), so3.quat_from_rotvec(rng.normal(size=(5, 3)) * 2)
    Rab = so3.quat_to_matrix(so3.quat_mul(a, b))
    assert np.allclose(Rab, so3.quat_to_matrix(a) @ so3.quat_to_matrix(b), atol=1e-14)
    assert np.allclose(so3.quat_mul(a, so3.quat_conj(a)), [1, 0, 0, 0], atol=1e-15)


@pytest.mark.parametrize("angle", [0.0, 1e-6, 1e-4 * 0.999, 1e-4 * 1.001, 0.5, 2.0, np.pi - 0.05, 4.0, 6.0])
def test_tangent_operator_against_finite_differences(angle):
    """exp(eps dth) exp(theta) = exp(theta + eps T(theta) dth): T is seed eq. (19)."""
    theta = AXES[0] * angle
    T = so3.tangent_T(theta)
    eps = 1e-6
    fd = np.empty((3, 3))
    for j in range(3):
        cols = []
        for s in (1, -1):
            d = np.zeros(3)
            d[j] = s * eps
            q = so3.quat_mul(so3.quat_from_rotvec(d), so3.quat_from_rotvec(theta))
            v = so3.rotvec_from_quat(q)
            # follow the branch of theta beyond pi
            if angle > np.pi:
                n = np.linalg.norm(v)
                v = v / n * (n - 2 * np.pi) if n > 0 else v
            cols.append(v)
        fd[:, j] = (cols[0] - cols[1]) / (2 * eps)
    # central differences: truncation O(eps^2) ~ 1e-12, round-off O(1e-16/eps) ~ 1e-10
    assert np.allclose(T, fd, atol=1e-8)
    # dexp is its inverse, also across the series/closed-form switch at 1e-4
    assert np.allclose(so3.dexp(theta) @ T, np.eye(3), atol=1e-13)


def test_tangent_formula_matches_seed_eq19():
    theta = np.array([0.3, -1.1, 0.8])
    a = np.linalg.norm(theta)
    e = theta / a
    T19 = np.outer(e, e) + (a / 2) / np.tan(a / 2) * (np.eye(3) - np.outer(e, e)) - so3.skew(theta) / 2
    assert np.allclose(so3.tangent_T(theta), T19, atol=1e-15)


def test_many_turns_multiplicative_update():
    """A rotation built from 10 000 small increments about a fixed axis is exact after 12 turns."""
    axis = AXES[2]
    n = 10000
    total = 12 * 2 * np.pi + 0.4
    q = np.array([1.0, 0, 0, 0])
    dq = so3.quat_from_rotvec(axis * total / n)
    for _ in range(n):
        q = so3.quat_mul(dq, q)
    # error accumulates as n * eps ~ 1e-12
    assert np.allclose(so3.quat_to_matrix(q), so3.quat_to_matrix(so3.quat_from_rotvec(axis * total)), atol=1e-11)


def test_vectorised_helpers_equal_the_scalar_kernels():
    """The NumPy helpers (set-up, recording) and the compiled scalar kernels (element kernels) are
    the same formulas: equal to a few ulps on random rotations, near 0 (series branch), near pi and
    for quaternions with negative scalar part."""
    rng = np.random.default_rng(7)
    axes = rng.standard_normal((60, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([rng.uniform(0, 2 * np.pi, 30), 10.0 ** rng.uniform(-9, -3, 15),
                             np.pi - 10.0 ** rng.uniform(-9, -3, 15)])
    th = axes * angles[:, None]
    q = so3.quat_from_rotvec(th)
    q2 = so3.quat_mul(q, q[::-1])
    # 4 ulps of O(1) quantities: the same operations, possibly contracted differently (FMA)
    tol = 4 * np.finfo(float).eps
    for i in range(th.shape[0]):
        assert np.allclose(q[i], so3.qexp(th[i]), rtol=0, atol=tol)
        assert np.allclose(so3.quat_to_matrix(q[i]), so3.qmat(q[i]), rtol=0, atol=tol)
        assert np.allclose(q2[i], so3.qmul(q[i], q[::-1][i]), rtol=0, atol=tol)
        for sign in (1.0, -1.0):  # -q is the same rotation: the same rotation vector
            assert np.allclose(so3.rotvec_from_quat(sign * q2[i]), so3.qlog(sign * q2[i]), rtol=0,
                               atol=tol * 2 * np.pi)
