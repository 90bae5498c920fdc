"""Buckling under dead loads by symmetric Lanczos on the standard form ``F^-1 B F^-T`` (gebeam.buckling
eq. 4, the default where K_0 is positive definite at shift zero), and the factor ``K_0 = F F^T``
it stands on (gebeam.linalg.CholeskyFactor) -- each against the path it replaces (shift-invert
Arnoldi on the block LU) or a dense computation."""

from __future__ import annotations

import numpy as np
import pytest

import gebeam as gb
from gebeam import buckling
from gebeam.eigen import eigen_pairs
from gebeam.linalg import CholeskyFactor, Factorization, SystemMatrix
from gebeam.system import System


def _column(ne=24, order=2, EA=1e4, EI2=2.0, follower=False):
    sec = gb.Section(EA=EA, GA1=EA, GA2=EA, EI1=1.0, EI2=EI2, GJ=1.0, rhoA=1.0, rhoI=(1e-3, 1e-3, 2e-3))
    col = gb.Line("c", (0, 0, 0), (1, 0, 0), n_elements=ne, order=order, section=sec)
    return gb.Model(beams=[col], supports=[gb.Clamped("c.start")],
                    loads=[gb.PointLoad("c.end", force=(-1.0, 0, 0), follower=follower)])


def _tied_frame():
    """A quadratic beam (condensed) and a linear one tied to its end in all DOFs but rz."""
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=(1e-3, 1e-3, 2e-3))
    a = gb.Line("a", (0, 0, 0), (1, 0, 0), n_elements=6, order=2, section=sec)
    b = gb.Line("b", (1 + 1e-6, 0, 0), (1 + 1e-6, 1, 0), n_elements=5, order=1, section=sec)
    return gb.Model(beams=[a, b], supports=[gb.Clamped("a.start"), gb.Clamped("b.end")],
                    constraints=[gb.Tie("b.start", "a.end", ("ux", "uy", "uz", "rx", "ry"))])


def _dense_ordered(A):
    return A.ordered_csr().toarray()


@pytest.mark.parametrize("model", [_column(ne=10, order=1), _column(ne=10, order=2), _column(ne=6, order=3),
                                   _tied_frame()], ids=["linear", "quadratic", "cubic", "tied"])
def test_cholesky_factor_of_a_positive_definite_matrix(model):
    """``F^-1 A F^-T = I`` (dense, in the system's ordering), ``F^-T F^-1 = A^-1`` (the LU's solve),
    forward and back transposes of each other, one column as many: K + 3 M is positive definite
    and well conditioned (1e4 / h against 3 h), so all of these hold to 1e-10 of its scale."""
    system = System(model.discretize(), condense=True)
    st = system.initial_state()
    A = system.stiffness(st) + 3.0 * system.mass(st)
    lu = A.factor()
    assert lu.cholesky() is not None and lu.n_negative == 0
    n = system.ndof
    for ch in (lu.cholesky(), CholeskyFactor.factor(A)):  # from the LU, and straight
        _check_cholesky_factor(system, A, lu, ch)
    blocks = A.blocks.copy()
    straight = CholeskyFactor.factor(A).forward(np.eye(n))
    assert np.array_equal(CholeskyFactor.factor(SystemMatrix(system, blocks, A.couplings), overwrite=True).forward(
        np.eye(n)), straight)  # the matrix's band taken over: the same factor bit for bit


def _check_cholesky_factor(system, A, lu, ch):
    n = system.ndof
    Finv = ch.forward(np.eye(n))  # F^-1 applied to the identity's columns
    FinvT = ch.back(np.eye(n))
    dense = _dense_ordered(A)
    assert np.abs(Finv @ dense @ Finv.T - np.eye(n)).max() <= 1e-10
    # back is the transpose of forward (the same operations transposed): to round-off
    assert np.abs(FinvT - Finv.T).max() <= 1e-12 * np.abs(Finv).max()
    b = np.random.default_rng(3).normal(size=(n, 2))
    x = ch.back(ch.forward(b.copy()))
    ref = lu.solve_ordered(b.copy(), check=False)
    assert np.abs(x - ref).max() <= 1e-10 * np.abs(ref).max()
    xs = ch.solve(b)  # node order, as Factorization.solve
    assert np.abs(xs - lu.solve(b)).max() <= 1e-10 * np.abs(ref).max()
    # the one-column kernels (registers, quadratic elements) against the many-column ones
    one = ch.forward(np.ascontiguousarray(b[:, :1]))
    assert np.allclose(one[:, 0], ch.forward(b.copy())[:, 0], rtol=0, atol=1e-14 * np.abs(one).max())
    one = ch.back(np.ascontiguousarray(b[:, :1]))
    assert np.allclose(one[:, 0], ch.back(b.copy())[:, 0], rtol=0, atol=1e-14 * np.abs(one).max())


