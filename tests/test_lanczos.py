"""gebeam.lanczos (thick-restart Lanczos) against ARPACK's eigsh and exact spectra."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.linalg import eigsh

from gebeam.lanczos import largest_pairs


def _operator(theta, seed=0):
    """A dense symmetric matrix with the eigenvalues ``theta`` and random eigenvectors."""
    n = theta.size
    Q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, n)))
    return (Q * theta) @ Q.T, Q


@pytest.mark.parametrize("ncv", [None, 14])
def test_largest_pairs_against_the_exact_spectrum_and_arpack(ncv):
    """A shift-invert-like spectrum (|theta| falling as k^-2, both signs, 300 of them): the 8 of
    largest magnitude, with restarts (ncv 14 needs several).  Residuals converge to tol = 1e-10
    relative; a symmetric eigenvalue's error is the residual's square over the gap, so the
    values match the exact ones to round-off (1e-12) and ARPACK's as well; the rows are
    orthonormal to round-off (full reorthogonalisation) and each is its eigenvector to the
    residual over the gap (the smallest relative gap here 0.1: 1e-8)."""
    k = np.arange(1, 301)
    theta = (-1.0) ** k / k**2 * (1 + 0.03 * np.sin(k))
    A, Q = _operator(theta)
    v0 = A @ np.random.default_rng(1).uniform(0.5, 1.5, theta.size)
    info = {}
    th, X = largest_pairs(lambda x: A @ x, v0, 8, 1e-10, ncv=ncv, info=info)
    exact = theta[np.argsort(-np.abs(theta))][:8]
    np.testing.assert_allclose(th, exact, rtol=1e-12)
    ref = eigsh(A, k=8, which="LM", v0=v0, tol=1e-10, ncv=ncv)[0]
    np.testing.assert_allclose(np.sort(th), np.sort(ref), rtol=1e-12)
    assert np.abs(X @ X.T - np.eye(8)).max() < 1e-13
    for t, x in zip(th, X):
        assert np.linalg.norm(A @ x - t * x) <= 1e-10 * abs(t) * 1.01
        q = Q[:, np.argmin(np.abs(theta - t))]
        assert min(np.abs(x - q).max(), np.abs(x + q).max()) < 1e-8
    assert info["products"] > 0 and (ncv is None or info["restarts"] >= 1)


def test_an_invariant_subspace_continues_from_a_fresh_direction():
    """A rank-5 operator: the Krylov space of any start vector is invariant after 5 products; the
    iteration continues from a random orthogonal direction and returns the 3 nonzero eigenvalues
    of largest magnitude exactly."""
    theta = np.zeros(120)
    theta[:5] = [5.0, -4.0, 3.0, 2.0, 1.0]
    A, _ = _operator(theta, seed=2)
    v0 = A @ np.ones(120)
    th, X = largest_pairs(lambda x: A @ x, v0, 3, 1e-10, ncv=12)
    np.testing.assert_allclose(th, [5.0, -4.0, 3.0], rtol=1e-12)
    assert np.abs(X @ X.T - np.eye(3)).max() < 1e-13


def test_no_convergence_and_bad_arguments_raise():
    k = np.arange(1, 401)
    A, _ = _operator(1.0 / k, seed=3)
    v0 = np.random.default_rng(4).uniform(size=400)
    with pytest.raises(RuntimeError, match="did not converge"):
        largest_pairs(lambda x: A @ x, v0, 10, 1e-14, ncv=12, max_restarts=1)
    with pytest.raises(ValueError, match="k must be"):
        largest_pairs(lambda x: A @ x, v0, 20, 1e-10, ncv=12)
    with pytest.raises(ValueError, match="zero"):
        largest_pairs(lambda x: A @ x, np.zeros(400), 2, 1e-10)
