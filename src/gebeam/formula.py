"""Formulas of time, evaluated safely: the text is parsed by :mod:`ast`, checked node by node against
a small grammar, and compiled once into a tree of NumPy calls (no ``eval`` of the text, no access to
names outside the table below).  The callable it returns takes an array of times and returns the
values at all of them at once.

Allowed: numbers, the variable ``t``, named parameters, the constants ``pi`` and ``e``,
``+ - * / // % **``, comparisons (chained too: ``0 <= t < 1``), ``and or not``, the conditional
``a if cond else b`` (elementwise: :func:`numpy.where`) and the functions of :data:`FUNCTIONS`.
The same tree is compiled a second time with Python's operators and :mod:`math` for one time at a
time (what a time step asks), some 30 times faster than NumPy on a single value.

>>> f = compile_formula("A * sin(omega * t) if t < T else 0.0", {"A": 2.0, "omega": pi / 2, "T": 3.0})
>>> f(np.array([0.0, 1.0, 4.0])).tolist()
[0.0, 2.0, 0.0]
>>> compile_formula("omgea * t", {"omega": 1.0})
Traceback (most recent call last):
...
gebeam.formula.FormulaError: unknown name 'omgea' (did you mean 'omega'?)
"""

from __future__ import annotations

import ast
import difflib
import math
import operator
from collections.abc import Callable, Mapping

import numpy as np

__all__ = ["FormulaError", "Formula", "compile_formula", "FUNCTIONS", "CONSTANTS", "VARIABLE"]

pi = math.pi

#: the independent variable
VARIABLE = "t"

#: named constants
CONSTANTS = {"pi": math.pi, "e": math.e}


def _step(x):
    """Heaviside step, 1 at x >= 0 (a load switched on at t0: ``step(t - t0)``)."""
    return np.where(x >= 0.0, 1.0, 0.0)


#: name -> (NumPy function, least number of arguments, most (None: any))
FUNCTIONS: dict[str, tuple[Callable, int, int | None]] = {
    "sin": (np.sin, 1, 1), "cos": (np.cos, 1, 1), "tan": (np.tan, 1, 1),
    "asin": (np.arcsin, 1, 1), "acos": (np.arccos, 1, 1), "atan": (np.arctan, 1, 1),
    "atan2": (np.arctan2, 2, 2),
    "sinh": (np.sinh, 1, 1), "cosh": (np.cosh, 1, 1), "tanh": (np.tanh, 1, 1),
    "exp": (np.exp, 1, 1), "log": (np.log, 1, 1), "log10": (np.log10, 1, 1), "sqrt": (np.sqrt, 1, 1),
    "abs": (np.abs, 1, 1), "sign": (np.sign, 1, 1), "floor": (np.floor, 1, 1), "ceil": (np.ceil, 1, 1),
    "min": (lambda *a: _reduce(np.minimum, a), 2, None), "max": (lambda *a: _reduce(np.maximum, a), 2, None),
    "clip": (np.clip, 3, 3), "where": (np.where, 3, 3), "step": (_step, 1, 1),
}


def _reduce(f, args):
    out = args[0]
    for a in args[1:]:
        out = f(out, a)
    return out


_BINARY = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply, ast.Div: np.true_divide,
           ast.Pow: np.power, ast.Mod: np.mod, ast.FloorDiv: np.floor_divide}
_UNARY = {ast.USub: np.negative, ast.UAdd: np.positive, ast.Not: np.logical_not}
_COMPARE = {ast.Lt: np.less, ast.LtE: np.less_equal, ast.Gt: np.greater, ast.GtE: np.greater_equal,
            ast.Eq: np.equal, ast.NotEq: np.not_equal}
#: constructs a formula may not have: what they are called, and what to write instead
_NOT_ALLOWED = {ast.BitXor: ("'^'", "for a power write **"), ast.BitAnd: ("'&'", "write and"),
                ast.BitOr: ("'|'", "write or"), ast.Invert: ("'~'", "write not"), ast.MatMult: ("'@'", ""),
                ast.LShift: ("'<<'", ""), ast.RShift: ("'>>'", ""),
                ast.Attribute: ("attribute access", "write sin(t), not np.sin(t)"), ast.Subscript: ("indexing", ""),
                ast.Lambda: ("lambda", ""), ast.Is: ("'is'", "write =="), ast.IsNot: ("'is not'", "write !="),
                ast.In: ("'in'", ""), ast.NotIn: ("'not in'", ""), ast.JoinedStr: ("a string", ""),
                ast.NamedExpr: ("':='", "give values in parameters"), ast.Tuple: ("a tuple", ""),
                ast.List: ("a list", ""), ast.Dict: ("a dict", ""), ast.Set: ("a set", "")}


