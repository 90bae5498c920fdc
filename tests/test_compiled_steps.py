"""The compiled Newmark step loop (gebeam.fast_march, gebeam.kernels_step.newmark_march) against the
Python path (Newmark.step, newton, StepCheck, Recorder) on the same models: the same steps.

Both paths run the same floating-point operations in the same order on every quantity a state is
made of -- the same element, inertia, load and solve kernels, and the same compiled predictor,
residual measure, increment measure and convergence decisions -- so states, Newton iteration
counts, residuals and step cuts are compared for equality, bit for bit.  What the compiled loop
sums in another order than NumPy's BLAS dot products (the kinetic energy, the work of the loads
and of damping, the energy check) is compared to 1e-12 of its scale: a handful of roundings of
sums of a few dozen terms, each within 1e-16 relative.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import gebeam as gb
import gebeam.solver as solver
from gebeam.examples import EXAMPLES, load_case
from gebeam.fast_march import why_not_compiled
from gebeam.integrators import EnergyMomentum, GeneralizedAlpha
from gebeam.system import System

SEC = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=50.0, EI2=80.0, GJ=40.0, rhoA=1.0, rhoI=(0.02, 0.03, 0.05))
STATE = ("t", "x", "q", "v", "a", "omega", "alpha", "strain_energy", "strain", "stress", "stress_spatial",
         "newton_iterations", "newton_residual", "step_cuts", "substeps", "min_step", "step_time")
SUMS = ("kinetic_energy", "external_work", "damping_work", "linear_momentum", "angular_momentum")


def _both(model, condense=None, **kw):
    """The run through the compiled loop and through the Python path."""
    out = []
    for compiled in (True, False):
        system = System(model.discretize(), condense=condense)
        system.compiled_steps = compiled
        out.append(gb.solve_dynamic(model, system=system, **kw))
    return out


def _same(fast, slow, newmark=True):
    assert fast.info["compiled_steps"] > 0 and slow.info["compiled_steps"] == 0
    for key in STATE:
        if key in slow.data:
            np.testing.assert_array_equal(fast.data[key], slow.data[key], err_msg=key)
    for key in SUMS:
        scale = max(float(np.max(np.abs(slow.data[key]))), 1e-300)
        np.testing.assert_allclose(fast.data[key], slow.data[key], rtol=0, atol=1e-12 * scale, err_msg=key)
    for name in ("x", "q", "v", "a", "W", "A"):
        np.testing.assert_array_equal(getattr(fast.final_state, name), getattr(slow.final_state, name))
    for (Qf, Kf), (Qs, Ks) in zip(fast.final_state.gauss, slow.final_state.gauss):
        np.testing.assert_array_equal(Qf, Qs)
        np.testing.assert_array_equal(Kf, Ks)
    if newmark:
        assert fast.final_state.aux["newmark_start"][0] == slow.final_state.aux["newmark_start"][0]
    assert fast.info["step_cuts"] == slow.info["step_cuts"]
    assert fast.info["rejected_steps"] == slow.info["rejected_steps"]
    # the largest step rotation 2 acos(|q1 . q0|): the 4-term dot summed in another order, its
    # rounding (1e-16) amplified by 1/sin(rot/2) for small rotations (about 100 here)
    assert fast.info["step_check"]["rotation"] == pytest.approx(slow.info["step_check"]["rotation"], abs=1e-12)
    assert fast.info["step_check"]["energy_jump"] == pytest.approx(slow.info["step_check"]["energy_jump"], abs=1e-12)


def _beam(order, n, follower=False, damping=(), free=False, moment=(0.0, 0.0, 0.0)):
    """A 3D cantilever (or a free beam) under a tip force and moment varying in time."""
    beam = gb.Line("b", (0, 0, 0), (1, 0.2, 0.1), n_elements=n, order=order, section=SEC)
    amp = gb.Sine(omega=20.0)
    load = gb.PointLoad("b.end", force=(0.0, 3.0, 2.0), moment=moment, amplitude=amp, follower=follower)
    supports = [] if free else [gb.Clamped("b.start")]
    return gb.Model(beams=[beam], supports=supports, loads=[load], damping=list(damping))


@pytest.mark.parametrize("order, condense", [(1, None), (2, False), (2, True), (3, True)])
def test_dead_load_3d_same_steps(order, condense):
    fast, slow = _both(_beam(order, 4, moment=(0.1, 0.0, 0.05)), condense=condense, t_end=0.2, dt=0.01)
    _same(fast, slow)
    assert np.all(fast.data["newton_iterations"] >= 2)  # Newton iterated at every step


@pytest.mark.parametrize("order", [1, 2])
def test_follower_load_same_steps(order):
    fast, slow = _both(_beam(order, 3, follower=True, moment=(0.0, 0.2, 0.0)), t_end=0.2, dt=0.01,
                       output_every=3)
    _same(fast, slow)


def test_damping_same_steps_and_dissipated_work():
    damping = [gb.Damping(mu=2.0, kind="linear", windows=[(0.05, 0.15)]), gb.Damping(mu=1.0, kind="angular")]
    fast, slow = _both(_beam(2, 3, damping=damping), t_end=0.2, dt=0.01)
    _same(fast, slow)
    assert fast.damping_work[-1] > 0.0


@pytest.mark.parametrize("rho_inf", [0.8, 0.0])
def test_generalized_alpha_same_steps(rho_inf):
    damping = [gb.Damping(mu=1.0, kind="linear"), gb.Damping(mu=0.5, kind="angular", windows=[(0.0, 0.1)])]
    model = _beam(2, 3, follower=True, damping=damping, moment=(0.0, 0.1, 0.1))
    fast, slow = _both(model, t_end=0.2, dt=0.01, integrator=GeneralizedAlpha(rho_inf=rho_inf))
    _same(fast, slow, newmark=False)
    np.testing.assert_array_equal(fast.final_state.aux["a_alg"], slow.final_state.aux["a_alg"])
    np.testing.assert_array_equal(fast.final_state.aux["A_alg"], slow.final_state.aux["A_alg"])


@pytest.mark.parametrize("sections", [True, False])
def test_free_flying_p4_same_steps(sections):
    """Also without section outputs (as a sweep runs P4), where the compiled loop stores the strain
    energy of a step's last evaluation instead of sweeping the elements again."""
    model, analysis = load_case(EXAMPLES["p4_flying_beam"].cases[0])
    fast, slow = _both(model, t_end=3.0, dt=analysis.dt, integrator=analysis.integrator, sections=sections)
    _same(fast, slow)
    assert ("stress" in fast.data) == sections
    # the impulse of the pulse (8 along x on [0, 2.5]) by the trapezoidal rule: 8 (2.5 + h/2)
    assert fast.data["linear_momentum"][-1, 0] == pytest.approx(8.0 * (2.5 + 0.05), rel=1e-9)


