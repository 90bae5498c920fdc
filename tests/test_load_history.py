"""Static analyses follow the loads' amplitudes in pseudo-time (issue 17, part 4), and a static run
that applies no load says so."""

import warnings

import numpy as np
import pytest

import gebeam as gb
from gebeam.solver import NoLoadWarning

EI, L, EA, GA = 2.0, 1.0, 1e3, 1e3
SEC = gb.Section(EA=EA, GA1=GA, GA2=GA, EI1=EI, EI2=EI, GJ=EI, rhoA=1.0, rhoI=1.0)
P = 1e-7 * EI / L**2  # small enough that the answer is the linear one to ~1e-7 of itself


def cantilever(loads):
    return gb.Model(beams=[gb.Line("b", (0, 0, 0), (L, 0, 0), n_elements=4, order=2, section=SEC)],
                    supports=[gb.Clamped("b.start")], loads=loads)


def tip_y(P_y, M_z):
    """Timoshenko cantilever, linear: tip force P_y and tip moment M_z (exact for quadratic
    elements up to round-off: cubic deflection, reduced shear interpolated exactly)."""
    return P_y * L**3 / (3 * EI) + P_y * L / GA + M_z * L**2 / (2 * EI)


def test_ramp_needs_the_history():
    """A load ramped from 0 applies nothing at load stepping's fixed time 0: the run warns and
    says so in its info instead of completing silently; followed in pseudo-time it applies the
    ramp's value at each step."""
    model = cantilever([gb.PointLoad("b.end", force=(0, P, 0), amplitude=gb.Ramp(t1=2.0, value=1.0))])
    with pytest.warns(NoLoadWarning, match="zero at time 0"):
        res = gb.solve_static(model, n_steps=2)
    assert "t_end" in res.info["no_load"]
    assert np.all(res.history("b.end", "uy") == 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", NoLoadWarning)
        res = gb.solve_static(model, t_end=3.0, n_steps=3)
    assert "no_load" not in res.info
    np.testing.assert_allclose(res.t, [0.0, 1.0, 2.0, 3.0])
    # the linear answer at 1/2, 1, 1 of P; 1e-6: the neglected nonlinearity (~P L^2/EI = 1e-7) and round-off
    np.testing.assert_allclose(res.history("b.end", "uy"), np.array([0, 0.5, 1, 1]) * tip_y(P, 0),
                               rtol=1e-6, atol=1e-20)


def test_apply_one_then_another_then_remove_the_first():
    """Force on from t = 0 to 1, moment on from 1 to 2, force off from 2 to 3 (table amplitudes):
    each step's deflection is the linear superposition of what is on at its time."""
    M = 1e-7 * EI / L
    force = gb.Table(t=(0.0, 1.0, 2.0, 3.0), value=(0.0, 1.0, 1.0, 0.0))
    moment = gb.Table(t=(0.0, 1.0, 2.0, 3.0), value=(0.0, 0.0, 1.0, 1.0))
    model = cantilever([gb.PointLoad("b.end", force=(0, P, 0), amplitude=force),
                        gb.PointLoad("b.end", moment=(0, 0, M), amplitude=moment)])
    res = gb.solve_static(model, times=(0.5, 1.0, 1.5, 2.0, 2.5, 3.0))
    on = [(force(t), moment(t)) for t in res.t]
    expected = [tip_y(a * P, b * M) for a, b in on]
    np.testing.assert_allclose(res.history("b.end", "uy"), expected, rtol=1e-6, atol=1e-20)
    assert on[-1] == (0.0, 1.0)  # at the end only the moment is on


def test_prescribed_motion_follows_its_amplitude():
    """A prescribed tip displacement with a hat amplitude goes up and back down: the tip sits at
    the prescribed value at every step (exact: it is imposed) and returns to the reference."""
    amp = gb.Hat(t0=0.0, t_peak=1.0, t1=2.0, value=1e-3)
    model = gb.Model(beams=[gb.Line("b", (0, 0, 0), (L, 0, 0), n_elements=4, order=2, section=SEC)],
                     supports=[gb.Clamped("b.start")],
                     prescribed=[gb.PrescribedDisplacement("b.end", "uy", amplitude=amp)])
    res = gb.solve_static(model, t_end=2.0, n_steps=4)
    np.testing.assert_allclose(res.history("b.end", "uy"), [amp(t) for t in res.t], atol=1e-15)


def test_schedule_errors():
    with pytest.raises(ValueError, match="not both"):
        gb.Static(load_factors=(1.0,), t_end=1.0)
    with pytest.raises(ValueError, match="increasing"):
        gb.Static(times=(1.0, 0.5)).schedule()
    with pytest.raises(ValueError, match="t_end"):
        gb.Static(t_end=-1.0)
