"""The eigensolvers' fast paths (issues 17/18 benchmarks): the matrices as CSR in the system's
ordering, the in-place solve of a kept factorisation, the one-column band solve, the reuse of a
factorisation, the mesh's element node views -- each against the plain path it replaces."""

from __future__ import annotations

import numpy as np
import pytest

import gebeam as gb
from gebeam.eigen import eigen_pairs
from gebeam.system import System


def _column(n=12, order=2, EI2=2.0):
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1.0, EI2=EI2, GJ=1.0, rhoA=1.0, rhoI=(1e-3, 1e-3, 2e-3))
    col = gb.Line("c", (0, 0, 0), (1, 0, 0), n_elements=n, order=order, section=sec)
    return gb.Model(beams=[col], supports=[gb.Clamped("c.start")], loads=[gb.PointLoad("c.end", force=(-1.0, 0, 0))])


def _tied_frame():
    """A quadratic beam (condensed) and a linear one whose first node is tied to its end (the tie
    eliminated from the matrices) in all DOFs but the rotation about z: a hinge."""
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=(1e-3, 1e-3, 2e-3))
    a = gb.Line("a", (0, 0, 0), (1, 0, 0), n_elements=6, order=2, section=sec)
    b = gb.Line("b", (1 + 1e-6, 0, 0), (1 + 1e-6, 1, 0), n_elements=5, order=1, section=sec)
    return gb.Model(beams=[a, b], supports=[gb.Clamped("a.start"), gb.Clamped("b.end")],
                    constraints=[gb.Tie("b.start", "a.end", ("ux", "uy", "uz", "rx", "ry"))])


def _dense_node_order(A):
    return A.tocsr().toarray()


def test_ordered_csr_and_products_equal_the_node_order_matrix():
    assert System(_tied_frame().discretize()).ties[0].size == 5  # the slave DOFs' rows and columns
    for model in (_column(), _column(order=3), _tied_frame()):
        system = System(model.discretize(), condense=True)
        assert any(system.condensed)  # the couplings' entries are in the CSR
        st = system.initial_state()
        p = system.node_order
        for A in (system.stiffness(st), system.mass(st)):
            dense = _dense_node_order(A)
            # the CSR in the system's ordering is the node-order matrix permuted: exactly, the
            # same entries copied (no arithmetic)
            assert np.array_equal(A.ordered_csr().toarray()[np.ix_(p, p)], dense)
            x = np.random.default_rng(1).normal(size=(system.ndof, 3))
            # one product in a different order of summation than the dense one: round-off only
            assert np.allclose(A @ x, dense @ x, rtol=0, atol=1e-12 * np.abs(dense).max() * np.abs(x).max())


def test_solve_ordered_and_the_one_column_band_solve_equal_a_dense_solve():
    system = System(_column(n=30).discretize(), condense=True)
    st = system.initial_state()
    K = system.stiffness(st) + 3.0 * system.mass(st)
    lu = K.factor()
    dense = _dense_node_order(K)
    b = np.random.default_rng(2).normal(size=system.ndof)
    ref = np.linalg.solve(dense, b)
    # the one-column path (solve_factored's nc == 1 branch) and the many-column path agree with
    # LAPACK's dense solve to the condition number's round-off (K ~ 1e4 / h against M h: 1e-10)
    for x in (lu.solve(b), lu.solve(np.c_[b, b])[:, 1]):
        assert np.abs(x - ref).max() <= 1e-10 * np.abs(ref).max()
    B = np.empty((system.ndof, 1))
    B[system.node_order, 0] = b
    lu.solve_ordered(B, check=False)  # in place, the system's ordering
    assert np.abs(B[system.node_order, 0] - ref).max() <= 1e-10 * np.abs(ref).max()


