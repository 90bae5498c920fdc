"""Newton's skipped tangent: where quadratic convergence predicts the next residual converges,
that residual is evaluated without its tangent.  The iterates are the same as with a tangent
at every evaluation (bit for bit: the residual does not depend on whether the tangent is built),
and a failed prediction costs one more evaluation, never a wrong step.  The integrators also
predict convergence at the evaluation where the step before converged."""

from __future__ import annotations

import numpy as np

import gebeam as gb
import gebeam.newton as newton_mod


def _run(monkeypatch, predict: bool, hint: bool = True):
    calls = []
    real = newton_mod.newton

    def counting(evaluate, *args, **kw):  # calls: the want_K of each evaluation, per Newton solve
        calls.append([])
        if not (predict and hint):  # the step before's count (gebeam.newton's converges_at) unused
            kw["converges_at"] = 0

        def ev(want_K=True):
            calls[-1].append(want_K)
            return evaluate(want_K)
        return real(ev, *args, **kw)

    monkeypatch.setattr(gb.integrators, "newton", counting)
    if not predict:
        monkeypatch.setattr(newton_mod, "_converges_next", lambda *args: False)
    sec = gb.Section(EA=1e6, GA1=5e5, GA2=5e5, EI1=50.0, EI2=50.0, GJ=40.0, rhoA=1.0, rhoI=(0.01, 0.01, 0.02))
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1.0, 0, 0), n_elements=6, order=2, section=sec)],
                     supports=[gb.Clamped("b.start")],
                     loads=[gb.PointLoad("b.end", force=(0, 30.0, 10.0), follower=True, amplitude=gb.Sine(omega=5.0))])
    system = gb.System(model.discretize())
    system.compiled_steps = False  # the Python path, whose Newton is instrumented here (the compiled
    # loop makes the same decisions: tests/test_compiled_steps.py)
    res = gb.solve_dynamic(model, t_end=0.2, dt=0.01, system=system)
    monkeypatch.undo()
    return res, calls


def test_skipped_tangent_gives_the_same_iterates(monkeypatch):
    with_skip, calls = _run(monkeypatch, predict=True)
    every, calls_every = _run(monkeypatch, predict=False)
    np.testing.assert_array_equal(with_skip.data["x"], every.data["x"])
    np.testing.assert_array_equal(with_skip.data["q"], every.data["q"])
    np.testing.assert_array_equal(with_skip.data["newton_iterations"], every.data["newton_iterations"])
    assert all(all(c) for c in calls_every)
    # the skip happens: at the last evaluation of at least half of the 20 steps
    assert sum(not c[-1] for c in calls) >= 10, calls
    # a missed prediction is re-evaluated with its tangent: evaluations are those without the
    # skip plus one per miss
    misses = sum(a is False and b is True for c in calls for a, b in zip(c, c[1:]))
    assert sum(map(len, calls)) == sum(map(len, calls_every)) + misses


def test_the_step_befores_iterations_predict_the_next_convergence(monkeypatch):
    """The integrators pass Newton the evaluation at which the last two steps converged
    (``converges_at``): the tangent is skipped there too, where the residual's own rate does not
    foresee the convergence.  The iterates stay those of a tangent at every evaluation, and the
    skip at the last evaluation happens in more steps than by the rate alone."""
    hinted, calls = _run(monkeypatch, predict=True)
    rate_only, calls_rate = _run(monkeypatch, predict=True, hint=False)
    every, _ = _run(monkeypatch, predict=False)
    for r in (hinted, rate_only):
        for key in ("x", "q", "newton_iterations", "newton_residual"):
            np.testing.assert_array_equal(r.data[key], every.data[key])
    skipped = sum(not c[-1] for c in calls)
    assert skipped > sum(not c[-1] for c in calls_rate)
    # 20 steps: every step but the first two (no two steps before) and, after a change of the
    # count, the two steps until the last two agree again
    changes = int(np.count_nonzero(np.diff(every.data["newton_iterations"][1:])))
    assert skipped >= 18 - 2 * changes, calls


