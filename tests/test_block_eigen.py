"""The block shift-invert Krylov eigensolver (gebeam.eigen, ``method="block"``) against ARPACK,
against exact values, inside multiple eigenvalues, through its restarts and its fallback."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

import gebeam as gb
from gebeam.eigen import eigen_pairs
from gebeam.modal import rigid_body_vectors
from gebeam.system import System


def slender(EI1=1.0, EI2=1.0):
    """Euler-Bernoulli in practice: GA, EA = 1e6 EI (shear correction 1e-6), rotary inertia 1e-8."""
    return gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=EI1, EI2=EI2, GJ=1.0, rhoA=1.0, rhoI=(1e-8, 1e-8, 2e-8))


def beam(sec, n=24, supports=(), loads=()):
    return gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=n, order=2, section=sec)],
                    supports=list(supports), loads=list(loads))


def operators(model):
    system = System(model.discretize())
    st = system.initial_state()
    return system, system.stiffness(st), system.mass(st)


def residuals(A, B, lam, vec):
    """The normwise backward error of each pair, ``|A phi - lambda B phi|_inf / ((|A|_inf + |lambda|
    |B|_inf) |phi|_inf)``, in node order."""
    Ac, Bc = A.tocsr(), B.tocsr()
    r = Ac @ vec - (Bc @ vec) * lam
    na, nb = abs(Ac).sum(axis=1).max(), abs(Bc).sum(axis=1).max()
    return np.abs(r).max(axis=0) / ((na + np.abs(lam) * nb) * np.abs(vec).max(axis=0))


CANTILEVER_BL = np.array([brentq(lambda b: np.cos(b) * np.cosh(b) + 1.0, g * 0.95, g * 1.05, xtol=1e-14)
                          for g in (1.875, 4.694, 7.855)])


def test_cantilever_frequencies_against_arpack_and_exact():
    system, K, M = operators(beam(slender(EI2=4.0), supports=[gb.Clamped("b.start")]))
    sigma = -1.0
    info = {}
    lam, vec = eigen_pairs(K, M, 8, sigma=sigma, symmetric=True, semidefinite=True, method="block", info=info)
    assert info["method"] == "block" and info["restarts"] == 0
    ref, _ = eigen_pairs(K, M, 8, sigma=sigma, symmetric=True, semidefinite=True, tol=0.0,  # machine precision
                         lanczos=False)  # ARPACK
    # the same discrete eigenvalues: the convergence test (residual 1e-10 |theta|) bounds the
    # eigenvalues' error by the residual's square over the gap, far below 1e-10 here (all simple)
    np.testing.assert_allclose(lam, ref, rtol=1e-10)
    # Euler-Bernoulli (beta L)^2 in the weak plane (EI = 1) and the stiff one (EI = 4: twice the
    # frequency): 24 quadratic elements leave a discretisation error of 3e-5 in the third mode
    # (h^4), the shear 1e-5 (see tests/test_modal.py); 1e-4 bounds both
    w = np.sqrt(lam)
    np.testing.assert_allclose(w[[0, 2, 4]], CANTILEVER_BL**2, rtol=1e-4)
    np.testing.assert_allclose(w[[1, 3]], 2 * CANTILEVER_BL[:2] ** 2, rtol=1e-4)
    # residuals at round-off of the band solve (measured 1e-15 .. 1e-13; ARPACK's the same)
    assert residuals(K, M, lam, vec).max() <= 1e-11


def test_free_beam_six_rigid_body_modes_and_double_frequencies():
    """A free beam: the eigenvalue 0 six times (rigid-body motions), then pairs (EI1 = EI2): every
    copy found, with independent, M-orthonormal vectors -- the blocks of six see all six at once."""
    system, K, M = operators(beam(slender(), n=16))
    st = system.initial_state()
    info = {}
    lam, vec = eigen_pairs(K, M, 12, sigma=-1.0, symmetric=True, semidefinite=True, method="block", info=info)
    assert info["method"] == "block"
    # zero up to the round-off of a singular K over the smallest inertia, eps |K| / m: largest for
    # the twist about the axis with its polar inertia 2e-8 (measured 6e-6 against lambda_7 = 500,
    # ARPACK's alike); gebeam.modal.ZERO's rule, |omega| below 1e-2 of the lowest elastic one
    assert np.all(np.sqrt(np.abs(lam[:6])) <= 1e-2 * np.sqrt(lam[6]))
    Mc = M.tocsr()
    G = vec.T @ (Mc @ vec)
    d = np.sqrt(np.diag(G))
    # M-orthonormal to the orthogonalisation's round-off, the six rigid modes among themselves too
    np.testing.assert_allclose(G / np.outer(d, d), np.eye(12), atol=1e-10)
    # the six span the rigid-body motions: their M-projection holds each rigid field whole
    r = rigid_body_vectors(system, st)
    P = vec[:, :6] / d[:6]
    proj = P @ (P.T @ (Mc @ r))
    np.testing.assert_allclose(proj, r, atol=1e-8 * np.abs(r).max())
    # the elastic pairs: the two bending planes alike.  The convergence test bounds each copy within
    # 1e-10 (relative) of the pair; one block holds both, and they come out 1e-12 apart (measured;
    # ARPACK's single-vector Lanczos, even at tol = 0, leaves its second copies 4e-10 .. 2.3e-9 off)
    np.testing.assert_allclose(lam[6:12:2], lam[7:12:2], rtol=1e-11)
    assert residuals(K, M, lam[6:], vec[:, 6:]).max() <= 1e-11


def test_restart_and_fallback():
    system, K, M = operators(beam(slender(EI2=2.0), n=40, supports=[gb.Clamped("b.start")]))
    ref, _ = eigen_pairs(K, M, 10, sigma=-1.0, symmetric=True, semidefinite=True, tol=0.0, lanczos=False)
    # a basis of 24 vectors for 10 pairs: thick restarts needed (three, measured)
    info = {}
    lam, vec = eigen_pairs(K, M, 10, sigma=-1.0, symmetric=True, semidefinite=True, method="block", block=6,
                           basis=24, info=info)
    assert info["method"] == "block" and info["restarts"] >= 1
    np.testing.assert_allclose(lam, ref, rtol=1e-10)
    assert residuals(K, M, lam, vec).max() <= 1e-11
    # no restart allowed: the block solver gives up, ARPACK answers (and says so in info)
    info = {}
    lam, _ = eigen_pairs(K, M, 10, sigma=-1.0, symmetric=True, semidefinite=True, method="block", block=6,
                         basis=24, max_restarts=0, info=info)
    assert info["method"].startswith("ARPACK") and "did not converge" in info["method"]
    np.testing.assert_allclose(lam, ref, rtol=1e-10)
    with pytest.raises(ValueError, match="eigensolver"):
        eigen_pairs(K, M, 2, method="lanczos")


def stiff_column(ne=24, EI2=2.0):
    """The benchmark's column: EA / EI = 1e7, clamped, axial end load; EI1 = 1, EI2 = 2."""
    sec = gb.Section(EA=1e7, GA1=1e7, GA2=1e7, EI1=1.0, EI2=EI2, GJ=1.0)
    col = gb.Line("c", (0, 0, 0), (1, 0, 0), n_elements=ne, order=2, section=sec)
    return gb.Model(beams=[col], supports=[gb.Clamped("c.start")], loads=[gb.PointLoad("c.end", force=(-1.0, 0, 0))])


