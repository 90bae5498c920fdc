"""The compiled kernels against a plain reference implementation of the same element, to round-off.

The reference below is written for clarity, not speed: ordinary NumPy, Python loops over elements and
Gauss points, dense global matrices, rotations as 3x3 matrices (own quaternion -> matrix and
exponential map), and the tangent written from its block-operator formulas (Simo 1985; Simo &
Vu-Quoc 1986, 1988), not from the kernels' loops.  It uses only the discretisation's input arrays
(shape functions, weights, reference frames and strains, C, Me, J_node, nodal load weights) and
nothing of ``gebeam.kernels``.

Compared on random, strongly deformed states (four random multiplicative increments: node rotations
of 0.3 ... 1.9 rad from the reference, displacements up to ~0.2 L), for orders 1, 2 and 3, straight
and curved (arc) beams, with full random symmetric positive-definite section stiffness C (two
different sections along the beam) and a full random rotational inertia:

* the configuration update (nodes and the Gauss-point history Lambda, K of Simo & Vu-Quoc),
* internal forces, consistent tangent (material + geometric part), strain energy, section outputs,
* translational and rotational inertia with linear and angular damping (residual and tangent),
* dead and follower point and distributed loads (residual and load stiffness).

The reference itself is checked against central differences of its own residual (so that it does
not merely repeat a sign convention of the kernels).  Every part of it was shown to matter, by
perturbing one term of the reference at a time and running this file: dropping the geometric
stiffness, flipping the sign of its skew(m) term, dropping its n phi'^T term, dropping the
N_a skew(phi') coupling of B, dropping Gamma0 (caught on the curved order-2 and order-3 beams; for
straight beams and the one-point arc element Gamma0 is zero), dropping the gyroscopic term of the
rotational inertia or its tangent, or -skew(m) there, dropping either damping term, dropping either
follower-load stiffness, replacing dexp by 1 or using the old Lambda in the curvature update, and
a relative error of 1e-12 in the strain energy -- each makes the tests concerned fail, by 1e-4 ... O(1)
relative against tolerances of 1e-13.  The tests also assert that the geometric part of the tangent
is a sizeable fraction of it, so that an error in it cannot hide below the tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import dense_tangent, residual_nodes

import gebeam as gb
from gebeam.system import System

E3 = np.array([0.0, 0.0, 1.0])
I3 = np.eye(3)

# Tolerance ("round-off"): every compared quantity is a sum of at most a few hundred products of
# O(1) factors, evaluated by kernel and reference in different orders (the kernel forms Pi C, then
# (Pi C) Pi^T, writes the geometric part term by term and uses another quaternion -> matrix formula;
# the reference uses matmul on block operators).  Measured differences, relative to the largest
# entry of each compared array, over orders 1-3, line and arc: configuration (x, node and Gauss-point
# rotations, curvatures) <= 1.2e-15; internal residual <= 8e-16, tangent <= 4e-16, energy <= 4e-16,
# section outputs <= 1e-15; inertia residual and tangent <= 7e-16; loads <= 4e-16 -- i.e. a few eps.
# The bound is ~100x the largest of these, far below the 1e-4 ... O(1) of any wrong term.
TOL = 1e-13


# ================================================================================================
# reference implementation
# ================================================================================================
def skew(v):
    """skew(v) @ b = v x b."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quat_matrix(q):
    """Rotation matrix of the unit quaternion q = (w, x, y, z): (w^2 - v.v) 1 + 2 v v^T + 2 w skew(v)."""
    w, v = q[0], np.asarray(q[1:])
    return (w * w - v @ v) * I3 + 2.0 * np.outer(v, v) + 2.0 * w * skew(v)


def expm(th):
    """Rodrigues: exp(skew(th))."""
    a = np.linalg.norm(th)
    S = skew(th)
    if a < 1e-6:
        return I3 + S + 0.5 * S @ S
    return I3 + np.sin(a) / a * S + (1.0 - np.cos(a)) / a**2 * S @ S


def dexp(th):
    """Spatial differential of exp: d exp(skew(th)) exp(skew(th))^T = skew(dexp(th) d th) with
    dexp(th) = 1 + (1 - cos a)/a^2 S + (a - sin a)/a^3 S^2, S = skew(th), a = |th|."""
    a = np.linalg.norm(th)
    S = skew(th)
    if a < 1e-6:
        return I3 + 0.5 * S + S @ S / 6.0
    return I3 + (1.0 - np.cos(a)) / a**2 * S + (a - np.sin(a)) / a**3 * S @ S


