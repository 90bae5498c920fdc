"""Model files: TOML text for a :class:`~gebeam.model.Model` and its :class:`~gebeam.analysis.Analysis`.

The format is a set of typed models on pydantic v2 (one class per TOML table, below): each key's
type, default, meaning, units and checks are declared once, there.  From them come the validation
(:func:`load_model`: the whole file is checked before anything runs, and every problem becomes a
:class:`ModelFileError` whose message is one line ``<file>: <key path>: <what is wrong>``, with a
suggestion for a misspelt name), the JSON Schema that editors use to check and complete model files
(:func:`json_schema`, ``gebeam schema``) and ``docs/model-format.md`` (:func:`format_doc`,
``gebeam schema --markdown``).

>>> text = '''
... schema_version = 1
... [sections.steel]
... EA = 1e4
... GA1 = 1e4
... GA2 = 1e4
... EI1 = 500.0
... EI2 = 500.0
... GJ = 500.0
... rhoA = 1.0
... rhoI = [10.0, 10.0, 20.0]
... [[beams]]
... name = "arm"
... type = "line"
... start = [0, 0, 0]
... end = [10, 0, 0]
... n_elements = 5
... order = 2
... section = "steel"
... [[supports]]
... nodes = "arm.start"
... dofs = "all"
... [[loads]]
... type = "point"
... nodes = "arm.end"
... force = [0, -1, 0]
... amplitude = {type = "ramp", t1 = 1.0}
... [analysis]
... t_end = 1.0
... dt = 0.1
... '''
>>> model, analysis = loads_model(text, overrides=["analysis.dt=0.05"])
>>> model.beams[0].n_elements, analysis.dt
(5, 0.05)
>>> loads_model(dumps_model(model, analysis)) == (model, analysis)
True
>>> loads_model(text.replace("n_elements = 5", "n_element = 5"))
Traceback (most recent call last):
...
gebeam.io.errors.ModelFileError: <string>: beams[0].n_element: unknown key (did you mean 'n_elements'?)
"""

# How to add keys (for a new analysis kind, a load, an amplitude, ...)
# --------------------------------------------------------------------
# Each TOML table is a subclass of _Table below.  A key is a class attribute with a type from the
# "value types" section (Float, Int, Bool, Str, Vec3, Amplitude, ... : strict TOML types, finite
# numbers) and a ``key(default, "meaning", "units", ...)`` (constraints as pydantic's gt/ge/lt/le,
# min_length, ...; no default means required).  Checks that involve several keys, and the gebeam
# object the table stands for, go in the table's ``build()``; ``raise _Invalid("key", "what is wrong")``
# there names the key in the error.  Nothing else is needed: the error messages, the JSON Schema
# and the documentation follow from the class.
#
# * A new analysis kind ("path", "buckling", "modal"): add its name to ``AnalysisTable.kind``'s
#   Literal; give its settings a table of their own (a class like ``NewtonTable``, used as a key of
#   ``AnalysisTable`` with ``key(default_factory=..., default_doc="see [analysis.modal]")``) and turn
#   them into the object its driver takes in ``AnalysisTable.build``; list the new table in
#   ``TABLES`` and ``_DOC_SECTIONS`` (it then gets its section in docs/model-format.md; a test checks
#   that TABLES has every table).  Then regenerate the docs:
#   ``gebeam schema --markdown -o docs/model-format.md --overwrite`` (a test fails while they are stale).
# * A new variant of a tagged table (a load ``type``, an amplitude ``type``, a beam ``type``): a class
#   with ``type: Literal["name"]``, added to the Union (``Load``, ``AmplitudeTable``, ``Beam``), and its
#   saving in ``_item_dicts``/``_amp_dict`` if it has no dataclass of its own.
# * A key path in an error message is the TOML path: tables by name, arrays by [index]; the tags of
#   unions never appear in it.

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import inspect
import json
import math
import pickle
import re
import tomllib
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import annotated_types as at
import numpy as np
from pydantic import (
    AfterValidator,
    AllowInfNan,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    PrivateAttr,
    Strict,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic.fields import FieldInfo
from pydantic_core import PydanticCustomError

from ..amplitudes import AMPLITUDES, Amplitude, Constant, Expression, Hat, Ramp, Rectangular, Sine, Table
from ..analysis import Analysis
from ..buckling import BucklingSettings
from ..eigen import EIGENSOLVERS
from ..formula import FormulaError
from ..integrators import INTEGRATORS, Static
from ..modal import ABOUT, ModalSettings
from ..model import (
    DOF_NAMES,
    Arc,
    Damping,
    DistributedLoad,
    Gravity,
    InitialVelocity,
    Line,
    Model,
    NodeSet,
    Point,
    PointLoad,
    PointMass,
    Polyline,
    PrescribedDisplacement,
    PrescribedRotation,
    Support,
    Tie,
)
from ..newton import NewtonSettings
from ..section import Section
from ..solver import MAX_CUTS, MAX_STEPS
from ..stability import PathSettings
from .errors import ModelFileError

__all__ = ["ModelFileError", "SCHEMA_VERSION", "ModelTemplate", "load_model", "loads_model", "save_model",
           "dumps_model", "apply_overrides", "format_doc", "write_doc", "json_schema", "dumps_toml", "ModelFileTable"]

SCHEMA_VERSION = 1


class _Invalid(ValueError):
    """Raised in a table's ``build()``: ``key`` (relative to the table, "" for the table) is wrong."""

    def __init__(self, key: str, what: str):
        super().__init__(what)
        self.key, self.what = key, what


def _fail(what: str, key: str = ""):
    """The pydantic error of a check (an error of the key ``key`` of the table being validated)."""
    return PydanticCustomError("gebeam", "{what}", {"what": what, "key": key})


# ==============================================================================================
# value types
# ==============================================================================================
class _Doc(str):
    """Annotated metadata: how the documentation names a type ("array of 3 floats")."""


def _kind(v) -> str:
    if isinstance(v, bool):
        return f"boolean {str(v).lower()}"
    if isinstance(v, (int, float)):
        return f"number {v!r}"
    if isinstance(v, str):
        return f"string {v!r}"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "an array"
    return type(v).__name__


def _toml_kind(v):
    """The TOML type of a value, for unions chosen by it (a number or a table, ...)."""
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, (int, float)):
        return "number"
    if isinstance(v, str):
        return "string"
    if isinstance(v, dict):
        return "table"
    if isinstance(v, list):
        return "array"
    return None


def _check(test, what):
    """An AfterValidator: ``what(v)`` is the message when ``test(v)`` is false."""
    def check(v):
        if not test(v):
            raise _fail(what(v))
        return v
    return AfterValidator(check)


Float = Annotated[float, Strict(), AllowInfNan(False)]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Str = Annotated[str, Strict()]
Vec3 = Annotated[tuple[Float, ...], Field(min_length=3, max_length=3), _Doc("array of 3 floats")]
NonzeroVec3 = Annotated[Vec3, _check(lambda v: any(x != 0.0 for x in v), lambda v: "must not be the zero vector")]


def _one_of(*values):
    """An integer that is one of ``values``."""
    text = ", ".join(map(str, values[:-1])) + f" or {values[-1]}"
    return Annotated[Int, _check(lambda v: v in values, lambda v: f"must be {text}, got {v}"),
                     Field(json_schema_extra={"enum": list(values)})]


def key(default: Any = ..., doc: str = "", units: str = "-", *, default_doc: str | None = None, **kw) -> Any:
    """A key of a table: ``default`` (none: required), meaning, units (the dimension, in the docs'
    terms), and pydantic's constraints (``gt=0``, ``min_length=1``, ...)."""
    extra = {"x-units": units} if units != "-" else {}
    extra.update(kw.pop("json_schema_extra", {}))
    if default_doc is not None:
        extra["x-default"] = default_doc
    if isinstance(default, Constant):  # the schema shows the number a file would give
        extra["default"] = default.value
    if "default_factory" in kw:
        return Field(description=doc, json_schema_extra=extra, **kw)
    return Field(default, description=doc, json_schema_extra=extra, **kw)


class _Table(BaseModel):
    """A TOML table with known keys (any other is an error) and the gebeam object it describes."""

    # defer_build: the validators are built once, for the whole file's table, at the first load (15 ms
    # less than building each table's own at import; benchmarks/model_file_load.py)
    model_config = ConfigDict(extra="forbid", field_title_generator=lambda name, info: name, defer_build=True)
    _value: Any = PrivateAttr(None)

    def build(self):
        """The object this table stands for (raises :class:`_Invalid` for what involves several keys)."""
        return self

    @model_validator(mode="after")
    def _build(self):
        try:
            self._value = self.build()
        except _Invalid as e:
            raise _fail(e.what, e.key) from None
        except (ValueError, TypeError) as e:
            raise _fail(str(e)) from None
        return self


def _value(table):
    """The object a validated table stands for."""
    return table._value


def built(cls, *meta):
    """A key whose value is the table ``cls``, given to the parent as the object it builds."""
    return Annotated[cls, AfterValidator(_value), *meta]


# ==============================================================================================
# the tables
# ==============================================================================================
_AMP_UNITS = "load factor (-) or prescribed value"


def _after(c, a, b, strict=True):
    ok = getattr(c, b) > getattr(c, a) if strict else getattr(c, b) >= getattr(c, a)
    if not ok:
        raise _Invalid(b, f"must be {'>' if strict else '>='} {a} ({getattr(c, a):g}), got {getattr(c, b):g}")


class ConstantAmplitude(_Table):
    """a(t) = value."""

    type: Literal["constant"]
    value: Float = key(1.0, "the constant value", _AMP_UNITS)

    def build(self):
        return Constant(self.value)


class RampAmplitude(_Table):
    """0 up to t0, linear to value at t1, value afterwards (t1 > t0)."""

    type: Literal["ramp"]
    t1: Float = key(1.0, "end of the ramp", "time")
    value: Float = key(1.0, "value reached at t1 and kept", _AMP_UNITS)
    t0: Float = key(0.0, "start of the ramp (0 before)", "time")

    def build(self):
        _after(self, "t0", "t1")
        return Ramp(t1=self.t1, value=self.value, t0=self.t0)


class TableAmplitude(_Table):
    """Piecewise linear through (t[i], value[i]), constant beyond the ends."""

    type: Literal["table"]
    t: Annotated[tuple[Float, ...], _check(lambda v: all(b > a for a, b in zip(v[:-1], v[1:])),
                                           lambda v: "times must be strictly increasing")] = key(
        doc="times, strictly increasing", units="time", min_length=1)
    value: tuple[Float, ...] = key(doc="values at the times t", units=_AMP_UNITS, min_length=1)

    def build(self):
        if len(self.t) != len(self.value):
            raise _Invalid("value", f"must have as many entries as t ({len(self.t)}), got {len(self.value)}")
        return Table(t=self.t, value=self.value)


class SineAmplitude(_Table):
    """amplitude * sin(omega (t - t0) + phase) for t0 <= t <= t1, 0 outside."""

    type: Literal["sine"]
    omega: Float = key(1.0, "angular frequency", "1/time")
    amplitude: Float = key(1.0, "amplitude", _AMP_UNITS)
    phase: Float = key(0.0, "phase", "rad")
    t0: Float = key(0.0, "start (0 before)", "time")
    t1: Float | None = key(None, "end (0 after); omit for no end", "time", default_doc="no end")

    def build(self):
        if self.t1 is not None:
            _after(self, "t0", "t1", strict=False)
        return Sine(omega=self.omega, amplitude=self.amplitude, phase=self.phase, t0=self.t0,
                    t1=math.inf if self.t1 is None else self.t1)


class RectangularAmplitude(_Table):
    """value on the closed interval [t0, t1], 0 elsewhere (t1 >= t0)."""

    type: Literal["rectangular"]
    t1: Float = key(1.0, "end of the pulse (included)", "time")
    value: Float = key(1.0, "value on [t0, t1]", _AMP_UNITS)
    t0: Float = key(0.0, "start of the pulse", "time")

    def build(self):
        _after(self, "t0", "t1", strict=False)
        return Rectangular(t1=self.t1, value=self.value, t0=self.t0)


class HatAmplitude(_Table):
    """Triangle: 0 at t0, value at t_peak, 0 at t1 and after (t0 < t_peak < t1)."""

    type: Literal["hat"]
    t_peak: Float = key(1.0, "time of the peak", "time")
    t1: Float = key(2.0, "end (0 after)", "time")
    value: Float = key(1.0, "peak value", _AMP_UNITS)
    t0: Float = key(0.0, "start (0 before)", "time")

    def build(self):
        _after(self, "t0", "t_peak")
        _after(self, "t_peak", "t1")
        return Hat(t_peak=self.t_peak, t1=self.t1, value=self.value, t0=self.t0)


