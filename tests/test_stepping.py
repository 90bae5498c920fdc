"""Robust time stepping: step cutting on Newton failure, growth back, outputs on the user grid.

The cases are the seed's flexible free-flying beam (P4 with EI = 250, h = 0.5; references.md): it
runs to t = 17 at the user's step, and past it needs cut steps.  The check of the cut
steps is a conservation law that holds for any sequence of Newmark steps: the beam is free and the
loads are off after t = 2.5, so the total linear momentum stays at the impulse the trapezoidal
rule applied, 8 * (2.5 + h/2) = 22 for h = 0.5 (rectangular pulse on at t = 2.5, off after it), to
round-off: every step changes the momentum by a sum of nodal terms of size ~20 that cancel to
~1e-14 of it, a random walk over the run's sub-steps (160 here, with the cut ones): measured
1.2e-12 relative, bound 5e-12.
"""

from __future__ import annotations

import numpy as np
import pytest

import gebeam as gb

H = 0.5


def p4_flexible(EI=250.0, amplitude=None):
    sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=EI, EI2=EI, GJ=EI, rhoA=1.0, rhoI=(10, 10, 20))
    beam = gb.Line("beam", (6, 0, 0), (0, 8, 0), n_elements=5, order=2, section=sec)
    amp = gb.Rectangular(t1=2.5) if amplitude is None else amplitude
    return gb.Model(beams=[beam], loads=[gb.PointLoad("beam.start", force=(8, 0, 0), moment=(0, 0, -80),
                                                      amplitude=amp)])


def _all_finite(res):
    sections = ("strain", "stress", "stress_spatial")  # NaN-padded for mixed element orders
    return all(np.all(np.isfinite(np.asarray(v))) for k, v in res.data.items() if k not in sections)


def _on_grid(res, h=H):
    k = np.rint(res.t / h)
    return np.array_equal(res.t, k * h)  # exactly the user's step times (h = 0.5 is exact in binary)


def test_flexible_p4_at_the_seed_step():
    res = gb.solve_dynamic(p4_flexible(), t_end=10.0, dt=H)
    assert _on_grid(res) and res.n_steps == 21 and _all_finite(res)
    after = res.t >= 2.5 + H
    p = res.linear_momentum[after]
    assert np.allclose(p[:, 0], 8 * (2.5 + H / 2), rtol=5e-12, atol=0)
    assert np.all(np.abs(p[:, 1:]) < 1e-10)
    assert res.data["step_cuts"].shape == (20,) and int(res.info["step_cuts"]) == res.data["step_cuts"].sum()


def test_a_run_that_needs_cut_steps():
    with pytest.raises(gb.ConvergenceError) as err:  # at the user's step it stops near t = 17.5
        gb.solve_dynamic(p4_flexible(), t_end=20.0, dt=H, max_cuts=0)
    assert err.value.time > 10.0
    reports = []
    res = gb.solve_dynamic(p4_flexible(), t_end=20.0, dt=H,
                           progress=lambda t, step, its, dt=None, cuts=0: reports.append((t, step, dt, cuts)))
    cuts = res.data["step_cuts"]
    assert res.info["step_cuts"] == cuts.sum() > 0
    assert _on_grid(res) and res.n_steps == 41 and _all_finite(res)
    assert np.array_equal(res.data["step_time"], H * np.arange(1, 41))
    # a cut step used sub-steps dt / 2**k, a clean one the user's step
    cut = cuts > 0
    assert np.all(res.data["min_step"][cut] < H) and np.all(res.data["substeps"][cut] >= 2)
    assert np.all(res.data["min_step"][~cut] <= H)
    k = np.log2(H / res.data["min_step"])
    assert np.allclose(k, np.rint(k), atol=1e-9, rtol=0)
    assert [r[3] for r in reports] == list(cuts) and [r[2] for r in reports] == list(res.data["min_step"])
    # every sub-step is a proper Newmark step: momentum stays at the applied impulse
    p = res.linear_momentum[res.t >= 2.5 + H]
    assert np.allclose(p[:, 0], 8 * (2.5 + H / 2), rtol=5e-12, atol=0)
    assert np.all(np.abs(p[:, 1:]) < 1e-9)


def test_old_style_progress_still_works():
    seen = []
    gb.solve_dynamic(p4_flexible(), t_end=1.0, dt=H, progress=lambda t, step, its: seen.append(step))
    assert seen == [1, 2]


def test_gives_up_with_a_clear_message_and_keeps_the_converged_steps():
    # at the user's step, the step to t = 17 converges to a root that turns the end node by 1.98 rad
    # (gebeam.solver.StepCheck rejects it; cut steps get past it, tests/test_step_check.py)
    with pytest.raises(gb.ConvergenceError) as err:
        gb.solve_dynamic(p4_flexible(), t_end=20.0, dt=H, max_cuts=0, output_every=2)
    e = err.value
    msg = str(e)
    assert "\n" not in msg and "smallest step 0.5" in msg and "relative residual" in msg and "t = " in msg
    assert "rejected" in msg and "spurious root" in msg
    assert e.step >= 23 and e.time > 11.0 and e.residual > 0 and e.iteration >= 1
    res = e.result
    assert _on_grid(res) and _all_finite(res)
    # the last converged user step is kept even when it is not on the output_every grid
    assert res.t[-1] == H * (e.step - 1)
    assert res.final_state.t == res.t[-1] and res.final_state.is_finite()
    assert np.array_equal(res.t[:-1], 2 * H * np.arange(res.n_steps - 1))