def test_eigen_pairs_with_a_kept_factorisation_and_the_lanczos_path():
    system = System(_column(n=16, EI2=1.0).discretize())
    st = system.initial_state()
    K, M = system.stiffness(st), system.mass(st)
    lam, _ = eigen_pairs(K, M, 6)
    lam2, _ = eigen_pairs(K, M, 6, factorization=K.factor())
    # the same factorisation, whether made inside or given: the same Ritz values to ARPACK's
    # tolerance (tol=0: machine precision; 1e-10 leaves room for the operator's conditioning)
    assert np.allclose(lam, lam2, rtol=1e-10)
    # Lanczos in the mass inner product (the symmetric path) against Arnoldi (the general one);
    # EI1 = EI2: every bending frequency double, and the two shapes of a pair independent
    lam3, vec3 = eigen_pairs(K, M, 6, symmetric=True, semidefinite=True)
    assert np.allclose(np.sort(lam3), np.sort(lam), rtol=1e-9)
    assert np.allclose(lam3[0], lam3[1], rtol=1e-9)
    G = vec3.T @ (M @ vec3)  # M-orthogonal: off-diagonal below 1e-8 of the diagonal
    assert np.abs(G - np.diag(np.diag(G))).max() <= 1e-8 * np.abs(np.diag(G)).max()


def test_element_nodes_are_views_of_the_connectivity():
    disc = _tied_frame().discretize()
    en = disc.element_nodes
    assert len(en) == disc.n_elements == 11
    conn = np.concatenate([g.conn[np.argsort(g.elements)] for g in disc.groups if g.order == 2])
    assert all(np.array_equal(en[e], conn[e]) for e in range(6))
    assert np.array_equal(en[-1], en[10]) and len(en[2:5]) == 3
    assert np.array_equal(disc.nodes("a"), np.unique(np.concatenate([en[e] for e in range(6)])))


def test_combined_and_in_place_scaling_equal_the_operators():
    system = System(_column(n=6).discretize(), condense=True)
    st = system.initial_state()
    K, M = system.stiffness(st), system.mass(st)
    ref = (2.0 * K + (-3.0) * M).tocsr().toarray()
    # the same products and one sum per entry, in another order of operations: round-off only
    assert np.allclose(K.combined(M, 2.0, -3.0).tocsr().toarray(), ref, rtol=0, atol=1e-14 * np.abs(ref).max())
    # A - sigma B with a = 1 exactly as A - (sigma B): bitwise
    assert np.array_equal(K.combined(M, 1.0, -0.7).blocks, (K - 0.7 * M).blocks)
    C = K.combined(M, 1.0, 0.0)
    C.tocsr()
    C *= 2.5  # in place, the kept sparse copies dropped
    assert np.array_equal(C.tocsr().toarray(), (2.5 * K).tocsr().toarray())


def test_inverse_logdet_equals_numpy():
    from gebeam.compiled import blockband

    rng = np.random.default_rng(3)
    for n in (6, 12):  # a quadratic and a cubic element's interior blocks
        A = rng.normal(size=(50, n, n)) + 0.1 * np.eye(n)
        inv = np.empty_like(A)
        sign, logdet = blockband.inverse_logdet(A, inv)
        sg, ld = np.linalg.slogdet(A)
        # Gauss-Jordan with partial pivoting against LAPACK's LU: round-off of well-conditioned
        # random matrices (cond ~1e2-1e3): 1e-10 relative
        assert np.allclose(inv, np.linalg.inv(A), rtol=0, atol=1e-10 * np.abs(np.linalg.inv(A)).max())
        assert sign == np.prod(sg) and logdet == pytest.approx(ld.sum(), rel=1e-12)
    A[7] = 0.0  # a singular block: sign 0
    assert blockband.inverse_logdet(A, inv)[0] == 0.0


def test_asymmetry_of_the_band_equals_the_dense_matrix():
    model = _column(n=8)
    model.loads[0].follower = True  # a follower load: a non-symmetric load stiffness
    system = System(model.discretize(), condense=True)
    K = system.stiffness(system.initial_state(), factor=3.0)
    dense = K.tocsr().toarray()
    ref = np.abs(dense - dense.T).max() / np.abs(dense).max()
    assert ref > 1e-6 and K.asymmetry() == pytest.approx(ref, rel=1e-12)  # the same entries compared
    S = system.stiffness(system.initial_state(), factor=0.0)
    assert S.asymmetry() <= 1e-14 and S.is_symmetric()


