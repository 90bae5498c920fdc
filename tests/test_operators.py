"""The foundations of the analyses: operators assembled apart (K, M, C, the load vector), checked
against finite differences of the residual; factorisations kept for many solves, checked against
dense linear algebra (solutions, determinant, inertia)."""

import numpy as np
import pytest
import scipy.linalg as sla

import gebeam as gb
from gebeam import so3
from gebeam.integrators import Newmark
from gebeam.linalg import SystemMatrix

SEC = gb.Section(EA=2e3, GA1=1e3, GA2=8e2, EI1=3.0, EI2=2.0, GJ=1.5, rhoA=1.3, rhoI=(0.02, 0.03, 0.05))


def _frame(order=2, follower=True, damping=False):
    """An L-frame in 3D (two beams sharing a node) with a follower and a dead load."""
    a = gb.Line("a", (0, 0, 0), (1, 0, 0), n_elements=3, order=order, section=SEC)
    b = gb.Line("b", (1, 0, 0), (1, 0.8, 0.3), n_elements=3, order=order, section=SEC)
    loads = [gb.PointLoad("b.end", force=(0.5, -0.3, 2.0), moment=(0.1, 0.2, -0.1), follower=follower),
             gb.PointLoad("a.end", force=(0, 0, -1.0)), gb.Gravity(g=(0, 0, -0.5))]
    damp = [gb.Damping(mu=0.3, kind="linear"), gb.Damping(mu=0.2, kind="angular")] if damping else []
    return gb.Model(beams=[a, b], supports=[gb.Clamped("a.start")], loads=loads, damping=damp)


def _deformed(model, condense=None):
    """The system and a deformed static state of the model (3 load steps)."""
    res = gb.solve_static(model, n_steps=3)
    return gb.System(model.discretize(), condense=condense), res.final_state


def _residual(system, state, t=0.0, factor=1.0):
    """The dynamic residual r = f_int + f_inertia + f_damping - factor f_ext in node order, at the
    state's positions, velocities and accelerations."""
    system.begin(want_K=False)
    system.internal(state, want_K=False)
    system.inertia(state, np.zeros((system.n_nodes, 3, 3)), 0.0, 0.0, want_K=False)
    system.external(state, t, factor, want_K=False)
    return system.r[system.node_order].copy()


def _free(system):
    return ~system.fixed_by_node.reshape(-1)


def _moving(state, rng):
    """The state with random velocities and accelerations (a spinning, accelerating beam)."""
    st = state.copy()
    n = st.x.shape[0]
    st.v[:] = rng.normal(size=(n, 3))
    st.a[:] = rng.normal(size=(n, 3))
    st.W[:] = rng.normal(size=(n, 3))
    st.A[:] = rng.normal(size=(n, 3))
    return st


# ------------------------------------------------------------------------- operators vs FD
@pytest.mark.parametrize("order", [1, 2])
def test_stiffness_is_the_jacobian_of_the_residual(order):
    """K = dr/dx (spatial rotation increments, the multiplicative update) at a deformed state with
    follower loads and a moving state's inertial moments: central differences with step 1e-6
    have truncation error ~1e-12 relative and round-off ~eps |r| / 1e-6 ~ 1e-10 of the entries'
    scale, so 1e-7 of the largest entry separates a right tangent from any wrong term."""
    system, state = _deformed(_frame(order, damping=True))
    state = _moving(state, np.random.default_rng(1))
    K = system.stiffness(state).tocsr().toarray()
    free = _free(system)
    J = np.zeros_like(K)
    eps = 1e-6
    for j in np.nonzero(free)[0]:
        cols = []
        for s in (1, -1):
            st = state.copy()
            dx = np.zeros((system.n_nodes, 6))
            dx.reshape(-1)[j] = s * eps
            system.update(st, dx)
            cols.append(_residual(system, st))
        J[:, j] = (cols[0] - cols[1]) / (2 * eps)
    sub = np.ix_(free, free)
    assert np.abs(K[sub] - J[sub]).max() <= 1e-7 * np.abs(J[sub]).max()


