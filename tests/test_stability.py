"""Path-following (gebeam.stability): arc-length through limit points and snap-backs, critical
points, branch switching, against published and exact solutions (issue 17, parts 1, 2, 6)."""

import numpy as np
import pytest
from scipy.special import ellipk

import gebeam as gb
from gebeam import so3
from gebeam.examples.published import DEEP_ARCH_HORIZONTAL, DEEP_ARCH_LIMIT_LOAD, DEEP_ARCH_VERTICAL
from gebeam.stability import symmetric_part

PLANE = gb.Support("all", ("uz", "rx", "ry"))  # in-plane problems: no out-of-plane motion


# ---------------------------------------------------------------------------- Lee's frame
def lee_frame(follower=False, ne=(10, 2, 8)):
    """Lee's frame, the standard data (Lee, Manuel & Rossow 1968; Schweizerhof & Wriggers 1986):
    two members of L = 120 hinged at both supports, E = 720, A = 6, I = 2 (EI = 1440, EA = 4320),
    shear rigid; the load P down at 24 from the corner (a fifth of the beam)."""
    EI, EA = 1440.0, 4320.0
    sec = gb.Section(EA=EA, GA1=1e3 * EA, GA2=1e3 * EA, EI1=EI, EI2=EI, GJ=EI)
    frame = gb.Polyline("f", [(0, 0, 0), (0, 120, 0), (24, 120, 0), (120, 120, 0)], n_elements=list(ne),
                        order=2, section=sec)
    return gb.Model(beams=[frame], supports=[gb.Hinge("f.start", "z"), gb.Hinge("f.end", "z"), PLANE],
                    loads=[gb.PointLoad("P", force=(0, -1, 0), follower=follower)],
                    node_sets=[gb.NodeSet("P", near=(24, 120, 0))])


def test_lee_frame_limit_load_and_snap_back():
    """The limit load of Lee's frame is 18.5 EI/L^2 = 1.85 (Schweizerhof & Wriggers 1986,
    Comput. Methods Appl. Mech. Engrg. 59, 261-279, fig. 12; the same value in Simo & Vu-Quoc
    1986 and Battini & Pacoste 2002).  Tolerance 0.5%: the published value has three digits
    (+-0.27%); this mesh's discretisation error is below 1e-4 (the limit load changes by 3.4e-5
    from this mesh to one of twice the elements).  Past it the path snaps back: the load falls
    while the loaded point's deflection first grows, then shrinks, then grows again -- which
    load or displacement control cannot follow.  The tangent has no negative eigenvalue before
    the limit point and one after it."""
    res = gb.solve_path(lee_frame(), initial_increment=0.3, max_steps=200, stop_dof=("P", "uy"),
                        stop_value=-62.0)
    assert res.info["stop"] == "uy of P reached -62"
    lam, v = res.load_factor, -res.history("P", "uy")
    cps = res.info["critical_points"]
    assert [cp.kind for cp in cps] == ["limit", "limit"]
    top, bottom = cps
    assert top.load_factor == pytest.approx(18.5 * 1440 / 120**2, rel=5e-3)
    assert top.load_factor == pytest.approx(lam.max(), rel=1e-9)  # located at the maximum
    assert bottom.load_factor == pytest.approx(lam.min(), rel=1e-9) and bottom.load_factor < -0.9
    assert top.work > 0.01 and bottom.work > 0.01  # limit points: the modes do work on the load
    i, j = top.step, bottom.step  # stored steps of the two limit points
    assert np.all(res.n_negative[:i + 1] == 0) and np.all(res.n_negative[i + 1:j + 1] == 1)
    assert np.all(res.n_negative[j + 1:] == 0)
    assert np.all(np.diff(lam[i:j + 1]) < 0)  # between them the load keeps falling ...
    # ... while the deflection grows to its largest value, turns back (the snap-back) and grows again
    k_max = i + int(np.argmax(v[i:j]))
    k_min = k_max + int(np.argmin(v[k_max:j]))
    assert v[k_max] > v[i] + 5 and v[k_min] < v[k_max] - 5 and v[j] > v[k_min] + 5


