"""Modal analysis (gebeam.modal) against exact frequency equations and gebeam's own transient runs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import expm
from scipy.optimize import brentq

import gebeam as gb
from gebeam.integrators import Newmark
from gebeam.modal import modes
from gebeam.system import System


def slender(EI=1.0, rhoA=1.0):
    """An Euler-Bernoulli beam in practice: shear and axial stiffness 1e6 EI / L^2 (their
    corrections to the bending frequencies are of relative size EI / (GA L^2) = 1e-6), rotary
    inertia 1e-8 rhoA L^2 (its correction 1e-8 (beta L)^2)."""
    return gb.Section(EA=1e6 * EI, GA1=1e6 * EI, GA2=1e6 * EI, EI1=EI, EI2=EI, GJ=EI, rhoA=rhoA,
                      rhoI=(1e-8, 1e-8, 2e-8))


def beam(sec, n=20, supports=(), loads=(), L=1.0, **kw):
    return gb.Model(beams=[gb.Line("b", (0, 0, 0), (L, 0, 0), n_elements=n, order=2, section=sec)],
                    supports=list(supports), loads=list(loads), **kw)


def roots(f, guesses, rel=0.05):
    return np.array([brentq(f, g * (1 - rel), g * (1 + rel), xtol=1e-14, rtol=1e-14) for g in guesses])


# Euler-Bernoulli frequency equations: cos(bL) cosh(bL) = -1 (clamped-free), +1 (free-free)
CANTILEVER_BL = roots(lambda b: np.cos(b) * np.cosh(b) + 1.0, [1.875, 4.694, 7.855, 10.996])
FREE_FREE_BL = roots(lambda b: np.cos(b) * np.cosh(b) - 1.0, [4.730, 7.853, 10.996, 14.137])


def bending_pairs(m, k):
    """The first k distinct bending frequencies of a beam whose two bending planes are alike
    (every frequency twice, in the y and z planes)."""
    w = m.omega[~m.rigid]
    assert np.allclose(w[0:2 * k:2], w[1:2 * k:2], rtol=1e-9)  # the two planes agree
    return w[0:2 * k:2]


def test_euler_bernoulli_cantilever_exact():
    m = gb.solve_modal(beam(slender(), supports=[gb.Clamped("b.start")]), n_modes=8)
    exact = CANTILEVER_BL**2  # omega sqrt(rhoA L^4 / EI)
    # 20 quadratic elements: the discretisation error of the fourth mode is 1.2e-4 (it falls as
    # h^4, halving the mesh: 7.5e-6); 3e-4 bounds it.  The first two modes are within 2e-5: the
    # model's shear lowers mode n by about (beta_n L)^2 EI / (2 GA L^2), 1.1e-5 for mode 2
    assert np.allclose(bending_pairs(m, 4), exact, rtol=3e-4)
    assert np.allclose(bending_pairs(m, 2), exact[:2], rtol=2e-5)
    assert not m.rigid.any() and m.info["about"] == "reference"
    # mass-normalised shapes: phi^T M phi = 1 and M-orthogonal
    system = System(beam(slender(), supports=[gb.Clamped("b.start")]).discretize())
    M = system.mass(system.initial_state()).tocsr()
    P = m.shapes.reshape(m.n_modes, -1).T
    assert np.allclose(P.T @ (M @ P), np.eye(m.n_modes), atol=1e-9)


def test_free_free_six_rigid_body_modes_and_exact_frequencies():
    m = gb.solve_modal(beam(slender()), n_modes=10)
    assert m.rigid.sum() == 6 and np.all(m.rigid[:6]) and np.all(m.omega[:6] == 0.0)
    assert np.allclose(bending_pairs(m, 2), FREE_FREE_BL[:2] ** 2, rtol=1e-4)
    # the rigid-body modes carry the whole mass and the whole rotational inertia (exact: the six
    # rigid fields are in their span, and they are M-orthonormal); the elastic ones none of it
    assert np.allclose(m.effective_mass[:6].sum(axis=0), m.total_mass, rtol=1e-9)
    assert np.allclose(m.effective_mass[6:], 0.0, atol=1e-9 * m.total_mass.max())
    assert np.isclose(m.total_mass[0], 1.0, rtol=1e-12)  # rhoA L
    assert np.isclose(m.total_mass[4], 1.0 / 12 + 1e-8, rtol=1e-9)  # rhoA L^3 / 12 + rotary (about y)


def test_effective_mass_of_the_cantilever_exact():
    # Euler-Bernoulli mode 1: m_eff / m = (int phi)^2 / (L int phi^2), phi the exact shape
    b = CANTILEVER_BL[0]
    sig = (np.cosh(b) + np.cos(b)) / (np.sinh(b) + np.sin(b))

    def phi(x):
        return np.cosh(b * x) - np.cos(b * x) - sig * (np.sinh(b * x) - np.sin(b * x))

    exact = quad(phi, 0, 1)[0] ** 2 / quad(lambda x: phi(x) ** 2, 0, 1)[0]  # 0.6131
    m = gb.solve_modal(beam(slender(), supports=[gb.Clamped("b.start")]), n_modes=4)
    # the pair of mode 1 (y and z planes, any basis of them): their y and z fractions sum to it;
    # the clamped node's mass (its DOFs are fixed) is not in total_mass: 1 - 1/60 of rhoA L here
    frac = m.effective_mass[:2, 1].sum() / m.total_mass[1]
    total = m.effective_mass[:2, 1].sum() / 1.0  # against rhoA L, the continuum's mass
    assert abs(total - exact) < 2e-4 * exact  # the discretisation error of the shape, h^4
    assert frac > total


def test_timoshenko_cantilever_and_free_free_exact():
    """A stocky beam, EI / (GA L^2) = 0.01 and rotary inertia I / (A L^2) = 0.0025: the exact
    frequency equation by the transfer matrix of the Timoshenko equations, y' = A(omega) y for
    y = (w, psi, M, V): w' = psi + V / GA, psi' = M / EI, M' = -V - rhoI omega^2 psi, V' = -rhoA
    omega^2 w; y(L) = expm(A L) y(0)."""
    EI, GA, rhoA, rhoI, L = 1.0, 100.0, 1.0, 0.0025, 1.0  # torsion (GJ 1e3) and extension far above
    sec = gb.Section(EA=1e6, GA1=GA, GA2=GA, EI1=EI, EI2=EI, GJ=1e3, rhoA=rhoA, rhoI=(rhoI, rhoI, 2 * rhoI))

    def T(w):
        A = np.array([[0, 1, 0, 1 / GA], [0, 0, 1 / EI, 0], [0, -rhoI * w**2, 0, -1], [-rhoA * w**2, 0, 0, 0]])
        return expm(A * L)

    def cantilever(w):  # w(0) = psi(0) = 0, M(L) = V(L) = 0
        return np.linalg.det(T(w)[2:, 2:])

    def free_free(w):  # M(0) = V(0) = 0, M(L) = V(L) = 0
        return np.linalg.det(T(w)[2:, :2])

    for supports, det, rigid in (([gb.Clamped("b.start")], cantilever, 0), ([], free_free, 6)):
        m = gb.solve_modal(beam(sec, n=40, supports=supports), n_modes=rigid + 6)
        assert m.rigid.sum() == rigid
        fe = bending_pairs(m, 3)
        exact = roots(det, fe, rel=0.02)
        # 40 quadratic elements: the nodal (lumped) rotary inertia and the elements' h^4 error
        # leave 1e-4 on the third mode (2e-5 with 80 elements)
        assert np.allclose(fe, exact, rtol=2e-4)
        # and shear matters here: Euler-Bernoulli would be 2.8% to 38% higher
        eb = (CANTILEVER_BL if rigid == 0 else FREE_FREE_BL)[:3] ** 2
        assert np.all(eb > 1.02 * exact)


def test_tension_stiffened_string_about_the_static_state():
    """A pinned-pinned beam under tension T: omega_n^2 = (n pi / L)^2 T / rhoA + (n pi / L)^4 EI /
    rhoA, exact for the linearised beam-string; here EI / (T L^2) = 1e-3, nearly a string."""
    EI, T, L = 1e-3, 1.0, 1.0
    sec = gb.Section(EA=1e7, GA1=1e7, GA2=1e7, EI1=EI, EI2=EI, GJ=EI, rhoA=1.0, rhoI=(1e-10, 1e-10, 2e-10))
    model = beam(sec, n=24, L=L,
                 supports=[gb.Support("b.start", ("ux", "uy", "uz", "rx")), gb.Support("b.end", ("uy", "uz"))],
                 loads=[gb.PointLoad("b.end", force=(T, 0, 0))])
    m = gb.solve_modal(model, n_modes=6, about="static")
    k = np.arange(1, 4) * np.pi / L
    exact = np.sqrt(k**2 * T + k**4 * EI)
    # the static stretch T / EA = 1e-7 changes length and mass per length by that; the mesh's
    # error on the third mode (16 elements a wavelength) is 1.9e-5 (it falls as h^4)
    assert np.allclose(bending_pairs(m, 3), exact, rtol=3e-5)
    # without the preload (the reference) the string has only its bending stiffness (mesh error
    # 1.3e-5 here: bending is the part the elements approximate worst)
    m0 = gb.solve_modal(model, n_modes=2)
    assert np.allclose(m0.omega[:2], np.pi**2 * np.sqrt(EI), rtol=3e-5)


def test_target_frequency_and_bad_input():
    model = beam(slender(), n=12, supports=[gb.Clamped("b.start")])
    low = gb.solve_modal(model, n_modes=6)
    near = gb.solve_modal(model, n_modes=2, target=low.frequency_hz[4] * 1.01)
    assert np.allclose(near.omega, low.omega[4], rtol=1e-9)
    with pytest.raises(ValueError, match="number of modes"):
        gb.solve_modal(model, n_modes=0)
    with pytest.raises(ValueError, match="target frequency"):
        gb.solve_modal(model, n_modes=2, target=-1.0)
    with pytest.raises(ValueError, match="about"):
        gb.solve_modal(model, about="rotating")


def test_proportional_damping_ratios_exact():
    """C = alpha M + beta K keeps the undamped shapes: zeta = alpha / (2 omega) + beta omega / 2,
    omega_d = omega sqrt(1 - zeta^2), exactly (to the eigensolver's round-off)."""
    model = beam(slender(), n=10, supports=[gb.Clamped("b.start")])
    und = gb.solve_modal(model, n_modes=6)
    alpha, beta = 0.3, 2e-3
    dam = gb.solve_modal(model, n_modes=6, rayleigh=(alpha, beta))
    zeta = alpha / (2 * und.omega) + beta * und.omega / 2
    # the first-order form doubles the problem's condition: its eigenvalues agree to 1e-8
    assert dam.info["damped"] and np.allclose(dam.omega, und.omega, rtol=1e-7)
    assert np.allclose(dam.damping_ratio, zeta, rtol=1e-7)
    assert np.allclose(dam.omega_damped, und.omega * np.sqrt(1 - zeta**2), rtol=1e-7)
    # the model's velocity damping (seed eq. 25), linear and angular with the same mu: C = mu M
    mu = 0.5
    model_d = beam(slender(), n=10, supports=[gb.Clamped("b.start")],
                   damping=[gb.Damping(mu=mu, kind="linear"), gb.Damping(mu=mu, kind="angular")])
    md = gb.solve_modal(model_d, n_modes=6)
    assert np.allclose(md.damping_ratio, mu / (2 * und.omega), rtol=1e-7)
    # complex shapes, mass-normalised, equal to the real ones up to a phase (MAC = 1)
    assert np.allclose(gb.modal.mac(und.shapes[4].reshape(-1, 1), md.shapes[4].reshape(-1, 1)), 1.0) or \
        np.allclose(gb.modal.mac(und.shapes[5].reshape(-1, 1), md.shapes[4].reshape(-1, 1))
                    + gb.modal.mac(und.shapes[4].reshape(-1, 1), md.shapes[4].reshape(-1, 1)), 1.0)


def test_preloaded_modes_equal_the_transient_runs_frequency():
    """A cantilever bent by a tip load to 20% of its length: the first frequency about that state
    equals the one of gebeam's own transient run started from it with a small push along mode 1
    (FFT of the tip's motion).  Newmark's trapezoidal rule shifts a linear oscillator's frequency
    to (2 / h) arctan(omega h / 2) exactly; the prediction includes that shift."""
    sec = gb.Section(EA=1e5, GA1=1e5, GA2=1e5, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=(1e-4, 1e-4, 2e-4))
    model = beam(sec, n=6, supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, -0.7, 0))])
    static = gb.solve_static(model, gb.Static(n_steps=2))
    assert abs(static.history("b.end", "uy")[-1]) > 0.18
    system = System(model.discretize())
    state = static.final_state.copy()
    m = modes(system, state, 2, t=0.0, factor=1.0, about="static")
    k = int(np.argmax(np.abs(m.shapes[:2, -1, 1])))  # the in-plane (y) mode of the pair
    w = m.omega[k]
    assert 1.1 * CANTILEVER_BL[0] ** 2 > w > CANTILEVER_BL[0] ** 2  # stiffened by the bending (3.8%)
    # the small push: 1e-4 L at the tip along the mode (its amplitude's nonlinear shift ~ 1e-8)
    start = state.copy()
    phi = m.shape(k)
    system.update(start, 1e-4 * phi)
    period = 2 * np.pi / w
    h = period / 80
    n_periods = 24
    run = gb.solve_dynamic(model, n_periods * period, h, Newmark(), initial_state=start, sections=False)
    y = run.history("b.end", "uy")
    y = (y - y.mean()) * np.hanning(y.size)
    nfft = 64 * y.size
    spec = np.abs(np.fft.rfft(y, nfft))
    j = int(np.argmax(spec))
    a, b, c = np.log(spec[j - 1:j + 2])  # Gaussian (log-parabolic) interpolation of the peak
    peak = (j + 0.5 * (a - c) / (a - 2 * b + c)) * 2 * np.pi / (nfft * h)
    predicted = 2 / h * np.arctan(w * h / 2)
    # a Hann-windowed tone of 24 periods, zero-padded 64 times: its interpolated peak lies within
    # 1e-4 of the tone; the other modes are not excited (the push is mode 1 itself)
    assert abs(peak - predicted) < 2e-4 * w


