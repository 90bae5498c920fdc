"""Static verification against exact solutions: roll-up, elastica, Timoshenko cantilever, curved
beam, L-frame, seed P3 follower vs dead load, objectivity."""

import numpy as np
import pytest

import gebeam as gb
from gebeam import so3

EI = 1.0
L = 1.0
# EA, GA >> EI/L^2 makes the rod inextensible and unshearable to ~1e-7 (the elastica's assumption)
STIFF = gb.Section(EA=1e7, GA1=1e7, GA2=1e7, EI1=EI, EI2=EI, GJ=EI, rhoA=1.0, rhoI=1.0)


def cantilever(order, ne, loads, sec=STIFF, length=L):
    return gb.Model(beams=[gb.Line("beam", (0, 0, 0), (length, 0, 0), n_elements=ne, order=order,
                                   section=sec)], supports=[gb.Clamped("beam.start")], loads=loads)


def rollup(order, ne, lam, n_steps):
    M = lam * 2 * np.pi * EI / L
    return gb.solve_static(cantilever(order, ne, [gb.PointLoad("end", moment=(0, 0, M))]), n_steps=n_steps)


def _circle(x):
    """Centre and radius of the circle through the points x (k, 2) (least squares)."""
    A = np.column_stack([2 * x[:, 0], 2 * x[:, 1], np.ones(len(x))])
    c = np.linalg.lstsq(A, (x**2).sum(axis=1), rcond=None)[0]
    return c[:2], np.sqrt(c[2] + c[0] ** 2 + c[1] ** 2)


@pytest.mark.parametrize("order,ne", [(1, 10), (2, 5)])
@pytest.mark.parametrize("lam", [1, 2])
def test_rollup_full_circles(order, ne, lam):
    """M = 2 pi lam EI / L closes lam full circles: the tip returns to the clamp (to the solver
    tolerance, 1e-9 L) turned by 2 pi lam, and the element end nodes lie on one circle (1e-9 L)."""
    res = rollup(order, ne * lam, lam, n_steps=4 * lam)
    assert abs(res.history("end", "x")[-1]) < 1e-8 and abs(res.history("end", "y")[-1]) < 1e-8
    # the tip section is turned by 2 pi lam: its frame equals the reference frame again
    R = res.rotation_matrices[-1, res.nodes("end")[0]]
    assert np.allclose(R, so3.quat_to_matrix(res.Q0[res.nodes("end")[0]]), atol=1e-8)
    x = res.x[-1][::order, :2]  # element end nodes
    c, radius = _circle(x)
    assert np.allclose(np.hypot(*(x - c).T), radius, atol=1e-9)
    assert radius == pytest.approx(L / (2 * np.pi * lam), rel=0.05 if order == 1 else 1e-3)


@pytest.mark.parametrize("lam", [1, 2])
def test_rollup_convergence_rate(lam):
    """The nodes' circle radius converges to EI / M.  With one-point (linear) and two-point
    (quadratic) reduced integration the chord between Gauss-point tangents is O(h^2) and O(h^4)
    off the arc."""
    for order, ns, expected in ((1, [8, 16, 32, 64], 2.0), (2, [4, 8, 16], 4.0)):
        errs = []
        for ne in ns:
            res = rollup(order, ne * lam, lam, n_steps=4 * lam)
            errs.append(abs(_circle(res.x[-1][::order, :2])[1] - L / (2 * np.pi * lam)))
        rate = -np.polyfit(np.log(ns), np.log(errs), 1)[0]
        assert abs(rate - expected) < 0.2, (order, errs, rate)


ELASTICA = {1: (0.05643, 0.30172, 0.46135), 2: (0.16064, 0.49346, 0.78175),
            5: (0.38763, 0.71379, 1.21537), 10: (0.55500, 0.81061, 1.43029)}


def elastica(order, ne, alpha):
    res = gb.solve_static(cantilever(order, ne, [gb.PointLoad("end", force=(0, -alpha * EI / L**2, 0))]),
                          n_steps=10)
    return np.array([-res.history("end", "ux")[-1], -res.history("end", "uy")[-1],
                     -res.history("end", "rz")[-1]]) / [L, L, 1.0]