def test_lee_frame_mesh_converged():
    """The limit load's discretisation error (what the tolerance above relies on): halving the
    elements changes it by less than 1e-4."""
    lims = []
    for ne in ((10, 2, 8), (20, 4, 16)):
        res = gb.solve_path(lee_frame(ne=ne), initial_increment=0.3, max_steps=80, stop_dof=("P", "uy"),
                            stop_value=-50.0)
        lims.append(next(cp.load_factor for cp in res.info["critical_points"] if cp.kind == "limit"))
    assert abs(lims[0] / lims[1] - 1) < 1e-4


def test_follower_path_equals_static_solutions():
    """Under a follower load the path's points are static equilibria: load stepping to each
    point's load factor gives the same deflection (both to Newton's tolerance, 1e-9 of the
    forces; 1e-7 of the deflection leaves room for the conditioning of this frame).  The load
    stiffness is in the bordered system; the determinant's sign is the stability indicator
    (n_negative is -1: the tangent is not symmetric)."""
    model = lee_frame(follower=True)
    res = gb.solve_path(model, initial_increment=0.3, max_steps=4)
    assert np.all(res.n_negative == -1)
    for k in (2, 4):
        st = gb.solve_static(model, load_factors=[res.load_factor[k]], max_cuts=10)
        np.testing.assert_allclose(res.history("P", "uy")[k], st.history("P", "uy")[-1], rtol=1e-7)


# ---------------------------------------------------------------------------- columns
EI, L = 1.0, 1.0
COLUMN = gb.Section(EA=1e5, GA1=1e5, GA2=1e5, EI1=EI, EI2=EI, GJ=EI)
P_EULER = np.pi**2 * EI / (4 * L**2)  # clamped-free column


def cantilever_column(ne=8, order=2):
    col = gb.Line("c", (0, 0, 0), (L, 0, 0), n_elements=ne, order=order, section=COLUMN)
    return gb.Model(beams=[col], supports=[gb.Clamped("c.start"), PLANE],
                    loads=[gb.PointLoad("c.end", force=(-P_EULER, 0, 0))])


def test_bifurcation_on_the_straight_path_and_the_elastica():
    """The perfect cantilever column stays straight until its Euler load pi^2 EI / (4 L^2): the
    bifurcation is found on the straight path (the mode does no work on the axial load) at the
    load factor 1 within 2e-5 (8 quadratic elements: the error falls as h^4, measured 6.5e-5,
    4.1e-6, 2.6e-7 with 4, 8, 16 elements).  Branch switching along the mode then follows the
    elastica: load against tip rotation alpha, exact for the inextensible rod, L sqrt(P / EI) =
    K(sin(alpha / 2)) (Timoshenko & Gere 1961, sec. 2.7), within 2e-5 up to alpha = 1.9 rad (the
    same h^4 error; EA = 1e5 EI / L^2 adds ~1e-6); the buckled branch is stable."""
    res = gb.solve_path(cantilever_column(), initial_increment=0.3, max_steps=40, branch_switch=True,
                        max_load_factor=1.7)
    assert res.info["stop"] == "maximum load factor 1.7"
    (cp,) = res.info["critical_points"]
    assert cp.kind == "bifurcation" and cp.multiplicity == 1 and cp.work < 1e-8
    assert cp.load_factor == pytest.approx(1.0, abs=2e-5)
    # the mode: the first Euler mode of the cantilever, 1 - cos(pi x / 2 L) (lateral uy), to 1e-3
    X = cp.state.x[:, 0]
    phi = cp.mode[:, 1] / cp.mode[np.argmax(np.abs(cp.mode[:, 1])), 1]
    np.testing.assert_allclose(phi, 1 - np.cos(np.pi * X / (2 * L)), atol=1e-3)
    after = np.arange(res.n_steps) > int(np.nonzero(res.point_kind == 2)[0][0])
    lam, alpha = res.load_factor[after], np.abs(res.history("c.end", "angle_z")[after])
    assert alpha.max() > 1.9
    exact = (2 / np.pi) ** 2 * ellipk(np.sin(alpha / 2) ** 2) ** 2
    np.testing.assert_allclose(lam, exact, rtol=2e-5)
    assert np.all(res.n_negative[after] == 0)


