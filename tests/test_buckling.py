"""Linearised buckling (gebeam.buckling) against Euler's critical loads (issue 17, parts 3, 6)."""

import numpy as np
import pytest

import gebeam as gb

EI, L = 1.0, 1.0
# EA, GA = 1e7 EI / L^2: shortening and shear change the third critical load by ~1e-5, far below 0.1%
SEC = gb.Section(EA=1e7, GA1=1e7, GA2=1e7, EI1=EI, EI2=EI, GJ=EI)
PLANE = gb.Support("all", ("uz", "rx", "ry"))
N = np.arange(1, 4)


def column(kind, ne, loads=None):
    col = gb.Line("c", (0, 0, 0), (L, 0, 0), n_elements=ne, order=2, section=SEC)
    if kind == "cantilever":
        sup = [gb.Clamped("c.start")]
    else:  # pinned at the start, a roller at the end (axial motion free)
        sup = [gb.Pinned("c.start"), gb.Support("c.end", ("uy",))]
    return gb.Model(beams=[col], supports=sup + [PLANE],
                    loads=loads if loads is not None else [gb.PointLoad("c.end", force=(-1.0, 0, 0))])


@pytest.mark.parametrize("kind,ne,exact", [
    ("cantilever", 12, (2 * N - 1) ** 2 * np.pi**2 * EI / (4 * L**2)),
    ("pinned", 16, N**2 * np.pi**2 * EI / L**2),
])
def test_euler_first_three_critical_loads(kind, ne, exact):
    """Euler's first three critical loads within 0.1% (the issue's bar).  Quadratic elements
    converge as h^4: measured for the third load 2.4e-3 / 5.0e-4 (cantilever, 8 / 12 elements),
    5.0e-3 / 1.0e-3 / 3.3e-4 (pinned-pinned, 8 / 12 / 16), so these meshes meet it with a margin of 2
    to 3; the first loads are far closer (1e-6, 4e-6).  The modes are Euler's shapes (to 1e-2 of
    their amplitude, the same discretisation error in the shape)."""
    res = gb.solve_buckling(column(kind, ne), n_modes=3)
    np.testing.assert_allclose(res.buckling_factors, exact, rtol=1e-3)
    assert np.all(res.buckling_factors.real > 0) and res.buckling_factors.dtype == float  # symmetric problem
    X = res.X[:, 0]
    for n, mode in zip(N, res.buckling_modes):
        shape = (1 - np.cos((2 * n - 1) * np.pi * X / (2 * L))) if kind == "cantilever" else np.sin(n * np.pi * X / L)
        uy = mode[:, 1] / mode[np.argmax(np.abs(mode[:, 1])), 1]
        shape = shape / shape[np.argmax(np.abs(shape))]
        np.testing.assert_allclose(uy, shape, atol=1e-2)
    cps = res.info["critical_points"]
    assert [cp.kind for cp in cps] == ["buckling"] * 3
    assert [cp.load_factor for cp in cps] == pytest.approx(list(res.buckling_factors), rel=1e-12)


def test_preloaded_state():
    """About a preloaded state: half the first critical load applied first, the critical factors
    reported in total are the same (the straight column's prebuckling path is linear, and eq. 2
    is its exact tangent; 1e-6: Newton's tolerance of the preload and the derivative's step).  A
    separate preload model (compression 0.6 P1) leaves a factor P1 - 0.6 P1 for a unit load."""
    ne = 8
    ref = gb.solve_buckling(column("cantilever", ne), n_modes=2).buckling_factors
    pre = gb.solve_buckling(column("cantilever", ne), n_modes=2, preload_factor=0.5 * ref[0], preload_steps=2)
    np.testing.assert_allclose(pre.buckling_factors, ref, rtol=1e-6)
    assert pre.final_state.x[-1, 0] == pytest.approx(L - 0.5 * ref[0] * L / 1e7, rel=1e-9)  # preloaded
    preload = column("cantilever", ne, [gb.PointLoad("c.end", force=(-0.6 * ref[0], 0, 0))])
    other = gb.solve_buckling(column("cantilever", ne), n_modes=1, preload=preload)
    assert other.buckling_factors[0] == pytest.approx(0.4 * ref[0], rel=1e-6)


