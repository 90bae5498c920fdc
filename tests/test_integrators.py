"""Time integrators: Lie-group generalised-alpha and the energy-momentum scheme next to Newmark.

Consistent tangents against finite differences, measured convergence orders, exact conservation
(energy-momentum), numerical damping of the high frequencies (generalised-alpha), energy balance
with damping and follower loads, and stability where the trapezoidal rule fails.  The problems are
in ``benchmarks/integrator_problems.py``; the long runs of docs/integrators.md are
``python benchmarks/integrators.py``.
"""

import os
import sys

import numpy as np
import pytest
from helpers import dense_tangent, fd_tangent, residual_nodes

import gebeam as gb
import gebeam.integrators as integrators
from gebeam.integrators import INTEGRATORS, EnergyMomentum, GeneralizedAlpha, Newmark
from gebeam.newton import NewtonResult
from gebeam.system import System

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
import integrator_problems as P  # noqa: E402

RTOL = gb.NewtonSettings().rtol  # Newton's relative residual tolerance (1e-9)


def _run(model, t_end, dt, integrator, **kw):
    """A run at the fixed step dt (no step cutting: the step is the point of these tests)."""
    return gb.solve_dynamic(model, t_end, dt, integrator, sections=False, max_cuts=0, **kw)


# ------------------------------------------------------------------------------ tangents
C_FULL = np.diag([2e2, 1.5e2, 3e2, 7.0, 5.0, 3.0])
C_FULL[0, 4] = C_FULL[4, 0] = 4.0
C_FULL[2, 5] = C_FULL[5, 2] = -2.0


@pytest.mark.parametrize("condense", [False, True], ids=["band", "condensed"])
@pytest.mark.parametrize("integrator", [GeneralizedAlpha(rho_inf=0.6), EnergyMomentum()],
                         ids=lambda i: i.name)
def test_tangent_matches_finite_differences(integrator, condense, monkeypatch):
    """The step's residual (inertia, midpoint or end-point internal forces, linear and angular
    damping, follower loads) differentiated by central differences at a random, strongly deformed
    iterate with random velocities.  Tolerance 1e-6 as in test_tangent.py: the truncation error of
    central differences with eps = 1e-6 is ~1e-12 and their round-off ~1e-10 relative, while a
    missing or wrong term shows as O(1e-2) or more."""
    rng = np.random.default_rng(7)
    sec = gb.Section(C_full=C_FULL, rhoA=1.3, rhoI=(0.7, 1.1, 1.9))
    beam = gb.Line("b", (0, 0, 0), (1, 0.2, 0.1), n_elements=3, order=2, section=sec,
                   orientation=(0.3, 0.2, 1.0))
    tip = gb.PointLoad("b.end", force=(0.3, -1.0, 0.5), moment=(0.1, 0.2, 0.3), follower=True)
    model = gb.Model(beams=[beam], loads=[tip],
                     damping=[gb.Damping(mu=0.3), gb.Damping(mu=0.2, kind="angular")])
    system = System(model.discretize(), condense=condense)
    n = system.n_nodes
    s0 = system.initial_state()
    for _ in range(3):
        system.update(s0, rng.normal(size=(n, 6)) * 0.4)
    for k in ("v", "a", "W", "A"):
        getattr(s0, k)[:] = rng.normal(size=(n, 3))
    s0.aux.update(a_alg=rng.normal(size=(n, 3)), A_alg=rng.normal(size=(n, 3)),
                  em_last_increment=rng.normal(size=(n, 6)))
    h = 0.05
    target = s0.copy()
    system.update(target, rng.normal(size=(n, 6)) * 0.3)  # an iterate inside the step
    box = {}

    def capture(evaluate, solve, update, norm, settings, **hint):  # hint: converges_at
        box["evaluate"] = evaluate
        return NewtonResult(True, 0)

    monkeypatch.setattr(integrators, "newton", capture)
    st, _, _ = integrator.step(system, s0, s0.t + h, gb.NewtonSettings())  # st: the step's iterate

    def evaluate(s, want_K=False):
        st.x[:], st.q[:] = s.x, s.q
        for (Q, K), (Qs, Ks) in zip(st.gauss, s.gauss):
            Q[:], K[:] = Qs, Ks
        box["evaluate"]()
        return residual_nodes(system)

    evaluate(target)
    K = dense_tangent(system)
    Kfd = fd_tangent(system, target, evaluate)
    err = np.max(np.abs(K - Kfd)) / np.max(np.abs(Kfd))
    assert err < 1e-6, err
    rot = (np.arange(6 * n) % 6) >= 3  # the coupling blocks are much smaller than the inertia
    for rows, cols in ((~rot, rot), (rot, ~rot), (rot, rot)):
        blk = np.ix_(rows, cols)
        assert np.max(np.abs(K[blk] - Kfd[blk])) / np.max(np.abs(Kfd[blk])) < 1e-6