def test_mass_and_velocity_operators_are_the_jacobians_of_the_residual():
    """M = dr/d(acceleration) and C = dr/d(velocity) in spatial rotation rates, with the
    linearisation dW = R^T theta', dA = R^T (theta'' - omega x theta'); the residual is linear
    in v, a and A and quadratic in W, so central differences are exact up to round-off (1e-9
    of the largest entry)."""
    system, state = _deformed(_frame(2, damping=True))
    state = _moving(state, np.random.default_rng(2))
    M = system.mass(state).tocsr().toarray()
    C = system.damping_gyroscopic(state).tocsr().toarray()
    free = _free(system)
    R = so3.quat_to_matrix(state.q)
    omega = np.einsum("nij,nj->ni", R, state.W)
    eps = 1e-5
    JM, JC = np.zeros_like(M), np.zeros_like(C)
    for j in np.nonzero(free)[0]:
        node, k = divmod(j, 6)
        for J, rate in ((JM, "acc"), (JC, "vel")):
            cols = []
            for s in (1, -1):
                st = state.copy()
                e = np.zeros(3)
                e[k % 3] = s * eps
                if k < 3:
                    (st.a if rate == "acc" else st.v)[node] += e
                elif rate == "acc":
                    st.A[node] += R[node].T @ e
                else:
                    st.W[node] += R[node].T @ e
                    st.A[node] -= R[node].T @ np.cross(omega[node], e)
                cols.append(_residual(system, st))
            J[:, j] = (cols[0] - cols[1]) / (2 * eps)
    sub = np.ix_(free, free)
    assert np.abs(M[sub] - JM[sub]).max() <= 1e-9 * np.abs(JM[sub]).max()
    assert np.abs(C[sub] - JC[sub]).max() <= 1e-9 * np.abs(JC[sub]).max()
    # the mass is symmetric positive definite on the free DOFs, and its translational part sums
    # to the beams' mass in each direction
    assert np.abs(M[sub] - M[sub].T).max() <= 1e-14 * np.abs(M).max()
    assert np.linalg.eigvalsh(M[sub]).min() > 0
    m = _frame(2)
    m.supports = []
    free_system = gb.System(m.discretize())
    total = SEC.rhoA * (1.0 + np.sqrt(0.8**2 + 0.3**2))
    Mt = free_system.mass(free_system.initial_state()).tocsr()
    assert Mt[0::6][:, 0::6].sum() == pytest.approx(total, rel=1e-12)


def test_load_vector_and_load_stiffness():
    """q = -dr/dlambda exactly (the residual is linear in the load factor), and the follower
    loads' stiffness is -lambda dq/dx (FD as for K, 1e-7)."""
    system, state = _deformed(_frame(2))
    q = system.load_vector(state).reshape(-1)
    r0, r1 = _residual(system, state, factor=0.0), _residual(system, state, factor=1.0)
    assert np.abs(q - (r0 - r1)).max() <= 1e-13 * np.abs(q).max()
    lam = 0.7
    KL = system.load_stiffness(state, factor=lam).tocsr().toarray()
    free = _free(system)
    J = np.zeros_like(KL)
    for j in np.nonzero(free)[0]:
        cols = []
        for s in (1, -1):
            st = state.copy()
            dx = np.zeros((system.n_nodes, 6))
            dx.reshape(-1)[j] = s * 1e-6
            system.update(st, dx)
            cols.append(-lam * system.load_vector(st).reshape(-1))
        J[:, j] = (cols[0] - cols[1]) / 2e-6
    sub = np.ix_(free, free)
    assert np.abs(KL[sub] - J[sub]).max() <= 1e-7 * np.abs(J[sub]).max()
    # K with loads = K without + the load stiffness
    K, K0 = system.stiffness(state, factor=lam), system.stiffness(state, loads=False)
    assert np.abs((K - K0).tocsr() - KL).max() <= 1e-12 * abs(K.tocsr()).max()