def test_buckling_needs_loads():
    with pytest.raises(ValueError, match="needs loads"):
        gb.solve_buckling(column("cantilever", 2, loads=[]))
    with pytest.raises(ValueError, match="n_modes"):
        gb.BucklingSettings(n_modes=0)


def test_follower_load_has_no_divergence_load():
    """Beck's column (a cantilever under a tangential follower load) loses stability by flutter,
    not by divergence: its static eigenproblem has no real eigenvalue at all (Ziegler 1968;
    Bolotin 1963).  The follower load stiffness makes (1) non-symmetric, and the eigenvalues nearest
    zero come in complex-conjugate pairs, none real (|imaginary part| above 10% of the modulus),
    where the same column under a dead load has Euler's real ones."""
    follower = column("cantilever", 12, [gb.PointLoad("c.end", force=(-1.0, 0, 0), follower=True)])
    lam = gb.solve_buckling(follower, n_modes=4).buckling_factors
    assert np.iscomplexobj(lam) and np.all(np.abs(lam.imag) > 0.1 * np.abs(lam))
    np.testing.assert_allclose(np.sort_complex(lam), np.sort_complex(np.conj(lam)), rtol=1e-8)  # in pairs


# ---------------------------------------------------------------------------- lateral-torsional buckling
# A deep beam of narrow rectangular section along x: t1 = y, so EI1 (about y) is the strong axis
# bending in the vertical xz-plane and EI2 (about z) the weak, lateral one.  EI1 / EI2 = 1e4 makes
# the prebuckling in-plane deflection, which the classical values neglect, an effect of O(1e-4);
# EA = GA = 1e6 EI2 / L^2 (a realistic slenderness) keep shortening and shear out of it.
LTB_SEC = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=1e4, EI2=1.0, GJ=1.0)
SQRT_EI_GJ = 1.0  # sqrt(EI2 GJ)


def deep_cantilever(ne=8, force=1.0):
    b = gb.Line("b", (0, 0, 0), (L, 0, 0), n_elements=ne, order=2, section=LTB_SEC, orientation=(0, 1, 0))
    return gb.Model(beams=[b], supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, 0, -force))])


def forked_beam(ne=8, moment=1.0, follower=False):
    """Simply supported in forks: at both ends the lateral and vertical displacements and the twist
    fixed, the rotations about the strong and the weak axis free (no warping in the rod: the
    narrow section's warping stiffness is negligible, as in the classical value); equal and
    opposite end moments about the strong axis bend it uniformly."""
    b = gb.Line("b", (0, 0, 0), (L, 0, 0), n_elements=ne, order=2, section=LTB_SEC, orientation=(0, 1, 0))
    return gb.Model(beams=[b], supports=[gb.Support("b.start", ("ux", "uy", "uz", "rx")),
                                         gb.Support("b.end", ("uy", "uz", "rx"))],
                    loads=[gb.PointLoad("b.start", moment=(0, -moment, 0), follower=follower),
                           gb.PointLoad("b.end", moment=(0, moment, 0), follower=follower)])


def _lateral_torsional(mode):
    """The mode is lateral (uy, rz) and twist (rx), with no in-plane (ux, uz, ry) part: the two
    decouple by the symmetry about the web's plane, up to round-off."""
    lateral = np.linalg.norm(mode[:, 1]) / L + np.linalg.norm(mode[:, [3, 5]])
    return np.linalg.norm(mode[:, [0, 2]]) / L + np.linalg.norm(mode[:, 4]) < 1e-8 * lateral