class ExpressionAmplitude(_Table):
    """A formula of the time `t` and named parameters, e.g.
    `{type = "expression", formula = "A * sin(omega * t) if t < T else 0", parameters = {A = 2.0, omega = 3.0,
    T = 5.0}}`.
    A formula has numbers, `t`, the parameters, `pi`, `e`, `+ - * / // % **`, comparisons (`0 <= t < 1`),
    `and or not`, `a if condition else b`, and the functions sin cos tan asin acos atan atan2 sinh
    cosh tanh exp log log10 sqrt abs sign floor ceil min max clip where step (step(x) = 1 for x >= 0,
    else 0). It is parsed and checked when the file is read (it is never run as Python code); an
    unknown name or a syntax error is an error of the file."""

    type: Literal["expression"]
    formula: Str = key(doc="the formula of t", units=_AMP_UNITS)
    parameters: dict[str, Float] = key({}, "named numbers the formula uses, `{name = value, ...}`")

    def build(self):
        for name in self.parameters:
            try:
                Expression("0.0", {name: 0.0})
            except FormulaError as e:
                raise _Invalid(f"parameters.{_key(name)}", str(e)) from None
        try:
            a = Expression(self.formula, self.parameters)
        except FormulaError as e:
            raise _Invalid("formula", str(e)) from None
        v0 = a(0.0)
        if not math.isfinite(v0):
            raise _Invalid("formula", f"is {v0} at t = 0")
        return a


AmplitudeTable = Annotated[Union[ConstantAmplitude, RampAmplitude, TableAmplitude, SineAmplitude,  # noqa: UP007
                                 RectangularAmplitude, HatAmplitude, ExpressionAmplitude],
                           Field(discriminator="type"), AfterValidator(_value)]
AMPLITUDE_DOC = ("A time function a(t). Give a number for a constant, or an inline table with a `type` key, "
                 "e.g. `amplitude = {type = \"ramp\", t1 = 2.0, value = 1.0}`.")
Amplitude_ = Annotated[Union[Annotated[Float, AfterValidator(Constant), Tag("number")],  # noqa: UP007
                             Annotated[AmplitudeTable, Tag("table")]],
                       Discriminator(_toml_kind), _Doc("float or amplitude table")]


# ---- sections --------------------------------------------------------------------------------
_STIFF = [("EA", "axial stiffness (along t3)", "force"),
          ("GA1", "shear stiffness along t1", "force"),
          ("GA2", "shear stiffness along t2", "force"),
          ("EI1", "bending stiffness about t1", "force*length^2"),
          ("EI2", "bending stiffness about t2", "force*length^2"),
          ("GJ", "torsional stiffness (about t3)", "force*length^2")]


def _rhoI_kind(v):
    if isinstance(v, list):
        return "matrix" if v and all(isinstance(r, list) for r in v) else "vector"
    return "number" if _toml_kind(v) == "number" else None


def _nonnegative_inertia(v):
    a = np.asarray(v, float)
    if a.ndim == 0 and not a >= 0:
        raise _fail(f"must be >= 0, got {float(a):g}")
    if a.ndim == 1 and not np.all(a >= 0):
        raise _fail(f"must be >= 0, got {list(v)}")
    return v  # 3x3: checked (symmetric, positive semi-definite) by Section


RhoI = Annotated[Union[Annotated[Float, Tag("number")], Annotated[Vec3, Tag("vector")],  # noqa: UP007
                       Annotated[tuple[Vec3, ...], Field(min_length=3, max_length=3), Tag("matrix")]],
                 Discriminator(_rhoI_kind), AfterValidator(_nonnegative_inertia),
                 _Doc("float, array of 3 floats, or 3x3 array")]
Matrix6 = Annotated[tuple[Annotated[tuple[Float, ...], Field(min_length=6, max_length=6)], ...],
                    Field(min_length=6, max_length=6), _Doc("6x6 array of floats")]


class SectionTable(_Table):
    """Cross-section properties in the section frame (t1, t2 span the cross-section, t3 is normal to it).
    Stiffness C = diag(GA1, GA2, EA, EI1, EI2, GJ) unless the full matrix `C` is given."""

    model_config = ConfigDict(json_schema_extra={"anyOf": [{"required": ["C"]},
                                                           {"required": [n for n, _, _ in _STIFF]}]})

    EA: Float | None = key(None, _STIFF[0][1], _STIFF[0][2], default_doc="required without C", gt=0)
    GA1: Float | None = key(None, _STIFF[1][1], _STIFF[1][2], default_doc="required without C", gt=0)
    GA2: Float | None = key(None, _STIFF[2][1], _STIFF[2][2], default_doc="required without C", gt=0)
    EI1: Float | None = key(None, _STIFF[3][1], _STIFF[3][2], default_doc="required without C", gt=0)
    EI2: Float | None = key(None, _STIFF[4][1], _STIFF[4][2], default_doc="required without C", gt=0)
    GJ: Float | None = key(None, _STIFF[5][1], _STIFF[5][2], default_doc="required without C", gt=0)
    rhoA: Float = key(0.0, "mass per unit length", "mass/length", ge=0)
    rhoI: RhoI = key(0.0, "rotational inertia per unit length in the section frame: a 3x3 matrix, 3 numbers "
                     "diag(I1, I2, J), or one number I meaning diag(I, I, 2I)", "mass*length")
    C: Matrix6 | None = key(None, "full symmetric positive definite 6x6 stiffness in the order Gamma1, Gamma2, "
                            "Gamma3, K1, K2, K3 (overrides the six scalars)",
                            "force, force*length, force*length^2 by block")
    name: Str | None = key(None, "name kept in the Section object", default_doc="the table's name")

    def build(self):
        if self.C is None:
            for name, _, _ in _STIFF:
                if getattr(self, name) is None:
                    raise _Invalid(name, "missing key (or give the full 6x6 stiffness C)")
        kw = {name: (getattr(self, name) or 0.0) for name, _, _ in _STIFF}
        try:
            return Section(**kw, rhoA=self.rhoA, rhoI=self.rhoI, C_full=self.C, name=self.name or "")
        except ValueError as e:
            msg = str(e)
            where = "rhoI" if "rhoI" in msg else "rhoA" if "rhoA" in msg else "C" if self.C is not None else ""
            raise _Invalid(where, msg.split(": ", 1)[-1]) from None


SectionRef = Annotated[Union[Annotated[Str, Tag("string")], Annotated[built(SectionTable), Tag("table")]],  # noqa: UP007
                       Discriminator(_toml_kind), _Doc("string (a name in [sections]) or section table")]


class SectionRangeTable(_Table):
    """Elements first..last of the beam get another section."""

    first: Int = key(doc="first element (0-based, within the beam)", ge=0)
    last: Int = key(doc="last element (included)", ge=0)
    section: SectionRef = key(doc="section of these elements")

    def build(self):
        return (self.first, self.last, self.section)


# ---- beams -----------------------------------------------------------------------------------
class _BeamTable(_Table):
    name: Str = key(doc="unique beam name; defines the node sets NAME, NAME.start, NAME.end")
    n_elements: Int = key(1, "number of elements", ge=1)
    order: _one_of(1, 2, 3) = key(1, "element order: 1 linear, 2 quadratic, 3 cubic")
    section: SectionRef = key(doc="the beam's section: a name in [sections] or an inline table")
    orientation: NonzeroVec3 | None = key(None, "approximate direction of the section axis t1 (turned normal "
                                          "to the tangent)", default_doc="automatic")
    section_ranges: Annotated[list[built(SectionRangeTable)], _Doc("array of tables")] = key(
        [], "other sections on element ranges: `[{first = 0, last = 2, section = \"stiff\"}]`")

    def _common(self):
        return dict(name=self.name, order=self.order, section=self.section, orientation=self.orientation,
                    section_ranges=list(self.section_ranges))

    def _check_orientation(self, tangent, where=""):
        if self.orientation is None:
            return
        t = np.asarray(tangent, float) / np.linalg.norm(tangent)
        o = np.asarray(self.orientation, float)
        if np.linalg.norm(o - np.dot(o, t) * t) < 1e-8 * np.linalg.norm(o):
            raise _Invalid("orientation", f"is parallel to the beam axis{where}")


class LineBeam(_BeamTable):
    """A straight beam from start to end."""

    type: Literal["line"]
    start: Vec3 = key(doc="first end point", units="length")
    end: Vec3 = key(doc="second end point", units="length")

    def build(self):
        if self.start == self.end:
            raise _Invalid("end", "zero-length beam: end equals start")
        self._check_orientation(np.subtract(self.end, self.start))
        return Line(start=self.start, end=self.end, n_elements=self.n_elements, **self._common())


class PolylineBeam(_BeamTable):
    """A beam through points, straight between them."""

    type: Literal["polyline"]
    n_elements: Annotated[Union[Annotated[Annotated[Int, Field(ge=1)], Tag("number")],  # noqa: UP007
                                Annotated[list[Annotated[Int, Field(ge=1)]], Field(min_length=1), Tag("array")]],
                          Discriminator(_toml_kind), _Doc("integer or array of integers")] = key(
        1, "elements per segment: one integer for all, or one per segment")
    points: Annotated[tuple[Vec3, ...], _Doc("array of [x, y, z] points (at least 2)")] = key(
        doc="the points; kinks are shared nodes (frames)", units="length", min_length=2)

    def build(self):
        pts = self.points
        for i in range(1, len(pts)):
            if pts[i] == pts[i - 1]:
                raise _Invalid(f"points[{i}]", f"zero-length segment: equals points[{i - 1}]")
        for i in range(1, len(pts)):
            self._check_orientation(np.subtract(pts[i], pts[i - 1]), f" (segment {i - 1})")
        ne = self.n_elements
        if isinstance(ne, list) and len(ne) != len(pts) - 1:
            raise _Invalid("n_elements", f"expected one count per segment ({len(pts) - 1}), got {len(ne)}")
        return Polyline(points=pts, n_elements=list(ne) if isinstance(ne, list) else ne, **self._common())


class ArcBeam(_BeamTable):
    """A circular arc from start around center. The section axis t1 defaults to normal."""

    type: Literal["arc"]
    start: Vec3 = key(doc="first end point", units="length")
    center: Vec3 = key(doc="centre of the circle", units="length")
    angle: Float = key(doc="angle turned, right-handed about normal", units="rad")
    normal: NonzeroVec3 = key((0.0, 0.0, 1.0), "normal of the arc's plane (normalised)")

    def build(self):
        r = np.subtract(self.start, self.center)
        if np.linalg.norm(r) == 0.0:
            raise _Invalid("center", "zero-length beam: center equals start (radius 0)")
        if self.angle == 0.0:
            raise _Invalid("angle", "zero-length beam: angle is 0")
        n = np.asarray(self.normal)
        if abs(np.dot(r, n)) > 1e-9 * np.linalg.norm(r) * np.linalg.norm(n):
            raise _Invalid("normal", "must be normal to start - center")
        self._check_orientation(np.cross(n, r), " at the start")
        return Arc(start=self.start, center=self.center, angle=self.angle, normal=self.normal,
                   n_elements=self.n_elements, **self._common())


Beam = Annotated[Union[LineBeam, PolylineBeam, ArcBeam], Field(discriminator="type"), AfterValidator(_value)]  # noqa: UP007
BEAM_DOC = ("Each `[[beams]]` table is one beam; `type` selects its geometry. Beams meeting at a point share "
            "the node there (coincident nodes are merged).")


# ---- node sets, supports, prescribed motion --------------------------------------------------
class NodeSetTable(_Table):
    """A named set of nodes, by index (`nodes`) or nearest to points (`near`). Automatic node sets: `all`,
    and for each beam NAME: `NAME` (its nodes), `NAME.start`, `NAME.end`; with a single beam also
    `start` and `end`."""

    name: Str = key(doc="unique name, different from the automatic ones")
    nodes: list[Annotated[Int, Field(ge=0)]] | None = key(None, "global node indices (0-based)", min_length=1)
    near: Annotated[list[Vec3], _Doc("array of [x, y, z] points")] | None = key(
        None, "the nodes nearest to these points", "length", min_length=1)

    def build(self):
        if (self.nodes is None) == (self.near is None):
            raise _Invalid("", "give exactly one of nodes or near")
        return NodeSet(name=self.name, nodes=self.nodes, near=self.near)


