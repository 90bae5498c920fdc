"""The block band LU of the tangent (gebeam.blockband) and its fallback to LAPACK's pivoted gbsv.

Block elimination is exact algebra: on a well-conditioned matrix it must give the dense solution
to round-off (1e-12 relative: matrices below have condition numbers under 1e3, times the ~1e-15
of a backward-stable solve, with a factor 10 for safety) and report a backward error near eps
(below 1e-14: about eps times the terms summed per row). Where elimination without pivoting
between blocks breaks down, the System must notice it and solve with pivoting instead.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import dense_tangent

import gebeam as gb
from gebeam import blockband
from gebeam.system import System

SEC = gb.Section(EA=1e4, GA1=5e3, GA2=5e3, EI1=10.0, EI2=12.0, GJ=8.0, rhoA=1.0, rhoI=(0.01, 0.012, 0.02))


def _blocks(A, m):
    """Block band storage of a dense matrix: K[k, m + d] = block (k, k + d) of 6x6."""
    nn = A.shape[0] // 6
    K = np.zeros((nn, 2 * m + 1, 6, 6))
    for k in range(nn):
        for d in range(-m, m + 1):
            if 0 <= k + d < nn:
                K[k, m + d] = A[6 * k:6 * k + 6, 6 * (k + d):6 * (k + d) + 6]
    return K


def _random_block_band(nn, m, rng, dominance=3.0):
    """A non-symmetric matrix of nn x nn blocks of 6x6, m blocks either side of the diagonal,
    block diagonally dominant by the given factor."""
    n = 6 * nn
    A = np.zeros((n, n))
    for k in range(nn):
        for d in range(-m, m + 1):
            if 0 <= k + d < nn:
                A[6 * k:6 * k + 6, 6 * (k + d):6 * (k + d) + 6] = rng.standard_normal((6, 6))
        A[6 * k:6 * k + 6, 6 * k:6 * k + 6] += dominance * 6 * (2 * m + 1) * np.eye(6)
    return A


def _solve(A, b, m):
    nn = A.shape[0] // 6
    K = _blocks(A, m)
    K0 = K.copy()
    x = np.zeros_like(b)
    eta = blockband.solve(K, m, b, np.zeros((nn, 2 * m + 1, 6, 6)), np.zeros((nn, 6), np.int64), x)
    assert np.array_equal(K, K0, equal_nan=True)  # the matrix is left for the fallback
    return x, eta


@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("nn", [1, 2, 7])
def test_block_lu_equals_dense_solve(m, nn):
    rng = np.random.default_rng(10 * m + nn)
    A = _random_block_band(nn, m, rng)
    b = rng.standard_normal(A.shape[0])
    x, eta = _solve(A, b, m)
    ref = np.linalg.solve(A, b)
    assert np.max(np.abs(x - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert eta <= 1e-14



@pytest.mark.parametrize("m", [1, 2])
def test_lapack_band_of_the_blocks_is_the_same_matrix(m):
    # the fallback's input: the band storage built from the blocks must hold exactly A (every
    # entry copied, nothing else), so gbsv solves it like a dense solve, to round-off
    from scipy.linalg import lapack
    rng = np.random.default_rng(m)
    nn = 5
    A = _random_block_band(nn, m, rng)
    ab, kl, ku = blockband.to_lapack(_blocks(A, m), m, nn)
    n = A.shape[0]
    back = np.zeros_like(A)
    for j in range(n):
        for i in range(max(0, j - ku), min(n, j + kl + 1)):
            back[i, j] = ab[kl + ku + i - j, j]
    assert np.array_equal(back, A)
    b = rng.standard_normal(n)
    _, _, x, info = lapack.dgbsv(kl, ku, ab, b[:, None])
    assert info == 0
    np.testing.assert_allclose(x[:, 0], np.linalg.solve(A, b), rtol=1e-12)

def test_block_lu_pivots_inside_the_diagonal_blocks():
    # a zero on the diagonal of every block (a permutation inside each block) needs the pivoting
    # within the 6x6 blocks, which the block LU has
    rng = np.random.default_rng(3)
    A = _random_block_band(5, 1, rng, dominance=0.0)
    P = np.eye(6)[[1, 0, 3, 2, 5, 4]]
    for k in range(5):
        blk = A[6 * k:6 * k + 6, 6 * k:6 * k + 6]
        blk[:] = P * 40.0 + 0.1 * blk
        np.fill_diagonal(blk, 0.0)
    b = rng.standard_normal(30)
    x, eta = _solve(A, b, 1)
    assert np.max(np.abs(x - np.linalg.solve(A, b))) <= 1e-12 * np.max(np.abs(x))
    assert eta <= 1e-14


def test_breakdown_is_reported():
    # [[0, I], [I, 0]] in 6x6 blocks: nonsingular, but its first pivot block is zero, so block
    # elimination without pivoting between blocks cannot proceed
    A = np.zeros((12, 12))
    A[:6, 6:] = A[6:, :6] = np.eye(6)
    _, eta = _solve(A, np.ones(12), 1)
    assert eta == np.inf
    # a nearly singular pivot block: the elimination goes through with a huge growth, and the
    # backward error it reports is far above what is accepted
    # (measured: 1.6e-2 for a pivot block of size 1e-14, 1e-6 for 1e-10 -- the error of the
    # solution is of the same size)
    rng = np.random.default_rng(0)
    A[:6, :6] = 1e-10 * (np.eye(6) + 0.3 * rng.standard_normal((6, 6)))
    b = rng.standard_normal(12)
    x, eta = _solve(A, b, 1)
    assert eta > 1e3 * blockband.BACKWARD_ERROR
    assert np.max(np.abs(x - np.linalg.solve(A, b))) > 1e-7  # the reported error is real


def test_nan_in_the_tangent_is_reported():
    A = _random_block_band(3, 1, np.random.default_rng(0))
    A[7, 8] = np.nan
    _, eta = _solve(A, np.ones(18), 1)
    assert eta == np.inf


def _system(n_elements=4, order=1):
    beam = gb.Line("b", (0, 0, 0), (2.0, 0.3, 0.1), n_elements=n_elements, order=order, section=SEC)
    model = gb.Model(beams=[beam], supports=[gb.Clamped("b.start")],
                     loads=[gb.PointLoad("b.end", force=(0, 3, 1), follower=True)])
    system = System(model.discretize())
    st = system.initial_state()
    system.update(st, 0.05 * np.random.default_rng(1).standard_normal((system.n_nodes, 6)) * ~system.fixed_by_node)
    system.begin()
    system.internal(st)
    system.external(st, 0.0)
    system.finish()
    return system


@pytest.mark.parametrize("order", [1, 2])
def test_system_solve_uses_the_block_lu(order):
    system = _system(order=order)
    assert system.block_bandwidth == order  # uncondensed quadratic elements: two node blocks
    K = dense_tangent(system)
    r = system.residual_by_node().reshape(-1).copy()
    dx = system.solve().reshape(-1)
    assert system.pivoted_solves == 0
    ref = np.linalg.solve(K, -r)
    # the static tangent's condition number here is ~1e6 (EA / EI of the section over the element
    # length squared): 1e-9 relative is round-off of that times 1e3 for safety
    assert np.max(np.abs(dx - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_system_falls_back_to_pivoting_where_the_block_lu_breaks_down():
    system = _system()
    nb = system.n_band
    # replace the band by a nonsingular matrix with a zero first pivot block: [[0, I], [I, 0]] on
    # the first two nodes, identity elsewhere
    A = np.eye(nb)
    A[:12, :12] = 0.0
    A[:6, 6:12] = A[6:12, :6] = np.eye(6)
    system.K[:nb // 6] = _blocks(A, system.block_bandwidth)
    b = np.arange(1.0, nb + 1.0)
    x = system._band_solve(b)
    assert system.pivoted_solves == 1
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-14)


def _plain_block_lu_solve(K, m, b):
    """The block elimination of blockband.solve written as plain loops in Python (IEEE doubles,
    the same operations in the same order): 6x6 LU with partial pivoting of the pivot blocks,
    G_kj = D_k^-1 A_kj by forward and back substitution entry by entry, A_ij -= A_ik G_kj as a
    triple loop -- the kernel before its blocks were kept in registers and zeros skipped."""
    nn = b.size // 6
    W = K[:nn].copy()
    piv = np.zeros((nn, 6), dtype=int)
    x = np.zeros(b.size)

    def lu_solve(D, p, B):
        for k in range(6):
            B[[k, p[k]]] = B[[p[k], k]]
        for k in range(6):
            for i in range(k + 1, 6):
                for c in range(B.shape[1]):
                    B[i, c] -= D[i, k] * B[k, c]
        for k in range(5, -1, -1):
            inv = 1.0 / D[k, k]
            for c in range(B.shape[1]):
                acc = B[k, c]
                for j in range(k + 1, 6):
                    acc -= D[k, j] * B[j, c]
                B[k, c] = acc * inv

    for k in range(nn):
        D = W[k, m]
        for c in range(6):  # LU with partial pivoting, as blockband._lu6
            q = c + int(np.argmax(np.abs(D[c:, c])))
            piv[k, c] = q
            D[[c, q]] = D[[q, c]]
            inv = 1.0 / D[c, c]
            for i in range(c + 1, 6):
                D[i, c] *= inv
                for j in range(c + 1, 6):
                    D[i, j] -= D[i, c] * D[c, j]
        y = np.zeros((6, 1))
        for r in range(6):
            acc = b[6 * k + r]
            for i in range(1, min(m, k) + 1):
                for s in range(6):
                    acc -= W[k, m - i, r, s] * x[6 * (k - i) + s]
            y[r, 0] = acc
        lu_solve(D, piv[k], y)
        x[6 * k:6 * k + 6] = y[:, 0]
        for j in range(1, m + 1):
            if k + j < nn:
                lu_solve(D, piv[k], W[k, m + j])
        for i in range(1, m + 1):
            for j in range(1, m + 1):
                if k + i < nn and k + j < nn:
                    T, L, G = W[k + i, m + j - i], W[k + i, m - i], W[k, m + j]
                    for r in range(6):
                        for s in range(6):
                            for c in range(6):
                                T[r, c] -= L[r, s] * G[s, c]
    for k in range(nn - 1, -1, -1):
        for r in range(6):
            acc = x[6 * k + r]
            for j in range(1, m + 1):
                if k + j < nn:
                    for s in range(6):
                        acc -= W[k, m + j, r, s] * x[6 * (k + j) + s]
            x[6 * k + r] = acc
    return x


@pytest.mark.parametrize("m", [1, 2])
def test_block_lu_equals_plain_loops_bit_for_bit(m):
    """The kernel keeps a block's row or column in registers and skips zero columns of G_kj and
    zero entries of A_ik (skipping a zero product changes no sum), so its solution equals the plain
    loops' to the last bit -- here on a matrix with the zeros met in practice: the rows and columns
    of fixed DOFs (unit diagonal, as System.finish leaves them) and, for m = 2, an uncondensed
    quadratic mesh's zero blocks two nodes away from an interior node."""
    rng = np.random.default_rng(7 + m)
    nn = 7
    A = _random_block_band(nn, m, rng, dominance=1.0)
    if m == 2:
        for k in range(1, nn, 2):  # interior nodes 1, 3, 5: no coupling two nodes away
            for d in (-2, 2):
                if 0 <= k + d < nn:
                    A[6 * k:6 * k + 6, 6 * (k + d):6 * (k + d) + 6] = 0.0
                    A[6 * (k + d):6 * (k + d) + 6, 6 * k:6 * k + 6] = 0.0
    fixed = np.zeros(6 * nn, dtype=bool)
    fixed[2::6] = fixed[3::6] = fixed[4::6] = True  # plane motion: uz, rx, ry of every node
    A[fixed] = 0.0
    A[:, fixed] = 0.0
    A[fixed, fixed] = 1.0
    b = rng.standard_normal(6 * nn)
    b[fixed] = 0.0
    x, eta = _solve(A, b, m)
    assert eta <= 1e-14
    np.testing.assert_array_equal(x, _plain_block_lu_solve(_blocks(A, m), m, b))
    # and on a dense band, with no zeros to skip and pivot blocks that need row exchanges (a
    # permutation times 40 plus the random part: well conditioned, their diagonal not dominant)
    A = _random_block_band(nn, m, rng, dominance=0.0)
    for k in range(nn):
        A[6 * k:6 * k + 6, 6 * k:6 * k + 6] += 40.0 * np.eye(6)[rng.permutation(6)]
    x, _ = _solve(A, b, m)
    np.testing.assert_array_equal(x, _plain_block_lu_solve(_blocks(A, m), m, b))


