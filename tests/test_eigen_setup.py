"""The shortcuts around the eigensolve (docs/performance.md, section 15) give what the longer way
gives: a factorisation that takes a temporary matrix's blocks over solves bit for bit like one of
a copy; the stiffness as the system's own assembly equals its copy; modes and buckling factors
with the shortcuts equal those by the copying path; the mesh's nodal rotary inertia by batched
matmul equals the three-operand einsum it replaced to round-off."""

import numpy as np
import pytest

import gebeam as gb
from gebeam import mesh
from gebeam.eigen import eigen_pairs
from gebeam.linalg import Factorization
from gebeam.modal import _mass_normalise, rigid_body_vectors

SEC = gb.Section(EA=2e3, GA1=1e3, GA2=8e2, EI1=3.0, EI2=2.0, GJ=1.5, rhoA=1.3, rhoI=(0.02, 0.03, 0.05))


def _frame(order):
    """Two condensed groups (an L-frame of a straight and a curved beam) with a tilted section."""
    a = gb.Line("a", (0, 0, 0), (1, 0, 0.2), n_elements=4, order=order, section=SEC, orientation=(0, 0.6, 0.8))
    b = gb.Arc("b", (1, 0, 0.2), (1, 0.7, 0.2), angle=1.2, normal=(0.3, 0, 1), n_elements=5, order=order, section=SEC)
    return gb.Model(beams=[a, b], supports=[gb.Clamped("a.start")],
                    loads=[gb.PointLoad("b.end", force=(0.5, -0.3, 2.0))])


def _copies(system, state, shift):
    K = system.stiffness(state)
    M = system.mass(state)
    return K.combined(M, 1.0, -shift), K.combined(M, 1.0, -shift)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_an_owned_factorisation_solves_bit_for_bit_like_a_copied_one(order):
    system = gb.System(_frame(order).discretize())
    state = system.initial_state()
    A1, A2 = _copies(system, state, 3.7)
    kept = A1.blocks.copy()
    copied = Factorization(A1)
    owned = Factorization(A2, overwrite=True)
    assert np.array_equal(A1.blocks, kept)  # the copying one leaves its matrix intact
    assert owned.matrix is None and owned.method == copied.method == "block LU" and owned.checked
    B = np.random.default_rng(1).normal(size=(system.ndof, 3))
    # the same arithmetic on the same numbers: exactly equal, not merely close
    assert np.array_equal(owned.solve(B), copied.solve(B))
    assert (owned.det_sign, owned.log_abs_det) == (copied.det_sign, copied.log_abs_det)
    # and it is a solve of the matrix: residual at round-off (1e-10 of |A| |x|, far above eps)
    X = owned.solve(B)
    assert np.max(np.abs(A1 @ X - B)) <= 1e-10 * np.max(np.abs(A1.blocks)) * np.max(np.abs(X))
    with pytest.raises(ValueError, match="overwritten"):
        owned.n_negative  # its symmetry cannot be tested any more  # noqa: B018
    A3 = _copies(system, state, 3.7)[0]
    told = Factorization(A3, overwrite=True, symmetric=copied.symmetric)
    assert told.n_negative == copied.n_negative


def test_the_stiffness_without_a_copy_is_the_systems_own_assembly_and_equals_the_copy():
    system = gb.System(_frame(2).discretize())
    state = system.initial_state()
    K = system.stiffness(state, factor=0.7)
    V = system.stiffness(state, factor=0.7, copy=False)
    assert V.blocks is system.K and np.array_equal(V.blocks, K.blocks)
    assert all(np.array_equal(p, r) and np.array_equal(q, s) for (p, q), (r, s) in zip(K.couplings, V.couplings))


def test_modes_with_the_shortcuts_equal_the_copying_path():
    """gb.solve_modal (the mass assembled before the stiffness, the stiffness not copied, the
    shifted matrix's blocks taken over, no second backward-error check) against the same
    eigenproblem through a factorisation of a copy, the stiffness assembled first: the frequencies
    equal bit for bit (the same numbers through the same arithmetic); the shapes' mass
    normalisation, now by products in the system's ordering, to round-off."""
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (2, 0, 0), n_elements=30, order=2, section=SEC)],
                     supports=[gb.Clamped("b.start")])
    res = gb.solve_modal(model, n_modes=6)
    system = gb.System(model.discretize())
    state = system.initial_state()
    K = system.stiffness(state)
    M = system.mass(state)
    sigma = res.info["shift"]
    lam, phi = eigen_pairs(K, M, 6, sigma=sigma, symmetric=True, semidefinite=True,
                           factorization=Factorization(K.combined(M, 1.0, -sigma), check=False))
    assert np.array_equal(res.omega, np.sqrt(lam))
    # the mass normalisation and the participations, by products in the system's ordering, against
    # those in node order: the same sums in another order, so equal to round-off -- a sum of n
    # terms moves by n eps at most (n = 366 DOFs: 8e-14; its square root half that)
    ref = _mass_normalise(phi, M)
    assert np.max(np.abs(res.shapes - ref.T.reshape(6, -1, 6))) <= 1e-13 * np.max(np.abs(ref))
    r = rigid_body_vectors(system, state)
    eff = np.abs(ref.T @ (M @ r)) ** 2
    assert np.max(np.abs(res.effective_mass - eff)) <= 1e-13 * np.max(eff)
    assert np.allclose(res.total_mass, np.einsum("ij,ij->j", r, M @ r), rtol=1e-13, atol=0)