def _dofs_all(v):
    if v != "all":
        close = difflib.get_close_matches(v, ["all", *DOF_NAMES], n=1, cutoff=0.6)
        raise _fail(f"{v!r} is not \"all\" or an array of DOF names" + (
            f" (did you mean {close[0]!r}?)" if close else
            ' (clamped: "all", pinned: ["ux", "uy", "uz"], hinge about z: ["ux", "uy", "uz", "rx", "ry"])'))
    return DOF_NAMES


def _dofs_unique(v):
    if len(set(v)) != len(v):
        raise _fail(f"a DOF is listed twice in {list(v)}")
    return tuple(v)


Dofs = Annotated[Union[Annotated[Str, AfterValidator(_dofs_all), Field(json_schema_extra={"const": "all"}),  # noqa: UP007
                                 Tag("string")],
                       Annotated[list[Literal[DOF_NAMES]], Field(min_length=1), AfterValidator(_dofs_unique),
                                 Tag("array")]],
                 Discriminator(_toml_kind), _Doc('"all" or array of DOF names (ux uy uz rx ry rz)')]


class SupportTable(_Table):
    """Fix DOFs of a node set. Rotation DOFs are components of the spatial rotation increment."""

    nodes: Str = key(doc="node set")
    dofs: Dofs = key("all", "fixed DOFs: \"all\" (clamped), [\"ux\", \"uy\", \"uz\"] (pinned), "
                     "[\"ux\", \"uy\", \"uz\", \"rx\", \"ry\"] (hinge about z), ...")

    def build(self):
        return Support(nodes=self.nodes, dofs=DOF_NAMES if self.dofs == "all" else self.dofs)


class DisplacementPrescribed(_Table):
    """Displacement history u_dof(t) = amplitude(t) of a node set."""

    type: Literal["displacement"]
    nodes: Str = key(doc="node set")
    dof: Literal["ux", "uy", "uz"] = key("ux", "the translation DOF")
    amplitude: Amplitude_ = key(doc="displacement history u(t)", units="length")

    def build(self):
        return PrescribedDisplacement(nodes=self.nodes, dof=self.dof, amplitude=self.amplitude)


class RotationPrescribed(_Table):
    """Rotation of a node set by the angle amplitude(t) about a fixed axis (prescribes rx, ry, rz)."""

    type: Literal["rotation"]
    nodes: Str = key(doc="node set")
    axis: NonzeroVec3 = key((0.0, 0.0, 1.0), "fixed rotation axis (normalised)")
    amplitude: Amplitude_ = key(doc="rotation angle history psi(t)", units="rad")

    def build(self):
        return PrescribedRotation(nodes=self.nodes, axis=self.axis, amplitude=self.amplitude)


Prescribed = Annotated[Union[DisplacementPrescribed, RotationPrescribed], Field(discriminator="type"),  # noqa: UP007
                       AfterValidator(_value)]
PRESCRIBED_DOC = "Prescribed motion of a node set; the DOFs it drives must not also be fixed by a support."

# ---- points, point masses, ties (the open DOF model) -----------------------------------------
class PointTable(_Table):
    """A node of its own, outside every element, with the node set `name`: it carries a point mass or,
    tied to a beam's node, the node of a joint."""

    name: Str = key(doc="its node set's name, different from the beams' and the other node sets'")
    position: Vec3 = key(doc="position", units="length")

    def build(self):
        return Point(name=self.name, position=self.position)


class PointMassTable(_Table):
    """A rigid point mass on each node of a node set (a beam's node or a point); gravity acts on it."""

    nodes: Str = key(doc="node set")
    mass: Float = key(0.0, "mass", "mass", ge=0)
    J: Annotated[list[Float], Field(min_length=3, max_length=3), _Doc("[Jxx, Jyy, Jzz]")] = key(
        [0.0, 0.0, 0.0], "principal rotational inertias about the global axes x, y, z", "mass*length^2")

    def build(self):
        if min(self.J) < 0:
            raise _Invalid("J", f"inertias must be >= 0, got {list(self.J)}")
        return PointMass(nodes=self.nodes, mass=self.mass, J=tuple(self.J))


class TieTable(_Table):
    """A linear constraint: the DOFs `dofs` of each node of `nodes` equal those of the node of `to` in the
    same place of its set (sets of one size), eliminated from the system. Tying all DOFs of two coincident
    nodes joins them rigidly; tying the translations alone is a ball joint."""

    nodes: Str = key(doc="node set whose DOFs follow (each node tied to one node, tied to none itself)")
    to: Str = key(doc="node set they follow")
    dofs: Dofs = key("all", "tied DOFs: \"all\" or an array of DOF names")

    def build(self):
        if self.nodes == self.to:
            raise _Invalid("to", "must name another node set than nodes")
        return Tie(nodes=self.nodes, to=self.to, dofs=DOF_NAMES if self.dofs == "all" else self.dofs)


# ---- loads -----------------------------------------------------------------------------------
_FOLLOWER = "false: fixed spatial directions (dead); true: given in the reference configuration, turning " \
            "with the nodes (follower)"


class PointLoadTable(_Table):
    """Force and moment on each node of a node set, times amplitude(t)."""

    type: Literal["point"]
    nodes: Str = key(doc="node set; the load acts on each of its nodes")
    force: Vec3 = key((0.0, 0.0, 0.0), "force", "force")
    moment: Vec3 = key((0.0, 0.0, 0.0), "moment", "force*length")
    amplitude: Amplitude_ = key(Constant(1.0), "time function multiplying force and moment", default_doc="`1.0`")
    follower: Bool = key(False, _FOLLOWER)

    def build(self):
        return PointLoad(nodes=self.nodes, force=self.force, moment=self.moment, amplitude=self.amplitude,
                         follower=self.follower)


class DistributedLoadTable(_Table):
    """Force and moment per unit reference length on a beam's elements (consistent nodal loads)."""

    type: Literal["distributed"]
    beam: Str = key("all", "beam name, or \"all\"")
    force: Vec3 = key((0.0, 0.0, 0.0), "force per unit reference length", "force/length")
    moment: Vec3 = key((0.0, 0.0, 0.0), "moment per unit reference length", "force")
    amplitude: Amplitude_ = key(Constant(1.0), "time function", default_doc="`1.0`")
    follower: Bool = key(False, _FOLLOWER)

    def build(self):
        return DistributedLoad(beam=self.beam, force=self.force, moment=self.moment, amplitude=self.amplitude,
                               follower=self.follower)


class GravityTable(_Table):
    """Dead distributed force rhoA * g on all elements."""

    type: Literal["gravity"]
    g: Vec3 = key((0.0, -9.81, 0.0), "acceleration of gravity", "length/time^2")
    amplitude: Amplitude_ = key(Constant(1.0), "time function", default_doc="`1.0`")

    def build(self):
        return Gravity(g=self.g, amplitude=self.amplitude)


Load = Annotated[Union[PointLoadTable, DistributedLoadTable, GravityTable], Field(discriminator="type"),  # noqa: UP007
                 AfterValidator(_value)]
LOAD_DOC = "Applied loads; `type` selects the kind."


# ---- damping, initial conditions -------------------------------------------------------------
def _windows_ok(v):
    for i, (a, b) in enumerate(v):
        if not b >= a:
            raise _fail(f"window {i} [{a:g}, {b:g}] must have t1 >= t0")
    return [tuple(w) for w in v]


class DampingTable(_Table):
    """Internal damping: proportional to velocity (seed eq. 25), or to the strain rates (stiffness-proportional)."""

    mu: Float = key(doc="damping coefficient (1/time for \"linear\" and \"angular\", time for \"stiffness\")",
                    units="1/time or time", ge=0)
    kind: Literal["linear", "angular", "stiffness"] = key(
        "linear", "\"linear\": force -mu M v (translational mass); \"angular\": moment -mu J omega (rotational "
        "inertia); \"stiffness\": section stresses mu C (dGamma/dt, dK/dt), C the section stiffness "
        "(Rayleigh's stiffness-proportional damping: damping ratio mu omega / 2 in a mode of frequency omega; "
        "not with the energy_momentum integrator)")
    windows: Annotated[list[Annotated[tuple[Float, ...], Field(min_length=2, max_length=2)]],
                       AfterValidator(_windows_ok), _Doc("array of [t0, t1] pairs")] = key(
        [], "active time windows; always active if empty", "time")

    def build(self):
        return Damping(mu=self.mu, kind=self.kind, windows=list(self.windows))


class InitialVelocityTable(_Table):
    """Initial velocity of a node set: the rigid field v = v0 + omega x (x - about), angular velocity omega."""

    nodes: Str = key("all", "node set")
    v: Vec3 = key((0.0, 0.0, 0.0), "translational velocity v0", "length/time")
    omega: Vec3 = key((0.0, 0.0, 0.0), "spatial angular velocity", "rad/time")
    about: Vec3 = key((0.0, 0.0, 0.0), "point of the rigid velocity field", "length")

    def build(self):
        return InitialVelocity(nodes=self.nodes, v=self.v, omega=self.omega, about=self.about)


# ---- analysis --------------------------------------------------------------------------------
class NewtonTable(_Table):
    """Newton-Raphson convergence controls."""

    rtol: Float = key(NewtonSettings.rtol, "relative residual tolerance", gt=0, lt=1)
    xtol: Float = key(NewtonSettings.xtol, "relative increment tolerance (with residual below sqrt(rtol))",
                      gt=0, lt=1)
    max_iter: Int = key(NewtonSettings.max_iter, "iterations per step at most", ge=1)

    def build(self):
        return NewtonSettings(rtol=self.rtol, xtol=self.xtol, max_iter=self.max_iter)


class StaticTable(_Table):
    """Static analysis: load stepping (loads are factor * F * amplitude(time), the factor through
    `load_factors` or `n_steps` increments up to 1) or, with `t_end` or `times`, a load history
    followed in pseudo-time (apply one load, then another, then remove the first, by their
    amplitudes; docs/stability.md)."""

    n_steps: Int = key(Static.n_steps, "equal load increments up to 1 (or pseudo-time steps up to t_end)", ge=1)
    load_factors: tuple[Float, ...] | None = key(None, "explicit load-factor schedule (overrides n_steps)",
                                                 default_doc="n_steps equal steps", min_length=1)
    time: Float = key(Static.time, "time at which amplitudes are evaluated (load stepping)", "time")
    t_end: Float | None = key(None, "follow the load history in pseudo-time: n_steps equal steps from 0 to t_end, "
                              "each evaluating every amplitude at its own time (factor 1)", "time",
                              default_doc="load stepping at `time`", gt=0)
    times: tuple[Float, ...] | None = key(None, "the load history's step times (instead of t_end)", "time",
                                          default_doc="none", min_length=1)

    def build(self):
        st = Static(n_steps=self.n_steps, load_factors=self.load_factors, time=self.time, t_end=self.t_end,
                    times=self.times)
        st.schedule()  # an unordered list of times is an error of the file
        return st


_NodeDof = Annotated[tuple[Str, Str],
                     _check(lambda v: v[1] in DOF_NAMES[:3], lambda v: f"the DOF must be ux, uy or uz, got {v[1]!r}"),
                     _Doc('array of 2 strings: node set and DOF, e.g. ["beam.end", "uy"]')]


class PathTable(_Table):
    """Arc-length path-following (`kind = "path"`, docs/stability.md): the load factor is an unknown;
    limit points, snap-backs and bifurcations are followed and located."""

    initial_increment: Float = key(PathSettings.initial_increment, "load-factor increment of the first step "
                                   "(sets the arc length; negative: load the other way); with displacement "
                                   "control, the DOF's increment per step")
    arc_length: Float | None = key(None, "initial arc length in the scaled norm (displacements / model size, "
                                   "rotations in rad), instead of initial_increment", default_doc="from "
                                   "initial_increment", gt=0)
    min_arc_length: Float | None = key(None, "smallest arc length after cuts", default_doc="initial / 2**max_cuts",
                                       gt=0)
    max_arc_length: Float | None = key(None, "largest arc length", default_doc="10 x initial", gt=0)
    target_iterations: Int = key(PathSettings.target_iterations, "Newton iterations a step aims at (the arc length "
                                 "adapts to them)", ge=1)
    max_steps: Int = key(PathSettings.max_steps, "path steps at most", ge=1)
    max_load_factor: Float = key(PathSettings.max_load_factor, "stop when |load factor| reaches this (the last step "
                                 "lands on it)", default_doc="no limit", gt=0)
    max_path_length: Float = key(PathSettings.max_path_length, "stop at this path length (scaled norm)",
                                 default_doc="no limit", gt=0)
    stop_dof: _NodeDof | None = key(None, "stop when this displacement reaches stop_value", default_doc="none")
    stop_value: Float | None = key(None, "the displacement of stop_dof at which the path stops", "length",
                                   default_doc="none")
    control: Literal["arc-length", "displacement"] = key(PathSettings.control, "the path parameter: Crisfield's "
                                                         "arc length, or the displacement of control_dof")
    control_dof: _NodeDof | None = key(None, "the DOF of displacement control", default_doc="none")
    constraint: Literal["crisfield", "riks", "ramm"] = key(PathSettings.constraint, "the arc-length constraint: "
                                                          "Crisfield's cylinder or sphere (psi), Riks' plane "
                                                          "normal to the predictor, Ramm's plane normal to the "
                                                          "step's increment")
    psi: Float = key(PathSettings.psi, "load term of the constraint: 0 cylindrical, > 0 spherical (the plane's "
                     "load component with riks or ramm)", ge=0)
    max_cuts: Int = key(PathSettings.max_cuts, "halvings of a failed step's arc length", ge=0, le=50)
    critical_points: Bool = key(PathSettings.critical_points, "locate limit points and bifurcations")
    branch_switch: Bool = key(PathSettings.branch_switch, "leave the first simple bifurcation along its mode")
    branch_direction: _one_of(1, -1) = key(PathSettings.branch_direction, "+1 or -1: which way along the mode")
    branch_step: Float = key(PathSettings.branch_step, "arc length of the first step on the secondary branch", gt=0)
    time: Float = key(PathSettings.time, "time at which the amplitudes are evaluated", "time")

    def build(self):
        if self.initial_increment == 0:
            raise _Invalid("initial_increment", "must not be zero")
        return PathSettings(**{name: getattr(self, name) for name in type(self).model_fields})


