"""Transient runs in a rotating frame (gebeam.rotating.solve_dynamic): the frame's terms' tangent
against central differences, the run against the inertial run of the same beam driven by a
prescribed hub rotation, the frequencies of small oscillations about the steady state against the
rotating modes (Coriolis coupling), and the energy balance of the relative motion."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import dense_tangent, fd_tangent, residual_nodes

import gebeam as gb
from gebeam import so3
from gebeam.integrators import EnergyMomentum, GeneralizedAlpha
from gebeam.rotating import RotatingFrame, Rotation, blade, rotating_modes, solve_dynamic
from gebeam.system import System

rng = np.random.default_rng(11)


def rotor(n=6, EA=1e5, rhoI=1e-3, hub_radius=0.0, precone=0.0, order=2):
    sec = gb.Section(EA=EA, GA1=EA, GA2=EA, EI1=1.0, EI2=1.5, GJ=1.0, rhoA=1.0, rhoI=(rhoI, 2 * rhoI, 3 * rhoI))
    b = blade("blade", length=1.0, hub_radius=hub_radius, precone=precone, n_elements=n, order=order, section=sec)
    return gb.Model(beams=[b], supports=[gb.Clamped("blade.start")])


@pytest.mark.parametrize("integrator", ["newmark", "generalized_alpha"])
@pytest.mark.parametrize("order,condense", [(1, False), (2, True)])
def test_frame_tangent_in_the_dynamics(integrator, order, condense):
    """The frame's forces as the integrators assemble them (the velocities from the iterate by the
    integrator's kinematics) at a deformed, moving iterate inside a step, about a tilted axis off
    the origin: their tangent against central differences (eps 1e-6: truncation 1e-12, round-off
    1e-10 relative; a wrong term shows as O(1)); the frame's terms alone (beside the inertia's
    1/h^2 they would hide)."""
    model = rotor(n=3, EA=1e3, rhoI=0.05, hub_radius=0.3, precone=0.2, order=order)
    system = System(model.discretize(), condense=condense)
    system.frame = RotatingFrame(system, Rotation(speed=2.5, axis=(0.1, 0.2, 1.0), origin=(0.05, -0.02, 0.0)))
    n = system.n_nodes
    s0 = system.initial_state()
    for _ in range(2):
        dx = rng.normal(size=(n, 6)) * 0.2
        dx[system.fixed_by_node] = 0.0
        system.update(s0, dx)
    s0.v[:], s0.a[:] = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    s0.W[:], s0.A[:] = 2.0 * rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    h = 0.05
    st = s0.copy()
    st.t = s0.t + h
    dx = rng.normal(size=(n, 6)) * 0.1
    dx[system.fixed_by_node] = 0.0
    system.update(st, dx)
    if integrator == "newmark":
        integ = gb.Newmark()
        cv = integ.gamma / (integ.beta * h)

        def kin(s):
            return integ._kinematics(s, s0, h)[0]
    else:
        integ = GeneralizedAlpha(rho_inf=0.7)
        s0.aux["a_alg"], s0.aux["A_alg"] = s0.a.copy(), s0.A.copy()
        _, _, g, b = integ.parameters()
        cv = g / (b * h)

        def kin(s):
            return integ._kinematics(s, s0, h, None)[0]

    def evaluate(s, want_K=False):
        D = kin(s)
        system.begin(want_K)
        system.tangent_for_adding()
        system.frame.add_to_assembly(s, want_K, D, cv)
        system.finish()
        return residual_nodes(system)

    evaluate(st, True)
    K = dense_tangent(system)
    Kfd = fd_tangent(system, st, evaluate)
    free = ~system.fixed_by_node.reshape(-1)
    sub = np.ix_(free, free)
    assert np.abs(Kfd[sub]).max() > 1.0  # not trivial
    assert np.abs(K[sub] - Kfd[sub]).max() <= 1e-6 * np.abs(Kfd[sub]).max()


def _inertial_run(model, speed, t_end, h):
    """The blade in the inertial frame: its root (on the axis) turned by psi = speed t, started
    spinning rigidly at that speed (generalised-alpha, rho_inf = 1: the trapezoidal rule)."""
    run_model = gb.Model(beams=model.beams, supports=[gb.Support("blade.start", ("ux", "uy", "uz"))],
                         prescribed=[gb.PrescribedRotation("blade.start", (0, 0, 1),
                                                           gb.Ramp(t1=t_end, value=speed * t_end))],
                         initial=[gb.InitialVelocity("all", omega=(0, 0, speed))])
    return gb.solve_dynamic(run_model, t_end, h, GeneralizedAlpha(rho_inf=1.0), sections=False)


def test_rotating_frame_run_equals_the_inertial_run_driven_by_the_hub():
    """A coned blade (precone 0.15 rad, rotary inertia) spun up suddenly: released undeformed at the
    speed Omega (lambda = 5), the centrifugal loads set it flapping and stretching about its steady
    state.  Run in the rotating frame (from the reference, at rest in it), and in the inertial frame
    with the root turned by Omega t: the inertial positions and section rotations, taken into the
    rotating frame, equal the rotating run's.  Both are second-order schemes, but different ones
    (the inertial run turns the blade by Omega h per step), so they agree to O(h^2): the largest
    difference over half a revolution, relative to the largest deflection, falls by 4 when h is
    halved (rate 2 +- 0.3), and is below 2e-3 at h = T/400."""
    speed = 5.0
    model = rotor(n=6, precone=0.15)
    t_end = np.pi / speed  # half a revolution
    errs = []
    for h in (t_end / 100, t_end / 200):
        sys_rot = System(model.discretize())
        rot = solve_dynamic(model, Rotation(speed=speed), t_end, h, GeneralizedAlpha(rho_inf=1.0),
                            initial_state=sys_rot.initial_state(), sections=False)
        ine = _inertial_run(model, speed, t_end, h)
        t = rot.t
        assert np.allclose(t, ine.t)
        Rz = so3.quat_to_matrix(so3.quat_from_rotvec(np.outer(-speed * t, [0, 0, 1])))  # inertial -> frame
        x_back = np.einsum("tij,tnj->tni", Rz, ine.data["x"])
        q_back = so3.quat_mul(so3.quat_from_rotvec(np.outer(-speed * t, [0, 0, 1]))[:, None], ine.data["q"])
        X = model.discretize().X
        defl = np.abs(rot.data["x"] - X[None]).max()
        assert defl > 0.05  # it really deflects
        ex = np.abs(x_back - rot.data["x"]).max() / defl
        # rotation difference angle between the two section frames
        dq = so3.quat_mul(q_back, so3.quat_conj(rot.data["q"]))
        er = np.abs(so3.rotvec_from_quat(dq)).max()
        errs.append(max(ex, er / defl))
    rate = np.log2(errs[0] / errs[1])
    assert abs(rate - 2.0) <= 0.3, errs
    assert errs[1] < 2e-3, errs


def _peak(z, h):
    """The frequency (rad/s) of the largest peak of the spectrum of z: Hann window, zero padded,
    the peak refined by the parabola through the log magnitudes."""
    z = (z - z.mean()) * np.hanning(z.size)
    nfft = 64 * z.size
    spec = np.abs(np.fft.rfft(z, nfft))
    j = int(np.argmax(spec))
    a, b, c = np.log(spec[j - 1:j + 2])
    return (j + 0.5 * (a - c) / (a - 2 * b + c)) * 2 * np.pi / (nfft * h)


def test_small_oscillations_about_the_steady_state_have_the_rotating_modes_frequencies():
    """A soft blade (EA L^2 / EI = 1e3) with a hub radius and precone (Coriolis couples flap, lag
    and stretch) at lambda = 6, pushed from its steady state along the real part of a rotating
    mode's shape, oscillates in the rotating frame (Newmark) at that mode's frequency, with the
    trapezoidal rule's shift (2/h) arctan(omega h / 2): the flap mode (uz at the tip) and the
    lead-lag mode (uy).  12 periods, Hann window, zero-padded FFT: the peak within 3e-4 of the
    frequency; tolerance 1e-3.  The modes without the Coriolis coupling (C_frame left out) are
    0.7% (flap) and 3.7% (lag) off these, so the runs see it."""
    from gebeam.modal import modes_of_operators
    from gebeam.rotating import steady_state

    speed = 6.0
    model = rotor(n=6, EA=1e3, hub_radius=0.2, precone=0.3)
    m = rotating_modes(model, Rotation(speed=speed), 2)
    system = System(model.discretize())
    st = steady_state(system, Rotation(speed=speed))
    frame = RotatingFrame(system, Rotation(speed=speed))
    no_coriolis = modes_of_operators(system, st, system.stiffness(st) + frame.stiffness(st), None,
                                     system.mass(st), 2)
    for comp in ("uz", "uy"):
        k = int(np.argmax(np.abs(m.shapes[:2, :, "xyz".index(comp[1])]).max(axis=1)))
        w = m.omega[k]
        assert np.abs(no_coriolis.omega - w).min() > 5e-3 * w
        h = 2 * np.pi / w / 64
        shape = m.shape(k).real
        run = solve_dynamic(model, Rotation(speed=speed), 12 * 2 * np.pi / w, h,
                            perturbation=1e-4 * shape / np.abs(shape).max(), sections=False)
        peak = _peak(run.history("blade.end", comp), h)
        assert abs(peak - 2 / h * np.arctan(w * h / 2)) < 1e-3 * w, (comp, peak, w)


def test_energy_balance_of_the_relative_motion():
    """Kinetic + strain energy of the relative motion = the work of the frame's inertial forces
    (the reported external work; Coriolis does none): the spun-up coned blade, the trapezoidal
    rule (generalised-alpha, rho_inf = 1) balances to its truncation error, second order (the gap
    falls by at least 3 when h is halved) and below 1e-3 of the energy at h = T/200."""
    speed = 5.0
    model = rotor(n=6, precone=0.15)
    t_end = np.pi / speed
    gaps = []
    for h in (t_end / 100, t_end / 200):
        system = System(model.discretize())
        r = solve_dynamic(model, Rotation(speed=speed), t_end, h, GeneralizedAlpha(rho_inf=1.0),
                          initial_state=system.initial_state(), sections=False)
        E = r.kinetic_energy + r.strain_energy
        assert r.external_work.max() > 0.5 * E.max()
        gaps.append(np.abs(E - E[0] - r.external_work + r.damping_work).max() / E.max())
    assert gaps[0] / gaps[1] > 3 and gaps[1] < 1e-3, gaps


def test_rotating_run_input_errors():
    model = rotor(n=2)
    with pytest.raises(ValueError, match="energy_momentum does not run in a rotating frame"):
        solve_dynamic(model, Rotation(speed=1.0), 0.1, 0.05, EnergyMomentum())


ROTOR_FILE = """\
schema_version = 1

