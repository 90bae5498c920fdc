"""Loads, supports, sections, damping, initial conditions and failure reporting, each checked
against a closed-form answer."""

import numpy as np
import pytest

import gebeam as gb

SEC = gb.Section(EA=1e5, GA1=1e3, GA2=1e3, EI1=2.0, EI2=2.0, GJ=1.5, rhoA=0.5, rhoI=(1e-3, 1e-3, 2e-3))


def cantilever(loads, sec=SEC, ne=8, order=2, **kw):
    return gb.Model(beams=[gb.Line("beam", (0, 0, 0), (1, 0, 0), n_elements=ne, order=order, section=sec, **kw)],
                    supports=[gb.Clamped("beam.start")], loads=loads)


def test_uniform_distributed_load_and_gravity():
    """Uniform q: tip deflection q L^4/(8 EI) + q L^2/(2 GA) (Timoshenko); q small (q L^3/EI = 1e-6)
    so the nonlinear correction is ~1e-12; quadratic elements integrate it to 1e-8."""
    q = 2e-6
    exact = q / (8 * 2.0) + q / (2 * 1e3)
    res = gb.solve_static(cantilever([gb.DistributedLoad("beam", force=(0, -q, 0))]))
    assert -res.history("end", "uy")[-1] == pytest.approx(exact, rel=1e-7)
    g = q / SEC.rhoA  # gravity giving the same load per length
    res = gb.solve_static(cantilever([gb.Gravity(g=(0, -g, 0))]))
    assert -res.history("end", "uy")[-1] == pytest.approx(exact, rel=1e-7)


def test_distributed_moment():
    """A uniform distributed moment m about z: bending moment M(s) = m (L - s), no shear force, tip
    deflection w(L) = m L^3 / (3 EI)."""
    m = 1e-6
    res = gb.solve_static(cantilever([gb.DistributedLoad("beam", moment=(0, 0, m))]))
    assert res.history("end", "uy")[-1] == pytest.approx(m / (3 * 2.0), rel=1e-6)


def elastica_distributed(q, follower, EI=1.0, L=1.0):
    """Tip (x, y, theta) of the planar inextensible elastica clamped at s = 0 under a uniform load q
    per length, dead (0, -q) or following the section, R(theta) (0, -q) = q (sin theta, -cos theta):
    x' = cos theta, y' = sin theta, theta' = m / EI, n' = -f, m' = -(x' x n)_z, with
    x = y = theta = 0 at s = 0 and n = m = 0 at s = L (scipy's solve_bvp, tolerance 1e-10)."""
    from scipy.integrate import solve_bvp

    def rhs(s, y):
        _, _, th, nx, ny, m = y
        fx, fy = (q * np.sin(th), -q * np.cos(th)) if follower else (0.0 * th, -q + 0.0 * th)
        return np.vstack([np.cos(th), np.sin(th), m / EI, -fx, -fy, -(np.cos(th) * ny - np.sin(th) * nx)])

    s = np.linspace(0.0, L, 101)
    guess = np.zeros((6, s.size))
    guess[0] = s
    sol = solve_bvp(rhs, lambda a, b: np.array([a[0], a[1], a[2], b[3], b[4], b[5]]), s, guess, tol=1e-10,
                    max_nodes=100000)
    assert sol.success, sol.message
    return sol.sol(L)[:3]