def test_no_cholesky_factor_of_an_indefinite_or_non_symmetric_matrix():
    """An indefinite matrix (K - s M past the first eigenvalue) has no Cholesky factor, nor has a
    non-symmetric one (a follower load's tangent)."""
    system = System(_column(ne=10).discretize(), condense=True)
    st = system.initial_state()
    K, M = system.stiffness(st), system.mass(st)
    lu = (K - 1e3 * M).factor()
    assert lu.n_negative > 0 and lu.cholesky() is None and CholeskyFactor.factor(K - 1e3 * M) is None
    system = System(_column(ne=10, follower=True).discretize(), condense=True)
    st = system.initial_state()
    system.update(st, np.full((system.n_nodes, 6), 1e-3))
    K = system.stiffness(st)
    assert not K.is_symmetric() and K.factor().cholesky() is None


def test_verify_is_the_check_at_construction():
    """``Factorization(check=False).verify()`` is the probe of ``check=True``: the same method and
    the same solve, bit for bit."""
    system = System(_column(ne=10).discretize(), condense=True)
    K = system.stiffness(system.initial_state())
    a, b = Factorization(K), Factorization(K, check=False)
    assert not b.checked and b.verify().checked
    x = np.random.default_rng(4).normal(size=system.ndof)
    assert a.method == b.method and np.array_equal(a.solve(x), b.solve(x))


def test_symmetrize_is_the_symmetric_part_in_place():
    """``A.symmetrize()`` equals ``A.symmetric_part()`` bit for bit (each entry the same mean)."""
    system = System(_column(ne=10, follower=True).discretize(), condense=True)
    st = system.initial_state()
    system.update(st, np.full((system.n_nodes, 6), 1e-3))
    K = system.stiffness(st)
    ref = K.symmetric_part()
    K.symmetrize()
    assert np.array_equal(K.blocks, ref.blocks)
    for (p, q), (r, s) in zip(K.couplings, ref.couplings):
        assert np.array_equal(p, r) and np.array_equal(q, s)
    assert K.asymmetry() == 0.0


def _pencil(model, eps):
    """K_0 and B = -K_1 (eq. 2 of gebeam.buckling, straight column: eq. 3 is eq. 2) of ``model``
    about its reference state, with the derivative step ``eps`` of a run (``info``), B's
    symmetric part, as the buckling path forms them."""
    system = System(model.discretize())
    base = system.initial_state()
    q = system.load_vector(base, 0.0)
    K0 = system.stiffness(base, 0.0, 0.0)
    u = K0.factor().solve(q.reshape(-1)).reshape(q.shape)
    plus, minus = base.copy(), base.copy()
    system.update(plus, eps * u)
    system.update(minus, -eps * u)
    B = system.stiffness(minus, 0.0, -eps).combined(system.stiffness(plus, 0.0, eps), 1.0, -1.0)
    B *= 0.5 / eps
    return system, K0, B.symmetrize(), u