def ref_initial(disc):
    """Reference state: node positions x, node rotations R (n, 3, 3), Gauss-point [(Lambda, K)]."""
    R = np.array([I3.copy() for _ in range(disc.n_nodes)])
    gauss = []
    for grp in disc.groups:
        ne, nq = grp.wJ.shape
        Lam = np.array([[quat_matrix(grp.Q0[e, g]) for g in range(nq)] for e in range(ne)])
        gauss.append((Lam, grp.K0.copy()))
    return {"x": disc.X.copy(), "R": R, "gauss": gauss}


def ref_update(disc, st, dx):
    """x += du, R <- exp(dtheta) R at the nodes; at each Gauss point (Simo & Vu-Quoc 1986) with the
    interpolated increment th = sum N_a dtheta_a and its derivative th' = sum N_a' dtheta_a:
    Lambda <- exp(th) Lambda and K <- K + Lambda^T dexp(th) th' (Lambda the updated rotation)."""
    st["x"] = st["x"] + dx[:, :3]
    st["R"] = np.array([expm(dx[i, 3:]) @ st["R"][i] for i in range(disc.n_nodes)])
    for k, grp in enumerate(disc.groups):
        Lam, K = st["gauss"][k]
        ne, nq = grp.wJ.shape
        for e in range(ne):
            dth = dx[grp.conn[e], 3:]
            for g in range(nq):
                th = grp.N[g] @ dth
                ths = grp.dNds[e, g] @ dth
                Lam[e, g] = expm(th) @ Lam[e, g]
                K[e, g] = K[e, g] + Lam[e, g].T @ dexp(th) @ ths


def ref_internal(disc, x, gauss):
    """Internal forces r (6n), material and geometric tangent (6n, 6n), strain energy and the section
    outputs [Gamma, K-K0, N, M, n, m] per Gauss point, in node order (DOF 6 node + k).

    Weak form: G = sum_gp w (B [du; dth])^T Pi S with Pi = diag(Lambda, Lambda), S = C eps and
    B_a = [[N_a' 1, N_a skew(phi')], [0, N_a' 1]]  (delta Gamma = Lambda^T (du' + phi' x dth),
    delta K = Lambda^T dth').  Linearised: B^T (Pi C Pi^T) B + Psi^T G Psi with
    Psi_a = [[N_a' 1, 0], [0, N_a' 1], [0, N_a 1]] (9 x 6) and the geometric matrix (9 x 9)
    G = [[0, 0, -skew(n)], [0, 0, -skew(m)], [skew(n), 0, n phi'^T - (n . phi') 1]]."""
    ndof = 6 * disc.n_nodes
    r = np.zeros(ndof)
    Kmat = np.zeros((ndof, ndof))
    Kgeo = np.zeros((ndof, ndof))
    energy = 0.0
    sections = []
    for k, grp in enumerate(disc.groups):
        Lam_g, K_g = gauss[k]
        ne, nen = grp.conn.shape
        nq = grp.N.shape[0]
        sect = np.zeros((ne, nq, 18))
        for e in range(ne):
            nodes = grp.conn[e]
            xe = x[nodes]
            C = grp.C[e]
            idx = (6 * nodes[:, None] + np.arange(6)).reshape(-1)
            for g in range(nq):
                N = grp.N[g]
                dN = grp.dNds[e, g]
                w = grp.wJ[e, g]
                dphi = dN @ xe
                Lam = Lam_g[e, g]
                eps = np.concatenate([Lam.T @ dphi - E3 - grp.Gamma0[e, g], K_g[e, g] - grp.K0[e, g]])
                S = C @ eps
                Pi = np.zeros((6, 6))
                Pi[:3, :3] = Pi[3:, 3:] = Lam
                nm = Pi @ S
                n, m = nm[:3], nm[3:]
                energy += 0.5 * w * eps @ S
                sect[e, g] = np.concatenate([eps, S, n, m])

                B = np.zeros((6, 6 * nen))
                Psi = np.zeros((9, 6 * nen))
                for a in range(nen):
                    B[:3, 6 * a:6 * a + 3] = dN[a] * I3
                    B[:3, 6 * a + 3:6 * a + 6] = N[a] * skew(dphi)
                    B[3:, 6 * a + 3:6 * a + 6] = dN[a] * I3
                    Psi[0:3, 6 * a:6 * a + 3] = dN[a] * I3
                    Psi[3:6, 6 * a + 3:6 * a + 6] = dN[a] * I3
                    Psi[6:9, 6 * a + 3:6 * a + 6] = N[a] * I3
                G = np.zeros((9, 9))
                G[0:3, 6:9] = -skew(n)
                G[3:6, 6:9] = -skew(m)
                G[6:9, 0:3] = skew(n)
                G[6:9, 6:9] = np.outer(n, dphi) - (n @ dphi) * I3

                r[idx] += w * B.T @ nm
                Kmat[np.ix_(idx, idx)] += w * B.T @ (Pi @ C @ Pi.T) @ B
                Kgeo[np.ix_(idx, idx)] += w * Psi.T @ G @ Psi
        sections.append(sect)
    return r, Kmat, Kgeo, energy, sections