class BucklingTable(_Table):
    """Linearised buckling (`kind = "buckling"`, docs/stability.md): (K_0 + lambda K_1) phi = 0."""

    n_modes: Int = key(BucklingSettings.n_modes, "critical load factors and modes wanted", ge=1)
    shift: Float = key(BucklingSettings.shift, "the modes nearest this load factor")
    preload_factor: Float = key(BucklingSettings.preload_factor, "buckling about the static solution under this "
                                "factor times the loads (0: about the reference state)")
    preload_steps: Int = key(BucklingSettings.preload_steps, "load steps of the preload", ge=1)
    corotated: Bool = key(BucklingSettings.corotated, "take the nodes' prebuckling rotations out of the "
                          "derivative of the tangent (docs/stability.md, eq. 3)")
    eigensolver: Literal[EIGENSOLVERS] = key(BucklingSettings.eigensolver, "\"arpack\" (the default: Lanczos on "
                                             "the symmetric standard form for dead loads about a stable state, "
                                             "ARPACK's Arnoldi elsewhere) or \"block\" (block Krylov for dead "
                                             "loads; docs/stability.md)")
    time: Float = key(BucklingSettings.time, "time at which the amplitudes are evaluated", "time")

    def build(self):
        return BucklingSettings(**{name: getattr(self, name) for name in type(self).model_fields})


class ModalTable(_Table):
    """Modal analysis (`kind = "modal"`): natural frequencies, damping ratios and mode shapes
    (docs/modal.md)."""

    n_modes: Int = key(ModalSettings.n_modes, "how many modes (the lowest, or those nearest target_hz)", ge=1)
    about: Literal[ABOUT] = key(ModalSettings.about, "the state the modes are about: the unloaded reference, "
                                "the static solution ([analysis.static] schedule) or a dynamic run's state at "
                                "`time`")
    time: Float | None = key(None, "about = \"dynamic\": the time of the run's state (analysis.dt and integrator)",
                             "time", gt=0)
    target_hz: Float | None = key(None, "the modes nearest this frequency instead of the lowest", "1/time", ge=0,
                                  default_doc="the lowest")
    rayleigh_alpha: Float = key(0.0, "Rayleigh damping alpha M + beta K: alpha", "1/time", ge=0)
    rayleigh_beta: Float = key(0.0, "Rayleigh damping: beta", "time", ge=0)
    eigensolver: Literal[EIGENSOLVERS] = key(ModalSettings.eigensolver, "\"arpack\" (the default: single-vector "
                                             "Lanczos, ARPACK's where gebeam's own does not converge within its "
                                             "basis; Arnoldi for damped, gyroscopic or follower-load problems) "
                                             "or \"block\" (block Krylov, undamped modes; docs/modal.md)")
    rotation_speed: Float | None = key(None, "modes in a frame rotating at this rate (centrifugal stiffening, "
                                       "spin softening, Coriolis; docs/modal.md)", "rad/time")
    rotation_axis: NonzeroVec3 = key(ModalSettings.rotation_axis, "the rotation's axis")
    rotation_origin: Vec3 = key(ModalSettings.rotation_origin, "a point of the rotation's axis (the hub)", "length")
    campbell_speeds: tuple[Float, ...] | None = key(None, "a Campbell diagram: the modes at these rotation speeds "
                                                    "(increasing), tracked by MAC", "rad/time", min_length=1)
    load_factors: tuple[Float, ...] | None = key(None, "a load sweep (increasing factors): the modes about the "
                                                 "static state at each, flutter and divergence detected",
                                                 min_length=1)

    def build(self):
        return ModalSettings(**{f.name: getattr(self, f.name) for f in dataclasses.fields(ModalSettings)})


def integrator_fields(cls):
    """(name, type name, default) of the parameters of an integrator dataclass."""
    out = []
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None)
        out.append((f.name, _param_type(default), default))
    return out


def _param_type(default):
    return ("boolean" if isinstance(default, bool) else "integer" if isinstance(default, int) else
            "string" if isinstance(default, str) else
            "array of floats" if isinstance(default, (tuple, list)) else "float")


def _param_value(kind, v):
    """An integrator parameter checked against the type of its default, or the reason it is not."""
    if kind == "boolean":
        return v if isinstance(v, bool) else _Invalid("", f"expected true or false, got {_kind(v)}")
    if kind == "integer":
        return v if isinstance(v, int) and not isinstance(v, bool) else \
            _Invalid("", f"expected an integer, got {_kind(v)}")
    if kind == "string":
        return v if isinstance(v, str) else _Invalid("", f"expected a string, got {_kind(v)}")
    if kind == "array of floats":
        if not isinstance(v, list):
            return _Invalid("", f"expected an array of floats, got {_kind(v)}")
        out = [_param_value("float", x) for x in v]
        bad = [x for x in out if isinstance(x, _Invalid)]
        return bad[0] if bad else tuple(out)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return _Invalid("", f"expected a number, got {_kind(v)}")
    return float(v) if math.isfinite(v) else _Invalid("", f"must be a finite number, got {v}")


class AnalysisTable(_Table):
    """What to solve and how."""

    kind: Literal[Analysis.KINDS] = key("dynamic", "static load stepping, dynamic time stepping, arc-length "
                                        "path-following (`path`), linearised buckling (`buckling`) or modal analysis "
                                        "(`modal`, docs/modal.md)")
    t_end: Float = key(1.0, "end time (dynamic)", "time", gt=0)
    dt: Float = key(0.01, "time step (the last one is shortened to land on t_end)", "time", gt=0)
    integrator: Literal[tuple(INTEGRATORS)] = key("newmark", "time integrator, by name")
    integrator_parameters: dict[str, Any] = key({}, "parameters of the integrator (see below)",
                                                default_doc="the integrator's defaults")
    newton: built(NewtonTable) = key(default_factory=NewtonSettings, doc="Newton-Raphson controls",
                                     default_doc="see [analysis.newton]")
    static: built(StaticTable) = key(default_factory=Static, doc="static load stepping",
                                     default_doc="see [analysis.static]")
    path: built(PathTable) = key(default_factory=PathSettings, doc="path-following",
                                 default_doc="see [analysis.path]")
    buckling: built(BucklingTable) = key(default_factory=BucklingSettings, doc="linearised buckling",
                                         default_doc="see [analysis.buckling]")
    modal: built(ModalTable) | None = key(None, "modal analysis (kind = \"modal\")",
                                          default_doc="see [analysis.modal]")
    max_cuts: Int = key(Analysis.max_cuts, "a time step (or static load step) whose Newton iteration fails is "
                        "halved and retried up to this many times (down to dt / 2**max_cuts); 0: no step cutting",
                        ge=0, le=MAX_CUTS)
    tolerance: Float | None = key(None, "error control of a dynamic run: every step's local error estimate "
                                  "(displacements relative to the model size, rotations in rad) below this; dt "
                                  "is then the largest step and the output interval (docs/integrators.md, Error "
                                  "control)", default_doc="fixed steps", gt=0, lt=1)
    rotation_speed: Float | None = key(None, "a dynamic run in a frame rotating at this constant rate about "
                                       "rotation_axis through rotation_origin: the relative motion, with the "
                                       "centrifugal, Coriolis and gyroscopic terms, from the steady state at this "
                                       "speed (docs/modal.md, Rotating beams; not with energy_momentum)", "rad/time",
                                       default_doc="an inertial frame")
    rotation_axis: NonzeroVec3 = key((0.0, 0.0, 1.0), "the frame rotation's axis (with rotation_speed)")
    rotation_origin: Vec3 = key((0.0, 0.0, 0.0), "a point of the frame rotation's axis, the hub (with "
                                "rotation_speed)", "length")

    def build(self):
        cls = INTEGRATORS[self.integrator]
        fields = {n: t for n, t, _ in integrator_fields(cls)}
        params = {}
        for k, x in self.integrator_parameters.items():
            where = f"integrator_parameters.{_key(k)}"
            if k not in fields:
                hint = _suggest(k, fields) or (f"; {self.integrator} takes {', '.join(fields)}" if fields
                                               else f"; {self.integrator} takes no parameters")
                raise _Invalid(where, "unknown parameter" + hint)
            v = _param_value(fields[k], x)
            if isinstance(v, _Invalid):
                raise _Invalid(where, v.what)
            params[k] = v
        try:
            integrator = cls(**params)
        except (ValueError, TypeError) as e:
            raise _Invalid("integrator_parameters", str(e)) from None
        if self.kind == "dynamic":
            n_steps = math.ceil(self.t_end / self.dt - 1e-9)
            if n_steps > MAX_STEPS:
                raise _Invalid("", f"t_end = {self.t_end:g} with dt = {self.dt:g} would take {n_steps:.3g} time "
                               f"steps; at most {MAX_STEPS:.0e} (a larger dt or an earlier t_end)")
        if self.modal is not None and self.kind != "modal":
            raise _Invalid("modal", f"[analysis.modal] is for kind = \"modal\" (kind is {self.kind!r})")
        rotation = None
        if self.rotation_speed is not None:
            if self.kind != "dynamic":
                raise _Invalid("rotation_speed", f"is for kind = \"dynamic\" (kind is {self.kind!r}; the modes of a "
                               "rotating beam: [analysis.modal] rotation_speed)")
            if self.integrator == "energy_momentum":
                raise _Invalid("rotation_speed", "a run in a rotating frame needs newmark or generalized_alpha "
                               "(energy_momentum does not take the frame's terms)")
            from ..rotating import Rotation

            rotation = Rotation(self.rotation_speed, self.rotation_axis, self.rotation_origin)
        return Analysis(kind=self.kind, t_end=self.t_end, dt=self.dt, integrator=integrator, newton=self.newton,
                        static=self.static, max_cuts=self.max_cuts, path=self.path, buckling=self.buckling,
                        tolerance=self.tolerance, modal=self.modal, rotation=rotation)


class OutputTable(_Table):
    """What to store."""

    every: Int = key(1, "store every k-th time step (the last step is always stored)", ge=1)
    sections: Bool = key(True, "store strains and stress resultants at the Gauss points")

    def build(self):
        return {"every": self.every, "sections": self.sections}


