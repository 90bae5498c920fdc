"""Dynamic verification: natural frequencies, Newmark's order, free flight conservation, rigid
spin through many turns, objectivity, slowly applied follower/dead loads (seed P3)."""

import numpy as np
import pytest
from helpers import linear_modes

import gebeam as gb
from gebeam import so3
from gebeam.system import System

P4_SEC = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=500, EI2=500, GJ=500, rhoA=1.0, rhoI=(10, 10, 20))


def p4_model(sec=P4_SEC, n_elements=5, order=2):
    pulse = gb.Rectangular(t0=0.0, t1=2.5, value=1.0)
    beam = gb.Line("beam", (6, 0, 0), (0, 8, 0), n_elements=n_elements, order=order, section=sec)
    return gb.Model(beams=[beam], loads=[gb.PointLoad("beam.start", force=(8, 0, 0), moment=(0, 0, -80),
                                                       amplitude=pulse)])


def test_clamped_free_natural_frequencies_from_free_vibration():
    """First three bending frequencies of a slender cantilever (EB: beta_n L = 1.8751, 4.6941,
    7.8548) measured from small free vibrations started in each linear mode: the discrete model within
    1e-3 of the continuum (slender: shear and rotary-inertia corrections < 1e-4 here; the mesh's
    own convergence to a Timoshenko beam's frequencies is tested in test_physics.py), and the
    measured frequency at the trapezoidal rule's exact discrete value for that mode."""
    L, EI, rhoA = 1.0, 1.0, 1.0
    sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=EI, EI2=EI, GJ=EI, rhoA=rhoA, rhoI=1e-9)
    model = gb.Model(beams=[gb.Line("beam", (0, 0, 0), (L, 0, 0), n_elements=16, order=2, section=sec,
                                    orientation=(0, 0, 1))], supports=[gb.Clamped("beam.start")])
    n = model.discretize().n_nodes
    inplane = np.zeros(6 * n, bool)
    inplane[1::6] = True  # uy
    inplane[5::6] = True  # rz
    w, V, free, system = linear_modes(model, inplane)
    for k, bl in enumerate((1.8751, 4.6941, 7.8548)):
        exact = bl**2 * np.sqrt(EI / (rhoA * L**4))
        assert w[k] == pytest.approx(exact, rel=1e-3)  # the discrete linear model itself
        # free vibration: initial velocity in mode k, amplitude 1e-6 L (linear regime)
        st = system.initial_state()
        vel = np.zeros(6 * n)
        vel[free] = V[:, k] / np.max(np.abs(V[:, k])) * 1e-6 * exact
        st.v[:] = vel.reshape(n, 6)[:, :3]
        st.W[:] = vel.reshape(n, 6)[:, 3:]
        T = 2 * np.pi / exact
        res = gb.solve_dynamic(model, t_end=2 * T, dt=T / 100, initial_state=st, sections=False)
        y = res.history("beam.end", "uy")
        # zero crossings (linear interpolation) give the period
        s = np.nonzero(np.sign(y[1:]) != np.sign(y[:-1]))[0]
        s = s[y[s] != 0]
        tz = res.t[s] - y[s] * (res.t[s + 1] - res.t[s]) / (y[s + 1] - y[s])
        period = 2 * np.mean(np.diff(tz))
        # the trapezoidal rule turns a linear mode of frequency w by 2 arctan(w h / 2) per step:
        # it vibrates at (2 / h) arctan(w h / 2), (w h)^2 / 12 = 3.3e-4 below w here.  The zero
        # crossings interpolated linearly are off by at most (w h)^2 h / 8 each (the curvature
        # vanishes there; the error comes from the third derivative, w^3 times the amplitude),
        # so over the span of one period the measured frequency is within 2 (w h)^2 h / 8 / T
        # = 1e-5 of it (measured 1.8e-7)
        h = T / 100
        w_h = 2.0 / h * np.arctan(w[k] * h / 2)
        assert 2 * np.pi / period == pytest.approx(w_h, rel=2 * (w[k] * h) ** 2 * h / 8 / T)
        assert abs(w_h / w[k] - 1) > 3e-4  # the trapezoidal rule's lag is resolved by the test


