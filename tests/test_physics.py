"""Tests that catch physics errors: motions that are neither planar nor about principal axes,
limits checked against independent solutions (not only a scheme's rate against its own fine run),
Newton's quadratic convergence in 3D.

Each tolerance is derived in its comment from the physics or from the discretisation's known
error, never from one day's measurement times a safety factor.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import ellipj, ellipk

import gebeam as gb
from gebeam import so3
from gebeam.integrators import EnergyMomentum, GeneralizedAlpha, Newmark

RTOL = gb.NewtonSettings().rtol  # Newton's relative residual tolerance (1e-9)

# ------------------------------------------------------------------------------ torque-free top
# A rigid body with three distinct principal inertias I1 < I2 < I3 = (1, 2, 3), built as one
# short, stiff, free linear element along x (section frame t1 = y, t2 = z, t3 = x).  Its inertia
# about its centre: rhoI_3 L about the axis x, and rhoI_k L + rhoA L^3 / 12 about y and z (the
# consistent translational mass, integrated exactly, carries the rhoA L^3 / 12).  Body axes 1, 2, 3
# = x, y, z, which are also the reference axes, so the material angular velocity W of the nodes is
# the body angular velocity of Euler's equations.
TOP_I = np.array([1.0, 2.0, 3.0])
TOP_L, TOP_RHOA = 1.0, 1.2
# spun off the principal axes, H^2 / 2T = 2.32 between I2 and I3: a wide polhode about axis 3
# (elliptic parameter m = 0.52) in which W swings through all three axes
TOP_W0 = np.array([1.0, 0.0, 0.8])


def euler_top(t, I=TOP_I, W0=TOP_W0):
    """Exact body angular velocity of the torque-free top (Landau & Lifshitz, Mechanics, sec. 37)
    for I1 < I2 < I3, W0 = (W1, 0, W3) with W1, W3 > 0 and H^2 > 2 T I2:
    W = (a cn, b sn, c dn)(lam t | m); returns W (..., 3) and the polhode period 4 K(m) / lam."""
    I1, I2, I3 = I
    T2 = float(np.sum(I * W0**2))  # 2 T
    H2 = float(np.sum(I**2 * W0**2))  # |H|^2
    assert W0[1] == 0.0 and min(W0[0], W0[2]) > 0.0 and I2 < H2 / T2 < I3
    lam = np.sqrt((I3 - I2) * (H2 - T2 * I1) / (I1 * I2 * I3))
    m = (I2 - I1) * (T2 * I3 - H2) / ((I3 - I2) * (H2 - T2 * I1))
    sn, cn, dn, _ = ellipj(lam * np.asarray(t), m)
    a = np.sqrt((T2 * I3 - H2) / (I1 * (I3 - I1)))
    b = np.sqrt((T2 * I3 - H2) / (I2 * (I3 - I2)))
    c = np.sqrt((H2 - T2 * I1) / (I3 * (I3 - I1)))
    return np.stack([a * cn, b * sn, c * dn], axis=-1), 4.0 * ellipk(m) / lam


def top_model():
    # EI = 1e5: the inertial moments holding the body together, ~ I |W|^2 ~ 5, bend it by ~5e-5
    # rad, and the strain energy is ~1e-8 of the kinetic one (measured 6e-9 to 7e-8): the body is
    # rigid far below the time discretisation's errors (>= 1e-4 below)
    EI = 1e5
    L, rhoA = TOP_L, TOP_RHOA
    sec = gb.Section(EA=10 * EI, GA1=10 * EI, GA2=10 * EI, EI1=EI, EI2=EI, GJ=EI, rhoA=rhoA,
                     rhoI=(TOP_I[1] - rhoA * L**2 / 12, TOP_I[2] - rhoA * L**2 / 12, TOP_I[0]))
    beam = gb.Line("top", (-L / 2, 0, 0), (L / 2, 0, 0), n_elements=1, order=1, section=sec,
                   orientation=(0, 1, 0))
    return gb.Model(beams=[beam], initial=[gb.InitialVelocity("all", omega=tuple(TOP_W0), about=(0, 0, 0))])


def body_angular_velocity(res, node=0):
    """W = R^T omega with R the node's rotation from its reference (nt, 3)."""
    R = so3.quat_to_matrix(res.q[:, node]) @ so3.quat_to_matrix(res.Q0[node]).T
    return np.einsum("tji,tj->ti", R, res.omega[:, node])