def ref_inertia(disc, R, v, a, W, A, D, ca, cv, mu_v, mu_w):
    """Translational: r_u += M (a + mu_v v), K_uu += (ca + mu_v cv) M with M = Me (x) 1_3.
    Rotational, per node with R its rotation and J its inertia in reference axes:
    m = R (J A + W x J W + mu_w J W), tangent -skew(m) + R [ca J + cv (skew(W) J - skew(J W)) + mu_w cv J] D
    (from dR = skew(dth) R, dA = ca D dth, dW = cv D dth)."""
    n = disc.n_nodes
    r = np.zeros(6 * n)
    K = np.zeros((6 * n, 6 * n))
    M = np.zeros((3 * n, 3 * n))  # translational mass, DOF 3 node + k
    for grp in disc.groups:
        for e in range(grp.conn.shape[0]):
            idx = (3 * grp.conn[e][:, None] + np.arange(3)).reshape(-1)
            M[np.ix_(idx, idx)] += np.kron(grp.Me[e], I3)
    u = (6 * np.arange(n)[:, None] + np.arange(3)).reshape(-1)
    r[u] += M @ (a + mu_v * v).reshape(-1)
    K[np.ix_(u, u)] += (ca + mu_v * cv) * M
    for i in range(n):
        J = disc.J_node[i]
        JW = J @ W[i]
        m = R[i] @ (J @ A[i] + np.cross(W[i], JW) + mu_w * JW)
        th = slice(6 * i + 3, 6 * i + 6)
        r[th] += m
        K[th, th] += -skew(m) + R[i] @ (ca * J + cv * (skew(W[i]) @ J - skew(JW)) + mu_w * cv * J) @ D[i]
    return r, K


def ref_external(disc, model, R, factor):
    """r -= f with f the nodal loads (follower: R F0, R M0); follower stiffness d(-R F0)/dth =
    +skew(R F0) in the (u, th) and skew(R M0) in the (th, th) block."""
    n = disc.n_nodes
    r = np.zeros(6 * n)
    K = np.zeros((6 * n, 6 * n))
    for ld in model.loads:
        F0 = np.concatenate([ld.force, ld.moment]) * factor * ld.amplitude(0.0)
        if isinstance(ld, gb.PointLoad):
            weights = {int(i): 1.0 for i in disc.nodes(ld.nodes)}
        else:
            wb = disc.w_node_beam[ld.beam]
            weights = {i: wb[i] for i in range(n) if wb[i] != 0.0}
        for i, wi in weights.items():
            F = wi * F0
            if ld.follower:
                fs, ms = R[i] @ F[:3], R[i] @ F[3:]
                K[6 * i:6 * i + 3, 6 * i + 3:6 * i + 6] += skew(fs)
                K[6 * i + 3:6 * i + 6, 6 * i + 3:6 * i + 6] += skew(ms)
            else:
                fs, ms = F[:3], F[3:]
            r[6 * i:6 * i + 3] -= fs
            r[6 * i + 3:6 * i + 6] -= ms
    return r, K


# ================================================================================================
# models and states
# ================================================================================================
def _spd(rng, n, scales):
    """Random symmetric positive-definite matrix with strong coupling, diagonal ~ scales^2."""
    B = rng.normal(size=(n, n))
    s = np.diag(scales)
    return s @ (B @ B.T + 0.5 * np.eye(n)) @ s