# ---------------------------------------------------------------------------------------------
# The solve over the free DOFs alone (blockband.solve_compact, System.compact_solve)


def _with_fixed(A, fixed):
    """A with the rows and columns of the DOFs ``fixed`` (bool, 6 nn) those of the identity, as the
    assembly leaves them (the kernels skip them, System.finish puts the ones)."""
    A = A.copy()
    A[fixed] = 0.0
    A[:, fixed] = 0.0
    A[fixed, fixed] = 1.0
    return A


def _solve_compact(A, b, m, free):
    nn, k = A.shape[0] // 6, free.size
    K = _blocks(A, m)
    K0 = K.copy()
    x = np.full(b.size, np.nan)
    work = (np.zeros((nn, 2 * m + 1, k, k)), np.zeros((nn, 2 * m + 1, k, k)), np.zeros((nn, k), np.int64),
            np.zeros(nn * k))
    eta = blockband.solve_compact(K, m, b, free, *work, x)
    assert np.array_equal(K, K0, equal_nan=True)  # the matrix is left for the fallback
    return x, eta


@pytest.mark.parametrize("free", [[0, 1, 5], [0, 2, 4], [0, 1], [0, 1, 2, 3, 4]])
@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("nn", [1, 2, 7])
def test_compact_solve_equals_dense_solve(free, m, nn):
    """The DOFs outside ``free`` fixed at every node, and at the first node all of them (a clamp:
    identity rows inside the compact system too): the solution of the whole system, to the
    round-off of a dense solve (1e-12 relative, as above: condition numbers under 1e3), ``x = b``
    on the DOFs outside ``free`` to the bit (their rows are ``1 x = b``), and a backward error
    near eps.  k = 3 runs the kernel's unrolled loops, the other sizes its general ones."""
    free = np.array(free, dtype=np.int64)
    rng = np.random.default_rng(100 * m + nn + free.size)
    fixed = np.ones((nn, 6), dtype=bool)
    fixed[:, free] = False
    fixed[0] = True  # the clamped node
    fixed = fixed.reshape(-1)
    A = _with_fixed(_random_block_band(nn, m, rng), fixed)
    b = rng.standard_normal(6 * nn)
    b[fixed] = 0.0
    b[6 * np.arange(nn)[:, None] + np.setdiff1d(np.arange(6), free)] = 0.5  # x = b on them, exactly
    x, eta = _solve_compact(A, b, m, free)
    ref = np.linalg.solve(A, b)
    assert np.max(np.abs(x - ref)) <= 1e-12 * np.max(np.abs(ref))
    outside = np.ones((nn, 6), dtype=bool)
    outside[:, free] = False
    np.testing.assert_array_equal(x[outside.reshape(-1)], b[outside.reshape(-1)])
    assert eta <= 1e-14