def test_lateral_torsional_buckling_of_a_cantilever():
    """A cantilever of narrow rectangular section under a dead tip load at the centroid buckles
    sideways at P_cr = 4.0126 sqrt(EI_min GJ) / L^2 (Prandtl 1899; Timoshenko & Gere 1961, sec. 6.4:
    the Bessel-function root of beta'' + P^2 (L - x)^2 / (EI_min GJ) beta = 0, the load's torque
    about the deflected axis included; EI_max infinite).  Linearised buckling with 8 quadratic
    elements: +1.2e-4 (4, 8, 16 elements: +8.4e-4, +1.2e-4, +6.9e-5 -- h^4 to +6.6e-5, the
    prebuckling in-plane deflection at EI_min / EI_max = 1e-4); the path's bifurcation, which
    holds the prebuckling deflection exactly: +1.7e-4 (+1.2e-4 with 16 elements).  Tolerance 3e-4:
    the discretisation's 5e-5, the prebuckling effect's 1.2e-4 and the value's five digits
    (1.2e-5).  Without the prebuckling rotations taken out of the derivative of the tangent (eq. 2
    as it is, ``corotated=False``) the same mesh gives -0.5%, and a realistic section (h / b = 10,
    L / h = 20) 0.22 P_cr: the linear expansion of the stiff axial terms turning with the in-plane
    rotations (docs/stability.md, sec. 3)."""
    res = gb.solve_buckling(deep_cantilever(), n_modes=2)
    lam = np.sort(np.abs(res.buckling_factors))
    P_cr = 4.0126 * SQRT_EI_GJ / L**2
    assert lam[0] == pytest.approx(P_cr, rel=3e-4) and lam[1] == pytest.approx(P_cr, rel=3e-4)  # +-P: sideways
    assert _lateral_torsional(res.buckling_modes[0])
    path = gb.solve_path(deep_cantilever(force=P_cr), initial_increment=0.25, max_steps=12, max_load_factor=1.2)
    (cp,) = path.info["critical_points"]
    assert cp.kind == "bifurcation" and cp.multiplicity == 1 and cp.load_factor == pytest.approx(1.0, abs=3e-4)
    assert _lateral_torsional(cp.mode)


@pytest.mark.parametrize("follower", [False, True])
def test_lateral_torsional_buckling_under_end_moments(follower):
    """A simply supported beam (forks) under equal end moments about the strong axis buckles at
    M_cr = (pi / L) sqrt(EI_min GJ) (Timoshenko & Gere 1961, sec. 6.2: couples in the plane of the
    web, the ends free to rotate about both principal axes and held against twist).  Which kind of
    end moment: the classical value's boundary conditions ask only that the end moment has no
    weak-axis component in the end sections; gebeam's moments are dead (axial: a fixed vector,
    whose weak-axis component in the turned end section is -M phi) or follower (turning with the
    section: none), and the fork holds phi = 0, so both give the classical value -- checked here
    for both, and their torque component about the turned axis goes into the forks.  The
    prebuckling deflection of the uniform bending leaves this value unchanged (the path's
    bifurcation: +2.0e-6 with 16 elements, the same for EI_max / EI_min = 100 and 1000).
    Linearised buckling, 8 quadratic elements: +3.3e-5 (4, 8, 16: +5.1e-4, +3.3e-5, +1.9e-6, h^4);
    tolerance 1e-4.  The path (dead moments) bifurcates at the same load (+3.3e-5)."""
    M_cr = np.pi / L * SQRT_EI_GJ
    res = gb.solve_buckling(forked_beam(follower=follower), n_modes=2)
    lam = np.sort(np.abs(res.buckling_factors))
    assert lam[0] == pytest.approx(M_cr, rel=1e-4) and lam[1] == pytest.approx(M_cr, rel=1e-4)
    assert _lateral_torsional(res.buckling_modes[0])
    if not follower:
        path = gb.solve_path(forked_beam(moment=M_cr), initial_increment=0.25, max_steps=12, max_load_factor=1.2)
        (cp,) = path.info["critical_points"]
        assert cp.kind == "bifurcation" and cp.load_factor == pytest.approx(1.0, abs=1e-4)