def test_follower_distributed_force_large_deflection():
    """A cantilever under a uniform distributed force q L^3 / EI = 5, dead and follower: the
    follower load turns with the sections and bends the beam further (tip rotation 0.818 against
    0.697 rad), each against the exact elastica of its load (a boundary-value problem solved to
    1e-10).  Quadratic elements converge as h^4 at this smooth solution: on 4, 8, 16 elements
    the fitted rate must be 4 +- 0.3, and from the 4-element error (1.2e-4 for the follower load)
    that rate gives < 1e-6 at 16 elements, which must hold.  The section is stiff in extension and
    shear (EA = GA = 1e9 EI / L^2): the elastica's inextensibility holds to q L^2 / EA ~ 5e-9."""
    EI, L, q = 1.0, 1.0, 5.0
    sec = gb.Section(EA=1e9, GA1=1e9, GA2=1e9, EI1=EI, EI2=EI, GJ=EI)
    tips = {}
    for follower in (False, True):
        ref = elastica_distributed(q, follower, EI, L)
        ns = (4, 8, 16)
        errs = []
        for ne in ns:
            model = gb.Model(beams=[gb.Line("beam", (0, 0, 0), (L, 0, 0), n_elements=ne, order=2, section=sec)],
                             supports=[gb.Clamped("beam.start")],
                             loads=[gb.DistributedLoad("beam", force=(0, -q, 0), follower=follower)])
            res = gb.solve_static(model, n_steps=4)
            got = [res.history("end", "x")[-1] / L, res.history("end", "y")[-1] / L, res.history("end", "rz")[-1]]
            errs.append(np.max(np.abs(np.array(got) - ref)))
        rate = -np.polyfit(np.log(ns), np.log(errs), 1)[0]
        assert abs(rate - 4.0) <= 0.3 and errs[-1] <= 1e-6, (follower, errs, rate)
        tips[follower] = ref
    # the two loads give clearly different answers: 1e5 times the error bound
    assert np.max(np.abs(tips[True] - tips[False])) > 0.1


def test_section_ranges_stepped_cantilever():
    """Elements 0-3 (the inner half) twice as stiff: tip deflection by the unit-load method."""
    stiff = gb.Section(EA=1e5, GA1=1e7, GA2=1e7, EI1=4.0, EI2=4.0, GJ=3.0)
    soft = gb.Section(EA=1e5, GA1=1e7, GA2=1e7, EI1=2.0, EI2=2.0, GJ=1.5)
    beam = gb.Line("beam", (0, 0, 0), (1, 0, 0), n_elements=8, order=2, section=soft,
                   section_ranges=[(0, 3, stiff)])
    P = 1e-6
    model = gb.Model(beams=[beam], supports=[gb.Clamped("beam.start")],
                     loads=[gb.PointLoad("end", force=(0, -P, 0))])
    res = gb.solve_static(model)
    # M(s) = P (L - s); w = int M (L - s)/EI ds = P [ (L^3 - (L-a)^3)/(3*4) + (L-a)^3/(3*2) ], a = 0.5
    exact = P * ((1 - 0.5**3) / 12 + 0.5**3 / 6)
    assert -res.history("end", "uy")[-1] == pytest.approx(exact, rel=1e-5)


def test_prescribed_displacement_gives_axial_force():
    """Pull the tip by u along the axis: N = EA u / L everywhere (exact for any mesh)."""
    u = 1e-4
    model = gb.Model(beams=[gb.Line("beam", (0, 0, 0), (1, 0, 0), n_elements=4, order=1, section=SEC)],
                     supports=[gb.Clamped("beam.start"), gb.Support("beam.end", ("uy", "uz", "rx", "ry", "rz"))],
                     prescribed=[gb.PrescribedDisplacement("beam.end", "ux", gb.Constant(u))])
    res = gb.solve_static(model)
    assert np.allclose(res.stress[-1][:, :, 2], 1e5 * u, rtol=1e-9)
    assert res.history("end", "ux")[-1] == pytest.approx(u, rel=1e-12)


def test_prescribed_rotation_turns_a_hub_and_its_beam():
    """A hub turned through 3 full revolutions by psi(t) (smooth ramp): a stiff beam follows it
    rigidly; its tip angle equals psi to the flexibility of the beam (< 1e-3 rad here)."""
    stiff = gb.Section(EA=1e7, GA1=1e7, GA2=1e7, EI1=1e5, EI2=1e5, GJ=1e5, rhoA=1.0, rhoI=(1e-2, 1e-2, 2e-2))
    T = 4.0
    ts = np.linspace(0.0, T, 401)
    psi = 3 * 2 * np.pi * (ts / T - np.sin(2 * np.pi * ts / T) / (2 * np.pi))
    model = gb.Model(beams=[gb.Line("beam", (0, 0, 0), (1, 0, 0), n_elements=4, order=2, section=stiff)],
                     supports=[gb.Support("beam.start", ("ux", "uy", "uz"))],
                     prescribed=[gb.PrescribedRotation("beam.start", (0, 0, 1), gb.Table(ts, psi))])
    res = gb.solve_dynamic(model, t_end=T, dt=T / 400, output_every=10, sections=False)
    hub = res.history("beam.start", "angle_z")
    tip = res.history("beam.end", "angle_z")
    assert hub[-1] == pytest.approx(6 * np.pi, abs=1e-9)  # prescribed exactly, past 2 pi
    assert np.max(np.abs(tip - np.interp(res.t, ts, psi))) < 1e-3