# ------------------------------------------------------------------------------ parameters
def test_generalized_alpha_parameters():
    """Chung & Hulbert (1993): alpha_m = (2 rho - 1)/(rho + 1), alpha_f = rho/(rho + 1),
    gamma = 1/2 + alpha_f - alpha_m, beta = (gamma + 1/2)^2 / 4; exact rationals."""
    assert GeneralizedAlpha(1.0).parameters() == (0.5, 0.5, 0.5, 0.25)
    am, af, g, b = GeneralizedAlpha(0.0).parameters()
    assert (am, af, g, b) == (-1.0, 0.0, 1.5, 1.0)
    with pytest.raises(ValueError, match="rho_inf"):
        GeneralizedAlpha(1.5)
    assert gb.Analysis(integrator="generalized_alpha").integrator.rho_inf == 0.8
    assert isinstance(gb.Analysis(integrator="energy_momentum").integrator, EnergyMomentum)
    assert set(INTEGRATORS) >= {"newmark", "generalized_alpha", "energy_momentum"}


def test_rho_inf_one_is_the_trapezoidal_rule():
    """With rho_inf = 1 (alpha_m = alpha_f = 1/2) the algorithmic and the true accelerations
    coincide and generalised-alpha is Newmark's trapezoidal rule: same states to round-off (1e-9
    relative allows the few ulps by which the two evaluation orders differ, amplified over the
    steps by the motion's sensitivity)."""
    model = P.p4_flying_beam()
    a = _run(model, 4.0, 0.1, Newmark())
    b = _run(model, 4.0, 0.1, GeneralizedAlpha(rho_inf=1.0))
    assert np.max(np.abs(a.x - b.x)) <= 1e-9 * 10.0
    assert np.max(np.abs(a.omega - b.omega)) <= 1e-9 * np.max(np.abs(a.omega))


# ------------------------------------------------------------------------------ order
@pytest.mark.parametrize("integrator", [Newmark(), GeneralizedAlpha(rho_inf=0.8), EnergyMomentum()],
                         ids=lambda i: i.name)
def test_convergence_order_two(integrator):
    """Nonlinear 3D cantilever (tip rotations ~ 2.8 rad at t = 2): the error at t = 2 of steps
    T/20, T/40, T/80 against a T/640 run of the same scheme.  The reference's own error is
    (80/640)^2 = 1/64 of the finest error, so the fitted slope is biased by < 0.02; steps coarser
    than T/20 are pre-asymptotic (local slopes 1.3-1.9).  The slope must be 2 within 0.2."""
    model = P.nonlinear_3d()
    T = 2.0
    ref = _run(model, T, T / 640, integrator, output_every=10**6)
    hs = np.array([T / 20, T / 40, T / 80])
    errs = []
    for h in hs:
        r = _run(model, T, h, integrator, output_every=10**6)
        errs.append(max(np.max(np.abs(r.x[-1] - ref.x[-1])) / 10.0, P.rotation_error(r.q[-1], ref.q[-1])))
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert abs(slope - 2.0) <= 0.2, (errs, slope)
    assert integrator.order == 2