def _refined_factors(K0, B, n):
    """The n lowest critical factors of ``K_0 phi = mu B phi`` from the dense ``K_0^-1 B``, its
    columns solved by the block LU and refined with residuals in long double (80-bit, eps 1e-19)
    until they are exact to double precision: a reference free of the solves' round-off."""
    A, Bd = K0.ordered_csr().toarray(), B.ordered_csr().toarray()
    lu = K0.factor()
    X = lu.solve_ordered(Bd.copy(), check=False)
    for _ in range(4):
        R = (Bd.astype(np.longdouble) - A.astype(np.longdouble) @ X.astype(np.longdouble)).astype(float)
        X += lu.solve_ordered(np.ascontiguousarray(R), check=False)
    theta = np.linalg.eigvals(X)
    theta = theta[np.argsort(-np.abs(theta))][:n]
    return np.sort(1.0 / theta.real)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_standard_form_equals_arnoldi(monkeypatch, order):
    """The default path (Lanczos on the standard form, K_0's Cholesky factor made straight) against
    shift-invert Arnoldi on the block LU (``STANDARD_FORM = False``, the path before it) and both
    against a reference free of the solves' round-off (:func:`_refined_factors`), on a column of
    moderate stiffness (EA / EI = 1e4).  Both eigensolvers converge their Ritz residuals to TOL =
    1e-10, whose error on a symmetric eigenvalue (the residual's square over the gap) is far below
    what is left: the round-off of the solves with K_0, whose bending directions are 1e5 below
    its axial ones here (EA / h^2 against EI), amplified by that condition -- measured against
    the reference, the standard form 0.7e-10 (quadratic) to 2.3e-10 (cubic) and Arnoldi 1.1e-10
    to 1.6e-10; 5e-10 each leaves room.  The vectors' error is the residual over the gap (1e-10 /
    0.1 at the sixth); 1e-8 on the modes."""
    model = _column(ne=30, order=order)
    res = gb.solve_buckling(model, n_modes=6)
    monkeypatch.setattr(buckling, "STANDARD_FORM", False)
    ref = gb.solve_buckling(model, n_modes=6)
    assert "standard form" in res.info["eigensolver"] and ref.info["eigensolver"] == "ARPACK"
    _, K0, B, _ = _pencil(model, res.info["derivative_step"])
    exact = _refined_factors(K0, B, 6)
    np.testing.assert_allclose(np.sort(res.buckling_factors), exact, rtol=5e-10)
    np.testing.assert_allclose(np.sort(ref.buckling_factors), exact, rtol=5e-10)
    for a, b in zip(res.buckling_modes, ref.buckling_modes):  # both scaled to unit largest entry
        assert min(np.abs(a - b).max(), np.abs(a + b).max()) <= 1e-8
    # Euler's cantilever, (2k - 1)^2 pi^2 EI / (4 L^2), EI = 1 and 2: the two lowest within the
    # shear deformation (P / GA = 2.5e-4 of EA = 1e4 at the first) and the discretisation: 1e-3
    np.testing.assert_allclose(res.buckling_factors[:2], np.pi**2 / 4 * np.array([1.0, 2.0]), rtol=1e-3)


def test_standard_form_on_a_stiff_column_is_arnoldi_with_the_same_solve():
    """On the benchmark's stiff column (EA / EI = 1e7) the two paths differ by the round-off of
    their solves on an ill-conditioned K_0 (the Cholesky halves against the LU's substitutions):
    Arnoldi run with its solves through the same Cholesky factor (made straight,
    CholeskyFactor.factor, as the path makes it), ``(F F^T)^-1 B``, gives the standard form's
    factors to 1e-12 (measured 1e-13); the difference is the solve's, not the eigensolver's.
    Against a reference free of the solves' round-off (:func:`_refined_factors`; a Rayleigh
    quotient in long double of its vectors agrees with it to 1e-10) the straight Cholesky factor
    is the more accurate: measured 3.6e-8 off at the first factor, Arnoldi with the LU's solve
    1.6e-7 (the LU's pivot blocks carry the axial stiffness, 1e7 times the bending one, into the
    bending directions' round-off; the Cholesky is backward stable without pivoting): 1e-7 and
    5e-7."""
    from scipy.sparse.linalg import LinearOperator, eigs

    model = _column(ne=24, EA=1e7, EI2=1.0)
    model.supports.append(gb.Support("all", ("uz", "rx", "ry")))
    res = gb.solve_buckling(model, n_modes=3)
    system = System(model.discretize())
    base = system.initial_state()
    q = system.load_vector(base, 0.0)
    K0 = system.stiffness(base, 0.0, 0.0)
    lu0 = K0.factor()
    ch = CholeskyFactor.factor(K0)
    u = ch.solve(q.reshape(-1)).reshape(q.shape)
    eps = res.info["derivative_step"]
    plus, minus = base.copy(), base.copy()
    system.update(plus, eps * u)
    system.update(minus, -eps * u)
    B = system.stiffness(minus, 0.0, -eps).combined(system.stiffness(plus, 0.0, eps), 1.0, -1.0)
    B *= 0.5 / eps
    B.symmetrize()
    Bc, n = B.ordered_csr(), system.ndof

    def op(x):
        return ch.back(ch.forward(Bc @ x))

    v0 = Bc @ np.random.default_rng(0).uniform(0.5, 1.5, n)
    mu, _ = eigs(LinearOperator((n, n), matvec=op, dtype=float), k=3, which="LM", v0=v0, tol=1e-10, ncv=20)
    np.testing.assert_allclose(res.buckling_factors, np.sort(1.0 / mu.real), rtol=1e-12)
    lu_mu, _ = eigen_pairs(K0, B, 3, factorization=lu0, semidefinite=False)
    exact = _refined_factors(K0, B, 3)
    np.testing.assert_allclose(res.buckling_factors, exact, rtol=1e-7)
    np.testing.assert_allclose(lu_mu, exact, rtol=5e-7)