def test_prediction_needs_fast_convergence():
    conv = newton_mod._converges_next
    st = gb.NewtonSettings()  # rtol 1e-9, xtol 1e-11
    big = 1.0  # an increment above xtol
    assert not conv([1.0], np.inf, big, st)  # one residual: no rate yet
    assert not conv([1.0, 0.5], np.inf, big, st)  # linear convergence
    assert conv([1e-3, 1e-8], np.inf, big, st)  # bound 1e-8 * 1e-5 = 1e-13
    assert not conv([1e-2, 1e-4], np.inf, big, st)  # bound 1e-6
    assert not conv([0.75, 1.3e-4], np.inf, big, st)  # measured next: 1.3e-9, not converged
    assert conv([0.1, 2.4e-9], np.inf, big, st)  # measured next: 4e-12
    # the increment test: a correction below xtol at a residual below sqrt(rtol) or its floor
    assert conv([1e-3, 1e-5], np.inf, 1e-12, st)
    assert conv([1e-3, 1e-3], 0.5, 1e-12, st)
    assert not conv([1e-3, 1e-3], 2.0, 1e-12, st)


def test_timings_account_for_the_phases_that_ran():
    """Newton times its four phases (assembly with the tangent, residual alone, solve, update); a
    run sums them over its steps in ``info["timings"]``, within the time stepping's wall time.
    Here each phase sleeps 2 ms per call, so its time is at least 2 ms times its number of calls
    (perf_counter is monotonic; a sleep never returns early)."""
    import time

    x = np.array([2.0])
    calls = {"assembly": 0, "residual": 0, "solve": 0, "update": 0}

    def evaluate(want_K=True):
        calls["assembly" if want_K else "residual"] += 1
        time.sleep(0.002)
        r = x**2 - 2.0
        return r, np.array([[2.0 * x[0]]]), float(abs(r[0])) / 2.0

    def solve(K, r):
        calls["solve"] += 1
        time.sleep(0.002)
        return -r / K[0, 0]

    def update(dx):
        calls["update"] += 1
        time.sleep(0.002)
        x[:] += dx

    t0 = time.perf_counter()
    res = newton_mod.newton(evaluate, solve, update, lambda dx: float(abs(dx[0])), gb.NewtonSettings())
    total = time.perf_counter() - t0
    assert res.converged and set(res.timings) == set(newton_mod.TIMED)
    for k, n in calls.items():
        assert res.timings[k] >= 0.002 * n, (k, n, res.timings[k])
    assert calls["assembly"] >= 1 and calls["solve"] == calls["update"] == res.iterations
    assert sum(res.timings.values()) <= total

    sec = gb.Section(EA=1e6, GA1=5e5, GA2=5e5, EI1=50.0, EI2=50.0, GJ=40.0, rhoA=1.0, rhoI=(0.01, 0.01, 0.02))
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (1.0, 0, 0), n_elements=6, order=2, section=sec)],
                     supports=[gb.Clamped("b.start")], loads=[gb.PointLoad("b.end", force=(0, 30.0, 10.0))])
    python_path = gb.System(model.discretize())
    python_path.compiled_steps = False
    for run in (gb.solve_dynamic(model, t_end=0.1, dt=0.01, system=python_path), gb.solve_static(model, n_steps=3)):
        tm = run.info["timings"]
        assert tm["assembly"] > 0 and tm["solve"] > 0 and tm["update"] > 0
        assert sum(tm.values()) <= run.info["wall_time"]
    # the compiled step loop is timed whole (gebeam.fast_march)
    run = gb.solve_dynamic(model, t_end=0.1, dt=0.01)
    tm = run.info["timings"]
    assert run.info["compiled_steps"] == 10 and 0 < tm["compiled_loop"] <= run.info["wall_time"]
    assert tm["assembly"] == tm["solve"] == 0.0