# ------------------------------------------------------------------------------ conservation
@pytest.mark.parametrize("EI, h", [(500.0, 0.1), (250.0, 0.5)])
def test_energy_momentum_conserves_p4(EI, h):
    """Seed P4 after the pulse, about three revolutions (one takes ~6 s) -- the full 100 are in
    benchmarks/integrators.py (measured there: drifts <= 2e-10).  Tolerances from the issue:
    relative energy and angular-momentum drift <= 10 x the Newton tolerance (each step conserves
    to its final residual, which the scheme polishes to <= 1e-3 rtol when it is not already).
    Linear momentum: the internal forces sum to zero identically, so it is the trapezoidal impulse
    20 + 4h (references.md) to round-off (1e-12 relative).  And the energy equals the work of the
    pulse at every step."""
    t_end = 2.5 + 18.0
    r = _run(P.p4_flying_beam(EI), t_end, h, EnergyMomentum())
    i = int(np.searchsorted(r.t, 2.5 + 1e-9))  # first step after the pulse
    E = r.total_energy
    H = r.angular_momentum
    assert np.max(np.abs(E[i:] - E[i])) / E[i] <= 10 * RTOL
    assert np.max(np.linalg.norm(H[i:] - H[i], axis=1)) / np.linalg.norm(H[i]) <= 10 * RTOL
    impulse = 8.0 * (2.5 + h / 2)
    assert np.max(np.abs(r.linear_momentum[i:] - [impulse, 0.0, 0.0])) <= 1e-12 * impulse
    assert np.max(np.abs(E - r.external_work)) <= 10 * RTOL * E[i]
    # it really turns: the beam's end has swept more than two revolutions about the centre of mass
    assert np.linalg.norm(H[i]) > 100.0 and r.t[-1] == t_end


def test_newmark_drifts_where_energy_momentum_does_not():
    """The same P4 run with the trapezoidal rule on SO(3): its energy is not conserved (measured
    drift ~1e-3 over three revolutions at h = 0.1), so the conservation test above is not trivial.
    Bound: at least 1000 x the energy-momentum scheme's tolerance."""
    r = _run(P.p4_flying_beam(500.0), 20.5, 0.1, Newmark())
    i = int(np.searchsorted(r.t, 2.5 + 1e-9))
    E = r.total_energy
    assert np.max(np.abs(E[i:] - E[i])) / E[i] > 1000 * 10 * RTOL


def _p1_follower_damped():
    model = P.p1_damped_cantilever()
    model.loads = [gb.PointLoad("beam.end", force=(0, 20, 0), amplitude=gb.Hat(t_peak=1.0, t1=2.0),
                                follower=True)]
    model.damping = list(model.damping) + [gb.Damping(mu=2.0, kind="angular", windows=[(3.0, 9.0)])]
    return model


def _balance_gap(r):
    """Kinetic + strain energy minus (work of the loads - damping work), relative to the peak energy."""
    return (r.total_energy - (r.external_work - r.damping_work)) / np.max(r.total_energy)


def test_energy_balance_with_damping_and_follower_load():
    """P1 cantilever with its tip load made a follower, linear damping on [6, 12] and angular
    damping (mu_w = 2) on [3, 9]: kinetic + strain energy = work of the loads - damping work
    (linear and angular, both as the results report them).

    - Energy-momentum balances exactly: 10 rtol of the peak energy.
    - Newmark (trapezoidal) balances to its truncation error, second order: the gap falls by 4
      from h = 0.1 to 0.05 (rate 2 +- 0.2; measured 1.96, gaps 1.6e-3 and 4.1e-4; 1.94 from 0.05
      to 0.025).
    - Generalised-alpha (rho_inf 0.8) also dissipates numerically: its energy stays below the
      balance (the gap positive by no more than the trapezoidal rule's truncation error at the
      same step) and the gap shrinks with the step at least at first order (it is the energy the
      scheme takes from the modes the step does not resolve, fewer at a finer step: measured
      order 1.8 from h = 0.1 to 0.05, 1.4 from 0.05 to 0.025)."""
    model = _p1_follower_damped()
    r = _run(model, 9.0, 0.05, EnergyMomentum())
    assert np.max(np.abs(_balance_gap(r))) <= 10 * RTOL
    assert r.damping_work[-1] > 0.1 * np.max(r.total_energy)  # damping really dissipated a good part
    nm = [np.max(np.abs(_balance_gap(_run(model, 9.0, h, Newmark())))) for h in (0.1, 0.05)]
    assert abs(np.log2(nm[0] / nm[1]) - 2.0) <= 0.2, nm
    ga = [_balance_gap(_run(model, 9.0, h, GeneralizedAlpha(rho_inf=0.8))) for h in (0.1, 0.05)]
    assert np.max(ga[0]) <= nm[0] and np.max(ga[1]) <= nm[1], (np.max(ga[0]), np.max(ga[1]), nm)
    ga_abs = [np.max(np.abs(g)) for g in ga]
    assert np.log2(ga_abs[0] / ga_abs[1]) >= 1.0, ga_abs


