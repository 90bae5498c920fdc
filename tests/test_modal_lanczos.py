"""The lean shift-invert Lanczos of gebeam.eigen (the default for the vibration problem) against
ARPACK's Lanczos, against exact frequencies, inside double frequencies (every copy, checked by a
Sturm count), through its fallback; and the shortcuts around it (vectors as rows in the system's
ordering, the modal shapes' normalisation, the nodal rotary blocks' assembly) against the longer way."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

import gebeam as gb
import gebeam.eigen as eigen
from gebeam.eigen import eigen_pairs, largest_entries, node_order_vectors
from gebeam.linalg import Factorization
from gebeam.modal import _mass_normalise, rigid_body_vectors
from gebeam.system import System


def slender(EI1=1.0, EI2=1.0):
    """Euler-Bernoulli in practice: GA, EA = 1e6 EI (shear correction 1e-6), rotary inertia 1e-8."""
    return gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=EI1, EI2=EI2, GJ=1.0, rhoA=1.0, rhoI=(1e-8, 1e-8, 2e-8))


def beam(sec, n=24, supports=()):
    return gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=n, order=2, section=sec)],
                    supports=list(supports))


def operators(model):
    system = System(model.discretize())
    st = system.initial_state()
    return system, st, system.stiffness(st), system.mass(st)


CANTILEVER_BL = np.array([brentq(lambda b: np.cos(b) * np.cosh(b) + 1.0, g * 0.95, g * 1.05, xtol=1e-14)
                          for g in (1.875, 4.694, 7.855, 10.996)])
PSD = dict(symmetric=True, semidefinite=True)


def n_below(K, M, s):
    """The number of eigenvalues of ``K phi = lambda M phi`` below s: the negative pivots of K - s M
    (Sylvester's law of inertia; the fixed DOFs' ones on K's diagonal are positive)."""
    return Factorization(K.combined(M, 1.0, -s), symmetric=True).n_negative


# Both solvers stop where each Ritz pair's residual is below TOL = 1e-10 times its Ritz value theta
# = 1 / (lambda - sigma); the Ritz value is then within that residual of an eigenvalue (Bauer-Fike,
# symmetric), so |d theta| <= TOL |theta| and |d lambda| = |d theta| / theta^2 <= TOL |lambda -
# sigma|: the two solvers' values within 2 TOL |lambda - sigma| of each other (relative 4e-10 for
# a shift below the lowest eigenvalue, |sigma| <= lambda_1) -- simple eigenvalues converge far
# closer (the residual's square over the gap), as measured, but the tests ask only for the bound.
RTOL = 4e-10


def assert_within_the_bound(lam, ref, sigma):
    assert np.all(np.abs(lam - ref) <= 2 * eigen.TOL * np.abs(ref - sigma)), np.abs(lam - ref) / np.abs(ref - sigma)


@pytest.mark.parametrize("sigma", [-1.0, 400.0])  # the lowest; and an interior shift, theta of both signs
def test_lanczos_equals_arpack_and_euler_bernoulli(sigma):
    system, st, K, M = operators(beam(slender(EI2=4.0), supports=[gb.Clamped("b.start")]))
    info = {}
    lam, vec = eigen_pairs(K, M, 8, sigma=sigma, info=info, **PSD)
    assert info["method"] == "Lanczos" and info["solves"] >= 21  # the test waits for ARPACK's ncv = 20
    ref_info = {}
    ref, ref_vec = eigen_pairs(K, M, 8, sigma=sigma, lanczos=False, info=ref_info, **PSD)
    assert ref_info["method"] == "ARPACK"
    assert_within_the_bound(lam, ref, sigma)
    # the same vectors (each scaled to a unit largest entry, so the sign is fixed too): an
    # eigenvector's error is its residual over the gap, 1e-10 / 0.3 at most here (simple eigenvalues)
    np.testing.assert_allclose(vec, ref_vec, atol=1e-8)
    # the pairs' normwise backward errors |K phi - lambda M phi| / ((|K| + |lambda| |M|) |phi|) at
    # the band solve's round-off (measured 1e-15 .. 1e-13, ARPACK's alike): the purified vectors
    Kc, Mc = K.tocsr(), M.tocsr()
    r = Kc @ vec - (Mc @ vec) * lam
    scale = (abs(Kc).sum(axis=1).max() + np.abs(lam) * abs(Mc).sum(axis=1).max()) * np.abs(vec).max(axis=0)
    assert np.max(np.abs(r).max(axis=0) / scale) <= 1e-11
    if sigma < 0:
        # Euler-Bernoulli (beta L)^2 in the weak plane (EI = 1) and the stiff one (EI = 4: twice
        # the frequency): 24 quadratic elements leave 3e-5 in the third mode (h^4), the shear 1e-5
        w = np.sqrt(lam)
        np.testing.assert_allclose(w[[0, 2, 4]], CANTILEVER_BL[:3] ** 2, rtol=1e-4)
        np.testing.assert_allclose(w[[1, 3]], 2 * CANTILEVER_BL[:2] ** 2, rtol=1e-4)


def test_rows_in_the_system_ordering_are_mass_orthonormal():
    """``ordered=True``: the Ritz vectors as rows in the system's ordering, B-normalised from the
    recurrence's own numbers (no product with M); M-orthonormal to the full reorthogonalisation's
    round-off (measured 3e-15 at 120,006 DOFs; 1e-12 leaves room), the same vectors as the
    node-order ones."""
    system, st, K, M = operators(beam(slender(EI2=2.0), n=40, supports=[gb.Clamped("b.start")]))
    lam, rows = eigen_pairs(K, M, 10, sigma=-1.0, ordered=True, **PSD)
    Mc = M.ordered_csr()
    np.testing.assert_allclose(rows @ (Mc @ rows.T), np.eye(10), atol=1e-12)
    lam2, vec = eigen_pairs(K, M, 10, sigma=-1.0, **PSD)
    assert np.array_equal(lam, lam2)
    phi = node_order_vectors(system, rows)
    np.testing.assert_allclose(phi / phi[largest_entries(phi.T), np.arange(10)], vec, rtol=0, atol=1e-14)


def test_double_frequencies_every_copy_by_a_sturm_count():
    """A round cantilever: every frequency twice (two bending planes) and torsion between.  The
    Lanczos returns both copies of each: the number of eigenvalues below a shift just above the
    largest returned one (Sturm count) equals the number returned, the copies agree as ARPACK's do
    (its second copies 1e-11 .. 1e-9 off at 120,006 DOFs, docs/performance.md section 15; measured
    here 1e-12; 1e-9 bounds both) and match the block solver's, which holds both in one block."""
    system, st, K, M = operators(beam(slender(), n=30, supports=[gb.Clamped("b.start")]))
    for n in (6, 8, 12):  # asked for up to and across a pair's copies
        info = {}
        lam, vec = eigen_pairs(K, M, n, sigma=-1.0, info=info, **PSD)
        assert info["method"] == "Lanczos"
        block, _ = eigen_pairs(K, M, n, sigma=-1.0, method="block", **PSD)
        np.testing.assert_allclose(lam, block, rtol=1e-9)
        assert n_below(K, M, lam[-1] * (1 + 1e-6)) == n
        bending = np.isclose(lam[:-1], lam[1:], rtol=1e-9)
        assert bending.sum() >= n // 2 - 1


def test_free_beam_rigid_body_modes_and_pairs_by_solve_modal():
    """A free beam through solve_modal (the Lanczos by default): six zero frequencies (rigid-body
    motions, reported as zeros by modal's rule) spanning every rigid field, then the free-free
    bending pairs, against Euler-Bernoulli's cos(bL) cosh(bL) = 1 within the discretisation's 1e-4."""
    model = beam(slender(), n=24)
    m = gb.solve_modal(model, n_modes=10)
    assert m.info["eigensolver"] == "Lanczos"
    assert m.rigid.sum() == 6 and np.all(m.omega[:6] == 0)
    bl = np.array([brentq(lambda b: np.cos(b) * np.cosh(b) - 1.0, g * 0.98, g * 1.02, xtol=1e-14)
                   for g in (4.730, 7.853)])
    np.testing.assert_allclose(m.omega[6:10], np.repeat(bl**2, 2), rtol=1e-4)
    system, st, K, M = operators(model)
    P = m.shapes.reshape(m.n_modes, -1).T
    Mc = M.tocsr()
    np.testing.assert_allclose(P.T @ (Mc @ P), np.eye(10), atol=1e-9)
    r = rigid_body_vectors(system, st)
    R = P[:, :6]
    np.testing.assert_allclose(R @ (R.T @ (Mc @ r)), r, atol=1e-8 * np.abs(r).max())
    # against the block solver, which holds both copies of a pair in one block (its copies equal
    # to 1e-12): the first copies to the convergence test's bound; a second copy comes out of
    # round-off in a single-vector Krylov space, with no bound of the test: measured 4.8e-9 (omega
    # 2.4e-9) here, ARPACK's 2.3e-9 on the same pair; 1e-8 on omega^2
    block, _ = eigen_pairs(K, M, 10, sigma=m.info["shift"], method="block", tol=1e-14, **PSD)
    np.testing.assert_allclose(m.omega[6::2] ** 2, block[6::2], rtol=RTOL)
    np.testing.assert_allclose(m.omega[7::2] ** 2, block[7::2], rtol=1e-8)


def test_fallback_to_arpack_where_the_basis_is_too_small(monkeypatch):
    system, st, K, M = operators(beam(slender(EI2=2.0), n=30, supports=[gb.Clamped("b.start")]))
    ref, _ = eigen_pairs(K, M, 8, sigma=-1.0, lanczos=False, **PSD)
    monkeypatch.setattr(eigen, "LANCZOS_BASIS", (1, 2))  # 10 vectors for 8 pairs: not enough
    info = {}
    lam, _ = eigen_pairs(K, M, 8, sigma=-1.0, info=info, **PSD)
    assert info["method"] == "ARPACK (the Lanczos did not converge within its basis)"
    assert np.array_equal(lam, ref)


def test_modal_shapes_by_rows_equal_the_node_order_normalisation():
    """solve_modal's shapes (rows in the system's ordering, mass-normalised by the Lanczos, one
    permutation, signed by their largest entry) against eigen_pairs' node-order vectors normalised
    by :func:`_mass_normalise`: equal to round-off (1e-13: the sums of a few hundred terms), the
    effective masses too; and a model with a tie (two beams joined by a Tie of all six DOFs: the
    slaves' values from their masters) goes the same way."""
    a = gb.Line("a", (0, 0, 0), (1, 0, 0), n_elements=6, order=2, section=slender())
    b = gb.Line("b", (1 + 1e-6, 0, 0), (1 + 1e-6, 0.7, 0.4), n_elements=6, order=2, section=slender(EI2=2.0))
    tied = gb.Model(beams=[a, b], supports=[gb.Clamped("a.start")],
                    constraints=[gb.Tie("b.start", "a.end")])
    for model in (beam(slender(EI2=3.0), n=20, supports=[gb.Clamped("b.start")]), tied):
        m = gb.solve_modal(model, n_modes=6)
        system, st, K, M = operators(model)
        lam, phi = eigen_pairs(K, M, 6, sigma=m.info["shift"], **PSD)
        np.testing.assert_array_equal(m.omega, np.sqrt(lam))
        ref = _mass_normalise(phi, M)
        assert np.max(np.abs(m.shapes - ref.T.reshape(6, -1, 6))) <= 1e-13 * np.max(np.abs(ref))
        r = rigid_body_vectors(system, st)
        eff = np.abs(ref.T @ (M @ r)) ** 2
        assert np.max(np.abs(m.effective_mass - eff)) <= 1e-13 * np.max(eff)
        # the tie's slave node moves with its master
        sets = system.disc.node_sets
        if "a.end" in sets:
            i, j = sets["a.end"][0], sets["b.start"][0]
            assert np.array_equal(m.shapes[:, i], m.shapes[:, j]) and np.abs(m.shapes[:, i]).max() > 0
        # every shape's largest entry positive
        flat = m.shapes.reshape(6, -1)
        assert np.all(flat[np.arange(6), np.argmax(np.abs(flat), axis=1)] > 0)


def test_largest_entries_is_argmax_of_the_magnitudes():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(7, 50))
    X[1, [4, 9]] = [-5.0, 5.0]  # a tie between a negative and a positive entry: the first wins
    X[2, [3, 8]] = [6.0, -6.0]
    X[3] = 0.0
    np.testing.assert_array_equal(largest_entries(X), np.argmax(np.abs(X), axis=1))


