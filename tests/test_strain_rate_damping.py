"""Stiffness-proportional (strain-rate) damping, ``Damping(kind="stiffness")``: its consistent
tangent in the dynamics (Newmark, generalised-alpha) and in the modal operators against central
differences of the residual, its objectivity, the damping ratios mu_k omega / 2 of the modal
solver and of a free-decay transient, and the energy balance with the dissipated work."""

import numpy as np
import pytest
from helpers import dense_tangent, fd_tangent, residual_nodes

import gebeam as gb
from gebeam import so3
from gebeam.integrators import EnergyMomentum, GeneralizedAlpha
from gebeam.system import System

rng = np.random.default_rng(7)
C_FULL = np.diag([2e2, 1.5e2, 3e2, 7.0, 5.0, 3.0])  # coupled: no term hides behind symmetry
C_FULL[0, 4] = C_FULL[4, 0] = 4.0
C_FULL[2, 5] = C_FULL[5, 2] = -2.0
SEC = gb.Section(C_full=C_FULL, rhoA=1.3, rhoI=(0.7, 1.1, 1.9))
MU_K = 0.05


def _model(order, curved=False):
    if curved:
        beam = gb.Arc("b", start=(1, 0, 0), center=(0, 0, 0), angle=2.0, normal=(0, 0, 1),
                      n_elements=3, order=order, section=SEC, orientation=(0.2, 0.3, 1.0))
    else:
        beam = gb.Line("b", (0, 0, 0), (1, 0.2, 0.1), n_elements=3, order=order, section=SEC,
                       orientation=(0.3, 0.2, 1.0))
    return gb.Model(beams=[beam], supports=[gb.Clamped("b.start")],
                    damping=[gb.Damping(mu=MU_K, kind="stiffness")])


def _deformed(system, scale=0.3):
    st = system.initial_state()
    for _ in range(3):  # large random multiplicative increments: a history at the Gauss points
        dx = rng.normal(size=(system.n_nodes, 6)) * scale
        dx[system.fixed_by_node] = 0.0
        system.update(st, dx)
    return st


def _moving(system, s0):
    n = system.n_nodes
    s0.v[:] = rng.normal(size=(n, 3))
    s0.a[:] = rng.normal(size=(n, 3))
    s0.W[:] = rng.normal(size=(n, 3)) * 2.0
    s0.A[:] = rng.normal(size=(n, 3))
    return s0


# ------------------------------------------------------------------------------- tangents
# Central differences with eps = 1e-6: truncation ~1e-12, round-off ~1e-10 relative; a missing or
# wrong term of the tangent shows as O(1) relative error.
TOL = 1e-6


@pytest.mark.parametrize("integrator", ["newmark", "generalized_alpha"])
@pytest.mark.parametrize("order,condense,curved", [(1, False, False), (2, False, True), (2, True, False),
                                                   (3, True, True)])
def test_dynamic_tangent_of_the_strain_rate_damping(integrator, order, condense, curved):
    """The damping forces as the integrators see them (velocities from the iterate through the
    integrator's kinematics), at a deformed, moving iterate inside a step: their tangent against
    central differences.  The internal forces are in too (a well-scaled sum); the inertia, whose
    O(1/h^2) would hide the damping, is left out here and checked with it below."""
    system = System(_model(order, curved).discretize(), condense=condense)
    s0 = _moving(system, _deformed(system))
    h = 0.05
    st = s0.copy()
    st.t = s0.t + h
    dx = rng.normal(size=(system.n_nodes, 6)) * 0.1
    dx[system.fixed_by_node] = 0.0
    system.update(st, dx)  # an iterate inside the step
    integ = gb.Newmark() if integrator == "newmark" else GeneralizedAlpha(rho_inf=0.6)
    if integrator == "newmark":
        cv = integ.gamma / (integ.beta * h)

        def kin(s):
            return integ._kinematics(s, s0, h)[0]
    else:
        s0.aux["a_alg"], s0.aux["A_alg"] = s0.a.copy(), s0.A.copy()
        am, af, g, b = integ.parameters()
        cv = g / (b * h)

        def kin(s):
            return integ._kinematics(s, s0, h, None)[0]

    def evaluate(s, want_K=False, mu=MU_K):
        D = kin(s)
        system.begin(want_K)
        system.internal(s, want_K)
        if mu:
            system.strain_rate_damping(s, mu, D, cv, 1.0, want_K)
        system.finish()
        return residual_nodes(system)

    evaluate(st, True)
    K = dense_tangent(system)
    Kfd = fd_tangent(system, st, evaluate)
    free = ~system.fixed_by_node.reshape(-1)
    sub = np.ix_(free, free)
    err = np.abs(K[sub] - Kfd[sub]).max() / np.abs(Kfd[sub]).max()
    assert err < TOL, err
    # the damping's share of the tangent is not negligible in this check
    evaluate(st, True, mu=0.0)
    K0 = dense_tangent(system)
    assert np.abs(K - K0)[sub].max() > 1e-2 * np.abs(K)[sub].max()