def _model(order, curved, seed=0):
    rng = np.random.default_rng(1000 + seed)
    sec1 = gb.Section(C_full=_spd(rng, 6, [3.0, 2.0, 5.0, 1.0, 1.5, 0.8]), rhoA=1.3,
                      rhoI=_spd(rng, 3, [0.7, 0.9, 1.2]))
    sec2 = gb.Section(C_full=_spd(rng, 6, [2.0, 2.5, 4.0, 1.2, 0.9, 1.1]), rhoA=0.8,
                      rhoI=_spd(rng, 3, [0.5, 1.0, 0.8]))
    ranges = [(1, 1, sec2)]  # the middle element has another section
    if curved:
        beam = gb.Arc("b", start=(1.0, 0.0, 0.0), center=(0.0, 0.0, 0.0), angle=2.0, normal=(0.0, 0.3, 1.0),
                      n_elements=3, order=order, section=sec1, orientation=(0.2, 0.3, 1.0), section_ranges=ranges)
    else:
        beam = gb.Line("b", (0.0, 0.0, 0.0), (1.2, 0.3, -0.2), n_elements=3, order=order, section=sec1,
                       orientation=(0.3, 0.2, 1.0), section_ranges=ranges)
    loads = [gb.PointLoad("b.end", force=(0.3, -1.0, 0.5), moment=(0.1, 0.2, 0.3), follower=True),
             gb.PointLoad("b.start", force=(0.2, 0.4, -0.1), moment=(-0.3, 0.1, 0.2)),
             gb.DistributedLoad("b", force=(0.2, 0.1, -0.4), moment=(0.0, 0.3, 0.1), follower=True),
             gb.DistributedLoad("b", force=(-0.1, 0.3, 0.2), moment=(0.2, 0.0, -0.1))]
    damping = [gb.Damping(mu=0.3, kind="linear"), gb.Damping(mu=0.2, kind="angular")]
    return gb.Model(beams=[beam], loads=loads, damping=damping)  # no supports: every DOF is compared


def _deformed(order, curved, n_inc=4):
    """System, gebeam state and reference state after the same random increments."""
    model = _model(order, curved)
    system = System(model.discretize())
    rng = np.random.default_rng([order, int(curved), 7])
    st = system.initial_state()
    ref = ref_initial(system.disc)
    L = system.disc.length
    for _ in range(n_inc):  # in total: rotations ~1.2 rad rms, displacements ~0.1 L rms
        dx = np.concatenate([rng.normal(size=(system.n_nodes, 3)) * 0.05 * L,
                             rng.normal(size=(system.n_nodes, 3)) * 0.35], axis=1)
        system.update(st, dx)
        ref_update(system.disc, ref, dx)
    return model, system, st, ref


def _gauss_matrices(state):
    """gebeam's Gauss-point history as rotation matrices (with the reference's quaternion formula)."""
    return [(np.array([[quat_matrix(q) for q in row] for row in Q]), K.copy())
            for Q, K in state.gauss]


def _rel(a, b):
    """max |a - b| relative to max |b|."""
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


CASES = [(p, c) for p in (1, 2, 3) for c in (False, True)]
IDS = [f"order{p}-{'arc' if c else 'line'}" for p, c in CASES]


# ================================================================================================
# tests
# ================================================================================================
@pytest.mark.parametrize("order,curved", CASES, ids=IDS)
def test_configuration_update(order, curved):
    _, system, st, ref = _deformed(order, curved)
    assert _rel(st.x, ref["x"]) < TOL
    Rn = np.array([quat_matrix(q) for q in st.q])
    assert np.max(np.abs(Rn - ref["R"])) < TOL
    assert np.max(np.abs(ref["R"][0] - I3)) > 0.5  # far from the reference configuration
    for (Lam, K), (Lr, Kr) in zip(_gauss_matrices(st), ref["gauss"]):
        assert np.max(np.abs(Lam - Lr)) < TOL
        assert _rel(K, Kr) < TOL


