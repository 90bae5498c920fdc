"""Spurious roots (issue 21, part 2): a converged step that is no approximation of the motion is
rejected and cut like a failed one (gebeam.solver.StepCheck).

The case is the one found by running the seed's P3 follower-load example to t = 300 with its
shipped model file (Newmark, h = 0.01): from its state at t = 37.99 (tests/data/, written by
make_p3_spurious_state.py), Newton converges at t = 38.00 to a root in which a node turns by
2.87 rad and the tip jumps from x = 9.90 to 7.06 in 0.01 s, creating 8.8e7 of energy in a
system that has never held more than 5e4.  Each test runs a handful of steps from that state.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import gebeam as gb
import gebeam.solver as solver
from gebeam.examples import EXAMPLES, load_case
from gebeam.system import State, System

DATA = Path(__file__).parent / "data" / "p3_follower_t37.99.npz"


def _start(max_cuts=8):
    z = np.load(DATA)
    model, _ = load_case(EXAMPLES["p3_follower_vs_dead"].cases[0])
    n_groups = sum(k.startswith("gauss_Q_") for k in z.files)
    gauss = [(z[f"gauss_Q_{k}"], z[f"gauss_K_{k}"]) for k in range(n_groups)]
    aux = {k[4:]: z[k] for k in z.files if k.startswith("aux_")}
    state = State(float(z["t"]), z["x"], z["q"], z["v"], z["a"], z["W"], z["A"], gauss, dynamic=True, aux=aux)
    mf = z["march"]
    march = dict(t0=0.0, dt=0.01, output_every=1, max_cuts=max_cuts, step0=3799, level=0, easy=0,
                 w_ext=float(mf[2]), w_damp=float(mf[3]), energy_scale=float(mf[4]))
    return model, state, march


def _go(t_end, max_cuts=8, dt=0.01):
    model, state, march = _start(max_cuts)
    march["dt"] = dt
    march["t0"] = round(state.t / dt) * dt  # the user's grid through t = 37.99
    return solver.continue_dynamic(model, state, march, t_end, gb.Newmark(), sections=False)


def _balance(res):
    return res.kinetic_energy + res.strain_energy - res.external_work + res.damping_work


def test_without_the_check_the_spurious_root_is_taken(monkeypatch):
    monkeypatch.setattr(solver, "MAX_STEP_ROTATION", np.inf)
    monkeypatch.setattr(solver, "ENERGY_JUMP", np.inf)
    res = _go(38.0)
    _, state, _ = _start()
    tip = res.history("beam.end", "x")
    assert state.x[-1, 0] > 9.9 and tip[-1] < 7.5  # the jump, 9.90 -> 7.06 in one step
    assert _balance(res)[-1] > 1e6 and res.info["rejected_steps"] == 0


@pytest.mark.parametrize("which", ["rotation", "energy", "both"])
def test_the_spurious_step_is_rejected_and_cut(which, monkeypatch):
    if which == "energy":
        monkeypatch.setattr(solver, "MAX_STEP_ROTATION", np.inf)
    if which == "rotation":
        monkeypatch.setattr(solver, "ENERGY_JUMP", np.inf)
    res = _go(38.03)
    assert res.info["rejected_steps"] >= 1 and res.info["first_rejection"].startswith("t = 38:")
    assert ("turns by" if which != "energy" else "energy balance") in res.info["first_rejection"]
    assert res.data["step_cuts"][0] >= 1 and res.data["substeps"][0] >= 2
    assert np.allclose(res.t, [38.0, 38.01, 38.02, 38.03], atol=1e-12, rtol=0)
    # the cut steps are Newmark steps of the motion: against a run from the same state at h/16,
    # the tip agrees to the scheme's error over 4 steps (measured 5.3e-5, 5e-6 of L = 10; bound
    # 1e-4 of L), and the energy balance moves as it did in the steps before (0.56 over the 9
    # steps from t = 37.90 to 37.99, E = 2300; measured 0.067 over these 4, bound 0.2)
    ref = _go(38.03, dt=0.01 / 16)
    k = [ref.at(t) for t in res.t]
    assert np.max(np.abs(res.history("beam.end", "x") - ref.history("beam.end", "x")[k])) < 1e-3
    model, state, march = _start()
    b0 = solver._energy(System(model.discretize()), state) - march["w_ext"] + march["w_damp"]
    assert np.all(np.abs(_balance(res) - b0) < 0.2)


def test_stops_with_a_clear_message_when_even_the_smallest_step_is_spurious():
    with pytest.raises(gb.ConvergenceError) as err:
        _go(38.05, max_cuts=0)
    msg = str(err.value)
    assert "time step 3800 to t = 38" in msg and "rejected" in msg and "spurious root" in msg
    assert "\n" not in msg
    res = err.value.result  # continued from t = 37.99, which is not stored again: nothing new
    assert res.n_steps == 0 and res.final_state.t == pytest.approx(37.99)


def test_thresholds_hold_the_builtin_examples_measured_extremes():
    # docs/integrators.md "Spurious roots": the largest values over every step of the shipped
    # examples at their full length are 1.09 rad and 0.24; the spurious step 2.87 rad and 1650
    assert 1.09 < solver.MAX_STEP_ROTATION < 2.87 and 0.24 < solver.ENERGY_JUMP < 1650