def test_compact_solve_pivots_and_reports_a_breakdown_and_nan():
    free = np.array([0, 1, 5])
    fixed = np.ones((4, 6), dtype=bool)
    fixed[:, free] = False
    fixed = fixed.reshape(-1)
    rng = np.random.default_rng(5)
    # pivot blocks with a zero diagonal (a permutation inside each 3x3): the pivoting inside them
    A = _random_block_band(4, 1, rng, dominance=0.0)
    for k in range(4):
        blk = A[6 * k:6 * k + 6, 6 * k:6 * k + 6]
        blk[np.ix_(free, free)] = 40.0 * np.eye(3)[[2, 0, 1]] + 0.1 * blk[np.ix_(free, free)]
        blk[free, free] = 0.0
    A = _with_fixed(A, fixed)
    b = rng.standard_normal(24)
    b[fixed] = 0.0
    x, eta = _solve_compact(A, b, 1, free)
    assert np.max(np.abs(x - np.linalg.solve(A, b))) <= 1e-12 * np.max(np.abs(x)) and eta <= 1e-14
    # a zero first pivot block (nonsingular: [[0, I], [I, 0]] on the free DOFs of two nodes)
    Z = np.eye(12)
    Z[np.ix_(free, free)] = 0.0
    Z[np.ix_(free, 6 + free)] = Z[np.ix_(6 + free, free)] = np.eye(3)
    assert _solve_compact(Z, np.ones(12), 1, free)[1] == np.inf
    A[6, 7] = np.nan  # in the compact system (free DOFs 0 and 1 of node 1)
    assert _solve_compact(A, b, 1, free)[1] == np.inf


