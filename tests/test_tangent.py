"""Consistent tangent: assembled tangent vs central finite differences of the residual at random,
strongly deformed states (statics, follower loads, Newmark dynamics at non-zero velocities), and
quadratic convergence of Newton on a large-deflection static case."""

import numpy as np
import pytest
from helpers import dense_tangent, fd_tangent, residual_nodes

import gebeam as gb
from gebeam.system import System

rng = np.random.default_rng(42)
# deliberately unequal, coupled properties so that no term of the tangent hides behind symmetry
C_FULL = np.diag([2e2, 1.5e2, 3e2, 7.0, 5.0, 3.0])
C_FULL[0, 4] = C_FULL[4, 0] = 4.0
C_FULL[2, 5] = C_FULL[5, 2] = -2.0
SEC = gb.Section(C_full=C_FULL, rhoA=1.3, rhoI=(0.7, 1.1, 1.9))
# Tolerance: central differences with eps = 1e-6 have truncation error ~ eps^2 |K'''| ~ 1e-12 and
# round-off ~ 1e-16 |r| / eps ~ 1e-10 relative; an error in any term of the tangent shows as O(1).
TOL = 1e-6


def _model(order, follower, curved=False):
    if curved:
        beam = gb.Arc("b", start=(1, 0, 0), center=(0, 0, 0), angle=2.0, normal=(0, 0, 1),
                      n_elements=3, order=order, section=SEC, orientation=(0.2, 0.3, 1.0))
    else:
        beam = gb.Line("b", (0, 0, 0), (1, 0.2, 0.1), n_elements=3, order=order, section=SEC,
                       orientation=(0.3, 0.2, 1.0))
    loads = [gb.PointLoad("b.end", force=(0.3, -1.0, 0.5), moment=(0.1, 0.2, 0.3), follower=follower),
             gb.DistributedLoad("b", force=(0.2, 0.1, -0.4), moment=(0.0, 0.3, 0.1), follower=follower)]
    return gb.Model(beams=[beam], loads=loads)


def _deformed(system, scale=0.4):
    st = system.initial_state()
    for _ in range(3):  # a few large, random multiplicative increments: a history at the Gauss points
        system.update(st, rng.normal(size=(system.n_nodes, 6)) * scale)
    return st


def _check(K, Kfd):
    err = np.max(np.abs(K - Kfd)) / np.max(np.abs(Kfd))
    assert err < TOL, err


@pytest.mark.parametrize("order,condense", [(1, False), (2, False), (2, True), (3, False), (3, True)])
@pytest.mark.parametrize("follower", [False, True])
@pytest.mark.parametrize("curved", [False, True])
def test_static_tangent(order, condense, follower, curved):
    """Both assemblies of orders 2 and 3: the whole tangent in the band, and the interior nodes'
    couplings kept per element for condensation (tangent_matrix puts them back)."""
    system = System(_model(order, follower, curved).discretize(), condense=condense)
    st = _deformed(system)

    def evaluate(s, want_K=False):
        system.begin(want_K)
        system.internal(s, want_K)
        system.external(s, 0.0, 1.0, want_K)
        return residual_nodes(system)

    evaluate(st, True)
    K = dense_tangent(system)
    _check(K, fd_tangent(system, st, evaluate))
    if follower:  # the follower-load stiffness is really there, and non-symmetric
        assert np.max(np.abs(K - K.T)) > 1e-3 * np.max(np.abs(K))


@pytest.mark.parametrize("order,condense", [(1, False), (2, False), (2, True)])
def test_dynamic_tangent_at_nonzero_velocities(order, condense):
    model = _model(order, True)
    model.damping = [gb.Damping(mu=0.3, kind="linear"), gb.Damping(mu=0.2, kind="angular")]
    system = System(model.discretize(), condense=condense)
    s0 = _deformed(system)
    n = system.n_nodes
    s0.v[:] = rng.normal(size=(n, 3))
    s0.a[:] = rng.normal(size=(n, 3))
    s0.W[:] = rng.normal(size=(n, 3)) * 2.0
    s0.A[:] = rng.normal(size=(n, 3))
    integ = gb.Newmark()
    h = 0.05
    st = s0.copy()
    st.t = s0.t + h
    system.update(st, rng.normal(size=(n, 6)) * 0.1)  # an iterate inside the step
    ca, cv = 1 / (integ.beta * h * h), integ.gamma / (integ.beta * h)

    def evaluate(s, want_K=False):
        D, _ = integ._kinematics(s, s0, h)
        system.begin(want_K)
        system.internal(s, want_K)
        system.inertia(s, D, ca, cv, want_K)
        system.external(s, st.t, 1.0, want_K)
        return residual_nodes(system)

    evaluate(st, True)
    K = dense_tangent(system)
    # the inertia part is O(1/h^2) larger than the stiffness: compare it block by block too
    Kfd = fd_tangent(system, st, evaluate)
    _check(K, Kfd)
    rot = (np.arange(6 * n) % 6) >= 3
    _check(K[np.ix_(rot, rot)], Kfd[np.ix_(rot, rot)])


def test_newton_converges_quadratically_on_large_deflection():
    """Elastica alpha = 3 in one load step: once in the basin, each Newton correction is of the order
    of the square of the previous one (the correction measures the error of the iterate)."""
    sec = gb.Section(EA=1e3, GA1=1e3, GA2=1e3, EI1=1.0, EI2=1.0, GJ=1.0)
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=16, order=2, section=sec)],
                     supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -3.0, 0))])
    res = gb.solve_static(model, newton=gb.NewtonSettings(rtol=1e-15, xtol=1e-15, max_iter=30), n_steps=1)
    dx = np.array(res.info["newton_increments"][0])
    tail = dx[dx > 1e-13]  # above round-off (increments relative to L)
    # asymptotic (last pair above round-off): log(dx_{k+1}) / log(dx_k) -> 2 with a moderate
    # constant dx_{k+1} <= C dx_k^2; a wrong tangent converges linearly (order ~ 1)
    order = np.log(tail[-1]) / np.log(tail[-2])
    assert order > 1.8, (dx, order)
    assert tail[-1] <= 10 * tail[-2] ** 2, dx
    assert tail.size >= 4 and dx[-1] < 1e-14  # converged to round-off