@pytest.mark.parametrize("order,curved", CASES, ids=IDS)
def test_internal_forces_tangent_energy_sections(order, curved):
    _, system, st, _ = _deformed(order, curved)
    disc = system.disc
    r_ref, Km, Kg, e_ref, sect_ref = ref_internal(disc, st.x, _gauss_matrices(st))
    K_ref = Km + Kg

    system.begin()
    energy = system.internal(st)[0]
    system.finish()
    r, K = residual_nodes(system), dense_tangent(system)
    assert _rel(r, r_ref) < TOL
    assert _rel(K, K_ref) < TOL
    assert abs(energy - e_ref) < TOL * e_ref
    # each part of the tangent is far above the tolerance, so an error in it cannot hide
    assert np.max(np.abs(Kg)) > 1e-2 * np.max(np.abs(K_ref))
    assert np.max(np.abs(Km)) > 1e-2 * np.max(np.abs(K_ref))

    sections = [np.zeros((g.n_elements, g.N.shape[0], 18)) for g in disc.groups]
    system.begin(want_K=False)
    energy2 = system.internal(st, want_K=False, sections=sections)[0]
    assert abs(energy2 - e_ref) < TOL * e_ref
    for s, s_ref in zip(sections, sect_ref):
        for j in range(0, 18, 3):  # Gamma, K - K0, N, M, n, m, each relative to its own size
            assert _rel(s[..., j:j + 3], s_ref[..., j:j + 3]) < TOL, j


def _random_motion(st, seed):
    """Random velocities and accelerations on ``st``; returns a random D (n, 3, 3) and the
    integrator coefficients (ca, cv)."""
    n = st.x.shape[0]
    rng = np.random.default_rng(seed)
    st.v[:] = rng.normal(size=(n, 3))
    st.a[:] = rng.normal(size=(n, 3))
    st.W[:] = rng.normal(size=(n, 3)) * 2.0
    st.A[:] = rng.normal(size=(n, 3))
    return np.eye(3) + 0.4 * rng.normal(size=(n, 3, 3)), 37.0, 5.3


@pytest.mark.parametrize("order,curved", CASES, ids=IDS)
def test_inertia_and_damping(order, curved):
    model, system, st, ref = _deformed(order, curved)
    n = system.n_nodes
    D, ca, cv = _random_motion(st, [order, int(curved), 11])
    system.begin()
    system.inertia(st, D, ca, cv)
    system.finish()
    r, K = residual_nodes(system), dense_tangent(system)
    Rn = np.array([quat_matrix(q) for q in st.q])
    r_ref, K_ref = ref_inertia(system.disc, Rn, st.v, st.a, st.W, st.A, D, ca, cv, 0.3, 0.2)
    rot = (np.arange(6 * n) % 6) >= 3
    for sel in (~rot, rot):  # translational and rotational parts each relative to its own size
        assert _rel(r[sel], r_ref[sel]) < TOL
        assert _rel(K[np.ix_(sel, sel)], K_ref[np.ix_(sel, sel)]) < TOL
    assert np.all(K[np.ix_(~rot, rot)] == 0.0) and np.all(K[np.ix_(rot, ~rot)] == 0.0)


@pytest.mark.parametrize("order,curved", CASES, ids=IDS)
def test_external_loads(order, curved):
    model, system, st, _ = _deformed(order, curved)
    system.begin()
    system.external(st, 0.0, 1.7)
    system.finish()
    r, K = residual_nodes(system), dense_tangent(system)
    Rn = np.array([quat_matrix(q) for q in st.q])
    r_ref, K_ref = ref_external(system.disc, model, Rn, 1.7)
    assert _rel(r, r_ref) < TOL
    assert _rel(K, K_ref) < TOL
    assert np.max(np.abs(K_ref)) > 0.1


@pytest.mark.parametrize("order,curved", [(1, False), (2, True), (3, True)])
def test_fused_internal_inertia(order, curved):
    """The one-sweep internal + inertia assembly against the reference sum of both."""
    _, system, st, _ = _deformed(order, curved)
    D, ca, cv = _random_motion(st, [order, int(curved), 13])
    system.begin()
    system.internal_inertia(st, D, ca, cv)
    system.finish()
    r, K = residual_nodes(system), dense_tangent(system)
    Rn = np.array([quat_matrix(q) for q in st.q])
    r_int, Km, Kg, _, _ = ref_internal(system.disc, st.x, _gauss_matrices(st))
    r_in, K_in = ref_inertia(system.disc, Rn, st.v, st.a, st.W, st.A, D, ca, cv, 0.3, 0.2)
    assert _rel(r, r_int + r_in) < TOL
    assert _rel(K, Km + Kg + K_in) < TOL


def _fd_columns(n, evaluate, eps=1e-6):
    cols = []
    for j in range(6 * n):
        dx = np.zeros((n, 6))
        dx.reshape(-1)[j] = eps
        cols.append((evaluate(dx) - evaluate(-dx)) / (2 * eps))
    return np.array(cols).T