def test_modes_about_a_dynamic_state_of_uniform_translation():
    """A free beam gliding at constant velocity: about its state at t = 0.5 the modes are those of
    the beam at rest (Galilean invariance), its rigid-body modes included."""
    sec = slender()
    model = beam(sec, n=8, initial=[gb.InitialVelocity("all", v=(0.3, -0.2, 0.1))])
    m = gb.solve_modal(model, n_modes=8, about="dynamic", time=0.5,
                       dynamic=gb.Analysis(kind="dynamic", t_end=0.5, dt=0.05))
    ref = gb.solve_modal(beam(sec, n=8), n_modes=8)
    assert m.info["about"] == "dynamic" and m.info["time"] == pytest.approx(0.5)
    assert np.allclose(m.x - ref.x, np.array([0.3, -0.2, 0.1]) * 0.5, atol=1e-12)
    assert m.rigid.sum() == 6
    assert np.allclose(m.omega[6:], ref.omega[6:], rtol=1e-8)


def test_mode_animation_is_a_result():
    m = gb.solve_modal(beam(slender(), n=6, supports=[gb.Clamped("b.start")]), n_modes=2)
    res = m.animation(0, amplitude=0.05, n_frames=8)
    tip = res.history("b.end", "uy") ** 2 + res.history("b.end", "uz") ** 2
    assert res.t[0] == 0.0 and res.t[-1] == 1.0 and np.isclose(np.sqrt(tip.max()), 0.05, rtol=1e-9)