def test_double_bifurcation_of_a_round_column():
    """In 3D a column of round section (EI1 = EI2) buckles in any plane: the tangent's negative
    eigenvalues jump by two at the Euler load, a double bifurcation (counted, not switched)."""
    col = gb.Line("c", (0, 0, 0), (L, 0, 0), n_elements=6, order=2, section=COLUMN)
    model = gb.Model(beams=[col], supports=[gb.Clamped("c.start")],
                     loads=[gb.PointLoad("c.end", force=(-P_EULER, 0, 0))])
    res = gb.solve_path(model, initial_increment=0.4, max_steps=4, branch_switch=True)
    (cp,) = res.info["critical_points"]
    assert cp.kind == "bifurcation" and cp.multiplicity == 2
    assert cp.load_factor == pytest.approx(1.0, abs=1e-4)  # 6 elements: h^4 error 1.3e-5
    assert "branch_switch" not in res.info


# ---------------------------------------------------------------------------- roll-up
def test_rollup_beyond_two_turns():
    """A cantilever under an end moment M rolls up into a circle of radius EI / M (exact): with M0 =
    2 pi EI / L the load factor is the number of turns.  Arc-length continues through 2.25 turns;
    at every point the tip rotation is 2 pi lambda (to 1e-6 rad: the moment is constant along the
    rod, so quadratic elements represent the arc's curvature exactly and only Newton's tolerance
    remains) and the element end nodes lie on the exact circle of radius R = EI / M to 1e-4 R (the
    discretisation error of the positions, which grows as the fourth power of the angle an element
    spans: measured 4e-6 R at 0.31 rad, 5.6e-5 R at 0.59 rad, the last point)."""
    M0 = 2 * np.pi * EI / L
    ne = 24
    beam = gb.Line("b", (0, 0, 0), (L, 0, 0), n_elements=ne, order=2,
                   section=gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=EI, EI2=EI, GJ=EI))
    model = gb.Model(beams=[beam], supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", moment=(0, 0, M0))])
    res = gb.solve_path(model, initial_increment=0.1, max_steps=200, max_load_factor=2.25)
    lam = res.load_factor
    assert lam[-1] == pytest.approx(2.25, abs=1e-12) and np.all(np.diff(lam) > 0)
    np.testing.assert_allclose(res.history("b.end", "angle_z"), 2 * np.pi * lam, atol=1e-6)
    for k in range(1, res.n_steps):
        R = 1 / (2 * np.pi * lam[k])
        x = res.x[k][::2]  # the element end nodes (the interpolated mid-nodes lie off the arc by O(h^3))
        np.testing.assert_allclose(np.hypot(x[:, 0], x[:, 1] - R), R, rtol=1e-4)


# ---------------------------------------------------------------------------- invariance, control
def test_rotated_model_gives_the_rotated_path():
    """Objectivity: a cantilever under a large tip force, and the same model turned by a rotation
    Q in space, follow the same path -- the same load factors and the turned positions, to 1e-9."""
    Q = so3.quat_to_matrix(so3.quat_from_rotvec(np.array([0.3, -0.7, 0.5])))
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1.0, EI2=2.0, GJ=1.5)

    def model(R):
        beam = gb.Line("b", (0, 0, 0), tuple(R @ [L, 0, 0]), n_elements=6, order=2, section=sec,
                       orientation=tuple(R @ [0, 1, 0]))
        return gb.Model(beams=[beam], supports=[gb.Clamped("b.start")],
                        loads=[gb.PointLoad("b.end", force=tuple(R @ [0, -3.0, 1.0]))])

    a = gb.solve_path(model(np.eye(3)), initial_increment=0.25, max_steps=6)
    b = gb.solve_path(model(Q), initial_increment=0.25, max_steps=6)
    np.testing.assert_allclose(b.load_factor, a.load_factor, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(b.x, a.x @ Q.T, atol=1e-9)


def test_displacement_control():
    """Displacement control moves the named DOF by the given increment a step; each point is a
    static equilibrium (load stepping to its load factor lands on the same deflection, 1e-8)."""
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1.0, EI2=1.0, GJ=1.0)
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (L, 0, 0), n_elements=6, order=2, section=sec)],
                     supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -1.0, 0))])
    res = gb.solve_path(model, control="displacement", control_dof=("b.end", "uy"), initial_increment=-0.1,
                        max_steps=5)
    np.testing.assert_allclose(res.history("b.end", "uy"), -0.1 * np.arange(6), atol=1e-12)
    st = gb.solve_static(model, load_factors=[res.load_factor[-1]], max_cuts=10)
    assert st.history("b.end", "uy")[-1] == pytest.approx(-0.5, rel=1e-8)