# ------------------------------------------------------------------------------ damping of high frequencies
def high_frequency_fraction(t, a, omega_c, t0=2.0):
    """Fraction of the spectral energy of the signal ``a(t)`` (t >= t0, mean removed) above the
    angular frequency ``omega_c``."""
    s = a[t >= t0] - np.mean(a[t >= t0])
    F = np.abs(np.fft.rfft(s)) ** 2
    w = 2 * np.pi * np.fft.rfftfreq(s.size, t[1] - t[0])
    return float(F[w > omega_c].sum() / F.sum())


def test_generalized_alpha_smooths_p1_acceleration():
    """Seed P1 at h = 0.25 (its Fig. 4c is noisy): with rho_inf = 0.8 (the default) the tip
    acceleration is smooth while tip displacement and velocity stay as at h = 0.05.

    Smoothness: the fraction of the tip acceleration's spectral energy above half the Nyquist
    frequency, pi / (2h) = 6.3 rad/s, on [2, 12] (free vibration, undamped then damped).  Measured:
    trapezoidal Newmark 4.4% (the unresolved second bending mode, omega h ~ 1.9, and the axial
    modes ring on undamped), generalised-alpha 0.5%.  Bounds with margin: < 1.5% and < 1/3 of
    Newmark's.  Displacement and velocity: within 10% of their peak of the h = 0.05 run over the
    first 6 s (load and the first free period, with the peak deflection at t = 2.25): the phase
    error of the first mode at h = 0.25, (omega h)^2 / 12 per radian, is ~6% by then for any
    second-order scheme (Newmark's is 6.8%, measured), and the peak deflection within 2%."""
    model = P.p1_damped_cantilever()
    t_end = 12.0
    fine = _run(model, t_end, 0.05, GeneralizedAlpha())
    ga = _run(model, t_end, 0.25, GeneralizedAlpha())
    nm = _run(model, t_end, 0.25, Newmark())
    k = np.arange(0, fine.t.size, 5)  # the fine run at the coarse times
    assert np.allclose(fine.t[k], ga.t)
    first = ga.t <= 6.0
    for q in ("uy", "vy"):
        ref = fine.history("beam.end", q)[k]
        err = np.max(np.abs(ga.history("beam.end", q) - ref)[first]) / np.max(np.abs(ref))
        assert err <= 0.10, (q, err)
    uy_f, uy_c = fine.history("beam.end", "uy"), ga.history("beam.end", "uy")
    assert abs(uy_c.max() / uy_f.max() - 1.0) <= 0.02
    wc = np.pi / (2 * 0.25)
    hf_ga = high_frequency_fraction(ga.t, ga.history("beam.end", "ay"), wc)
    hf_nm = high_frequency_fraction(nm.t, nm.history("beam.end", "ay"), wc)
    assert hf_ga < 0.015 and hf_ga < hf_nm / 3, (hf_ga, hf_nm)


