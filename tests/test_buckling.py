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