@pytest.mark.parametrize("alpha", [1, 2, 5, 10])
def test_elastica_table(alpha):
    """Within 0.1% of the elastica table (given to 5 digits) on a refined mesh (16 quadratic)."""
    got = elastica(2, 16, alpha)
    assert np.allclose(got, ELASTICA[alpha], rtol=1e-3), got


@pytest.mark.parametrize("order,expected", [(1, 2.0), (2, 4.0)])
def test_elastica_h_convergence(order, expected):
    """Measured h-convergence of the tip deflection against a fine-mesh reference (alpha = 5):
    second order for linear elements, fourth (superconvergent at the nodes with p = 2 reduced
    integration) for quadratic ones."""
    ref = elastica(2, 128, 5)[1]
    ns = [4, 8, 16] if order == 1 else [2, 4, 8]
    errs = [abs(elastica(order, n, 5)[1] - ref) for n in ns]
    rate = -np.polyfit(np.log(ns), np.log(errs), 1)[0]
    assert abs(rate - expected) < 0.3, (errs, rate)


def test_timoshenko_small_deflection():
    """Tip deflection P L^3 / (3 EI) + P L / GA with shear significant (GA L^2 / EI = 30); the load is
    small (P L^2 / EI = 1e-5) so the geometric nonlinearity is ~1e-10 of the answer."""
    sec = gb.Section(EA=1e3, GA1=30.0, GA2=30.0, EI1=EI, EI2=EI, GJ=EI)
    P = 1e-5
    exact = P * L**3 / (3 * EI) + P * L / 30.0
    for order, ne in ((1, 64), (2, 8)):
        res = gb.solve_static(cantilever(order, ne, [gb.PointLoad("end", force=(0, -P, 0))], sec))
        # linear elements with one-point integration: O(h^2) ~ 1/(4 * 64^2) relative
        assert -res.history("end", "uy")[-1] == pytest.approx(exact, rel=1e-4 if order == 1 else 1e-8)


def test_curved_cantilever_quarter_circle():
    """Quarter circle (R = 1) clamped at one end, small in-plane tip force along x; Castigliano for
    an inextensible, unshearable arch: dx = Fx R^3/EI (3 pi/4 - 2), dy = Fx R^3 / (2 EI).  The
    reference frame and curvature come from the exact arc; EA, GA = 1e7 EI/R^2 add ~1e-7."""
    F = 1e-6
    beam = gb.Arc("arc", start=(1, 0, 0), center=(0, 0, 0), angle=np.pi / 2, n_elements=16, order=2,
                  section=STIFF)
    model = gb.Model(beams=[beam], supports=[gb.Clamped("arc.start")],
                     loads=[gb.PointLoad("arc.end", force=(F, 0, 0))])
    # the reference state is stress free
    with pytest.warns(gb.solver.NoLoadWarning, match="every load factor is zero"):
        res0 = gb.solve_static(model, load_factors=[0.0])
    assert np.max(np.abs(res0.stress[-1])) < 1e-14 * 1e7  # round-off of EA * strain
    res = gb.solve_static(model)
    dx, dy = res.history("arc.end", "ux")[-1], res.history("arc.end", "uy")[-1]
    assert dx == pytest.approx(F * (3 * np.pi / 4 - 2), rel=1e-5)
    assert dy == pytest.approx(F / 2, rel=1e-5)