def test_arnoldi_where_the_standard_form_does_not_apply(monkeypatch):
    """Past the first critical load (K_0 indefinite: no Cholesky factor), with a shift, and under a
    follower load, the path is Arnoldi's as before (or the block solver's, where Arnoldi's vectors
    of the square column's double load come out dependent), bit for bit."""
    model = _column(ne=16, EI2=1.0)
    lam = gb.solve_buckling(model, n_modes=2).buckling_factors
    runs = [dict(preload_factor=1.5 * lam[0]), dict(shift=0.5 * lam[0])]
    new = [gb.solve_buckling(model, n_modes=2, **kw) for kw in runs]
    follower = _column(ne=16, follower=True)
    new.append(gb.solve_buckling(follower, n_modes=2))
    monkeypatch.setattr(buckling, "STANDARD_FORM", False)
    old = [gb.solve_buckling(model, n_modes=2, **kw) for kw in runs] + [gb.solve_buckling(follower, n_modes=2)]
    for a, b in zip(new, old):
        assert a.info["eigensolver"] == b.info["eigensolver"] and "standard form" not in a.info["eigensolver"]
        assert np.array_equal(a.buckling_factors, b.buckling_factors)
        assert np.array_equal(a.buckling_modes, b.buckling_modes)


def test_asymmetry_of_the_couplings_equals_the_dense_matrix():
    """The couplings' part of ``asymmetry`` (one compiled pass): a symmetric matrix whose
    condensed coupling Kbi alone is disturbed measures as its dense form does."""
    system = System(_column(ne=8).discretize(), condense=True)
    K = system.stiffness(system.initial_state())
    Kbi = next(Kbi for Kbi, _ in K.couplings if Kbi.size)
    Kbi[3, 2, 1] += 1e-3 * np.abs(Kbi).max()
    dense = K.tocsr().toarray()
    ref = np.abs(dense - dense.T).max() / np.abs(dense).max()
    assert ref > 1e-5 and K.asymmetry() == pytest.approx(ref, rel=1e-12)


def _plain_one_column_solve(W, piv, m, b):
    """The one-column block LU substitutions as plain loops in Python floats (the kernel's former
    form, ``_solve_factored_1`` with ``_lu6_solve``): each row's sum from 0 in order, then
    subtracted; the pivot block's row exchanges, unit lower and upper substitutions."""
    nn = b.shape[0]
    x = [[float(v) for v in b[k, :, 0]] for k in range(nn)]
    for k in range(nn):
        for i in range(1, min(m, k) + 1):
            L = W[k, m - i]
            for r in range(6):
                acc = 0.0
                for s in range(6):
                    acc += float(L[r, s]) * x[k - i][s]
                x[k][r] -= acc
        D, p, v = W[k, m], piv[k], x[k]
        for kk in range(6):
            q = int(p[kk])
            v[kk], v[q] = v[q], v[kk]
        for kk in range(6):
            for i in range(kk + 1, 6):
                v[i] -= float(D[i, kk]) * v[kk]
        for kk in range(5, -1, -1):
            inv = 1.0 / float(D[kk, kk])
            acc = v[kk]
            for j in range(kk + 1, 6):
                acc -= float(D[kk, j]) * v[j]
            v[kk] = acc * inv
    for k in range(nn - 1, -1, -1):
        for j in range(1, m + 1):
            if k + j >= nn:
                break
            G = W[k, m + j]
            for r in range(6):
                acc = 0.0
                for s in range(6):
                    acc += float(G[r, s]) * x[k + j][s]
                x[k][r] -= acc
    return np.array(x)[:, :, None]


@pytest.mark.parametrize("m", [1, 2])
def test_one_column_band_solve_in_registers_is_the_plain_loops_bit_for_bit(m):
    """The one-column substitutions (solve_factored's nc == 1 path, a node's unknowns in registers)
    give the plain loops' result bit for bit, row exchanges included (pivot blocks heavy on their
    anti-diagonal: every block exchanges rows)."""
    from gebeam.compiled import blockband

    rng = np.random.default_rng(5)
    nn = 40
    K = rng.normal(size=(nn, 2 * m + 1, 6, 6))
    K[:, m] += 8.0 * np.eye(6)[::-1]
    W, piv, P = np.empty_like(K), np.zeros((nn, 6), dtype=np.int64), np.empty((nn, 6, 6))
    assert blockband.factor(K, m, W, piv, P) == 0 and np.any(piv != np.arange(6))
    b = rng.normal(size=(nn, 6, 1))
    x = b.copy()
    blockband.solve_factored(W, piv, m, x)
    assert np.array_equal(x, _plain_one_column_solve(W, piv, m, b))