def test_symmetric_part_and_asymmetry_from_the_band():
    """The symmetric part and the asymmetry computed in block band storage equal those of the
    sparse matrix (exactly: the same sums), condensed quadratic elements included."""
    sec = gb.Section(EA=1e3, GA1=1e3, GA2=1e3, EI1=1.0, EI2=2.0, GJ=1.0)
    fr = gb.Polyline("f", [(0, 0, 0), (0, 1, 0), (1, 1, 0.5)], n_elements=[20, 20], order=2, section=sec)
    model = gb.Model(beams=[fr], supports=[gb.Clamped("f.start")],
                     loads=[gb.PointLoad("f.end", force=(0.3, -1, 0.2), moment=(0.1, 0, 0.2), follower=True)])
    state = gb.solve_static(model, n_steps=2).final_state
    system = gb.System(model.discretize(), condense=True)
    K = system.stiffness(state)
    A = K.tocsr()
    assert K.asymmetry() == pytest.approx(abs(A - A.T).max() / abs(A).max(), rel=1e-12)
    assert K.asymmetry() > 1e-8  # a non-symmetric tangent: the test means something
    assert abs(symmetric_part(K).tocsr() - 0.5 * (A + A.T)).max() == 0.0


def test_bad_settings():
    with pytest.raises(ValueError, match="control"):
        gb.PathSettings(control="riks")
    with pytest.raises(ValueError, match="constraint must be one of 'crisfield', 'riks', 'ramm'"):
        gb.PathSettings(constraint="plane")
    with pytest.raises(ValueError, match="control_dof"):
        gb.PathSettings(control="displacement")
    with pytest.raises(ValueError, match="stop_dof"):
        gb.PathSettings(stop_dof=("b.end", "uy"))
    with pytest.raises(ValueError, match="dof ux, uy or uz"):
        gb.PathSettings(stop_dof=("b.end", "rz"), stop_value=1.0)


def test_prescribed_motion_drives_the_path():
    """A prescribed tip displacement scaled by the load factor (with a dead tip force on as well):
    the path's tangent holds the load the moving support puts on the free DOFs
    (System.prescribed_load), and each point equals load stepping to its factor (1e-8)."""
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1.0, EI2=1.0, GJ=1.0)
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (L, 0, 0), n_elements=6, order=2, section=sec)],
                     supports=[gb.Clamped("b.start")],
                     prescribed=[gb.PrescribedDisplacement("b.end", "uy", amplitude=0.6)],
                     loads=[gb.PointLoad("b.end", force=(-1.0, 0, 0))])
    res = gb.solve_path(model, initial_increment=0.25, max_load_factor=1.0, max_steps=20)
    assert res.load_factor[-1] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(res.history("b.end", "uy"), 0.6 * res.load_factor, atol=1e-12)
    for k in (2, res.n_steps - 1):
        st = gb.solve_static(model, load_factors=[res.load_factor[k]], max_cuts=10)
        np.testing.assert_allclose(res.x[k], st.x[-1], atol=1e-8)


