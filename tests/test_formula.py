"""Formulas of t (gebeam.formula) and the expression amplitude: values against closed forms, every
class of bad formula with its message, and the amplitude in model files (errors naming the file and
the key, exit 2 from the command)."""

from __future__ import annotations

import contextlib
import io
import math

import numpy as np
import pytest

import gebeam as gb
from gebeam import cli
from gebeam.amplitudes import Expression
from gebeam.formula import FUNCTIONS, FormulaError, compile_formula
from gebeam.io.model_file import ModelFileError, dumps_model, loads_model

T = np.linspace(-2.0, 7.0, 901)


# ----------------------------------------------------------------------------------------------
# values: the compiled formula against the same closed form written with NumPy (exact: the same
# operations in the same order, so equal to the last bit unless stated)
# ----------------------------------------------------------------------------------------------
VALUE_CASES = [
    ("3.5", {}, lambda t: np.full_like(t, 3.5)),
    ("t", {}, lambda t: t),
    ("A * sin(omega * t + phi)", {"A": 2.0, "omega": 3.0, "phi": 0.25}, lambda t: 2.0 * np.sin(3.0 * t + 0.25)),
    ("-t**2 / 2 + t // 1 - t % 1", {}, lambda t: -t**2 / 2 + np.floor_divide(t, 1) - np.mod(t, 1)),
    ("exp(-t / tau) * cos(2 * pi * t)", {"tau": 1.5}, lambda t: np.exp(-t / 1.5) * np.cos(2 * np.pi * t)),
    ("sqrt(abs(t)) + log(1 + t*t) + log10(2 + t*t) + e", {},
     lambda t: np.sqrt(np.abs(t)) + np.log(1 + t * t) + np.log10(2 + t * t) + math.e),
    ("atan2(t, 2) + tanh(t) + sinh(t/4) - cosh(t/4) + asin(t/8) + acos(t/8) + atan(t) + tan(t/4)", {},
     lambda t: (np.arctan2(t, 2) + np.tanh(t) + np.sinh(t / 4) - np.cosh(t / 4) + np.arcsin(t / 8)
                + np.arccos(t / 8) + np.arctan(t) + np.tan(t / 4))),
    ("min(t, 1, 2*t) + max(t, 0) + clip(t, 0, 1) + sign(t) + ceil(t) + floor(t)", {},
     lambda t: (np.minimum(np.minimum(t, 1), 2 * t) + np.maximum(t, 0) + np.clip(t, 0, 1) + np.sign(t)
                + np.ceil(t) + np.floor(t))),
    # piecewise: conditional, where, step, chained comparisons, and/or/not
    ("t if 0 <= t < 1 else (2 - t if t < 2 else 0)", {}, lambda t: np.where((t >= 0) & (t < 1), t,
                                                                           np.where(t < 2, 2 - t, 0.0))),
    ("where(t > 1 and not t > 3 or t == -1, 1, 0) + step(t - 2) * (t != 5)", {},
     lambda t: np.where(((t > 1) & ~(t > 3)) | (t == -1), 1.0, 0.0) + np.where(t >= 2, 1.0, 0.0) * (t != 5)),
]


@pytest.mark.parametrize("formula, params, closed", VALUE_CASES)
def test_formula_values_against_closed_forms(formula, params, closed):
    f = compile_formula(formula, params)
    with np.errstate(all="ignore"):
        expected = closed(T)
        got = f(T)
    assert got.shape == T.shape
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("formula, params, closed", VALUE_CASES)
def test_one_time_gives_what_an_array_gives(formula, params, closed):
    """One time is evaluated with Python's floats and math (the fast path a time step takes), an
    array with NumPy: the same values, up to the last bits of math's and NumPy's transcendental
    functions (they may round differently by an ulp; the values are O(10), so 1e-14 absolute is a
    few ulp)."""
    f = compile_formula(formula, params)
    with np.errstate(all="ignore"):
        array = f(T)
    scalar = np.array([f(float(t)) for t in T])
    assert all(isinstance(f(float(t)), float) for t in T[:3])
    np.testing.assert_allclose(scalar, array, rtol=1e-14, atol=1e-14, equal_nan=True)