def _column(follower, n=12):
    sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=(1e-8, 1e-8, 2e-8))
    return beam(sec, n=n, supports=[gb.Clamped("b.start"), gb.Support("b", ("uz", "rx", "ry"))],
                loads=[gb.PointLoad("b.end", force=(-1.0, 0, 0), follower=follower)])


def test_becks_column_flutters_at_its_critical_load():
    """A cantilever under a tangential (follower) compressive tip force P: the first two
    frequencies coalesce at P = 20.051 EI / L^2 and the pair leaves the imaginary axis (Beck
    1952; the value of the continuum, e.g. Bolotin 1963)."""
    sw = gb.load_sweep(_column(True), np.arange(0.0, 26.0, 5.0), n_modes=3, rtol=1e-6)
    ins = sw.instability
    assert ins["kind"] == "flutter" and ins["parameter_stable"] < ins["parameter"]
    # 12 quadratic elements: the coalescence is a square-root branch point, sensitive to the
    # discretisation (16 elements: 20.049): 1e-3
    assert abs(ins["parameter"] - 20.051) < 1e-3 * 20.051
    # below it the modes are undamped (real omega^2), the first frequency rising, the second falling
    s = sw.eigenvalues[sw.parameter < 20.0]
    assert np.allclose(s.real, 0.0, atol=1e-9 * np.abs(s).max())
    assert np.all(np.diff(sw.omega[sw.parameter < 20.0, 0]) > 0)
    grown = sw.points[-1]  # at 25: one growing, one decaying mode of the same frequency
    assert grown.damping_ratio.min() < -0.01 and not grown.stable.all()