def test_fused_dynamic_tangent_includes_the_damping():
    """The integrators' assembly (System.internal_inertia, one element sweep plus the damping's
    own) equals the internal forces, the inertia and the damping assembled apart, residual and
    tangent (round-off of sums in another order)."""
    system = System(_model(2).discretize(), condense=True)
    s0 = _moving(system, _deformed(system))
    nm, h = gb.Newmark(), 0.02
    ca, cv = 1.0 / (nm.beta * h * h), nm.gamma / (nm.beta * h)
    st = s0.copy()
    dx = rng.normal(size=(system.n_nodes, 6)) * 0.05
    dx[system.fixed_by_node] = 0.0
    system.update(st, dx)
    D, _ = nm._kinematics(st, s0, h)
    system.begin()
    system.internal_inertia(st, D, ca, cv)
    system.finish()
    fused, r_fused = system.tangent_matrix(), residual_nodes(system)
    system.begin()
    system.internal(st)
    system.inertia(st, D, ca, cv)
    system.finish()
    apart, r_apart = system.tangent_matrix(), residual_nodes(system)
    assert abs(fused - apart).max() <= 1e-12 * abs(fused).max()
    assert np.abs(r_fused - r_apart).max() <= 1e-12 * np.abs(r_fused).max()


def _residual(system, state):
    system.begin(want_K=False)
    system.internal(state, want_K=False)
    system.inertia(state, np.zeros((system.n_nodes, 3, 3)), 0.0, 0.0, want_K=False)
    return system.r[system.node_order].copy()


def test_modal_operators_are_the_jacobians_with_strain_rate_damping():
    """System.stiffness at a moving state (velocities held: the damping stresses turn with the
    section, the rates with the configuration) and System.damping_gyroscopic (dr/d(v, omega)) are
    the Jacobians of the residual, central differences (1e-7 of the largest entry for K, whose
    differences are of a nonlinear function; the residual is linear in v and the damping part of
    C is linear in omega: 1e-8)."""
    system = System(_model(2, curved=True).discretize())
    state = _moving(system, _deformed(system))
    free = ~system.fixed_by_node.reshape(-1)
    sub = np.ix_(free, free)
    K = system.stiffness(state).tocsr().toarray()
    J = np.zeros_like(K)
    for j in np.nonzero(free)[0]:
        cols = []
        for s in (1, -1):
            st = state.copy()
            dx = np.zeros((system.n_nodes, 6))
            dx.reshape(-1)[j] = s * 1e-6
            system.update(st, dx)
            cols.append(_residual(system, st))
        J[:, j] = (cols[0] - cols[1]) / 2e-6
    assert np.abs(K[sub] - J[sub]).max() <= 1e-7 * np.abs(J[sub]).max()
    C = system.damping_gyroscopic(state).tocsr().toarray()
    R = so3.quat_to_matrix(state.q)
    omega = np.einsum("nij,nj->ni", R, state.W)
    JC = np.zeros_like(C)
    eps = 1e-5
    for j in np.nonzero(free)[0]:
        node, k = divmod(j, 6)
        cols = []
        for s in (1, -1):
            st = state.copy()
            e = np.zeros(3)
            e[k % 3] = s * eps
            if k < 3:
                st.v[node] += e
            else:  # a spatial angular velocity increment e at held spatial angular acceleration
                st.W[node] += R[node].T @ e
                st.A[node] -= R[node].T @ np.cross(omega[node], e)
            cols.append(_residual(system, st))
        JC[:, j] = (cols[0] - cols[1]) / (2 * eps)
    assert np.abs(C[sub] - JC[sub]).max() <= 1e-8 * np.abs(JC[sub]).max()