def test_l_frame_shared_corner():
    """L-frame as one polyline: vertical leg L1 clamped at its base, horizontal leg L2, tip load P
    down.  Linear Timoshenko answer: P L2^3/(3EI) + P L2/GA + P L2^2 L1/EI (corner rotation) + P L1/EA."""
    L1, L2, P = 1.0, 0.8, 1e-6
    sec = gb.Section(EA=50.0, GA1=40.0, GA2=40.0, EI1=1.0, EI2=1.0, GJ=1.0)
    frame = gb.Polyline("frame", [(0, 0, 0), (0, L1, 0), (L2, L1, 0)], n_elements=[8, 8], order=2,
                        section=sec, orientation=(0, 0, 1))
    model = gb.Model(beams=[frame], supports=[gb.Clamped("frame.start")],
                     loads=[gb.PointLoad("frame.end", force=(0, -P, 0))])
    disc = model.discretize()
    assert disc.n_nodes == 2 * 8 * 2 + 1  # the corner node is shared
    res = gb.solve_static(model)
    exact = P * L2**3 / 3 + P * L2 / 40.0 + P * L2**2 * L1 + P * L1 / 50.0
    # linear regime: nonlinearity ~ P L^2/EI = 1e-6 relative
    assert -res.history("frame.end", "uy")[-1] == pytest.approx(exact, rel=1e-5)


def test_two_beams_meeting_share_a_node():
    sec = gb.Section(EA=1e3, GA1=1e3, GA2=1e3, EI1=1.0, EI2=1.0, GJ=1.0)
    a = gb.Line("column", (0, 0, 0), (0, 1, 0), n_elements=4, order=1, section=sec)
    b = gb.Line("girder", (0, 1, 0), (1, 1, 0), n_elements=4, order=2, section=sec)
    disc = gb.Model(beams=[a, b]).discretize()
    assert disc.n_nodes == 5 + 9 - 1
    assert disc.nodes("column.end")[0] == disc.nodes("girder.start")[0]


P3 = gb.Section(EA=1.57e9, GA1=1.57e9, GA2=1.57e9, EI1=9.82e5, EI2=9.82e5, GJ=9.82e5, rhoA=61.7, rhoI=3.86e-2)
P3_STATIC = {False: (0.05820, 0.30626, 0.46858), True: (0.06665, 0.32606, 0.50482)}


@pytest.mark.parametrize("follower", [False, True])
def test_p3_static_follower_and_dead(follower):
    """Seed P3 at F = F0 = 1e4 statically (references.md): 5-digit continuum values, to 0.1%."""
    model = gb.Model(beams=[gb.Line("beam", (0, 0, 0), (10, 0, 0), n_elements=10, order=2, section=P3)],
                     supports=[gb.Clamped("beam.start")],
                     loads=[gb.PointLoad("beam.end", force=(0, 1e4, 0), follower=follower)])
    res = gb.solve_static(model, n_steps=4)
    got = [-res.history("end", "ux")[-1] / 10, res.history("end", "uy")[-1] / 10, res.history("end", "rz")[-1]]
    assert np.allclose(got, P3_STATIC[follower], rtol=1e-3), got


def test_static_objectivity():
    """The same problem turned by an arbitrary rigid rotation Q gives the turned solution (1e-8)."""
    Q = so3.quat_to_matrix(so3.quat_from_rotvec(np.array([0.7, -1.2, 2.1])))
    sec = gb.Section(EA=1e3, GA1=5e2, GA2=7e2, EI1=1.0, EI2=2.0, GJ=1.5)

    def solve(R):
        beam = gb.Arc("b", start=R @ [1, 0, 0], center=(0, 0, 0), angle=1.5, normal=R @ [0, 0, 1],
                      n_elements=6, order=2, section=sec, orientation=R @ [0, 0.3, 1])
        loads = [gb.PointLoad("b.end", force=R @ [0.5, -2.0, 1.0], moment=R @ [0.3, 0.2, -0.4]),
                 gb.PointLoad("b.end", force=R @ [0.2, 0.4, 0.1], follower=True)]
        return gb.solve_static(gb.Model(beams=[beam], supports=[gb.Clamped("b.start")], loads=loads), n_steps=3)

    a, b = solve(np.eye(3)), solve(Q)
    scale = np.max(np.abs(a.u[-1]))
    assert np.max(np.abs(b.u[-1] - a.u[-1] @ Q.T)) < 1e-8 * scale
    Ra, Rb = a.rotation_matrices[-1], b.rotation_matrices[-1]
    assert np.max(np.abs(Rb - Q @ Ra)) < 1e-8