def test_dead_compression_diverges_at_eulers_load():
    """The same column under a dead compressive force: divergence (omega^2 -> 0, then < 0) at
    pi^2 EI / (4 L^2) = 2.4674; the static state stays straight, so the load steps pass it."""
    sw = gb.load_sweep(_column(False), [0.0, 1.0, 2.0, 3.0], n_modes=2, rtol=1e-7)
    ins = sw.instability
    assert ins["kind"] == "divergence" and ins["omega"] == 0.0
    # the mesh's error on the buckling load is that of the first mode, 1e-6
    assert abs(ins["parameter"] - np.pi**2 / 4) < 1e-5 * np.pi**2 / 4


def test_free_circular_ring_against_the_classical_frequencies():
    """A free thin circular ring (one closed Arc, its ends merged): in-plane flexural modes
    omega_n = n (n^2 - 1) / sqrt(n^2 + 1) sqrt(EI / (rhoA R^4)) (Hoppe 1871) and out-of-plane
    bending-torsion modes omega_n = n (n^2 - 1) / sqrt(n^2 + EI / GJ) sqrt(EI / (rhoA R^4))
    (Michell 1890; Love, Treatise on the Mathematical Theory of Elasticity, 4th ed. 1927,
    sec. 294), n = 2, 3, each a pair (the ring's symmetry), after the six rigid-body modes."""
    EI, GJ = 1.0, 1.0 / 1.3
    sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=EI, EI2=EI, GJ=GJ, rhoA=1.0, rhoI=(1e-8, 1e-8, 2e-8))
    ring = gb.Model(beams=[gb.Arc("r", start=(1, 0, 0), center=(0, 0, 0), angle=2 * np.pi, n_elements=48,
                                  order=2, section=sec)])
    m = gb.solve_modal(ring, n_modes=14)
    assert m.rigid.sum() == 6
    w = m.omega[6:]
    shapes = m.shapes[6:]
    out_of_plane = np.abs(shapes[:, :, 2]).max(axis=1) > np.abs(shapes[:, :, :2]).max(axis=(1, 2))
    n = np.array([2, 3])
    in_plane_exact = n * (n**2 - 1) / np.sqrt(n**2 + 1)
    out_exact = n * (n**2 - 1) / np.sqrt(n**2 + EI / GJ)
    # the formulas are those of the inextensible ring (EI / (EA R^2) = 1e-6 here); 48 quadratic
    # elements leave 4e-5 on n = 3 (h^4)
    assert np.allclose(w[~out_of_plane].reshape(2, 2), in_plane_exact[:, None], rtol=1e-4)
    assert np.allclose(w[out_of_plane].reshape(2, 2), out_exact[:, None], rtol=1e-4)