class ModelFileTable(_Table):
    """Keys at the top of the file."""

    model_config = ConfigDict(title="gebeam model file")

    schema_version: Int = key(doc=f"version of this format; must be {SCHEMA_VERSION}",
                              json_schema_extra={"const": SCHEMA_VERSION})
    lumped_mass: Bool = key(False, "lump the translational mass (row sums) instead of the consistent mass")
    sections: dict[str, SectionTable] = key({}, "named sections, `[sections.NAME]`")
    beams: Annotated[list[Beam], _check(bool, lambda v: "a model needs at least one beam"),
                     Field(json_schema_extra={"minItems": 1})] = key(doc="the beams, `[[beams]]` (at least one)")
    node_sets: list[built(NodeSetTable)] = key([], "user node sets, `[[node_sets]]`")
    supports: list[built(SupportTable)] = key([], "supports, `[[supports]]`")
    prescribed: list[Prescribed] = key([], "prescribed motions, `[[prescribed]]`")
    loads: list[Load] = key([], "loads, `[[loads]]`")
    damping: list[built(DampingTable)] = key([], "velocity and strain-rate damping, `[[damping]]`")
    initial_velocity: list[built(InitialVelocityTable)] = key([], "initial velocities, `[[initial_velocity]]`")
    points: list[built(PointTable)] = key([], "nodes outside the elements, `[[points]]`")
    masses: list[built(PointMassTable)] = key([], "point masses, `[[masses]]`")
    ties: list[built(TieTable)] = key([], "ties between node sets, `[[ties]]`")
    analysis: built(AnalysisTable) = key(default_factory=Analysis, doc="analysis settings, `[analysis]`",
                                         default_doc="all defaults")
    output: built(OutputTable) = key(default_factory=lambda: _value(OutputTable()), doc="what to store, `[output]`",
                                     default_doc="all defaults")
    schema_: Str | None = key(None, "path or URL of this format's JSON Schema, for editors (ignored by gebeam; "
                              "see 'Editors' above)", alias="$schema", default_doc="none")

    @field_validator("sections")
    @classmethod
    def _named(cls, tables):
        """A section takes the name of its table unless it has a `name` key."""
        return {k: _value(t) if t.name is not None else dataclasses.replace(_value(t), name=k)
                for k, t in tables.items()}

    def build(self):
        analysis = self.analysis
        analysis.output_every = self.output["every"]
        analysis.sections = self.output["sections"]
        return {name: getattr(self, name) for name in type(self).model_fields if name != "schema_"}


#: every table, for the documentation and its test
TABLES = [ModelFileTable, SectionTable, SectionRangeTable, LineBeam, PolylineBeam, ArcBeam, NodeSetTable,
          SupportTable, DisplacementPrescribed, RotationPrescribed, PointLoadTable, DistributedLoadTable,
          GravityTable, ConstantAmplitude, RampAmplitude, TableAmplitude, SineAmplitude, RectangularAmplitude,
          HatAmplitude, ExpressionAmplitude, DampingTable, InitialVelocityTable, AnalysisTable, NewtonTable,
          StaticTable, PathTable, BucklingTable, ModalTable, OutputTable, PointTable, PointMassTable, TieTable]