def test_buckling_of_a_stiff_column_in_the_stiffness_inner_product(monkeypatch):
    """Buckling's B = -K_G is indefinite: the block solver works in the K inner product, computed
    from products with B alone.  On the stiff column (EA / EI = 1e7, where ARPACK's Lanczos in the
    K inner product lost 4e-7) it agrees with Arnoldi to 1e-10, and with Euler's loads; so does
    the default path, Lanczos on the symmetric standard form (gebeam.buckling, eq. 4), to the
    round-off of its other solve."""
    from gebeam import buckling

    model = stiff_column()
    standard = gb.solve_buckling(model, n_modes=8)
    monkeypatch.setattr(buckling, "STANDARD_FORM", False)
    arnoldi = gb.solve_buckling(model, n_modes=8)
    block = gb.solve_buckling(model, n_modes=8, eigensolver="block")
    assert block.info["eigensolver"] == "block" and arnoldi.info["eigensolver"] == "ARPACK"
    np.testing.assert_allclose(block.buckling_factors, arnoldi.buckling_factors, rtol=1e-10)
    # the standard form solves through the two halves of the Cholesky factor (made straight), the
    # others through the LU's substitutions: on this ill-conditioned K_0 that moves the factors by
    # the solves' round-off -- against a reference free of it (the dense K_0^-1 B refined in long
    # double, tests/test_buckling_standard_form.py) measured 3.6e-8 for the standard form and
    # 1.6e-7 for Arnoldi on the block LU at the first factor: 3e-7 between them
    assert "standard form" in standard.info["eigensolver"]
    np.testing.assert_allclose(standard.buckling_factors, arnoldi.buckling_factors, rtol=3e-7)
    # (2k - 1)^2 pi^2 EI / (4 L^2) in both planes (EI = 1, 2), the 8 lowest: 24 quadratic elements
    # leave a discretisation error growing as ((2k - 1) h)^4, measured 3.3e-4 at the highest (k = 5,
    # EI = 1), 2e-7 at the lowest; 5e-4 bounds it
    k = np.arange(1, 6)
    exact = np.sort(np.concatenate([(2 * k - 1) ** 2 * np.pi**2 / 4 * EI for EI in (1.0, 2.0)]))[:8]
    np.testing.assert_allclose(block.buckling_factors, exact, rtol=5e-4)
    np.testing.assert_allclose(block.buckling_factors[:2], exact[:2], rtol=1e-6)
    # the modes: the same shapes (MAC 1 to the eigenvector's error, here the square of the residual)
    for a, b in zip(block.buckling_modes, arnoldi.buckling_modes):
        a, b = a.reshape(-1), b.reshape(-1)
        assert abs(a @ b) ** 2 / ((a @ a) * (b @ b)) >= 1 - 1e-9