@pytest.mark.parametrize("order", [1, 2])
def test_reference_is_consistent(order):
    """The reference tangents are the derivatives of the reference residuals (central differences
    over the reference's own update; truncation ~ eps^2 and round-off ~ 1e-16 / eps ~ 1e-10 relative,
    so 1e-6 separates them from any wrong term, which shows as O(1))."""
    model, system, _, ref = _deformed(order, True)
    disc = system.disc
    n = disc.n_nodes

    def copy(s):
        return {"x": s["x"].copy(), "R": s["R"].copy(), "gauss": [(L.copy(), K.copy()) for L, K in s["gauss"]]}

    def internal_and_loads(dx):
        s = copy(ref)
        ref_update(disc, s, dx)
        return ref_internal(disc, s["x"], s["gauss"])[0] + ref_external(disc, model, s["R"], 1.7)[0]

    _, Km, Kg, _, _ = ref_internal(disc, ref["x"], ref["gauss"])
    K = Km + Kg + ref_external(disc, model, ref["R"], 1.7)[1]
    assert _rel(K, _fd_columns(n, internal_and_loads)) < 1e-6

    # rotational inertia: dR = skew(dth) R, dA = ca D dth, dW = cv D dth (as the integrator gives)
    rng = np.random.default_rng(5)
    v, a, W, A = (rng.normal(size=(n, 3)) for _ in range(4))
    D = np.eye(3) + 0.4 * rng.normal(size=(n, 3, 3))
    ca, cv = 3.0, 1.7

    def inertia(dx):  # and translational: da = ca du, dv = cv du
        R = np.array([expm(dx[i, 3:]) @ ref["R"][i] for i in range(n)])
        Ddth = np.einsum("nij,nj->ni", D, dx[:, 3:])
        return ref_inertia(disc, R, v + cv * dx[:, :3], a + ca * dx[:, :3], W + cv * Ddth, A + ca * Ddth,
                           D, ca, cv, 0.3, 0.2)[0]

    Ki = ref_inertia(disc, ref["R"], v, a, W, A, D, ca, cv, 0.3, 0.2)[1]
    assert _rel(Ki, _fd_columns(n, inertia)) < 1e-6


def quat_product(a, b):
    """(a0 b0 - a.b, a0 b + b0 a + a x b) for quaternions (w, x, y, z)."""
    return np.r_[a[0] * b[0] - a[1:] @ b[1:], a[0] * b[1:] + b[0] * a[1:] + np.cross(a[1:], b[1:])]


@pytest.mark.parametrize("order,curved", CASES, ids=IDS)
def test_stored_outputs(order, curved):
    """What a stored step holds besides the state (the compiled kernels.nodal_outputs and the
    Recorder): section frames q * Q0, spatial angular velocity R W and acceleration R A, kinetic
    energy (v . M v + W . J W) / 2, linear momentum sum M v and angular momentum about the origin
    sum (R J W + x x M v), node by node from the definitions, on a deformed, moving state."""
    from gebeam.solver import Recorder

    _, system, st, _ = _deformed(order, curved)
    _random_motion(st, 7)
    rec = Recorder(system, 1, 1, sections=False)
    rec.store(st, 0.0, 0.0)
    D, disc = rec.data, system.disc
    R = np.array([quat_matrix(q) for q in st.q])
    p = system.mass_matrix.toarray() @ st.v
    JW = np.einsum("njk,nk->nj", disc.J_node, st.W)
    q_ref = np.array([quat_product(a, b) for a, b in zip(st.q, disc.Q0)])
    assert _rel(D["q"][0], q_ref) < TOL
    assert _rel(D["omega"][0], np.einsum("nij,nj->ni", R, st.W)) < TOL
    assert _rel(D["alpha"][0], np.einsum("nij,nj->ni", R, st.A)) < TOL
    ke = 0.5 * (np.sum(p * st.v) + np.sum(st.W * JW))
    assert abs(D["kinetic_energy"][0] - ke) < TOL * ke
    assert _rel(D["linear_momentum"][0], p.sum(axis=0)) < TOL
    h = np.einsum("nij,nj->i", R, JW) + np.cross(st.x, p).sum(axis=0)
    assert _rel(D["angular_momentum"][0], h) < TOL