def test_effective_tangent_is_the_combination_of_the_operators():
    """Newmark's tangent, assembled fused in one element sweep (the integrators' hot path), equals
    K + c_v C + c_a M assembled apart (c_a = 1/(beta h^2), c_v = gamma/(beta h)), with velocity
    and angular damping, at an iterate that has not turned from the step's start (theta = 0, where
    the algorithmic D = R0^T T(theta) is the continuous R^T) and no spin: round-off of sums in
    another order, 1e-12 of the largest entry."""
    model = _frame(2, damping=True)
    system, s0 = _deformed(model, condense=True)
    nm, h = Newmark(), 0.01
    ca, cv = 1.0 / (nm.beta * h * h), nm.gamma / (nm.beta * h)
    st = s0.copy()
    dx = np.zeros((system.n_nodes, 6))
    dx[:, :3] = 1e-3 * np.random.default_rng(3).normal(size=(system.n_nodes, 3))
    dx[system.fixed_by_node] = 0.0
    system.update(st, dx)  # moved, not turned
    D, _ = nm._kinematics(st, s0, h)
    system.begin()
    system.internal_inertia(st, D, ca, cv)
    system.external(st, 0.0)
    system.finish()
    fused = system.tangent_matrix()
    apart = (system.stiffness(st) + cv * system.damping_gyroscopic(st) + ca * system.mass(st)).tocsr()
    assert abs(fused - apart).max() <= 1e-12 * abs(fused).max()


# ------------------------------------------------------------------------- factorisations
@pytest.mark.parametrize("order,condense", [(1, None), (2, True), (2, False), (3, True)])
def test_factorization_solves_many_right_hand_sides(order, condense):
    """One factorisation, solves of 1 and of 5 columns, against a dense solve; the assembled
    tangent is left intact; det sign and log|det| equal LAPACK's dense ones (non-symmetric:
    follower loads).  A backward-stable solve: 1e-10 relative to the solution."""
    system, state = _deformed(_frame(order), condense=condense)
    system.begin()
    system.internal(state)
    system.external(state, 0.0, 1.3)  # off equilibrium: a residual well above round-off
    system.finish()
    before = system.K.copy()
    lu = system.factor()
    assert np.array_equal(system.K, before)  # left intact
    A = system.tangent_matrix().toarray()
    B = np.random.default_rng(4).normal(size=(system.ndof, 5))
    X = lu.solve(B)
    assert np.abs(X - np.linalg.solve(A, B)).max() <= 1e-10 * np.abs(X).max()
    assert np.allclose(lu.solve(B[:, 0]), X[:, 0], rtol=0, atol=1e-12 * np.abs(X).max())
    sign, logdet = np.linalg.slogdet(A)
    assert lu.det_sign == sign and lu.log_abs_det == pytest.approx(logdet, rel=1e-10)
    assert lu.n_negative is None and lu.method == "block LU"
    # and Newton's one-shot solve gives the same increment from the same tangent
    expected = lu.solve(-system.r[system.node_order])
    dx = system.solve()
    assert np.abs(dx.reshape(-1) - expected).max() <= 1e-10 * np.abs(dx).max()