[sections.s]
EA = 1e5
GA1 = 1e5
GA2 = 1e5
EI1 = 1.0
EI2 = 1.5
GJ = 1.0
rhoA = 1.0
rhoI = [1e-3, 2e-3, 3e-3]

[[beams]]
name = "blade"
type = "line"
start = [0.2, 0.0, 0.0]
end = [1.2, 0.0, 0.1]
n_elements = 4
order = 2
section = "s"

[[supports]]
nodes = "blade.start"
dofs = "all"

[[loads]]
type = "point"
nodes = "blade.end"
force = [0.0, 0.0, 0.5]
amplitude = {type = "rectangular", t0 = 0.0, t1 = 0.2}

[analysis]
kind = "dynamic"
t_end = 0.6
dt = 0.02
rotation_speed = 5.0
"""


def test_rotating_run_from_a_model_file_and_its_exact_restart(tmp_path):
    """``rotation_speed`` in [analysis] makes the dynamic run one in the rotating frame (from its
    steady state, here pushed by a tip pulse fixed in the frame): the same run as
    gebeam.rotating.solve_dynamic, bit for bit; the file round-trips; a run stopped half-way and
    resumed from its HDF5 file goes on in the rotating frame, bit for bit the uninterrupted run.
    The key's errors: with another kind, with energy_momentum (exit 2, one line)."""
    pytest.importorskip("h5py")
    from gebeam.cli import main
    from gebeam.io.hdf5 import ResultsWriter, resume
    from gebeam.io.model_file import ModelFileError, dumps_model, loads_model

    model, analysis = loads_model(ROTOR_FILE, "r.toml")
    assert analysis.rotation.speed == 5.0 and analysis.rotation.axis == (0.0, 0.0, 1.0)
    full = gb.run(model, analysis)
    direct = solve_dynamic(model, Rotation(speed=5.0), 0.6, 0.02)
    assert np.array_equal(full.data["x"], direct.data["x"])
    tip = full.history("blade.end", "uz")
    assert np.abs(tip - tip[0]).max() > 1e-3  # it moves
    text = dumps_model(model, analysis)
    assert loads_model(text)[1].rotation == analysis.rotation
    path = tmp_path / "r.h5"
    w = ResultsWriter(path, model_text=ROTOR_FILE, meta={})
    gb.run(model, gb.Analysis(**{**vars(analysis), "t_end": 0.3}), observer=w)
    w.close("completed")
    resumed = resume(path, t_end=0.6)
    try:
        for k in ("x", "q", "v"):
            assert np.array_equal(np.asarray(resumed.data[k]), full.data[k]), k
    finally:
        resumed.close()
    bad = [(ROTOR_FILE.replace('kind = "dynamic"', 'kind = "static"'),
            'analysis.rotation_speed: is for kind = "dynamic"'),
           (ROTOR_FILE.replace("dt = 0.02", 'dt = 0.02\nintegrator = "energy_momentum"'),
            "analysis.rotation_speed: a run in a rotating frame needs newmark or generalized_alpha"),
           (ROTOR_FILE.replace("rotation_speed = 5.0", "rotation_speed = 5.0\nrotation_axis = [0.0, 0.0, 0.0]"),
            "analysis.rotation_axis: must not be the zero vector")]
    for k, (text, expected) in enumerate(bad):
        with pytest.raises(ModelFileError) as exc:
            loads_model(text, "r.toml")
        assert str(exc.value).startswith("r.toml: " + expected), str(exc.value)
        p = tmp_path / f"bad{k}.toml"
        p.write_text(text)
        assert main(["run", str(p)]) == 2
        assert not (tmp_path / f"bad{k}.h5").exists()


