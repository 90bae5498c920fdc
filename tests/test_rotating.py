"""Rotating beams (gebeam.rotating): steady state, operators, modes and the Campbell diagram."""

from __future__ import annotations

import numpy as np
import pytest

import gebeam as gb
from gebeam import so3
from gebeam.integrators import EnergyMomentum
from gebeam.rotating import RotatingFrame, Rotation, blade, campbell, per_rev_lines, rotating_modes, steady_state
from gebeam.system import System

# Rotating uniform cantilever, hub radius 0, Euler-Bernoulli: non-dimensional flap frequencies
# omega sqrt(m L^4 / EI) of the first two modes against the non-dimensional rotation speed
# lambda = Omega sqrt(m L^4 / EI).  Hodges, D. H. & Rutkowski, M. J. (1981), "Free-vibration
# analysis of rotating beams by a variable-order finite-element method", AIAA J. 19(11),
# 1459-1466, Table 1 (the same values as Wright, Smith, Thresher & Wang 1982, J. Appl. Mech. 49,
# 197-202, by Frobenius series).
FLAP_TABLE = {
    0: (3.5160, 22.0345), 1: (3.6816, 22.1810), 2: (4.1373, 22.6149), 3: (4.7973, 23.3203),
    4: (5.5850, 24.2734), 5: (6.4495, 25.4461), 6: (7.3604, 26.8091), 7: (8.2996, 28.3341),
    8: (9.2568, 29.9954), 9: (10.2257, 31.7705), 10: (11.2023, 33.6404), 11: (12.1843, 35.5890),
    12: (13.1702, 37.6031),
}


def rotor(n=12, EA=1e7, rhoI=1e-8, hub_radius=0.0, precone=0.0):
    sec = gb.Section(EA=EA, GA1=EA, GA2=EA, EI1=1.0, EI2=1.0, GJ=1.0, rhoA=1.0, rhoI=(rhoI, rhoI, 2 * rhoI))
    b = blade("blade", length=1.0, hub_radius=hub_radius, precone=precone, n_elements=n, order=2, section=sec)
    return gb.Model(beams=[b], supports=[gb.Clamped("blade.start")])


def flap_lag(m):
    """Split modes into flap (out of the plane of rotation, uz) and lead-lag (in plane, uy)."""
    z = np.abs(m.shapes[:, :, 2]).max(axis=1)
    y = np.abs(m.shapes[:, :, 1]).max(axis=1)
    return m.omega[z > y], m.omega[y > z]


def test_rotating_cantilever_against_the_published_table():
    """Campbell sweep over lambda = 0..12: flap modes 1 and 2 against Hodges & Rutkowski; lead-lag
    against the exact relation of the uniform beam, omega_lag^2 = omega_flap^2 - Omega^2 (its
    in-plane equation is the flap one plus the spin softening -m Omega^2 v; the Coriolis coupling
    with extension is of relative size m Omega^2 L^2 / EA = 1.4e-5 here)."""
    speeds = np.array(sorted(FLAP_TABLE), float)
    sw = campbell(rotor(), Rotation(speed=1.0), speeds, n_modes=4)
    assert sw.parameter_name == "rotation_speed" and sw.eigenvalues.shape == (speeds.size, 4)
    for k, lam in enumerate(speeds):
        m = sw.points[k]
        flap, lag = flap_lag(m)
        table = np.array(FLAP_TABLE[int(lam)])
        # the table's 5 digits (rounding 5e-5 / 3.5 = 1.4e-5) and 12 quadratic elements' h^4
        # error (3e-5 on mode 2): 6e-5
        assert np.allclose(flap, table, rtol=6e-5), (lam, flap, table)
        assert np.allclose(lag, np.sqrt(flap**2 - lam**2), rtol=2e-5), (lam, lag)
        assert np.allclose(m.damping_ratio, 0.0, atol=1e-9)  # gyroscopic: no damping
    # tracked by MAC: each column keeps its mode; the lowest column is the first lag mode
    # throughout (it stays lowest), the second the first flap mode
    assert np.all(sw.mac[2:, :2] > 0.99)  # (at lambda = 0 flap and lag share a frequency: any basis)
    assert np.allclose(sw.omega[:, 1], [FLAP_TABLE[int(s)][0] for s in speeds], rtol=6e-5)
    lines = per_rev_lines(speeds, (1, 2))
    assert np.allclose(lines["2P"], 2 * speeds / (2 * np.pi))


