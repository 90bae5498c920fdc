"""Time functions (amplitudes) that scale loads and prescribed motions.

Every amplitude is a callable ``a(t) -> float``; a plain Python callable may be used wherever an
amplitude is expected.  The named ones are dataclasses, so models that use them can be saved to a
model file and read back.

>>> Ramp(t1=2.0, value=10.0)(1.0)
5.0
>>> Rectangular(t0=0.0, t1=2.5, value=8.0)(2.5), Rectangular(t0=0.0, t1=2.5, value=8.0)(2.6)
(8.0, 0.0)
>>> Hat(t0=0.0, t_peak=2.5, t1=5.0)(1.25)
0.5
>>> Expression("A * (1 - cos(omega * t))", {"A": 0.5, "omega": math.pi})(1.0)
1.0
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .formula import FormulaError, compile_formula

__all__ = ["Amplitude", "Constant", "Ramp", "Table", "Sine", "Rectangular", "Hat", "Expression", "FormulaError",
           "as_amplitude"]


class Amplitude:
    """Base class of named amplitudes; subclasses implement ``__call__(t)``."""

    kind: str = ""

    def __call__(self, t: float) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def derivative(self, t: float, h: float = 1e-6) -> float:
        """Time derivative by a central difference (used for initial rates of prescribed motions)."""
        return (self(t + h) - self(t - h)) / (2.0 * h)


@dataclass(frozen=True)
class Constant(Amplitude):
    """``a(t) = value`` for all t."""

    value: float = 1.0
    kind = "constant"

    def __call__(self, t):
        return float(self.value)


@dataclass(frozen=True)
class Ramp(Amplitude):
    """0 up to ``t0``, linear to ``value`` at ``t1``, ``value`` afterwards."""

    t1: float = 1.0
    value: float = 1.0
    t0: float = 0.0
    kind = "ramp"

    def __post_init__(self):
        if not self.t1 > self.t0:
            raise ValueError(f"ramp needs t1 > t0 (t0={self.t0}, t1={self.t1})")

    def __call__(self, t):
        s = min(max((t - self.t0) / (self.t1 - self.t0), 0.0), 1.0)
        return float(self.value) * s


@dataclass(frozen=True)
class Table(Amplitude):
    """Piecewise-linear through the points (``t[i]``, ``value[i]``), constant beyond the ends."""

    t: Sequence[float] = (0.0, 1.0)
    value: Sequence[float] = (0.0, 1.0)
    kind = "table"

    def __post_init__(self):
        t = np.asarray(self.t, float)
        if t.ndim != 1 or t.size < 1 or t.size != np.asarray(self.value).size:
            raise ValueError("table needs t and value of the same length (at least 1)")
        if np.any(np.diff(t) <= 0):
            raise ValueError("table times t must be strictly increasing")
        object.__setattr__(self, "t", tuple(float(x) for x in t))
        object.__setattr__(self, "value", tuple(float(x) for x in self.value))

    def __call__(self, t):
        return float(np.interp(t, self.t, self.value))


@dataclass(frozen=True)
class Sine(Amplitude):
    """``amplitude * sin(omega (t - t0) + phase)`` for t >= t0 (0 before), optionally up to t1."""

    omega: float = 1.0
    amplitude: float = 1.0
    phase: float = 0.0
    t0: float = 0.0
    t1: float = math.inf
    kind = "sine"

    def __call__(self, t):
        if t < self.t0 or t > self.t1:
            return 0.0
        return float(self.amplitude) * math.sin(self.omega * (t - self.t0) + self.phase)


@dataclass(frozen=True)
class Rectangular(Amplitude):
    """``value`` on the closed interval [t0, t1], 0 elsewhere.

    A time-stepping scheme samples the pulse at its step times: with the trapezoidal rule and a step
    landing on ``t1`` the applied impulse is ``value * (t1 - t0 + h/2)``.
    """

    t1: float = 1.0
    value: float = 1.0
    t0: float = 0.0
    kind = "rectangular"

    def __post_init__(self):
        if not self.t1 >= self.t0:
            raise ValueError(f"rectangular pulse needs t1 >= t0 (t0={self.t0}, t1={self.t1})")

    def __call__(self, t):
        return float(self.value) if self.t0 <= t <= self.t1 else 0.0


@dataclass(frozen=True)
class Hat(Amplitude):
    """Triangle: 0 at ``t0``, ``value`` at ``t_peak``, 0 at ``t1`` and after."""

    t_peak: float = 1.0
    t1: float = 2.0
    value: float = 1.0
    t0: float = 0.0
    kind = "hat"

    def __post_init__(self):
        if not (self.t0 < self.t_peak < self.t1):
            raise ValueError("hat pulse needs t0 < t_peak < t1")

    def __call__(self, t):
        if t <= self.t0 or t >= self.t1:
            return 0.0
        if t <= self.t_peak:
            return float(self.value) * (t - self.t0) / (self.t_peak - self.t0)
        return float(self.value) * (self.t1 - t) / (self.t1 - self.t_peak)


@dataclass(frozen=True)
class Expression(Amplitude):
    """A formula of ``t`` with named ``parameters`` (name -> number), e.g. the spin-up's hub angle
    ``Expression("W/T*(t**2/2 - 2*(T/(2*pi))**2*sin(pi*t/T)**2) if t <= T else W*(t - T/2)",
    {"T": 15.0, "W": 4.0})``.

    The grammar (numbers, ``t``, the parameters, ``pi``, ``e``, arithmetic, comparisons, ``and or
    not``, ``a if cond else b`` and the functions of :data:`gebeam.formula.FUNCTIONS`) is checked
    and compiled once, here (:func:`gebeam.formula.compile_formula`: no ``eval`` of the text); a
    bad formula raises :class:`~gebeam.formula.FormulaError`.  Called with an array of times it
    returns the array of values (vectorised); with one time, a float.
    """

    formula: str = "1.0"
    parameters: Mapping[str, float] = field(default_factory=dict)
    kind = "expression"

    def __post_init__(self):
        f = compile_formula(self.formula, self.parameters)
        object.__setattr__(self, "parameters", {str(k): float(v) for k, v in dict(self.parameters).items()})
        object.__setattr__(self, "_f", f)

    def __call__(self, t):
        return self._f(t)

    def __hash__(self):
        return hash((self.formula, tuple(sorted(self.parameters.items()))))

    def __reduce__(self):  # pickled as its text (the compiled function is not picklable): compiled again
        return type(self), (self.formula, dict(self.parameters))


@dataclass(frozen=True)
class Function(Amplitude):
    """Wrap a Python callable ``f(t)``; models using it can be run but not saved to a file."""

    f: Callable[[float], float] = field(default=lambda t: 1.0)
    kind = "function"

    def __call__(self, t):
        return float(self.f(t))


AMPLITUDES = {c.kind: c for c in (Constant, Ramp, Table, Sine, Rectangular, Hat, Expression)}


def as_amplitude(a) -> Amplitude:
    """Turn a number, an :class:`Amplitude` or a callable into an :class:`Amplitude`."""
    if isinstance(a, Amplitude):
        return a
    if isinstance(a, (int, float)) and not isinstance(a, bool):
        return Constant(float(a))
    if callable(a):
        return Function(a)
    raise TypeError(f"an amplitude must be a number, an Amplitude or a callable, not {type(a).__name__}")