def _plane_model(supports, ties=()):
    beam = gb.Line("b", (0, 0, 0), (2.0, 0.3, 0.0), n_elements=4, order=2, section=SEC)
    return gb.Model(beams=[beam], supports=supports, constraints=list(ties),
                    loads=[gb.PointLoad("b.end", force=(0, 3, 0), moment=(0, 0, 0.5), follower=True)],
                    damping=[gb.Damping(mu=0.3, kind="linear"), gb.Damping(mu=0.2, kind="angular")])


PLANE = gb.Support("all", ["uz", "rx", "ry"])


@pytest.mark.parametrize("supports, free", [
    ([PLANE], [0, 1, 5]),  # free flying in its plane (P4)
    ([PLANE, gb.Clamped("b.start")], [0, 1, 5]),  # a plane cantilever (P1, P3): the clamp inside
    ([gb.Clamped("b.start")], []),  # 3D: all six free somewhere
    ([gb.Support("all", ["rx"])], [0, 1, 2, 4, 5]),
])
def test_which_systems_solve_compactly(supports, free):
    system = System(_plane_model(supports).discretize())
    assert system.compact_solve[0].tolist() == free
    system = System(_plane_model(supports).discretize())
    system.compact_lu = False
    assert system.compact_solve[0].size == 0