# ==============================================================================================
# error messages: pydantic's errors as "key path: what is wrong"
# ==============================================================================================
def _suggest(name, valid):
    close = difflib.get_close_matches(str(name), [str(v) for v in valid], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _unwrap(tp, meta):
    """Strip Annotated (collecting its metadata) and Optional from a type."""
    while True:
        origin = typing.get_origin(tp)
        if origin is Annotated:
            args = typing.get_args(tp)
            tp = args[0]
            for m in args[1:]:
                meta = meta + [m] + (list(m.metadata) if isinstance(m, FieldInfo) else [])
            continue
        if origin in (Union, types.UnionType) and _discriminator(meta) is None:
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(args) == 1:
                tp = args[0]
                continue
        return tp, meta


def _discriminator(meta):
    for m in meta:
        d = getattr(m, "discriminator", None)
        if d is not None:
            return d
    return None


def _is_model(tp):
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _fields_by_alias(model):
    return {(f.alias or n): f for n, f in model.model_fields.items()}


def _variants(tp, meta):
    """tag -> member type of a discriminated union."""
    d = _discriminator(meta)
    out = {}
    for member in typing.get_args(tp):
        m_tp, m_meta = _unwrap(member, [])
        if isinstance(d, str):
            for tag in typing.get_args(m_tp.model_fields[d].annotation):
                out[tag] = member
        else:
            tag = next((m.tag for m in _unwrap_meta(member) if isinstance(m, Tag)), None)
            out[tag] = member
    return out


def _unwrap_meta(tp):
    meta = []
    while typing.get_origin(tp) is Annotated:
        args = typing.get_args(tp)
        tp, meta = args[0], meta + list(args[1:])
    return meta


@dataclasses.dataclass
class _Node:
    path: str
    tp: Any = None
    meta: list = dataclasses.field(default_factory=list)
    table: Any = None  # the table class the key (or the last key) belongs to
    unknown: bool = False


def _resolve(loc) -> _Node:
    """Follow pydantic's location of an error through the tables' types: the TOML key path and the
    type found there (tags of unions are steps of the location but not of the path)."""
    tp, meta, table, path = ModelFileTable, [], None, ""
    for item in loc:
        tp, meta = _unwrap(tp, meta)
        if _is_model(tp):
            table = tp
            path += f".{item}" if path else str(item)
            f = _fields_by_alias(tp).get(item)
            if f is None:
                return _Node(path, None, [], table, unknown=True)
            tp, meta = f.annotation, [f, *f.metadata]
        elif typing.get_origin(tp) in (Union, types.UnionType):
            member = _variants(tp, meta).get(item)
            if member is None:
                return _Node(path, tp, meta, table)
            tp, meta = member, []
        elif typing.get_origin(tp) in (list, tuple):
            path += f"[{item}]"
            tp, meta = typing.get_args(tp)[0], []
        elif typing.get_origin(tp) is dict:
            path += f".{_key(str(item))}"
            tp, meta = typing.get_args(tp)[1], []
        else:
            path += f".{item}" if isinstance(item, str) else f"[{item}]"
    tp, meta = _unwrap(tp, meta)
    return _Node(path, tp, meta, table)


def _num(x):
    return str(x) if isinstance(x, int) and not isinstance(x, bool) else f"{x:g}"


def _bounds_message(meta, v):
    lo = hi = None
    for m in meta:
        if isinstance(m, at.Gt):
            lo = (m.gt, ">")
        elif isinstance(m, at.Ge):
            lo = (m.ge, ">=")
        elif isinstance(m, at.Lt):
            hi = (m.lt, "<")
        elif isinstance(m, at.Le):
            hi = (m.le, "<=")
    got = _num(v) if isinstance(v, (int, float)) else repr(v)
    if lo and hi:
        if lo[1] == ">" and hi[1] == "<":
            return f"must lie in ({_num(lo[0])}, {_num(hi[0])}), got {got}"
        if lo[1] == ">=" and hi[1] == "<=":
            return f"must be from {_num(lo[0])} to {_num(hi[0])}, got {got}"
    b = lo if lo and not (hi and ((hi[1] == "<" and v >= hi[0]) or (hi[1] == "<=" and v > hi[0]))) else hi
    return f"must be {b[1]} {_num(b[0])}, got {got}"


def _length_message(meta, n):
    lo = next((m.min_length for m in meta if isinstance(m, at.MinLen)), None)
    hi = next((m.max_length for m in meta if isinstance(m, at.MaxLen)), None)
    if lo is not None and lo == hi:
        return f"expected {lo} values, got {n}"
    if lo is not None and n < lo:
        return f"expected at least {lo} value{'s' if lo > 1 else ''}, got {n}"
    return f"expected at most {hi} value{'s' if hi != 1 else ''}, got {n}"


def _message(err) -> tuple[str, str]:
    """(key path, what is wrong) of one pydantic error."""
    node = _resolve(tuple(err["loc"]))
    t, v, ctx = err["type"], err.get("input"), err.get("ctx") or {}
    path = node.path
    if t == "gebeam":
        key = ctx.get("key", "")
        return (f"{path}.{key}" if path and key else key or path), ctx["what"]
    if t == "extra_forbidden" or node.unknown:
        valid = [k for k in _fields_by_alias(node.table) if not k.startswith("$")]
        return path, "unknown key" + (_suggest(path.rsplit(".", 1)[-1], valid) or f"; valid keys: {', '.join(valid)}")
    if t == "missing":
        return path, "missing key"
    if t in ("float_type", "float_parsing"):
        return path, f"expected a number, got {_kind(v)}"
    if t == "finite_number":
        return path, f"must be a finite number, got {v}"
    if t in ("int_type", "int_parsing", "int_from_float"):
        return path, f"expected an integer, got {_kind(v)}"
    if t == "bool_type":
        return path, f"expected true or false, got {_kind(v)}"
    if t == "string_type":
        return path, f"expected a string, got {_kind(v)}"
    if t == "literal_error":
        choices = list(typing.get_args(node.tp)) if typing.get_origin(node.tp) is Literal else []
        if choices and all(isinstance(c, str) for c in choices) and not isinstance(v, str):
            return path, f"expected a string, got {_kind(v)}"
        return path, f"{v!r} is not one of {', '.join(map(repr, choices))}{_suggest(v, choices)}"
    if t in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        return path, _bounds_message(node.meta, v)
    if t in ("too_short", "too_long"):
        return path, _length_message(node.meta, ctx.get("actual_length", len(v) if hasattr(v, "__len__") else 0))
    if t in ("list_type", "tuple_type"):
        item = _unwrap(typing.get_args(node.tp)[0], [])[0] if typing.get_args(node.tp) else None
        if _is_model(item) or typing.get_origin(item) in (Union, types.UnionType):
            return path, f"expected an array of tables ([[{path}]]), got {_kind(v)}"
        return path, f"expected {_type_doc(node.tp, node.meta)}, got {_kind(v)}"
    if t in ("model_type", "model_attributes_type", "dict_type"):
        if typing.get_origin(node.tp) is dict and _is_model(_unwrap(typing.get_args(node.tp)[1], [])[0]):
            return path, f"expected named tables ([{path}.NAME]), got {_kind(v)}"
        return path, f"expected a table, got {_kind(v)}"
    if t in ("union_tag_not_found", "union_tag_invalid"):
        d = _discriminator(node.meta)
        if not isinstance(d, str):
            return path, f"expected {_type_doc(node.tp, node.meta)}, got {_kind(v)}"
        if not isinstance(v, dict):
            return path, f"expected a table, got {_kind(v)}"
        tags = list(_variants(node.tp, node.meta))
        where = f"{path}.{d}" if path else d
        if d not in v:
            return where, f"missing key (one of {', '.join(map(repr, tags))})"
        tag = v[d]
        return where, (f"{tag!r} is not one of {', '.join(map(repr, tags))}"
                       + (_suggest(tag, tags) if isinstance(tag, str) else ""))
    return path, err["msg"]  # pragma: no cover - every error type the tables can raise is named above


def _errors(exc: ValidationError) -> list[tuple[str, str]]:
    raw = []
    for e in exc.errors(include_url=False):  # a table's unknown keys first (a typo explains a missing key)
        loc = tuple(e["loc"])
        at_ = len(raw)
        if e["type"] == "extra_forbidden":
            parent = loc[:-1]
            at_ = next((j for j, o in enumerate(raw) if o["type"] != "extra_forbidden"
                        and tuple(o["loc"])[:len(parent)] == parent), len(raw))
        raw.insert(at_, e)
    locs = [tuple(e["loc"]) for e in raw]
    out = []
    for e, loc in zip(raw, locs):
        # an array whose entry is wrong is also "too short after validation": the entry says it
        if e["type"] in ("too_short", "too_long") and any(len(m) > len(loc) and m[:len(loc)] == loc for m in locs):
            continue
        out.append(_message(e))
    return out


# ==============================================================================================
# loading
# ==============================================================================================
@dataclasses.dataclass
class _Context:
    errors: list = dataclasses.field(default_factory=list)


def _validate(data: dict, source: str, check_mesh: bool = True):
    """Validate ``data`` (a parsed TOML document) and build (Model, Analysis); ``check_mesh=False``
    skips the checks that need the mesh (:func:`_check_mesh`), for a variant whose mesh tables
    (:data:`MESH_TABLES`) are those of a document that passed them (:class:`ModelTemplate`)."""
    # the version first: a file of another version is not checked key by key
    if "schema_version" not in data:
        raise ModelFileError(source, [("schema_version", f"missing key (this gebeam reads version "
                                                          f"{SCHEMA_VERSION}; add schema_version = 1)")])
    v = data["schema_version"]
    if isinstance(v, bool) or not isinstance(v, int):
        raise ModelFileError(source, [("schema_version", f"expected an integer, got {_kind(v)}")])
    if v != SCHEMA_VERSION:
        raise ModelFileError(source, [("schema_version", f"unsupported schema version {v}; this gebeam reads "
                                                         f"version {SCHEMA_VERSION}")])
    try:
        c = _value(ModelFileTable.model_validate(data))
    except ValidationError as e:
        raise ModelFileError(source, _errors(e)) from None
    return _assemble(c, source, check_mesh)


def _assemble(c: dict, source: str, check_mesh: bool = True):
    """(Model, Analysis) from the validated tables ``c`` (the built values of
    :class:`ModelFileTable`'s keys): the checks between tables, the memory estimate and, with
    ``check_mesh``, the checks that need the mesh."""
    ctx = _Context()
    _check_references(c, ctx)
    if ctx.errors:
        raise ModelFileError(source, ctx.errors)
    try:
        model = Model(beams=c["beams"], sections=c["sections"], node_sets=c["node_sets"],
                      supports=c["supports"], loads=c["loads"], damping=c["damping"],
                      initial=c["initial_velocity"], prescribed=c["prescribed"], lumped_mass=c["lumped_mass"],
                      points=c["points"], masses=c["masses"], constraints=c["ties"])
    except (ValueError, TypeError) as e:  # pragma: no cover - the checks above come first
        raise ModelFileError(source, [("", str(e))]) from None
    from ..resources import ResourceError, check

    try:  # before the mesh is built: one stored step, what any run holds (the CLI streams to its file)
        check(model, stored_steps=1, what="this model")
    except ResourceError as e:
        raise ModelFileError(source, [("beams", str(e))]) from None
    if check_mesh:
        _check_mesh(model, ctx)
    if ctx.errors:
        raise ModelFileError(source, ctx.errors)
    return model, c["analysis"]


#: the top-level keys that :class:`ModelTemplate` validates one by one (``$schema`` and
#: ``schema_version`` are checked with the whole document)
_FIELDS = frozenset(ModelFileTable.model_fields) - {"schema_", "schema_version"}

#: the top-level tables :func:`_check_mesh` reads (through the mesh, the node sets, the supports
#: and the prescribed motions): a variant that changes none of them passes it if its base did
MESH_TABLES = frozenset({"beams", "points", "node_sets", "supports", "prescribed"})


class ModelTemplate:
    """A model file parsed, overridden with ``overrides`` and checked once, for many variants of
    it (the cases of a parameter study): :meth:`variant` applies more ``--set`` values to the
    parsed document and validates it -- every table again (pydantic's validation is cheap), the
    references between tables, the memory estimate -- but not the checks that need the mesh
    where the variant's values change none of the tables they read (:data:`MESH_TABLES`), whose
    outcome is then the template's.  ``variant(ov)`` equals ``loads_model(text, source,
    overrides + ov)``: the same Model and Analysis, or the same :class:`ModelFileError`.

    >>> from gebeam.examples import EXAMPLES
    >>> p = EXAMPLES["p4_flying_beam"].cases[0].model_file
    >>> t = ModelTemplate(p.read_text(), p.name)
    >>> model, analysis = t.variant(["sections.spaghetti.EI1=250.0"])
    >>> model.sections["spaghetti"].EI1
    250.0
    """

    def __init__(self, text: str, source: str = "<string>", overrides=()):
        self.source = source
        data = _parse(text, source)
        self.data = apply_overrides(data, list(overrides), source) if overrides else data
        self._tables = {k: pickle.dumps(v, protocol=pickle.HIGHEST_PROTOCOL) for k, v in self.data.items()}
        _validate(copy.deepcopy(self.data), source)  # raises for the template itself
        # the validated top-level keys (their built values), pickled: each variant unpickles objects
        # of its own (the solver and run_case set attributes of an Analysis), re-validates the keys
        # its overrides touch and keeps the others
        try:
            table = ModelFileTable.model_validate(copy.deepcopy(self.data))
            fields = {k: getattr(table, k) for k in ModelFileTable.model_fields}
            self._fields = pickle.dumps(fields, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # noqa: BLE001 - something unpicklable (a formula?): every variant is validated whole
            self._fields = None

    def variant(self, overrides):
        """(Model, Analysis) of the template with ``overrides`` (``"key.path=value"``) applied."""
        touched = {ov.partition("=")[0].strip().split(".")[0].split("[")[0] for ov in overrides}
        # a copy of the document: the touched top-level values copied whole (unpickled: TOML's
        # values, dicts, lists, numbers, strings and dates, come back equal and of their types, 5
        # times faster than copy.deepcopy), the others shared (read only: validation does not
        # change its input)
        data = {k: pickle.loads(self._tables[k]) if k in touched else v for k, v in self.data.items()}
        data = _apply_overrides(data, list(overrides), self.source)
        check_mesh = bool(touched & MESH_TABLES)
        if self._fields is None or not touched <= _FIELDS:  # the version, an unknown key: the full check
            return _validate(data, self.source, check_mesh=check_mesh)
        # Only the touched top-level keys are validated again: pydantic validates each key of a table
        # on its own (ModelFileTable has no validator that reads two keys; its model validator, which
        # builds the table's value, runs again after the assignment), so the others' values are the
        # template's, which passed.  A key that fails is reported by the full validation, whose
        # message (all of the document's errors) is then the same as loads_model's.
        table = ModelFileTable.model_construct(**pickle.loads(self._fields))
        try:
            for k in sorted(touched):
                ModelFileTable.__pydantic_validator__.validate_assignment(table, k, data[k])
        except ValidationError:
            return _validate(data, self.source, check_mesh=check_mesh)
        return _assemble(table.build(), self.source, check_mesh=check_mesh)


def _check_references(c, ctx):
    err = ctx.errors.append
    if c["analysis"].kind == "dynamic" and getattr(c["analysis"].integrator, "name", "") == "energy_momentum":
        for i, d in enumerate(c["damping"]):
            if d.kind == "stiffness":
                err((f"damping[{i}].kind", "\"stiffness\" (strain-rate damping) is not available with the "
                     "energy_momentum integrator: use newmark or generalized_alpha"))
    beams = c["beams"]
    first = {}
    for i, b in enumerate(beams):
        if b.name in first:
            err((f"beams[{i}].name", f"duplicate beam name {b.name!r} (also beams[{first[b.name]}])"))
        first.setdefault(b.name, i)
        if not b.name:
            err((f"beams[{i}].name", "must not be empty"))
    sections = c["sections"]
    for i, b in enumerate(beams):
        refs = [("section", b.section)] + [(f"section_ranges[{j}].section", r[2])
                                           for j, r in enumerate(b.section_ranges)]
        for key, s in refs:
            if isinstance(s, str) and s not in sections:
                known = f"; defined: {', '.join(sections)}" if sections else "; no [sections] defined"
                err((f"beams[{i}].{key}", f"undefined section {s!r}" + (_suggest(s, sections) or known)))
        for j, (a, z, _) in enumerate(b.section_ranges):
            if z >= b.n_elements:
                err((f"beams[{i}].section_ranges[{j}].last",
                     f"must be < n_elements ({b.n_elements}), got {z}"))
            if a > z:
                err((f"beams[{i}].section_ranges[{j}].first", f"must be <= last ({z}), got {a}"))
    auto = ["all"]
    for b in beams:
        auto += [b.name, b.name + ".start", b.name + ".end"]
    if len(beams) == 1:
        auto += ["start", "end"]
    names = list(auto)
    for i, pt in enumerate(c["points"]):
        if pt.name in names:
            err((f"points[{i}].name", f"duplicate node set name {pt.name!r}"))
        names.append(pt.name)
    for i, ns in enumerate(c["node_sets"]):
        if ns.name in names:
            what = "an automatic node set" if ns.name in auto else "a node set defined before"
            err((f"node_sets[{i}].name", f"duplicate node set name {ns.name!r} ({what})"))
        names.append(ns.name)

    def ref(path, name):
        if name not in names:
            err((path, f"undefined node set {name!r}" + (_suggest(name, names)
                                                         or f"; defined: {', '.join(names)}")))

    for key, label in (("supports", "nodes"), ("prescribed", "nodes"), ("initial_velocity", "nodes"),
                       ("masses", "nodes"), ("ties", "nodes"), ("ties", "to")):
        for i, item in enumerate(c[key]):
            ref(f"{key}[{i}].{label}", getattr(item, label))
    an = c.get("analysis")
    if an is not None and an.kind == "path":
        for key in ("stop_dof", "control_dof"):
            v = getattr(an.path, key)
            if v is not None:
                ref(f"analysis.path.{key}", v[0])
    bnames = [b.name for b in beams]
    for i, ld in enumerate(c["loads"]):
        if isinstance(ld, PointLoad):
            ref(f"loads[{i}].nodes", ld.nodes)
        elif isinstance(ld, DistributedLoad) and ld.beam != "all" and ld.beam not in bnames:
            err((f"loads[{i}].beam", f"undefined beam {ld.beam!r}" + (_suggest(ld.beam, bnames)
                                                                       or f"; beams: {', '.join(bnames)}")))


def _check_mesh(model: Model, ctx):
    """Checks that need the mesh: node indices, and DOFs claimed by two supports/prescribed motions."""
    from ..mesh import discretize

    disc = discretize(dataclasses.replace(model, node_sets=[]))
    n = disc.n_nodes
    sets = dict(disc.node_sets)
    for i, ns in enumerate(model.node_sets):
        if ns.nodes is not None:
            bad = [k for k in ns.nodes if k >= n]
            if bad:
                ctx.errors.append((f"node_sets[{i}].nodes", f"node {bad[0]} does not exist; the mesh has "
                                                            f"nodes 0..{n - 1}"))
                continue
            sets[ns.name] = np.unique(np.asarray(ns.nodes, dtype=np.int64))
        else:
            from scipy.spatial import cKDTree

            sets[ns.name] = np.unique(cKDTree(disc.X).query(np.asarray(ns.near, float).reshape(-1, 3))[1])
    if ctx.errors:
        return
    owner = {}
    for i, s in enumerate(model.supports):
        for node in sets[s.nodes]:
            for d in s.dofs:
                owner.setdefault((int(node), d), (f"supports[{i}]", s.nodes))
    for i, p in enumerate(model.prescribed):
        dofs = [p.dof] if isinstance(p, PrescribedDisplacement) else ["rx", "ry", "rz"]
        for node in sets[p.nodes]:
            for d in dofs:
                key = (int(node), d)
                if key in owner:
                    other, oset = owner[key]
                    how = "fixed by" if other.startswith("supports") else "also prescribed by"
                    ctx.errors.append((f"prescribed[{i}].nodes",
                                       f"DOF {d} of node {node} (node set {p.nodes!r}) is {how} {other} "
                                       f"(node set {oset!r})"))
                    return
                owner[key] = (f"prescribed[{i}]", p.nodes)


def _parse(text: str, source: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ModelFileError(source, [("", f"not valid TOML: {e}")]) from None


def loads_model(text: str, source: str = "<string>", overrides: list[str] | None = None):
    """Read a model file from a string; returns ``(Model, Analysis)``.

    ``overrides`` are ``"key.path=value"`` strings (values in TOML syntax; a bare word is taken as a
    string), applied before validation.
    """
    data = _parse(text, source)
    if overrides:
        data = apply_overrides(data, overrides, source)
    return _validate(data, source)


def load_model(path, overrides: list[str] | None = None):
    """Read the model file ``path``; returns ``(Model, Analysis)``; raises :class:`ModelFileError`."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelFileError(str(p), [("", "no such file")]) from None
    except (OSError, UnicodeDecodeError) as e:
        raise ModelFileError(str(p), [("", f"cannot read: {e}")]) from None
    return loads_model(text, str(p), overrides)


# ---- overrides -------------------------------------------------------------------------------
_SEGMENT = re.compile(r"^([A-Za-z0-9_\-]+)((?:\[\d+\])*)$")


@functools.lru_cache(maxsize=1024)
def _split_path_cached(path: str):
    parts = _split_path_uncached(path)
    return None if parts is None else tuple(parts)


def _split_path(path: str):
    """The key path ``a.b[0].c`` as ``["a", "b", 0, "c"]`` (None if it is not one); the cases of a
    study set the same few paths again and again."""
    parts = _split_path_cached(path)
    return None if parts is None else list(parts)


def _split_path_uncached(path: str):
    parts = []
    for seg in path.split("."):
        m = _SEGMENT.match(seg)
        if not m:
            return None
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return parts


# a TOML decimal integer or float without underscores (what a study's values are written as,
# study.toml_value): Python's int and float read these as tomllib does (tomllib: int(text, 0),
# float(text)), 20 times faster than parsing a document
_PLAIN_NUMBER = re.compile(r"[+-]?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?")


def _parse_value(text: str):
    if _PLAIN_NUMBER.fullmatch(text):
        return float(text) if any(c in text for c in ".eE") else int(text)
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word: a string (integrator=newmark)


def apply_overrides(data: dict, overrides: list[str], source: str = "<string>") -> dict:
    """Apply ``"key.path=value"`` overrides to a parsed TOML document (a copy is returned).

    >>> apply_overrides({"analysis": {"dt": 0.1}}, ["analysis.dt=0.005", "beams[0].n_elements=20"])
    Traceback (most recent call last):
    ...
    gebeam.io.errors.ModelFileError: <string>: --set beams[0].n_elements=20: the file has no beams
    >>> apply_overrides({"analysis": {"dt": 0.1}}, ["analysis.dt=0.005", "analysis.integrator=newmark"])
    {'analysis': {'dt': 0.005, 'integrator': 'newmark'}}

    Choosing another integrator drops the parameters of the old one (from the file or from
    earlier overrides): the new one starts from its defaults, and the
    ``analysis.integrator_parameters.*`` overrides after it apply to it:

    >>> apply_overrides({"analysis": {"integrator": "newmark", "integrator_parameters": {"beta": 0.3}}},
    ...                 ["analysis.integrator=generalized_alpha", "analysis.integrator_parameters.rho_inf=0.5"])
    {'analysis': {'integrator': 'generalized_alpha', 'integrator_parameters': {'rho_inf': 0.5}}}
    """
    return _apply_overrides(copy.deepcopy(data), overrides, source)


def _apply_overrides(data: dict, overrides: list[str], source: str) -> dict:
    """:func:`apply_overrides` in place: what an override's path leads through is changed."""
    for ov in overrides:
        key, _, text = ov.partition("=")
        if key.strip() == "analysis.integrator" and isinstance(data.get("analysis"), dict):
            if _parse_value(text.strip()) != data["analysis"].get("integrator", "newmark"):
                data["analysis"].pop("integrator_parameters", None)
        where = f"--set {ov}"
        if "=" not in ov:
            raise ModelFileError(source, [(where, "expected KEY.PATH=VALUE")])
        path, text = ov.split("=", 1)
        parts = _split_path(path.strip())
        if not parts or isinstance(parts[0], int):
            raise ModelFileError(source, [(where, f"bad key path {path!r} (e.g. analysis.dt, "
                                                  "beams[0].n_elements)")])
        value = _parse_value(text.strip())
        node = data
        for k, (part, nxt) in enumerate(zip(parts, parts[1:] + [None])):
            here = _path_text(parts[:k + 1])
            last = nxt is None
            if isinstance(part, int):
                if not isinstance(node, list):
                    raise ModelFileError(source, [(where, f"{_path_text(parts[:k])} is not an array")])
                if part >= len(node):
                    what = f"{here} does not exist; {_path_text(parts[:k])} has {len(node)} entries"
                    raise ModelFileError(source, [(where, what)])
                if last:
                    node[part] = value
                else:
                    node = node[part]
                continue
            if not isinstance(node, dict):
                raise ModelFileError(source, [(where, f"{_path_text(parts[:k])} is not a table")])
            if last:
                node[part] = value
            elif part not in node:
                if isinstance(nxt, int):
                    raise ModelFileError(source, [(where, f"the file has no {here}")])
                node[part] = {}
                node = node[part]
            else:
                node = node[part]
    return data


def _path_text(parts):
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (("." if out else "") + p)
    return out


# ==============================================================================================
# saving
# ==============================================================================================
class _Inline(dict):
    """A table written inline: ``{a = 1, b = 2}``."""


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_\-]+", k) else _quote(k)


def _quote(s: str) -> str:
    out = ['"']
    for ch in s:
        o = ord(ch)
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif o < 0x20 or o == 0x7F:
            out.append(f"\\u{o:04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _emit_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        r = repr(v)
        return r if any(c in r for c in ".en") else r + ".0"
    if isinstance(v, str):
        return _quote(v)
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_emit_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_emit_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table(v):
    return isinstance(v, dict) and not isinstance(v, _Inline)


def _is_aot(v):
    return isinstance(v, list) and v and all(_is_table(x) for x in v)


def _emit_table(lines, path, d, header=None):
    # a plain table holding only sub-tables needs no header of its own ([sections] before [sections.x])
    only_tables = bool(d) and all(_is_table(v) or _is_aot(v) for v in d.values())
    if header is not None and not (only_tables and not header.startswith("[[")):
        if lines:
            lines.append("")
        lines.append(header)
    for k, v in d.items():
        if not _is_table(v) and not _is_aot(v):
            lines.append(f"{_key(k)} = {_emit_value(v)}")
    for k, v in d.items():
        sub = f"{path}.{_key(k)}" if path else _key(k)
        if _is_table(v):
            _emit_table(lines, sub, v, f"[{sub}]")
        elif _is_aot(v):
            for item in v:
                _emit_table(lines, sub, item, f"[[{sub}]]")


def dumps_toml(d: dict) -> str:
    """A small TOML writer for nested dicts of numbers, strings, booleans and arrays.

    >>> print(dumps_toml({"a": 1, "t": {"x": [1.0, 2.5]}, "items": [{"n": "p"}]}), end="")
    a = 1
    <BLANKLINE>
    [t]
    x = [1.0, 2.5]
    <BLANKLINE>
    [[items]]
    n = "p"
    """
    lines = []
    _emit_table(lines, "", d)
    return "\n".join(lines) + "\n"


def _nondefault(obj, skip=()):
    """Dataclass fields of ``obj`` that differ from their defaults."""
    out = {}
    for f in dataclasses.fields(obj):
        if f.name in skip:
            continue
        v = getattr(obj, f.name)
        d = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else dataclasses.MISSING)
        if d is dataclasses.MISSING or not _same(v, d):
            out[f.name] = v
    return out


def _same(a, b):
    seq = (list, tuple, np.ndarray)
    try:
        if isinstance(a, seq) or isinstance(b, seq):
            return bool(np.array_equal(np.asarray(a, dtype=object), np.asarray(b, dtype=object)))
        return bool(a == b)
    except (ValueError, TypeError):
        return False


def _tolist(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (list, tuple)):
        return [_tolist(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


class _SaveError(Exception):
    def __init__(self, path, what):
        super().__init__(what)
        self.path, self.what = path, what


def _amp_dict(a, path):
    if isinstance(a, Constant):
        return float(a.value)
    if not isinstance(a, Amplitude) or type(a) not in AMPLITUDES.values():
        what = ("a Python function amplitude (gebeam.amplitudes.Function) cannot be saved to a model file"
                if isinstance(a, Amplitude) and a.kind == "function" else
                f"amplitude of type {type(a).__name__} cannot be saved to a model file")
        raise _SaveError(path, what + "; use Constant, Ramp, Table, Sine, Rectangular, Hat or Expression")
    out = _Inline(type=a.kind)
    for f in dataclasses.fields(a):
        v = getattr(a, f.name)
        if isinstance(a, Sine) and f.name == "t1" and math.isinf(v):
            continue  # no end
        if isinstance(a, Expression) and f.name == "parameters":
            if v:
                out[f.name] = {k: float(x) for k, x in v.items()}
            continue
        out[f.name] = _tolist(v)
    return out


def _section_dict(s, path, key_name=None, inline=False):
    if not isinstance(s, Section):
        raise _SaveError(path, f"a section must be a Section or a name, not {type(s).__name__}")
    out = _Inline() if inline else {}
    for name, _, _ in _STIFF:
        v = getattr(s, name)
        if s.C_full is None or v != 0.0:
            out[name] = float(v)
    out["rhoA"] = float(s.rhoA)
    out["rhoI"] = _tolist(s.rhoI)
    if s.C_full is not None:
        out["C"] = np.asarray(s.C_full, float).reshape(6, 6).tolist()
    if s.name != (key_name if key_name is not None else ""):
        out["name"] = s.name
    return out


def _section_ref(s, path, inline=False):
    return s if isinstance(s, str) else _section_dict(s, path, inline=inline)


def _beam_dict(b, path):
    if isinstance(b, Line):
        out = {"name": b.name, "type": "line", "start": list(b.start), "end": list(b.end),
               "n_elements": int(b.n_elements)}
    elif isinstance(b, Polyline):
        se = getattr(b, "segment_elements", None) or [b.n_elements]
        ne = se[0] if len(set(se)) == 1 else list(se)
        out = {"name": b.name, "type": "polyline", "points": [list(p) for p in b.points], "n_elements": ne}
    elif isinstance(b, Arc):
        out = {"name": b.name, "type": "arc", "start": list(b.start), "center": list(b.center),
               "angle": float(b.angle), "normal": list(b.normal), "n_elements": int(b.n_elements)}
    else:
        raise _SaveError(path, f"beam of type {type(b).__name__} cannot be saved")
    out["order"] = int(b.order)
    if b.orientation is not None:
        out["orientation"] = _tolist(b.orientation)
    if b.section_ranges:
        out["section_ranges"] = [_Inline(first=int(a), last=int(z),
                                         section=_section_ref(s, f"{path}.section_ranges[{j}].section", True))
                                 for j, (a, z, s) in enumerate(b.section_ranges)]
    out["section"] = _section_ref(b.section, f"{path}.section")
    return out


def _item_dicts(model, path, items, kinds):
    out = []
    for i, it in enumerate(items):
        p = f"{path}[{i}]"
        for cls, tag in kinds:  # noqa: B007 - tag is used after the loop
            if type(it) is cls:
                break
        else:
            raise _SaveError(p, f"{type(it).__name__} cannot be saved in {path}")
        d = {} if tag is None else {"type": tag}
        for f in dataclasses.fields(it):
            k, v = f.name, getattr(it, f.name)
            if k == "amplitude":
                d[k] = _amp_dict(v, f"{p}.amplitude")
            elif k == "dofs":
                d[k] = "all" if tuple(v) == DOF_NAMES else list(v)
            else:
                if v is None:
                    continue
                d[k] = _tolist(v)
        out.append(d)
    return out


@dataclasses.dataclass
class _MassItem:  # a PointMass as its table writes it: J as the three principal values
    nodes: str
    mass: float
    J: tuple


def _mass_item(m):
    J = np.asarray(m.J, float)
    if np.any(J != np.diag(np.diag(J))):
        raise _SaveError("masses", "a point mass with a full inertia matrix cannot be saved: the format takes "
                                   "principal inertias about x, y, z")
    return _MassItem(m.nodes, float(m.mass), tuple(float(v) for v in np.diag(J)))


def _model_dict(model: Model, analysis: Analysis) -> dict:
    d = {"schema_version": SCHEMA_VERSION}
    if model.lumped_mass:
        d["lumped_mass"] = True
    if model.sections:
        d["sections"] = {name: _section_dict(s, f"sections.{_key(name)}", key_name=name)
                         for name, s in model.sections.items()}
    d["beams"] = [_beam_dict(b, f"beams[{i}]") for i, b in enumerate(model.beams)]
    lists = [
        ("node_sets", model.node_sets, [(NodeSet, None)]),
        ("supports", model.supports, [(Support, None)]),
        ("prescribed", model.prescribed, [(PrescribedDisplacement, "displacement"),
                                          (PrescribedRotation, "rotation")]),
        ("loads", model.loads, [(PointLoad, "point"), (DistributedLoad, "distributed"),
                                (Gravity, "gravity")]),
        ("damping", model.damping, [(Damping, None)]),
        ("initial_velocity", model.initial, [(InitialVelocity, None)]),
        ("points", model.points, [(Point, None)]),
        ("masses", [_mass_item(m) for m in model.masses], [(_MassItem, None)]),
        ("ties", model.constraints, [(Tie, None)]),
    ]
    for key, items, kinds in lists:
        if items:
            d[key] = _item_dicts(model, key, items, kinds)
    if analysis is not None:
        integ = analysis.integrator
        names = [n for n, c in INTEGRATORS.items() if type(integ) is c]
        if not names:
            raise _SaveError("analysis.integrator", f"integrator {type(integ).__name__} is not registered in "
                                                    "gebeam.integrators.INTEGRATORS")
        a = {"kind": analysis.kind, "t_end": float(analysis.t_end), "dt": float(analysis.dt),
             "integrator": names[0]}
        params = {f.name: _tolist(getattr(integ, f.name)) for f in dataclasses.fields(integ)}
        if params:
            a["integrator_parameters"] = params
        a["newton"] = {f.name: getattr(analysis.newton, f.name) for f in dataclasses.fields(analysis.newton)}
        if hasattr(analysis, "max_cuts"):
            a["max_cuts"] = int(analysis.max_cuts)
        if getattr(analysis, "tolerance", None) is not None:
            a["tolerance"] = float(analysis.tolerance)
        rot = getattr(analysis, "rotation", None)
        if rot is not None:
            a.update(rotation_speed=float(rot.speed), rotation_axis=_tolist(rot.axis),
                     rotation_origin=_tolist(rot.origin))
        for name in ("static", "path", "buckling"):
            st = _nondefault(getattr(analysis, name))
            if st:
                a[name] = {k: _tolist(v) for k, v in st.items()}
        if getattr(analysis, "modal", None) is not None and analysis.kind == "modal":
            a["modal"] = {k: _tolist(v) for k, v in _nondefault(analysis.modal).items()}
        d["analysis"] = a
        d["output"] = {"every": int(analysis.output_every), "sections": bool(analysis.sections)}
    return d


def dumps_model(model: Model, analysis: Analysis | None = None) -> str:
    """The model file text of ``model`` and ``analysis``; raises :class:`ModelFileError` for what a
    file cannot express (a Python function amplitude, an unregistered integrator)."""
    try:
        d = _model_dict(model, analysis if analysis is not None else Analysis())
    except _SaveError as e:
        raise ModelFileError("<model>", [(e.path, e.what)]) from None
    head = "# gebeam model file (format: docs/model-format.md)\n"
    return head + dumps_toml(d)


def save_model(model: Model, analysis: Analysis | None, path) -> None:
    """Write ``model`` and ``analysis`` to the model file ``path`` (nothing is written on error)."""
    text = dumps_model(model, analysis)
    Path(path).write_text(text, encoding="utf-8")


# ==============================================================================================
# documentation and JSON Schema
# ==============================================================================================
_DOC_HEAD = """# gebeam model file format

<!-- Generated by `gebeam schema --markdown -o docs/model-format.md --overwrite` from the typed models in
src/gebeam/io/model_file.py; do not edit by hand (a test checks that it is up to date). -->

A model file is a [TOML](https://toml.io) document describing one beam model and its analysis. It is
read with `gebeam.io.model_file.load_model(path)` (returns `(Model, Analysis)`) and written with
`save_model(model, analysis, path)`; any model built in Python from the public classes saves and loads
back equal (except Python-function amplitudes, which a file cannot hold).

## Using it

```
gebeam run model.toml                       # results in model.h5 next to the model
gebeam run model.toml -o out.h5 --overwrite
gebeam run model.toml --set analysis.dt=0.005 --set beams[0].n_elements=20
gebeam run --resume model.h5 --t-end 20     # continue a stored run
gebeam plot model.h5 --node beam.end --quantity ux,uy -o tip.png
gebeam snapshots model.h5 --every 0.5 -o shapes.png
gebeam animate model.h5 -o anim.gif
gebeam export model.h5 --vtk vtk/           # or: --csv --node beam.end -o tip.csv
gebeam examples                             # built-in examples; gebeam example NAME [--run]
```

`--set KEY.PATH=VALUE` changes any key before validation; the value is TOML (`2.5`, `true`,
`[0, 1, 0]`, `{type = "ramp", t1 = 2.0}`, `"text"`); a bare word such as `newmark` is taken as a string.
Array entries are addressed by index (`loads[1].amplitude.t1`). `--t-end T` is short for
`--set analysis.t_end=T`.

`gebeam run` validates the whole file first. A bad file, option or path prints one line
`FILE: KEY.PATH: what is wrong` to stderr and exits with status 2; nothing is written. A run that fails
(Newton does not converge) keeps the steps computed so far in the results file (status `failed`) and
exits with status 1; success is status 0. Existing results are never overwritten without `--overwrite`.
While running, a progress line (simulated time, step, Newton iterations) is shown on stderr when stderr
is a terminal and the run takes longer than about a second (`--quiet` turns it and the summary off); at
the end a summary gives the steps, Newton iterations, wall time, the energy balance
(kinetic + strain - initial = external work - damping work) and the linear and angular momentum.

## Units

gebeam has no built-in units: use any consistent set. With length L, mass M and time T, a force is
M L / T^2; the units column below states each key's dimension in these terms ("force*length^2" for EI,
"mass/length" for rhoA, "mass*length" for rhoI, rotational inertia per unit length). SI (m, kg, s, N)
and (mm, t, s, N) are consistent sets; mixing, e.g., mm with kg is not. Angles are in radians.
Amplitudes are dimensionless factors on loads, and carry the units of the prescribed value (length or rad)
on prescribed motions.

## Example

```toml
schema_version = 1

[sections.steel]
EA = 1e4
GA1 = 1e4
GA2 = 1e4
EI1 = 500.0
EI2 = 500.0
GJ = 500.0
rhoA = 1.0
rhoI = [10.0, 10.0, 20.0]

[[beams]]
name = "arm"
type = "line"
start = [0.0, 0.0, 0.0]
end = [10.0, 0.0, 0.0]
n_elements = 5
order = 2
section = "steel"

[[supports]]
nodes = "arm.start"
dofs = ["ux", "uy", "uz", "rx", "ry"]   # a hinge about z

[[loads]]
type = "point"
nodes = "arm.start"
moment = [0.0, 0.0, 80.0]
amplitude = {type = "rectangular", t0 = 0.0, t1 = 2.5}

[analysis]
kind = "dynamic"
t_end = 15.0
dt = 0.005

[output]
every = 10
```

## Editors: checking and completion while typing

`gebeam schema -o gebeam-model.schema.json` writes this format as a JSON Schema (draft 2020-12), made
from the same typed models that check a file when gebeam reads it. Editors that use Taplo -- VS
Code's *Even Better TOML* extension, and others through the `taplo` language server -- then underline
unknown keys, wrong types and out-of-range numbers, complete key names and show each key's meaning.
Point the editor at the schema in one of these ways:

- a directive on the first line of a model file (a path relative to the file, or a URL):

  ```toml
  #:schema ./gebeam-model.schema.json
  schema_version = 1
  ```

- for every model file of a project, in a `.taplo.toml` at its root:

  ```toml
  [[rule]]
  include = ["models/**/*.toml"]

  [rule.schema]
  path = "gebeam-model.schema.json"
  ```

- in VS Code's `settings.json` (a regular expression of the files' URIs -> the schema's URI):

  ```json
  "evenBetterToml.schema.associations": {
      ".*/models/.*\\\\.toml$": "file:///home/me/project/gebeam-model.schema.json"
  }
  ```

A top-level key `"$schema" = "..."` is also accepted (and ignored) by gebeam. The schema checks what
one key can check; what involves several keys or the mesh (undefined node sets, a zero-length beam,
two supports on one DOF) is checked by `gebeam run`. `gebeam schema --markdown` prints this page.

## Keys
"""


def _type_doc(tp, meta=()) -> str:
    """How the documentation names a type ("float", "array of 3 floats", "table")."""
    tp, meta = _unwrap(tp, list(meta))
    doc = next((m for m in reversed(meta) if isinstance(m, _Doc)), None)
    if doc is not None:
        return str(doc)
    simple = {float: "float", int: "integer", bool: "boolean", str: "string"}
    if tp in simple:
        return simple[tp]
    origin = typing.get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(f'"{c}"' for c in typing.get_args(tp))
    if origin in (list, tuple):
        item, item_meta = _unwrap(typing.get_args(tp)[0], [])
        if _is_model(item) or typing.get_origin(item) in (Union, types.UnionType):
            return "array of tables"
        lo = next((m.min_length for m in meta if isinstance(m, at.MinLen)), None)
        hi = next((m.max_length for m in meta if isinstance(m, at.MaxLen)), None)
        n = f"{lo} " if lo is not None and lo == hi else ""
        return f"array of {n}{_type_doc(item, item_meta)}s"
    if origin is dict:
        value = _unwrap(typing.get_args(tp)[1], [])[0]
        return "table of tables" if _is_model(value) else "table" if value is Any else f"table of {_type_doc(value)}s"
    return "table"


def _default_text(f: FieldInfo) -> str:
    extra = f.json_schema_extra or {}
    if "x-default" in extra:
        return extra["x-default"]
    if f.is_required():
        return "required"
    if f.default is None:
        return "none"
    return f"`{_emit_value(f.default)}`"


def _doc_table(title, table, heading="###"):
    lines = [f"{heading} {title}", ""]
    doc = " ".join(inspect.cleandoc(table.__doc__ or "").split())
    if doc:
        lines += [doc, ""]
    lines += ["| key | type | default | units | meaning |", "|---|---|---|---|---|"]
    fields = table.model_fields
    if "type" in fields and typing.get_origin(fields["type"].annotation) is Literal:  # the tag first
        lines.append(f'| `type` | string | required | - | `"{typing.get_args(fields["type"].annotation)[0]}"` |')
    for name, f in fields.items():
        extra = f.json_schema_extra or {}
        if name == "type" and typing.get_origin(f.annotation) is Literal:
            continue
        t = _type_doc(f.annotation, [f, *f.metadata]).replace("|", "/")
        meaning = (f.description or "").replace("|", "\\|")
        units = extra.get("x-units", "-")
        lines.append(f"| `{f.alias or name}` | {t} | {_default_text(f)} | {units} | {meaning} |")
    return lines + [""]


def _tagged_doc(title, doc, variants, what):
    lines = [f"### {title}", "", doc, ""]
    for v in variants:
        tag = typing.get_args(v.model_fields["type"].annotation)[0]
        lines += _doc_table(f'{what} with `type = "{tag}"`', v, "####")
    return lines


def _members(union):
    return [_unwrap(m, [])[0] for m in typing.get_args(_unwrap(union, [])[0])]


#: the sections of docs/model-format.md after its head, in order: (title, table) or a tagged group
_DOC_SECTIONS = [
    ("Top level", ModelFileTable), ("`[sections.NAME]`", SectionTable),
    ("tagged", "`[[beams]]`", BEAM_DOC, Beam, "`[[beams]]`"),
    ("Section ranges (`section_ranges` entries of a beam)", SectionRangeTable, "####"),
    ("`[[node_sets]]`", NodeSetTable), ("`[[supports]]`", SupportTable),
    ("tagged", "`[[prescribed]]`", PRESCRIBED_DOC, Prescribed, "`[[prescribed]]`"),
    ("tagged", "`[[loads]]`", LOAD_DOC, Load, "`[[loads]]`"),
    ("tagged", "Amplitudes", AMPLITUDE_DOC, AmplitudeTable, "amplitude"),
    ("`[[damping]]`", DampingTable), ("`[[initial_velocity]]`", InitialVelocityTable),
    ("`[[points]]`", PointTable), ("`[[masses]]`", PointMassTable), ("`[[ties]]`", TieTable),
    ("`[analysis]`", AnalysisTable), ("`[analysis.newton]`", NewtonTable), ("`[analysis.static]`", StaticTable),
    ("`[analysis.path]`", PathTable), ("`[analysis.buckling]`", BucklingTable),
    ("`[analysis.modal]`", ModalTable),
    ("integrators",),
    ("`[output]`", OutputTable),
]


def _integrators_doc():
    lines = ["### `[analysis.integrator_parameters]`", "",
             "Keys are the parameters of the integrator named by `analysis.integrator`; omitted ones take "
             "the integrator's defaults.", ""]
    for name, cls in INTEGRATORS.items():
        doc = " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split())
        lines += [f"#### `integrator = \"{name}\"`", "", doc, ""]
        fields = integrator_fields(cls)
        if fields:
            lines += ["| key | type | default |", "|---|---|---|"]
            lines += [f"| `{n}` | {t} | `{_emit_value(d)}` |" for n, t, d in fields]
        else:
            lines += ["No parameters."]
        lines += [""]
    return lines


def format_doc() -> str:
    """The text of ``docs/model-format.md``, generated from the tables."""
    lines = [_DOC_HEAD]
    for s in _DOC_SECTIONS:
        if s[0] == "tagged":
            lines += _tagged_doc(s[1], s[2], _members(s[3]), s[4])
        elif s[0] == "integrators":
            lines += _integrators_doc()
        else:
            lines += _doc_table(*s)
    return "\n".join(lines).rstrip() + "\n"


def write_doc(path) -> None:
    Path(path).write_text(format_doc(), encoding="utf-8")


def json_schema() -> dict:
    """The model file format as a JSON Schema (draft 2020-12), for editors (Taplo, Even Better TOML)
    and other tools; every key's meaning is its ``description``, its units ``x-units``.

    >>> import jsonschema, tomllib
    >>> from gebeam.examples import MODEL_DIR
    >>> jsonschema.validate(tomllib.loads((MODEL_DIR / "spin_up.toml").read_text()), json_schema())
    """
    import warnings

    with warnings.catch_warnings():  # defaults that are gebeam objects (Constant(1.0)) are left out
        warnings.simplefilter("ignore")
        schema = ModelFileTable.model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "gebeam model file",
            "description": f"A gebeam model file (TOML), schema_version {SCHEMA_VERSION}: the keys and their "
                           "meaning are in docs/model-format.md.",
            **{k: v for k, v in schema.items() if k not in ("title", "description")}}


def dumps_json_schema() -> str:
    return json.dumps(json_schema(), indent=2) + "\n"


if __name__ == "__main__":  # pragma: no cover
    import argparse

    ap = argparse.ArgumentParser(description="Write the model-format documentation from the tables.")
    ap.add_argument("--write-doc", metavar="PATH", required=True)
    write_doc(ap.parse_args().write_doc)