def test_nodal_rotary_blocks_by_flat_positions_equal_fancy_indexing():
    """System._add_node_blocks (kept flat positions) against ``K[perm, bw, 3:, 3:] += B`` with the
    fixed DOFs' rows and columns left out: bit for bit, on a model with some rotations fixed."""
    sec = gb.Section(EA=1, GA1=1, GA2=1, EI1=1, EI2=1, GJ=1, rhoA=1, rhoI=(1, 2, 3))
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=7, order=3, section=sec)],
                     supports=[gb.Support("b.end", ("rx", "uy")), gb.Support("b.start", ("rz", "ry"))])
    s = System(model.discretize())
    B = np.random.default_rng(0).normal(size=(s.n_nodes, 3, 3))
    for _ in range(2):  # the positions computed, then kept
        s.begin()
        s.tangent_for_adding()
        s._add_node_blocks(B)
        new = s.K.copy()
        s.begin()
        s.tangent_for_adding()
        free = ~s.fixed_by_node[:, 3:]
        s.K[s.perm, s.block_bandwidth, 3:, 3:] += B * (free[:, :, None] & free[:, None, :])
        assert np.array_equal(new, s.K) and np.abs(new).sum() > 0


def test_a_double_frequency_in_the_canonical_basis():
    """A round cantilever's pairs (the y and z bending planes) come out pure -- one shape without
    uz, the other without uy, the one that participates in y (in-plane) first -- whichever basis
    of the pair the eigensolver returned (Lanczos, ARPACK, block); and a free beam's six rigid-body
    modes as the translations x, y, z, then the rotations (each participating in its own field)."""
    model = beam(slender(), n=20, supports=[gb.Clamped("b.start")])
    for solver in ("arpack", "block"):
        m = gb.solve_modal(model, n_modes=4, eigensolver=solver)
        uy = np.abs(m.shapes[:, :, 1]).max(axis=1)
        uz = np.abs(m.shapes[:, :, 2]).max(axis=1)
        # the other plane's part: round-off of the reflection (1e-12 of the shape's size)
        np.testing.assert_allclose(uz[[0, 2]], 0.0, atol=1e-10 * uy.max())
        np.testing.assert_allclose(uy[[1, 3]], 0.0, atol=1e-10 * uz.max())
    m = gb.solve_modal(beam(slender(), n=16), n_modes=8)
    eff = m.effective_mass[:6]  # (6 modes, 6 fields)
    np.testing.assert_allclose(eff - np.diag(np.diag(eff)), 0.0, atol=1e-10 * eff.max())
    assert np.all(np.diag(eff)[:3] > 0.99 * m.total_mass[:3])  # each translation whole


def test_mass_at_the_reference_and_the_rigid_fields():
    """System.mass at a state whose nodes have not turned (q = (1, 0, 0, 0): R J R^T = J taken
    as is) equals the general path bit for bit (q = (-1, 0, 0, 0), the same rotation through
    quat_to_matrix); and rigid_body_vectors equals the cross products e_k x (x - p)."""
    model = beam(slender(EI2=2.0), n=10, supports=[gb.Clamped("b.start")])
    system = System(model.discretize())
    st = system.initial_state()
    M = system.mass(st).blocks.copy()
    turned = st.copy()
    turned.q[:, 0] = -1.0
    assert np.array_equal(system.mass(turned).blocks, M)
    st.x[:, 1] += np.linspace(0.0, 0.3, system.n_nodes)  # off the axis
    p = np.array([0.4, 0.1, -0.2])
    r = rigid_body_vectors(system, st, p).reshape(-1, 6, 6)
    for k in range(3):
        ref = np.cross(np.eye(3)[k], st.x - p)
        ref[system.fixed_by_node[:, :3]] = 0.0
        np.testing.assert_array_equal(r[:, :3, 3 + k], ref)