def test_frame_operators_equal_finite_differences_of_the_rotating_residual():
    """K_frame and C_frame against central differences of the rotating frame's dynamic inertial
    terms (the module's formulas): a deformed blade with a hub radius, precone, a large rotary
    inertia (the propeller moment and the gyroscopic blocks count), a tilted rotation axis."""
    model = rotor(n=3, EA=1e3, rhoI=0.05, hub_radius=0.3, precone=0.2)
    model.loads.append(gb.PointLoad("blade.end", force=(0.0, 0.3, 0.5), moment=(0.2, -0.1, 0.3)))
    system = System(model.discretize())
    rot = Rotation(speed=2.5, axis=(0.1, 0.2, 1.0), origin=(0.05, -0.02, 0.0))
    state = gb.solve_static(model).final_state  # some deformed state (not the steady one)
    frame = RotatingFrame(system, rot)
    Om = rot.omega
    J0 = system.disc.J_node
    M = system.mass_matrix

    def inertial(x, q, v, W):
        """The frame's inertial forces (n, 6) at rest accelerations: M (x) (2 Omega x v + Omega x
        (Omega x y)) and R [J Omega_m x W + (W + Omega_m) x J (W + Omega_m)] (J material, A = 0)."""
        R = so3.quat_to_matrix(q)
        J = np.einsum("nji,njk,nkl->nil", R, np.einsum("nij,njk,nlk->nil", R, J0, R), R)  # R^T Js R
        f = np.zeros((x.shape[0], 6))
        y = x - np.asarray(rot.origin)
        f[:, :3] = M @ (2 * np.cross(Om, v) + np.cross(Om, np.cross(Om, y)))
        Om_m = np.einsum("nji,j->ni", R, Om)
        Wa = W + Om_m
        mat = np.einsum("nij,nj->ni", J, np.cross(Om_m, W)) + np.cross(Wa, np.einsum("nij,nj->ni", J, Wa))
        f[:, 3:] = np.einsum("nij,nj->ni", R, mat)
        f[system.fixed_by_node] = 0.0
        return f.reshape(-1)

    n = system.n_nodes
    zero = np.zeros((n, 3))
    assert np.allclose(inertial(state.x, state.q, zero, zero), frame.forces(state).reshape(-1), atol=1e-13)
    eps = 1e-6
    Kfd = np.zeros((6 * n, 6 * n))
    Cfd = np.zeros((6 * n, 6 * n))
    R = so3.quat_to_matrix(state.q)
    for j in range(6 * n):
        f = []
        g = []
        for s in (1.0, -1.0):
            st = state.copy()
            dx = np.zeros((n, 6))
            dx.reshape(-1)[j] = s * eps
            system.update(st, dx)
            f.append(inertial(st.x, st.q, zero, zero))
            v = dx[:, :3]  # a velocity along the increment: v = x', W = R^T theta'
            W = np.einsum("nji,nj->ni", R, dx[:, 3:])
            g.append(inertial(state.x, state.q, v, W))
        Kfd[:, j] = (f[0] - f[1]) / (2 * eps)
        Cfd[:, j] = (g[0] - g[1]) / (2 * eps)
    K = frame.stiffness(state).tocsr().toarray()
    C = frame.gyroscopic(state).tocsr().toarray()
    free = ~system.fixed_by_node.reshape(-1)
    Kfd, Cfd = Kfd[np.ix_(free, free)], Cfd[np.ix_(free, free)]
    # central differences: truncation eps^2 |f'''| ~ 1e-12, round-off eps_mach |f| / eps ~ 1e-10
    assert np.abs(K[np.ix_(free, free)] - Kfd).max() <= 1e-7 * np.abs(Kfd).max()
    assert np.abs(C[np.ix_(free, free)] - Cfd).max() <= 1e-7 * np.abs(Cfd).max()
    assert np.abs(Kfd).max() > 0.5 and np.abs(Cfd).max() > 0.5  # neither is trivial