def _two_piece_blade(tied: bool):
    """A coned blade of two beams meeting at mid-span: sharing the node there, or each with its own
    node (the outer beam starts 1e-6 further out, so the mesh does not merge them) tied by a Tie
    of all six DOFs."""
    sec = gb.Section(EA=1e3, GA1=1e3, GA2=1e3, EI1=1.0, EI2=1.5, GJ=1.0, rhoA=1.0, rhoI=(1e-3, 2e-3, 3e-3))
    d = np.array([np.cos(0.2), 0.0, np.sin(0.2)])
    r0, mid, tip = 0.2 * d, 0.7 * d, 1.2 * d
    gap = 1e-6 * d if tied else 0.0
    a = gb.Line("a", r0, mid, n_elements=3, order=2, section=sec)
    b = gb.Line("b", mid + gap, tip + gap, n_elements=3, order=2, section=sec)
    return gb.Model(beams=[a, b], supports=[gb.Clamped("a.start")],
                    constraints=[gb.Tie("b.start", "a.end")] if tied else [])


def test_ties_in_the_rotating_analyses():
    """A Tie of all six DOFs is a shared node also in the rotating frame: the steady state, the
    rotating modes (Coriolis coupling, complex) and a rotating-frame transient (a push along the
    first mode) of the tied blade equal the shared-node blade's.  The only difference is the 1e-6
    gap between the tied nodes, an O(1e-6) change of the outer beam's geometry: tolerance 1e-5."""
    rot = Rotation(speed=6.0)
    shared, tied = _two_piece_blade(False), _two_piece_blade(True)
    ms, mt = (rotating_modes(m, rot, 4) for m in (shared, tied))
    assert np.allclose(mt.omega, ms.omega, rtol=1e-5)
    assert np.abs(mt.eigenvalues.real).max() < 1e-8 * mt.omega.max()  # undamped, gyroscopic
    tip_s = ms.info["steady_state"].x[System(shared.discretize()).disc.nodes("b.end")[0]]
    tip_t = mt.info["steady_state"].x[System(tied.discretize()).disc.nodes("b.end")[0]]
    assert np.abs(tip_t - tip_s).max() < 1e-5  # the stretched, coned steady state
    runs = []
    for model, m in ((shared, ms), (tied, mt)):
        shape = m.shape(0).real
        runs.append(solve_dynamic(model, rot, 1.0, 0.02, perturbation=1e-2 * shape / np.abs(shape).max(),
                                  sections=False))
    zs, zt = (np.stack([r.history("b.end", c) for c in ("ux", "uy", "uz")]) for r in runs)
    assert np.abs(zs - zs[:, :1]).max() > 5e-3  # it oscillates
    assert np.abs(zt - zs).max() < 1e-5