def test_velocity_operator_at_rest_is_mu_k_times_the_material_stiffness():
    """About the unloaded reference the damping operator is exactly mu_k K (Rayleigh's beta K):
    the damping stresses' rates are the strains' (round-off, 1e-12)."""
    model = _model(2, curved=True)
    system = System(model.discretize())
    st = system.initial_state()
    C = system.damping_gyroscopic(st).tocsr()
    K = system.stiffness(st).tocsr()
    free = ~system.fixed_by_node.reshape(-1)
    sub = np.ix_(free, free)
    diff = (C - MU_K * K).toarray()[sub]
    assert np.abs(diff).max() <= 1e-12 * MU_K * abs(K).max()


# ------------------------------------------------------------------------------- objectivity
def test_rigid_motion_has_no_damping_force():
    """A curved, deformed beam spinning and translating rigidly (v = v0 + w x x, the same w at
    every node): the material strain rates are zero, so the damping forces and their power vanish
    (round-off: 1e-12 of what the same angular velocity gives when it varies along the beam)."""
    model = _model(2, curved=True)
    model.supports = []
    system = System(model.discretize())
    st = _deformed(system)
    w = np.array([0.7, -1.3, 2.1])
    v0 = np.array([0.3, 0.1, -0.2])
    st.v[:] = v0 + np.cross(w, st.x)
    st.W[:] = np.einsum("nji,j->ni", so3.quat_to_matrix(st.q), w)  # material W = R^T w
    system.begin(want_K=False)
    power, _, _ = system.strain_rate_damping(st, MU_K, np.zeros((system.n_nodes, 3, 3)), 0.0, 0.0, want_K=False)
    f = np.abs(system.r).max()
    st.W[:] *= np.linspace(0.5, 1.5, system.n_nodes)[:, None]  # not rigid any more
    system.begin(want_K=False)
    power_def, _, _ = system.strain_rate_damping(st, MU_K, np.zeros((system.n_nodes, 3, 3)), 0.0, 0.0,
                                                 want_K=False)
    f_def = np.abs(system.r).max()
    assert f_def > 1e-2 and power_def > 0
    assert f <= 1e-12 * f_def and abs(power) <= 1e-12 * power_def


# ------------------------------------------------------------------------------- damping ratios
# stiff in one bending plane (EI2 = 100 EI1): the two lowest modes are the soft plane's first two
SEC_EB = gb.Section(EA=1e5, GA1=1e5, GA2=1e5, EI1=1.0, EI2=100.0, GJ=1.0, rhoA=1.0, rhoI=1e-6)


def _cantilever(mu_k, n_elements=10):
    return gb.Model(beams=[gb.Line("b", (0, 0, 0), (1, 0, 0), n_elements=n_elements, order=2, section=SEC_EB)],
                    supports=[gb.Clamped("b.start")], damping=[gb.Damping(mu=mu_k, kind="stiffness")])


def test_modal_damping_ratios_are_mu_k_omega_over_two():
    """The quadratic eigenproblem with C = mu_k K (about the reference): every mode keeps its
    undamped frequency |s| = omega and gets zeta = mu_k omega / 2 (Rayleigh's beta K); to the
    eigensolver's tolerance (1e-8 relative)."""
    mu_k = 2e-3
    damped = gb.solve_modal(_cantilever(mu_k), 6)
    undamped = gb.solve_modal(_cantilever(0.0), 6)
    assert np.allclose(damped.omega, undamped.omega, rtol=1e-8, atol=0)
    assert np.allclose(damped.damping_ratio, 0.5 * mu_k * undamped.omega, rtol=1e-8, atol=0)
    assert damped.damping_ratio[1] > 5 * damped.damping_ratio[0]  # omega_2 / omega_1 = 6.27 (soft plane)


