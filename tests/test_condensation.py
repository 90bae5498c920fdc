"""Static condensation of the interior nodes of quadratic and cubic elements (System.solve).

The condensed solve (interior DOFs eliminated element by element, the end nodes' DOFs in the band)
is exact algebra: it must give the increments of the whole tangent solved densely, to round-off.
The bound 1e-10 relative is that of two LU solves of a matrix whose condition number is near
1e5 here (EA / EI scale of the section below), times a safety factor.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import dense_tangent

import gebeam as gb
from gebeam.integrators import INTEGRATORS
from gebeam.system import System

SEC = gb.Section(EA=1e4, GA1=5e3, GA2=5e3, EI1=10.0, EI2=12.0, GJ=8.0, rhoA=1.0, rhoI=(0.01, 0.012, 0.02))


def fresh_state(system, seed):
    """A deformed, moving state of the system, from the seed."""
    st = system.initial_state()
    rng = np.random.default_rng(seed)
    dx = 0.05 * rng.standard_normal((system.n_nodes, 6))
    dx[system.fixed_by_node] = 0.0
    system.update(st, dx)
    st.W[:] = rng.standard_normal((system.n_nodes, 3))
    st.A[:] = rng.standard_normal((system.n_nodes, 3))
    st.a[:] = rng.standard_normal((system.n_nodes, 3))
    return st


def _dynamics(system, seed):
    """(D, ca, cv) for the inertia terms, from the seed."""
    rng = np.random.default_rng(seed + 1000)
    D = np.tile(np.eye(3), (system.n_nodes, 1, 1)) + 0.1 * rng.standard_normal((system.n_nodes, 3, 3))
    return D, 40.0, 3.0


def _assembled(model, seed=0, condense=True):
    """System, and the residual and tangent of a deformed, moving state (dynamics: inertia and
    damping terms included), assembled and not yet solved."""
    system = System(model.discretize(), condense=condense)
    st = fresh_state(system, seed)
    system.begin()
    system.internal_inertia(st, *_dynamics(system, seed))
    system.external(st, 0.3)
    system.finish()
    return system


def _check_solve(system):
    K = dense_tangent(system)
    r = system.residual_by_node().reshape(-1).copy()
    dense = np.linalg.solve(K, -r)
    dx = system.solve().reshape(-1)
    assert np.max(np.abs(dx - dense)) <= 1e-10 * np.max(np.abs(dense))


@pytest.mark.parametrize("order", [2, 3])
def test_condensed_solve_equals_dense_solve(order):
    beam = gb.Line("b", (0, 0, 0), (2.0, 0.3, 0.1), n_elements=5, order=order, section=SEC)
    model = gb.Model(beams=[beam], supports=[gb.Clamped("b.start")],
                     loads=[gb.PointLoad("b.end", force=(0, 3, 1), moment=(0.5, 0, 0), follower=True)])
    system = _assembled(model)
    assert system.condensed == [True]
    # the band holds the end nodes only, with the half-bandwidth of linear elements
    assert system.n_band == 6 * 6 and system.block_bandwidth == 1
    _check_solve(system)


def test_fixed_interior_node_and_follower_load_there():
    """A support and a follower load on an interior node (its rows are identity in Kii)."""
    beam = gb.Line("b", (0, 0, 0), (2.0, 0.0, 0.0), n_elements=4, order=2, section=SEC)
    model = gb.Model(beams=[beam], node_sets=[gb.NodeSet("mid", near=[(0.25, 0.0, 0.0)]),
                                              gb.NodeSet("mid2", near=[(1.25, 0.0, 0.0)])],
                     supports=[gb.Clamped("b.start"), gb.Support("mid", dofs=("uy", "rz"))],
                     loads=[gb.PointLoad("mid2", force=(0, 1, 2), moment=(0.3, 0.2, 0.1), follower=True)])
    system = _assembled(model, seed=1)
    mid = system.disc.nodes("mid")
    assert system.perm[mid][0] >= system.n_band // 6  # it is condensed
    _check_solve(system)


def test_shared_interior_node_stays_in_the_band():
    """A beam ending on the interior node of another beam's quadratic element: that node belongs
    to two elements, so the quadratic group is not condensed (and the solve is still exact)."""
    a = gb.Line("a", (0, 0, 0), (2.0, 0.0, 0.0), n_elements=1, order=2, section=SEC)
    b = gb.Line("b", (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), n_elements=2, order=1, section=SEC)
    model = gb.Model(beams=[a, b], supports=[gb.Clamped("a.start"), gb.Clamped("a.end")],
                     loads=[gb.PointLoad("b.end", force=(1, 0, 1))])
    system = _assembled(model, seed=2)
    assert system.n_nodes == 5  # merged at (1, 0, 0)
    order2 = [g.order for g in system.disc.groups].index(2)
    assert not system.condensed[order2] and system.n_band == system.ndof
    _check_solve(system)


@pytest.mark.parametrize("integrator", ["newmark", "generalized_alpha", "energy_momentum"])
def test_runs_with_and_without_condensation_agree(integrator, monkeypatch):
    """A dynamic run with follower load and damping, condensed and not: the same trajectory to
    round-off (the two solves differ only in the order of their floating-point operations; Newton
    stops at rtol 1e-9, so 1e-8 of the motion bounds what the orderings can make differ)."""
    beam = gb.Line("b", (0, 0, 0), (1.0, 0, 0), n_elements=4, order=2, section=SEC)
    model = gb.Model(beams=[beam], supports=[gb.Clamped("b.start")],
                     loads=[gb.PointLoad("b.end", force=(0, 3.0, 1.0), moment=(0.2, 0, 0), follower=True,
                                         amplitude=gb.Sine(omega=4.0))],
                     damping=[gb.Damping(mu=0.2), gb.Damping(mu=0.1, kind="angular")])
    runs = []
    for threshold in (1, 10**9):  # condense every group, or none
        monkeypatch.setattr(System, "CONDENSE_MIN_ELEMENTS", threshold)
        runs.append(gb.solve_dynamic(model, t_end=0.5, dt=0.02, integrator=INTEGRATORS[integrator]()))
    a, b = runs
    scale = np.max(np.abs(a.data["x"] - a.data["x"][0]))
    assert scale > 1e-2  # it moves
    assert np.max(np.abs(a.data["x"] - b.data["x"])) <= 1e-8 * scale
    assert np.max(np.abs(a.data["q"] - b.data["q"])) <= 1e-8


def test_singular_interior_block_is_reported():
    """A zero Kii (nothing assembled) is a LinAlgError naming the element, which Newton reports as
    a failed iteration (and the time stepping cuts the step), not a NaN passed on."""
    beam = gb.Line("b", (0, 0, 0), (1.0, 0, 0), n_elements=3, order=2, section=SEC)
    system = System(gb.Model(beams=[beam], supports=[gb.Clamped("b.start")]).discretize(), condense=True)
    system.begin()
    system.finish()
    with pytest.raises(np.linalg.LinAlgError, match="interior nodes of element 0"):
        system.solve()


def _closed_frame():
    """A closed square ring of quadratic elements (its end nodes form a cycle: reverse
    Cuthill-McKee numbers them) with a linear mast on one corner: two element groups, the
    quadratic one large enough to be condensed by default."""
    ring = gb.Polyline("ring", [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 0)], n_elements=10,
                       order=2, section=SEC)
    mast = gb.Line("mast", (1, 1, 0), (1, 1, 1), n_elements=4, order=1, section=SEC)
    return gb.Model(beams=[ring, mast], node_sets=[gb.NodeSet("base", near=[(0.0, 0.0, 0.0)])],
                    supports=[gb.Clamped("base")],
                    loads=[gb.PointLoad("mast.end", force=(2.0, -1.0, 0.5), moment=(0, 0, 0.3), follower=True)])


def test_closed_ring_with_a_mast():
    system = _assembled(_closed_frame(), seed=3, condense=None)  # the default: by size
    order2 = [g.order for g in system.disc.groups].index(2)
    assert system.condensed[order2] and not system.condensed[1 - order2]
    assert system.n_band == 6 * (40 + 4)  # the ring's 40 end nodes (closed) and the mast's 4 more
    _check_solve(system)


def test_static_solution_with_and_without_condensation(monkeypatch):
    """The closed frame under a large follower load: the same static solution to round-off."""
    out = []
    for threshold in (1, 10**9):
        monkeypatch.setattr(System, "CONDENSE_MIN_ELEMENTS", threshold)
        out.append(gb.solve_static(_closed_frame(), n_steps=2))
    a, b = out
    moved = np.max(np.abs(a.data["x"][-1] - a.data["x"][0]))
    assert moved > 1e-2
    assert np.max(np.abs(a.data["x"][-1] - b.data["x"][-1])) <= 1e-8 * moved


def _beam(order):
    beam = gb.Line("b", (0, 0, 0), (2.0, 0.3, 0.1), n_elements=4, order=order, section=SEC)
    return gb.Model(beams=[beam], supports=[gb.Clamped("b.start")])


@pytest.mark.parametrize("case", ["quadratic", "cubic", "frame condensed", "frame"])
def test_tangent_is_fresh_in_every_assembly(case):
    """The tangent is not zeroed before an assembly: the element sweep sets every block at its
    first writer (the condensed couplings and the interior nodes' blocks have one each) and adds
    at the others.  A tangent assembled after an assembly of another state, and the mass
    assembled alone (System.inertia: no sweep, so the tangent is zeroed first) after a sweep,
    must be those of a fresh System, to the bit (the same operations in the same order).  The
    ring with a mast has blocks written by two elements of a group, by the two groups, and by
    the ring's first and last elements."""
    model = {"quadratic": _beam(2), "cubic": _beam(3)}.get(case) or _closed_frame()
    condense = case != "frame"
    fresh = _assembled(model, seed=1, condense=condense)
    system = _assembled(model, seed=2, condense=condense)  # a different state first
    assert any(system.condensed) == condense
    system.begin()
    system.internal_inertia(fresh_state(system, seed=1), *_dynamics(system, seed=1))
    system.external(fresh_state(system, seed=1), 0.3)
    system.finish()
    assert np.array_equal(dense_tangent(system), dense_tangent(fresh))

    def mass(s):
        s.begin()
        eye = np.ascontiguousarray(np.broadcast_to(np.eye(3), (s.n_nodes, 3, 3)))
        s.inertia(s.initial_state(), eye, 1.0, 0.0)
        s.finish()
        return dense_tangent(s)

    M_fresh = mass(System(model.discretize(), condense=condense))
    assert np.any(M_fresh != 0.0)
    assert np.array_equal(mass(system), M_fresh)  # after a sweep of a deformed state


def test_element_sweep_must_be_the_first_writer():
    """The sweep sets blocks at their first writer, so after another writer (which zeroes the
    stale tangent and adds) it would overwrite that writer's share: System refuses."""
    system = System(_beam(2).discretize())
    st = fresh_state(system, seed=5)
    system.begin()
    system.inertia(st, *_dynamics(system, seed=5))
    with pytest.raises(RuntimeError, match="first writer"):
        system.internal(st)


@pytest.mark.parametrize("condense", [True, False])
def test_rotational_inertia_added_once_per_node_by_the_sweep(condense):
    """System.internal_inertia forms the nodal rotational-inertia tangents first and lets the
    element sweep add each node's block (by the node's first element over all groups), where
    System.inertia adds them all in kernels.rot_inertia.  On the ring with a mast, whose nodes are
    shared by two elements of a group, by the two groups (the corner) and, closing the ring, by
    its first and last elements, both assemblies must agree.  Only the order of a few sums
    differs, so the bound is round-off: 1e-13 of the largest entry (eps = 2.2e-16 times the
    handful of terms summed per entry, with a wide margin)."""
    system = System(_closed_frame().discretize(), condense=condense)
    st = fresh_state(system, seed=4)
    D, ca, cv = _dynamics(system, seed=4)
    system.begin()
    system.internal_inertia(st, D, ca, cv)
    system.finish()
    fused_K, fused_r = dense_tangent(system), system.residual_by_node().copy()
    system.begin()
    system.internal(st)
    system.inertia(st, D, ca, cv)
    system.finish()
    K, r = dense_tangent(system), system.residual_by_node()
    assert np.max(np.abs(fused_K - K)) <= 1e-13 * np.max(np.abs(K))
    assert np.max(np.abs(fused_r - r)) <= 1e-13 * np.max(np.abs(r))