@pytest.mark.parametrize("formula, t, expected", [
    ("1/t", 0.0, math.inf), ("-1/t", 0.0, -math.inf), ("log(t)", 0.0, -math.inf), ("sqrt(t - 1)", 0.0, math.nan),
    ("(-8)**(1/3) + t", 0.0, math.nan), ("t**0.5", -1.0, math.nan), ("exp(t)", 1000.0, math.inf),
    ("1/0 + t", 1.0, math.inf), ("t % 0", 1.0, math.nan), ("asin(t)", 2.0, math.nan), ("floor(t)", math.inf, math.inf),
])
def test_one_time_where_python_raises_gives_numpy_values(formula, t, expected):
    """Where Python's arithmetic raises (a division by zero, a domain error, an overflow, a complex
    power), the one-time path returns NumPy's value, as for an array."""
    f = compile_formula(formula)
    with np.errstate(all="ignore"):
        assert np.array_equal(f(np.array([t])), [expected], equal_nan=True)
    assert np.array_equal([f(t)], [expected], equal_nan=True)


def test_expression_amplitude_scalar_array_and_equality():
    """A scalar time gives a float, an array an array; equal formula and parameters are equal
    amplitudes.  The spin-up's psi(t) at T and later: (W/T)(T^2/2) = W T/2 = 30, W (20 - T/2) = 50."""
    from gebeam.examples.builders import SPIN_FORMULA

    a = Expression(SPIN_FORMULA, {"T": 15.0, "W": 4.0})
    assert isinstance(a(1.0), float) and a(15.0) == pytest.approx(30.0, rel=1e-15) and a(20.0) == 50.0
    assert a(np.array([15.0, 20.0])).tolist() == pytest.approx([30.0, 50.0], rel=1e-15)
    assert a == Expression(SPIN_FORMULA, {"W": 4, "T": 15})
    assert Expression("2")(np.zeros((2, 3))).shape == (2, 3)
    # the initial rate a prescribed motion takes from it: psi'(0) = 0, psi'(T) = W
    assert a.derivative(0.0) == pytest.approx(0.0, abs=1e-8) and a.derivative(15.0) == pytest.approx(4.0, rel=1e-8)


def test_constant_parts_are_computed_once():
    """Parts that do not depend on t are folded when the formula is compiled: a formula of the
    parameters alone costs one broadcast, whatever it is."""
    f = compile_formula("sqrt(A**2 + B**2) * (pi / 4)", {"A": 3.0, "B": 4.0})
    assert f(np.array([0.0, 1.0])).tolist() == [5.0 * math.pi / 4] * 2


@pytest.mark.parametrize("formula, params, message", [
    ("omgea * t", {"omega": 1.0}, "unknown name 'omgea' (did you mean 'omega'?)"),
    ("x * t", {}, "unknown name 'x'; a formula knows t, pi, e (give others in parameters)"),
    ("sinn(t)", {}, "unknown function 'sinn' (did you mean 'sin'?)"),
    ("sin(t", {}, "not a formula: '(' was never closed"),
    ("t ^ 2", {}, "'^' is not allowed in a formula (for a power write **)"),
    ("np.sin(t)", {}, "attribute access is not allowed in a formula"),
    ("__import__('os').system('true')", {}, "attribute access is not allowed in a formula"),
    ("open('x')", {}, "unknown function 'open'"),
    ("[t][0]", {}, "indexing is not allowed"),
    ("(lambda: 1)()", {}, "only the functions"),
    ("'a'", {}, "'a' is not a number"),
    ("sin", {}, "sin is a function: call it"),
    ("sin(t, t)", {}, "sin() takes 1 argument, got 2"),
    ("max(t)", {}, "max() takes at least 2 arguments, got 1"),
    ("sin(x=t)", {}, "sin() takes plain arguments"),
    ("", {}, "empty formula"),
    ("t", {"t": 1.0}, "parameter name 't' is the time"),
    ("t", {"pi": 3.0}, "parameter name 'pi' is a constant"),
    ("t", {"sin": 3.0}, "parameter name 'sin' is a function"),
    ("t", {"a b": 3.0}, "parameter name 'a b' is not a name"),
    ("t", {"a": "x"}, "parameter 'a' must be a number"),
    ("t", {"a": math.nan}, "parameter 'a' must be finite"),
])
def test_bad_formulas(formula, params, message):
    with pytest.raises(FormulaError) as exc:
        Expression(formula, params)
    assert str(exc.value).startswith(message), str(exc.value)
    assert "\n" not in str(exc.value)


def test_every_function_is_documented_in_the_model_format():
    from gebeam.io.model_file import format_doc

    doc = format_doc()
    for name in FUNCTIONS:
        assert f" {name}" in doc.split("amplitude with `type = \"expression\"`")[1].split("####")[0], name