def _span_distance(U, V):
    """The largest sine of the principal angles between the spans of U and V (columns)."""
    Qu, _ = np.linalg.qr(U)
    Qv, _ = np.linalg.qr(V)
    return float(np.linalg.norm(Qv - Qu @ (Qu.T @ Qv), 2))


@pytest.mark.parametrize("standard_form", [False, True])
def test_arnoldi_returns_an_orthonormal_basis_of_a_double_buckling_load(monkeypatch, standard_form):
    """A round column (EI1 = EI2) buckles at double loads.  ARPACK's Arnoldi returns the two copies
    with independent but oblique vectors (|cos| 0.84 measured); eigen_pairs replaces each cluster's
    vectors by an orthonormal basis of their span.  That span is the eigenspace: the block solver's
    (which returns every copy, B-orthonormal) spans the same plane to 1e-6 (both converge their
    residuals to TOL = 1e-10 relative; the vectors' error is that over the gap to the next load,
    a factor 9: 1e-9, and 1e-6 leaves room for the band's round-off).  The same holds for the
    default path of dead loads, Lanczos on the symmetric standard form (buckling.STANDARD_FORM,
    whose copies come out K_0-orthogonal and are made an orthonormal basis the same way)."""
    from gebeam import buckling

    monkeypatch.setattr(buckling, "STANDARD_FORM", standard_form)
    model = _column(n=40, EI2=1.0)
    arpack = gb.solve_buckling(model, n_modes=4)
    block = gb.solve_buckling(model, n_modes=4, eigensolver="block")
    fa, fb = np.real(arpack.buckling_factors), np.real(block.buckling_factors)
    # Euler's cantilever, P = pi^2 EI / (4 L^2) and 9 times it; 40 quadratic elements and shear
    # (EI / (GA L^2) = 1e-4) put the first at 1 + 4e-8 of it
    assert np.allclose(fa, np.pi**2 / 4 * np.array([1, 1, 9, 9]), rtol=1e-5)
    assert np.allclose(fa, fb, rtol=1e-10)
    for pair in ((0, 1), (2, 3)):
        Va = arpack.data["buckling_modes"][list(pair)].reshape(2, -1).T
        Vb = block.data["buckling_modes"][list(pair)].reshape(2, -1).T
        Va = Va / np.linalg.norm(Va, axis=0)
        assert abs(Va[:, 0] @ Va[:, 1]) < 1e-12  # orthogonal: an SVD's left vectors, to round-off
        assert _span_distance(Va, Vb) < 1e-6
    assert "dependent" not in arpack.info.get("eigensolver", "")
    assert ("standard form" in arpack.info["eigensolver"]) == standard_form


def test_dependent_copies_of_a_multiple_eigenvalue_go_to_the_block_solver(monkeypatch):
    """Where Arnoldi's copies of a multiple eigenvalue came out as one vector (their span smaller
    than the multiplicity), eigen_pairs answers with the block solver on the same factorisation,
    for a symmetric problem: every copy, with independent vectors."""
    from gebeam import buckling, eigen

    monkeypatch.setattr(buckling, "STANDARD_FORM", False)  # Arnoldi's path (eigen_pairs)
    lam = np.array([1.0, 1.0 + 1e-12, 2.0])
    v = np.random.default_rng(0).normal(size=(30, 3))
    v[:, 1] = v[:, 0] * (1 + 1e-9)
    _, dependent = eigen._cluster_bases(lam, v)
    assert dependent
    _, dependent = eigen._cluster_bases(lam, np.random.default_rng(1).normal(size=(30, 3)))
    assert not dependent
    model = _column(n=16, EI2=1.0)
    reference = gb.solve_buckling(model, n_modes=2, eigensolver="block")
    monkeypatch.setattr(eigen, "_cluster_bases", lambda lam, vec: (vec, True))
    result = gb.solve_buckling(model, n_modes=2)  # ARPACK first, as by default
    assert result.info["eigensolver"] == "block"
    # the same solver on the same operators and factorisation: the same values to round-off
    assert np.allclose(result.buckling_factors, reference.buckling_factors, rtol=1e-12)