@pytest.mark.parametrize("order", [1, 2, 3])
def test_negative_pivots_count_the_eigenvalues_below_the_shift(order):
    """Sylvester's law of inertia: for symmetric K and M, the negative pivots of K - sigma M are
    the generalised eigenvalues below sigma (a Sturm sequence count); condensed groups add those
    of their Kii (Haynsworth).  Exact integers, checked against a dense generalised eigensolve at
    shifts between its eigenvalues."""
    model = _frame(order, follower=False)
    system = gb.System(model.discretize(), condense=True)
    state = system.initial_state()
    K, M = system.stiffness(state), system.mass(state)
    free = _free(system)
    Kd, Md = K.tocsr().toarray()[np.ix_(free, free)], M.tocsr().toarray()[np.ix_(free, free)]
    lam = sla.eigh(Kd, Md, eigvals_only=True)
    assert K.is_symmetric() and M.is_symmetric()
    for k in (0, 1, 5, 17, len(lam) // 2):
        sigma = lam[k] * 0.5 if k == 0 else 0.5 * (lam[k - 1] + lam[k])
        lu = (K - sigma * M).factor()
        assert lu.n_negative == k
        assert lu.det_sign == (-1) ** k


def test_block_lu_breakdown_falls_back_to_lapack():
    """A matrix whose first pivot block is singular though the matrix is not: block elimination
    breaks down, LAPACK's pivoted band LU takes over behind the same interface."""
    system, state = _deformed(_frame(1))
    K = system.stiffness(state) + system.mass(state)
    blocks = K.blocks.copy()
    first = system.perm[np.argmin(system.perm)]
    blocks[first, system.block_bandwidth] = 0.0  # the clamped node's identity block
    nb = system.block_bandwidth
    blocks[first, nb + 1] = np.eye(6)  # coupled to its neighbour instead
    blocks[first + 1, nb - 1] = np.eye(6)
    A = SystemMatrix(system, blocks, K.couplings)
    lu = A.factor()
    assert lu.method == "LAPACK gbtrf" and lu.n_negative is None
    dense = A.tocsr().toarray()
    B = np.random.default_rng(5).normal(size=(system.ndof, 2))
    assert np.abs(dense @ lu.solve(B) - B).max() <= 1e-10 * np.abs(B).max()
    assert lu.det_sign == np.linalg.slogdet(dense)[0]


def test_prescribed_rates():
    """The prescribed values per unit load factor: the displacement's value, the rotation's axis
    times its value."""
    beam = gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=2, section=SEC)
    model = gb.Model(beams=[beam], prescribed=[gb.PrescribedDisplacement("b.end", "uy", amplitude=gb.Constant(0.3)),
                                               gb.PrescribedRotation("b.start", axis=(0, 0, 1),
                                                                     amplitude=gb.Constant(2.0))])
    system = gb.System(model.discretize())
    rates = system.prescribed_rates(0.0)
    end, start = system.disc.nodes("b.end")[0], system.disc.nodes("b.start")[0]
    assert rates[end, 1] == 0.3 and np.array_equal(rates[start, 3:], [0, 0, 2.0])
    assert np.count_nonzero(rates) == 2


# ------------------------------------------------------------------------- the open DOF model
def _two_beams(tied: bool, order: int = 2, dofs="all"):
    """A bent cantilever of two beams meeting at (1, 0, 0): sharing the node, or each with its own
    node there (the second beam starts a hair away so the mesh does not merge them) tied by a Tie."""
    gap = 1e-6 if tied else 0.0
    a = gb.Line("a", (0, 0, 0), (1, 0, 0), n_elements=4, order=order, section=SEC)
    b = gb.Line("b", (1 + gap, 0, 0), (1 + gap, 0.7, 0.4), n_elements=4, order=order, section=SEC)
    loads = [gb.PointLoad("b.end", force=(1.0, -0.5, 2.0), moment=(0.1, 0.0, 0.2), follower=True)]
    return gb.Model(beams=[a, b], supports=[gb.Clamped("a.start")], loads=loads,
                    constraints=[gb.Tie("b.start", "a.end", dofs)] if tied else [])


@pytest.mark.parametrize("order", [1, 2])
def test_a_tie_of_all_dofs_equals_a_shared_node(order):
    """Two beams tied at a point by a Tie of all six DOFs give the shared-node solution, statics
    (large deflection, follower load) and dynamics: the only difference is the 1e-6 gap between
    the tied nodes, an O(1e-6) change of the second beam's geometry."""
    shared = gb.solve_static(_two_beams(False, order), n_steps=4)
    tied = gb.solve_static(_two_beams(True, order), n_steps=4)
    tip_s, tip_t = shared.history("b.end", "uz")[-1], tied.history("b.end", "uz")[-1]
    assert abs(tip_s) > 0.1  # a large deflection
    assert tip_t == pytest.approx(tip_s, rel=1e-5)
    # the tied nodes move together to round-off
    xa, xb = tied.x[-1, tied.node_sets["a.end"][0]], tied.x[-1, tied.node_sets["b.start"][0]]
    assert np.abs(xb - xa - [1e-6, 0, 0]).max() <= 1e-6 * 1e-3
    dyn_s = gb.solve_dynamic(_two_beams(False, order), t_end=0.2, dt=0.02)
    dyn_t = gb.solve_dynamic(_two_beams(True, order), t_end=0.2, dt=0.02)
    assert np.abs(dyn_t.history("b.end", "uz") - dyn_s.history("b.end", "uz")).max() <= 1e-5 * abs(tip_s)