def test_one_column_condensation_in_registers_is_the_plain_loops_bit_for_bit():
    """condense_columns / expand_columns for one column and quadratic elements (their unknowns in
    registers) give the plain loops' results bit for bit: per element ``z = Kii^-1 b_i`` (each
    sum from 0 in order), ``b_b -= Kbi z``; after the band, ``x_i -= X_a x_a``, then ``X_b x_b``."""
    from gebeam.compiled import kernels

    system = System(_column(ne=7).discretize(), condense=True)
    lu = system.stiffness(system.initial_state()).factor()
    conn, Kbi, Kinv, X = lu._condensed[0]
    dof0 = system.dof0
    b = np.random.default_rng(6).normal(size=(system.ndof, 1))
    ref = [float(v) for v in b[:, 0]]
    for e in range(conn.shape[0]):
        d0 = int(dof0[conn[e, 1]])
        z = []
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc += float(Kinv[e, i, j]) * ref[d0 + j]
            z.append(acc)
        ref[d0:d0 + 6] = z
        for aa in range(2):
            da = int(dof0[conn[e, 2 * aa]])
            for i in range(6):
                acc = 0.0
                for j in range(6):
                    acc += float(Kbi[e, 6 * aa + i, j]) * z[j]
                ref[da + i] -= acc
    x = b.copy()
    kernels.condense_columns(conn, dof0, Kbi, Kinv, x)
    assert np.array_equal(x[:, 0], np.array(ref))
    for e in range(conn.shape[0]):
        d0 = int(dof0[conn[e, 1]])
        for bb in range(2):
            db = int(dof0[conn[e, 2 * bb]])
            for i in range(6):
                acc = 0.0
                for j in range(6):
                    acc += float(X[e, i, 6 * bb + j]) * ref[db + j]
                ref[d0 + i] -= acc
    kernels.expand_columns(conn, dof0, X, x)
    assert np.array_equal(x[:, 0], np.array(ref))


def test_arnoldi_answers_where_lanczos_does_not_converge(monkeypatch):
    """A Lanczos that does not converge within its basis (None) leaves the answer to Arnoldi on B's
    symmetric part, through the block LU: the factors of the standard form to the round-off of the
    two solves (each within 2.3e-10 of a reference free of it, test_standard_form_equals_arnoldi;
    the skew part's square, 1e-13, is below that): 1e-9."""
    from gebeam import eigen

    model = _column(ne=16)
    ref = gb.solve_buckling(model, n_modes=3)
    monkeypatch.setattr(eigen, "_lanczos", lambda *args, **kwargs: None)
    res = gb.solve_buckling(model, n_modes=3)
    assert res.info["eigensolver"] == "ARPACK"
    np.testing.assert_allclose(res.buckling_factors, ref.buckling_factors, rtol=1e-9)


def test_lanczos_basis_on_the_rows_of_the_operators_range(monkeypatch):
    """The standard form's Krylov vectors are exactly zero on a straight column's axial and
    torsional rows (F keeps K_0's decoupling of them from the bending DOFs, and B does not reach
    them): the basis on the other rows alone gives the Lanczos on all rows to round-off (the same
    Krylov space, summed over fewer zeros: the factors to 1e-13, the modes to 1e-9, the vectors'
    convergence being 1e-10 / gap); and an operator whose products leave those rows is caught
    (None: the caller runs it on all rows)."""
    model = _column(ne=20)
    calls = []
    real = buckling._lanczos_on_rows
    monkeypatch.setattr(buckling, "_lanczos_on_rows", lambda *a: calls.append(a[1].size) or real(*a))
    res = gb.solve_buckling(model, n_modes=5)
    ndof = System(model.discretize()).ndof
    assert len(calls) == 1 and 0 < calls[0] < 0.9 * ndof
    monkeypatch.setattr(buckling, "_lanczos_on_rows", lambda *a: None)
    full = gb.solve_buckling(model, n_modes=5)
    np.testing.assert_allclose(res.buckling_factors, full.buckling_factors, rtol=1e-13)
    for a, b in zip(res.buckling_modes, full.buckling_modes):
        assert min(np.abs(a - b).max(), np.abs(a + b).max()) <= 1e-9
    # an operator that mixes every row: its product leaves the first vector's rows
    rng = np.random.default_rng(1)
    M = rng.normal(size=(30, 30))
    M = M + M.T
    first = np.zeros(30)
    first[:10] = rng.normal(size=10)
    def mixing(x, y):
        y[:] = M @ x

    assert real(mixing, np.arange(10), 30, 3, first, 1e-10, 8) is None