def test_compact_solve_of_a_dynamic_tangent_is_the_6x6_one():
    """The assumption the compact solve rests on, on a real assembly: a plane cantilever's dynamic
    tangent (elements, inertia and damping, a follower load's stiffness) at a state off the
    reference has the rows and columns of uz, rx, ry those of the identity, and the compact solve
    gives the 6x6 block LU's solution to round-off (its condition number: ~1e4 here; 1e-12 is
    that times eps times 1e1) -- not the same bits: another elimination order."""
    model = _plane_model([PLANE, gb.Clamped("b.start")])
    system = System(model.discretize())
    st = system.initial_state()
    rng = np.random.default_rng(2)
    system.update(st, 0.05 * rng.standard_normal((system.n_nodes, 6)) * ~system.fixed_by_node)
    st.v[:, :2] = rng.standard_normal((system.n_nodes, 2))
    st.W[:, 2] = rng.standard_normal(system.n_nodes)
    system.begin()
    system.internal_inertia(st, np.tile(np.eye(3), (system.n_nodes, 1, 1)), 400.0, 20.0)
    system.external(st, 0.0)
    system.finish()
    K = dense_tangent(system)
    out = np.ones((system.n_nodes, 6), dtype=bool)
    out[:, [0, 1, 5]] = False
    out = out.reshape(-1)
    np.testing.assert_array_equal(K[out][:, ~out], 0.0)
    np.testing.assert_array_equal(K[~out][:, out], 0.0)
    np.testing.assert_array_equal(K[np.ix_(out, out)], np.eye(out.sum()))
    nb, bw = system.n_band, system.block_bandwidth
    b = -system.r[:nb]
    x6 = np.zeros(nb)
    eta6 = blockband.solve(system.K, bw, b, system._W, system._piv, x6)
    x = np.zeros(nb)
    eta = blockband.solve_compact(system.K, bw, b, *system.compact_solve, x)
    assert eta <= 1e-14 and eta6 <= 1e-14
    assert np.max(np.abs(x - x6)) <= 1e-12 * np.max(np.abs(x6))


@pytest.mark.parametrize("name, t_end", [("p4_flying_beam", 15.0), ("p1_damped_cantilever", 16.0)])
def test_seed_runs_solved_compactly_are_the_6x6_runs_to_round_off(name, t_end):
    """The seed's P4 (150 steps, free flying) and P1 (320 steps, clamped, damped) with the compact
    solve and with the 6x6 block LU: the same Newton iterations at every step, and states and
    energies equal to round-off.  Each solve differs by ~1e-15 relative (another elimination
    order), carried by the steps: measured 2e-14 (x), 5e-14 (q, energies) and 3e-13 (v, whose
    Newmark update divides the increment by h) relative to the fields' largest values; 1e-11
    leaves more than a factor 30."""
    from gebeam.examples import EXAMPLES, load_case

    model, analysis = load_case(EXAMPLES[name].cases[0])
    runs = []
    for compact in (True, False):
        system = System(model.discretize())
        system.compact_lu = compact
        runs.append(gb.solve_dynamic(model, t_end=t_end, dt=analysis.dt, integrator=analysis.integrator,
                                     system=system, sections=False))
        assert (system.compact_solve[0].size == 3) == compact
    a, b = runs
    np.testing.assert_array_equal(a.data["newton_iterations"], b.data["newton_iterations"])
    for key in ("x", "q", "v", "omega", "strain_energy", "kinetic_energy"):
        scale = np.max(np.abs(b.data[key]))
        np.testing.assert_allclose(a.data[key], b.data[key], rtol=0, atol=1e-11 * scale, err_msg=key)


def test_tied_systems_solve_with_6x6_blocks():
    tie = gb.Tie("b.start", "b.end", dofs=["ux"])
    system = System(_plane_model([PLANE], ties=[tie]).discretize())
    assert system.compact_solve[0].size == 0