def _peaks(t, y):
    """Times and values of the local maxima of a sampled signal, refined by the parabola through
    each maximum and its neighbours."""
    k = np.nonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]))[0] + 1
    y0, y1, y2 = y[k - 1], y[k], y[k + 1]
    d = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    return t[k] + d * (t[1] - t[0]), y1 - 0.25 * (y0 - y2) * d


@pytest.mark.parametrize("integrator", ["newmark", "generalized_alpha"])
def test_free_decay_logarithmic_decrement(integrator):
    """A cantilever released from the sum of its first two mode shapes (small: linear regime)
    decays freely; the modal coordinates q_k = phi_k^T M u of the transient (the two modes apart)
    decay with the logarithmic decrement of zeta_k = mu_k omega_k / 2.  Trapezoidal Newmark
    (generalised-alpha with rho_inf = 1) approximates the step's decay exp(s h) by its Pade (1,1)
    form, whose error in the decay rate is O((omega h)^2 / 12): with omega_2 h = 0.055 that is 3e-4
    of zeta; the peak refinement by parabolas errs by O((omega h)^2) of the amplitude, equal at
    every peak, which cancels in the ratios.  Tolerance 2e-3 relative."""
    mu_k = 2e-3
    model = _cantilever(mu_k)
    system = System(model.discretize())
    st0 = system.initial_state()
    ref = gb.solve_modal(model, 2)
    phi = ref.shapes.real  # mass-normalised
    st = st0.copy()
    system.update(st, 1e-4 * (phi[0] + phi[1]))
    integ = gb.Newmark() if integrator == "newmark" else GeneralizedAlpha(rho_inf=1.0)
    dt = 0.0025
    res = gb.solve_dynamic(model, t_end=4.0, dt=dt, integrator=integ, initial_state=st, sections=False)
    M = system.mass(st0).tocsr()
    u = np.zeros((res.t.size, system.n_nodes, 6))
    u[:, :, :3] = res.x - system.disc.X[None]
    u[:, :, 3:] = so3.rotvec_from_quat(so3.quat_mul(res.data["q"], so3.quat_conj(res.Q0)[None]))
    for k in range(2):
        qk = (u.reshape(res.t.size, -1) @ (M @ phi[k].reshape(-1)))
        tp, yp = _peaks(res.t, qk)
        n = min(yp.size - 1, 6)
        delta = np.log(yp[0] / yp[n]) / n
        zeta = delta / np.sqrt(4 * np.pi**2 + delta**2)
        assert zeta == pytest.approx(0.5 * mu_k * ref.omega[k], rel=2e-3), (k, zeta, 0.5 * mu_k * ref.omega[k])
        # and the damped period
        assert np.mean(np.diff(tp[:n + 1])) == pytest.approx(2 * np.pi / ref.omega_damped[k], rel=2e-3)
    # energy balance: in the linear regime the trapezoidal sums are exact (E + W_damp = E0 to the
    # Newton tolerance), and the damping took most of the energy
    E = res.kinetic_energy + res.strain_energy
    assert res.damping_work[-1] > 0.5 * E[0]
    assert np.max(np.abs(E + res.damping_work - E[0])) < 1e-6 * E[0]


def _released(mu_k):
    """A cantilever bent by a tip load to a tip deflection of 30% of its length, then released."""
    model = _cantilever(mu_k, n_elements=8)
    static = gb.solve_static(gb.Model(beams=model.beams, supports=model.supports,
                                      loads=[gb.PointLoad("b.end", force=(0, 0, -1.2))]), n_steps=3)
    return model, static