def test_a_tie_of_translations_is_a_ball_joint():
    """Tying only the translations leaves the rotations free: a cantilever (x from 0 to 1) joined
    by a ball joint to a beam simply supported at its far end (x = 2), a force P at the middle of
    the second beam.  Statically determinate: the joint carries P/2 and no moment, so the joint
    deflects as the cantilever's tip under P/2: P/2 (L^3 / 3EI + L / GA) (Timoshenko; quadratic
    elements with reduced integration reproduce it to round-off, as the solver's doctest shows);
    the beams turn differently there."""
    sec = gb.Section(EA=1e4, GA1=2e3, GA2=2e3, EI1=5.0, EI2=5.0, GJ=4.0, rhoA=1.0, rhoI=0.01)
    a = gb.Line("a", (0, 0, 0), (1, 0, 0), n_elements=4, order=2, section=sec)
    b = gb.Line("b", (1 + 1e-6, 0, 0), (2, 0, 0), n_elements=4, order=2, section=sec)
    P = 1e-4
    model = gb.Model(beams=[a, b], supports=[gb.Clamped("a.start"), gb.Support("b.end", ("ux", "uy", "uz", "rx"))],
                     node_sets=[gb.NodeSet("mid", near=(1.5, 0, 0))],
                     loads=[gb.PointLoad("mid", force=(0, 0, -P))],
                     constraints=[gb.Tie("b.start", "a.end", ("ux", "uy", "uz"))])
    res = gb.solve_static(model)
    joint = res.history("a.end", "uz")[-1]
    # 1e-5: the geometric nonlinearity of rotations ~P L^2 / EI = 2e-5 and the 1e-6 gap
    assert joint == pytest.approx(-P / 2 * (1 / (3 * 5.0) + 1 / 2e3), rel=1e-5)
    assert res.history("b.start", "uz")[-1] == pytest.approx(joint, rel=1e-12)
    ry_a, ry_b = res.history("a.end", "ry")[-1], res.history("b.start", "ry")[-1]
    assert abs(ry_a - ry_b) > 0.5 * abs(ry_a)  # a kink at the joint: the rotations are free


def test_point_masses_on_free_nodes():
    """A point of its own with a point mass, tied by all DOFs to a massless-tip cantilever, is the
    same as the mass on the tip node; its frequency is the spring-mass one sqrt(k / (m + 0.2427
    rhoA L)) with k = 3 EI / L^3 (Rayleigh's effective beam mass 33/140 rhoA L): 2% for that model
    error of a heavy tip mass over a light beam."""
    sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=0.01, rhoI=1e-6)
    beam = gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=6, order=2, section=sec)
    on_tip = gb.Model(beams=[beam], supports=[gb.Clamped("b.start")], masses=[gb.PointMass("b.end", mass=2.0)])
    apart = gb.Model(beams=[beam], supports=[gb.Clamped("b.start")], points=[gb.Point("tip", (1, 0, 0))],
                     masses=[gb.PointMass("tip", mass=2.0)], constraints=[gb.Tie("tip", "b.end")])
    from gebeam.eigen import eigen_pairs

    freqs = []
    for model in (on_tip, apart):
        system = gb.System(model.discretize())
        st = system.initial_state()
        lam, _ = eigen_pairs(system.stiffness(st), system.mass(st), 2)
        freqs.append(np.sqrt(lam[0]))
    assert freqs[1] == pytest.approx(freqs[0], rel=1e-10)
    assert freqs[0] == pytest.approx(np.sqrt(3.0 / (2.0 + 33 / 140 * 0.01)), rel=2e-2)
    # gravity acts on the point mass: the static tip deflection is m g L^3 / 3 EI (small: 1e-3)
    g = gb.Gravity(g=(0, 0, -1.5e-3))
    for model in (on_tip, apart):
        model.loads = [g]
        res = gb.solve_static(model)
        assert res.history("b.end", "uz")[-1] == pytest.approx(-(2.0 + 0.01) * 1.5e-3 / 3.0, rel=0.02)