@pytest.mark.parametrize("standard_form", [False, True])
def test_buckling_with_the_uncopied_tangent_equals_eq_2_by_copies(monkeypatch, standard_form):
    """The column's buckling factors by solve_buckling (the second tangent of eq. 2 not copied)
    equal those of eq. (2) built from copies, bit for bit, on Arnoldi's path; and Euler's (2n -
    1)^2 pi^2 EI / (4 L^2) within the shear deformation's and the discretisation's error
    (Timoshenko's P / GA: 2.5e-7 and 2.2e-6 for the first two; 1e-5 leaves room for 24 quadratic
    elements).  The default path for dead loads (Lanczos on the symmetric standard form, K_0
    neither copied nor probed) gives Arnoldi's factors to round-off: see the tolerance below."""
    from gebeam import buckling

    monkeypatch.setattr(buckling, "STANDARD_FORM", standard_form)
    sec = gb.Section(EA=1e7, GA1=1e7, GA2=1e7, EI1=1.0, EI2=1.0, GJ=1.0)
    col = gb.Line("c", (0, 0, 0), (1, 0, 0), n_elements=24, order=2, section=sec)
    model = gb.Model(beams=[col], supports=[gb.Clamped("c.start"), gb.Support("all", ("uz", "rx", "ry"))],
                     loads=[gb.PointLoad("c.end", force=(-1.0, 0, 0))])
    res = gb.solve_buckling(model, n_modes=3)
    system = gb.System(model.discretize())
    base = system.initial_state()
    q = system.load_vector(base, 0.0)
    K0 = system.stiffness(base, 0.0, 0.0)
    lu0 = K0.factor()
    u = lu0.solve(q.reshape(-1)).reshape(q.shape)
    eps = res.info["derivative_step"]
    plus, minus = base.copy(), base.copy()
    system.update(plus, eps * u)
    system.update(minus, -eps * u)
    Km = system.stiffness(minus, 0.0, -eps)
    Kp = system.stiffness(plus, 0.0, eps)  # a copy
    B = Km.combined(Kp, 1.0, -1.0)
    B *= 0.5 / eps
    mu, _ = eigen_pairs(K0, B, 3, factorization=lu0, semidefinite=False)
    if standard_form:
        assert "standard form" in res.info["eigensolver"]
        # the two paths solve with different factorisations (the Cholesky factor made straight
        # against the block LU), and this column's K_0 is ill-conditioned (EA / EI = 1e7): against
        # a reference free of the solves' round-off (the dense K_0^-1 B refined in long double,
        # tests/test_buckling_standard_form.py, the same column) the standard form's first factor
        # is 3.6e-8 off and Arnoldi's on the LU 1.6e-7 (measured); 3e-7 between them
        assert np.allclose(res.buckling_factors, mu, rtol=3e-7, atol=0)
    else:
        assert np.array_equal(res.buckling_factors, mu)
    assert np.allclose(res.buckling_factors[:2] / (np.pi**2 / 4 * np.array([1, 9])), 1.0, rtol=1e-5, atol=0)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_nodal_rotary_inertia_equals_the_three_operand_einsum(order):
    """disc.J_node (batched matmul) against the formula it replaced, on the same geometry (a
    tilted line and an arc: every mass point's section frame a general rotation).  Each entry is a
    sum over the mass points and (j, k) of products of three numbers of size 1; the two summation
    orders differ by a few eps of the entry's scale: 1e-14 of the largest entry is 45 eps."""
    model = _frame(order)
    geo = mesh._geometry(model)
    disc = mesh._discretization(model, geo)
    J = np.zeros_like(disc.J_node)
    for g in geo["groups"]:
        Jsec = np.empty((g["elements"].size, 3, 3))
        for sel, name in g["sections"]:
            Jsec[sel] = model.section_of(name).inertia
        Jsp = np.einsum("eqij,ejk,eqlk->eqil", g["Rm"], Jsec, g["Rm"])
        np.add.at(J, g["conn"], np.einsum("eq,qa,eqij->eaij", g["wm"], g["Nm"], Jsp))
    assert np.max(np.abs(disc.J_node - J)) <= 1e-14 * np.max(np.abs(J))
    assert np.max(np.abs(J)) > 0


def test_in_place_difference_equals_the_combination_bit_for_bit():
    """``A -= B`` (no new array) against ``A.combined(B, 1, -1)``: x - y is x + (-y) in IEEE
    arithmetic, so the two are equal exactly."""
    system = gb.System(_frame(2).discretize())
    state = system.initial_state()
    A = system.stiffness(state, factor=0.3)
    B = system.mass(state)
    ref = A.combined(B, 1.0, -1.0)
    A -= B
    assert np.array_equal(A.blocks, ref.blocks)
    assert all(np.array_equal(p, r) and np.array_equal(q, s) for (p, q), (r, s) in zip(A.couplings, ref.couplings))