def test_energy_balance_with_strain_rate_damping_at_large_deflection():
    """Free vibration from a large deflection (geometrically nonlinear): kinetic + strain energy +
    the dissipated work the results report = the initial energy, to Newmark's truncation error,
    which is of second order: the gap falls at least as h^1.8 from h = 0.01 to 0.005 (measured:
    1.7e-4, 2.1e-5, rate 3.1; 4.1e-6 at h = 0.0025, rate 2.3), while the damping takes 22% of the
    energy (a damping work miscounted by a percent would leave a gap of 2e-3)."""
    model, static = _released(0.01)
    assert np.abs(static.final_state.x[:, 2]).max() > 0.25  # the soft plane (EI1)
    gaps = []
    for h in (0.01, 0.005):
        r = gb.solve_dynamic(model, t_end=2.0, dt=h, initial_state=static, sections=False)
        E = r.kinetic_energy + r.strain_energy
        assert r.damping_work[-1] > 0.2 * E[0]
        gaps.append(np.max(np.abs(E + r.damping_work - E[0])) / E[0])
    assert np.log2(gaps[0] / gaps[1]) >= 1.8 and gaps[1] < 1e-4, gaps


def test_energy_momentum_refuses_strain_rate_damping():
    model, static = _released(0.01)
    with pytest.raises(ValueError, match="energy_momentum does not take stiffness-proportional"):
        gb.solve_dynamic(model, t_end=0.1, dt=0.05, initial_state=static, integrator=EnergyMomentum())



# ------------------------------------------------------------------------------- model file
MODEL = """\
schema_version = 1

[sections.s]
EA = 1e5
GA1 = 1e5
GA2 = 1e5
EI1 = 1.0
EI2 = 100.0
GJ = 1.0
rhoA = 1.0
rhoI = 1e-6

[[beams]]
name = "b"
type = "line"
start = [0.0, 0.0, 0.0]
end = [1.0, 0.0, 0.0]
n_elements = 6
order = 2
section = "s"

[[supports]]
nodes = "b.start"
dofs = "all"

[[damping]]
kind = "stiffness"
mu = 0.002

[analysis]
kind = "modal"
[analysis.modal]
n_modes = 2
"""


def test_model_file_key_and_its_errors(tmp_path, capsys):
    """``[[damping]] kind = "stiffness"`` in a model file gives the modal solver the damping
    ratios mu omega / 2 (1e-8); a negative coefficient, an unknown kind and the energy-momentum
    integrator are user errors: exit 2, one line naming the file and the key, nothing written."""
    from gebeam.cli import main
    from gebeam.io.model_file import ModelFileError, loads_model

    model, analysis = loads_model(MODEL, "m.toml")
    assert model.damping[0].kind == "stiffness" and model.damping[0].mu == 0.002
    m = gb.solve_modal(model, 2)
    assert np.allclose(m.damping_ratio, 0.001 * m.omega, rtol=1e-8, atol=0)
    em = MODEL.replace('kind = "modal"\n[analysis.modal]\nn_modes = 2',
                       'kind = "dynamic"\nt_end = 0.1\ndt = 0.01\nintegrator = "energy_momentum"')
    cases = [(MODEL.replace("mu = 0.002", "mu = -0.002"), "damping[0].mu: must be >= 0, got -0.002"),
             (MODEL.replace('kind = "stiffness"', 'kind = "stifness"'), "damping[0].kind: 'stifness' is not one of"),
             (em, "damping[0].kind: \"stiffness\" (strain-rate damping) is not available with the energy_momentum")]
    for k, (text, expected) in enumerate(cases):
        with pytest.raises(ModelFileError) as exc:
            loads_model(text, "m.toml")
        assert str(exc.value).startswith("m.toml: " + expected), str(exc.value)
        path = tmp_path / f"bad{k}.toml"
        path.write_text(text)
        capsys.readouterr()
        code = main(["run", str(path)])
        out, err = capsys.readouterr()
        assert code == 2 and "Traceback" not in err + out and len(err.strip().splitlines()) == 1, (code, err)
        assert expected in err
        assert not (tmp_path / f"bad{k}.h5").exists()