def test_failed_full_steps_are_cut_on_the_python_path_as_before():
    """With at most 3 Newton iterations the last full step fails: the compiled loop hands it
    back, the Python path cuts it, and the run is the Python path's, cut for cut."""
    fast, slow = _both(_beam(2, 4, moment=(0.0, 0.0, 0.3)), t_end=0.3, dt=0.05, newton={"max_iter": 3})
    assert slow.data["step_cuts"].tolist() == [0, 0, 0, 0, 0, 1]
    _same(fast, slow)
    assert fast.info["compiled_steps"] == 5


def test_spurious_root_is_rejected_by_the_compiled_loop_too(monkeypatch):
    """The spurious root of issue 21 (tests/test_step_check.py): the compiled loop's step check
    hands the step back and the Python path rejects and cuts it."""
    from test_step_check import _go

    res = _go(38.03)
    assert res.info["compiled_steps"] >= 2  # the steps after the rejected one
    assert res.info["rejected_steps"] >= 1 and res.info["first_rejection"].startswith("t = 38:")
    assert res.data["step_cuts"][0] >= 1


def test_observer_and_progress_see_every_step():
    seen, told = [], []

    class Observer:
        def store(self, recorder, k, state):
            seen.append((k, state.t, float(recorder.data["x"][recorder.slot(k), -1, 1]), float(state.x[-1, 1])))

    model = _beam(1, 3)
    res = gb.solve_dynamic(model, t_end=0.1, dt=0.01, output_every=2, observer=Observer(),
                           progress=lambda t, step, its: told.append((t, step, its)))
    assert res.info["compiled_steps"] == 10
    assert [k for k, *_ in seen] == list(range(6)) and all(a == b for _, _, a, b in seen)
    assert [s for _, s, _ in told] == list(range(1, 11))
    assert [i for *_, i in told] == res.data["newton_iterations"].tolist()


def test_which_models_the_compiled_loop_takes():
    model = _beam(2, 3)
    system = System(model.discretize())
    assert why_not_compiled(system, gb.Newmark(), None) is None
    assert why_not_compiled(system, GeneralizedAlpha(), None) is None
    assert "energy_momentum" in why_not_compiled(system, EnergyMomentum(), None)
    assert "tolerance" in why_not_compiled(system, gb.Newmark(), 1e-4)
    mixed = replace(model, beams=model.beams + [gb.Line("c", (1, 0.2, 0.1), (1, 1, 0.1), n_elements=2, order=1,
                                                          section=SEC)])
    assert "groups" in why_not_compiled(System(mixed.discretize()), gb.Newmark(), None)
    damped = replace(model, damping=[gb.Damping(mu=1e-3, kind="stiffness")])
    assert "stiffness" in why_not_compiled(System(damped.discretize()), gb.Newmark(), None)
    moved = replace(model, prescribed=[gb.PrescribedDisplacement("b.end", "uy", amplitude=gb.Ramp(t1=1.0))])
    assert "prescribed" in why_not_compiled(System(moved.discretize()), gb.Newmark(), None)


def test_restart_from_a_compiled_run_is_exact():
    """A run continued from a stored state and its stepping record (what an HDF5 checkpoint
    keeps, tests/test_hdf5.py) is the run in one go, to the bit."""
    kept = {}

    class Checkpoint:
        def store(self, recorder, k, state):
            if abs(state.t - 0.1) < 1e-12:
                kept.update(state=state.copy(), march=dict(recorder.march))

    model = _beam(2, 3, follower=True)
    whole = gb.solve_dynamic(model, t_end=0.2, dt=0.01, observer=Checkpoint())
    rest = solver.continue_dynamic(model, kept["state"], kept["march"], 0.2, gb.Newmark())
    assert rest.info["compiled_steps"] == 10
    np.testing.assert_array_equal(rest.data["x"], whole.data["x"][-10:])
    np.testing.assert_array_equal(rest.final_state.q, whole.final_state.q)
    np.testing.assert_array_equal(rest.data["external_work"], whole.data["external_work"][-10:])