def _p4_tip(h, t_end=3.0):
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=500, EI2=300, GJ=400, rhoA=1.0, rhoI=(10, 10, 20))
    hat = gb.Hat(t0=0.0, t_peak=1.5, t1=3.0)
    beam = gb.Line("beam", (6, 0, 0), (0, 8, 0), n_elements=4, order=2, section=sec)
    model = gb.Model(beams=[beam], loads=[gb.PointLoad("beam.start", force=(20, 0, 0), moment=(0, 100, 200),
                                                        amplitude=hat)])
    res = gb.solve_dynamic(model, t_end=t_end, dt=h, sections=False)
    return res.x[-1], res.q[-1]


def test_newmark_second_order_on_3d_free_flight():
    """3D flying beam (hat pulse, large rotations): error at t = 3 against h = 1/320 decays as h^2."""
    ref_x, _ = _p4_tip(3.0 / 960)
    hs = np.array([0.1, 0.05, 0.025])
    errs = [np.max(np.abs(_p4_tip(h)[0] - ref_x)) for h in hs]
    rate = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert abs(rate - 2.0) < 0.15, (errs, rate)
    assert gb.Newmark().order == 2


def test_free_flight_momentum_equals_sampled_impulse_and_drifts_are_second_order():
    """Seed P4: after the pulse the linear momentum equals the impulse the trapezoidal rule applies,
    8 (2.5 + h/2) along x (load on at t = 2.5, off after), to solver tolerance, and the centre of
    mass moves at p / m = 2.0 + 0.4 h; at h = 0.1, 0.05 and 0.025.  Newmark on SO(3) does not
    conserve angular momentum and energy after the pulse, nor balance energy against the pulse's
    work exactly: those are truncation errors of a second-order scheme, so each must fall by 4
    per halving of the step in the asymptotic range, h = 0.05 -> 0.025 (log2 of the ratio 2 +-
    0.3: the spin, up to 1.7 rad/s, and the first flexible mode, ~5 rad/s, have w h <= 0.13 there;
    measured 2.1, 2.2, 2.2).  At h = 0.1 (w h = 0.5, pre-asymptotic: measured ratios 3-4.2 to
    h = 0.05) each is still within 4 times its value at 0.05 plus a quarter (the next order)."""
    drift = {}
    for h in (0.1, 0.05, 0.025):
        res = gb.solve_dynamic(p4_model(), t_end=15.0, dt=h, sections=False)
        after = res.t > 2.5 + 1e-9
        p = res.linear_momentum[after]
        assert np.allclose(p, [8 * (2.5 + h / 2), 0, 0], rtol=0, atol=1e-8 * 20)
        assert p[0, 0] / 10.0 == pytest.approx(2.0 + 0.4 * h, rel=1e-9)
        H = res.angular_momentum[after]
        E = res.total_energy[after]
        drift[h] = np.array([np.max(np.abs(H - H[0])) / np.abs(H[0]).max(),  # angular momentum
                             np.max(np.abs(E - E[0])) / E[0],  # energy after the pulse
                             np.max(np.abs(res.total_energy - res.external_work)) / E[0]])  # balance
    rates = np.log2(drift[0.05] / drift[0.025])
    assert np.all(np.abs(rates - 2.0) <= 0.3), (drift, rates)
    assert np.all(drift[0.1] <= 5 * drift[0.05]), drift