def test_velocity_damping_decays_free_vibration():
    """Mass-proportional damping -mu M v decays the energy of every mode at the same rate mu
    (modal damping ratio mu / (2 omega_k)), active only in its time window; the energy balance
    E(t) + damping work = E(0) holds throughout."""
    sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=1e-8)
    beams = [gb.Line("beam", (0, 0, 0), (1, 0, 0), n_elements=8, order=2, section=sec)]
    supports = [gb.Clamped("beam.start")]
    static = gb.solve_static(gb.Model(beams=beams, supports=supports,
                                      loads=[gb.PointLoad("end", force=(0, -1e-6, 0))]))
    mu = 0.2
    model = gb.Model(beams=beams, supports=supports, damping=[gb.Damping(mu=mu, windows=[(10.0, 30.0)])])
    res = gb.solve_dynamic(model, t_end=30.0, dt=0.01, initial_state=static, sections=False)
    E = res.kinetic_energy + res.strain_energy
    t = res.t
    before = t < 10.0 - 1e-9  # the window [10, 30] acts already in the step that ends at t = 10
    # linear regime (1e-6 deflection): the trapezoidal rule conserves energy, no damping yet
    assert np.max(np.abs(E[before] / E[0] - 1)) < 1e-6
    assert np.max(np.abs(res.damping_work[before])) < 1e-12 * E[0]
    # balance: energy lost = damping work (trapezoidal sums, exact for the linear system)
    assert np.max(np.abs(E + res.damping_work - E[0])) < 1e-6 * E[0]
    # decay: E(30)/E(10) ~ exp(-mu 20), within the ripple of the instantaneous rate ~ 2 zeta1
    # (zeta1 = mu / (2 omega1) = 0.03)
    assert E[-1] / E[res.at(10.0)] == pytest.approx(np.exp(-mu * 20), rel=0.1)


def test_static_state_as_initial_condition_stays_at_rest():
    """Starting a dynamic run from a static solution with the load held: nothing moves (1e-9)."""
    loads = [gb.PointLoad("end", force=(0, -0.5, 0))]
    static = gb.solve_static(cantilever(loads), n_steps=3)
    res = gb.solve_dynamic(cantilever(loads), t_end=0.5, dt=0.05, initial_state=static)
    assert np.max(np.abs(res.x[-1] - static.x[-1])) < 1e-9
    assert res.t[0] == 0.0


def test_node_sets_by_index_and_nearest_point():
    model = cantilever([])
    model.node_sets = [gb.NodeSet("mid", near=[(0.5, 0.01, 0)]), gb.NodeSet("two", nodes=[1, 2])]
    d = model.discretize()
    assert np.allclose(d.X[d.nodes("mid")], [[0.5, 0, 0]])
    assert list(d.nodes("two")) == [1, 2]
    with pytest.raises(KeyError, match="unknown node set 'nope'"):
        d.nodes("nope")


def test_newton_failure_is_loud():
    """A load far beyond what one step can carry with a 2-iteration budget: ConvergenceError names
    the step, the time, the iterations and the residual, and holds the converged steps."""
    model = cantilever([gb.PointLoad("end", force=(0, -50.0, 0), amplitude=gb.Ramp(t1=0.2))])
    with pytest.raises(gb.ConvergenceError) as err:
        gb.solve_dynamic(model, t_end=1.0, dt=0.1, newton=gb.NewtonSettings(max_iter=2), max_cuts=0)
    msg = str(err.value)
    assert "t = " in msg and "residual" in msg and "iterations" in msg
    assert err.value.result is not None and np.all(np.isfinite(err.value.result.x))


@pytest.mark.parametrize("bad", [dict(EA=0.0), dict(EA=-1.0), dict(EI1=np.nan)])
def test_bad_sections_are_refused(bad):
    kw = dict(EA=1.0, GA1=1.0, GA2=1.0, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=1.0)
    kw.update(bad)
    with pytest.raises(ValueError, match="section"):
        gb.Section(**kw)