@pytest.mark.parametrize("constraint", ["crisfield", "riks", "ramm"])
def test_snap_through_of_the_von_mises_truss(constraint):
    """Snap-through of the shallow two-bar (von Mises) truss, exact: by symmetry one bar from a
    hinge at (0, 0) to the apex at (a, h), which moves only vertically; the bar stays straight
    (its Euler load is twenty times the largest axial force), so its axial force is EA (L / L0 -
    1) exactly (Simo's axial strain is the stretch minus one) and the apex load for a deflection w
    is P = EA (1 - L / L0) (h - w) / L, L = sqrt(a^2 + (h - w)^2).  The path goes over the limit
    point, through the flat position (P = 0 at w = h) and the inverted one's (w = 2 h) into
    tension; every point on the exact curve to 1e-8 of the limit load (Newton's tolerance), the
    limit load within 1e-8 and its sign changes of the stability indicator there -- with each of
    the constraints: Crisfield's cylinder, Riks' normal plane and Ramm's updated normal plane."""
    a, h, EA = 1.0, 0.1, 1.0
    L0 = np.hypot(a, h)
    sec = gb.Section(EA=EA, GA1=1e3, GA2=1e3, EI1=EA * L0**2 / 50, EI2=EA * L0**2 / 50, GJ=1.0)
    bar = gb.Line("bar", (0, 0, 0), (a, h, 0), n_elements=4, order=2, section=sec)
    model = gb.Model(beams=[bar], supports=[gb.Hinge("bar.start", "z"), gb.Support("bar.end", ("ux",)), PLANE],
                     loads=[gb.PointLoad("bar.end", force=(0, -1e-4, 0))])
    res = gb.solve_path(model, initial_increment=0.2, max_steps=200, stop_dof=("bar.end", "uy"),
                        stop_value=-2.5 * h, constraint=constraint)
    w = -res.history("bar.end", "uy")
    L = np.hypot(a, h - w)
    exact = EA * (1 - L / L0) * (h - w) / L / 1e-4
    ww = np.linspace(0, h, 20001)
    LL = np.hypot(a, h - ww)
    p_max = float(np.max(EA * (1 - LL / L0) * (h - ww) / LL)) / 1e-4
    np.testing.assert_allclose(res.load_factor, exact, atol=1e-8 * p_max)
    limits = [cp for cp in res.info["critical_points"] if cp.kind == "limit"]
    assert len(limits) == 2  # over the top, and the lowest point before the inverted branch stiffens
    assert limits[0].load_factor == pytest.approx(p_max, rel=1e-8)
    assert limits[1].load_factor == pytest.approx(-p_max, rel=1e-8)  # the curve is odd about w = h
    assert w.max() > 2 * h and res.load_factor[-1] > 0  # through the inverted position into tension


@pytest.mark.parametrize("order,ne", [(1, 12), (3, 3)])
def test_other_element_orders(order, ne):
    """Linear and cubic elements (the cubic ones condensed): the path under a large tip force
    passes through static equilibria (load stepping to a point's factor, 1e-8)."""
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1.0, EI2=1.0, GJ=1.0)
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (L, 0, 0), n_elements=ne, order=order, section=sec)],
                     supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -4.0, 0))])
    res = gb.solve_path(model, initial_increment=0.3, max_load_factor=1.0, max_steps=30)
    assert res.load_factor[-1] == pytest.approx(1.0, abs=1e-12)
    st = gb.solve_static(model, n_steps=4)
    np.testing.assert_allclose(res.x[-1], st.x[-1], atol=1e-8)


def test_spherical_constraint():
    """psi = 1 (the spherical constraint, the load term in eq. 1) follows the same path: its points
    are equilibria (load stepping to the last point's factor, 1e-8) and it passes Lee's limit point
    to the same load factor (1e-9: the same bisection on the same path)."""
    res = gb.solve_path(lee_frame(), psi=1.0, initial_increment=0.3, max_steps=80, stop_dof=("P", "uy"),
                        stop_value=-50.0)
    ref = gb.solve_path(lee_frame(), initial_increment=0.3, max_steps=80, stop_dof=("P", "uy"), stop_value=-50.0)
    (cp,), (cp0,) = res.info["critical_points"], ref.info["critical_points"]
    assert cp.load_factor == pytest.approx(cp0.load_factor, rel=1e-9)
    k = int(np.argmax(res.load_factor)) - 3
    st = gb.solve_static(lee_frame(), load_factors=[res.load_factor[k]], max_cuts=10)
    np.testing.assert_allclose(res.x[k], st.x[-1], atol=1e-8 * 120)