def test_rigid_spin_many_turns_stays_straight():
    """A free beam (seed P4 section) given a rigid spin w about a transverse principal axis turns
    10 full revolutions and stays straight, at steps T/64 and T/128, against the closed form.

    Its only strain is the centrifugal stretch, tension N = rhoA w^2 (L^2/4 - s^2)/2: at steady
    state U/K = rhoA^2 w^2 L^5 / (60 EA I) = 2.27e-4 (I = rhoA L^3/12 + rhoI_z L about the axis).
    Started unstretched it oscillates about that state, so its stretch reaches at most twice the
    steady one and U/K stays below 4 times the steady value.  The same stretch moves the mass
    outwards: on average the inertia grows by dI/I = rhoA^2 w^2 L^5 / (60 EA I), the same 2.27e-4,
    and at constant angular momentum the beam turns that fraction slower than the rigid 10 turns.
    The trapezoidal rule adds its phase lag, O(h^2): Richardson's extrapolation of the two runs'
    end angles removes it and must give the physical lag to 3% of it (the axial vibration,
    ~31 rad/s, makes the instantaneous angle oscillate by dI/I * w / 31 = 1.6% of the lag; the
    O(h^4) remainder is (w h)^2 = 1e-2 of the removed term at most).  Newmark on SO(3) does not
    conserve angular momentum exactly: its drift of H_z must be a second-order truncation error
    (rate 2 +- 0.2; measured 1.98); the other components vanish (1e-9).  Straight: every node
    within 1e-3 L of the line through the two ends, and the deviation (exactly zero in the
    continuum) shrinks with the step."""
    w, L, rhoA, EA, rhoI_z = 0.5, 10.0, 1.0, 1e4, 10.0
    model = gb.Model(beams=[gb.Line("beam", (-5, 0, 0), (5, 0, 0), n_elements=5, order=2, section=P4_SEC)],
                     initial=[gb.InitialVelocity("all", omega=(0, 0, w), about=(0, 0, 0))])
    T = 2 * np.pi / w
    I = rhoA * L**3 / 12 + rhoI_z * L
    steady = rhoA**2 * w**2 * L**5 / (60 * EA * I)
    assert steady == pytest.approx(2.27e-4, rel=1e-2)
    end_angle, dH, off = [], [], []
    for m in (64, 128):
        res = gb.solve_dynamic(model, t_end=10 * T, dt=T / m, output_every=m // 8, sections=False)
        assert np.max(res.strain_energy / res.kinetic_energy) < 4 * steady
        ang = res.history("beam.end", "angle_z")
        assert np.all(np.diff(ang) > 0)
        end_angle.append(ang[-1])
        H = res.angular_momentum
        assert np.max(np.abs(H[:, :2])) < 1e-9 * H[0, 2]
        dH.append(np.max(np.abs(H[:, 2] / H[0, 2] - 1)))
        x = res.x
        d = x[:, -1] - x[:, 0]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        rel = x - x[:, :1]
        off.append(np.max(np.linalg.norm(rel - np.einsum("tni,ti->tn", rel, d)[..., None] * d[:, None], axis=2)))
    limit = end_angle[1] + (end_angle[1] - end_angle[0]) / 3
    lag = 1.0 - limit / (10 * 2 * np.pi)
    assert lag == pytest.approx(steady, rel=3e-2), (lag, steady, end_angle)
    assert abs(np.log2(dH[0] / dH[1]) - 2.0) <= 0.2, dH
    assert off[0] < 1e-3 * L and off[1] < off[0], off


def test_dynamic_objectivity():
    """Flying beam turned by a rigid rotation Q (geometry, loads, initial spin): the turned motion."""
    Q = so3.quat_to_matrix(so3.quat_from_rotvec(np.array([0.4, 1.3, -0.7])))

    def run(R):
        hat = gb.Hat(t0=0.0, t_peak=1.0, t1=2.0)
        beam = gb.Line("beam", R @ [6, 0, 0], R @ [0, 8, 0], n_elements=4, order=2, section=P4_SEC,
                       orientation=R @ [0, 0, 1])
        loads = [gb.PointLoad("beam.start", force=R @ [20, 0, 5], moment=R @ [0, 100, 200], amplitude=hat),
                 gb.PointLoad("beam.end", force=R @ [0, 3, 1], amplitude=hat, follower=True)]
        ic = [gb.InitialVelocity("all", v=R @ [0.1, 0, 0], omega=R @ [0, 0.2, 0.1])]
        return gb.solve_dynamic(gb.Model(beams=[beam], loads=loads, initial=ic), t_end=3.0, dt=0.05,
                                sections=False)

    a, b = run(np.eye(3)), run(Q)
    assert np.max(np.abs(b.x[-1] - a.x[-1] @ Q.T)) < 1e-8 * 10
    assert np.max(np.abs(b.rotation_matrices[-1] - Q @ a.rotation_matrices[-1])) < 1e-8


P3 = gb.Section(EA=1.57e9, GA1=1.57e9, GA2=1.57e9, EI1=9.82e5, EI2=9.82e5, GJ=9.82e5, rhoA=61.7, rhoI=3.86e-2)


@pytest.mark.parametrize("follower,expected", [(False, (0.05820, 0.30626)), (True, (0.06665, 0.32606))])
def test_p3_slowly_applied_load_approaches_static(follower, expected):
    """Seed P3 with the tip load ramped slowly (20 s, ~14 periods of the first mode, 4.44 rad/s)
    and held with velocity damping (mu = 2, ~20% of critical for the first mode): at t = 30 the
    tip sits at the static continuum values (references.md) to 0.3% (ramp residue + damping decay
    ~ e^{-0.9*10} + mesh error 1e-4)."""
    ramp = gb.Ramp(t1=20.0, value=1.0)
    model = gb.Model(beams=[gb.Line("beam", (0, 0, 0), (10, 0, 0), n_elements=10, order=2, section=P3)],
                     supports=[gb.Clamped("beam.start")],
                     loads=[gb.PointLoad("beam.end", force=(0, 1e4, 0), amplitude=ramp, follower=follower)],
                     damping=[gb.Damping(mu=2.0)])
    res = gb.solve_dynamic(model, t_end=30.0, dt=0.05, output_every=20, sections=False)
    got = (-res.history("end", "ux")[-1] / 10, res.history("end", "uy")[-1] / 10)
    assert np.allclose(got, expected, rtol=3e-3), got


def test_newmark_second_start_when_the_first_fails(monkeypatch):
    """Newmark's two Newton starts: when the constant-acceleration start fails, the step is solved
    again from the constant-velocity start, and the next step tries that one first
    (``aux["newmark_start"]``, part of the state).  The failure is made certain here (that start's
    increment is NaN, so Newton stops at its first residual) instead of relying on a Newton path
    that diverges today: where ringing accelerations spoil the first start in practice is measured
    by ``python benchmarks/integrators.py starts``."""
    import gebeam.integrators as integrators

    model = p4_model()
    nm = integrators.Newmark()
    clean = gb.solve_dynamic(model, t_end=0.5, dt=0.1, sections=False).final_state
    assert clean.aux["newmark_start"][0] == 0.0  # smooth motion: the acceleration start all along
    system = System(model.discretize())
    assert next(nm.predictors(system, clean, 0.1))[0] == 0
    real = integrators.predict

    def spoiled(system, s0, h, accelerations=True):
        dx = real(system, s0, h, accelerations)
        return dx * np.nan if accelerations else dx

    monkeypatch.setattr(integrators, "predict", spoiled)
    st, res, _ = nm.step(system, clean, clean.t + 0.1, gb.NewtonSettings())
    assert res.converged and np.all(np.isfinite(st.x))
    assert st.aux["newmark_start"][0] == 1.0
    assert next(nm.predictors(system, st, 0.1))[0] == 1
    monkeypatch.undo()
    # from the constant-velocity start the same step's root: the two starts agree on the solution
    ref, ref_res, _ = nm.step(system, clean, clean.t + 0.1, gb.NewtonSettings())
    assert ref_res.converged and ref.aux["newmark_start"][0] == 0.0
    # both at one root within Newton's tolerance (1e-9 relative, of the beam's size L = 10; measured 1e-15)
    assert np.max(np.abs(st.x - ref.x)) < 1e-9 * 10.0