def _not_allowed(thing) -> FormulaError:
    what, hint = _NOT_ALLOWED.get(type(thing), (type(thing).__name__, ""))
    return FormulaError(f"{what} is not allowed in a formula" + (f" ({hint})" if hint else ""))


class FormulaError(ValueError):
    """A formula that cannot be compiled: bad syntax, an unknown name or function, a construct that
    is not allowed.  ``str(error)`` says what and where, in one line."""


def _names(parameters) -> list[str]:
    return [VARIABLE, *parameters, *CONSTANTS, *FUNCTIONS]


def _unknown(name, parameters) -> FormulaError:
    valid = [VARIABLE, *parameters, *CONSTANTS]
    close = difflib.get_close_matches(name, valid + list(FUNCTIONS), n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]!r}?)" if close else (
        f"; a formula knows {', '.join(valid)}" + ("" if parameters else " (give others in parameters)"))
    return FormulaError(f"unknown name {name!r}{hint}")


def check_parameters(parameters: Mapping[str, float]) -> dict[str, float]:
    """The parameters as floats; a name must be an identifier other than t, a constant or a function."""
    out = {}
    for name, value in parameters.items():
        if not (isinstance(name, str) and name.isidentifier()):
            raise FormulaError(f"parameter name {name!r} is not a name (letters, digits, _)")
        if name == VARIABLE or name in CONSTANTS or name in FUNCTIONS:
            what = "the time" if name == VARIABLE else "a constant" if name in CONSTANTS else "a function"
            raise FormulaError(f"parameter name {name!r} is {what}; choose another name")
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
            raise FormulaError(f"parameter {name!r} must be a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise FormulaError(f"parameter {name!r} must be finite, got {value}")
        out[name] = float(value)
    return out


class _Lib:
    """The operations a compiled formula calls: NumPy's (arrays) or Python's and math's (one float)."""

    def __init__(self, binary, unary, compare, both, either, where, functions):
        self.binary, self.unary, self.compare = binary, unary, compare
        self.both, self.either, self.where, self.functions = both, either, where, functions


_NUMPY = _Lib(_BINARY, _UNARY, _COMPARE, np.logical_and, np.logical_or, np.where,
              {name: f for name, (f, _, _) in FUNCTIONS.items()})


def _sign(x):
    return x if x != x else float((x > 0) - (x < 0))


def _nan_or(f):
    return lambda *a: math.nan if any(x != x for x in a) else f(a)


_SCALAR = _Lib(
    {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
     ast.Pow: operator.pow, ast.Mod: operator.mod, ast.FloorDiv: operator.floordiv},
    {ast.USub: operator.neg, ast.UAdd: operator.pos, ast.Not: operator.not_},
    {ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge, ast.Eq: operator.eq,
     ast.NotEq: operator.ne},
    lambda a, b: bool(a) and bool(b), lambda a, b: bool(a) or bool(b), lambda c, a, b: a if c else b,
    {"sin": math.sin, "cos": math.cos, "tan": math.tan, "asin": math.asin, "acos": math.acos, "atan": math.atan,
     "atan2": math.atan2, "sinh": math.sinh, "cosh": math.cosh, "tanh": math.tanh, "exp": math.exp,
     "log": math.log, "log10": math.log10, "sqrt": math.sqrt, "abs": abs, "sign": _sign,
     "floor": lambda x: float(math.floor(x)), "ceil": lambda x: float(math.ceil(x)),
     "min": _nan_or(min), "max": _nan_or(max), "clip": lambda x, lo, hi: min(max(x, lo), hi) if x == x else x,
     "where": lambda c, a, b: a if c else b, "step": lambda x: 1.0 if x >= 0.0 else 0.0})

#: what makes the one-float evaluation give up for NumPy's (which returns inf or nan instead):
#: a division by zero, math's domain errors, an overflow, a complex power of a negative number
_SCALAR_FAILS = (ArithmeticError, ValueError, TypeError)


class Formula:
    """A compiled formula: ``f(t)`` on an array of times (NumPy, elementwise) or on one time (Python's
    floats and :mod:`math`, some 30 times faster than NumPy on one value; where that raises -- a
    division by zero, a logarithm of 0 -- NumPy's inf or nan is returned, as for an array)."""

    def __init__(self, text, array_fn, scalar_fn):
        self.text, self._array, self._scalar = text, array_fn, scalar_fn

    def __call__(self, t):
        if np.ndim(t) == 0:
            return self.scalar(float(t))
        with np.errstate(all="ignore"):
            return np.broadcast_to(self._array(np.asarray(t, dtype=float)), np.shape(t)).astype(float)

    def scalar(self, t: float) -> float:
        try:
            return float(self._scalar(t))
        except _SCALAR_FAILS:
            with np.errstate(all="ignore"):
                return float(self._array(np.float64(t)))

    def __repr__(self):
        return f"Formula({self.text!r})"


def compile_formula(text: str, parameters: Mapping[str, float] | None = None) -> Formula:
    """Compile ``text``, a formula of ``t`` and ``parameters`` (name -> number), into ``f(t)``
    evaluated elementwise on a NumPy array, or on one float.  Parts that do not depend on ``t`` are
    computed once, here.  Raises :class:`FormulaError`."""
    if not isinstance(text, str):
        raise FormulaError(f"a formula is a string, not {type(text).__name__}")
    params = check_parameters(dict(parameters or {}))
    src = text.strip()
    if not src:
        raise FormulaError("empty formula")
    try:
        tree = ast.parse(src, mode="eval")
    except SyntaxError as e:
        where = f" at column {e.offset}" if e.offset else ""
        raise FormulaError(f"not a formula: {e.msg}{where} of {src!r}") from None
    array_fn, const = _compile(tree.body, params, _NUMPY)
    if const:
        value = float(array_fn)
        return Formula(src, lambda t: value, lambda t: value)
    try:
        scalar_fn, _ = _compile(tree.body, params, _SCALAR)
    except _SCALAR_FAILS:  # a constant part that only NumPy evaluates (1/0): every time goes to NumPy
        scalar_fn = _raise
    return Formula(src, array_fn, scalar_fn)


def _raise(t):
    raise ArithmeticError


def _compile(node, params, lib):
    """(callable of t, False) or (the constant value, True)."""
    if isinstance(node, ast.Constant):
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise FormulaError(f"{v!r} is not a number")
        return float(v), True
    if isinstance(node, ast.Name):
        if node.id == VARIABLE:
            return (lambda t: t), False
        if node.id in params:
            return params[node.id], True
        if node.id in CONSTANTS:
            return CONSTANTS[node.id], True
        if node.id in FUNCTIONS:
            raise FormulaError(f"{node.id} is a function: call it, {node.id}(...)")
        raise _unknown(node.id, params)
    if isinstance(node, ast.BinOp):
        if type(node.op) not in lib.binary:
            raise _not_allowed(node.op)
        return _apply(lib.binary[type(node.op)], [node.left, node.right], params, lib)
    if isinstance(node, ast.UnaryOp):
        if type(node.op) not in lib.unary:
            raise _not_allowed(node.op)
        return _apply(lib.unary[type(node.op)], [node.operand], params, lib)
    if isinstance(node, ast.Compare):
        for op in node.ops:
            if type(op) not in lib.compare:
                raise _not_allowed(op)
        operands = [node.left, *node.comparators]
        pairs = [_apply(lib.compare[type(op)], [a, b], params, lib)
                 for op, a, b in zip(node.ops, operands, operands[1:])]
        return _combine(lib.both, pairs)
    if isinstance(node, ast.BoolOp):
        f = lib.both if isinstance(node.op, ast.And) else lib.either
        return _combine(f, [_compile(v, params, lib) for v in node.values])
    if isinstance(node, ast.IfExp):
        return _apply(lib.where, [node.test, node.body, node.orelse], params, lib)
    if isinstance(node, ast.Call):
        if isinstance(node.func, ast.Attribute):
            raise _not_allowed(node.func)
        if not isinstance(node.func, ast.Name):
            raise FormulaError("only the functions " + ", ".join(FUNCTIONS) + " may be called")
        name = node.func.id
        if name not in FUNCTIONS:
            close = difflib.get_close_matches(name, list(FUNCTIONS), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else f"; functions: {', '.join(FUNCTIONS)}"
            raise FormulaError(f"unknown function {name!r}{hint}")
        if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
            raise FormulaError(f"{name}() takes plain arguments (no name=value, no *)")
        _, lo, hi = FUNCTIONS[name]
        n = len(node.args)
        if n < lo or (hi is not None and n > hi):
            want = str(lo) if lo == hi else f"at least {lo}" if hi is None else f"{lo} to {hi}"
            raise FormulaError(f"{name}() takes {want} argument{'s' if want != '1' else ''}, got {n}")
        return _apply(lib.functions[name], node.args, params, lib)
    raise _not_allowed(node)


def _apply(f, args, params, lib):
    return _call(f, [_compile(a, params, lib) for a in args])


def _call(f, parts):
    if all(c for _, c in parts):  # constant folding
        with np.errstate(all="ignore"):
            return f(*[v for v, _ in parts]), True
    fns = [(lambda t, v=v: v) if c else v for v, c in parts]
    if len(fns) == 1:
        (a,) = fns
        return (lambda t: f(a(t))), False
    if len(fns) == 2:
        a, b = fns
        return (lambda t: f(a(t), b(t))), False
    return (lambda t: f(*[g(t) for g in fns])), False


def _combine(f, parts):
    out = parts[0]
    for p in parts[1:]:
        out = _call(f, [out, p])
    return out
