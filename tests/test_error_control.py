"""Time-step error control (issue 21, part 1): the local error estimates of the three
integrators against the true local error, and adaptive runs against a fine reference.

The problem is the seed's flexible free-flying beam (P4, EI = 250; tests/test_stepping.py) during
its force and moment pulse.  The start for the estimates is its state at t = 1 from a run at
h = 1/128 with generalised-alpha (rho_inf = 0.8), whose damping leaves accelerations without the
undamped ringing a trapezoidal run carries; the true local error of one step of size h is its
distance to 256 steps of h/256 from the same state (their own error is 1/65536 of it).
Errors: the largest nodal displacement error / L and rotation error in rad.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_stepping import p4_flexible

import gebeam as gb
from gebeam import so3
from gebeam.integrators import INTEGRATORS
from gebeam.solver import continue_dynamic
from gebeam.system import System

MODEL = p4_flexible()
SYSTEM = System(MODEL.discretize())
L = SYSTEM.disc.length


def _err(a, b):
    eu = np.linalg.norm(a.x - b.x, axis=1).max() / L
    er = np.linalg.norm(so3.rotvec_from_quat(so3.quat_mul(a.q, so3.quat_conj(b.q))), axis=1).max()
    return max(eu, er)


@pytest.fixture(scope="module")
def smooth_state():
    ga = INTEGRATORS["generalized_alpha"](0.8)
    return gb.solve_dynamic(MODEL, t_end=1.0, dt=1 / 128, integrator=ga, sections=False).final_state


def _start(s, name):
    s0 = s.copy()
    s0.aux.clear()
    if name == "generalized_alpha":
        s0.aux.update(a_alg=s0.a.copy(), A_alg=s0.A.copy())  # algorithmic = true accelerations
    if name == "newmark":
        s0.aux["newmark_start"] = np.zeros(1)
    return s0  # energy_momentum: no last step, s0.a holds point accelerations


@pytest.mark.parametrize("name", list(INTEGRATORS))
def test_the_estimate_has_the_order_and_size_of_the_local_error(name, smooth_state):
    # measured (all three alike): slopes of the estimate 2.65, 2.77, 2.78 from h = 0.1 to 0.0125,
    # of the true error 2.58, 2.74, 3.18; estimate / true 1.04 to 1.44.  Bounds: slope of the
    # last two steps in [2.5, 3.3] (order 3, the leading local error of a second-order scheme),
    # ratio in [0.7, 1.8]
    integ = INTEGRATORS[name]()
    est, true = [], []
    for h in (0.05, 0.025, 0.0125):
        s0 = _start(smooth_state, name)
        s1, res, _ = integ.step(SYSTEM, s0.copy(), s0.t + h, gb.NewtonSettings())
        assert res.converged
        est.append(integ.local_error(SYSTEM, s0, s1, h))
        march = dict(t0=s0.t, dt=h / 256, output_every=256, max_cuts=0, step0=0, level=0, easy=0,
                     w_ext=0.0, w_damp=0.0)
        ref = continue_dynamic(MODEL, s0, march, s0.t + h, integ, sections=False).final_state
        true.append(_err(s1, ref))
    slope = np.log2(est[-2] / est[-1])
    assert 2.5 <= slope <= 3.3, (est, true)
    assert all(0.7 <= e / t <= 1.8 for e, t in zip(est, true)), (est, true)


@pytest.fixture(scope="module")
def reference():
    return gb.solve_dynamic(MODEL, t_end=5.0, dt=1 / 1024, integrator=INTEGRATORS["generalized_alpha"](),
                            sections=False, output_every=256)


def test_adaptive_runs_meet_their_tolerance_against_a_fine_reference(reference):
    # generalised-alpha to t = 5 (the pulse and 2.5 s of free flight), dt = 0.25 the largest step.
    # Each step's estimated local error is below tol; the global error at t = 5 (the local errors
    # carried and summed over 170 to 1300 steps) measured 35, 69, 104 tol for tol = 1e-3, 1e-4,
    # 1e-5: bound 150 tol, and each tenth of tol at least a third less error
    ga = INTEGRATORS["generalized_alpha"]()
    errors = []
    for tol in (1e-3, 1e-4, 1e-5):
        r = gb.solve_dynamic(MODEL, t_end=5.0, dt=0.25, integrator=ga, sections=False, tolerance=tol,
                             max_cuts=12)
        assert r.info["tolerance_misses"] == 0 and 0 < r.info["largest_error"] <= tol
        assert np.array_equal(r.t, 0.25 * np.arange(21))  # outputs at the requested times
        assert np.all(r.data["min_step"] <= 0.25) and r.data["min_step"].min() >= 0.25 / 2**12
        e = _err(r.final_state, reference.final_state)
        assert e <= 150 * tol
        errors.append(e)
    assert errors[1] < errors[0] / 3 and errors[2] < errors[1] / 3
    fixed = gb.solve_dynamic(MODEL, t_end=5.0, dt=0.25, integrator=ga, sections=False)
    assert _err(fixed.final_state, reference.final_state) > 10 * errors[0]  # the step it corrects


def test_steps_shrink_in_the_pulse_and_grow_after_it():
    r = gb.solve_dynamic(MODEL, t_end=6.0, dt=0.25, integrator=INTEGRATORS["generalized_alpha"](),
                         sections=False, tolerance=1e-4, max_cuts=12)
    h = r.data["min_step"]
    t = r.data["step_time"]
    assert h[t <= 2.5].min() < h[t > 5.0].min()  # the load switching off needs the smallest steps
    assert r.info["error_rejections"] > 0


def test_the_tolerance_is_a_model_file_key_and_restarts_are_exact(tmp_path):
    pytest.importorskip("h5py")
    from gebeam.io.hdf5 import ResultsWriter, load_results, resume
    from gebeam.io.model_file import dumps_model, loads_model

    analysis = gb.Analysis(t_end=4.0, dt=0.25, integrator=INTEGRATORS["generalized_alpha"](), tolerance=1e-4,
                           max_cuts=12, sections=False)
    text = dumps_model(MODEL, analysis)
    assert "tolerance = 0.0001" in text
    model, again = loads_model(text)
    assert again.tolerance == 1e-4 and gb.Analysis().tolerance is None  # fixed steps by default
    full = gb.run(model, again)
    path = tmp_path / "a.h5"
    half = gb.Analysis(**{**vars(again), "t_end": 2.0})
    w = ResultsWriter(path, model_text=text, meta={})
    gb.run(model, half, observer=w)
    w.close("completed")
    resumed = resume(path, t_end=4.0)
    try:
        assert resumed.n_steps == full.n_steps
        for k in ("x", "q", "v"):
            assert np.array_equal(np.asarray(resumed.data[k]), full.data[k]), k
        assert np.array_equal(np.asarray(resumed.data["min_step"]), full.data["min_step"])
    finally:
        resumed.close()
    with load_results(path) as r:
        assert r.run_info["tolerance"] == 1e-4


def test_a_bad_tolerance_is_refused():
    with pytest.raises(ValueError, match="tolerance"):
        gb.solve_dynamic(MODEL, t_end=1.0, dt=0.5, tolerance=2.0)