# ---------------------------------------------------------------------------- the deep arch
def deep_arch(ne=20, EA=1e8):
    """The clamped-hinged deep circular arch of DaDeppo & Schmidt (1975): radius R = 100, opening
    215 degrees symmetric about the apex, hinged at one end (here the left, at 197.5 degrees) and
    clamped at the other, a point load P down at the apex; EI = 1e6 and a load at unit factor of
    EI / R^2, so the load factor is P R^2 / EI.  DaDeppo & Schmidt's rod is inextensible and shear
    rigid: EA = GA = 1e8 (EA R^2 / EI = 1e6) leaves an extensibility effect of 2e-5 on the limit
    load (measured against EA = 1e10), far below the tolerances below."""
    R, EI = 100.0, 1e6
    a0 = np.radians(90 + 107.5)
    sec = gb.Section(EA=EA, GA1=EA, GA2=EA, EI1=EI, EI2=EI, GJ=EI)
    arc = gb.Arc("a", (R * np.cos(a0), R * np.sin(a0), 0), (0, 0, 0), -np.radians(215), n_elements=ne, order=2,
                 section=sec)
    return gb.Model(beams=[arc], supports=[gb.Hinge("a.start", "z"), gb.Clamped("a.end"), PLANE],
                    loads=[gb.PointLoad("apex", force=(0, -EI / R**2, 0))],
                    node_sets=[gb.NodeSet("apex", near=(0, R, 0))])


def _distance_to_curve(points, curve, scale):
    """Distance of each of ``points`` (k, 2) to the polyline ``curve`` (m, 2), both divided by the
    axes' ranges ``scale`` (2,): the distance in fractions of a figure's axes."""
    P, Q = curve / scale, points / scale
    A, d = P[:-1], np.diff(P, axis=0)
    t = np.clip(np.einsum("qij,ij->qi", Q[:, None] - A[None], d) / np.einsum("ij,ij->i", d, d), 0, 1)
    return np.min(np.linalg.norm(Q[:, None] - (A[None] + t[..., None] * d[None]), axis=-1), axis=1)


def test_snap_through_of_the_deep_arch():
    """The deep arch's snap-through against its published curve.  Limit load: P_cr R^2 / EI = 8.97
    (DaDeppo & Schmidt, J. Appl. Mech. 42 (1975) 894-896, the inextensible elastica; reproduced by
    Simo & Vu-Quoc, Comput. Methods Appl. Mech. Engrg. 58 (1986) 79-116, sec. 7.3: 905.28 for
    EI = 1e6, R = 100 with 40 linear elements).  Computed 8.97549 with 20 quadratic elements,
    8.97306 with 40 (the h^4 convergence of the limit load: 9.0191, 8.9757, 8.9733 with 10, 20, 40,
    differences in the ratio 18; Richardson: 8.9731, so this mesh's error is 2.7e-4).  Tolerance
    0.2%: the published value's three digits carry 0.06% if rounded, 0.11% if truncated, plus the
    2.7e-4 of the mesh.  The path: every point of the published curves (vertical and horizontal
    apex deflection) lies within 1.5% of the figure's axes of the computed one -- reading a
    printed figure is good to about 1% of its axes; the largest distances measured are 0.5%
    (vertical) and 1.1% (horizontal, near the origin where the curve is steep).  At the limit point
    the apex has gone down 1.137 R and sideways 0.611 R (towards the hinge), the published curve's
    peak at 1.135 R, 0.61 R; past it the tangent has one negative eigenvalue, the load falls (the
    snap-through) to a second limit point below zero (-0.7311, 20 elements; -0.7305, 40)."""
    R = 100.0  # the published points (gebeam.examples.published, shared with the deep_arch example)
    res = gb.solve_path(deep_arch(), initial_increment=2.0, max_steps=200, stop_dof=("apex", "uy"),
                        stop_value=-1.3 * R)
    assert res.info["stop"] == "uy of apex reached -130"
    top, bottom = res.info["critical_points"]
    assert top.kind == "limit" and bottom.kind == "limit"
    assert top.load_factor == pytest.approx(DEEP_ARCH_LIMIT_LOAD, rel=2e-3)
    assert bottom.load_factor < -0.7
    lam, v, h = res.load_factor, -res.history("apex", "uy") / R, -res.history("apex", "ux") / R
    assert v[top.step] == pytest.approx(1.135, abs=0.012) and h[top.step] == pytest.approx(0.61, abs=0.007)
    assert np.all(res.n_negative[:top.step + 1] == 0) and np.all(res.n_negative[top.step + 1:bottom.step + 1] == 1)
    up = slice(0, bottom.step + 1)  # the published curves reach past the first limit point, not to the second
    for published, d, axes in ((DEEP_ARCH_VERTICAL, v, (1.2, 9.0)), (DEEP_ARCH_HORIZONTAL, h, (0.65, 9.0))):
        assert np.max(_distance_to_curve(published, np.column_stack([d[up], lam[up]]), np.array(axes))) < 0.015