def test_non_finite_loads_stop_the_run_at_the_step_that_produced_them():
    def bad(t):
        return np.nan if t > 0.6 else 1.0

    with pytest.raises(gb.ConvergenceError) as err:
        gb.solve_dynamic(p4_flexible(amplitude=bad), t_end=2.0, dt=H, max_cuts=3)
    res = err.value.result
    assert "not finite" in str(err.value) and err.value.step == 2
    assert np.array_equal(res.t, [0.0, 0.5]) and _all_finite(res)


def test_max_cuts_is_checked():
    with pytest.raises(ValueError, match="max_cuts"):
        gb.solve_dynamic(p4_flexible(), t_end=1.0, dt=H, max_cuts=-1)


def elastica(alpha, L=10.0, EI=100.0):
    """Cantilever under a dead tip load P = alpha EI / L^2; EA, GA = 1e4 EI / L^2 (nearly
    inextensible and unshearable, as the elastica of references.md)."""
    sec = gb.Section(EA=1e6, GA1=1e6, GA2=1e6, EI1=EI, EI2=EI, GJ=EI, rhoA=1.0, rhoI=(1, 1, 2))
    beam = gb.Line("beam", (0, 0, 0), (L, 0, 0), n_elements=10, order=2, section=sec)
    return gb.Model(beams=[beam], supports=[gb.Clamped("beam.start")],
                    loads=[gb.PointLoad("beam.end", force=(0, -alpha * EI / L**2, 0))])


def test_static_load_step_cutting_reaches_the_elastica():
    """alpha = 10 in one load step: Newton from the straight beam fails; the cut load steps reach
    the elastica of references.md (u/L 0.55500, w/L 0.81061, theta 1.43029).  Tolerance 2e-4:
    the table's 5 digits (5e-6), the extensibility P/EA = 1e-5 and the error of 10 quadratic
    elements (~1e-5) with margin."""
    with pytest.raises(gb.ConvergenceError, match="static step 1"):
        gb.solve_static(elastica(10.0), n_steps=1, max_cuts=0)
    res = gb.solve_static(elastica(10.0), n_steps=1)
    assert res.n_steps == 2 and list(res.t) == [0.0, 1.0]  # stored on the user's load factors only
    assert res.info["step_cuts"] == res.data["step_cuts"][0] > 0 and res.data["substeps"][0] > 1
    assert res.data["min_step"][0] < 1.0
    L = 10.0
    assert abs(-res.history("beam.end", "ux")[-1] / L - 0.55500) < 2e-4
    assert abs(-res.history("beam.end", "uy")[-1] / L - 0.81061) < 2e-4
    assert abs(-res.history("beam.end", "rz")[-1] - 1.43029) < 2e-4


@pytest.mark.parametrize("order", [1, 2])
def test_python_calls_of_the_time_stepping_do_not_grow_with_the_mesh(order, monkeypatch):
    """No Python loop over elements, Gauss points or nodes in the time stepping: each call of the
    parts of a Newmark step (kinematics, assembly, loads, solve, update, predictor, storing the
    results) makes the same number of Python-level calls (functions and builtins, counted with
    sys.setprofile) for 40 and 400 elements -- a loop over elements or nodes that called anything
    would add calls per element.  (Whole steps are not compared: two meshes may take different
    Newton paths, e.g. a missed prediction of convergence costs one more evaluation.)  40 and 400
    quadratic elements are both condensed."""
    import gc
    import sys

    from gebeam import integrators, solver
    from gebeam.system import System

    sec = gb.Section(EA=1.57e9, GA1=1.57e9, GA2=1.57e9, EI1=9.82e5, EI2=9.82e5, GJ=9.82e5, rhoA=61.7,
                     rhoI=(3.86e-2, 3.86e-2, 7.72e-2))
    parts = [(System, "internal_inertia"), (System, "external"), (System, "solve"), (System, "update"),
             (System, "begin"), (System, "finish"), (solver.Recorder, "store"), (integrators.Newmark, "_kinematics"),
             (integrators, "predict")]
    counts = {}

    def counted(key, real):
        def run(*args, **kw):
            n = [0]

            def prof(frame, event, arg):
                if event in ("call", "c_call"):
                    n[0] += 1
            outer = sys.getprofile()  # a part called inside another (store's begin): counted apart
            sys.setprofile(prof)
            try:
                return real(*args, **kw)
            finally:
                sys.setprofile(outer)
                counts.setdefault(key, set()).add(n[0])
        return run

    per_mesh = []
    for n in (40, 40, 400):  # the first run compiles (or loads) the kernels
        counts = {}
        with monkeypatch.context() as mp:
            for owner, name in parts:
                mp.setattr(owner, name, counted(name, getattr(owner, name)))
            beam = gb.Line("beam", (0, 0, 0), (10, 0, 0), n_elements=n, order=order, section=sec)
            model = gb.Model(beams=[beam], supports=[gb.Clamped("beam.start")],
                             loads=[gb.PointLoad("beam.end", force=(0, 1e4, 0), amplitude=gb.Sine(omega=2.0))])
            # no garbage collection while counting: the finalizers of earlier tests' garbage (collected
            # whenever the collector happens to run) made one store call count 4 calls more in CI
            gc.collect()
            gc.disable()
            try:
                system = System(model.discretize())
                system.compiled_steps = False  # the Python path's parts (the compiled loop makes none)
                gb.solve_dynamic(model, t_end=0.04, dt=0.01, system=system)
            finally:
                gc.enable()
        per_mesh.append(counts)
    assert set(per_mesh[1]) == {name for _, name in parts}
    assert per_mesh[1] == per_mesh[2]