def test_euler_top_reference_solves_eulers_equations():
    """The closed form used below against a numerical integration of Euler's equations
    I1 W1' = (I2 - I3) W2 W3 (and cyclic) at rtol 1e-11: agreement to 1e-8 (the integrator's
    global error over one polhode period), and the conserved |H|^2 and 2T of the closed form."""
    _, Tp = euler_top(0.0)

    def rhs(t, W):
        JW = TOP_I * W
        return np.cross(JW, W) / TOP_I

    t = np.linspace(0.0, Tp, 201)
    sol = solve_ivp(rhs, (0.0, Tp), TOP_W0, t_eval=t, rtol=1e-11, atol=1e-13, method="DOP853")
    W, _ = euler_top(t)
    assert np.max(np.abs(sol.y.T - W)) < 1e-8
    assert np.allclose(np.sum(TOP_I * W**2, axis=1), np.sum(TOP_I * TOP_W0**2), rtol=1e-12)
    assert np.allclose(np.sum((TOP_I * W) ** 2, axis=1), np.sum((TOP_I * TOP_W0) ** 2), rtol=1e-12)
    assert np.allclose(W[-1], TOP_W0, atol=1e-12)  # one polhode period brings W back


def test_top_model_is_the_rigid_body():
    """The discretised beam's inertia about its centre is diag(I1, I2, I3): nodal rotational
    inertia plus the second moment of the consistent translational mass (both exact here)."""
    d = top_model().discretize()
    Jt = np.zeros((3, 3))
    for g in d.groups:
        for e, conn in enumerate(g.conn):
            X = d.X[conn]
            M = g.Me[e]  # scalar element mass: kinetic energy 1/2 sum M_ab v_a . v_b
            Jt += np.einsum("ab,ab->", M, X @ X.T) * np.eye(3) - np.einsum("ab,ai,bj->ij", M, X, X)
    assert np.allclose(d.J_node.sum(axis=0) + Jt, np.diag(TOP_I), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("integrator", [Newmark(), GeneralizedAlpha(rho_inf=0.8), EnergyMomentum()],
                         ids=lambda i: i.name)
def test_torque_free_asymmetric_top(integrator):
    """The top spun off its principal axes, over 1.25 polhode periods (T_p = 9.36 s), at 96 and
    192 steps per period, against the exact solution of Euler's equations:

    - body angular velocity W(t): every scheme is second order, so its error must fall by 4 when
      the step halves (log2 of the ratio within 2 +- 0.25: the next term of the error expansion is
      O(Omega h) ~ 0.06 of the leading one at these steps, Omega = |W0| = 1.28); a scheme that
      converges to anything but the exact motion cannot show that ratio once its error reaches
      its distance from it.  Size: at most (Omega h)^2 Omega t / 12, the trapezoidal rule's phase
      error of an oscillation at the fastest rate of the motion accumulated over the run
      (measured 0.11-0.14 of it);
    - the polhode period, from the upward zero crossing of W2 at t = T_p (W2 = b sn(lam t)):
      relative error at most (Omega h)^2 / 12, that rule's relative period error at the rate Omega
      (the polhode's slower rate gives less; measured 1/40 of (Omega h)^2);
    - energy and the spatial angular momentum, constant vector J W0: the energy-momentum scheme
      conserves both to its Newton tolerance (10 rtol); Newmark and generalised-alpha on SO(3) do
      not, their drifts are truncation errors O((Omega h)^2), bounded by (Omega h)^2 (a constant
      of order one: measured 0.03-0.13) and falling by 4 when the step halves for H (for E the
      trapezoidal rule's error oscillates, measured ratios 4-10, so only its bound is asserted).

    Dropping the gyroscopic term W x J W from the nodal inertia makes the W error O(1)."""
    model = top_model()
    _, Tp = euler_top(0.0)
    Om = np.linalg.norm(TOP_W0)
    H0 = TOP_I * TOP_W0  # spatial = body at t = 0 (reference axes are the body axes)
    E0 = 0.5 * np.sum(TOP_I * TOP_W0**2)
    errs, dHs = [], []
    for n in (96, 192):
        h = Tp / n
        t_end = 1.25 * n * h  # 120 and 240 whole steps
        r = gb.solve_dynamic(model, t_end=t_end, dt=h, integrator=integrator, sections=False, max_cuts=0)
        W = body_angular_velocity(r)
        # rigid: the elastic rotations (~5e-5 rad, above) follow the polhode's slow rate, so the
        # nodes' angular velocities differ by less than 1e-4 Omega (measured 1e-13: the two
        # halves of the element are symmetric)
        assert np.allclose(body_angular_velocity(r, node=1), W, rtol=0, atol=1e-4 * Om)
        exact, _ = euler_top(r.t)
        err = np.max(np.abs(W - exact)) / Om
        assert err <= (Om * h) ** 2 * Om * t_end / 12, (n, err)
        errs.append(err)
        w2 = W[:, 1]
        k = np.nonzero((w2[:-1] < 0) & (w2[1:] >= 0) & (r.t[:-1] > 0.5 * Tp))[0][0]
        t_cross = r.t[k] - w2[k] * (r.t[k + 1] - r.t[k]) / (w2[k + 1] - w2[k])
        assert abs(t_cross / Tp - 1.0) <= (Om * h) ** 2 / 12, (n, t_cross / Tp - 1.0)
        dE = np.max(np.abs(r.total_energy - E0)) / E0
        dH = np.max(np.linalg.norm(r.angular_momentum - H0, axis=1)) / np.linalg.norm(H0)
        bound = 10 * RTOL if isinstance(integrator, EnergyMomentum) else (Om * h) ** 2
        assert dE <= bound and dH <= bound, (n, dE, dH)
        dHs.append(dH)
        assert np.max(np.abs(r.linear_momentum)) < 1e-9 * TOP_RHOA * TOP_L * Om  # centre at rest
    assert abs(np.log2(errs[0] / errs[1]) - 2.0) <= 0.25, errs
    if not isinstance(integrator, EnergyMomentum):
        assert abs(np.log2(dHs[0] / dHs[1]) - 2.0) <= 0.25, dHs


# ------------------------------------------------------------------------------ Newton in 3D
def l_frame(P, amplitude=None):
    """An L-shaped cantilever in the x-y plane (legs 1 and 0.8, 4 quadratic elements each, the
    corner node shared), clamped at its base, tip force P out of the plane: the second leg bends
    about x, the first bends about y and twists (torque P * 0.8).  A thick section, EA L^2 / EI =
    10, keeps the tangent well conditioned, so Newton's constant is of order one in the
    relative residual norm (below)."""
    sec = gb.Section(EA=10.0, GA1=5.0, GA2=5.0, EI1=1.0, EI2=1.5, GJ=0.8, rhoA=1.0, rhoI=(1e-2, 1.5e-2, 2.5e-2))
    frame = gb.Polyline("frame", [(0, 0, 0), (1, 0, 0), (1, 0.8, 0)], n_elements=[4, 4], order=2, section=sec,
                        orientation=(0, 0, 1))
    kw = {} if amplitude is None else {"amplitude": amplitude}
    return gb.Model(beams=[frame], supports=[gb.Clamped("frame.start")],
                    loads=[gb.PointLoad("frame.end", force=(0, 0, P), **kw)])


NEWTON_DEEP = gb.NewtonSettings(rtol=1e-14, xtol=1e-15, max_iter=30)  # down to the round-off floor


def newton_constants(residuals):
    """r_k+1 / r_k^2 over the asymptotic iterations: r_k <= 0.1 and r_k+1 at least 100 times
    above the round-off floor (the last residual), where round-off does not decide r_k+1."""
    r = np.asarray(residuals)
    k = np.nonzero((r[:-1] <= 0.1) & (r[1:] >= 100 * r[-1]))[0]
    return r[k + 1] / r[k] ** 2


# Newton's theorem: near the root r_k+1 <= C r_k^2, C ~ |K^-1| |d^2 r| / 2 in the norm of the
# residual relative to the forces in balance, of order one for this well-conditioned frame (its
# stiffnesses within a factor of 10 of each other, loads of order one).  The bound 10 allows that
# order; a tangent with a relative error rho converges linearly, r_k+1 ~ rho r_k, so C_k =
# rho / r_k exceeds it once r_k < rho / 10: the self-check below (rho = 1e-2) shows C_k above 1000.
NEWTON_C = 10.0


def _assert_quadratic(residuals):
    C = newton_constants(residuals)
    assert C.size >= 2, residuals  # at least two asymptotic iterations to judge
    assert np.all(C <= NEWTON_C), (residuals, C)


def test_newton_quadratic_3d_static(monkeypatch):
    """The L-frame under P = 1 in one load step: the tip moves 1.05 out of the plane (a
    leg length), bending and torsion coupled; 10 iterations from the reference, the last ones
    quadratic.  With the correction scaled by 0.99 (a 1% error in the tangent) the same criterion
    fails: the residuals fall by 1e-2 per iteration instead."""
    res = gb.solve_static(l_frame(1.0), newton=NEWTON_DEEP, n_steps=1, max_cuts=0)
    assert res.history("frame.end", "uz")[-1] > 1.0
    _assert_quadratic(res.info["newton_history"][0])

    import gebeam.integrators as integrators

    real = integrators.newton
    monkeypatch.setattr(integrators, "newton", lambda evaluate, solve, *a, **kw: real(
        evaluate, lambda K, r: 0.99 * solve(K, r), *a, **kw))
    bad = gb.solve_static(l_frame(1.0), newton=NEWTON_DEEP, n_steps=1, max_cuts=0)
    C = newton_constants(bad.info["newton_history"][0])
    assert np.max(C) > 100 * NEWTON_C, C


@pytest.mark.parametrize("integrator", [Newmark(), GeneralizedAlpha(rho_inf=0.8), EnergyMomentum()],
                         ids=lambda i: i.name)
def test_newton_quadratic_3d_dynamic_step(integrator):
    """One large dynamic step (h = 0.5, half the ramp time) of the L-frame in motion (tip 1.35
    out of the plane, moving at 0.77, turning at 0.55 rad/s at t = 2 after the load's ramp): the
    integrator's full Newton (inertia, gyroscopic and load terms in its tangent) converges
    quadratically, as in statics."""
    from gebeam.system import System

    model = l_frame(1.0, gb.Ramp(t1=1.0))
    s0 = gb.solve_dynamic(model, t_end=2.0, dt=0.1, integrator=integrator, sections=False).final_state
    assert s0.x[-1, 2] > 1.0 and np.max(np.abs(s0.W)) > 0.3
    _, res, _ = integrator.step(System(model.discretize()), s0, s0.t + 0.5, NEWTON_DEEP)
    assert res.converged
    _assert_quadratic(res.residuals)


# ------------------------------------------------------------------------------ Timoshenko frequencies
# A thick simply supported beam, L / r = 20 (r^2 = EI / EA), G = E / 2.6, shear factor 5/6: shear
# and rotary inertia lower its bending frequencies by 4.6% (mode 1) to 36% (mode 4) from
# Euler-Bernoulli's (n pi / L)^2 sqrt(EI / rhoA).
TIMO = dict(EI=1.0, EA=400.0, GA=400.0 / 2.6 * 5.0 / 6.0, rhoA=1.0, rhoI=1.0 / 400.0, L=1.0)


def timoshenko_simply_supported(n, EI, GA, rhoA, rhoI, L, **_):
    """Exact n-th bending frequency (lower branch) of a simply supported Timoshenko beam:
    w = W sin(k x), phi = Phi cos(k x), k = n pi / L in
    rhoA w_tt = GA (w'' - phi'), rhoI phi_tt = EI phi'' + GA (w' - phi) give
    (GA k^2 - rhoA w^2)(EI k^2 + GA - rhoI w^2) = (GA k)^2, a quadratic in w^2."""
    k = n * np.pi / L
    a = rhoA * rhoI
    b = -(rhoA * (EI * k**2 + GA) + rhoI * GA * k**2)
    c = GA * k**2 * (EI * k**2 + GA) - (GA * k) ** 2
    return np.sqrt(2 * c / (-b + np.sqrt(b * b - 4 * a * c)))  # the lower root, also for rhoI = 0


def timoshenko_modes(ne, p=TIMO):
    """Lowest in-plane bending frequencies of the pinned-pinned beam of ``ne`` quadratic elements:
    the generalised eigenproblem of the tangent at the reference and the mass (uy, rz DOFs)."""
    from helpers import linear_modes

    sec = gb.Section(EA=p["EA"], GA1=p["GA"], GA2=p["GA"], EI1=p["EI"], EI2=p["EI"], GJ=p["EI"], rhoA=p["rhoA"],
                     rhoI=(p["rhoI"], p["rhoI"], 2 * p["rhoI"]))
    beam = gb.Line("beam", (0, 0, 0), (p["L"], 0, 0), n_elements=ne, order=2, section=sec, orientation=(0, 0, 1))
    model = gb.Model(beams=[beam], supports=[gb.Support("beam.start", ("ux", "uy", "uz", "rx")),
                                             gb.Support("beam.end", ("uy", "uz"))])
    n = model.discretize().n_nodes
    inplane = np.zeros(6 * n, bool)
    inplane[1::6] = inplane[5::6] = True  # uy, rz
    return linear_modes(model, inplane)[0]


def test_timoshenko_frequencies_simply_supported():
    """The first four bending frequencies against the exact Timoshenko values, on 8, 16 and 32
    quadratic elements.  The eigenvalues of these elements converge as h^4 (h^2p with consistent
    translational mass; reduced integration and the nodal rotary inertia keep it): the fitted
    rate must be 4 +- 0.3 for every mode.  In that regime the error at 32 elements is the 8-element
    error / 256, below 1e-4 for all four modes (mode 4, k h = 0.39: 3e-5) -- the discretisation's
    accuracy, not a loosened bound.  The limit itself: Richardson's extrapolation
    w32 + (w32 - w16) / 15 removes the h^4 term, leaving O(h^6), i.e. (k h)^2 times the 32-element
    error at most, and must match the exact value to that.  Rotary inertia alone moves mode 1 by
    1.1% and shear by 3.6%, far outside these bounds."""
    ns = (8, 16, 32)
    exact = np.array([timoshenko_simply_supported(n, **TIMO) for n in (1, 2, 3, 4)])
    eb = (np.arange(1, 5) * np.pi / TIMO["L"]) ** 2 * np.sqrt(TIMO["EI"] / TIMO["rhoA"])
    assert np.all(exact < 0.96 * eb)  # shear and rotary inertia matter here
    no_rot = timoshenko_simply_supported(1, **{**TIMO, "rhoI": 0.0})
    assert no_rot / exact[0] - 1 > 1e-2
    w = np.array([timoshenko_modes(ne)[:4] for ne in ns])
    err = np.abs(w / exact - 1)
    rates = -np.polyfit(np.log(ns), np.log(err), 1)[0]
    assert np.all(np.abs(rates - 4.0) <= 0.3), (err, rates)
    assert np.all(err[-1] <= 1e-4), err[-1]
    limit = w[2] + (w[2] - w[1]) / 15
    kh = np.arange(1, 5) * np.pi / 32
    assert np.all(np.abs(limit / exact - 1) <= kh**2 * err[-1]), (np.abs(limit / exact - 1), kh**2 * err[-1])


# ------------------------------------------------------------------------------ order and limit
def newmark_family_modal(w, v0, h, n_steps, rho_inf):
    """The generalised-alpha recurrence (Chung & Hulbert 1993; rho_inf = 1 is the trapezoidal
    rule) applied to uncoupled modal equations q'' + w^2 q = 0, q(0) = 0, q'(0) = v0, written out
    independently of gebeam: q at the n_steps + 1 step times, (n_steps + 1, modes)."""
    am, af = (2 * rho_inf - 1) / (rho_inf + 1), rho_inf / (rho_inf + 1)
    g = 0.5 + af - am
    b = 0.25 * (g + 0.5) ** 2
    q, v, a, f = np.zeros_like(w), np.array(v0, float), np.zeros_like(w), np.zeros_like(w)
    out = [q.copy()]
    for _ in range(n_steps):
        pred = q + h * v + h * h * (0.5 - b) * a
        # (1 - am) a1 + am a0 = (1 - af) f1 + af f0, f1 = -w^2 (pred + h^2 b a1)
        a1 = (-(1 - af) * w**2 * pred + af * f - am * a) / ((1 - am) + (1 - af) * w**2 * h * h * b)
        q = pred + h * h * b * a1
        v = v + h * ((1 - g) * a + g * a1)
        a, f = a1, -(w**2) * q
        out.append(q.copy())
    return np.array(out)


@pytest.mark.parametrize("integrator, rho_inf", [(Newmark(), 1.0), (GeneralizedAlpha(rho_inf=0.8), 0.8),
                                                 (EnergyMomentum(), 1.0)], ids=["newmark", "generalized_alpha",
                                                                                "energy_momentum"])
def test_linear_vibration_order_and_limit(integrator, rho_inf):
    """Small free vibrations of a 3D cantilever (EI2 = 2 EI1, torsion) started in a mix of its
    first bending modes in each plane and its first torsion mode (w = 3.5, 4.9, 20.3 rad/s),
    amplitude A = 1e-6 L each, over the first period T0 of the slowest.

    - The limit: against the closed-form modal solution of the same mesh, sum_k V_k c_k sin(w_k t)
      / w_k, the error falls by 4 when the step halves (T0/80 -> T0/160; rate 2 +- 0.1, the next
      term is O((w h)^2) of the leading one, 0.2 for the torsion mode at T0/80, and shifts the
      rate by a fraction of that: measured 1.96), so the scheme converges to the exact motion,
      not only at its own rate.
    - The scheme: the beam's motion equals the textbook recurrence applied to the modal
      equations (generalised-alpha with the same rho_inf; trapezoidal for Newmark, and for the
      midpoint energy-momentum scheme, the same rule on a linear system) to the geometric
      nonlinearity of a motion of amplitude A: relative terms of the order of its strains and
      rotations, bounded by 10 A / L (measured 0.7 A / L).  So each error above is exactly the
      scheme's phase error, (w h)^2 w t / 12 for the trapezoidal rule."""
    from helpers import linear_modes

    sec = gb.Section(EA=1e4, GA1=5e3, GA2=5e3, EI1=1.0, EI2=2.0, GJ=0.5, rhoA=1.0, rhoI=(1e-3, 2e-3, 3e-3))
    model = gb.Model(beams=[gb.Line("beam", (0, 0, 0), (1, 0, 0), n_elements=6, order=2, section=sec,
                                    orientation=(0, 1, 0))], supports=[gb.Clamped("beam.start")])
    n = model.discretize().n_nodes
    w_all, V, free, system = linear_modes(model, np.ones(6 * n, bool))
    kinds = np.arange(6 * n)[free] % 6  # ux uy uz rx ry rz of each free DOF
    share = np.array([[np.sum(V[kinds == j, k] ** 2) / np.sum(V[:, k] ** 2) for j in range(6)] for k in range(3)])
    assert share[0, 4] > 0.5 and share[1, 5] > 0.5 and share[2, 3] > 0.99  # ry-, rz-bending, torsion
    w = w_all[:3]
    Vn = V[:, :3] / np.max(np.abs(V[:, :3]), axis=0)
    A = 1e-6
    c = A * w  # modal velocities: displacement amplitude A for each mode
    T0 = 2 * np.pi / w[0]

    def to_nodes(modal):  # (nt, 3) modal coordinates -> (nt, n, 6) nodal ux..rz
        d = np.zeros((modal.shape[0], 6 * n))
        d[:, free] = modal @ Vn.T
        return d.reshape(-1, n, 6)

    errs = []
    for m in (80, 160):
        h = T0 / m
        st = system.initial_state()
        vel = np.zeros(6 * n)
        vel[free] = Vn @ c
        st.v[:], st.W[:] = vel.reshape(n, 6)[:, :3], vel.reshape(n, 6)[:, 3:]
        r = gb.solve_dynamic(model, t_end=m * h, dt=h, integrator=integrator, initial_state=st, sections=False,
                             max_cuts=0)
        rot = so3.rotvec_from_quat(so3.quat_mul(r.q, so3.quat_conj(r.Q0[None])))
        d = np.concatenate([r.u, rot], axis=2)
        exact = to_nodes(np.sin(np.outer(r.t, w)) * (c / w))
        scale = np.max(np.abs(exact))
        errs.append(np.max(np.abs(d - exact)) / scale)
        discrete = to_nodes(newmark_family_modal(w, c, h, m, rho_inf))
        assert np.max(np.abs(d - discrete)) / scale <= 10 * A, np.max(np.abs(d - discrete)) / scale
    assert abs(np.log2(errs[0] / errs[1]) - 2.0) <= 0.1, errs