def test_steady_state_stretch_and_condensed_elements():
    """The centrifugal stretch of the blade: the root tension m Omega^2 (R_h L + L^2 / 2), exact
    for the linear field (here EA is low, so the stretch itself feeds back: checked against
    the integral of T(s) = m Omega^2 int_s^L (R_h + s'(1 + eps)) ds' to the strain's order);
    and the condensed interior nodes (40 quadratic elements) give the same modes as the band."""
    model = rotor(n=8, EA=1e4, hub_radius=0.5)
    system = System(model.discretize())
    speed = 10.0
    st = steady_state(system, Rotation(speed=speed))
    tip = st.x[system.disc.nodes("blade.end")[0], 0] - 1.5
    # linear theory: u(L) = m Omega^2 / EA int_0^L (R_h (L - s) + (L^2 - s^2) / 2) ds
    u_lin = speed**2 / 1e4 * (0.5 * 0.5 + 1.0 / 3.0)
    assert abs(tip - u_lin) < 2e-2 * u_lin  # the stretch's feedback is (Omega^2 L^2 / EA) = 1%
    assert tip > u_lin  # and it stretches further
    big = rotor(n=40, EA=1e5)  # (EA 1e7 would leave eps |K| / |M| = 5e-7 on the eigenvalues)
    s_band, s_cond = System(big.discretize(), condense=False), System(big.discretize(), condense=True)
    assert any(s_cond.condensed)
    w = [rotating_modes(big, Rotation(speed=5.0), 4, system=s).omega for s in (s_band, s_cond)]
    assert np.allclose(w[0], w[1], rtol=1e-8)


@pytest.mark.slow
def test_rotating_modes_equal_a_transient_run_in_the_inertial_frame():
    """The blade spinning at lambda = 6, run in the inertial frame by gebeam's energy-momentum
    scheme (the root turned by a prescribed rotation Omega t), started from the steady state with
    a small flap push: the flap motion (along the axis, the same in both frames) oscillates at the
    rotating modes' flap frequency, with the midpoint rule's shift (2 / h) arctan(omega h / 2).
    (Newmark on SO(3) is not used: on this spinning blade its energy grows until Newton fails
    after about two revolutions, at h = 0.01 and 0.0107 alike; generalised-alpha and
    energy-momentum run it.)"""
    speed = 6.0
    model = rotor(n=6)
    m = rotating_modes(model, Rotation(speed=speed), 2)
    k = int(np.argmax(np.abs(m.shapes[:2, :, 2]).max(axis=1)))  # the flap mode
    w = m.omega[k]
    assert abs(w - 7.3604) < 1e-3 * 7.3604
    T_end = 12 * 2 * np.pi / w
    run_model = gb.Model(beams=model.beams, supports=[gb.Support("blade.start", ("ux", "uy", "uz"))],
                         prescribed=[gb.PrescribedRotation("blade.start", (0, 0, 1),
                                                           gb.Ramp(t1=T_end, value=speed * T_end))])
    system = System(run_model.discretize())
    start = steady_state(System(model.discretize()), Rotation(speed=speed)).copy()
    Om = np.array([0.0, 0.0, speed])
    start.v[:] = np.cross(Om, start.x)
    start.W[:] = np.einsum("nji,j->ni", so3.quat_to_matrix(start.q), Om)
    system.update(start, 1e-4 * m.shape(k).real)
    h = 2 * np.pi / w / 64
    run = gb.solve_dynamic(run_model, T_end, h, EnergyMomentum(), initial_state=start, sections=False)
    z = run.history("blade.end", "uz")
    z = (z - z.mean()) * np.hanning(z.size)
    nfft = 64 * z.size
    spec = np.abs(np.fft.rfft(z, nfft))
    j = int(np.argmax(spec))
    a, b, c = np.log(spec[j - 1:j + 2])
    peak = (j + 0.5 * (a - c) / (a - 2 * b + c)) * 2 * np.pi / (nfft * h)
    predicted = 2 / h * np.arctan(w * h / 2)
    # 12 periods, Hann window, zero-padded: the peak within 3e-4; the discrete rotation of the
    # frame (Omega h = 0.08) changes the centrifugal stiffening by (Omega h)^2 / 12 = 6e-4 of
    # its share
    assert abs(peak - predicted) < 1e-3 * w


def test_bad_rotation_input():
    with pytest.raises(ValueError, match="axis"):
        Rotation(speed=1.0, axis=(0, 0, 0))
    with pytest.raises(ValueError, match="speeds must increase"):
        campbell(rotor(n=2), Rotation(), [2.0, 1.0])
    with pytest.raises(ValueError, match="length"):
        blade("b", length=-1.0)