def test_buckling_double_loads_and_the_indefinite_fallback():
    """EI1 = EI2: every critical load twice, both copies and two independent modes (one per
    plane).  With a shift past the first critical load, ``K0 - shift K1`` is indefinite: no inner
    product for the block solver, ARPACK's Arnoldi answers; preloaded past it, the shift back to the
    unloaded state makes it definite again, and the block solver serves."""
    model = stiff_column(ne=16, EI2=1.0)
    res = gb.solve_buckling(model, n_modes=6, eigensolver="block")
    lam = res.buckling_factors
    np.testing.assert_allclose(lam[0::2], lam[1::2], rtol=1e-10)
    for i in (0, 2, 4):
        a, b = res.buckling_modes[i].reshape(-1), res.buckling_modes[i + 1].reshape(-1)
        assert abs(a @ b) ** 2 / ((a @ a) * (b @ b)) <= 1e-8  # two planes: orthogonal shapes
    # the lowest load once more from the default path (Lanczos on the standard form: each within
    # its solve's round-off on this stiff K_0 of a reference free of it, see
    # test_buckling_standard_form.py: measured -3.7e-8 and -2.9e-8 here, 7.6e-9 apart): 1e-7
    assert lam[0] == pytest.approx(gb.solve_buckling(model, n_modes=2).buckling_factors[0], rel=1e-7)
    past = gb.solve_buckling(model, n_modes=2, eigensolver="block", shift=1.5 * lam[0])
    assert past.info["eigensolver"] == "ARPACK"
    # Arnoldi's Euclidean residual test bounds the eigenvalue's error by the residual times the
    # eigenvalue's condition number, large for this operator (not normal in the Euclidean inner
    # product: EA / EI = 1e7): measured 3.4e-9 about this shift, 1e-8 leaves room
    np.testing.assert_allclose(past.buckling_factors, lam[:2], rtol=1e-8)
    pre = gb.solve_buckling(model, n_modes=2, eigensolver="block", preload_factor=1.5 * lam[0])
    assert pre.info["eigensolver"] == "block"
    # the straight column's prebuckling path is linear: the same loads about the preloaded state,
    # up to the preload's Newton tolerance and eq. (3)'s difference step (1e-6 measured, 1e-8)
    np.testing.assert_allclose(pre.buckling_factors, lam[:2], rtol=1e-6)


def test_solve_modal_with_the_block_solver():
    model = beam(slender(), supports=[gb.Clamped("b.start")])
    a = gb.solve_modal(model, n_modes=6)
    b = gb.solve_modal(model, n_modes=6, eigensolver="block")
    assert b.info["eigensolver"] == "block"
    np.testing.assert_allclose(b.omega, a.omega, rtol=1e-9)  # ARPACK's second copies: 1e-11 .. 1e-9
    system = System(model.discretize())
    Mc = system.mass(system.initial_state()).tocsr()
    P = b.shapes.reshape(b.n_modes, -1).T
    np.testing.assert_allclose(P.T @ (Mc @ P), np.eye(6), atol=1e-10)  # mass-normalised, M-orthogonal


def test_symmetric_part_of_a_system_matrix():
    """``SystemMatrix.symmetric_part`` (what the block solver gets for buckling's K_1): the band
    and the condensed couplings averaged with their transposes, as the dense (A + A^T) / 2."""
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1.0, EI2=2.0, GJ=1.0)
    for order in (2, 3):  # one and two interior (condensed) nodes per element
        model = gb.Model(beams=[gb.Line("c", (0, 0, 0), (1, 0, 0), n_elements=6, order=order, section=sec)],
                         supports=[gb.Clamped("c.start")],
                         loads=[gb.PointLoad("c.end", force=(-3.0, 0.5, 0.0), follower=True)])
        system = System(model.discretize())
        K = system.stiffness(system.initial_state(), factor=1.0)  # a follower load: non-symmetric
        D = K.tocsr().toarray()
        assert K.asymmetry() > 1e-6  # the follower load's skew part: 5e-6 .. 9e-6 of the largest entry
        S = K.symmetric_part()
        # entries copied and averaged: exact up to one rounding of the average
        np.testing.assert_allclose(S.tocsr().toarray(), 0.5 * (D + D.T), rtol=0, atol=1e-15 * np.abs(D).max())
        assert S.is_symmetric(0.0)