@pytest.mark.parametrize("model", [_column(ne=10, order=1), _column(ne=10, order=2), _column(ne=6, order=3),
                                   _tied_frame(), _column(ne=10, follower=True)],
                         ids=["linear", "quadratic", "cubic", "tied", "follower"])
def test_symmetric_difference_csr_is_the_symmetrised_difference_bit_for_bit(model):
    """``A.symmetric_difference_csr(P, c)`` (one compiled sweep over the two assemblies) is
    ``(A - P) c`` symmetrised and turned into sparse rows, bit for bit, and its asymmetry that of
    ``(A - P) c``: two tangents of turned states (a follower load's: non-symmetric)."""
    system = System(model.discretize(), condense=True)
    a, p = system.initial_state(), system.initial_state()
    system.update(a, np.full((system.n_nodes, 6), 1e-3))
    system.update(p, np.full((system.n_nodes, 6), -2e-3))
    A, P = system.stiffness(a, 0.0, 1.0), system.stiffness(p, 0.0, 1.5)
    S, asym = A.symmetric_difference_csr(P, 123.0)
    B = A.combined(P, 1.0, -1.0)
    B *= 123.0
    ref_asym = B.asymmetry()
    R = B.symmetrize().ordered_csr()
    assert np.array_equal(S.indptr, R.indptr) and np.array_equal(S.indices, R.indices)
    assert np.array_equal(S.data, R.data)
    assert asym == pytest.approx(ref_asym, rel=1e-12, abs=1e-300)


@pytest.mark.parametrize("model", [_column(ne=10, order=1), _column(ne=10, order=2), _column(ne=6, order=3),
                                   _tied_frame()], ids=["linear", "quadratic", "cubic", "tied"])
def test_standard_operator_is_the_two_halves_around_b(model):
    """``CholeskyFactor.standard_operator(Bc)`` (one sweep through the condensed elements) is
    ``F^-1 (B (F^-T x))`` by the separate halves to round-off (the band rows' sums in another
    order: 1e-14 of the product's scale), and 32-bit indices are what it runs on."""
    system = System(model.discretize(), condense=True)
    st = system.initial_state()
    A = system.stiffness(st) + 3.0 * system.mass(st)
    ch = CholeskyFactor.factor(A)
    turned = system.initial_state()
    system.update(turned, np.full((system.n_nodes, 6), 1e-3))
    Bc, _ = system.stiffness(turned).symmetric_difference_csr(system.stiffness(st), 10.0)
    assert Bc.indices.dtype == np.int32
    op = ch.standard_operator(Bc)
    for seed in range(3):
        x = np.random.default_rng(seed).normal(size=system.ndof)
        ref = ch.forward(Bc @ ch.back(x.copy()))
        assert np.abs(op(x.copy()) - ref).max() <= 1e-14 * np.abs(ref).max()


def test_no_copy_of_a_double_load_is_missing_sturm_count():
    """A round column (EI1 = EI2) buckles at double loads, one copy in each bending plane: the
    default path (the standard form, its basis on the range's rows) returns both copies of each,
    and the Sturm count proves none is missing -- ``K_0 - lam B`` is congruent to ``I - lam C``
    (``F^-1 (K_0 - lam B) F^-T``), so its negative pivots count the critical factors in (0, lam):
    between the 6th returned factor and the 7th that count is exactly 6."""
    model = _column(ne=16, EI2=1.0)
    res = gb.solve_buckling(model, n_modes=7)
    assert "standard form" in res.info["eigensolver"]
    lam = res.buckling_factors
    np.testing.assert_allclose(lam[0:6:2], lam[1:6:2], rtol=1e-9)  # the pairs: the solves' round-off
    system, K0, B, _ = _pencil(model, res.info["derivative_step"])
    for count, at in ((6, 0.5 * (lam[5] + lam[6])), (2, 0.5 * (lam[1] + lam[2])), (0, 0.5 * lam[0])):
        lu = K0.combined(B, 1.0, -at).factor()
        assert lu.n_negative == count