def test_nafems_fv1_pin_ended_double_cross():
    """NAFEMS FV1 (Abbassian, Dawswell & Knowles 1987, "Selected benchmarks for natural frequency
    analysis", test 1): a frame of eight 5 m arms at 45 degrees meeting at one node, their ends
    pinned, in-plane vibration; square section 0.125 m, E = 200 GPa, rho = 8000 kg/m^3, Euler-
    Bernoulli.  Reference: 11.336 Hz (mode 1: each arm pinned-pinned), 17.709 Hz (modes 4-8: each
    arm clamped-pinned at the unmoving centre), 45.345 Hz (mode 9); modes 2-3 (the centre
    translating) a little below 17.709."""
    E, rho, a = 200e9, 8000.0, 0.125
    A, I = a * a, a**4 / 12
    GA = 1e3 * E / 2.6 * A * 5 / 6  # shear made stiff: Euler-Bernoulli (EI / (GA L^2) = 2e-7)
    sec = gb.Section(EA=E * A, GA1=GA, GA2=GA, EI1=E * I, EI2=E * I, GJ=E * I, rhoA=rho * A, rhoI=(1e-6, 1e-6, 2e-6))
    arms = [gb.Line(f"arm{k}", (0, 0, 0), (5 * np.cos(k * np.pi / 4), 5 * np.sin(k * np.pi / 4), 0), n_elements=8,
                    order=2, section=sec) for k in range(8)]
    supports = ([gb.Support(f"arm{k}.end", ("ux", "uy")) for k in range(8)]
                + [gb.Support(f"arm{k}", ("uz", "rx", "ry")) for k in range(8)])  # in plane
    m = gb.solve_modal(gb.Model(beams=arms, supports=supports), n_modes=9)
    assert m.X.shape[0] == 8 * 16 + 1  # the arms share one centre node
    f = m.frequency_hz
    # 8 quadratic elements per arm: 1e-4 on mode 1 and modes 4-8, 8e-4 on mode 9 (16 elements: 5e-5)
    assert abs(f[0] - 11.336) < 2e-4 * 11.336
    assert np.allclose(f[3:8], 17.709, rtol=2e-4)
    assert abs(f[8] - 45.345) < 1e-3 * 45.345
    assert np.isclose(f[1], f[2], rtol=1e-9) and 0.995 * 17.709 < f[1] < f[3]


def test_damped_modes_nearest_a_target_frequency():
    """With damping the target is a complex shift i omega_t: the modes found there are those of
    the lowest-modes solve (damped frequencies and ratios)."""
    model = beam(slender(), n=10, supports=[gb.Clamped("b.start")])
    low = gb.solve_modal(model, n_modes=8, rayleigh=(0.3, 1e-3))
    near = gb.solve_modal(model, n_modes=2, rayleigh=(0.3, 1e-3), target=low.frequency_hz[6] * 0.98)
    assert near.info["damped"] and near.info["shift"][1] > 0
    assert np.allclose(near.eigenvalues, low.eigenvalues[6:8], rtol=1e-7)