# ------------------------------------------------------------------------- many models
def test_a_system_is_reused_for_a_variant_of_its_model():
    """System.update_model: new section values, point masses and loads on the same mesh give the
    same solution, to the bit, as a system built anew for the variant."""
    def model(EI, P, m):
        sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=EI, EI2=EI, GJ=EI, rhoA=1.0, rhoI=0.01)
        return gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=6, order=2, section=sec)],
                        supports=[gb.Clamped("b.start")], masses=[gb.PointMass("b.end", mass=m)],
                        loads=[gb.PointLoad("b.end", force=(0, -P, 0))])
    system = gb.System(model(1.0, 0.1, 0.5).discretize())
    gb.solve_static(model(1.0, 0.1, 0.5), system=system)
    for variant in (model(2.0, 1.5, 0.5), model(0.5, 0.3, 0.7)):
        again = gb.solve_dynamic(variant, t_end=0.1, dt=0.02, system=system)
        fresh = gb.solve_dynamic(variant, t_end=0.1, dt=0.02)
        assert np.array_equal(again.x, fresh.x) and np.array_equal(again.q, fresh.q)
    with pytest.raises(ValueError, match="same mesh"):
        other = model(1.0, 0.1, 0.5)
        other.beams[0].n_elements = 5
        system.update_model(other)


def test_systems_run_in_threads():
    """The kernels release the GIL (nogil): several systems stepped in threads give exactly the
    results of the same runs one after the other."""
    from concurrent.futures import ThreadPoolExecutor

    models = [_two_beams(False, order) for order in (1, 2, 1, 2)]
    for k, m in enumerate(models):
        m.loads[0].force = (1.0 + k, -0.5, 2.0)
    serial = [gb.solve_dynamic(m, t_end=0.1, dt=0.02).x for m in models]
    with ThreadPoolExecutor(max_workers=2) as pool:
        threaded = list(pool.map(lambda m: gb.solve_dynamic(m, t_end=0.1, dt=0.02).x, models))
    for a, b in zip(serial, threaded):
        assert np.array_equal(a, b)


def test_prescribed_load_is_the_derivative_of_the_residual():
    """-K_fp dp/dfactor equals the change of the free DOFs' residual when the prescribed DOFs
    move by their rates (a displacement and a rotation, at a deformed state): central differences,
    1e-7 of the load's size."""
    beam = gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=4, order=2, section=SEC)
    arm = gb.Line("arm", (1, 0, 0), (1, 0.5, 0.2), n_elements=2, order=2, section=SEC)
    model = gb.Model(beams=[beam, arm], supports=[gb.Clamped("b.start")],
                     prescribed=[gb.PrescribedDisplacement("arm.end", "uz", amplitude=gb.Constant(0.2)),
                                 gb.PrescribedRotation("arm.end", axis=(1, 0, 0), amplitude=gb.Constant(0.3))],
                     loads=[gb.PointLoad("b.end", force=(0, 1.0, 0), follower=True)])
    res = gb.solve_static(model, n_steps=2)
    system = gb.System(model.discretize())
    state = res.final_state
    qp = system.prescribed_load(state)
    rates = system.prescribed_rates(0.0)
    eps = 1e-6
    r = []
    for s in (1, -1):
        st = state.copy()
        system.update(st, s * eps * rates)
        r.append(_residual(system, st))
    fd = -(r[0] - r[1]).reshape(-1, 6) / (2 * eps)
    fd[system.fixed_by_node] = 0.0
    assert np.abs(qp).max() > 1.0  # a real load
    assert np.abs(qp - fd).max() <= 1e-7 * np.abs(qp).max()