@pytest.mark.parametrize("constraint", ["riks", "ramm"])
def test_normal_plane_constraints_trace_the_same_path(constraint):
    """Riks' normal plane (the corrections orthogonal to the predictor, Riks 1979) and Ramm's
    updated normal plane (orthogonal to the step's increment so far, Ramm 1981) trace Lee's frame
    through both limit points and the snap-back between them: the same limit loads as Crisfield's
    cylinder (1e-12: the bisection brackets the maximum to 1e-7 of a step, where the load is
    stationary), and every point on the cylinder's path.  The measure of "on the path" is the
    distance (deflections over L, the load factor as it is) of each point to the polyline through
    the cylinder's points, which is itself off the curve by its chords' sagitta; the bound is that
    polyline's own interpolation error, the largest distance of one of its points from the chord
    through its two neighbours (measured at most 5.4e-4 against a bound of 1.2e-3)."""
    kw = dict(initial_increment=0.3, max_steps=200, stop_dof=("P", "uy"), stop_value=-62.0)
    ref = gb.solve_path(lee_frame(), **kw)
    res = gb.solve_path(lee_frame(), constraint=constraint, **kw)
    assert res.info["stop"] == "uy of P reached -62"
    assert [cp.kind for cp in res.info["critical_points"]] == ["limit", "limit"]
    for cp, cp0 in zip(res.info["critical_points"], ref.info["critical_points"]):
        assert cp.load_factor == pytest.approx(cp0.load_factor, rel=1e-12)

    def curve(r, dof):
        return np.column_stack([-r.history("P", dof) / 120, r.load_factor])

    for dof in ("uy", "ux"):
        c = curve(ref, dof)
        chord, off = c[2:] - c[:-2], c[1:-1] - c[:-2]  # each point against the chord of its neighbours
        bound = np.max(np.abs(chord[:, 0] * off[:, 1] - chord[:, 1] * off[:, 0]) / np.linalg.norm(chord, axis=1))
        assert np.max(_distance_to_curve(curve(res, dof), c, np.ones(2))) < bound


def test_path_without_the_stability_indicator():
    """``critical_points=False``: no inertia counted (n_negative -1) and the next predictor from the
    last Newton iteration's factorisation instead of a new one at the point -- the path's points
    are the same equilibria: the last one, landed on load factor 1, equals load stepping there
    (1e-8 of L: Newton's tolerance), and the load factors equal those of the path with the
    indicator to 1e-10 (measured 1e-14: the predictors' tangents differ by the effect of the last
    Newton increment, itself at the tolerance, which shifts the next point along the path by a
    fraction of it)."""
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=1.0, EI2=1.0, GJ=1.0)
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (L, 0, 0), n_elements=8, order=2, section=sec)],
                     supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -4.0, 0))])
    kw = dict(initial_increment=0.2, max_load_factor=1.0, max_steps=30)
    res = gb.solve_path(model, critical_points=False, **kw)
    ref = gb.solve_path(model, **kw)
    assert np.all(res.n_negative == -1) and np.all(res.det_sign == 1) and np.all(ref.n_negative == 0)
    assert res.load_factor[-1] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(res.x[-1], gb.solve_static(model, n_steps=4).x[-1], atol=1e-8 * L)
    assert res.n_steps == ref.n_steps
    np.testing.assert_allclose(res.load_factor, ref.load_factor, rtol=1e-10)