# ------------------------------------------------------------------------------ stability
@pytest.mark.slow
def test_right_angle_cantilever_energy_bounded():
    """Right-angle cantilever to t = 35 (the peer code's trapezoidal rule diverged near t = 29; the
    full t = 100 runs, and our trapezoidal rule's drift, are in benchmarks/integrators.py
    ``long``).  After the load (t >= 2): the energy-momentum scheme keeps the energy constant to
    10 rtol at h = 0.05.  Generalised-alpha (rho 0.8) keeps it bounded: the physical energy at the
    step ends is not the scheme's Lyapunov function and rises above its value at t = 2 by a
    truncation error, which must be of second order: it falls by 4 from h = 0.1 to 0.05 (log2 of
    the ratio in [1.5, 2.5]: measured 1.7 there, 1.9 from 0.05 to 0.025, rises 4.5e-4, 1.4e-4,
    3.8e-5); and it loses little (the motion is in resolved low modes, which generalised-alpha
    damps at O((w h)^3) per cycle; bound 5%)."""
    model = P.right_angle_cantilever()
    t_end = 35.0
    r = _run(model, t_end, 0.05, EnergyMomentum(), output_every=4)
    i = int(np.searchsorted(r.t, 2.0 - 1e-9))
    E = r.total_energy[i:]
    assert r.t[-1] == t_end and np.max(np.abs(E - E[0])) / E[0] <= 10 * RTOL
    rise = []
    for h in (0.1, 0.05):
        r = _run(model, t_end, h, GeneralizedAlpha(rho_inf=0.8))
        assert r.t[-1] == t_end
        i = int(np.searchsorted(r.t, 2.0 - 1e-9))
        E = r.total_energy[i:]
        rise.append(np.max(E) / E[0] - 1.0)
        assert E[-1] >= 0.95 * E[0], E[-1] / E[0]
    assert 1.5 <= np.log2(rise[0] / rise[1]) <= 2.5, rise


@pytest.mark.slow
def test_spin_up_stable_schemes_pass():
    """Spin-up at h = 0.01 to t = 16 (full t = 60, and the trapezoidal rule's failure as the
    spin-up ends, in benchmarks/integrators.py ``long``): energy-momentum and generalised-alpha
    (rho 0.8) pass.  The hub is driven, so energy is not conserved; bounded from the physics:

    - strain energy: the quasi-static bending under the inertial load rhoA alpha s of the peak
      hub acceleration alpha = 2 W / T gives M(s) = rhoA alpha (2 L^3 - 3 L^2 s + s^3) / 6 and
      U = int M^2 / (2 EI) ds = 3.83; the dynamic response to a load rising smoothly from zero is
      at most twice the static deflection, so U < 4 U_qs (centrifugal stiffening lowers it:
      measured 3.53);
    - after the spin-up the beam turns rigidly at W = 4 about the hub, kinetic energy
      W^2 (rhoA L^3/3 + rhoI_z L) / 2 = 3200, to the energy of the vibration left, at most the
      elastic energy's scale 2 U_qs (centrifugal stretch adds 7e-5): rtol 2 U_qs / 3200 = 2.4e-3
      (measured 7.8e-4)."""
    model = P.spin_up()
    L, EI, rhoA, W, T = 10.0, 1.4e4, 1.2, 4.0, 15.0
    alpha = 2 * W / T
    x = np.linspace(0.0, L, 2001)
    M = rhoA * alpha * (2 * L**3 - 3 * L**2 * x + x**3) / 6
    U_qs = float(np.sum((M[1:] ** 2 + M[:-1] ** 2) / 2 * np.diff(x)) / (2 * EI))
    assert U_qs == pytest.approx(rhoA**2 * alpha**2 * L**7 * (33 / 35) / (72 * EI), rel=1e-5)
    rigid = 0.5 * W**2 * (rhoA * L**3 / 3 + 1.2e-3 * L)
    for integ in (EnergyMomentum(), GeneralizedAlpha(rho_inf=0.8)):
        r = _run(model, 16.0, 0.01, integ, output_every=50)
        assert r.t[-1] == 16.0
        assert np.max(r.strain_energy) < 4 * U_qs
        late = r.t > 15.0
        assert np.allclose(r.kinetic_energy[late], rigid, rtol=2 * U_qs / rigid), r.kinetic_energy[late] / rigid
