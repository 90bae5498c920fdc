"""gebeam.eigen._lanczos with B = I (the standard form of buckling, gebeam.buckling eq. 4) against
ARPACK's eigsh and exact spectra; its vibration form (a mass inner product) is tested in
tests/test_modal_lanczos.py."""

from __future__ import annotations

import numpy as np
from scipy.sparse.linalg import eigsh

from gebeam.eigen import _lanczos


def _operator(theta, seed=0):
    """A dense symmetric matrix with the eigenvalues ``theta`` and random eigenvectors."""
    n = theta.size
    Q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, n)))
    return (Q * theta) @ Q.T, Q


def test_standard_form_against_the_exact_spectrum_and_arpack():
    """A shift-invert-like spectrum (|theta| falling as k^-2, both signs, 300 of them): the 8 of
    largest magnitude.  Residuals converge to tol = 1e-10 relative; a symmetric eigenvalue's
    error is the residual's square over the gap, so the values match the exact ones to round-off
    (1e-12) and ARPACK's as well; the rows are orthonormal to round-off (full
    reorthogonalisation) and each is its eigenvector to the residual over the gap (the smallest
    relative gap here 0.1: 1e-8)."""
    k = np.arange(1, 301)
    theta = (-1.0) ** k / k**2 * (1 + 0.03 * np.sin(k))
    A, Q = _operator(theta)
    r = np.random.default_rng(1).uniform(0.5, 1.5, theta.size)
    th, X, solves = _lanczos(lambda x: A @ x, None, theta.size, 8, r, tol=1e-10, least=17)
    exact = theta[np.argsort(-np.abs(theta))][:8]
    np.testing.assert_allclose(th, exact, rtol=1e-12)
    ref = eigsh(A, k=8, which="LM", v0=A @ r, tol=1e-10, ncv=17)[0]
    np.testing.assert_allclose(np.sort(th), np.sort(ref), rtol=1e-12)
    assert np.abs(X @ X.T - np.eye(8)).max() < 1e-13
    for t, x in zip(th, X):
        assert np.linalg.norm(A @ x - t * x) <= 1e-10 * abs(t) * 1.01
        q = Q[:, np.argmin(np.abs(theta - t))]
        assert min(np.abs(x - q).max(), np.abs(x + q).max()) < 1e-8
    assert 17 <= solves <= 60


def test_an_invariant_subspace_holding_the_pairs_gives_them_exactly():
    """A rank-5 operator: the Krylov space of any start vector is invariant after 5 products, and
    holds the 3 nonzero eigenvalues of largest magnitude, returned exactly."""
    theta = np.zeros(120)
    theta[:5] = [5.0, -4.0, 3.0, 2.0, 1.0]
    A, _ = _operator(theta, seed=2)
    th, X, _ = _lanczos(lambda x: A @ x, None, 120, 3, np.ones(120), tol=1e-10)
    np.testing.assert_allclose(th, [5.0, -4.0, 3.0], rtol=1e-12)
    assert np.abs(X @ X.T - np.eye(3)).max() < 1e-13


def test_no_convergence_within_the_basis_gives_none():
    """A slowly decaying spectrum (1/k) and a basis of 12 vectors for 10 pairs at tol 1e-14: no
    answer (None: the caller's Arnoldi takes over), never an unconverged one."""
    k = np.arange(1, 401)
    A, _ = _operator(1.0 / k, seed=3)
    r = np.random.default_rng(4).uniform(size=400)
    assert _lanczos(lambda x: A @ x, None, 400, 10, r, tol=1e-14, basis=12) is None


def test_an_invariant_space_before_the_test_continues_from_a_fresh_direction():
    """A start vector in the span of two eigenvectors (of the 4th and 5th largest): its Krylov
    space is invariant after 2 steps, before the test's 12 vectors; the iteration goes on from a
    random direction of the range and still returns the 3 largest exactly.  A rank-5 operator
    asked 3 pairs with the test at 12 vectors: the range is spanned after 5 steps, no fresh
    direction is left, and the pairs it holds are exact (a plane column's geometric stiffness,
    which acts on the lateral DOFs alone, is such an operator: tests/test_sweep_spectral.py)."""
    theta = np.concatenate([[5.0, -4.0, 3.0, 2.0, 1.5], 1e-3 / np.arange(1, 96)])
    A, Q = _operator(theta, seed=5)
    start = Q[:, 3] + Q[:, 4]
    th, X, solves = _lanczos(lambda x: A @ x, None, 100, 3, start, tol=1e-10, least=12)
    np.testing.assert_allclose(th, [5.0, -4.0, 3.0], rtol=1e-12)
    assert np.abs(X @ X.T - np.eye(3)).max() < 1e-13 and solves > 12
    theta = np.zeros(120)
    theta[:5] = [5.0, -4.0, 3.0, 2.0, 1.0]
    A, _ = _operator(theta, seed=2)
    th, X, _ = _lanczos(lambda x: A @ x, None, 120, 3, np.ones(120), tol=1e-10, least=12)
    np.testing.assert_allclose(th, [5.0, -4.0, 3.0], rtol=1e-12)