# ----------------------------------------------------------------------------------------------
# model files
# ----------------------------------------------------------------------------------------------
MODEL = """\
schema_version = 1

[[beams]]
name = "arm"
type = "line"
start = [0.0, 0.0, 0.0]
end = [1.0, 0.0, 0.0]
n_elements = 2
section = {EA = 1e4, GA1 = 1e4, GA2 = 1e4, EI1 = 1e2, EI2 = 1e2, GJ = 1e2, rhoA = 1.0, rhoI = 1.0}

[[supports]]
nodes = "arm.start"
dofs = ["ux", "uy", "uz"]

[[prescribed]]
type = "rotation"
nodes = "arm.start"
amplitude = {type = "expression", formula = "W * (t - sin(w*t)/w)", parameters = {W = 0.5, w = 2.0}}

[analysis]
t_end = 0.1
dt = 0.05
"""


def test_expression_in_a_model_file_round_trips():
    model, analysis = loads_model(MODEL, "m.toml")
    psi = model.prescribed[0].amplitude
    assert psi == Expression("W * (t - sin(w*t)/w)", {"W": 0.5, "w": 2.0})
    assert psi(1.0) == 0.5 * (1.0 - math.sin(2.0) / 2.0)
    text = dumps_model(model, analysis)
    assert 'formula = "W * (t - sin(w*t)/w)", parameters = {W = 0.5, w = 2.0}' in text
    assert loads_model(text) == (model, analysis)


def test_prescribed_motion_follows_the_formula():
    """The hub angle of a beam whose root rotation is W (t - sin(w t)/w): the prescribed rotation is
    imposed exactly at every step (round-off of the quaternion's angle, 1e-14)."""
    model, analysis = loads_model(MODEL.replace("t_end = 0.1", "t_end = 1.0"))
    res = gb.run(model, analysis)
    np.testing.assert_allclose(res.history("arm.start", "angle_z"), 0.5 * (res.t - np.sin(2 * res.t) / 2),
                               rtol=0, atol=1e-14)


@pytest.mark.parametrize("old, new, expected", [
    ("W * (t - sin(w*t)/w)", "W * (t - sn(w*t)/w)",
     "prescribed[0].amplitude.formula: unknown function 'sn' (did you mean 'sin'?)"),
    ("W * (t - sin(w*t)/w)", "W * (t - sin(v*t)/w)",
     "prescribed[0].amplitude.formula: unknown name 'v'; a formula knows t, W, w, pi, e"),
    ("W * (t - sin(w*t)/w)", "W * (t - sin(w*t)/w", "prescribed[0].amplitude.formula: not a formula: '(' was never"),
    ("W * (t - sin(w*t)/w)", "log(t)", "prescribed[0].amplitude.formula: is -inf at t = 0"),
    ("W = 0.5", "t = 0.5", "prescribed[0].amplitude.parameters.t: parameter name 't' is the time"),
    ("W = 0.5", 'W = "x"', "prescribed[0].amplitude.parameters.W: expected a number, got string 'x'"),
    ('formula = "W * (t - sin(w*t)/w)", ', "", "prescribed[0].amplitude.formula: missing key"),
    ("parameters =", "params =", "prescribed[0].amplitude.params: unknown key (did you mean 'parameters'?)"),
    ('type = "expression"', 'type = "expresion"',
     "prescribed[0].amplitude.type: 'expresion' is not one of 'constant', 'ramp', 'table', 'sine', 'rectangular', "
     "'hat', 'expression' (did you mean 'expression'?)"),
])
def test_bad_expression_in_a_model_file(old, new, expected, tmp_path):
    """The error names the file and the key, says what is wrong; the command exits 2 with that one
    line and no traceback, writing nothing."""
    assert old in MODEL
    text = MODEL.replace(old, new, 1)
    with pytest.raises(ModelFileError) as exc:
        loads_model(text, "m.toml")
    assert str(exc.value).startswith("m.toml: " + expected), str(exc.value)
    path = tmp_path / "m.toml"
    path.write_text(text)
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        status = cli.main(["run", str(path), "--quiet"])
    assert status == 2 and out.getvalue() == ""
    assert err.getvalue().startswith(f"gebeam run: error: {path}: {expected}") and "Traceback" not in err.getvalue()
    assert err.getvalue().count("\n") == 1 and sorted(p.name for p in tmp_path.iterdir()) == ["m.toml"]
